//! The bottom level's build: a large mesh's triangles split into a few parts at the
//! median of their centres, each part built by PLOC (with obvhs's reinsertion) as its
//! own rayon task, the parts joined under binary nodes and the whole made into one
//! CWBVH by [`crate::convert`].
//!
//! obvhs's PLOC is serial below 300,000 primitives (its merge passes) and its CWBVH
//! conversion is serial at any size, so on two cores one mesh kept one core busy. The
//! parts are fixed by the mesh alone (the same split on any number of threads), so the
//! BVH, and with it every picture, is the same on one core or many.
//!
//! The PLOC of the settings in use ([`crate::BUILD_PARAMS`]) is done here, node for
//! node as obvhs does it (tested against its builder) but over smaller records and
//! with a radix sort; other settings go to obvhs's builder. The working buffers of a
//! build are kept for the next ([`Scratch`]).

use crate::convert::FlatBuffers;
use konstrukt_math::glam::{DVec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::reinsertion::ReinsertionOptimizer;
use obvhs::bvh2::{Bvh2, DEFAULT_MAX_STACK_DEPTH};
use obvhs::ploc::morton::morton_encode_u64_unorm;
use obvhs::ploc::{PlocBuilder, PlocSearchDistance, SortPrecision};
use rayon::prelude::*;
use std::sync::Mutex;

/// Parts are at least this many triangles; smaller meshes are built in one piece, as
/// obvhs builds them.
pub(crate) const MIN_PART: usize = 16_384;
/// At most `2^MAX_SPLITS` parts: four keep two cores busy while one part finishes.
const MAX_SPLITS: u32 = 2;
/// From this many triangles the split's keys and centres are computed in parallel (in
/// tasks of at least [`PAR_SPLIT_TASK`]): the first split is otherwise a serial phase
/// of the build, with one core idle.
const PAR_SPLIT: usize = 1 << 16;
/// The fewest triangles a task of the split's parallel passes takes.
const PAR_SPLIT_TASK: usize = 16_384;
/// At most this many sets of buffers are kept for later builds (one for each build
/// running at the same time, as the scene's parts are built).
const MAX_KEPT: usize = 16;
/// The most memory the kept sets may hold together, by [`Scratch::bytes`]' estimate:
/// a set for a mesh of a million triangles, or many for the parts of a model.
const MAX_KEPT_BYTES: usize = 512 << 20;
/// About how much a set of buffers holds per triangle of the mesh it last built
/// (measured on the benchmark's meshes).
const BYTES_PER_TRIANGLE: usize = 400;

/// A binary BVH made of parts, borrowing the parts' trees from a [`Scratch`].
pub(crate) enum Tree<'a> {
    /// One part, built by PLOC; its primitive indices are the mesh's triangle indices.
    Part(&'a Bvh2),
    /// Two trees under one node with their joint box.
    Split(Aabb, Box<Tree<'a>>, Box<Tree<'a>>),
}

impl Tree<'_> {
    /// The box around everything in the tree.
    pub(crate) fn aabb(&self) -> Aabb {
        match self {
            Tree::Part(b) => *b.nodes[0].aabb(),
            Tree::Split(aabb, _, _) => *aabb,
        }
    }
}

/// The working buffers of a build: the triangles' boxes, the split's, each part's
/// PLOC builder, binary tree and reinsertion state, and the conversion's layout.
///
/// A build takes a set from a pool and puts it back when done, so the next build
/// (the benchmark's five in a row, the scene's parts one after another) writes into
/// memory it already has instead of fresh pages: on the 2-core benchmark machine a
/// first touch of a page cost as much as the work done on it, about a fifth of a
/// build. Every buffer is overwritten before it is read (obvhs's builders are made
/// for such reuse), so a kept set gives the same tree as a fresh one; what it costs
/// is memory kept after the last build, at most [`MAX_KEPT`] sets of about
/// [`BYTES_PER_TRIANGLE`] a triangle of the largest mesh each set has built, and no
/// more than [`MAX_KEPT_BYTES`] in all (a set for a larger mesh is let go).
#[derive(Default)]
pub(crate) struct Scratch {
    /// The box of every triangle, in the mesh's order (filled by the caller).
    pub(crate) boxes: Vec<Aabb>,
    ids: Vec<u32>,
    keys: Vec<u64>,
    parts: Vec<PartScratch>,
    flat: FlatBuffers,
}

/// One part's buffers.
#[derive(Default)]
struct PartScratch {
    /// The part's boxes, in the order of its `ids`.
    boxes: Vec<Aabb>,
    /// The sorted codes, room for the radix sort, and a copy of the codes in their
    /// first order (for a large part, in case two are equal).
    sorted: Vec<Morton>,
    room: Vec<Morton>,
    first: Vec<Morton>,
    /// The set of codes seen, to find equal ones.
    seen: Vec<u64>,
    /// PLOC's clusters of this pass and of the next: boxes and ids (see [`PRIM`]).
    boxes_now: Vec<Aabb>,
    ids_now: Vec<u32>,
    boxes_next: Vec<Aabb>,
    ids_next: Vec<u32>,
    merge: Vec<i8>,
    reinsertion: ReinsertionOptimizer,
    bvh: Bvh2,
}

/// Whether a pool of `sets` sets holding `held` bytes keeps one more of `bytes`.
fn keeps(sets: usize, held: usize, bytes: usize) -> bool {
    sets < MAX_KEPT && held.saturating_add(bytes) <= MAX_KEPT_BYTES
}

/// The kept sets of buffers.
static KEPT: Mutex<Vec<Scratch>> = Mutex::new(Vec::new());

impl Scratch {
    /// A kept set of buffers, or a new one.
    pub(crate) fn take() -> Self {
        let mut kept = KEPT.lock().unwrap_or_else(|e| e.into_inner());
        kept.pop().unwrap_or_default()
    }

    /// Keeps these buffers for a later build, if the pool has room for them.
    pub(crate) fn give_back(self) {
        let mut kept = KEPT.lock().unwrap_or_else(|e| e.into_inner());
        let held: usize = kept.iter().map(Scratch::bytes).sum();
        if keeps(kept.len(), held, self.bytes()) {
            kept.push(self);
        }
    }

    /// About how much memory the set holds: [`BYTES_PER_TRIANGLE`] for each triangle
    /// its boxes have room for.
    fn bytes(&self) -> usize {
        self.boxes.capacity().saturating_mul(BYTES_PER_TRIANGLE)
    }

    /// The CWBVH over [`Self::boxes`] (at least one) with at most `max_prims_per_leaf`
    /// (1..=3) primitives a leaf: the binary tree built in parts, then converted.
    pub(crate) fn build_cwbvh(
        &mut self,
        params: &BvhBuildParams,
        max_prims_per_leaf: u32,
    ) -> obvhs::cwbvh::CwBvh {
        let Scratch {
            boxes,
            ids,
            keys,
            parts,
            flat,
        } = self;
        let tree = build(boxes, ids, keys, parts, params);
        crate::convert::tree_to_cwbvh(&tree, max_prims_per_leaf, flat)
    }
}

/// The binary BVH over the triangles with boxes `boxes` (at least one), in `parts`.
fn build<'a>(
    boxes: &[Aabb],
    ids: &mut Vec<u32>,
    keys: &mut Vec<u64>,
    parts: &'a mut Vec<PartScratch>,
    params: &BvhBuildParams,
) -> Tree<'a> {
    assert!(!boxes.is_empty(), "a BVH needs a primitive");
    assert!(boxes.len() < u32::MAX as usize, "too many triangles");
    ids.clear();
    ids.extend(0..boxes.len() as u32);
    keys.resize(boxes.len(), 0);
    parts.resize_with(1 << MAX_SPLITS, PartScratch::default);
    split(boxes, ids, keys, parts, MAX_SPLITS, params)
}

/// Splits `ids` (with `keys` as room for their sort keys) at the median of their
/// centres along the longest axis of the centres, `depth` times at most, and builds
/// the pieces in `parts` (`2^depth` of them).
fn split<'a>(
    boxes: &[Aabb],
    ids: &mut [u32],
    keys: &mut [u64],
    parts: &'a mut [PartScratch],
    depth: u32,
    params: &BvhBuildParams,
) -> Tree<'a> {
    if depth == 0 || ids.len() < 2 * MIN_PART {
        return part(boxes, ids, &mut parts[0], params);
    }
    let centre = |i: &u32| boxes[*i as usize].center();
    let centres = if ids.len() >= PAR_SPLIT {
        ids.par_iter()
            .with_min_len(PAR_SPLIT_TASK)
            .fold(Aabb::empty, |mut a, i| *a.extend(centre(i)))
            .reduce(Aabb::empty, |a, b| a.union(&b))
    } else {
        let mut a = Aabb::empty();
        ids.iter().for_each(|i| {
            a.extend(centre(i));
        });
        a
    };
    let axis = centres.largest_axis();
    // The centres' coordinates as ordered integers with the index below them: a total
    // order (ties by index), and one 8-byte word a comparison.
    let key = |(k, &i): (&mut u64, &u32)| {
        let b = &boxes[i as usize];
        *k = (u64::from(ordered_bits(b.min[axis] + b.max[axis])) << 32) | u64::from(i);
    };
    if ids.len() >= PAR_SPLIT {
        keys.par_iter_mut()
            .zip(&*ids)
            .with_min_len(PAR_SPLIT_TASK)
            .for_each(key);
    } else {
        keys.iter_mut().zip(&*ids).for_each(key);
    }
    let mid = ids.len() / 2;
    keys.select_nth_unstable(mid);
    let id = |(id, key): (&mut u32, &u64)| *id = *key as u32;
    if ids.len() >= PAR_SPLIT {
        ids.par_iter_mut()
            .zip(&*keys)
            .with_min_len(PAR_SPLIT_TASK)
            .for_each(id);
    } else {
        ids.iter_mut().zip(&*keys).for_each(id);
    }
    let (left, right) = ids.split_at_mut(mid);
    let (left_keys, right_keys) = keys.split_at_mut(mid);
    let (left_parts, right_parts) = parts.split_at_mut(parts.len() / 2);
    let (a, b) = rayon::join(
        || split(boxes, left, left_keys, left_parts, depth - 1, params),
        || split(boxes, right, right_keys, right_parts, depth - 1, params),
    );
    Tree::Split(a.aabb().union(&b.aabb()), Box::new(a), Box::new(b))
}

/// The bits of `x` as an integer in the order of the floats (NaN aside).
fn ordered_bits(x: f32) -> u32 {
    let b = x.to_bits();
    if b >> 31 == 1 { !b } else { b | 1 << 31 }
}

/// obvhs's PLOC build with reinsertion over the triangles `ids`, in `ps`'s buffers:
/// the same tree as obvhs's `PlocBuilder` and `ReinsertionOptimizer` with `params`
/// (`ploc` below).
fn part<'a>(
    boxes: &[Aabb],
    ids: &[u32],
    ps: &'a mut PartScratch,
    params: &BvhBuildParams,
) -> Tree<'a> {
    ps.boxes.clear();
    ps.boxes.extend(ids.iter().map(|&i| boxes[i as usize]));
    ploc(ps, params);
    // PLOC's leaves index `primitive_indices` by their position in `ps.boxes`; make
    // those entries the mesh's triangle indices.
    ps.bvh.primitive_indices.clear();
    ps.bvh.primitive_indices.extend_from_slice(ids);
    ps.reinsertion
        .run(&mut ps.bvh, params.reinsertion_batch_ratio, None);
    Tree::Part(&ps.bvh)
}

/// A primitive's Morton code and its position, laid out as obvhs's `Morton64`.
#[derive(Clone, Copy, Default)]
#[repr(C)]
struct Morton {
    code: u64,
    index: u64,
}

/// Marks a PLOC cluster's id as a primitive (a leaf); without it the id is the position
/// of the cluster's first child in the binary tree's nodes.
const PRIM: u32 = 1 << 31;

/// obvhs's PLOC with search radius 1 and 64-bit Morton codes (its
/// `build_ploc::<1>` with `SortPrecision::U64`, as `very_fast_build` sets it; other
/// settings go to obvhs's builder) over `ps.boxes`, into `ps.bvh`: the same nodes in
/// the same places, with the primitives' positions as their indices.
///
/// It differs in how, not in what: the clusters are a box and a 4-byte id each
/// instead of 48-byte nodes, and the Morton codes are put in order by a radix sort,
/// which gives obvhs's order wherever the codes differ; where two are equal obvhs's
/// sort is run instead, so that ties fall as they fall there.
fn ploc(ps: &mut PartScratch, params: &BvhBuildParams) {
    let n = ps.boxes.len();
    assert!(
        n >= 1 && n < PRIM as usize / 2,
        "a part has 1 to 2^30 primitives"
    );
    if !matches!(params.ploc_search_distance, PlocSearchDistance::Minimum)
        || !matches!(params.sort_precision, SortPrecision::U64)
    {
        ploc_obvhs(ps, params);
        return;
    }
    morton_order(ps);
    ps.boxes_now.clear();
    ps.ids_now.clear();
    for m in &ps.sorted {
        ps.boxes_now.push(ps.boxes[m.index as usize]);
        ps.ids_now.push(PRIM | m.index as u32);
    }
    ps.boxes_next.resize(n, Aabb::empty());
    ps.ids_next.resize(n, 0);
    ps.merge.resize(n, 0);
    let bvh = &mut ps.bvh;
    bvh.nodes.resize(2 * n - 1, Bvh2Node::default());
    let mut insert = bvh.nodes.len();
    let mut count = n;
    let mut depth = 0;
    while count > 1 {
        let (now, ids) = (&ps.boxes_now[..count], &ps.ids_now[..count]);
        let merge = &mut ps.merge[..count];
        // Each cluster's choice of neighbour: -1 the one before, 1 the one after,
        // whichever makes the smaller box (obvhs's `calculate_costs`).
        let mut last_cost = f32::INFINITY;
        for (i, m) in merge[..count - 1].iter_mut().enumerate() {
            let cost = now[i].union(&now[i + 1]).half_area();
            *m = if last_cost < cost { -1 } else { 1 };
            last_cost = cost;
        }
        merge[count - 1] = -1;
        // Two clusters that chose each other are merged; the rest go on as they are.
        let mut next = 0;
        for index in 0..count {
            let best = index.wrapping_add_signed(isize::from(merge[index]));
            if best.wrapping_add_signed(isize::from(merge[best])) != index {
                ps.boxes_next[next] = now[index];
                ps.ids_next[next] = ids[index];
                next += 1;
            } else if best < index {
                insert -= 2;
                bvh.nodes[insert] = cluster_node(&now[index], ids[index]);
                bvh.nodes[insert + 1] = cluster_node(&now[best], ids[best]);
                ps.boxes_next[next] = now[index].union(&now[best]);
                ps.ids_next[next] = insert as u32;
                next += 1;
            }
        }
        std::mem::swap(&mut ps.boxes_now, &mut ps.boxes_next);
        std::mem::swap(&mut ps.ids_now, &mut ps.ids_next);
        count = next;
        depth += 1;
    }
    debug_assert_eq!(insert, 1);
    bvh.nodes[0] = cluster_node(&ps.boxes_now[0], ps.ids_now[0]);
    finish_bvh2(bvh, n, depth);
}

/// The binary tree's node for a cluster.
#[inline(always)]
fn cluster_node(aabb: &Aabb, id: u32) -> Bvh2Node {
    if id & PRIM != 0 {
        Bvh2Node::new(*aabb, 1, id & !PRIM)
    } else {
        Bvh2Node::new(*aabb, 0, id)
    }
}

/// The rest of the binary tree's fields as obvhs's builder leaves them after `depth`
/// merge passes over `n` primitives (whose indices are their positions).
fn finish_bvh2(bvh: &mut Bvh2, n: usize, depth: usize) {
    bvh.primitive_indices.clear();
    bvh.primitive_indices.extend(0..n as u32);
    bvh.primitive_indices_freelist.clear();
    bvh.primitives_to_nodes.clear();
    bvh.parents.clear();
    bvh.children_are_ordered_after_parents = true;
    bvh.max_depth = DEFAULT_MAX_STACK_DEPTH.max(depth + 1);
    bvh.uses_spatial_splits = false;
}

/// The Morton codes of `ps.boxes`' centres (scaled to the boxes' joint box, as obvhs
/// scales them) in `ps.sorted`, in increasing order: where the codes all differ by a
/// radix sort (any sort gives their one order), else by obvhs's own sort, which puts
/// equal codes in an order of its own.
fn morton_order(ps: &mut PartScratch) {
    let mut total = Aabb::empty();
    for b in &ps.boxes {
        total.extend(b.min);
        total.extend(b.max);
    }
    if ps.boxes.len() >= OBVHS_PARALLEL_START {
        // obvhs's parallel start folds its chunks' boxes, which begin as the origin,
        // into the total box: the same scale for the same codes.
        total.extend(Vec3A::ZERO);
    }
    let scale = 1.0 / total.diagonal().as_dvec3();
    let offset = -total.min.as_dvec3() * scale;
    morton_codes(&ps.boxes, scale, offset, &mut ps.sorted);
    // Up to `HASHED` codes the test for equal ones is cheaper than a radix sort done
    // for nothing (models have equal codes); beyond, its table no longer fits in the
    // cache, and the sorted codes are looked at instead.
    if ps.sorted.len() <= HASHED {
        if has_equal_codes(&ps.sorted, &mut ps.seen) {
            ps.sorted.par_sort_unstable_by_key(|m| m.code);
        } else {
            radix_sort(&mut ps.sorted, &mut ps.room);
        }
        return;
    }
    ps.first.clear();
    ps.first.extend_from_slice(&ps.sorted);
    radix_sort(&mut ps.sorted, &mut ps.room);
    if ps.sorted.windows(2).any(|w| w[0].code == w[1].code) {
        std::mem::swap(&mut ps.sorted, &mut ps.first);
        ps.sorted.par_sort_unstable_by_key(|m| m.code);
    }
}

/// The Morton codes of `boxes`' centres, scaled as obvhs scales them (`centre * scale
/// + offset` in `f64`), each with its position, into `out`; in AVX2 vectors where the
/// CPU has it ([`morton_code_avx2`], the same codes).
fn morton_codes(boxes: &[Aabb], scale: DVec3, offset: DVec3, out: &mut Vec<Morton>) {
    out.clear();
    #[cfg(target_arch = "x86_64")]
    if let Some(avx2) = crate::kernel::Avx2::detect() {
        // SAFETY: the proof exists, so the CPU has AVX2.
        unsafe { morton_codes_avx2(avx2, boxes, scale, offset, out) };
        return;
    }
    out.extend(boxes.iter().enumerate().map(|(i, b)| Morton {
        code: morton_code(b, scale, offset),
        index: i as u64,
    }));
}

/// obvhs's code of one box's centre (`morton_encode_u64_unorm`).
#[inline(always)]
fn morton_code(b: &Aabb, scale: DVec3, offset: DVec3) -> u64 {
    morton_encode_u64_unorm(b.center().as_dvec3() * scale + offset)
}

/// [`morton_codes`] compiled for AVX2.
///
/// # Safety
///
/// The CPU must have AVX2; holding `proof` means it does.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn morton_codes_avx2(
    proof: crate::kernel::Avx2,
    boxes: &[Aabb],
    scale: DVec3,
    offset: DVec3,
    out: &mut Vec<Morton>,
) {
    use std::arch::x86_64::_mm256_setr_pd;
    let _ = proof;
    let (scale, offset) = (
        _mm256_setr_pd(scale.x, scale.y, scale.z, 0.0),
        _mm256_setr_pd(offset.x, offset.y, offset.z, 0.0),
    );
    out.reserve(boxes.len());
    for (i, b) in boxes.iter().enumerate() {
        out.push(Morton {
            code: morton_code_avx2(b, scale, offset),
            index: i as u64,
        });
    }
}

/// [`morton_code`] with the axes in the lanes of one vector (`scale` and `offset` as
/// `x, y, z, 0`): the centre in `f32`, the
/// scaling in `f64` (a multiplication, then an addition, as `DVec3` does them),
/// `as u32`'s saturation (NaN and negatives to 0, at most `u32::MAX`, truncated) and
/// obvhs's `& 0x1fffff` as exact `f64` arithmetic on integers, then obvhs's spreading
/// of the 21 bits with its masks, all three axes at once.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn morton_code_avx2(
    b: &Aabb,
    scale: std::arch::x86_64::__m256d,
    offset: std::arch::x86_64::__m256d,
) -> u64 {
    use std::arch::x86_64::*;
    let centre = _mm_mul_ps(_mm_add_ps(b.max.into(), b.min.into()), _mm_set1_ps(0.5));
    let p = _mm256_add_pd(_mm256_mul_pd(_mm256_cvtps_pd(centre), scale), offset);
    let p = _mm256_mul_pd(p, _mm256_set1_pd(f64::from(1u32 << 21)));
    // `as u32`: `max` gives its second operand for NaN.
    let p = _mm256_min_pd(
        _mm256_max_pd(p, _mm256_setzero_pd()),
        _mm256_set1_pd(f64::from(u32::MAX)),
    );
    let t = _mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(p);
    // `& 0x1fffff` of an integer below 2^32: its remainder by 2^21, exact in `f64`.
    let period = _mm256_set1_pd(f64::from(1u32 << 21));
    let high = _mm256_floor_pd(_mm256_mul_pd(
        t,
        _mm256_set1_pd(1.0 / f64::from(1u32 << 21)),
    ));
    let low = _mm256_sub_pd(t, _mm256_mul_pd(high, period));
    let mut x = _mm256_cvtepu32_epi64(_mm256_cvttpd_epi32(low));
    let spread = |x: __m256i, shift: __m128i, mask: u64| {
        _mm256_and_si256(
            _mm256_or_si256(x, _mm256_sll_epi64(x, shift)),
            _mm256_set1_epi64x(mask as i64),
        )
    };
    x = spread(x, _mm_cvtsi32_si128(32), 0x1f00000000ffff);
    x = spread(x, _mm_cvtsi32_si128(16), 0x1f0000ff0000ff);
    x = spread(x, _mm_cvtsi32_si128(8), 0x100f00f00f00f00f);
    x = spread(x, _mm_cvtsi32_si128(4), 0x10c30c30c30c30c3);
    x = spread(x, _mm_cvtsi32_si128(2), 0x1249249249249249);
    // x | y << 1 | z << 2.
    let x = _mm256_sllv_epi64(x, _mm256_setr_epi64x(0, 1, 2, 0));
    let (lo, hi) = (_mm256_castsi256_si128(x), _mm256_extracti128_si256::<1>(x));
    let xy = _mm_or_si128(lo, _mm_unpackhi_epi64(lo, lo));
    _mm_cvtsi128_si64(_mm_or_si128(xy, hi)) as u64
}

/// From this many primitives obvhs's PLOC starts in parallel (`min_parallel`).
const OBVHS_PARALLEL_START: usize = 500_000;

/// The most codes whose equal ones [`morton_order`] looks for in a table.
const HASHED: usize = 1 << 16;

/// An empty slot of [`has_equal_codes`]'s table (Morton codes have 63 bits).
const NO_CODE: u64 = u64::MAX;

/// Whether two of `codes` are equal: a set of the codes with open addressing in
/// `table`, at most half full.
fn has_equal_codes(codes: &[Morton], table: &mut Vec<u64>) -> bool {
    let bits = (2 * codes.len())
        .next_power_of_two()
        .trailing_zeros()
        .max(4);
    table.clear();
    table.resize(1 << bits, NO_CODE);
    let mask = (1usize << bits) - 1;
    for m in codes {
        debug_assert_ne!(m.code, NO_CODE);
        let mut slot = (m.code.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - bits)) as usize;
        loop {
            match table[slot] {
                NO_CODE => {
                    table[slot] = m.code;
                    break;
                }
                c if c == m.code => return true,
                _ => slot = (slot + 1) & mask,
            }
        }
    }
    false
}

/// Bits of a radix sort digit: six passes cover the 63 bits of a code.
const DIGIT: u32 = 11;
/// The bits of a Morton code (21 an axis).
const CODE_BITS: u32 = 63;
/// How many more leading bits than the keys' count has the first try of
/// [`radix_sort`] sorts by: about 256 times as many values of them as keys, so that
/// few keys share them.
const LEAD_SPARE: u32 = 8;
/// The most moves a key, on average, the insertion pass after the leading digits may
/// make before [`radix_sort`] gives it up and sorts by every digit.
const INSERTION_MOVES: usize = 2;

/// Sorts `keys` by code with `tmp` as room, stably (equal codes keep their order).
///
/// First by the leading digits only (least significant of them first, skipping those
/// that all codes share), enough of them that keys sharing them are few, then by an
/// insertion pass, which moves a key only back past the few with the same leading
/// digits; on spheres:1 two passes instead of six. Where the insertion pass would move
/// keys more than [`INSERTION_MOVES`] times each on average (codes crowded together) it
/// stops, and every digit is sorted by from the order it left, which both steps kept
/// stable: the same order as sorting by every digit at once.
fn radix_sort(keys: &mut Vec<Morton>, tmp: &mut Vec<Morton>) {
    let n = keys.len();
    let lead = (usize::BITS - n.leading_zeros() + LEAD_SPARE).next_multiple_of(DIGIT);
    if lead < CODE_BITS {
        radix_passes(keys, tmp, CODE_BITS - lead);
        if insertion_sort(keys, INSERTION_MOVES.saturating_mul(n)) {
            return;
        }
    }
    radix_passes(keys, tmp, 0);
}

/// Sorts `keys` stably by the bits of their codes from `low` up, least significant
/// digit first, skipping the digits that all codes share.
fn radix_passes(keys: &mut Vec<Morton>, tmp: &mut Vec<Morton>, low: u32) {
    const BUCKETS: usize = 1 << DIGIT;
    // Six passes from bit 0 reach past bit 63; from a digit above, the insertion pass
    // after them sorts by every bit.
    let passes = (CODE_BITS - low).div_ceil(DIGIT) as usize;
    let n = keys.len();
    let digit = |code: u64, d: usize| {
        (code >> (low as usize + DIGIT as usize * d)) as usize & (BUCKETS - 1)
    };
    let mut counts = vec![[0u32; BUCKETS]; passes];
    for m in keys.iter() {
        for (d, c) in counts.iter_mut().enumerate() {
            c[digit(m.code, d)] += 1;
        }
    }
    tmp.resize(n, Morton::default());
    for (d, c) in counts.iter_mut().enumerate() {
        if c.iter().any(|&k| k as usize == n) {
            continue;
        }
        let mut sum = 0;
        for k in c.iter_mut() {
            (*k, sum) = (sum, sum + *k);
        }
        for m in keys.iter() {
            let b = digit(m.code, d);
            tmp[c[b] as usize] = *m;
            c[b] += 1;
        }
        std::mem::swap(keys, tmp);
    }
}

/// Sorts `keys` by code by insertion (stably), unless that takes more than `budget`
/// moves; returns whether it finished. Unfinished, the keys are in a stable
/// rearrangement of their order.
fn insertion_sort(keys: &mut [Morton], budget: usize) -> bool {
    let mut moves = 0usize;
    for i in 1..keys.len() {
        let key = keys[i];
        if keys[i - 1].code <= key.code {
            continue;
        }
        let mut j = i;
        while j > 0 && keys[j - 1].code > key.code {
            keys[j] = keys[j - 1];
            j -= 1;
        }
        keys[j] = key;
        moves += i - j;
        if moves > budget {
            return false;
        }
    }
    true
}

/// obvhs's own builder, for settings that [`ploc`] does not reproduce.
fn ploc_obvhs(ps: &mut PartScratch, params: &BvhBuildParams) {
    let n = ps.boxes.len();
    let mut indices = std::mem::take(&mut ps.bvh.primitive_indices);
    indices.clear();
    indices.extend(0..n as u32);
    PlocBuilder::with_capacity(n).build_with_bvh(
        &mut ps.bvh,
        params.ploc_search_distance,
        &ps.boxes,
        indices,
        params.sort_precision,
        params.search_depth_threshold,
    );
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_pool_keeps_sets_only_while_they_fit() {
        // Room by count and by memory; a set too large for what is left is let go,
        // however few are kept, and a million triangles' set fits an empty pool.
        assert!(keeps(0, 0, 1_000_000 * BYTES_PER_TRIANGLE));
        assert!(keeps(MAX_KEPT - 1, 0, 1));
        assert!(!keeps(MAX_KEPT, 0, 1));
        assert!(!keeps(0, 0, MAX_KEPT_BYTES + 1));
        assert!(keeps(1, MAX_KEPT_BYTES - 10, 10));
        assert!(!keeps(1, MAX_KEPT_BYTES - 10, 11));
        assert!(!keeps(1, usize::MAX, 1));
        let set = Scratch {
            boxes: Vec::with_capacity(1000),
            ..Scratch::default()
        };
        assert_eq!(set.bytes(), set.boxes.capacity() * BYTES_PER_TRIANGLE);
    }

    use super::*;
    use crate::triangle::RtTri;
    use konstrukt_math::glam::Vec3;

    /// Random triangles (a few of them copies, whose Morton codes tie) and the
    /// standard parts' triangles (whose codes tie where faces share a centre).
    fn meshes() -> Vec<Vec<Aabb>> {
        let mut rnd = crate::unit_f32(777);
        let mut out = Vec::new();
        for (n, copies) in [
            (1, false),
            (2, false),
            (3, true),
            (40, false),
            (900, true),
            (5000, false),
            // Past the table of `has_equal_codes`, and past obvhs's parallel start.
            (HASHED + 10, false),
            (HASHED + 10, true),
            (OBVHS_PARALLEL_START, false),
        ] {
            let mut boxes: Vec<Aabb> = (0..n)
                .map(|_| {
                    let c = Vec3::new(rnd(), rnd(), rnd()) * 10.0;
                    let d = |r: &mut dyn FnMut() -> f32| Vec3::new(r(), r(), r()) * 0.5;
                    RtTri::new(c, c + d(&mut rnd), c + d(&mut rnd)).aabb()
                })
                .collect();
            if copies {
                boxes.push(boxes[0]);
                boxes.push(boxes[n / 2]);
            }
            out.push(boxes);
        }
        for part in [
            konstrukt_mesh::StandardPart::Cube,
            konstrukt_mesh::StandardPart::Sphere,
            konstrukt_mesh::StandardPart::Cone,
        ] {
            let m = part.generate();
            out.push(
                (0..m.triangle_count())
                    .map(|k| {
                        let [a, b, c] = m.triangle(k);
                        RtTri::new(a, b, c).aabb()
                    })
                    .collect(),
            );
        }
        out
    }

    /// Oracle: obvhs's PLOC builder, node for node (every field, floats as bits),
    /// on inputs with and without equal Morton codes, with one set of buffers kept
    /// across all of them (larger and smaller inputs in turn) and with fresh ones.
    #[test]
    fn ploc_equals_obvhs() {
        let params = BvhBuildParams::very_fast_build();
        let mut kept = PartScratch::default();
        let mut ties = 0;
        for boxes in meshes().iter().chain(meshes().iter().rev()) {
            let want = PlocBuilder::with_capacity(boxes.len()).build(
                params.ploc_search_distance,
                boxes,
                (0..boxes.len() as u32).collect(),
                params.sort_precision,
                params.search_depth_threshold,
            );
            let mut fresh = PartScratch::default();
            for ps in [&mut kept, &mut fresh] {
                ps.boxes.clear();
                ps.boxes.extend_from_slice(boxes);
                ploc(ps, &params);
                let got = &ps.bvh;
                assert_eq!(got.nodes.len(), want.nodes.len());
                for (i, (a, b)) in got.nodes.iter().zip(&want.nodes).enumerate() {
                    let bits = |n: &Bvh2Node| {
                        let (lo, hi) = (n.aabb.min.to_array(), n.aabb.max.to_array());
                        (
                            lo.map(f32::to_bits),
                            hi.map(f32::to_bits),
                            n.prim_count,
                            n.first_index,
                        )
                    };
                    assert_eq!(bits(a), bits(b), "node {i} of {}", boxes.len());
                    assert_eq!((a.meta1, a.meta2), (b.meta1, b.meta2));
                }
                assert_eq!(got.primitive_indices, want.primitive_indices);
                assert_eq!(got.max_depth, want.max_depth);
                assert_eq!(
                    got.children_are_ordered_after_parents,
                    want.children_are_ordered_after_parents
                );
                assert!(got.parents.is_empty() && got.primitives_to_nodes.is_empty());
            }
            let mut seen = Vec::new();
            let codes: Vec<Morton> = kept.sorted.clone();
            ties += usize::from(has_equal_codes(&codes, &mut seen));
        }
        assert!(ties > 0, "some inputs take obvhs's sort");
    }

    /// The radix sort against the standard library's stable sort, and the test for
    /// equal codes against a sorted copy.
    #[test]
    fn radix_sort_and_equal_codes() {
        let mut s = 4242u64;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut tmp = Vec::new();
        let mut seen = Vec::new();
        for (n, mask) in [
            (0usize, u64::MAX >> 1),
            (1, 7),
            (50, 7),
            (3000, u64::MAX >> 1),
            (3000, 0xffff),
            (20_000, (1 << 40) - 1),
            // Sorted by the leading digits, then by insertion.
            (7080, u64::MAX >> 1),
            (100_000, u64::MAX >> 1),
            // Leading digits shared by about 80 keys each: the insertion pass gives
            // up, and every digit is sorted by.
            (20_000, 0xff << 55 | ((1 << 30) - 1)),
        ] {
            let mut keys: Vec<Morton> = (0..n)
                .map(|i| Morton {
                    code: rnd() & mask,
                    index: i as u64,
                })
                .collect();
            // Equal codes, which must keep their order.
            for i in (0..n / 2).step_by(97) {
                keys[2 * i].code = keys[i].code;
            }
            let mut want = keys.clone();
            want.sort_by_key(|m| m.code);
            let mut got = keys.clone();
            radix_sort(&mut got, &mut tmp);
            let pairs = |v: &[Morton]| v.iter().map(|m| (m.code, m.index)).collect::<Vec<_>>();
            assert_eq!(pairs(&got), pairs(&want), "{n} codes under {mask:x}");
            let equal = want.windows(2).any(|w| w[0].code == w[1].code);
            assert_eq!(
                has_equal_codes(&keys, &mut seen),
                equal,
                "{n} codes under {mask:x}"
            );
        }
    }

    /// The insertion pass sorts stably, and gives up past its budget of moves.
    #[test]
    fn insertion_sort_sorts_or_gives_up() {
        let keys = |codes: &[u64]| -> Vec<Morton> {
            let index = |i: usize| i as u64;
            codes
                .iter()
                .enumerate()
                .map(|(i, &code)| Morton {
                    code,
                    index: index(i),
                })
                .collect()
        };
        let mut k = keys(&[5, 1, 4, 1, 0, 5]);
        assert!(insertion_sort(&mut k, 100));
        let got: Vec<_> = k.iter().map(|m| (m.code, m.index)).collect();
        assert_eq!(got, [(0, 4), (1, 1), (1, 3), (4, 2), (5, 0), (5, 5)]);
        // Reversed: 45 moves in all, refused at a budget of 20.
        let mut k = keys(&(0..10).rev().collect::<Vec<_>>());
        assert!(!insertion_sort(&mut k, 20));
        let mut k = keys(&(0..10).rev().collect::<Vec<_>>());
        assert!(insertion_sort(&mut k, 45));
        assert!(k.windows(2).all(|w| w[0].code < w[1].code));
    }

    /// Oracle: obvhs's `morton_encode_u64_unorm`, on centres inside the unit box, on
    /// its faces and corners (2^21, which obvhs's mask makes 0), just outside, far
    /// outside (past 2^32, saturated), negative, and NaN (from an infinite scale).
    #[test]
    fn morton_codes_are_obvhs_codes() {
        let mut rnd = crate::unit_f32(31);
        let mut boxes = Vec::new();
        for _ in 0..20_000 {
            let c = Vec3::new(rnd(), rnd(), rnd()) * 1.2 - 0.1;
            let d = Vec3::new(rnd(), rnd(), rnd()) * 0.01;
            boxes.push(Aabb::new((c - d).into(), (c + d).into()));
        }
        for c in [
            0.0f32,
            1.0,
            1.0 + f32::EPSILON,
            0.5,
            -1e-9,
            1e-9,
            3e3,
            -3e3,
            1e12,
        ] {
            let p = Vec3A::new(c, 1.0 - c, c * 0.5);
            boxes.push(Aabb::new(p, p));
        }
        let scales = [
            (DVec3::ONE, DVec3::ZERO),
            (DVec3::new(0.1, 2.0, 1.0), DVec3::new(0.05, -0.5, 0.0)),
            (DVec3::splat(1e-7), DVec3::splat(0.5)),
            (
                DVec3::new(f64::INFINITY, 1.0, 1.0),
                DVec3::new(f64::NEG_INFINITY, 0.0, 0.0),
            ),
        ];
        for (scale, offset) in scales {
            let want: Vec<u64> = boxes
                .iter()
                .map(|b| morton_code(b, scale, offset))
                .collect();
            let mut got = Vec::new();
            morton_codes(&boxes, scale, offset, &mut got);
            assert_eq!(got.len(), boxes.len());
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_eq!((g.code, g.index), (*w, i as u64), "box {i}: {:?}", boxes[i]);
            }
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(avx2) = crate::kernel::Avx2::detect() {
            // The vector form itself (which `morton_codes` takes on such a CPU).
            let (scale, offset) = scales[1];
            let mut got = Vec::new();
            // SAFETY: the proof exists.
            unsafe { morton_codes_avx2(avx2, &boxes, scale, offset, &mut got) };
            let want: Vec<u64> = boxes
                .iter()
                .map(|b| morton_code(b, scale, offset))
                .collect();
            assert_eq!(got.iter().map(|m| m.code).collect::<Vec<_>>(), want);
        }
    }

    #[test]
    fn ordered_bits_keep_the_order_of_floats() {
        let xs = [
            f32::NEG_INFINITY,
            -3.5,
            -1.0,
            -f32::MIN_POSITIVE,
            -0.0,
            0.0,
            1e-30,
            1.0,
            2.5,
            f32::INFINITY,
        ];
        for w in xs.windows(2) {
            assert!(
                ordered_bits(w[0]) <= ordered_bits(w[1]),
                "{} {}",
                w[0],
                w[1]
            );
            if w[0] < w[1] {
                assert!(ordered_bits(w[0]) < ordered_bits(w[1]), "{} {}", w[0], w[1]);
            }
        }
    }
}
