//! Culling of whole meshes before their triangles are transformed: those wholly
//! outside the view (frustum culling) and those wholly behind what is drawn in front of
//! them (occlusion culling). Both are conservative, so the picture is the same bytes
//! with culling on or off.
//!
//! **Frustum.** A mesh's box (its vertices and the ends of its lines) is tested
//! against the six planes of the view in clip space, the side planes moved out by a
//! line's width and two samples: if every corner is outside one plane, so is every
//! triangle and line of the mesh, and none of them covers a sample.
//!
//! **Occlusion.** A coarse depth buffer holds, per sample and per [`TILE`]×[`TILE`]
//! tile of samples, a depth that the finished depth buffer is sure to be at or in
//! front of. It is built from each opaque mesh's largest triangles
//! ([`OCCLUDER_TRIANGLES`] per mesh, those that will be drawn: facing the camera if the
//! mesh is culled, inside every clip plane): each sample that a triangle covers by the
//! exact fill rule of `setup` gets at most the triangle's depth plane there (in `f64`)
//! padded by its polygon offset and the rounding of the fill loop's `f32` plane, and
//! never more than its farthest vertex, padded alike; a tile takes the farthest of its
//! samples. Since the depth test only ever lowers a sample's depth, the finished buffer
//! is at or in front of it. A box wholly in front of the near plane whose nearest
//! corner is farther than every tile its screen rectangle touches (or, for a small
//! rectangle, than every sample it may cover where a tile is not enough) would only
//! draw fragments that fail the depth test (`LESS`) against the finished buffer, or
//! that a nearer fragment overwrites: it is not drawn. Where the nearest corner is not
//! enough (a stud's box inside the brick above is behind its walls, but its nearest
//! corner is nearer than the walls at the far side of its rectangle), each sample is
//! tested against the depth of the box itself there: the largest of the depth planes
//! of the box's faces that face the eye, less their slope over the distance from a
//! sample to the point it draws (`FrontFaces`). Lines, which are tested against
//! the faces' depth after every opaque part, fail too, and so would a translucent
//! part's faces. The margins ([`OCCLUDER_SLACK`], [`OCCLUDED_MARGIN`]) cover the
//! rounding of depth in `f32` and the lines' bias towards the viewer.
//!
//! **Below the part.** Both tests are made per mesh, then, for a mesh that stays, per
//! cluster of its triangles and per run of its lines (`clusters`), before any vertex
//! is transformed: a part that shows a little draws only the clusters that may show,
//! so a stud inside the brick above or a tube inside a closed brick is skipped. The
//! kept clusters draw their triangles in the mesh's order, so the picture is the same.
//!
//! Phantoms are never culled: they are few and the editor's user is looking at them.

use crate::clusters::{Clustered, NO_STUD};
use crate::frame::RenderSettings;
use crate::items::Item;
use crate::lod::{Level, LodView, largest_column};
use crate::setup::{Setup, area2, is_drawn, sample_bounds};
use crate::viewport::{ATTRS, SUB, SUB_BITS, ScreenVertex, Viewport, floor_i32};
use konstrukt_math::Aabb;
use konstrukt_math::glam::{Mat3, Vec3, Vec4};
use konstrukt_mesh::{Mesh, Paint as MeshPaint};
use rayon::prelude::*;
use std::sync::Arc;

/// Samples on a side of a tile of the coarse depth buffer.
pub(crate) const TILE: usize = 8;
/// How many of a mesh's largest triangles stand for it in the coarse depth buffer.
pub(crate) const OCCLUDER_TRIANGLES: usize = 32;
/// Added to an occluding triangle's farthest depth: more than `f32` rounding of its
/// depth plane at any sample it covers.
pub(crate) const OCCLUDER_SLACK: f32 = 2.0e-6;
/// How much farther than a tile's depth a mesh's nearest corner must be: the lines'
/// bias towards the viewer (`lines::LINE_DEPTH_BIAS`), plus rounding.
pub(crate) const OCCLUDED_MARGIN: f32 = 4.0e-6;
/// How far out of a cluster's projected box the centre of a sample its triangles
/// cover may lie: the snapped vertices are within 1/512 of a sample of their
/// projection on each axis (`viewport::SUB`), so every sample a snapped triangle
/// covers is that close to a point of the exact one; 1/16 adds room for the rounding
/// of the projection and of the box's corners (`Item::clip_corners`), thousandths of
/// a sample at most.
const CLUSTER_MARGIN: f32 = 1.0 / 16.0;
/// How much nearer than its plane a face's bound is taken ([`FrontFaces`]): the
/// rounding of the corners' depths, grown by extrapolating the plane over the box.
const PLANE_MARGIN: f64 = 1.0e-5;
/// Added to half a line's width for how far from the line a sample it draws may lie:
/// the rounding of its ends' projection, with room to spare.
const LINE_REACH_SLACK: f32 = 1.0 / 16.0;
/// How far (relative to `w`) past the near or far plane a box's corner must be for
/// the box to be outside it: far more than the rounding of `Item::clip_corners`.
const NEAR_FAR_TOLERANCE: f32 = 1.0e-5;
/// Items per job of the coarse depth pass.
const OCCLUDER_JOB: usize = 64;
/// Items per job of the cutting of items into their pieces.
const PIECES_JOB: usize = 64;

/// Which kinds of culling the rasterizer does. All on by default
/// ([`RenderSettings::new`]); each can be turned off, and with frustum and occlusion
/// culling off every triangle of the scene goes through the vertex stage, as the
/// benchmark protocol's raster task asks.
///
/// [`RenderSettings::new`]: crate::RenderSettings::new
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Culling {
    /// Skip meshes whose box is wholly outside the view. Never changes the picture.
    pub frustum: bool,
    /// Skip meshes wholly hidden behind the larger faces of opaque parts in front of
    /// them (see the module docs). Never changes the picture.
    pub occlusion: bool,
    /// Skip the back faces of meshes that say they are consistently wound
    /// ([`Mesh::cull_back_faces`]: LDraw's BFC-certified parts). Turning it off draws
    /// them two-sided, which shows the faces LDraw says are invisible where a part is
    /// open (the inside of a brick's walls seen from below).
    ///
    /// [`Mesh::cull_back_faces`]: konstrukt_mesh::Mesh::cull_back_faces
    pub back_faces: bool,
}

impl Culling {
    /// Every kind of culling (the design view's default).
    pub const ALL: Self = Self {
        frustum: true,
        occlusion: true,
        back_faces: true,
    };
    /// No frustum or occlusion culling; certified meshes' back faces are still skipped.
    /// Every mesh of the scene is transformed and every triangle set up.
    pub const NONE: Self = Self {
        frustum: false,
        occlusion: false,
        back_faces: true,
    };
}

impl Default for Culling {
    fn default() -> Self {
        Self::ALL
    }
}

/// What the last frame drew, and what culling saved (see [`Rasterizer::stats`]).
///
/// Counts are of drawn meshes: a part whose mesh has translucent faces is drawn as two
/// (its opaque faces, then its translucent ones) and counts twice.
///
/// [`Rasterizer::stats`]: crate::Rasterizer::stats
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Meshes to draw before culling (parts and phantoms).
    pub meshes: usize,
    /// Meshes skipped because their box is outside the view.
    pub frustum_culled: usize,
    /// Meshes skipped because they are hidden behind others.
    pub occlusion_culled: usize,
    /// Triangles of every mesh before culling.
    pub triangles: usize,
    /// Triangles of the meshes and clusters drawn (each one set up, unless it faces
    /// away or lies outside the view).
    pub triangles_drawn: usize,
    /// Clusters tested in the meshes that were not culled whole (those of more than one
    /// cluster).
    pub clusters: usize,
    /// Clusters of those skipped because they are outside the view or hidden.
    pub clusters_culled: usize,
    /// Lines of every mesh before culling (edges and conditional edges; 0 with lines
    /// off).
    pub lines: usize,
    /// Lines of the meshes and runs of lines drawn (each one tested, set up unless it
    /// is a conditional line that is not a silhouette).
    pub lines_drawn: usize,
    /// Studs drawn with less detail, with 8 sides or as a cap
    /// ([`RenderSettings::stud_lod`], [`RenderSettings::stud_cap`]).
    ///
    /// [`RenderSettings::stud_lod`]: crate::RenderSettings::stud_lod
    /// [`RenderSettings::stud_cap`]: crate::RenderSettings::stud_cap
    pub studs_low: usize,
    /// Of those, the studs drawn as a cap.
    pub studs_cap: usize,
    /// Tubes and posts under bricks and plates not drawn because the eye is on the
    /// closed side of their free end (with the level of detail on; see
    /// [`RenderSettings::stud_lod`]).
    ///
    /// [`RenderSettings::stud_lod`]: crate::RenderSettings::stud_lod
    pub inner_skipped: usize,
}

impl RenderStats {
    /// Meshes drawn.
    pub fn meshes_drawn(&self) -> usize {
        self.meshes - self.frustum_culled - self.occlusion_culled
    }
}

/// What culling needs of a distinct mesh, found once (see `clusters::ClusterCache`).
pub(crate) struct MeshInfo {
    /// Its vertices and the ends of its lines.
    pub bounds: Aabb,
    /// Its largest triangles of an opaque colour.
    pub occluders: Vec<[Vec3; 3]>,
}

impl MeshInfo {
    /// The box and the largest triangles of `mesh`, none of them in one of the ranges
    /// `skip` (first triangle and one past the last).
    pub fn new(mesh: &Mesh, skip: &[[u32; 2]]) -> Self {
        let ends = mesh
            .edges
            .iter()
            .flat_map(|e| e.ends)
            .chain(mesh.conditional_edges.iter().flat_map(|e| e.ends));
        let bounds = Aabb::from_points(mesh.positions.iter().copied().chain(ends));
        let occluders = largest_triangles(mesh, OCCLUDER_TRIANGLES, skip);
        Self { bounds, occluders }
    }
}

/// The `k` triangles of `mesh` with the largest area among those of an opaque colour
/// and outside the ranges `skip`.
fn largest_triangles(mesh: &Mesh, k: usize, skip: &[[u32; 2]]) -> Vec<[Vec3; 3]> {
    let mut skipped = vec![false; mesh.triangle_count()];
    for &[a, b] in skip {
        let n = skipped.len();
        skipped[(a as usize).min(n)..(b as usize).min(n)].fill(true);
    }
    let skipped = |t: usize| skipped[t];
    let mut areas: Vec<(f32, u32)> = (0..mesh.triangle_count())
        .filter(|&t| !matches!(mesh.face_paint(t), MeshPaint::Fixed(c) if c.alpha < 1.0))
        .filter(|&t| !skipped(t))
        .map(|t| {
            let [a, b, c] = mesh.triangle(t);
            ((b - a).cross(c - a).length_squared(), t as u32)
        })
        .filter(|(a, _)| *a > 0.0 && a.is_finite())
        .collect();
    if areas.len() > k {
        // Largest first; ties by index, so the choice is the same on every run.
        areas.select_nth_unstable_by(k - 1, |x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
        areas.truncate(k);
    }
    areas.sort_unstable_by_key(|&(_, t)| t);
    areas
        .into_iter()
        .map(|(_, t)| mesh.triangle(t as usize))
        .collect()
}

/// Where a mesh's box lies on screen.
#[derive(Clone, Copy, Debug)]
struct ScreenBox {
    /// Smallest and largest sample x and y of the corners.
    min: [f32; 2],
    max: [f32; 2],
    /// The nearest corner's window depth.
    near: f32,
    /// The projected corners (x, y in samples, window depth), in the order of
    /// `Aabb::corners`, for [`FrontFaces::new`].
    corners: [[f32; 3]; 8],
    /// Which faces of the box face the eye: bit `2k` the face where axis `k` is at its
    /// least, bit `2k + 1` where it is at its largest; 0 if the eye is not known.
    facing: u8,
}

/// The window depth planes of the faces of a box that face the eye, at most three.
///
/// The box is convex, so a ray from the eye that meets it enters it where it crosses
/// the last of the planes of those faces: at any point `p` of the box's projection, the
/// nearest depth of the box along the ray through `p` is the largest of the planes'
/// depths at `p`. Window depth over a plane is affine in screen space, so a plane is
/// `z = c + a·x + b·y` (x and y in samples). Anything drawn from inside the box at a
/// sample `s` has the depth of a point `p` of the box's projection near `s`: within
/// `across` of it along one of the axes, and `any` on each ([`Reach`]), so its depth is
/// at least `max(plane(s) − max(|a|, |b|)·across − (|a| + |b|)·any)` over the planes,
/// and at least the nearest corner's depth. A face seen nearly edge-on is left out (a
/// smaller bound, still a bound).
#[derive(Clone, Copy, Debug, Default)]
struct FrontFaces {
    len: usize,
    /// `[c, a, b]` per face.
    planes: [[f64; 3]; 3],
}

impl FrontFaces {
    /// Which faces of `bounds` (in the mesh's frame) face `eye` (in the mesh's frame),
    /// as [`ScreenBox::facing`] says them (none for a NaN eye).
    fn facing(bounds: &Aabb, eye: Vec3) -> u8 {
        let mut bits = 0;
        for axis in 0..3 {
            bits |= ((eye[axis] < bounds.min[axis]) as u8) << (2 * axis);
            bits |= ((eye[axis] > bounds.max[axis]) as u8) << (2 * axis + 1);
        }
        bits
    }

    /// The planes of the faces `facing` (as [`ScreenBox::facing`] says them) of a box
    /// whose projected corners are `p` (window x, y in samples and depth, in the order
    /// of `Aabb::corners`: bit 0 of the index is x at its largest, bit 1 y, bit 2 z),
    /// for use over a rectangle at most `extent` samples on a side.
    ///
    /// A plane found from three corners carries their rounding (some ten-thousandths
    /// of a sample in x and y, a few units in the last place of depth), and away from
    /// them that grows with the distance over the face's width on screen. A face is
    /// used only if it is at least a sixteenth of `extent` wide: then the error is under
    /// 1/100 of its slope in x and y (the reach pads 1/16) and under 16 times the
    /// corners' rounding of depth ([`PLANE_MARGIN`] pads the bound for it).
    fn new(facing: u8, p: &[[f32; 3]; 8], extent: f64) -> Self {
        let mut out = Self::default();
        for axis in 0..3 {
            let bit = 1usize << axis;
            let base = match (facing >> (2 * axis)) & 3 {
                1 => 0,
                2 => bit,
                _ => continue, // the eye is between the two faces: neither faces it
            };
            let (b1, b2) = (1 << ((axis + 1) % 3), 1 << ((axis + 2) % 3));
            let q = [p[base], p[base | b1], p[base | b2]].map(|c| c.map(f64::from));
            let (dx1, dy1, dz1) = (q[1][0] - q[0][0], q[1][1] - q[0][1], q[1][2] - q[0][2]);
            let (dx2, dy2, dz2) = (q[2][0] - q[0][0], q[2][1] - q[0][1], q[2][2] - q[0][2]);
            let det = dx1 * dy2 - dx2 * dy1;
            // The triangle's least height: twice its area over its longest side (the
            // largest square by comparisons, which pass over a NaN as `f64::max` does).
            let longest = [(dx1, dy1), (dx2, dy2), (dx1 - dx2, dy1 - dy2)]
                .map(|(x, y)| x * x + y * y)
                .into_iter()
                .fold(0.0, |m, s| if s > m { s } else { m })
                .sqrt();
            let width = det.abs() / longest;
            // Narrow on screen (nearly edge-on): left out.
            if !width.is_finite() || width < (extent / 16.0).max(1.0 / 64.0) {
                continue;
            }
            let a = (dz1 * dy2 - dz2 * dy1) / det;
            let b = (dx1 * dz2 - dx2 * dz1) / det;
            let c = q[0][2] - a * q[0][0] - b * q[0][1];
            if a.is_finite() && b.is_finite() && c.is_finite() {
                out.planes[out.len] = [c, a, b];
                out.len += 1;
            }
        }
        out
    }

    /// [`Self::bound`] at one point `(x, y)` of the screen (in samples).
    #[cfg(test)]
    fn bound_at(&self, near: f32, x: f64, y: f64, reach: Reach) -> f64 {
        self.padded(near, reach).max_at(|_, _| (x, y))
    }

    /// A depth that anything drawn from inside the box with `reach` at a sample centre
    /// in the columns `x0..=x1` and rows `y0..=y1` is at or behind; at least `near`.
    #[cfg(test)]
    fn bound(&self, near: f32, xs: [usize; 2], ys: [usize; 2], reach: Reach) -> f64 {
        self.padded(near, reach).bound(xs, ys)
    }

    /// The planes lowered by what `reach` and the rounding pad them with, for bounds
    /// of what has that reach: each pad found once, not at every sample tested.
    #[inline]
    fn padded(&self, near: f32, reach: Reach) -> PaddedFaces {
        let (across, any) = (reach.across as f64, reach.any as f64);
        let mut planes = self.planes;
        for p in &mut planes[..self.len] {
            let [c, a, b] = *p;
            let pad = a.abs().max(b.abs()) * across + (a.abs() + b.abs()) * any;
            *p = [c - pad - PLANE_MARGIN, a, b];
        }
        PaddedFaces {
            near: near as f64,
            len: self.len,
            planes,
        }
    }
}

/// [`FrontFaces`] padded for one [`Reach`] ([`FrontFaces::padded`]): per face
/// `[c − pad − PLANE_MARGIN, a, b]`, and the nearest corner's depth. The pads are
/// some 10^-5 and more, far above the few units in the last place of `f64` by which
/// subtracting them first differs from subtracting them last.
#[derive(Clone, Copy, Debug)]
struct PaddedFaces {
    near: f64,
    len: usize,
    planes: [[f64; 3]; 3],
}

impl PaddedFaces {
    /// A depth that anything drawn from inside the box with this reach at a sample
    /// centre in the columns `x0..=x1` and rows `y0..=y1` is at or behind; at least
    /// the nearest corner's depth.
    #[inline]
    fn bound(&self, [x0, x1]: [usize; 2], [y0, y1]: [usize; 2]) -> f64 {
        let (x0, x1) = (x0 as f64 + 0.5, x1 as f64 + 0.5);
        let (y0, y1) = (y0 as f64 + 0.5, y1 as f64 + 0.5);
        // An affine function's least value over a rectangle is at a corner.
        self.max_at(|a, b| (if a > 0.0 { x0 } else { x1 }, if b > 0.0 { y0 } else { y1 }))
    }

    /// The largest over the planes of each one's padded depth at the point
    /// `at(a, b)` gives for its slopes, and at least `near`. By comparisons, which give
    /// `f64::max`'s results without its tests for NaN while `near` is a number (as
    /// [`Coarse::hides`] makes sure): a NaN depth is passed over, as `max` passes it.
    #[inline]
    fn max_at(&self, at: impl Fn(f64, f64) -> (f64, f64)) -> f64 {
        debug_assert!(!self.near.is_nan());
        let mut z = self.near;
        for &[c, a, b] in &self.planes[..self.len] {
            let (x, y) = at(a, b);
            let d = c + a * x + b * y;
            z = if d > z { d } else { z };
        }
        z
    }
}

/// What the frustum test found.
enum Place {
    /// Wholly outside one plane.
    Outside,
    /// In view; where on screen if the box is wholly in front of the near plane.
    Inside(Option<ScreenBox>),
}

/// Where `bounds` of `item` lies; the side planes are moved out by `margin` samples.
/// With `eye` (the eye in the mesh's frame), a box wholly in front of the near plane
/// gets the depth planes of its faces that face the eye ([`FrontFaces`]).
///
/// The eight corners are tested and projected four at a time, one corner per lane:
/// the same operations as one corner at a time (`Viewport::project_unsnapped`), so the
/// same box to the bit.
fn place(item: &Item<'_>, bounds: &Aabb, vp: &Viewport, margin: f32, eye: Option<Vec3>) -> Place {
    if bounds.is_empty() {
        return Place::Outside; // no vertices, no lines
    }
    let kx = 1.0 + 2.0 * margin / vp.width as f32;
    let ky = 1.0 + 2.0 * margin / vp.height as f32;
    let c = item.clip_corners(bounds);
    let lanes = |h: usize, f: fn(&Vec4) -> f32| {
        Vec4::new(
            f(&c[4 * h]),
            f(&c[4 * h + 1]),
            f(&c[4 * h + 2]),
            f(&c[4 * h + 3]),
        )
    };
    let mut out = [0xffu32; 6];
    let mut front = true;
    let mut sb = ScreenBox {
        min: [f32::INFINITY; 2],
        max: [f32::NEG_INFINITY; 2],
        near: f32::INFINITY,
        corners: [[0.0; 3]; 8],
        // Set when the box is made: set last, its one-byte store stalled the copy of
        // the box out of this function.
        facing: eye.map_or(0, |eye| FrontFaces::facing(bounds, eye)),
    };
    for h in 0..2 {
        let (x, y, z, w) = (
            lanes(h, |v| v.x),
            lanes(h, |v| v.y),
            lanes(h, |v| v.z),
            lanes(h, |v| v.w),
        );
        // Written so that a NaN is outside no plane (it is never culled). The corners
        // are found with a few more roundings than a vertex (`Item::clip_corners`):
        // the side planes' margin covers them, the near and far planes get their own.
        let tol = w.abs() * NEAR_FAR_TOLERANCE;
        let bits =
            |m: konstrukt_math::glam::BVec4A| m.bitmask() << (4 * h) | !(0xf << (4 * h)) & 0xff;
        out[0] &= bits(x.cmplt(-w * kx));
        out[1] &= bits(x.cmpgt(w * kx));
        out[2] &= bits(y.cmplt(-w * ky));
        out[3] &= bits(y.cmpgt(w * ky));
        out[4] &= bits(z.cmplt(-w - tol));
        out[5] &= bits(z.cmpgt(w + tol));
        let finite = x.is_finite_mask() & y.is_finite_mask() & z.is_finite_mask();
        let ahead = w.cmpgt(Vec4::ZERO) & z.cmpge(-w) & finite & w.is_finite_mask();
        if ahead.all() {
            let [px, py, pz] = vp.project_unsnapped4(x, y, z, w);
            if (px.is_nan_mask() | py.is_nan_mask() | pz.is_nan_mask()).any() {
                front = false; // 0·∞ from a `w` too small to invert: not tested
                continue;
            }
            // No NaN here (tested above): comparisons give `min`'s and `max`'s results
            // without their tests for NaN.
            let less = |a: f32, b: f32| if b < a { b } else { a };
            let more = |a: f32, b: f32| if b > a { b } else { a };
            sb.min = [
                less(sb.min[0], px.min_element()),
                less(sb.min[1], py.min_element()),
            ];
            sb.max = [
                more(sb.max[0], px.max_element()),
                more(sb.max[1], py.max_element()),
            ];
            sb.near = less(sb.near, pz.min_element());
            for k in 0..4 {
                sb.corners[4 * h + k] = [px[k], py[k], pz[k]];
            }
        } else {
            front = false;
        }
    }
    if out.contains(&0xff) {
        Place::Outside
    } else {
        Place::Inside(front.then_some(sb))
    }
}

/// The coarse depth buffer: per sample and per tile, a depth the finished buffer is
/// sure to be at or in front of.
struct Coarse {
    width: usize,
    cols: usize,
    /// Per tile, the farthest of its samples' bounds.
    depth: Vec<f32>,
    /// Per sample, the bound.
    samples: Vec<f32>,
}

/// The coarse depth buffer's storage, kept by the rasterizer between frames.
#[derive(Default)]
pub(crate) struct CoarseStore {
    depth: Vec<f32>,
    samples: Vec<f32>,
    /// Whether `samples` is this frame's (the last frame culled by occlusion).
    fresh: bool,
    /// Per band of rows of the coarse pass, the occluders that reach it (their job
    /// and place in it).
    bins: Vec<Vec<[u32; 2]>>,
    /// The occluders, per job of `OCCLUDER_JOB` items: kept between frames, so that a
    /// frame neither grows them anew nor copies them into one list.
    occluders: Vec<Vec<Occluder>>,
}

impl CoarseStore {
    /// The last frame's coarse buffer per sample, row by row, if that frame was culled
    /// by occlusion (empty otherwise): depths that its opaque parts' finished depth
    /// buffer is sure to be at or in front of (see the module docs).
    pub(crate) fn behind(&self) -> &[f32] {
        if self.fresh { &self.samples } else { &[] }
    }
}

/// The rows of samples an occluder's corners span (floor of their y), unclamped.
fn occluder_rows(v: &[ScreenVertex; 3]) -> [i32; 2] {
    let top = v[0].y.min(v[1].y).min(v[2].y) >> SUB_BITS;
    let bottom = v[0].y.max(v[1].y).max(v[2].y) >> SUB_BITS;
    [top, bottom]
}

/// An occluding triangle on screen, oriented to positive area, and how much farther
/// than its depth plane any depth the fill loop writes for it may be.
#[derive(Clone, Copy)]
struct Occluder {
    v: [ScreenVertex; 3],
    area: i64,
    /// The polygon offset, the rounding of `f32` interpolation, and slack.
    pad: f32,
    /// The farthest vertex's depth, plus `pad`.
    cap: f32,
}

/// Rows of samples per job of the coarse depth pass (whole tiles).
const COARSE_BAND: usize = 8 * TILE;
/// Samples a box may cover on screen and still be tested sample by sample where the
/// tiles do not hide it.
const FINE_SAMPLES: usize = 64 * 64;

impl Coarse {
    /// The coarse buffer of the drawn, unclipped triangles `tris` (in jobs): each
    /// lowers the samples it covers (by the fill rule) to its bound there (its depth
    /// plane, padded, at most its farthest vertex, padded), and a tile takes the
    /// farthest of its samples. Bands of rows are drawn in parallel; each sample keeps
    /// the nearest bound, so the order of the triangles does not matter.
    /// `store` lends the buffers (kept between frames, so that a frame does not
    /// fault in fresh pages for them).
    fn new(vp: &Viewport, tris: &[Vec<Occluder>], store: &mut CoarseStore) -> Self {
        let (w, h) = (vp.width as usize, vp.height as usize);
        let cols = w.div_ceil(TILE);
        let rows = h.div_ceil(TILE);
        let mut depth = std::mem::take(&mut store.depth);
        depth.clear();
        depth.resize(cols * rows, 1.0);
        let mut samples = std::mem::take(&mut store.samples);
        samples.resize(w * h, 1.0);
        // Each band visits only the triangles that reach its rows.
        let nbands = h.div_ceil(COARSE_BAND);
        let mut binned = std::mem::take(&mut store.bins);
        binned.resize_with(nbands, Vec::new);
        binned.truncate(nbands);
        binned.iter_mut().for_each(Vec::clear);
        for (j, job) in tris.iter().enumerate() {
            for (k, o) in job.iter().enumerate() {
                let [top, bottom] = occluder_rows(&o.v);
                if bottom < 0 || top >= h as i32 {
                    continue;
                }
                let (top, bottom) = (top.max(0) as usize, (bottom as usize).min(h - 1));
                for band in &mut binned[top / COARSE_BAND..=bottom / COARSE_BAND] {
                    band.push([j as u32, k as u32]);
                }
            }
        }
        depth
            .par_chunks_mut(cols * (COARSE_BAND / TILE))
            .zip(samples.par_chunks_mut(w * COARSE_BAND))
            .zip(&binned)
            .enumerate()
            .for_each_with(Vec::new(), |far, (band, ((tiles, samples), binned))| {
                let y0 = band * COARSE_BAND;
                let nrows = COARSE_BAND.min(h - y0);
                let limit = [y0 as i32, (y0 + nrows) as i32 - 1];
                samples.fill(1.0);
                for o in binned.iter().map(|&[j, k]| &tris[j as usize][k as usize]) {
                    let tri = &o.v;
                    let Some(setup) = Setup::new(tri, vp.width, limit) else {
                        continue;
                    };
                    let plane = DepthPlane::new(tri, o.area);
                    setup.spans(|r, first, last| {
                        let row = (r as usize - y0) * w;
                        let z0 = plane.at(first, r);
                        // Each sample's depth from the row's first: no chain of sums.
                        let run = &mut samples[row + first as usize..=row + last as usize];
                        lower_run(run, z0, plane.ddx, o.pad, o.cap);
                    });
                }
                tile_maxima(tiles, &samples[..nrows * w], w, far);
            });
        store.bins = binned;
        Self {
            width: w,
            cols,
            depth,
            samples,
        }
    }

    /// Whether everything inside `sb` is farther than the coarse buffer at every sample
    /// what the box holds may draw: tile by tile, and where a tile does not hide it and
    /// the box is small, sample by sample. What is drawn from inside the box at a
    /// sample comes from near it ([`Reach`]), so only samples whose centres are that
    /// near the box's rectangle are tested, each against the bound of
    /// [`PaddedFaces::bound`].
    fn hides(&self, sb: &ScreenBox, reach: Reach) -> bool {
        let margin = reach.across + reach.any;
        if !sb.near.is_finite() {
            return false;
        }
        let height = self.samples.len() / self.width;
        // The samples whose centres may lie inside: sample k's centre is at k + 0.5.
        let first = |v: f32| floor_i32(v - margin).max(0) as usize;
        let last = |v: f32, n: usize| (floor_i32(v + margin).max(0) as usize).min(n - 1);
        let (sx0, sy0) = (first(sb.min[0]), first(sb.min[1]));
        let (sx1, sy1) = (last(sb.max[0], self.width), last(sb.max[1], height));
        if sx0 > sx1 || sy0 > sy1 {
            return false;
        }
        let fine = (sx1 - sx0 + 1) * (sy1 - sy0 + 1) <= FINE_SAMPLES;
        let (xs, ys) = ([sx0, sx1], [sy0, sy1]);
        // The sample in the middle decides most boxes that show, at once.
        let (cx, cy) = ((sx0 + sx1) / 2, (sy0 + sy1) / 2);
        let middle = self.samples[cy * self.width + cx];
        // First against the nearest corner alone, which is cheap; then, if that is not
        // enough, against the planes of the faces facing the eye.
        let near = sb.near - OCCLUDED_MARGIN;
        if middle < near && self.hidden(xs, ys, fine, |_, _| near) {
            return true;
        }
        let extent = (sx1 - sx0).max(sy1 - sy0) as f64 + 1.0;
        let faces = FrontFaces::new(sb.facing, &sb.corners, extent).padded(sb.near, reach);
        // Less the margin for the rounding of depths.
        let limit = |xs, ys| (faces.bound(xs, ys) - OCCLUDED_MARGIN as f64) as f32;
        // Where a box shows in part, it often does at its rim: nine samples across it
        // decide those before a scan of all of them.
        let probe = |x: usize, y: usize| self.samples[y * self.width + x] < limit([x, x], [y, y]);
        faces.len > 0
            && middle < limit([cx, cx], [cy, cy])
            && [sy0, cy, sy1]
                .iter()
                .all(|&y| [sx0, cx, sx1].iter().all(|&x| probe(x, y)))
            && self.hidden(xs, ys, fine, limit)
    }

    /// Whether the coarse buffer is nearer than `limit` over the samples of columns
    /// `xs` and rows `ys` (first and last): tile by tile, and where a tile is not and
    /// `fine` is set, row by row and sample by sample. `limit(columns, rows)` must be
    /// at most the bound at every sample of those columns and rows.
    fn hidden(
        &self,
        [sx0, sx1]: [usize; 2],
        [sy0, sy1]: [usize; 2],
        fine: bool,
        limit: impl Fn([usize; 2], [usize; 2]) -> f32,
    ) -> bool {
        (sy0 / TILE..=sy1 / TILE).all(|ty| {
            (sx0 / TILE..=sx1 / TILE).all(|tx| {
                let (ry0, ry1) = ((ty * TILE).max(sy0), (ty * TILE + TILE - 1).min(sy1));
                let (rx0, rx1) = ((tx * TILE).max(sx0), (tx * TILE + TILE - 1).min(sx1));
                if self.depth[ty * self.cols + tx] < limit([rx0, rx1], [ry0, ry1]) {
                    return true;
                }
                if !fine {
                    return false;
                }
                (ry0..=ry1).all(|y| {
                    let row = &self.samples[y * self.width + rx0..=y * self.width + rx1];
                    let least = limit([rx0, rx1], [y, y]);
                    row.iter().all(|&d| d < least)
                        || (row.iter().zip(rx0..)).all(|(&d, x)| d < limit([x, x], [y, y]))
                })
            })
        })
    }
}

/// Lowers each sample of `run` to an occluder's bound there: its depth plane, starting
/// at `z0` and rising by `ddx` a sample, rounded to `f32` and padded by `pad`, and at
/// most `cap`. Each sample's depth is taken from the run's first (no chain of sums).
/// The counter is an `i32`, whose conversion to `f64` is cheaper than `usize`'s and
/// the same (a run is shorter than 2^31 samples).
///
/// The `min`s are comparisons, which the compiler does without `f32::min`'s tests for
/// NaN, and give its results: a NaN `cap` is taken as `∞` (`b.min(NaN)` is `b`), a NaN
/// bound `b` then gives `cap` as `b.min(cap)` does, and no sample is NaN (each is 1 or
/// a comparison's lesser number).
#[inline]
fn lower_run(run: &mut [f32], z0: f64, ddx: f64, pad: f32, cap: f32) {
    let cap = if cap.is_nan() { f32::INFINITY } else { cap };
    for (k, d) in (0i32..).zip(run.iter_mut()) {
        let z = z0 + ddx * f64::from(k);
        let b = z as f32 + pad;
        let b = if b < cap { b } else { cap };
        *d = if b < *d { b } else { *d };
    }
}

/// Each tile of a band of `TILE`-row strips the farthest of its samples: for each
/// strip, the rows' maxima sample by sample first (whole rows at once), then each
/// tile's across its `TILE` columns.
/// No sample is NaN (each is 1 or a `min` with a number), and `max` of numbers is the
/// same in any order, but for the sign of a zero, which no comparison sees.
/// `far` is scratch for one row.
fn tile_maxima(tiles: &mut [f32], samples: &[f32], w: usize, far: &mut Vec<f32>) {
    let cols = w.div_ceil(TILE);
    for (trow, strip) in tiles.chunks_mut(cols).zip(samples.chunks(TILE * w)) {
        far.clear();
        far.resize(w, 0.0);
        for row in strip.chunks_exact(w) {
            for (f, &d) in far.iter_mut().zip(row) {
                // `max` of two numbers, which the compiler does four lanes at a time.
                *f = if d > *f { d } else { *f };
            }
        }
        for (tile, run) in trow.iter_mut().zip(far.chunks(TILE)) {
            *tile = run.iter().fold(0.0, |m: f32, &d| m.max(d));
        }
    }
}

/// A triangle's depth as a plane over the screen, in `f64`: exact but for rounding far
/// below `f32`'s.
struct DepthPlane {
    z0: f64,
    x0: f64,
    y0: f64,
    ddx: f64,
    ddy: f64,
}

impl DepthPlane {
    /// The plane of `v`, whose doubled fixed-point area is `area` (non-zero).
    fn new(v: &[ScreenVertex; 3], area: i64) -> Self {
        let s = 1.0 / SUB as f64;
        let d = |i: usize| {
            (
                (v[i].x - v[0].x) as f64 * s,
                (v[i].y - v[0].y) as f64 * s,
                (v[i].z - v[0].z) as f64,
            )
        };
        let ((d1x, d1y, g1), (d2x, d2y, g2)) = (d(1), d(2));
        let inv_area = 1.0 / (area as f64 * s * s);
        Self {
            z0: v[0].z as f64,
            x0: v[0].x as f64 * s,
            y0: v[0].y as f64 * s,
            ddx: (g1 * d2y - g2 * d1y) * inv_area,
            ddy: (g2 * d1x - g1 * d2x) * inv_area,
        }
    }

    /// The depth at the centre of sample `(c, r)`.
    fn at(&self, c: i32, r: i32) -> f64 {
        self.z0 + self.ddx * (c as f64 + 0.5 - self.x0) + self.ddy * (r as f64 + 0.5 - self.y0)
    }
}

/// The triangles of `tris` (of `item`) that will be drawn unclipped, on screen, with
/// how far the depths the fill loop writes for each may lie behind its plane.
///
/// With `eye` (the eye in the mesh's frame, given when the item culls its back faces)
/// a triangle that does not face it is left out before it is transformed: it is a back
/// face or edge-on, so it is not drawn, or at most as a sliver that the rounding of
/// the fixed-point area lets through. An occluder left out only leaves the buffer
/// farther, so this can never hide what shows.
fn occluders(
    item: &Item<'_>,
    tris: &[[Vec3; 3]],
    eye: Option<Vec3>,
    vp: &Viewport,
    out: &mut Vec<Occluder>,
) {
    for tri in tris {
        if eye.is_some_and(|eye| !faces(tri, eye)) {
            continue;
        }
        let clip = tri.map(|p| item.to_clip(p));
        if clip.iter().any(|&c| vp.outcode(c) != 0) {
            continue; // clipped: left out, which is safe
        }
        // Each corner projected in place (through `array::map` each came back through
        // memory, and its loads waited on the stores).
        let at = |k: usize| vp.project(clip[k], &[0.0; ATTRS]);
        let mut v = [at(0), at(1), at(2)];
        let mut area = area2(&v);
        if !is_drawn(area, item.cull, item.mirrored) {
            continue;
        }
        if area < 0 {
            v.swap(1, 2);
            area = -area;
        }
        if sample_bounds(&v, vp.width, vp.height).is_none() {
            continue;
        }
        let pad = depth_pad(&v, area, item.depth_offset);
        let zmax = v[0].z.max(v[1].z).max(v[2].z);
        out.push(Occluder {
            v,
            area,
            pad,
            cap: zmax + pad,
        });
    }
}

/// Whether `eye` is strictly on the front side of `tri`, which is counter-clockwise
/// seen from its front (`setup::is_drawn`; a mirroring transform turns the screen's
/// winding and the rule around alike, so the test in the mesh's frame holds for it
/// too). A NaN eye faces nothing.
fn faces(tri: &[Vec3; 3], eye: Vec3) -> bool {
    let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    n.dot(eye - tri[0]) > 0.0
}

/// How much farther than its depth plane (and its farthest vertex) a depth the fill
/// loop writes for a triangle may be (oriented to positive `area`): the polygon offset
/// the fill loop adds (`fill::fill`), the rounding of its `f32` plane over the
/// triangle's extent and of this pass's, plus slack.
fn depth_pad(v: &[ScreenVertex; 3], area: i64, depth_offset: f32) -> f32 {
    let plane = DepthPlane::new(v, area);
    let slope = plane.ddx.abs().max(plane.ddy.abs());
    let mut offset = 0.0;
    if depth_offset > 0.0 {
        offset = depth_offset as f64 * slope * 1.01;
    }
    // The fill loop sums terms as large as the slope times the extent, in `f32`.
    let xs = v.map(|p| p.x);
    let ys = v.map(|p| p.y);
    let extent = (xs.iter().max().unwrap_or(&0) - xs.iter().min().unwrap_or(&0))
        .max(ys.iter().max().unwrap_or(&0) - ys.iter().min().unwrap_or(&0)) as f64
        / SUB as f64;
    let terms = 1.0 + 2.0 * (plane.ddx.abs() + plane.ddy.abs()) * (extent + 2.0);
    let rounding = 16.0 * f32::EPSILON as f64 * terms;
    (offset + rounding) as f32 + OCCLUDER_SLACK
}

/// Drops the items that cannot show, and the clusters of the others that cannot, as
/// `settings.culling` asks, and counts them into `stats`. `shapes` are per mesh slot of
/// the scene; phantoms are kept whole. An item some of whose clusters are dropped is
/// cut into one item per run of kept clusters, drawing the clustered copy of its mesh
/// (the first run keeps the lines; an item all of whose clusters are dropped keeps
/// only its lines). The order of what stays does not change. `eye` is the camera's
/// position.
#[allow(clippy::too_many_arguments)] // reason: one stage's inputs, called from one place
pub(crate) fn cull<'a>(
    items: &mut Vec<Item<'a>>,
    shapes: &'a [Arc<Clustered>],
    settings: &RenderSettings,
    vp: &Viewport,
    eye: Vec3,
    lod: Option<&LodView>,
    stats: &mut RenderStats,
    store: &mut CoarseStore,
) {
    let culling = settings.culling;
    store.fresh = false;
    if !culling.frustum && !culling.occlusion {
        return;
    }
    // The frustum's side planes are moved out by a line's width and two samples:
    // half its width and half a sample for the centres of the samples it draws
    // (`lines::draw_line`), half a sample more for the rounding of the projection; at
    // least the triangles' `CLUSTER_MARGIN`.
    let margin = settings.line_width() as f32 * 0.5 + 1.0;
    const _: () = assert!(CLUSTER_MARGIN <= 1.0);
    // What a line draws lies within half its width of it across its major axis (and
    // on it along), up to the rounding of its ends' projection (`lines::draw_line`).
    let reach = Reaches {
        tris: Reach {
            across: 0.0,
            any: CLUSTER_MARGIN,
        },
        lines: Reach {
            across: settings.line_width() as f32 * 0.5,
            any: LINE_REACH_SLACK,
        },
    };
    // Per part, the eye in the mesh's frame, once (NaN where the transform cannot be
    // inverted: no face faces it), for the occluders, the boxes' depth planes and the
    // tubes.
    let eyes: Vec<Option<Vec3>> = items
        .par_iter()
        .map(|item| {
            item.slot
                .map(|_| item.model.inverse().transform_point3(eye))
        })
        .collect();
    let places: Vec<Place> = items
        .par_iter()
        .zip(&eyes)
        .map(|(item, &eye_m)| match item.slot {
            Some(slot) => place(item, &shapes[slot].info.bounds, vp, margin, eye_m),
            None => Place::Inside(None),
        })
        .collect();
    let mut keep: Vec<bool> = places
        .iter()
        .map(|p| !culling.frustum || !matches!(p, Place::Outside))
        .collect();
    stats.frustum_culled = keep.iter().filter(|k| !**k).count();

    let coarse = culling.occlusion.then(|| {
        let occluders_of: Vec<usize> = (0..items.len())
            .filter(|&i| keep[i] && items[i].alpha.is_none() && items[i].slot.is_some())
            .collect();
        let mut jobs = std::mem::take(&mut store.occluders);
        let njobs = occluders_of.len().div_ceil(OCCLUDER_JOB);
        jobs.resize_with(njobs, Vec::new);
        jobs.truncate(njobs);
        jobs.par_iter_mut()
            .zip(occluders_of.par_chunks(OCCLUDER_JOB))
            .for_each(|(out, job)| {
                out.clear();
                for &i in job {
                    let item = &items[i];
                    if let Some(slot) = item.slot {
                        // In the mesh's frame; NaN (no occluder) if the transform
                        // cannot be inverted.
                        let eye = eyes[i].filter(|_| item.cull);
                        occluders(item, &shapes[slot].info.occluders, eye, vp, out);
                    }
                }
            });
        let coarse = Coarse::new(vp, &jobs, store);
        store.occluders = jobs;
        coarse
    });
    if let Some(coarse) = &coarse {
        // A mesh with lines draws both.
        let with_lines = Reach {
            across: reach.lines.across,
            any: reach.tris.any.max(reach.lines.any),
        };
        let hidden: Vec<bool> = items
            .par_iter()
            .zip(&places)
            .zip(&keep)
            .map(|((item, place), &kept)| {
                let far = match item.line_count {
                    0 => reach.tris,
                    _ => with_lines,
                };
                kept && !item.phantom
                    && matches!(place, Place::Inside(Some(sb)) if coarse.hides(sb, far))
            })
            .collect();
        for (k, h) in keep.iter_mut().zip(&hidden) {
            if *h {
                *k = false;
                stats.occlusion_culled += 1;
            }
        }
    }

    // Clusters and lines of the meshes that stay, and which of their studs are drawn
    // with less detail: planned where the item is cut into its pieces, so that what a
    // plan holds is freed at once (the allocator reuses it for the next).
    let plan_of = |item: &Item<'a>, kept: bool, eye_m: Option<Vec3>| {
        let shape = &shapes[item.slot?];
        if !kept || item.phantom {
            return None;
        }
        let low = lod.filter(|_| !shape.studs.is_empty()).and_then(|view| {
            let scale = largest_column(Mat3::from_mat4(item.model));
            let low: Vec<Level> = (shape.studs.iter())
                .map(|s| view.level(s, &item.model, scale))
                .collect();
            low.iter().any(|l| *l != Level::Full).then_some(low)
        });
        // Tubes and posts are skipped only where the walls and top around them are
        // opaque: not in a translucent part, nor in one with translucent faces.
        let opaque = item.alpha.is_none() && !item.glazed;
        let inner =
            (lod.filter(|v| v.skip_inner && opaque && !shape.inner.is_empty())).and_then(|_| {
                // The walls hide a tube from an eye outside the mesh's box only.
                let eye = eye_m?;
                let outside = !shape.info.bounds.contains(eye);
                let hidden: Vec<bool> = (shape.inner.iter())
                    .map(|s| outside && s.hidden_from(eye))
                    .collect();
                hidden.iter().any(|h| *h).then_some(hidden)
            });
        // What is skipped as hidden inside is not tested.
        let skipped = |s: u32| matches!(&inner, Some(h) if s != NO_STUD && h[s as usize]);
        let many = shape.clusters.len() > 1 || shape.line_runs.len() > 1;
        let split = many.then(|| {
            let test = Tested {
                cluster: &|c| !skipped(shape.cluster_inner[c]),
                run: &|r| !skipped(shape.run_inner[r]),
            };
            let at = Where {
                vp,
                margin,
                reach,
                eye: eye_m,
            };
            split(item, shape, culling, coarse.as_ref(), &at, &test)
        });
        Some(Plan { split, low, inner })
    };

    // The items that stay, cut into their pieces: in jobs of consecutive items, joined
    // in order.
    let jobs: Vec<(Vec<Item<'a>>, RenderStats)> = (items.par_chunks(PIECES_JOB))
        .zip(keep.par_chunks(PIECES_JOB))
        .zip(eyes.par_chunks(PIECES_JOB))
        .map(|((items, keep), eyes)| {
            let mut out = Vec::with_capacity(2 * items.len());
            let mut counts = RenderStats::default();
            for ((item, &kept), &eye_m) in items.iter().zip(keep).zip(eyes) {
                let plan = plan_of(item, kept, eye_m);
                if let Some(s) = plan.as_ref().and_then(|p| p.split.as_ref()) {
                    counts.clusters += s.tested;
                    counts.clusters_culled += s.culled;
                }
                match (kept, item.slot, plan) {
                    (false, ..) => {}
                    (true, Some(slot), Some(plan)) => {
                        pieces(item.clone(), &shapes[slot], &plan, &mut out, &mut counts)
                    }
                    _ => out.push(item.clone()), // whole, its own mesh
                }
            }
            (out, counts)
        })
        .collect();
    items.clear();
    items.reserve(jobs.iter().map(|(out, _)| out.len()).sum());
    for (out, counts) in jobs {
        items.extend(out);
        stats.clusters += counts.clusters;
        stats.clusters_culled += counts.clusters_culled;
        stats.studs_low += counts.studs_low;
        stats.studs_cap += counts.studs_cap;
        stats.inner_skipped += counts.inner_skipped;
    }
    store.fresh = coarse.is_some();
    if let Some(c) = coarse {
        (store.depth, store.samples) = (c.depth, c.samples);
    }
}

/// What to draw of an item that stays: which clusters and lines (`None`: the mesh
/// has one cluster and one run of lines, all drawn), which studs with less detail
/// (`None`: none).
struct Plan {
    split: Option<Split>,
    low: Option<Vec<Level>>,
    /// Per tube or post of the mesh, whether it is skipped (`None`: none is).
    inner: Option<Vec<bool>>,
}

/// A piece of an item: from the clustered mesh or its low-detail studs, a range of
/// triangles and of the vertices they use (or of lines).
#[derive(Clone, Copy, PartialEq)]
struct Piece {
    low: bool,
    range: [u32; 2],
    verts: [u32; 2],
}

/// Appends `piece` to `pieces`, joined to the last one where it follows on.
fn push_piece(pieces: &mut Vec<Piece>, piece: Piece) {
    match pieces.last_mut() {
        Some(last)
            if last.low == piece.low
                && last.range[1] == piece.range[0]
                && last.verts[1] == piece.verts[0] =>
        {
            last.range[1] = piece.range[1];
            last.verts[1] = piece.verts[1];
        }
        _ => pieces.push(piece),
    }
}

/// Cuts `item` of `shape` into the items `plan` asks for, in order, into `out`: runs
/// of kept clusters (of the clustered copy of its mesh; a stud drawn with less detail
/// by its low geometry, if any of its clusters is kept), then its runs of kept lines
/// likewise. An item all of whose clusters are kept and none of whose studs is low
/// draws its own mesh; one all of whose clusters are dropped keeps only its lines.
fn pieces<'a>(
    item: Item<'a>,
    shape: &'a Clustered,
    plan: &Plan,
    out: &mut Vec<Item<'a>>,
    stats: &mut RenderStats,
) {
    let tris = plan.split.as_ref().and_then(|s| s.tris.as_deref());
    let lines = plan
        .split
        .as_ref()
        .and_then(|s| s.lines.as_deref())
        .filter(|_| item.line_count > 0);
    let low = plan.low.as_deref();
    let inner = plan.inner.as_deref();
    if tris.is_none() && lines.is_none() && low.is_none() && inner.is_none() {
        out.push(item); // nothing dropped
        return;
    }
    let level = |s: u32| match low {
        Some(l) if s != NO_STUD => l[s as usize],
        _ => Level::Full,
    };
    let skipped = |s: u32| matches!(inner, Some(h) if s != NO_STUD && h[s as usize]);
    if let Some(h) = inner {
        stats.inner_skipped += h.iter().filter(|h| **h).count();
    }

    // Triangles.
    if tris.is_none() && low.is_none() && inner.is_none() {
        let mut sub = item.clone(); // every triangle: its own mesh
        sub.line_count = 0;
        out.push(sub);
    } else {
        let kept = |c: usize| tris.is_none_or(|k| k[c]) && !skipped(shape.cluster_inner[c]);
        let mut list: Vec<Piece> = Vec::new();
        let mut c = 0;
        while c < shape.clusters.len() {
            let s = shape.cluster_stud[c];
            let at = level(s);
            if at != Level::Full {
                let stud = &shape.studs[s as usize];
                let [c0, c1] = stud.clusters.map(|c| c as usize);
                if (c0..c1).any(kept) {
                    stats.studs_low += 1;
                    stats.studs_cap += (at == Level::Cap) as usize;
                    let (range, verts) = match at {
                        Level::Cap => (stud.cap_tris, stud.cap_verts),
                        _ => (stud.low_tris, stud.low_verts),
                    };
                    push_piece(
                        &mut list,
                        Piece {
                            low: true,
                            range,
                            verts,
                        },
                    );
                }
                c = c1.max(c + 1);
                continue;
            }
            if kept(c) {
                let cl = &shape.clusters[c];
                let (range, verts) = (cl.tris, cl.verts);
                push_piece(
                    &mut list,
                    Piece {
                        low: false,
                        range,
                        verts,
                    },
                );
            }
            c += 1;
        }
        for p in list {
            let mut sub = item.clone();
            sub.mesh = if p.low { &shape.low } else { &shape.mesh };
            sub.tri_base = p.range[0] as usize;
            sub.tri_count = (p.range[1] - p.range[0]) as usize;
            sub.vert_base = p.verts[0] as usize;
            sub.vert_count = (p.verts[1] - p.verts[0]) as usize;
            sub.line_count = 0;
            out.push(sub);
        }
    }

    // Then its lines, in order: all the items' lines keep their order too.
    if item.line_count == 0 {
        return; // lines off
    }
    let kept = |r: usize| lines.is_none_or(|k| k[r]) && !skipped(shape.run_inner[r]);
    let mut list: Vec<Piece> = Vec::new();
    let mut r = 0;
    while r < shape.line_runs.len() {
        let s = shape.run_stud[r];
        let at = level(s);
        if at != Level::Full {
            let stud = &shape.studs[s as usize];
            let edges = (stud.edge_runs[0]..stud.edge_runs[1]).contains(&(r as u32));
            let (runs, range) = match (edges, at) {
                (true, Level::Cap) => (stud.edge_runs, stud.cap_edges),
                (true, _) => (stud.edge_runs, stud.low_edges),
                (false, Level::Cap) => (stud.cond_runs, [0, 0]), // none
                (false, _) => (stud.cond_runs, stud.low_conds),
            };
            let [r0, r1] = runs.map(|r| r as usize);
            if range[0] < range[1] && (r0..r1).any(kept) {
                push_piece(
                    &mut list,
                    Piece {
                        low: true,
                        range,
                        verts: [0, 0],
                    },
                );
            }
            r = r1.max(r + 1);
            continue;
        }
        if kept(r) {
            let range = shape.line_runs[r].lines;
            push_piece(
                &mut list,
                Piece {
                    low: false,
                    range,
                    verts: [0, 0],
                },
            );
        }
        r += 1;
    }
    for p in list {
        let mut sub = item.clone(); // the same lines as the clustered copy
        if p.low {
            sub.mesh = &shape.low;
        }
        sub.tri_count = 0;
        sub.vert_count = 0;
        sub.line_base = p.range[0] as usize;
        sub.line_count = (p.range[1] - p.range[0]) as usize;
        out.push(sub);
    }
}

/// Which of a mesh's clusters and runs of lines an item must draw.
struct Split {
    /// Per cluster, whether it is drawn (`None`: all of them).
    tris: Option<Vec<bool>>,
    /// Per run of lines, whether it is drawn (`None`: all of them).
    lines: Option<Vec<bool>>,
    /// Clusters tested.
    tested: usize,
    /// Clusters dropped.
    culled: usize,
}

/// The clusters and lines of `shape` that `item` must draw. A cluster is dropped when
/// its box is outside the view, or when it lies behind the coarse buffer: the same
/// tests as for a whole mesh, each with the reach of what it holds (`at.reach`): a
/// cluster that of triangles, a run of lines that of lines.
fn split(
    item: &Item<'_>,
    shape: &Clustered,
    culling: Culling,
    coarse: Option<&Coarse>,
    at: &Where<'_>,
    test: &Tested<'_>,
) -> Split {
    let shows =
        |bounds: &Aabb, margin: f32, reach: Reach| match place(item, bounds, at.vp, margin, at.eye)
        {
            Place::Outside => !culling.frustum,
            Place::Inside(Some(sb)) => !coarse.is_some_and(|c| c.hides(&sb, reach)),
            Place::Inside(None) => true,
        };
    let (margin, reach) = (at.margin, at.reach);
    // An untested cluster is marked shown here; `pieces` drops it as skipped.
    let tested = (0..shape.clusters.len())
        .filter(|&c| (test.cluster)(c))
        .count();
    let (tris, culled) = kept_mask(
        (shape.clusters.iter().enumerate())
            .map(|(c, cl)| !(test.cluster)(c) || shows(&cl.bounds, CLUSTER_MARGIN, reach.tris)),
    );
    let lines = if item.line_count > 0 {
        // A stud's runs of lines (its edges, its conditional lines) are tested once, as
        // one box around them all: they are few lines each, and a test costs about
        // what drawing them does. Where one of the stud's clusters shows, its lines
        // lie on what shows and are drawn untested. Showing a run that a test of its
        // own would have hidden changes no pixel.
        let mut studs: Vec<Option<bool>> = vec![None; shape.studs.len()];
        let mut stud_shows = |s: usize| {
            *studs[s].get_or_insert_with(|| {
                let stud = &shape.studs[s];
                let [k0, k1] = stud.clusters.map(|c| c as usize);
                if tris
                    .as_ref()
                    .is_none_or(|kept| kept[k0..k1].contains(&true))
                {
                    return true;
                }
                let [e0, e1] = stud.edge_runs.map(|r| r as usize);
                let [c0, c1] = stud.cond_runs.map(|r| r as usize);
                let runs = shape.line_runs[e0..e1]
                    .iter()
                    .chain(&shape.line_runs[c0..c1]);
                let bounds = runs.fold(Aabb::EMPTY, |b, run| b.union(run.bounds));
                shows(&bounds, margin, reach.lines)
            })
        };
        kept_mask((shape.line_runs.iter().enumerate()).map(|(r, run)| {
            !(test.run)(r)
                || match shape.run_stud[r] {
                    NO_STUD => shows(&run.bounds, margin, reach.lines),
                    s => stud_shows(s as usize),
                }
        }))
        .0
    } else {
        None
    };
    Split {
        tris,
        lines,
        tested,
        culled,
    }
}

/// How far from the point of a box's projection whose depth it takes a sample that
/// what the box holds draws may lie ([`Coarse::hides`]): up to `across` along one of
/// the axes (a line's half width, across its major axis), and up to `any` on each (the
/// rounding of the projection, and a snapped triangle's vertices).
#[derive(Clone, Copy, Debug)]
struct Reach {
    across: f32,
    any: f32,
}

/// The reach of a box's triangles, and of its lines.
#[derive(Clone, Copy)]
struct Reaches {
    tris: Reach,
    lines: Reach,
}

/// What [`split`] tests boxes against: the viewport, the lines' margin, the reach of
/// what they hold, and the eye in the mesh's frame (for the boxes' depth planes).
struct Where<'a> {
    vp: &'a Viewport,
    margin: f32,
    reach: Reaches,
    eye: Option<Vec3>,
}

/// Which clusters and runs of lines [`split`] tests: the others are skipped anyway.
struct Tested<'a> {
    cluster: &'a dyn Fn(usize) -> bool,
    run: &'a dyn Fn(usize) -> bool,
}

/// `shows` collected (`None` if all are `true`), and how many are `false`.
fn kept_mask(shows: impl Iterator<Item = bool>) -> (Option<Vec<bool>>, usize) {
    let mask: Vec<bool> = shows.collect();
    let dropped = mask.iter().filter(|s| !**s).count();
    ((dropped > 0).then_some(mask), dropped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_math::Transform;
    use konstrukt_mesh::StandardPart;

    /// `lower_run`'s comparisons against `f32::min` on runs with NaN, infinite and
    /// ordinary bounds and caps.
    #[test]
    fn lowering_a_run_by_comparisons_is_lowering_it_by_min() {
        let odd = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.25,
            0.5,
            0.75,
            2.0,
        ];
        let mut next = crate::xorshift32(0x2545_f491);
        let mut compared = 0;
        for round in 0..4000 {
            let pick = |r: u32| odd[r as usize % odd.len()];
            let unit = |r: u32| r as f32 / u32::MAX as f32;
            let z0 = if round % 5 == 0 {
                pick(next()) as f64
            } else {
                unit(next()) as f64
            };
            let ddx = if round % 7 == 0 {
                pick(next()) as f64
            } else {
                (unit(next()) - 0.5) as f64 * 0.1
            };
            let pad = if round % 11 == 0 {
                pick(next())
            } else {
                unit(next()) * 1e-3
            };
            let cap = if round % 3 == 0 {
                pick(next())
            } else {
                unit(next())
            };
            let start: Vec<f32> = (0..1 + next() % 9).map(|_| unit(next())).collect();
            let mut got = start.clone();
            lower_run(&mut got, z0, ddx, pad, cap);
            let want: Vec<f32> = (0i32..)
                .zip(&start)
                .map(|(k, d)| d.min(((z0 + ddx * f64::from(k)) as f32 + pad).min(cap)))
                .collect();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&got),
                bits(&want),
                "z0 {z0} ddx {ddx} pad {pad} cap {cap}"
            );
            compared += got.len();
        }
        assert!(compared > 10_000);
    }

    #[test]
    fn largest_triangles_are_the_largest_opaque_ones() {
        // Three separate right triangles of legs 1, 3 and 2; the largest is see-through.
        let leg = |k: f32| [Vec3::ZERO, Vec3::new(k, 0.0, 0.0), Vec3::new(0.0, k, 0.0)];
        let positions: Vec<Vec3> = [1.0, 3.0, 2.0].into_iter().flat_map(leg).collect();
        let glass = konstrukt_mesh::Rgba {
            rgb: konstrukt_math::Color::WHITE,
            alpha: 0.5,
        };
        let mesh = Mesh {
            normals: vec![Vec3::Z; positions.len()],
            positions,
            indices: vec![[0, 1, 2], [3, 4, 5], [6, 7, 8]],
            face_colors: vec![
                MeshPaint::Inherit,
                MeshPaint::Fixed(glass),
                MeshPaint::Inherit,
            ],
            ..Mesh::default()
        };
        assert_eq!(largest_triangles(&mesh, 1, &[]), vec![mesh.triangle(2)]);
        // In the mesh's order, the translucent one left out.
        assert_eq!(
            largest_triangles(&mesh, 5, &[]),
            vec![mesh.triangle(0), mesh.triangle(2)]
        );
    }

    #[test]
    fn bounds_hold_the_lines() {
        let mut mesh = StandardPart::Cube.generate();
        mesh.edges.push(konstrukt_mesh::EdgeLine {
            ends: [Vec3::ZERO, Vec3::new(0.0, 5.0, 0.0)],
            paint: MeshPaint::Inherit,
        });
        let info = MeshInfo::new(&mesh, &[]);
        assert_eq!(info.bounds.max.y, 5.0);
        assert_eq!(
            info.occluders.len(),
            mesh.triangle_count().min(OCCLUDER_TRIANGLES)
        );
    }

    /// The occluders of a BFC cube at `transform`, seen from `eye`, with and without
    /// leaving out the triangles that do not face the eye before they are transformed,
    /// and how many the facing test left out.
    fn cube_occluders(transform: Transform, eye: Vec3) -> (Vec<Occluder>, Vec<Occluder>, usize) {
        use konstrukt_math::Camera;
        use konstrukt_scene::{Material, Overlay, RenderScene};
        let mut cube = StandardPart::Cube.generate();
        cube.cull_back_faces = true;
        let camera = Camera::look_at(eye, transform.translation, Vec3::Y, 50.0, 0.1, 100.0);
        let mut scene = RenderScene::new(Vec::new(), 0.2, camera);
        scene.push(1, Arc::new(cube), transform, Material::default(), None);
        let settings = RenderSettings::new(160, 120);
        let vp = Viewport::new(160, 120);
        let overlay = Overlay::none();
        let draws = crate::items::build_draws(
            &scene,
            &overlay,
            &settings,
            camera.view_projection(160, 120),
        );
        let items = crate::items::items_of(&draws);
        let item = &items[0];
        assert!(item.cull);
        let tris: Vec<[Vec3; 3]> = (0..item.mesh.triangle_count())
            .map(|t| item.mesh.triangle(t))
            .collect();
        let local = item.model.inverse().transform_point3(eye);
        let (mut all, mut facing) = (Vec::new(), Vec::new());
        occluders(item, &tris, None, &vp, &mut all);
        occluders(item, &tris, Some(local), &vp, &mut facing);
        let left_out = tris.iter().filter(|t| !faces(t, local)).count();
        (all, facing, left_out)
    }

    #[test]
    fn occluders_facing_away_are_left_out_before_the_transform() {
        use konstrukt_math::glam::Quat;
        let key = |o: &Occluder| o.v.map(|v| (v.x, v.y, v.z.to_bits()));
        let mirror = Transform {
            scale: Vec3::new(-1.0, 1.0, 1.0),
            ..Transform::IDENTITY
        };
        let turned = Transform {
            translation: Vec3::new(0.3, -0.2, 0.1),
            rotation: Quat::from_euler(konstrukt_math::glam::EulerRot::XYZ, 0.4, 1.1, -0.3),
            scale: Vec3::new(1.0, 2.0, 0.5),
            linear: None,
        };
        for transform in [Transform::IDENTITY, mirror, turned] {
            for eye in [
                Vec3::new(2.0, 3.0, 4.0),
                Vec3::new(-3.0, 1.5, -2.5),
                Vec3::new(0.7, -4.0, 1.9),
            ] {
                let (all, facing, left_out) = cube_occluders(transform, eye);
                // It must leave out the back faces (at least half the cube's
                // triangles: an eye outside a box sees one to three of its faces)...
                assert!((6..12).contains(&left_out), "{transform:?} from {eye}");
                // ...and keep every triangle that the fixed-point test draws.
                assert!(!all.is_empty());
                assert_eq!(
                    all.iter().map(key).collect::<Vec<_>>(),
                    facing.iter().map(key).collect::<Vec<_>>(),
                    "{transform:?} from {eye}"
                );
            }
        }
        // A NaN eye (a transform that cannot be inverted) faces nothing: no occluders,
        // which is safe.
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        assert!(faces(&tri, Vec3::Z) && !faces(&tri, -Vec3::Z));
        assert!(!faces(&tri, Vec3::NAN));
    }

    /// `place` one corner at a time, as it was written before it took four at a time.
    fn place_by_corner(item: &Item<'_>, bounds: &Aabb, vp: &Viewport, margin: f32) -> Place {
        if bounds.is_empty() {
            return Place::Outside;
        }
        let kx = 1.0 + 2.0 * margin / vp.width as f32;
        let ky = 1.0 + 2.0 * margin / vp.height as f32;
        let mut out = [true; 6];
        let mut front = true;
        let mut sb = ScreenBox {
            min: [f32::INFINITY; 2],
            max: [f32::NEG_INFINITY; 2],
            near: f32::INFINITY,
            corners: [[0.0; 3]; 8],
            facing: 0,
        };
        for c in item.clip_corners(bounds) {
            let tol = NEAR_FAR_TOLERANCE * c.w.abs();
            out[0] &= c.x < -kx * c.w;
            out[1] &= c.x > kx * c.w;
            out[2] &= c.y < -ky * c.w;
            out[3] &= c.y > ky * c.w;
            out[4] &= c.z < -c.w - tol;
            out[5] &= c.z > c.w + tol;
            if c.w > 0.0 && c.z >= -c.w && c.is_finite() {
                let p = vp.project_unsnapped(c);
                sb.min = [sb.min[0].min(p.x), sb.min[1].min(p.y)];
                sb.max = [sb.max[0].max(p.x), sb.max[1].max(p.y)];
                sb.near = sb.near.min(p.z);
            } else {
                front = false;
            }
        }
        if out.iter().any(|&o| o) {
            Place::Outside
        } else {
            Place::Inside(front.then_some(sb))
        }
    }

    #[test]
    fn place_four_corners_at_a_time_is_place_one_at_a_time() {
        use konstrukt_math::Camera;
        use konstrukt_scene::{Material, Overlay, RenderScene};
        let key = |p: &Place| match p {
            Place::Outside => None,
            Place::Inside(sb) => {
                Some(sb.map(|b| [b.min[0], b.min[1], b.max[0], b.max[1], b.near].map(f32::to_bits)))
            }
        };
        let mut bits = crate::xorshift32(0x2545_f491);
        let mut next = move || {
            let seed = bits();
            seed as f32 / u32::MAX as f32 * 2.0 - 1.0
        };
        let mirror = Transform {
            translation: Vec3::new(0.5, 0.0, -1.0),
            scale: Vec3::new(-1.0, 1.0, 2.0),
            ..Transform::IDENTITY
        };
        let (mut outside, mut unprojected, mut boxes) = (0, 0, 0);
        for transform in [Transform::IDENTITY, mirror] {
            for eye in [Vec3::new(0.0, 1.0, 4.0), Vec3::new(-2.5, 2.0, -1.5)] {
                let camera = Camera::look_at(eye, Vec3::ZERO, Vec3::Y, 60.0, 0.5, 50.0);
                let mut scene = RenderScene::new(Vec::new(), 0.2, camera);
                let cube = Arc::new(StandardPart::Cube.generate());
                scene.push(1, cube, transform, Material::default(), None);
                let settings = RenderSettings::new(200, 150);
                let vp = Viewport::new(200, 150);
                let overlay = Overlay::none();
                let vpm = camera.view_projection(200, 150);
                let draws = crate::items::build_draws(&scene, &overlay, &settings, vpm);
                let items = crate::items::items_of(&draws);
                let empty = place(&items[0], &Aabb::EMPTY, &vp, 1.0, None);
                assert!(matches!(empty, Place::Outside));
                for _ in 0..2000 {
                    let a = Vec3::new(next(), next(), next()) * 6.0;
                    let d = Vec3::new(next().abs(), next().abs(), next().abs()) * 2.0;
                    let b = Aabb::from_points([a, a + d]);
                    for margin in [1.0, 1.5] {
                        let (four, one) = (
                            place(&items[0], &b, &vp, margin, None),
                            place_by_corner(&items[0], &b, &vp, margin),
                        );
                        assert_eq!(key(&four), key(&one), "{b:?}");
                        match one {
                            Place::Outside => outside += 1,
                            Place::Inside(None) => unprojected += 1,
                            Place::Inside(Some(_)) => boxes += 1,
                        }
                    }
                }
            }
        }
        // Every case was met: outside, crossing the near plane, on screen.
        assert!(
            outside > 1000 && unprojected > 50 && boxes > 1000,
            "{outside} {unprojected} {boxes}"
        );
    }

    #[test]
    fn the_faces_bound_every_depth_drawn_from_inside_the_box() {
        // The oracle: points inside random boxes, under plain, mirrored and turned and
        // scaled transforms, seen from eyes around them, are projected as a vertex or
        // a line's end is; at every sample centre within the reach of a point (across
        // on either axis, and any on both), the bound of the faces facing the eye is
        // at or in front of the point's depth, and it is never nearer than the nearest
        // corner. Most boxes get some faces, and the bound is often well behind the
        // nearest corner (or the test would prove nothing).
        use konstrukt_math::Camera;
        use konstrukt_math::glam::Quat;
        use konstrukt_scene::{Material, Overlay, RenderScene};
        let mut bits = crate::xorshift32(0x9e37_79b9);
        let mut next = move || {
            let seed = bits();
            seed as f32 / u32::MAX as f32
        };
        let turned = Transform {
            translation: Vec3::new(0.3, -0.2, 0.4),
            rotation: Quat::from_euler(konstrukt_math::glam::EulerRot::XYZ, 0.4, -0.9, 0.2),
            scale: Vec3::new(1.5, 0.5, 1.0),
            ..Transform::IDENTITY
        };
        let mirror = Transform {
            scale: Vec3::new(-1.0, 1.0, 2.0),
            ..Transform::IDENTITY
        };
        let sheared = Transform {
            linear: Some(Mat3::from_cols(
                Vec3::new(1.0, 0.3, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(0.4, -0.2, 0.8),
            )),
            ..Transform::IDENTITY
        };
        let reaches = [
            Reach {
                across: 0.0,
                any: CLUSTER_MARGIN,
            },
            Reach {
                across: 0.5,
                any: LINE_REACH_SLACK,
            },
            Reach {
                across: 2.0,
                any: LINE_REACH_SLACK,
            },
        ];
        let (w, h) = (320u32, 200u32);
        let vp = Viewport::new(w, h);
        let (mut faced, mut behind, mut points) = (0, 0, 0);
        for transform in [Transform::IDENTITY, mirror, turned, sheared] {
            for eye in [
                Vec3::new(0.5, 3.0, 5.0),
                Vec3::new(-4.0, 2.0, -2.5),
                Vec3::new(0.2, -3.5, 1.0),
            ] {
                let camera = Camera::look_at(eye, Vec3::ZERO, Vec3::Y, 50.0, 0.5, 40.0);
                let mut scene = RenderScene::new(Vec::new(), 0.2, camera);
                let cube = Arc::new(StandardPart::Cube.generate());
                scene.push(1, cube, transform, Material::default(), None);
                let settings = RenderSettings::new(w, h);
                let vpm = camera.view_projection(w, h);
                let overlay = Overlay::none();
                let draws = crate::items::build_draws(&scene, &overlay, &settings, vpm);
                let items = crate::items::items_of(&draws);
                let item = &items[0];
                let eye_m = item.model.inverse().transform_point3(eye);
                for _ in 0..300 {
                    let a = Vec3::new(next(), next(), next()) * 3.0 - 1.5;
                    let d = Vec3::new(next(), next(), next()) * 1.2 + 0.01;
                    let b = Aabb::from_points([a, a + d]);
                    let Place::Inside(Some(sb)) = place(item, &b, &vp, 1.5, Some(eye_m)) else {
                        continue;
                    };
                    let extent = (sb.max[0] - sb.min[0]).max(sb.max[1] - sb.min[1]) + 6.0;
                    let faces = FrontFaces::new(sb.facing, &sb.corners, extent as f64);
                    faced += (faces.len > 0) as usize;
                    for _ in 0..40 {
                        let t = Vec3::new(next(), next(), next());
                        let p = vp.project_unsnapped(item.to_clip(b.min + t * (b.max - b.min)));
                        points += 1;
                        for reach in reaches {
                            // Sample centres near the point: off by `across` on one
                            // axis and by `any` on both, each way.
                            let (u, v) = (reach.across * 0.999, reach.any * 0.999);
                            for (dx, dy) in [(u, 0.0), (-u, 0.0), (0.0, u), (0.0, -u)] {
                                for (ex, ey) in [(v, v), (-v, v), (v, -v), (-v, -v)] {
                                    let (x, y) = (p.x + dx + ex, p.y + dy + ey);
                                    let z = faces.bound_at(sb.near, x as f64, y as f64, reach);
                                    assert!(
                                        z <= p.z as f64 + 1e-6,
                                        "{b:?} from {eye}: bound {z} behind {} at {p}",
                                        p.z
                                    );
                                    assert!(z >= sb.near as f64);
                                    behind += (z > sb.near as f64 + 1e-4) as usize;
                                }
                            }
                        }
                    }
                }
            }
        }
        assert!(faced > 1000 && points > 40_000, "{faced} {points}");
        // Over a rectangle of samples, the bound is at most its value at every centre.
        let faces = FrontFaces {
            len: 2,
            planes: [[0.5, 1e-3, -2e-3], [0.45, -1e-3, 1e-3], [0.0; 3]],
        };
        for (xs, ys) in [([3, 9], [4, 4]), ([0, 0], [7, 12]), ([5, 5], [5, 5])] {
            let all = faces.bound(0.2, xs, ys, reaches[1]);
            for x in xs[0]..=xs[1] {
                for y in ys[0]..=ys[1] {
                    let one = faces.bound(0.2, [x, x], [y, y], reaches[1]);
                    assert_eq!(
                        one,
                        faces.bound_at(0.2, x as f64 + 0.5, y as f64 + 0.5, reaches[1])
                    );
                    assert!(all <= one + 1e-12);
                }
            }
        }
        assert!(behind > 10_000, "{behind}");
    }

    #[test]
    fn coarse_bands_see_every_occluder_they_reach() {
        // One tall thin triangle across every band of the coarse pass and a small one
        // in the last band: the buffer is as if each band had visited every triangle.
        let v = |x: i32, y: i32, z: f32| ScreenVertex {
            x: x * SUB as i32,
            y: y * SUB as i32,
            z,
            ..ScreenVertex::default()
        };
        let (w, h) = (96u32, 3 * COARSE_BAND as u32 + 5);
        let vp = Viewport::new(w, h);
        let tall = [v(2, 0, 0.25), v(40, h as i32, 0.5), v(2, h as i32, 0.25)];
        let small = [
            v(60, h as i32 - 4, 0.75),
            v(66, h as i32 - 4, 0.75),
            v(60, h as i32, 0.75),
        ];
        let mut tris = Vec::new();
        for t in [tall, small] {
            let mut t = t;
            let mut area = area2(&t);
            if area < 0 {
                t.swap(1, 2);
                area = -area;
            }
            tris.push(Occluder {
                v: t,
                area,
                pad: 0.0,
                cap: 1.0,
            });
        }
        let coarse = Coarse::new(
            &vp,
            std::slice::from_ref(&tris),
            &mut CoarseStore::default(),
        );
        let mut expected = vec![1.0f32; (w * h) as usize];
        for o in &tris {
            let setup = Setup::new(&o.v, w, [0, h as i32 - 1]).expect("covers samples");
            let plane = DepthPlane::new(&o.v, o.area);
            setup.scan(|c, r| {
                let d = &mut expected[r as usize * w as usize + c as usize];
                *d = d.min((plane.at(c, r) as f32 + o.pad).min(o.cap));
            });
        }
        // The same samples, and the same bounds up to the `f64` rounding of the plane.
        assert_eq!(coarse.samples.len(), expected.len());
        for (i, (a, b)) in coarse.samples.iter().zip(&expected).enumerate() {
            assert!(
                (*a < 1.0) == (*b < 1.0) && (a - b).abs() <= 1e-7,
                "sample {i}: {a} {b}"
            );
        }
        assert!(expected.iter().filter(|&&d| d < 1.0).count() > 3 * COARSE_BAND);
        // Each tile (the last row and column of tiles cut short) holds the farthest of
        // its samples.
        let cols = (w as usize).div_ceil(TILE);
        assert_eq!(coarse.depth.len(), cols * (h as usize).div_ceil(TILE));
        for (k, &tile) in coarse.depth.iter().enumerate() {
            let (ty, tx) = (k / cols, k % cols);
            let far = (ty * TILE..(ty * TILE + TILE).min(h as usize))
                .flat_map(|r| (tx * TILE..(tx * TILE + TILE).min(w as usize)).map(move |c| (r, c)))
                .map(|(r, c)| coarse.samples[r * w as usize + c])
                .fold(0.0f32, f32::max);
            assert_eq!(tile, far, "tile {k}");
        }
        assert!(coarse.depth.iter().any(|&d| d < 1.0));
    }

    #[test]
    fn depth_pad_covers_the_offset() {
        let v = |x: i32, y: i32, z: f32| ScreenVertex {
            x: x * SUB as i32,
            y: y * SUB as i32,
            z,
            ..ScreenVertex::default()
        };
        // Depth grows by 0.01 per sample along x.
        let tri = [v(0, 0, 0.5), v(10, 0, 0.6), v(0, 10, 0.5)];
        let area = area2(&tri);
        assert!(area > 0);
        let plane = DepthPlane::new(&tri, area);
        assert!((plane.ddx - 0.01).abs() < 1e-6 && plane.ddy.abs() < 1e-6);
        assert!((plane.at(4, 2) - (0.5 + 0.045)).abs() < 1e-6);
        let plain = depth_pad(&tri, area, 0.0);
        assert!((OCCLUDER_SLACK..1e-5).contains(&plain), "{plain}");
        let pushed = depth_pad(&tri, area, 1.5);
        assert!(pushed >= 0.015, "{pushed}");
    }
}
