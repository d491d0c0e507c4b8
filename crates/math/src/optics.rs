//! Mirror reflection and refraction by Snell's law.

use glam::Vec3;

/// Reflects direction `d` about the unit normal `n`: `d − 2(d·n)n`.
#[inline]
pub fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - n * (2.0 * d.dot(n))
}

/// Refracts the unit direction `d` through a surface with unit normal `n` facing the
/// incoming side (`d·n < 0`), where `eta = n₁/n₂` is the ratio of the refractive index
/// the ray leaves to the one it enters. Returns the unit refracted direction, or `None`
/// on total internal reflection.
#[inline]
pub fn refract(d: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = -d.dot(n);
    let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
    (k >= 0.0).then(|| (d * eta + n * (eta * cos_i - k.sqrt())).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_mirrors_the_normal_component() {
        let d = Vec3::new(1.0, -1.0, 0.0).normalize();
        let r = reflect(d, Vec3::Y);
        assert!((r - Vec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-6);
    }

    #[test]
    fn into_glass_at_45_degrees_gives_snells_angle() {
        // sin θt = sin 45° / 1.5 → θt ≈ 28.1255°.
        let d = Vec3::new(1.0, -1.0, 0.0).normalize();
        let t = refract(d, Vec3::Y, 1.0 / 1.5).expect("no TIR entering glass");
        let angle = t.x.atan2(-t.y).to_degrees();
        let want = ((45f32).to_radians().sin() / 1.5).asin().to_degrees();
        assert!((angle - want).abs() < 1e-4, "{angle} vs {want}");
        assert!((want - 28.1255).abs() < 1e-3);
        assert!((t.length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn straight_through_at_normal_incidence() {
        let t = refract(Vec3::NEG_Y, Vec3::Y, 1.0 / 1.5).expect("refracts");
        assert!((t - Vec3::NEG_Y).length() < 1e-6);
    }

    #[test]
    fn total_internal_reflection_past_the_critical_angle() {
        // Leaving glass (n = 1.5) for air: critical angle asin(1/1.5) ≈ 41.81°.
        let at = |deg: f32| {
            let a = deg.to_radians();
            refract(Vec3::new(a.sin(), -a.cos(), 0.0), Vec3::Y, 1.5)
        };
        assert!(at(41.0).is_some());
        assert!(at(42.0).is_none());
        assert!(at(60.0).is_none());
    }
}
