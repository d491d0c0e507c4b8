//! The two-level acceleration structure: bottom-level BVHs per distinct mesh, cached
//! across edits, under a top-level BVH over the parts' world-space boxes.

use crate::blas::MeshBvh;
use crate::kernel::{Kernel, widen};
use crate::shade::offset_scale;
use konstrukt_math::glam::{Affine3A, Mat3A, UVec2, Vec2, Vec3, Vec3A};
use konstrukt_math::{Camera, Color, ray_sphere};
use konstrukt_mesh::{Mesh, Paint, Texture};
use konstrukt_scene::{Light, Material, PartId, RenderScene};
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::Ray;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

/// How the scene's geometry is intersected.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GeometrySettings {
    /// Intersect standard spheres (radius 0.5 about the origin in object space) as exact
    /// spheres instead of their 7080 triangles: smooth silhouettes
    /// and reflections, and faster. Off by default, so the render view shows the same
    /// facets as the design view.
    pub analytic_spheres: bool,
}

/// What a part's rays are tested against.
#[derive(Clone, Debug)]
enum Shape {
    Mesh(Arc<MeshBvh>),
    /// The sphere of radius 0.5 about the object-space origin.
    Sphere,
}

/// One part, ready for tracing.
#[derive(Clone, Debug)]
pub(crate) struct InstanceAccel {
    to_object: Affine3A,
    to_world: Affine3A,
    normal_to_world: Mat3A,
    shape: Shape,
    pub(crate) material: Material,
    pub(crate) texture: Option<Arc<Texture>>,
    /// The colour of faces painted [`Paint::InheritEdge`].
    edge_color: Color,
    /// Whether light can pass any of its faces: a transparent material, or faces
    /// with a colour of their own that is not opaque.
    transmits: bool,
    pub(crate) part: PartId,
}

/// The nearest surface along a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray, in units of its direction's length.
    pub t: f32,
    /// Index of the part among the traced instances (see [`SceneAccel::part_of`]).
    pub instance: u32,
    /// The triangle's BVH slot, or `u32::MAX` on an analytic sphere.
    pub slot: u32,
}

/// What a face of a part is painted with (see [`SceneAccel::face`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Face {
    /// Its colour (before any texture).
    pub color: Color,
    /// Its transparency `k_t`, `0..=1`.
    pub transparency: f32,
}

/// A hit point with everything shading needs, in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// The point.
    pub position: Vec3A,
    /// The unit shading normal (interpolated vertex normals), pointing out of the part.
    pub normal: Vec3A,
    /// The unit geometric normal, pointing out of the part.
    pub geometric: Vec3A,
    /// Texture coordinate.
    pub uv: Vec2,
}

/// Counts of the BVH builds a [`BvhCache`] has done, for tests and the status bar.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BuildCounts {
    /// Bottom-level (per-mesh) builds.
    pub meshes: usize,
    /// Top-level builds.
    pub top: usize,
}

#[derive(Debug)]
struct CachedMesh {
    /// Held so that the pointer used as the key cannot be reused by another mesh.
    _mesh: Arc<Mesh>,
    bvh: Arc<MeshBvh>,
    is_sphere: bool,
}

/// The bottom-level BVHs of the meshes seen so far, keyed by the mesh's `Arc` pointer
/// (a [`RenderScene`] shares one `Arc` among all copies of a mesh). Keep one cache for
/// the life of an editor window: after an edit, [`Self::build`] builds BVHs only for
/// meshes it has not seen, and always rebuilds the (cheap) top level.
#[derive(Debug, Default)]
pub struct BvhCache {
    meshes: HashMap<usize, CachedMesh>,
    counts: BuildCounts,
}

impl BvhCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// How many builds this cache has done.
    pub fn build_counts(&self) -> BuildCounts {
        self.counts
    }

    /// The acceleration structure of `scene`: cached BLAS where the mesh was seen
    /// before (new meshes are built in parallel), and a new top level. Meshes the scene
    /// no longer uses are dropped from the cache.
    pub fn build(&mut self, scene: &RenderScene, settings: &GeometrySettings) -> SceneAccel {
        use rayon::prelude::*;
        let key = |m: &Arc<Mesh>| Arc::as_ptr(m) as usize;
        let used: Vec<usize> = scene.meshes.iter().map(key).collect();
        self.meshes.retain(|k, _| used.contains(k));
        let missing: Vec<&Arc<Mesh>> = scene
            .meshes
            .iter()
            .filter(|m| !self.meshes.contains_key(&key(m)))
            .collect();
        let built: Vec<(usize, CachedMesh)> = missing
            .par_iter()
            .map(|m| {
                let entry = CachedMesh {
                    _mesh: Arc::clone(m),
                    bvh: Arc::new(MeshBvh::build(Arc::clone(m))),
                    // Painted faces would be lost on an exact sphere.
                    is_sphere: is_standard_sphere(m) && !m.has_face_colors(),
                };
                (key(m), entry)
            })
            .collect();
        self.counts.meshes += built.len();
        self.meshes.extend(built);

        let shapes: Vec<(Arc<MeshBvh>, bool)> = scene
            .meshes
            .iter()
            .map(|m| {
                let c = &self.meshes[&key(m)];
                (Arc::clone(&c.bvh), c.is_sphere)
            })
            .collect();
        self.counts.top += 1;
        SceneAccel::from_parts(scene, &shapes, settings)
    }
}

/// Whether `mesh` is the kit's standard sphere (radius 0.5 about the origin): every
/// vertex on that sphere and the box exactly around it. A user's OBJ of such a sphere
/// counts too, which is what the setting means.
pub fn is_standard_sphere(mesh: &Mesh) -> bool {
    let b = mesh.bounds();
    mesh.triangle_count() >= 8
        && (b.min + Vec3::splat(0.5)).abs().max_element() < 1e-3
        && (b.max - Vec3::splat(0.5)).abs().max_element() < 1e-3
        && mesh
            .positions
            .iter()
            .all(|p| (p.length() - 0.5).abs() < 1e-4)
}

/// Everything a render reads: the parts under a two-level BVH, the lights, the ambient
/// level and the camera. Immutable and `Sync`, so all render threads share one.
#[derive(Clone, Debug)]
pub struct SceneAccel {
    tlas: CwBvh,
    /// The traced parts, in the top level's leaf order.
    pub(crate) instances: Vec<InstanceAccel>,
    pub(crate) lights: Vec<Light>,
    pub(crate) ambient: f32,
    pub(crate) camera: Camera,
    /// Whether any part lets light through (shadow rays then count crossings).
    any_transparent: bool,
}

impl SceneAccel {
    /// Builds everything from scratch (a throw-away [`BvhCache`]).
    pub fn new(scene: &RenderScene, settings: &GeometrySettings) -> Self {
        BvhCache::new().build(scene, settings)
    }

    fn from_parts(
        scene: &RenderScene,
        shapes: &[(Arc<MeshBvh>, bool)],
        settings: &GeometrySettings,
    ) -> Self {
        let mut instances = Vec::with_capacity(scene.instances.len());
        let mut boxes = Vec::with_capacity(scene.instances.len());
        for inst in &scene.instances {
            let (bvh, is_sphere) = &shapes[inst.mesh];
            assert!(
                inst.transform.is_valid(),
                "part {} has an invalid transform",
                inst.part
            );
            let local = bvh.bounds();
            if !local.valid() {
                continue; // a mesh without triangles is invisible
            }
            let t = &inst.transform;
            let to_world = match t.linear {
                // A whole linear part (a sheared or mirrored LDraw placement).
                Some(l) => Affine3A::from_mat3_translation(l, t.translation),
                None => {
                    Affine3A::from_scale_rotation_translation(t.scale, t.rotation, t.translation)
                }
            };
            let shape = if settings.analytic_spheres && *is_sphere {
                Shape::Sphere
            } else {
                Shape::Mesh(Arc::clone(bvh))
            };
            let transmits = inst.material.transparency > 0.0
                || matches!(&shape, Shape::Mesh(b) if b.has_translucent_faces());
            boxes.push(transformed_box(&local, &to_world));
            instances.push(InstanceAccel {
                to_object: to_world.inverse(),
                to_world,
                normal_to_world: Mat3A::from(inst.transform.normal_matrix()),
                shape,
                material: inst.material.clone(),
                texture: inst.texture.map(|t| Arc::clone(&scene.textures[t])),
                edge_color: inst.edge_color,
                transmits,
                part: inst.part,
            });
        }
        let tlas = if boxes.is_empty() {
            CwBvh::default()
        } else {
            let params = BvhBuildParams {
                max_prims_per_leaf: 1,
                ..BvhBuildParams::medium_build()
            };
            obvhs::cwbvh::builder::build_cwbvh(&boxes, params, &mut Duration::default())
        };
        // Put the parts in leaf order, so a leaf's slot indexes them directly.
        let instances: Vec<InstanceAccel> = tlas
            .primitive_indices
            .iter()
            .map(|&i| instances[i as usize].clone())
            .collect();
        let any_transparent = instances.iter().any(|i| i.transmits);
        Self {
            tlas,
            instances,
            lights: scene.lights.clone(),
            ambient: scene.ambient,
            camera: scene.camera,
            any_transparent,
        }
    }

    /// The camera the scene was snapshot with.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Number of traced parts (parts whose mesh has triangles).
    pub fn instance_count(&self) -> usize {
        self.instances.len()
    }

    /// The part id of a hit's instance (for picking).
    pub fn part_of(&self, hit: &Hit) -> PartId {
        self.instances[hit.instance as usize].part
    }

    /// The nearest surface along `origin + t·dir` for `t` in `(0, tmax]`.
    ///
    /// Where a ray leaves a part that lets light through (a glass block) at the same
    /// point, to within [`crate::offset_scale`], where it meets another part's face (the
    /// plate the block stands on), the other part's face is the hit: the ray goes from
    /// the glass into that part, not into air. Without this rule the two coinciding
    /// faces would win by rounding, pixel by pixel, and the block would show speckles
    /// of the plate's top and of its inside.
    #[inline]
    pub fn closest(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> Option<Hit> {
        if self.instances.is_empty() {
            return None;
        }
        let mut ray = Ray::new(origin, dir, 0.0, tmax);
        let mut best: Option<Hit> = None;
        // Whether `best` leaves a transmitting part, and the distance within which
        // another part's face then takes its place.
        let mut best_exit: Option<f32> = None;
        let mut state = self.tlas.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(
            self.tlas,
            node,
            state,
            node.intersect_ray(&ray, state.oct_inv4),
            {
                let i = state.primitive_id;
                let inst = &self.instances[i as usize];
                if let Some((t, slot)) = inst.closest(&ray) {
                    let exit = inst.transmits && inst.leaves(&ray, t, slot);
                    let wins = match (best, best_exit) {
                        (None, _) => true,
                        // Another face where the ray leaves glass (`ray.tmax` reaches
                        // that far past it): the ray enters that part.
                        (Some(_), Some(_)) if !exit => true,
                        (Some(b), None) if exit => t < b.t - offset_scale(origin + dir * b.t),
                        (Some(b), _) => t < b.t,
                    };
                    if wins {
                        best = Some(Hit {
                            t,
                            instance: i,
                            slot,
                        });
                        best_exit = exit.then(|| offset_scale(origin + dir * t));
                        ray.tmax = t + best_exit.unwrap_or(0.0);
                    }
                }
            }
        );
        best
    }

    /// Whether [`Self::closest8_with`] and [`Self::occluded8_with`] give the answers of
    /// [`Self::closest`] and [`Self::transmittance`]: where no part lets light through,
    /// the closest hit is the least `(t, instance, slot)` and a shadow ray is blocked or
    /// not, whatever order the parts are met in. (Through glass, the exit rule of
    /// [`Self::closest`] and the product of crossings depend on that order, so glass
    /// scenes are traced one ray at a time.)
    pub(crate) fn packets_agree(&self) -> bool {
        !self.any_transparent
    }

    /// [`Self::closest`] for the rays `rays[i]` (world space, `tmin` 0) whose bit `i` is
    /// set in `active`, traced together through both levels; `None` for the others.
    /// Where [`Self::packets_agree`], exactly the hits of one ray at a time: the nearest,
    /// and where two faces tie (the first met wins, and packets meet them in another
    /// order) the ray is traced again alone.
    #[inline(always)]
    pub(crate) fn closest8_with<K: Kernel>(
        &self,
        kernel: K,
        rays: &[Ray; 8],
        active: u8,
    ) -> [Option<Hit>; 8] {
        debug_assert!(self.packets_agree());
        let mut best: [Option<Hit>; 8] = [None; 8];
        if self.instances.is_empty() {
            return best;
        }
        let mut ties = 0u8;
        let mut tmax = rays.map(|r| r.tmax);
        kernel.walk8(&self.tlas, rays, active, &mut tmax, |i, lanes, tmax| {
            let inst = &self.instances[i as usize];
            // The rule of `closest` where no part transmits: strictly nearer. The walk
            // goes on a margin past the nearest hit (`widen`), so that a hit as near in
            // another part is met even where its box's entry rounds past it; a hit that
            // near is a possible tie, whose winner depends on the order.
            let mut wins = |lane: usize, t: f32, slot: u32, tmax: &mut [f32; 8]| {
                if let Some(b) = best[lane]
                    && t <= widen(b.t)
                    && b.t <= widen(t)
                {
                    ties |= 1 << lane;
                }
                if best[lane].is_none_or(|b| t < b.t) {
                    best[lane] = Some(Hit {
                        t,
                        instance: i,
                        slot,
                    });
                    tmax[lane] = widen(t);
                }
            };
            match &inst.shape {
                Shape::Mesh(bvh) => {
                    let obj = inst.object_rays(rays, lanes, tmax);
                    let (hits, tied) = bvh.closest8_ties_with(kernel, &obj, lanes);
                    for (lane, hit) in hits.iter().enumerate() {
                        if let Some((t, slot)) = *hit {
                            wins(lane, t, slot, tmax);
                        }
                    }
                    // Ties within this part (and hits near the limit, which are near
                    // the best of another part: `wins` sees those too).
                    ties |= tied;
                }
                Shape::Sphere => {
                    for lane in lanes_of(lanes) {
                        let mut r = rays[lane];
                        r.tmax = tmax[lane];
                        if let Some((t, slot)) = inst.closest(&r) {
                            wins(lane, t, slot, tmax);
                        }
                    }
                }
            }
            0
        });
        for lane in lanes_of(ties & active) {
            let r = &rays[lane];
            best[lane] = self.closest(r.origin, r.direction, r.tmax);
        }
        best
    }

    /// Bit `i` set where the shadow ray `rays[i]` (bit `i` of `active`; world space,
    /// unit direction, `tmin` 0, `tmax` the distance to the light) is blocked: where
    /// [`Self::packets_agree`], exactly where [`Self::transmittance`] gives 0 for it.
    #[inline(always)]
    pub(crate) fn occluded8_with<K: Kernel>(&self, kernel: K, rays: &[Ray; 8], active: u8) -> u8 {
        debug_assert!(self.packets_agree());
        if self.instances.is_empty() {
            return 0;
        }
        let mut blocked = 0u8;
        let mut tmax = rays.map(|r| r.tmax);
        kernel.walk8(&self.tlas, rays, active, &mut tmax, |i, lanes, tmax| {
            let inst = &self.instances[i as usize];
            let found = match &inst.shape {
                Shape::Mesh(bvh) => {
                    let obj = inst.object_rays(rays, lanes, tmax);
                    bvh.occluded8_with(kernel, &obj, lanes)
                }
                Shape::Sphere => {
                    let mut m = 0;
                    for lane in lanes_of(lanes) {
                        if inst.occluded(&rays[lane]) {
                            m |= 1 << lane;
                        }
                    }
                    m
                }
            };
            blocked |= found;
            found
        });
        blocked
    }

    /// How much light gets from `origin` to `origin + dist·dir` (unit `dir`): 1 when
    /// nothing is in the way, 0 behind an opaque face, and the product of `k_t` (see
    /// [`SceneAccel::face`]) over every surface crossed where all are transparent (so a glass ball's
    /// shadow is lighter than a wooden one's; refraction of shadow rays is not
    /// followed, as in Whitted's model).
    #[inline]
    pub fn transmittance(&self, origin: Vec3A, dir: Vec3A, dist: f32) -> f32 {
        if self.instances.is_empty() {
            return 1.0;
        }
        let ray = Ray::new(origin, dir, 0.0, dist);
        let mut state = self.tlas.new_traversal(ray.direction);
        let mut node;
        let mut light = 1.0f32;
        'search: {
            obvhs::traverse!(
                self.tlas,
                node,
                state,
                node.intersect_ray(&ray, state.oct_inv4),
                {
                    let inst = &self.instances[state.primitive_id as usize];
                    if !self.any_transparent || !inst.transmits {
                        if inst.occluded(&ray) {
                            light = 0.0;
                            break 'search;
                        }
                    } else {
                        // A ray through a shared edge meets both triangles at one
                        // `t`; count such a crossing once.
                        let mut seen = [f32::NAN; 8];
                        let mut n = 0;
                        inst.for_each_hit(&ray, |t, slot| {
                            let tol = 1e-5 * t.abs().max(1e-3);
                            if seen.iter().any(|&s| (s - t).abs() <= tol) {
                                return true;
                            }
                            seen[n % seen.len()] = t;
                            n += 1;
                            light *= inst.face(slot).transparency;
                            light > 1e-3
                        });
                        if light <= 1e-3 {
                            light = 0.0;
                            break 'search;
                        }
                    }
                }
            );
        }
        light
    }

    /// The colour and transparency of the face `hit` landed on: the part's material,
    /// unless the mesh paints that triangle (LDraw colours): [`Paint::InheritEdge`]
    /// takes the part's edge colour, and [`Paint::Fixed`] its own colour with
    /// `k_t = 1 − alpha` in place of the material's transparency.
    #[inline]
    pub fn face(&self, hit: &Hit) -> Face {
        self.instances[hit.instance as usize].face(hit.slot)
    }

    /// The surface at `hit` of the ray `origin + t·dir`.
    #[inline]
    pub fn surface(&self, origin: Vec3A, dir: Vec3A, hit: &Hit) -> Surface {
        let inst = &self.instances[hit.instance as usize];
        let o = inst.to_object.transform_point3a(origin);
        let d = inst.to_object.transform_vector3a(dir);
        let (p, n, ng, uv) = match &inst.shape {
            Shape::Mesh(bvh) => {
                let ray = Ray::new(o, d, 0.0, f32::INFINITY);
                let bary = bvh.triangle(hit.slot).barycentrics(&ray);
                let s = bvh.surface(hit.slot, bary);
                (
                    bvh.position(hit.slot, bary),
                    Vec3A::from(s.normal),
                    Vec3A::from(s.geometric),
                    s.uv,
                )
            }
            Shape::Sphere => {
                let p = o + d * hit.t;
                let n = p.normalize_or_zero();
                (
                    p * (0.5 / p.length().max(f32::MIN_POSITIVE)),
                    n,
                    n,
                    sphere_uv(n),
                )
            }
        };
        let to_world = |v: Vec3A| (inst.normal_to_world * v).normalize_or_zero();
        Surface {
            position: inst.to_world.transform_point3a(p),
            normal: to_world(n),
            geometric: to_world(ng),
            uv,
        }
    }
}

impl InstanceAccel {
    /// See [`SceneAccel::face`]; `slot` is a BVH slot (or `u32::MAX` on a sphere).
    #[inline]
    pub(crate) fn face(&self, slot: u32) -> Face {
        let own = Face {
            color: self.material.color,
            transparency: self.material.transparency,
        };
        let Shape::Mesh(bvh) = &self.shape else {
            return own;
        };
        // One test per hit; meshes without painted faces stop here.
        let paints = &bvh.mesh().face_colors;
        if paints.is_empty() {
            return own;
        }
        match paints[bvh.original_index(slot)] {
            Paint::Inherit => own,
            Paint::InheritEdge => Face {
                color: self.edge_color,
                ..own
            },
            Paint::Fixed(c) => Face {
                color: c.rgb,
                transparency: (1.0 - c.alpha).clamp(0.0, 1.0),
            },
        }
    }

    /// The ray in object space: the same `t` measures the same point.
    #[inline(always)]
    fn object_ray(&self, ray: &Ray) -> Ray {
        Ray::new(
            self.to_object.transform_point3a(ray.origin),
            self.to_object.transform_vector3a(ray.direction),
            ray.tmin,
            ray.tmax,
        )
    }

    /// [`Self::object_ray`] of `rays[i]` with `tmax[i]` for the lanes in `lanes` (the
    /// others are copies of one of them, never traced).
    #[inline(always)]
    fn object_rays(&self, rays: &[Ray; 8], lanes: u8, tmax: &[f32; 8]) -> [Ray; 8] {
        let any = lanes.trailing_zeros() as usize & 7;
        let mut out = [rays[any]; 8];
        for lane in lanes_of(lanes) {
            let mut r = rays[lane];
            r.tmax = tmax[lane];
            out[lane] = self.object_ray(&r);
        }
        out
    }

    #[inline]
    fn closest(&self, ray: &Ray) -> Option<(f32, u32)> {
        let r = self.object_ray(ray);
        match &self.shape {
            Shape::Mesh(bvh) => bvh.closest(&r),
            Shape::Sphere => sphere_hits(&r)
                .into_iter()
                .find(|&t| t > r.tmin && t <= r.tmax && t < f32::INFINITY)
                .map(|t| (t, u32::MAX)),
        }
    }

    /// Whether `ray` (in world space) leaves the part where it meets it at `t` on
    /// slot `slot`: it runs along the outward normal there. Normals transformed by the
    /// inverse transpose keep the sign of their dot product with directions, so this
    /// is decided in object space.
    #[inline]
    fn leaves(&self, ray: &Ray, t: f32, slot: u32) -> bool {
        let r = self.object_ray(ray);
        match &self.shape {
            Shape::Mesh(bvh) => r.direction.dot(bvh.outward_normal(slot)) > 0.0,
            Shape::Sphere => r.direction.dot(r.origin + r.direction * t) > 0.0,
        }
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        let r = self.object_ray(ray);
        match &self.shape {
            Shape::Mesh(bvh) => bvh.occluded(&r),
            Shape::Sphere => sphere_hits(&r)
                .into_iter()
                .any(|t| t > r.tmin && t <= r.tmax && t < f32::INFINITY),
        }
    }

    /// Calls `f(t, slot)` for every crossing along `ray`, until `f` returns `false`.
    fn for_each_hit(&self, ray: &Ray, mut f: impl FnMut(f32, u32) -> bool) {
        let r = self.object_ray(ray);
        match &self.shape {
            Shape::Mesh(bvh) => bvh.for_each_hit(&r, f),
            Shape::Sphere => {
                for t in sphere_hits(&r) {
                    if t > r.tmin && t <= r.tmax && t < f32::INFINITY && !f(t, u32::MAX) {
                        break;
                    }
                }
            }
        }
    }
}

/// The lane numbers of the bits set in `lanes`, lowest first.
#[inline(always)]
fn lanes_of(lanes: u8) -> impl Iterator<Item = usize> {
    (0..8).filter(move |i| lanes >> i & 1 == 1)
}

/// Both crossings of the ray with the radius-0.5 sphere, nearest first (infinite where
/// there are none).
#[inline]
fn sphere_hits(r: &Ray) -> [f32; 2] {
    let mray = konstrukt_math::Ray::new(r.origin.into(), r.direction.into());
    match ray_sphere(&mray, Vec3::ZERO, 0.5) {
        None => [f32::INFINITY; 2],
        Some(t_near) => {
            // The other root from Vieta: t0·t1 = c/a.
            let a = r.direction.length_squared();
            let c = r.origin.length_squared() - 0.25;
            let other = c / (a * t_near);
            if other > t_near {
                [t_near, other]
            } else {
                [t_near, f32::INFINITY]
            }
        }
    }
}

/// The standard sphere's texture coordinate at unit direction `n` (as `uv_sphere`
/// lays it out: `u` around from +X towards −Z, `v` = 1 at the north pole).
fn sphere_uv(n: Vec3A) -> Vec2 {
    let phi = (-n.z).atan2(n.x).rem_euclid(std::f32::consts::TAU);
    let theta = n.y.clamp(-1.0, 1.0).acos();
    Vec2::new(
        phi / std::f32::consts::TAU,
        1.0 - theta / std::f32::consts::PI,
    )
}

fn transformed_box(b: &Aabb, m: &Affine3A) -> Aabb {
    let mut out = Aabb::INVALID;
    for i in 0..8 {
        let c = Vec3A::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        );
        out.extend(m.transform_point3a(c));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_math::{Color, Transform};
    use konstrukt_mesh::StandardPart;

    fn scene_of(parts: &[(Arc<Mesh>, Transform)]) -> RenderScene {
        let mut rs = RenderScene::new(vec![], 0.2, Camera::default());
        for (i, (m, t)) in parts.iter().enumerate() {
            rs.push(i as PartId, m.clone(), *t, Material::default(), None);
        }
        rs
    }

    fn at(x: f32, y: f32, z: f32) -> Transform {
        Transform::new(
            Vec3::new(x, y, z),
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::ONE,
        )
    }

    #[test]
    fn finds_the_nearest_of_several_parts() {
        let cube = Arc::new(StandardPart::Cube.generate());
        let rs = scene_of(&[
            (cube.clone(), at(0.0, 0.0, -5.0)),
            (cube.clone(), at(0.0, 0.0, -2.0)),
            (cube, at(3.0, 0.0, -2.0)),
        ]);
        let accel = SceneAccel::new(&rs, &GeometrySettings::default());
        let hit = accel
            .closest(Vec3A::ZERO, Vec3A::NEG_Z, f32::INFINITY)
            .expect("hits");
        assert!((hit.t - 1.5).abs() < 1e-6);
        assert_eq!(accel.part_of(&hit), 1);
        let s = accel.surface(Vec3A::ZERO, Vec3A::NEG_Z, &hit);
        assert!((s.normal - Vec3A::Z).length() < 1e-6);
        assert!((s.position - Vec3A::new(0.0, 0.0, -1.5)).length() < 1e-6);
        assert_eq!(accel.transmittance(Vec3A::ZERO, Vec3A::NEG_Z, 1.0), 1.0);
        assert_eq!(accel.transmittance(Vec3A::ZERO, Vec3A::NEG_Z, 10.0), 0.0);
        assert!(accel.closest(Vec3A::ZERO, Vec3A::Z, 100.0).is_none());
    }

    #[test]
    fn scaled_and_rotated_parts_keep_t_in_world_units() {
        let cube = Arc::new(StandardPart::Cube.generate());
        let t = Transform::from_euler_degrees(
            Vec3::new(0.2, -0.1, -10.0),
            Vec3::new(10.0, 45.0, -20.0),
            Vec3::new(2.0, 3.0, 4.0),
        );
        let accel = SceneAccel::new(
            &scene_of(&[(cube.clone(), t)]),
            &GeometrySettings::default(),
        );
        let mut hits = 0;
        for i in 0..100 {
            let o = Vec3::new(
                (i % 10) as f32 * 0.4 - 2.0,
                (i / 10) as f32 * 0.5 - 2.5,
                0.0,
            );
            let d = Vec3::new(0.01, 0.02, -1.0).normalize();
            // Brute force over the world-space triangles.
            let want = (0..cube.triangle_count())
                .filter_map(|k| {
                    let [a, b, c] = cube.triangle(k).map(|p| t.transform_point(p));
                    konstrukt_math::ray_triangle(&konstrukt_math::Ray::new(o, d), a, b, c)
                })
                .map(|h| h.t)
                .fold(f32::INFINITY, f32::min);
            let got = accel.closest(o.into(), d.into(), f32::INFINITY);
            match got {
                Some(h) => {
                    hits += 1;
                    assert!((h.t - want).abs() < 1e-4, "{} vs {want}", h.t);
                    let p = accel.surface(o.into(), d.into(), &h).position;
                    assert!((Vec3::from(p) - (o + d * h.t)).length() < 1e-4);
                }
                None => assert_eq!(want, f32::INFINITY),
            }
        }
        assert!(hits > 20);
    }

    #[test]
    fn analytic_spheres_are_round() {
        let sphere = Arc::new(StandardPart::Sphere.generate());
        assert!(is_standard_sphere(&sphere));
        assert!(!is_standard_sphere(&StandardPart::Cube.generate()));
        let t = Transform::new(
            Vec3::new(0.0, 0.0, -4.0),
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::splat(2.0),
        );
        let rs = scene_of(&[(sphere, t)]);
        let exact = SceneAccel::new(
            &rs,
            &GeometrySettings {
                analytic_spheres: true,
            },
        );
        let facets = SceneAccel::new(&rs, &GeometrySettings::default());
        for &(x, y) in &[(0.0, 0.0), (0.3, 0.4), (-0.7, 0.2), (0.05, -0.95)] {
            let o = Vec3A::new(x, y, 0.0);
            let a = exact.closest(o, Vec3A::NEG_Z, 100.0).expect("sphere");
            let want = 4.0 - (1.0f32 - x * x - y * y).sqrt();
            assert!((a.t - want).abs() < 1e-5, "{} vs {want}", a.t);
            let s = exact.surface(o, Vec3A::NEG_Z, &a);
            let n = (s.position - Vec3A::new(0.0, 0.0, -4.0)).normalize();
            assert!((s.normal - n).length() < 1e-5);
            if x * x + y * y < 0.5 {
                let b = facets.closest(o, Vec3A::NEG_Z, 100.0).expect("mesh");
                assert!(
                    (a.t - b.t).abs() < 0.01,
                    "facets lie close to the sphere: {} vs {}",
                    a.t,
                    b.t
                );
            }
        }
        let miss = exact.closest(Vec3A::new(5.0, 0.0, 0.0), Vec3A::NEG_Z, f32::INFINITY);
        assert!(miss.is_none(), "{miss:?}");
        // From inside, the exit point.
        let inside = exact
            .closest(Vec3A::new(0.0, 0.0, -4.0), Vec3A::X, 100.0)
            .expect("exit");
        assert!((inside.t - 1.0).abs() < 1e-6);
    }

    #[test]
    fn glass_lets_part_of_the_light_through() {
        let cube = Arc::new(StandardPart::Cube.generate());
        let mut rs = scene_of(&[(cube.clone(), at(0.0, 0.0, -2.0))]);
        rs.instances[0].material.transparency = 0.5;
        rs.instances[0].material.color = Color::WHITE;
        let accel = SceneAccel::new(&rs, &GeometrySettings::default());
        let through = accel.transmittance(Vec3A::ZERO, Vec3A::NEG_Z, 10.0);
        assert!((through - 0.25).abs() < 1e-6, "two crossings: {through}");
        rs.push(9, cube, at(0.0, 0.0, -5.0), Material::default(), None);
        let accel = SceneAccel::new(&rs, &GeometrySettings::default());
        assert_eq!(accel.transmittance(Vec3A::ZERO, Vec3A::NEG_Z, 10.0), 0.0);
    }

    /// The packet queries of both levels against the single-ray ones, with every
    /// kernel this CPU has, on random rays (some lanes off) through parts that overlap,
    /// touch and coincide (two cubes at one spot: every ray meets a tie), with and
    /// without analytic spheres.
    #[test]
    fn packets_agree_with_single_rays_on_two_levels() {
        use crate::kernel::Baseline;
        #[cfg(target_arch = "x86_64")]
        use crate::kernel::{Avx2, Avx512};
        let cube = Arc::new(StandardPart::Cube.generate());
        let sphere = Arc::new(StandardPart::Sphere.generate());
        let cone = Arc::new(StandardPart::Cone.generate());
        let turned = Transform::from_euler_degrees(
            Vec3::new(0.4, 0.3, -0.2),
            Vec3::new(20.0, 35.0, -10.0),
            Vec3::new(1.5, 0.7, 1.0),
        );
        let rs = scene_of(&[
            (cube.clone(), at(0.0, 0.0, 0.0)),
            (cube.clone(), at(0.0, 0.0, 0.0)),
            (cube.clone(), at(1.0, 0.0, 0.0)),
            (cube, turned),
            (sphere.clone(), at(-1.2, 0.3, 0.5)),
            (sphere, at(0.0, 1.0, 0.0)),
            (cone, at(0.5, -1.0, -0.8)),
        ]);
        let mut seed = 5u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        for analytic_spheres in [false, true] {
            let accel = SceneAccel::new(&rs, &GeometrySettings { analytic_spheres });
            assert!(accel.packets_agree());
            let (mut hits, mut blocked, mut ties) = (0, 0, 0);
            for round in 0..400 {
                let eye = Vec3A::new(next(), next(), next()) * 12.0;
                let rays: [Ray; 8] = std::array::from_fn(|_| {
                    let target = Vec3A::new(next(), next(), next()) * 3.0;
                    let d = (target - eye + Vec3A::new(next(), next(), next()) * 0.2).normalize();
                    Ray::new(
                        eye,
                        d,
                        0.0,
                        if round % 5 == 0 { 12.0 } else { f32::INFINITY },
                    )
                });
                let active = if round % 3 == 0 {
                    (next() * 256.0 + 128.0) as u8
                } else {
                    0xff
                };
                let mut check = |packet: [Option<Hit>; 8], shadow: &dyn Fn(&[Ray; 8], u8) -> u8| {
                    let mut shadows = rays;
                    let mut lit = 0u8;
                    for i in 0..8 {
                        let r = &rays[i];
                        let want = (active >> i & 1 == 1)
                            .then(|| accel.closest(r.origin, r.direction, r.tmax))
                            .flatten();
                        assert_eq!(packet[i], want, "lane {i} of {r:?}");
                        if let Some(h) = want {
                            hits += 1;
                            let p = r.origin + r.direction * h.t;
                            let s = accel.surface(r.origin, r.direction, &h);
                            let n = if s.geometric.dot(r.direction) < 0.0 {
                                s.geometric
                            } else {
                                -s.geometric
                            };
                            let from = p + n * offset_scale(p);
                            let to = Vec3A::new(4.0, 6.0, 3.0) - from;
                            shadows[i] = Ray::new(from, to.normalize(), 0.0, to.length());
                            lit |= 1 << i;
                            ties += (accel.part_of(&h) < 2) as usize;
                        }
                    }
                    let got = shadow(&shadows, lit);
                    for (i, s) in shadows.iter().enumerate() {
                        let want = lit >> i & 1 == 1
                            && accel.transmittance(s.origin, s.direction, s.tmax) == 0.0;
                        assert_eq!(got >> i & 1 == 1, want, "shadow lane {i}: {s:?}");
                        blocked += want as usize;
                    }
                };
                check(accel.closest8_with(Baseline, &rays, active), &|r, a| {
                    accel.occluded8_with(Baseline, r, a)
                });
                #[cfg(target_arch = "x86_64")]
                if let Some(avx2) = Avx2::detect() {
                    check(accel.closest8_with(avx2, &rays, active), &|r, a| {
                        accel.occluded8_with(avx2, r, a)
                    });
                }
                #[cfg(target_arch = "x86_64")]
                if let Some(avx512) = Avx512::detect() {
                    check(accel.closest8_with(avx512, &rays, active), &|r, a| {
                        accel.occluded8_with(avx512, r, a)
                    });
                }
            }
            assert!(
                hits > 1000 && blocked > 100 && ties > 100,
                "{hits} hits, {blocked} blocked, {ties} on the doubled cube"
            );
        }
    }

    #[test]
    fn cache_builds_each_mesh_once() {
        let cube = Arc::new(StandardPart::Cube.generate());
        let cone = Arc::new(StandardPart::Cone.generate());
        let mut rs = scene_of(&[(cube.clone(), at(0.0, 0.0, 0.0)), (cone, at(2.0, 0.0, 0.0))]);
        let mut cache = BvhCache::new();
        cache.build(&rs, &GeometrySettings::default());
        assert_eq!(cache.build_counts(), BuildCounts { meshes: 2, top: 1 });
        rs.instances[0].transform.translation.y = 3.0;
        rs.push(7, cube, at(-2.0, 0.0, 0.0), Material::default(), None);
        let accel = cache.build(&rs, &GeometrySettings::default());
        assert_eq!(cache.build_counts(), BuildCounts { meshes: 2, top: 2 });
        assert_eq!(accel.instance_count(), 3);
    }
}
