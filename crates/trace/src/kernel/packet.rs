//! Eight rays traced together with AVX2 (a 4×2 pixel block's primary rays, or their
//! shadow rays): one walk of the BVH for the packet, one decode and one sort per node,
//! and the triangle test done for all eight rays at once. The walks are compiled twice,
//! for AVX2 and for AVX-512, whose node test ([`Avx512Test`]) takes two rays at a time.
//!
//! Every ray keeps the arithmetic of the single-ray kernel: each active ray runs the
//! same 8-wide node test as [`super::slabs_avx2`] with its own range (on planes widened
//! once per node for the packet), and [`intersect8`] computes
//! the Möller–Trumbore test of [`RtTri::intersect`] lane by lane with the same operations
//! in the same order, so it gives the same bits. A node is visited for the rays that
//! entered it; an entry is skipped for the rays whose nearest hit lies before the
//! nearest entry of any of them. So an any-hit query gives exactly the single-ray
//! answer, and a closest-hit query the same nearest distance (the unit tests check
//! both on every ray of whole frames).

use super::{NODE_EPSILON, STACK, nearest_on_top};
use crate::triangle::{EDGE_TOLERANCE, RtTri};
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::ray::Ray;
use std::arch::x86_64::*;
use std::mem::MaybeUninit;

/// Bit `r` in every lane of `RAY_BIT[r]`: a ray's lanes in the child × ray bit matrix
/// that [`test_node`] gathers.
static RAY_BIT: [[u32; 8]; 8] = {
    let mut table = [[0u32; 8]; 8];
    let mut r = 0;
    while r < 8 {
        table[r] = [1 << r; 8];
        r += 1;
    }
    table
};

/// Up to eight rays in structure-of-arrays form, for [`intersect8`].
#[derive(Clone, Copy)]
pub(crate) struct Soa {
    ox: __m256,
    oy: __m256,
    oz: __m256,
    dx: __m256,
    dy: __m256,
    dz: __m256,
    tmin: __m256,
}

/// One field of eight rays as the lanes of a vector, lane `i` from `rays[i]`.
#[target_feature(enable = "avx2")]
#[inline]
fn column(rays: &[Ray; 8], f: fn(&Ray) -> f32) -> __m256 {
    _mm256_setr_ps(
        f(&rays[0]),
        f(&rays[1]),
        f(&rays[2]),
        f(&rays[3]),
        f(&rays[4]),
        f(&rays[5]),
        f(&rays[6]),
        f(&rays[7]),
    )
}

impl Soa {
    /// The rays' origins, directions and `tmin`, lane `i` from `rays[i]`.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn new(rays: &[Ray; 8]) -> Self {
        let col = |f: fn(&Ray) -> f32| column(rays, f);
        Self {
            ox: col(|r| r.origin.x),
            oy: col(|r| r.origin.y),
            oz: col(|r| r.origin.z),
            dx: col(|r| r.direction.x),
            dy: col(|r| r.direction.y),
            dz: col(|r| r.direction.z),
            tmin: col(|r| r.tmin),
        }
    }
}

/// [`RtTri::intersect`] for eight rays: per lane, whether the ray passes inside the
/// (widened) triangle at `t >= tmin` (all bits set) or not (zero), and `t`. The caller
/// compares `t` with its own `tmax`. Bit for bit the scalar test: glam's SSE `cross`
/// and `dot` (no fused multiply-add, sums left to right) written out per component.
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn intersect8(tri: &RtTri, r: &Soa) -> (__m256, __m256) {
    let s = _mm256_set1_ps;
    let (mul, add, sub) = (_mm256_mul_ps, _mm256_add_ps, _mm256_sub_ps);
    // c = v0 − o
    let cx = sub(s(tri.v0.x), r.ox);
    let cy = sub(s(tri.v0.y), r.oy);
    let cz = sub(s(tri.v0.z), r.oz);
    // d × c, in glam's operand order: x = d.y·c.z − c.y·d.z, and so on.
    let rx = sub(mul(r.dy, cz), mul(cy, r.dz));
    let ry = sub(mul(r.dz, cx), mul(cz, r.dx));
    let rz = sub(mul(r.dx, cy), mul(cx, r.dy));
    let dot = |ax: __m256, ay: __m256, az: __m256, b: konstrukt_math::glam::Vec3A| {
        add(add(mul(ax, s(b.x)), mul(ay, s(b.y))), mul(az, s(b.z)))
    };
    let inv_det = _mm256_div_ps(s(1.0), dot(r.dx, r.dy, r.dz, tri.ng));
    let u = mul(dot(rx, ry, rz, tri.e2), inv_det);
    let v = mul(dot(rx, ry, rz, tri.e1), inv_det);
    let w = sub(sub(s(1.0), u), v);
    let tol = s(-EDGE_TOLERANCE);
    let ge = |a: __m256, b: __m256| _mm256_cmp_ps::<_CMP_GE_OQ>(a, b);
    let inside = _mm256_and_ps(_mm256_and_ps(ge(u, tol), ge(v, tol)), ge(w, tol));
    let t = mul(
        add(
            add(mul(s(tri.ng.x), cx), mul(s(tri.ng.y), cy)),
            mul(s(tri.ng.z), cz),
        ),
        inv_det,
    );
    (_mm256_and_ps(inside, ge(t, r.tmin)), t)
}

/// [`super::widen`] per lane, with the same arithmetic.
#[target_feature(enable = "avx2")]
#[inline]
fn widen8(t: __m256) -> __m256 {
    _mm256_add_ps(t, _mm256_mul_ps(t, _mm256_set1_ps(super::TIE_MARGIN)))
}

/// The sign bits of `v`'s lanes.
#[target_feature(enable = "avx2")]
#[inline]
fn bits_of(v: __m256) -> u32 {
    _mm256_movemask_ps(v) as u32
}

/// All bits set in lane `i` where bit `i` of `lanes` is set.
#[target_feature(enable = "avx2")]
#[inline]
fn lane_mask(lanes: u32) -> __m256 {
    let bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    let set = _mm256_and_si256(_mm256_set1_epi32(lanes as i32), bits);
    _mm256_castsi256_ps(_mm256_cmpeq_epi32(set, bits))
}

/// A node's six arrays of quantised child planes as floats, in field order (`min_x`,
/// `max_x`, `min_y`, ...), widened once per node for all the rays of a packet, and its
/// origin and scale.
struct Planes {
    q: [__m256; 6],
    p: __m128,
    extent: __m128,
}

impl Planes {
    #[target_feature(enable = "avx2")]
    #[inline]
    fn new(node: &CwBvhNode) -> Self {
        const MIN_X: usize = std::mem::offset_of!(CwBvhNode, child_min_x);
        const _: () = assert!(std::mem::offset_of!(CwBvhNode, child_max_z) == MIN_X + 40);
        let base = node as *const CwBvhNode as *const u8;
        // SAFETY: every load lies inside the node (`repr(C)`, 80 bytes): the six
        // `[u8; 8]` plane arrays follow each other from `MIN_X`.
        let q = std::array::from_fn(|k| unsafe {
            _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(
                base.add(MIN_X + 8 * k) as *const __m128i,
            )))
        });
        let (p, extent) = head(node);
        Self { q, p, extent }
    }
}

/// A node's origin `p` and its scale per axis (`f32::from_bits(e << 23)`, as
/// `CwBvhNode::compute_extent`), from one 16-byte load.
#[target_feature(enable = "avx2")]
#[inline]
fn head(node: &CwBvhNode) -> (__m128, __m128) {
    const _: () = assert!(std::mem::offset_of!(CwBvhNode, e) == 12);
    // SAFETY: the node's first 16 bytes (`repr(C)`) are `p` (3 floats), `e` and `imask`.
    let head = unsafe { _mm_loadu_si128(node as *const CwBvhNode as *const __m128i) };
    let extent = _mm_slli_epi32::<23>(_mm_cvtepu8_epi32(_mm_srli_si128::<12>(head)));
    (_mm_castsi128_ps(head), _mm_castsi128_ps(extent))
}

/// The per-ray factors of the slab test at a node with origin `p` and scale `extent`:
/// `[a]` is `extent / d` along axis `a`, `[3 + a]` is `(p − o) / d`, lane `i` for ray
/// `i` (the same bits as each ray's own product).
#[target_feature(enable = "avx2")]
#[inline]
fn factors(packet: &Packet, p: __m128, extent: __m128) -> [[f32; 8]; 6] {
    let (mut pa, mut ea) = ([0f32; 4], [0f32; 4]);
    // SAFETY: each array holds 4 floats, and `adj[k]` 8.
    unsafe {
        _mm_storeu_ps(pa.as_mut_ptr(), p);
        _mm_storeu_ps(ea.as_mut_ptr(), extent);
    }
    let mut adj = [[0f32; 8]; 6];
    for a in 0..3 {
        let dir = _mm256_mul_ps(_mm256_set1_ps(ea[a]), packet.inv[a]);
        let org = _mm256_mul_ps(
            _mm256_sub_ps(_mm256_set1_ps(pa[a]), packet.org[a]),
            packet.inv[a],
        );
        // SAFETY: as above.
        unsafe {
            _mm256_storeu_ps(adj[a].as_mut_ptr(), dir);
            _mm256_storeu_ps(adj[3 + a].as_mut_ptr(), org);
        }
    }
    adj
}

/// What the packet node test needs of its rays: the axes each runs down (its choice
/// of near and far planes) and their origins and inverse directions per axis, lane `i`
/// from ray `i`, so that a node's per-ray factors are computed for all eight rays at
/// once.
pub(crate) struct Packet {
    /// Bit `r` of `neg[a]` is set where ray `r` runs down axis `a` (`direction < 0`, as
    /// [`super::RayPre::new`] chooses), so that its near plane there is the child's max.
    neg: [u32; 3],
    org: [__m256; 3],
    inv: [__m256; 3],
}

impl Packet {
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn new(rays: &[Ray; 8]) -> Self {
        let col = |f: fn(&Ray) -> f32| column(rays, f);
        let down = |d: __m256| {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(d, _mm256_setzero_ps())) as u32
        };
        Self {
            neg: [
                down(col(|r| r.direction.x)),
                down(col(|r| r.direction.y)),
                down(col(|r| r.direction.z)),
            ],
            org: [
                col(|r| r.origin.x),
                col(|r| r.origin.y),
                col(|r| r.origin.z),
            ],
            inv: [
                col(|r| r.inv_direction.x),
                col(|r| r.inv_direction.y),
                col(|r| r.inv_direction.z),
            ],
        }
    }

    /// Ray `r`'s near planes, as indices into the six plane arrays in field order
    /// (as [`super::slabs_avx2`] picks them): along axis `a` the min plane `2a`, or the max `2a + 1` where
    /// the ray runs down the axis.
    #[inline(always)]
    fn near_k(&self, r: usize) -> [usize; 3] {
        std::array::from_fn(|a| 2 * a + (self.neg[a] >> r & 1) as usize)
    }
}

/// For each ray in `lanes`, the node test of `node`: byte `c` of the result holds the
/// rays that enter child `c`, and lane `c` of the vector the nearest entry distance
/// among them (infinity where none).
///
/// Per ray it is [`super::slabs_avx2`] with the same operations in the same order, so
/// the same children and entry distances: the products `extent / d` and `(p − o) / d`
/// of that test are computed here for all eight rays at once (a lane of one product is
/// the same bits as the same product alone), and each ray's are broadcast from memory,
/// which costs no shuffles.
///
/// `octant` is the packet's shared choice of near planes ([`Packet::near_k`]) where all
/// its rays have the same one, so that the planes are chosen once per node.
///
/// # Safety
///
/// The CPU must have AVX2. (Not a `target_feature` function, so that it can be
/// inlined into the AVX2 walks that call it once per node.)
#[inline(always)]
unsafe fn test_node(
    node: &CwBvhNode,
    packet: &Packet,
    tmax: &[f32; 8],
    lanes: u32,
    octant: Option<[usize; 3]>,
) -> (u64, __m256) {
    // SAFETY: the caller promises AVX2, which is all the intrinsics below need besides
    // the bounds of the arrays they store to and load from (each holds what it reads or
    // writes: 4 floats, 8 floats, 8 lanes of 32 bits).
    unsafe {
        let inf = _mm256_set1_ps(f32::INFINITY);
        let planes = Planes::new(node);
        let adj = factors(packet, planes.p, planes.extent);
        // Lane `c`: the rays (bit `r` for ray `r`) that enter child `c`.
        let mut per_child = _mm256_setzero_si256();
        let mut near = inf;
        let mut m = lanes;
        // The far plane of an axis is the other one of its pair (`k ^ 1`).
        let chosen = octant.map(|n| (n.map(|k| planes.q[k]), n.map(|k| planes.q[k ^ 1])));
        while m != 0 {
            let r = m.trailing_zeros() as usize;
            m &= m - 1;
            let (qn, qf) = match &chosen {
                Some(c) => *c,
                None => {
                    let n = packet.near_k(r);
                    (n.map(|k| planes.q[k]), n.map(|k| planes.q[k ^ 1]))
                }
            };
            let plane = |q: __m256, axis: usize| {
                _mm256_add_ps(
                    _mm256_mul_ps(q, _mm256_set1_ps(adj[axis][r])),
                    _mm256_set1_ps(adj[3 + axis][r]),
                )
            };
            let tmin = _mm256_max_ps(
                _mm256_max_ps(plane(qn[0], 0), plane(qn[1], 1)),
                _mm256_max_ps(plane(qn[2], 2), _mm256_set1_ps(NODE_EPSILON)),
            );
            let tfar = _mm256_min_ps(
                _mm256_min_ps(plane(qf[0], 0), plane(qf[1], 1)),
                _mm256_min_ps(plane(qf[2], 2), _mm256_set1_ps(tmax[r])),
            );
            let entered = _mm256_cmp_ps::<_CMP_LE_OQ>(tmin, tfar);
            let bit = _mm256_loadu_si256(RAY_BIT[r].as_ptr() as *const __m256i);
            // No branch, no shift by a variable: which rays enter a node is hard to
            // predict, and a ray that enters nothing adds nothing.
            per_child = _mm256_or_si256(
                per_child,
                _mm256_and_si256(_mm256_castps_si256(entered), bit),
            );
            near = _mm256_min_ps(near, _mm256_blendv_ps(inf, tmin, entered));
        }
        // Lane `c` (at most 255) to byte `c`.
        let words = _mm_packus_epi32(
            _mm256_castsi256_si128(per_child),
            _mm256_extracti128_si256::<1>(per_child),
        );
        let bytes = _mm_packus_epi16(words, words);
        (_mm_cvtsi128_si64(bytes) as u64, near)
    }
}

/// A packet node test, as [`test_node`] defines it; the walks are generic over it.
trait NodeTest {
    /// [`test_node`]'s answer.
    ///
    /// # Safety
    ///
    /// The CPU must have the implementation's instruction set, and the caller must be
    /// compiled for it (the test is inlined into it).
    unsafe fn test(
        node: &CwBvhNode,
        packet: &Packet,
        tmax: &[f32; 8],
        lanes: u32,
        octant: Option<[usize; 3]>,
    ) -> (u64, __m256);
}

/// [`test_node`] itself: AVX2, one ray at a time.
struct Avx2Test;

impl NodeTest for Avx2Test {
    #[inline(always)]
    unsafe fn test(
        node: &CwBvhNode,
        packet: &Packet,
        tmax: &[f32; 8],
        lanes: u32,
        octant: Option<[usize; 3]>,
    ) -> (u64, __m256) {
        // SAFETY: the caller promises AVX2.
        unsafe { test_node(node, packet, tmax, lanes, octant) }
    }
}

/// [`test_node`] with AVX-512: two rays at a time, ray `2j` in the even lanes and ray
/// `2j + 1` in the odd lanes of 16-wide vectors whose lanes `2c` and `2c + 1` hold child
/// `c`. Per lane the operations of [`test_node`] in the same order, so the same bits.
struct Avx512Test;

impl NodeTest for Avx512Test {
    #[inline(always)]
    unsafe fn test(
        node: &CwBvhNode,
        packet: &Packet,
        tmax: &[f32; 8],
        lanes: u32,
        octant: Option<[usize; 3]>,
    ) -> (u64, __m256) {
        // SAFETY: the caller promises AVX-512F, AVX-512VL, AVX2 and BMI2.
        unsafe { test_node_x16(node, packet, tmax, lanes, octant) }
    }
}

/// Lanes `2c` and `2c + 1` of each of a node's six plane arrays (field order, as
/// [`Planes`]) as floats: child `c` for both rays of a pair.
///
/// # Safety
///
/// The CPU must have AVX-512F.
#[inline(always)]
unsafe fn planes_x16(node: &CwBvhNode) -> [__m512; 6] {
    const MIN_X: usize = std::mem::offset_of!(CwBvhNode, child_min_x);
    let base = node as *const CwBvhNode as *const u8;
    // SAFETY: the caller promises AVX-512F; each load reads one `[u8; 8]` plane array
    // inside the node (as in `Planes::new`).
    std::array::from_fn(|k| unsafe {
        let b = _mm_loadl_epi64(base.add(MIN_X + 8 * k) as *const __m128i);
        _mm512_cvtepi32_ps(_mm512_cvtepu8_epi32(_mm_unpacklo_epi8(b, b)))
    })
}

/// `v[r]` in the even lanes and `v[r + 1]` in the odd lanes (`r` even): one 8-byte
/// broadcast load.
///
/// # Safety
///
/// The CPU must have AVX-512F, and `r + 1 < 8`.
#[inline(always)]
unsafe fn pair(v: &[f32; 8], r: usize) -> __m512 {
    debug_assert!(r.is_multiple_of(2) && r + 1 < 8);
    // SAFETY: `v[r]` and `v[r + 1]` are the 8 bytes read.
    unsafe {
        let two = std::ptr::read_unaligned(v.as_ptr().add(r) as *const i64);
        _mm512_castsi512_ps(_mm512_set1_epi64(two))
    }
}

/// [`test_node`] two rays at a time (see [`Avx512Test`]).
///
/// # Safety
///
/// The CPU must have AVX-512F, AVX-512VL, AVX2 and BMI2.
#[inline(always)]
unsafe fn test_node_x16(
    node: &CwBvhNode,
    packet: &Packet,
    tmax: &[f32; 8],
    lanes: u32,
    octant: Option<[usize; 3]>,
) -> (u64, __m256) {
    // Even lanes (ray `r`), odd lanes (ray `r + 1`).
    const EVEN: u32 = 0x5555;
    const ODD: u32 = 0xaaaa;
    // SAFETY: the caller promises the instruction sets; `pair` reads inside its arrays
    // (`r` is even and below 8).
    unsafe {
        let q = planes_x16(node);
        let (p, extent) = head(node);
        let adj = factors(packet, p, extent);
        let eps = _mm512_set1_ps(NODE_EPSILON);
        let mut per_child = 0u64;
        let mut near = _mm512_set1_ps(f32::INFINITY);
        // The near and far planes per axis, chosen once per node where the rays share
        // them (the far plane is the other one of its pair, `k ^ 1`).
        let chosen = octant.map(|n| (n.map(|k| q[k]), n.map(|k| q[k ^ 1])));
        // Bit `r` (even) where ray `r` or `r + 1` is in `lanes`.
        let mut pairs = (lanes | lanes >> 1) & 0x55;
        while pairs != 0 {
            let r = pairs.trailing_zeros() as usize;
            pairs &= pairs - 1;
            let both = |bits: u32| ((EVEN * (bits & 1)) | (ODD * (bits >> 1 & 1))) as __mmask16;
            let live = both(lanes >> r);
            // Otherwise per pair: the max plane is the near one in the lanes of a ray
            // that runs down the axis.
            let (qn, qf): ([__m512; 3], [__m512; 3]) = match chosen {
                Some(c) => c,
                None => {
                    let down: [__mmask16; 3] = std::array::from_fn(|a| both(packet.neg[a] >> r));
                    (
                        std::array::from_fn(|a| {
                            _mm512_mask_blend_ps(down[a], q[2 * a], q[2 * a + 1])
                        }),
                        std::array::from_fn(|a| {
                            _mm512_mask_blend_ps(down[a], q[2 * a + 1], q[2 * a])
                        }),
                    )
                }
            };
            let plane = |q: __m512, axis: usize| {
                _mm512_add_ps(
                    _mm512_mul_ps(q, pair(&adj[axis], r)),
                    pair(&adj[3 + axis], r),
                )
            };
            let tmin = _mm512_max_ps(
                _mm512_max_ps(plane(qn[0], 0), plane(qn[1], 1)),
                _mm512_max_ps(plane(qn[2], 2), eps),
            );
            let tfar = _mm512_min_ps(
                _mm512_min_ps(plane(qf[0], 0), plane(qf[1], 1)),
                _mm512_min_ps(plane(qf[2], 2), pair(tmax, r)),
            );
            let entered = _mm512_mask_cmp_ps_mask::<_CMP_LE_OQ>(live, tmin, tfar);
            // Bit `2c + h` to bit `8c + r + h`: byte `c`, ray `r + h`.
            per_child |= _pdep_u64(entered as u64, 0x0303_0303_0303_0303 << r);
            near = _mm512_mask_min_ps(near, entered, near, tmin);
        }
        // Child `c`'s nearest entry over both lanes of the pairs, then lane `2c` to `c`.
        let near = _mm512_min_ps(near, _mm512_permute_ps::<0b10_11_00_01>(near));
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 0, 0, 0, 0, 0, 0, 0, 0);
        (
            per_child,
            _mm512_castps512_ps256(_mm512_permutexvar_ps(even, near)),
        )
    }
}

/// The near planes all rays in `lanes` share, if they do (see [`test_node`]).
#[inline(always)]
fn shared_octant(packet: &Packet, lanes: u32) -> Option<[usize; 3]> {
    let mut out = [0; 3];
    for (a, k) in out.iter_mut().enumerate() {
        let down = packet.neg[a] & lanes;
        *k = match down {
            0 => 2 * a,
            _ if down == lanes => 2 * a + 1,
            _ => return None,
        };
    }
    Some(out)
}

/// From how many triangles on (16 MiB of them) the closest-hit walk prefetches a
/// node's leaf triangles ([`prefetch_leaf_tris`]). On spheres:144 (1 M triangles) the
/// prefetch took 7–8 % off a frame; on meshes whose triangles stay in the caches
/// (the bunny, spheres:16: 4–8 MiB) it only cost its instructions, 2–3 % of a frame.
const PREFETCH_FROM: usize = 1 << 18;

/// Asks for the first cache line of each triangle of `node`'s leaf children (an
/// [`RtTri`] is a line long), so that they arrive while the node test runs: on a
/// million triangles the first load of a leaf's triangle was the closest-hit walk's
/// hottest instruction.
#[inline(always)]
fn prefetch_leaf_tris(node: &CwBvhNode, tris: &[RtTri]) {
    let start = node.primitive_base_idx as usize;
    if let Some(block) = tris.get(start..start + leaf_tri_count(node) as usize) {
        for t in block {
            // SAFETY: SSE is part of x86-64, and a prefetch reads nothing the
            // program sees.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(t as *const RtTri as *const i8) };
        }
    }
}

/// How many triangles the leaf children of `node` hold together (they lie from
/// `primitive_base_idx` on). A leaf child's meta byte holds its count in unary in the
/// top three bits; an interior child's top bits are `001`, one for each bit of `imask`.
#[inline(always)]
fn leaf_tri_count(node: &CwBvhNode) -> u32 {
    let meta = u64::from_le_bytes(node.child_meta);
    (meta & 0xe0e0_e0e0_e0e0_e0e0)
        .count_ones()
        .saturating_sub(node.imask.count_ones())
}

/// The node index of interior child `c` of `node` (`Ok`), or the triangle slots of a
/// leaf child (`Err`).
#[inline(always)]
fn child(node: &CwBvhNode, c: usize) -> Result<u32, std::ops::Range<u32>> {
    let meta = node.child_meta[c] as u32;
    let low = meta & 31;
    if low >= 24 {
        // Interior children are stored in slot order from `child_base_idx`.
        let rank = (node.imask as u32 & ((1u32 << (low - 24)) - 1)).count_ones();
        Ok(node.child_base_idx + rank)
    } else {
        let start = node.primitive_base_idx + low;
        Err(start..start + (meta >> 5).count_ones())
    }
}

/// The closest hit of each ray in `active` (bit `i` for `rays[i]`): distance and
/// triangle slot, as [`super::closest_avx2`] finds it for that ray alone, except
/// perhaps for the rays of the second result, which met a tie (see
/// [`super::Kernel::closest8`]).
#[target_feature(enable = "avx2")]
pub(crate) fn closest8_avx2(
    nodes: &[CwBvhNode],
    tris: &[RtTri],
    rays: &[Ray; 8],
    active: u8,
) -> ([Option<(f32, u32)>; 8], u8) {
    closest8::<Avx2Test>(nodes, tris, rays, active)
}

/// [`closest8_avx2`] with the AVX-512 node test and compiled for AVX-512: the same
/// answers.
#[target_feature(enable = "avx2,avx512f,avx512vl,bmi2")]
pub(crate) fn closest8_avx512(
    nodes: &[CwBvhNode],
    tris: &[RtTri],
    rays: &[Ray; 8],
    active: u8,
) -> ([Option<(f32, u32)>; 8], u8) {
    closest8::<Avx512Test>(nodes, tris, rays, active)
}

/// [`closest8_avx2`] with the node test `T`. (`#[inline]`, and called from one place
/// for each `T`, so that it is compiled into that caller with the caller's
/// instruction set.)
#[target_feature(enable = "avx2")]
#[inline]
fn closest8<T: NodeTest>(
    nodes: &[CwBvhNode],
    tris: &[RtTri],
    rays: &[Ray; 8],
    active: u8,
) -> ([Option<(f32, u32)>; 8], u8) {
    let far_tris = tris.len() >= PREFETCH_FROM;
    let packet = Packet::new(rays);
    let soa = Soa::new(rays);
    let octant = shared_octant(&packet, active as u32);
    let mut tmax = _mm256_setr_ps(
        rays[0].tmax,
        rays[1].tmax,
        rays[2].tmax,
        rays[3].tmax,
        rays[4].tmax,
        rays[5].tmax,
        rays[6].tmax,
        rays[7].tmax,
    );
    let mut best = [u32::MAX; 8];
    let mut ties = 0u32;
    let inf = _mm256_set1_ps(f32::INFINITY);
    // Entries: node, the rays that entered it, their nearest entry distance. Not
    // zeroed: only entries below `sp` are read.
    let mut stack = [const { MaybeUninit::<(u32, u32, f32)>::uninit() }; STACK];
    let mut sp = 0usize;
    let (mut idx, mut lanes) = (0u32, active as u32);
    'walk: loop {
        let node = &nodes[idx as usize];
        if far_tris {
            prefetch_leaf_tris(node, tris);
        }
        // Nodes are culled a margin beyond the nearest hit, so that a tie is met even
        // where a node's entry distance rounds past the hit on its face.
        let mut far = [0f32; 8];
        // SAFETY: `far` holds 8 floats.
        unsafe { _mm256_storeu_ps(far.as_mut_ptr(), widen8(tmax)) };
        // SAFETY: the caller runs this with `T`'s instruction set.
        let (per_child, near) = unsafe { T::test(node, &packet, &far, lanes, octant) };
        let mut near_c = [0f32; 8];
        // SAFETY: `near_c` holds 8 floats.
        unsafe { _mm256_storeu_ps(near_c.as_mut_ptr(), near) };
        let first = sp;
        let mut cols = per_child;
        while cols != 0 {
            let c = cols.trailing_zeros() as usize / 8;
            let rl = ((per_child >> (8 * c)) & 0xff) as u32;
            cols &= !(0xffu64 << (8 * c));
            match child(node, c) {
                Ok(next) => {
                    stack[sp] = MaybeUninit::new((next, rl, near_c[c]));
                    sp += 1;
                }
                Err(slots) => {
                    let lm = lane_mask(rl);
                    for k in slots {
                        let (valid, t) = intersect8(&tris[k as usize], &soa);
                        let hit = _mm256_and_ps(valid, lm);
                        // About as near as the best so far (or as `tmax`): where
                        // they are equal, which one wins depends on the order they
                        // are met in.
                        let close = _mm256_and_ps(
                            _mm256_cmp_ps::<_CMP_LE_OQ>(t, widen8(tmax)),
                            _mm256_cmp_ps::<_CMP_LE_OQ>(tmax, widen8(t)),
                        );
                        ties |= bits_of(_mm256_and_ps(
                            hit,
                            _mm256_and_ps(close, _mm256_cmp_ps::<_CMP_LT_OQ>(t, inf)),
                        ));
                        let upd = _mm256_and_ps(hit, _mm256_cmp_ps::<_CMP_LT_OQ>(t, tmax));
                        let mut bits = _mm256_movemask_ps(upd) as u32;
                        if bits != 0 {
                            tmax = _mm256_blendv_ps(tmax, t, upd);
                            while bits != 0 {
                                best[bits.trailing_zeros() as usize] = k;
                                bits &= bits - 1;
                            }
                        }
                    }
                }
            }
        }
        // SAFETY: every entry below `sp` was written above.
        unsafe { nearest_on_top(&mut stack[..sp], first, |e| e.2) };
        loop {
            if sp == 0 {
                break 'walk;
            }
            sp -= 1;
            // SAFETY: as above.
            let (next, rl, t) = unsafe { stack[sp].assume_init() };
            // The rays whose nearest hit is not before every ray's entry.
            let keep =
                _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(widen8(tmax), _mm256_set1_ps(t)))
                    as u32
                    & rl;
            if keep != 0 {
                idx = next;
                lanes = keep;
                break;
            }
        }
    }
    let mut far = [0f32; 8];
    // SAFETY: `far` holds 8 floats.
    unsafe { _mm256_storeu_ps(far.as_mut_ptr(), tmax) };
    let hits = std::array::from_fn(|i| {
        (active >> i & 1 == 1 && best[i] != u32::MAX).then_some((far[i], best[i]))
    });
    (hits, (ties & active as u32) as u8)
}

/// [`super::Kernel::walk8`]: the rays walk the BVH together, nearest entry first, a
/// node for the rays that entered it and are not finished, an entry skipped for the
/// rays whose `tmax` has come to lie before it.
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn walk8_avx2(
    nodes: &[CwBvhNode],
    rays: &[Ray; 8],
    active: u8,
    tmax: &mut [f32; 8],
    leaf: impl super::Leaf8,
) {
    walk8::<Avx2Test>(nodes, rays, active, tmax, leaf)
}

/// [`walk8_avx2`] with the AVX-512 node test and compiled for AVX-512: the same leaves
/// for the same rays.
#[target_feature(enable = "avx2,avx512f,avx512vl,bmi2")]
#[inline]
pub(crate) fn walk8_avx512(
    nodes: &[CwBvhNode],
    rays: &[Ray; 8],
    active: u8,
    tmax: &mut [f32; 8],
    leaf: impl super::Leaf8,
) {
    walk8::<Avx512Test>(nodes, rays, active, tmax, leaf)
}

/// [`walk8_avx2`] with the node test `T` (inlined into its caller, as [`closest8`]).
#[target_feature(enable = "avx2")]
#[inline]
fn walk8<T: NodeTest>(
    nodes: &[CwBvhNode],
    rays: &[Ray; 8],
    active: u8,
    tmax: &mut [f32; 8],
    mut leaf: impl super::Leaf8,
) {
    if nodes.is_empty() || active == 0 {
        return;
    }
    let packet = Packet::new(rays);
    let octant = shared_octant(&packet, active as u32);
    let mut done = 0u32;
    let mut stack = [const { MaybeUninit::<(u32, u32, f32)>::uninit() }; STACK];
    let mut sp = 0usize;
    let (mut idx, mut lanes) = (0u32, active as u32);
    loop {
        let node = &nodes[idx as usize];
        // SAFETY: the caller runs this with `T`'s instruction set.
        let (per_child, near) = unsafe { T::test(node, &packet, tmax, lanes, octant) };
        let mut near_c = [0f32; 8];
        // SAFETY: `near_c` holds 8 floats.
        unsafe { _mm256_storeu_ps(near_c.as_mut_ptr(), near) };
        let first = sp;
        let mut cols = per_child;
        while cols != 0 {
            let c = cols.trailing_zeros() as usize / 8;
            let rl = ((per_child >> (8 * c)) & 0xff) as u32 & !done;
            cols &= !(0xffu64 << (8 * c));
            if rl == 0 {
                continue;
            }
            match child(node, c) {
                Ok(next) => {
                    stack[sp] = MaybeUninit::new((next, rl, near_c[c]));
                    sp += 1;
                }
                Err(slots) => {
                    for k in slots {
                        // Only the rays whose range still reaches the leaf's box.
                        let reach = rl & !done & reaching(tmax, near_c[c]);
                        if reach != 0 {
                            done |= leaf(k, reach as u8, tmax) as u32;
                        }
                    }
                    if active as u32 & !done == 0 {
                        return;
                    }
                }
            }
        }
        // SAFETY: every entry below `sp` was written above.
        unsafe { nearest_on_top(&mut stack[..sp], first, |e| e.2) };
        loop {
            if sp == 0 {
                return;
            }
            sp -= 1;
            // SAFETY: as above.
            let (next, rl, t) = unsafe { stack[sp].assume_init() };
            let keep = rl & !done & reaching(tmax, t);
            if keep != 0 {
                idx = next;
                lanes = keep;
                break;
            }
        }
    }
}

/// The rays whose `tmax` is not before `t` (bit `i` for ray `i`).
#[inline(always)]
fn reaching(tmax: &[f32; 8], t: f32) -> u32 {
    let mut m = 0;
    for (i, &f) in tmax.iter().enumerate() {
        m |= ((f >= t) as u32) << i;
    }
    m
}

/// The rays in `active` that something blocks within their range (bit `i` for
/// `rays[i]`), exactly as [`super::occluded_avx2`] answers for each alone.
#[target_feature(enable = "avx2")]
pub(crate) fn occluded8_avx2(
    nodes: &[CwBvhNode],
    tris: &[RtTri],
    rays: &[Ray; 8],
    active: u8,
) -> u8 {
    occluded8::<Avx2Test>(nodes, tris, rays, active)
}

/// [`occluded8_avx2`] with the AVX-512 node test and compiled for AVX-512: the same
/// answers.
#[target_feature(enable = "avx2,avx512f,avx512vl,bmi2")]
pub(crate) fn occluded8_avx512(
    nodes: &[CwBvhNode],
    tris: &[RtTri],
    rays: &[Ray; 8],
    active: u8,
) -> u8 {
    occluded8::<Avx512Test>(nodes, tris, rays, active)
}

/// [`occluded8_avx2`] with the node test `T` (inlined into its caller, as
/// [`closest8`]).
#[target_feature(enable = "avx2")]
#[inline]
fn occluded8<T: NodeTest>(nodes: &[CwBvhNode], tris: &[RtTri], rays: &[Ray; 8], active: u8) -> u8 {
    let active = active as u32;
    let packet = Packet::new(rays);
    let soa = Soa::new(rays);
    let octant = shared_octant(&packet, active);
    let far: [f32; 8] = std::array::from_fn(|i| rays[i].tmax);
    // SAFETY: `far` holds 8 floats.
    let tmax = unsafe { _mm256_loadu_ps(far.as_ptr()) };
    let mut done = 0u32;
    let mut stack = [const { MaybeUninit::<(u32, u32, f32)>::uninit() }; STACK];
    let mut sp = 0usize;
    let (mut idx, mut lanes) = (0u32, active);
    loop {
        let node = &nodes[idx as usize];
        // SAFETY: the caller runs this with `T`'s instruction set.
        let (per_child, near) = unsafe { T::test(node, &packet, &far, lanes, octant) };
        let mut near_c = [0f32; 8];
        // SAFETY: `near_c` holds 8 floats.
        unsafe { _mm256_storeu_ps(near_c.as_mut_ptr(), near) };
        let first = sp;
        let mut cols = per_child;
        while cols != 0 {
            let c = cols.trailing_zeros() as usize / 8;
            let mut rl = ((per_child >> (8 * c)) & 0xff) as u32 & !done;
            cols &= !(0xffu64 << (8 * c));
            if rl == 0 {
                continue;
            }
            match child(node, c) {
                Ok(next) => {
                    stack[sp] = MaybeUninit::new((next, rl, near_c[c]));
                    sp += 1;
                }
                Err(slots) => {
                    for k in slots {
                        let (valid, t) = intersect8(&tris[k as usize], &soa);
                        let hit = _mm256_and_ps(valid, _mm256_cmp_ps::<_CMP_LE_OQ>(t, tmax));
                        let bits = _mm256_movemask_ps(hit) as u32 & rl;
                        done |= bits;
                        rl &= !bits;
                        if rl == 0 {
                            break;
                        }
                    }
                    if active & !done == 0 {
                        return done as u8;
                    }
                }
            }
        }
        // Nearest on top, as for closest hits: an occluder near the ray's origin (the
        // surface's own neighbourhood) is found sooner.
        // SAFETY: every entry below `sp` was written above.
        unsafe { nearest_on_top(&mut stack[..sp], first, |e| e.2) };
        loop {
            if sp == 0 {
                return done as u8;
            }
            sp -= 1;
            // SAFETY: every entry below the old `sp` was written above.
            let (next, rl, _) = unsafe { stack[sp].assume_init() };
            if rl & !done != 0 {
                idx = next;
                lanes = rl & !done;
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MeshBvh;
    use crate::kernel::{Avx2, Avx512, Kernel, RayPre};
    use konstrukt_math::glam::{Vec3, Vec3A};
    use konstrukt_mesh::{Mesh, StandardPart, load_obj};
    use std::path::Path;
    use std::sync::Arc;

    /// A small deterministic generator (an LCG), so failures reproduce.
    struct Rng(u32);

    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (self.0 >> 8) as f32 / (1u32 << 24) as f32
        }

        fn vec(&mut self, scale: f32) -> Vec3A {
            Vec3A::new(self.next() - 0.5, self.next() - 0.5, self.next() - 0.5) * scale
        }
    }

    /// `intersect8` of lane `i` as the scalar test reports it: `t` or infinity.
    fn lanes(tri: &RtTri, rays: &[Ray; 8]) -> [f32; 8] {
        assert!(Avx2::detect().is_some());
        // SAFETY: the CPU has AVX2 (asserted).
        unsafe {
            let (valid, t) = intersect8(tri, &Soa::new(rays));
            let mut v = [0f32; 8];
            let mut ts = [0f32; 8];
            _mm256_storeu_ps(v.as_mut_ptr(), valid);
            _mm256_storeu_ps(ts.as_mut_ptr(), t);
            std::array::from_fn(|i| {
                let tmax = rays[i].tmax;
                if v[i].to_bits() != 0 && ts[i] <= tmax {
                    ts[i]
                } else {
                    f32::INFINITY
                }
            })
        }
    }

    #[test]
    fn the_eight_wide_triangle_test_is_the_scalar_one_bit_for_bit() {
        if Avx2::detect().is_none() {
            return; // nothing to compare on this CPU
        }
        let mut rng = Rng(7);
        let mut hits = 0;
        let mut check = |tri: &RtTri, rays: &[Ray; 8]| {
            let got = lanes(tri, rays);
            for (ray, t) in rays.iter().zip(got) {
                let want = tri.intersect(ray);
                assert_eq!(t.to_bits(), want.to_bits(), "{tri:?} {ray:?}");
                hits += (want < f32::INFINITY) as usize;
            }
        };
        // Random triangles and rays aimed near them.
        for _ in 0..2000 {
            let (a, b, c) = (rng.vec(2.0), rng.vec(2.0), rng.vec(2.0));
            let tri = RtTri::new(a.into(), b.into(), c.into());
            // Towards points in and just around the triangle.
            let rays: [Ray; 8] = std::array::from_fn(|_| {
                let o = rng.vec(8.0);
                let (u, v) = (rng.next() * 1.2 - 0.1, rng.next() * 1.2 - 0.1);
                let target = a + (b - a) * u + (c - a) * v * (1.0 - u);
                let d = (target - o).normalize();
                Ray::new(o, d, rng.next() * 0.5, 1.0 + rng.next() * 10.0)
            });
            check(&tri, &rays);
        }
        // Edge cases: through a corner and along edges, in the triangle's plane
        // (determinant zero), a degenerate triangle, and hits before `tmin`.
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let flat = RtTri::new(a, b, c);
        let line = RtTri::new(a, Vec3::X, Vec3::X * 2.0);
        let down = Vec3A::NEG_Z;
        let rays = [
            Ray::new(Vec3A::new(0.0, 0.0, 1.0), down, 0.0, f32::INFINITY),
            Ray::new(Vec3A::new(0.5, 0.0, 1.0), down, 0.0, f32::INFINITY),
            Ray::new(Vec3A::new(0.5, 0.5, 1.0), down, 0.0, f32::INFINITY),
            Ray::new(Vec3A::new(1.0, 0.0, 1.0), down, 0.0, f32::INFINITY),
            Ray::new(Vec3A::new(-1.0, 0.25, 0.0), Vec3A::X, 0.0, f32::INFINITY),
            Ray::new(Vec3A::new(0.2, 0.2, 1.0), down, 2.0, f32::INFINITY),
            Ray::new(Vec3A::new(0.2, 0.2, 1.0), down, 0.0, 0.5),
            Ray::new(Vec3A::new(0.2, 0.2, -1.0), Vec3A::Z, 0.0, 1.0),
        ];
        check(&flat, &rays);
        check(&line, &rays);
        assert!(hits > 5000, "{hits}");
    }

    /// The count of a node's leaf triangles that the closest-hit walk prefetches is
    /// the sum of its leaf children's counts, and they are the slots from
    /// `primitive_base_idx` on, on every node of the teapot and of a 90×90 UV sphere.
    #[test]
    fn the_prefetched_block_is_the_nodes_leaf_triangles() {
        for mesh in [teapot(), Arc::new(konstrukt_mesh::uv_sphere(1.0, 90, 90))] {
            let bvh = MeshBvh::build(mesh);
            let mut leaves = 0;
            for node in bvh.nodes() {
                let mut count = 0;
                let mut ends = node.primitive_base_idx;
                for c in 0..8 {
                    if node.child_meta[c] == 0 {
                        continue;
                    }
                    if let Err(slots) = child(node, c) {
                        count += slots.len() as u32;
                        ends = ends.max(slots.end);
                        leaves += 1;
                    }
                }
                assert_eq!(leaf_tri_count(node), count, "{node:?}");
                if count > 0 {
                    assert_eq!(ends, node.primitive_base_idx + count, "{node:?}");
                }
            }
            assert!(leaves > 500, "{leaves}");
        }
    }

    /// The packet node test against the single-ray one (`slabs_avx2`) ray by ray, on
    /// every node of the teapot: packets of rays running the same way along every axis
    /// (the planes chosen once per node) and of unrelated rays, some lanes switched off,
    /// with their own ranges.
    #[test]
    fn the_packet_node_test_is_the_single_ray_one() {
        if Avx2::detect().is_none() {
            return; // nothing to compare on this CPU
        }
        let bvh = MeshBvh::build(teapot());
        let mut rng = Rng(11);
        let (mut entered, mut shared, mut x16_nodes) = (0, 0, 0);
        for round in 0..120 {
            let rays: [Ray; 8] = if round % 2 == 0 {
                // A bundle from one corner towards the middle: one octant.
                let o = Vec3A::new(-20.0, 15.0, 25.0) + rng.vec(2.0);
                std::array::from_fn(|_| {
                    let d = (rng.vec(8.0) - o).normalize();
                    Ray::new(o, d, 0.0, 20.0 + rng.next() * 30.0)
                })
            } else {
                std::array::from_fn(|_| {
                    let o = rng.vec(40.0);
                    let d = (rng.vec(4.0) - o * 0.05).normalize();
                    Ray::new(o, d, 0.0, 5.0 + rng.next() * 40.0)
                })
            };
            let lanes = if round % 3 == 0 {
                (rng.next() * 255.0) as u32 + 1
            } else {
                0xff
            };
            let tmax: [f32; 8] = std::array::from_fn(|i| rays[i].tmax);
            // SAFETY: the CPU has AVX2 (checked above).
            let packet = unsafe { Packet::new(&rays) };
            let octant = shared_octant(&packet, lanes);
            shared += octant.is_some() as usize;
            const MIN_X: usize = std::mem::offset_of!(CwBvhNode, child_min_x);
            for (r, ray) in rays.iter().enumerate() {
                let single = RayPre::new(ray).near.map(|o| (o - MIN_X) / 8);
                assert_eq!(packet.near_k(r), single);
                if lanes >> r & 1 == 1 {
                    assert!(octant.is_none_or(|o| o == single));
                }
            }
            for node in bvh.nodes() {
                let (mut want_children, mut want_near) = (0u64, [f32::INFINITY; 8]);
                for r in (0..8).filter(|r| lanes >> r & 1 == 1) {
                    let mut t = [0f32; 8];
                    // SAFETY: the CPU has AVX2; `t` holds 8 floats.
                    let mask = unsafe {
                        let (mask, tmin) =
                            super::super::slabs_avx2(node, &RayPre::new(&rays[r]), tmax[r]);
                        _mm256_storeu_ps(t.as_mut_ptr(), tmin);
                        mask
                    };
                    for c in (0..8).filter(|c| mask >> c & 1 == 1) {
                        want_children |= 1 << (8 * c + r);
                        // `_mm256_min_ps`: the second operand unless the first is less.
                        if want_near[c] >= t[c] {
                            want_near[c] = t[c];
                        }
                    }
                }
                let mut near = [0f32; 8];
                // SAFETY: the CPU has AVX2; `near` holds 8 floats.
                let children = unsafe {
                    let (children, v) = test_node(node, &packet, &tmax, lanes, octant);
                    _mm256_storeu_ps(near.as_mut_ptr(), v);
                    children
                };
                assert_eq!(children, want_children);
                assert_eq!(near.map(f32::to_bits), want_near.map(f32::to_bits));
                entered += (children != 0) as usize;
                if let Some(avx512) = Avx512::detect() {
                    let (children, near) = x16(avx512, node, &packet, &tmax, lanes, octant);
                    assert_eq!(children, want_children, "AVX-512");
                    assert_eq!(
                        near.map(f32::to_bits),
                        want_near.map(f32::to_bits),
                        "AVX-512"
                    );
                    x16_nodes += 1;
                }
            }
        }
        assert!(entered > 200 && shared >= 60, "{entered} {shared}");
        assert!(
            Avx512::detect().is_none() || x16_nodes > 1000,
            "{x16_nodes}"
        );
    }

    /// [`test_node_x16`]'s children and nearest entries, `proof` that the CPU can run it.
    fn x16(
        proof: Avx512,
        node: &CwBvhNode,
        packet: &Packet,
        tmax: &[f32; 8],
        lanes: u32,
        octant: Option<[usize; 3]>,
    ) -> (u64, [f32; 8]) {
        #[target_feature(enable = "avx2,avx512f,avx512vl,bmi2")]
        fn run(
            node: &CwBvhNode,
            packet: &Packet,
            tmax: &[f32; 8],
            lanes: u32,
            octant: Option<[usize; 3]>,
        ) -> (u64, [f32; 8]) {
            // SAFETY: compiled for what the test needs, which the caller has.
            let (children, v) = unsafe { test_node_x16(node, packet, tmax, lanes, octant) };
            let mut near = [0f32; 8];
            // SAFETY: `near` holds 8 floats.
            unsafe { _mm256_storeu_ps(near.as_mut_ptr(), v) };
            (children, near)
        }
        let _ = proof;
        // SAFETY: `proof` exists, so the CPU has AVX-512F, AVX-512VL, AVX2 and BMI2.
        unsafe { run(node, packet, tmax, lanes, octant) }
    }

    fn teapot() -> Arc<Mesh> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/trace/teapot.obj");
        Arc::new(load_obj(&path).expect("the teapot loads"))
    }

    /// The packet queries against the single-ray ones (the oracle), for every ray of a
    /// pinhole frame in 4×2 blocks, with some lanes switched off, and for the shadow
    /// rays of the hits; then for packets of unrelated random rays.
    fn packets_agree_with_single_rays(mesh: Arc<Mesh>) {
        let Some(avx2) = Avx2::detect() else {
            return; // nothing to compare on this CPU
        };
        let bvh = MeshBvh::build(mesh);
        packets_of(avx2, avx2, &bvh);
        if let Some(avx512) = Avx512::detect() {
            packets_of(avx512, avx2, &bvh);
        }
    }

    /// [`packets_agree_with_single_rays`] for the packets of `kernel` against the single
    /// rays of `single`.
    fn packets_of(kernel: impl Kernel, single: Avx2, bvh: &MeshBvh) {
        let avx2 = single;
        let b = bvh.bounds();
        let (centre, size) = ((b.min + b.max) * 0.5, (b.max - b.min).length());
        let eye = centre + Vec3A::new(0.3, 0.45, 0.85) * size;
        let light = centre + Vec3A::new(-0.9, 0.8, 0.2) * size;
        let forward = (centre - eye).normalize();
        let right = forward.cross(Vec3A::Y).normalize();
        let up = right.cross(forward);
        let (w, h) = (96usize, 64usize);
        let mut rng = Rng(3);
        let (mut hits, mut blocked, mut blocks) = (0, 0, 0);
        let compare = |rays: &[Ray; 8], active: u8, hits: &mut usize, blocked: &mut usize| {
            let got = bvh.closest8_with(kernel, rays, active);
            let mut shadows = *rays;
            let mut lit = 0u8;
            for i in 0..8 {
                let want = (active >> i & 1 == 1)
                    .then(|| bvh.closest_with(avx2, &rays[i]))
                    .flatten();
                assert_eq!(got[i], want, "lane {i} of {rays:?}");
                if let Some((t, _)) = want {
                    *hits += 1;
                    let p = rays[i].origin + rays[i].direction * t * 0.999;
                    let to = light - p;
                    shadows[i] = Ray::new(p, to.normalize(), 0.0, to.length());
                    lit |= 1 << i;
                }
            }
            let got = bvh.occluded8_with(kernel, &shadows, lit);
            for (i, shadow) in shadows.iter().enumerate() {
                let want = lit >> i & 1 == 1 && bvh.occluded_with(avx2, shadow);
                assert_eq!(got >> i & 1 == 1, want, "shadow lane {i}: {shadow:?}");
                *blocked += want as usize;
            }
        };
        for y in (0..h).step_by(2) {
            for x in (0..w).step_by(4) {
                let rays: [Ray; 8] = std::array::from_fn(|i| {
                    let sx = ((x + i % 4) as f32 + 0.5) / w as f32 * 2.0 - 1.0;
                    let sy = 1.0 - ((y + i / 4) as f32 + 0.5) / h as f32 * 2.0;
                    let d = (forward + right * sx * 0.6 + up * sy * 0.4).normalize();
                    Ray::new(eye, d, 0.0, f32::INFINITY)
                });
                // Every fourth block has random lanes off.
                blocks += 1;
                let active = if blocks % 4 == 0 {
                    (rng.next() * 256.0) as u8
                } else {
                    0xff
                };
                compare(&rays, active, &mut hits, &mut blocked);
            }
        }
        for _ in 0..300 {
            let rays: [Ray; 8] = std::array::from_fn(|_| {
                let o = centre + rng.vec(size * 1.5);
                let target = centre + rng.vec(size * 0.5);
                Ray::new(o, (target - o).normalize(), 0.0, f32::INFINITY)
            });
            compare(&rays, 0xff, &mut hits, &mut blocked);
        }
        assert!(
            hits > 1000 && blocked > 50,
            "{hits} hits, {blocked} blocked"
        );
    }

    #[test]
    fn packets_agree_with_single_rays_on_the_teapot() {
        packets_agree_with_single_rays(teapot());
    }

    /// A mesh above [`PREFETCH_FROM`], so that the walk that prefetches its leaf
    /// triangles is the one compared.
    #[test]
    fn packets_agree_with_single_rays_on_a_mesh_they_prefetch() {
        let mesh = konstrukt_mesh::uv_sphere(1.0, 370, 370);
        assert!(
            mesh.indices.len() >= PREFETCH_FROM,
            "{}",
            mesh.indices.len()
        );
        packets_agree_with_single_rays(Arc::new(mesh));
    }

    #[test]
    fn packets_agree_with_single_rays_on_standard_parts() {
        for part in [
            StandardPart::Sphere,
            StandardPart::Cube,
            StandardPart::Cylinder,
        ] {
            packets_agree_with_single_rays(Arc::new(part.generate()));
        }
    }
}
