//! Compares obvhs's build presets on a benchmark input: build time against frame time
//! of the protocol's trace task. `cargo run --release -p konstrukt-trace --example
//! presets -- FILE.obj CAMERA.json`.

mod common;

use common::median;
use konstrukt_trace::{MeshBvh, protocol_frame};
use obvhs::BvhBuildParams;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (obj, cam) = match args.as_slice() {
        [_, obj, cam, ..] => (obj, cam),
        _ => return Err("usage: presets FILE.obj CAMERA.json".into()),
    };
    let (mesh, view) = common::input(obj, cam)?;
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
