//! Pictures of the design view: golden images of every shading mode, a texture,
//! supersampling and phantoms; exact coverage through the whole pipeline, near-plane
//! clipping, picking, a brute-force oracle for the binning, and thread independence.
//!
//! Golden images live in `tests/golden/raster/` at the workspace root and are compared
//! by `konstrukt_testkit::golden`'s rule with a tolerance of 2 (8-bit units) per channel
//! on every pixel. `UPDATE_GOLDEN=1 cargo test` re-blesses them; a missing golden fails
//! the test.

use konstrukt_math::glam::{Quat, Vec2, Vec3};
use konstrukt_math::{Camera, Color, Transform};
use konstrukt_mesh::{Mesh, StandardPart, Texture};
use konstrukt_raster::{Frame, NO_PART, Rasterizer, RenderSettings, Shading};
use konstrukt_scene::{Light, Material, Overlay, OverlayPhantom, Pick, RenderScene};
use konstrukt_testkit::golden::{self, Tolerance};
use std::sync::Arc;

/// Every channel within 2 of the golden, on every pixel (`konstrukt_testkit::golden`).
const TOLERANCE: Tolerance = Tolerance::per_channel(2);

/// Compares `frame` with `tests/golden/raster/<name>.png`.
fn check_golden(name: &str, frame: &Frame) {
    let (w, h) = (frame.width(), frame.height());
    golden::check_rgba(&format!("raster/{name}"), w, h, frame.rgba(), TOLERANCE);
}

fn part(p: StandardPart) -> Arc<Mesh> {
    Arc::new(p.generate())
}

fn material(c: Color) -> Material {
    Material {
        color: c,
        ..Material::default()
    }
}

fn at(x: f32, y: f32, z: f32) -> Transform {
    Transform::new(Vec3::new(x, y, z), Quat::IDENTITY, Vec3::ONE)
}

/// Four standard parts in four colours under a white and an orange light.
fn still_life() -> RenderScene {
    let camera = Camera::look_at(
        Vec3::new(1.9, 1.5, 2.7),
        Vec3::new(0.0, 0.05, -0.2),
        Vec3::Y,
        50.0,
        0.1,
        100.0,
    );
    let lights = vec![
        Light {
            position: Vec3::new(4.0, 6.0, 5.0),
            color: Color::WHITE,
            intensity: 0.8,
        },
        Light {
            position: Vec3::new(-5.0, 2.0, 1.0),
            color: Color::rgb(1.0, 0.6, 0.2),
            intensity: 0.6,
        },
    ];
    let mut s = RenderScene::new(lights, 0.15, camera);
    s.push(
        0,
        part(StandardPart::Cube),
        at(0.0, 0.0, 0.0),
        material(Color::rgb(0.9, 0.2, 0.15)),
        None,
    );
    s.push(
        1,
        part(StandardPart::Sphere),
        at(1.1, 0.0, 0.0),
        material(Color::rgb(0.2, 0.4, 0.95)),
        None,
    );
    s.push(
        2,
        part(StandardPart::Cone),
        at(-1.1, 0.0, 0.2),
        material(Color::rgb(0.2, 0.8, 0.3)),
        None,
    );
    s.push(
        3,
        part(StandardPart::Cylinder),
        at(0.0, 0.0, -1.2),
        material(Color::rgb(0.95, 0.85, 0.2)),
        None,
    );
    s
}

fn draw(scene: &RenderScene, overlay: &Overlay, settings: RenderSettings) -> Frame {
    konstrukt_raster::render(scene, overlay, &settings)
}

#[test]
fn golden_gouraud() {
    let f = draw(&still_life(), &Overlay::none(), RenderSettings::new(64, 48));
    check_golden("gouraud", &f);
}

#[test]
fn golden_flat() {
    let settings = RenderSettings::new(64, 48).with_shading(Shading::Flat);
    let f = draw(&still_life(), &Overlay::none(), settings);
    check_golden("flat", &f);
    // Flat shading gives every face of the cube one colour: few distinct colours there.
    let g = draw(&still_life(), &Overlay::none(), RenderSettings::new(64, 48));
    assert_ne!(f.rgba(), g.rgba());
}

#[test]
fn golden_supersampling() {
    let s = still_life();
    let one = draw(&s, &Overlay::none(), RenderSettings::new(64, 48));
    for n in [2, 4] {
        let f = draw(
            &s,
            &Overlay::none(),
            RenderSettings::new(64, 48).with_ssaa(n),
        );
        check_golden(&format!("ssaa{n}"), &f);
        // Edges get in-between colours; the picture stays the same picture.
        let differing = f
            .rgba()
            .chunks(4)
            .zip(one.rgba().chunks(4))
            .filter(|(a, b)| a != b)
            .count();
        assert!(differing > 50 && differing < 64 * 48 / 2, "{differing}");
        let same_id = f
            .ids()
            .iter()
            .zip(one.ids())
            .filter(|(a, b)| a == b)
            .count();
        assert!(
            same_id > 64 * 48 * 95 / 100,
            "{same_id} pixels pick the same part"
        );
    }
}

fn checker() -> Arc<Texture> {
    let (w, h) = (4, 4);
    let texels = (0..w * h)
        .map(|i| {
            if (i % w + i / w) % 2 == 0 {
                Color::WHITE
            } else {
                Color::rgb(0.1, 0.2, 0.7)
            }
        })
        .collect();
    Arc::new(Texture::from_texels(w, h, texels))
}

fn textured_cube() -> RenderScene {
    let camera = Camera::look_at(
        Vec3::new(1.0, 0.8, 1.25),
        Vec3::ZERO,
        Vec3::Y,
        60.0,
        0.1,
        100.0,
    );
    let mut s = RenderScene::new(vec![Light::white(Vec3::new(3.0, 4.0, 5.0))], 0.3, camera);
    let t = Transform::from_euler_degrees(Vec3::ZERO, Vec3::new(0.0, 20.0, 0.0), Vec3::ONE);
    s.push(
        0,
        part(StandardPart::Cube),
        t,
        material(Color::rgb(1.0, 0.9, 0.8)),
        Some(checker()),
    );
    s
}

#[test]
fn golden_texture() {
    let f = draw(
        &textured_cube(),
        &Overlay::none(),
        RenderSettings::new(64, 48),
    );
    check_golden("texture", &f);
    // Both checker colours show.
    let blue = f
        .rgba()
        .chunks(4)
        .filter(|p| p[2] as i32 > p[0] as i32 + 40)
        .count();
    let light = f
        .rgba()
        .chunks(4)
        .filter(|p| p[0] > 150 && p[1] > 150)
        .count();
    assert!(blue > 100 && light > 100, "{blue} blue, {light} light");
}

#[test]
fn perspective_correct_uvs_keep_checker_lines_straight() {
    // A floor seen at a grazing angle, left half of its texture white, right half
    // black. Perspective-correct, the boundary u = 0.5 is the floor's midline x = 0,
    // which projects onto the image's centre column in every row. Affine interpolation
    // would bend it along the quad's diagonal, by several pixels in the far rows.
    let camera = Camera::look_at(
        Vec3::new(0.0, 0.6, 2.0),
        Vec3::new(0.0, 0.0, -2.0),
        Vec3::Y,
        60.0,
        0.1,
        100.0,
    );
    let mut s = RenderScene::new(vec![], 1.0, camera);
    let floor = Mesh {
        positions: vec![
            Vec3::new(-2.0, 0.0, 1.0),
            Vec3::new(2.0, 0.0, 1.0),
            Vec3::new(2.0, 0.0, -8.0),
            Vec3::new(-2.0, 0.0, -8.0),
        ],
        normals: vec![Vec3::Y; 4],
        uvs: vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        normals_given: true,
        ..Default::default()
    };
    let texels = (0..32)
        .map(|i| if i < 16 { Color::WHITE } else { Color::BLACK })
        .collect();
    let tex = Texture::from_texels(32, 1, texels);
    s.push(
        0,
        Arc::new(floor),
        Transform::IDENTITY,
        material(Color::WHITE),
        Some(Arc::new(tex)),
    );
    let (w, h) = (64u32, 48u32);
    let f = draw(&s, &Overlay::none(), RenderSettings::new(w, h));
    let mut rows = 0;
    for y in 0..h {
        let lum: Vec<i32> = (0..w).map(|x| f.pixel(x, y)[0] as i32).collect();
        let lit: Vec<u32> = (0..w).filter(|&x| f.part_at(x, y).is_some()).collect();
        if lit.len() < 8 {
            continue; // above the floor's far edge
        }
        // Where the row falls through half brightness, between the lit pixels.
        let crossing = (lit[0]..*lit.last().expect("lit"))
            .find(|&x| lum[x as usize] >= 128 && lum[x as usize + 1] < 128)
            .expect("a light-to-dark boundary");
        assert!(
            (31..=32).contains(&crossing),
            "row {y}: boundary at column {crossing}"
        );
        rows += 1;
    }
    assert!(rows > 15, "{rows} rows of floor");
}

#[test]
fn golden_phantoms_outline_and_light_markers() {
    let camera = Camera::look_at(
        Vec3::new(2.5, 2.5, 3.5),
        Vec3::new(0.0, 0.4, 0.0),
        Vec3::Y,
        55.0,
        0.1,
        100.0,
    );
    let mut s = RenderScene::new(vec![Light::white(Vec3::new(-0.8, 1.6, 1.5))], 0.2, camera);
    let cube = part(StandardPart::Cube);
    s.push(
        5,
        cube.clone(),
        at(0.0, 0.0, 0.0),
        material(Color::rgb(0.3, 0.6, 0.9)),
        None,
    );
    s.push(
        6,
        part(StandardPart::Pyramid),
        at(0.0, 1.0, 0.0),
        material(Color::rgb(0.9, 0.5, 0.2)),
        None,
    );
    let phantom = |t: Transform, highlighted| OverlayPhantom {
        mesh: cube.clone(),
        transform: t,
        color: Color::rgb(0.9, 0.9, 0.3),
        highlighted,
    };
    let overlay = Overlay {
        phantoms: vec![
            phantom(at(1.0, 0.0, 0.0), true),
            phantom(at(-1.0, 0.0, 0.0), false),
            phantom(at(0.0, 0.0, 1.0), false),
        ],
        selected: Some(5),
        show_lights: true,
    };
    let f = draw(&s, &overlay, RenderSettings::new(64, 48));
    check_golden("phantoms", &f);
    let f2 = draw(&s, &overlay, RenderSettings::new(64, 48).with_ssaa(2));
    check_golden("phantoms_ssaa2", &f2);

    // Phantoms never hide a part from picking, and are picked themselves.
    let plain = draw(&s, &Overlay::none(), RenderSettings::new(64, 48));
    assert_eq!(f.ids(), plain.ids());
    assert_eq!(f.depth(), plain.depth());
    let phantom_pixels: Vec<usize> = (0..64 * 48)
        .filter_map(|i| f.phantom_at(i % 64, i / 64))
        .collect();
    for k in 0..3 {
        assert!(phantom_pixels.contains(&k), "phantom {k} is seen somewhere");
    }
    // Where a phantom is seen over the background, the colour is a blend: neither the
    // background nor the phantom's full colour.
    let over_bg = (0..64 * 48u32)
        .find(|&i| f.phantom_at(i % 64, i / 64) == Some(1) && f.part_at(i % 64, i / 64).is_none())
        .expect("phantom 1 shows against the background");
    let p = f.pixel(over_bg % 64, over_bg / 64);
    assert!(p[0] > 10 && p[0] < 200, "{p:?}");
    // The outline is drawn just outside the selected part.
    let outlined = f
        .rgba()
        .chunks(4)
        .filter(|p| *p == [255, 160, 20, 255])
        .count();
    assert!(outlined > 20, "{outlined} outline pixels");
}

#[test]
fn a_face_on_square_covers_exactly_its_pixel_rectangle() {
    // Camera at z = 1 looking down −Z with a 90° field of view on a 64×64 image: the
    // plane z = 0 maps x ∈ [−1, 1] onto pixels 0..64, so a square of half-size 33/64
    // has its corners on pixel centres 15.5 and 48.5. The top-left rule puts the
    // centres on its left and top edges inside and those on its right and bottom edges
    // outside: columns and rows 15..48, exactly 33×33 pixels.
    let camera = Camera::look_at(
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::ZERO,
        Vec3::Y,
        90.0,
        0.1,
        10.0,
    );
    let h = 33.0 / 64.0;
    let quad = Mesh {
        positions: vec![
            Vec3::new(-h, -h, 0.0),
            Vec3::new(h, -h, 0.0),
            Vec3::new(h, h, 0.0),
            Vec3::new(-h, h, 0.0),
        ],
        normals: vec![Vec3::Z; 4],
        uvs: vec![],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        normals_given: true,
        ..Default::default()
    };
    let mut s = RenderScene::new(vec![], 1.0, camera);
    s.push(
        3,
        Arc::new(quad),
        Transform::IDENTITY,
        material(Color::WHITE),
        None,
    );
    let f = draw(&s, &Overlay::none(), RenderSettings::new(64, 64));
    for y in 0..64 {
        for x in 0..64 {
            let inside = (15..48).contains(&x) && (15..48).contains(&y);
            assert_eq!(f.part_at(x, y), inside.then_some(3), "pixel ({x}, {y})");
        }
    }
    assert_eq!(f.pixel(15, 15), [255, 255, 255, 255]);
}

#[test]
fn triangles_through_the_near_plane_are_clipped_not_dropped() {
    // A floor from behind the camera to far ahead: several of its triangles have
    // corners behind the eye. Clipped, it covers every pixel below the horizon and
    // none above; dropped triangles would leave holes, and unclipped ones would wrap
    // around through infinity above the horizon.
    let camera = Camera::look_at(
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 1.0, -10.0),
        Vec3::Y,
        70.0,
        0.1,
        1000.0,
    );
    let (n, size) = (8usize, 400.0f32);
    let mut floor = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            let x = -size + 2.0 * size * i as f32 / n as f32;
            let z = -size + 2.0 * size * j as f32 / n as f32;
            floor.positions.push(Vec3::new(x, 0.0, z));
            floor.normals.push(Vec3::Y);
        }
    }
    let idx = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    for j in 0..n {
        for i in 0..n {
            floor
                .indices
                .push([idx(i, j), idx(i, j + 1), idx(i + 1, j + 1)]);
            floor
                .indices
                .push([idx(i, j), idx(i + 1, j + 1), idx(i + 1, j)]);
        }
    }
    let mut s = RenderScene::new(vec![], 0.5, camera);
    s.push(
        1,
        Arc::new(floor),
        Transform::IDENTITY,
        material(Color::WHITE),
        None,
    );
    let (w, h) = (80u32, 60u32);
    let f = draw(&s, &Overlay::none(), RenderSettings::new(w, h));
    // The floor's far edge at 400 units is 1 unit below the eye: it projects just
    // below the horizon row, h/2.
    for y in 0..h {
        for x in 0..w {
            let got = f.part_at(x, y);
            if y > h / 2 {
                assert_eq!(got, Some(1), "hole below the horizon at ({x}, {y})");
            } else if y < h / 2 {
                assert_eq!(got, None, "floor drawn above the horizon at ({x}, {y})");
            }
        }
    }
    // Depth grows towards the horizon.
    assert!(f.depth_at(40, 59) < f.depth_at(40, 40));
}

/// Many parts in a grid, overlapping, some mirrored, some with textures, plus phantoms.
fn busy_scene() -> (RenderScene, Overlay) {
    let camera = Camera::look_at(
        Vec3::new(2.0, 2.6, 3.6),
        Vec3::new(0.0, -0.2, 0.0),
        Vec3::Y,
        60.0,
        0.1,
        100.0,
    );
    let lights = vec![
        Light::white(Vec3::new(4.0, 8.0, 4.0)),
        Light {
            position: Vec3::new(-6.0, 2.0, -1.0),
            color: Color::rgb(0.3, 0.5, 1.0),
            intensity: 0.7,
        },
    ];
    let mut s = RenderScene::new(lights, 0.1, camera);
    let tex = checker();
    for (k, p) in StandardPart::ALL.iter().cycle().take(25).enumerate() {
        let (x, z) = ((k % 5) as f32 * 0.9 - 1.8, (k / 5) as f32 * 0.9 - 1.8);
        let mut t = Transform::from_euler_degrees(
            Vec3::new(x, 0.0, z),
            Vec3::new(k as f32 * 13.0, k as f32 * 29.0, 0.0),
            Vec3::splat(1.0 + (k % 3) as f32 * 0.2),
        );
        if k % 7 == 3 {
            t.scale.x = -t.scale.x; // mirrored
        }
        let c = Color::rgb((k % 3) as f32 * 0.4 + 0.2, (k % 4) as f32 * 0.25, 0.6);
        let texture = (k % 4 == 1).then(|| tex.clone());
        s.push(k as u32, part(*p), t, material(c), texture);
    }
    let overlay = Overlay {
        phantoms: (0..3)
            .map(|k| OverlayPhantom {
                mesh: part(StandardPart::Cube),
                transform: at(k as f32 - 1.0, 1.0, 0.5),
                color: Color::rgb(0.9, 0.9, 0.2),
                highlighted: k == 1,
            })
            .collect(),
        selected: Some(7),
        show_lights: true,
    };
    (s, overlay)
}

#[test]
fn the_same_bytes_on_one_two_and_three_threads() {
    let (s, overlay) = busy_scene();
    let render_on = |threads: usize, settings: RenderSettings| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut r = Rasterizer::new();
            r.render(&s, &overlay, &settings);
            // A second frame through the same buffers must not see the first.
            r.render(&s, &overlay, &settings).clone()
        })
    };
    for settings in [
        RenderSettings::new(160, 120),
        RenderSettings::new(97, 61)
            .with_ssaa(2)
            .with_shading(Shading::Flat),
    ] {
        let one = render_on(1, settings);
        for threads in [2, 3] {
            let other = render_on(threads, settings);
            assert!(
                one == other,
                "{threads} threads differ from one ({settings:?})"
            );
        }
        let drawn = one.ids().iter().filter(|&&id| id != NO_PART).count();
        assert!(
            drawn > one.ids().len() / 5,
            "{drawn} pixels drawn ({settings:?})"
        );
    }
}

#[test]
fn a_frame_without_part_ids_has_the_same_colour_and_depth() {
    // The busy scene (textures, mirrored parts, phantoms: the blended fill too), twice
    // through one rasterizer: without part ids the colour and depth are the same
    // bytes, the ids are gone and nothing is picked; a selection or supersampling
    // keeps them, since the outline and the box filter read them.
    let (s, mut overlay) = busy_scene();
    overlay.selected = None;
    let mut with = Rasterizer::new();
    let mut without = Rasterizer::new();
    for settings in [
        RenderSettings::new(160, 120),
        RenderSettings::new(97, 61).with_shading(Shading::Flat),
    ] {
        let want = with.render(&s, &overlay, &settings).clone();
        for _ in 0..2 {
            let got = without.render(&s, &overlay, &settings.with_part_ids(false));
            assert_eq!(got.rgba(), want.rgba(), "{settings:?}");
            let bits = |f: &Frame| f.depth().iter().map(|d| d.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(got), bits(&want), "{settings:?}");
            assert!(got.ids().is_empty());
            let shown = want.ids().iter().position(|&id| id != NO_PART);
            let i = shown.expect("some part drawn") as u32;
            let (x, y) = (i % want.width(), i / want.width());
            assert!(want.part_at(x, y).is_some());
            assert_eq!(got.part_at(x, y), None);
        }
    }
    let mut kept = |overlay: &Overlay, settings: RenderSettings| {
        let got = without
            .render(&s, overlay, &settings.with_part_ids(false))
            .clone();
        let want = with.render(&s, overlay, &settings).clone();
        assert!(got == want, "{settings:?}");
        assert!(!got.ids().is_empty());
    };
    kept(&overlay, RenderSettings::new(97, 61).with_ssaa(2));
    overlay.selected = Some(7);
    kept(&overlay, RenderSettings::new(160, 120));
}

#[test]
fn golden_busy_overlapping_parts() {
    let (s, overlay) = busy_scene();
    check_golden("busy", &draw(&s, &overlay, RenderSettings::new(96, 72)));
}

#[test]
fn picking_through_the_trait_answers_what_is_nearest() {
    // The oracle: the same scene with every phantom turned into an opaque part of id
    // 1000 + its index, drawn after the parts as phantoms are. Where that shows a
    // phantom, the overlay frame must pick that phantom; where it shows a part or
    // nothing, no phantom. Parts are picked as without the overlay. Back faces are
    // culled in both, as phantoms always are.
    let (s, overlay) = busy_scene();
    let mut solid = s.clone();
    for (k, p) in overlay.phantoms.iter().enumerate() {
        solid.push(
            1000 + k as u32,
            p.mesh.clone(),
            p.transform,
            material(p.color),
            None,
        );
    }
    for ssaa in [1, 2] {
        let settings = RenderSettings {
            cull_back_faces: true,
            ..RenderSettings::new(96, 72).with_ssaa(ssaa)
        };
        let f = draw(&s, &overlay, settings);
        let plain = draw(&s, &Overlay::none(), settings);
        let oracle = draw(&solid, &Overlay::none(), settings);
        let pick: &dyn Pick = &f;
        let (mut parts, mut phantoms) = (0, 0);
        for y in 0..72 {
            for x in 0..96 {
                let want_phantom = oracle
                    .part_at(x, y)
                    .and_then(|id| id.checked_sub(1000))
                    .map(|k| k as usize);
                assert_eq!(
                    pick.phantom_at(x, y),
                    want_phantom,
                    "phantom at ({x}, {y}), ssaa {ssaa}"
                );
                assert_eq!(
                    pick.part_at(x, y),
                    plain.part_at(x, y),
                    "part at ({x}, {y}), ssaa {ssaa}"
                );
                parts += pick.part_at(x, y).is_some() as u32;
                phantoms += want_phantom.is_some() as u32;
            }
        }
        assert!(
            parts > 1000 && phantoms > 100,
            "{parts} parts, {phantoms} phantoms"
        );
        assert_eq!((pick.part_at(96, 0), pick.phantom_at(0, 72)), (None, None));
    }
}

/// Projects a point to pixel coordinates and window depth, as the pipeline does.
fn to_window(cam: &Camera, w: u32, h: u32, p: Vec3) -> Option<Vec3> {
    let m = Camera::viewport_matrix(w, h) * cam.view_projection(w, h);
    let c = m * p.extend(1.0);
    (c.w > cam.near).then(|| c.truncate() / c.w)
}

#[test]
fn binning_and_bands_agree_with_a_brute_force_rasterizer() {
    // The oracle: for every pixel, every triangle of every part in order, tested in f64
    // with the nearest one kept. It must pick the same part as the binned, banded
    // rasterizer except where a pixel centre lies within a hair of an edge or two
    // surfaces are within a hair in depth (where rounding may decide either way).
    let (s, _) = busy_scene();
    let (w, h) = (96u32, 72u32);
    let f = draw(&s, &Overlay::none(), RenderSettings::new(w, h));
    let mut best = vec![(f64::INFINITY, NO_PART, false); (w * h) as usize];
    for inst in &s.instances {
        let mesh = &s.meshes[inst.mesh];
        let win: Vec<Option<Vec3>> = mesh
            .positions
            .iter()
            .map(|&p| to_window(&s.camera, w, h, inst.transform.transform_point(p)))
            .collect();
        for tri in &mesh.indices {
            let [Some(a), Some(b), Some(c)] = tri.map(|i| win[i as usize]) else {
                continue; // no part of this scene reaches the near plane
            };
            let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
            let area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
            if area.abs() < 1e-12 {
                continue;
            }
            for y in 0..h {
                for x in 0..w {
                    let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                    let e = |p: konstrukt_math::glam::DVec3, q: konstrukt_math::glam::DVec3| {
                        ((q.x - p.x) * (py - p.y) - (q.y - p.y) * (px - p.x)) / area
                    };
                    let (l0, l1, l2) = (e(b, c), e(c, a), e(a, b));
                    // Distances in pixels from the centre to the three edge lines.
                    let d = [
                        l0 * area.abs() / (c - b).truncate().length(),
                        l1 * area.abs() / (a - c).truncate().length(),
                        l2 * area.abs() / (b - a).truncate().length(),
                    ];
                    let near_edge = d.iter().fold(f64::INFINITY, |m, &v| m.min(v));
                    let slot = &mut best[(y * w + x) as usize];
                    if near_edge < -0.004 {
                        continue;
                    }
                    if near_edge < 0.004 {
                        slot.2 = true; // on an edge: either side may win
                        if near_edge < 0.0 {
                            continue;
                        }
                    }
                    let z = l0 * a.z + l1 * b.z + l2 * c.z;
                    if (z - slot.0).abs() < 1e-5 {
                        slot.2 = true;
                    }
                    if z < slot.0 {
                        (slot.0, slot.1) = (z, inst.part);
                    }
                }
            }
        }
    }
    let mut checked = 0;
    for (i, &(_, want, ambiguous)) in best.iter().enumerate() {
        if ambiguous {
            continue;
        }
        checked += 1;
        assert_eq!(
            f.ids()[i],
            want,
            "pixel ({}, {})",
            i as u32 % w,
            i as u32 / w
        );
    }
    assert!(
        checked > (w * h) as usize * 8 / 10,
        "{checked} unambiguous pixels"
    );
}
