//! Placement of a part: translation, rotation (a unit quaternion) and per-axis scale.

use glam::{EulerRot, Mat3, Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// Translation, rotation and scale; the matrix is `T·R·S` (scale first).
///
/// The rotation is stored as a unit quaternion so that repeated edits never drift into
/// shear; the editor shows it as degrees about X, Y and Z, applied in that order
/// (first about X, then Y, then Z: `R = Rz·Ry·Rx`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transform {
    /// Where the part's origin goes.
    pub translation: Vec3,
    /// Orientation, a unit quaternion.
    pub rotation: Quat,
    /// Scale along the part's own axes (applied before the rotation).
    pub scale: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// No translation, no rotation, unit scale.
    pub const IDENTITY: Self = Self {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
        scale: Vec3::ONE,
    };

    /// A transform from its three parts; the rotation is normalised.
    pub fn new(translation: Vec3, rotation: Quat, scale: Vec3) -> Self {
        Self {
            translation,
            rotation: rotation.normalize(),
            scale,
        }
    }

    /// A transform whose rotation is given as the editor's degrees about X, Y and Z.
    pub fn from_euler_degrees(translation: Vec3, degrees: Vec3, scale: Vec3) -> Self {
        Self {
            translation,
            rotation: rotation_from_degrees(degrees),
            scale,
        }
    }

    /// Sets the rotation from degrees about X, Y and Z (`R = Rz·Ry·Rx`).
    pub fn set_euler_degrees(&mut self, degrees: Vec3) {
        self.rotation = rotation_from_degrees(degrees);
    }

    /// The rotation as degrees about X, Y and Z, the inverse of [`Self::set_euler_degrees`].
    pub fn euler_degrees(&self) -> Vec3 {
        let (z, y, x) = self.rotation.to_euler(EulerRot::ZYX);
        Vec3::new(x.to_degrees(), y.to_degrees(), z.to_degrees())
    }

    /// The 4×4 matrix `T·R·S`.
    pub fn matrix(&self) -> Mat4 {
        Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }

    /// The matrix that takes object-space normals to world space: `(R·S)⁻ᵀ`.
    pub fn normal_matrix(&self) -> Mat3 {
        Mat3::from_quat(self.rotation) * Mat3::from_diagonal(self.scale.recip())
    }

    /// Applies the transform to a point.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation * (p * self.scale) + self.translation
    }

    /// Applies the rotation and scale (not the translation) to a vector.
    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        self.rotation * (v * self.scale)
    }

    /// Takes an object-space normal to a unit world-space normal.
    pub fn transform_normal(&self, n: Vec3) -> Vec3 {
        (self.rotation * (n / self.scale)).normalize_or_zero()
    }

    /// Whether every component is a finite number and the scale has no zero component.
    pub fn is_valid(&self) -> bool {
        self.translation.is_finite()
            && self.rotation.is_finite()
            && self.scale.is_finite()
            && self.scale.cmpne(Vec3::ZERO).all()
            && (self.rotation.length() - 1.0).abs() < 1e-3
    }
}

fn rotation_from_degrees(degrees: Vec3) -> Quat {
    Quat::from_euler(
        EulerRot::ZYX,
        degrees.z.to_radians(),
        degrees.y.to_radians(),
        degrees.x.to_radians(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-5
    }

    #[test]
    fn quarter_turn_about_y_takes_x_to_minus_z() {
        let t = Transform::from_euler_degrees(Vec3::ZERO, Vec3::new(0.0, 90.0, 0.0), Vec3::ONE);
        assert!(close(t.transform_point(Vec3::X), Vec3::NEG_Z));
        assert!(close(t.matrix().transform_point3(Vec3::X), Vec3::NEG_Z));
    }

    #[test]
    fn quarter_turns_about_x_and_z() {
        let tx = Transform::from_euler_degrees(Vec3::ZERO, Vec3::new(90.0, 0.0, 0.0), Vec3::ONE);
        assert!(close(tx.transform_point(Vec3::Y), Vec3::Z));
        let tz = Transform::from_euler_degrees(Vec3::ZERO, Vec3::new(0.0, 0.0, 90.0), Vec3::ONE);
        assert!(close(tz.transform_point(Vec3::X), Vec3::Y));
    }

    #[test]
    fn x_is_applied_before_z() {
        // Rx(90) takes Y to Z; Rz(90) leaves Z alone. The other order would give -X.
        let t = Transform::from_euler_degrees(Vec3::ZERO, Vec3::new(90.0, 0.0, 90.0), Vec3::ONE);
        assert!(close(t.transform_point(Vec3::Y), Vec3::Z));
    }

    #[test]
    fn matrix_is_translate_rotate_scale() {
        let t = Transform::from_euler_degrees(
            Vec3::new(10.0, 0.0, 0.0),
            Vec3::new(0.0, 90.0, 0.0),
            Vec3::new(2.0, 1.0, 1.0),
        );
        // Scale (1,0,0) -> (2,0,0); rotate -> (0,0,-2); translate -> (10,0,-2).
        let p = t.matrix().transform_point3(Vec3::X);
        assert!(close(p, Vec3::new(10.0, 0.0, -2.0)));
        assert!(close(t.transform_point(Vec3::X), p));
    }

    #[test]
    fn euler_degrees_round_trip() {
        let d = Vec3::new(30.0, -45.0, 60.0);
        let t = Transform::from_euler_degrees(Vec3::ZERO, d, Vec3::ONE);
        assert!(
            (t.euler_degrees() - d).abs().max_element() < 1e-3,
            "{:?}",
            t.euler_degrees()
        );
    }

    #[test]
    fn normals_stay_perpendicular_under_non_uniform_scale() {
        let t = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::new(4.0, 1.0, 1.0));
        // A plane through (1,0,0) and (0,1,0): normal (1,1,0)/√2.
        let n = t.transform_normal(Vec3::new(1.0, 1.0, 0.0).normalize());
        let edge = t.transform_vector(Vec3::new(1.0, -1.0, 0.0));
        assert!(n.dot(edge).abs() < 1e-6);
        assert!((n.length() - 1.0).abs() < 1e-6);
        let m = t.normal_matrix() * Vec3::new(1.0, 1.0, 0.0);
        assert!(m.normalize().dot(n) > 0.99999);
    }

    #[test]
    fn validity() {
        assert!(Transform::IDENTITY.is_valid());
        let mut t = Transform::IDENTITY;
        t.translation.x = f32::NAN;
        assert!(!t.is_valid());
        let mut t = Transform::IDENTITY;
        t.scale.y = 0.0;
        assert!(!t.is_valid());
    }
}
