//! Inputs that `scripts/fuzz.sh` (or a review of what it checks) found to break a
//! loader's promise, minimised; each test names the target and the promise.

use konstrukt_mesh::{LoadOptions, Texture, parse_obj};
use konstrukt_testkit::assert_one_line_naming;
use std::path::Path;

fn obj_error(bytes: &[u8]) -> String {
    let e = parse_obj(bytes, Path::new("fuzz.obj"), &LoadOptions::default())
        .expect_err("the input is not a valid mesh");
    assert_one_line_naming(&e, "fuzz.obj")
}

/// obj: a carriage return inside a vertex line was quoted raw in the out-of-range
/// message (the value is the whole line when `w` pushes a coordinate past f32).
#[test]
fn obj_carriage_return_in_an_out_of_range_vertex_is_escaped() {
    let e = obj_error(b"v 1e38 1 1\r1e-10\n");
    assert_eq!(
        e,
        "fuzz.obj: line 1: coordinate `v 1e38 1 1\\r1e-10` is not a finite number within f32 range"
    );
}

/// obj: a C1 control character (U+0080, valid UTF-8 and not whitespace) was quoted raw
/// in the not-a-number message.
#[test]
fn obj_c1_control_in_a_number_is_escaped() {
    let e = obj_error(b"v 0 \xc2\x80x 0\n");
    assert_eq!(e, "fuzz.obj: line 1: `\\u{80}x` is not a number");
}

/// texture: zune-jpeg's message for a JPEG cut after its start marker ends in a line
/// break, which went into ours.
#[test]
fn texture_truncated_jpeg_message_is_one_line() {
    let e = Texture::decode(b"\xff\xd8\xff", Path::new("fuzz.png")).expect_err("truncated");
    assert_one_line_naming(&e, "fuzz.png");
    assert!(e.to_string().ends_with("found 0)"), "{e}");
}
