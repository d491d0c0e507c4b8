//! The indexed triangle mesh every part is made of.

use konstrukt_math::glam::{Affine3A, Vec2, Vec3};
use konstrukt_math::{Aabb, Color};
use std::collections::HashMap;
use std::fmt::Write as _;

/// A colour with its opacity: `alpha` 1 is opaque, 0 fully transparent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rgba {
    /// Linear RGB, `0..=1` per channel.
    pub rgb: Color,
    /// Opacity, `0..=1`.
    pub alpha: f32,
}

impl Rgba {
    /// An opaque colour.
    pub const fn opaque(rgb: Color) -> Self {
        Self { rgb, alpha: 1.0 }
    }
}

/// Where the colour of a triangle or a line comes from when an instance of the mesh is
/// drawn. Meshes that are painted in one colour (every OBJ file, the standard parts)
/// say nothing: their faces are all [`Paint::Inherit`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Paint {
    /// The instance's colour (its material's colour).
    #[default]
    Inherit,
    /// The instance's edge colour: a darker or lighter line colour that goes with the
    /// instance's colour (LDraw's colour 24).
    InheritEdge,
    /// A colour of its own, whatever the instance's: a printed face, a window pane.
    Fixed(Rgba),
}

/// A line drawn along an edge of the mesh (LDraw's type-2 line): always drawn in the
/// design view, and an edge across which normals are never smoothed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeLine {
    /// The two ends, in the mesh's frame.
    pub ends: [Vec3; 2],
    /// Its colour.
    pub paint: Paint,
}

/// A line drawn only where it is a silhouette (LDraw's type-5 "optional" line): seen
/// from the viewer, the two control points lie on the same side of the line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConditionalLine {
    /// The two ends, in the mesh's frame.
    pub ends: [Vec3; 2],
    /// The two control points that decide whether the line is drawn.
    pub controls: [Vec3; 2],
    /// Its colour.
    pub paint: Paint,
}

impl ConditionalLine {
    /// Whether the line is a silhouette seen from `eye` (a point in the mesh's frame):
    /// the control points lie on the same side of the plane through the line and the
    /// eye. A degenerate line (its plane undefined) is not drawn.
    #[inline]
    pub fn is_visible_from(&self, eye: Vec3) -> bool {
        let [a, b] = self.ends;
        let n = (b - a).cross(eye - a);
        let s0 = n.dot(self.controls[0] - a);
        let s1 = n.dot(self.controls[1] - a);
        s0 * s1 > 0.0
    }
}

/// Which stud primitive a [`StudRun`] was made from. Each kind has one shape in its own
/// frame (LDraw units, −Y up, as in its file), so a renderer that knows the kind and the
/// run's [`StudRun::placement`] can draw the same stud with fewer triangles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StudKind {
    /// A solid stud, LDraw's `stud.dat` and its logo variants (`stud-logo*.dat`): a
    /// cylinder of radius 6 from y = 0 to y = −4, closed by a disc at y = −4.
    Solid,
    /// A hollow stud (`stud2.dat`, `stud2a.dat`, `stud2-logo*.dat`): a ring between
    /// radii 4 and 6 from y = 0 to y = −4.
    Hollow,
    /// A tube under a brick (`stud4.dat`, `stud4a.dat`): a ring between radii 6 and 8,
    /// usually hidden inside the brick.
    Tube,
    /// A post under a narrow brick (`stud3.dat`, `stud3a.dat`), usually hidden.
    Post,
}

/// Consecutive triangles and lines of a mesh that came from one placed stud primitive
/// (see [`Mesh::studs`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StudRun {
    /// The primitive it was made from.
    pub kind: StudKind,
    /// First triangle and one past the last, in [`Mesh::indices`].
    pub triangles: [u32; 2],
    /// First edge line and one past the last, in [`Mesh::edges`].
    pub edges: [u32; 2],
    /// First conditional line and one past the last, in [`Mesh::conditional_edges`].
    pub conditional_edges: [u32; 2],
    /// From the primitive's own frame (LDraw units, as in its file) to the mesh's.
    pub placement: Affine3A,
}

impl StudRun {
    /// Whether the run holds no triangle and no line.
    pub fn is_empty(&self) -> bool {
        let empty = |[a, b]: [u32; 2]| a >= b;
        empty(self.triangles) && empty(self.edges) && empty(self.conditional_edges)
    }
}

/// The crease angle used by [`Mesh::from_triangles`] when asked for the default: two
/// triangles that share an edge and meet at less than this many degrees are smoothed
/// across it. 50° keeps the corners of boxes (90°) and of most slopes sharp, while the
/// 16- and 48-sided cylinders of LDraw (22.5°, 7.5°) and even the 8-sided ones (45°)
/// look round.
pub const DEFAULT_CREASE_DEGREES: f32 = 50.0;

/// An indexed triangle mesh with one index per vertex: `positions`, `normals` and
/// (where present) `uvs` have the same length, and each triangle is three indices
/// into them, counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<Vec3>,
    /// Texture coordinates, one per position, or empty when the mesh has none.
    pub uvs: Vec<Vec2>,
    /// Triangles as vertex index triples.
    pub indices: Vec<[u32; 3]>,
    /// Whether the normals came with the data (`true`) or were generated (`false`).
    pub normals_given: bool,
    /// Where each triangle's colour comes from, one per triangle, or empty when every
    /// triangle takes the instance's colour.
    pub face_colors: Vec<Paint>,
    /// Lines along the mesh's edges (empty: none).
    pub edges: Vec<EdgeLine>,
    /// Lines drawn only where they form a silhouette (empty: none).
    pub conditional_edges: Vec<ConditionalLine>,
    /// Whether every triangle is wound counter-clockwise seen from outside, so a
    /// renderer may skip the triangles it sees from behind. `false` (the default, and
    /// every OBJ file) means the mesh must be drawn two-sided.
    pub cull_back_faces: bool,
    /// Runs of triangles and lines that came from stud primitives, in the order of
    /// their triangles and not overlapping (empty: none known). Only a renderer's
    /// level of detail reads them; a function that reorders or merges triangles or
    /// lines must keep them right or clear them.
    pub studs: Vec<StudRun>,
}

impl Mesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Whether the mesh has texture coordinates.
    pub fn has_uvs(&self) -> bool {
        !self.uvs.is_empty()
    }

    /// Where triangle `i`'s colour comes from ([`Paint::Inherit`] when the mesh has no
    /// per-face colours).
    #[inline]
    pub fn face_paint(&self, i: usize) -> Paint {
        self.face_colors.get(i).copied().unwrap_or_default()
    }

    /// Whether any triangle has a colour of its own or takes the edge colour.
    pub fn has_face_colors(&self) -> bool {
        self.face_colors.iter().any(|p| *p != Paint::Inherit)
    }

    /// The box around all vertices.
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(self.positions.iter().copied())
    }

    /// The three corners of triangle `i`.
    #[inline]
    pub fn triangle(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[i];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// The unnormalised normal of triangle `i` (its length is twice the area).
    #[inline]
    pub fn face_cross(&self, i: usize) -> Vec3 {
        let [a, b, c] = self.triangle(i);
        (b - a).cross(c - a)
    }

    /// Replaces the normals with smooth, area-weighted ones: each vertex gets the sum of
    /// the unnormalised face normals of every triangle touching its *position*, so seams
    /// in the UVs do not show as creases. A vertex with no usable face gets +Y.
    pub fn generate_normals(&mut self) {
        let key = |p: Vec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let mut slot_of: HashMap<[u32; 3], u32> = HashMap::with_capacity(self.positions.len());
        let slots: Vec<u32> = self
            .positions
            .iter()
            .map(|&p| {
                let n = slot_of.len() as u32;
                *slot_of.entry(key(p)).or_insert(n)
            })
            .collect();
        let mut sums = vec![Vec3::ZERO; slot_of.len()];
        for (t, tri) in self.indices.iter().enumerate() {
            let n = self.face_cross(t);
            if !n.is_finite() {
                continue;
            }
            for &v in tri {
                sums[slots[v as usize] as usize] += n;
            }
        }
        self.normals = slots
            .iter()
            .map(|&s| {
                let n = sums[s as usize].normalize_or_zero();
                if n == Vec3::ZERO { Vec3::Y } else { n }
            })
            .collect();
        self.normals_given = false;
    }

    /// Replaces the normals with creased ones, as Blender's auto smooth and assimp's
    /// smooth-normals step make them: smooth (area-weighted) across an edge whose two
    /// triangles meet at less than `crease_degrees`, sharp across any other, with a
    /// vertex split into one copy per smooth fan around it. Triangles are matched by
    /// *position*, as in [`Self::generate_normals`], so seams in the UVs do not crease;
    /// positions, UVs and triangles keep their order (split copies are numbered where
    /// their first corner comes). A vertex with no usable face gets the smooth normal
    /// of its position, or +Y.
    pub fn generate_creased_normals(&mut self, crease_degrees: f32) {
        let cos_crease = crease_degrees.to_radians().cos();
        let key = |p: Vec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let mut slot_of: HashMap<[u32; 3], u32> = HashMap::with_capacity(self.positions.len());
        let slots: Vec<u32> = self
            .positions
            .iter()
            .map(|&p| {
                let n = slot_of.len() as u32;
                *slot_of.entry(key(p)).or_insert(n)
            })
            .collect();
        drop(slot_of);
        let faces: Vec<Vec3> = (0..self.indices.len())
            .map(|t| {
                let n = self.face_cross(t);
                if n.is_finite() { n } else { Vec3::ZERO }
            })
            .collect();

        // Every edge between two positions, sorted so that the triangles sharing one
        // are adjacent.
        let mut edges: Vec<(u32, u32, u32)> = Vec::with_capacity(self.indices.len() * 3);
        for (t, tri) in self.indices.iter().enumerate() {
            if faces[t] == Vec3::ZERO {
                continue;
            }
            for k in 0..3 {
                let (a, b) = (slots[tri[k] as usize], slots[tri[(k + 1) % 3] as usize]);
                if a != b {
                    edges.push((a.min(b), a.max(b), t as u32));
                }
            }
        }
        edges.sort_unstable();

        // Union-find over corners (3 per triangle), the smaller corner the root.
        let mut parent: Vec<u32> = (0..self.indices.len() as u32 * 3).collect();
        fn find(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                let up = parent[parent[i as usize] as usize];
                parent[i as usize] = up;
                i = up;
            }
            i
        }
        let corner = |t: u32, slot: u32| -> u32 {
            let k = self.indices[t as usize]
                .iter()
                .position(|&v| slots[v as usize] == slot)
                .unwrap_or(0);
            t * 3 + k as u32
        };
        let mut start = 0;
        while start < edges.len() {
            let (a, b, _) = edges[start];
            let mut end = start + 1;
            while end < edges.len() && edges[end].0 == a && edges[end].1 == b {
                end += 1;
            }
            // An edge shared by very many triangles (non-manifold) is not a smooth
            // surface: only the first few around it are paired.
            let group = &edges[start..end.min(start + 8)];
            for (i, &(_, _, t1)) in group.iter().enumerate() {
                for &(_, _, t2) in &group[i + 1..] {
                    let (u1, u2) = (
                        faces[t1 as usize].normalize(),
                        faces[t2 as usize].normalize(),
                    );
                    if u1.dot(u2) < cos_crease {
                        continue;
                    }
                    for s in [a, b] {
                        let r1 = find(&mut parent, corner(t1, s));
                        let r2 = find(&mut parent, corner(t2, s));
                        if r1 != r2 {
                            parent[r1.max(r2) as usize] = r1.min(r2);
                        }
                    }
                }
            }
            start = end;
        }
        drop(edges);

        // Each class's normal: the sum of its triangles' face normals.
        let mut sums = vec![Vec3::ZERO; parent.len()];
        for c in 0..parent.len() as u32 {
            let root = find(&mut parent, c);
            sums[root as usize] += faces[c as usize / 3];
        }
        // One vertex per (original vertex, class): the first class seen at a vertex
        // keeps its number, later ones are new copies.
        let mut first_class = vec![u32::MAX; self.positions.len()];
        let mut copies: HashMap<(u32, u32), u32> = HashMap::new();
        let mut new_of: Vec<u32> = Vec::with_capacity(self.positions.len());
        let mut normals = vec![Vec3::ZERO; self.positions.len()];
        // Corners whose faces all have no area take the smooth normal of their
        // position.
        let smooth: Vec<Vec3> = if (0..parent.len() as u32)
            .any(|c| sums[find(&mut parent, c) as usize] == Vec3::ZERO)
        {
            let mut m = self.clone();
            m.generate_normals();
            m.normals
        } else {
            Vec::new()
        };
        let count = self.positions.len();
        for t in 0..self.indices.len() {
            for k in 0..3 {
                let v = self.indices[t][k];
                let root = find(&mut parent, (t * 3 + k) as u32);
                let out = if first_class[v as usize] == u32::MAX {
                    first_class[v as usize] = root;
                    v
                } else if first_class[v as usize] == root {
                    v
                } else {
                    *copies.entry((v, root)).or_insert_with(|| {
                        new_of.push(v);
                        (count + new_of.len() - 1) as u32
                    })
                };
                if out as usize >= normals.len() {
                    normals.push(Vec3::ZERO);
                }
                let mut n = sums[root as usize].normalize_or_zero();
                if n == Vec3::ZERO {
                    n = smooth.get(v as usize).copied().unwrap_or(Vec3::Y);
                }
                normals[out as usize] = n;
                self.indices[t][k] = out;
            }
        }
        // Vertices no triangle uses keep a normal too.
        for (v, n) in normals.iter_mut().enumerate().take(count) {
            if first_class[v] == u32::MAX {
                *n = Vec3::Y;
            }
        }
        for &v in &new_of {
            self.positions.push(self.positions[v as usize]);
            if self.has_uvs() {
                self.uvs.push(self.uvs[v as usize]);
            }
        }
        self.normals = normals;
        self.normals_given = false;
    }

    /// Checks the structural invariants: equal attribute lengths, indices in range,
    /// finite values. Loaders and generators uphold these; this is for tests and asserts.
    pub fn is_consistent(&self) -> bool {
        let n = self.positions.len();
        self.normals.len() == n
            && (self.uvs.is_empty() || self.uvs.len() == n)
            && self.indices.iter().flatten().all(|&i| (i as usize) < n)
            && self.positions.iter().all(|p| p.is_finite())
            && self.normals.iter().all(|p| p.is_finite())
            && self.uvs.iter().all(|p| p.is_finite())
            && (self.face_colors.is_empty() || self.face_colors.len() == self.indices.len())
            && self
                .edges
                .iter()
                .all(|e| e.ends.iter().all(|p| p.is_finite()))
            && self
                .conditional_edges
                .iter()
                .all(|e| e.ends.iter().chain(&e.controls).all(|p| p.is_finite()))
            && self.studs_are_consistent()
    }

    /// Whether [`Mesh::studs`] are in range, in order and not overlapping, with finite
    /// placements.
    fn studs_are_consistent(&self) -> bool {
        let within = |[a, b]: [u32; 2], n: usize| a <= b && b as usize <= n;
        let lines = |r: &StudRun| {
            within(r.triangles, self.indices.len())
                && within(r.edges, self.edges.len())
                && within(r.conditional_edges, self.conditional_edges.len())
                && r.placement.is_finite()
        };
        self.studs.iter().all(lines)
            && self.studs.windows(2).all(|w| {
                w[0].triangles[1] <= w[1].triangles[0]
                    && w[0].edges[1] <= w[1].edges[0]
                    && w[0].conditional_edges[1] <= w[1].conditional_edges[0]
            })
    }

    /// Builds an indexed mesh from a triangle soup, with normals that are smooth across
    /// the edges two triangles share unless they meet at more than `crease_degrees`
    /// or the edge is one of `hard_edges`; at a crease the vertex is split, one copy
    /// per smooth fan around it. Corners closer than `weld` (in the mesh's units) count
    /// as the same point when edges are matched; each output vertex keeps the exact
    /// position of the first corner it was made from.
    ///
    /// Triangles of zero area, or with a non-finite corner, are dropped, together with
    /// their entry of `face_colors` (which is either empty or one per triangle), so no
    /// normal is ever NaN. Normals are area-weighted sums of the face normals in a fan.
    /// `hard_edges` and `face_colors` are only read; the returned mesh has no lines
    /// and does not cull back faces: the caller sets those fields.
    pub fn from_triangles(
        triangles: &[[Vec3; 3]],
        face_colors: &[Paint],
        hard_edges: &[[Vec3; 2]],
        crease_degrees: f32,
        weld: f32,
    ) -> Mesh {
        Self::from_triangles_kept(triangles, face_colors, hard_edges, crease_degrees, weld).0
    }

    /// [`Mesh::from_triangles`], and for each triangle of the mesh the index in
    /// `triangles` it was made from (increasing: the kept triangles keep their order),
    /// so that a caller can carry ranges of the soup, such as [`Mesh::studs`], over.
    pub fn from_triangles_kept(
        triangles: &[[Vec3; 3]],
        face_colors: &[Paint],
        hard_edges: &[[Vec3; 2]],
        crease_degrees: f32,
        weld: f32,
    ) -> (Mesh, Vec<usize>) {
        assert!(
            face_colors.is_empty() || face_colors.len() == triangles.len(),
            "face_colors must be empty or one per triangle"
        );
        assert!(
            weld > 0.0 && weld.is_finite(),
            "weld must be a positive distance"
        );
        let cos_crease = crease_degrees.to_radians().cos();
        let inv = 1.0 / weld as f64;
        let key = |p: Vec3| {
            let q = |v: f32| (v as f64 * inv).round() as i64;
            [q(p.x), q(p.y), q(p.z)]
        };

        // Welded points and the kept triangles.
        let mut point_of: HashMap<[i64; 3], u32> = HashMap::with_capacity(triangles.len());
        let mut tris: Vec<[u32; 3]> = Vec::with_capacity(triangles.len());
        let mut kept: Vec<usize> = Vec::with_capacity(triangles.len());
        let mut faces: Vec<Vec3> = Vec::with_capacity(triangles.len());
        for (t, corners) in triangles.iter().enumerate() {
            if !corners.iter().all(|p| p.is_finite()) {
                continue;
            }
            let cross = (corners[1] - corners[0]).cross(corners[2] - corners[0]);
            let unit = cross.normalize_or_zero();
            if unit == Vec3::ZERO || !cross.is_finite() {
                continue;
            }
            let ids = corners.map(|p| {
                let n = point_of.len() as u32;
                *point_of.entry(key(p)).or_insert(n)
            });
            if ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2] {
                continue;
            }
            tris.push(ids);
            kept.push(t);
            faces.push(cross);
        }

        // Hard edges as pairs of welded points; ends that are no triangle's corner
        // cannot separate anything and are left out.
        let mut hard: Vec<(u32, u32)> = hard_edges
            .iter()
            .filter_map(|[a, b]| {
                let a = *point_of.get(&key(*a))?;
                let b = *point_of.get(&key(*b))?;
                (a != b).then_some((a.min(b), a.max(b)))
            })
            .collect();
        hard.sort_unstable();
        hard.dedup();

        // Every triangle edge, sorted so that the triangles sharing one are adjacent.
        let mut edges: Vec<(u32, u32, u32)> = Vec::with_capacity(tris.len() * 3);
        for (t, ids) in tris.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (ids[k], ids[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b), t as u32));
            }
        }
        edges.sort_unstable();

        // Union-find over corners (3 per kept triangle): corners at the same point of
        // two triangles smooth across their shared edge are one vertex.
        let mut parent: Vec<u32> = (0..tris.len() as u32 * 3).collect();
        fn find(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                let up = parent[parent[i as usize] as usize];
                parent[i as usize] = up;
                i = up;
            }
            i
        }
        let corner = |t: u32, point: u32, tris: &[[u32; 3]]| -> u32 {
            let k = tris[t as usize]
                .iter()
                .position(|&p| p == point)
                .unwrap_or(0);
            t * 3 + k as u32
        };
        let mut start = 0;
        while start < edges.len() {
            let (a, b, _) = edges[start];
            let mut end = start + 1;
            while end < edges.len() && edges[end].0 == a && edges[end].1 == b {
                end += 1;
            }
            if end - start > 1 && hard.binary_search(&(a, b)).is_err() {
                // Pair each triangle with the next few around a shared edge; an edge
                // shared by very many triangles (non-manifold) is not a smooth surface.
                let group = &edges[start..end.min(start + 8)];
                for (i, &(_, _, t1)) in group.iter().enumerate() {
                    for &(_, _, t2) in &group[i + 1..] {
                        let (u1, u2) = (
                            faces[t1 as usize].normalize(),
                            faces[t2 as usize].normalize(),
                        );
                        if u1.dot(u2) < cos_crease {
                            continue;
                        }
                        for p in [a, b] {
                            let r1 = find(&mut parent, corner(t1, p, &tris));
                            let r2 = find(&mut parent, corner(t2, p, &tris));
                            if r1 != r2 {
                                parent[r1.max(r2) as usize] = r1.min(r2);
                            }
                        }
                    }
                }
            }
            start = end;
        }

        // One output vertex per class, numbered in the order the corners come.
        let mut vertex_of = vec![u32::MAX; parent.len()];
        let mut mesh = Mesh::default();
        let mut sums: Vec<Vec3> = Vec::new();
        for (t, &orig) in kept.iter().enumerate() {
            let mut tri = [0u32; 3];
            for (k, slot) in tri.iter_mut().enumerate() {
                let root = find(&mut parent, (t * 3 + k) as u32) as usize;
                if vertex_of[root] == u32::MAX {
                    vertex_of[root] = mesh.positions.len() as u32;
                    mesh.positions.push(triangles[orig][k]);
                    sums.push(Vec3::ZERO);
                }
                let v = vertex_of[root];
                sums[v as usize] += faces[t];
                *slot = v;
            }
            mesh.indices.push(tri);
        }
        mesh.normals = sums.iter().map(|s| s.normalize_or_zero()).collect();
        // A fan whose face normals cancel out takes its first triangle's normal.
        for (t, tri) in mesh.indices.iter().enumerate() {
            for &v in tri {
                if mesh.normals[v as usize] == Vec3::ZERO {
                    mesh.normals[v as usize] = faces[t].normalize();
                }
            }
        }
        if !face_colors.is_empty() {
            mesh.face_colors = kept.iter().map(|&t| face_colors[t]).collect();
        }
        (mesh, kept)
    }

    /// The mesh as OBJ text: `v`, `vt` (if any), `vn` and `f` lines, numbers in Rust's
    /// shortest round-trip form, so loading the text gives back the same floats.
    pub fn to_obj_string(&self) -> String {
        let mut s = String::with_capacity(self.positions.len() * 80 + self.indices.len() * 30);
        for p in &self.positions {
            let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
        }
        for t in &self.uvs {
            let _ = writeln!(s, "vt {} {}", t.x, t.y);
        }
        for n in &self.normals {
            let _ = writeln!(s, "vn {} {} {}", n.x, n.y, n.z);
        }
        for tri in &self.indices {
            s.push('f');
            for &i in tri {
                let i = i + 1;
                if self.has_uvs() {
                    let _ = write!(s, " {i}/{i}/{i}");
                } else {
                    let _ = write!(s, " {i}//{i}");
                }
            }
            s.push('\n');
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> Mesh {
        // Two triangles folded along x = 0 at 90°: (-1..0 in z = 0 plane) and (0..1 in x-y?).
        Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(0.0, 0.0, 2.0),
            ],
            indices: vec![[0, 1, 2], [3, 4, 5]],
            ..Default::default()
        }
    }

    #[test]
    fn generated_normals_are_area_weighted_by_position() {
        let mut m = quad();
        m.generate_normals();
        assert!(!m.normals_given);
        // Face 0: area 0.5, normal +Z; face 1: area 1.0, normal -X (0,1,0)x(0,0,2) = (2,0,0)?
        let n0 = Vec3::Z * 1.0; // cross length = 2·area = 1
        let n1 = (Vec3::Y).cross(Vec3::new(0.0, 0.0, 2.0)); // (2, 0, 0)
        let shared = (n0 + n1).normalize();
        assert!((m.normals[0] - shared).length() < 1e-6);
        assert!(
            (m.normals[3] - shared).length() < 1e-6,
            "same position, same normal"
        );
        assert!((m.normals[1] - Vec3::Z).length() < 1e-6);
        assert!((m.normals[5] - Vec3::X).length() < 1e-6);
        assert!(m.is_consistent());
    }

    #[test]
    fn degenerate_faces_give_a_fallback_normal() {
        let mut m = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
            indices: vec![[0, 1, 2]],
            ..Default::default()
        };
        m.generate_normals();
        assert_eq!(m.normals, vec![Vec3::Y; 3]);
    }

    #[test]
    fn bounds_and_counts() {
        let m = quad();
        assert_eq!(m.triangle_count(), 2);
        assert_eq!(m.vertex_count(), 6);
        assert_eq!(m.bounds().max, Vec3::new(1.0, 1.0, 2.0));
        assert!(!m.has_uvs());
    }

    /// The 12 triangles of an axis-aligned unit box, wound outward.
    fn box_soup() -> Vec<[Vec3; 3]> {
        let c = |x: f32, y: f32, z: f32| Vec3::new(x, y, z);
        let quads = [
            [c(0., 0., 1.), c(1., 0., 1.), c(1., 1., 1.), c(0., 1., 1.)],
            [c(1., 0., 0.), c(0., 0., 0.), c(0., 1., 0.), c(1., 1., 0.)],
            [c(1., 0., 1.), c(1., 0., 0.), c(1., 1., 0.), c(1., 1., 1.)],
            [c(0., 0., 0.), c(0., 0., 1.), c(0., 1., 1.), c(0., 1., 0.)],
            [c(0., 1., 1.), c(1., 1., 1.), c(1., 1., 0.), c(0., 1., 0.)],
            [c(0., 0., 0.), c(1., 0., 0.), c(1., 0., 1.), c(0., 0., 1.)],
        ];
        quads
            .iter()
            .flat_map(|[a, b, c, d]| [[*a, *b, *c], [*a, *c, *d]])
            .collect()
    }

    #[test]
    fn box_corners_stay_sharp() {
        let m = Mesh::from_triangles(&box_soup(), &[], &[], DEFAULT_CREASE_DEGREES, 1e-4);
        assert_eq!(m.triangle_count(), 12);
        assert_eq!(m.vertex_count(), 24, "each corner split three ways");
        for t in 0..12 {
            let face = m.face_cross(t).normalize();
            for &v in &m.indices[t] {
                assert!((m.normals[v as usize] - face).length() < 1e-6);
            }
        }
        assert!(m.is_consistent());
        assert!(!m.cull_back_faces);
    }

    #[test]
    fn a_shallow_fold_is_smoothed_unless_it_is_a_hard_edge() {
        // Two triangles folded by 20° along the x axis.
        let (s, c) = 20f32.to_radians().sin_cos();
        let soup = [
            [Vec3::ZERO, Vec3::X, Vec3::new(0.0, 1.0, 0.0)],
            [Vec3::X, Vec3::ZERO, Vec3::new(0.0, -c, s)],
        ];
        let smooth = Mesh::from_triangles(&soup, &[], &[], DEFAULT_CREASE_DEGREES, 1e-4);
        assert_eq!(smooth.vertex_count(), 4);
        // Equal areas: the shared normal is half-way, 10° from each face.
        let half = 10f32.to_radians();
        let n = smooth.normals[0];
        assert!(
            (n - Vec3::new(0.0, half.sin(), half.cos())).length() < 1e-5,
            "{n}"
        );
        let hard = Mesh::from_triangles(
            &soup,
            &[],
            &[[Vec3::X, Vec3::ZERO]],
            DEFAULT_CREASE_DEGREES,
            1e-4,
        );
        assert_eq!(hard.vertex_count(), 6, "a type-2 line splits the fold");
        let sharp = Mesh::from_triangles(&soup, &[], &[], 10.0, 1e-4);
        assert_eq!(sharp.vertex_count(), 6, "20° is above a 10° crease angle");
    }

    #[test]
    fn degenerate_triangles_are_dropped_with_their_colours() {
        let red = Paint::Fixed(Rgba::opaque(Color::rgb(1.0, 0.0, 0.0)));
        let soup = [
            [Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
            [Vec3::ZERO, Vec3::X, Vec3::Y],
            [Vec3::ZERO, Vec3::NAN, Vec3::Y],
            [Vec3::ZERO, Vec3::ZERO, Vec3::Y],
        ];
        let m = Mesh::from_triangles(
            &soup,
            &[Paint::Inherit, red, Paint::InheritEdge, Paint::Inherit],
            &[],
            DEFAULT_CREASE_DEGREES,
            1e-4,
        );
        assert_eq!(m.triangle_count(), 1);
        assert_eq!(m.face_colors, vec![red]);
        assert_eq!(m.face_paint(0), red);
        assert!(m.has_face_colors());
        assert!(m.is_consistent());
    }

    #[test]
    fn conditional_lines_show_on_silhouettes_only() {
        // The edge x-axis between faces folded up on both sides (a ridge along x).
        let line = ConditionalLine {
            ends: [Vec3::ZERO, Vec3::X],
            controls: [Vec3::new(0.5, -1.0, 1.0), Vec3::new(0.5, -1.0, -1.0)],
            paint: Paint::InheritEdge,
        };
        assert!(
            !line.is_visible_from(Vec3::new(0.5, 5.0, 0.0)),
            "seen from above"
        );
        assert!(
            line.is_visible_from(Vec3::new(0.5, 0.0, 5.0)),
            "seen from the side"
        );
    }

    #[test]
    fn stud_runs_are_checked_and_kept_triangles_are_told() {
        let red = Paint::Fixed(Rgba::opaque(Color::rgb(1.0, 0.0, 0.0)));
        let soup = [
            [Vec3::ZERO, Vec3::X, Vec3::X * 2.0], // no area: dropped
            [Vec3::ZERO, Vec3::X, Vec3::Y],
            [Vec3::Z, Vec3::X, Vec3::Y],
        ];
        let (mut m, kept) =
            Mesh::from_triangles_kept(&soup, &[red; 3], &[], DEFAULT_CREASE_DEGREES, 1e-4);
        assert_eq!(kept, vec![1, 2]);
        assert!(m.studs.is_empty() && m.is_consistent());
        let run = StudRun {
            kind: StudKind::Solid,
            triangles: [0, 2],
            edges: [0, 0],
            conditional_edges: [0, 0],
            placement: Affine3A::IDENTITY,
        };
        assert!(!run.is_empty());
        m.studs = vec![run];
        assert!(m.is_consistent());
        m.studs = vec![StudRun {
            triangles: [1, 3],
            ..run
        }];
        assert!(!m.is_consistent(), "past the last triangle");
        m.studs = vec![run, run];
        assert!(!m.is_consistent(), "overlapping runs");
        m.studs = vec![StudRun {
            placement: Affine3A::from_translation(Vec3::NAN),
            ..run
        }];
        assert!(!m.is_consistent(), "a placement that is not finite");
    }
}
