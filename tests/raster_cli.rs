//! End-to-end tests of `konstrukt bench raster` and `konstrukt render --mode raster`:
//! the protocol's one JSON line, the last frame as a PNG (against a golden image), the
//! same picture on any number of threads, and the error contract (one line on stderr
//! naming the file, exit code 1, no output file left behind).

mod common;

use common::{failed_naming, run as konstrukt, s};
use konstrukt_testkit::Scratch;
use konstrukt_testkit::golden::{self, Tolerance};
use std::path::{Path, PathBuf};

fn repo(rel: &str) -> PathBuf {
    common::root().join(rel)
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
    let dir = Scratch::new("raster-cli-line");
    let out = dir.join("teapot.png");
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

    // The picture: the protocol's grey shading, against a golden image (every channel
    // within 2 on every pixel).
    let img = image::open(&out).expect("a PNG").into_rgba8();
    assert_eq!(img.dimensions(), (96, 72));
    golden::check("raster/bench_teapot", &img, Tolerance::per_channel(2));
    for p in img.pixels() {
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
    let dir = Scratch::new("raster-cli-threads");
    let (a, b) = (dir.join("t1.png"), dir.join("t2.png"));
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
    let dir = Scratch::new("raster-cli-near");
    let out = dir.join("near.png");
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

#[test]
fn bench_raster_errors_name_the_file_and_leave_no_output() {
    let obj = repo("tests/data/meshes/teapot.obj");
    let cam = repo("tests/data/raster/teapot.json");
    let dir = Scratch::new("raster-cli-errors");
    let out = dir.join("never.png");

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
    failed_naming(&o, "no_such.obj");

    let bad_cam = dir.join("bad_camera.json");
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
    failed_naming(&o, "bad_camera.json");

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
    failed_naming(&o, "nan.obj");
    assert!(!out.exists(), "no output file after a failure");

    let unwritable = dir.join("no_such_folder").join("out.png");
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
    failed_naming(&o, "out.png");
}

#[test]
fn render_raster_refuses_sizes_beyond_the_sample_limit() {
    let dir = Scratch::new("raster-cli-huge");
    let out = dir.join("huge.png");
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
    failed_naming(&o, "ssaa");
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
    let dir = Scratch::new("raster-cli-demo");
    let gouraud = render(&["--threads", "1"], &dir.join("demo_g1.png"));
    assert_eq!(gouraud.dimensions(), (64, 48));
    let lit = gouraud
        .pixels()
        .filter(|p| p[0] > 0 || p[1] > 0 || p[2] > 0)
        .count();
    assert!(lit > 64 * 48 / 10, "{lit} pixels show the model");
    let two = render(&["--threads", "2"], &dir.join("demo_g2.png"));
    assert!(
        gouraud.as_raw() == two.as_raw(),
        "thread count changed the picture"
    );
    let flat = render(&["--shading", "flat"], &dir.join("demo_flat.png"));
    assert_ne!(gouraud.as_raw(), flat.as_raw());
    for n in ["2", "4"] {
        let ss = render(&["--ssaa", n], &dir.join(format!("demo_ss{n}.png")));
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
        s(&dir.join("x.png")),
    ]);
    assert!(!o.status.success(), "--ssaa 3 is refused");
}
