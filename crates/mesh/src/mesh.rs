//! The indexed triangle mesh every part is made of.

use konstrukt_math::Aabb;
use konstrukt_math::glam::{Vec2, Vec3};
use std::collections::HashMap;
use std::fmt::Write as _;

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
}
