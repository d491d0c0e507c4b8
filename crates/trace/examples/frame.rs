//! Times the BVH build and protocol frames on one input, on the current rayon pool, and
//! writes the last frame's raw RGBA bytes, for profiling (`perf record`) and for
//! comparing pictures byte for byte between versions of the kernel. `cargo run
//! --release -p konstrukt-trace --example frame -- FILE.obj CAMERA.json [FRAMES]
//! [OUT.rgba]`; `RAYON_NUM_THREADS` sets the threads.

mod common;

use common::median;
use konstrukt_trace::{MeshBvh, protocol_frame};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (obj, cam) = match args.as_slice() {
        [_, obj, cam, ..] => (obj, cam),
        _ => return Err("usage: frame FILE.obj CAMERA.json [FRAMES] [OUT.rgba]".into()),
    };
    let frames: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(10);
    let (mesh, view) = common::input(obj, cam)?;
    let mut builds = Vec::new();
    let mut bvh = None;
    for _ in 0..5 {
        let t = Instant::now();
        let b = MeshBvh::build(mesh.clone());
        builds.push(t.elapsed().as_secs_f64() * 1e3);
        bvh = Some(b);
    }
    let bvh = bvh.ok_or("no build")?;
    let mut rgba = vec![0u8; view.width as usize * view.height as usize * 4];
    let shadow = protocol_frame(&bvh, &view, &mut rgba);
    let times: Vec<f64> = (0..frames)
        .map(|_| {
            let t = Instant::now();
            protocol_frame(&bvh, &view, &mut rgba);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let ms = median(times);
    let rays = (view.width * view.height) as f64 + shadow as f64;
    println!(
        "tris {} build {:.2} ms frame {:.2} ms {:.2} Mrays/s",
        bvh.triangle_count(),
        median(builds),
        ms,
        rays / ms / 1e3
    );
    if let Some(out) = args.get(4) {
        std::fs::write(out, &rgba)?;
    }
    Ok(())
}
