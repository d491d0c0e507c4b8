//! Normals made for OBJ files that have none: flat faces and sharp edges where faces
//! meet at a crease (a box's corners, a stud's rim), smooth across shallow edges (a
//! stud's side); the benchmark's smooth rule on request.

use konstrukt_math::glam::Vec3;
use konstrukt_mesh::{LoadOptions, Mesh, MissingNormals, parse_obj, parse_obj_normals};
use std::fmt::Write as _;
use std::path::Path;

const CUBE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
                    f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

/// A stud as an exporter writes it without normals: 16 side quads of radius 0.3 and
/// height 0.2, and a cap of 16 triangles around a centre.
fn stud() -> String {
    let n = 16;
    let mut s = String::new();
    for y in [0.0, 0.2] {
        for i in 0..n {
            let a = std::f32::consts::TAU * i as f32 / n as f32;
            let _ = writeln!(s, "v {} {y} {}", 0.3 * a.cos(), -0.3 * a.sin());
        }
    }
    s.push_str("v 0 0.2 0\n");
    for i in 0..n {
        let j = (i + 1) % n;
        let _ = writeln!(s, "f {} {} {} {}", i + 1, j + 1, n + j + 1, n + i + 1);
        let _ = writeln!(s, "f {} {} {}", 2 * n + 1, n + i + 1, n + j + 1);
    }
    s
}

fn load(text: &str, missing: MissingNormals) -> Mesh {
    parse_obj_normals(
        text.as_bytes(),
        Path::new("t.obj"),
        &LoadOptions::default(),
        missing,
    )
    .expect("loads")
}

fn unit_face(m: &Mesh, t: usize) -> Vec3 {
    m.face_cross(t).normalize()
}

#[test]
fn a_cube_without_normals_has_flat_faces() {
    let m = parse_obj(
        CUBE.as_bytes(),
        Path::new("cube.obj"),
        &LoadOptions::default(),
    )
    .expect("loads");
    assert!(!m.normals_given);
    assert!(m.is_consistent());
    assert_eq!(m.triangle_count(), 12);
    assert_eq!(
        m.vertex_count(),
        24,
        "each corner split into one vertex per face"
    );
    for t in 0..12 {
        for &v in &m.indices[t] {
            let n = m.normals[v as usize];
            assert!((n - unit_face(&m, t)).length() < 1e-6, "triangle {t}: {n}");
        }
    }
    // The benchmark's rule keeps the old pillow: one normal per corner, leaning into
    // all three faces there.
    let smooth = load(CUBE, MissingNormals::Smooth);
    assert_eq!(smooth.vertex_count(), 8);
    let d = smooth.normals[0];
    assert!(d.x < -0.3 && d.y < -0.3 && d.z < -0.3, "{d}");
}

#[test]
fn a_stud_without_normals_has_a_sharp_rim_and_a_round_side() {
    let m = load(&stud(), MissingNormals::default());
    assert!(m.is_consistent());
    assert_eq!(m.triangle_count(), 48);
    let mut rim = 0;
    for t in 0..m.triangle_count() {
        let face = unit_face(&m, t);
        for &v in &m.indices[t] {
            let (p, n) = (m.positions[v as usize], m.normals[v as usize]);
            if face.y > 0.99 {
                // The cap is flat up to its rim.
                assert!((n - Vec3::Y).length() < 1e-6, "cap corner at {p}: {n}");
                rim += usize::from(p.x != 0.0 || p.z != 0.0);
            } else {
                // The side is round: the normal is horizontal, between the two faces
                // at the corner (within 11.25° of the radius), not either face's own.
                let radial = Vec3::new(p.x, 0.0, p.z).normalize();
                assert!(n.y.abs() < 1e-6, "side corner at {p}: {n}");
                assert!(n.dot(radial) > 11.25f32.to_radians().cos(), "{p}: {n}");
                assert!(n.dot(face) < 0.999, "smooth, not flat, at {p}: {n}");
            }
        }
    }
    assert_eq!(rim, 32, "both rim corners of every cap triangle");
    // 16 bottom, 16 rim points on the side, 16 on the cap, the centre.
    assert_eq!(m.vertex_count(), 49);

    // Smoothing over everything rounds the rim off: the cap's corners there lean out.
    let pillow = load(&stud(), MissingNormals::Smooth);
    let rim = (0..pillow.vertex_count())
        .find(|&v| pillow.positions[v] == Vec3::new(0.3, 0.2, 0.0))
        .expect("a rim vertex");
    let rim_normal = pillow.normals[rim];
    assert!(rim_normal.y < 0.9 && rim_normal.y > 0.1, "{rim_normal}");
}

#[test]
fn shallow_folds_stay_smooth_and_uvs_survive_the_split() {
    // Two quads folded by 20° share an edge: smooth. With UVs, a third quad folded
    // by 90° splits the shared vertices, and each copy keeps its UV.
    let (s, c) = 20f32.to_radians().sin_cos();
    let text = format!(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 {y} {s}\nv 1 {y} {s}\nv 0 0 1\nv 1 0 1\n\
         vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0 2\nvt 1 2\nvt 0 3\nvt 1 3\n\
         f 1/1 2/2 3/3 4/4\nf 4/4 3/3 6/6 5/5\nf 1/1 7/7 8/8 2/2\n",
        y = 1.0 + c,
    );
    let m = load(&text, MissingNormals::default());
    assert!(m.is_consistent());
    assert!(m.has_uvs());
    // The 20° fold at y = 1 is smooth: one normal for the two quads there.
    let at = |p: Vec3| -> Vec<usize> {
        (0..m.vertex_count())
            .filter(|&v| (m.positions[v] - p).length() < 1e-6)
            .collect()
    };
    assert_eq!(at(Vec3::new(0.0, 1.0, 0.0)).len(), 1, "smooth across 20°");
    // The 90° fold at y = 0 is sharp: two vertices there, with the same UV.
    let corner = at(Vec3::ZERO);
    assert_eq!(corner.len(), 2, "sharp across 90°");
    assert_eq!(m.uvs[corner[0]], m.uvs[corner[1]]);
    assert!(m.normals[corner[0]].dot(m.normals[corner[1]]).abs() < 1e-5);
}
