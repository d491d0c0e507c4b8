//! What the trace examples share: the benchmark input (an OBJ and the protocol's camera
//! file) read into a mesh and a view, and the median of timings.

use konstrukt_math::Camera;
use konstrukt_math::glam::Vec3;
use konstrukt_mesh::Mesh;
use konstrukt_trace::ProtocolView;
use std::sync::Arc;

/// The middle value of `v` (the upper one of an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The mesh of `obj` and the view of the protocol's camera file `cam` (missing or
/// non-numeric fields read as zero).
pub fn input(
    obj: &str,
    cam: &str,
) -> Result<(Arc<Mesh>, ProtocolView), Box<dyn std::error::Error>> {
    let mesh = Arc::new(konstrukt_mesh::load_obj(obj.as_ref())?);
    let c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(cam)?)?;
    let v3 = |k: &str| -> Vec3 {
        let a = &c[k];
        Vec3::new(
            a[0].as_f64().unwrap_or(0.0) as f32,
            a[1].as_f64().unwrap_or(0.0) as f32,
            a[2].as_f64().unwrap_or(0.0) as f32,
        )
    };
    let num = |k: &str| c[k].as_f64().unwrap_or(0.0) as f32;
    let view = ProtocolView {
        camera: Camera::look_at(
            v3("eye"),
            v3("target"),
            v3("up"),
            num("vfov_deg"),
            num("near"),
            num("far"),
        ),
        width: num("width") as u32,
        height: num("height") as u32,
        light: v3("light"),
        ambient: num("ambient"),
    };
    Ok((mesh, view))
}
