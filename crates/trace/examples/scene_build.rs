//! Times the two-level build of an LDraw model: every distinct part's BVH and the top
//! level over the placed parts (a cold [`BvhCache`]), and the top level alone (the
//! cache warm, as after an edit). Set beside Embree's build over the same model
//! flattened into one OBJ (`konstrukt export MODEL -o MODEL.obj`). `cargo run --release
//! -p konstrukt-trace --example scene_build -- MODEL.mpd LDRAW_LIBRARY [BUILDS]`;
//! `RAYON_NUM_THREADS` sets the threads.

#[allow(dead_code, reason = "this example reads no camera file")]
mod common;

use common::median;
use konstrukt_scene::{Assets, RenderScene, Scene};
use konstrukt_trace::{BvhCache, GeometrySettings};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, model, library, ..] = args.as_slice() else {
        return Err("usage: scene_build MODEL LDRAW_LIBRARY [BUILDS]".into());
    };
    let builds: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let lib = Arc::new(konstrukt_ldraw::Library::open(Path::new(library))?);
    let mut assets = Assets::new(std::env::temp_dir());
    assets.set_library(lib.clone());
    let model = lib.load_model(Path::new(model), &konstrukt_ldraw::Limits::from_env())?;
    let (scene, _) = Scene::from_ldraw(&model, &mut assets);
    let rs = RenderScene::from_scene(&scene, &mut assets)?;
    let distinct: usize = rs.meshes.iter().map(|m| m.triangle_count()).sum();
    let placed: usize = rs
        .instances
        .iter()
        .map(|i| rs.meshes[i.mesh].triangle_count())
        .sum();
    let settings = GeometrySettings::default();
    let mut cold = Vec::new();
    let mut warm = Vec::new();
    for _ in 0..builds.max(1) {
        let mut cache = BvhCache::new();
        let t = Instant::now();
        let accel = cache.build(&rs, &settings);
        cold.push(t.elapsed().as_secs_f64() * 1e3);
        drop(accel);
        let t = Instant::now();
        let accel = cache.build(&rs, &settings);
        warm.push(t.elapsed().as_secs_f64() * 1e3);
        drop(accel);
    }
    println!(
        "parts {} meshes {} triangles distinct {distinct} placed {placed} build cold {:.2} ms \
         top level {:.2} ms (medians of {})",
        rs.instances.len(),
        rs.meshes.len(),
        median(cold),
        median(warm),
        builds.max(1)
    );
    Ok(())
}
