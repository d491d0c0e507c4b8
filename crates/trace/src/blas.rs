//! The bottom level: one compressed wide BVH per distinct mesh, in object space.

use crate::build::Scratch;
use crate::kernel::{self, Kernel, KernelJob};
use crate::triangle::RtTri;
use konstrukt_math::glam::{UVec2, Vec2, Vec3, Vec3A};
use konstrukt_mesh::{Mesh, Paint};
use obvhs::BvhBuildParams;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::Ray;
use rayon::prelude::*;
use std::sync::Arc;

/// What shading needs to know about a point on a mesh, in object space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshSurface {
    /// The vertex normals interpolated by the barycentrics (unit length).
    pub normal: Vec3,
    /// The triangle's unit geometric normal, turned to the side its vertex normals
    /// point to, so that it points out of a closed part whatever the file's winding.
    pub geometric: Vec3,
    /// The interpolated texture coordinate (zero when the mesh has none).
    pub uv: Vec2,
}

/// A mesh with its BVH: an obvhs [`CwBvh`] (PLOC build, 8-wide compressed nodes), the
/// triangles precomputed for intersection and reordered into the BVH's leaf order, so a
/// leaf's triangles lie next to each other in memory and need no index lookup.
#[derive(Clone, Debug)]
pub struct MeshBvh {
    bvh: CwBvh,
    tris: Vec<RtTri>,
    /// Vertex indices of each triangle, in BVH order.
    indices: Vec<[u32; 3]>,
    mesh: Arc<Mesh>,
    /// Whether some face has a colour of its own that lets light through.
    translucent_faces: bool,
}

/// The build settings used for every mesh: obvhs's "very fast" preset (PLOC with the
/// shortest search radius, 1% reinsertion, leaves of up to 3 triangles). With the
/// "fast" and "medium" presets obvhs built in 2–3× Embree's MEDIUM time and traced within
/// the run-to-run noise of this one with the AVX2 kernel's nearest-first traversal;
/// with our PLOC, our conversion and the parts of `build.rs` this one builds in less
/// than Embree's time (docs/PERFORMANCE.md has the measurements).
pub const BUILD_PARAMS: BvhBuildParams = BvhBuildParams::very_fast_build();

/// The fewest triangles a rayon task of the build's per-triangle passes takes.
const PAR_MIN: usize = 16_384;

/// The precomputed triangle with the corners of `indices` in `mesh`.
#[inline(always)]
fn triangle_of(mesh: &Mesh, &[a, b, c]: &[u32; 3]) -> RtTri {
    let p = |i: u32| mesh.positions[i as usize];
    RtTri::new(p(a), p(b), p(c))
}

/// The message of the assertion on the mesh a BVH is built over.
const INCONSISTENT: &str = "mesh indices and attributes must agree";

/// From this many triangles the mesh's check runs beside the boxes' pass; below, a
/// task handed to the other core cost more than the check (spheres:1, 7,080
/// triangles, built 1.18x slower on two threads with it beside).
const PAR_CHECK: usize = 1 << 16;

/// The CWBVH of a mesh with triangles (at least one) built in `scratch`'s buffers:
/// in parts (`build.rs`), without the octant ordering of children. Asserts that the
/// mesh is consistent; on a large mesh the check runs beside the boxes' pass (alone,
/// a serial pass over every index and vertex, about a fiftieth of a build, with the
/// other core idle), and the boxes read the corners through `get`, so that an index
/// out of range reaches the assertion.
fn cwbvh_in(mesh: &Mesh, params: &BvhBuildParams, leaf: u32, scratch: &mut Scratch) -> CwBvh {
    let corner = |i: u32| {
        mesh.positions
            .get(i as usize)
            .copied()
            .unwrap_or(Vec3::ZERO)
    };
    let boxes = |out: &mut Vec<_>| {
        mesh.indices
            .par_iter()
            .with_min_len(PAR_MIN)
            .map(|&[a, b, c]| RtTri::new(corner(a), corner(b), corner(c)).aabb())
            .collect_into_vec(out)
    };
    let consistent = if mesh.indices.len() >= PAR_CHECK {
        rayon::join(|| mesh.is_consistent(), || boxes(&mut scratch.boxes)).0
    } else {
        let consistent = mesh.is_consistent();
        if consistent {
            boxes(&mut scratch.boxes);
        }
        consistent
    };
    assert!(consistent, "{INCONSISTENT}");
    scratch.build_cwbvh(params, leaf)
}

impl MeshBvh {
    /// Builds the BVH of `mesh` (in parallel on the current rayon pool).
    pub fn build(mesh: Arc<Mesh>) -> Self {
        Self::build_with(mesh, BUILD_PARAMS)
    }

    /// Builds with explicit obvhs settings (for benchmarks of the presets).
    pub fn build_with(mesh: Arc<Mesh>, params: BvhBuildParams) -> Self {
        let translucent_faces = mesh
            .face_colors
            .iter()
            .any(|p| matches!(p, Paint::Fixed(c) if c.alpha < 1.0));
        if mesh.indices.is_empty() {
            assert!(mesh.is_consistent(), "{INCONSISTENT}");
            return Self {
                bvh: CwBvh::default(),
                tris: Vec::new(),
                indices: Vec::new(),
                mesh,
                translucent_faces,
            };
        }
        let mut params = params;
        // Spatial splits would put a triangle in several leaves; shadow rays through
        // glass count every crossing, so each triangle must appear once.
        params.pre_split = false;
        let leaf = params.max_prims_per_leaf.clamp(1, 3);
        let tri = |t: &[u32; 3]| triangle_of(&mesh, t);
        let bvh = if kernel::orders_children_per_ray() {
            // The AVX2 kernel orders children by distance per ray, so the conversion's
            // ordering pass for octant traversal (a third of its time) is skipped, and
            // large meshes are built in parts in parallel (see `build.rs`), in buffers
            // kept from the last build.
            let mut scratch = Scratch::take();
            let bvh = cwbvh_in(&mesh, &params, leaf, &mut scratch);
            scratch.give_back();
            bvh
        } else {
            assert!(mesh.is_consistent(), "{INCONSISTENT}");
            // obvhs's `build_cwbvh`, children ordered for the baseline kernel's octant
            // traversal.
            let input: Vec<RtTri> = mesh.indices.iter().map(tri).collect();
            let mut bvh2 = obvhs::ploc::PlocBuilder::with_capacity(input.len()).build(
                params.ploc_search_distance,
                &input,
                (0..input.len() as u32).collect(),
                params.sort_precision,
                params.search_depth_threshold,
            );
            obvhs::bvh2::reinsertion::ReinsertionOptimizer::default().run(
                &mut bvh2,
                params.reinsertion_batch_ratio,
                None,
            );
            obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh(&bvh2, leaf, true, false)
        };
        // The triangles in BVH order, computed again from the corners (the same bits
        // as the boxes' triangles), and their vertex indices, in one pass; below a
        // task's worth in a plain loop, without rayon's collecting.
        let gather = |&i: &u32| {
            let corners = mesh.indices[i as usize];
            (tri(&corners), corners)
        };
        let (tris, indices): (Vec<RtTri>, Vec<[u32; 3]>) = if bvh.primitive_indices.len() < PAR_MIN
        {
            bvh.primitive_indices.iter().map(gather).unzip()
        } else {
            bvh.primitive_indices
                .par_iter()
                .with_min_len(PAR_MIN)
                .map(gather)
                .unzip()
        };
        // obvhs's own checks (bounds, every node and primitive reached, depth < 32),
        // as its builder runs them in debug builds.
        #[cfg(debug_assertions)]
        {
            let input: Vec<RtTri> = mesh.indices.iter().map(tri).collect();
            bvh.validate(&input, false);
        }
        Self {
            bvh,
            tris,
            indices,
            mesh,
            translucent_faces,
        }
    }

    /// Whether some triangle is painted [`Paint::Fixed`] with an alpha below 1.
    pub fn has_translucent_faces(&self) -> bool {
        self.translucent_faces
    }

    /// The mesh this BVH was built over.
    pub fn mesh(&self) -> &Arc<Mesh> {
        &self.mesh
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// The index in [`Mesh::indices`] of the triangle in BVH slot `slot`.
    pub fn original_index(&self, slot: u32) -> usize {
        self.bvh.primitive_indices[slot as usize] as usize
    }

    /// The vertex indices of the triangle in BVH slot `slot`.
    #[inline]
    pub fn vertex_indices(&self, slot: u32) -> [u32; 3] {
        self.indices[slot as usize]
    }

    /// The precomputed triangle in BVH slot `slot`.
    #[inline]
    pub fn triangle(&self, slot: u32) -> &RtTri {
        &self.tris[slot as usize]
    }

    /// The nearest hit along `ray` within `[ray.tmin, ray.tmax]`: its distance and BVH
    /// slot, or `None`.
    #[inline]
    pub fn closest(&self, ray: &Ray) -> Option<(f32, u32)> {
        struct Closest<'a>(&'a MeshBvh, &'a Ray);
        impl KernelJob for Closest<'_> {
            type Output = Option<(f32, u32)>;
            #[inline(always)]
            fn run<K: Kernel>(self, kernel: K) -> Self::Output {
                self.0.closest_with(kernel, self.1)
            }
        }
        kernel::dispatch(Closest(self, ray))
    }

    /// Whether anything lies along `ray` within `[ray.tmin, ray.tmax]`; stops at the
    /// first hit found.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        struct Occluded<'a>(&'a MeshBvh, &'a Ray);
        impl KernelJob for Occluded<'_> {
            type Output = bool;
            #[inline(always)]
            fn run<K: Kernel>(self, kernel: K) -> bool {
                self.0.occluded_with(kernel, self.1)
            }
        }
        kernel::dispatch(Occluded(self, ray))
    }

    /// [`Self::closest`] with `kernel`, inlined into its caller.
    #[inline(always)]
    pub(crate) fn closest_with<K: Kernel>(&self, kernel: K, ray: &Ray) -> Option<(f32, u32)> {
        if self.tris.is_empty() {
            return None;
        }
        kernel.closest(&self.bvh, &self.tris, ray)
    }

    /// [`Self::occluded`] with `kernel`, inlined into its caller.
    #[inline(always)]
    pub(crate) fn occluded_with<K: Kernel>(&self, kernel: K, ray: &Ray) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        kernel.occluded(&self.bvh, &self.tris, ray)
    }

    /// [`Self::closest_with`] for the rays `rays[i]` whose bit `i` is set in `active`,
    /// traced together where the kernel can: exactly the single-ray answers (a ray
    /// that met a tie, which packets may resolve otherwise, is traced again alone).
    #[inline(always)]
    pub(crate) fn closest8_with<K: Kernel>(
        &self,
        kernel: K,
        rays: &[Ray; 8],
        active: u8,
    ) -> [Option<(f32, u32)>; 8] {
        let (mut hits, ties) = self.closest8_ties_with(kernel, rays, active);
        for (i, hit) in hits.iter_mut().enumerate() {
            if ties >> i & 1 == 1 {
                *hit = self.closest_with(kernel, &rays[i]);
            }
        }
        hits
    }

    /// [`Kernel::closest8`]: the packet's hits, and the rays that met a tie (two
    /// triangles at the same distance, or one at exactly `tmax`), whose hit may not be
    /// the single-ray one.
    #[inline(always)]
    pub(crate) fn closest8_ties_with<K: Kernel>(
        &self,
        kernel: K,
        rays: &[Ray; 8],
        active: u8,
    ) -> ([Option<(f32, u32)>; 8], u8) {
        if self.tris.is_empty() || active == 0 {
            return ([None; 8], 0);
        }
        kernel.closest8(&self.bvh, &self.tris, rays, active)
    }

    /// [`Self::occluded_with`] for the rays `rays[i]` whose bit `i` is set in `active`:
    /// bit `i` of the answer is set where `rays[i]` is blocked.
    #[inline(always)]
    pub(crate) fn occluded8_with<K: Kernel>(&self, kernel: K, rays: &[Ray; 8], active: u8) -> u8 {
        if self.tris.is_empty() || active == 0 {
            return 0;
        }
        kernel.occluded8(&self.bvh, &self.tris, rays, active)
    }

    /// Calls `f(t, slot)` for every triangle along `ray` within its range, in no
    /// particular order, until `f` returns `false`.
    pub fn for_each_hit(&self, ray: &Ray, mut f: impl FnMut(f32, u32) -> bool) {
        if self.tris.is_empty() {
            return;
        }
        let mut state = self.bvh.new_traversal(ray.direction);
        let mut node;
        'search: {
            obvhs::traverse!(
                self.bvh,
                node,
                state,
                node.intersect_ray(ray, state.oct_inv4),
                {
                    let t = self.tris[state.primitive_id as usize].intersect(ray);
                    if t < f32::INFINITY && !f(t, state.primitive_id) {
                        break 'search;
                    }
                }
            );
        }
    }

    /// A hash of the BVH's nodes (their floats as bits), its primitive order and its
    /// box: equal for two builds that made the same tree, so a change to the build can
    /// be checked to keep it (the `build` example prints it).
    pub fn layout_digest(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::hash::DefaultHasher::new();
        for n in &self.bvh.nodes {
            n.p.to_array().map(f32::to_bits).hash(&mut h);
            (n.e, n.imask, n.child_base_idx, n.primitive_base_idx).hash(&mut h);
            (n.child_meta, n.child_min_x, n.child_max_x).hash(&mut h);
            (n.child_min_y, n.child_max_y, n.child_min_z, n.child_max_z).hash(&mut h);
        }
        self.bvh.primitive_indices.hash(&mut h);
        let b = self.bounds();
        [b.min, b.max]
            .map(|v| v.to_array().map(f32::to_bits))
            .hash(&mut h);
        h.finish()
    }

    /// The BVH's nodes (for tests of the node kernels).
    #[cfg(test)]
    pub(crate) fn nodes(&self) -> &[obvhs::cwbvh::node::CwBvhNode] {
        &self.bvh.nodes
    }

    /// The surface at barycentrics `uv` of the triangle in slot `slot`.
    #[inline]
    pub fn surface(&self, slot: u32, uv: Vec2) -> MeshSurface {
        let [a, b, c] = self.indices[slot as usize];
        let (a, b, c) = (a as usize, b as usize, c as usize);
        let w = 1.0 - uv.x - uv.y;
        let m = &*self.mesh;
        let (na, nb, nc) = (m.normals[a], m.normals[b], m.normals[c]);
        let normal = na * w + nb * uv.x + nc * uv.y;
        let geometric = Vec3::from(self.tris[slot as usize].unit_normal());
        let geometric = if geometric.dot(na + nb + nc) < 0.0 {
            -geometric
        } else {
            geometric
        };
        let normal = normal.try_normalize().unwrap_or(geometric);
        let uv = if m.has_uvs() {
            m.uvs[a] * w + m.uvs[b] * uv.x + m.uvs[c] * uv.y
        } else {
            Vec2::ZERO
        };
        MeshSurface {
            normal,
            geometric,
            uv,
        }
    }

    /// The geometric normal of slot `slot` (not unit length), turned to the side its
    /// vertex normals point to, as [`MeshSurface::geometric`].
    #[inline]
    pub fn outward_normal(&self, slot: u32) -> Vec3A {
        let [a, b, c] = self.indices[slot as usize];
        let n = &self.mesh.normals;
        let sum = Vec3A::from(n[a as usize] + n[b as usize] + n[c as usize]);
        let g = -self.tris[slot as usize].ng;
        if g.dot(sum) < 0.0 { -g } else { g }
    }

    /// The box around the mesh in object space.
    pub fn bounds(&self) -> obvhs::aabb::Aabb {
        if self.tris.is_empty() {
            obvhs::aabb::Aabb::INVALID
        } else {
            self.bvh.total_aabb
        }
    }

    /// The interpolated position at barycentrics `uv` of slot `slot`.
    #[inline]
    pub fn position(&self, slot: u32, uv: Vec2) -> Vec3A {
        let t = &self.tris[slot as usize];
        t.v0 - t.e1 * uv.x + t.e2 * uv.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_mesh::StandardPart;

    fn ray(o: Vec3, d: Vec3) -> Ray {
        Ray::new(o.into(), d.into(), 0.0, f32::INFINITY)
    }

    /// An index out of range, or a vertex that is not finite, is caught by the
    /// assertion (the boxes' pass beside it does not stop on the index first).
    #[test]
    #[should_panic(expected = "mesh indices and attributes must agree")]
    fn an_index_out_of_range_is_refused() {
        let mut mesh = StandardPart::Sphere.generate();
        let n = mesh.positions.len() as u32;
        mesh.indices[7] = [0, n + 5, 1];
        let _ = MeshBvh::build(Arc::new(mesh));
    }

    /// The same on a mesh large enough for the check to run beside the boxes.
    #[test]
    #[should_panic(expected = "mesh indices and attributes must agree")]
    fn an_index_out_of_range_of_a_large_mesh_is_refused() {
        let part = StandardPart::Sphere.generate();
        let mut mesh = part.clone();
        while mesh.indices.len() < PAR_CHECK {
            let base = mesh.positions.len() as u32;
            let shift = Vec3::X * base as f32;
            mesh.positions
                .extend(part.positions.iter().map(|p| *p + shift));
            mesh.normals.extend_from_slice(&part.normals);
            mesh.uvs.extend_from_slice(&part.uvs);
            mesh.indices
                .extend(part.indices.iter().map(|t| t.map(|i| i + base)));
        }
        mesh.face_colors.clear();
        mesh.edges.clear();
        mesh.conditional_edges.clear();
        mesh.studs.clear();
        assert!(mesh.is_consistent(), "the copies make a consistent mesh");
        let n = mesh.positions.len() as u32;
        mesh.indices[PAR_CHECK / 2] = [0, 1, n];
        let _ = MeshBvh::build(Arc::new(mesh));
    }

    #[test]
    #[should_panic(expected = "mesh indices and attributes must agree")]
    fn a_vertex_at_infinity_is_refused() {
        let mut mesh = StandardPart::Sphere.generate();
        mesh.positions[3].x = f32::INFINITY;
        let _ = MeshBvh::build(Arc::new(mesh));
    }

    #[test]
    fn cube_hits_from_outside_and_inside() {
        let bvh = MeshBvh::build(Arc::new(StandardPart::Cube.generate()));
        assert_eq!(bvh.triangle_count(), 12);
        let (t, slot) = bvh
            .closest(&ray(Vec3::new(0.1, 0.2, 3.0), Vec3::NEG_Z))
            .expect("hits the front face");
        assert!((t - 2.5).abs() < 1e-6);
        let uv = bvh
            .triangle(slot)
            .barycentrics(&ray(Vec3::new(0.1, 0.2, 3.0), Vec3::NEG_Z));
        let s = bvh.surface(slot, uv);
        assert!((s.normal - Vec3::Z).length() < 1e-6);
        assert!((s.geometric - Vec3::Z).length() < 1e-6);
        let p = bvh.position(slot, uv);
        assert!((Vec3::from(p) - Vec3::new(0.1, 0.2, 0.5)).length() < 1e-6);
        // From inside (off the faces' diagonals, where a ray may slip between the
        // two triangles, as Embree's default test also lets it).
        let inside = Vec3::new(0.1, 0.2, 0.05);
        let (t, _) = bvh.closest(&ray(inside, Vec3::X)).expect("exits");
        assert!((t - 0.4).abs() < 1e-6);
        assert!(bvh.occluded(&ray(inside, Vec3::Y)));
        let mut away = ray(Vec3::new(0.0, 2.0, 0.0), Vec3::Y);
        assert!(!bvh.occluded(&away));
        away.direction = Vec3A::NEG_Y;
        away.tmax = 1.0;
        assert!(!bvh.occluded(&away), "the cube's top is 1.5 away");
        let mut n = 0;
        bvh.for_each_hit(&ray(Vec3::new(0.1, 0.2, 3.0), Vec3::NEG_Z), |_, _| {
            n += 1;
            true
        });
        assert_eq!(n, 2, "front and back face");
    }

    /// The same BVH on one thread and on three: the parts of a large mesh do not
    /// depend on the pool.
    /// `n` UV spheres of 60×60 segments, sphere `i` moved by `offset(i)`.
    fn spheres(n: usize, offset: impl Fn(usize) -> Vec3) -> Mesh {
        let one = konstrukt_mesh::uv_sphere(1.0, 60, 60);
        let mut mesh = Mesh::default();
        for i in 0..n {
            let offset = offset(i);
            let base = mesh.positions.len() as u32;
            mesh.positions
                .extend(one.positions.iter().map(|p| *p + offset));
            mesh.normals.extend_from_slice(&one.normals);
            mesh.indices
                .extend(one.indices.iter().map(|t| t.map(|k| k + base)));
        }
        mesh
    }

    #[test]
    fn build_does_not_depend_on_the_threads() {
        let mesh = spheres(10, |i| Vec3::new((i % 4) as f32, 0.0, (i / 4) as f32) * 2.5);
        assert!(mesh.triangle_count() > 4 * crate::build::MIN_PART);
        let mesh = Arc::new(mesh);
        let on = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a pool");
            pool.install(|| MeshBvh::build(mesh.clone()))
        };
        let (a, b) = (on(1), on(3));
        assert!(a.nodes() == b.nodes(), "the nodes differ");
        assert_eq!(a.bvh.primitive_indices, b.bvh.primitive_indices);
    }

    /// Buffers kept from builds of other meshes, larger and smaller, give the tree
    /// that fresh ones give.
    #[test]
    fn kept_buffers_give_the_tree_of_fresh_ones() {
        let params = BUILD_PARAMS;
        let grid = spheres(6, |i| Vec3::new(i as f32 * 2.5, 0.0, 0.0));
        assert!(
            grid.triangle_count() > 2 * crate::build::MIN_PART,
            "two parts at least"
        );
        let meshes = [
            grid,
            StandardPart::Cone.generate(),
            konstrukt_mesh::uv_sphere(1.0, 60, 60),
        ];
        let digest = |b: &CwBvh| {
            let bvh = MeshBvh {
                bvh: b.clone(),
                // One triangle, so that the digest takes in the box.
                tris: vec![RtTri::default()],
                indices: Vec::new(),
                mesh: Arc::new(Mesh::default()),
                translucent_faces: false,
            };
            bvh.layout_digest()
        };
        let fresh: Vec<u64> = meshes
            .iter()
            .map(|m| digest(&cwbvh_in(m, &params, 3, &mut Scratch::default())))
            .collect();
        let mut kept = Scratch::default();
        for round in 0..2 {
            for (m, want) in meshes.iter().zip(&fresh).rev() {
                let got = digest(&cwbvh_in(m, &params, 3, &mut kept));
                assert_eq!(
                    got,
                    *want,
                    "round {round}, {} triangles",
                    m.triangle_count()
                );
            }
        }
    }

    #[test]
    fn empty_mesh_never_hits() {
        let bvh = MeshBvh::build(Arc::new(Mesh::default()));
        assert!(bvh.closest(&ray(Vec3::ZERO, Vec3::X)).is_none());
        assert!(!bvh.occluded(&ray(Vec3::ZERO, Vec3::X)));
    }

    #[test]
    fn one_triangle() {
        let mesh = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            normals: vec![Vec3::Z; 3],
            indices: vec![[0, 1, 2]],
            ..Default::default()
        };
        let bvh = MeshBvh::build(Arc::new(mesh));
        let hit = bvh.closest(&ray(Vec3::new(0.25, 0.25, 1.0), Vec3::NEG_Z));
        assert_eq!(hit, Some((1.0, 0)));
        assert_eq!(bvh.original_index(0), 0);
    }
}
