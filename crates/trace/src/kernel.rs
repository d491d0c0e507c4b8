//! The BVH node test, compiled twice: for the baseline x86-64 (obvhs's SSE test) and,
//! chosen at run time, for AVX2, which tests all eight children of a node at once; the
//! packet walks have a third build for AVX-512, which tests two rays of a packet
//! against all eight children in one 16-wide vector.
//!
//! Both compute every slab distance as `q · (extent / d) + (p − o) / d` with the same
//! operations in the same order (no fused multiply-add), so they accept exactly the
//! same children and a picture does not depend on the CPU it was traced on.
//!
//! The choice is made in one place, [`dispatch`], and is carried in the type: an
//! [`Avx2`] value can only come from [`Avx2::detect`] (an [`Avx512`] from
//! [`Avx512::detect`]), so code holding one may run the AVX2 (AVX-512) functions, and
//! the work given to `dispatch` is compiled for that instruction set as a whole.

use crate::shadow::Hits8;
use crate::triangle::RtTri;
#[cfg(target_arch = "x86_64")]
mod packet;
// `obvhs::traverse!` names `UVec2` at its call site.
use konstrukt_math::glam::UVec2;
use konstrukt_math::glam::Vec3A;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::ray::Ray;
#[cfg(target_arch = "x86_64")]
use std::mem::MaybeUninit;

/// A closest-hit and an any-hit traversal of a CWBVH whose triangles are stored in
/// leaf order. Holding a value of a kernel type proves that this CPU can run it, so the
/// methods take `self`.
pub(crate) trait Kernel: Copy {
    /// The nearest hit within `[tmin, tmax)`; where triangles tie, the first one found.
    fn closest(self, bvh: &CwBvh, tris: &[RtTri], ray: &Ray) -> Option<(f32, u32)>;
    fn occluded(self, bvh: &CwBvh, tris: &[RtTri], ray: &Ray) -> bool;

    /// [`Self::closest`] for each ray `rays[i]` whose bit `i` is set in `active`
    /// (`None` for the others), and the rays for which the answer may not be the
    /// single-ray one (bit `i` for ray `i`): where two triangles lie at the same
    /// distance, or one at exactly `tmax`, the first found wins, and a kernel that traces
    /// the rays together may meet them in another order. A kernel that does reports
    /// every ray that met two hits within [`widen`] of each other (or one within it of
    /// `tmax`); the others get the single-ray answer.
    #[inline(always)]
    fn closest8(
        self,
        bvh: &CwBvh,
        tris: &[RtTri],
        rays: &[Ray; 8],
        active: u8,
    ) -> ([Option<(f32, u32)>; 8], u8) {
        let hits = std::array::from_fn(|i| {
            if active >> i & 1 == 1 {
                self.closest(bvh, tris, &rays[i])
            } else {
                None
            }
        });
        (hits, 0)
    }

    /// Walks a CWBVH over any primitives for the rays `rays[i]` in `active`, each within
    /// `[tmin, tmax[i]]`, calling `leaf` for every leaf primitive a ray's walk reaches
    /// (see [`Leaf8`]); stops when every ray is finished. A ray reaches every leaf
    /// whose box it enters before its `tmax` at the time, as on its own, but in an order
    /// of the kernel's choosing, so `leaf` must give the same answers in any order. The
    /// top level of a scene is walked this way.
    #[inline(always)]
    fn walk8(
        self,
        bvh: &CwBvh,
        rays: &[Ray; 8],
        active: u8,
        tmax: &mut [f32; 8],
        mut leaf: impl Leaf8,
    ) {
        let mut done = 0u8;
        for i in 0..8 {
            if active >> i & 1 == 0 || done >> i & 1 == 1 {
                continue;
            }
            let mut r = rays[i];
            r.tmax = tmax[i];
            let mut state = bvh.new_traversal(r.direction);
            let mut node;
            'ray: {
                obvhs::traverse!(bvh, node, state, node.intersect_ray(&r, state.oct_inv4), {
                    done |= leaf(state.primitive_id, 1 << i, tmax);
                    if done >> i & 1 == 1 {
                        break 'ray;
                    }
                    r.tmax = tmax[i];
                });
            }
        }
    }

    /// [`crate::shadow::shadow_setup8`]: the shadow rays and `N·L` of the lanes
    /// `hits.lanes`, the same bits however a kernel computes them.
    #[inline(always)]
    fn shadow_setup8(
        self,
        hits: &Hits8,
        light: Vec3A,
        shadows: &mut [Ray; 8],
        n_dot_l: &mut [f32; 8],
    ) {
        crate::shadow::shadow_setup8(hits, light, shadows, n_dot_l);
    }

    /// [`Self::occluded`] for each ray `rays[i]` whose bit `i` is set in `active`: bit
    /// `i` of the answer is set where `rays[i]` is blocked. Exactly the single-ray
    /// answers; a kernel may trace the rays together.
    #[inline(always)]
    fn occluded8(self, bvh: &CwBvh, tris: &[RtTri], rays: &[Ray; 8], active: u8) -> u8 {
        let mut out = 0;
        for (i, ray) in rays.iter().enumerate() {
            if active >> i & 1 == 1 && self.occluded(bvh, tris, ray) {
                out |= 1 << i;
            }
        }
        out
    }
}

/// How much farther than a ray's nearest hit, relative to its distance, a packet
/// still looks for a second hit as near (see [`Kernel::closest8`]): far more than the
/// rounding of a node's entry distance past a hit on the node's face (a few units in
/// the last place of the distances it is computed from), and small enough that few
/// rays meet two faces that close (with 1/1024, a third of the closest-hit time of the
/// Kings Castle went into tracing such rays again alone).
pub(crate) const TIE_MARGIN: f32 = 1.0 / 16384.0;

/// `t` and a margin beyond it in which a hit counts as a possible tie with `t`.
#[inline(always)]
pub(crate) fn widen(t: f32) -> f32 {
    t + t * TIE_MARGIN
}

/// What [`Kernel::walk8`] does at a leaf: `leaf(slot, lanes, tmax)` for the primitive
/// in BVH slot `slot` and the rays `lanes` (bit `i` for ray `i`) that reach it, which
/// may lower `tmax[i]` (the ray then skips what lies beyond) and returns the rays
/// that are finished (an any-hit query's blocked rays), which the walk then drops.
pub(crate) trait Leaf8: FnMut(u32, u8, &mut [f32; 8]) -> u8 {}
impl<F: FnMut(u32, u8, &mut [f32; 8]) -> u8> Leaf8 for F {}

/// Work that is generic over the kernel: [`dispatch`] runs it with the fastest kernel
/// this CPU has. (A trait rather than a closure, because a closure cannot be generic.)
/// Implementations should be `#[inline(always)]`, so that the work is compiled for the
/// kernel's instruction set along with the traversal.
pub(crate) trait KernelJob {
    type Output;
    fn run<K: Kernel>(self, kernel: K) -> Self::Output;
}

/// Runs `job` with the fastest kernel this CPU has: AVX-512 where [`Avx512::detect`]
/// finds it, else AVX2 where [`Avx2::detect`] does, else the baseline. The only place
/// that chooses; `KONSTRUKT_TRACE_BASELINE=1` forces the baseline and
/// `KONSTRUKT_TRACE_AVX512=0` stops at AVX2, for comparisons (all give the same
/// pictures).
#[inline]
pub(crate) fn dispatch<J: KernelJob>(job: J) -> J::Output {
    #[cfg(target_arch = "x86_64")]
    if let Some(avx2) = chosen_avx2() {
        if let Some(avx512) = chosen_avx512() {
            return avx512.run(job);
        }
        return avx2.run(job);
    }
    job.run(Baseline)
}

/// Whether [`dispatch`] runs a kernel that orders a node's children by distance per ray
/// (so a BVH build can skip obvhs's octant ordering of children).
#[inline]
pub(crate) fn orders_children_per_ray() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        chosen_avx2().is_some()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The AVX2 kernel, unless `KONSTRUKT_TRACE_BASELINE=1` turns it off (both answers are
/// cached, by the standard library and here).
#[cfg(target_arch = "x86_64")]
#[inline]
fn chosen_avx2() -> Option<Avx2> {
    use std::sync::OnceLock;
    static FORCED_OFF: OnceLock<bool> = OnceLock::new();
    let forced_off = *FORCED_OFF
        .get_or_init(|| std::env::var_os("KONSTRUKT_TRACE_BASELINE").is_some_and(|v| v == "1"));
    if forced_off { None } else { Avx2::detect() }
}

/// The AVX-512 kernel, unless `KONSTRUKT_TRACE_AVX512=0` turns it off (cached as
/// [`chosen_avx2`]'s answer is).
#[cfg(target_arch = "x86_64")]
#[inline]
fn chosen_avx512() -> Option<Avx512> {
    use std::sync::OnceLock;
    static FORCED_OFF: OnceLock<bool> = OnceLock::new();
    let forced_off = *FORCED_OFF
        .get_or_init(|| std::env::var_os("KONSTRUKT_TRACE_AVX512").is_some_and(|v| v == "0"));
    if forced_off { None } else { Avx512::detect() }
}

/// obvhs's `traverse!` loop and SSE node test; runs on every x86-64 and elsewhere.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Baseline;

impl Kernel for Baseline {
    #[inline(always)]
    fn closest(self, bvh: &CwBvh, tris: &[RtTri], ray: &Ray) -> Option<(f32, u32)> {
        let mut r = *ray;
        let mut slot = u32::MAX;
        let mut state = bvh.new_traversal(r.direction);
        let mut node;
        obvhs::traverse!(bvh, node, state, node.intersect_ray(&r, state.oct_inv4), {
            // `tris` is in BVH order, so the slot indexes it directly.
            let t = tris[state.primitive_id as usize].intersect(&r);
            if t < r.tmax {
                r.tmax = t;
                slot = state.primitive_id;
            }
        });
        (slot != u32::MAX).then_some((r.tmax, slot))
    }

    #[inline(always)]
    fn occluded(self, bvh: &CwBvh, tris: &[RtTri], ray: &Ray) -> bool {
        let mut state = bvh.new_traversal(ray.direction);
        let mut node;
        let mut hit = false;
        'search: {
            obvhs::traverse!(bvh, node, state, node.intersect_ray(ray, state.oct_inv4), {
                if tris[state.primitive_id as usize].intersect(ray) < f32::INFINITY {
                    hit = true;
                    break 'search;
                }
            });
        }
        hit
    }
}

/// The AVX2 kernels. A value exists only where [`Self::detect`] found AVX2 on this CPU
/// (the field is private), so it is the proof that their `unsafe` functions may run.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx2 {
    _detected: (),
}

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// The kernel, if this CPU has AVX2 (the standard library caches the answer).
    #[inline]
    pub(crate) fn detect() -> Option<Self> {
        std::arch::is_x86_feature_detected!("avx2").then_some(Self { _detected: () })
    }

    /// Runs `job` with this kernel, all of it compiled for AVX2.
    #[inline]
    fn run<J: KernelJob>(self, job: J) -> J::Output {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { run_avx2(self, job) }
    }

    /// obvhs's hit mask (for its `traverse!` loop) from the AVX2 slab test.
    #[cfg(test)]
    fn hits(self, node: &CwBvhNode, ray: &Ray, oct_inv4: u32) -> u32 {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { hits_avx2(node, ray, oct_inv4) }
    }
}

/// `job` run inside a function compiled for AVX2, so that everything it inlines (the
/// traversal, the triangle tests, the work around them) is compiled for AVX2 too.
///
/// # Safety
///
/// The CPU must have AVX2; holding `proof` means it does.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<J: KernelJob>(proof: Avx2, job: J) -> J::Output {
    job.run(proof)
}

#[cfg(target_arch = "x86_64")]
impl Kernel for Avx2 {
    #[inline(always)]
    fn closest(self, bvh: &CwBvh, tris: &[RtTri], ray: &Ray) -> Option<(f32, u32)> {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { closest_avx2(&bvh.nodes, tris, ray) }
    }

    #[inline(always)]
    fn occluded(self, bvh: &CwBvh, tris: &[RtTri], ray: &Ray) -> bool {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { occluded_avx2(&bvh.nodes, tris, ray) }
    }

    #[inline(always)]
    fn closest8(
        self,
        bvh: &CwBvh,
        tris: &[RtTri],
        rays: &[Ray; 8],
        active: u8,
    ) -> ([Option<(f32, u32)>; 8], u8) {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { packet::closest8_avx2(&bvh.nodes, tris, rays, active) }
    }

    #[inline(always)]
    fn occluded8(self, bvh: &CwBvh, tris: &[RtTri], rays: &[Ray; 8], active: u8) -> u8 {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { packet::occluded8_avx2(&bvh.nodes, tris, rays, active) }
    }

    #[inline(always)]
    fn shadow_setup8(
        self,
        hits: &Hits8,
        light: Vec3A,
        shadows: &mut [Ray; 8],
        n_dot_l: &mut [f32; 8],
    ) {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { crate::shadow::shadow_setup8_avx2(hits, light, shadows, n_dot_l) }
    }

    #[inline(always)]
    fn walk8(
        self,
        bvh: &CwBvh,
        rays: &[Ray; 8],
        active: u8,
        tmax: &mut [f32; 8],
        leaf: impl Leaf8,
    ) {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { packet::walk8_avx2(&bvh.nodes, rays, active, tmax, leaf) }
    }
}

/// The AVX-512 kernels: the AVX2 ones, with packet walks whose node test takes two
/// rays at a time in 16-wide vectors ([`packet`]), the walks compiled for AVX-512 (32
/// vector registers, mask registers). Same operations in the same order per ray, so
/// the same answers bit for bit. A value exists only where [`Self::detect`] found
/// AVX-512F, AVX-512VL, AVX2 and BMI2 on this CPU, so it is the proof that their
/// `unsafe` functions may run.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx512 {
    _detected: (),
}

#[cfg(target_arch = "x86_64")]
impl Avx512 {
    /// The kernel, if this CPU has what it needs (the standard library caches the
    /// answers).
    #[inline]
    pub(crate) fn detect() -> Option<Self> {
        use std::arch::is_x86_feature_detected as has;
        (has!("avx2") && has!("avx512f") && has!("avx512vl") && has!("bmi2"))
            .then_some(Self { _detected: () })
    }

    /// Runs `job` with this kernel (see [`run_avx512`]).
    #[inline]
    fn run<J: KernelJob>(self, job: J) -> J::Output {
        // SAFETY: `self` exists, so the CPU has AVX-512F, AVX-512VL, AVX2 and BMI2.
        unsafe { run_avx512(self, job) }
    }
}

/// `job` run with the AVX-512 kernel inside a function compiled for AVX2, as
/// [`run_avx2`]: the packet walks it calls are compiled for AVX-512, the work around
/// them is not: compiled for AVX-512, the protocol frame's per-pixel work rose from
/// 16 % to 21 % of a profile of spheres:16 on a Xeon, which ate the walks' gain.
///
/// # Safety
///
/// The CPU must have AVX-512F, AVX-512VL, AVX2 and BMI2; holding `proof` means it does.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx512<J: KernelJob>(proof: Avx512, job: J) -> J::Output {
    job.run(proof)
}

#[cfg(target_arch = "x86_64")]
impl Kernel for Avx512 {
    #[inline(always)]
    fn closest(self, bvh: &CwBvh, tris: &[RtTri], ray: &Ray) -> Option<(f32, u32)> {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { closest_avx2(&bvh.nodes, tris, ray) }
    }

    #[inline(always)]
    fn occluded(self, bvh: &CwBvh, tris: &[RtTri], ray: &Ray) -> bool {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { occluded_avx2(&bvh.nodes, tris, ray) }
    }

    #[inline(always)]
    fn closest8(
        self,
        bvh: &CwBvh,
        tris: &[RtTri],
        rays: &[Ray; 8],
        active: u8,
    ) -> ([Option<(f32, u32)>; 8], u8) {
        // SAFETY: `self` exists, so the CPU has what the AVX-512 walks need.
        unsafe { packet::closest8_avx512(&bvh.nodes, tris, rays, active) }
    }

    #[inline(always)]
    fn occluded8(self, bvh: &CwBvh, tris: &[RtTri], rays: &[Ray; 8], active: u8) -> u8 {
        // SAFETY: as above.
        unsafe { packet::occluded8_avx512(&bvh.nodes, tris, rays, active) }
    }

    #[inline(always)]
    fn shadow_setup8(
        self,
        hits: &Hits8,
        light: Vec3A,
        shadows: &mut [Ray; 8],
        n_dot_l: &mut [f32; 8],
    ) {
        // SAFETY: `self` exists, so the CPU has AVX2 (the AVX2 form: compiled for
        // AVX-512, the work around the walks is slower, see `run_avx512`).
        unsafe { crate::shadow::shadow_setup8_avx2(hits, light, shadows, n_dot_l) }
    }

    #[inline(always)]
    fn walk8(
        self,
        bvh: &CwBvh,
        rays: &[Ray; 8],
        active: u8,
        tmax: &mut [f32; 8],
        leaf: impl Leaf8,
    ) {
        // SAFETY: as above.
        unsafe { packet::walk8_avx512(&bvh.nodes, rays, active, tmax, leaf) }
    }
}

/// What the AVX2 node test needs of a ray, computed once per ray.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct RayPre {
    org: std::arch::x86_64::__m128,
    inv: std::arch::x86_64::__m128,
    /// Byte offsets in the node of the near and far plane arrays, per axis: the
    /// child's min plane is the near one where the ray runs up that axis.
    near: [usize; 3],
    far: [usize; 3],
}

#[cfg(target_arch = "x86_64")]
impl RayPre {
    #[inline(always)]
    pub(crate) fn new(ray: &Ray) -> Self {
        const MIN_X: usize = std::mem::offset_of!(CwBvhNode, child_min_x);
        const MAX_X: usize = std::mem::offset_of!(CwBvhNode, child_max_x);
        const MIN_Y: usize = std::mem::offset_of!(CwBvhNode, child_min_y);
        const MAX_Y: usize = std::mem::offset_of!(CwBvhNode, child_max_y);
        const MIN_Z: usize = std::mem::offset_of!(CwBvhNode, child_min_z);
        const MAX_Z: usize = std::mem::offset_of!(CwBvhNode, child_max_z);
        let pick = |neg: bool, lo: usize, hi: usize| if neg { (hi, lo) } else { (lo, hi) };
        let (nx, fx) = pick(ray.direction.x < 0.0, MIN_X, MAX_X);
        let (ny, fy) = pick(ray.direction.y < 0.0, MIN_Y, MAX_Y);
        let (nz, fz) = pick(ray.direction.z < 0.0, MIN_Z, MAX_Z);
        Self {
            // `Vec3A` is an `__m128` whose fourth lane is unused.
            org: ray.origin.into(),
            inv: ray.inv_direction.into(),
            near: [nx, ny, nz],
            far: [fx, fy, fz],
        }
    }
}

/// The slab test of all eight children with 8-wide AVX2: the mask of the children
/// the ray enters within `[NODE_EPSILON, tmax]`, and each child's entry distance.
/// The quantised planes are widened from bytes to floats in one instruction each, and
/// the node's origin and scale exponents come in with one 16-byte load.
///
/// # Safety
///
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn slabs_avx2(node: &CwBvhNode, r: &RayPre, tmax: f32) -> (u32, std::arch::x86_64::__m256) {
    use std::arch::x86_64::*;
    const _: () = assert!(std::mem::offset_of!(CwBvhNode, e) == 12);
    let base = node as *const CwBvhNode as *const u8;
    // SAFETY: AVX2 is enabled for this function. Every load lies inside the node
    // (`repr(C)`, 80 bytes): the first 16 bytes are `p` (3 floats), `e` and `imask`
    // (4 bytes), and each plane load reads the 8 bytes of one `[u8; 8]` field.
    unsafe {
        let head = _mm_loadu_si128(base as *const __m128i);
        let p = _mm_castsi128_ps(head);
        // `f32::from_bits(e << 23)` per axis, as `CwBvhNode::compute_extent`.
        let extent = _mm_castsi128_ps(_mm_slli_epi32::<23>(_mm_cvtepu8_epi32(
            _mm_srli_si128::<12>(head),
        )));
        // The same products as obvhs's test: `q·(extent/d) + (p − o)/d`.
        let adj_dir = _mm_mul_ps(extent, r.inv);
        let adj_org = _mm_mul_ps(_mm_sub_ps(p, r.org), r.inv);
        let lane = |v: __m128, i: usize| match i {
            0 => _mm256_broadcastss_ps(v),
            1 => _mm256_broadcastss_ps(_mm_movehdup_ps(v)),
            _ => _mm256_broadcastss_ps(_mm_unpackhi_ps(v, v)),
        };
        let plane = |off: usize, axis: usize| {
            let q = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(
                base.add(off) as *const __m128i
            )));
            _mm256_add_ps(_mm256_mul_ps(q, lane(adj_dir, axis)), lane(adj_org, axis))
        };
        let tmin = _mm256_max_ps(
            _mm256_max_ps(plane(r.near[0], 0), plane(r.near[1], 1)),
            _mm256_max_ps(plane(r.near[2], 2), _mm256_set1_ps(NODE_EPSILON)),
        );
        let tfar = _mm256_min_ps(
            _mm256_min_ps(plane(r.far[0], 0), plane(r.far[1], 1)),
            _mm256_min_ps(plane(r.far[2], 2), _mm256_set1_ps(tmax)),
        );
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(tmin, tfar)) as u32;
        (mask, tmin)
    }
}

/// obvhs's hit mask (for its `traverse!` loop) from the AVX2 slab test.
///
/// # Safety
///
/// The CPU must have AVX2.
#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn hits_avx2(node: &CwBvhNode, ray: &Ray, oct_inv4: u32) -> u32 {
    // SAFETY: AVX2 is enabled for this function.
    let (mask, _) = unsafe { slabs_avx2(node, &RayPre::new(ray), ray.tmax) };
    if mask == 0 {
        return 0;
    }
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let mut hit = 0;
    let mut m = mask;
    while m != 0 {
        let c = m.trailing_zeros() as u64 * 8;
        m &= m - 1;
        hit |= (((child_bits8 >> c) & 0xff) as u32) << ((bit_index8 >> c) & 0xff);
    }
    hit
}

/// Entries on the traversal stack: a CWBVH depth is far below 32, and a node pushes
/// at most 7 of its children, so 256 never overflow (obvhs's `validate` asserts the
/// depth).
#[cfg(target_arch = "x86_64")]
const STACK: usize = 256;

/// Orders the entries of `stack` from `first` on (at most eight, a node's children
/// just pushed) by decreasing `t(entry)`, so that the nearest is popped first: an
/// insertion sort, which for so few entries beats any other.
///
/// # Safety
///
/// Every entry of `stack` from `first` on is initialised.
#[inline(always)]
unsafe fn nearest_on_top<E: Copy>(
    stack: &mut [MaybeUninit<E>],
    first: usize,
    t: impl Fn(&E) -> f32,
) {
    for i in first + 1..stack.len() {
        // SAFETY: `i` lies in `first..`, which the caller initialised.
        let e = unsafe { stack[i].assume_init() };
        let mut j = i;
        // SAFETY: as above; `j - 1 >= first`.
        while j > first && t(unsafe { stack[j - 1].assume_init_ref() }) < t(&e) {
            stack[j] = stack[j - 1];
            j -= 1;
        }
        stack[j] = MaybeUninit::new(e);
    }
}

/// Decodes the children of `node` that the ray enters (`mask`, from [`slabs_avx2`]), in
/// child order: `inner(index, c)` for an interior child `c` and its node index,
/// `leaf(slots)` for a leaf child and the BVH slots of its triangles. Stops and returns
/// `false` as soon as `leaf` does.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn visit_children(
    node: &CwBvhNode,
    mask: u32,
    mut inner: impl FnMut(u32, usize),
    mut leaf: impl FnMut(std::ops::Range<u32>) -> bool,
) -> bool {
    let mut m = mask;
    while m != 0 {
        let c = m.trailing_zeros() as usize;
        m &= m - 1;
        let meta = node.child_meta[c] as u32;
        let low = meta & 31;
        if low >= 24 {
            // Interior children are stored in slot order from `child_base_idx`.
            let rank = (node.imask as u32 & ((1u32 << (low - 24)) - 1)).count_ones();
            inner(node.child_base_idx + rank, c);
        } else {
            let start = node.primitive_base_idx + low;
            if !leaf(start..start + (meta >> 5).count_ones()) {
                return false;
            }
        }
    }
    true
}

/// Closest hit over a CWBVH with triangles in leaf order, visiting children nearest
/// first and skipping any whose entry distance lies beyond the nearest hit found by
/// the time it is popped (which the octant-ordered traversal of obvhs cannot do).
/// Returns the distance and the triangle's slot.
///
/// # Safety
///
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn closest_avx2(nodes: &[CwBvhNode], tris: &[RtTri], ray: &Ray) -> Option<(f32, u32)> {
    use std::arch::x86_64::*;
    let pre = RayPre::new(ray);
    let mut r = *ray;
    let mut best = u32::MAX;
    // Not zeroed: only entries below `sp` are ever read, and zeroing 2 KiB per ray
    // would cost as much as a node test.
    let mut stack = [const { MaybeUninit::<(u32, f32)>::uninit() }; STACK];
    let mut sp = 0usize;
    let mut idx = 0u32;
    loop {
        let node = &nodes[idx as usize];
        // SAFETY: the caller promises AVX2.
        let (mask, tmin) = unsafe { slabs_avx2(node, &pre, r.tmax) };
        let mut near = [0f32; 8];
        // SAFETY: `near` holds 8 floats.
        unsafe { _mm256_storeu_ps(near.as_mut_ptr(), tmin) };
        let first = sp;
        visit_children(
            node,
            mask,
            |child, c| {
                stack[sp] = MaybeUninit::new((child, near[c]));
                sp += 1;
            },
            |slots| {
                for k in slots {
                    let t = tris[k as usize].intersect(&r);
                    if t < r.tmax {
                        r.tmax = t;
                        best = k;
                    }
                }
                true
            },
        );
        // SAFETY: every entry below `sp` was written above.
        unsafe { nearest_on_top(&mut stack[..sp], first, |e| e.1) };
        loop {
            if sp == 0 {
                return (best != u32::MAX).then_some((r.tmax, best));
            }
            sp -= 1;
            // SAFETY: as above.
            let (next, t) = unsafe { stack[sp].assume_init() };
            if t <= r.tmax {
                idx = next;
                break;
            }
        }
    }
}

/// Whether any triangle lies along `ray` within its range; stops at the first found.
///
/// # Safety
///
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn occluded_avx2(nodes: &[CwBvhNode], tris: &[RtTri], ray: &Ray) -> bool {
    let pre = RayPre::new(ray);
    let mut stack = [const { MaybeUninit::<u32>::uninit() }; STACK];
    let mut sp = 0usize;
    let mut idx = 0u32;
    loop {
        let node = &nodes[idx as usize];
        // SAFETY: the caller promises AVX2.
        let (mask, _) = unsafe { slabs_avx2(node, &pre, ray.tmax) };
        let missed = visit_children(
            node,
            mask,
            |child, _| {
                stack[sp] = MaybeUninit::new(child);
                sp += 1;
            },
            |mut slots| !slots.any(|k| tris[k as usize].intersect(ray) < f32::INFINITY),
        );
        if !missed {
            return true;
        }
        if sp == 0 {
            return false;
        }
        sp -= 1;
        // SAFETY: every entry below the old `sp` was written above.
        idx = unsafe { stack[sp].assume_init() };
    }
}

/// obvhs's lower bound on node distances (`cwbvh::node::EPSILON`, crate-private there).
#[cfg(target_arch = "x86_64")]
const NODE_EPSILON: f32 = 0.0001;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MeshBvh;
    use konstrukt_math::glam::Vec3A;
    use konstrukt_mesh::StandardPart;
    use std::sync::Arc;

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_accepts_the_same_children_as_obvhs() {
        let Some(avx2) = Avx2::detect() else {
            return; // nothing to compare on this CPU
        };
        let bvh = MeshBvh::build(Arc::new(StandardPart::Sphere.generate()));
        let mut seed = 1u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        let mut nonzero = 0;
        for _ in 0..500 {
            let o = Vec3A::new(next(), next(), next()) * 4.0;
            let d = (Vec3A::new(next(), next(), next()) - o * 0.1).normalize();
            let ray = Ray::new(o, d, 0.0, 2.0 + next());
            for node in bvh.nodes() {
                let oct = obvhs_octant(&d);
                let a = node.intersect_ray(&ray, oct);
                let b = avx2.hits(node, &ray, oct);
                assert_eq!(a, b);
                nonzero += (a != 0) as usize;
            }
        }
        assert!(nonzero > 100);
    }

    /// `cwbvh::ray_get_octant_inv4`, which obvhs keeps private.
    fn obvhs_octant(dir: &Vec3A) -> u32 {
        (if dir.x < 0.0 { 0 } else { 0x04040404 })
            | (if dir.y < 0.0 { 0 } else { 0x02020202 })
            | (if dir.z < 0.0 { 0 } else { 0x01010101 })
    }
}
