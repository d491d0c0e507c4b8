//! Whether two triangle meshes interpenetrate deeper than a tolerance, decided on
//! their triangles by separating axes.
//!
//! Two meshes' surfaces penetrate as deep as their deepest pair of triangles, and the
//! penetration depth of two triangles (the shortest move that parts them) is the least
//! overlap of their projections on the axes that can separate two convex polytopes:
//! each triangle's normal and the nine cross products of an edge of one with an edge of
//! the other. The Minkowski difference of two triangles has facets only with those
//! normals, so no other direction gives a shorter move. Coplanar triangles overlap by
//! nothing along their common normal: touching faces are never deep.
//!
//! This is the same measure as parry's contact between two triangle meshes (the deepest
//! triangle pair, each pair by GJK and EPA) without the iterations: a pair is settled by
//! at most eleven projections, most pairs by the first few, and the answer does not
//! depend on which mesh is asked first. Computed in `f64`, in the first mesh's frame.

use crate::geometry::MeshShape;
use konstrukt_math::Aabb;
use konstrukt_math::glam::{DVec3, Quat, Vec3};

/// A triangle mesh in its pose: rotation, then translation.
pub(crate) struct PosedMesh<'a> {
    pub(crate) mesh: &'a MeshShape,
    pub(crate) rotation: Quat,
    pub(crate) translation: Vec3,
}

/// Whether some triangle of `a` and some triangle of `b` interpenetrate deeper than
/// `tol`.
pub(crate) fn meshes_deeper_than(a: &PosedMesh<'_>, b: &PosedMesh<'_>, tol: f32) -> bool {
    // Walk the smaller mesh's triangles and look each up in the larger one's tree.
    let (big, small) = if a.mesh.triangle_count() >= b.mesh.triangle_count() {
        (a, b)
    } else {
        (b, a)
    };
    let tol = f64::from(tol);
    // `small`'s frame into `big`'s, in f64.
    let big_inv = big.rotation.as_dquat().inverse();
    let rot = big_inv * small.rotation.as_dquat();
    let shift = big_inv * (small.translation - big.translation).as_dvec3();
    let to_big = |p: Vec3| rot * p.as_dvec3() + shift;
    let big_box = big.mesh.bounds();
    let big_lo = big_box.min.as_dvec3();
    let big_hi = big_box.max.as_dvec3();
    // `big`'s bounds seen from `small`'s frame: the triangles of `small` outside them
    // cannot reach `big`.
    let back = rot.inverse();
    let in_small = Aabb::from_points(
        big_box
            .corners()
            .map(|c| (back * (c.as_dvec3() - shift)).as_vec3()),
    );
    small.mesh.any_triangle_in(&in_small, |j| {
        let u = small.mesh.corners(j).map(to_big);
        let (lo, hi) = bounds(&u);
        if !deeper_boxes(lo, hi, big_lo, big_hi, tol) {
            return false;
        }
        let query = Aabb::new(lo.as_vec3(), hi.as_vec3());
        big.mesh.any_triangle_in(&query, |i| {
            let t = big.mesh.corners(i).map(Vec3::as_dvec3);
            let (tlo, thi) = bounds(&t);
            deeper_boxes(lo, hi, tlo, thi, tol) && triangles_deeper_than(&t, &u, tol)
        })
    })
}

fn bounds(t: &[DVec3; 3]) -> (DVec3, DVec3) {
    (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]))
}

/// Whether moving one box off the other takes more than `tol` along every axis
/// (otherwise what they hold is parted by a move of `tol` at most). Along an axis that
/// move is the shorter way out, which for a flat triangle inside a wider one's extent is
/// more than the extents' intersection.
fn deeper_boxes(alo: DVec3, ahi: DVec3, blo: DVec3, bhi: DVec3, tol: f64) -> bool {
    (ahi - blo).min(bhi - alo).cmpgt(DVec3::splat(tol)).all()
}

/// Whether triangles `t` and `u` interpenetrate deeper than `tol`: their projections
/// overlap by more than `tol` on every separating axis.
pub(crate) fn triangles_deeper_than(t: &[DVec3; 3], u: &[DVec3; 3], tol: f64) -> bool {
    least_overlap(t, u, tol) > tol
}

/// The least overlap of the projections of `t` and `u` over the separating axes (their
/// penetration depth when positive), or the first overlap found at or below `stop`.
fn least_overlap(t: &[DVec3; 3], u: &[DVec3; 3], stop: f64) -> f64 {
    let te = [t[1] - t[0], t[2] - t[1], t[0] - t[2]];
    let ue = [u[1] - u[0], u[2] - u[1], u[0] - u[2]];
    let normals = [te[0].cross(te[1]), ue[0].cross(ue[1])];
    let crosses = te
        .iter()
        .flat_map(|&e| ue.iter().map(move |&f| nearly_parallel(e, f)));
    let mut least = f64::INFINITY;
    for axis in normals.into_iter().chain(crosses) {
        let len = axis.length();
        if len == 0.0 || !len.is_finite() {
            // A degenerate triangle's normal, or parallel edges: no facet of the
            // Minkowski difference has this normal, so it is no way apart.
            continue;
        }
        let project = |p: &[DVec3; 3]| {
            let d = [p[0].dot(axis), p[1].dot(axis), p[2].dot(axis)];
            (d[0].min(d[1]).min(d[2]), d[0].max(d[1]).max(d[2]))
        };
        let (t_lo, t_hi) = project(t);
        let (u_lo, u_hi) = project(u);
        least = least.min((t_hi - u_lo).min(u_hi - t_lo) / len);
        if least <= stop {
            break;
        }
    }
    least
}

/// `e × f`, or zero where the edges are parallel to within rounding (their cross
/// product is then noise, not an axis).
fn nearly_parallel(e: DVec3, f: DVec3) -> DVec3 {
    let c = e.cross(f);
    if c.length_squared() <= 1e-24 * e.length_squared() * f.length_squared() {
        DVec3::ZERO
    } else {
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [DVec3; 3] {
        [a, b, c].map(DVec3::from_array)
    }

    #[test]
    fn coplanar_triangles_are_never_deep() {
        let t = tri([0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]);
        let u = tri([1.0, 1.0, 0.0], [3.0, 1.0, 0.0], [1.0, 3.0, 0.0]);
        assert!(!triangles_deeper_than(&t, &u, 1e-6));
    }

    #[test]
    fn a_triangle_through_another_is_as_deep_as_the_shorter_way_out() {
        // A horizontal triangle, and a vertical one through it reaching 1 below and
        // 3 above: the shortest way apart is to lift the vertical one by 1.
        let t = tri([-5.0, 0.0, -5.0], [5.0, 0.0, -5.0], [0.0, 0.0, 5.0]);
        let u = tri([-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 3.0, 0.0]);
        assert!(triangles_deeper_than(&t, &u, 0.9));
        assert!(!triangles_deeper_than(&t, &u, 1.1));
        // Lifted by 0.95 it reaches 0.05 below: deep beyond 0.04, not beyond 0.06.
        let lifted = u.map(|p| p + DVec3::new(0.0, 0.95, 0.0));
        assert!(triangles_deeper_than(&t, &lifted, 0.04));
        assert!(!triangles_deeper_than(&t, &lifted, 0.06));
    }

    #[test]
    fn apart_and_touching_triangles_are_not_deep() {
        let t = tri([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let apart = t.map(|p| p + DVec3::new(0.0, 0.0, 0.5));
        assert!(!triangles_deeper_than(&t, &apart, 0.0));
        // Corner on the face.
        let touching = tri([0.2, 0.2, 0.0], [0.2, 0.2, 1.0], [0.5, 0.2, 1.0]);
        assert!(!triangles_deeper_than(&t, &touching, 1e-9));
    }

    /// A small deterministic generator (xorshift), so the tests need no crate.
    fn generator() -> impl FnMut() -> f64 {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    #[test]
    fn separating_axes_agree_with_sampled_directions_on_random_triangles() {
        // The depth is the least overlap over all directions; sampled directions give
        // an upper bound, within the sampling's reach (overlap changes by at most the
        // triangles' extent times the angle to the nearest sample).
        let n = 40_000;
        let dirs: Vec<DVec3> = (0..n)
            .map(|i| {
                let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let r = (1.0 - y * y).sqrt();
                let phi = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
                DVec3::new(r * phi.cos(), y, r * phi.sin())
            })
            .collect();
        let reach = 2.0 * 3f64.sqrt() * (4.0 * std::f64::consts::PI / n as f64).sqrt();
        let mut next = generator();
        let mut deep = 0;
        for _ in 0..300 {
            let mut p = || DVec3::new(next(), next(), next());
            let t = [p(), p(), p()];
            let u = [p(), p(), p()];
            let sampled = dirs
                .iter()
                .map(|&d| {
                    let pr = |q: &[DVec3; 3]| {
                        let v = q.map(|x| x.dot(d));
                        (v[0].min(v[1]).min(v[2]), v[0].max(v[1]).max(v[2]))
                    };
                    let ((a0, a1), (b0, b1)) = (pr(&t), pr(&u));
                    (a1 - b0).min(b1 - a0)
                })
                .fold(f64::INFINITY, f64::min);
            // Apart pairs (negative overlaps) differ: the widest gap need not lie along
            // an axis, and only depth is asked for.
            let exact = least_overlap(&t, &u, f64::NEG_INFINITY).max(0.0);
            let sampled = sampled.max(0.0);
            assert!(exact <= sampled + 1e-12, "{exact} above {sampled}");
            assert!(exact >= sampled - reach, "{exact} far below {sampled}");
            deep += usize::from(exact > 0.0);
        }
        // Random triangles in one cube cross often: both kinds of pair were seen.
        assert!(deep > 20 && deep < 280, "{deep} of 300 deep");
    }

    #[test]
    fn separating_axes_agree_with_parrys_contact_on_random_triangles() {
        // The measure the mesh test used before: parry's contact of two meshes (GJK,
        // then EPA on the triangle pair), asked both ways round.
        let mut next = generator();
        let (mut compared, mut deep) = (0, 0);
        for _ in 0..500 {
            let mut p = || Vec3::new(next() as f32, next() as f32, next() as f32);
            let (t, u) = ([p(), p(), p()], [p(), p(), p()]);
            let shape = |c: [Vec3; 3]| MeshShape::new(&c, vec![[0, 1, 2]], false);
            let (Some(a), Some(b)) = (shape(t), shape(u)) else {
                continue;
            };
            let id = crate::geometry::Pose::new(Quat::IDENTITY, Vec3::ZERO);
            let parry = |x: &MeshShape, y: &MeshShape| {
                use crate::geometry::{Solid, contact};
                match contact(&id, Solid::Mesh(x), &id, Solid::Mesh(y)) {
                    Ok(Some(d)) => f64::from(-d),
                    _ => 0.0,
                }
            };
            let theirs = parry(&a, &b).max(parry(&b, &a)).max(0.0);
            let ours = least_overlap(
                &t.map(Vec3::as_dvec3),
                &u.map(Vec3::as_dvec3),
                f64::NEG_INFINITY,
            )
            .max(0.0);
            assert!(
                (theirs - ours).abs() < 2e-3,
                "parry {theirs}, axes {ours}: {t:?} {u:?}"
            );
            compared += 1;
            deep += usize::from(ours > 0.05);
        }
        assert!(
            compared > 400 && deep > 40,
            "{compared} compared, {deep} deep"
        );
    }

    #[test]
    fn meshes_agree_with_parrys_contact_in_random_poses() {
        use konstrukt_mesh::StandardPart;
        let shape = |part: StandardPart| {
            let m = part.generate();
            MeshShape::new(&m.positions, m.indices.clone(), true).expect("mesh")
        };
        let parts = [
            StandardPart::Cube,
            StandardPart::Cylinder,
            StandardPart::Cone,
        ];
        let shapes: Vec<MeshShape> = parts.into_iter().map(shape).collect();
        let mut next = generator();
        let (mut deep, mut apart) = (0, 0);
        for k in 0..400 {
            let (sa, sb) = (&shapes[k % 3], &shapes[(k / 3) % 3]);
            // Half the poses turned at random, half alike (faces then lie on the same
            // planes, and flat triangles have flat boxes).
            let rotation = if k % 2 == 0 {
                let axis = Vec3::new(next() as f32, next() as f32, next() as f32);
                Quat::from_axis_angle(axis.try_normalize().unwrap_or(Vec3::Y), next() as f32 * 3.0)
            } else {
                Quat::IDENTITY
            };
            let translation = Vec3::new(next() as f32, next() as f32, next() as f32) * 1.2;
            let (pa, pb) = (
                PosedMesh {
                    mesh: sa,
                    rotation: Quat::IDENTITY,
                    translation: Vec3::ZERO,
                },
                PosedMesh {
                    mesh: sb,
                    rotation,
                    translation,
                },
            );
            let (a, b) = (
                crate::geometry::Pose::new(pa.rotation, pa.translation),
                crate::geometry::Pose::new(pb.rotation, pb.translation),
            );
            use crate::geometry::{Solid, contact};
            let depth = |p, x, q, y| match contact(p, Solid::Mesh(x), q, Solid::Mesh(y)) {
                Ok(Some(d)) => -d,
                _ => 0.0,
            };
            let theirs = depth(&a, sa, &b, sb).max(depth(&b, sb, &a, sa));
            for tol in [0.01f32, 0.05, 0.2] {
                if theirs > tol * 1.01 + 1e-4 {
                    assert!(
                        meshes_deeper_than(&pa, &pb, tol),
                        "{k}: parry {theirs} > {tol}"
                    );
                    deep += 1;
                } else if theirs < tol * 0.99 - 1e-4 {
                    assert!(
                        !meshes_deeper_than(&pa, &pb, tol),
                        "{k}: parry {theirs} < {tol}"
                    );
                    apart += 1;
                }
            }
        }
        assert!(deep > 100 && apart > 100, "{deep} deep, {apart} apart");
    }
}
