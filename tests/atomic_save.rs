//! No data loss: `konstrukt place` rewrites a large scene file in place, and is killed
//! (SIGKILL, no chance to clean up) at many moments, most of them while the new file
//! is being written. Afterwards the scene file is always the whole old scene or the
//! whole new one, byte for byte, never a mix, never empty, and still loads.

mod common;

use common::{command, ok, s};
use konstrukt_testkit::Scratch;
use serde_json::{Value, json};
use std::path::Path;
use std::time::{Duration, Instant};

/// Parts in the large scene: a few megabytes of scene file.
const PARTS: usize = 6000;
const ROUNDS: usize = 40;

/// A scene of `PARTS` cubes side by side in a row along x: a file of megabytes.
fn large_scene(dir: &Path) -> Vec<u8> {
    let scene = dir.join("seed.json");
    ok(&["new", "-o", s(&scene)]);
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(&scene).expect("read")).expect("JSON");
    let parts: Vec<Value> = (0..PARTS)
        .map(|i| {
            json!({
                "id": i, "name": format!("Cube {i}"), "source": {"standard": "cube"},
                "transform": {"translation": [i as f32, 0.0, 0.0], "rotation": [0.0, 0.0, 0.0, 1.0], "scale": [1.0, 1.0, 1.0]},
                "material": {"color": [0.8, 0.2, 0.1]}
            })
        })
        .collect();
    v["parts"] = Value::Array(parts);
    v["next_id"] = json!(PARTS);
    let text = serde_json::to_string_pretty(&v).expect("JSON");
    std::fs::write(&scene, &text).expect("write");
    let check = ok(&["check", s(&scene)]);
    assert!(check.contains(&format!("\"parts\":{PARTS}")), "{check}");
    text.into_bytes()
}

/// Whether any temporary file of a save lies in `dir`.
fn temporary_in(dir: &Path) -> bool {
    std::fs::read_dir(dir).expect("list").any(|e| {
        e.expect("entry")
            .file_name()
            .to_string_lossy()
            .ends_with(".tmp")
    })
}

#[test]
fn a_save_killed_at_any_moment_leaves_the_old_or_the_new_scene() {
    let dir = Scratch::new("atomic-save");
    let old = large_scene(&dir);
    let file = dir.join("model.json");
    let place = [
        "place",
        s(&file),
        "--part",
        "cube",
        "--at",
        "0",
        "-o",
        s(&file),
    ];

    // The new scene, from a run left to finish; and how long such a run takes.
    std::fs::write(&file, &old).expect("write old");
    let started = Instant::now();
    ok(&place);
    let full = started.elapsed();
    let new = std::fs::read(&file).expect("new scene");
    assert_ne!(new, old);
    assert!(old.len() > 1_000_000, "a large scene: {} bytes", old.len());

    let (mut kept_old, mut got_new, mut mid_save) = (0, 0, 0);
    for round in 0..ROUNDS {
        std::fs::write(&file, &old).expect("write old");
        for e in std::fs::read_dir(&dir).expect("list") {
            let p = e.expect("entry").path();
            if p.to_string_lossy().ends_with(".tmp") {
                std::fs::remove_file(p).expect("clear a temporary file");
            }
        }
        let mut child = command(place).spawn().expect("spawn");
        if round % 4 == 3 {
            // At a moment anywhere in the run, before or after the save.
            let frac = (round as f64 * 0.618).fract() * 1.6;
            std::thread::sleep(full.mul_f64(frac));
        } else {
            // As soon as the save has begun (its temporary file exists), then up to a
            // few hundred microseconds later: in the middle of writing or syncing.
            let deadline = Instant::now() + full * 20 + Duration::from_secs(10);
            while !temporary_in(&dir) && Instant::now() < deadline {
                if child.try_wait().expect("poll").is_some() {
                    break;
                }
            }
            let spin = Instant::now();
            while spin.elapsed() < Duration::from_micros((round as u64 * 97) % 400) {}
        }
        let _ = child.kill();
        let _ = child.wait();
        if temporary_in(&dir) {
            mid_save += 1;
        }
        let now = std::fs::read(&file).expect("the scene file is still there");
        if now == old {
            kept_old += 1;
        } else if now == new {
            got_new += 1;
        } else {
            panic!(
                "round {round}: the scene file is neither the old nor the new scene ({} bytes)",
                now.len()
            );
        }
        // And it is a scene konstrukt reads.
        let check = command(["check", s(&file)]).output().expect("check");
        assert!(check.status.success(), "round {round}");
    }
    eprintln!(
        "{ROUNDS} kills of a save of {} bytes: {kept_old} left the old scene, {got_new} \
         the new one, {mid_save} landed while the new file was being written",
        new.len()
    );
    assert_eq!(kept_old + got_new, ROUNDS);
    // The test means something only if many kills hit the save itself.
    assert!(mid_save >= ROUNDS / 4, "only {mid_save} kills hit the save");
}
