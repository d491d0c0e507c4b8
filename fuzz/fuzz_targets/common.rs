//! Checks shared by the fuzz targets.

use std::fmt::Display;

/// Panics unless `error`'s message is a single printable line that starts with `path`:
/// the form every konstrukt loader promises (`path: what is wrong`).
pub fn assert_one_line_naming(error: &impl Display, path: &str) {
    let message = error.to_string();
    assert!(
        !message.chars().any(char::is_control),
        "error message is not one printable line: {message:?}"
    );
    assert!(
        message.starts_with(path),
        "error message does not name {path}: {message:?}"
    );
}
