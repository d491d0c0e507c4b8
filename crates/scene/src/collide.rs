//! Collision shapes and the exact overlap test between posed parts, and the one contact
//! tolerance that says when parts touch.
//!
//! **Overlap** means the parts' solids interpenetrate by more than a tolerance relative
//! to the smaller part ([`contact_tolerance`]: [`REL_TOL`] of its bounding-box
//! diagonal); parts that only touch (flush faces, an edge on a face) do not overlap. The
//! test per pair:
//!
//! - two LDraw parts: a cell centre of the LDU lattice inside both (`voxels.rs`), for
//!   parts in quarter turns and for parts turned otherwise (resampled in their pose);
//!   where a resampled part's cells only neighbour the other's, the mesh test below;
//! - both convex (every standard part): convex–convex contact, whose depth is the true
//!   penetration depth (GJK, then EPA);
//! - otherwise: the deepest penetration of any triangle of a non-convex part into the
//!   other shape (a convex shape is solid, so a triangle inside it counts), plus point
//!   containment for a part wholly inside a non-convex one: sample points deep inside
//!   each part are tested against the other's solid. Two triangle meshes are compared
//!   pair by pair by separating axes (`depth.rs`); a mesh against a convex part by
//!   parry's contact.
//!
//! The parry3d queries are reached through the `geometry` module.

use crate::attach::{AttachFace, attach_faces_with_hull};
use crate::depth::{PosedMesh, meshes_deeper_than};
use crate::geometry::{
    self, ConvexShape, Hull, MeshShape, Pose, Solid, convex_hull, is_closed, signed_volume,
};
use crate::voxels::{self, Turn, Voxels};
use konstrukt_math::glam::{Quat, Vec3};
use konstrukt_math::{Aabb, Transform};
use konstrukt_mesh::Mesh;
use rustc_hash::FxHashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Turned poses (rotation and sub-cell offset) of one collider whose solid is kept
/// resampled on the world lattice; past this many, further poses keep the mesh test, so
/// a part turned every which way cannot fill memory.
const RESAMPLED_POSES: usize = 256;

/// Penetration allowed between touching parts, as a fraction of the smaller part's
/// bounding-box diagonal ([`PartShape::size`]).
pub const REL_TOL: f32 = 1e-3;

/// How far inside its own part a containment sample lies, in units of [`REL_TOL`] ×
/// the part's diagonal: deep enough that a sample of a part that merely touches another
/// is never inside the other.
const SAMPLE_DEPTH: f32 = 4.0;
/// Containment samples per non-convex part.
const SAMPLES: usize = 24;

/// The contact tolerance between two parts whose sizes (bounding-box diagonals, as
/// [`PartShape::size`] gives them) are `a` and `b`: parts that interpenetrate by no
/// more than this do not overlap, and faces this close are flush. Every test of
/// touching derives its tolerance here.
pub(crate) fn contact_tolerance(a: f32, b: f32) -> f32 {
    REL_TOL * a.min(b)
}

/// The box `bounds` under `scale` (a mirrored axis keeps min below max).
fn scaled_bounds(bounds: &Aabb, scale: Vec3) -> Aabb {
    Aabb::from_points([bounds.min * scale, bounds.max * scale])
}

/// What the snapping graph knows of one distinct mesh, computed once: its attach faces,
/// its convex hull and whether it is convex. A part's collision shape is derived from
/// it once per distinct scale (cached in [`crate::Assets`]).
#[derive(Debug)]
pub struct PartShape {
    /// The mesh.
    pub mesh: Arc<Mesh>,
    /// Its attach faces, in its own space; connections refer to them by index.
    pub faces: Vec<AttachFace>,
    /// Whether the mesh is its own convex hull (within a relative 1e-4 of its volume),
    /// which lets overlap tests use convex–convex contact.
    pub convex: bool,
    hull: Option<Hull>,
    /// Whether every edge joins exactly two triangles, turning opposite ways.
    closed: bool,
}

impl PartShape {
    /// Computes the hull, the attach faces and convexity of `mesh`.
    pub fn new(mesh: Arc<Mesh>) -> Self {
        let hull = convex_hull(&mesh.positions);
        let faces = match &hull {
            Some(h) => attach_faces_with_hull(&mesh, &h.vertices),
            None => attach_faces_with_hull(&mesh, &mesh.positions),
        };
        let closed = is_closed(&mesh);
        let convex = match &hull {
            Some(h) => {
                let hull_volume = signed_volume(&h.vertices, &h.triangles).abs();
                let volume = signed_volume(&mesh.positions, &mesh.indices).abs();
                closed && hull_volume > 0.0 && (hull_volume - volume).abs() <= 1e-4 * hull_volume
            }
            None => false,
        };
        Self {
            mesh,
            faces,
            convex,
            hull,
            closed,
        }
    }

    /// The vertices of its convex hull (of the mesh when it has none), in its own
    /// space.
    pub(crate) fn hull_points(&self) -> &[Vec3] {
        match &self.hull {
            Some(h) => &h.vertices,
            None => &self.mesh.positions,
        }
    }

    /// The size of a part made of this mesh under `scale`, which its contact tolerance
    /// ([`REL_TOL`] of the smaller part's size) is relative to: the diagonal of the
    /// mesh's scaled bounding box.
    pub fn size(&self, scale: Vec3) -> f32 {
        scaled_bounds(&self.mesh.bounds(), scale).diagonal()
    }

    /// The collision shape of this mesh under `scale` (built here; [`crate::Assets`]
    /// keeps one per distinct mesh and scale). `lattice`: the mesh is an LDraw part's,
    /// modelled on whole LDU, so its overlaps may be decided on the LDU lattice
    /// (`voxels.rs`).
    pub(crate) fn collider(&self, scale: Vec3, lattice: bool) -> Collider {
        let mirrored = scale.x * scale.y * scale.z < 0.0;
        let fix = |t: &[u32; 3]| if mirrored { [t[0], t[2], t[1]] } else { *t };
        let local_aabb = scaled_bounds(&self.mesh.bounds(), scale);
        let size = local_aabb.diagonal();
        if self.convex
            && let Some(hull) = &self.hull
        {
            let pts: Vec<Vec3> = hull.vertices.iter().map(|&p| p * scale).collect();
            let tris: Vec<[u32; 3]> = hull.triangles.iter().map(fix).collect();
            if let Some(poly) = ConvexShape::new(&pts, &tris) {
                let planes = poly.planes();
                let count = poly.vertices().count();
                let centre = poly.vertices().sum::<Vec3>() / count.max(1) as f32;
                let depth = planes
                    .iter()
                    .map(|&(n, d)| d - n.dot(centre))
                    .fold(f32::INFINITY, f32::min);
                return Collider {
                    kind: Kind::Convex { poly, planes },
                    local_aabb,
                    size,
                    samples: vec![(centre, depth)],
                    // Convex–convex contact is exact and quick already.
                    lattice: Lattice::new(false),
                };
            }
        }
        let positions: Vec<Vec3> = self.mesh.positions.iter().map(|&p| p * scale).collect();
        let mut tris: Vec<[u32; 3]> = self.mesh.indices.iter().map(fix).collect();
        // A closed mesh wound inside out is turned the right way for pseudo-normals.
        if self.closed && signed_volume(&positions, &tris) < 0.0 {
            tris.iter_mut().for_each(|t| t.swap(1, 2));
        }
        let oriented = self.closed;
        let soup = tris.clone();
        let Some(mesh) = MeshShape::new(&positions, tris, oriented) else {
            return Collider {
                kind: Kind::Empty,
                local_aabb,
                size,
                samples: Vec::new(),
                lattice: Lattice::new(false),
            };
        };
        let mut collider = Collider {
            kind: Kind::Mesh {
                mesh,
                oriented,
                positions,
                tris: soup,
            },
            local_aabb,
            size,
            samples: Vec::new(),
            lattice: Lattice::new(lattice),
        };
        collider.samples = collider.interior_samples(&self.mesh, scale);
        collider
    }
}

/// One collision shape: a mesh at one scale, in the part's scaled local frame (the pose
/// adds rotation and translation only).
#[derive(Debug)]
pub(crate) struct Collider {
    kind: Kind,
    /// Bounds in the scaled local frame.
    pub(crate) local_aabb: Aabb,
    /// The bounds' diagonal: the part's size for tolerances.
    pub(crate) size: f32,
    /// Points inside the solid with their depth below its surface (scaled local frame).
    samples: Vec<(Vec3, f32)>,
    /// The solid on the LDU lattice, for LDraw parts (built when first asked for).
    lattice: Lattice,
}

/// A part's solid resampled on the world lattice in a pose that is not a quarter turn:
/// that grid grown by a cell ([`Voxels::dilated`]) and shrunk by one
/// ([`Voxels::eroded`]).
#[derive(Debug, Clone)]
struct Resampled {
    full: Arc<Voxels>,
    around: Arc<Voxels>,
    deep: Arc<Voxels>,
}

/// Cells that resampled solids may take in all, over every collider (a bit each: 192 MiB).
/// Past it, further poses keep the mesh test, so a model of many large parts each
/// turned its own way cannot fill memory.
const RESAMPLED_CELLS: u64 = 3 << 29;

/// Cells taken by resampled solids so far (they live as long as their colliders).
static RESAMPLED_TAKEN: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Takes `cells` of [`RESAMPLED_CELLS`], or nothing and `false` when they do not fit.
fn reserve_resampled(cells: f64) -> bool {
    use std::sync::atomic::Ordering;
    if !(cells.is_finite() && cells <= RESAMPLED_CELLS as f64) {
        return false;
    }
    let cells = cells as u64;
    RESAMPLED_TAKEN
        .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |taken| {
            (taken + cells <= RESAMPLED_CELLS).then_some(taken + cells)
        })
        .is_ok()
}

/// One pose's resampled solid, built by the first test that needs it (`None`: too large).
type ResampledSlot = Arc<OnceLock<Option<Resampled>>>;

/// A posed part's solid on the world lattice ([`Posed::on_lattice`]).
struct OnLattice<'a> {
    /// The cells that are solid, for a quarter turn; for a resampled solid the cells a
    /// cell or more inside it (see [`quick_overlap`]).
    grid: &'a Voxels,
    /// Every solid cell (the same as `grid` for a quarter turn).
    full: &'a Voxels,
    /// The grid grown by a cell, for a resampled solid (`None` for a quarter turn).
    around: Option<&'a Voxels>,
    /// The grid's offset in cells.
    cells: Vec3,
}

/// A collider's solid on the LDU lattice ([`Voxels`]): its quarter turns, and its
/// solid resampled in other poses, each built once, when a pose first needs it.
#[derive(Debug)]
struct Lattice {
    wanted: bool,
    base: OnceLock<Option<Arc<Voxels>>>,
    turned: [OnceLock<Arc<Voxels>>; 48],
    /// Keyed by the rotation's and the sub-cell offset's bits ([`Collider::resampled`]).
    resampled: Mutex<FxHashMap<[u32; 7], ResampledSlot>>,
}

impl Lattice {
    fn new(wanted: bool) -> Self {
        Self {
            wanted,
            base: OnceLock::new(),
            turned: std::array::from_fn(|_| OnceLock::new()),
            resampled: Mutex::new(FxHashMap::default()),
        }
    }
}

#[derive(Debug)]
enum Kind {
    Convex {
        poly: ConvexShape,
        /// Face planes `(n, d)`: inside where `n·p < d`.
        planes: Vec<(Vec3, f32)>,
    },
    Mesh {
        mesh: MeshShape,
        /// Whether the mesh's pseudo-normals decide inside (closed meshes); otherwise
        /// the generalised winding number does.
        oriented: bool,
        /// The triangles as loaded (the mesh shape merges duplicate vertices in its
        /// copy), for the winding number.
        positions: Vec<Vec3>,
        tris: Vec<[u32; 3]>,
    },
    /// Nothing a shape can be built from (all triangles degenerate).
    Empty,
}

impl Collider {
    /// The solid on the lattice turned by `turn`, if this collider has one.
    fn voxels(&self, turn: Turn) -> Option<Arc<Voxels>> {
        if !self.lattice.wanted {
            return None;
        }
        let base = self.lattice.base.get_or_init(|| {
            let grid = match &self.kind {
                Kind::Mesh {
                    positions, tris, ..
                } => Voxels::from_mesh(positions, tris, &self.local_aabb),
                Kind::Convex { .. } | Kind::Empty => None,
            };
            grid.map(Arc::new)
        });
        let base = base.as_ref()?;
        Some(
            self.lattice.turned[turn.index()]
                .get_or_init(|| Arc::new(base.turned(turn)))
                .clone(),
        )
    }

    /// The solid posed by `rotation` (not a quarter turn) and `translation`, sampled at
    /// the world lattice's cell centres, with its offset in whole cells: `None` when
    /// this collider has no lattice, the grid would be too large, or too many poses are
    /// kept already. Built once per rotation and sub-cell offset (every instance of a
    /// part turned alike, every candidate of a new part on one stud grid, shares it).
    fn resampled(&self, rotation: Quat, translation: Vec3) -> Option<(Resampled, Vec3)> {
        let Kind::Mesh {
            positions, tris, ..
        } = &self.kind
        else {
            return None;
        };
        if !self.lattice.wanted {
            return None;
        }
        let cells = translation / voxels::CELL;
        if !cells.is_finite() || cells.abs().max_element() > 1e8 {
            return None;
        }
        // Whole cells apart, and the rest within a cell (float noise rounds to whole).
        let mut whole = cells.floor();
        let mut frac = cells - whole;
        for k in 0..3 {
            if frac[k] > 1.0 - voxels::SNAP {
                whole[k] += 1.0;
                frac[k] = 0.0;
            } else if frac[k] < voxels::SNAP {
                frac[k] = 0.0;
            }
        }
        let r = rotation.to_array().map(f32::to_bits);
        let f = frac.to_array().map(f32::to_bits);
        let key = [r[0], r[1], r[2], r[3], f[0], f[1], f[2]];
        let slot = {
            let mut map = self
                .lattice
                .resampled
                .lock()
                .unwrap_or_else(|e| e.into_inner());
            if let Some(slot) = map.get(&key) {
                slot.clone()
            } else if map.len() < RESAMPLED_POSES {
                map.entry(key).or_default().clone()
            } else {
                return None;
            }
        };
        let grid = slot.get_or_init(|| {
            let offset = frac * voxels::CELL;
            let posed: Vec<Vec3> = positions.iter().map(|&p| rotation * p + offset).collect();
            let bounds = Aabb::from_points(posed.iter().copied());
            // Three grids of about this many cells (the grown one a little more).
            let cells = ((bounds.max - bounds.min) / voxels::CELL + 3.0)
                .to_array()
                .iter()
                .fold(3.0f64, |n, &d| n * f64::from(d.max(1.0)));
            if !reserve_resampled(cells) {
                return None;
            }
            Voxels::from_mesh(&posed, tris, &bounds).map(|g| Resampled {
                around: Arc::new(g.dilated()),
                deep: Arc::new(g.eroded()),
                full: Arc::new(g),
            })
        });
        grid.clone().map(|g| (g, whole))
    }

    fn solid(&self) -> Option<Solid<'_>> {
        match &self.kind {
            Kind::Convex { poly, .. } => Some(Solid::Convex(poly)),
            Kind::Mesh { mesh, .. } => Some(Solid::Mesh(mesh)),
            Kind::Empty => None,
        }
    }

    /// Whether the local point `p` lies deeper than `tol` inside. An LDraw part's
    /// lattice answers where the 27 cells around `p` agree (the sample test that uses
    /// this only looks for one part wholly inside another; the contact test after it
    /// finds surfaces that cross); near the surface, and for every other part, the
    /// mesh does ([`Collider::depth`]).
    fn deeper_than(&self, p: Vec3, tol: f32) -> bool {
        if !self.local_aabb.contains(p) {
            return false;
        }
        if let Kind::Mesh {
            oriented: false, ..
        } = self.kind
            && tol < 0.5 * voxels::CELL
            && let Some(v) = self.voxels(Turn::IDENTITY)
            && let Some(inside) = v.around(p)
        {
            return inside;
        }
        self.depth(p).is_some_and(|e| e > tol)
    }

    /// How deep below the surface the local point `p` lies, or `None` if it is outside.
    fn depth(&self, p: Vec3) -> Option<f32> {
        if !self.local_aabb.contains(p) {
            return None;
        }
        match &self.kind {
            Kind::Convex { planes, .. } => {
                let d = planes
                    .iter()
                    .map(|&(n, d)| d - n.dot(p))
                    .fold(f32::INFINITY, f32::min);
                (d > 0.0).then_some(d)
            }
            Kind::Mesh {
                mesh,
                oriented,
                positions,
                tris,
            } => {
                if *oriented {
                    return mesh.depth_inside(p);
                }
                if winding_number(positions, tris, p).abs() <= 0.5 {
                    return None;
                }
                Some((mesh.nearest(p) - p).length())
            }
            Kind::Empty => None,
        }
    }

    /// Points spread over a non-convex part, each pushed inside from a triangle's
    /// centroid and kept only if it really lies that deep in the solid.
    fn interior_samples(&self, mesh: &Mesh, scale: Vec3) -> Vec<(Vec3, f32)> {
        let n = mesh.indices.len();
        let step = (n / SAMPLES).max(1);
        let push = SAMPLE_DEPTH * REL_TOL * self.size;
        let mut out = Vec::new();
        for t in (0..n).step_by(step) {
            let [a, b, c] = mesh.triangle(t).map(|p| p * scale);
            let cross = (b - a).cross(c - a);
            let Some(normal) = cross.try_normalize() else {
                continue;
            };
            let centroid = (a + b + c) / 3.0;
            // Try both sides: winding may not say which is outside.
            for p in [centroid - normal * push, centroid + normal * push] {
                if let Some(d) = self.depth(p)
                    && d >= 0.5 * push
                {
                    out.push((p, d));
                    break;
                }
            }
        }
        out
    }
}

/// The generalised winding number of a triangle soup around `p` (van Oosterom and
/// Strackee's solid angle): about ±1 inside a closed surface, 0 outside, and a graceful
/// answer for surfaces with holes.
fn winding_number(positions: &[Vec3], tris: &[[u32; 3]], p: Vec3) -> f64 {
    let mut total = 0.0f64;
    for t in tris {
        let [a, b, c] = t.map(|i| (positions[i as usize] - p).as_dvec3());
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        total += 2.0 * num.atan2(den);
    }
    total / (4.0 * std::f64::consts::PI)
}

/// A collider under a part's rotation and translation.
#[derive(Clone, Debug)]
pub(crate) struct Posed {
    pub(crate) collider: Arc<Collider>,
    rotation: Quat,
    translation: Vec3,
    pose: Pose,
    /// World bounds (of the rotated local bounds: conservative).
    pub(crate) aabb: Aabb,
    /// The solid on the LDU lattice, turned, and the translation in cells, when the
    /// part has one and the pose is a quarter turn (other poses resample the solid when
    /// a test first needs it: [`Posed::on_lattice`]).
    lattice: Option<(Arc<Voxels>, Vec3)>,
    /// The solid resampled in this pose and its offset in cells, looked up in the
    /// collider's cache when a test first needs it.
    resampled: OnceLock<Option<(Resampled, Vec3)>>,
}

impl Posed {
    /// `collider` (built for `t.scale`) placed by `t`'s rotation and translation.
    pub(crate) fn new(collider: Arc<Collider>, t: &Transform) -> Self {
        let b = collider.local_aabb;
        let aabb = Aabb::from_points(b.corners().map(|c| t.rotation * c + t.translation));
        let lattice = match Turn::of(t.rotation) {
            Some(turn) if collider.lattice.wanted => collider
                .voxels(turn)
                .map(|v| (v, t.translation / voxels::CELL)),
            _ => None,
        };
        Self {
            lattice,
            resampled: OnceLock::new(),
            pose: Pose::new(t.rotation, t.translation),
            rotation: t.rotation,
            translation: t.translation,
            collider,
            aabb,
        }
    }

    /// The solid on the world lattice and its offset in cells: turned, for a quarter
    /// turn; resampled in its pose otherwise ([`Collider::resampled`]).
    fn on_lattice(&self) -> Option<OnLattice<'_>> {
        if let Some((grid, cells)) = &self.lattice {
            return Some(OnLattice {
                grid,
                full: grid,
                around: None,
                cells: *cells,
            });
        }
        let (r, cells) = self
            .resampled
            .get_or_init(|| self.collider.resampled(self.rotation, self.translation))
            .as_ref()?;
        Some(OnLattice {
            grid: &r.deep,
            full: &r.full,
            around: Some(&r.around),
            cells: *cells,
        })
    }

    fn to_local(&self, world: Vec3) -> Vec3 {
        self.rotation.inverse() * (world - self.translation)
    }

    fn to_world(&self, local: Vec3) -> Vec3 {
        self.rotation * local + self.translation
    }

    /// Whether some sample deep inside `self` lies deeper than `tol` inside `other`.
    fn sample_inside(&self, other: &Posed, tol: f32) -> bool {
        self.collider.samples.iter().any(|&(p, d)| {
            d > tol
                && other
                    .collider
                    .deeper_than(other.to_local(self.to_world(p)), tol)
        })
    }
}

/// Whether moving box `b` off box `a` takes more than `tol` along every axis. Along
/// each axis the move that parts the boxes parts what they hold, so when this is false
/// the parts' penetration is at most `tol`. The move is the shorter way out, which is
/// the boxes' intersection where they overlap at an end, and more where one lies
/// within the other's extent (a flat part inside a brick).
pub(crate) fn boxes_overlap(a: &Aabb, b: &Aabb, tol: f32) -> bool {
    (a.max - b.min)
        .min(b.max - a.min)
        .cmpgt(Vec3::splat(tol))
        .all()
}

/// The contact tolerance for a pair of posed parts.
pub(crate) fn tolerance(a: &Posed, b: &Posed) -> f32 {
    contact_tolerance(a.collider.size, b.collider.size)
}

/// Whether the two posed parts overlap (interpenetrate by more than [`tolerance`]).
pub(crate) fn overlap(a: &Posed, b: &Posed) -> bool {
    quick_overlap(a, b, None).unwrap_or_else(|| meshes_overlap(a, b, tolerance(a, b)))
}

/// The lattice ANDs one search has made, by the two grids and their offset: a model
/// repeats a few parts in a few relative places (a 2×4 brick on the studs of every
/// 1×2 of a wall), so a phantom search asks about half its ANDs more than once. The
/// grids are keyed by address, so a memo must not outlive the colliders whose grids
/// it saw (each search makes its own); the answers are the ANDs' own, so the result
/// does not depend on which thread asked first.
#[derive(Default)]
pub(crate) struct LatticeMemo(Mutex<FxHashMap<AndKey, bool>>);

/// The addresses of two grids and the second's offset in cells.
type AndKey = (usize, usize, [i32; 3]);

impl LatticeMemo {
    fn overlap(&self, a: &Voxels, b: &Voxels, offset: [i32; 3]) -> bool {
        let key = (
            std::ptr::from_ref(a) as usize,
            std::ptr::from_ref(b) as usize,
            offset,
        );
        let lock = || self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(&known) = lock().get(&key) {
            return known;
        }
        let answer = voxels::overlap(a, [0; 3], b, offset);
        lock().insert(key, answer);
        answer
    }
}

/// The answer of [`overlap`] where boxes or lattices give it, `None` where the mesh
/// test must decide: a caller with many pairs to test settles the cheap ones first.
pub(crate) fn quick_overlap(a: &Posed, b: &Posed, memo: Option<&LatticeMemo>) -> Option<bool> {
    let tol = tolerance(a, b);
    if !boxes_overlap(&a.aabb, &b.aabb, tol) {
        return Some(false);
    }
    // Two LDraw parts: some cell centre inside both, at the whole-LDU offsets that
    // bracket theirs (`voxels.rs`).
    if a.collider.lattice.wanted
        && b.collider.lattice.wanted
        && let Some(la) = a.on_lattice()
        && let Some(lb) = b.on_lattice()
        && let Some(offsets) = voxels::offsets(lb.cells - la.cells, tol / voxels::CELL)
    {
        let hit = |ga: &Voxels, gb: &Voxels| {
            offsets.iter().any(|&o| match memo {
                Some(m) => m.overlap(ga, gb, o),
                None => voxels::overlap(ga, [0; 3], gb, o),
            })
        };
        // In a quarter turn a part's faces lie on cell borders: a centre inside both is
        // an overlap and none is none. A part off the quarter turns is resampled in its
        // pose, its faces anywhere between centres, so a centre can fall into a sliver
        // thinner than the tolerance, and a sliver can miss every centre: it counts
        // only its cells a cell deep (the overlap is then at least half a cell deep),
        // is apart from cells that are not even neighbours of its own, and leaves the
        // rest (touching, or within a cell) to the mesh test.
        if hit(la.grid, lb.grid) {
            return Some(true);
        }
        if (la.around.is_some() || lb.around.is_some())
            && deep_in_both(a, &la, b, &lb, &offsets, tol)
        {
            return Some(true);
        }
        let near = match (&la.around, &lb.around) {
            (None, None) => return Some(false),
            (Some(around), _) => hit(around, lb.full),
            (None, Some(around)) => hit(la.full, around),
        };
        if !near {
            return Some(false);
        }
    }
    None
}

/// Shared solid cells of a resampled pair looked at for a centre deep in both.
const DEEP_PROBES: usize = 16;

/// Whether a centre of a cell solid in both lies farther than `tol` from both parts'
/// surfaces (the distance measured on their meshes): a ball of radius `tol` then lies
/// inside both, which is an overlap. Only offsets that are whole (the two grids' centres
/// coincide) are probed, and at most [`DEEP_PROBES`] cells.
fn deep_in_both(
    a: &Posed,
    la: &OnLattice<'_>,
    b: &Posed,
    lb: &OnLattice<'_>,
    offsets: &[[i32; 3]],
    tol: f32,
) -> bool {
    let [Some(ma), Some(mb)] = [a, b].map(|p| match &p.collider.kind {
        Kind::Mesh { mesh, .. } => Some(mesh),
        _ => None,
    }) else {
        return false;
    };
    let [o] = offsets else {
        return false;
    };
    let residue = lb.cells - la.cells - Vec3::new(o[0] as f32, o[1] as f32, o[2] as f32);
    if residue.abs().max_element() > voxels::SNAP {
        return false;
    }
    let far = |p: &Posed, m: &MeshShape, world: Vec3| {
        let local = p.to_local(world);
        (m.nearest(local) - local).length() > tol
    };
    let (mut probes, mut found) = (0, false);
    voxels::shared(la.full, [0; 3], lb.full, *o, |c| {
        probes += 1;
        let cell = Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) + 0.5 + la.cells;
        let world = cell * voxels::CELL;
        found = far(a, ma, world) && far(b, mb, world);
        found || probes >= DEEP_PROBES
    });
    found
}

/// The mesh test of [`overlap`] (boxes already overlap): containment samples, then the
/// penetration depth of the shapes.
pub(crate) fn meshes_overlap(a: &Posed, b: &Posed, tol: f32) -> bool {
    let (Some(sa), Some(sb)) = (a.collider.solid(), b.collider.solid()) else {
        return false;
    };
    // A sample deep in both settles it cheaply (a ball of radius `tol` lies in both).
    if a.sample_inside(b, tol) || b.sample_inside(a, tol) {
        return true;
    }
    // Two triangle meshes: their deepest pair of triangles, by separating axes.
    if let (Kind::Mesh { mesh: ma, .. }, Kind::Mesh { mesh: mb, .. }) =
        (&a.collider.kind, &b.collider.kind)
    {
        let posed = |mesh, p: &Posed| PosedMesh {
            mesh,
            rotation: p.rotation,
            translation: p.translation,
        };
        return meshes_deeper_than(&posed(ma, a), &posed(mb, b), tol);
    }
    // Penetration depth, asked both ways round: parry's EPA can miss a deep overlap
    // in one order and find it in the other (two cones standing side by side on one
    // plane, found by the soak test), so a pair is apart only if both orders agree.
    let deep = |p: &Pose, s: Solid<'_>, q: &Pose, t: Solid<'_>| {
        match geometry::contact(p, s, q, t) {
            Ok(Some(dist)) => dist < -tol,
            Ok(None) => false,
            // No pair of our shape kinds is unsupported; if one were, assume the worst.
            Err(geometry::Unsupported) => true,
        }
    };
    if deep(&a.pose, sa, &b.pose, sb) || deep(&b.pose, sb, &a.pose, sa) {
        return true;
    }
    // No triangle crosses deeper than `tol`, so each part is wholly inside or outside
    // the other; the samples above were that containment test.
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_mesh::StandardPart;

    fn posed(part: StandardPart, t: Transform) -> Posed {
        let shape = PartShape::new(Arc::new(part.generate()));
        Posed::new(Arc::new(shape.collider(t.scale, false)), &t)
    }

    fn at(x: f32, y: f32, z: f32) -> Transform {
        Transform::new(Vec3::new(x, y, z), Quat::IDENTITY, Vec3::ONE)
    }

    #[test]
    fn cones_side_by_side_on_one_plane_overlap_whichever_is_asked_first() {
        // Found by the soak test: parry's contact gave 0 depth for (a, b) and -0.45
        // for (b, a); the phantom for b was offered though it cut deep into a.
        let a = posed(
            StandardPart::Cone,
            Transform::new(
                Vec3::new(9.148081, -5.8653884, 0.5859374),
                Quat::from_xyzw(0.0, 0.70710677, 0.0, -0.70710677),
                Vec3::new(1.0, 2.0, 1.0),
            ),
        );
        let b = posed(
            StandardPart::Cone,
            Transform::new(
                Vec3::new(8.648081, -6.3653884, 0.5859374),
                Quat::from_xyzw(0.0, 1.0, 0.0, -4.371139e-8),
                Vec3::ONE,
            ),
        );
        assert!(overlap(&a, &b));
        assert!(overlap(&b, &a));
    }

    #[test]
    fn a_flat_box_inside_a_wide_one_needs_the_long_way_out() {
        let wide = Aabb::new(Vec3::ZERO, Vec3::splat(10.0));
        let flat = Aabb::new(Vec3::new(2.0, 2.0, 5.0), Vec3::new(8.0, 8.0, 5.0));
        assert!(boxes_overlap(&wide, &flat, 0.01) && boxes_overlap(&flat, &wide, 0.01));
        // Overlapping at an end: the intersection is the way out.
        let end = Aabb::new(Vec3::new(9.995, 2.0, 2.0), Vec3::splat(12.0));
        assert!(!boxes_overlap(&wide, &end, 0.01));
        assert!(boxes_overlap(&wide, &end, 0.001));
    }

    #[test]
    fn standard_parts_are_convex_and_closed() {
        for part in StandardPart::ALL {
            let s = PartShape::new(Arc::new(part.generate()));
            assert!(s.closed, "{part:?}");
            assert!(s.convex, "{part:?}");
        }
    }

    #[test]
    fn touching_cubes_do_not_overlap_sunk_ones_do() {
        let a = posed(StandardPart::Cube, at(0.0, 0.0, 0.0));
        assert!(!overlap(&a, &posed(StandardPart::Cube, at(0.0, 1.0, 0.0))));
        assert!(!overlap(&a, &posed(StandardPart::Cube, at(1.0, 0.3, 0.2))));
        assert!(overlap(&a, &posed(StandardPart::Cube, at(0.0, 0.9, 0.0))));
        assert!(overlap(&a, &posed(StandardPart::Cube, at(0.0, 0.0, 0.0))));
        let small = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::splat(0.25));
        assert!(
            overlap(&a, &posed(StandardPart::Cube, small)),
            "wholly inside"
        );
        let turned = Transform::new(
            Vec3::new(0.0, 0.5 + 0.5f32.sqrt() - 0.05, 0.0),
            Quat::from_rotation_z(std::f32::consts::FRAC_PI_4),
            Vec3::ONE,
        );
        assert!(
            overlap(&a, &posed(StandardPart::Cube, turned)),
            "corner sunk 0.05"
        );
    }

    #[test]
    fn sphere_resting_on_cube_does_not_overlap() {
        let a = posed(StandardPart::Cube, at(0.0, 0.0, 0.0));
        assert!(!overlap(
            &a,
            &posed(StandardPart::Sphere, at(0.0, 1.0, 0.0))
        ));
        assert!(overlap(
            &a,
            &posed(StandardPart::Sphere, at(0.0, 0.95, 0.0))
        ));
    }

    /// A non-convex test part: a cube with a square tunnel through it along Z.
    fn tunnel() -> Mesh {
        // Outer box ±1 in x, y; inner hole ±0.5; z from −1 to 1. Build as four boxes'
        // worth of quads by hand: outer sides, inner sides, and the two framed ends.
        let mut m = Mesh::default();
        let mut quad = |a: Vec3, b: Vec3, c: Vec3, d: Vec3| {
            let base = m.positions.len() as u32;
            m.positions.extend([a, b, c, d]);
            m.indices.push([base, base + 1, base + 2]);
            m.indices.push([base, base + 2, base + 3]);
        };
        let (o, i) = (1.0f32, 0.5f32);
        for z in [1.0f32, -1.0] {
            // Ends: four trapezoids between the outer and inner squares.
            let ring = |r: f32| {
                [
                    Vec3::new(-r, -r, z),
                    Vec3::new(r, -r, z),
                    Vec3::new(r, r, z),
                    Vec3::new(-r, r, z),
                ]
            };
            let (out, inn) = (ring(o), ring(i));
            for k in 0..4 {
                let (a, b) = (out[k], out[(k + 1) % 4]);
                let (c, d) = (inn[(k + 1) % 4], inn[k]);
                if z > 0.0 {
                    quad(a, b, c, d);
                } else {
                    quad(a, d, c, b);
                }
            }
        }
        for (r, outward) in [(o, true), (i, false)] {
            let c = [
                Vec3::new(-r, -r, 0.0),
                Vec3::new(r, -r, 0.0),
                Vec3::new(r, r, 0.0),
                Vec3::new(-r, r, 0.0),
            ];
            for k in 0..4 {
                let (a, b) = (c[k], c[(k + 1) % 4]);
                let (a0, a1) = (a - Vec3::Z, a + Vec3::Z);
                let (b0, b1) = (b - Vec3::Z, b + Vec3::Z);
                if outward {
                    quad(a0, b0, b1, a1);
                } else {
                    quad(a0, a1, b1, b0);
                }
            }
        }
        m.normals = vec![Vec3::Y; m.positions.len()];
        m
    }

    #[test]
    fn tunnel_is_closed_but_not_convex() {
        let s = PartShape::new(Arc::new(tunnel()));
        assert!(s.closed);
        assert!(!s.convex);
        // Its outer sides and framed ends are on the hull; the tunnel's walls are not.
        assert_eq!(s.faces.len(), 6, "{:?}", s.faces);
    }

    fn posed_mesh(mesh: &Mesh, t: Transform) -> Posed {
        let shape = PartShape::new(Arc::new(mesh.clone()));
        Posed::new(Arc::new(shape.collider(t.scale, false)), &t)
    }

    #[test]
    fn cube_in_the_tunnel_is_free_in_the_wall_is_not() {
        let tunnel = posed_mesh(&tunnel(), Transform::IDENTITY);
        let fits = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::splat(0.9));
        assert!(!overlap(&tunnel, &posed(StandardPart::Cube, fits)));
        let exact = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::new(1.0, 1.0, 3.0));
        assert!(
            !overlap(&tunnel, &posed(StandardPart::Cube, exact)),
            "flush inside"
        );
        let wide = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::splat(1.1));
        assert!(overlap(&tunnel, &posed(StandardPart::Cube, wide)));
        // Wholly inside the wall: no triangle crosses, containment must see it.
        let in_wall = Transform::new(Vec3::new(0.75, 0.0, 0.0), Quat::IDENTITY, Vec3::splat(0.2));
        assert!(overlap(&tunnel, &posed(StandardPart::Cube, in_wall)));
        // The wall wholly inside a big cube.
        let big = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::splat(3.0));
        assert!(overlap(&tunnel, &posed(StandardPart::Cube, big)));
        // Resting on the tunnel's top.
        assert!(!overlap(
            &tunnel,
            &posed(StandardPart::Cube, at(0.0, 1.5, 0.0))
        ));
        // Sunk 0.1 into its top, aligned: no triangle pair crosses deeply.
        assert!(overlap(
            &tunnel,
            &posed(StandardPart::Cube, at(0.0, 1.4, 0.0))
        ));
    }

    #[test]
    fn tunnels_against_each_other() {
        let a = posed_mesh(&tunnel(), Transform::IDENTITY);
        assert!(
            overlap(&a, &posed_mesh(&tunnel(), Transform::IDENTITY)),
            "same place"
        );
        assert!(
            !overlap(&a, &posed_mesh(&tunnel(), at(2.0, 0.0, 0.0))),
            "side by side"
        );
        assert!(overlap(&a, &posed_mesh(&tunnel(), at(1.8, 0.0, 0.0))));
        let small = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::splat(0.4));
        assert!(
            !overlap(&a, &posed_mesh(&tunnel(), small)),
            "inside the hole"
        );
    }

    #[test]
    fn open_mesh_uses_winding_number() {
        // The tunnel without its two framed ends: an open tube.
        let mut open = tunnel();
        open.indices.drain(0..16);
        let s = PartShape::new(Arc::new(open.clone()));
        assert!(!s.closed);
        let tube = posed_mesh(&open, Transform::IDENTITY);
        let in_wall = Transform::new(Vec3::new(0.75, 0.0, 0.0), Quat::IDENTITY, Vec3::splat(0.2));
        assert!(overlap(&tube, &posed(StandardPart::Cube, in_wall)));
        let in_hole = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::splat(0.5));
        assert!(!overlap(&tube, &posed(StandardPart::Cube, in_hole)));
    }

    #[test]
    fn winding_number_of_a_cube() {
        let cube = StandardPart::Cube.generate();
        let w = winding_number(&cube.positions, &cube.indices, Vec3::ZERO);
        assert!((w - 1.0).abs() < 1e-9, "{w}");
        let w = winding_number(&cube.positions, &cube.indices, Vec3::new(2.0, 0.0, 0.0));
        assert!(w.abs() < 1e-9, "{w}");
    }

    /// The lattice solid of real LDraw parts (studs on a brick's top, tubes under it,
    /// slopes, round parts) agrees with the winding-number solid the mesh test uses at
    /// the cell centres not within a tenth of an LDU of the surface.
    fn starter_assets() -> crate::Assets {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets");
        let lib = konstrukt_ldraw::Library::open(std::path::Path::new(&format!("{root}/ldraw")))
            .expect("the starter library");
        let mut assets = crate::Assets::new(format!("{root}/parts"));
        assets.set_library(Arc::new(lib));
        assets
    }

    /// A memo of lattice ANDs gives the ANDs' own answers, the first time and again:
    /// a 1×2 brick at every whole offset of a box around a 2×4, upright and turned.
    #[test]
    fn the_lattice_memo_answers_as_the_ands_do() {
        let mut assets = starter_assets();
        let ldu = voxels::CELL;
        let collider = |assets: &mut crate::Assets, name: &str| {
            assets
                .collider(&crate::PartSource::ldraw(name, 4), Vec3::ONE)
                .expect(name)
        };
        let lower = Posed::new(collider(&mut assets, "3001.dat"), &Transform::IDENTITY);
        let upper = collider(&mut assets, "3004.dat");
        let memo = LatticeMemo::default();
        let (mut settled, mut overlapping) = (0, 0);
        for yaw in [0.0f32, 90.0, 30.0] {
            for x in (-50..=50).step_by(10) {
                for y in (-32..=32).step_by(4) {
                    for z in (-30..=30).step_by(10) {
                        let at = Vec3::new(x as f32, y as f32, z as f32) * ldu;
                        let t =
                            Transform::new(at, Quat::from_rotation_y(yaw.to_radians()), Vec3::ONE);
                        let b = Posed::new(upper.clone(), &t);
                        let plain = quick_overlap(&lower, &b, None);
                        for _ in 0..2 {
                            assert_eq!(
                                quick_overlap(&lower, &b, Some(&memo)),
                                plain,
                                "{yaw}° {at}"
                            );
                        }
                        settled += usize::from(plain.is_some());
                        overlapping += usize::from(plain == Some(true));
                    }
                }
            }
        }
        // The box covers parts sunk in, resting on and clear of the brick.
        assert!(
            overlapping > 100 && settled > overlapping + 100,
            "{settled} {overlapping}"
        );
    }

    /// A part turned off the quarter turns is resampled on the world lattice, and the
    /// lattice gives the mesh test's answer wherever the parts are clearly apart,
    /// clearly sunk into each other, or resting on each other's faces.
    #[test]
    fn turned_ldraw_parts_on_the_lattice_agree_with_the_mesh_test() {
        let mut assets = starter_assets();
        let ldu = voxels::CELL;
        let posed = |assets: &mut crate::Assets, name: &str, yaw: f32, at: Vec3| {
            let c = assets
                .collider(&crate::PartSource::ldraw(name, 4), Vec3::ONE)
                .expect(name);
            let t = Transform::new(at * ldu, Quat::from_rotation_y(yaw.to_radians()), Vec3::ONE);
            Posed::new(c, &t)
        };
        // (lower part, upper part, the upper's yaw, its offset in LDU, overlap?), in
        // konstrukt's frame (+y up): a brick's body spans y from -24 to 0 LDU, its studs
        // 0 to 4, a plate's body -8 to 0.
        let cases: &[(&str, &str, f32, [f32; 3], bool)] = &[
            // Resting on the studs' tops, turned 45°: touching only.
            ("3003.dat", "3003.dat", 45.0, [0.0, 28.0, 0.0], false),
            // Its body on the lower's top face, turned 45°: the studs cut into it.
            ("3003.dat", "3003.dat", 45.0, [0.0, 24.0, 0.0], true),
            // Turned 10° and sunk 2 LDU into the lower's studs and body.
            ("3001.dat", "3001.dat", 10.0, [0.0, 22.0, 0.0], true),
            // Side by side, turned 30°, 6 LDU clear of each other's corners.
            ("3003.dat", "3003.dat", 30.0, [54.0, 0.0, 0.0], false),
            // A slope turned 20° beside a brick, its body 10 LDU into the brick's.
            ("3001.dat", "3039.dat", 20.0, [30.0, 0.0, 0.0], true),
            // A plate turned 30°, 1 LDU clear above a brick's studs.
            ("3001.dat", "3022.dat", 30.0, [0.0, 13.0, 0.0], false),
            // The same plate inside the brick's hollow underside, among its tubes.
            ("3001.dat", "3022.dat", 30.0, [0.0, -13.0, 0.0], true),
        ];
        for &(lower, upper, yaw, at, want) in cases {
            let a = posed(&mut assets, lower, 0.0, Vec3::ZERO);
            let b = posed(&mut assets, upper, yaw, Vec3::from_array(at));
            assert!(
                b.lattice.is_none(),
                "{upper} at {yaw}° is not a quarter turn"
            );
            assert!(b.on_lattice().is_some(), "{upper} is resampled");
            let tol = tolerance(&a, &b);
            let meshes = meshes_overlap(&a, &b, tol) || meshes_overlap(&b, &a, tol);
            assert_eq!(meshes, want, "mesh test: {upper} at {yaw}°, {at:?}");
            assert_eq!(overlap(&a, &b), want, "lattice: {upper} at {yaw}°, {at:?}");
            assert_eq!(overlap(&b, &a), want, "lattice, swapped: {upper}, {at:?}");
            // Both turned alike, and both resampled: the same answers.
            let a2 = posed(&mut assets, lower, 15.0, Vec3::ZERO);
            let rot = Quat::from_rotation_y(15f32.to_radians());
            let b2 = {
                let c = b.collider.clone();
                let t = Transform::new(
                    rot * Vec3::from_array(at) * ldu,
                    rot * Quat::from_rotation_y(yaw.to_radians()),
                    Vec3::ONE,
                );
                Posed::new(c, &t)
            };
            assert_eq!(overlap(&a2, &b2), want, "both turned: {upper}, {at:?}");
        }
    }

    #[test]
    fn the_resampled_budget_refuses_what_does_not_fit() {
        assert!(!reserve_resampled(f64::NAN));
        assert!(!reserve_resampled(f64::INFINITY));
        assert!(!reserve_resampled(RESAMPLED_CELLS as f64 + 1.0));
        assert!(reserve_resampled(0.0));
    }

    #[test]
    fn resampled_poses_are_kept_once_and_capped() {
        let mut assets = starter_assets();
        let c = assets
            .collider(&crate::PartSource::ldraw("3005.dat", 4), Vec3::ONE)
            .expect("3005");
        let q = Quat::from_rotation_y(0.3);
        // The same rotation at whole-LDU offsets shares one grid.
        let (g1, w1) = c
            .resampled(q, Vec3::new(20.0, 0.0, 0.0) * voxels::CELL)
            .expect("grid");
        let (g2, w2) = c
            .resampled(q, Vec3::new(-7.0, 24.0, 3.0) * voxels::CELL)
            .expect("grid");
        assert!(Arc::ptr_eq(&g1.deep, &g2.deep));
        assert!(g1.around.count() > g1.deep.count());
        assert_eq!(
            (w1, w2),
            (Vec3::new(20.0, 0.0, 0.0), Vec3::new(-7.0, 24.0, 3.0))
        );
        for i in 0..RESAMPLED_POSES {
            let _ = c.resampled(Quat::from_rotation_y(0.001 * i as f32 + 1.0), Vec3::ZERO);
        }
        assert!(
            c.resampled(Quat::from_rotation_y(2.5), Vec3::ZERO)
                .is_none()
        );
        assert!(
            c.resampled(q, Vec3::ZERO).is_some(),
            "a kept pose is still there"
        );
    }

    #[test]
    fn ldraw_lattice_solids_agree_with_the_winding_number() {
        let mut assets = starter_assets();
        let identity = Turn::of(Quat::IDENTITY).expect("the identity is a quarter turn");
        for name in [
            "3001.dat",
            "3005.dat",
            "3039.dat",
            "3040b.dat",
            "3022.dat",
            "3062b.dat",
            "3070b.dat",
            "4070.dat",
            "2357.dat",
            "6141.dat",
            "3941.dat",
        ] {
            let source = crate::PartSource::ldraw(name, 4);
            let collider = assets.collider(&source, Vec3::ONE).expect(name);
            let grid = collider.voxels(identity).expect(name);
            let Kind::Mesh {
                mesh,
                positions,
                tris,
                ..
            } = &collider.kind
            else {
                panic!("{name} is not a mesh collider");
            };
            let b = collider.local_aabb;
            let (lo, hi) = (
                (b.min / voxels::CELL).floor().to_array().map(|v| v as i32),
                (b.max / voxels::CELL).ceil().to_array().map(|v| v as i32),
            );
            // A fixed spread of cells: every 3rd on each axis.
            let (mut agree, mut total, mut solid) = (0, 0, 0);
            for x in (lo[0]..hi[0]).step_by(3) {
                for y in (lo[1]..hi[1]).step_by(3) {
                    for z in (lo[2]..hi[2]).step_by(3) {
                        let p = (Vec3::new(x as f32, y as f32, z as f32) + 0.5) * voxels::CELL;
                        if (mesh.nearest(p) - p).length() < 0.1 * voxels::CELL {
                            continue;
                        }
                        let truth = winding_number(positions, tris, p).abs() > 0.5;
                        let got = grid.solid_at([x, y, z]);
                        total += 1;
                        agree += usize::from(truth == got);
                        solid += usize::from(truth);
                    }
                }
            }
            let share = agree as f64 / total as f64;
            assert!(solid > 10, "{name}: {solid} solid cells of {total}");
            assert!(
                share >= 0.999,
                "{name}: {agree} of {total} cells agree ({share:.4})"
            );
        }
    }
}
