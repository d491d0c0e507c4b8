//! Placeholder until the scene issue lands.

use crate::cli::{PhantomArgs, PlaceArgs};
use anyhow::Result;
use std::path::Path;

/// `konstrukt new`.
pub fn new(_output: &Path) -> Result<()> {
    anyhow::bail!("scene files are not built yet")
}

/// `konstrukt phantoms`.
pub fn phantoms(_args: &PhantomArgs) -> Result<()> {
    anyhow::bail!("scene files are not built yet")
}

/// `konstrukt place`.
pub fn place(_args: &PlaceArgs) -> Result<()> {
    anyhow::bail!("scene files are not built yet")
}

/// `konstrukt check`.
pub fn check(_scene: &Path) -> Result<()> {
    anyhow::bail!("scene files are not built yet")
}

/// `konstrukt export`.
pub fn export(_scene: &Path, _output: &Path) -> Result<()> {
    anyhow::bail!("scene files are not built yet")
}

/// The scene `konstrukt render` draws: a scene file, or the built-in demo model,
/// with every mesh and texture resolved.
pub fn load_render_scene(
    _scene: Option<&Path>,
    _demo: bool,
) -> Result<konstrukt_scene::RenderScene> {
    anyhow::bail!("scene files are not built yet")
}
