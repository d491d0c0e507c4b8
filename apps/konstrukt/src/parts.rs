//! Finding the folder of standard parts.

use std::path::PathBuf;

/// The folder holding `cube.obj` and the other standard parts: `KONSTRUKT_PARTS` if
/// set, else `parts/` or `assets/parts/` next to the executable, else the workspace's
/// `assets/parts/` (for `cargo run` and the tests).
pub fn parts_dir() -> anyhow::Result<PathBuf> {
    let has_parts = |d: &PathBuf| d.join("cube.obj").is_file();
    if let Some(dir) = std::env::var_os("KONSTRUKT_PARTS") {
        let dir = PathBuf::from(dir);
        anyhow::ensure!(
            has_parts(&dir),
            "{}: KONSTRUKT_PARTS names no folder of standard parts (cube.obj is missing)",
            dir.display()
        );
        return Ok(dir);
    }
    let mut candidates = Vec::new();
    if let Some(exe_dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Into::into))
    {
        let exe_dir: PathBuf = exe_dir;
        candidates.push(exe_dir.join("parts"));
        candidates.push(exe_dir.join("assets/parts"));
    }
    candidates.push(PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/parts"
    )));
    candidates.into_iter().find(has_parts).ok_or_else(|| {
        anyhow::anyhow!(
            "cannot find the standard parts: set KONSTRUKT_PARTS to the folder holding cube.obj"
        )
    })
}
