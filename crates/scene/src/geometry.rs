//! Geometry that attach faces, collision shapes and the snapping graph share — the
//! convex hull, vertex welding, closedness and volume — and the boundary to parry3d.
//!
//! This is the only file of the crate that names parry3d. parry speaks glam 0.33
//! (through glamx) and the workspace glam 0.34: vectors cross here, component by
//! component, and every parry type stays behind a wrapper of this module ([`Hull`],
//! [`ConvexShape`], [`MeshShape`], [`Pose`], [`BoxTree`]). A parry constructor that
//! panics on input it did not expect gives `None` instead, so no mesh can crash the
//! program.

use konstrukt_math::Aabb;
use konstrukt_math::glam::{Quat, Vec3};
use konstrukt_mesh::Mesh;
use parry3d::bounding_volume::Aabb as PAabb;
use parry3d::math::{Pose as PPose, Rotation as PRotation, Vector as PVec};
use parry3d::partitioning::{Bvh, BvhBuildStrategy, BvhNode};
use parry3d::query::{PointQuery, PointQueryWithLocation};
use parry3d::shape::{ConvexPolyhedron, Shape, TriMesh, TriMeshFlags};
use rustc_hash::FxHashMap;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Positions closer than this fraction of a part's bounding-box diagonal are one
/// corner when welded.
const WELD_FRACTION: f32 = 1e-6;

fn pv(v: Vec3) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

fn gv(v: PVec) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

fn paabb(b: &Aabb) -> PAabb {
    PAabb::new(pv(b.min), pv(b.max))
}

/// Runs a parry constructor, turning a panic inside it (on input parry did not expect)
/// into `None`, so that no mesh can crash the program.
fn guarded<T>(f: impl FnOnce() -> Option<T>) -> Option<T> {
    catch_unwind(AssertUnwindSafe(f)).ok().flatten()
}

/// A convex hull: its vertices and outward triangles over them.
#[derive(Clone, Debug)]
pub(crate) struct Hull {
    /// The hull's vertices (a subset of the points it was built from).
    pub(crate) vertices: Vec<Vec3>,
    /// Its triangles, wound outward, indexing `vertices`.
    pub(crate) triangles: Vec<[u32; 3]>,
}

/// The convex hull of `points` as parry computes it, or `None` for degenerate input
/// (fewer than four points, a point that is not finite, or a hull of fewer than four
/// triangles).
pub(crate) fn convex_hull(points: &[Vec3]) -> Option<Hull> {
    if points.len() < 4 || !points.iter().all(|p| p.is_finite()) {
        return None;
    }
    let pts: Vec<PVec> = points.iter().map(|&p| pv(p)).collect();
    let (v, i) = guarded(|| parry3d::transformation::try_convex_hull(&pts).ok())?;
    if i.len() < 4 {
        return None;
    }
    Some(Hull {
        vertices: v.into_iter().map(gv).collect(),
        triangles: i,
    })
}

/// Welds `positions` of a part whose bounding-box diagonal is `size`: positions within
/// a millionth of `size` of each other (vertices split for UV or normal seams) get one
/// corner number, numbered in order of first appearance.
pub(crate) fn weld(positions: &[Vec3], size: f32) -> Vec<u32> {
    let quantum = size * WELD_FRACTION;
    weld_table(positions, quantum).unwrap_or_else(|| weld_hashed(positions, quantum))
}

/// [`weld`] by parts of the key space: each position's quantised key goes, with its
/// index, to one of some thousand parts by its hash (in order, so a part lists its
/// positions ascending), and each part is welded through a small open-addressing
/// table that stays in cache; a position takes the number of the first one with its
/// key, or the next number. Two streaming passes and cache-sized lookups instead of a
/// sort or a hash map as large as the mesh (16 bytes a position while it runs, against
/// some 60 for a hash map). `None` when a key does not fit in 32 bits (a position far
/// from the origin for the part's size, or not finite).
fn weld_table(positions: &[Vec3], quantum: f32) -> Option<Vec<u32>> {
    if positions.len() >= u32::MAX as usize {
        return None;
    }
    let key = |p: Vec3| {
        let k = (p / quantum).map(round);
        let fits = k.is_finite() && k.abs().max_element() < 2.0e9;
        fits.then_some([k.x as i32, k.y as i32, k.z as i32])
    };
    // About 256 positions a part.
    let part_bits = (positions.len() / 256).max(1).ilog2().min(12);
    let part = |h: u64| (h >> (64 - PART_SHIFT)) as usize & ((1 << part_bits) - 1);
    let mut start = vec![0u32; (1 << part_bits) + 1];
    for &p in positions {
        start[part(key_hash(key(p)?)) + 1] += 1;
    }
    for k in 1..start.len() {
        start[k] += start[k - 1];
    }
    let mut parted = vec![([0i32; 3], 0u32); positions.len()];
    let mut next = start.clone();
    for (i, &p) in positions.iter().enumerate() {
        let k = key(p)?;
        let slot = &mut next[part(key_hash(k))];
        parted[*slot as usize] = (k, i as u32);
        *slot += 1;
    }
    drop(next);
    // Each position first points at the first position with its key...
    let mut corner = vec![0u32; positions.len()];
    let mut table: Vec<u32> = Vec::new();
    for w in start.windows(2) {
        let group = &parted[w[0] as usize..w[1] as usize];
        let bits = (group.len() * 2)
            .next_power_of_two()
            .max(4)
            .trailing_zeros();
        let mask = (1u64 << bits) - 1;
        table.clear();
        table.resize(1 << bits, 0);
        for (x, &(k, i)) in group.iter().enumerate() {
            let mut slot = key_hash(k) & mask;
            corner[i as usize] = loop {
                match table[slot as usize] as usize {
                    // A place in the group plus one; zero is an empty slot.
                    0 => {
                        table[slot as usize] = x as u32 + 1;
                        break i;
                    }
                    y if group[y - 1].0 == k => break group[y - 1].1,
                    _ => slot = (slot + 1) & mask,
                }
            };
        }
    }
    drop(parted);
    // ...then, in order, a first position takes the next number and every other one
    // the number its first position took (which comes before it).
    let mut next = 0;
    for i in 0..corner.len() {
        let first = corner[i] as usize;
        corner[i] = if first == i {
            next += 1;
            next - 1
        } else {
            corner[first]
        };
    }
    Some(corner)
}

/// `x.round()` (half away from zero) up to the sign of a zero, without the call into
/// libm that `f32::round` is on x86-64's baseline (the weld rounds three coordinates of
/// every position, twice). Below 2^23 a float may have a fraction: the truncation is
/// exact, and so is `x` minus it (Sterbenz); above, every float is a whole number.
#[inline]
fn round(x: f32) -> f32 {
    if x.abs() < 8_388_608.0 {
        let t = x as i32 as f32;
        let d = x - t;
        if d >= 0.5 {
            t + 1.0
        } else if d <= -0.5 {
            t - 1.0
        } else {
            t
        }
    } else {
        x
    }
}

/// The highest bits of [`key_hash`] pick a key's part in [`weld_table`]; the lowest
/// its slot in the part's table.
const PART_SHIFT: u32 = 12;

/// A hash of a quantised position whose top bits are well mixed.
fn key_hash(k: [i32; 3]) -> u64 {
    const MIX: u64 = 0x9e37_79b9_7f4a_7c15;
    let xy = (k[0] as u32 as u64) | ((k[1] as u32 as u64) << 32);
    let h = (xy.wrapping_mul(MIX) ^ (k[2] as u32 as u64)).wrapping_mul(MIX);
    h ^ (h >> 29).wrapping_mul(MIX)
}

/// [`weld`] by a hash map of the quantised positions.
fn weld_hashed(positions: &[Vec3], quantum: f32) -> Vec<u32> {
    let mut id: FxHashMap<[i64; 3], u32> =
        FxHashMap::with_capacity_and_hasher(positions.len(), Default::default());
    positions
        .iter()
        .map(|&p| {
            let k = (p / quantum).round();
            let n = id.len() as u32;
            *id.entry([k.x as i64, k.y as i64, k.z as i64]).or_insert(n)
        })
        .collect()
}

/// Whether every edge of `mesh` (between welded positions) has exactly two triangles,
/// running along it in opposite directions.
pub(crate) fn is_closed(mesh: &Mesh) -> bool {
    let size = mesh.bounds().diagonal();
    let quantum = size * WELD_FRACTION;
    if quantum.is_nan() || quantum <= 0.0 {
        return false;
    }
    let corner = weld(&mesh.positions, size);
    // Per undirected edge: how many triangles use it, and forward minus backward uses.
    let mut edges: FxHashMap<(u32, u32), (u32, i32)> = FxHashMap::default();
    for t in &mesh.indices {
        for k in 0..3 {
            let a = corner[t[k] as usize];
            let b = corner[t[(k + 1) % 3] as usize];
            if a == b {
                return false;
            }
            let (key, dir) = if a < b { ((a, b), 1) } else { ((b, a), -1) };
            let e = edges.entry(key).or_insert((0, 0));
            e.0 += 1;
            e.1 += dir;
        }
    }
    !edges.is_empty()
        && edges
            .values()
            .all(|&(uses, balance)| uses == 2 && balance == 0)
}

/// The signed volume enclosed by the triangles `tris` over `points` (positive when
/// they are wound outward).
pub(crate) fn signed_volume(points: &[Vec3], tris: &[[u32; 3]]) -> f64 {
    tris.iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| points[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// A rotation and translation, as parry's queries take them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pose(PPose);

impl Pose {
    /// `rotation`, then `translation`.
    pub(crate) fn new(rotation: Quat, translation: Vec3) -> Self {
        let r = PRotation::from_xyzw(rotation.x, rotation.y, rotation.z, rotation.w);
        Self(PPose::from_parts(pv(translation), r))
    }
}

/// A convex polyhedron for exact convex–convex contact.
#[derive(Debug)]
pub(crate) struct ConvexShape(ConvexPolyhedron);

impl ConvexShape {
    /// The polyhedron of a convex hull's vertices and outward triangles, or `None` when
    /// parry cannot build one from them.
    pub(crate) fn new(points: &[Vec3], triangles: &[[u32; 3]]) -> Option<Self> {
        let pts: Vec<PVec> = points.iter().map(|&p| pv(p)).collect();
        guarded(|| ConvexPolyhedron::from_convex_mesh(pts, triangles)).map(Self)
    }

    /// Its face planes `(n, d)`: inside where `n·p < d`.
    pub(crate) fn planes(&self) -> Vec<(Vec3, f32)> {
        let poly = &self.0;
        poly.faces()
            .iter()
            .map(|f| {
                let n = gv(f.normal);
                let vid = poly.vertices_adj_to_face()[f.first_vertex_or_edge as usize];
                (n, n.dot(gv(poly.points()[vid as usize])))
            })
            .collect()
    }

    /// Its vertices.
    pub(crate) fn vertices(&self) -> impl Iterator<Item = Vec3> + '_ {
        self.0.points().iter().map(|&p| gv(p))
    }
}

/// A triangle mesh with parry's BVH, for contact with non-convex parts and for point
/// queries.
#[derive(Debug)]
pub(crate) struct MeshShape(TriMesh);

impl MeshShape {
    /// The mesh of `vertices` and `triangles` (duplicate vertices merged); `oriented`
    /// (for a closed mesh wound outward) lets [`Self::depth_inside`] decide by
    /// pseudo-normals. `None` when parry cannot build a mesh from them (every triangle
    /// degenerate).
    pub(crate) fn new(vertices: &[Vec3], triangles: Vec<[u32; 3]>, oriented: bool) -> Option<Self> {
        let verts: Vec<PVec> = vertices.iter().map(|&p| pv(p)).collect();
        let flags = if oriented {
            TriMeshFlags::MERGE_DUPLICATE_VERTICES | TriMeshFlags::ORIENTED
        } else {
            TriMeshFlags::MERGE_DUPLICATE_VERTICES
        };
        guarded(|| TriMesh::with_flags(verts, triangles, flags).ok()).map(Self)
    }

    /// The point of the mesh's surface nearest `p`.
    pub(crate) fn nearest(&self, p: Vec3) -> Vec3 {
        gv(self.0.project_local_point(pv(p), false).point)
    }

    /// How far `p` lies below the surface of the (oriented) mesh, or `None` when it
    /// lies outside: whether it is inside, by the pseudo-normals, and how far from [`Self::nearest`],
    /// in one projection.
    pub(crate) fn depth_inside(&self, p: Vec3) -> Option<f32> {
        let (proj, _) = self.0.project_local_point_and_get_location(pv(p), false);
        proj.is_inside.then(|| (gv(proj.point) - p).length())
    }

    /// The number of its triangles (parry's, after merging vertices).
    pub(crate) fn triangle_count(&self) -> usize {
        self.0.indices().len()
    }

    /// Its bounds, in its own frame.
    pub(crate) fn bounds(&self) -> Aabb {
        let b = self.0.local_aabb();
        Aabb::new(gv(b.mins), gv(b.maxs))
    }

    /// The corners of triangle `i`.
    pub(crate) fn corners(&self, i: u32) -> [Vec3; 3] {
        let t = self.0.triangle(i);
        [gv(t.a), gv(t.b), gv(t.c)]
    }

    /// Calls `f` with each triangle whose box shares a point with `query`, until `f`
    /// answers `true`; whether one did.
    pub(crate) fn any_triangle_in(&self, query: &Aabb, mut f: impl FnMut(u32) -> bool) -> bool {
        let q = paabb(query);
        self.0.bvh().intersect_aabb(&q).any(&mut f)
    }
}

/// A shape contact is asked of.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Solid<'a> {
    /// A convex polyhedron.
    Convex(&'a ConvexShape),
    /// A triangle mesh (a convex shape it touches counts as solid).
    Mesh(&'a MeshShape),
}

impl Solid<'_> {
    fn shape(&self) -> &dyn Shape {
        match self {
            Solid::Convex(c) => &c.0,
            Solid::Mesh(m) => &m.0,
        }
    }
}

/// parry has no contact algorithm for a pair of shapes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Unsupported;

/// The signed distance where `a` (posed by `pa`) and `b` (by `pb`) touch, negative
/// when they interpenetrate (minus the penetration depth), or `None` when they are
/// apart.
pub(crate) fn contact(
    pa: &Pose,
    a: Solid<'_>,
    pb: &Pose,
    b: Solid<'_>,
) -> Result<Option<f32>, Unsupported> {
    match parry3d::query::contact(&pa.0, a.shape(), &pb.0, b.shape(), 0.0) {
        Ok(c) => Ok(c.map(|c| c.dist)),
        Err(_) => Err(Unsupported),
    }
}

/// A bounding-volume hierarchy over boxes, for the broad phase.
pub(crate) struct BoxTree(Bvh);

impl BoxTree {
    /// The tree over `boxes`; queries answer their indices.
    pub(crate) fn new(boxes: impl IntoIterator<Item = Aabb>) -> Self {
        let leaves: Vec<PAabb> = boxes.into_iter().map(|b| paabb(&b)).collect();
        Self(Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves))
    }

    /// The indices of the boxes that share a point with `query`.
    pub(crate) fn intersecting(&self, query: &Aabb) -> impl Iterator<Item = usize> + '_ {
        // What `Bvh::intersect_aabb` does, with the query owned by the iterator.
        let query = BvhNode::leaf(paabb(query), 0);
        self.0
            .leaves(move |node: &BvhNode| node.intersects(&query))
            .map(|i| i as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_mesh::StandardPart;

    #[test]
    fn hull_of_a_cube_has_its_eight_corners() {
        let cube = StandardPart::Cube.generate();
        let hull = convex_hull(&cube.positions).expect("hull");
        assert_eq!(hull.vertices.len(), 8);
        assert_eq!(hull.triangles.len(), 12);
        let v = signed_volume(&hull.vertices, &hull.triangles);
        assert!((v - 1.0).abs() < 1e-6, "outward, unit volume: {v}");
        assert!(convex_hull(&cube.positions[..3]).is_none());
        let bad = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::splat(f32::NAN)];
        assert!(convex_hull(&bad).is_none());
    }

    #[test]
    fn weld_joins_seam_copies_in_order_of_first_appearance() {
        let p = [
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(1e-9, 0.0, 0.0),
            Vec3::Y,
            Vec3::X,
        ];
        assert_eq!(weld(&p, 1.0), vec![0, 1, 0, 2, 1]);
    }

    #[test]
    fn table_and_hashed_welds_agree() {
        // Random points on a coarse grid (many repeats), some nudged within a quantum.
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let p: Vec<Vec3> = (0..5000)
            .map(|_| {
                let c = |r: u64| (r % 9) as f32 - 4.0 + ((r >> 20) % 3) as f32 * 1e-9;
                Vec3::new(c(next()), c(next()), c(next()))
            })
            .collect();
        let quantum = 10.0 * WELD_FRACTION;
        assert_eq!(weld(&p, 10.0), weld_hashed(&p, quantum));
        // A point too far for 32-bit keys takes the hash map, with the same numbers.
        let mut far = p.clone();
        far.push(Vec3::new(1e9, 0.0, 0.0));
        far.push(Vec3::new(f32::NAN, 0.0, 0.0));
        assert_eq!(weld(&far, 10.0), weld_hashed(&far, quantum));
        assert_eq!(weld(&[], 1.0), Vec::<u32>::new());
        // Enough points on a fine grid that the table probes past taken slots.
        let fine: Vec<Vec3> = (0..200_000)
            .map(|_| {
                let c = |r: u64| (r % 300) as f32 * 1e-3;
                Vec3::new(c(next()), c(next()), c(next() % 2))
            })
            .collect();
        let welded = weld(&fine, 1.0);
        assert_eq!(welded, weld_hashed(&fine, WELD_FRACTION));
        assert!(welded.iter().max() < Some(&150_000), "repeats were welded");
    }

    #[test]
    fn round_is_f32_round() {
        let mut x = 0x9e37_79b9u32;
        let mut cases: Vec<f32> = (0..200_000)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                f32::from_bits(x)
            })
            .collect();
        for k in -40..40 {
            let h = k as f32 + 0.5;
            cases.extend([h, h.next_up(), h.next_down(), k as f32 * 1e5 + 0.5]);
        }
        cases.extend([
            8_388_607.5,
            8_388_608.0,
            8_388_609.0,
            -8_388_607.5,
            0.49999997,
        ]);
        cases.extend([
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            1e30,
            -1e30,
        ]);
        for c in cases {
            let (ours, std) = (round(c), c.round());
            // Equal, or both NaN; a zero may differ in sign (a key of 0 either way).
            assert!(
                ours == std || (ours.is_nan() && std.is_nan()),
                "{c}: {ours} {std}"
            );
        }
    }

    #[test]
    fn closed_means_every_edge_twice_in_opposite_directions() {
        assert!(is_closed(&StandardPart::Cube.generate()));
        let mut open = StandardPart::Cube.generate();
        open.indices.pop();
        assert!(!is_closed(&open));
        assert!(!is_closed(&Mesh::default()));
    }

    #[test]
    fn box_tree_finds_the_boxes_a_query_touches() {
        let boxes: Vec<Aabb> = (0..10)
            .map(|i| {
                let min = Vec3::new(i as f32 * 2.0, 0.0, 0.0);
                Aabb::from_points([min, min + Vec3::ONE])
            })
            .collect();
        let tree = BoxTree::new(boxes.iter().copied());
        for query in [
            Aabb::from_points([Vec3::new(3.5, 0.5, 0.5), Vec3::new(8.0, 0.6, 0.6)]),
            Aabb::from_points([Vec3::new(1.0, 1.0, 1.0), Vec3::new(2.0, 2.0, 2.0)]),
            Aabb::from_points([Vec3::new(0.0, 5.0, 0.0), Vec3::new(30.0, 6.0, 1.0)]),
        ] {
            let mut hits: Vec<usize> = tree.intersecting(&query).collect();
            hits.sort_unstable();
            let brute: Vec<usize> = (0..boxes.len())
                .filter(|&i| boxes[i].intersects(&query))
                .collect();
            assert_eq!(hits, brute, "{query:?}");
        }
    }

    #[test]
    fn convex_and_mesh_shapes_answer_in_glam_terms() {
        let cube = StandardPart::Cube.generate();
        let hull = convex_hull(&cube.positions).expect("hull");
        let convex = ConvexShape::new(&hull.vertices, &hull.triangles).expect("convex");
        assert_eq!(convex.planes().len(), 6);
        assert!(
            convex
                .planes()
                .iter()
                .all(|&(n, d)| (d - 0.5).abs() < 1e-6 && (n.length() - 1.0).abs() < 1e-6)
        );
        assert_eq!(convex.vertices().count(), 8);
        let mesh = MeshShape::new(&cube.positions, cube.indices.clone(), true).expect("mesh");
        // Inside by 0.25 (the cube spans -0.5..0.5), and outside.
        let d = mesh.depth_inside(Vec3::splat(0.25)).expect("inside");
        assert!((d - 0.25).abs() < 1e-6, "{d}");
        assert_eq!(mesh.depth_inside(Vec3::splat(0.75)), None);
        assert!(
            (mesh.nearest(Vec3::new(0.0, 0.4, 0.0)) - Vec3::new(0.0, 0.5, 0.0)).length() < 1e-5
        );
        let at = |x: f32| Pose::new(Quat::IDENTITY, Vec3::new(x, 0.0, 0.0));
        let depth = |b: Solid<'_>| {
            contact(&at(0.0), Solid::Convex(&convex), &at(0.9), b)
                .expect("supported")
                .expect("touching")
        };
        let sunk = depth(Solid::Convex(&convex));
        assert!((sunk + 0.1).abs() < 1e-4, "{sunk}");
        let sunk = depth(Solid::Mesh(&mesh));
        assert!(sunk < -0.05, "a triangle 0.1 inside: {sunk}");
        let apart = contact(
            &at(0.0),
            Solid::Convex(&convex),
            &at(3.0),
            Solid::Convex(&convex),
        )
        .expect("supported");
        assert!(apart.is_none());
    }
}
