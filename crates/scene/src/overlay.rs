//! What a renderer shows besides the parts: phantoms, the selection, light markers; and
//! the question the window asks of a drawn frame, which part or phantom is where.
//!
//! These types describe *what* to show, not how: each renderer decides how a phantom is
//! blended or how wide the outline is. The window fills an [`Overlay`] every frame from
//! the snapper's phantoms, its selection and its view options, and asks the frame it got
//! back through [`Pick`], so it never depends on one renderer's frame type.

use crate::PartId;
use konstrukt_math::{Color, Transform};
use konstrukt_mesh::Mesh;
use std::sync::Arc;

/// A translucent preview of where the part being added could go, as it is drawn: its
/// mesh under a placement's transform (see [`crate::Phantom`] for the placement).
#[derive(Clone, Debug)]
pub struct OverlayPhantom {
    /// The new part's mesh.
    pub mesh: Arc<Mesh>,
    /// Where it would be placed.
    pub transform: Transform,
    /// The colour it will have.
    pub color: Color,
    /// Whether it is the one under the cursor (shown more strongly than the others).
    pub highlighted: bool,
}

impl OverlayPhantom {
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

/// Everything shown over the parts.
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    /// Phantoms, drawn over the parts without hiding them from picking; their index is
    /// what [`Pick::phantom_at`] answers.
    pub phantoms: Vec<OverlayPhantom>,
    /// The part to outline.
    pub selected: Option<PartId>,
    /// Whether to mark every point light in its colour.
    pub show_lights: bool,
}

impl Overlay {
    /// No phantoms, no selection, no light markers.
    pub fn none() -> Self {
        Self::default()
    }
}

/// Picking: what a drawn frame shows at a pixel. A renderer's frame implements it; the
/// window asks through it.
///
/// Pixels count from `(0, 0)` at the top left of the frame; a pixel outside the frame
/// shows nothing, so both answers are `None` there.
pub trait Pick {
    /// The part drawn at pixel `(x, y)`; `None` for background or outside the frame.
    fn part_at(&self, x: u32, y: u32) -> Option<PartId>;

    /// The nearest phantom seen at pixel `(x, y)`, as an index into
    /// [`Overlay::phantoms`]; `None` where no phantom is seen or outside the frame.
    /// Phantoms do not hide parts: a pixel can show a part and a phantom in front of it.
    fn phantom_at(&self, x: u32, y: u32) -> Option<usize>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_phantom_is_plain_and_the_empty_overlay_shows_nothing() {
        let mesh = Arc::new(Mesh::default());
        let p = OverlayPhantom::new(mesh, Transform::IDENTITY);
        assert!(!p.highlighted);
        assert_eq!(p.color, Color::grey(0.8));
        let none = Overlay::none();
        assert!(none.phantoms.is_empty() && none.selected.is_none() && !none.show_lights);
    }
}
