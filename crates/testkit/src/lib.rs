//! What konstrukt's test suites share, so that every crate's tests, the end-to-end tests
//! of the binary and the fuzz targets check the same things the same way:
//!
//! - [`golden`]: compare a render with its golden image under `tests/golden/`, by one
//!   pass rule with a stated [`golden::Tolerance`]; `UPDATE_GOLDEN=1` re-blesses;
//! - [`Scratch`]: a fresh, empty folder for one test, removed afterwards;
//! - [`assert_one_line_naming`], [`is_one_line`] and [`printed_line`]: the form of every
//!   konstrukt error message, one printable line that names the file;
//! - [`xorshift32`]: the oracle tests' random inputs, the same on every run.
//!
//! It is a dev-dependency only and is never published.
//!
//! ```
//! use konstrukt_testkit::{Scratch, assert_one_line_naming, is_one_line};
//!
//! let dir = Scratch::new("doc-example");
//! std::fs::write(dir.join("a.txt"), "hello").expect("write");
//! assert!(dir.join("a.txt").exists());
//!
//! assert_one_line_naming(&"model.obj: line 3: `x` is not a number", "model.obj");
//! assert!(!is_one_line("model.obj: two\nlines"));
//! ```

#![deny(missing_docs)]

pub mod golden;
mod one_line;
mod scratch;

pub use one_line::{assert_one_line_naming, is_one_line, printed_line};
pub use scratch::Scratch;

use std::path::{Path, PathBuf};

/// Marsaglia's xorshift32 from `seed` (not 0); each call steps the state and returns
/// it. Random inputs for the oracle tests, the same on every run.
pub fn xorshift32(mut seed: u32) -> impl FnMut() -> u32 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed
    }
}

/// The workspace root: where `tests/golden/`, `tests/data/` and `assets/` are.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
