//! What `konstrukt bench raster`, `bench trace` and `bench phantoms` share: the
//! protocol's camera file, its mesh, and the statistics of the one JSON line
//! (`docs/BENCHMARKS.md`).

use anyhow::{Context, Result};
use konstrukt_math::Camera;
use konstrukt_math::glam::Vec3;
use konstrukt_mesh::{LoadOptions, Mesh, MissingNormals, load_obj_normals};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The protocol's camera file, exactly.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolCamera {
    /// Eye point.
    pub eye: [f32; 3],
    /// Look-at point.
    pub target: [f32; 3],
    /// Up vector.
    pub up: [f32; 3],
    /// Vertical field of view in degrees.
    pub vfov_deg: f32,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Near plane.
    pub near: f32,
    /// Far plane.
    pub far: f32,
    /// The one white point light.
    pub light: [f32; 3],
    /// Ambient term.
    pub ambient: f32,
}

impl ProtocolCamera {
    /// Reads and checks a camera file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::output::read_text(path)?;
        let cam: Self = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a protocol camera file", path.display()))?;
        let ok = cam.width > 0
            && cam.height > 0
            && cam.width <= 16384
            && cam.height <= 16384
            && cam.vfov_deg > 0.0
            && cam.vfov_deg < 180.0
            && cam.near > 0.0
            && cam.far > cam.near
            && Vec3::from(cam.eye) != Vec3::from(cam.target)
            && [cam.eye, cam.target, cam.up, cam.light]
                .iter()
                .flatten()
                .all(|v| v.is_finite());
        anyhow::ensure!(ok, "{}: camera values out of range", path.display());
        // look_at needs a sideways direction: up must not be zero or along the view.
        let view = (Vec3::from(cam.target) - Vec3::from(cam.eye)).normalize();
        let up = Vec3::from(cam.up).normalize_or_zero();
        anyhow::ensure!(
            view.cross(up).length() > 1e-4,
            "{}: the camera's up is zero or along its view direction",
            path.display()
        );
        Ok(cam)
    }

    /// The camera as konstrukt's own type.
    pub fn camera(&self) -> Camera {
        Camera::look_at(
            self.eye.into(),
            self.target.into(),
            self.up.into(),
            self.vfov_deg,
            self.near,
            self.far,
        )
    }
}

/// Loads the benchmark mesh. Where the file has no normals they are made by the
/// protocol's rule (smooth over every face at a position, as the peers make them), not
/// creased as for a part in a scene.
pub fn load_mesh(path: &Path) -> Result<Mesh> {
    Ok(load_obj_normals(
        path,
        &LoadOptions::from_env(),
        MissingNormals::Smooth,
    )?)
}

/// An option the task needs (clap checks it is given; this says so if not).
pub fn required<'a>(value: &'a Option<std::path::PathBuf>, option: &str) -> Result<&'a Path> {
    value
        .as_deref()
        .with_context(|| format!("{option} is needed for this benchmark"))
}

/// Median and minimum of frame times in milliseconds.
pub fn median_min(times: &[f64]) -> (f64, f64) {
    let mut v = times.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    (median, v.first().copied().unwrap_or(0.0))
}

/// Rounds to 3 decimals for the JSON line.
pub fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median_min(&[3.0, 1.0, 2.0]), (2.0, 1.0));
        assert_eq!(median_min(&[4.0, 1.0, 2.0, 3.0]), (2.5, 1.0));
    }
}
