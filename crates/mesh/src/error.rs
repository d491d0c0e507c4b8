//! What can be wrong with a mesh file.

use std::path::PathBuf;

/// Why a mesh file could not be loaded. Every variant names the file; the message is
/// one line that says what is wrong and, where it helps, what to do.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file does not exist.
    #[error("{}: no such file", path.display())]
    NotFound {
        /// The file.
        path: PathBuf,
    },
    /// The path names a directory.
    #[error("{}: is a directory, not an OBJ file", path.display())]
    IsDirectory {
        /// The path.
        path: PathBuf,
    },
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file holds binary data.
    #[error("{}: line {line}: not a text file (binary data); an OBJ file is text", path.display())]
    NotText {
        /// The file.
        path: PathBuf,
        /// First line with binary data.
        line: usize,
    },
    /// A number is NaN, infinite, or too large for 32-bit floating point.
    #[error("{}: line {line}: coordinate `{value}` is not a finite number within f32 range", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Where.
        line: usize,
        /// The offending text.
        value: String,
    },
    /// A face refers to index 0, which OBJ does not have.
    #[error("{}: line {line}: face index 0 is invalid (OBJ indices start at 1)", path.display())]
    ZeroIndex {
        /// The file.
        path: PathBuf,
        /// Where.
        line: usize,
    },
    /// A face refers to a vertex, texture coordinate or normal that does not exist.
    #[error("{}: line {line}: face refers to {kind} {index}, but the file has {count}", path.display())]
    IndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// Where.
        line: usize,
        /// `vertex`, `texture coordinate` or `normal`.
        kind: &'static str,
        /// The index as written.
        index: i64,
        /// How many the file has.
        count: usize,
    },
    /// A line could not be parsed.
    #[error("{}: {}{what}", path.display(), line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Where, if known.
        line: Option<usize>,
        /// What is wrong.
        what: String,
    },
    /// The file has no faces with three or more corners.
    #[error("{}: no triangles (the file has only points, lines or nothing)", path.display())]
    NoTriangles {
        /// The file.
        path: PathBuf,
    },
    /// More triangles than the configured limit.
    #[error("{}: {count} triangles is more than the limit of {limit}; raise it with KONSTRUKT_MAX_TRIANGLES", path.display())]
    TooManyTriangles {
        /// The file.
        path: PathBuf,
        /// Triangles in the file.
        count: u64,
        /// The limit.
        limit: u64,
    },
}

impl MeshError {
    /// The file the error is about.
    pub fn path(&self) -> &std::path::Path {
        match self {
            Self::NotFound { path }
            | Self::IsDirectory { path }
            | Self::Io { path, .. }
            | Self::NotText { path, .. }
            | Self::NonFinite { path, .. }
            | Self::ZeroIndex { path, .. }
            | Self::IndexOutOfRange { path, .. }
            | Self::Parse { path, .. }
            | Self::NoTriangles { path }
            | Self::TooManyTriangles { path, .. } => path,
        }
    }
}

/// `text` as one printable line: surrounding whitespace trimmed, and every control
/// character left inside (line breaks, tabs, DEL, C1 controls) written as its Rust
/// escape. Text quoted from a file or a decoder goes through this, so that a message
/// stays one line and cannot move a terminal's cursor.
pub fn one_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.trim().chars() {
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_escapes_controls_and_trims() {
        assert_eq!(
            one_line(" a\nb\r\tc\u{7f}\u{85}é \n"),
            "a\\nb\\r\\tc\\u{7f}\\u{85}é"
        );
        assert_eq!(one_line("plain"), "plain");
    }
}
