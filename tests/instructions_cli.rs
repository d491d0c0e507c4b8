//! End-to-end tests of `konstrukt steps` and `konstrukt instructions`: the book's page
//! count as poppler's `pdfinfo` reads it, every page rendered by `pdftoppm` and not
//! blank, the step pictures showing their new parts outlined, the bill of materials
//! against the model file, the same bytes on any thread count, and the error
//! contract. Books are made at a low resolution (`--dpi`) to keep the tests quick;
//! the Kings Castle's full book is in the benchmark (docs/PERFORMANCE.md).

mod common;

use common::{data, fails, ok_json, s};
use konstrukt_testkit::Scratch;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn model(file: &str) -> std::path::PathBuf {
    data("ldraw").join(file)
}

/// What `pdfinfo` says the page count is.
fn pdf_pages(pdf: &Path) -> usize {
    let out = Command::new("pdfinfo")
        .arg(pdf)
        .output()
        .expect("pdfinfo runs (poppler-utils; .ci/run installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.lines()
        .find_map(|l| l.strip_prefix("Pages:"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no page count in {text}"))
}

/// The share of pixels that are not (near) white.
fn ink(path: &Path) -> f64 {
    let img = image::open(path).expect("a PNG").to_rgb8();
    let inked = img
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c < 235))
        .count();
    inked as f64 / (img.width() * img.height()) as f64
}

/// Pixels in the outline's red.
fn outlined(path: &Path) -> usize {
    let img = image::open(path).expect("a PNG").to_rgb8();
    img.pixels().filter(|p| p.0 == [230, 40, 30]).count()
}

/// (part, colour code) → count, from the CSV.
fn bom_counts(csv: &str) -> BTreeMap<(String, u32), usize> {
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("part,description,colour,count"));
    let mut out = BTreeMap::new();
    for line in lines {
        let part = line.split(',').next().expect("a part").to_string();
        let count: usize = line
            .rsplit(',')
            .next()
            .expect("a count")
            .parse()
            .expect("a number");
        let code = line
            .rsplit_once(" (")
            .and_then(|(_, r)| r.split(')').next())
            .and_then(|c| c.parse().ok())
            .unwrap_or_else(|| panic!("a colour code in {line}"));
        *out.entry((part, code)).or_default() += count;
    }
    out
}

#[test]
fn a_book_has_the_pages_its_layout_promises_and_none_is_blank() {
    let dir = Scratch::new("instructions-roadster");
    let pdf = dir.path().join("book.pdf");
    let png = dir.path().join("png");
    let csv = dir.path().join("bom.csv");
    let file = model("4096 - Micro Wheels - QB Roadster 1.mpd");
    let v = ok_json(&[
        "instructions",
        s(&file),
        "-o",
        s(&pdf),
        "--png",
        s(&png),
        "--bom",
        s(&csv),
        "--per-page",
        "2",
        "--dpi",
        "60",
    ]);
    let steps = v["steps"].as_u64().expect("steps") as usize;
    let bom_lines = v["bom_lines"].as_u64().expect("bom lines") as usize;
    assert_eq!(
        v["automatic_steps"], false,
        "the roadster has its own steps: {v}"
    );
    assert!(steps >= 7, "{v}");
    let promised = 1 + steps.div_ceil(2) + bom_lines.div_ceil(30);
    assert_eq!(v["pages"], promised, "{v}");
    assert_eq!(pdf_pages(&pdf), promised);
    // Every page drawn by poppler has something on it.
    let pages = dir.path().join("pages");
    std::fs::create_dir_all(&pages).expect("a folder");
    let status = Command::new("pdftoppm")
        .args(["-r", "20", "-png"])
        .arg(&pdf)
        .arg(pages.join("p"))
        .status()
        .expect("pdftoppm runs");
    assert!(status.success());
    let mut drawn: Vec<_> = std::fs::read_dir(&pages)
        .expect("pages")
        .map(|e| e.expect("entry").path())
        .collect();
    drawn.sort();
    assert_eq!(drawn.len(), promised);
    for p in &drawn {
        assert!(ink(p) > 0.002, "{} is blank", p.display());
    }
    // Each step's picture shows the model and its new parts, outlined.
    for n in 1..=steps {
        let p = png.join(format!("step-{n:03}.png"));
        assert!(ink(&p) > 0.02, "{} is blank", p.display());
        assert!(outlined(&p) > 20, "{}: new parts outlined", p.display());
    }
    assert!(ink(&png.join("cover.png")) > 0.05);
    // The BOM adds up to inspect's parts.
    let parts = ok_json(&["inspect", s(&file)])["parts"]
        .as_u64()
        .expect("parts") as usize;
    let counts = bom_counts(&std::fs::read_to_string(&csv).expect("the CSV"));
    assert_eq!(counts.values().sum::<usize>(), parts);
    assert_eq!(counts.len(), bom_lines);
}

#[test]
fn the_bill_of_materials_counts_every_part_and_colour_of_the_model() {
    let dir = Scratch::new("instructions-racer");
    let file = model("4016-1 - Racer.ldr");
    let pdf = dir.path().join("racer.pdf");
    let csv = dir.path().join("racer.csv");
    let v = ok_json(&[
        "instructions",
        s(&file),
        "-o",
        s(&pdf),
        "--bom",
        s(&csv),
        "--dpi",
        "40",
    ]);
    assert_eq!(v["automatic_steps"], true, "the racer has no steps: {v}");
    // The model's own lines, counted here: one model, no submodels.
    let text = std::fs::read_to_string(&file).expect("the model");
    let mut expected: BTreeMap<(String, u32), usize> = BTreeMap::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() == 15 && w[0] == "1" {
            let code = w[1].parse().expect("a colour code");
            *expected.entry((w[14].to_string(), code)).or_default() += 1;
        }
    }
    let counts = bom_counts(&std::fs::read_to_string(&csv).expect("the CSV"));
    assert_eq!(counts, expected);
    let parts = ok_json(&["inspect", s(&file)])["parts"]
        .as_u64()
        .expect("parts") as usize;
    assert_eq!(counts.values().sum::<usize>(), parts);
    assert_eq!(
        pdf_pages(&pdf),
        v["pages"].as_u64().expect("pages") as usize
    );
}

#[test]
fn the_same_model_and_options_give_the_same_bytes_on_any_thread_count() {
    let dir = Scratch::new("instructions-same");
    let file = model("4016-1 - Racer.ldr");
    let a = dir.path().join("a.pdf");
    let b = dir.path().join("b.pdf");
    let args = |out: &Path, threads: &str| {
        ok_json(&[
            "instructions",
            s(&file),
            "-o",
            s(out),
            "--dpi",
            "40",
            "--per-page",
            "4",
            "--threads",
            threads,
        ])
    };
    args(&a, "1");
    args(&b, "2");
    let (a, b) = (std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"));
    assert!(a.starts_with(b"%PDF-"));
    assert!(a == b, "two runs differ");
}

#[test]
fn automatic_steps_are_written_as_step_lines() {
    let dir = Scratch::new("steps-racer");
    let out = dir.path().join("racer.ldr");
    let v = ok_json(&[
        "steps",
        s(&model("4016-1 - Racer.ldr")),
        "-o",
        s(&out),
        "--max-per-step",
        "3",
    ]);
    assert_eq!(v["check"]["before_support"], 0, "{v}");
    let steps = v["steps"].as_u64().expect("steps");
    assert!(steps >= 19 / 3, "at most 3 parts a step: {v}");
    let again = ok_json(&["inspect", s(&out)]);
    assert_eq!(again["steps"], steps, "{again}");
    assert_eq!(again["parts"], 19);
}

#[test]
fn a_bad_model_or_place_fails_with_one_line_and_no_book() {
    let dir = Scratch::new("instructions-bad");
    let pdf = dir.path().join("book.pdf");
    let missing = dir.path().join("nothing.ldr");
    let line = fails(&["instructions", s(&missing), "-o", s(&pdf)]);
    assert!(line.contains("nothing.ldr"), "{line}");
    let empty = dir.path().join("empty.ldr");
    std::fs::write(&empty, "0 nothing here\n").expect("writes");
    let line = fails(&["instructions", s(&empty), "-o", s(&pdf)]);
    assert!(line.contains("empty.ldr"), "{line}");
    let nowhere = dir.path().join("no/such/folder/book.pdf");
    let racer = model("4016-1 - Racer.ldr");
    fails(&["instructions", s(&racer), "-o", s(&nowhere)]);
    assert!(!pdf.exists() && !nowhere.exists());
}
