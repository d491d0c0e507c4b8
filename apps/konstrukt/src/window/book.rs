//! The instruction book written from the editor: the same book `konstrukt
//! instructions` makes (`crate::instructions::make_book`), made on a thread of its own
//! so that the window stays responsive, with its progress in pages and a cancel flag.
//!
//! The editor prepares everything that needs its asset cache (the scene with its
//! steps, the render snapshot, the bill of materials) and hands the thread copies: the
//! thread reads nothing the editor changes afterwards, so editing on while the book is
//! made does not change it.

use crate::instructions::{BomLine, BookOptions, make_book};
use anyhow::{Context as _, Result};
use konstrukt_scene::{RenderScene, Scene, write_atomic};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::thread::JoinHandle;

/// A book being made in the background.
pub struct BookJob {
    path: PathBuf,
    done: Arc<AtomicUsize>,
    total: Arc<AtomicUsize>,
    cancel: Arc<AtomicBool>,
    handle: JoinHandle<Result<usize>>,
}

impl BookJob {
    /// Starts making the book of `scene` (drawn from `rs`, its snapshot, with `bom`
    /// its bill of materials) and writing it atomically to `path`.
    pub fn spawn(
        scene: Scene,
        rs: RenderScene,
        bom: Vec<BomLine>,
        options: BookOptions,
        path: &Path,
    ) -> Result<Self> {
        let done = Arc::new(AtomicUsize::new(0));
        let total = Arc::new(AtomicUsize::new(0));
        let cancel = Arc::new(AtomicBool::new(false));
        let (d, t, c, p) = (done.clone(), total.clone(), cancel.clone(), path.to_owned());
        let handle = std::thread::Builder::new()
            .name("instruction book".into())
            .spawn(move || -> Result<usize> {
                let mut progress = |pages_done: usize, pages: usize| {
                    t.store(pages, Ordering::Relaxed);
                    d.store(pages_done, Ordering::Relaxed);
                };
                let book = make_book(&scene, &rs, bom, &options, false, &mut progress, &c)?;
                write_atomic(&p, &book.pdf).with_context(|| p.display().to_string())?;
                Ok(book.pages)
            })
            .context("cannot start a thread for the instruction book")?;
        Ok(Self {
            path: path.to_owned(),
            done,
            total,
            cancel,
            handle,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Pages drawn and pages in all (0 in all until the plan is made).
    pub fn progress(&self) -> (usize, usize) {
        (
            self.done.load(Ordering::Relaxed),
            self.total.load(Ordering::Relaxed),
        )
    }

    /// Asks the thread to stop after the picture it is drawing; nothing is written.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether the thread has ended (the book is written, failed or was cancelled).
    pub fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }

    /// Waits for the thread: the number of pages written, or why none were.
    pub fn finish(self) -> Result<usize> {
        match self.handle.join() {
            Ok(result) => result,
            Err(_) => anyhow::bail!(
                "{}: making the instruction book failed unexpectedly",
                self.path.display()
            ),
        }
    }
}
