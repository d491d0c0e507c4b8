//! Passes over the finished sample buffers: the selection outline, light markers and
//! the supersampling box filter.

use crate::frame::Frame;
use crate::overlay::OUTLINE_COLOR;
use crate::viewport::Viewport;
use konstrukt_math::glam::{Mat4, Vec3};
use konstrukt_scene::{Light, PartId};
use rayon::prelude::*;

/// Paints every sample within `width` samples (a square neighbourhood) of the
/// `selected` part's visible samples, but not on the part itself, in the outline colour.
/// Works on the part's bounding box only, with separable dilation (a running distance
/// along rows, then along columns), so its cost does not grow with the width.
pub(crate) fn outline(f: &mut Frame, selected: PartId, width: u32) {
    let (w, h) = (f.width as usize, f.height as usize);
    let Some([x0, y0, x1, y1]) = bounds_of(f, selected) else {
        return;
    };
    let r = width as usize;
    let (x0, y0) = (x0.saturating_sub(r), y0.saturating_sub(r));
    let (x1, y1) = ((x1 + r).min(w - 1), (y1 + r).min(h - 1));
    let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
    let sel = |x: usize, y: usize| f.ids[y * w + x] == selected;

    // Along rows: whether a selected sample is within r columns.
    let mut near_row = vec![false; bw * bh];
    for y in 0..bh {
        dilate_line(
            bw,
            r,
            |i| sel(x0 + i, y0 + y),
            |i, v| near_row[y * bw + i] = v,
        );
    }
    // Along columns of that: within r rows as well.
    let mut near = vec![false; bw * bh];
    for x in 0..bw {
        dilate_line(bh, r, |j| near_row[j * bw + x], |j, v| near[j * bw + x] = v);
    }
    for y in 0..bh {
        for x in 0..bw {
            let i = (y0 + y) * w + x0 + x;
            if near[y * bw + x] && f.ids[i] != selected {
                f.color[i] = OUTLINE_COLOR;
            }
        }
    }
}

/// `set(i, true)` for every `i < n` with some `get(j)` true and `|i − j| <= r`.
fn dilate_line(n: usize, r: usize, get: impl Fn(usize) -> bool, mut set: impl FnMut(usize, bool)) {
    let mut next = vec![usize::MAX; n];
    let mut seen = usize::MAX;
    for i in (0..n).rev() {
        if get(i) {
            seen = i;
        }
        next[i] = seen;
    }
    let mut last: Option<usize> = None;
    for (i, &nx) in next.iter().enumerate() {
        if get(i) {
            last = Some(i);
        }
        let before = last.is_some_and(|l| i - l <= r);
        let after = nx != usize::MAX && nx - i <= r;
        set(i, before || after);
    }
}

/// The inclusive box `[x0, y0, x1, y1]` of the samples showing `part`.
fn bounds_of(f: &Frame, part: PartId) -> Option<[usize; 4]> {
    let w = f.width as usize;
    f.ids
        .par_chunks(w)
        .enumerate()
        .filter_map(|(y, row)| {
            let first = row.iter().position(|&id| id == part)?;
            let last = row.iter().rposition(|&id| id == part)?;
            Some([first, y, last, y])
        })
        .reduce_with(|a, b| {
            [
                a[0].min(b[0]),
                a[1].min(b[1]),
                a[2].max(b[2]),
                a[3].max(b[3]),
            ]
        })
}

/// A light's marker: where it is in samples, its window depth and its colour.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Marker {
    x: f32,
    y: f32,
    z: f32,
    color: [u8; 4],
}

impl Marker {
    /// The marker of `light`, or `None` if the light is behind the camera or beyond
    /// the far plane.
    pub fn project(light: &Light, view_proj: Mat4, vp: &Viewport) -> Option<Self> {
        let c = view_proj * light.position.extend(1.0);
        if !(c.w > 0.0 && c.z >= -c.w && c.z <= c.w && c.is_finite()) {
            return None;
        }
        let q = 1.0 / c.w;
        // Full brightness in the light's hue, so that a dim light is still seen.
        let m = light.color.max_channel();
        let hue = if m > 0.0 {
            light.color.0 / m
        } else {
            Vec3::splat(0.5)
        };
        Some(Self {
            x: (c.x * q + 1.0) * 0.5 * vp.width as f32,
            y: (1.0 - c.y * q) * 0.5 * vp.height as f32,
            z: c.z * q * 0.5 + 0.5,
            color: konstrukt_math::Color(hue).to_rgba8(),
        })
    }
}

/// Draws each marker as a disc of `radius` samples in the light's colour inside a dark
/// ring of `ring` samples; where a part is in front of the light the marker is faint.
pub(crate) fn light_markers(f: &mut Frame, markers: &[Marker], radius: u32, ring: u32) {
    let (w, h) = (f.width as i64, f.height as i64);
    let (r_in, r_out) = (radius as f32, (radius + ring) as f32);
    for m in markers {
        let (cx, cy) = (m.x.floor() as i64, m.y.floor() as i64);
        let reach = r_out.ceil() as i64 + 1;
        for y in (cy - reach).max(0)..(cy + reach + 1).min(h) {
            for x in (cx - reach).max(0)..(cx + reach + 1).min(w) {
                let (dx, dy) = (x as f32 + 0.5 - m.x, y as f32 + 0.5 - m.y);
                let d = (dx * dx + dy * dy).sqrt();
                if d > r_out {
                    continue;
                }
                let src = if d <= r_in {
                    m.color
                } else {
                    [30, 30, 30, 255]
                };
                let i = (y * w + x) as usize;
                let t = if m.z < f.depth[i] { 1.0 } else { 0.3 };
                let dst = f.color[i];
                let mix = |d: u8, s: u8| (d as f32 * (1.0 - t) + s as f32 * t + 0.5) as u8;
                f.color[i] = [
                    mix(dst[0], src[0]),
                    mix(dst[1], src[1]),
                    mix(dst[2], src[2]),
                    255,
                ];
            }
        }
    }
}

/// Box-filters `n × n` samples into each pixel of `dst` (colour), and takes depth, part
/// id and phantom from the sample nearest each pixel's centre.
pub(crate) fn downsample(src: &Frame, n: u32, dst: &mut Frame) {
    let n = n as usize;
    let (sw, w) = (src.width as usize, dst.width as usize);
    let div = (n * n) as u32;
    dst.color
        .par_chunks_mut(w)
        .zip(dst.depth.par_chunks_mut(w))
        .zip(dst.ids.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, ((color, depth), ids))| {
            for x in 0..w {
                let mut sum = [0u32; 3];
                for sy in 0..n {
                    let row = &src.color[(y * n + sy) * sw + x * n..][..n];
                    for s in row {
                        sum[0] += s[0] as u32;
                        sum[1] += s[1] as u32;
                        sum[2] += s[2] as u32;
                    }
                }
                let avg = |s: u32| ((s + div / 2) / div) as u8;
                color[x] = [avg(sum[0]), avg(sum[1]), avg(sum[2]), 255];
                let centre = (y * n + n / 2) * sw + x * n + n / 2;
                depth[x] = src.depth[centre];
                ids[x] = src.ids[centre];
            }
        });
    if !dst.phantoms.is_empty() {
        dst.phantoms
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, p) in row.iter_mut().enumerate() {
                    *p = src.phantoms[(y * n + n / 2) * sw + x * n + n / 2];
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::NO_PART;

    fn frame(w: u32, h: u32) -> Frame {
        let n = (w * h) as usize;
        Frame {
            width: w,
            height: h,
            color: vec![[0, 0, 0, 255]; n],
            depth: vec![1.0; n],
            ids: vec![NO_PART; n],
            phantoms: Vec::new(),
        }
    }

    #[test]
    fn dilation_reaches_r_either_side() {
        let on = [false, false, false, true, false, false, false, false];
        let mut out = [false; 8];
        dilate_line(8, 2, |i| on[i], |i, v| out[i] = v);
        assert_eq!(out, [false, true, true, true, true, true, false, false]);
    }

    #[test]
    fn outline_rings_the_selected_part_only() {
        let mut f = frame(9, 9);
        for y in 3..6 {
            for x in 3..6 {
                f.ids[y * 9 + x] = 4;
            }
        }
        f.ids[0] = 5;
        outline(&mut f, 4, 1);
        let painted = |x: usize, y: usize| f.color[y * 9 + x] == OUTLINE_COLOR;
        // The ring of width 1 around the 3×3 block: 5×5 minus 3×3 = 16 samples.
        let count = (0..81).filter(|&i| f.color[i] == OUTLINE_COLOR).count();
        assert_eq!(count, 16);
        assert!(painted(2, 2) && painted(6, 4) && !painted(4, 4) && !painted(1, 1));
    }

    #[test]
    fn box_filter_rounds_the_mean_and_picks_the_centre_sample() {
        let mut src = frame(4, 2);
        src.color[0] = [255, 0, 10, 255];
        src.color[1] = [255, 0, 11, 255];
        src.ids[5] = 9; // sample (1, 1): the centre sample of pixel (0, 0)
        let mut dst = frame(2, 1);
        downsample(&src, 2, &mut dst);
        assert_eq!(dst.color[0], [128, 0, 5, 255]); // 510/4 = 127.5 → 128; 21/4 → 5
        assert_eq!(dst.ids, vec![9, NO_PART]);
    }
}
