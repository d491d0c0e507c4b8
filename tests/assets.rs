//! The bundled textures and demo scenes in `assets/`: the textures are exactly what the
//! generators below draw, and every demo scene opens, has no overlapping or floating
//! part, and renders in both renderers.
//!
//! `UPDATE_ASSETS=1 cargo test --test assets` redraws the textures and rebuilds
//! `assets/scenes/textured.json` by placing its parts through phantoms with the
//! command line, as a user would. (`assets/scenes/castle.json` is the built-in demo,
//! checked and rewritten by the binary's own unit test.)

mod common;

use common::{ok, ok_json, root, s};
use image::{Rgb, RgbImage};
use konstrukt_testkit::Scratch;
use std::path::{Path, PathBuf};

fn assets(rel: &str) -> PathBuf {
    root().join("assets").join(rel)
}

fn updating() -> bool {
    std::env::var_os("UPDATE_ASSETS").is_some()
}

/// An 8×8 checkerboard of warm yellow and blue, 64×64 pixels.
fn checker() -> RgbImage {
    RgbImage::from_fn(64, 64, |x, y| {
        if (x / 8 + y / 8) % 2 == 0 {
            Rgb([240, 200, 60])
        } else {
            Rgb([50, 90, 200])
        }
    })
}

/// Red bricks in offset rows with grey mortar, 128×64 pixels (4 rows of 4 bricks).
fn bricks() -> RgbImage {
    RgbImage::from_fn(128, 64, |x, y| {
        let row = y / 16;
        let shifted = (x + if row % 2 == 1 { 16 } else { 0 }) % 128;
        let mortar = y % 16 < 2 || shifted % 32 < 2;
        if mortar {
            Rgb([200, 200, 190])
        } else {
            // A little variation per brick, so the pattern does not look printed.
            let brick = (shifted / 32 + row * 5) % 3;
            let r = [170u8, 185, 155][brick as usize];
            Rgb([r, 60, 45])
        }
    })
}

fn png_bytes(img: &RgbImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .expect("encode PNG");
    bytes
}

#[test]
fn textures_match_their_generators() {
    for (name, img) in [("checker.png", checker()), ("bricks.png", bricks())] {
        let path = assets("textures").join(name);
        if updating() {
            std::fs::create_dir_all(assets("textures")).expect("textures folder");
            std::fs::write(&path, png_bytes(&img)).expect("write texture");
        }
        let have = image::open(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (run with UPDATE_ASSETS=1)", path.display()))
            .into_rgb8();
        assert!(
            have == img,
            "{} differs from its generator; run with UPDATE_ASSETS=1",
            path.display()
        );
    }
}

/// Places `part` scaled by `scale` at the phantom nearest `at` (within 0.3; the first
/// part of a scene goes to the origin), with a colour and optionally a texture.
fn place(scene: &Path, part: &str, scale: &str, at: [f64; 3], color: &str, texture: Option<&str>) {
    let list = ok_json(&[
        "phantoms",
        s(scene),
        "--part",
        part,
        "--scale",
        scale,
        "--json",
    ]);
    let phantoms = list["phantoms"].as_array().expect("phantoms");
    let mut args = vec!["place", s(scene), "--part", part, "--scale", scale];
    let index;
    if !phantoms.is_empty() {
        let distance = |p: &serde_json::Value| {
            (0..3)
                .map(|k| (p["translation"][k].as_f64().expect("xyz") - at[k]).powi(2))
                .sum::<f64>()
        };
        let best = phantoms
            .iter()
            .min_by(|a, b| distance(a).total_cmp(&distance(b)))
            .expect("a phantom");
        assert!(
            distance(best) < 0.09,
            "no phantom of {part} at {at:?}: nearest {}",
            best["translation"]
        );
        index = best["index"].to_string();
        args.extend(["--at", index.as_str()]);
    }
    args.extend(["--color", color]);
    if let Some(t) = texture {
        args.extend(["--texture", t]);
    }
    args.extend(["-o", s(scene)]);
    ok(&args);
}

/// A checkered plate with a brick wall, a tower with a cone roof, and a ball.
fn build_textured(scene: &Path) {
    let tex = |name: &str| assets("textures").join(name);
    let (checker, bricks) = (tex("checker.png"), tex("bricks.png"));
    let (checker, bricks) = (s(&checker), s(&bricks));
    ok(&["new", "-o", s(scene)]);
    place(
        scene,
        "cube",
        "5,0.25,5",
        [0.0; 3],
        "#ffffff",
        Some(checker),
    );
    // A wall of three bricked blocks along the back of the plate.
    for x in [-1.0, 0.0, 1.0] {
        place(
            scene,
            "cube",
            "1,1,0.5",
            [x, 0.625, -1.75],
            "#ffffff",
            Some(bricks),
        );
    }
    place(
        scene,
        "cube",
        "1,1,0.5",
        [0.0, 1.625, -1.75],
        "#ffffff",
        Some(bricks),
    );
    // A round tower with a cone roof at the front left.
    place(
        scene,
        "cylinder",
        "1,1.5,1",
        [-1.0, 0.875, 1.0],
        "#d9d0c0",
        None,
    );
    place(
        scene,
        "cone",
        "1.2,1,1.2",
        [-1.0, 2.125, 1.0],
        "#b03020",
        None,
    );
    // A pyramid and a ball at the front right.
    place(scene, "pyramid", "1", [1.0, 0.625, 1.0], "#40a050", None);
    place(scene, "sphere", "0.8", [1.0, 0.525, -0.5], "#3070e0", None);
}

#[test]
fn the_textured_scene_is_built_by_placing_through_phantoms() {
    let path = assets("scenes/textured.json");
    if updating() {
        std::fs::create_dir_all(assets("scenes")).expect("scenes folder");
        // Built in place: the scene file keeps its texture paths relative to its
        // folder (`../textures/...`).
        build_textured(&path);
        // The command line has no camera command: the view is set through the crate.
        let mut scene = konstrukt_scene::Scene::load(&path).expect("built scene");
        scene.camera = konstrukt_math::Camera::look_at(
            konstrukt_math::glam::Vec3::new(5.0, 4.3, 6.8),
            konstrukt_math::glam::Vec3::new(0.0, 0.7, 0.0),
            konstrukt_math::glam::Vec3::Y,
            45.0,
            0.1,
            1000.0,
        );
        scene.save(&path).expect("save scene");
    }
    let v = ok_json(&["check", s(&path)]);
    assert_eq!(v["parts"], 9, "{v}");
    let text = std::fs::read_to_string(&path).expect("scene");
    assert!(
        text.contains("\"../textures/bricks.png\""),
        "relative texture paths"
    );
}

#[test]
fn every_demo_scene_opens_checks_clean_and_renders() {
    let dir = Scratch::new("assets-render");
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(assets("scenes"))
        .expect("assets/scenes")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    scenes.sort();
    assert!(scenes.len() >= 2, "{scenes:?}");
    for scene in &scenes {
        let v = ok_json(&["check", s(scene)]);
        assert_eq!(v["overlaps"], serde_json::json!([]), "{}", scene.display());
        assert_eq!(v["floating"], serde_json::json!([]), "{}", scene.display());
        for mode in ["raster", "trace"] {
            let out = dir.join(format!("{mode}.png"));
            ok(&[
                "render",
                s(scene),
                "--mode",
                mode,
                "--width",
                "96",
                "--height",
                "64",
                "-o",
                s(&out),
            ]);
            let img = image::open(&out).expect("PNG").into_rgb8();
            let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
            assert!(
                colours.len() > 50,
                "{} in {mode}: only {} colours",
                scene.display(),
                colours.len()
            );
        }
    }
}
