//! Axis-aligned bounding boxes.

use crate::Ray;
use glam::{Mat4, Vec3};
use serde::{Deserialize, Serialize};

/// An axis-aligned box; `min > max` on any axis means empty.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// The smallest corner.
    pub min: Vec3,
    /// The largest corner.
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The empty box: growing it by a point gives that point.
    pub const EMPTY: Self = Self {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// A box from two corners.
    pub fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    /// The smallest box holding all `points` (empty for none).
    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Self {
        points.into_iter().fold(Self::EMPTY, |b, p| b.grown(p))
    }

    /// Whether the box holds no point.
    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    /// This box grown to hold `p`.
    pub fn grown(self, p: Vec3) -> Self {
        Self {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// The smallest box holding both.
    pub fn union(self, other: Self) -> Self {
        Self {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }

    /// The centre point.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Edge lengths.
    pub fn size(&self) -> Vec3 {
        self.max - self.min
    }

    /// Length of the diagonal (0 for an empty box).
    pub fn diagonal(&self) -> f32 {
        if self.is_empty() {
            0.0
        } else {
            self.size().length()
        }
    }

    /// Whether `p` lies inside or on the box.
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// Whether the two boxes share at least one point.
    pub fn intersects(&self, other: &Self) -> bool {
        self.min.cmple(other.max).all() && other.min.cmple(self.max).all()
    }

    /// Its 8 corners; bit 0 of the index picks max x, bit 1 max y, bit 2 max z.
    pub fn corners(&self) -> [Vec3; 8] {
        std::array::from_fn(|i| {
            Vec3::new(
                if i & 1 == 0 { self.min.x } else { self.max.x },
                if i & 2 == 0 { self.min.y } else { self.max.y },
                if i & 4 == 0 { self.min.z } else { self.max.z },
            )
        })
    }

    /// The box around this one after an affine transform (the 8 corners transformed).
    pub fn transformed(&self, m: &Mat4) -> Self {
        if self.is_empty() {
            return *self;
        }
        Self::from_points(self.corners().map(|c| m.transform_point3(c)))
    }

    /// The entry and exit parameters of `ray` within `[0, t_max]`, by the slab method,
    /// or `None` where it misses.
    pub fn ray_interval(&self, ray: &Ray, t_max: f32) -> Option<(f32, f32)> {
        let inv = ray.dir.recip();
        let t0 = (self.min - ray.origin) * inv;
        let t1 = (self.max - ray.origin) * inv;
        let near = t0.min(t1).max_element().max(0.0);
        let far = t0.max(t1).min_element().min(t_max);
        (near <= far).then_some((near, far))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grow_union_and_empty() {
        assert!(Aabb::EMPTY.is_empty());
        let b = Aabb::from_points([Vec3::new(1.0, -1.0, 0.0), Vec3::new(-1.0, 2.0, 3.0)]);
        assert_eq!(b.min, Vec3::new(-1.0, -1.0, 0.0));
        assert_eq!(b.max, Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(b.center(), Vec3::new(0.0, 0.5, 1.5));
        assert_eq!(b.union(Aabb::EMPTY), b);
        assert!((b.diagonal() - (4.0f32 + 9.0 + 9.0).sqrt()).abs() < 1e-6);
        assert!(b.contains(Vec3::new(0.0, 0.0, 1.0)));
        assert!(!b.contains(Vec3::new(0.0, 0.0, 4.0)));
    }

    #[test]
    fn slab_test() {
        let b = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        let hit = Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z);
        assert_eq!(b.ray_interval(&hit, 100.0), Some((4.0, 6.0)));
        let miss = Ray::new(Vec3::new(2.0, 0.0, 5.0), Vec3::NEG_Z);
        assert_eq!(b.ray_interval(&miss, 100.0), None);
        assert_eq!(b.ray_interval(&hit, 3.0), None, "box beyond t_max");
        let inside = Ray::new(Vec3::ZERO, Vec3::X);
        assert_eq!(b.ray_interval(&inside, 100.0), Some((0.0, 1.0)));
    }

    #[test]
    fn transformed_box_holds_rotated_corners() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let m = Mat4::from_rotation_z(std::f32::consts::FRAC_PI_4);
        let t = b.transformed(&m);
        let s = std::f32::consts::SQRT_2;
        assert!((t.min.x + s / 2.0).abs() < 1e-5 && (t.max.y - s).abs() < 1e-5);
        assert!(!b.intersects(&Aabb::new(Vec3::splat(2.0), Vec3::splat(3.0))));
        assert!(b.intersects(&Aabb::new(Vec3::splat(1.0), Vec3::splat(3.0))));
    }
}
