//! Placeholder until the renderer's issue lands.

use crate::cli::{BenchArgs, RenderArgs};
use anyhow::Result;

/// `konstrukt render` with this renderer.
pub fn render(_args: &RenderArgs) -> Result<()> {
    anyhow::bail!("this renderer is not built yet")
}

/// `konstrukt bench` with this renderer.
pub fn bench(_args: &BenchArgs) -> Result<()> {
    anyhow::bail!("this renderer is not built yet")
}
