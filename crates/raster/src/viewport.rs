//! Clip space to the frame's sample grid: the guard band and clip codes, the
//! perspective divide and viewport transform, and fixed-point sample coordinates.
//!
//! Vertices are snapped to 1/256 of a sample (8 sub-sample bits, as Direct3D and
//! llvmpipe do), so that triangle setup (`setup`) can decide coverage exactly in integers.

use crate::frame::MAX_SAMPLES_PER_SIDE;
use konstrukt_math::glam::{Vec3, Vec4};

/// Sub-sample bits of the fixed-point coordinates.
pub(crate) const SUB_BITS: u32 = 8;
/// One sample in fixed-point units.
pub(crate) const SUB: i64 = 1 << SUB_BITS;
/// Half a sample in fixed-point units: the offset of a sample's centre.
pub(crate) const HALF: i64 = SUB / 2;

/// How far outside the frame, in samples, triangles are left unclipped (the guard
/// band). With at most [`MAX_SAMPLES_PER_SIDE`] samples on a side every coordinate
/// stays below 2^16 samples, i.e. 2^24 fixed-point units: exact in `f32`, and edge
/// functions fit `i64` with room to spare.
pub(crate) const GUARD_BAND: f32 = 16384.0;

const _: () = assert!(MAX_SAMPLES_PER_SIDE as f32 + GUARD_BAND < 65536.0);

/// The number of attributes carried to each sample: red, green, blue, u, v.
pub(crate) const ATTRS: usize = 5;

/// A vertex after projection: fixed-point sample position, window depth, `1/w`, and
/// the attributes multiplied by `1/w`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct ScreenVertex {
    /// x in 1/256 sample units from the frame's left edge.
    pub x: i32,
    /// y in 1/256 sample units from the frame's top edge.
    pub y: i32,
    /// Window depth, `0..=1`.
    pub z: f32,
    /// `1/w` of the clip-space position.
    pub q: f32,
    /// Attributes times `q`.
    pub aq: [f32; ATTRS],
}

/// Clip space to samples for one frame size, and the guard-band planes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Viewport {
    /// Samples across.
    pub width: u32,
    /// Samples down.
    pub height: u32,
    half_w: f32,
    half_h: f32,
    /// Guard-band limit of `|x/w|`.
    pub gx: f32,
    /// Guard-band limit of `|y/w|`.
    pub gy: f32,
}

/// Outcode bits: which clip planes a clip-space point is outside of.
pub(crate) mod plane {
    /// x < −gx·w
    pub const LEFT: u8 = 1;
    /// x > gx·w
    pub const RIGHT: u8 = 2;
    /// y < −gy·w
    pub const BOTTOM: u8 = 4;
    /// y > gy·w
    pub const TOP: u8 = 8;
    /// z < −w (in front of the near plane)
    pub const NEAR: u8 = 16;
    /// z > w (beyond the far plane)
    pub const FAR: u8 = 32;
}

impl Viewport {
    /// The viewport of a `width × height` sample grid.
    pub fn new(width: u32, height: u32) -> Self {
        let (w, h) = (width as f32, height as f32);
        Self {
            width,
            height,
            half_w: 0.5 * w,
            half_h: 0.5 * h,
            gx: 1.0 + 2.0 * GUARD_BAND / w,
            gy: 1.0 + 2.0 * GUARD_BAND / h,
        }
    }

    /// The planes `c` is outside of. Written with negated comparisons so that a NaN
    /// coordinate is outside every plane.
    #[inline]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // reason: NaN must count as outside
    pub fn outcode(&self, c: Vec4) -> u8 {
        let (gxw, gyw) = (self.gx * c.w, self.gy * c.w);
        let mut code = 0;
        code |= (!(c.x >= -gxw)) as u8 * plane::LEFT;
        code |= (!(c.x <= gxw)) as u8 * plane::RIGHT;
        code |= (!(c.y >= -gyw)) as u8 * plane::BOTTOM;
        code |= (!(c.y <= gyw)) as u8 * plane::TOP;
        code |= (!(c.z >= -c.w)) as u8 * plane::NEAR;
        code |= (!(c.z <= c.w)) as u8 * plane::FAR;
        code
    }

    /// Perspective divide and viewport transform of a point inside every plane.
    #[inline]
    pub fn project(&self, c: Vec4, attrs: &[f32; ATTRS]) -> ScreenVertex {
        debug_assert!(c.w > 0.0, "only points inside the near plane are projected");
        let q = 1.0 / c.w;
        let sx = (c.x * q + 1.0) * self.half_w;
        let sy = (1.0 - c.y * q) * self.half_h;
        ScreenVertex {
            x: to_fixed(sx),
            y: to_fixed(sy),
            z: c.z * q * 0.5 + 0.5,
            q,
            aq: attrs.map(|a| a * q),
        }
    }
}

impl Viewport {
    /// Perspective divide and viewport transform of a point inside every plane, in
    /// (unsnapped) sample units: x, y and window depth.
    #[inline]
    pub fn project_unsnapped(&self, c: Vec4) -> Vec3 {
        debug_assert!(c.w > 0.0, "only points inside the near plane are projected");
        let q = 1.0 / c.w;
        Vec3::new(
            (c.x * q + 1.0) * self.half_w,
            (1.0 - c.y * q) * self.half_h,
            c.z * q * 0.5 + 0.5,
        )
    }
}

impl Viewport {
    /// [`Self::project_unsnapped`] of four points given by their coordinates `x`, `y`,
    /// `z`, `w` (one point per lane): the same operations lane by lane, so the same
    /// values to the bit.
    #[inline]
    pub fn project_unsnapped4(&self, x: Vec4, y: Vec4, z: Vec4, w: Vec4) -> [Vec4; 3] {
        let q = Vec4::ONE / w;
        [
            (x * q + Vec4::ONE) * self.half_w,
            (Vec4::ONE - y * q) * self.half_h,
            z * q * 0.5 + Vec4::splat(0.5),
        ]
    }
}

/// Rounds a sample coordinate to the nearest 1/256 (halves up). Branch-free and without
/// `f32::round`, which is a library call on baseline x86-64.
#[inline]
pub(crate) fn to_fixed(v: f32) -> i32 {
    let s = v * SUB as f32 + 0.5;
    let t = s as i32;
    t - ((t as f32) > s) as i32
}

/// `v.ceil() as i32`, without `f32::ceil` (a library call on baseline x86-64): the
/// same value for every `v`, NaN and infinities included.
#[inline]
pub(crate) fn ceil_i32(v: f32) -> i32 {
    let t = v as i32;
    t.saturating_add(((t as f32) < v) as i32)
}

/// `v.floor() as i32`, without `f32::floor`: the same value for every `v`.
#[inline]
pub(crate) fn floor_i32(v: f32) -> i32 {
    let t = v as i32;
    t.saturating_sub(((t as f32) > v) as i32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_ceil_and_floor_are_the_librarys() {
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.5e9,
            -2.5e9,
            2_147_483_648.0,
            -2_147_483_648.0,
            16_777_217.0,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::EPSILON,
            -f32::EPSILON,
        ];
        let mut bits = crate::xorshift32(0x1234_5678);
        for _ in 0..100_000 {
            let seed = bits();
            // Random bit patterns, and values near small integers.
            values.push(f32::from_bits(seed));
            values.push((seed % 20_000) as f32 / 64.0 - 150.0);
        }
        for v in values {
            assert_eq!(ceil_i32(v), v.ceil() as i32, "ceil {v:e}");
            assert_eq!(floor_i32(v), v.floor() as i32, "floor {v:e}");
        }
    }

    #[test]
    fn fixed_point_rounds_to_nearest() {
        assert_eq!(to_fixed(1.0), 256);
        assert_eq!(to_fixed(-1.0), -256);
        assert_eq!(to_fixed(0.5 / 256.0), 1);
        assert_eq!(to_fixed(-0.4 / 256.0), 0);
        assert_eq!(to_fixed(-0.6 / 256.0), -1);
        assert_eq!(to_fixed(-3.75), -960);
    }

    #[test]
    fn outcodes_and_projection() {
        let vp = Viewport::new(100, 50);
        assert_eq!(vp.outcode(Vec4::new(0.0, 0.0, 0.0, 1.0)), 0);
        assert_eq!(vp.outcode(Vec4::new(0.0, 0.0, -2.0, 1.0)), plane::NEAR);
        assert_eq!(vp.outcode(Vec4::new(0.0, 0.0, 2.0, 1.0)), plane::FAR);
        assert_eq!(vp.outcode(Vec4::new(1e9, 0.0, 0.0, 1.0)), plane::RIGHT);
        assert_eq!(
            vp.outcode(Vec4::new(f32::NAN, 0.0, 0.0, 1.0)),
            plane::LEFT | plane::RIGHT
        );
        let p = vp.project(Vec4::new(-2.0, 2.0, 0.0, 2.0), &[2.0; ATTRS]);
        // (-1, 1) in NDC is the top-left corner.
        assert_eq!((p.x, p.y), (0, 0));
        assert_eq!((p.z, p.q, p.aq[0]), (0.5, 0.5, 1.0));
    }
}
