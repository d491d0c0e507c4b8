//! Geometry and colour shared by every konstrukt crate.
//!
//! Everything here is plain, `Copy` data and pure functions over [`glam`] types, so the
//! scene, the rasterizer and the ray tracer agree on one set of conventions:
//!
//! - right-handed world space, +Y up; a camera looks down its local −Z axis;
//! - a [`Transform`] applies scale, then rotation, then translation
//!   (`matrix() = T·R·S`, as in konstrukt's Java predecessor);
//! - colours are linear RGB in `0..=1` per channel, with no gamma curve
//!   (the benchmark protocol writes `round(c·255)` directly);
//! - pixel `(0, 0)` is the top-left corner and its centre is at `(0.5, 0.5)`.
//!
//! Numeric code does not return `Result`: preconditions are stated with `assert!` at the
//! API boundary, so a caller's mistake is loud and a user's bad input is caught earlier,
//! in the loaders.
//!
//! ```
//! use konstrukt_math::{Camera, Transform, glam::Vec3};
//!
//! let t = Transform::from_euler_degrees(Vec3::ZERO, Vec3::new(0.0, 90.0, 0.0), Vec3::ONE);
//! let p = t.transform_point(Vec3::X);
//! assert!((p - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6);
//!
//! let cam = Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 60.0, 0.1, 100.0);
//! let ray = cam.ray_through(320.0, 240.0, 640, 480);
//! assert!((ray.dir - Vec3::NEG_Z).length() < 1e-6);
//! ```
#![deny(missing_docs)]

mod aabb;
mod camera;
mod color;
mod intersect;
mod optics;
mod transform;

pub use aabb::Aabb;
pub use camera::{Camera, RayGenerator};
pub use color::Color;
pub use glam;
pub use intersect::{TriangleHit, ray_sphere, ray_triangle};
pub use optics::{reflect, refract};
pub use transform::Transform;

use glam::Vec3;

/// A half-line `origin + t·dir`, `t >= 0`. `dir` is not required to be unit length,
/// but every constructor in konstrukt makes it so.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts.
    pub origin: Vec3,
    /// Its direction.
    pub dir: Vec3,
}

impl Ray {
    /// A ray from `origin` along `dir`.
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self { origin, dir }
    }

    /// The point at parameter `t`.
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_at_walks_along_direction() {
        let r = Ray::new(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, 0.0, -2.0));
        assert_eq!(r.at(0.0), Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(r.at(1.5), Vec3::new(1.0, 2.0, 0.0));
    }
}
