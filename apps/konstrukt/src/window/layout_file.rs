//! The `KONSTRUKT_UI_LAYOUT` file, written off the window thread.
//!
//! End-to-end tests and benchmarks read where the widgets are from a JSON file that
//! the window rewrites every frame. Writing it on the window thread cost the frame a
//! file creation, a rename and two `fsync`s (3 ms each on a busy disk), so a writer
//! thread does it: the window hands over the newest text and goes on; a text not yet
//! written when a newer one comes is skipped. A reader still sees a whole file, old or
//! new (temporary file, then rename), but no longer one forced to disk: it is a test
//! hook, and the next frame rewrites it anyway.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;

/// A file rewritten with the newest text handed to it, by a thread of its own.
pub struct LayoutFile {
    /// `None` once the writer was told to stop.
    tx: Option<Sender<String>>,
    thread: Option<JoinHandle<()>>,
}

impl LayoutFile {
    /// A writer of `path`; `None` if no thread can be started (the hook is then off).
    pub fn new(path: PathBuf) -> Option<Self> {
        let (tx, rx) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("layout-file".into())
            .spawn(move || write_newest(&path, &rx))
            .ok()?;
        Some(Self {
            tx: Some(tx),
            thread: Some(thread),
        })
    }

    /// Has `text` written soon, unless a newer text comes first.
    pub fn write(&self, text: String) {
        if let Some(tx) = &self.tx {
            // The writer only stops when told to; a send that fails has nobody to
            // write for.
            let _ = tx.send(text);
        }
    }
}

impl Drop for LayoutFile {
    /// Writes what is pending before the window goes, so the last frame's layout is
    /// in the file when the process exits.
    fn drop(&mut self) {
        drop(self.tx.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Until the window hangs up: takes the newest text waiting and writes it.
fn write_newest(path: &Path, rx: &Receiver<String>) {
    while let Ok(mut text) = rx.recv() {
        while let Ok(newer) = rx.try_recv() {
            text = newer;
        }
        // Best effort, as before: a failed write must not disturb the window.
        let _ = replace(path, text.as_bytes());
    }
}

/// Writes `bytes` to a temporary file beside `path` and renames it over `path`, so a
/// reader sees the whole old text or the whole new one.
fn replace(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "konstrukt-layout-file-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    #[test]
    fn the_newest_text_is_in_the_file_once_the_writer_is_dropped() {
        let dir = temp_dir("newest");
        let path = dir.join("layout.json");
        let file = LayoutFile::new(path.clone()).expect("writer thread");
        for k in 0..200 {
            file.write(format!("{{\"frames\":{k}}}"));
        }
        drop(file);
        assert_eq!(
            std::fs::read_to_string(&path).expect("written"),
            "{\"frames\":199}"
        );
        // Nothing is left beside it.
        let names: Vec<_> = std::fs::read_dir(&dir)
            .expect("dir")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("layout.json")]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_file_that_cannot_be_written_leaves_the_window_alone() {
        let dir = temp_dir("missing");
        let path = dir.join("no such folder").join("layout.json");
        let file = LayoutFile::new(path.clone()).expect("writer thread");
        file.write("{}".into());
        drop(file);
        assert!(!path.exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
