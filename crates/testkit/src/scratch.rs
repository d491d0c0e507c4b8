//! Scratch folders: a fresh, empty folder for one test, removed when it is dropped.

use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A fresh, empty folder under the system's temporary folder, for one test; it and
/// everything in it are removed when the value is dropped (also when the test fails).
///
/// The folder's name holds `name`, the process id and a counter, so tests running in
/// parallel, and parallel runs of the suite, never share one. It dereferences to its
/// [`Path`]: `dir.join("scene.json")`, `&dir` where a `&Path` is wanted.
#[derive(Debug)]
pub struct Scratch {
    dir: PathBuf,
}

impl Scratch {
    /// Creates the folder; `name` says which test it belongs to.
    pub fn new(name: &str) -> Self {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("konstrukt-test-{name}-{}-{n}", std::process::id()));
        // A folder left by an earlier process with the same id (killed before it
        // could clean up) must not leak into this test.
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)
            .unwrap_or_else(|e| panic!("{}: cannot create a scratch folder: {e}", dir.display()));
        Self { dir }
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }
}

impl Deref for Scratch {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.dir
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.dir
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_scratch_is_fresh_empty_and_removed_afterwards() {
        let (a, b) = (Scratch::new("testkit-same"), Scratch::new("testkit-same"));
        assert_ne!(a.path(), b.path());
        assert!(a.is_dir() && std::fs::read_dir(&a).expect("list").next().is_none());
        std::fs::create_dir(a.join("sub")).expect("mkdir");
        std::fs::write(a.join("sub/file"), b"x").expect("write");
        let kept = a.to_path_buf();
        drop(a);
        assert!(!kept.exists());
        assert!(b.is_dir());
    }
}
