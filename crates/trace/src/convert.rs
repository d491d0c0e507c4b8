//! The binary BVH made into obvhs's compressed 8-wide BVH: on a single PLOC part the
//! same nodes, bit for bit, as obvhs's `bvh2_to_cwbvh` without child ordering, in
//! fewer and more local passes; on a tree built in parts (`build.rs`) the parts' cost
//! tables are filled in parallel, as are those of a large part's subtrees and the wide
//! nodes of large subtrees.
//!
//! obvhs's converter recurses over the binary tree three times (the cost table, the
//! children of each wide node, the primitives of each leaf) and keeps a 56-byte cost
//! record for each of the seven child budgets of every node, which after reinsertion
//! are scattered in memory: on the benchmark meshes it took as long as the PLOC build
//! itself, on one core. Here the tree is first laid out in depth-first order (a node's
//! left child follows it, its subtree is a run of positions), so the cost table is one
//! backward sweep with the costs on a stack, the choices kept are 3 bytes per budget,
//! and the emission walks memory almost in order.

use crate::build::Tree;
use konstrukt_math::glam::{UVec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::node::CwBvhNode;
use rayon::prelude::*;

/// obvhs's cost of a primitive relative to a node in the CWBVH paper's cost model.
const PRIM_COST: f32 = 0.3;
/// obvhs's `1 / 255`: a child's planes are quantised to 8 bits of the node's extent.
const DENOM: f32 = 1.0 / 255.0;
/// The mark of a leaf in [`Flat::links`].
const LEAF: u32 = 1 << 31;
/// An unset child index in [`Choice`].
const INVALID: u8 = u8::MAX;

/// What the cost model chose for a node given a budget of `i + 1` wide-node slots.
#[derive(Clone, Copy, Default)]
struct Choice {
    kind: Kind,
    /// The budgets passed to the left and right child where the node distributes.
    left: u8,
    right: u8,
}

#[derive(Clone, Copy, Default, PartialEq, Eq)]
enum Kind {
    Leaf,
    Internal,
    #[default]
    Distribute,
}

/// The buffers of a [`Flat`], kept between builds (see [`crate::build::Scratch`]).
#[derive(Default)]
pub(crate) struct FlatBuffers {
    aabbs: Vec<Aabb>,
    links: Vec<u32>,
    choices: Vec<[Choice; 7]>,
}

/// The binary tree in depth-first order: node `p`'s left child is `p + 1`, and a
/// subtree is a run of positions. `choices` runs backwards: position `p`'s are at
/// `len - 1 - p`, so a subtree's are a run too.
struct Flat<'a> {
    aabbs: &'a [Aabb],
    /// For an inner node the position of its right child; for a leaf `LEAF` with its
    /// primitive index.
    links: &'a [u32],
    choices: &'a [[Choice; 7]],
}

/// One subtree's share of a [`Flat`]: its runs of positions and of choices, and the
/// position of its first node.
struct Span<'a> {
    aabbs: &'a mut [Aabb],
    links: &'a mut [u32],
    choices: &'a mut [[Choice; 7]],
    base: u32,
}

/// A finished subtree's costs for each budget and its number of primitives.
type Costs = ([f32; 7], u32);

impl<'a> Flat<'a> {
    /// Lays out `tree` (of `nodes` binary nodes) in `bufs` and fills in the cost
    /// model's choices; the parts of a split tree in parallel.
    fn new(tree: &Tree, nodes: usize, max_prims_per_leaf: u32, bufs: &'a mut FlatBuffers) -> Self {
        // `fill` writes every position (`lay_out` checks that it reaches each node
        // once), so what an earlier build left in kept buffers is never read.
        bufs.aabbs.resize(nodes, Aabb::empty());
        bufs.links.resize(nodes, 0);
        bufs.choices.resize(nodes, [Choice::default(); 7]);
        let span = Span {
            aabbs: &mut bufs.aabbs,
            links: &mut bufs.links,
            choices: &mut bufs.choices,
            base: 0,
        };
        fill(tree, span, max_prims_per_leaf);
        Self {
            aabbs: &bufs.aabbs,
            links: &bufs.links,
            choices: &bufs.choices,
        }
    }

    #[inline(always)]
    fn is_leaf(&self, p: u32) -> bool {
        self.links[p as usize] & LEAF != 0
    }

    /// The number of primitives under position `p`: its subtree runs from `p` to its
    /// rightmost leaf.
    fn prims_under(&self, p: u32) -> u32 {
        let mut q = p;
        while !self.is_leaf(q) {
            q = self.links[q as usize];
        }
        (q - p) / 2 + 1
    }
}

/// Lays out and chooses for `tree` in `span`; returns the tree's costs.
fn fill(tree: &Tree, span: Span<'_>, max_prims_per_leaf: u32) -> Costs {
    match tree {
        Tree::Part(bvh2) => {
            lay_out(bvh2, span.aabbs, span.links, span.base);
            choose_split(
                span.aabbs,
                span.links,
                span.choices,
                span.base,
                max_prims_per_leaf,
            )
        }
        Tree::Split(aabb, left, right) => {
            let Span {
                aabbs,
                links,
                choices,
                base,
            } = span;
            let n_left = tree_size(left).0;
            let (root_aabb, aabbs) = aabbs.split_at_mut(1);
            let (root_link, links) = links.split_at_mut(1);
            let (l_aabbs, r_aabbs) = aabbs.split_at_mut(n_left);
            let (l_links, r_links) = links.split_at_mut(n_left);
            // Backwards: the right subtree's choices, the left's, the root's.
            let (choices, root_choice) = choices.split_at_mut(choices.len() - 1);
            let (r_choices, l_choices) = choices.split_at_mut(choices.len() - n_left);
            root_aabb[0] = *aabb;
            root_link[0] = base + 1 + n_left as u32;
            let (l, r) = rayon::join(
                || {
                    let span = Span {
                        aabbs: l_aabbs,
                        links: l_links,
                        choices: l_choices,
                        base: base + 1,
                    };
                    fill(left, span, max_prims_per_leaf)
                },
                || {
                    let span = Span {
                        aabbs: r_aabbs,
                        links: r_links,
                        choices: r_choices,
                        base: root_link[0],
                    };
                    fill(right, span, max_prims_per_leaf)
                },
            );
            let (costs, choice) = decide(aabb.half_area(), l, r, max_prims_per_leaf);
            root_choice[0] = choice;
            costs
        }
    }
}

/// Writes the nodes of `bvh2` in depth-first order into `aabbs` and `links`, the
/// first at position `base`.
fn lay_out(bvh2: &Bvh2, aabbs: &mut [Aabb], links: &mut [u32], base: u32) {
    assert_eq!(aabbs.len(), bvh2.nodes.len());
    let mut next = 0usize;
    // Down the left children, with the right ones kept: (binary node, the local
    // position whose right link it is).
    let mut stack: Vec<(u32, u32)> = Vec::with_capacity(64);
    let mut index = 0u32;
    loop {
        let p = next;
        next += 1;
        let node = &bvh2.nodes[index as usize];
        aabbs[p] = *node.aabb();
        if node.is_leaf() {
            assert_eq!(
                node.prim_count, 1,
                "the CWBVH conversion takes single-primitive leaves"
            );
            let prim = bvh2.primitive_indices[node.first_index as usize];
            assert!(prim < LEAF, "primitive index out of range");
            links[p] = LEAF | prim;
            let Some((right, parent)) = stack.pop() else {
                break;
            };
            links[parent as usize] = base + next as u32;
            index = right;
        } else {
            stack.push((node.first_index + 1, p as u32));
            index = node.first_index;
        }
    }
    assert_eq!(next, aabbs.len(), "every binary node is reached once");
}

/// The CWBVH of `tree` (leaves of one primitive, as PLOC builds them) with at most
/// `max_prims_per_leaf` (1..=3) primitives a wide leaf, laid out in `bufs`. On a
/// single part this is obvhs's `bvh2_to_cwbvh(bvh2, max_prims_per_leaf, false, false)`,
/// node for node.
pub(crate) fn tree_to_cwbvh(tree: &Tree, max_prims_per_leaf: u32, bufs: &mut FlatBuffers) -> CwBvh {
    tree_to_cwbvh_with(tree, max_prims_per_leaf, bufs, detect_simd())
}

/// [`tree_to_cwbvh`] with the emission's vector path `simd` (none for the scalar one).
fn tree_to_cwbvh_with(
    tree: &Tree,
    max_prims_per_leaf: u32,
    bufs: &mut FlatBuffers,
    simd: Simd,
) -> CwBvh {
    assert!((1..=3).contains(&max_prims_per_leaf));
    let (nodes, prims) = tree_size(tree);
    let flat = Flat::new(tree, nodes, max_prims_per_leaf, bufs);
    let out = emit_tree(&flat, 0, (prims / PAR_EMIT_TASKS).max(PAR_EMIT), simd);
    CwBvh {
        nodes: out.nodes,
        primitive_indices: out.prims,
        total_aabb: tree.aabb(),
        exact_node_aabbs: None,
        uses_spatial_splits: false,
    }
}

/// The binary nodes and primitives of `tree`.
fn tree_size(tree: &Tree) -> (usize, usize) {
    match tree {
        Tree::Part(b) => {
            assert!(!b.nodes.is_empty(), "a part has a node");
            assert!(!b.uses_spatial_splits, "each triangle must be in one leaf");
            (b.nodes.len(), b.primitive_indices.len())
        }
        Tree::Split(_, l, r) => {
            let (a, b) = (tree_size(l), tree_size(r));
            (a.0 + b.0 + 1, a.1 + b.1)
        }
    }
}

/// Below this many positions a subtree's cost table is filled on one thread.
const PAR_CHOOSE: usize = 1 << 16;

/// [`choose`] over the laid-out subtree whose first position is `base`, with the
/// two subtrees of a large one's root done in parallel (each is a run of positions,
/// the right one's choices before the left one's): the same table.
fn choose_split(
    aabbs: &[Aabb],
    links: &[u32],
    choices: &mut [[Choice; 7]],
    base: u32,
    max_prims_per_leaf: u32,
) -> Costs {
    let n = aabbs.len();
    if n < PAR_CHOOSE || links[0] & LEAF != 0 {
        return choose(aabbs, links, choices, max_prims_per_leaf);
    }
    let r = (links[0] - base) as usize;
    assert!(r > 1 && r < n, "the right child follows the left subtree");
    let (choices, root_choice) = choices.split_at_mut(n - 1);
    let (r_choices, l_choices) = choices.split_at_mut(n - r);
    let (left, right) = rayon::join(
        || {
            choose_split(
                &aabbs[1..r],
                &links[1..r],
                l_choices,
                base + 1,
                max_prims_per_leaf,
            )
        },
        || {
            choose_split(
                &aabbs[r..],
                &links[r..],
                r_choices,
                links[0],
                max_prims_per_leaf,
            )
        },
    );
    let (costs, choice) = decide(aabbs[0].half_area(), left, right, max_prims_per_leaf);
    root_choice[0] = choice;
    costs
}

/// The cost table of the CWBVH paper over one laid-out part, swept from its last
/// position to its first so that both children are done before their parent; the
/// choices are written backwards (`choices[len - 1 - p]`). Returns the part's costs.
fn choose(
    aabbs: &[Aabb],
    links: &[u32],
    choices: &mut [[Choice; 7]],
    max_prims_per_leaf: u32,
) -> Costs {
    let n = aabbs.len();
    assert!(links.len() == n && choices.len() == n);
    // Costs of finished subtrees not yet claimed by their parent: the left child's on
    // top of the right one's.
    let mut stack: Vec<Costs> = Vec::with_capacity(64);
    for (p, slot) in (0..n).rev().zip(choices.iter_mut()) {
        let half_area = aabbs[p].half_area();
        if links[p] & LEAF != 0 {
            *slot = [Choice {
                kind: Kind::Leaf,
                left: 0,
                right: 0,
            }; 7];
            stack.push(([half_area * 1.0 * PRIM_COST; 7], 1));
            continue;
        }
        let left = stack.pop().expect("left child's costs");
        let right = stack.pop().expect("right child's costs");
        let (costs, choice) = decide(half_area, left, right, max_prims_per_leaf);
        *slot = choice;
        stack.push(costs);
    }
    assert_eq!(stack.len(), 1, "one tree");
    stack[0]
}

/// The best split of each budget `i + 1` between two children with costs `left` and
/// `right`: its cost and the left child's share `k` (the first of equal minima,
/// `INVALID` where no split is below infinity).
///
/// obvhs's loop runs each search from the previous budget's cost, a chain of 28
/// dependent additions and comparisons a node; this finds each budget's split on its
/// own (the earlier budget's cost is taken only afterwards, in [`decide`]), with the
/// same outcome: a split is taken where it is strictly cheaper, the first of equal
/// ones. Where one child's costs are all equal (a leaf's always are) and the other's
/// never rise with the budget (the cost model makes them so; NaN aside), the best
/// splits follow without the search: float addition keeps the order of its operands.
#[inline(always)]
fn best_splits(left: &[f32; 7], right: &[f32; 7]) -> ([f32; 7], [u8; 7]) {
    // Equal from budget 2 on, as bits (so that a sum with one of them is a sum with
    // any); a leaf's costs are, and those of a node over two leaves.
    let flat = |c: &[f32; 7]| c[2..].iter().all(|&x| x.to_bits() == c[1].to_bits());
    let falling = |c: &[f32; 7]| c.windows(2).all(|w| w[0] >= w[1]);
    // Budget `i + 1` splits as `(k, i - 1 - k)` for `k < i`, budget 1 as `(k, 6 - k)`;
    // a cost that is not below infinity is no split.
    let split = |c: f32, k: u8| {
        if c < f32::INFINITY {
            (c, k)
        } else {
            (f32::INFINITY, INVALID)
        }
    };
    // The search's step: a later share is taken where it is strictly cheaper.
    let then = |(m, best): (f32, u8), c: f32, k: u8| if c < m { (c, k) } else { (m, best) };
    let mut m = [f32::INFINITY; 7];
    let mut best = [INVALID; 7];
    if flat(left) && falling(right) {
        // Every share `k >= 1` costs at least share 1 (float addition keeps the order
        // of its operands): only shares 0 and 1 are candidates.
        let (l0, l1) = (left[0], left[1]);
        (m[0], best[0]) = then(split(l0 + right[6], 0), l1 + right[5], 1);
        (m[1], best[1]) = split(l0 + right[0], 0);
        for i in 2..7 {
            (m[i], best[i]) = then(split(l0 + right[i - 1], 0), l1 + right[i - 2], 1);
        }
        return (m, best);
    }
    if flat(right) && falling(left) {
        // The shares that leave the right child two slots or more cost `left[k] +
        // right[1]`, falling with `k`: the cheapest is the largest such share, first
        // reached at the start of its run of equal costs; then the share that leaves
        // the right child one slot.
        let (r0, r1) = (right[0], right[1]);
        let c: [f32; 7] = std::array::from_fn(|k| left[k] + r1);
        let mut first = [0u8; 7];
        for k in 1..7 {
            first[k] = if c[k] < c[k - 1] {
                k as u8
            } else {
                first[k - 1]
            };
        }
        (m[0], best[0]) = then(split(c[5], first[5]), left[6] + r0, 6);
        (m[1], best[1]) = split(left[0] + r0, 0);
        for i in 2..7 {
            let k = i - 1;
            (m[i], best[i]) = then(split(c[k - 1], first[k - 1]), left[k] + r0, k as u8);
        }
        return (m, best);
    }
    search_splits(left, right)
}

/// [`best_splits`] by trying every share, each budget's in increasing order.
fn search_splits(left: &[f32; 7], right: &[f32; 7]) -> ([f32; 7], [u8; 7]) {
    let mut m = [f32::INFINITY; 7];
    let mut best = [INVALID; 7];
    for k in 0..7 {
        let c = left[k] + right[6 - k];
        let better = c < m[0];
        m[0] = if better { c } else { m[0] };
        best[0] = if better { k as u8 } else { best[0] };
    }
    for i in 1..7 {
        for k in 0..i {
            let c = left[k] + right[i - k - 1];
            let better = c < m[i];
            m[i] = if better { c } else { m[i] };
            best[i] = if better { k as u8 } else { best[i] };
        }
    }
    (m, best)
}

/// The choices of an inner node from its children's costs: obvhs's
/// `calculate_cost_impl`, the same arithmetic in the same order.
#[inline(always)]
fn decide(
    half_area: f32,
    (left, nl): Costs,
    (right, nr): Costs,
    max_prims_per_leaf: u32,
) -> (Costs, [Choice; 7]) {
    let num = nl + nr;
    let mut cost = [0f32; 7];
    let mut choice = [Choice::default(); 7];
    let cost_leaf = if num <= max_prims_per_leaf {
        (num as f32) * half_area * PRIM_COST
    } else {
        f32::INFINITY
    };
    let (m, best) = best_splits(&left, &right);
    let cost_internal = m[0] + half_area;
    (choice[0].kind, cost[0]) = if cost_leaf < cost_internal {
        (Kind::Leaf, cost_leaf)
    } else {
        (Kind::Internal, cost_internal)
    };
    (choice[0].left, choice[0].right) = if best[0] == INVALID {
        (INVALID, INVALID)
    } else {
        (best[0], 6 - best[0])
    };
    for i in 1..7 {
        if m[i] < cost[i - 1] {
            cost[i] = m[i];
            choice[i] = Choice {
                kind: Kind::Distribute,
                left: best[i],
                right: i as u8 - best[i] - 1,
            };
        } else {
            cost[i] = cost[i - 1];
            choice[i] = choice[i - 1];
        }
    }
    ((cost, num), choice)
}

/// Below this many primitives a subtree's wide nodes are emitted on one thread.
const PAR_EMIT: usize = 32_768;
/// Also below this fraction (one in so many) of the tree's primitives: enough tasks
/// for the threads, few levels of joining (each copies the nodes below it).
const PAR_EMIT_TASKS: usize = 8;

/// The wide nodes and primitives of a subtree in obvhs's order (see [`Emitter`]), its
/// root first, with child and primitive indices counted from the start of each list.
struct Emitted {
    nodes: Vec<CwBvhNode>,
    prims: Vec<u32>,
}

/// `x.log2().ceil().exp2()` (see [`library_scale`]), obvhs's scale of a wide node's grid along one axis, for a
/// positive normal `x`: the power of two `2^k` or `2^(k+1)` around `x = 2^k · m`
/// (`1 <= m < 2`), without the two library calls where the answer is certain. Where `m`
/// is 1 it is `x` itself (`log2` is exact there); where `m >= 1 + 2^-8`, `log2 x` lies
/// more than 0.0056 above `k`, far more than its rounding (at most a unit in the last
/// place of a number below 128 in magnitude, 2^-17), so its ceiling is `k + 1`, and
/// `exp2` of an integer is exact. Only the rest, mantissas just above 1, and exponents
/// near the ends of the range, take the library's path, which decides them as before.
#[inline]
fn scale(x: f32) -> f32 {
    const MANTISSA: u32 = (1 << 23) - 1;
    /// `m >= 1 + 2^-8`: the mantissa's top 8 bits are not all zero.
    const CERTAIN: u32 = 1 << 15;
    let bits = x.to_bits();
    let exponent = bits >> 23;
    let mantissa = bits & MANTISSA;
    // Normal, positive and below 2^126, so that 2^(k+1) is normal too.
    if (1..=252).contains(&exponent) {
        if mantissa == 0 {
            return x;
        }
        if mantissa >= CERTAIN {
            return f32::from_bits((exponent + 1) << 23);
        }
    }
    library_scale(x)
}

/// The scale as the conversion computed it before [`scale`]: glam's `log2`, `ceil` and
/// `exp2` (the standard library's or libm's, as glam is built).
fn library_scale(x: f32) -> f32 {
    Vec3A::splat(x).log2().ceil().exp2().x
}

/// A child's box `b` quantised to its wide node's grid (origin `node_p`, cell sizes
/// `1 / rcp_e`), as obvhs quantises it: the low planes rounded down, the high ones up,
/// each clamped to `0..=255`; in the order x, y, z low, then x, y, z high.
#[inline(always)]
fn planes(b: &Aabb, node_p: Vec3A, rcp_e: Vec3A) -> [u8; 6] {
    let lo = ((b.min - node_p) * rcp_e)
        .floor()
        .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
    let hi = ((b.max - node_p) * rcp_e)
        .ceil()
        .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
    [lo.x, lo.y, lo.z, hi.x, hi.y, hi.z].map(|v| v as u8)
}

/// [`planes`] with SSE4.1's rounding and one pack instead of glam's SSE2 emulation of
/// `floor` and `ceil` and six conversions. The same bytes: both roundings are exact
/// (they differ only in the sign of a zero, which the clamp's `max` against `+0.0`
/// makes `+0.0`); values of 2^23 or more, infinities and NaN are kept by both; the
/// clamp is glam's (`max` with `0`, which takes `0` for NaN, then `min` with 255);
/// and a clamped value is an integer in `0..=255`, which truncation and the packs keep.
///
/// # Safety
///
/// The CPU must have SSE4.1 (every CPU with AVX2 has).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse4.1")]
#[inline]
fn planes_sse41(b: &Aabb, node_p: Vec3A, rcp_e: Vec3A) -> [u8; 6] {
    use std::arch::x86_64::*;
    let (origin, rcp) = (node_p.into(), rcp_e.into());
    let lo = _mm_floor_ps(_mm_mul_ps(_mm_sub_ps(b.min.into(), origin), rcp));
    let hi = _mm_ceil_ps(_mm_mul_ps(_mm_sub_ps(b.max.into(), origin), rcp));
    let clamp = |v| _mm_min_ps(_mm_max_ps(v, _mm_setzero_ps()), _mm_set1_ps(255.0));
    let (lo, hi) = (_mm_cvttps_epi32(clamp(lo)), _mm_cvttps_epi32(clamp(hi)));
    let words = _mm_packus_epi32(lo, hi);
    // Bytes: x, y, z, w low, then x, y, z, w high.
    let [x0, y0, z0, _, x1, y1, z1, _] =
        (_mm_cvtsi128_si64(_mm_packus_epi16(words, words)) as u64).to_le_bytes();
    [x0, y0, z0, x1, y1, z1]
}

/// The wide subtree over position `p`: as [`Emitter::emit`] writes it, with the
/// subtrees of one of `serial_below` primitives or more emitted in parallel and joined in
/// order (each subtree's nodes but its root, and its primitives, are a run of
/// obvhs's lists, so joining only shifts their indices).
fn emit_tree(flat: &Flat, p: u32, serial_below: usize, simd: Simd) -> Emitted {
    let prims = flat.prims_under(p) as usize;
    let serial = prims < serial_below;
    let mut top = Emitter {
        flat,
        nodes: Vec::with_capacity(if serial { prims / 2 + 1 } else { 9 }),
        primitive_indices: Vec::with_capacity(prims),
        simd,
    };
    top.nodes.push(CwBvhNode::default());
    if serial {
        top.emit(0, p);
        return Emitted {
            nodes: top.nodes,
            prims: top.primitive_indices,
        };
    }
    let (internal, count) = top.node(0, p);
    let subs: Vec<Emitted> = internal[..count]
        .par_iter()
        .map(|&child| emit_tree(flat, child, serial_below, simd))
        .collect();
    let Emitter {
        mut nodes,
        primitive_indices: mut prims,
        ..
    } = top;
    debug_assert_eq!(nodes.len(), 1 + count);
    nodes.reserve(subs.iter().map(|s| s.nodes.len() - 1).sum());
    for (i, sub) in subs.iter().enumerate() {
        // Index `r >= 1` of the subtree's nodes lands at `nodes.len() + r - 1`.
        let node_shift = nodes.len() as u32 - 1;
        let prim_shift = prims.len() as u32;
        let (root, below) = sub.nodes.split_first().expect("a subtree has a root");
        nodes[1 + i] = shifted(root, node_shift, prim_shift);
        nodes.extend(below.iter().map(|n| shifted(n, node_shift, prim_shift)));
        prims.extend_from_slice(&sub.prims);
    }
    Emitted { nodes, prims }
}

/// `node` with its child and primitive indices moved on by `nodes` and `prims`.
#[inline(always)]
fn shifted(node: &CwBvhNode, nodes: u32, prims: u32) -> CwBvhNode {
    CwBvhNode {
        child_base_idx: node.child_base_idx + nodes,
        primitive_base_idx: node.primitive_base_idx + prims,
        ..*node
    }
}

/// The wide nodes, written in obvhs's order: a node's internal children next to each
/// other, each subtree depth-first in child order.
struct Emitter<'a> {
    flat: &'a Flat<'a>,
    nodes: Vec<CwBvhNode>,
    primitive_indices: Vec<u32>,
    /// Where the CPU has AVX2, the children's planes are quantised with SSE4.1's
    /// rounding ([`planes_sse41`], the same bytes as [`planes`]).
    simd: Simd,
}

/// The proof that the emission may use AVX2 (and so SSE4.1), or none.
#[cfg(target_arch = "x86_64")]
type Simd = Option<crate::kernel::Avx2>;
/// No vector path off x86-64.
#[cfg(not(target_arch = "x86_64"))]
type Simd = Option<()>;

/// The vector path of this CPU, if it has one.
fn detect_simd() -> Simd {
    #[cfg(target_arch = "x86_64")]
    {
        crate::kernel::Avx2::detect()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        None
    }
}

impl Emitter<'_> {
    /// obvhs's `convert_to_cwbvh_impl` for the wide node `wide` over position `p`.
    fn emit(&mut self, wide: usize, p: u32) {
        #[cfg(target_arch = "x86_64")]
        if self.simd.is_some() {
            // SAFETY: the proof exists, so the CPU has AVX2.
            unsafe { self.emit_avx2(wide, p) };
            return;
        }
        let (internal, count) = self.node_with(wide, p, planes);
        let base = self.nodes[wide].child_base_idx as usize;
        for (offset, &child) in internal[..count].iter().enumerate() {
            self.emit(base + offset, child);
        }
    }

    /// [`Self::emit`] compiled for AVX2, the planes by [`planes_sse41`].
    ///
    /// # Safety
    ///
    /// The CPU must have AVX2 (`self.simd` holds the proof that it has).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn emit_avx2(&mut self, wide: usize, p: u32) {
        // The closure is compiled for AVX2 too, so it may call `planes_sse41`.
        let (internal, count) = self.node_with(wide, p, |b, o, r| planes_sse41(b, o, r));
        let base = self.nodes[wide].child_base_idx as usize;
        for (offset, &child) in internal[..count].iter().enumerate() {
            // SAFETY: as for this call.
            unsafe { self.emit_avx2(base + offset, child) };
        }
    }

    /// Writes the wide node `wide` over position `p`, appends its leaves' primitives
    /// and room for its internal children, and returns their positions in order.
    fn node(&mut self, wide: usize, p: u32) -> ([u32; 8], usize) {
        self.node_with(wide, p, planes)
    }

    /// [`Self::node`] with the children's planes quantised by `planes` (inlined, so
    /// that [`Self::emit_avx2`] compiles it for AVX2).
    #[inline(always)]
    fn node_with(
        &mut self,
        wide: usize,
        p: u32,
        planes: impl Fn(&Aabb, Vec3A, Vec3A) -> [u8; 6],
    ) -> ([u32; 8], usize) {
        let aabb = self.flat.aabbs[p as usize];
        let mut node = self.nodes[wide];
        let node_p = aabb.min;
        node.p = node_p.into();
        let x = (aabb.max - aabb.min).max(Vec3A::splat(1e-20)) * DENOM;
        let e = Vec3A::new(scale(x.x), scale(x.y), scale(x.z));
        debug_assert!(e.cmpgt(Vec3A::ZERO).all(), "aabb: {aabb:?} e: {e}");
        let rcp_e: Vec3A = 1.0 / e;
        let bits = UVec3::new(e.x.to_bits(), e.y.to_bits(), e.z.to_bits()) >> 23u32;
        node.e = [bits.x as u8, bits.y as u8, bits.z as u8];

        let mut children = [u32::MAX; 8];
        let mut count = 0;
        self.children(p, 0, &mut children, &mut count);

        node.imask = 0;
        node.primitive_base_idx = self.primitive_indices.len() as u32;
        node.child_base_idx = self.nodes.len() as u32;
        let mut internal = [0u32; 8];
        let mut n_internal = 0;
        let mut prims = 0u32;
        for (i, &child) in children.iter().enumerate() {
            if child == u32::MAX {
                continue;
            }
            let [x0, y0, z0, x1, y1, z1] = planes(&self.flat.aabbs[child as usize], node_p, rcp_e);
            node.child_min_x[i] = x0;
            node.child_min_y[i] = y0;
            node.child_min_z[i] = z0;
            node.child_max_x[i] = x1;
            node.child_max_y[i] = y1;
            node.child_max_z[i] = z1;
            if self.choice(child, 0).kind == Kind::Internal {
                node.imask |= 1 << i;
                node.child_meta[i] = (24 + i as u8) | 0b0010_0000;
                internal[n_internal] = child;
                n_internal += 1;
            } else {
                let n = self.leaf_primitives(child);
                debug_assert!((1..=3).contains(&n));
                node.child_meta[i] = prims as u8
                    | match n {
                        1 => 0b0010_0000,
                        2 => 0b0110_0000,
                        _ => 0b1110_0000,
                    };
                prims += n;
            }
        }
        self.nodes
            .resize(self.nodes.len() + n_internal, CwBvhNode::default());
        self.nodes[wide] = node;
        (internal, n_internal)
    }

    /// The choice at position `p` for `budget + 1` slots.
    #[inline(always)]
    fn choice(&self, p: u32, budget: usize) -> Choice {
        let choices = &self.flat.choices;
        choices[choices.len() - 1 - p as usize][budget]
    }

    /// obvhs's `get_children`: the positions that become the wide node's children
    /// when `p` has `budget + 1` slots.
    fn children(&self, p: u32, budget: usize, out: &mut [u32; 8], count: &mut usize) {
        if self.flat.is_leaf(p) {
            out[*count] = p;
            *count += 1;
            return;
        }
        let c = self.choice(p, budget);
        let (left, right) = (p + 1, self.flat.links[p as usize]);
        for (child, budget) in [(left, c.left), (right, c.right)] {
            debug_assert!(budget < 7);
            if self.choice(child, budget as usize).kind == Kind::Distribute {
                self.children(child, budget as usize, out, count);
            } else {
                out[*count] = child;
                *count += 1;
            }
        }
    }

    /// Appends the primitives under `p`, left to right (its leaves in position order),
    /// and returns their number.
    ///
    /// The subtree is the run of positions from `p` in depth-first order, its leaves
    /// in that order: a scan, not a recursion, which ends where every inner node's
    /// two children have been met (an inner node opens one more place, a leaf fills
    /// one).
    fn leaf_primitives(&mut self, p: u32) -> u32 {
        let mut open = 1u32;
        let mut count = 0;
        for &link in &self.flat.links[p as usize..] {
            if link & LEAF == 0 {
                open += 1;
                continue;
            }
            self.primitive_indices.push(link & !LEAF);
            count += 1;
            open -= 1;
            if open == 0 {
                break;
            }
        }
        debug_assert_eq!(open, 0, "the subtree ends within the layout");
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::triangle::RtTri;
    use konstrukt_math::glam::Vec3;

    fn bvh2_of(tris: &[RtTri], reinsert: bool) -> Bvh2 {
        let mut bvh2 = obvhs::ploc::PlocBuilder::with_capacity(tris.len()).build(
            obvhs::ploc::PlocSearchDistance::Minimum,
            tris,
            (0..tris.len() as u32).collect(),
            obvhs::ploc::SortPrecision::U64,
            0,
        );
        if reinsert {
            obvhs::bvh2::reinsertion::ReinsertionOptimizer::default().run(&mut bvh2, 0.05, None);
        }
        bvh2
    }

    fn same(a: &CwBvh, b: &CwBvh) {
        assert_eq!(a.nodes.len(), b.nodes.len());
        for (i, (x, y)) in a.nodes.iter().zip(&b.nodes).enumerate() {
            assert!(bytemuck_eq(x, y), "node {i} differs:\n{x:?}\nobvhs:\n{y:?}");
        }
        assert_eq!(a.primitive_indices, b.primitive_indices);
        assert_eq!(a.total_aabb.min, b.total_aabb.min);
        assert_eq!(a.total_aabb.max, b.total_aabb.max);
    }

    /// Bit equality of two nodes (their floats compared as bits).
    fn bytemuck_eq(x: &CwBvhNode, y: &CwBvhNode) -> bool {
        x.p.to_array().map(f32::to_bits) == y.p.to_array().map(f32::to_bits)
            && x.e == y.e
            && x.imask == y.imask
            && x.child_base_idx == y.child_base_idx
            && x.primitive_base_idx == y.primitive_base_idx
            && x.child_meta == y.child_meta
            && x.child_min_x == y.child_min_x
            && x.child_max_x == y.child_max_x
            && x.child_min_y == y.child_min_y
            && x.child_max_y == y.child_max_y
            && x.child_min_z == y.child_min_z
            && x.child_max_z == y.child_max_z
    }

    /// Oracle: the search over every share, on cost arrays as the cost model makes
    /// them (never rising with the budget, some flat, some infinite) and others.
    #[test]
    fn scale_is_obvhs_log2_ceil_exp2() {
        let check = |x: f32| {
            let want = library_scale(x);
            assert_eq!(scale(x).to_bits(), want.to_bits(), "{x:e}");
        };
        // Every exponent, with mantissas at and around the fast paths' edges.
        for exponent in 1u32..255 {
            for mantissa in [0, 1, 2, 0x7f, 0x7fff, 0x8000, 0x8001, 0x40_0000, 0x7f_ffff] {
                check(f32::from_bits(exponent << 23 | mantissa));
            }
        }
        // Random normal numbers over the range the conversion meets.
        let mut seed = 5u32;
        for _ in 0..200_000 {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let exponent = 20 + (seed >> 24) % 200;
            check(f32::from_bits(exponent << 23 | (seed & 0x7f_ffff)));
        }
        // The conversion's own inputs: extents over 255, from its floor of 1e-20 up.
        for x in [1e-20f32, 1.0, 255.0, 256.0, 0.1, 3.0e6, 1.0e30] {
            check(x * DENOM);
        }
    }

    #[test]
    fn best_splits_equal_the_search() {
        let mut rnd = crate::xorshift32(99);
        let mut arrays: Vec<[f32; 7]> = vec![[1.5; 7], [f32::INFINITY; 7], [0.0; 7]];
        for _ in 0..400 {
            // Falling, with runs of equal values and values that tie when added.
            let mut c = [0f32; 7];
            let mut x = (rnd() % 64) as f32 * 0.25 + 1e-3 * (rnd() % 7) as f32;
            for v in c.iter_mut() {
                *v = x;
                if !rnd().is_multiple_of(3) {
                    x -= (rnd() % 4) as f32 * 0.125;
                    x = x.max(0.0);
                }
            }
            if rnd().is_multiple_of(5) {
                c[0] = f32::INFINITY;
            }
            arrays.push(c);
            // And not falling: the search must be taken.
            arrays.push(std::array::from_fn(|_| (rnd() % 16) as f32 * 0.5));
            // Equal from budget 2 on, the first above, equal or infinite.
            let rest = (rnd() % 64) as f32 * 0.125 + 1e-3 * (rnd() % 5) as f32;
            let first = match rnd() % 4 {
                0 => rest,
                1 => f32::INFINITY,
                _ => rest + (rnd() % 16) as f32 * 0.0625,
            };
            let mut c = [rest; 7];
            c[0] = first;
            arrays.push(c);
        }
        for l in &arrays {
            for r in arrays.iter().step_by(7) {
                let (a, b) = (best_splits(l, r), search_splits(l, r));
                assert_eq!(a.1, b.1, "{l:?} {r:?}");
                assert_eq!(a.0.map(f32::to_bits), b.0.map(f32::to_bits), "{l:?} {r:?}");
                let (a, b) = (best_splits(r, l), search_splits(r, l));
                assert_eq!(a.1, b.1, "{r:?} {l:?}");
                assert_eq!(a.0.map(f32::to_bits), b.0.map(f32::to_bits), "{r:?} {l:?}");
            }
        }
    }

    /// Oracle: obvhs's converter, on meshes of every size from one triangle up, with
    /// and without reinsertion (which scatters the binary nodes), at every leaf size.
    #[test]
    fn equals_obvhs_conversion() {
        let mut meshes: Vec<Vec<RtTri>> = Vec::new();
        for part in [
            konstrukt_mesh::StandardPart::Cube,
            konstrukt_mesh::StandardPart::Sphere,
            konstrukt_mesh::StandardPart::Cone,
        ] {
            let m = part.generate();
            meshes.push(
                (0..m.triangle_count())
                    .map(|k| {
                        let [a, b, c] = m.triangle(k);
                        RtTri::new(a, b, c)
                    })
                    .collect(),
            );
        }
        // Random triangles, including slivers and duplicates.
        let mut rnd = crate::unit_f32(12345);
        // 40,000 triangles: cost tables and wide nodes of large subtrees in parallel.
        for n in [1usize, 2, 3, 5, 17, 1000, 40_000] {
            let mut tris = Vec::new();
            for _ in 0..n {
                let c = Vec3::new(rnd(), rnd(), rnd()) * 10.0;
                let d = |r: &mut dyn FnMut() -> f32| Vec3::new(r(), r(), r()) * 0.5;
                tris.push(RtTri::new(c, c + d(&mut rnd), c + d(&mut rnd)));
            }
            tris.push(tris[0]);
            meshes.push(tris);
        }
        // One set of buffers for all, as kept between builds.
        let mut bufs = FlatBuffers::default();
        for tris in &meshes {
            for reinsert in [false, true] {
                let bvh2 = bvh2_of(tris, reinsert);
                for leaf in 1..=3 {
                    let want =
                        obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh(&bvh2, leaf, false, false);
                    let tree = Tree::Part(&bvh2);
                    same(&tree_to_cwbvh(&tree, leaf, &mut bufs), &want);
                    // The scalar emission too, where the CPU has the vector one.
                    same(&tree_to_cwbvh_with(&tree, leaf, &mut bufs, None), &want);
                }
            }
        }
    }
    /// Oracle: the scalar quantisation, on child boxes inside, on and outside their
    /// node's grid (negative, past 255, past 2^23, infinite, NaN, signed zeros).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn planes_sse41_are_planes() {
        if crate::kernel::Avx2::detect().is_none() {
            return;
        }
        let mut rnd = crate::unit_f32(4711);
        let specials = [
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.0,
            254.99998,
            255.0,
            255.00002,
            256.0,
            -1e-30,
            1e-30,
            8_388_607.5,
            8_388_608.0,
            -8_388_609.0,
            1e30,
            -1e30,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let mut cases = Vec::new();
        for _ in 0..50_000 {
            let v = |r: &mut dyn FnMut() -> f32| Vec3A::new(r(), r(), r()) * 300.0 - 20.0;
            let (a, b) = (v(&mut rnd), v(&mut rnd));
            cases.push((Aabb::new(a.min(b), a.max(b)), Vec3A::ONE));
        }
        for (i, &x) in specials.iter().enumerate() {
            for &y in &specials {
                let y2 = specials[(i + 3) % specials.len()];
                let b = Aabb::new(Vec3A::new(x, y, y2), Vec3A::new(y, x, -y2));
                cases.push((b, Vec3A::ONE));
                cases.push((b, Vec3A::new(0.25, 4.0, 1e-3)));
            }
        }
        let mut checked = 0;
        for (b, rcp) in cases {
            for origin in [Vec3A::ZERO, Vec3A::new(-3.0, 7.5, 0.1)] {
                // SAFETY: the CPU has AVX2, so SSE4.1.
                let got = unsafe { planes_sse41(&b, origin, rcp) };
                assert_eq!(got, planes(&b, origin, rcp), "{b:?} from {origin} by {rcp}");
                checked += 1;
            }
        }
        assert!(checked > 100_000);
    }
}
