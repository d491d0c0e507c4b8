//! The coursework's two studies of the design view at 1280×720: frame time against the
//! number of spheres (1…16 standard spheres of 7080 triangles) and of cubes (12…3108
//! triangles). The scenes are those of the benchmark peers' `gen_spheres.py` and
//! `gen_cubes.py` (same grid, camera and light; see the benchmark protocol,
//! docs/BENCHMARKS.md), built here with the mesh crate so the bench needs no files: run
//! `cargo bench -p konstrukt-raster`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use konstrukt_math::glam::Vec3;
use konstrukt_math::{Camera, Color, Transform};
use konstrukt_mesh::Mesh;
use konstrukt_raster::{Rasterizer, RenderSettings};
use konstrukt_scene::{Light, Material, Overlay, RenderScene};
use std::sync::Arc;

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 720;

/// `gen_spheres.py`'s grid: `ceil(√n)` columns, spaced `spacing`, centred, in XZ.
fn grid(n: usize, spacing: f32) -> (Vec<(f32, f32)>, usize, usize) {
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let pts = (0..n)
        .map(|i| {
            let (r, c) = (i / cols, i % cols);
            (
                (c as f32 - (cols - 1) as f32 / 2.0) * spacing,
                (r as f32 - (rows - 1) as f32 / 2.0) * spacing,
            )
        })
        .collect();
    (pts, cols, rows)
}

/// `gen_spheres.py`'s camera: 30° above +Z looking at the origin, pulled back (by
/// bisection) until the grid's box fits the 60° view with an 8% margin; the light far
/// up, left and in front.
fn protocol_scene(cols: usize, rows: usize, spacing: f32, ext: f32) -> RenderScene {
    let (w, h) = (WIDTH as f64, HEIGHT as f64);
    let hx = (cols - 1) as f64 * spacing as f64 / 2.0 + ext as f64;
    let hz = (rows - 1) as f64 * spacing as f64 / 2.0 + ext as f64;
    let ext = ext as f64;
    let big_r = (hx * hx + hz * hz + ext * ext).sqrt();
    let el = 30f64.to_radians();
    let fwd = [0.0, -el.sin(), -el.cos()];
    let up = [0.0, el.cos(), -el.sin()];
    let ty = (30f64.to_radians()).tan() * 0.92;
    let tx = ty * w / h;
    let fits = |d: f64| {
        let eye = [0.0, d * el.sin(), d * el.cos()];
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    let v = [sx * hx - eye[0], sy * ext - eye[1], sz * hz - eye[2]];
                    let z = v[0] * fwd[0] + v[1] * fwd[1] + v[2] * fwd[2];
                    if z <= 0.1 {
                        return false;
                    }
                    let y = v[0] * up[0] + v[1] * up[1] + v[2] * up[2];
                    if v[0].abs() > tx * z || y.abs() > ty * z {
                        return false;
                    }
                }
            }
        }
        true
    };
    let (mut lo, mut hi) = (0.0, 10.0 * big_r / (30f64.to_radians()).sin() + 10.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if fits(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let eye = Vec3::new(0.0, (hi * el.sin()) as f32, (hi * el.cos()) as f32);
    let far = (4.0 * (hi + big_r)).max(1000.0) as f32;
    let camera = Camera::look_at(eye, Vec3::ZERO, Vec3::Y, 60.0, 0.1, far);
    let light = Vec3::new(-1.0, 0.8, 0.5).normalize() * (2.0 * big_r as f32 + 10.0);
    RenderScene::new(vec![Light::white(light)], 0.15, camera)
}

fn grey() -> Material {
    Material {
        color: Color::grey(0.8),
        ..Material::default()
    }
}

fn spheres(n: usize) -> RenderScene {
    let (pts, cols, rows) = grid(n, 2.5);
    let mut scene = protocol_scene(cols, rows, 2.5, 1.0);
    let sphere = Arc::new(konstrukt_mesh::uv_sphere(1.0, 60, 60));
    for (k, (x, z)) in pts.into_iter().enumerate() {
        let t = Transform::new(Vec3::new(x, 0.0, z), Default::default(), Vec3::ONE);
        scene.push(k as u32, sphere.clone(), t, grey(), None);
    }
    scene
}

fn cubes(n: usize) -> RenderScene {
    let (pts, cols, rows) = grid(n, 2.0);
    let mut scene = protocol_scene(cols, rows, 2.0, 0.87);
    let cube: Arc<Mesh> = Arc::new(konstrukt_mesh::cube());
    for (k, (x, z)) in pts.into_iter().enumerate() {
        let t = Transform::new(Vec3::new(x, 0.0, z), Default::default(), Vec3::ONE);
        scene.push(k as u32, cube.clone(), t, grey(), None);
    }
    scene
}

fn study(c: &mut Criterion, name: &str, counts: &[usize], make: fn(usize) -> RenderScene) {
    let mut group = c.benchmark_group(name);
    group.sample_size(20);
    let settings = RenderSettings::new(WIDTH, HEIGHT);
    for &n in counts {
        let scene = make(n);
        group.throughput(Throughput::Elements(scene.triangle_count() as u64));
        let mut raster = Rasterizer::new();
        group.bench_with_input(BenchmarkId::from_parameter(n), &scene, |b, scene| {
            b.iter(|| {
                raster.render(scene, &Overlay::none(), &settings);
            })
        });
    }
    group.finish();
}

fn studies(c: &mut Criterion) {
    study(c, "spheres", &[1, 2, 4, 8, 16], spheres);
    study(c, "cubes", &[1, 10, 100, 259], cubes);
}

criterion_group!(benches, studies);
criterion_main!(benches);
