//! Generators of the standard parts: unit-sized, centred at the origin, closed, wound
//! counter-clockwise seen from outside, with normals and UVs.

use crate::Mesh;
use konstrukt_math::glam::{Vec2, Vec3};
use std::f64::consts::TAU;

/// The kit's built-in shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StandardPart {
    /// A unit cube.
    Cube,
    /// A cylinder of diameter 1 and height 1, axis along Y.
    Cylinder,
    /// A pyramid with a 1×1 square base and height 1.
    Pyramid,
    /// A cone of base diameter 1 and height 1, apex up.
    Cone,
    /// A UV sphere of diameter 1: 60 segments and 60 rings, 7080 triangles.
    Sphere,
}

/// Segments around the cylinder and the cone.
const ROUND_SEGMENTS: usize = 32;
/// Longitude segments and latitude rings of the standard sphere (the coursework's).
const SPHERE_DIVISIONS: usize = 60;

impl StandardPart {
    /// Every standard part, in catalog order.
    pub const ALL: [Self; 5] = [
        Self::Cube,
        Self::Cylinder,
        Self::Pyramid,
        Self::Cone,
        Self::Sphere,
    ];

    /// The lower-case name used on the command line and in scene files (`cube`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Cube => "cube",
            Self::Cylinder => "cylinder",
            Self::Pyramid => "pyramid",
            Self::Cone => "cone",
            Self::Sphere => "sphere",
        }
    }

    /// The capitalised name shown to the user (`Cube`, …).
    pub fn display_name(self) -> &'static str {
        match self {
            Self::Cube => "Cube",
            Self::Cylinder => "Cylinder",
            Self::Pyramid => "Pyramid",
            Self::Cone => "Cone",
            Self::Sphere => "Sphere",
        }
    }

    /// The part's file name in `assets/parts/`.
    pub fn file_name(self) -> String {
        format!("{}.obj", self.name())
    }

    /// The part named `name` (case-insensitive), if it is a standard one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(name))
    }

    /// Generates the part's mesh.
    pub fn generate(self) -> Mesh {
        match self {
            Self::Cube => cube(),
            Self::Cylinder => cylinder(ROUND_SEGMENTS),
            Self::Pyramid => pyramid(),
            Self::Cone => cone(ROUND_SEGMENTS),
            Self::Sphere => uv_sphere(0.5, SPHERE_DIVISIONS, SPHERE_DIVISIONS),
        }
    }
}

/// Collects vertices and triangles; `tri` fixes the winding against a known outward
/// direction, so no generator can get a face inside out.
#[derive(Default)]
struct Builder {
    mesh: Mesh,
}

impl Builder {
    fn vertex(&mut self, p: Vec3, n: Vec3, uv: Vec2) -> u32 {
        self.mesh.positions.push(p);
        self.mesh.normals.push(n.normalize());
        self.mesh.uvs.push(uv);
        (self.mesh.positions.len() - 1) as u32
    }

    fn tri(&mut self, a: u32, b: u32, c: u32, outward: Vec3) {
        let p = |i: u32| self.mesh.positions[i as usize];
        let cross = (p(b) - p(a)).cross(p(c) - p(a));
        if cross.dot(outward) < 0.0 {
            self.mesh.indices.push([a, c, b]);
        } else {
            self.mesh.indices.push([a, b, c]);
        }
    }

    fn finish(mut self) -> Mesh {
        self.mesh.normals_given = true;
        self.mesh
    }
}

fn v3(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x as f32, y as f32, z as f32)
}

/// The direction at angle `phi` around the Y axis: +X at 0, −Z at a quarter turn.
fn around(phi: f64) -> (f64, f64) {
    (phi.cos(), -phi.sin())
}

/// The direction at step `j` of `n` around the Y axis; step `n` is exactly step 0, so a
/// seam's two copies of a vertex have the same position bits.
fn step(j: usize, n: usize) -> (f64, f64) {
    around(TAU * (j % n) as f64 / n as f64)
}

/// A unit cube: 24 vertices (flat faces), 12 triangles.
pub fn cube() -> Mesh {
    let mut b = Builder::default();
    for axis in 0..3 {
        for sign in [1.0f32, -1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let mut u = Vec3::ZERO;
            u[(axis + 1) % 3] = 1.0;
            let v = n.cross(u);
            let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
            let ids: Vec<u32> = corners
                .iter()
                .map(|&(su, sv)| {
                    let p = (n + u * su + v * sv) * 0.5;
                    b.vertex(p, n, Vec2::new((su + 1.0) / 2.0, (sv + 1.0) / 2.0))
                })
                .collect();
            b.tri(ids[0], ids[1], ids[2], n);
            b.tri(ids[0], ids[2], ids[3], n);
        }
    }
    b.finish()
}

/// A flat disc of radius 0.5 at height `y`, facing `+Y` or `−Y`, as a fan.
fn disc(b: &mut Builder, y: f64, segments: usize) {
    let n = if y > 0.0 { Vec3::Y } else { Vec3::NEG_Y };
    let centre = b.vertex(v3(0.0, y, 0.0), n, Vec2::splat(0.5));
    let ring: Vec<u32> = (0..segments)
        .map(|j| {
            let (x, z) = step(j, segments);
            let uv = Vec2::new((0.5 + 0.5 * x) as f32, (0.5 - 0.5 * z) as f32);
            b.vertex(v3(0.5 * x, y, 0.5 * z), n, uv)
        })
        .collect();
    for j in 0..segments {
        b.tri(centre, ring[j], ring[(j + 1) % segments], n);
    }
}

/// A cylinder of diameter 1 and height 1 around the Y axis.
pub fn cylinder(segments: usize) -> Mesh {
    assert!(segments >= 3, "a cylinder needs at least 3 segments");
    let mut b = Builder::default();
    let mut prev: Option<(u32, u32)> = None;
    for j in 0..=segments {
        let t = j as f64 / segments as f64;
        let (x, z) = step(j, segments);
        let n = v3(x, 0.0, z);
        let lo = b.vertex(v3(0.5 * x, -0.5, 0.5 * z), n, Vec2::new(t as f32, 0.0));
        let hi = b.vertex(v3(0.5 * x, 0.5, 0.5 * z), n, Vec2::new(t as f32, 1.0));
        if let Some((plo, phi)) = prev {
            let (mx, mz) = around(TAU * (j as f64 - 0.5) / segments as f64);
            let out = v3(mx, 0.0, mz);
            b.tri(plo, lo, hi, out);
            b.tri(plo, hi, phi, out);
        }
        prev = Some((lo, hi));
    }
    disc(&mut b, 0.5, segments);
    disc(&mut b, -0.5, segments);
    b.finish()
}

/// A cone of base diameter 1 and height 1, apex up.
pub fn cone(segments: usize) -> Mesh {
    assert!(segments >= 3, "a cone needs at least 3 segments");
    let mut b = Builder::default();
    // The side's normal leans up: perpendicular to the slant (−0.5·d, 1).
    let side_normal = |(x, z): (f64, f64)| v3(x, 0.5, z);
    let mut prev: Option<u32> = None;
    for j in 0..=segments {
        let t = j as f64 / segments as f64;
        let (x, z) = step(j, segments);
        let base = b.vertex(
            v3(0.5 * x, -0.5, 0.5 * z),
            side_normal((x, z)),
            Vec2::new(t as f32, 0.0),
        );
        if let Some(pb) = prev {
            // One apex vertex per segment, with the normal of the segment's middle.
            let mid = around(TAU * (j as f64 - 0.5) / segments as f64);
            let tm = (j as f32 - 0.5) / segments as f32;
            let apex = b.vertex(v3(0.0, 0.5, 0.0), side_normal(mid), Vec2::new(tm, 1.0));
            b.tri(pb, base, apex, side_normal(mid));
        }
        prev = Some(base);
    }
    disc(&mut b, -0.5, segments);
    b.finish()
}

/// A pyramid on a 1×1 square base with its apex 1 above the base.
pub fn pyramid() -> Mesh {
    let mut b = Builder::default();
    let apex = Vec3::new(0.0, 0.5, 0.0);
    let base = [
        Vec3::new(-0.5, -0.5, 0.5),
        Vec3::new(0.5, -0.5, 0.5),
        Vec3::new(0.5, -0.5, -0.5),
        Vec3::new(-0.5, -0.5, -0.5),
    ];
    for i in 0..4 {
        let (p, q) = (base[i], base[(i + 1) % 4]);
        let n = (q - p).cross(apex - p).normalize();
        let a = b.vertex(p, n, Vec2::new(0.0, 0.0));
        let c = b.vertex(q, n, Vec2::new(1.0, 0.0));
        let d = b.vertex(apex, n, Vec2::new(0.5, 1.0));
        b.tri(a, c, d, n);
    }
    let ids: Vec<u32> = base
        .iter()
        .map(|&p| b.vertex(p, Vec3::NEG_Y, Vec2::new(p.x + 0.5, 0.5 - p.z)))
        .collect();
    b.tri(ids[0], ids[1], ids[2], Vec3::NEG_Y);
    b.tri(ids[0], ids[2], ids[3], Vec3::NEG_Y);
    b.finish()
}

/// A UV sphere: `segments` around, `rings` bands from pole to pole, so
/// `2·segments·(rings − 1)` triangles. The vertices are those of the benchmark's
/// `gen_spheres.py` (unit vector `(sin θ cos φ, cos θ, −sin θ sin φ)`), with the seam
/// and poles split so that texture coordinates do not wrap.
pub fn uv_sphere(radius: f32, segments: usize, rings: usize) -> Mesh {
    assert!(
        segments >= 3 && rings >= 2,
        "a sphere needs 3 segments and 2 rings"
    );
    let mut b = Builder::default();
    let r = radius as f64;
    let dir = |i: usize, j: f64| {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        let (x, z) = if j.fract() == 0.0 {
            step(j as usize, segments)
        } else {
            around(TAU * j / segments as f64)
        };
        v3(th.sin() * x, th.cos(), th.sin() * z)
    };
    let uv =
        |i: usize, j: f64| Vec2::new((j / segments as f64) as f32, 1.0 - i as f32 / rings as f32);
    let north: Vec<u32> = (0..segments)
        .map(|j| b.vertex(Vec3::Y * radius, Vec3::Y, uv(0, j as f64 + 0.5)))
        .collect();
    let row = (segments + 1) as u32;
    let first_ring = b.mesh.positions.len() as u32;
    for i in 1..rings {
        for j in 0..=segments {
            let d = dir(i, j as f64);
            b.vertex(d * r as f32, d, uv(i, j as f64));
        }
    }
    let south: Vec<u32> = (0..segments)
        .map(|j| b.vertex(Vec3::NEG_Y * radius, Vec3::NEG_Y, uv(rings, j as f64 + 0.5)))
        .collect();
    let ring = |i: usize, j: usize| first_ring + (i as u32 - 1) * row + j as u32;
    for (j, &pole) in north.iter().enumerate() {
        let out = dir(1, j as f64 + 0.5);
        b.tri(pole, ring(1, j), ring(1, j + 1), out);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let out = dir(i, j as f64 + 0.5) + dir(i + 1, j as f64 + 0.5);
            let (a, bb) = (ring(i, j), ring(i, j + 1));
            let (c, d) = (ring(i + 1, j), ring(i + 1, j + 1));
            b.tri(a, c, d, out);
            b.tri(a, d, bb, out);
        }
    }
    for (j, &pole) in south.iter().enumerate() {
        let out = dir(rings - 1, j as f64 + 0.5);
        b.tri(ring(rings - 1, j), pole, ring(rings - 1, j + 1), out);
    }
    b.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Every edge, keyed by its two positions, must be used once in each direction.
    fn is_closed(m: &Mesh) -> bool {
        let key = |p: Vec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let mut edges: HashMap<([u32; 3], [u32; 3]), i32> = HashMap::new();
        for t in 0..m.triangle_count() {
            let tri = m.triangle(t);
            for k in 0..3 {
                let (a, b) = (key(tri[k]), key(tri[(k + 1) % 3]));
                *edges.entry((a, b)).or_default() += 1;
                *edges.entry((b, a)).or_default() -= 1;
            }
        }
        edges.values().all(|&c| c == 0)
    }

    fn signed_volume(m: &Mesh) -> f32 {
        (0..m.triangle_count())
            .map(|t| {
                let [a, b, c] = m.triangle(t);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn every_part_is_closed_outward_unit_and_centred() {
        for part in StandardPart::ALL {
            let m = part.generate();
            assert!(m.is_consistent(), "{part:?}");
            assert!(m.has_uvs() && m.normals_given, "{part:?}");
            assert!(is_closed(&m), "{part:?} is not closed");
            let b = m.bounds();
            assert!(
                (b.size() - Vec3::ONE).abs().max_element() < 1e-5,
                "{part:?} {b:?}"
            );
            assert!(b.center().abs().max_element() < 1e-5, "{part:?} {b:?}");
            // Convex and centred: every face looks away from the centre.
            for t in 0..m.triangle_count() {
                let [a, bb, c] = m.triangle(t);
                let centroid = (a + bb + c) / 3.0;
                assert!(
                    m.face_cross(t).dot(centroid) > 0.0,
                    "{part:?} face {t} inside out"
                );
            }
            assert!(signed_volume(&m) > 0.0);
        }
    }

    #[test]
    fn volumes_are_right() {
        let pi = std::f32::consts::PI;
        let vol = |p: StandardPart| signed_volume(&p.generate());
        assert!((vol(StandardPart::Cube) - 1.0).abs() < 1e-5);
        assert!((vol(StandardPart::Pyramid) - 1.0 / 3.0).abs() < 1e-5);
        // Polygonal approximations are a little smaller than the round shapes.
        let cyl = vol(StandardPart::Cylinder);
        assert!(cyl < pi * 0.25 && cyl > pi * 0.25 * 0.98, "{cyl}");
        let sph = vol(StandardPart::Sphere);
        assert!(sph < pi / 6.0 && sph > pi / 6.0 * 0.99, "{sph}");
    }

    #[test]
    fn triangle_counts() {
        assert_eq!(StandardPart::Sphere.generate().triangle_count(), 7080);
        assert_eq!(StandardPart::Cube.generate().triangle_count(), 12);
        assert_eq!(StandardPart::Pyramid.generate().triangle_count(), 6);
        assert_eq!(StandardPart::Cylinder.generate().triangle_count(), 4 * 32);
        assert_eq!(StandardPart::Cone.generate().triangle_count(), 2 * 32);
        assert_eq!(uv_sphere(1.0, 8, 4).triangle_count(), 2 * 8 * 3);
    }

    #[test]
    fn sphere_vertices_are_on_the_sphere_with_radial_normals() {
        let m = uv_sphere(2.0, 12, 7);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!((p.length() - 2.0).abs() < 1e-5);
            assert!((*p / 2.0 - *n).length() < 1e-5);
        }
    }

    #[test]
    fn names() {
        for p in StandardPart::ALL {
            assert_eq!(StandardPart::from_name(p.name()), Some(p));
            assert_eq!(StandardPart::from_name(p.display_name()), Some(p));
        }
        assert_eq!(StandardPart::from_name("teapot"), None);
    }
}
