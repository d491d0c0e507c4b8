//! Clipping of triangles (Sutherland–Hodgman) and lines (Liang–Barsky) in homogeneous
//! clip space.
//!
//! Only triangles that cross the near or far plane or leave the guard band come here;
//! everything else is projected directly. Clipping happens before the perspective
//! divide, so a triangle that reaches behind the eye is cut at the near plane instead
//! of wrapping around through infinity, and attributes are interpolated linearly in
//! clip space, which is what perspective-correct interpolation expects.

use crate::viewport::{ATTRS, Viewport, plane};
use konstrukt_math::glam::Vec4;

/// A vertex in clip space with its attributes (not divided by `w`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct ClipVertex {
    /// Clip-space position.
    pub pos: Vec4,
    /// Red, green, blue, u, v.
    pub attrs: [f32; ATTRS],
}

/// At most 3 corners plus one per plane.
pub(crate) const MAX_CORNERS: usize = 9;

/// A convex polygon of at most [`MAX_CORNERS`] corners.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Polygon {
    /// The corners; only the first `len` are used.
    pub corners: [ClipVertex; MAX_CORNERS],
    /// How many corners there are.
    pub len: usize,
}

impl Polygon {
    /// The corners in use.
    pub fn corners(&self) -> &[ClipVertex] {
        &self.corners[..self.len]
    }
}

/// Signed distance of `p` to a clip plane, positive inside.
#[inline]
fn distance(vp: &Viewport, bit: u8, p: Vec4) -> f32 {
    match bit {
        plane::LEFT => p.x + vp.gx * p.w,
        plane::RIGHT => vp.gx * p.w - p.x,
        plane::BOTTOM => p.y + vp.gy * p.w,
        plane::TOP => vp.gy * p.w - p.y,
        plane::NEAR => p.z + p.w,
        _ => p.w - p.z,
    }
}

/// Clips `tri` against the planes in `planes` (outcode bits), near plane first. The
/// result may be empty. A triangle with a non-finite coordinate is dropped whole.
pub(crate) fn clip_triangle(tri: [ClipVertex; 3], planes: u8, vp: &Viewport) -> Polygon {
    let mut poly = Polygon {
        corners: [ClipVertex::default(); MAX_CORNERS],
        len: 0,
    };
    if !tri.iter().all(|v| v.pos.is_finite()) {
        return poly;
    }
    poly.corners[..3].copy_from_slice(&tri);
    poly.len = 3;
    for bit in [
        plane::NEAR,
        plane::FAR,
        plane::LEFT,
        plane::RIGHT,
        plane::BOTTOM,
        plane::TOP,
    ] {
        if planes & bit != 0 {
            poly = clip_against(&poly, bit, vp);
            if poly.len < 3 {
                poly.len = 0;
                break;
            }
        }
    }
    poly
}

/// Clips the segment `a`–`b` against every plane (near, far and the guard band), in
/// clip space; `None` if nothing of it is left or a coordinate is not finite. The ends
/// that come back are inside every plane, with `w > 0`.
///
/// A segment wholly inside (most of a frame's lines) takes a fast path: one vector
/// test per end instead of the outcodes and the planes' loop, with the same result.
#[inline]
pub(crate) fn clip_line(a: Vec4, b: Vec4, vp: &Viewport) -> Option<(Vec4, Vec4)> {
    if !(a.is_finite() && b.is_finite()) {
        return None;
    }
    if inside(vp, a) && inside(vp, b) {
        // What the planes' loop leaves, t0 = 0 and t1 = 1, with its arithmetic.
        let d = b - a;
        let (p, q) = (a + d * 0.0, a + d * 1.0);
        return (p.w > 0.0 && q.w > 0.0).then_some((p, q));
    }
    clip_line_planes(a, b, vp)
}

/// Whether `c` is inside every plane: `vp.outcode(c) == 0`, in one vector test
/// (`|x| <= gx·w`, `|y| <= gy·w`, `|z| <= w`, and `|w| <= w`, which those imply; any
/// NaN fails it).
#[inline]
fn inside(vp: &Viewport, c: Vec4) -> bool {
    c.abs().cmple(Vec4::new(vp.gx, vp.gy, 1.0, 1.0) * c.w).all()
}

/// [`clip_line`] of finite ends, by Liang–Barsky against the planes they are outside.
fn clip_line_planes(a: Vec4, b: Vec4, vp: &Viewport) -> Option<(Vec4, Vec4)> {
    let (ca, cb) = (vp.outcode(a), vp.outcode(b));
    if ca & cb != 0 {
        return None;
    }
    let (mut t0, mut t1) = (0.0f32, 1.0f32);
    for bit in [
        plane::NEAR,
        plane::FAR,
        plane::LEFT,
        plane::RIGHT,
        plane::BOTTOM,
        plane::TOP,
    ] {
        if (ca | cb) & bit == 0 {
            continue;
        }
        let (da, db) = (distance(vp, bit, a), distance(vp, bit, b));
        let t = da / (da - db);
        if da < 0.0 {
            t0 = t0.max(t);
        } else if db < 0.0 {
            t1 = t1.min(t);
        }
    }
    if t0 > t1 {
        return None;
    }
    let (p, q) = (a + (b - a) * t0, a + (b - a) * t1);
    (p.w > 0.0 && q.w > 0.0).then_some((p, q))
}

fn clip_against(input: &Polygon, bit: u8, vp: &Viewport) -> Polygon {
    let mut out = Polygon {
        corners: [ClipVertex::default(); MAX_CORNERS],
        len: 0,
    };
    let n = input.len;
    for i in 0..n {
        let a = input.corners[i];
        let b = input.corners[(i + 1) % n];
        let (da, db) = (distance(vp, bit, a.pos), distance(vp, bit, b.pos));
        let (a_in, b_in) = (da >= 0.0, db >= 0.0);
        if a_in {
            out.corners[out.len] = a;
            out.len += 1;
        }
        if a_in != b_in {
            // Always interpolate from the inside corner, so that two triangles sharing
            // this edge (walked in opposite directions) get bit-identical new corners.
            let (p, dp, o, dout) = if a_in { (a, da, b, db) } else { (b, db, a, da) };
            let t = dp / (dp - dout);
            let mut attrs = p.attrs;
            for (x, y) in attrs.iter_mut().zip(o.attrs) {
                *x += (y - *x) * t;
            }
            out.corners[out.len] = ClipVertex {
                pos: p.pos + (o.pos - p.pos) * t,
                attrs,
            };
            out.len += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cv(x: f32, y: f32, z: f32, w: f32) -> ClipVertex {
        ClipVertex {
            pos: Vec4::new(x, y, z, w),
            attrs: [x, y, z, w, 1.0],
        }
    }

    #[test]
    fn a_triangle_through_the_near_plane_becomes_a_quad_on_it() {
        let vp = Viewport::new(64, 64);
        // One corner in front of the near plane (z < -w), two behind it.
        let tri = [
            cv(0.0, 0.0, -3.0, 1.0),
            cv(1.0, 0.0, 0.0, 2.0),
            cv(0.0, 1.0, 0.0, 2.0),
        ];
        let codes: Vec<u8> = tri.iter().map(|v| vp.outcode(v.pos)).collect();
        assert_eq!(codes, vec![plane::NEAR, 0, 0]);
        let p = clip_triangle(tri, plane::NEAR, &vp);
        assert_eq!(p.len, 4);
        for c in p.corners() {
            assert!(c.pos.z + c.pos.w >= -1e-6, "{c:?} inside the near plane");
            // Attributes follow the position linearly.
            assert!((c.attrs[0] - c.pos.x).abs() < 1e-6 && (c.attrs[3] - c.pos.w).abs() < 1e-6);
        }
        // The two cut points lie exactly on the plane.
        let on_plane = p
            .corners()
            .iter()
            .filter(|c| (c.pos.z + c.pos.w).abs() < 1e-6)
            .count();
        assert_eq!(on_plane, 2);
    }

    #[test]
    fn wholly_outside_or_non_finite_gives_nothing() {
        let vp = Viewport::new(64, 64);
        let behind = [
            cv(0.0, 0.0, -3.0, 1.0),
            cv(1.0, 0.0, -3.0, 1.0),
            cv(0.0, 1.0, -3.0, 1.0),
        ];
        assert_eq!(clip_triangle(behind, plane::NEAR, &vp).len, 0);
        let nan = [
            cv(f32::NAN, 0.0, 0.0, 1.0),
            cv(1.0, 0.0, 0.0, 1.0),
            cv(0.0, 1.0, 0.0, 1.0),
        ];
        assert_eq!(clip_triangle(nan, plane::LEFT, &vp).len, 0);
    }

    #[test]
    fn lines_are_cut_at_the_near_plane_and_dropped_when_outside() {
        let vp = Viewport::new(64, 64);
        // From in front of the near plane (z < -w) to well inside the frustum.
        let a = Vec4::new(0.0, 0.0, -3.0, 1.0);
        let b = Vec4::new(0.5, 0.0, 0.0, 2.0);
        let (p, q) = clip_line(a, b, &vp).expect("part of it is inside");
        assert!((p.z + p.w).abs() < 1e-6, "{p} on the near plane");
        assert_eq!(q, b);
        assert_eq!(vp.outcode(p) & !plane::NEAR, 0);
        // Both ends outside the same plane: nothing.
        let far = Vec4::new(0.0, 0.0, 5.0, 1.0);
        assert_eq!(clip_line(far, far + Vec4::X, &vp), None);
        // Outside two different planes, missing the frustum's corner: nothing.
        let left = Vec4::new(-1e6, 0.0, 0.0, 1.0);
        let top = Vec4::new(0.0, 1e6, 0.0, 1.0);
        assert_eq!(vp.outcode(left) & vp.outcode(top), 0);
        assert_eq!(clip_line(left, top, &vp), None);
        assert_eq!(clip_line(Vec4::NAN, b, &vp), None);
        // Inside: unchanged.
        assert_eq!(clip_line(b, b * 2.0, &vp), Some((b, b * 2.0)));
    }

    #[test]
    fn the_fast_path_of_lines_inside_is_the_planes_loop() {
        // The oracle: on random segments (most inside, some across or outside a plane,
        // some with a NaN or a zero w), `clip_line` gives what the general path gives,
        // to the bit, and `inside` agrees with the outcodes.
        let vp = Viewport::new(640, 360);
        let mut bits = crate::xorshift32(0x1357_9bdf);
        let mut next = || {
            let seed = bits();
            (seed % 100_000) as f32 / 100_000.0
        };
        let mut point = |spread: f32| {
            let w = 0.1 + 5.0 * next();
            Vec4::new(
                (next() * 2.0 - 1.0) * spread * w,
                (next() * 2.0 - 1.0) * spread * w,
                (next() * 2.0 - 1.0) * spread * w,
                w,
            )
        };
        let mut fast = 0;
        for k in 0..20_000 {
            let spread = if k % 4 == 0 { 60.0 } else { 1.0 };
            let (mut a, b) = (point(spread), point(spread));
            match k % 97 {
                0 => a.x = f32::NAN,
                1 => a = Vec4::ZERO,
                2 => a.z = -a.w,
                _ => {}
            }
            assert_eq!(inside(&vp, a), vp.outcode(a) == 0, "{a}");
            let want = if a.is_finite() && b.is_finite() {
                clip_line_planes(a, b, &vp)
            } else {
                None
            };
            let got = clip_line(a, b, &vp);
            let bits = |r: Option<(Vec4, Vec4)>| {
                r.map(|(p, q)| {
                    (
                        p.to_array().map(f32::to_bits),
                        q.to_array().map(f32::to_bits),
                    )
                })
            };
            assert_eq!(bits(got), bits(want), "{a} {b}");
            fast += usize::from(inside(&vp, a) && inside(&vp, b));
        }
        assert!(fast > 5_000, "{fast}");
    }

    #[test]
    fn shared_edges_clip_to_the_same_corners() {
        let vp = Viewport::new(64, 64);
        let (a, b) = (cv(0.3, 0.1, -5.0, 1.0), cv(0.7, -0.2, 1.0, 3.0));
        let t1 = clip_triangle([a, b, cv(0.0, 1.0, 0.0, 2.0)], plane::NEAR, &vp);
        let t2 = clip_triangle([b, a, cv(1.0, 1.0, 0.5, 2.0)], plane::NEAR, &vp);
        let cut = |p: &Polygon| {
            p.corners()
                .iter()
                .copied()
                .filter(|c| (c.pos.z + c.pos.w).abs() < 1e-5)
                .map(|c| c.pos)
                .collect::<Vec<_>>()
        };
        let (c1, c2) = (cut(&t1), cut(&t2));
        assert!(c1.iter().any(|p| c2.contains(p)), "{c1:?} vs {c2:?}");
    }
}
