//! Ray–triangle (Möller–Trumbore) and ray–sphere intersection.

use crate::Ray;
use glam::Vec3;

/// Where a ray meets a triangle: distance `t` along the ray and barycentrics `u`, `v`
/// (the hit is `(1−u−v)·v0 + u·v1 + v·v2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleHit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Weight of the second vertex.
    pub u: f32,
    /// Weight of the third vertex.
    pub v: f32,
}

/// Möller–Trumbore ray–triangle intersection, two-sided. Returns the hit with `t > 0`,
/// or `None` for a miss, a ray parallel to the plane, or a degenerate triangle.
#[inline]
pub fn ray_triangle(ray: &Ray, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<TriangleHit> {
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let p = ray.dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < f32::MIN_POSITIVE || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - v0;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = ray.dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0).then_some(TriangleHit { t, u, v })
}

/// The nearest `t > 0` where `ray` meets the sphere, or `None`. From inside the sphere
/// this is the exit point.
#[inline]
pub fn ray_sphere(ray: &Ray, center: Vec3, radius: f32) -> Option<f32> {
    let oc = ray.origin - center;
    let a = ray.dir.length_squared();
    let half_b = oc.dot(ray.dir);
    let c = oc.length_squared() - radius * radius;
    let disc = half_b * half_b - a * c;
    if disc < 0.0 || a == 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    // The numerically stable pair of roots.
    let q = -(half_b + half_b.signum() * sq);
    let (mut t0, mut t1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
    if t0 > t1 {
        std::mem::swap(&mut t0, &mut t1);
    }
    if t0 > 0.0 {
        Some(t0)
    } else if t1 > 0.0 {
        Some(t1)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_hit_by_hand() {
        // Triangle in the z = 0 plane; ray from (0.25, 0.25, 2) straight down -z.
        let r = Ray::new(Vec3::new(0.25, 0.5, 2.0), Vec3::NEG_Z);
        let h = ray_triangle(&r, Vec3::ZERO, Vec3::X, Vec3::Y).expect("hits");
        assert!((h.t - 2.0).abs() < 1e-6);
        assert!((h.u - 0.25).abs() < 1e-6 && (h.v - 0.5).abs() < 1e-6);
        // Two-sided: from below as well.
        let up = Ray::new(Vec3::new(0.25, 0.5, -1.0), Vec3::Z);
        assert!(
            (ray_triangle(&up, Vec3::ZERO, Vec3::X, Vec3::Y)
                .expect("hits")
                .t
                - 1.0)
                .abs()
                < 1e-6
        );
    }

    #[test]
    fn triangle_misses() {
        let tri = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let outside = Ray::new(Vec3::new(0.8, 0.8, 1.0), Vec3::NEG_Z);
        assert!(ray_triangle(&outside, tri.0, tri.1, tri.2).is_none());
        let parallel = Ray::new(Vec3::new(0.1, 0.1, 1.0), Vec3::X);
        assert!(ray_triangle(&parallel, tri.0, tri.1, tri.2).is_none());
        let behind = Ray::new(Vec3::new(0.1, 0.1, 1.0), Vec3::Z);
        assert!(ray_triangle(&behind, tri.0, tri.1, tri.2).is_none());
        let degenerate = ray_triangle(&outside, Vec3::ZERO, Vec3::X, Vec3::X * 2.0);
        assert!(degenerate.is_none());
    }

    #[test]
    fn sphere_hits() {
        let r = Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z);
        assert!((ray_sphere(&r, Vec3::ZERO, 1.0).expect("hits") - 4.0).abs() < 1e-6);
        let inside = Ray::new(Vec3::ZERO, Vec3::X);
        assert!((ray_sphere(&inside, Vec3::ZERO, 2.0).expect("exits") - 2.0).abs() < 1e-6);
        let miss = Ray::new(Vec3::new(0.0, 1.5, 5.0), Vec3::NEG_Z);
        assert!(ray_sphere(&miss, Vec3::ZERO, 1.0).is_none());
        let away = Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::Z);
        assert!(ray_sphere(&away, Vec3::ZERO, 1.0).is_none());
        // Grazing at (0.6, 0, ·): t = 5 − 0.8.
        let off = Ray::new(Vec3::new(0.6, 0.0, 5.0), Vec3::NEG_Z);
        assert!((ray_sphere(&off, Vec3::ZERO, 1.0).expect("hits") - 4.2).abs() < 1e-5);
    }
}
