//! The bottom level's build: a large mesh's triangles split into a few parts at the
//! median of their centres, each part built by obvhs's PLOC (with reinsertion) as its
//! own rayon task, the parts joined under binary nodes and the whole made into one
//! CWBVH by [`crate::convert`].
//!
//! obvhs's PLOC is serial below 300,000 primitives (its merge passes) and its CWBVH
//! conversion is serial at any size, so on two cores one mesh kept one core busy. The
//! parts are fixed by the mesh alone (the same split on any number of threads), so the
//! BVH, and with it every picture, is the same on one core or many.

use crate::convert::FlatBuffers;
use konstrukt_math::glam::Vec3A;
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::bvh2::reinsertion::ReinsertionOptimizer;
use obvhs::ploc::PlocBuilder;
use rayon::prelude::*;
use std::sync::Mutex;

/// Parts are at least this many triangles; smaller meshes are built in one piece, as
/// obvhs builds them.
pub(crate) const MIN_PART: usize = 16_384;
/// At most `2^MAX_SPLITS` parts: four keep two cores busy while one part finishes.
const MAX_SPLITS: u32 = 2;
/// From this many triangles the split's keys and centres are computed in parallel.
const PAR_SPLIT: usize = 1 << 18;
/// At most this many sets of buffers are kept for later builds (one for each build
/// running at the same time, as the scene's parts are built).
const MAX_KEPT: usize = 16;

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
/// is memory kept after the last build, at most [`MAX_KEPT`] sets of about 400 bytes
/// a triangle of the largest mesh each set has built.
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
    boxes: Vec<Aabb>,
    ploc: PlocBuilder,
    reinsertion: ReinsertionOptimizer,
    bvh: Bvh2,
}

/// The kept sets of buffers.
static KEPT: Mutex<Vec<Scratch>> = Mutex::new(Vec::new());

impl Scratch {
    /// A kept set of buffers, or a new one.
    pub(crate) fn take() -> Self {
        let mut kept = KEPT.lock().unwrap_or_else(|e| e.into_inner());
        kept.pop().unwrap_or_default()
    }

    /// Keeps these buffers for a later build.
    pub(crate) fn give_back(self) {
        let mut kept = KEPT.lock().unwrap_or_else(|e| e.into_inner());
        if kept.len() < MAX_KEPT {
            kept.push(self);
        }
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
        keys.par_iter_mut().zip(&*ids).for_each(key);
    } else {
        keys.iter_mut().zip(&*ids).for_each(key);
    }
    let mid = ids.len() / 2;
    keys.select_nth_unstable(mid);
    for (id, key) in ids.iter_mut().zip(&*keys) {
        *id = *key as u32;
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
/// the same tree as `PlocBuilder::with_capacity(n).build(..)` and a fresh optimiser.
fn part<'a>(
    boxes: &[Aabb],
    ids: &[u32],
    ps: &'a mut PartScratch,
    params: &BvhBuildParams,
) -> Tree<'a> {
    ps.boxes.clear();
    ps.boxes.extend(ids.iter().map(|&i| boxes[i as usize]));
    let mut indices = std::mem::take(&mut ps.bvh.primitive_indices);
    indices.clear();
    indices.extend(0..ids.len() as u32);
    // A new builder holds 128 zeroed boxes here, which its parallel start (from
    // 500,000 primitives) folds into the total box: the same for a kept one.
    ps.ploc.local_aabbs.clear();
    ps.ploc
        .local_aabbs
        .resize(128, Aabb::new(Vec3A::ZERO, Vec3A::ZERO));
    ps.ploc.build_with_bvh(
        &mut ps.bvh,
        params.ploc_search_distance,
        &ps.boxes,
        indices,
        params.sort_precision,
        params.search_depth_threshold,
    );
    // PLOC's leaves index `primitive_indices` by their position in `ps.boxes`; make
    // those entries the mesh's triangle indices.
    ps.bvh.primitive_indices.clear();
    ps.bvh.primitive_indices.extend_from_slice(ids);
    ps.reinsertion
        .run(&mut ps.bvh, params.reinsertion_batch_ratio, None);
    Tree::Part(&ps.bvh)
}

#[cfg(test)]
mod tests {
    use super::ordered_bits;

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
