//! End-to-end tests of `konstrukt bench raster` and `konstrukt render --mode raster`:
//! the protocol's one JSON line, the last frame as a PNG (against a golden image), the
//! same picture on any number of threads, and the error contract (one line on stderr
//! naming the file, exit code 1, no output file left behind).

mod common;

use common::{run as konstrukt, s};
use std::path::{Path, PathBuf};
use std::process::Output;

fn repo(rel: &str) -> PathBuf {
    common::root().join(rel)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("konstrukt-raster-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir.join(name)
}

fn bench(threads: &str, out: &Path) -> serde_json::Value {
    let obj = repo("tests/data/meshes/teapot.obj");
    let cam = repo("tests/data/raster/teapot.json");
    let o = konstrukt(&[
        "bench",
        "raster",
        "--obj",
        s(&obj),
        "--camera",
        s(&cam),
        "--frames",
        "3",
        "--threads",
        threads,
        "--out",
        s(out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8(o.stdout).expect("utf-8");
    assert_eq!(stdout.lines().count(), 1, "exactly one JSON line: {stdout}");
    assert!(
        stdout.starts_with(r#"{"task":"raster","tris":"#),
        "the protocol's key order: {stdout}"
    );
    serde_json::from_str(&stdout).expect("JSON")
}

#[test]
fn bench_raster_prints_the_protocol_line_and_the_last_frame() {
    let out = scratch("teapot.png");
    let v = bench("1", &out);
    let keys: Vec<&str> = v
        .as_object()
        .expect("object")
        .keys()
        .map(String::as_str)
        .collect();
    let mut sorted = keys.clone();
    sorted.sort_unstable();
    assert_eq!(
        sorted,
        [
            "frames",
            "height",
            "median_ms",
            "min_ms",
            "task",
            "threads",
            "tris",
            "width"
        ]
    );
    assert_eq!(v["task"], "raster");
    assert_eq!(v["tris"], 6320);
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(96), Some(72))
    );
    assert_eq!(v["frames"], 3);
    assert_eq!(v["threads"], 1);
    let (median, min) = (v["median_ms"].as_f64(), v["min_ms"].as_f64());
    assert!(
        matches!((median, min), (Some(m), Some(n)) if m >= n && n > 0.0),
        "{v}"
    );

    // The picture: the protocol's grey shading, against a golden image (tolerance 2).
    let img = image::open(&out).expect("a PNG").into_rgba8();
    assert_eq!(img.dimensions(), (96, 72));
    let golden = repo("tests/golden/raster/bench_teapot.png");
    if std::env::var_os("UPDATE_GOLDEN").is_some_and(|v| v == "1") {
        img.save(&golden).expect("write golden");
    }
    let want = image::open(&golden)
        .unwrap_or_else(|e| panic!("{}: {e}; UPDATE_GOLDEN=1 creates it", golden.display()))
        .into_rgba8();
    for (p, q) in img.pixels().zip(want.pixels()) {
        for c in 0..3 {
            assert!(p[c].abs_diff(q[c]) <= 2, "{p:?} vs {q:?}");
        }
        // Grey, opaque, and no brighter than 0.8·(ambient + 1).
        assert!(p[0] == p[1] && p[1] == p[2] && p[3] == 255, "{p:?}");
        assert!(p[0] <= 235, "{p:?}");
    }
    let background = img.pixels().filter(|p| p[0] == 0).count();
    assert!(
        background > 1000 && background < 96 * 72 - 1000,
        "{background}"
    );
}

#[test]
fn bench_raster_draws_the_same_bytes_on_one_and_two_threads() {
    let (a, b) = (scratch("t1.png"), scratch("t2.png"));
    let v1 = bench("1", &a);
    let v2 = bench("2", &b);
    assert_eq!(
        (v1["threads"].as_u64(), v2["threads"].as_u64()),
        (Some(1), Some(2))
    );
    let (pa, pb) = (image::open(&a).expect("png"), image::open(&b).expect("png"));
    assert!(
        pa.as_bytes() == pb.as_bytes(),
        "thread count changed the picture"
    );
}

#[test]
fn bench_raster_clips_at_the_near_plane() {
    // The eye inside the teapot: many triangles cross the near plane. They are clipped,
    // so the frame still draws (and nothing panics).
    let obj = repo("tests/data/meshes/teapot.obj");
    let cam = repo("tests/data/raster/near_plane.json");
    let out = scratch("near.png");
    let o = konstrukt(&[
        "bench",
        "raster",
        "--obj",
        s(&obj),
        "--camera",
        s(&cam),
        "--frames",
        "1",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&out).expect("png").into_rgba8();
    let lit = img.pixels().filter(|p| p[0] > 0).count();
    assert!(lit > 64 * 48 / 4, "{lit} pixels drawn");
}

fn assert_fails_cleanly(o: &Output, names: &str) {
    let err = common::failed_as_documented(names, o);
    assert!(err.contains(names), "{err} should name {names}");
}

#[test]
fn bench_raster_errors_name_the_file_and_leave_no_output() {
    let obj = repo("tests/data/meshes/teapot.obj");
    let cam = repo("tests/data/raster/teapot.json");
    let out = scratch("never.png");

    let missing = repo("tests/data/raster/no_such.obj");
    let o = konstrukt(&[
        "bench",
        "raster",
        "--obj",
        s(&missing),
        "--camera",
        s(&cam),
        "--out",
        s(&out),
    ]);
    assert_fails_cleanly(&o, "no_such.obj");

    let bad_cam = scratch("bad_camera.json");
    std::fs::write(&bad_cam, br#"{"eye":[0,0,1],"target":[0,0,0]}"#).expect("write");
    let o = konstrukt(&[
        "bench",
        "raster",
        "--obj",
        s(&obj),
        "--camera",
        s(&bad_cam),
        "--out",
        s(&out),
    ]);
    assert_fails_cleanly(&o, "bad_camera.json");

    let bad_obj = repo("tests/data/bad/nan.obj");
    let o = konstrukt(&[
        "bench",
        "raster",
        "--obj",
        s(&bad_obj),
        "--camera",
        s(&cam),
        "--out",
        s(&out),
    ]);
    assert_fails_cleanly(&o, "nan.obj");
    assert!(!out.exists(), "no output file after a failure");

    let unwritable = scratch("no_such_folder").join("out.png");
    let o = konstrukt(&[
        "bench",
        "raster",
        "--obj",
        s(&obj),
        "--camera",
        s(&cam),
        "--out",
        s(&unwritable),
    ]);
    assert_fails_cleanly(&o, "out.png");
}

#[test]
fn render_raster_refuses_sizes_beyond_the_sample_limit() {
    let out = scratch("huge.png");
    let o = konstrukt(&[
        "render",
        "--demo",
        "--mode",
        "raster",
        "--width",
        "16384",
        "--height",
        "16",
        "--ssaa",
        "4",
        "-o",
        s(&out),
    ]);
    assert_fails_cleanly(&o, "ssaa");
    assert!(!out.exists());
}

fn render(extra: &[&str], out: &Path) -> image::RgbaImage {
    let mut args = vec![
        "render", "--demo", "--mode", "raster", "--width", "64", "--height", "48", "-o",
    ];
    args.push(s(out));
    args.extend_from_slice(extra);
    let o = konstrukt(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    image::open(out).expect("a PNG").into_rgba8()
}

#[test]
fn render_raster_draws_the_demo_in_every_mode() {
    let gouraud = render(&["--threads", "1"], &scratch("demo_g1.png"));
    assert_eq!(gouraud.dimensions(), (64, 48));
    let lit = gouraud
        .pixels()
        .filter(|p| p[0] > 0 || p[1] > 0 || p[2] > 0)
        .count();
    assert!(lit > 64 * 48 / 10, "{lit} pixels show the model");
    let two = render(&["--threads", "2"], &scratch("demo_g2.png"));
    assert!(
        gouraud.as_raw() == two.as_raw(),
        "thread count changed the picture"
    );
    let flat = render(&["--shading", "flat"], &scratch("demo_flat.png"));
    assert_ne!(gouraud.as_raw(), flat.as_raw());
    for n in ["2", "4"] {
        let ss = render(&["--ssaa", n], &scratch(&format!("demo_ss{n}.png")));
        assert_eq!(ss.dimensions(), (64, 48));
        assert_ne!(gouraud.as_raw(), ss.as_raw(), "--ssaa {n} smooths edges");
    }
    let o = konstrukt(&[
        "render",
        "--demo",
        "--mode",
        "raster",
        "--ssaa",
        "3",
        "-o",
        s(&scratch("x.png")),
    ]);
    assert!(!o.status.success(), "--ssaa 3 is refused");
}
