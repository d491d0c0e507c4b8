//! Triangles precomputed for intersection, stored in BVH order.

use konstrukt_math::glam::{Vec2, Vec3, Vec3A};
use obvhs::ray::Ray;

/// How far outside its edges, in barycentric units, a triangle still counts as hit.
pub const EDGE_TOLERANCE: f32 = 1e-6;

/// One triangle laid out for the Möller–Trumbore test (the layout of madmann91's `bvh`
/// and obvhs's `RtTriangle`): `e1 = v0 − v1`, `e2 = v2 − v0`, `ng = e1 × e2`, which
/// saves a negation per test. 64 bytes, four 16-byte lanes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct RtTri {
    /// The first corner.
    pub v0: Vec3A,
    /// `v0 − v1`.
    pub e1: Vec3A,
    /// `v2 − v0`.
    pub e2: Vec3A,
    /// `e1 × e2`: the geometric normal of the winding `v0, v1, v2`, scaled by twice the
    /// area and pointing *against* the counter-clockwise normal.
    pub ng: Vec3A,
}

impl RtTri {
    /// Precomputes a triangle from its corners.
    #[inline]
    pub fn new(v0: Vec3, v1: Vec3, v2: Vec3) -> Self {
        let (v0, v1, v2) = (Vec3A::from(v0), Vec3A::from(v1), Vec3A::from(v2));
        let e1 = v0 - v1;
        let e2 = v2 - v0;
        Self {
            v0,
            e1,
            e2,
            ng: e1.cross(e2),
        }
    }

    /// The distance along `ray` to the triangle (two-sided) within `[tmin, tmax]`, or
    /// infinity for a miss. `ray.direction` need not be unit length; `t` is in its units.
    #[inline(always)]
    pub fn intersect(&self, ray: &Ray) -> f32 {
        let c = self.v0 - ray.origin;
        let r = ray.direction.cross(c);
        let inv_det = 1.0 / self.ng.dot(ray.direction);
        let u = r.dot(self.e2) * inv_det;
        let v = r.dot(self.e1) * inv_det;
        let w = 1.0 - u - v;
        // Each triangle is widened by `EDGE_TOLERANCE` of its size, so that a ray
        // through a shared edge or vertex (the centre ray of a standard sphere passes
        // within rounding of one) hits a triangle instead of slipping between both,
        // as it can in obvhs's and Embree's sign-bit tests. A degenerate triangle gives
        // NaN, which fails the comparisons.
        let inside = u >= -EDGE_TOLERANCE && v >= -EDGE_TOLERANCE && w >= -EDGE_TOLERANCE;
        if inside {
            let t = self.ng.dot(c) * inv_det;
            if t >= ray.tmin && t <= ray.tmax {
                return t;
            }
        }
        f32::INFINITY
    }

    /// The barycentric weights `(u, v)` of `v1` and `v2` where `ray` meets the
    /// triangle's plane (`v0` has `1 − u − v`). Unscaled: the same numbers the
    /// intersection test compares, so a hit has `u, v ≥ 0` and `u + v ≤ 1` (to within
    /// [`EDGE_TOLERANCE`]).
    #[inline]
    pub fn barycentrics(&self, ray: &Ray) -> Vec2 {
        let c = self.v0 - ray.origin;
        let r = ray.direction.cross(c);
        let inv_det = 1.0 / self.ng.dot(ray.direction);
        Vec2::new(r.dot(self.e2) * inv_det, r.dot(self.e1) * inv_det)
    }

    /// The corners `v0, v1, v2`.
    #[inline]
    pub fn corners(&self) -> [Vec3A; 3] {
        [self.v0, self.v0 - self.e1, self.v0 + self.e2]
    }

    /// The unit normal of the counter-clockwise winding `v0, v1, v2` (zero when
    /// degenerate).
    #[inline]
    pub fn unit_normal(&self) -> Vec3A {
        -self.ng.normalize_or_zero()
    }

    /// The box around the triangle, as obvhs wants it.
    pub fn aabb(&self) -> obvhs::aabb::Aabb {
        obvhs::aabb::Aabb::from_points(&self.corners())
    }
}

impl obvhs::Boundable for RtTri {
    fn aabb(&self) -> obvhs::aabb::Aabb {
        RtTri::aabb(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_math::Ray as MRay;

    fn ray(o: Vec3, d: Vec3) -> Ray {
        Ray::new(o.into(), d.into(), 0.0, f32::INFINITY)
    }

    #[test]
    fn agrees_with_the_reference_moller_trumbore() {
        let (a, b, c) = (
            Vec3::new(-1.0, -0.5, 0.2),
            Vec3::new(1.2, -0.4, -0.1),
            Vec3::new(0.1, 1.1, 0.3),
        );
        let tri = RtTri::new(a, b, c);
        let mut hits = 0;
        for i in 0..400 {
            let x = (i % 20) as f32 / 10.0 - 1.0;
            let y = (i / 20) as f32 / 10.0 - 1.0;
            let o = Vec3::new(x, y, 3.0);
            let d = Vec3::new(0.05, -0.02, -1.0).normalize();
            let want = konstrukt_math::ray_triangle(&MRay::new(o, d), a, b, c);
            let t = tri.intersect(&ray(o, d));
            match want {
                Some(h) => {
                    hits += 1;
                    assert!((t - h.t).abs() < 1e-5, "{t} vs {}", h.t);
                    let uv = tri.barycentrics(&ray(o, d));
                    assert!((uv.x - h.u).abs() < 1e-5 && (uv.y - h.v).abs() < 1e-5);
                    let p = a * (1.0 - uv.x - uv.y) + b * uv.x + c * uv.y;
                    assert!((p - (o + d * t)).length() < 1e-5);
                }
                None => assert_eq!(t, f32::INFINITY),
            }
        }
        assert!(hits > 50, "the grid straddles the triangle");
    }

    #[test]
    fn range_and_degenerate() {
        let tri = RtTri::new(Vec3::ZERO, Vec3::X, Vec3::Y);
        let mut r = ray(Vec3::new(0.2, 0.2, 2.0), Vec3::NEG_Z);
        assert_eq!(tri.intersect(&r), 2.0);
        r.tmax = 1.5;
        assert_eq!(tri.intersect(&r), f32::INFINITY);
        assert!((tri.unit_normal() - Vec3A::Z).length() < 1e-6);
        let flat = RtTri::new(Vec3::ZERO, Vec3::X, Vec3::X * 2.0);
        assert_eq!(
            flat.intersect(&ray(Vec3::new(0.5, 0.0, 1.0), Vec3::NEG_Z)),
            f32::INFINITY
        );
    }
}
