//! Inputs that `scripts/fuzz.sh` (or a review of what it checks) found to break the scene
//! reader's promise, minimised; each test names the promise.

use konstrukt_scene::Scene;
use konstrukt_testkit::assert_one_line_naming;
use std::path::Path;

const PATH: &str = "/fuzz/scene.json";

/// The fuzz target's check: one printable line that starts with the file.
fn error(text: &str) -> String {
    let e = Scene::from_json(text, Path::new(PATH)).expect_err("not a valid scene");
    assert_one_line_naming(&e, PATH)
}

/// serde_json quotes an unknown field's name as decoded: a DEL (legal raw in a JSON
/// string) or an escaped line break went into the message as is.
#[test]
fn unknown_field_with_control_characters_is_escaped() {
    let e = error("{\"version\": 1, \"camera\": {\"orientat\u{7f}on\": 1}}");
    assert!(e.contains("unknown field `orientat\\u{7f}on`"), "{e}");
    let e = error(r#"{"version": 1, "a\nb": 1}"#);
    assert!(e.contains("unknown field `a\\nb`"), "{e}");
}

/// A part's name is quoted in the invalid-scene message; a line break in it made the
/// message two lines.
#[test]
fn part_name_with_a_line_break_is_escaped() {
    let e = error(
        r#"{"version": 1, "next_id": 1, "parts": [{"id": 0, "name": "Cube\n0",
            "source": {"standard": "cube"}, "transform": {"translation": [0, 0, 0],
            "rotation": [0, 0, 0, 1], "scale": [0, 1, 1]}}]}"#,
    );
    assert!(e.contains("`Cube\\n0`") && e.contains("scale"), "{e}");
}

/// A non-numeric version is shown as JSON, which leaves DEL raw.
#[test]
fn string_version_with_a_control_character_is_escaped() {
    let e = error("{\"version\": \"1\u{7f}\"}");
    assert!(e.contains("not a whole number"), "{e}");
}
