//! Atomic file writes: a temporary file in the same folder, synced, then renamed.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot write: {what}", path.display())]
pub struct WriteError {
    /// The file that was to be written.
    pub path: PathBuf,
    /// What went wrong.
    pub what: String,
}

/// Checks, before any work is done, that `path` can be written: it is not a
/// directory and its folder exists.
pub fn check_writable(path: &Path) -> Result<(), WriteError> {
    let err = |what: &str| WriteError {
        path: path.into(),
        what: what.into(),
    };
    if path.as_os_str().is_empty() {
        return Err(err("empty file name"));
    }
    if path.is_dir() {
        return Err(err("is a directory"));
    }
    let parent = parent_dir(path);
    if !parent.is_dir() {
        return Err(err(&format!("folder {} does not exist", parent.display())));
    }
    Ok(())
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `path` so that a reader (or a crash) sees either the whole old
/// file or the whole new one: the data goes to a temporary file in the same folder,
/// is flushed to disk, and is renamed over `path`. On error nothing is left behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    check_writable(path)?;
    let err = |what: String| WriteError {
        path: path.into(),
        what,
    };
    let dir = parent_dir(path);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e.to_string()));
    }
    // Make the rename itself durable where the platform allows opening a folder.
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces() {
        let dir = std::env::temp_dir().join(format!("konstrukt-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let f = dir.join("a.txt");
        write_atomic(&f, b"one").expect("write");
        write_atomic(&f, b"two").expect("replace");
        assert_eq!(std::fs::read(&f).expect("read"), b"two");
        let leftovers = std::fs::read_dir(&dir).expect("list").count();
        assert_eq!(leftovers, 1, "no temporary file is left");
        assert!(
            write_atomic(&dir, b"x")
                .expect_err("dir")
                .to_string()
                .contains("is a directory")
        );
        let missing = dir.join("nope/b.txt");
        assert!(
            write_atomic(&missing, b"x")
                .expect_err("missing")
                .to_string()
                .contains("does not exist")
        );
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
