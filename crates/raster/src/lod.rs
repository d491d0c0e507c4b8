//! Level of detail for studs: a solid stud ([`StudKind::Solid`], LDraw's `stud.dat`)
//! that covers only a few pixels is drawn with the eight sides of LDraw's fast-draw
//! `p/8/stud.dat` instead of sixteen: 24 triangles instead of 48, 16 edges and 8
//! conditional lines instead of 32 and 16.
//!
//! The low-detail stud is made here, in code, from the stud's placement
//! ([`StudRun::placement`]), so it needs nothing from the library: its corners are
//! every other corner of the full stud's (angles `k·45°` of the sixteen at `k·22.5°`),
//! so it lies inside the full stud and its silhouette is at most `r·(cos 11.25° −
//! cos 22.5°) ≈ 0.057·r` inside the full one's. Which stud is drawn how is decided per
//! frame and instance from the stud's projected diameter ([`LodView`]); the picture
//! changes only where a small stud's outline does, by the bound that
//! `docs/PERFORMANCE.md` documents and `tests/lod.rs` checks.

use konstrukt_math::glam::{Affine3A, Mat3, Mat4, Vec3, Vec4};
use konstrukt_mesh::{ConditionalLine, EdgeLine, Mesh, Paint, StudKind, StudRun};

/// Sides of a low-detail stud.
pub(crate) const LOW_SIDES: usize = 8;
/// A stud's radius and height in its own frame (LDU), as `stud.dat` draws it.
const RADIUS: f32 = 6.0;
const HEIGHT: f32 = 4.0;

/// A stud of a mesh that may be drawn with less detail: where its full geometry lies
/// among the mesh's clusters and runs of lines, and where its low-detail geometry lies
/// in [`crate::clusters::Clustered::low`].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LodStud {
    /// Its clusters (first and one past the last).
    pub clusters: [u32; 2],
    /// Its runs of edges, then of conditional edges, among the mesh's runs of lines.
    pub edge_runs: [u32; 2],
    pub cond_runs: [u32; 2],
    /// Its low-detail triangles and their vertices in the low mesh.
    pub low_tris: [u32; 2],
    pub low_verts: [u32; 2],
    /// Its low-detail lines in the low mesh, counted as an item counts them (edges,
    /// then conditional edges, counted on).
    pub low_edges: [u32; 2],
    pub low_conds: [u32; 2],
    /// Its cap alone: triangles, vertices and edges in the low mesh.
    pub cap_tris: [u32; 2],
    pub cap_verts: [u32; 2],
    pub cap_edges: [u32; 2],
    /// The centre of its bounding sphere, in the mesh's frame.
    pub centre: Vec3,
    /// Its radius and the radius of its bounding sphere, in the mesh's frame (upper
    /// bounds when the placement is not a similarity).
    pub radius: f32,
    pub reach: f32,
}

/// How far, in the primitive's own units (its height is 4), the eye must be on the
/// closed side of a tube's or post's free end for the tube to be skipped: an eighth of
/// its height, so that an opening seen nearly edge-on still draws what is inside.
pub(crate) const INNER_MARGIN: f32 = 0.5;

/// A tube or a post under a brick or plate ([`StudKind::Tube`], [`StudKind::Post`]):
/// where its geometry lies among the mesh's clusters and runs of lines, and the plane
/// of its free end. Such a primitive stands under the part's top, inside its walls,
/// and reaches down to the open bottom; seen from the closed side of that opening
/// (the eye above the plane of the free end, in the primitive's frame) the walls and
/// the top hide it, and with the level of detail on it is not drawn.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct InnerStud {
    /// Its clusters (first and one past the last).
    pub clusters: [u32; 2],
    /// Its runs of edges, then of conditional edges, among the mesh's runs of lines.
    pub edge_runs: [u32; 2],
    pub cond_runs: [u32; 2],
    /// In the mesh's frame, `plane.xyz · p + plane.w` is the height of `p` above the
    /// free end in the primitive's own frame (`y + 4`, the free end at `y = −4` and
    /// the end that meets the part's top at `y = 0`).
    pub plane: Vec4,
}

impl InnerStud {
    /// Whether it is skipped for an eye at `eye` (in the mesh's frame): the eye is on
    /// the closed side of the free end by [`INNER_MARGIN`] (`false` for a NaN).
    #[inline]
    pub fn hidden_from(&self, eye: Vec3) -> bool {
        self.plane.truncate().dot(eye) + self.plane.w > INNER_MARGIN
    }
}

/// The plane of [`InnerStud::plane`] for a primitive placed with `placement`, or `None`
/// if the placement cannot be inverted.
pub(crate) fn free_end_plane(placement: &Affine3A) -> Option<Vec4> {
    let det = placement.matrix3.determinant();
    if !det.is_finite() || det.abs() < 1e-12 || !placement.is_finite() {
        return None;
    }
    let inv = placement.inverse();
    let row = Mat3::from(inv.matrix3).row(1);
    let plane = row.extend(inv.translation.y + HEIGHT);
    plane.is_finite().then_some(plane)
}

/// Directions of the rays that [`enclosed`] casts, in the primitive's own frame: the
/// axis towards the closed side, then rings at 60°, 30° and 6° from the plane of the
/// free end.
fn enclosure_directions() -> Vec<Vec3> {
    let mut dirs = vec![Vec3::Y];
    for (ring, elevation) in [60.0f32, 30.0, 6.0].into_iter().enumerate() {
        let (sy, cy) = elevation.to_radians().sin_cos();
        for k in 0..8 {
            let a = (k as f32 + 0.5 * ring as f32) * std::f32::consts::TAU / 8.0;
            dirs.push(Vec3::new(cy * a.cos(), sy, cy * a.sin()));
        }
    }
    dirs
}

/// The faces of a mesh that may stand between a point inside it and an eye outside:
/// every triangle outside the ranges `exclude`, with its (unnormalized) normal,
/// largest first so that a ray inside a closed part meets one early.
pub(crate) struct Shell {
    faces: Vec<([Vec3; 3], Vec3)>,
    two_sided: bool,
}

impl Shell {
    /// The triangles of `mesh` outside `exclude` (first and one past the last), and
    /// outside those `skip` marks (if it has one flag per triangle).
    pub fn new(mesh: &Mesh, exclude: &[[u32; 2]], skip: &[bool]) -> Self {
        let mut out = vec![false; mesh.triangle_count()];
        for &[a, b] in exclude {
            let n = out.len();
            out[(a as usize).min(n)..(b as usize).min(n)].fill(true);
        }
        let mut faces: Vec<([Vec3; 3], Vec3)> = (0..mesh.triangle_count())
            .filter(|&t| !out[t] && !skip.get(t).copied().unwrap_or(false))
            .map(|t| {
                let [a, b, c] = mesh.triangle(t);
                ([a, b, c], (b - a).cross(c - a))
            })
            .filter(|(_, n)| n.length_squared() > 0.0 && n.is_finite())
            .collect();
        faces.sort_by(|x, y| y.1.length_squared().total_cmp(&x.1.length_squared()));
        Self {
            faces,
            two_sided: !mesh.cull_back_faces,
        }
    }

    /// Whether every ray from each of `points` along each of `dirs` meets a face that
    /// faces along the ray (one an eye out there would see; either side for a mesh
    /// that does not cull back faces).
    pub fn encloses(&self, points: &[Vec3], dirs: &[Vec3]) -> bool {
        !points.is_empty()
            && points.iter().all(|&p| {
                dirs.iter().all(|&d| {
                    (self.faces.iter())
                        .any(|(tri, n)| (self.two_sided || n.dot(d) > 0.0) && ray_hits(p, d, tri))
                })
            })
    }
}

/// The directions of [`enclosure_directions`] in the mesh's frame for a primitive
/// placed with `placement`, or `None` if one of them is lost.
pub(crate) fn closed_side_directions(placement: &Affine3A) -> Option<Vec<Vec3>> {
    let m = Mat3::from(placement.matrix3);
    let dirs: Vec<Vec3> = (enclosure_directions().into_iter())
        .map(|d| (m * d).normalize_or_zero())
        .collect();
    (!dirs.contains(&Vec3::ZERO)).then_some(dirs)
}

/// Whether the tube or post `run` of `mesh` is enclosed by the rest of the mesh
/// (`shell`, which holds none of the tubes and studs the level of detail may change)
/// on the closed side of its free end: from up to 32 of its vertices, every ray in a
/// set of directions into that side ([`enclosure_directions`]) meets a face of the
/// shell that an eye there would see. A brick's or plate's tubes are; a post that is
/// a minifig's hand or the end of a bar is not. A sampled test, not a proof: what it
/// lets through is measured by `tests/lod.rs`.
pub(crate) fn enclosed(mesh: &Mesh, run: &StudRun, shell: &Shell) -> bool {
    let [t0, t1] = run.triangles.map(|t| t as usize);
    let mut points: Vec<u32> = mesh.indices[t0..t1].iter().flatten().copied().collect();
    points.sort_unstable();
    points.dedup();
    let stride = points.len().div_ceil(32).max(1);
    let points: Vec<Vec3> = (points.iter().step_by(stride))
        .map(|&i| mesh.positions[i as usize])
        .collect();
    closed_side_directions(&run.placement).is_some_and(|dirs| shell.encloses(&points, &dirs))
}

/// Which triangles of `mesh` lie inside it, hidden like its tube `run` (see
/// [`InnerStud`]): those whose corners and centre the shell encloses on the closed
/// side of the tube's free end (a brick's inner walls and the underside of its top).
/// `exclude` are the stud runs (never inside: they have their own level of detail).
/// The faces found inside are taken out of the shell and each is tested again, until
/// none drops out, so that no face is hidden only by another hidden face.
pub(crate) fn inside(mesh: &Mesh, run: &StudRun, exclude: &[[u32; 2]]) -> Vec<bool> {
    let n = mesh.triangle_count();
    let mut tris: Vec<bool> = vec![false; n];
    let Some(dirs) = closed_side_directions(&run.placement) else {
        return tris;
    };
    let mut stud = vec![false; n];
    for &[a, b] in exclude {
        stud[(a as usize).min(n)..(b as usize).min(n)].fill(true);
    }
    let tri_points = |t: usize| {
        let [a, b, c] = mesh.triangle(t);
        [a, b, c, (a + b + c) / 3.0]
    };
    let mut shell = Shell::new(mesh, exclude, &[]);
    let mut candidates: Vec<usize> = (0..n).filter(|&t| !stud[t]).collect();
    loop {
        let found: Vec<usize> = (candidates.iter().copied())
            .filter(|&t| shell.encloses(&tri_points(t), &dirs))
            .collect();
        let stable = found.len() == candidates.len();
        tris.fill(false);
        for &t in &found {
            tris[t] = true;
        }
        if stable || found.is_empty() {
            return tris;
        }
        candidates = found;
        shell = Shell::new(mesh, exclude, &tris);
    }
}

/// Whether the ray from `p` along `d` meets triangle `tri` (Möller and Trumbore) at
/// a positive distance.
fn ray_hits(p: Vec3, d: Vec3, tri: &[Vec3; 3]) -> bool {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let h = d.cross(e2);
    let det = e1.dot(h);
    if det.abs() < 1e-12 {
        return false;
    }
    let inv = 1.0 / det;
    let s = p - tri[0];
    let u = s.dot(h) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let t = e2.dot(q) * inv;
    t > 1e-4 * (1.0 + p.abs().max_element())
}

/// What decides a stud's detail in one frame: the camera and the threshold.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LodView {
    /// The eye and the unit viewing direction, in the world.
    pub eye: Vec3,
    pub forward: Vec3,
    /// Output pixels per unit of length at distance 1 along `forward`.
    pub focal: f32,
    /// The near plane's distance.
    pub near: f32,
    /// A stud whose projected diameter is below this many output pixels is drawn with
    /// 8 sides ...
    pub pixels: f32,
    /// ... and below this many as its cap alone.
    pub cap_pixels: f32,
    /// Whether hidden tubes and posts are skipped ([`InnerStud`]).
    pub skip_inner: bool,
}

/// How a stud is drawn in one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Level {
    /// As the mesh has it.
    Full,
    /// With 8 sides.
    Low,
    /// As the disc on its top and the edge around it.
    Cap,
}

impl LodView {
    /// Whether `stud`, placed with `model` (whose largest column length is `scale`), is
    /// drawn with less detail: its diameter seen at the nearest depth of its bounding
    /// sphere (an upper bound on its size on screen) is below the threshold.
    #[inline]
    pub fn level(&self, stud: &LodStud, model: &Mat4, scale: f32) -> Level {
        let centre = model.transform_point3(stud.centre);
        let depth = (centre - self.eye).dot(self.forward) - stud.reach * scale;
        // Near or behind the eye, or not a number: the full stud (a size there means
        // nothing).
        if depth.partial_cmp(&self.near) != Some(std::cmp::Ordering::Greater) {
            return Level::Full;
        }
        let size = 2.0 * stud.radius * scale * self.focal;
        if size < self.cap_pixels * depth {
            Level::Cap
        } else if size < self.pixels * depth {
            Level::Low
        } else {
            Level::Full
        }
    }
}

/// The largest length of a column of `m`: no vector grows more than `√3` times that,
/// and a similarity's columns are all that long.
pub(crate) fn largest_column(m: Mat3) -> f32 {
    m.x_axis
        .length()
        .max(m.y_axis.length())
        .max(m.z_axis.length())
}

/// Whether `run` of `mesh` may be drawn with less detail, and in which colours (its
/// faces', its edges', its conditional lines'): a solid stud with an invertible
/// placement, with triangles, edges and conditional lines (as `stud.dat` has), whose
/// faces and lines each share one colour.
pub(crate) fn lod_paints(mesh: &Mesh, run: &StudRun) -> Option<[Paint; 3]> {
    let some = |[a, b]: [u32; 2]| a < b;
    let parts = [run.triangles, run.edges, run.conditional_edges];
    if run.kind != StudKind::Solid || !parts.into_iter().all(some) {
        return None;
    }
    let det = run.placement.matrix3.determinant();
    if !det.is_finite() || det.abs() < 1e-12 || !run.placement.is_finite() {
        return None;
    }
    let one = |mut paints: std::ops::Range<usize>, of: &dyn Fn(usize) -> Paint| {
        let first = of(paints.next()?);
        paints.all(|i| of(i) == first).then_some(first)
    };
    let [t0, t1] = run.triangles.map(|i| i as usize);
    let [e0, e1] = run.edges.map(|i| i as usize);
    let [c0, c1] = run.conditional_edges.map(|i| i as usize);
    let faces = one(t0..t1, &|t| mesh.face_paint(t))?;
    let edges = one(e0..e1, &|e| mesh.edges[e].paint)?;
    let conds = one(c0..c1, &|c| mesh.conditional_edges[c].paint)?;
    Some([faces, edges, conds])
}

/// Appends the low-detail geometry of a solid stud placed with `placement` to `out`
/// (in the mesh's frame, wound counter-clockwise seen from outside also under a
/// mirroring placement): its triangles in `paints[0]` (with a colour per face only if
/// `tinted`), edges in `paints[1]`, conditional lines in `paints[2]`. With `cap_only`,
/// only the disc on top and the edge around it (the smallest level). Returns the
/// ranges of triangles, vertices, edges and conditional lines it added.
pub(crate) fn push_low_stud(
    placement: &Affine3A,
    paints: [Paint; 3],
    tinted: bool,
    cap_only: bool,
    out: &mut Mesh,
) -> [[u32; 2]; 4] {
    let counts = |m: &Mesh| {
        [
            m.indices.len(),
            m.positions.len(),
            m.edges.len(),
            m.conditional_edges.len(),
        ]
        .map(|n| n as u32)
    };
    let start = counts(out);
    let to_mesh = |p: Vec3| placement.transform_point3(p);
    let inv_t = placement.matrix3.inverse().transpose();
    let normal = |n: Vec3| (inv_t * n).normalize_or_zero();
    let mirrored = placement.matrix3.determinant() < 0.0;
    let angle = |k: usize| (k % LOW_SIDES) as f32 * std::f32::consts::TAU / LOW_SIDES as f32;
    let ring = |k: usize, y: f32| {
        let (s, c) = angle(k).sin_cos();
        Vec3::new(RADIUS * c, y, RADIUS * s)
    };
    let side = |k: usize| {
        let (s, c) = angle(k).sin_cos();
        Vec3::new(c, 0.0, s)
    };
    let n = LOW_SIDES as u32;
    let v0 = start[1];
    // The cap: its centre, then its ring (normals up, −Y in LDraw).
    let up = normal(Vec3::NEG_Y);
    out.positions.push(to_mesh(Vec3::new(0.0, -HEIGHT, 0.0)));
    out.normals.push(up);
    for k in 0..LOW_SIDES {
        out.positions.push(to_mesh(ring(k, -HEIGHT)));
        out.normals.push(up);
    }
    let mut tris: Vec<[u32; 3]> = Vec::with_capacity(3 * LOW_SIDES);
    let mut tri = |a: u32, b: u32, c: u32| tris.push(if mirrored { [a, c, b] } else { [a, b, c] });
    for k in 0..n {
        tri(v0, v0 + 1 + k, v0 + 1 + (k + 1) % n);
    }
    if !cap_only {
        // The side: the bottom ring, then the top ring (radial normals).
        let b = v0 + 1 + n;
        for y in [0.0, -HEIGHT] {
            for k in 0..LOW_SIDES {
                out.positions.push(to_mesh(ring(k, y)));
                out.normals.push(normal(side(k)));
            }
        }
        for k in 0..n {
            let k1 = (k + 1) % n;
            tri(b + k, b + k1, b + n + k1);
            tri(b + k, b + n + k1, b + n + k);
        }
    }
    out.indices.extend_from_slice(&tris);
    if tinted {
        out.face_colors
            .extend(std::iter::repeat_n(paints[0], tris.len()));
    }
    let rings: &[f32] = if cap_only {
        &[-HEIGHT]
    } else {
        &[-HEIGHT, 0.0]
    };
    for &y in rings {
        for k in 0..LOW_SIDES {
            out.edges.push(EdgeLine {
                ends: [to_mesh(ring(k, y)), to_mesh(ring(k + 1, y))],
                paint: paints[1],
            });
        }
    }
    if !cap_only {
        for k in 0..LOW_SIDES {
            out.conditional_edges.push(ConditionalLine {
                ends: [to_mesh(ring(k, -HEIGHT)), to_mesh(ring(k, 0.0))],
                controls: [
                    to_mesh(ring(k + 1, 0.0)),
                    to_mesh(ring(k + LOW_SIDES - 1, 0.0)),
                ],
                paint: paints[2],
            });
        }
    }
    let end = counts(out);
    [0, 1, 2, 3].map(|i| [start[i], end[i]])
}

/// The centre of a stud's bounding sphere, its radius and the sphere's radius, in the
/// mesh's frame, for a stud placed with `placement`.
pub(crate) fn stud_sphere(placement: &Affine3A) -> (Vec3, f32, f32) {
    let centre = placement.transform_point3(Vec3::new(0.0, -HEIGHT / 2.0, 0.0));
    let m = Mat3::from(placement.matrix3);
    let radial = m.x_axis.length().max(m.z_axis.length());
    let reach = (RADIUS * RADIUS + HEIGHT * HEIGHT / 4.0).sqrt() * largest_column(m);
    (centre, RADIUS * radial, reach)
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_math::glam::Quat;

    fn stud_at(placement: Affine3A, cap_only: bool) -> Mesh {
        let mut m = Mesh::default();
        push_low_stud(
            &placement,
            [Paint::Inherit, Paint::InheritEdge, Paint::InheritEdge],
            false,
            cap_only,
            &mut m,
        );
        m
    }

    #[test]
    fn a_low_stud_is_closed_on_top_and_wound_outwards() {
        for placement in [
            Affine3A::IDENTITY,
            Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0)),
            Affine3A::from_scale_rotation_translation(
                Vec3::splat(0.05),
                Quat::from_rotation_x(2.0),
                Vec3::new(1.0, 2.0, 3.0),
            ),
        ] {
            let cap = stud_at(placement, true);
            assert!(cap.is_consistent());
            assert_eq!(
                [
                    cap.triangle_count(),
                    cap.edges.len(),
                    cap.conditional_edges.len()
                ],
                [8, 8, 0]
            );
            let m = stud_at(placement, false);
            // The cap is the first part of the 8-sided stud.
            assert_eq!(m.triangle(3), cap.triangle(3));
            assert_eq!(m.edges[..8], cap.edges[..]);
            assert!(m.is_consistent());
            assert_eq!(m.triangle_count(), 24);
            assert_eq!(m.edges.len(), 16);
            assert_eq!(m.conditional_edges.len(), 8);
            // Each face's normal points away from the stud's axis or up (−Y in LDraw).
            let axis_point = placement.transform_point3(Vec3::new(0.0, -2.0, 0.0));
            for t in 0..m.triangle_count() {
                let [a, b, c] = m.triangle(t);
                let n = (b - a).cross(c - a);
                assert!(n.dot((a + b + c) / 3.0 - axis_point) > 0.0, "{t}");
                for &v in &m.indices[t] {
                    assert!(m.normals[v as usize].dot(n) > 0.0, "{t}");
                }
            }
            // Every conditional line is a silhouette from the side, none from above.
            let side = placement.transform_point3(Vec3::new(100.0, -2.0, 3.0));
            let above = placement.transform_point3(Vec3::new(0.0, -100.0, 0.0));
            assert!(m.conditional_edges.iter().any(|c| c.is_visible_from(side)));
            assert!(!m.conditional_edges.iter().any(|c| c.is_visible_from(above)));
        }
    }

    #[test]
    fn the_threshold_is_on_the_projected_diameter() {
        let (centre, radius, reach) = stud_sphere(&Affine3A::IDENTITY);
        assert_eq!(radius, 6.0);
        assert!(reach > 6.0 && centre == Vec3::new(0.0, -2.0, 0.0));
        let stud = LodStud {
            clusters: [0, 1],
            edge_runs: [0, 0],
            cond_runs: [0, 0],
            low_tris: [0, 0],
            low_verts: [0, 0],
            low_edges: [0, 0],
            low_conds: [0, 0],
            cap_tris: [0, 0],
            cap_verts: [0, 0],
            cap_edges: [0, 0],
            centre,
            radius,
            reach,
        };
        let view = |z: f32| LodView {
            eye: Vec3::new(0.0, -2.0, z),
            forward: Vec3::NEG_Z,
            focal: 100.0,
            near: 0.1,
            pixels: 4.0,
            cap_pixels: 2.0,
            skip_inner: true,
        };
        // Diameter 12 at focal 100: 4 pixels at a depth of 300 (the nearest point of
        // the stud), 2 pixels at 600.
        let at = |z: f32| view(z).level(&stud, &Mat4::IDENTITY, 1.0);
        assert_eq!(at(300.0 + reach - 1.0), Level::Full);
        assert_eq!(at(300.0 + reach + 1.0), Level::Low);
        assert_eq!(at(600.0 + reach - 1.0), Level::Low);
        assert_eq!(at(600.0 + reach + 1.0), Level::Cap);
        assert_eq!(at(-500.0), Level::Full, "behind the eye");
        let scaled = view(600.0).level(&stud, &Mat4::IDENTITY, 3.0);
        assert_eq!(scaled, Level::Full, "three times as large");
    }

    /// The starter library's mesh of `name`, if it has the part.
    fn starter_part(name: &str) -> Option<std::sync::Arc<Mesh>> {
        use konstrukt_ldraw::{Library, Limits};
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/ldraw");
        let lib = Library::open(&root).expect("the starter library");
        lib.part_mesh(name, &Limits::default()).ok()
    }

    #[test]
    fn a_bricks_tubes_are_enclosed_and_a_lone_tube_is_not() {
        let mut inner = 0;
        for name in ["3001.dat", "3003.dat", "3004.dat", "3010.dat", "3020.dat"] {
            let Some(mesh) = starter_part(name) else {
                continue;
            };
            let studs: Vec<[u32; 2]> = mesh.studs.iter().map(|r| r.triangles).collect();
            for run in &mesh.studs {
                if matches!(run.kind, StudKind::Tube | StudKind::Post) {
                    inner += 1;
                    let shell = Shell::new(&mesh, &studs, &[]);
                    assert!(enclosed(&mesh, run, &shell), "{name}: {run:?}");
                    // The same tube with nothing around it is not.
                    let [t0, t1] = run.triangles.map(|t| t as usize);
                    let alone = Mesh {
                        indices: mesh.indices[t0..t1].to_vec(),
                        ..(*mesh).clone()
                    };
                    let lone = StudRun {
                        triangles: [0, (t1 - t0) as u32],
                        ..*run
                    };
                    let shell = Shell::new(&alone, &[lone.triangles], &[]);
                    assert!(!enclosed(&alone, &lone, &shell), "{name}: alone");
                }
            }
        }
        assert!(inner >= 3, "the bricks have tubes or posts: {inner}");
        // What lies inside a 1×2 brick with its post: its inner walls and the underside
        // of its top, none of the outer walls or the top.
        if let Some(mesh) = starter_part("3004.dat") {
            let studs: Vec<[u32; 2]> = mesh.studs.iter().map(|r| r.triangles).collect();
            let post = (mesh.studs.iter().find(|r| r.kind == StudKind::Post)).expect("a post");
            let found = inside(&mesh, post, &studs);
            let b = mesh.bounds();
            let count = found.iter().filter(|f| **f).count();
            assert!(count >= 8, "{count}");
            for t in (0..mesh.triangle_count()).filter(|&t| found[t]) {
                for p in mesh.triangle(t) {
                    let margin = (p - b.min).min(b.max - p);
                    assert!(margin.x > 0.01 && margin.z > 0.01, "{t}: {p}");
                }
            }
        }
    }

    #[test]
    fn a_tube_is_hidden_from_the_closed_side_of_its_free_end() {
        // A post placed as in a 1×2 brick: own y = −4 (the free end) at the brick's
        // bottom (y = 24), own y = 0 at its top's underside (y = 4).
        let placement = Affine3A::from_cols(
            Vec3::X.into(),
            Vec3::new(0.0, -5.0, 0.0).into(),
            Vec3::Z.into(),
            Vec3::new(0.0, 4.0, 0.0).into(),
        );
        let plane = free_end_plane(&placement).expect("invertible");
        let stud = InnerStud {
            clusters: [0, 1],
            edge_runs: [0, 0],
            cond_runs: [0, 0],
            plane,
        };
        assert!(stud.hidden_from(Vec3::new(30.0, -100.0, 40.0)), "above");
        assert!(
            stud.hidden_from(Vec3::new(300.0, 20.0, 0.0)),
            "beside, above the bottom"
        );
        assert!(
            !stud.hidden_from(Vec3::new(300.0, 23.0, 0.0)),
            "within the margin"
        );
        assert!(!stud.hidden_from(Vec3::new(0.0, 100.0, 50.0)), "below");
        assert!(!stud.hidden_from(Vec3::NAN));
        assert!(free_end_plane(&Affine3A::from_scale(Vec3::ZERO)).is_none());
    }

    /// Bricks seen from above skip their tubes and posts and draw the same bytes as
    /// with them; seen from below (the tubes in view) they skip none.
    #[test]
    fn skipped_tubes_do_not_show_from_above_and_stay_from_below() {
        use crate::{Rasterizer, RenderSettings};
        use konstrukt_math::{Camera, Color, Transform};
        use konstrukt_scene::{Light, Material, Overlay, RenderScene};

        let scene = |eye: Vec3| {
            let camera = Camera::look_at(eye, Vec3::ZERO, Vec3::Y, 50.0, 0.1, 100.0);
            let mut scene =
                RenderScene::new(vec![Light::white(Vec3::new(4.0, 9.0, 6.0))], 0.2, camera);
            let mut k = 0;
            for name in ["3001.dat", "3003.dat", "3004.dat", "3010.dat"] {
                let Some(mesh) = starter_part(name) else {
                    continue;
                };
                for j in 0..2 {
                    let at = Vec3::new(k as f32 * 5.0 - 7.0, 0.0, j as f32 * 4.5 - 2.0);
                    let turn = Quat::from_rotation_y(0.7 * k as f32 + j as f32);
                    let scale = Vec3::new(if j == 1 { -1.0 } else { 1.0 }, 1.0, 1.0);
                    let material = Material {
                        color: Color::rgb(0.2 + 0.2 * k as f32, 0.5, 0.8),
                        ..Material::default()
                    };
                    let transform = Transform::new(at, turn, scale);
                    scene.push((2 * k + j) as u32, mesh.clone(), transform, material, None);
                }
                k += 1;
            }
            assert!(k >= 2, "the starter library has bricks");
            scene
        };
        // Part meshes are +Y up, a stud pitch apart per unit.
        let above = scene(Vec3::new(3.0, 14.0, 9.0));
        let below = scene(Vec3::new(2.0, -12.0, 7.0));
        for ssaa in [1, 2] {
            let lod = RenderSettings::new(320, 200)
                .with_ssaa(ssaa)
                .with_stud_lod(STUD_PIXELS_FOR_TEST);
            let draw = |scene: &RenderScene, settings: &RenderSettings| {
                let mut r = Rasterizer::new();
                r.render(scene, &Overlay::none(), settings);
                (r.frame().clone(), r.stats())
            };
            let (skipped, stats) = draw(&above, &lod);
            let (kept, kept_stats) = draw(&above, &lod.with_skip_inner(false));
            assert!(stats.inner_skipped >= 8, "{stats:?}");
            assert_eq!(kept_stats.inner_skipped, 0);
            assert!(stats.triangles_drawn < kept_stats.triangles_drawn);
            let covered = skipped
                .ids()
                .iter()
                .filter(|&&id| id != crate::NO_PART)
                .count();
            assert!(covered > 4000, "{covered}");
            assert!(
                skipped == kept,
                "ssaa {ssaa}: a skipped tube showed from above"
            );
            let (_, from_below) = draw(&below, &lod);
            assert_eq!(from_below.inner_skipped, 0, "{from_below:?}");
            // Without the level of detail nothing is skipped.
            let (_, full) = draw(&above, &RenderSettings::new(320, 200));
            assert_eq!(full.inner_skipped, 0);
        }
    }

    /// A stud threshold that some studs of the test scenes are below.
    const STUD_PIXELS_FOR_TEST: f32 = 8.0;

    /// `mesh` with every solid stud replaced by its low-detail geometry, as one mesh
    /// drawn whole: what the rasterizer must draw when every stud is low.
    fn substituted(mesh: &Mesh, cap_only: bool) -> Mesh {
        let mut out = Mesh {
            positions: mesh.positions.clone(),
            normals: mesh.normals.clone(),
            cull_back_faces: mesh.cull_back_faces,
            ..Mesh::default()
        };
        let tinted = !mesh.face_colors.is_empty();
        let (mut edges, mut conds) = (Vec::new(), Vec::new());
        let (mut t, mut e, mut c) = (0, 0, 0);
        for run in &mesh.studs {
            let Some(paints) = lod_paints(mesh, run) else {
                continue;
            };
            let [t0, t1] = run.triangles.map(|i| i as usize);
            let [e0, e1] = run.edges.map(|i| i as usize);
            let [c0, c1] = run.conditional_edges.map(|i| i as usize);
            out.indices.extend_from_slice(&mesh.indices[t..t0]);
            if tinted {
                out.face_colors.extend_from_slice(&mesh.face_colors[t..t0]);
            }
            edges.extend_from_slice(&mesh.edges[e..e0]);
            conds.extend_from_slice(&mesh.conditional_edges[c..c0]);
            let mut low = Mesh::default();
            push_low_stud(&run.placement, paints, tinted, cap_only, &mut low);
            let base = out.positions.len() as u32;
            out.positions.extend(low.positions);
            out.normals.extend(low.normals);
            out.indices
                .extend(low.indices.iter().map(|tri| tri.map(|i| i + base)));
            out.face_colors.extend(low.face_colors);
            edges.extend(low.edges);
            conds.extend(low.conditional_edges);
            (t, e, c) = (t1, e1, c1);
        }
        out.indices.extend_from_slice(&mesh.indices[t..]);
        if tinted {
            out.face_colors.extend_from_slice(&mesh.face_colors[t..]);
        }
        edges.extend_from_slice(&mesh.edges[e..]);
        conds.extend_from_slice(&mesh.conditional_edges[c..]);
        out.edges = edges;
        out.conditional_edges = conds;
        out
    }

    /// The oracle: with every stud low (a threshold no stud is below), a frame of real
    /// bricks, turned, mirrored and in colours, is the same bytes as the bricks with
    /// their studs replaced by the low geometry beforehand, drawn without culling.
    #[test]
    fn low_studs_draw_exactly_the_low_geometry() {
        use crate::{Culling, Rasterizer, RenderSettings};
        use konstrukt_ldraw::{Library, Limits};
        use konstrukt_math::{Camera, Color, Transform};
        use konstrukt_scene::{Light, Material, Overlay, RenderScene};
        use std::sync::Arc;

        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/ldraw");
        let lib = Library::open(&root).expect("the starter library");
        let limits = Limits::default();
        let mut scenes = [0, 1, 2].map(|_| {
            let camera = Camera::look_at(
                Vec3::new(3.0, 5.0, 9.0),
                Vec3::ZERO,
                Vec3::Y,
                40.0,
                0.1,
                100.0,
            );
            RenderScene::new(vec![Light::white(Vec3::new(4.0, 9.0, 6.0))], 0.2, camera)
        });
        let mut studs = 0;
        for (k, name) in ["3001.dat", "3003.dat", "3005.dat", "3062b.dat"]
            .iter()
            .enumerate()
        {
            let Ok(mesh) = lib.part_mesh(name, &limits) else {
                continue; // not in the starter library
            };
            let solid = mesh
                .studs
                .iter()
                .filter(|r| r.kind == StudKind::Solid)
                .count();
            studs += solid;
            let low = Arc::new(substituted(&mesh, false));
            let cap = Arc::new(substituted(&mesh, true));
            assert!(low.is_consistent() && cap.is_consistent());
            for (j, scale) in [Vec3::ONE, Vec3::new(-1.0, 1.0, 1.0)]
                .into_iter()
                .enumerate()
            {
                let at = Vec3::new(k as f32 * 2.5 - 4.0, 0.0, j as f32 * 3.0 - 2.0);
                let turn = Quat::from_rotation_y(0.4 * k as f32 + j as f32);
                let transform = Transform::new(at, turn, scale);
                let material = Material {
                    color: Color::rgb(0.2 + 0.2 * k as f32, 0.5, 0.8),
                    ..Material::default()
                };
                let id = (k * 2 + j) as u32;
                scenes[0].push(id, mesh.clone(), transform, material.clone(), None);
                scenes[1].push(id, low.clone(), transform, material.clone(), None);
                scenes[2].push(id, cap.clone(), transform, material, None);
            }
        }
        assert!(studs >= 8, "the bricks have studs: {studs}");
        for ssaa in [1, 2] {
            let settings = RenderSettings::new(320, 200).with_ssaa(ssaa);
            let none = settings.with_culling(Culling::NONE);
            let low = settings.with_stud_lod(1e9);
            let mut with_lod = Rasterizer::new();
            for (oracle_scene, lod, caps) in [(1, low, 0), (2, low.with_stud_cap(1e9), 1)] {
                with_lod.render(&scenes[0], &Overlay::none(), &lod);
                let stats = with_lod.stats();
                assert!(stats.studs_low >= 2 * studs, "{stats:?}");
                assert_eq!(stats.studs_cap, caps * stats.studs_low, "{stats:?}");
                let mut oracle = Rasterizer::new();
                oracle.render(&scenes[oracle_scene], &Overlay::none(), &none);
                assert!(
                    with_lod.frame() == oracle.frame(),
                    "ssaa {ssaa}, caps {caps}: LOD is not the low geometry"
                );
                assert!(stats.triangles_drawn <= oracle.stats().triangles_drawn);
            }
            with_lod.render(&scenes[0], &Overlay::none(), &low);
            // And off, the studs are the full ones: the same bytes as without culling.
            let mut full = Rasterizer::new();
            full.render(&scenes[0], &Overlay::none(), &settings);
            assert_eq!(full.stats().studs_low, 0);
            let mut all = Rasterizer::new();
            all.render(&scenes[0], &Overlay::none(), &none.with_stud_lod(1e9));
            assert_eq!(
                all.stats().studs_low,
                0,
                "no level of detail without culling"
            );
            assert!(full.frame() == all.frame());
            assert!(full.frame() != with_lod.frame(), "the low studs show");
        }
    }
}
