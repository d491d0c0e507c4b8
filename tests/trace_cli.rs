//! End-to-end tests of `konstrukt bench trace` and `konstrukt render --mode trace`
//! through the built binary.

mod common;

use common::{failed_naming, run as konstrukt, s};
use konstrukt_testkit::Scratch;
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    common::data("trace").join(rel)
}

#[test]
fn bench_trace_prints_the_protocol_line_and_the_last_frame() {
    let dir = Scratch::new("trace-cli-line");
    let png = dir.join("suzanne.png");
    let (obj, cam) = (data("suzanne.obj"), data("suzanne.json"));
    let out = konstrukt(&[
        "bench",
        "trace",
        "--obj",
        s(&obj),
        "--camera",
        s(&cam),
        "--frames",
        "3",
        "--threads",
        "2",
        "--out",
        s(&png),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).expect("utf-8");
    assert_eq!(stdout.lines().count(), 1, "exactly one line: {stdout}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    let keys: Vec<&str> = v
        .as_object()
        .expect("object")
        .keys()
        .map(|k| k.as_str())
        .collect();
    for k in [
        "task",
        "tris",
        "width",
        "height",
        "frames",
        "threads",
        "build_ms",
        "median_ms",
        "min_ms",
        "mrays_per_s",
    ] {
        assert!(keys.contains(&k), "{k} missing from {stdout}");
    }
    assert_eq!(v["task"], "trace");
    assert_eq!(v["tris"], 968);
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(160), Some(120))
    );
    assert_eq!(v["frames"], 3);
    assert_eq!(v["threads"], 2);
    let median = v["median_ms"].as_f64().expect("number");
    let min = v["min_ms"].as_f64().expect("number");
    assert!(min <= median && min > 0.0);
    assert!(v["build_ms"].as_f64().expect("number") > 0.0);
    // At least the primary rays were traced in the median frame time.
    let mrays = v["mrays_per_s"].as_f64().expect("number");
    assert!(
        mrays * median * 1e3 >= 160.0 * 120.0 * 0.999,
        "{mrays} Mrays/s"
    );

    let img = image::open(&png).expect("the PNG").into_rgba8();
    assert_eq!(img.dimensions(), (160, 120));
    // Suzanne is in the middle, lit from the upper left; the corners are background.
    assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0, 255]);
    let grey: Vec<u8> = img
        .pixels()
        .filter(|p| p.0[0] > 0)
        .map(|p| p.0[0])
        .collect();
    assert!(grey.len() > 160 * 120 / 10, "the head covers the middle");
    assert!(
        img.pixels().all(|p| p.0[0] == p.0[1] && p.0[1] == p.0[2]),
        "grey only"
    );
    // 0.8·(0.15 + N·L): from 0.8·0.15 = 31 in shadow to at most 0.8·1.15 = 235.
    assert!(grey.iter().all(|&g| (31..=235).contains(&g)));
    assert!(
        grey.contains(&31),
        "shadowed or back-lit pixels show ambient only"
    );
    assert!(grey.iter().any(|&g| g > 200), "some face the light");
}

#[test]
fn bench_trace_output_does_not_depend_on_threads() {
    let (obj, cam) = (data("suzanne.obj"), data("suzanne.json"));
    let dir = Scratch::new("trace-cli-threads");
    let mut images = Vec::new();
    for threads in ["1", "2"] {
        let png = dir.join(format!("suzanne_{threads}.png"));
        let out = konstrukt(&[
            "bench",
            "trace",
            "--obj",
            s(&obj),
            "--camera",
            s(&cam),
            "--frames",
            "1",
            "--threads",
            threads,
            "--out",
            s(&png),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        images.push(std::fs::read(&png).expect("written"));
    }
    assert!(images[0] == images[1]);
}

#[test]
fn bench_trace_errors_name_the_file() {
    let (obj, cam) = (data("suzanne.obj"), data("suzanne.json"));
    let missing = data("no-such.obj");
    let out = konstrukt(&["bench", "trace", "--obj", s(&missing), "--camera", s(&cam)]);
    failed_naming(&out, "no-such.obj");
    // A mesh given as the camera file is not a camera.
    let out = konstrukt(&["bench", "trace", "--obj", s(&obj), "--camera", s(&obj)]);
    failed_naming(&out, "suzanne.obj");
    // An output in a folder that does not exist is refused before any work, and
    // nothing is written.
    let dir = Scratch::new("trace-cli-errors");
    let bad = dir.join("nowhere").join("x.png");
    let out = konstrukt(&[
        "bench",
        "trace",
        "--obj",
        s(&obj),
        "--camera",
        s(&cam),
        "--out",
        s(&bad),
    ]);
    failed_naming(&out, "x.png");
    assert!(!bad.exists());
}

#[test]
fn render_trace_refuses_an_unwritable_output_before_loading() {
    let dir = Scratch::new("trace-cli-unwritable");
    let bad = dir.join("nowhere").join("y.png");
    let out = konstrukt(&["render", "--demo", "--mode", "trace", "-o", s(&bad)]);
    failed_naming(&out, "y.png");
    assert!(!bad.exists());
}

#[test]
fn render_trace_of_the_demo_model() {
    let dir = Scratch::new("trace-cli-demo");
    let png = dir.join("demo.png");
    let out = konstrukt(&[
        "render",
        "--demo",
        "--mode",
        "trace",
        "--width",
        "96",
        "--height",
        "64",
        "--ssaa",
        "2",
        "--threads",
        "2",
        "-o",
        s(&png),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let img = image::open(&png).expect("the PNG").into_rgba8();
    assert_eq!(img.dimensions(), (96, 64));
    let lit = img.pixels().filter(|p| p.0[..3] != [0, 0, 0]).count();
    assert!(lit > 96 * 64 / 10, "the model is in view");
}
