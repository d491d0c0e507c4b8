//! End-to-end tests of `konstrukt inspect` and of the command line's error contract:
//! one line on stderr naming the file, exit code 1, nothing on stdout.

mod common;

use common::{data, run as konstrukt};
use std::path::Path;

fn inspect(path: &Path) -> serde_json::Value {
    let out = konstrukt(&["inspect", path.to_str().expect("utf-8 path")]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).expect("utf-8");
    assert_eq!(stdout.lines().count(), 1, "one JSON line");
    serde_json::from_str(&stdout).expect("JSON")
}

#[test]
fn inspect_gives_the_real_meshes_triangle_counts() {
    let cases = [
        ("stanford-bunny.obj", 69_451, false, false),
        ("ogre.obj", 124_008, false, false),
        ("beast.obj", 64_618, false, true),
        ("teapot.obj", 6_320, false, false),
        ("suzanne.obj", 968, true, false),
        ("spot.obj", 5_856, false, true),
    ];
    for (file, tris, normals, uvs) in cases {
        let v = inspect(&data(&format!("meshes/{file}")));
        assert_eq!(v["triangles"], tris, "{file}");
        assert_eq!(v["has_normals"], normals, "{file}");
        assert_eq!(v["has_uvs"], uvs, "{file}");
        assert!(v["vertices"].as_u64().expect("count") > 0);
        let min = v["bounds"]["min"].as_array().expect("min");
        let max = v["bounds"]["max"].as_array().expect("max");
        for k in 0..3 {
            assert!(min[k].as_f64() < max[k].as_f64(), "{file}");
        }
    }
}

#[test]
fn inspect_of_the_standard_sphere() {
    let parts = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/parts");
    let v = inspect(&parts.join("sphere.obj"));
    assert_eq!(v["triangles"], 7080);
    assert_eq!(v["has_normals"], true);
    assert_eq!(v["has_uvs"], true);
    assert_eq!(v["bounds"]["min"][1], -0.5);
    assert_eq!(v["bounds"]["max"][1], 0.5);
    // No flat region: the bounding box's six faces stand in.
    assert_eq!(v["attach_faces"], 6);
}

#[test]
fn inspect_counts_attach_faces_of_the_standard_parts() {
    let parts = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/parts");
    for (file, faces) in [
        ("cube.obj", 6),
        ("cylinder.obj", 2),
        ("cone.obj", 1),
        ("pyramid.obj", 5),
    ] {
        let v = inspect(&parts.join(file));
        assert_eq!(v["attach_faces"], faces, "{file}");
    }
}

#[test]
fn inspect_gives_one_line_errors_for_every_bad_file() {
    let files = [
        ("missing.obj", "no such file"),
        ("directory.obj", "is a directory"),
        ("empty.obj", "no triangles"),
        ("no_triangles.obj", "no triangles"),
        ("binary.obj", "not a text file"),
        ("random_bytes.obj", "not a text file"),
        ("index_zero.obj", "line 4: face index 0"),
        ("index_out_of_range.obj", "line 4: face refers to vertex 4"),
        (
            "negative_out_of_range.obj",
            "line 4: face refers to vertex -4",
        ),
        ("nan.obj", "line 2: coordinate `nan`"),
        ("inf.obj", "line 2: coordinate `inf`"),
        ("beyond_f32.obj", "line 2: coordinate `1e39`"),
        ("bad_number.obj", "line 2: `one` is not a number"),
    ];
    for (file, problem) in files {
        let path = data(&format!("bad/{file}"));
        let out = konstrukt(&["inspect", path.to_str().expect("utf-8")]);
        let line = common::failed_naming(&out, file);
        assert!(line.contains(problem), "{file}: {line}");
    }
}

#[test]
fn triangle_limit_is_configurable() {
    let out = common::command(["inspect", common::s(&data("meshes/teapot.obj"))])
        .env("KONSTRUKT_MAX_TRIANGLES", "1000")
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("6320 triangles is more than the limit of 1000"),
        "{stderr}"
    );
}

#[test]
fn usage_errors_do_not_panic() {
    let out = konstrukt(&["inspect"]);
    assert_eq!(out.status.code(), Some(2), "clap's usage error");
    let out = konstrukt(&["frobnicate", "x"]);
    assert!(!out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
}

#[test]
fn the_editor_without_a_display_says_so_and_exits_2() {
    // common::command runs it without DISPLAY and WAYLAND_DISPLAY.
    let out = common::command::<[&str; 0], &str>([])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = konstrukt_testkit::printed_line(&stderr)
        .unwrap_or_else(|| panic!("one printable line expected: {stderr:?}"));
    assert!(
        line.contains("no display") && line.contains("konstrukt render"),
        "{line}"
    );
    assert!(out.stdout.is_empty());
}
