//! The bottom level's build: a large mesh's triangles split into a few parts at the
//! median of their centres, each part built by obvhs's PLOC (with reinsertion) as its
//! own rayon task, the parts joined under binary nodes and the whole made into one
//! CWBVH by [`crate::convert`].
//!
//! obvhs's PLOC is serial below 300,000 primitives (its merge passes) and its CWBVH
//! conversion is serial at any size, so on two cores one mesh kept one core busy. The
//! parts are fixed by the mesh alone (the same split on any number of threads), so the
//! BVH, and with it every picture, is the same on one core or many.

use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;

/// Parts are at least this many triangles; smaller meshes are built in one piece, as
/// obvhs builds them.
pub(crate) const MIN_PART: usize = 16_384;
/// At most `2^MAX_SPLITS` parts: four keep two cores busy while one part finishes.
const MAX_SPLITS: u32 = 2;

/// A binary BVH made of parts.
pub(crate) enum Tree {
    /// One part, built by PLOC; its primitive indices are the mesh's triangle indices.
    Part(Bvh2),
    /// Two trees under one node with their joint box.
    Split(Aabb, Box<Tree>, Box<Tree>),
}

impl Tree {
    /// The box around everything in the tree.
    pub(crate) fn aabb(&self) -> Aabb {
        match self {
            Tree::Part(b) => *b.nodes[0].aabb(),
            Tree::Split(aabb, _, _) => *aabb,
        }
    }
}

/// The binary BVH over the triangles with boxes `boxes` (at least one).
pub(crate) fn build(boxes: &[Aabb], params: &BvhBuildParams) -> Tree {
    assert!(!boxes.is_empty(), "a BVH needs a primitive");
    assert!(boxes.len() < u32::MAX as usize, "too many triangles");
    let mut ids: Vec<u32> = (0..boxes.len() as u32).collect();
    split(boxes, &mut ids, MAX_SPLITS, params)
}

fn split(boxes: &[Aabb], ids: &mut [u32], depth: u32, params: &BvhBuildParams) -> Tree {
    if depth == 0 || ids.len() < 2 * MIN_PART {
        return part(boxes, ids, params);
    }
    let mut centres = Aabb::empty();
    for &i in ids.iter() {
        centres.extend(boxes[i as usize].center());
    }
    let axis = centres.largest_axis();
    // The centres' coordinates as ordered integers with the index below them: a total
    // order (ties by index), and one 8-byte word a comparison.
    let mut keys: Vec<u64> = ids
        .iter()
        .map(|&i| {
            let b = &boxes[i as usize];
            (u64::from(ordered_bits(b.min[axis] + b.max[axis])) << 32) | u64::from(i)
        })
        .collect();
    let mid = ids.len() / 2;
    keys.select_nth_unstable(mid);
    for (id, key) in ids.iter_mut().zip(&keys) {
        *id = *key as u32;
    }
    let (left, right) = ids.split_at_mut(mid);
    let (a, b) = rayon::join(
        || split(boxes, left, depth - 1, params),
        || split(boxes, right, depth - 1, params),
    );
    Tree::Split(a.aabb().union(&b.aabb()), Box::new(a), Box::new(b))
}

/// The bits of `x` as an integer in the order of the floats (NaN aside).
fn ordered_bits(x: f32) -> u32 {
    let b = x.to_bits();
    if b >> 31 == 1 { !b } else { b | 1 << 31 }
}

/// obvhs's PLOC build with reinsertion over the triangles `ids`.
fn part(boxes: &[Aabb], ids: &[u32], params: &BvhBuildParams) -> Tree {
    let own: Vec<Aabb> = ids.iter().map(|&i| boxes[i as usize]).collect();
    let mut bvh2 = obvhs::ploc::PlocBuilder::with_capacity(own.len()).build(
        params.ploc_search_distance,
        &own,
        (0..own.len() as u32).collect(),
        params.sort_precision,
        params.search_depth_threshold,
    );
    // PLOC's leaves index `primitive_indices` by their position in `own`; make those
    // entries the mesh's triangle indices.
    bvh2.primitive_indices = ids.to_vec();
    obvhs::bvh2::reinsertion::ReinsertionOptimizer::default().run(
        &mut bvh2,
        params.reinsertion_batch_ratio,
        None,
    );
    Tree::Part(bvh2)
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
