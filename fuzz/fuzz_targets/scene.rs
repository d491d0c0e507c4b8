//! Fuzzes the scene file reader: any text gives a valid scene that saves and loads back
//! equal, or a one-line error naming the file.
#![no_main]

use konstrukt_scene::Scene;
use konstrukt_testkit::assert_one_line_naming;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

const PATH: &str = "/fuzz/scene.json";

fuzz_target!(|bytes: &[u8]| {
    // `Scene::load` refuses invalid UTF-8 before parsing; replacing the bad bytes keeps
    // the fuzzer's mutations of the text useful instead of discarding them.
    let text = String::from_utf8_lossy(bytes);
    let path = Path::new(PATH);
    let scene = match Scene::from_json(&text, path) {
        Ok(scene) => scene,
        Err(e) => {
            assert_one_line_naming(&e, PATH);
            return;
        }
    };
    assert_eq!(scene.problem(), None, "a loaded scene is invalid");
    let json = scene.to_json(Path::new("/fuzz"));
    let back = Scene::from_json(&json, path)
        .unwrap_or_else(|e| panic!("a loaded scene does not load again: {e}\n{json}"));
    assert_eq!(back, scene, "the scene changed on save and reload:\n{json}");
});
