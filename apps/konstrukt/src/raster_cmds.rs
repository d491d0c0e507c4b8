//! `konstrukt render --mode raster` and `konstrukt bench raster`: glue between the
//! command line and `konstrukt-raster`.

use crate::bench::{ProtocolCamera, load_mesh, median_min, round3};
use crate::cli::{BenchArgs, RenderArgs, ShadingArg};
use crate::output::{check_writable, write_png};
use anyhow::{Context, Result};
use konstrukt_math::Color;
use konstrukt_math::glam::Vec3;
use konstrukt_raster::{
    Culling, MAX_SAMPLES_PER_SIDE, Rasterizer, RenderSettings, RenderStats, STUD_CAP_PIXELS,
    STUD_LOD_PIXELS, Shading,
};
use konstrukt_scene::{Light, Material, Overlay, RenderScene};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// `konstrukt render … --mode raster`: one still image of the design view.
pub fn render(args: &RenderArgs) -> Result<()> {
    check_writable(&args.output)?;
    anyhow::ensure!(
        args.width * args.ssaa <= MAX_SAMPLES_PER_SIDE
            && args.height * args.ssaa <= MAX_SAMPLES_PER_SIDE,
        "{}×{} at --ssaa {} is too large: width and height times ssaa may be at most {}",
        args.width,
        args.height,
        args.ssaa,
        MAX_SAMPLES_PER_SIDE
    );
    let scene = crate::scene_cmds::load_render_scene(
        args.scene.as_deref(),
        args.demo,
        args.width as f32 / args.height as f32,
    )?;
    let settings = RenderSettings {
        ssaa: args.ssaa,
        shading: match args.shading {
            ShadingArg::Gouraud => Shading::Gouraud,
            ShadingArg::Flat => Shading::Flat,
        },
        background: scene.background,
        ..RenderSettings::new(args.width, args.height)
    };
    let (_, rgba) = crate::with_threads(args.threads, || {
        let mut raster = Rasterizer::new();
        raster
            .render(&scene, &Overlay::none(), &settings)
            .rgba()
            .to_vec()
    })?;
    write_png(&args.output, args.width, args.height, &rgba)
}

/// `konstrukt bench raster`: the benchmark protocol's raster task (docs/BENCHMARKS.md),
/// one JSON line; with `--scene`, the editor's design view of a model instead
/// ([`bench_scene`]).
pub fn bench(args: &BenchArgs) -> Result<()> {
    if let Some(model) = &args.model {
        return bench_scene(args, model);
    }
    if let Some(out) = &args.out {
        check_writable(out)?;
    }
    let cam = ProtocolCamera::load(crate::bench::required(&args.camera, "--camera")?)?;
    let mesh = load_mesh(crate::bench::required(&args.obj, "--obj")?)?;
    anyhow::ensure!(
        cam.width <= MAX_SAMPLES_PER_SIDE && cam.height <= MAX_SAMPLES_PER_SIDE,
        "{}: the rasterizer draws at most {MAX_SAMPLES_PER_SIDE} pixels on a side",
        crate::bench::required(&args.camera, "--camera")?.display()
    );
    let tris = mesh.triangle_count();
    let scene = protocol_scene(&cam, Arc::new(mesh));
    // The protocol draws every triangle: no culling of any kind (the mesh of an OBJ is
    // drawn two-sided in any case). It asks for colour and depth: no part ids.
    let settings = RenderSettings::new(cam.width, cam.height)
        .with_culling(Culling::NONE)
        .with_part_ids(false);
    let (threads, (times, rgba, _)) = time_frames(args, &scene, &settings)?;
    let (median, min) = median_min(&times);
    // The protocol's keys in the protocol's order.
    let line = format!(
        "{{\"task\":\"raster\",\"tris\":{tris},\"width\":{},\"height\":{},\"frames\":{},\
         \"threads\":{threads},\"median_ms\":{},\"min_ms\":{}}}",
        cam.width,
        cam.height,
        times.len(),
        round3(median),
        round3(min),
    );
    if let Some(out) = &args.out {
        write_png(out, cam.width, cam.height, &rgba)
            .with_context(|| format!("{}: cannot write the last frame", out.display()))?;
    }
    crate::output::print_line(line)?;
    Ok(())
}

/// Frame times in ms, the last frame's RGBA and its stats.
type Timed = (Vec<f64>, Vec<u8>, RenderStats);

/// Draws `scene` 3 times untimed, then `args.frames` times timed, on `args.threads`
/// workers: the workers used, the frame times in ms, the last frame and its stats.
fn time_frames(
    args: &BenchArgs,
    scene: &RenderScene,
    settings: &RenderSettings,
) -> Result<(usize, Timed)> {
    let frames = args.frames as usize;
    crate::with_threads(args.threads, || {
        let mut raster = Rasterizer::new();
        let none = Overlay::none();
        for _ in 0..3 {
            raster.render(scene, &none, settings); // warm-up
        }
        let mut times = Vec::with_capacity(frames);
        for _ in 0..frames {
            let t = Instant::now();
            std::hint::black_box(raster.render(scene, &none, settings));
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        (times, raster.frame().rgba().to_vec(), raster.stats())
    })
}

/// `konstrukt bench raster --scene MODEL`: the editor's design view of a model (its
/// colours, edge lines and every kind of culling unless `--no-cull`), framed at
/// 1280×720 or seen through `--camera` (whose light and ambient term then light it),
/// timed as the protocol times its task. One JSON line, with what was drawn of the
/// scene.
fn bench_scene(args: &BenchArgs, model: &Path) -> Result<()> {
    crate::memory::keep_freed_memory(); // as the editor does
    for path in [&args.out, &args.save_camera].into_iter().flatten() {
        check_writable(path)?;
    }
    let cam = args
        .camera
        .as_deref()
        .map(ProtocolCamera::load)
        .transpose()?;
    let (width, height) = cam.as_ref().map_or((1280, 720), |c| (c.width, c.height));
    anyhow::ensure!(
        width <= MAX_SAMPLES_PER_SIDE && height <= MAX_SAMPLES_PER_SIDE,
        "the rasterizer draws at most {MAX_SAMPLES_PER_SIDE} pixels on a side"
    );
    let mut scene =
        crate::scene_cmds::load_render_scene(Some(model), None, width as f32 / height as f32)?;
    if let Some(c) = &cam {
        scene.camera = c.camera();
        scene.lights = vec![Light::white(Vec3::from(c.light))];
        scene.ambient = c.ambient;
    }
    if let Some(path) = &args.save_camera {
        let text = serde_json::to_string(&protocol_camera(&scene, width, height))?;
        konstrukt_scene::write_atomic(path, format!("{text}\n").as_bytes())
            .with_context(|| format!("{}: cannot write the camera", path.display()))?;
    }
    let culling = if args.no_cull {
        Culling::NONE
    } else {
        Culling::ALL
    };
    // The studs' level of detail is part of culling: none with --no-cull.
    let on = !args.no_lod && !args.no_cull;
    let lod = if on {
        args.lod_pixels.unwrap_or(STUD_LOD_PIXELS)
    } else {
        0.0
    };
    let cap = if on {
        args.cap_pixels.unwrap_or(STUD_CAP_PIXELS)
    } else {
        0.0
    };
    let settings = RenderSettings {
        background: scene.background,
        ..RenderSettings::new(width, height)
            .with_culling(culling)
            .with_stud_lod(lod)
            .with_stud_cap(cap)
            .with_skip_inner(!args.keep_inner)
    };
    let (threads, (times, rgba, stats)) = time_frames(args, &scene, &settings)?;
    let (median, min) = median_min(&times);
    let line = serde_json::json!({
        "task": "raster",
        "scene": model.display().to_string(),
        "culling": !args.no_cull,
        "parts": scene.instances.len(),
        "tris": stats.triangles,
        "tris_drawn": stats.triangles_drawn,
        "meshes": stats.meshes,
        "meshes_drawn": stats.meshes_drawn(),
        "frustum_culled": stats.frustum_culled,
        "occlusion_culled": stats.occlusion_culled,
        "clusters": stats.clusters,
        "clusters_culled": stats.clusters_culled,
        "lines": stats.lines,
        "lines_drawn": stats.lines_drawn,
        "stud_lod_px": lod,
        "stud_cap_px": cap,
        "studs_low": stats.studs_low,
        "studs_cap": stats.studs_cap,
        "inner_skipped": stats.inner_skipped,
        "width": width,
        "height": height,
        "frames": times.len(),
        "threads": threads,
        "median_ms": round3(median),
        "min_ms": round3(min),
    });
    if let Some(out) = &args.out {
        write_png(out, width, height, &rgba)
            .with_context(|| format!("{}: cannot write the last frame", out.display()))?;
    }
    crate::output::print_line(line)?;
    Ok(())
}

/// `scene`'s camera, first light and ambient term as a protocol camera file.
fn protocol_camera(scene: &RenderScene, width: u32, height: u32) -> ProtocolCamera {
    let c = &scene.camera;
    let distance = (scene.bounds().center() - c.position).length().max(1.0);
    let target = c.position + c.forward() * distance;
    let up = c.orientation * Vec3::Y;
    let light = scene.lights.first().map_or(c.position, |l| l.position);
    ProtocolCamera {
        eye: c.position.into(),
        target: target.into(),
        up: up.into(),
        vfov_deg: c.vfov_deg,
        width,
        height,
        near: c.near,
        far: c.far,
        light: light.into(),
        ambient: scene.ambient,
    }
}

/// The protocol's scene: the mesh as one part of base colour 0.8, one white point light
/// of intensity 1 (no attenuation, no specular), the ambient term, the camera. The
/// rasterizer's Lambert shading is then exactly `0.8·(ambient + max(0, N·L))`.
fn protocol_scene(cam: &ProtocolCamera, mesh: Arc<konstrukt_mesh::Mesh>) -> RenderScene {
    let light = Light::white(Vec3::from(cam.light));
    let mut scene = RenderScene::new(vec![light], cam.ambient, cam.camera());
    let material = Material {
        color: Color::grey(0.8),
        ..Material::default()
    };
    scene.push(0, mesh, konstrukt_math::Transform::IDENTITY, material, None);
    scene
}
