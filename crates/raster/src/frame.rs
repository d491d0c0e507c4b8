//! What a frame is drawn with (settings) and what it produces (colour, depth, part ids).

use crate::cull::Culling;
use konstrukt_math::Color;
use konstrukt_scene::{PartId, Pick};

/// The most samples on a side of a frame: width and height times [`RenderSettings::ssaa`]
/// may be at most this. The fixed-point rasterizer keeps sample coordinates, guard band
/// included, below 2^16.
pub const MAX_SAMPLES_PER_SIDE: u32 = 32768;

/// The value of the part-id buffer where no part was drawn.
pub const NO_PART: u32 = u32::MAX;

/// The value of the phantom buffer where no phantom was drawn.
pub const NO_PHANTOM: u32 = u32::MAX;

/// How lighting is spread over a triangle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Shading {
    /// Lighting computed at each vertex and interpolated (perspective-correct) across
    /// the triangle: smooth on curved parts. The design view's default.
    #[default]
    Gouraud,
    /// Lighting computed once per triangle from its geometric normal at its centroid:
    /// every face one colour, as the coursework's faceted mode.
    Flat,
}

/// How to draw a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels (≥ 1).
    pub width: u32,
    /// Image height in pixels (≥ 1).
    pub height: u32,
    /// Supersampling: `ssaa × ssaa` samples per pixel, box-filtered; 1, 2 or 4.
    pub ssaa: u32,
    /// Gouraud or flat lighting.
    pub shading: Shading,
    /// Skip triangles facing away from the camera in every mesh. Off by default: a
    /// user's OBJ need not be closed, and the benchmark protocol draws every triangle.
    /// Meshes that say they are consistently wound ([`Mesh::cull_back_faces`], LDraw's
    /// certified parts) are culled either way.
    ///
    /// [`Mesh::cull_back_faces`]: konstrukt_mesh::Mesh::cull_back_faces
    pub cull_back_faces: bool,
    /// Draw the meshes' edge lines (LDraw's type-2 lines, and the type-5 lines where
    /// they are a silhouette), one output pixel wide. On by default; meshes without
    /// lines look the same either way.
    pub edge_lines: bool,
    /// Where nothing is drawn.
    pub background: Color,
    /// Which meshes may be skipped before their triangles are transformed (all kinds
    /// by default; see [`Culling`]).
    pub culling: Culling,
    /// Level of detail for studs: a solid stud (LDraw's `stud.dat`) whose diameter on
    /// screen is below this many output pixels is drawn with 8 sides instead of 16
    /// (half its triangles and lines). `0` (the default) draws every stud in full, so
    /// the picture is the same bytes with culling on or off; the design view uses
    /// [`STUD_LOD_PIXELS`]. Only a frame drawn with frustum or occlusion culling on
    /// draws less detail.
    pub stud_lod: f32,
    /// The smallest level: a solid stud below this many output pixels across is drawn
    /// as the disc on its top and the edge around it (8 triangles and 8 lines). `0`
    /// (the default): never; the design view uses [`STUD_CAP_PIXELS`]. Meant to be
    /// below [`RenderSettings::stud_lod`].
    pub stud_cap: f32,
    /// Part of the level of detail, so only when [`RenderSettings::stud_lod`] or
    /// [`RenderSettings::stud_cap`] is set: skip the tubes and posts under opaque
    /// bricks and plates (LDraw's `stud4.dat` and `stud3.dat`) when the eye is on the
    /// closed side of their free end, where the part's walls and top hide them. On by
    /// default (it does nothing while both are 0).
    pub skip_inner: bool,
    /// Keep the part-id buffer ([`Frame::ids`], picking). On by default. Off, a frame
    /// at 1× with no selection has no part ids: each band's fill writes its ids into
    /// a scratch band of its worker, which stays in the cache, instead of the frame's
    /// buffer, which is then neither cleared nor written (12 bytes a sample become 8).
    /// The colour and depth are the same bytes. The benchmark protocol's frames, which
    /// ask for colour and depth only, are drawn so.
    pub part_ids: bool,
}

/// The design view's [`RenderSettings::stud_lod`]: studs below this many pixels across
/// are drawn with 8 sides. How much this changes a picture is measured and bounded in
/// `docs/PERFORMANCE.md` and checked by `tests/lod.rs`.
pub const STUD_LOD_PIXELS: f32 = 8.0;

/// The design view's [`RenderSettings::stud_cap`]: studs below this many pixels across
/// are drawn as a cap (see `docs/PERFORMANCE.md` for what it changes).
pub const STUD_CAP_PIXELS: f32 = 3.0;

impl RenderSettings {
    /// A line's width in samples: one output pixel.
    pub(crate) fn line_width(&self) -> u32 {
        self.ssaa
    }

    /// The polygon offset of the faces of a mesh with lines, in samples of depth slope
    /// (see the `lines` module's docs): half a line's width and one sample more, so a
    /// line on a face is in front of it.
    pub(crate) fn face_depth_offset(&self) -> f32 {
        self.line_width() as f32 * 0.5 + 1.0
    }

    /// `width × height`, no supersampling, Gouraud shading, edge lines, black background,
    /// every kind of culling.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            ssaa: 1,
            shading: Shading::Gouraud,
            cull_back_faces: false,
            edge_lines: true,
            background: Color::BLACK,
            culling: Culling::ALL,
            stud_lod: 0.0,
            stud_cap: 0.0,
            skip_inner: true,
            part_ids: true,
        }
    }

    /// The same settings with the part-id buffer kept or not
    /// ([`RenderSettings::part_ids`]).
    pub fn with_part_ids(mut self, on: bool) -> Self {
        self.part_ids = on;
        self
    }

    /// The same settings with `n × n` supersampling.
    pub fn with_ssaa(mut self, n: u32) -> Self {
        self.ssaa = n;
        self
    }

    /// The same settings with another shading.
    pub fn with_shading(mut self, shading: Shading) -> Self {
        self.shading = shading;
        self
    }

    /// The same settings with edge lines on or off.
    pub fn with_edge_lines(mut self, on: bool) -> Self {
        self.edge_lines = on;
        self
    }

    /// The same settings with other culling.
    pub fn with_culling(mut self, culling: Culling) -> Self {
        self.culling = culling;
        self
    }

    /// The same settings with studs below `pixels` across drawn with less detail
    /// ([`RenderSettings::stud_lod`]; 0: off).
    pub fn with_stud_lod(mut self, pixels: f32) -> Self {
        self.stud_lod = pixels;
        self
    }

    /// The same settings with studs below `pixels` across drawn as a cap
    /// ([`RenderSettings::stud_cap`]; 0: off).
    pub fn with_stud_cap(mut self, pixels: f32) -> Self {
        self.stud_cap = pixels;
        self
    }

    /// The same settings with tubes and posts skipped where hidden, or not
    /// ([`RenderSettings::skip_inner`]).
    pub fn with_skip_inner(mut self, on: bool) -> Self {
        self.skip_inner = on;
        self
    }

    /// Panics unless the settings describe a frame that can be drawn.
    pub(crate) fn check(&self) {
        assert!(
            self.width > 0 && self.height > 0,
            "a frame needs at least one pixel"
        );
        assert!(
            matches!(self.ssaa, 1 | 2 | 4),
            "ssaa must be 1, 2 or 4, not {}",
            self.ssaa
        );
        assert!(
            self.width * self.ssaa <= MAX_SAMPLES_PER_SIDE
                && self.height * self.ssaa <= MAX_SAMPLES_PER_SIDE,
            "at most {MAX_SAMPLES_PER_SIDE} samples on a side ({}×{} at ssaa {})",
            self.width,
            self.height,
            self.ssaa
        );
        assert!(
            self.stud_lod >= 0.0 && self.stud_lod.is_finite(),
            "stud_lod must be a size in pixels, not {}",
            self.stud_lod
        );
        assert!(
            self.stud_cap >= 0.0 && self.stud_cap.is_finite(),
            "stud_cap must be a size in pixels, not {}",
            self.stud_cap
        );
    }
}

/// A drawn frame: RGBA8 colour, window depth and the part under every pixel.
///
/// Row-major, pixel `(0, 0)` at the top left. Depth is the window depth in `0..=1`
/// (`1` where nothing was drawn). With supersampling, colour is the box-filtered
/// average of the pixel's samples, while depth, part id and phantom come from the
/// sample nearest the pixel's centre, so picking answers with what is under the cursor.
/// Picking is asked through [`Pick`], which a frame answers from its part-id and
/// phantom buffers.
///
/// A translucent part is picked where it is the nearest translucent part in front of
/// the opaque parts (or the background): the part-id buffer holds it there, so the
/// editor can select a window pane by clicking on it. The depth buffer keeps the
/// opaque parts' depth, since translucent parts do not write depth.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) color: Vec<[u8; 4]>,
    pub(crate) depth: Vec<f32>,
    pub(crate) ids: Vec<u32>,
    pub(crate) phantoms: Vec<u32>,
}

impl Frame {
    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The colour as RGBA8 bytes, `4 · width · height` of them (alpha is 255).
    pub fn rgba(&self) -> &[u8] {
        self.color.as_flattened()
    }

    /// The colour of pixel `(x, y)`.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        self.color[self.index(x, y)]
    }

    /// Window depth per pixel, `0..=1`, row-major.
    pub fn depth(&self) -> &[f32] {
        &self.depth
    }

    /// Part id per pixel, row-major; [`NO_PART`] where no part was drawn. Where a
    /// translucent part covers the pixel, the nearest such part in front of the opaque
    /// ones. Empty for a frame drawn without part ids ([`RenderSettings::part_ids`]).
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// The window depth at pixel `(x, y)` (`1` for background): the nearest opaque
    /// part's, through any translucent ones.
    pub fn depth_at(&self, x: u32, y: u32) -> f32 {
        self.depth[self.index(x, y)]
    }

    fn index(&self, x: u32, y: u32) -> usize {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside a {}×{} frame",
            self.width,
            self.height
        );
        y as usize * self.width as usize + x as usize
    }
}

/// Picking reads the part-id buffer and the phantom buffer.
impl Pick for Frame {
    fn part_at(&self, x: u32, y: u32) -> Option<PartId> {
        if x >= self.width || y >= self.height {
            return None;
        }
        // No part anywhere in a frame drawn without part ids.
        let id = *self.ids.get(self.index(x, y))?;
        (id != NO_PART).then_some(id)
    }

    fn phantom_at(&self, x: u32, y: u32) -> Option<usize> {
        if x >= self.width || y >= self.height || self.phantoms.is_empty() {
            return None;
        }
        let p = self.phantoms[self.index(x, y)];
        (p != NO_PHANTOM).then_some(p as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picking_outside_the_frame_is_none() {
        let f = Frame {
            width: 2,
            height: 1,
            color: vec![[0, 0, 0, 255]; 2],
            depth: vec![1.0, 0.5],
            ids: vec![NO_PART, 7],
            phantoms: Vec::new(),
        };
        assert_eq!(f.part_at(0, 0), None);
        assert_eq!(f.part_at(1, 0), Some(7));
        assert_eq!(f.part_at(2, 0), None);
        assert_eq!(f.phantom_at(1, 0), None);
        assert_eq!(f.depth_at(1, 0), 0.5);
        assert_eq!(f.rgba().len(), 8);
    }

    #[test]
    fn picking_through_the_trait_reads_both_buffers() {
        let f = Frame {
            width: 3,
            height: 2,
            color: vec![[0, 0, 0, 255]; 6],
            depth: vec![1.0; 6],
            ids: vec![NO_PART, 4, 4, 9, NO_PART, 0],
            phantoms: vec![NO_PHANTOM, NO_PHANTOM, 2, 0, 1, NO_PHANTOM],
        };
        let pick: &dyn Pick = &f;
        let parts: Vec<_> = (0..6).map(|i| pick.part_at(i % 3, i / 3)).collect();
        assert_eq!(parts, [None, Some(4), Some(4), Some(9), None, Some(0)]);
        let phantoms: Vec<_> = (0..6).map(|i| pick.phantom_at(i % 3, i / 3)).collect();
        assert_eq!(phantoms, [None, None, Some(2), Some(0), Some(1), None]);
        for (x, y) in [(3, 0), (0, 2), (u32::MAX, u32::MAX)] {
            assert_eq!(pick.part_at(x, y), None, "({x}, {y})");
            assert_eq!(pick.phantom_at(x, y), None, "({x}, {y})");
        }
    }

    #[test]
    fn the_sample_limit_is_checked_with_supersampling() {
        let side = MAX_SAMPLES_PER_SIDE / 4;
        RenderSettings::new(side, 1).with_ssaa(4).check();
        let too_wide = std::panic::catch_unwind(|| {
            RenderSettings::new(side + 1, 1).with_ssaa(4).check();
        });
        assert!(too_wide.is_err(), "{} samples across", (side + 1) * 4);
    }

    #[test]
    #[should_panic(expected = "ssaa must be 1, 2 or 4")]
    fn bad_ssaa_is_refused() {
        RenderSettings::new(4, 4).with_ssaa(3).check();
    }
}
