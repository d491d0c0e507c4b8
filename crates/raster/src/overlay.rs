//! What the editor draws over the model: phantoms, the selection outline, light markers.
//!
//! The overlay is not part of the scene document: the app fills it every frame from the
//! scene crate's phantom list, its selection and its view options, so the rasterizer
//! never needs to know about snapping or editing.

use konstrukt_math::{Color, Transform};
use konstrukt_mesh::Mesh;
use konstrukt_scene::PartId;
use std::sync::Arc;

/// A translucent preview of where the part being added could go.
#[derive(Clone, Debug)]
pub struct Phantom {
    /// The new part's mesh.
    pub mesh: Arc<Mesh>,
    /// Where it would be placed.
    pub transform: Transform,
    /// The colour it will have.
    pub color: Color,
    /// Whether it is the one under the cursor (drawn brighter and less transparent).
    pub highlighted: bool,
}

impl Phantom {
    /// A phantom of `mesh` at `transform` in the default part colour, not highlighted.
    pub fn new(mesh: Arc<Mesh>, transform: Transform) -> Self {
        Self {
            mesh,
            transform,
            color: Color::grey(0.8),
            highlighted: false,
        }
    }
}

/// Everything drawn over the parts.
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    /// Phantoms, blended after the opaque parts without writing depth; their index is
    /// what [`crate::Frame::phantom_at`] answers.
    pub phantoms: Vec<Phantom>,
    /// The part to outline.
    pub selected: Option<PartId>,
    /// Whether to mark every point light with a small disc in its colour.
    pub show_lights: bool,
}

impl Overlay {
    /// No phantoms, no selection, no light markers.
    pub fn none() -> Self {
        Self::default()
    }
}

/// How strongly a phantom covers what is behind it.
pub(crate) const PHANTOM_ALPHA: f32 = 0.45;
/// The same for the highlighted phantom.
pub(crate) const HIGHLIGHT_ALPHA: f32 = 0.7;
/// How far a phantom's lit colour is pushed towards white, so it reads as a glowing
/// preview rather than a dark ghost on the unlit side.
pub(crate) const PHANTOM_LIFT: f32 = 0.25;
/// The same for the highlighted phantom.
pub(crate) const HIGHLIGHT_LIFT: f32 = 0.55;
/// The selection outline's colour.
pub(crate) const OUTLINE_COLOR: [u8; 4] = [255, 160, 20, 255];
/// The outline's width in output pixels.
pub(crate) const OUTLINE_WIDTH: u32 = 2;
/// A light marker's radius in output pixels (a dark ring of one more pixel surrounds it).
pub(crate) const MARKER_RADIUS: u32 = 4;
