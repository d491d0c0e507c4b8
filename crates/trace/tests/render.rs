//! Whole renders: golden images of a small model with a mirror and a glass part, the
//! same bytes on any number of threads, progress reports and cancellation.

use konstrukt_math::glam::{Quat, Vec3};
use konstrukt_math::{Camera, Color, Transform};
use konstrukt_mesh::{StandardPart, Texture};
use konstrukt_scene::{Light, Material, RenderScene};
use konstrukt_testkit::golden::{self, Tolerance};
use konstrukt_trace::{GeometrySettings, Image, RenderJob, RenderOptions, SceneAccel, render};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A small model from the standard parts: a floor, a red cube with a textured cube on
/// it, a green cylinder, a blue cone, a mirror panel behind them and a glass ball in
/// front, under a white and a warm light.
fn model() -> RenderScene {
    let part = |p: StandardPart| Arc::new(p.generate());
    let (cube, sphere) = (part(StandardPart::Cube), part(StandardPart::Sphere));
    let camera = Camera::look_at(
        Vec3::new(3.2, 2.6, 5.0),
        Vec3::new(0.0, 0.6, 0.0),
        Vec3::Y,
        50.0,
        0.1,
        100.0,
    );
    let lights = vec![
        Light {
            intensity: 0.8,
            ..Light::white(Vec3::new(4.0, 6.0, 5.0))
        },
        Light {
            position: Vec3::new(-5.0, 4.0, 3.0),
            color: Color::rgb(1.0, 0.6, 0.3),
            intensity: 0.4,
        },
    ];
    let mut rs = RenderScene::new(lights, 0.15, camera);
    let at =
        |x: f32, y: f32, z: f32, s: Vec3| Transform::new(Vec3::new(x, y, z), Quat::IDENTITY, s);
    let mat = |r: f32, g: f32, b: f32| Material {
        color: Color::rgb(r, g, b),
        ..Material::default()
    };
    rs.push(
        0,
        cube.clone(),
        at(0.0, -0.1, 0.0, Vec3::new(8.0, 0.2, 8.0)),
        mat(0.75, 0.72, 0.65),
        None,
    );
    let red = Material {
        specular: 0.3,
        shininess: 20.0,
        ..mat(0.85, 0.12, 0.1)
    };
    rs.push(1, cube.clone(), at(-1.0, 0.5, 0.2, Vec3::ONE), red, None);
    let checker = Arc::new(Texture::from_texels(
        4,
        4,
        (0..16)
            .map(|i| {
                if (i % 4 + i / 4) % 2 == 0 {
                    Color::rgb(1.0, 0.85, 0.1)
                } else {
                    Color::rgb(0.1, 0.3, 0.9)
                }
            })
            .collect(),
    ));
    let turned = Transform::from_euler_degrees(
        Vec3::new(-1.0, 1.3, 0.2),
        Vec3::new(0.0, 30.0, 0.0),
        Vec3::splat(0.6),
    );
    rs.push(2, cube.clone(), turned, mat(1.0, 1.0, 1.0), Some(checker));
    rs.push(
        3,
        part(StandardPart::Cylinder),
        at(-1.9, 0.5, -1.0, Vec3::ONE),
        mat(0.15, 0.7, 0.25),
        None,
    );
    rs.push(
        4,
        part(StandardPart::Cone),
        at(1.6, 0.5, -0.6, Vec3::ONE),
        mat(0.2, 0.3, 0.85),
        None,
    );
    let mirror = Material {
        reflectivity: 0.85,
        ..mat(0.9, 0.9, 0.9)
    };
    rs.push(
        5,
        cube,
        at(0.0, 0.9, -1.9, Vec3::new(3.0, 1.8, 0.1)),
        mirror,
        None,
    );
    let glass = Material {
        color: Color::WHITE,
        specular: 0.6,
        shininess: 80.0,
        reflectivity: 0.05,
        transparency: 0.9,
        ior: 1.5,
        ..Material::default()
    };
    rs.push(6, sphere, at(0.7, 0.5, 0.9, Vec3::ONE), glass, None);
    rs
}

/// A pixel may be off by 2 in any channel (rounding), and up to 2 in every thousand
/// pixels by more: where another libm build rounds a grazing shadow, reflection or
/// refraction ray differently, the pixel flips (`konstrukt_testkit::golden`).
const TOLERANCE: Tolerance = Tolerance::per_channel(2).with_outliers_per_thousand(2);

/// Compares with `tests/golden/trace/<name>.png`.
fn check_golden(name: &str, image: &Image) {
    let name = format!("trace/{name}");
    golden::check_rgba(&name, image.width, image.height, &image.rgba, TOLERANCE);
}

fn options(ssaa: u32, adaptive: bool) -> RenderOptions {
    RenderOptions {
        ssaa,
        adaptive,
        tile_size: 16,
        ..RenderOptions::new(160, 120)
    }
}

fn render_all(accel: &SceneAccel, options: &RenderOptions) -> Image {
    render(accel, options, &AtomicBool::new(false), |_| {}).expect("not cancelled")
}

fn on_threads<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .expect("a thread pool")
        .install(f)
}

#[test]
fn golden_model_with_mirror_and_glass() {
    let accel = SceneAccel::new(&model(), &GeometrySettings::default());
    check_golden("model", &render_all(&accel, &options(2, false)));
}

#[test]
fn golden_model_with_analytic_spheres_and_adaptive_supersampling() {
    let accel = SceneAccel::new(
        &model(),
        &GeometrySettings {
            analytic_spheres: true,
        },
    );
    check_golden("model_analytic", &render_all(&accel, &options(4, true)));
}

#[test]
fn same_bytes_on_one_and_two_threads() {
    let accel = SceneAccel::new(&model(), &GeometrySettings::default());
    for opts in [options(1, false), options(2, true)] {
        let one = on_threads(1, || render_all(&accel, &opts));
        let two = on_threads(2, || render_all(&accel, &opts));
        assert!(
            one.rgba == two.rgba,
            "ssaa {} adaptive {}",
            opts.ssaa,
            opts.adaptive
        );
    }
}

#[test]
fn supersampling_smooths_edges_only() {
    let accel = SceneAccel::new(&model(), &GeometrySettings::default());
    let one = render_all(&accel, &options(1, false));
    let four = render_all(&accel, &options(2, false));
    let adaptive = render_all(&accel, &options(2, true));
    // Grid supersampling changes edge pixels, not flat ones: most pixels stay close.
    let differing = |a: &Image, b: &Image| {
        a.rgba
            .chunks(4)
            .zip(b.rgba.chunks(4))
            .filter(|(x, y)| x.iter().zip(y.iter()).any(|(p, q)| p.abs_diff(*q) > 8))
            .count()
    };
    let n = 160 * 120;
    let d = differing(&one, &four);
    assert!(d > 100 && d < n / 4, "{d} of {n} pixels changed");
    // Adaptive refinement lands close to the full grid.
    let a = differing(&adaptive, &four);
    assert!(
        a < d / 3,
        "adaptive differs from the full grid at {a} pixels (1 spp: {d})"
    );
}

#[test]
fn every_tile_is_reported_once() {
    let accel = SceneAccel::new(&model(), &GeometrySettings::default());
    let opts = options(1, false);
    let seen: Vec<AtomicUsize> = (0..opts.tiles().len())
        .map(|_| AtomicUsize::new(0))
        .collect();
    let image = render(&accel, &opts, &AtomicBool::new(false), |tile| {
        seen[tile.rect.index].fetch_add(1, Ordering::Relaxed);
        assert_eq!(
            tile.rgba.len(),
            (tile.rect.width * tile.rect.height * 4) as usize
        );
    })
    .expect("complete");
    assert!(seen.iter().all(|s| s.load(Ordering::Relaxed) == 1));
    assert_eq!(image, render_all(&accel, &opts));
}

#[test]
fn cancelling_stops_within_one_tile() {
    let accel = SceneAccel::new(&model(), &GeometrySettings::default());
    let opts = RenderOptions {
        tile_size: 8,
        ..options(1, false)
    };
    let total = opts.tiles().len();
    for threads in [1usize, 2] {
        let cancel = AtomicBool::new(false);
        let done = AtomicUsize::new(0);
        let after_cancel = AtomicUsize::new(0);
        let result = on_threads(threads, || {
            render(&accel, &opts, &cancel, |_| {
                if cancel.load(Ordering::SeqCst) {
                    after_cancel.fetch_add(1, Ordering::SeqCst);
                }
                if done.fetch_add(1, Ordering::SeqCst) + 1 == 3 {
                    cancel.store(true, Ordering::SeqCst);
                }
            })
        });
        assert!(result.is_none(), "a cancelled render gives no image");
        let done = done.into_inner();
        // Only tiles already in flight on the other workers may still finish.
        assert!(
            after_cancel.into_inner() < threads,
            "{threads} threads: tiles reported after the flag"
        );
        assert!(done >= 3 && done < 3 + threads, "{done} of {total} tiles");
    }
}

#[test]
fn a_render_job_streams_tiles_and_can_be_cancelled() {
    let accel = Arc::new(SceneAccel::new(&model(), &GeometrySettings::default()));
    let opts = options(1, false);
    let job = RenderJob::spawn(Arc::clone(&accel), opts);
    let mut canvas = Image::new(opts.width, opts.height);
    let mut tiles = 0;
    for tile in job.tiles.iter() {
        canvas.blit(&tile);
        tiles += 1;
    }
    let image = job.wait().expect("complete");
    assert_eq!(tiles, opts.tiles().len());
    assert_eq!(canvas, image, "the streamed tiles make up the image");

    let slow = RenderOptions {
        tile_size: 4,
        ..options(4, false)
    };
    let job = RenderJob::spawn(accel, slow);
    let first = job.tiles.recv().expect("a first tile");
    assert_eq!(first.rect.width, 4);
    job.cancel();
    let streamed = 1 + job.tiles.iter().count();
    assert!(job.wait().is_none());
    assert!(streamed < slow.tiles().len(), "{streamed} tiles");
}
