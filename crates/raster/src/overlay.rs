//! How the design view draws the scene crate's [`Overlay`]: how translucent and how
//! bright phantoms are, the selection outline's colour and width, the light markers'
//! size.
//!
//! [`Overlay`]: konstrukt_scene::Overlay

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
