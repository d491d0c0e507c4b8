//! Edge lines: every mesh's type-2 lines and the type-5 lines that are a silhouette
//! from the camera, set up once a frame (clipped, projected, binned into bands) and
//! drawn into each band after the opaque parts and before the phantoms: depth-tested,
//! unlit, one output pixel wide.
//!
//! A line is drawn the way OpenGL draws an aliased wide line: along its major axis,
//! every sample column (or row) whose centre lies in the half-open span between its
//! ends gets a run of [`line_width`] samples across, centred on the line. Which samples
//! a line covers and their depths are computed from the line alone, the same way in
//! every band, so a line split over bands draws exactly the samples it would draw
//! whole, and the picture does not depend on the number of threads.
//!
//! Lines lie on their mesh's faces, so a face would hide half of each of its lines by
//! depth rounding and, where the face is seen at a grazing angle, by its depth slope
//! across the line's width. As LeoCAD does with `glPolygonOffset`, the faces of a mesh
//! with lines are pushed back by their steepest depth slope times half the line's width
//! plus one sample (`Item::depth_offset`), and each line moves [`LINE_DEPTH_BIAS`]
//! towards the viewer; an edge hidden behind other faces stays hidden.

use crate::clip::clip_line;
use crate::fill::{Band, quantize};
use crate::frame::RenderSettings;
use crate::items::{Item, for_items};
use crate::viewport::{Viewport, ceil_i32, floor_i32};
use konstrukt_math::glam::Vec3;
use konstrukt_mesh::Paint as MeshPaint;

/// Lines per job of the line stage.
pub(crate) const LINE_CHUNK: usize = 2048;

/// How far a line moves towards the viewer, in window depth, before its depth test:
/// some 16 units in the last place of depths near 1, more than the rounding of a face's
/// interpolated depth, far less than the depth between two parts.
pub(crate) const LINE_DEPTH_BIAS: f32 = 1.0e-6;

/// A line's width in samples: one output pixel.
pub(crate) fn line_width(settings: &RenderSettings) -> u32 {
    settings.line_width()
}

/// A line after setup: its ends in sample units with their window depths, its colour
/// and its part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ScreenLine {
    /// One end: x and y in samples, window depth.
    pub a: Vec3,
    /// The other end.
    pub b: Vec3,
    /// RGBA8.
    pub color: [u8; 4],
    /// The part it belongs to (written to the id buffer).
    pub id: u32,
}

impl ScreenLine {
    /// The line `ends` (in the mesh's frame) of `item` in `color`, clipped; `None` if
    /// none of it is in the frustum.
    #[inline]
    fn new(item: &Item<'_>, ends: [Vec3; 2], color: [u8; 4], vp: &Viewport) -> Option<Self> {
        let (p, q) = clip_line(item.to_clip(ends[0]), item.to_clip(ends[1]), vp)?;
        Some(Self {
            a: vp.project_unsnapped(p),
            b: vp.project_unsnapped(q),
            color,
            id: item.id,
        })
    }

    /// The sample rows the line covers when `width` samples wide, in a frame of
    /// `vp`'s size; `None` if it covers no sample. A line with no sample centre in the
    /// span between its ends along its major axis (a line shorter than a sample, seen
    /// end-on) covers none, in any band: it is not set up (see [`draw_line`]). A
    /// y-major line covers the rows of that span exactly; an x-major one may reach
    /// half its width and a sample past its ends.
    fn rows(&self, width: u32, vp: &Viewport) -> Option<[usize; 2]> {
        let (w, h) = (vp.width as f32, vp.height as f32);
        let d = self.b - self.a;
        let (lo, hi) = (self.a.min(self.b), self.a.max(self.b));
        if d.x.abs() >= d.y.abs() {
            if d.x == 0.0 {
                return None;
            }
            let [c0, c1] = centres(lo.x, hi.x);
            if c0.max(0) > c1.min(vp.width as i32 - 1) {
                return None;
            }
        } else {
            let [r0, r1] = centres(lo.y, hi.y);
            let (r0, r1) = (r0.max(0), r1.min(vp.height as i32 - 1));
            if r0 > r1 {
                return None;
            }
            // Each row of the span gets a run of columns; none if all are off the frame.
            let reach = width as f32 * 0.5 + 1.0;
            if hi.x + reach < 0.0 || lo.x - reach >= w {
                return None;
            }
            return Some([r0 as usize, r1 as usize]);
        }
        let reach = width as f32 * 0.5 + 1.0;
        let lo = lo - Vec3::splat(reach);
        let hi = hi + Vec3::splat(reach);
        if hi.x < 0.0 || hi.y < 0.0 || lo.x >= w || lo.y >= h {
            return None;
        }
        Some([lo.y.max(0.0) as usize, (hi.y.min(h - 1.0)) as usize])
    }
}

/// The first and last sample (column or row) whose centre lies in the half-open span
/// `[lo, hi)`, unclamped (the first is past the last if there is none).
#[inline]
fn centres(lo: f32, hi: f32) -> [i32; 2] {
    [ceil_i32(lo - 0.5), ceil_i32(hi - 0.5) - 1]
}

/// The lines one chunk set up, and per band the indices of those that reach it, in
/// the chunk's order.
#[derive(Default)]
pub(crate) struct LineBins {
    /// Per band, indices into `lines`.
    pub bands: Vec<Vec<u32>>,
    /// The chunk's lines that are drawn.
    pub lines: Vec<ScreenLine>,
}

/// Sets up the frame's lines `start..end` (each item's edges, then its conditional
/// edges that are a silhouette from the eye) and bins them into bands of `band_rows`
/// sample rows.
#[allow(clippy::too_many_arguments)] // reason: one stage's inputs, called from one place
pub(crate) fn bin_lines(
    bins: &mut LineBins,
    nbands: usize,
    band_rows: usize,
    items: &[Item<'_>],
    start: usize,
    end: usize,
    vp: &Viewport,
    width: u32,
) {
    bins.bands.resize_with(nbands, Vec::new);
    bins.bands.truncate(nbands);
    for b in &mut bins.bands {
        b.clear();
    }
    bins.lines.clear();
    for_items(items, start, end, Item::line_span, |item, lo, hi| {
        let mesh = item.mesh;
        let plain = mesh.edges.len();
        // The item's own colours, quantized once; a fixed colour per line.
        let rgba = |paint: MeshPaint| {
            let [r, g, b] = item.paint_rgb(paint).to_array().map(quantize);
            [r, g, b, 255]
        };
        let (main, edge) = (rgba(MeshPaint::Inherit), rgba(MeshPaint::InheritEdge));
        let color = |paint: MeshPaint| match paint {
            MeshPaint::Inherit => main,
            MeshPaint::InheritEdge => edge,
            fixed => rgba(fixed),
        };
        for k in item.line_base + lo..item.line_base + hi {
            let (ends, paint) = match mesh.edges.get(k) {
                Some(e) => (e.ends, e.paint),
                None => {
                    let c = &mesh.conditional_edges[k - plain];
                    if !c.is_visible_from(item.eye) {
                        continue;
                    }
                    (c.ends, c.paint)
                }
            };
            let Some(line) = ScreenLine::new(item, ends, color(paint), vp) else {
                continue;
            };
            let Some([r0, r1]) = line.rows(width, vp) else {
                continue;
            };
            let index = bins.lines.len() as u32;
            bins.lines.push(line);
            for band in &mut bins.bands[r0 / band_rows..=r1 / band_rows] {
                band.push(index);
            }
        }
    });
}

/// Draws `line`, `width` samples wide, into the samples of `band` (see the module
/// docs): depth-tested with [`LINE_DEPTH_BIAS`], writing colour, depth and part id.
pub(crate) fn draw_line(band: &mut Band<'_>, line: &ScreenLine, width: u32) {
    let (a, b) = (line.a, line.b);
    let d = b - a;
    let half = width as f32 * 0.5;
    let (top, bottom) = (band.y0 as i32, (band.y0 + band.rows) as i32 - 1);
    let last_col = band.width as i32 - 1;
    let thick = width as i32;
    let mut put = |c: i32, r: i32, z: f32| {
        let i = (r - top) as usize * band.width + c as usize;
        let z = z - LINE_DEPTH_BIAS;
        if z < band.depth[i] {
            band.depth[i] = z;
            band.color[i] = line.color;
            band.ids[i] = line.id;
        }
    };
    if d.x.abs() >= d.y.abs() {
        // x-major: columns with centres in [min x, max x), a run of rows in each.
        if d.x == 0.0 {
            return; // seen end-on
        }
        let inv = 1.0 / d.x;
        let [c0, c1] = centres(a.x.min(b.x), a.x.max(b.x));
        let (mut c0, mut c1) = (c0.max(0), c1.min(last_col));
        // Only the columns whose run can reach the band's rows; a column more on
        // either side covers the rounding. The test per sample below decides.
        let slope = d.y * inv;
        let (ylo, yhi) = (top as f32 - half - 0.5, bottom as f32 + half + 1.5);
        if slope == 0.0 {
            if a.y < ylo || a.y > yhi {
                return;
            }
        } else {
            let xa = a.x + (ylo - a.y) / slope;
            let xb = a.x + (yhi - a.y) / slope;
            c0 = c0.max(floor_i32(xa.min(xb)) - 1);
            c1 = c1.min(ceil_i32(xa.max(xb)) + 1);
        }
        for c in c0..=c1 {
            let t = (c as f32 + 0.5 - a.x) * inv;
            let y = a.y + t * d.y;
            let z = a.z + t * d.z;
            let r0 = ceil_i32(y - half - 0.5);
            for r in r0.max(top)..=(r0 + thick - 1).min(bottom) {
                put(c, r, z);
            }
        }
    } else {
        // y-major: rows with centres in [min y, max y), a run of columns in each.
        let inv = 1.0 / d.y;
        let [r0, r1] = centres(a.y.min(b.y), a.y.max(b.y));
        let (r0, r1) = (r0.max(top), r1.min(bottom));
        for r in r0..=r1 {
            let t = (r as f32 + 0.5 - a.y) * inv;
            let x = a.x + t * d.x;
            let z = a.z + t * d.z;
            let c0 = ceil_i32(x - half - 0.5);
            for c in c0.max(0)..=(c0 + thick - 1).min(last_col) {
                put(c, r, z);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::NO_PART;

    /// A `w × h` sample buffer cut into bands of `rows`, every line drawn into each
    /// band; returns the colour buffer's red channel (255 where drawn) and depth.
    fn draw_banded(w: usize, h: usize, rows: usize, lines: &[ScreenLine], width: u32) -> Vec<u8> {
        let mut color = vec![[0u8; 4]; w * h];
        let mut depth = vec![1.0f32; w * h];
        let mut ids = vec![NO_PART; w * h];
        let (mut cs, mut ds, mut is) = (&mut color[..], &mut depth[..], &mut ids[..]);
        for y0 in (0..h).step_by(rows) {
            let n = rows.min(h - y0) * w;
            let (c, rest_c) = std::mem::take(&mut cs).split_at_mut(n);
            let (d, rest_d) = std::mem::take(&mut ds).split_at_mut(n);
            let (i, rest_i) = std::mem::take(&mut is).split_at_mut(n);
            (cs, ds, is) = (rest_c, rest_d, rest_i);
            let mut band = Band {
                width: w,
                y0,
                rows: rows.min(h - y0),
                color: c,
                depth: d,
                ids: i,
                tdepth: &mut [],
                pdepth: &mut [],
                pids: &mut [],
            };
            for l in lines {
                draw_line(&mut band, l, width);
            }
        }
        color.iter().map(|c| c[0]).collect()
    }

    fn line(a: [f32; 2], b: [f32; 2]) -> ScreenLine {
        ScreenLine {
            a: Vec3::new(a[0], a[1], 0.5),
            b: Vec3::new(b[0], b[1], 0.5),
            color: [255, 0, 0, 255],
            id: 1,
        }
    }

    #[test]
    fn a_horizontal_line_covers_its_columns_and_width_rows() {
        // From x 2.0 to 9.0 at y 5.0: columns whose centres are in [2, 9) are 2..=8.
        for width in [1, 2, 4] {
            let got = draw_banded(12, 12, 12, &[line([2.0, 5.2], [9.0, 5.2])], width);
            for r in 0..12 {
                for c in 0..12 {
                    // Rows whose centres are within half the width of y = 5.2.
                    let dy = r as f32 + 0.5 - 5.2;
                    let want = (2..=8).contains(&c)
                        && dy >= -(width as f32) / 2.0
                        && dy < width as f32 / 2.0;
                    assert_eq!(got[r * 12 + c] == 255, want, "({c}, {r}) width {width}");
                }
            }
            let drawn = got.iter().filter(|&&v| v == 255).count();
            assert_eq!(drawn, 7 * width as usize);
        }
    }

    #[test]
    fn bands_draw_the_same_samples_as_one_buffer() {
        // The oracle: every line drawn whole into one band must cover what the same
        // lines cover when drawn band by band (bands of 1, 3, 16 and 32 rows).
        let mut seed = 0x9e37_79b9u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed % 4000) as f32 / 100.0 - 4.0
        };
        let lines: Vec<ScreenLine> = (0..60)
            .map(|_| line([next(), next()], [next(), next()]))
            .collect();
        for width in [1, 2, 4] {
            let whole = draw_banded(32, 32, 32, &lines, width);
            assert!(whole.iter().filter(|&&v| v == 255).count() > 200);
            for rows in [1, 3, 16, 32] {
                assert!(
                    draw_banded(32, 32, rows, &lines, width) == whole,
                    "bands of {rows}, width {width}"
                );
            }
        }
    }

    #[test]
    fn a_line_draws_only_in_the_rows_it_is_binned_to() {
        // The oracle: each line drawn alone into the whole buffer covers only rows
        // inside `rows`, and nothing where `rows` is `None` (most lines shorter than a
        // sample, some long ones off the frame).
        let mut seed = 0x2545_f491u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        let (w, h) = (24usize, 20usize);
        let vp = Viewport::new(w as u32, h as u32);
        let (mut none, mut some) = (0, 0);
        for k in 0..4000 {
            let mut coord = |span: f32| (next() % 10_000) as f32 / 10_000.0 * span;
            let a = [coord(32.0) - 4.0, coord(28.0) - 4.0];
            let reach = if k % 2 == 0 { 1.5 } else { 30.0 };
            let b = [
                a[0] + coord(2.0 * reach) - reach,
                a[1] + coord(2.0 * reach) - reach,
            ];
            let l = line(a, b);
            for width in [1, 2, 4] {
                let got = draw_banded(w, h, h, &[l], width);
                let drawn: Vec<usize> = (0..h)
                    .filter(|&r| got[r * w..(r + 1) * w].contains(&255))
                    .collect();
                match l.rows(width, &vp) {
                    None => {
                        none += 1;
                        assert!(drawn.is_empty(), "{l:?} width {width}: {drawn:?}");
                    }
                    Some([r0, r1]) => {
                        some += 1;
                        assert!(r0 <= r1 && r1 < h, "{l:?}");
                        assert!(
                            drawn.iter().all(|r| (r0..=r1).contains(r)),
                            "{l:?} width {width}: {drawn:?} outside {r0}..={r1}"
                        );
                    }
                }
            }
        }
        assert!(none > 1000 && some > 1000, "{none} {some}");
    }

    #[test]
    fn lines_are_depth_tested_and_one_seen_end_on_draws_nothing() {
        let (w, h) = (8usize, 4usize);
        let mut color = vec![[0u8; 4]; w * h];
        let mut depth = vec![0.3f32; w * h];
        depth[..w].fill(1.0); // row 0 empty, the rest behind a face at 0.3
        let mut ids = vec![NO_PART; w * h];
        let mut band = Band {
            width: w,
            y0: 0,
            rows: h,
            color: &mut color,
            depth: &mut depth,
            ids: &mut ids,
            tdepth: &mut [],
            pdepth: &mut [],
            pids: &mut [],
        };
        // A vertical line at depth 0.5 down column 3: only row 0 shows it.
        draw_line(&mut band, &line([3.5, 0.0], [3.5, 4.0]), 1);
        let point = ScreenLine {
            a: Vec3::new(6.5, 1.5, 0.1),
            b: Vec3::new(6.5, 1.5, 0.2),
            ..line([0.0; 2], [0.0; 2])
        };
        draw_line(&mut band, &point, 1);
        let drawn: Vec<usize> = (0..w * h).filter(|&i| color[i][0] == 255).collect();
        assert_eq!(drawn, vec![3]);
        assert_eq!(ids[3], 1);
        assert!((depth[3] - (0.5 - LINE_DEPTH_BIAS)).abs() < 1e-7);
    }
}
