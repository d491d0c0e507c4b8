//! Writing the command line's output files: checked first, written atomically.

use anyhow::{Context, Result};
use konstrukt_scene::write_atomic;
use std::path::Path;

pub use konstrukt_scene::check_writable;

/// Encodes RGBA8 pixels as PNG and writes them atomically to `path`.
pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let img = image::RgbaImage::from_raw(width, height, rgba.to_vec())
        .context("pixel buffer does not match the image size")?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .with_context(|| format!("{}: cannot encode PNG", path.display()))?;
    write_atomic(path, &bytes)?;
    Ok(())
}
