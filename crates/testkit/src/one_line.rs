//! The form of every konstrukt error message: one printable line that names the file.

use std::fmt::Display;

/// Whether `message` is one printable line: not empty, and no control character
/// anywhere — no line break, carriage return, tab, escape, DEL or C1 control — so that
/// it prints as exactly one line on any terminal and in any log.
///
/// A line a program printed ends in a line break: take that one off first.
pub fn is_one_line(message: &str) -> bool {
    !message.is_empty() && !message.chars().any(char::is_control)
}

/// The line a program printed, when `output` (its stderr, say) is exactly one printable
/// line ([`is_one_line`]) ended by one line break; `None` otherwise.
pub fn printed_line(output: &str) -> Option<&str> {
    output.strip_suffix('\n').filter(|line| is_one_line(line))
}

/// Panics unless `error`'s message has the form every konstrukt loader promises: one
/// printable line ([`is_one_line`]) that starts with the file it is about, as in
/// `path: line 3: what is wrong`. Returns the message.
pub fn assert_one_line_naming(error: &impl Display, file: &str) -> String {
    let message = error.to_string();
    assert!(
        is_one_line(&message),
        "the error message is not one printable line: {message:?}"
    );
    assert!(
        message.starts_with(file),
        "the error message does not start with {file}: {message:?}"
    );
    message
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_printable_line_only() {
        assert!(is_one_line("a.obj: line 2: `x` is not a number"));
        assert!(is_one_line("é ü – fine"));
        for bad in [
            "",
            "a\nb",
            "a\n",
            "a\rb",
            "a\tb",
            "a\u{1b}[31m",
            "a\u{7f}",
            "a\u{85}",
        ] {
            assert!(!is_one_line(bad), "{bad:?}");
        }
    }

    #[test]
    fn a_printed_line_ends_in_one_line_break() {
        assert_eq!(
            printed_line("konstrukt: a.obj: bad\n"),
            Some("konstrukt: a.obj: bad")
        );
        for bad in ["konstrukt: a.obj: bad", "a\n\n", "a\nb\n", "a\r\n", "\n"] {
            assert_eq!(printed_line(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn names_the_file_first() {
        let m = assert_one_line_naming(&"a.obj: no triangles", "a.obj");
        assert_eq!(m, "a.obj: no triangles");
    }

    #[test]
    #[should_panic(expected = "does not start with a.obj")]
    fn a_message_naming_the_file_later_fails() {
        assert_one_line_naming(&"no triangles in a.obj", "a.obj");
    }

    #[test]
    #[should_panic(expected = "not one printable line")]
    fn a_trailing_line_break_fails() {
        assert_one_line_naming(&"a.obj: no triangles\n", "a.obj");
    }
}
