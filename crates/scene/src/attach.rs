//! Attach faces: the flat places on a part's surface where other parts snap on, found
//! from the geometry rather than written per shape.
//!
//! A face is a maximal connected region of coplanar triangles that lies on the part's
//! convex hull (so nothing of the part sticks out beyond it) and is large enough for the
//! part's size (so the thin side strips of a cylinder are not faces, but its caps are).
//! A part with no such region (a sphere, most scanned meshes), or whose flat regions are
//! a negligible part of its surface ([`MIN_FLAT_FRACTION`]), gets the six faces of its
//! bounding box instead, as virtual faces.

use crate::geometry::{convex_hull, weld};
use konstrukt_math::glam::{Vec2, Vec3};
use konstrukt_math::{Aabb, Transform};
use konstrukt_mesh::Mesh;
use rayon::slice::ParallelSliceMut;
use std::borrow::Cow;
use std::cell::OnceCell;
use std::collections::HashMap;

/// A region smaller than this fraction of the part's smallest bounding-box extent, in
/// either in-plane direction, is not an attach face. It keeps the facets of a curved
/// surface out (a 32-sided cylinder's side strips are a tenth of its diameter wide)
/// while a beam's narrow end or a wall's top edge stays in.
pub const MIN_FACE_FRACTION: f32 = 0.25;

/// Flat regions are the part's attach faces only if together they make up at least
/// this fraction of its surface; otherwise its surface is essentially curved (Suzanne
/// has two small flat patches on her forehead) and it attaches by its bounding box.
/// A cylinder's caps are a third of its surface, a tall cone's base a seventh.
pub const MIN_FLAT_FRACTION: f32 = 0.1;

/// Relative tolerance (of the part's bounding-box diagonal) for "on the same plane" and
/// "on the hull".
const PLANE_EPS: f32 = 1e-5;
/// Two triangles are coplanar when their unit normals differ by less than this.
const NORMAL_EPS: f32 = 1e-5;

/// A flat place on a part where another part can attach, in the part's own space (or in
/// world space after [`AttachFace::transformed`]).
///
/// The face's frame is `u`, `v`, `normal` (right-handed, `v = normal × u`); `u` follows
/// the face's most axis-aligned long edge, so plates and cubes line up. The outline is
/// the convex polygon around the region, counter-clockwise seen from outside.
#[derive(Clone, Debug, PartialEq)]
pub struct AttachFace {
    /// The area centroid, on the face's plane.
    pub center: Vec3,
    /// Outward unit normal.
    pub normal: Vec3,
    /// First in-plane unit axis.
    pub u: Vec3,
    /// Second in-plane unit axis, `normal × u`.
    pub v: Vec3,
    /// Lower corner of the outline's bounding rectangle, in `(u, v)` from `center`.
    pub min: Vec2,
    /// Upper corner of the outline's bounding rectangle, in `(u, v)` from `center`.
    pub max: Vec2,
    /// The region's area.
    pub area: f32,
    /// The convex outline's corners, counter-clockwise seen from outside.
    pub outline: Vec<Vec3>,
    /// Whether this is a virtual face of the bounding box (the part has no usable plane).
    pub from_bounds: bool,
}

impl AttachFace {
    /// Width and height of the outline's bounding rectangle along `u` and `v`.
    pub fn size(&self) -> Vec2 {
        self.max - self.min
    }

    /// The centre of the outline's bounding rectangle (not always `center`: a triangle's
    /// centroid lies a third of the way up).
    pub fn rect_center(&self) -> Vec3 {
        let m = (self.min + self.max) * 0.5;
        self.center + self.u * m.x + self.v * m.y
    }

    /// Coordinates of `p` in the face's `(u, v)` frame, from `center`.
    pub fn to_plane(&self, p: Vec3) -> Vec2 {
        let d = p - self.center;
        Vec2::new(d.dot(self.u), d.dot(self.v))
    }

    /// Whether the in-plane point `q` (from [`Self::to_plane`]) lies inside the outline
    /// or within `eps` of it.
    pub fn contains(&self, q: Vec2, eps: f32) -> bool {
        let pts: Vec<Vec2> = self.outline.iter().map(|&p| self.to_plane(p)).collect();
        if pts.len() < 3 {
            return false;
        }
        (0..pts.len()).all(|i| {
            let a = pts[i];
            let b = pts[(i + 1) % pts.len()];
            let e = b - a;
            let len = e.length();
            len == 0.0 || e.perp_dot(q - a) / len >= -eps
        })
    }

    /// The face under a part's transform: positions and the outline go through `t`, the
    /// normal through its inverse transpose, and the frame and bounds are recomputed, so
    /// non-uniform scale and mirroring come out right.
    pub fn transformed(&self, t: &Transform) -> AttachFace {
        let normal = t.transform_normal(self.normal);
        let u0 = t.transform_vector(self.u);
        let u = (u0 - normal * normal.dot(u0)).normalize_or_zero();
        let u = if u == Vec3::ZERO {
            any_perpendicular(normal)
        } else {
            u
        };
        let v = normal.cross(u);
        let mut outline: Vec<Vec3> = self.outline.iter().map(|&p| t.transform_point(p)).collect();
        if t.scale.x * t.scale.y * t.scale.z < 0.0 {
            // A mirror reverses the outline's turning direction.
            outline.reverse();
        }
        let det = (t.scale.x * t.scale.y * t.scale.z).abs();
        let area = self.area * det * (self.normal / t.scale).length();
        let mut face = AttachFace {
            center: t.transform_point(self.center),
            normal,
            u,
            v,
            min: Vec2::ZERO,
            max: Vec2::ZERO,
            area,
            outline,
            from_bounds: self.from_bounds,
        };
        face.fit_bounds();
        face
    }

    /// Bounds of `points` (world or local, like the face) in this face's `(u, v)` frame.
    pub fn footprint(&self, points: &[Vec3], origin: Vec3) -> (Vec2, Vec2) {
        let mut lo = Vec2::splat(f32::INFINITY);
        let mut hi = Vec2::splat(f32::NEG_INFINITY);
        for &p in points {
            let d = p - origin;
            let q = Vec2::new(d.dot(self.u), d.dot(self.v));
            lo = lo.min(q);
            hi = hi.max(q);
        }
        (lo, hi)
    }

    /// The same region seen from its other side.
    fn flipped(&self) -> AttachFace {
        let normal = -self.normal;
        let v = normal.cross(self.u);
        let mut outline = self.outline.clone();
        outline.reverse();
        let mut face = AttachFace {
            normal,
            v,
            outline,
            ..self.clone()
        };
        face.fit_bounds();
        face
    }

    fn fit_bounds(&mut self) {
        let (lo, hi) = self.footprint(&self.outline, self.center);
        if lo.is_finite() && hi.is_finite() {
            self.min = lo;
            self.max = hi;
        }
    }
}

/// A unit vector perpendicular to `n`, the first of X, Z and Y that is not parallel.
fn any_perpendicular(n: Vec3) -> Vec3 {
    for axis in [Vec3::X, Vec3::Z, Vec3::Y] {
        let p = axis - n * n.dot(axis);
        if p.length_squared() > 1e-6 {
            return p.normalize();
        }
    }
    Vec3::X
}

/// The attach faces of `mesh`, in its own space: the large flat regions on its convex
/// hull, or the six faces of its bounding box when it has none. Faces come in a fixed
/// order for a given mesh, so their numbers can be stored in scene files.
pub fn attach_faces(mesh: &Mesh) -> Vec<AttachFace> {
    let bounds = mesh.bounds();
    let eps = PLANE_EPS * bounds.diagonal();
    faces_with_hull(mesh, bounds, &|| {
        Cow::Owned(hull_candidates(&mesh.positions, eps))
    })
}

/// Directions whose extreme points span the inner polytope of [`hull_candidates`]:
/// the axes, the face diagonals and the space diagonals.
const EXTREME_DIRECTIONS: [[f32; 3]; 13] = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 1.0, 0.0],
    [1.0, -1.0, 0.0],
    [1.0, 0.0, 1.0],
    [1.0, 0.0, -1.0],
    [0.0, 1.0, 1.0],
    [0.0, 1.0, -1.0],
    [1.0, 1.0, 1.0],
    [1.0, 1.0, -1.0],
    [1.0, -1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// A superset of the vertices of the convex hull of `points`, without building it
/// (Akl–Toussaint): every point but those more than `eps` inside the hull of the
/// extreme points along [`EXTREME_DIRECTIONS`]. A point inside that polytope is
/// inside the hull and no linear function is largest there, so the hull tests of
/// [`attach_faces_with_hull`] give the same answer; a mesh of a million points keeps
/// a few (parry's hull of them all was a third of `konstrukt inspect`).
fn hull_candidates(points: &[Vec3], eps: f32) -> Vec<Vec3> {
    use rayon::prelude::*;
    if points.len() < 64 || !eps.is_finite() || !points.iter().all(|p| p.is_finite()) {
        return points.to_vec();
    }
    let mut extremes: Vec<usize> = Vec::with_capacity(EXTREME_DIRECTIONS.len() * 2);
    for d in EXTREME_DIRECTIONS {
        let d = Vec3::from_array(d);
        let first = d.dot(points[0]);
        let ((mut lo, mut lo_at), (mut hi, mut hi_at)) = ((0, first), (0, first));
        for (i, p) in points.iter().enumerate() {
            let at = d.dot(*p);
            if at < lo_at {
                (lo, lo_at) = (i, at);
            }
            if at > hi_at {
                (hi, hi_at) = (i, at);
            }
        }
        extremes.extend([lo, hi]);
    }
    extremes.sort_unstable();
    extremes.dedup();
    let corners: Vec<Vec3> = extremes.iter().map(|&i| points[i]).collect();
    let Some(inner) = convex_hull(&corners) else {
        // Flat or degenerate: no inside to drop.
        return points.to_vec();
    };
    let middle = inner.vertices.iter().copied().sum::<Vec3>() / inner.vertices.len() as f32;
    let planes: Vec<(Vec3, f32)> = inner
        .triangles
        .iter()
        .filter_map(|t| {
            let [a, b, c] = t.map(|i| inner.vertices[i as usize]);
            let n = (b - a).cross(c - a).normalize_or_zero();
            if n == Vec3::ZERO {
                return None;
            }
            let n = if n.dot(middle - a) > 0.0 { -n } else { n };
            Some((n, n.dot(a)))
        })
        .collect();
    if planes.len() < 4 {
        return points.to_vec();
    }
    points
        .par_iter()
        .copied()
        .filter(|&p| planes.iter().any(|&(n, d)| n.dot(p) > d - eps))
        .collect()
}

/// [`attach_faces`] with the convex hull's vertices already computed (any superset of
/// them, such as all the mesh's positions, gives the same faces, only slower).
pub(crate) fn attach_faces_with_hull(mesh: &Mesh, hull_points: &[Vec3]) -> Vec<AttachFace> {
    faces_with_hull(mesh, mesh.bounds(), &|| Cow::Borrowed(hull_points))
}

/// [`attach_faces`] of `mesh` with its `bounds`, asking `hull` for (a superset of) its
/// hull's vertices only when a region is large enough to be tested against them (a
/// curved mesh of a million triangles has none).
fn faces_with_hull<'h>(
    mesh: &Mesh,
    bounds: Aabb,
    hull: &dyn Fn() -> Cow<'h, [Vec3]>,
) -> Vec<AttachFace> {
    let diag = bounds.diagonal();
    if mesh.indices.is_empty() || !diag.is_finite() || diag <= 0.0 {
        return Vec::new();
    }
    let mut faces = flat_regions(mesh, bounds, hull);
    if faces.is_empty() {
        faces = bounds_faces(bounds.min, bounds.max);
    }
    faces
}

/// The six faces of the box `min..max`, outward, in the order +X, −X, +Y, −Y, +Z, −Z.
pub fn bounds_faces(min: Vec3, max: Vec3) -> Vec<AttachFace> {
    let c = (min + max) * 0.5;
    let h = (max - min) * 0.5;
    let axes = [
        (Vec3::X, Vec3::Z),
        (Vec3::NEG_X, Vec3::Z),
        (Vec3::Y, Vec3::X),
        (Vec3::NEG_Y, Vec3::X),
        (Vec3::Z, Vec3::X),
        (Vec3::NEG_Z, Vec3::X),
    ];
    axes.into_iter()
        .map(|(n, u)| {
            let v = n.cross(u);
            let center = c + n * (n.abs().dot(h));
            let hu = u.abs().dot(h);
            let hv = v.abs().dot(h);
            let outline = vec![
                center - u * hu - v * hv,
                center + u * hu - v * hv,
                center + u * hu + v * hv,
                center - u * hu + v * hv,
            ];
            AttachFace {
                center,
                normal: n,
                u,
                v,
                min: Vec2::new(-hu, -hv),
                max: Vec2::new(hu, hv),
                area: 4.0 * hu * hv,
                outline,
                from_bounds: true,
            }
        })
        .collect()
}

/// Union–find over triangle indices.
struct Regions {
    parent: Vec<u32>,
}

impl Regions {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
        }
    }

    fn find(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let up = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = up;
            i = up;
        }
        i
    }

    /// Each element's root, in place: a parent always comes before its child (the
    /// smaller index wins), so in order every parent's root is known already.
    fn into_roots(mut self) -> Vec<u32> {
        for i in 0..self.parent.len() {
            let p = self.parent[i] as usize;
            self.parent[i] = self.parent[p];
        }
        self.parent
    }

    fn union(&mut self, a: u32, b: u32) {
        let (a, b) = (self.find(a), self.find(b));
        if a != b {
            // The smaller index wins, so regions are numbered by their first triangle.
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            self.parent[hi as usize] = lo;
        }
    }
}

/// A triangle's distinct welded corners, ascending, the highest repeated to fill three
/// places: `[a, b, c]` (three corners), `[a, b, b]` (two), `[a, a, a]` (one).
#[inline]
fn distinct_corners(mesh: &Mesh, corner: &[u32], t: usize) -> [u32; 3] {
    let [a, b, c] = mesh.indices[t].map(|i| corner[i as usize]);
    let (a, b) = (a.min(b), a.max(b));
    let (b, c) = (b.min(c), b.max(c));
    let (a, b) = (a.min(b), a.max(b));
    if a == b { [a, c, c] } else { [a, b, c] }
}

/// The corners of `distinct` (from [`distinct_corners`]) above `c`, one of its lower
/// two: two of them, or one twice.
#[inline]
fn corners_above(distinct: [u32; 3], c: u32) -> [u32; 2] {
    if distinct[0] == c {
        [distinct[1], distinct[2]]
    } else {
        [distinct[2], distinct[2]]
    }
}

/// A triangle's corners at which [`Fans`] list it: the lower two of its distinct ones
/// (none when it has one, one when it has two).
#[inline]
fn fan_corners(distinct: [u32; 3]) -> [Option<u32>; 2] {
    [
        (distinct[0] != distinct[1]).then_some(distinct[0]),
        (distinct[1] != distinct[2]).then_some(distinct[1]),
    ]
}

/// Where each welded corner's triangles start in [`Fans`] over all the corners (one
/// more entry, the total): the live triangles counted at each corner, the two halves
/// of the triangles on two cores.
fn fan_starts(
    mesh: &Mesh,
    corner: &[u32],
    live: &(impl Fn(usize) -> bool + Sync),
    corners: usize,
) -> Vec<u32> {
    // Counted at `c + 1`, so that the sums before each give where its list starts.
    let count = |triangles: std::ops::Range<usize>| {
        let mut count = vec![0u32; corners + 1];
        for t in triangles.filter(|&t| live(t)) {
            for c in fan_corners(distinct_corners(mesh, corner, t))
                .into_iter()
                .flatten()
            {
                count[c as usize + 1] += 1;
            }
        }
        count
    };
    let (n, half) = (mesh.indices.len(), mesh.indices.len() / 2);
    let (mut start, more) = rayon::join(|| count(0..half), || count(half..n));
    for (s, m) in start.iter_mut().zip(more) {
        *s += m;
    }
    for k in 1..start.len() {
        start[k] += start[k - 1];
    }
    start
}

/// The live triangles at each welded corner of a range that is the lower end of one of
/// their edges (each triangle at its [`fan_corners`]), in triangle order: two triangles
/// that share the edge `c–d`, `c < d`, are both listed at `c`.
struct Fans<'s> {
    /// Where each corner's triangles start, over all corners ([`fan_starts`]).
    start: &'s [u32],
    /// Where the first corner of the range starts.
    base: u32,
    /// The range's triangles, corner after corner.
    list: Vec<u32>,
}

impl<'s> Fans<'s> {
    /// The fans of the corners `range`, one pass over the triangles. Filling moves each
    /// corner's start to its end, which is the next one's start: shifted one place,
    /// they are the starts again.
    fn fill(
        mesh: &Mesh,
        corner: &[u32],
        live: &impl Fn(usize) -> bool,
        start: &'s mut [u32],
        range: std::ops::Range<usize>,
    ) -> Self {
        let base = start[range.start];
        let mut list = vec![0u32; (start[range.end] - base) as usize];
        let in_range = |c: &u32| range.contains(&(*c as usize));
        for t in (0..mesh.indices.len()).filter(|&t| live(t)) {
            let at = fan_corners(distinct_corners(mesh, corner, t));
            for c in at.into_iter().flatten().filter(in_range) {
                let slot = &mut start[c as usize];
                list[(*slot - base) as usize] = t as u32;
                *slot += 1;
            }
        }
        start.copy_within(range.start..range.end - 1, range.start + 1);
        start[range.start] = base;
        Self { start, base, list }
    }

    /// The triangles listed at corner `c` (in the range), ascending.
    fn around(&self, c: usize) -> &[u32] {
        let at = |c: usize| (self.start[c] - self.base) as usize;
        &self.list[at(c)..at(c + 1)]
    }
}

/// Calls `join(a, b)` for the pairs `(a, b)` (`a < b`) of live triangles that share an
/// edge between welded corners and for which `joins((a, pa), (b, pb))` holds, where
/// `pa` is what `prepare(a)` gave (a pair may be found once for each edge it shares):
/// at each corner `c`, two of the triangles listed there ([`Fans`]) share an edge to a
/// corner above `c` when they have one in common. Corners are taken in ranges of at
/// most `range` listed triangles or half of them (see [`FAN_RANGE`]), each scanned on
/// all cores; `join` sees the pairs in a fixed order.
fn pairs_across_edges<P: Send>(
    mesh: &Mesh,
    corner: &[u32],
    range: u32,
    live: impl Fn(usize) -> bool + Sync,
    prepare: impl Fn(usize) -> P + Sync,
    joins: impl Fn((usize, &P), (usize, &P)) -> bool + Sync,
    mut join: impl FnMut(u32, u32),
) {
    let corners = corner.iter().max().map_or(0, |&c| c as usize + 1);
    let mut start = fan_starts(mesh, corner, &live, corners);
    let limit = (start[corners] / 2).max(range);
    let mut lo = 0;
    while lo < corners {
        // The last corner whose start is within `limit` of this one's, past it.
        let hi = start.partition_point(|&s| s <= start[lo].saturating_add(limit)) - 1;
        let hi = hi.clamp(lo + 1, corners);
        let fans = Fans::fill(mesh, corner, &live, &mut start, lo..hi);
        scan_fans(mesh, corner, &fans, lo..hi, &prepare, &joins, &mut join);
        lo = hi;
    }
}

/// [`pairs_across_edges`] over the corners `range` of `fans`, in pieces on all cores,
/// as many at a time as there are cores, their pairs joined before the next ones start
/// (a sphere of quads has a pair for every quad).
fn scan_fans<P: Send>(
    mesh: &Mesh,
    corner: &[u32],
    fans: &Fans<'_>,
    range: std::ops::Range<usize>,
    prepare: &(impl Fn(usize) -> P + Sync),
    joins: &(impl Fn((usize, &P), (usize, &P)) -> bool + Sync),
    join: &mut impl FnMut(u32, u32),
) {
    use rayon::prelude::*;
    let threads = rayon::current_num_threads().max(1);
    let span = range.len().div_ceil(8 * threads).max(1 << 12);
    let pieces: Vec<usize> = range.clone().step_by(span).collect();
    for batch in pieces.chunks(threads) {
        let found: Vec<Vec<(u32, u32)>> = batch
            .par_iter()
            .map(|&lo| {
                let mut pairs = Vec::new();
                let mut around = Vec::new();
                for c in lo..(lo + span).min(range.end) {
                    pairs_at(
                        mesh,
                        corner,
                        c as u32,
                        fans.around(c),
                        prepare,
                        joins,
                        &mut around,
                        &mut pairs,
                    );
                }
                pairs
            })
            .collect();
        for (a, b) in found.into_iter().flatten() {
            join(a, b);
        }
    }
}

/// Adds to `pairs` the pairs of triangles of `fan` (those listed at corner `c`) that
/// share an edge to a corner above `c` and that `joins`. A small fan tries every pair;
/// a large one (a cone's tip) sorts its triangles by the corner above, so that only
/// those on one edge meet. `around` is room to work in.
#[allow(clippy::too_many_arguments)]
fn pairs_at<P>(
    mesh: &Mesh,
    corner: &[u32],
    c: u32,
    fan: &[u32],
    prepare: &impl Fn(usize) -> P,
    joins: &impl Fn((usize, &P), (usize, &P)) -> bool,
    around: &mut Vec<(u32, [u32; 2], P)>,
    pairs: &mut Vec<(u32, u32)>,
) {
    // Each triangle of the fan, its corners above `c`, what `prepare` gave.
    around.clear();
    around.extend(fan.iter().map(|&t| {
        let d = distinct_corners(mesh, corner, t as usize);
        (t, corners_above(d, c), prepare(t as usize))
    }));
    if around.len() <= 32 {
        for (x, (a, ua, pa)) in around.iter().enumerate() {
            for (b, ub, pb) in &around[x + 1..] {
                let shared = ua.iter().any(|d| ub.contains(d));
                if shared && joins((*a as usize, pa), (*b as usize, pb)) {
                    pairs.push((*a, *b));
                }
            }
        }
        return;
    }
    // (corner above, place in `around`), each corner above once per triangle.
    let mut by_edge: Vec<(u32, u32)> = Vec::with_capacity(around.len() * 2);
    for (x, (_, up, _)) in around.iter().enumerate() {
        by_edge.push((up[0], x as u32));
        if up[1] != up[0] {
            by_edge.push((up[1], x as u32));
        }
    }
    by_edge.sort_unstable();
    for edge in by_edge.chunk_by(|p, q| p.0 == q.0) {
        for (i, &(_, x)) in edge.iter().enumerate() {
            for &(_, y) in &edge[i + 1..] {
                let ((a, _, pa), (b, _, pb)) = (&around[x as usize], &around[y as usize]);
                if joins((*a as usize, pa), (*b as usize, pb)) {
                    pairs.push((*a, *b));
                }
            }
        }
    }
}

/// [`pairs_across_edges`] lists at most this many triangles at once, or half of them:
/// the lists of a million-triangle mesh (4 bytes a listing, two listings a triangle)
/// then take less memory than the loader did, so the search does not raise the peak.
const FAN_RANGE: u32 = 1 << 20;

/// Whether a region of area `total` is large enough to be a face whose outline is at
/// least `min_width` wide, said before its outline is built (a curved mesh is a million
/// regions of one triangle each).
fn large_enough(total: f32, min_width: f32) -> bool {
    !(total.is_nan() || total <= 0.0 || total < 0.5 * min_width * min_width)
}

/// Whether triangle `b` lies in the plane of triangle `a`: their unit normals `na`
/// and `nb` within [`NORMAL_EPS`], `b`'s corners within `eps` of `a`'s plane.
fn coplanar(mesh: &Mesh, eps: f32, (a, na): (usize, &Vec3), (b, nb): (usize, &Vec3)) -> bool {
    if na.dot(*nb) < 1.0 - NORMAL_EPS {
        return false;
    }
    let pa = mesh.triangle(a)[0];
    mesh.triangle(b)
        .iter()
        .all(|&p| na.dot(p - pa).abs() <= eps)
}

/// Whether each triangle of `mesh` takes part in the regions: not degenerate by `plane`.
fn live_triangles(mesh: &Mesh, plane: &(dyn Fn(usize) -> Option<(Vec3, f32)> + Sync)) -> Vec<bool> {
    use rayon::prelude::*;
    (0..mesh.indices.len())
        .into_par_iter()
        .map(|t| plane(t).is_some())
        .collect()
}

/// The coplanar regions of `mesh`'s triangles over its welded `corner`s (`live`: from
/// [`live_triangles`]): each
/// triangle's region root (its first triangle) and, for a root, the region's area, for
/// any other live triangle its own; a degenerate triangle is its own root with area
/// `-1`. Also the mesh's surface area. Areas are summed in triangle order.
fn coplanar_regions(
    mesh: &Mesh,
    corner: &[u32],
    live: Vec<bool>,
    plane: &(dyn Fn(usize) -> Option<(Vec3, f32)> + Sync),
    eps: f32,
    range: u32,
) -> (Vec<u32>, Vec<f32>, f32) {
    use rayon::prelude::*;
    let tri_count = mesh.indices.len();

    // Join triangles across shared edges when they are coplanar.
    let mut regions = Regions::new(tri_count);
    let normal = |t: usize| plane(t).map_or(Vec3::ZERO, |p| p.0);
    let coplanar = |a: (usize, &Vec3), b: (usize, &Vec3)| coplanar(mesh, eps, a, b);
    // A region's root is its first triangle whatever order the unions come in.
    pairs_across_edges(
        mesh,
        corner,
        range,
        |t| live[t],
        normal,
        coplanar,
        |a, b| regions.union(a, b),
    );
    drop(live);
    let root = regions.into_roots();
    // Made after the search, whose lists take more memory than they do.
    let mut areas: Vec<f32> = (0..tri_count)
        .into_par_iter()
        .map(|t| plane(t).map_or(-1.0, |p| p.1))
        .collect();

    // A triangle's own area is read before any is added to it: only later triangles
    // add to their root, which comes before them.
    let mut surface = 0.0f32;
    for t in 0..tri_count {
        let own = areas[t];
        surface += own.max(0.0);
        let r = root[t] as usize;
        if r != t {
            areas[r] += own;
        }
    }
    (root, areas, surface)
}

/// The large flat regions of `mesh` on its hull (see [`faces_with_hull`]), or none
/// when they are too small a part of its surface.
fn flat_regions<'h>(
    mesh: &Mesh,
    bounds: Aabb,
    hull: &dyn Fn() -> Cow<'h, [Vec3]>,
) -> Vec<AttachFace> {
    let diag = bounds.diagonal();
    let eps = PLANE_EPS * diag;

    // Unit normals and areas, computed where they are needed rather than kept for every
    // triangle (a million-triangle OBJ would keep 16 MB); degenerate triangles take part
    // in nothing.
    let min_cross = diag * diag * 1e-12;
    let plane = |t: usize| -> Option<(Vec3, f32)> {
        let c = mesh.face_cross(t);
        let len = c.length();
        (len.is_finite() && len > min_cross).then(|| (c / len, 0.5 * len))
    };
    // Vertices split for UV or normal seams are one corner here. The weld is one core's
    // work: the live triangles are found on the other meanwhile.
    let (corner, live) = rayon::join(
        || weld(&mesh.positions, diag),
        || live_triangles(mesh, &plane),
    );
    let (root, totals, surface) = coplanar_regions(mesh, &corner, live, &plane, eps, FAN_RANGE);

    let smallest = bounds.size().min_element().max(diag * 1e-3);
    let min_width = MIN_FACE_FRACTION * smallest;
    // The triangles of the regions large enough to be faces (`region_face` refuses the
    // rest at once), by region in order of their first triangle.
    let mut members: Vec<u32> = (0..root.len() as u32)
        .filter(|&t| {
            totals[t as usize] >= 0.0 && large_enough(totals[root[t as usize] as usize], min_width)
        })
        .collect();
    drop(totals);
    // (root, triangle) pairs are all different: any sort gives the same order.
    members.par_sort_unstable_by_key(|&t| (root[t as usize], t));

    let hull_points = OnceCell::new();
    let is_on_hull =
        |face: &AttachFace| on_hull(face, &hull_points.get_or_init(hull)[..], eps * 10.0);
    let mut faces = Vec::new();
    let mut start = 0;
    while start < members.len() {
        let first = root[members[start] as usize];
        let mut end = start;
        while end < members.len() && root[members[end] as usize] == first {
            end += 1;
        }
        let tris: Vec<usize> = members[start..end].iter().map(|&t| t as usize).collect();
        start = end;
        let Some(face) = region_face(mesh, &tris, &plane, &corner, min_width, eps) else {
            continue;
        };
        // Winding may be inside out: the hull decides which side is outside.
        if is_on_hull(&face) {
            faces.push(face);
        } else {
            let back = face.flipped();
            if is_on_hull(&back) {
                faces.push(back);
            }
        }
    }
    let flat: f32 = faces.iter().map(|f| f.area).sum();
    if flat < MIN_FLAT_FRACTION * surface {
        faces.clear();
    }
    faces
}

/// The face of one coplanar region, if it is large enough; its normal points to the
/// side where the hull test (done by the caller) expects the outside.
fn region_face(
    mesh: &Mesh,
    tris: &[usize],
    plane: &dyn Fn(usize) -> Option<(Vec3, f32)>,
    corner: &[u32],
    min_width: f32,
    eps: f32,
) -> Option<AttachFace> {
    let normal = |t: usize| plane(t).map_or(Vec3::ZERO, |p| p.0);
    let area = |t: usize| plane(t).map_or(0.0, |p| p.1);
    let total: f32 = tris.iter().map(|&t| area(t)).sum();
    // Too small a region is no face, whatever its shape.
    if !large_enough(total, min_width) {
        return None;
    }
    let mut n = Vec3::ZERO;
    let mut centroid = Vec3::ZERO;
    for &t in tris {
        let [a, b, c] = mesh.triangle(t);
        let (nt, at) = (normal(t), area(t));
        n += nt * at;
        centroid += (a + b + c) / 3.0 * at;
    }
    let n = n.normalize_or_zero();
    if n == Vec3::ZERO {
        return None;
    }
    let centroid = centroid / total;

    // Boundary edges (used once within the region) give the in-plane direction.
    let mut count: HashMap<(u32, u32), (u32, Vec3, Vec3)> = HashMap::new();
    for &t in tris {
        let idx = mesh.indices[t];
        for k in 0..3 {
            let (ia, ib) = (idx[k] as usize, idx[(k + 1) % 3] as usize);
            let (a, b) = (corner[ia], corner[ib]);
            let key = (a.min(b), a.max(b));
            let e = count
                .entry(key)
                .or_insert((0, mesh.positions[ia], mesh.positions[ib]));
            e.0 += 1;
        }
    }
    let mut boundary: Vec<(Vec3, Vec3)> = count
        .values()
        .filter(|e| e.0 == 1)
        .map(|e| (e.1, e.2))
        .collect();
    // HashMap order is not fixed: sort so the chosen edge never depends on it.
    boundary.sort_by(|a, b| {
        let ka = [a.0.to_array(), a.1.to_array()];
        let kb = [b.0.to_array(), b.1.to_array()];
        ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
    });
    let u = pick_u(n, &boundary).unwrap_or_else(|| any_perpendicular(n));
    let v = n.cross(u);

    let mut points: Vec<Vec3> = Vec::new();
    for &t in tris {
        points.extend(mesh.triangle(t));
    }
    let plane: Vec<Vec2> = points
        .iter()
        .map(|&p| {
            let d = p - centroid;
            Vec2::new(d.dot(u), d.dot(v))
        })
        .collect();
    let hull = convex_hull_2d(&plane, eps);
    if hull.len() < 3 {
        return None;
    }
    let outline: Vec<Vec3> = hull.iter().map(|q| centroid + u * q.x + v * q.y).collect();
    let mut face = AttachFace {
        center: centroid,
        normal: n,
        u,
        v,
        min: Vec2::ZERO,
        max: Vec2::ZERO,
        area: total,
        outline,
        from_bounds: false,
    };
    face.fit_bounds();
    let size = face.size();
    if size.min_element() < min_width {
        return None;
    }
    Some(face)
}

/// Whether no hull point lies in front of the face's plane by more than `eps`.
fn on_hull(face: &AttachFace, hull_points: &[Vec3], eps: f32) -> bool {
    let d = face.normal.dot(face.center);
    hull_points.iter().all(|&p| face.normal.dot(p) <= d + eps)
}

/// Among the boundary edges at least half as long as the longest, the one closest to a
/// coordinate axis (X before Z before Y on ties), signed so its largest component is
/// positive.
fn pick_u(n: Vec3, boundary: &[(Vec3, Vec3)]) -> Option<Vec3> {
    let longest = boundary
        .iter()
        .map(|(a, b)| (*b - *a).length())
        .fold(0.0f32, f32::max);
    if longest.is_nan() || longest <= 0.0 {
        return None;
    }
    let mut best: Option<(f32, usize, Vec3)> = None;
    for (a, b) in boundary {
        let d = *b - *a;
        if d.length() < 0.5 * longest {
            continue;
        }
        let d = (d - n * n.dot(d)).normalize_or_zero();
        if d == Vec3::ZERO {
            continue;
        }
        let abs = d.abs();
        // Axis preference: X, then Z, then Y.
        let (score, axis) = [(abs.x, 0), (abs.z, 1), (abs.y, 2)].into_iter().fold(
            (f32::NEG_INFINITY, 3),
            |acc, (s, i)| {
                if s > acc.0 + 1e-4 { (s, i) } else { acc }
            },
        );
        let better = match best {
            None => true,
            Some((s, ax, _)) => score > s + 1e-4 || ((score - s).abs() <= 1e-4 && axis < ax),
        };
        if better {
            let comp = [d.x, d.z, d.y][axis];
            best = Some((score, axis, if comp < 0.0 { -d } else { d }));
        }
    }
    best.map(|(_, _, d)| d)
}

/// Andrew's monotone chain: the convex hull of `points`, counter-clockwise, without
/// collinear points (within `eps`).
fn convex_hull_2d(points: &[Vec2], eps: f32) -> Vec<Vec2> {
    let mut pts: Vec<Vec2> = points.iter().copied().filter(|p| p.is_finite()).collect();
    pts.sort_by(|a, b| {
        a.x.partial_cmp(&b.x)
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.y.partial_cmp(&b.y).unwrap_or(std::cmp::Ordering::Equal))
    });
    pts.dedup_by(|a, b| (*a - *b).length() <= eps);
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o);
    let turn_eps = eps * eps;
    let mut hull: Vec<Vec2> = Vec::with_capacity(pts.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= turn_eps
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_candidates_keep_every_hull_vertex_and_drop_the_inside() {
        // A ball of points (a simple generator, no RNG crate), the corners of a box
        // around part of it, and a flat square.
        let mut seed = 12345u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
        };
        let mut points: Vec<Vec3> = (0..4000)
            .map(|_| Vec3::new(next(), next(), next()))
            .filter(|p| p.length() <= 1.0)
            .collect();
        points.extend([Vec3::new(1.2, 1.2, 0.3), Vec3::new(-1.1, 0.2, 1.3)]);
        let hull = convex_hull(&points).expect("a hull");
        let kept = hull_candidates(&points, 1e-5);
        for v in &hull.vertices {
            assert!(kept.contains(v), "hull vertex {v} kept");
        }
        assert!(
            kept.len() * 2 < points.len(),
            "{} of {}",
            kept.len(),
            points.len()
        );
        let flat: Vec<Vec3> = (0..100)
            .map(|i| Vec3::new((i % 10) as f32, 0.0, (i / 10) as f32))
            .collect();
        assert_eq!(hull_candidates(&flat, 1e-5), flat, "flat: nothing dropped");
        // The faces found through the candidates are those found through every point.
        let sphere = StandardPart::Sphere.generate();
        assert_eq!(
            attach_faces(&sphere),
            attach_faces_with_hull(&sphere, &sphere.positions)
        );
        let cylinder = StandardPart::Cylinder.generate();
        assert_eq!(
            attach_faces(&cylinder),
            attach_faces_with_hull(&cylinder, &cylinder.positions)
        );
    }

    use konstrukt_math::glam::Quat;
    use konstrukt_mesh::StandardPart;

    /// A small random mesh made to stress the edge search: corners on a 3×3×3 grid (so
    /// many triangles are coplanar), each position also present as a copy a weld
    /// apart, edges with one, two or many triangles, triangles with two or three
    /// corners welded together, and flat ones.
    fn tangled_mesh(seed: u64, triangles: usize) -> Mesh {
        let mut x = seed | 1;
        let mut next = |n: u64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % n) as u32
        };
        let mut positions: Vec<Vec3> = (0..30)
            .map(|_| Vec3::new(next(3) as f32, next(3) as f32, next(3) as f32))
            .collect();
        let copies: Vec<Vec3> = positions
            .iter()
            .map(|p| *p + Vec3::new(1e-9, 0.0, 0.0))
            .collect();
        positions.extend(copies);
        let n = positions.len() as u64;
        let indices = (0..triangles)
            .map(|_| [next(n), next(n), next(n)])
            .collect();
        Mesh {
            positions,
            indices,
            ..Mesh::default()
        }
    }

    /// Region roots by brute force: every pair of live triangles with two welded
    /// corners in common, joined where [`coplanar`] holds.
    fn brute_force_roots(
        mesh: &Mesh,
        corner: &[u32],
        plane: &dyn Fn(usize) -> Option<(Vec3, f32)>,
        eps: f32,
    ) -> Vec<u32> {
        let n = mesh.indices.len();
        let set = |t: usize| {
            let mut c: Vec<u32> = mesh.indices[t]
                .iter()
                .map(|&i| corner[i as usize])
                .collect();
            c.sort_unstable();
            c.dedup();
            c
        };
        let mut regions = Regions::new(n);
        for a in 0..n {
            for b in a + 1..n {
                let live = plane(a).is_some() && plane(b).is_some();
                let common = set(a).iter().filter(|c| set(b).contains(c)).count();
                let normal = |t: usize| plane(t).map_or(Vec3::ZERO, |p| p.0);
                if live && common >= 2 && coplanar(mesh, eps, (a, &normal(a)), (b, &normal(b))) {
                    regions.union(a as u32, b as u32);
                }
            }
        }
        regions.into_roots()
    }

    #[test]
    fn regions_are_those_a_brute_force_search_finds() {
        let (mut joined, mut largest_fan) = (0, 0);
        for seed in 1..40u64 {
            let mesh = tangled_mesh(seed * 7919, 20 + (seed as usize * 37) % 600);
            let diag = mesh.bounds().diagonal();
            let eps = PLANE_EPS * diag;
            let corner = weld(&mesh.positions, diag);
            let plane = |t: usize| {
                let c = mesh.face_cross(t);
                let len = c.length();
                (len.is_finite() && len > 1e-6).then(|| (c / len, 0.5 * len))
            };
            let live = || live_triangles(&mesh, &plane);
            let (root, totals, surface) =
                coplanar_regions(&mesh, &corner, live(), &plane, eps, FAN_RANGE);
            let brute = brute_force_roots(&mesh, &corner, &plane, eps);
            assert_eq!(root, brute, "seed {seed}");
            // The corners in many ranges of a few listings each: the same regions.
            let (in_ranges, ..) = coplanar_regions(&mesh, &corner, live(), &plane, eps, 7);
            assert_eq!(in_ranges, brute, "seed {seed}, in ranges");
            let live = |t: usize| plane(t).is_some();
            let corners = corner.iter().max().map_or(0, |&c| c as usize + 1);
            let start = fan_starts(&mesh, &corner, &live, corners);
            let fan = start.windows(2).map(|w| w[1] - w[0]).max();
            largest_fan = largest_fan.max(fan.unwrap_or(0));
            joined += (0..root.len()).filter(|&t| root[t] as usize != t).count();
            // A root holds its region's area summed in triangle order, every other
            // live triangle its own, a degenerate one -1.
            let area = |t: usize| plane(t).map_or(0.0, |p| p.1);
            for r in 0..root.len() {
                let own = plane(r).map_or(-1.0, |p| p.1);
                let want = if root[r] as usize == r {
                    let members = (r..root.len()).filter(|&t| root[t] as usize == r);
                    if own < 0.0 {
                        own
                    } else {
                        members.map(area).sum()
                    }
                } else {
                    own
                };
                assert_eq!(
                    totals[r].to_bits(),
                    want.to_bits(),
                    "seed {seed}, triangle {r}"
                );
            }
            let whole: f32 = (0..root.len()).map(area).sum();
            assert_eq!(surface.to_bits(), whole.to_bits());
        }
        assert!(joined > 500, "the meshes have regions to find: {joined}");
        assert!(largest_fan > 32, "large fans are sorted: {largest_fan}");
    }

    #[test]
    fn distinct_corners_are_sorted_and_padded_with_the_highest() {
        let mesh = Mesh {
            positions: vec![Vec3::ZERO; 3],
            indices: vec![[2, 0, 1], [1, 1, 0], [0, 2, 2], [1, 1, 1], [2, 1, 2]],
            ..Mesh::default()
        };
        let corner = [5, 3, 9];
        let got: Vec<[u32; 3]> = (0..5)
            .map(|t| distinct_corners(&mesh, &corner, t))
            .collect();
        assert_eq!(got, [[3, 5, 9], [3, 5, 5], [5, 9, 9], [3, 3, 3], [3, 9, 9]]);
        assert_eq!(corners_above([3, 5, 9], 3), [5, 9]);
        assert_eq!(corners_above([3, 5, 9], 5), [9, 9]);
        assert_eq!(corners_above([3, 5, 5], 3), [5, 5]);
    }

    fn count(part: StandardPart) -> (usize, bool) {
        let faces = attach_faces(&part.generate());
        (faces.len(), faces.iter().any(|f| f.from_bounds))
    }

    #[test]
    fn standard_parts_have_their_faces() {
        assert_eq!(count(StandardPart::Cube), (6, false));
        assert_eq!(count(StandardPart::Cylinder), (2, false));
        assert_eq!(count(StandardPart::Cone), (1, false));
        assert_eq!(count(StandardPart::Pyramid), (5, false));
        assert_eq!(count(StandardPart::Sphere), (6, true));
    }

    #[test]
    fn a_mostly_curved_part_attaches_by_its_box() {
        // A sphere with one flat cut of a few percent of its surface.
        let mut m = StandardPart::Sphere.generate();
        let rings: Vec<usize> = (0..m.positions.len())
            .filter(|&i| m.positions[i].y > 0.4)
            .collect();
        for i in rings {
            m.positions[i].y = 0.4;
        }
        let faces = attach_faces(&m);
        assert!(faces.iter().all(|f| f.from_bounds), "{faces:?}");
    }

    #[test]
    fn cube_faces_are_unit_squares_with_outward_normals() {
        let faces = attach_faces(&StandardPart::Cube.generate());
        for f in &faces {
            assert!((f.area - 1.0).abs() < 1e-5, "{f:?}");
            assert!((f.size() - Vec2::ONE).abs().max_element() < 1e-5);
            assert!((f.center - f.normal * 0.5).length() < 1e-5);
            assert!((f.u.cross(f.v) - f.normal).length() < 1e-5);
            assert_eq!(f.outline.len(), 4);
            assert!(f.normal.abs().max_element() > 0.9999);
            assert!(
                f.u.abs().max_element() > 0.9999,
                "u is axis-aligned: {:?}",
                f.u
            );
        }
        let mut normals: Vec<[i32; 3]> = faces
            .iter()
            .map(|f| f.normal.round().as_ivec3().to_array())
            .collect();
        normals.sort();
        normals.dedup();
        assert_eq!(normals.len(), 6);
    }

    #[test]
    fn pyramid_sides_are_slanted_triangles() {
        let faces = attach_faces(&StandardPart::Pyramid.generate());
        let base: Vec<_> = faces.iter().filter(|f| f.normal.y < -0.99).collect();
        assert_eq!(base.len(), 1);
        assert!((base[0].area - 1.0).abs() < 1e-5);
        for side in faces.iter().filter(|f| f.normal.y > 0.0) {
            assert_eq!(side.outline.len(), 3);
            assert!((side.area - 0.5 * 1.25f32.sqrt()).abs() < 1e-4, "{side:?}");
        }
    }

    #[test]
    fn cylinder_caps_are_round() {
        let faces = attach_faces(&StandardPart::Cylinder.generate());
        for f in &faces {
            assert!(f.normal.y.abs() > 0.9999);
            assert_eq!(f.outline.len(), 32);
            assert!((f.size() - Vec2::ONE).abs().max_element() < 0.02);
            assert!(f.contains(Vec2::new(0.3, 0.3), 0.0));
            assert!(!f.contains(Vec2::new(0.4, 0.4), 0.0));
        }
    }

    #[test]
    fn inverted_winding_gives_the_same_faces() {
        let mut cube = StandardPart::Cube.generate();
        for t in &mut cube.indices {
            t.swap(1, 2);
        }
        let faces = attach_faces(&cube);
        assert_eq!(faces.len(), 6);
        assert!(faces.iter().all(|f| !f.from_bounds));
        // Normals came from the reversed triangles, so they point in; still 6 distinct.
        let on_hull = faces
            .iter()
            .filter(|f| f.center.dot(f.normal) > 0.0)
            .count();
        assert_eq!(on_hull, 6, "the outward side is found from the hull");
    }

    #[test]
    fn transformed_faces_follow_scale_and_rotation() {
        let faces = attach_faces(&StandardPart::Cube.generate());
        let top = faces.iter().find(|f| f.normal.y > 0.99).expect("top");
        let t = Transform::new(
            Vec3::new(1.0, 2.0, 3.0),
            Quat::from_rotation_z(std::f32::consts::FRAC_PI_2),
            Vec3::new(4.0, 2.0, 1.0),
        );
        let w = top.transformed(&t);
        // Local +Y, scaled by 2, turned a quarter about Z, goes to −X.
        assert!((w.normal - Vec3::NEG_X).length() < 1e-5);
        assert!((w.center - Vec3::new(0.0, 2.0, 3.0)).length() < 1e-5);
        let mut size = [w.size().x, w.size().y];
        size.sort_by(f32::total_cmp);
        assert!((size[0] - 1.0).abs() < 1e-5 && (size[1] - 4.0).abs() < 1e-5);
        assert!((w.area - 4.0).abs() < 1e-4);
    }

    #[test]
    fn mirrored_face_keeps_outward_normal() {
        let faces = attach_faces(&StandardPart::Cube.generate());
        let px = faces.iter().find(|f| f.normal.x > 0.99).expect("+x");
        let t = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::new(-1.0, 1.0, 1.0));
        let w = px.transformed(&t);
        assert!((w.normal - Vec3::NEG_X).length() < 1e-5);
        assert!((w.center - Vec3::new(-0.5, 0.0, 0.0)).length() < 1e-5);
    }

    #[test]
    fn degenerate_meshes_give_no_faces_and_no_panic() {
        assert!(attach_faces(&Mesh::default()).is_empty());
        let m = Mesh {
            positions: vec![Vec3::ZERO; 3],
            normals: vec![Vec3::Y; 3],
            indices: vec![[0, 1, 2]],
            ..Mesh::default()
        };
        assert!(attach_faces(&m).is_empty());
        // A single flat quad: one face (its back is not a triangle).
        let q = Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, -1.0),
                Vec3::new(0.0, 0.0, -1.0),
            ],
            normals: vec![Vec3::Y; 4],
            indices: vec![[0, 1, 2], [0, 2, 3]],
            ..Mesh::default()
        };
        let faces = attach_faces(&q);
        assert!(!faces.is_empty());
    }

    #[test]
    fn hull_2d_drops_interior_and_collinear_points() {
        let pts = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.5, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(0.5, 0.5),
        ];
        let h = convex_hull_2d(&pts, 1e-6);
        assert_eq!(h.len(), 4);
        // Counter-clockwise: positive signed area.
        let area: f32 = (0..4).map(|i| h[i].perp_dot(h[(i + 1) % 4])).sum::<f32>() * 0.5;
        assert!((area - 1.0).abs() < 1e-6);
    }
}
