//! Placement of a part: translation, rotation (a unit quaternion) and per-axis scale, or a
//! full 3×3 linear part where rotation and scale cannot say it (mirrored or sheared
//! LDraw placements).

use glam::{EulerRot, Mat3, Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// Translation, rotation and scale; the matrix is `T·R·S` (scale first).
///
/// The rotation is stored as a unit quaternion so that repeated edits never drift into
/// shear; the editor shows it as degrees about X, Y and Z, applied in that order
/// (first about X, then Y, then Z: `R = Rz·Ry·Rx`).
///
/// A mirrored placement is a negative scale component. A linear part that is not a
/// rotation times an axis scale (an LDraw model may place a part under any 3×3 matrix,
/// slightly sheared by rounding or on purpose) is kept whole in [`Self::linear`], so
/// that loading and saving it never changes it; `rotation` and `scale` then hold its
/// nearest rotation and its column lengths, for display.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transform {
    /// Where the part's origin goes.
    pub translation: Vec3,
    /// Orientation, a unit quaternion.
    pub rotation: Quat,
    /// Scale along the part's own axes (applied before the rotation).
    pub scale: Vec3,
    /// The whole linear part, when it is not `R·S`; it then replaces `R·S` everywhere.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear: Option<Mat3>,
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
        linear: None,
    };

    /// A transform from its three parts; the rotation is normalised.
    pub fn new(translation: Vec3, rotation: Quat, scale: Vec3) -> Self {
        Self {
            translation,
            rotation: rotation.normalize(),
            scale,
            linear: None,
        }
    }

    /// A transform from a translation and any 3×3 linear part: rotation and scale where
    /// they say it exactly (to 1e-6 of the largest entry), with a mirror as a negative
    /// X scale; otherwise the matrix is kept whole in [`Self::linear`].
    pub fn from_linear(translation: Vec3, m: Mat3) -> Self {
        let cols = [m.x_axis, m.y_axis, m.z_axis];
        let mut scale = Vec3::new(cols[0].length(), cols[1].length(), cols[2].length());
        let keep = |rotation: Quat, scale: Vec3| Self {
            translation,
            rotation,
            scale,
            linear: Some(m),
        };
        if !m.is_finite() || scale.min_element() <= f32::MIN_POSITIVE {
            return keep(Quat::IDENTITY, Vec3::ONE);
        }
        let mut u = [cols[0] / scale.x, cols[1] / scale.y, cols[2] / scale.z];
        if m.determinant() < 0.0 {
            scale.x = -scale.x;
            u[0] = -u[0];
        }
        // The nearest rotation by Gram–Schmidt, for display and for the exactness test.
        let x = u[0].normalize_or_zero();
        let y = (u[1] - x * x.dot(u[1])).normalize_or_zero();
        let z = x.cross(y);
        let rotation = Quat::from_mat3(&Mat3::from_cols(x, y, z)).normalize();
        if !rotation.is_finite() {
            return keep(Quat::IDENTITY, Vec3::ONE);
        }
        let t = Self::new(translation, rotation, scale);
        let err = (t.linear_matrix() - m).abs_diff_eq(Mat3::ZERO, 1e-6 * max_abs(m).max(1e-30));
        if err { t } else { keep(rotation, scale) }
    }

    /// The linear part: [`Self::linear`] where set, else `R·S`.
    pub fn linear_matrix(&self) -> Mat3 {
        self.linear
            .unwrap_or_else(|| Mat3::from_quat(self.rotation) * Mat3::from_diagonal(self.scale))
    }

    /// A transform whose rotation is given as the editor's degrees about X, Y and Z.
    pub fn from_euler_degrees(translation: Vec3, degrees: Vec3, scale: Vec3) -> Self {
        Self {
            translation,
            rotation: rotation_from_degrees(degrees),
            scale,
            linear: None,
        }
    }

    /// Sets the rotation from degrees about X, Y and Z (`R = Rz·Ry·Rx`). A whole linear
    /// part turns with it: `L' = R'·R⁻¹·L`, so a mirror or shear is kept.
    pub fn set_euler_degrees(&mut self, degrees: Vec3) {
        let rotation = rotation_from_degrees(degrees);
        if let Some(l) = self.linear {
            self.linear = Some(Mat3::from_quat(rotation * self.rotation.inverse()) * l);
        }
        self.rotation = rotation;
    }

    /// The rotation as degrees about X, Y and Z, the inverse of [`Self::set_euler_degrees`].
    pub fn euler_degrees(&self) -> Vec3 {
        let (z, y, x) = self.rotation.to_euler(EulerRot::ZYX);
        Vec3::new(x.to_degrees(), y.to_degrees(), z.to_degrees())
    }

    /// The 4×4 matrix `T·R·S`.
    pub fn matrix(&self) -> Mat4 {
        match self.linear {
            Some(l) => Mat4::from_mat3_translation(l, self.translation),
            None => {
                Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
            }
        }
    }

    /// The matrix that takes object-space normals to world space: `(R·S)⁻ᵀ`, or `L⁻ᵀ`.
    pub fn normal_matrix(&self) -> Mat3 {
        match self.linear {
            Some(l) => l.inverse().transpose(),
            None => Mat3::from_quat(self.rotation) * Mat3::from_diagonal(self.scale.recip()),
        }
    }

    /// Applies the transform to a point.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        match self.linear {
            Some(l) => l * p + self.translation,
            None => self.rotation * (p * self.scale) + self.translation,
        }
    }

    /// Applies the rotation and scale (not the translation) to a vector.
    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        match self.linear {
            Some(l) => l * v,
            None => self.rotation * (v * self.scale),
        }
    }

    /// Takes an object-space normal to a unit world-space normal.
    pub fn transform_normal(&self, n: Vec3) -> Vec3 {
        match self.linear {
            Some(_) => (self.normal_matrix() * n).normalize_or_zero(),
            None => (self.rotation * (n / self.scale)).normalize_or_zero(),
        }
    }

    /// Whether the transform mirrors (its linear part has a negative determinant), which
    /// turns a mesh's winding inside out.
    pub fn mirrors(&self) -> bool {
        self.linear_matrix().determinant() < 0.0
    }

    /// Whether every component is a finite number, the scale has no zero component and
    /// a whole linear part is invertible.
    pub fn is_valid(&self) -> bool {
        self.translation.is_finite()
            && self.rotation.is_finite()
            && self.scale.is_finite()
            && self.scale.cmpne(Vec3::ZERO).all()
            && (self.rotation.length() - 1.0).abs() < 1e-3
            && self
                .linear
                .is_none_or(|l| l.is_finite() && l.determinant().abs() > 1e-12 * max_abs(l).powi(3))
    }
}

fn max_abs(m: Mat3) -> f32 {
    m.abs().to_cols_array().into_iter().fold(0.0, f32::max)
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
    fn rotations_and_mirrors_decompose_and_shear_is_kept() {
        let r = Mat3::from_rotation_y(0.7) * Mat3::from_rotation_x(-0.3);
        let t = Transform::from_linear(Vec3::X, r * Mat3::from_diagonal(Vec3::new(2.0, 1.0, 1.0)));
        assert!(t.linear.is_none());
        assert!(close(t.scale, Vec3::new(2.0, 1.0, 1.0)));
        let mirror = Mat3::from_diagonal(Vec3::new(-1.0, 1.0, 1.0)) * r;
        let t = Transform::from_linear(Vec3::ZERO, mirror);
        assert!(t.linear.is_none() && t.scale.x < 0.0 && t.mirrors());
        assert!(close(
            t.transform_point(Vec3::new(1.0, 2.0, 3.0)),
            mirror * Vec3::new(1.0, 2.0, 3.0)
        ));
        let shear = Mat3::from_cols(Vec3::X, Vec3::new(0.3, 1.0, 0.0), Vec3::Z);
        let mut t = Transform::from_linear(Vec3::Y, shear);
        assert_eq!(t.linear, Some(shear));
        assert!(t.is_valid());
        let p = Vec3::new(1.0, 2.0, 3.0);
        assert!(close(t.transform_point(p), shear * p + Vec3::Y));
        assert!(close(t.matrix().transform_point3(p), shear * p + Vec3::Y));
        // Normals stay perpendicular to transformed tangents.
        let n = t.transform_normal(Vec3::Y);
        assert!(n.dot(t.transform_vector(Vec3::X)).abs() < 1e-6);
        // Turning a sheared part keeps its shear.
        t.set_euler_degrees(Vec3::new(0.0, 90.0, 0.0));
        let turned = Mat3::from_rotation_y(90f32.to_radians()) * shear;
        assert!(t.linear.is_some_and(|l| l.abs_diff_eq(turned, 1e-5)));
        // A singular matrix is kept but is not valid.
        let flat = Mat3::from_diagonal(Vec3::new(1.0, 0.0, 1.0));
        assert!(!Transform::from_linear(Vec3::ZERO, flat).is_valid());
    }

    #[test]
    fn linear_round_trips_through_json() {
        let shear = Mat3::from_cols(Vec3::X, Vec3::new(0.3, 1.0, 0.0), Vec3::Z);
        let t = Transform::from_linear(Vec3::Y, shear);
        let json = serde_json::to_string(&t).expect("serialises");
        assert_eq!(serde_json::from_str::<Transform>(&json).expect("parses"), t);
        let plain = serde_json::to_string(&Transform::IDENTITY).expect("serialises");
        assert!(!plain.contains("linear"), "{plain}");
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
