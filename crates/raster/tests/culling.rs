//! Culling changes nothing but the work: with frustum and occlusion culling on, every
//! frame is the same bytes (colour, depth, part ids, phantoms) as with them off, on
//! real LDraw models and made-up scenes, from outside, from inside parts and with parts
//! half off screen; and the counters say that culling did skip meshes where it must.

use konstrukt_ldraw::{Library, Limits};
use konstrukt_math::glam::{Quat, Vec3};
use konstrukt_math::{Camera, Color, Transform};
use konstrukt_mesh::{Mesh, StandardPart};
use konstrukt_raster::{Culling, Frame, Rasterizer, RenderSettings, RenderStats, Shading};
use konstrukt_scene::{Assets, Light, Material, Overlay, OverlayPhantom, RenderScene, Scene};
use konstrukt_testkit::workspace_root;
use std::path::Path;
use std::sync::{Arc, OnceLock};

fn library() -> Arc<Library> {
    static LIB: OnceLock<Arc<Library>> = OnceLock::new();
    LIB.get_or_init(|| {
        Arc::new(Library::open(&workspace_root().join("assets/ldraw")).expect("starter library"))
    })
    .clone()
}

/// A real model against the starter library, as the editor opens it.
fn ldraw(file: &str) -> RenderScene {
    let lib = library();
    let model = lib
        .load_model(
            &workspace_root().join("tests/data/ldraw").join(file),
            &Limits::default(),
        )
        .expect("the model loads");
    render_scene(lib, &model)
}

/// A model written out as LDraw text, against the starter library.
fn ldraw_text(text: &str) -> RenderScene {
    let lib = library();
    let model = lib
        .load_model_bytes(
            text.as_bytes(),
            Path::new("test.ldr"),
            None,
            &Limits::default(),
        )
        .expect("the model loads");
    render_scene(lib, &model)
}

fn render_scene(lib: Arc<Library>, model: &konstrukt_ldraw::Model) -> RenderScene {
    let mut assets = Assets::new(workspace_root().join("assets/parts"));
    assets.set_library(lib);
    let (scene, _) = Scene::from_ldraw(model, &mut assets);
    RenderScene::from_scene(&scene, &mut assets).expect("renders")
}

/// Draws `scene` with culling on and off; asserts the frames are equal and returns the
/// stats of the culled frame.
fn same(
    what: &str,
    scene: &RenderScene,
    overlay: &Overlay,
    settings: RenderSettings,
) -> RenderStats {
    let mut on = Rasterizer::new();
    let culled: Frame = on
        .render(scene, overlay, &settings.with_culling(Culling::ALL))
        .clone();
    let stats = on.stats();
    let mut off = Rasterizer::new();
    let all = off
        .render(scene, overlay, &settings.with_culling(Culling::NONE))
        .clone();
    assert_eq!(off.stats().frustum_culled + off.stats().occlusion_culled, 0);
    assert_eq!(off.stats().triangles_drawn, off.stats().triangles);
    if culled != all {
        let differ = culled
            .rgba()
            .chunks(4)
            .zip(all.rgba().chunks(4))
            .filter(|(a, b)| a != b)
            .count();
        panic!("{what}: culling changed the frame ({differ} pixels of colour differ; {stats:?})");
    }
    assert_eq!(stats.meshes, off.stats().meshes);
    assert!(
        stats.triangles_drawn <= stats.triangles,
        "{what}: {stats:?}"
    );
    stats
}

fn settings() -> RenderSettings {
    RenderSettings::new(320, 200)
}

#[test]
fn the_castle_is_the_same_with_culling_and_hides_some_of_itself() {
    let scene = ldraw("6080 - Kings Castle.mpd");
    let stats = same("castle", &scene, &Overlay::none(), settings());
    assert!(stats.occlusion_culled > 0, "{stats:?}");
    assert!(stats.triangles_drawn < stats.triangles, "{stats:?}");
    // Supersampled and flat-shaded: other sample grids, other margins.
    let s = settings().with_ssaa(2).with_shading(Shading::Flat);
    same("castle ssaa 2 flat", &scene, &Overlay::none(), s);
}

#[test]
fn models_seen_close_up_and_from_inside_are_the_same() {
    for file in [
        "6080 - Kings Castle.mpd",
        "4016-1 - Racer.ldr",
        "1682-1 - Space Shuttle.mpd",
    ] {
        let mut scene = ldraw(file);
        let bounds = scene.bounds();
        let centre = bounds.center();
        let size = bounds.size().length();
        let fov = scene.camera.vfov_deg;
        // Close up on one corner: most of the model is off screen.
        scene.camera = Camera::look_at(
            centre + (bounds.max - centre) * 0.9 + Vec3::new(0.0, -0.2, 0.3) * size,
            bounds.max,
            Vec3::NEG_Y,
            fov,
            size * 0.001,
            size * 10.0,
        );
        let stats = same(
            &format!("{file} close up"),
            &scene,
            &Overlay::none(),
            settings(),
        );
        assert!(stats.frustum_culled > 0, "{file}: {stats:?}");
        // From inside parts: the eye at the centre of some part's box, looking across.
        for k in [0, scene.instances.len() / 3, scene.instances.len() / 2] {
            let inst = &scene.instances[k];
            let b = scene.meshes[inst.mesh]
                .bounds()
                .transformed(&inst.transform.matrix());
            scene.camera = Camera::look_at(
                b.center(),
                centre + Vec3::new(1.0, 0.0, 0.0),
                Vec3::NEG_Y,
                fov,
                size * 0.0001,
                size * 10.0,
            );
            same(
                &format!("{file} inside part {k}"),
                &scene,
                &Overlay::none(),
                settings(),
            );
        }
    }
}

fn material(c: Color) -> Material {
    Material {
        color: c,
        ..Material::default()
    }
}

/// A `n × n` wall of unit cubes at depth `z`, facing +Z, ids from `first`.
fn wall(scene: &mut RenderScene, cube: &Arc<Mesh>, n: i32, z: f32, first: u32, color: Color) {
    for y in 0..n {
        for x in 0..n {
            let at = Vec3::new(
                x as f32 - n as f32 / 2.0 + 0.5,
                y as f32 - n as f32 / 2.0 + 0.5,
                z,
            );
            let id = first + (y * n + x) as u32;
            scene.push(
                id,
                cube.clone(),
                Transform::new(at, Quat::IDENTITY, Vec3::ONE),
                material(color),
                None,
            );
        }
    }
}

fn front_camera() -> Camera {
    Camera::look_at(
        Vec3::new(0.0, 0.0, 6.0),
        Vec3::ZERO,
        Vec3::Y,
        50.0,
        0.1,
        100.0,
    )
}

#[test]
fn a_wall_hides_the_wall_behind_it() {
    let cube = Arc::new(StandardPart::Cube.generate());
    let mut scene = RenderScene::new(
        vec![Light::white(Vec3::new(3.0, 4.0, 8.0))],
        0.2,
        front_camera(),
    );
    // A solid front wall much wider than the view, and a small wall well behind it.
    wall(&mut scene, &cube, 24, 0.0, 0, Color::rgb(0.8, 0.2, 0.2));
    wall(&mut scene, &cube, 4, -5.0, 1000, Color::rgb(0.2, 0.8, 0.2));
    let stats = same("walls", &scene, &Overlay::none(), settings());
    assert!(stats.frustum_culled > 0, "{stats:?}");
    // Every cube of the back wall is behind the front one.
    assert!(stats.occlusion_culled >= 16, "{stats:?}");
    // Translucent front wall: nothing behind it may be culled, and nothing is.
    let mut glass = scene.clone();
    for inst in glass.instances.iter_mut().filter(|i| i.part < 1000) {
        inst.material.transparency = 0.5;
    }
    let stats = same("glass wall", &glass, &Overlay::none(), settings());
    assert_eq!(stats.occlusion_culled, 0, "{stats:?}");
}

#[test]
fn off_screen_parts_are_counted_and_phantoms_are_kept() {
    let cube = Arc::new(StandardPart::Cube.generate());
    let mut scene = RenderScene::new(
        vec![Light::white(Vec3::new(3.0, 4.0, 8.0))],
        0.2,
        front_camera(),
    );
    let m = material(Color::rgb(0.6, 0.6, 0.9));
    let at = |x: f32, y: f32, z: f32| Transform::new(Vec3::new(x, y, z), Quat::IDENTITY, Vec3::ONE);
    scene.push(1, cube.clone(), at(0.0, 0.0, 0.0), m.clone(), None); // in view
    scene.push(2, cube.clone(), at(40.0, 0.0, 0.0), m.clone(), None); // far right
    scene.push(3, cube.clone(), at(0.0, 0.0, 20.0), m.clone(), None); // behind the eye
    scene.push(4, cube.clone(), at(0.0, 0.0, -200.0), m.clone(), None); // beyond far
    scene.push(5, cube.clone(), at(2.9, 0.0, 0.0), m.clone(), None); // half off the edge
    let mut overlay = Overlay::none();
    overlay
        .phantoms
        .push(OverlayPhantom::new(cube.clone(), at(0.0, 40.0, 0.0)));
    overlay.selected = Some(5);
    let stats = same("off screen", &scene, &overlay, settings());
    assert_eq!(stats.meshes, 6);
    assert_eq!(stats.frustum_culled, 3, "{stats:?}");
    assert_eq!(stats.meshes_drawn(), 3);
    assert_eq!(stats.triangles_drawn, 3 * cube.triangle_count());
}

/// A fixed xorshift sequence.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
}

#[test]
fn random_heaps_of_parts_are_the_same() {
    let meshes: Vec<Arc<Mesh>> = [
        StandardPart::Cube,
        StandardPart::Sphere,
        StandardPart::Cone,
        StandardPart::Cylinder,
    ]
    .map(|p| Arc::new(p.generate()))
    .to_vec();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for round in 0..12 {
        let eye = Vec3::new(
            rng.unit() * 8.0 - 4.0,
            rng.unit() * 6.0 - 3.0,
            rng.unit() * 8.0 - 4.0,
        );
        let camera = Camera::look_at(
            eye,
            Vec3::ZERO,
            Vec3::Y,
            40.0 + rng.unit() * 40.0,
            0.05,
            50.0,
        );
        let mut scene =
            RenderScene::new(vec![Light::white(Vec3::new(5.0, 8.0, 3.0))], 0.25, camera);
        for k in 0..150 {
            let mesh = meshes[k % meshes.len()].clone();
            let at = Vec3::new(
                rng.unit() * 6.0 - 3.0,
                rng.unit() * 6.0 - 3.0,
                rng.unit() * 6.0 - 3.0,
            );
            let rot = Quat::from_euler(
                konstrukt_math::glam::EulerRot::XYZ,
                rng.unit() * 6.0,
                rng.unit() * 6.0,
                0.0,
            );
            // Some flat slabs (big occluders), some mirrored.
            let mut scale = Vec3::splat(0.3 + rng.unit() * 1.2);
            if k % 7 == 0 {
                scale = Vec3::new(3.0, 3.0, 0.1);
            }
            if k % 11 == 0 {
                scale.x = -scale.x;
            }
            let mut m = material(Color::rgb(rng.unit(), rng.unit(), rng.unit()));
            if k % 13 == 0 {
                m.transparency = 0.4;
            }
            scene.push(k as u32, mesh, Transform::new(at, rot, scale), m, None);
        }
        let s = if round % 3 == 2 {
            settings().with_ssaa(2)
        } else {
            settings()
        };
        same(&format!("heap {round}"), &scene, &Overlay::none(), s);
    }
}

#[test]
fn the_demo_castle_is_the_same_with_phantoms_and_a_selection() {
    // `assets/scenes/castle.json` is `konstrukt --demo` as a file.
    let scene = Scene::load(&workspace_root().join("assets/scenes/castle.json")).expect("castle");
    let mut assets = Assets::new(workspace_root().join("assets/parts"));
    let mut rs = RenderScene::from_scene(&scene, &mut assets).expect("renders");
    let cube = Arc::new(StandardPart::Cube.generate());
    let mut overlay = Overlay::none();
    let centre = rs.bounds().center();
    overlay.phantoms.push(OverlayPhantom::new(
        cube,
        Transform::new(centre, Quat::IDENTITY, Vec3::ONE),
    ));
    overlay.selected = rs.instances.first().map(|i| i.part);
    overlay.show_lights = true;
    same("demo", &rs, &overlay, settings());
    same("demo ssaa 4", &rs, &overlay, settings().with_ssaa(4));
    // From behind and below the castle, close.
    let b = rs.bounds();
    rs.camera = Camera::look_at(
        centre - Vec3::new(0.0, b.size().y * 0.4, b.size().z * 0.6),
        centre,
        Vec3::Y,
        70.0,
        0.01,
        1000.0,
    );
    same("demo from behind", &rs, &overlay, settings());
}

/// Two 2×4 bricks, one on the other (LDraw's -Y is up), and a camera at `eye` (in
/// LDraw units, the model's frame) looking at the pair.
fn stacked_bricks(eye: Vec3) -> RenderScene {
    let mut scene = ldraw_text(
        "1 4 0 0 0 1 0 0 0 1 0 0 0 1 3001.dat\n1 1 0 -24 0 1 0 0 0 1 0 0 0 1 3001.dat\n",
    );
    assert_eq!(scene.instances.len(), 2);
    let bounds = scene.bounds();
    let size = bounds.size().length();
    let centre = bounds.center();
    scene.camera = Camera::look_at(
        centre + eye.normalize() * size * 1.3,
        centre,
        Vec3::Y,
        scene.camera.vfov_deg,
        size * 0.01,
        size * 10.0,
    );
    scene
}

#[test]
fn the_studs_under_a_brick_are_culled_and_the_picture_stays() {
    // From the side and a little above: the lower brick's studs are inside the upper
    // brick, its tubes inside itself; both bricks show, so no whole mesh is culled.
    for (k, eye) in [
        Vec3::new(1.0, 0.6, 2.0),
        Vec3::new(-2.0, 0.3, -1.0),
        Vec3::new(0.5, 2.0, 0.2),
    ]
    .into_iter()
    .enumerate()
    {
        let scene = stacked_bricks(eye);
        let stats = same(
            &format!("stacked {k}"),
            &scene,
            &Overlay::none(),
            settings(),
        );
        assert_eq!(stats.meshes_drawn(), 2, "{stats:?}");
        assert!(stats.clusters > 2, "{stats:?}");
        // The same clusters and lines from every view: all of the lower brick's studs
        // with their edges. The depth planes of the faces of a stud's box that face
        // the eye lie behind the upper brick's walls wherever the box shows, though its
        // nearest corner is in front of some of them (tested against that corner
        // alone, 33 to 35 of the 52 clusters went, and 592 to 624 lines were drawn).
        assert!(stats.clusters_culled >= 38, "view {k}: {stats:?}");
        assert!(stats.lines_drawn <= 432, "view {k}: {stats:?}");
        assert!(
            stats.triangles_drawn < stats.triangles,
            "view {k}: {stats:?}"
        );
        // The hidden studs' edges go with them.
        assert!(stats.lines_drawn < stats.lines, "view {k}: {stats:?}");
        // Each brick alone, from the same eye, draws more than it does in the stack:
        // the upper brick hides the lower one's studs, the lower one the upper one's
        // tubes (seen from above) or nothing (seen from the side: the upper brick's
        // tubes are hidden inside itself either way).
        let alone = |keep: usize| {
            let mut one = scene.clone();
            one.instances = vec![one.instances[keep].clone()];
            same(&format!("alone {k}"), &one, &Overlay::none(), settings())
        };
        let (lower, upper) = (alone(0), alone(1));
        assert!(
            stats.triangles_drawn < lower.triangles_drawn + upper.triangles_drawn,
            "view {k}: {stats:?}, lower {lower:?}, upper {upper:?}"
        );
        let s = settings().with_ssaa(2).with_shading(Shading::Flat);
        same(
            &format!("stacked {k} ssaa 2 flat"),
            &scene,
            &Overlay::none(),
            s,
        );
    }
}

#[test]
fn a_brick_seen_from_above_hides_its_tubes_and_from_below_shows_them() {
    let above = stacked_bricks(Vec3::new(0.2, 3.0, 0.4));
    let stats = same("from above", &above, &Overlay::none(), settings());
    // The upper brick's tubes and the lower brick's studs and tubes: more than half
    // of the clusters, and a third of the triangles.
    assert!(
        stats.clusters_culled * 2 > stats.clusters,
        "from above: {stats:?}"
    );
    assert!(
        stats.triangles_drawn * 3 < stats.triangles * 2,
        "from above: {stats:?}"
    );
    // From below the tubes of the lower brick show: less is culled, and the picture
    // still stays.
    let below = stacked_bricks(Vec3::new(0.2, -3.0, 0.4));
    let under = same("from below", &below, &Overlay::none(), settings());
    assert!(
        under.triangles_drawn > stats.triangles_drawn,
        "{under:?} {stats:?}"
    );
}

/// A staggered wall of 2×4 bricks, `cols` wide and `rows` high, with a second wall of
/// them behind it, as LDraw text.
fn brick_walls(cols: i32, rows: i32) -> String {
    let mut text = String::new();
    for (wall, z) in [(0, 0), (1, 60)] {
        for r in 0..rows {
            for c in 0..cols {
                let x = c * 80 + (r % 2) * 40;
                let color = [4, 1, 14, 2][((r + c + wall) % 4) as usize];
                text.push_str(&format!(
                    "1 {color} {x} {} {z} 1 0 0 0 1 0 0 0 1 3001.dat\n",
                    -24 * r
                ));
            }
        }
    }
    text
}

#[test]
fn a_wall_of_small_bricks_is_the_same_and_culls_lines() {
    // Bricks some 12 samples long, as in the benchmark's view of a brick model: the
    // studs are a sample or two, the lines of the wall behind are hidden, and runs of
    // lines are tested with a margin of half a line's width and a sample.
    let mut scene = ldraw_text(&brick_walls(6, 6));
    let bounds = scene.bounds();
    let centre = bounds.center();
    let size = bounds.size().length();
    for (k, dir) in [Vec3::new(0.3, 0.5, -1.0), Vec3::new(-0.2, 0.8, -0.6)]
        .into_iter()
        .enumerate()
    {
        scene.camera = Camera::look_at(
            centre + dir.normalize() * size * 1.6,
            centre,
            Vec3::Y,
            40.0,
            size * 0.01,
            size * 10.0,
        );
        let stats = same(&format!("walls {k}"), &scene, &Overlay::none(), settings());
        // The back wall's lines and the hidden studs': a third of the lines or more.
        assert!(
            stats.lines_drawn * 3 < stats.lines * 2,
            "view {k}: {stats:?}"
        );
        assert!(stats.clusters_culled > 0, "view {k}: {stats:?}");
        same(
            &format!("walls {k} ssaa 2"),
            &scene,
            &Overlay::none(),
            settings().with_ssaa(2),
        );
    }
}
