//! Times `render` (the editor's Render mode, `konstrukt render --mode trace`) on an
//! LDraw model framed as `konstrukt render` frames it, for comparing the scene
//! renderer's packets with one ray at a time (`KONSTRUKT_TRACE_PACKETS=0`) and between
//! versions; writes the last image's raw RGBA bytes for `cmp`. `cargo run --release -p
//! konstrukt-trace --example render_model -- MODEL.mpd LDRAW_LIBRARY [RENDERS]
//! [OUT.rgba]`; `RAYON_NUM_THREADS` sets the threads.

#[allow(dead_code, reason = "this example reads no camera file")]
mod common;

use common::median;
use konstrukt_scene::{Assets, RenderScene, Scene};
use konstrukt_trace::{GeometrySettings, RenderOptions, SceneAccel, render};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, model, library, ..] = args.as_slice() else {
        return Err("usage: render_model MODEL LDRAW_LIBRARY [RENDERS] [OUT.rgba]".into());
    };
    let renders: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let lib = Arc::new(konstrukt_ldraw::Library::open(Path::new(library))?);
    let mut assets = Assets::new(std::env::temp_dir());
    assets.set_library(lib.clone());
    let model = lib.load_model(Path::new(model), &konstrukt_ldraw::Limits::from_env())?;
    let (scene, _) = Scene::from_ldraw(&model, &mut assets);
    let mut rs = RenderScene::from_scene(&scene, &mut assets)?;
    let options = RenderOptions::new(1280, 720);
    rs.frame(options.width as f32 / options.height as f32);
    let accel = SceneAccel::new(&rs, &GeometrySettings::default());
    let cancel = AtomicBool::new(false);
    let mut image = None;
    let mut times = Vec::new();
    for _ in 0..renders.max(1) {
        let t = Instant::now();
        image = render(&accel, &options, &cancel, |_| {});
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let image = image.ok_or("the render was cancelled")?;
    println!(
        "parts {} {}x{} render {:.1} ms (median of {})",
        accel.instance_count(),
        image.width,
        image.height,
        median(times),
        renders.max(1)
    );
    if let Some(out) = args.get(4) {
        std::fs::write(out, &image.rgba)?;
    }
    Ok(())
}
