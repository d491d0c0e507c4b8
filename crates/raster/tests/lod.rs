//! The studs' level of detail changes the picture by no more than the bound that
//! `docs/PERFORMANCE.md` documents: real models framed as the design view frames them
//! (at 1280×720 and at 640×360, where studs are half as large), drawn with
//! [`STUD_LOD_PIXELS`] and [`STUD_CAP_PIXELS`] and with every stud in full. The low
//! studs' own geometry is checked exactly by the oracle in `src/lod.rs`; this checks
//! what it looks like, and that it does not depend on the number of threads.

use konstrukt_ldraw::{Library, Limits};
use konstrukt_raster::{
    Frame, NO_PART, Rasterizer, RenderSettings, RenderStats, STUD_CAP_PIXELS, STUD_LOD_PIXELS,
};
use konstrukt_scene::{Assets, Overlay, RenderScene, Scene};
use konstrukt_testkit::workspace_root;
use std::sync::Arc;

/// The documented bound: of the pixels that show a part without LOD, at most this
/// share differ in colour with it.
const MAX_CHANGED_OF_COVERED: f64 = 0.05;
/// And at most this share of the whole frame.
const MAX_CHANGED_OF_FRAME: f64 = 0.01;
/// At most this share of the covered pixels show another part (or none).
const MAX_OTHER_PART_OF_COVERED: f64 = 0.02;

/// A model of `tests/data/ldraw` against the starter library, framed for a
/// `width × height` picture as `konstrukt render` and the design view's benchmark frame it.
fn framed(file: &str, width: u32, height: u32) -> RenderScene {
    let lib =
        Arc::new(Library::open(&workspace_root().join("assets/ldraw")).expect("starter library"));
    let model = lib
        .load_model(
            &workspace_root().join("tests/data/ldraw").join(file),
            &Limits::default(),
        )
        .expect("the model loads");
    let mut assets = Assets::new(workspace_root().join("assets/parts"));
    assets.set_library(lib);
    let (scene, _) = Scene::from_ldraw(&model, &mut assets);
    let mut rs = RenderScene::from_scene(&scene, &mut assets).expect("renders");
    rs.frame(width as f32 / height as f32);
    rs
}

fn draw(scene: &RenderScene, settings: &RenderSettings, threads: usize) -> (Frame, RenderStats) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let mut r = Rasterizer::new();
        r.render(scene, &Overlay::none(), settings);
        (r.frame().clone(), r.stats())
    })
}

/// Pixels covered by a part without LOD, pixels whose colour LOD changes, and pixels
/// that show another part (or none) with LOD.
fn differences(full: &Frame, low: &Frame) -> (usize, usize, usize) {
    let covered = full.ids().iter().filter(|&&id| id != NO_PART).count();
    let changed = (full.rgba().chunks(4))
        .zip(low.rgba().chunks(4))
        .filter(|(a, b)| a != b)
        .count();
    let other = (full.ids().iter())
        .zip(low.ids())
        .filter(|(a, b)| a != b)
        .count();
    (covered, changed, other)
}

#[test]
fn small_studs_change_few_pixels_at_the_default_view() {
    let mut low_somewhere = false;
    let mut caps_somewhere = false;
    let files = ["6080 - Kings Castle.mpd", "1682-1 - Space Shuttle.mpd"];
    for (file, (w, h)) in files
        .iter()
        .flat_map(|f| [(f, (1280, 720)), (f, (640, 360))])
    {
        let settings = RenderSettings::new(w, h);
        let scene = framed(file, w, h);
        let (full, full_stats) = draw(&scene, &settings, 2);
        let lod = settings
            .with_stud_lod(STUD_LOD_PIXELS)
            .with_stud_cap(STUD_CAP_PIXELS);
        let (low, stats) = draw(&scene, &lod, 2);
        assert_eq!(full_stats.studs_low, 0);
        let (covered, changed, other) = differences(&full, &low);
        let pixels = (w * h) as f64;
        println!(
            "{file} at {w}×{h}: {} studs low ({} caps), {} tubes and posts skipped, {} of {} triangles and {} of {} lines drawn \
             (full detail: {} and {}); {changed} pixels changed, {other} show another \
             part, of {covered} covered",
            stats.studs_low,
            stats.studs_cap,
            stats.inner_skipped,
            stats.triangles_drawn,
            stats.triangles,
            stats.lines_drawn,
            stats.lines,
            full_stats.triangles_drawn,
            full_stats.lines_drawn
        );
        assert!(covered > 0);
        assert!(
            changed as f64 <= MAX_CHANGED_OF_COVERED * covered as f64
                && changed as f64 <= MAX_CHANGED_OF_FRAME * pixels,
            "{file}: {changed} pixels changed of {covered} covered"
        );
        assert!(
            other as f64 <= MAX_OTHER_PART_OF_COVERED * covered as f64,
            "{file}: {other} pixels show another part"
        );
        caps_somewhere |= stats.studs_cap > 0;
        if stats.studs_low > 0 {
            low_somewhere = true;
            assert!(
                stats.triangles_drawn < full_stats.triangles_drawn,
                "{stats:?}"
            );
            assert!(stats.lines_drawn < full_stats.lines_drawn, "{stats:?}");
        }
        // The same bytes on one thread.
        let (one, one_stats) = draw(&scene, &lod, 1);
        assert!(one == low, "{file}: LOD depends on the number of threads");
        assert_eq!(one_stats, stats);
        // A smaller threshold draws fewer studs low.
        let (_, fewer) = draw(&scene, &settings.with_stud_lod(1.0), 2);
        assert!(fewer.studs_low <= stats.studs_low, "{fewer:?}");
    }
    assert!(
        low_somewhere,
        "some stud is below the threshold at these views"
    );
    assert!(caps_somewhere, "some stud is drawn as a cap at these views");
}
