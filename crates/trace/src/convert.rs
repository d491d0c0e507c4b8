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
//! backward sweep with the costs on a stack, the choices kept are one byte per budget,
//! and the emission walks memory almost in order. Where the CPU has AVX2 each node's
//! costs are found in 8-wide vectors, all budgets at once ([`decide_avx2`]).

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

/// What the cost model chose for a node given a budget of `i + 1` wide-node slots
/// (decoded from its byte in [`Choices`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Choice {
    kind: Kind,
    /// The budgets passed to the left and right child where the node distributes.
    left: u8,
    right: u8,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
enum Kind {
    Leaf = 0,
    Internal = 1,
    Distribute = 2,
}

/// A node's choices, one byte for each budget `i + 1` (byte 7 repeats byte 6): the
/// kind in bits 0–1, the left child's budget of the split in bits 2–4 (7 for
/// [`INVALID`]), and in bits 5–7 the budget `w` whose split the choice takes. Budget
/// 0's choice (kind leaf or internal) has `w = 0` and the split `(left, 6 - left)`; a
/// larger budget either keeps the choice of the one below (the same byte) or
/// distributes with the best split of its own budget `w`, `(left, w - 1 - left)`. A
/// leaf of the binary tree has all bytes 0 (its splits are never read).
type Choices = [u8; 8];

/// The byte of a choice of kind `kind` taking budget `w`'s split with `left` for the
/// left child (see [`Choices`]).
#[inline(always)]
fn encode(kind: Kind, left: u8, w: u8) -> u8 {
    kind as u8 | (left & 7) << 2 | w << 5
}

/// The choice a byte of [`Choices`] stands for.
#[inline(always)]
fn decode(byte: u8) -> Choice {
    let kind = match byte & 3 {
        0 => Kind::Leaf,
        1 => Kind::Internal,
        _ => Kind::Distribute,
    };
    let (left, w) = ((byte >> 2) & 7, byte >> 5);
    let (left, right) = if left == 7 {
        (INVALID, INVALID)
    } else if kind == Kind::Distribute {
        (left, w.wrapping_sub(1).wrapping_sub(left))
    } else {
        (left, 6 - left)
    };
    Choice { kind, left, right }
}

/// The buffers of a [`Flat`], kept between builds (see [`crate::build::Scratch`]).
#[derive(Default)]
pub(crate) struct FlatBuffers {
    aabbs: Vec<Aabb>,
    links: Vec<u32>,
    choices: Vec<Choices>,
}

/// The binary tree in depth-first order: node `p`'s left child is `p + 1`, and a
/// subtree is a run of positions. `choices` runs backwards: position `p`'s are at
/// `len - 1 - p`, so a subtree's are a run too.
struct Flat<'a> {
    aabbs: &'a [Aabb],
    /// For an inner node the position of its right child; for a leaf `LEAF` with its
    /// primitive index.
    links: &'a [u32],
    choices: &'a [Choices],
}

/// One subtree's share of a [`Flat`]: its runs of positions and of choices, and the
/// position of its first node.
struct Span<'a> {
    aabbs: &'a mut [Aabb],
    links: &'a mut [u32],
    choices: &'a mut [Choices],
    base: u32,
}

/// A finished subtree's costs for each budget `i + 1` (`cost[7]` repeats `cost[6]`, so
/// that the eight load as one vector) and its number of primitives.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
struct Costs {
    cost: [f32; 8],
    prims: u32,
}

impl Costs {
    /// The first seven costs, one for each budget.
    #[inline(always)]
    fn budgets(&self) -> &[f32; 7] {
        self.cost.first_chunk().expect("eight costs")
    }
}

/// How [`decide`]'s work is done: one budget at a time, or in AVX2 vectors (the same
/// costs and choices, bit for bit).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Form {
    /// Plain Rust, on any CPU.
    Scalar,
    /// [`decide_avx2`]; the value is the proof that the CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    Avx2(crate::kernel::Avx2),
}

impl Form {
    /// The fastest form this CPU runs.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if let Some(avx2) = crate::kernel::Avx2::detect() {
            return Form::Avx2(avx2);
        }
        Form::Scalar
    }
}

impl<'a> Flat<'a> {
    /// Lays out `tree` (of `nodes` binary nodes) in `bufs` and fills in the cost
    /// model's choices; the parts of a split tree in parallel.
    fn new(tree: &Tree, nodes: usize, model: Model, bufs: &'a mut FlatBuffers) -> Self {
        // `fill` writes every position (`lay_out` checks that it reaches each node
        // once), so what an earlier build left in kept buffers is never read.
        bufs.aabbs.resize(nodes, Aabb::empty());
        bufs.links.resize(nodes, 0);
        bufs.choices.resize(nodes, [0; 8]);
        let span = Span {
            aabbs: &mut bufs.aabbs,
            links: &mut bufs.links,
            choices: &mut bufs.choices,
            base: 0,
        };
        fill(tree, span, model);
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
fn fill(tree: &Tree, span: Span<'_>, model: Model) -> Costs {
    match tree {
        Tree::Part(bvh2) => {
            lay_out(bvh2, span.aabbs, span.links, span.base);
            choose_split(span.aabbs, span.links, span.choices, span.base, model)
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
                    fill(left, span, model)
                },
                || {
                    let span = Span {
                        aabbs: r_aabbs,
                        links: r_links,
                        choices: r_choices,
                        base: root_link[0],
                    };
                    fill(right, span, model)
                },
            );
            let (costs, choice) = model.decide(aabb.half_area(), &l, &r);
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
    // (binary node, the local position whose right link it is, or u32::MAX).
    let mut stack: Vec<(u32, u32)> = Vec::with_capacity(64);
    stack.push((0, u32::MAX));
    while let Some((index, parent)) = stack.pop() {
        let p = next;
        next += 1;
        if parent != u32::MAX {
            links[parent as usize] = base + p as u32;
        }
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
        } else {
            stack.push((node.first_index + 1, p as u32));
            stack.push((node.first_index, u32::MAX));
        }
    }
    assert_eq!(next, aabbs.len(), "every binary node is reached once");
}

/// The CWBVH of `tree` (leaves of one primitive, as PLOC builds them) with at most
/// `max_prims_per_leaf` (1..=3) primitives a wide leaf, laid out in `bufs`. On a
/// single part this is obvhs's `bvh2_to_cwbvh(bvh2, max_prims_per_leaf, false, false)`,
/// node for node.
pub(crate) fn tree_to_cwbvh(tree: &Tree, max_prims_per_leaf: u32, bufs: &mut FlatBuffers) -> CwBvh {
    tree_to_cwbvh_in(tree, max_prims_per_leaf, bufs, Form::detect())
}

/// [`tree_to_cwbvh`] with the cost table filled in the given form (the same tree in
/// any).
fn tree_to_cwbvh_in(
    tree: &Tree,
    max_prims_per_leaf: u32,
    bufs: &mut FlatBuffers,
    form: Form,
) -> CwBvh {
    assert!((1..=3).contains(&max_prims_per_leaf));
    let (nodes, prims) = tree_size(tree);
    let model = Model {
        max_prims_per_leaf,
        form,
    };
    let flat = Flat::new(tree, nodes, model, bufs);
    let out = emit_tree(&flat, 0, (prims / PAR_EMIT_TASKS).max(PAR_EMIT));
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
    choices: &mut [Choices],
    base: u32,
    model: Model,
) -> Costs {
    let n = aabbs.len();
    if n < PAR_CHOOSE || links[0] & LEAF != 0 {
        return match model.form {
            Form::Scalar => choose(aabbs, links, choices, model),
            // SAFETY: the proof exists, so the CPU has AVX2.
            #[cfg(target_arch = "x86_64")]
            Form::Avx2(_) => unsafe { choose_avx2(aabbs, links, choices, model) },
        };
    }
    let r = (links[0] - base) as usize;
    assert!(r > 1 && r < n, "the right child follows the left subtree");
    let (choices, root_choice) = choices.split_at_mut(n - 1);
    let (r_choices, l_choices) = choices.split_at_mut(n - r);
    let (left, right) = rayon::join(
        || choose_split(&aabbs[1..r], &links[1..r], l_choices, base + 1, model),
        || choose_split(&aabbs[r..], &links[r..], r_choices, links[0], model),
    );
    let (costs, choice) = model.decide(aabbs[0].half_area(), &left, &right);
    root_choice[0] = choice;
    costs
}

/// The cost table of the CWBVH paper over one laid-out part, swept from its last
/// position to its first so that both children are done before their parent; the
/// choices are written backwards (`choices[len - 1 - p]`). Returns the part's costs.
#[inline(always)]
fn choose(aabbs: &[Aabb], links: &[u32], choices: &mut [Choices], model: Model) -> Costs {
    let n = aabbs.len();
    assert!(links.len() == n && choices.len() == n);
    // Costs of finished subtrees not yet claimed by their parent: the left child's on
    // top of the right one's.
    let mut stack: Vec<Costs> = Vec::with_capacity(64);
    for (p, slot) in (0..n).rev().zip(choices.iter_mut()) {
        let half_area = aabbs[p].half_area();
        if links[p] & LEAF != 0 {
            *slot = [0; 8];
            stack.push(Costs {
                cost: [half_area * 1.0 * PRIM_COST; 8],
                prims: 1,
            });
            continue;
        }
        let left = stack.pop().expect("left child's costs");
        let right = stack.pop().expect("right child's costs");
        let (costs, choice) = model.decide(half_area, &left, &right);
        *slot = choice;
        stack.push(costs);
    }
    assert_eq!(stack.len(), 1, "one tree");
    stack[0]
}

/// [`choose`] compiled for AVX2, so that [`decide_avx2`] is inlined into its loop.
///
/// # Safety
///
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn choose_avx2(
    aabbs: &[Aabb],
    links: &[u32],
    choices: &mut [Choices],
    model: Model,
) -> Costs {
    choose(aabbs, links, choices, model)
}

/// The cost model's settings for one conversion.
#[derive(Clone, Copy, Debug)]
struct Model {
    max_prims_per_leaf: u32,
    form: Form,
}

impl Model {
    /// [`decide`] in this model's form.
    #[inline(always)]
    fn decide(self, half_area: f32, left: &Costs, right: &Costs) -> (Costs, Choices) {
        match self.form {
            Form::Scalar => decide(half_area, left, right, self.max_prims_per_leaf),
            // SAFETY: the proof exists, so the CPU has AVX2.
            #[cfg(target_arch = "x86_64")]
            Form::Avx2(_) => unsafe {
                decide_avx2(half_area, left, right, self.max_prims_per_leaf)
            },
        }
    }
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
    let flat = |c: &[f32; 7]| c.iter().all(|&x| x == c[0]);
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
    let mut m = [f32::INFINITY; 7];
    let mut best = [INVALID; 7];
    if flat(left) && falling(right) {
        // Every share costs at least the one that gives the right child the most.
        (m[0], best[0]) = split(left[0] + right[6], 0);
        for i in 1..7 {
            (m[i], best[i]) = split(left[0] + right[i - 1], 0);
        }
        return (m, best);
    }
    if flat(right) && falling(left) {
        // The costs fall with the left child's share: the cheapest is the largest
        // share allowed, first reached at the start of its run of equal costs.
        let c: [f32; 7] = std::array::from_fn(|k| left[k] + right[0]);
        let mut first = [0u8; 7];
        for k in 1..7 {
            first[k] = if c[k] < c[k - 1] {
                k as u8
            } else {
                first[k - 1]
            };
        }
        (m[0], best[0]) = split(c[6], first[6]);
        for i in 1..7 {
            (m[i], best[i]) = split(c[i - 1], first[i - 1]);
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
    left: &Costs,
    right: &Costs,
    max_prims_per_leaf: u32,
) -> (Costs, Choices) {
    let num = left.prims + right.prims;
    let cost_leaf = if num <= max_prims_per_leaf {
        (num as f32) * half_area * PRIM_COST
    } else {
        f32::INFINITY
    };
    let (m, best) = best_splits(left.budgets(), right.budgets());
    let cost_internal = m[0] + half_area;
    let mut cost = [0f32; 8];
    let (kind, c0) = if cost_leaf < cost_internal {
        (Kind::Leaf, cost_leaf)
    } else {
        (Kind::Internal, cost_internal)
    };
    cost[0] = c0;
    let mut choice = [0u8; 8];
    choice[0] = encode(kind, best[0], 0);
    for i in 1..7 {
        if m[i] < cost[i - 1] {
            cost[i] = m[i];
            choice[i] = encode(Kind::Distribute, best[i], i as u8);
        } else {
            cost[i] = cost[i - 1];
            choice[i] = choice[i - 1];
        }
    }
    cost[7] = cost[6];
    choice[7] = choice[6];
    (Costs { cost, prims: num }, choice)
}

/// [`decide`] in 8-wide vectors, lane `i` for budget `i + 1`: the same costs and
/// choices, bit for bit.
///
/// The search tries the seven shares `k` of every budget at once, in increasing `k`
/// (lane `i` adds `left[k]` to the right child's cost that share leaves it, as
/// [`search_splits`] does, and takes a strictly smaller sum). The budgets' running
/// minimum, which `decide` takes one budget after another, is found in three steps:
/// budget `i` takes its own split where that is strictly below the smallest cost of
/// the budgets under it (a prefix minimum; the split costs are never NaN, since a NaN
/// sum is never taken), and otherwise keeps the choice of the last budget below that
/// took one (a prefix maximum of those budgets). Where budget 0's cost is NaN (a NaN
/// box area), no later one is below it and all keep its choice, as in `decide`.
///
/// # Safety
///
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn decide_avx2(
    half_area: f32,
    left: &Costs,
    right: &Costs,
    max_prims_per_leaf: u32,
) -> (Costs, Choices) {
    use std::arch::x86_64::*;
    /// Lane `i` of share `k`'s right cost: `right[6 - k]` for budget 1 (lane 0),
    /// `right[i - 1 - k]` for `k < i`; other lanes are masked off by [`VALID`].
    const RIGHT: [[i32; 8]; 7] = {
        let mut idx = [[0; 8]; 7];
        let mut k = 0;
        while k < 7 {
            idx[k][0] = 6 - k as i32;
            let mut i = k + 1;
            while i < 7 {
                idx[k][i] = (i - 1 - k) as i32;
                i += 1;
            }
            k += 1;
        }
        idx
    };
    /// The lanes where share `k` is a split: lane 0, and lanes `k + 1` to 6.
    const VALID: [[i32; 8]; 7] = {
        let mut valid = [[0; 8]; 7];
        let mut k = 0;
        while k < 7 {
            valid[k][0] = -1;
            let mut i = k + 1;
            while i < 7 {
                valid[k][i] = -1;
                i += 1;
            }
            k += 1;
        }
        valid
    };
    let num = left.prims + right.prims;
    let cost_leaf = if num <= max_prims_per_leaf {
        (num as f32) * half_area * PRIM_COST
    } else {
        f32::INFINITY
    };
    // SAFETY: `Costs::cost` is eight floats; `RIGHT` and `VALID` rows are eight ints.
    let load_i = |a: &[i32; 8]| unsafe { _mm256_loadu_si256(a.as_ptr().cast()) };
    let r = unsafe { _mm256_loadu_ps(right.cost.as_ptr()) };
    let mut m = _mm256_set1_ps(f32::INFINITY);
    let mut best = _mm256_set1_epi32(i32::from(INVALID));
    for k in 0..7 {
        let c = _mm256_add_ps(
            _mm256_set1_ps(left.cost[k]),
            _mm256_permutevar8x32_ps(r, load_i(&RIGHT[k])),
        );
        let valid = _mm256_castsi256_ps(load_i(&VALID[k]));
        let better = _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(c, m), valid);
        m = _mm256_blendv_ps(m, c, better);
        best = _mm256_blendv_epi8(
            best,
            _mm256_set1_epi32(k as i32),
            _mm256_castps_si256(better),
        );
    }
    let cost_internal = _mm256_cvtss_f32(m) + half_area;
    let (kind, c0) = if cost_leaf < cost_internal {
        (Kind::Leaf, cost_leaf)
    } else {
        (Kind::Internal, cost_internal)
    };
    // The candidates: budget 0's cost, then each budget's best split.
    let s = _mm256_blend_ps::<1>(m, _mm256_set1_ps(c0));
    // Lanes moved up by 1, 2 and 4, lane 0 repeated below (harmless in a prefix
    // minimum or maximum, which holds lane 0 already).
    let up = |n: i32| {
        _mm256_setr_epi32(
            0,
            (1 - n).max(0),
            (2 - n).max(0),
            (3 - n).max(0),
            (4 - n).max(0),
            (5 - n).max(0),
            (6 - n).max(0),
            7 - n,
        )
    };
    let (up1, up2, up4) = (up(1), up(2), up(4));
    let mut low = _mm256_min_ps(s, _mm256_permutevar8x32_ps(s, up1));
    low = _mm256_min_ps(low, _mm256_permutevar8x32_ps(low, up2));
    low = _mm256_min_ps(low, _mm256_permutevar8x32_ps(low, up4));
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let takes = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(
        s,
        _mm256_permutevar8x32_ps(low, up1),
    ));
    // Budgets 1 to 6 may take their own split; none where budget 0's cost is NaN.
    let own = if c0.is_nan() {
        _mm256_setzero_si256()
    } else {
        _mm256_setr_epi32(0, -1, -1, -1, -1, -1, -1, 0)
    };
    let mut w = _mm256_and_si256(_mm256_and_si256(takes, own), lane);
    w = _mm256_max_epi32(w, _mm256_permutevar8x32_epi32(w, up1));
    w = _mm256_max_epi32(w, _mm256_permutevar8x32_epi32(w, up2));
    w = _mm256_max_epi32(w, _mm256_permutevar8x32_epi32(w, up4));
    let cost = _mm256_permutevar8x32_ps(s, w);
    // The bytes: kind, the left share of budget `w`'s split, and `w`.
    let first = _mm256_cmpeq_epi32(w, _mm256_setzero_si256());
    let kinds = _mm256_blendv_epi8(
        _mm256_set1_epi32(Kind::Distribute as i32),
        _mm256_set1_epi32(kind as i32),
        first,
    );
    let lefts = _mm256_and_si256(_mm256_permutevar8x32_epi32(best, w), _mm256_set1_epi32(7));
    let bytes = _mm256_or_si256(
        kinds,
        _mm256_or_si256(_mm256_slli_epi32::<2>(lefts), _mm256_slli_epi32::<5>(w)),
    );
    // Byte 0 of each lane, the two halves' four next to each other.
    let packed = _mm256_shuffle_epi8(
        bytes,
        _mm256_setr_epi8(
            0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, 0, 4, 8, 12, -1, -1, -1,
            -1, -1, -1, -1, -1, -1, -1, -1, -1,
        ),
    );
    let packed = _mm256_permutevar8x32_epi32(packed, _mm256_setr_epi32(0, 4, 0, 0, 0, 0, 0, 0));
    let choice = (_mm_cvtsi128_si64(_mm256_castsi256_si128(packed)) as u64).to_le_bytes();
    let mut out = Costs {
        cost: [0.0; 8],
        prims: num,
    };
    // SAFETY: `out.cost` is eight floats.
    unsafe { _mm256_storeu_ps(out.cost.as_mut_ptr(), cost) };
    (out, choice)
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

/// The wide subtree over position `p`: as [`Emitter::emit`] writes it, with the
/// subtrees of one of `serial_below` primitives or more emitted in parallel and joined in
/// order (each subtree's nodes but its root, and its primitives, are a run of
/// obvhs's lists, so joining only shifts their indices).
fn emit_tree(flat: &Flat, p: u32, serial_below: usize) -> Emitted {
    let prims = flat.prims_under(p) as usize;
    let serial = prims < serial_below;
    let mut top = Emitter {
        flat,
        nodes: Vec::with_capacity(if serial { prims / 2 + 1 } else { 9 }),
        primitive_indices: Vec::with_capacity(prims),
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
        .map(|&child| emit_tree(flat, child, serial_below))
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
}

impl Emitter<'_> {
    /// obvhs's `convert_to_cwbvh_impl` for the wide node `wide` over position `p`.
    fn emit(&mut self, wide: usize, p: u32) {
        let (internal, count) = self.node(wide, p);
        let base = self.nodes[wide].child_base_idx as usize;
        for (offset, &child) in internal[..count].iter().enumerate() {
            self.emit(base + offset, child);
        }
    }

    /// Writes the wide node `wide` over position `p`, appends its leaves' primitives
    /// and room for its internal children, and returns their positions in order.
    fn node(&mut self, wide: usize, p: u32) -> ([u32; 8], usize) {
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
            let b = self.flat.aabbs[child as usize];
            let lo = ((b.min - node_p) * rcp_e)
                .floor()
                .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
            let hi = ((b.max - node_p) * rcp_e)
                .ceil()
                .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
            node.child_min_x[i] = lo.x as u8;
            node.child_min_y[i] = lo.y as u8;
            node.child_min_z[i] = lo.z as u8;
            node.child_max_x[i] = hi.x as u8;
            node.child_max_y[i] = hi.y as u8;
            node.child_max_z[i] = hi.z as u8;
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
        decode(choices[choices.len() - 1 - p as usize][budget])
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
    fn leaf_primitives(&mut self, p: u32) -> u32 {
        let link = self.flat.links[p as usize];
        if link & LEAF != 0 {
            self.primitive_indices.push(link & !LEAF);
            return 1;
        }
        self.leaf_primitives(p + 1) + self.leaf_primitives(link)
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

    /// The choices as `decide` made them before they were bytes: obvhs's
    /// `calculate_cost_impl`, one budget at a time, with the search over every share.
    fn old_decide(
        half_area: f32,
        left: &Costs,
        right: &Costs,
        max_prims_per_leaf: u32,
    ) -> ([f32; 7], [Choice; 7]) {
        let num = left.prims + right.prims;
        let cost_leaf = if num <= max_prims_per_leaf {
            (num as f32) * half_area * PRIM_COST
        } else {
            f32::INFINITY
        };
        let (m, best) = search_splits(left.budgets(), right.budgets());
        let mut cost = [0f32; 7];
        let mut choice = [Choice {
            kind: Kind::Distribute,
            left: 0,
            right: 0,
        }; 7];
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
        (cost, choice)
    }

    /// Cost arrays as the cost model makes them (falling with the budget, with runs of
    /// equal values, some infinite) and arbitrary ones, each with `cost[7] = cost[6]`.
    fn cost_arrays() -> Vec<[f32; 8]> {
        let mut s = 2024u32;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            s
        };
        let mut arrays: Vec<[f32; 7]> = vec![[1.5; 7], [f32::INFINITY; 7], [0.0; 7]];
        for _ in 0..300 {
            let mut c = [0f32; 7];
            let mut x = (rnd() % 64) as f32 * 0.25 + 1e-3 * (rnd() % 7) as f32;
            for v in c.iter_mut() {
                *v = x;
                if rnd() % 3 != 0 {
                    x = (x - (rnd() % 4) as f32 * 0.125).max(0.0);
                }
            }
            if rnd() % 5 == 0 {
                c[0] = f32::INFINITY;
            }
            arrays.push(c);
            arrays.push(std::array::from_fn(|_| (rnd() % 16) as f32 * 0.5));
        }
        arrays
            .into_iter()
            .map(|c| std::array::from_fn(|i| c[i.min(6)]))
            .collect()
    }

    /// Oracle: the one-byte choices decode to the choices of the budget-at-a-time
    /// model, with the same costs; the AVX2 form gives the scalar one's bits. Over
    /// leaf sizes 1 to 3, leaf and inner children, box areas from zero to infinite
    /// and NaN (whose costs are NaN at every budget).
    #[test]
    fn decide_is_the_cost_model_in_any_form() {
        let arrays = cost_arrays();
        let forms = [Form::Scalar, Form::detect()];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            assert!(matches!(forms[1], Form::Avx2(_)), "the AVX2 form is tested");
        }
        let mut compared = 0;
        for (a, l) in arrays.iter().enumerate() {
            for (b, r) in arrays.iter().enumerate().skip(a % 5).step_by(5) {
                let prims = [(1, 1), (1, 2), (2, 2), (3, 40)][(a + b) % 4];
                let left = Costs {
                    cost: *l,
                    prims: prims.0,
                };
                let right = Costs {
                    cost: *r,
                    prims: prims.1,
                };
                let half_area = [0.0, 0.75, 3.0, 1e-30, 40.0, f32::INFINITY, f32::NAN][b % 7];
                let leaf = 1 + (a % 3) as u32;
                let (want_cost, want_choice) = old_decide(half_area, &left, &right, leaf);
                for form in forms {
                    let model = Model {
                        max_prims_per_leaf: leaf,
                        form,
                    };
                    let (costs, bytes) = model.decide(half_area, &left, &right);
                    let bits = |c: &[f32]| c.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        bits(&costs.cost[..7]),
                        bits(&want_cost),
                        "{form:?} {l:?} {r:?}"
                    );
                    assert_eq!(costs.cost[7].to_bits(), costs.cost[6].to_bits());
                    assert_eq!(costs.prims, prims.0 + prims.1);
                    assert_eq!(bytes[7], bytes[6]);
                    for (i, &byte) in bytes[..7].iter().enumerate() {
                        assert_eq!(
                            decode(byte),
                            want_choice[i],
                            "{form:?} budget {i} {l:?} {r:?}"
                        );
                    }
                    compared += 1;
                }
            }
        }
        assert!(compared > 20_000, "{compared}");
    }

    /// A leaf of the binary tree's bytes are all 0: a leaf choice (its splits are
    /// never read).
    #[test]
    fn a_zero_byte_is_a_leaf() {
        assert_eq!(decode(0).kind, Kind::Leaf);
        // Every valid byte comes back as it went in.
        for kind in [Kind::Leaf, Kind::Internal, Kind::Distribute] {
            for left in (0..7).chain([INVALID]) {
                for w in 0..7u8 {
                    let c = decode(encode(kind, left, w));
                    assert_eq!((c.kind, c.left), (kind, left));
                    if left != INVALID {
                        let right = if kind == Kind::Distribute {
                            w.wrapping_sub(1).wrapping_sub(left)
                        } else {
                            6 - left
                        };
                        assert_eq!(c.right, right);
                    } else {
                        assert_eq!(c.right, INVALID);
                    }
                }
            }
        }
    }

    #[test]
    fn best_splits_equal_the_search() {
        let mut s = 99u32;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            s
        };
        let mut arrays: Vec<[f32; 7]> = vec![[1.5; 7], [f32::INFINITY; 7], [0.0; 7]];
        for _ in 0..400 {
            // Falling, with runs of equal values and values that tie when added.
            let mut c = [0f32; 7];
            let mut x = (rnd() % 64) as f32 * 0.25 + 1e-3 * (rnd() % 7) as f32;
            for v in c.iter_mut() {
                *v = x;
                if rnd() % 3 != 0 {
                    x -= (rnd() % 4) as f32 * 0.125;
                    x = x.max(0.0);
                }
            }
            if rnd() % 5 == 0 {
                c[0] = f32::INFINITY;
            }
            arrays.push(c);
            // And not falling: the search must be taken.
            arrays.push(std::array::from_fn(|_| (rnd() % 16) as f32 * 0.5));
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
        let mut s = 12345u32;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            s as f32 / u32::MAX as f32
        };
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
                    same(
                        &tree_to_cwbvh_in(&tree, leaf, &mut bufs, Form::Scalar),
                        &want,
                    );
                }
            }
        }
    }
}
