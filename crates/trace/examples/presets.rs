//! Compares obvhs's build presets on a benchmark input: build time against frame time
//! of the protocol's trace task. `cargo run --release -p konstrukt-trace --example
//! presets -- FILE.obj CAMERA.json`.

use konstrukt_math::Camera;
use konstrukt_math::glam::Vec3;
use konstrukt_trace::{MeshBvh, ProtocolView, protocol_frame};
use obvhs::BvhBuildParams;
use std::sync::Arc;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (obj, cam) = match args.as_slice() {
        [_, obj, cam, ..] => (obj, cam),
        _ => return Err("usage: presets FILE.obj CAMERA.json".into()),
    };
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
    let presets = [
        ("fastest", BvhBuildParams::fastest_build()),
        ("very_fast", BvhBuildParams::very_fast_build()),
        ("fast", BvhBuildParams::fast_build()),
        ("medium", BvhBuildParams::medium_build()),
        ("slow", BvhBuildParams::slow_build()),
        (
            "fast/min-search",
            BvhBuildParams {
                ploc_search_distance: obvhs::ploc::PlocSearchDistance::Minimum,
                search_depth_threshold: 0,
                ..BvhBuildParams::fast_build()
            },
        ),
        (
            "fast/reins.05",
            BvhBuildParams {
                reinsertion_batch_ratio: 0.05,
                ..BvhBuildParams::fast_build()
            },
        ),
    ];
    let mut rgba = vec![0u8; view.width as usize * view.height as usize * 4];
    for (name, params) in presets {
        let mut builds = Vec::new();
        let mut bvh = None;
        for _ in 0..5 {
            let t = Instant::now();
            let b = MeshBvh::build_with(mesh.clone(), params);
            builds.push(t.elapsed().as_secs_f64() * 1e3);
            bvh = Some(b);
        }
        let bvh = bvh.ok_or("no build")?;
        protocol_frame(&bvh, &view, &mut rgba);
        let frames: Vec<f64> = (0..3)
            .map(|_| {
                let t = Instant::now();
                protocol_frame(&bvh, &view, &mut rgba);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        println!(
            "{name:>10}: build {:8.2} ms  frame {:8.2} ms",
            median(builds),
            median(frames)
        );
    }
    Ok(())
}
