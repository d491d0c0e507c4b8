//! The loader on real meshes (copied into `tests/data/meshes/` with their provenance)
//! and on hand-made bad files: the right counts, the right errors, never a panic.

use konstrukt_mesh::{MeshError, load_obj};
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(rel)
}

#[test]
fn real_meshes_have_the_triangle_counts_of_their_readme() {
    let cases = [
        ("stanford-bunny.obj", 69_451),
        ("ogre.obj", 124_008),
        ("beast.obj", 64_618),
        ("teapot.obj", 6_320),
        ("suzanne.obj", 968),
        ("spot.obj", 5_856),
    ];
    for (file, triangles) in cases {
        let m = load_obj(&data(&format!("meshes/{file}"))).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.triangle_count(), triangles, "{file}");
        assert!(m.is_consistent(), "{file}");
        // Only suzanne ships normals; the others get generated unit normals.
        assert_eq!(m.normals_given, file == "suzanne.obj", "{file}");
        assert!(
            m.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-4),
            "{file}"
        );
    }
}

#[test]
fn spot_keeps_its_uvs_and_beast_its_uvs_across_polygons() {
    let spot = load_obj(&data("meshes/spot.obj")).expect("spot loads");
    assert!(spot.has_uvs());
    // The file's UVs lie in (just about) the unit square; every one of its 3,225 `vt`
    // values survives loading.
    let near_unit = |v: f32| (-0.1..=1.1).contains(&v);
    assert!(spot.uvs.iter().all(|t| near_unit(t.x) && near_unit(t.y)));
    let distinct: std::collections::HashSet<_> = spot
        .uvs
        .iter()
        .map(|t| (t.x.to_bits(), t.y.to_bits()))
        .collect();
    assert_eq!(distinct.len(), 3225);
    let beast = load_obj(&data("meshes/beast.obj")).expect("beast loads");
    assert!(beast.has_uvs());
}

#[test]
fn suzanne_quads_are_triangulated() {
    let text = std::fs::read_to_string(data("meshes/suzanne.obj")).expect("read");
    let quads = text
        .lines()
        .filter(|l| l.starts_with("f ") && l.split_whitespace().count() == 5)
        .count();
    assert!(quads > 0, "suzanne has quads");
    let m = load_obj(&data("meshes/suzanne.obj")).expect("loads");
    assert_eq!(m.triangle_count(), 968);
}

#[test]
fn smooth_normals_point_outward_on_a_closed_mesh() {
    // On spot (closed, outward-wound) the generated normals agree with the faces.
    let m = load_obj(&data("meshes/spot.obj")).expect("loads");
    let agree = (0..m.triangle_count())
        .filter(|&t| {
            let n = m.face_cross(t);
            m.indices[t]
                .iter()
                .all(|&i| m.normals[i as usize].dot(n) > 0.0)
        })
        .count();
    assert!(agree as f64 > 0.99 * m.triangle_count() as f64, "{agree}");
}

#[test]
fn each_bad_file_gives_its_error() {
    let err = |f: &str| load_obj(&data(&format!("bad/{f}"))).expect_err(f);
    assert!(matches!(err("missing.obj"), MeshError::NotFound { .. }));
    assert!(matches!(
        err("directory.obj"),
        MeshError::IsDirectory { .. }
    ));
    assert!(matches!(err("empty.obj"), MeshError::NoTriangles { .. }));
    assert!(matches!(
        err("no_triangles.obj"),
        MeshError::NoTriangles { .. }
    ));
    assert!(matches!(
        err("binary.obj"),
        MeshError::NotText { line: 3, .. }
    ));
    assert!(matches!(err("random_bytes.obj"), MeshError::NotText { .. }));
    assert!(matches!(
        err("index_zero.obj"),
        MeshError::ZeroIndex { line: 4, .. }
    ));
    assert!(matches!(
        err("index_out_of_range.obj"),
        MeshError::IndexOutOfRange {
            line: 4,
            index: 4,
            count: 3,
            ..
        }
    ));
    assert!(matches!(
        err("negative_out_of_range.obj"),
        MeshError::IndexOutOfRange {
            line: 4,
            index: -4,
            ..
        }
    ));
    assert!(matches!(
        err("nan.obj"),
        MeshError::NonFinite { line: 2, .. }
    ));
    assert!(matches!(
        err("inf.obj"),
        MeshError::NonFinite { line: 2, .. }
    ));
    assert!(matches!(
        err("beyond_f32.obj"),
        MeshError::NonFinite { line: 2, .. }
    ));
    assert!(matches!(
        err("bad_number.obj"),
        MeshError::Parse { line: Some(2), .. }
    ));
    for f in [
        "missing.obj",
        "directory.obj",
        "nan.obj",
        "random_bytes.obj",
    ] {
        let msg = err(f).to_string();
        assert!(msg.contains(f) && !msg.contains('\n'), "{msg}");
    }
}
