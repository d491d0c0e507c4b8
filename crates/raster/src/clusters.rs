//! Clusters of a mesh's triangles, each with its own box, so that culling can skip the
//! parts of a mesh that cannot show (a stud under the brick above, the tubes inside a
//! brick) before their vertices are transformed.
//!
//! A cluster is a run of consecutive triangles in the mesh's own order, so that the
//! clusters that are kept draw their triangles in the order the whole mesh would: the
//! depth test keeps the first of two fragments at equal depth, and a different order
//! could change a pixel. LDraw's flattening writes a part primitive by primitive (a
//! stud's 48 triangles one after the other), so runs are spatially coherent; the runs
//! are found by splitting the sequence where the boxes of the two sides are smallest
//! (the surface area heuristic along the sequence), down to at most
//! [`CLUSTER_TRIANGLES`] triangles.
//!
//! Each cluster's vertices are copied into a mesh of its own ([`Clustered::mesh`]), in
//! the order of the clusters, so the vertices a run of clusters uses are one range:
//! only those are transformed. The copies are bit for bit the original vertices and
//! the triangles are the same in the same order, so drawing the copy gives the same
//! bytes as drawing the original.
//!
//! Clusters and runs of lines begin and end where the mesh's stud runs
//! ([`Mesh::studs`]) do, so a stud is a whole number of clusters and runs of lines; a
//! solid stud also gets low-detail geometry of its own ([`Clustered::low`], see `lod`)
//! that a frame may draw in its place.
//!
//! Built once per distinct mesh and kept between frames by [`ClusterCache`].

use crate::cull::MeshInfo;
use crate::lod::{
    InnerStud, LodStud, Shell, enclosed, free_end_plane, inside, lod_paints, push_low_stud,
    stud_sphere,
};
use konstrukt_math::Aabb;
use konstrukt_math::glam::Vec4;
use konstrukt_mesh::{Mesh, StudKind};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::{Arc, Weak};

/// The most triangles in one cluster.
pub(crate) const CLUSTER_TRIANGLES: usize = 64;
/// The fewest triangles on either side of a split (unless the run is shorter).
const MIN_SIDE: usize = 8;
/// A run of up to [`CLUSTER_TRIANGLES`] is still split where the two sides' cost
/// (surface area times triangles) is below this share of the whole's: a stud and the
/// piece of wall after it become two clusters.
const SPLIT_GAIN: f32 = 0.6;

/// Consecutive triangles of a mesh, with the vertices they use and their box.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Cluster {
    /// First triangle and one past the last, in [`Clustered::mesh`] (and the original).
    pub tris: [u32; 2],
    /// First vertex and one past the last, in [`Clustered::mesh`].
    pub verts: [u32; 2],
    /// The box of its vertices.
    pub bounds: Aabb,
}

/// Consecutive lines of a mesh and the box of their ends.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LineRun {
    /// First line and one past the last (edges, then conditional edges, counted on).
    pub lines: [u32; 2],
    /// The box of their ends.
    pub bounds: Aabb,
}

/// A mesh cut into clusters, with what culling needs of it.
pub(crate) struct Clustered {
    /// The original mesh with each cluster's vertices copied apart (see the module
    /// docs): the same triangles, colours and lines.
    pub mesh: Mesh,
    /// Its clusters, in the order of the triangles; together they hold every triangle.
    pub clusters: Vec<Cluster>,
    /// Runs of consecutive lines (edges, then conditional edges, counted on) with the
    /// box of their ends, in order; together they hold every line.
    pub line_runs: Vec<LineRun>,
    /// The whole mesh's box and largest triangles (none of a stud that may be drawn
    /// with less detail: the coarse depth buffer may only hold what is drawn).
    pub info: MeshInfo,
    /// The low-detail geometry of the solid studs, one after the other in the order of
    /// [`Clustered::studs`], in the mesh's frame and colours (see `lod`).
    pub low: Mesh,
    /// The studs that may be drawn with less detail, in the order of their triangles.
    pub studs: Vec<LodStud>,
    /// Per cluster, the index in [`Clustered::studs`] of the stud it belongs to, or
    /// [`NO_STUD`].
    pub cluster_stud: Vec<u32>,
    /// Per run of lines, likewise.
    pub run_stud: Vec<u32>,
    /// The tubes and posts that the level of detail skips when the eye is on the
    /// closed side of their free end, in the order of their triangles (see `lod`).
    pub inner: Vec<InnerStud>,
    /// Per cluster, the index in [`Clustered::inner`] of the tube or post it belongs
    /// to, or [`NO_STUD`].
    pub cluster_inner: Vec<u32>,
    /// Per run of lines, likewise.
    pub run_inner: Vec<u32>,
}

/// In [`Clustered::cluster_stud`] and [`Clustered::run_stud`]: no stud.
pub(crate) const NO_STUD: u32 = u32::MAX;

impl Clustered {
    /// Cuts `mesh` into clusters.
    pub fn new(mesh: &Mesh) -> Self {
        let boxes: Vec<Aabb> = (0..mesh.triangle_count())
            .map(|t| Aabb::from_points(mesh.triangle(t)))
            .collect();
        // Every stud run is cut apart from what is around it.
        let n_edges = mesh.edges.len() as u32;
        // Only runs in range, each after the last one kept: a mesh that breaks
        // `Mesh::studs`'s rules loses its level of detail, not its picture.
        let mut ends = [0u32; 3];
        let studs: Vec<&konstrukt_mesh::StudRun> = (mesh.studs.iter())
            .filter(|r| {
                let ranges = [r.triangles, r.edges, r.conditional_edges];
                let sizes = [
                    mesh.indices.len(),
                    mesh.edges.len(),
                    mesh.conditional_edges.len(),
                ];
                let fits = (ranges.iter().zip(sizes).zip(ends))
                    .all(|((&[a, b], n), end)| end <= a && a <= b && b as usize <= n);
                if fits {
                    ends = ranges.map(|[_, b]| b);
                }
                fits
            })
            .collect();
        // The tubes and posts under the part's top that the rest of it encloses, and
        // what else lies inside it with them (see `lod::inside`).
        let stud_tris: Vec<[u32; 2]> = studs.iter().map(|r| r.triangles).collect();
        let shell = Shell::new(mesh, &stud_tris, &[]);
        let candidates: Vec<(&konstrukt_mesh::StudRun, Vec4)> = (studs.iter())
            .filter(|r| matches!(r.kind, StudKind::Tube | StudKind::Post))
            .filter_map(|r| Some((*r, free_end_plane(&r.placement)?)))
            .filter(|(r, _)| enclosed(mesh, r, &shell))
            .collect();
        let mut inside_tris = match candidates.first() {
            Some((first, _)) => inside(mesh, first, &stud_tris),
            None => Vec::new(),
        };
        // Each tube again, without what is inside: it must be enclosed by what is drawn.
        let shell = Shell::new(mesh, &stud_tris, &inside_tris);
        let inner_runs: Vec<(&konstrukt_mesh::StudRun, Vec4)> = (candidates.iter().copied())
            .filter(|(r, _)| enclosed(mesh, r, &shell))
            .collect();
        if inner_runs.first().map(|r| r.0.triangles) != candidates.first().map(|r| r.0.triangles) {
            // What is inside was found from the first tube's side; without it, nothing.
            inside_tris.clear();
        }
        let flips = |flags: &[bool]| -> Vec<u32> {
            (1..flags.len())
                .filter(|&k| flags[k] != flags[k - 1])
                .map(|k| k as u32)
                .collect()
        };
        let tri_cuts: Vec<u32> = (studs.iter().flat_map(|r| r.triangles))
            .chain(flips(&inside_tris))
            .collect();
        let line_cuts: Vec<u32> = studs
            .iter()
            .flat_map(|r| {
                let [c0, c1] = r.conditional_edges;
                [r.edges[0], r.edges[1], n_edges + c0, n_edges + c1]
            })
            .collect();
        let runs = runs_of(&boxes, &tri_cuts);
        let line_boxes: Vec<Aabb> = (mesh.edges.iter().map(|e| e.ends))
            .chain(mesh.conditional_edges.iter().map(|e| e.ends))
            .map(Aabb::from_points)
            .collect();
        let line_runs: Vec<LineRun> = runs_of(&line_boxes, &line_cuts)
            .into_iter()
            .map(|[a, b]| LineRun {
                lines: [a, b],
                bounds: line_boxes[a as usize..b as usize]
                    .iter()
                    .fold(Aabb::EMPTY, |u, b| u.union(*b)),
            })
            .collect();
        let mut out = Mesh {
            positions: Vec::with_capacity(mesh.positions.len()),
            normals: Vec::with_capacity(mesh.normals.len()),
            uvs: Vec::new(),
            indices: Vec::with_capacity(mesh.indices.len()),
            normals_given: mesh.normals_given,
            face_colors: mesh.face_colors.clone(),
            edges: mesh.edges.clone(),
            conditional_edges: mesh.conditional_edges.clone(),
            cull_back_faces: mesh.cull_back_faces,
            studs: mesh.studs.clone(),
        };
        // The copy of each original vertex in the current cluster, marked by cluster.
        let mut copy = vec![(u32::MAX, 0u32); mesh.positions.len()];
        let mut clusters = Vec::with_capacity(runs.len());
        for (c, &[t0, t1]) in runs.iter().enumerate() {
            let v0 = out.positions.len() as u32;
            for t in t0..t1 {
                let tri = mesh.indices[t as usize].map(|i| {
                    let slot = &mut copy[i as usize];
                    if slot.0 != c as u32 {
                        *slot = (c as u32, out.positions.len() as u32);
                        out.positions.push(mesh.positions[i as usize]);
                        out.normals.push(mesh.normals[i as usize]);
                        if mesh.has_uvs() {
                            out.uvs.push(mesh.uvs[i as usize]);
                        }
                    }
                    slot.1
                });
                out.indices.push(tri);
            }
            let v1 = out.positions.len() as u32;
            let bounds = Aabb::from_points(out.positions[v0 as usize..v1 as usize].iter().copied());
            clusters.push(Cluster {
                tris: [t0, t1],
                verts: [v0, v1],
                bounds,
            });
        }
        // The solid studs that may be drawn with less detail, and their low geometry.
        let mut low = Mesh {
            cull_back_faces: mesh.cull_back_faces,
            ..Mesh::default()
        };
        let tinted = !mesh.face_colors.is_empty();
        let mut lod: Vec<LodStud> = Vec::new();
        let mut cluster_stud = vec![NO_STUD; clusters.len()];
        let mut run_stud = vec![NO_STUD; line_runs.len()];
        let first_cluster = |t: u32| clusters.partition_point(|c| c.tris[0] < t) as u32;
        let first_run = |l: u32| line_runs.partition_point(|r| r.lines[0] < l) as u32;
        // The 8-sided studs one after the other, then their caps likewise, so that
        // neighbouring studs at one level are one range of the low mesh.
        let lodded: Vec<(&konstrukt_mesh::StudRun, [konstrukt_mesh::Paint; 3])> = studs
            .iter()
            .filter(|_| !mesh.has_uvs())
            .filter_map(|run| Some((*run, lod_paints(mesh, run)?)))
            .collect();
        let sided: Vec<[[u32; 2]; 4]> = (lodded.iter())
            .map(|(run, p)| push_low_stud(&run.placement, *p, tinted, false, &mut low))
            .collect();
        let mut cap_mesh = Mesh::default();
        let caps: Vec<[[u32; 2]; 4]> = (lodded.iter())
            .map(|(run, p)| push_low_stud(&run.placement, *p, tinted, true, &mut cap_mesh))
            .collect();
        let base = [low.indices.len(), low.positions.len(), low.edges.len()].map(|n| n as u32);
        let caps: Vec<[[u32; 2]; 3]> = (caps.iter())
            .map(|[t, v, e, _]| {
                [
                    t.map(|i| i + base[0]),
                    v.map(|i| i + base[1]),
                    e.map(|i| i + base[2]),
                ]
            })
            .collect();
        (low.indices).extend(cap_mesh.indices.iter().map(|t| t.map(|i| i + base[1])));
        low.positions.extend(cap_mesh.positions);
        low.normals.extend(cap_mesh.normals);
        low.face_colors.extend(cap_mesh.face_colors);
        low.edges.extend(cap_mesh.edges);
        for (((run, _), cap), &[tris, verts, edges, conds]) in lodded.iter().zip(&caps).zip(&sided)
        {
            let (centre, radius, reach) = stud_sphere(&run.placement);
            let [c0, c1] = run.conditional_edges.map(|c| first_run(n_edges + c));
            let stud = LodStud {
                clusters: run.triangles.map(first_cluster),
                edge_runs: run.edges.map(first_run),
                cond_runs: [c0, c1],
                low_tris: tris,
                low_verts: verts,
                low_edges: edges,
                low_conds: conds, // counted on past the low mesh's edges below
                cap_tris: cap[0],
                cap_verts: cap[1],
                cap_edges: cap[2],
                centre,
                radius,
                reach,
            };
            let index = lod.len() as u32;
            let spans = [stud.edge_runs, stud.cond_runs];
            mark(
                &mut cluster_stud,
                &mut run_stud,
                stud.clusters,
                spans,
                index,
            );
            lod.push(stud);
        }
        // The tubes and posts under the part's top, and what lies inside with them.
        let mut inner: Vec<InnerStud> = Vec::new();
        let mut cluster_inner = vec![NO_STUD; clusters.len()];
        let mut run_inner = vec![NO_STUD; line_runs.len()];
        for &(run, plane) in &inner_runs {
            let [c0, c1] = run.conditional_edges.map(|c| first_run(n_edges + c));
            let stud = InnerStud {
                clusters: run.triangles.map(first_cluster),
                edge_runs: run.edges.map(first_run),
                cond_runs: [c0, c1],
                plane,
            };
            let index = inner.len() as u32;
            let spans = [stud.edge_runs, stud.cond_runs];
            mark(
                &mut cluster_inner,
                &mut run_inner,
                stud.clusters,
                spans,
                index,
            );
            inner.push(stud);
        }
        if !inner.is_empty() {
            // Triangles inside are hidden from the same side as the first tube. Lines
            // inside are drawn: a face in front of them is pushed back by its polygon
            // offset, at a slant by more than their depth behind it, so they show
            // through in the picture in full detail and skipping them would change
            // more pixels than the level of detail's bound allows.
            let all = |flags: &[bool], [a, b]: [u32; 2]| {
                a < b && (a as usize..b as usize).all(|k| flags.get(k).copied().unwrap_or(false))
            };
            for (c, cl) in clusters.iter().enumerate() {
                let free = cluster_inner[c] == NO_STUD && cluster_stud[c] == NO_STUD;
                if free && all(&inside_tris, cl.tris) {
                    cluster_inner[c] = 0;
                }
            }
        }
        let low_edges = low.edges.len() as u32;
        for stud in &mut lod {
            stud.low_conds = stud.low_conds.map(|c| c + low_edges);
        }
        // Neither the studs that may be drawn with less detail nor the tubes that
        // may be skipped stand for the mesh in the coarse depth buffer.
        let skip: Vec<[u32; 2]> = (lod.iter().map(|s| s.clusters))
            .filter(|[c0, c1]| c0 < c1)
            .map(|[c0, c1]| {
                [
                    clusters[c0 as usize].tris[0],
                    clusters[c1 as usize - 1].tris[1],
                ]
            })
            .chain(
                (clusters.iter().zip(&cluster_inner))
                    .filter(|(_, i)| **i != NO_STUD)
                    .map(|(c, _)| c.tris),
            )
            .collect();
        Self {
            info: MeshInfo::new(mesh, &skip),
            mesh: out,
            clusters,
            line_runs,
            low,
            studs: lod,
            cluster_stud,
            run_stud,
            inner,
            cluster_inner,
            run_inner,
        }
    }
}

/// Half the surface area of a box (0 for an empty one).
/// Marks clusters `clusters` and the runs of lines in `runs` (edges, then conditional
/// lines) as belonging to stud `index`.
fn mark(
    cluster_of: &mut [u32],
    run_of: &mut [u32],
    clusters: [u32; 2],
    runs: [[u32; 2]; 2],
    index: u32,
) {
    for c in clusters[0]..clusters[1] {
        cluster_of[c as usize] = index;
    }
    for [r0, r1] in runs {
        for r in r0..r1 {
            run_of[r as usize] = index;
        }
    }
}

fn half_area(b: &Aabb) -> f32 {
    if b.is_empty() {
        return 0.0;
    }
    let d = b.max - b.min;
    d.x * d.y + d.y * d.z + d.z * d.x
}

/// The runs of consecutive triangles (or lines) with boxes `boxes` that make the
/// clusters, in order; no run reaches over one of `cuts` (indices, in any order).
fn runs_of(boxes: &[Aabb], cuts: &[u32]) -> Vec<[u32; 2]> {
    let mut out = Vec::with_capacity(boxes.len() / (CLUSTER_TRIANGLES / 2) + 1);
    let mut ends: Vec<usize> = cuts
        .iter()
        .map(|&c| c as usize)
        .filter(|&c| c > 0 && c < boxes.len())
        .chain([boxes.len()])
        .collect();
    ends.sort_unstable();
    ends.dedup();
    // Pieces between cuts, the last first on the stack so that the first comes out
    // first.
    let mut stack: Vec<[usize; 2]> = ends
        .iter()
        .enumerate()
        .map(|(k, &end)| [if k == 0 { 0 } else { ends[k - 1] }, end])
        .rev()
        .collect();
    // Depth first, the left side first: runs come out in order.
    while let Some([a, b]) = stack.pop() {
        match split(&boxes[a..b]) {
            Some(k) => {
                stack.push([a + k, b]);
                stack.push([a, a + k]);
            }
            None if a < b => out.push([a as u32, b as u32]),
            None => {}
        }
    }
    out
}

/// Where to split a run of triangles with boxes `boxes`, or `None` to keep it whole.
fn split(boxes: &[Aabb]) -> Option<usize> {
    let n = boxes.len();
    const _: () = assert!(2 * MIN_SIDE <= CLUSTER_TRIANGLES);
    if n < 2 * MIN_SIDE {
        return None; // too short to split, and short enough to keep
    }
    // Boxes of every prefix and suffix.
    let mut suffix = vec![Aabb::EMPTY; n + 1];
    for k in (0..n).rev() {
        suffix[k] = suffix[k + 1].union(boxes[k]);
    }
    let mut prefix = Aabb::EMPTY;
    let mut best = (f32::INFINITY, 0usize);
    for (k, b) in boxes.iter().enumerate().take(n - MIN_SIDE) {
        prefix = prefix.union(*b);
        let left = k + 1;
        if left < MIN_SIDE {
            continue;
        }
        let cost = half_area(&prefix) * left as f32 + half_area(&suffix[left]) * (n - left) as f32;
        if cost < best.0 {
            best = (cost, left);
        }
    }
    let whole = half_area(&suffix[0]) * n as f32;
    let worth = n > CLUSTER_TRIANGLES || best.0 < SPLIT_GAIN * whole;
    (worth && best.0.is_finite()).then_some(best.1)
}

/// The clustered meshes of the last frame, by mesh: a mesh is cut once and kept as long
/// as frames draw it.
#[derive(Default)]
pub(crate) struct ClusterCache {
    /// By the mesh's address; the weak pointer tells whether it is still that mesh.
    entries: HashMap<usize, (Weak<Mesh>, Arc<Clustered>)>,
}

impl ClusterCache {
    /// The clustered form of each of `meshes`, cut where not cut before; forgets the
    /// meshes no longer drawn.
    pub fn get(&mut self, meshes: &[Arc<Mesh>]) -> Vec<Arc<Clustered>> {
        let mut old = std::mem::take(&mut self.entries);
        let mut found: Vec<Option<Arc<Clustered>>> = meshes
            .iter()
            .map(|m| {
                let key = Arc::as_ptr(m) as usize;
                match old.get(&key) {
                    Some((weak, c))
                        if std::ptr::eq(weak.as_ptr(), Arc::as_ptr(m))
                            && weak.strong_count() > 0 =>
                    {
                        Some(c.clone())
                    }
                    _ => None,
                }
            })
            .collect();
        let built: Vec<(usize, Arc<Clustered>)> = found
            .par_iter()
            .enumerate()
            .filter(|(_, f)| f.is_none())
            .map(|(k, _)| (k, Arc::new(Clustered::new(&meshes[k]))))
            .collect();
        for (k, c) in built {
            found[k] = Some(c);
        }
        let found: Vec<Arc<Clustered>> = found.into_iter().flatten().collect();
        for (m, c) in meshes.iter().zip(&found) {
            let key = Arc::as_ptr(m) as usize;
            old.remove(&key);
            self.entries.insert(key, (Arc::downgrade(m), c.clone()));
        }
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_mesh::StandardPart;

    #[test]
    fn clusters_hold_every_triangle_in_order_with_the_same_corners() {
        for part in [
            StandardPart::Sphere,
            StandardPart::Cube,
            StandardPart::Cylinder,
        ] {
            let mesh = part.generate();
            let c = Clustered::new(&mesh);
            assert_eq!(c.mesh.indices.len(), mesh.indices.len());
            let mut next = 0;
            for cl in &c.clusters {
                assert_eq!(cl.tris[0], next);
                assert!(cl.tris[1] > cl.tris[0]);
                assert!((cl.tris[1] - cl.tris[0]) as usize <= CLUSTER_TRIANGLES);
                next = cl.tris[1];
                for t in cl.tris[0]..cl.tris[1] {
                    let t = t as usize;
                    // The same corners, normals, and only the cluster's vertices.
                    assert_eq!(c.mesh.triangle(t), mesh.triangle(t));
                    for (&i, &j) in c.mesh.indices[t].iter().zip(&mesh.indices[t]) {
                        assert!((cl.verts[0]..cl.verts[1]).contains(&i));
                        assert_eq!(c.mesh.normals[i as usize], mesh.normals[j as usize]);
                        assert!(cl.bounds.contains(c.mesh.positions[i as usize]));
                    }
                }
            }
            assert_eq!(next as usize, mesh.indices.len());
            assert_eq!(c.mesh.edges, mesh.edges);
            let lines = mesh.edges.len() + mesh.conditional_edges.len();
            let mut next = 0;
            for run in &c.line_runs {
                assert_eq!(run.lines[0], next);
                next = run.lines[1];
            }
            assert_eq!(next as usize, lines);
        }
    }

    #[test]
    fn a_sphere_is_cut_into_small_pieces() {
        let mesh = StandardPart::Sphere.generate();
        let c = Clustered::new(&mesh);
        assert!(c.clusters.len() >= mesh.triangle_count() / CLUSTER_TRIANGLES);
        let whole = half_area(&mesh.bounds());
        for cl in &c.clusters {
            assert!(half_area(&cl.bounds) < whole * 0.5, "{cl:?}");
        }
    }

    /// A cube, then three 8-sided studs tagged as solid studs, with lines.
    fn studded() -> Mesh {
        use crate::lod::push_low_stud;
        use konstrukt_math::glam::{Affine3A, Vec3};
        use konstrukt_mesh::{Paint, StudKind, StudRun};
        let mut mesh = StandardPart::Cube.generate();
        mesh.uvs.clear(); // a textured mesh keeps its studs in full
        for k in 0..3 {
            let placement = Affine3A::from_scale_rotation_translation(
                Vec3::splat(0.05),
                konstrukt_math::glam::Quat::from_rotation_x(std::f32::consts::PI),
                Vec3::new(k as f32 - 1.0, 0.5, 0.0),
            );
            let paints = [Paint::Inherit, Paint::InheritEdge, Paint::InheritEdge];
            let [t, _, e, c] = push_low_stud(&placement, paints, false, false, &mut mesh);
            mesh.studs.push(StudRun {
                kind: StudKind::Solid,
                triangles: t,
                edges: e,
                conditional_edges: c,
                placement,
            });
        }
        assert!(mesh.is_consistent());
        mesh
    }

    #[test]
    fn clusters_and_line_runs_begin_and_end_with_the_studs() {
        let mesh = studded();
        let c = Clustered::new(&mesh);
        assert_eq!(c.studs.len(), 3);
        let n_edges = mesh.edges.len() as u32;
        for (k, (stud, run)) in c.studs.iter().zip(&mesh.studs).enumerate() {
            let [c0, c1] = stud.clusters.map(|i| i as usize);
            assert_eq!(c.clusters[c0].tris[0], run.triangles[0]);
            assert_eq!(c.clusters[c1 - 1].tris[1], run.triangles[1]);
            assert!((c0..c1).all(|i| c.cluster_stud[i] == k as u32));
            let [r0, r1] = stud.edge_runs.map(|i| i as usize);
            assert_eq!(c.line_runs[r0].lines[0], run.edges[0]);
            assert_eq!(c.line_runs[r1 - 1].lines[1], run.edges[1]);
            let [r0, r1] = stud.cond_runs.map(|i| i as usize);
            assert_eq!(c.line_runs[r0].lines[0], n_edges + run.conditional_edges[0]);
            assert_eq!(
                c.line_runs[r1 - 1].lines[1],
                n_edges + run.conditional_edges[1]
            );
            // Its low forms: 24 and 8 triangles, 16 and 8 edges, 8 conditional lines.
            let len = |[a, b]: [u32; 2]| b - a;
            assert_eq!(len(stud.low_tris), 24);
            assert_eq!(len(stud.cap_tris), 8);
            assert_eq!(len(stud.low_edges), 16);
            assert_eq!(len(stud.cap_edges), 8);
            assert_eq!(len(stud.low_conds), 8);
            assert!(stud.low_conds[0] >= c.low.edges.len() as u32);
        }
        assert!(c.low.is_consistent());
        // The cube's clusters are no stud's.
        assert_eq!(c.cluster_stud[0], NO_STUD);
        // The stud triangles are not occluders: the cube's 12 are all there are.
        assert_eq!(c.info.occluders.len(), 12);

        // Runs that overlap, come back or reach past the end are left out, not obeyed.
        let mut bad = mesh.clone();
        let first = bad.studs[0];
        bad.studs.insert(1, first);
        bad.studs.push(konstrukt_mesh::StudRun {
            triangles: [0, 10_000],
            ..first
        });
        let c = Clustered::new(&bad);
        assert_eq!(c.studs.len(), 3);
    }

    #[test]
    fn the_cache_keeps_a_mesh_while_it_lives() {
        let a = Arc::new(StandardPart::Cube.generate());
        let b = Arc::new(StandardPart::Sphere.generate());
        let mut cache = ClusterCache::default();
        let first = cache.get(&[a.clone(), b.clone()]);
        let again = cache.get(&[b.clone(), a.clone()]);
        assert!(Arc::ptr_eq(&first[0], &again[1]));
        assert!(Arc::ptr_eq(&first[1], &again[0]));
        drop(again);
        cache.get(std::slice::from_ref(&a));
        assert_eq!(cache.entries.len(), 1, "b is forgotten");
    }
}
