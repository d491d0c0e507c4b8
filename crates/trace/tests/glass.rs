//! A glass block standing on a plate, as in the demo castle: its faces must render
//! smoothly, without isolated dark or plate-coloured pixels where refracted rays meet
//! the bottom face that touches the plate, or bounce inside until the depth limit.

use konstrukt_math::glam::{Quat, Vec3};
use konstrukt_math::{Camera, Color, Transform};
use konstrukt_mesh::StandardPart;
use konstrukt_scene::{Light, Material, RenderScene};
use konstrukt_trace::{GeometrySettings, Image, RenderOptions, SceneAccel, ShadeSettings, render};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

const BACKGROUND: Color = Color::rgb(0.55, 0.6, 0.7);
const WIDTH: u32 = 200;
const HEIGHT: u32 = 150;

/// The demo's plate (top at y = 0.1) and its glass block resting on it, with the
/// demo's material, lights and ambient level; `eye` looks at the block.
fn glass_on_plate(eye: Vec3) -> RenderScene {
    let cube = Arc::new(StandardPart::Cube.generate());
    let camera = Camera::look_at(eye, Vec3::new(0.0, 0.5, 0.0), Vec3::Y, 40.0, 0.1, 100.0);
    let lights = vec![
        Light::white(Vec3::new(6.0, 10.0, 8.0)),
        Light {
            position: Vec3::new(-7.0, 6.0, 3.0),
            color: Color::rgb(1.0, 0.85, 0.7),
            intensity: 0.4,
        },
    ];
    let mut rs = RenderScene::new(lights, 0.2, camera);
    let plate = Material {
        color: Color::rgb(0.35, 0.6, 0.3),
        ..Material::default()
    };
    let at = |c: Vec3, s: Vec3| Transform::new(c, Quat::IDENTITY, s);
    rs.push(
        0,
        cube.clone(),
        at(Vec3::ZERO, Vec3::new(6.0, 0.2, 6.0)),
        plate,
        None,
    );
    let glass = Material {
        color: Color::rgb(0.85, 0.93, 1.0),
        specular: 0.9,
        shininess: 200.0,
        reflectivity: 0.05,
        transparency: 0.8,
        ior: 1.5,
        ..Material::default()
    };
    rs.push(
        1,
        cube,
        at(Vec3::new(0.0, 0.6, 0.0), Vec3::ONE),
        glass,
        None,
    );
    rs
}

fn render_scene(rs: &RenderScene) -> (SceneAccel, Image) {
    let accel = SceneAccel::new(rs, &GeometrySettings::default());
    let options = RenderOptions {
        shade: ShadeSettings {
            background: BACKGROUND,
            ..ShadeSettings::default()
        },
        ..RenderOptions::new(WIDTH, HEIGHT)
    };
    let image = render(&accel, &options, &AtomicBool::new(false), |_| {}).expect("not cancelled");
    (accel, image)
}

/// Which face of the block (by its outward normal's axis and sign, `0..6`) the primary
/// ray through each pixel centre lands on, `None` off the block.
fn block_faces(accel: &SceneAccel, camera: &Camera) -> Vec<Option<usize>> {
    let rays = camera.ray_generator(WIDTH, HEIGHT);
    let mut out = Vec::with_capacity((WIDTH * HEIGHT) as usize);
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            let r = rays.ray(x as f32 + 0.5, y as f32 + 0.5);
            let (o, d) = (r.origin.into(), r.dir.into());
            let face = accel
                .closest(o, d, f32::INFINITY)
                .filter(|h| accel.part_of(h) == 1)
                .map(|h| {
                    let n = accel.surface(o, d, &h).geometric;
                    let a = n.abs();
                    let axis = if a.x >= a.y && a.x >= a.z {
                        0
                    } else if a.y >= a.z {
                        1
                    } else {
                        2
                    };
                    axis * 2 + usize::from(n[axis] < 0.0)
                });
            out.push(face);
        }
    }
    out
}

/// Pixels inside a face of the block (all eight neighbours on the same face) that stand
/// out from their neighbourhood: farther than `threshold` (0..255, any channel) from
/// the brightest and the darkest of its four direct neighbours alike, or from both of
/// the neighbours along a row or a column. An edge in the picture seen through the
/// glass leaves a pixel close to one side; a speckle is far from both.
fn speckles(image: &Image, faces: &[Option<usize>], threshold: i32) -> Vec<(u32, u32, usize)> {
    let px = |x: u32, y: u32| {
        let p = image.pixel(x, y);
        [p[0] as i32, p[1] as i32, p[2] as i32]
    };
    let dist = |a: [i32; 3], b: [i32; 3]| (0..3).map(|k| (a[k] - b[k]).abs()).max().unwrap_or(0);
    let mut out = Vec::new();
    for y in 1..HEIGHT - 1 {
        for x in 1..WIDTH - 1 {
            let Some(face) = faces[(y * WIDTH + x) as usize] else {
                continue;
            };
            let inside = (-1i32..=1).all(|dy| {
                (-1i32..=1).all(|dx| {
                    let i = ((y as i32 + dy) as u32 * WIDTH + (x as i32 + dx) as u32) as usize;
                    faces[i] == Some(face)
                })
            });
            if !inside {
                continue;
            }
            let c = px(x, y);
            let (l, r, u, d) = (px(x - 1, y), px(x + 1, y), px(x, y - 1), px(x, y + 1));
            let row = dist(c, l) > threshold && dist(c, r) > threshold;
            let column = dist(c, u) > threshold && dist(c, d) > threshold;
            if row || column {
                out.push((x, y, face));
            }
        }
    }
    out
}

#[test]
fn a_glass_block_on_a_plate_has_no_speckles() {
    // Seen from above (the top face, through which the plate shows), and from lower
    // down (the side faces and the base, where rays bounce inside).
    for eye in [Vec3::new(2.0, 3.2, 2.6), Vec3::new(2.6, 1.0, 3.0)] {
        let rs = glass_on_plate(eye);
        let (accel, image) = render_scene(&rs);
        let faces = block_faces(&accel, &rs.camera);
        let on_block = faces.iter().filter(|f| f.is_some()).count();
        assert!(
            on_block > 2000,
            "the block fills the view: {on_block} pixels"
        );
        let top = faces.iter().filter(|f| **f == Some(2)).count();
        if eye.y > 2.0 {
            assert!(top > 500, "the top face is in view: {top} pixels");
        }
        let bad = speckles(&image, &faces, 24);
        assert!(
            bad.is_empty(),
            "eye {eye}: {} speckled pixels on the block's faces, the first {:?}",
            bad.len(),
            &bad[..bad.len().min(8)]
        );
    }
}

#[test]
fn the_speckle_finder_finds_speckles() {
    // The check above must be able to fail: salt and pepper on a smooth image.
    let mut image = Image::new(WIDTH, HEIGHT);
    for (i, p) in image.rgba.chunks_exact_mut(4).enumerate() {
        let x = (i as u32 % WIDTH) as u8;
        p.copy_from_slice(&[100 + x / 4, 120, 140, 255]);
    }
    let faces = vec![Some(2); (WIDTH * HEIGHT) as usize];
    assert!(
        speckles(&image, &faces, 24).is_empty(),
        "a smooth ramp is clean"
    );
    for (x, y) in [(10u32, 10u32), (50, 70), (120, 33)] {
        let i = ((y * WIDTH + x) * 4) as usize;
        image.rgba[i..i + 3].copy_from_slice(&[0, 0, 0]);
    }
    assert_eq!(speckles(&image, &faces, 24).len(), 3);
}
