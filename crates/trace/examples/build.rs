//! Times the BVH build alone on one mesh, many times over, for profiling the build
//! (`perf record`) apart from the frames. `cargo run --release -p konstrukt-trace
//! --example build -- FILE.obj [BUILDS]`; `RAYON_NUM_THREADS` sets the threads. It also
//! prints [`MeshBvh::layout_digest`], to check that a change to the build keeps the tree.

#[allow(dead_code, reason = "this example reads no camera file")]
mod common;

use common::median;
use konstrukt_trace::MeshBvh;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let Some(obj) = args.get(1) else {
        return Err("usage: build FILE.obj [BUILDS]".into());
    };
    let builds: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(20);
    let mesh = std::sync::Arc::new(konstrukt_mesh::load_obj(obj.as_ref())?);
    let mut times = Vec::with_capacity(builds);
    let mut tris = 0;
    let mut digest = 0;
    for _ in 0..builds.max(1) {
        let t = Instant::now();
        let bvh = MeshBvh::build(mesh.clone());
        times.push(t.elapsed().as_secs_f64() * 1e3);
        tris = bvh.triangle_count();
        digest = bvh.layout_digest();
    }
    println!(
        "tris {tris} build {:.2} ms (median of {}) min {:.2} digest {digest:016x}",
        median(times.clone()),
        times.len(),
        times.iter().copied().fold(f64::INFINITY, f64::min)
    );
    Ok(())
}
