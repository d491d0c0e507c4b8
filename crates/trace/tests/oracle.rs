//! Oracle tests: the BVHs against brute force over every triangle, on a real mesh.

use konstrukt_math::glam::{Quat, Vec3, Vec3A};
use konstrukt_math::{Camera, Transform, ray_triangle};
use konstrukt_mesh::{Mesh, StandardPart, load_obj};
use konstrukt_scene::{Material, PartId, RenderScene};
use konstrukt_trace::{BvhCache, GeometrySettings, MeshBvh, SceneAccel};
use obvhs::ray::Ray;
use std::path::Path;
use std::sync::Arc;

fn teapot() -> Arc<Mesh> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/trace/teapot.obj");
    Arc::new(load_obj(&path).expect("the teapot loads"))
}

/// A small deterministic generator (xorshift64*), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32) / (1u64 << 24) as f32
    }

    fn in_box(&mut self, min: Vec3, max: Vec3) -> Vec3 {
        let t = Vec3::new(self.next(), self.next(), self.next());
        min + (max - min) * t
    }
}

/// Random rays from around the box towards points inside it, so that most hit.
fn rays(n: usize, min: Vec3, max: Vec3, seed: u64) -> Vec<(Vec3, Vec3)> {
    let mut rng = Rng(seed);
    let c = (min + max) * 0.5;
    let h = (max - min) * 0.5;
    (0..n)
        .map(|_| {
            let o = rng.in_box(c - h * 2.5, c + h * 2.5);
            let target = rng.in_box(min, max);
            (o, (target - o).normalize())
        })
        .collect()
}

#[test]
fn mesh_bvh_closest_hit_equals_brute_force() {
    let mesh = teapot();
    assert_eq!(mesh.triangle_count(), 6320);
    closest_hits_equal_brute_force(mesh, 4000);
}

/// A mesh large enough to be built in four parts (see `build.rs`): eleven teapots,
/// overlapping, on a line.
#[test]
fn mesh_built_in_parts_equals_brute_force() {
    let one = teapot();
    let mut mesh = Mesh::default();
    for i in 0..11 {
        let offset = Vec3::new(i as f32 * 1.5, (i % 3) as f32 * 0.5, 0.0);
        let base = mesh.positions.len() as u32;
        mesh.positions
            .extend(one.positions.iter().map(|p| *p + offset));
        mesh.normals.extend_from_slice(&one.normals);
        mesh.indices
            .extend(one.indices.iter().map(|t| t.map(|k| k + base)));
    }
    assert!(mesh.triangle_count() > 65_536);
    let mesh = Arc::new(mesh);
    closest_hits_equal_brute_force(mesh.clone(), 600);
    // Every triangle in exactly one slot.
    let bvh = MeshBvh::build(mesh.clone());
    let mut seen = vec![false; mesh.triangle_count()];
    for slot in 0..bvh.triangle_count() as u32 {
        let k = bvh.original_index(slot);
        assert!(!seen[k], "triangle {k} in two slots");
        seen[k] = true;
    }
    assert!(seen.iter().all(|&s| s));
}

fn closest_hits_equal_brute_force(mesh: Arc<Mesh>, n: usize) {
    let bvh = MeshBvh::build(mesh.clone());
    let b = mesh.bounds();
    let mut hits = 0;
    for (o, d) in rays(n, b.min, b.max, 7) {
        let ray = Ray::new(o.into(), d.into(), 0.0, f32::INFINITY);
        // The same triangle test over every triangle: the BVH must find the same t.
        let brute = (0..bvh.triangle_count() as u32)
            .map(|s| (bvh.triangle(s).intersect(&ray), s))
            .filter(|h| h.0 < f32::INFINITY)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let got = bvh.closest(&ray);
        assert_eq!(got.map(|h| h.0), brute.map(|h| h.0), "ray {o:?} {d:?}");
        // And an independent Möller–Trumbore over the file's own triangles agrees.
        let reference = (0..mesh.triangle_count())
            .filter_map(|k| {
                let [a, b, c] = mesh.triangle(k);
                ray_triangle(&konstrukt_math::Ray::new(o, d), a, b, c)
            })
            .map(|h| h.t)
            .fold(f32::INFINITY, f32::min);
        if let Some((t, slot)) = got {
            hits += 1;
            assert!(
                (t - reference).abs() <= 1e-4 * t.max(1.0),
                "{t} vs {reference}"
            );
            let k = bvh.original_index(slot);
            let [a, b, c] = mesh.triangle(k);
            let h = ray_triangle(&konstrukt_math::Ray::new(o, d), a, b, c);
            assert!(h.is_some_and(|h| (h.t - t).abs() < 1e-4), "slot maps back");
        } else {
            assert_eq!(reference, f32::INFINITY, "BVH missed a hit");
        }
        // Occlusion over the segment up to the nearest hit and just beyond it.
        if let Some((t, _)) = got {
            let mut short = ray;
            short.tmax = t * 0.999;
            assert!(!bvh.occluded(&short));
            short.tmax = t * 1.001;
            assert!(bvh.occluded(&short));
        } else {
            assert!(!bvh.occluded(&ray));
        }
    }
    assert!(
        hits > n * 3 / 8,
        "the rays are aimed at the mesh: {hits} hits"
    );
}

/// The nearest hit on each part hit, by Möller–Trumbore over world-space triangles.
fn world_brute_force(scene: &RenderScene, o: Vec3, d: Vec3) -> Vec<(f32, PartId)> {
    let mut out = Vec::new();
    for inst in &scene.instances {
        let mesh = &scene.meshes[inst.mesh];
        let t = (0..mesh.triangle_count())
            .filter_map(|k| {
                let [a, b, c] = mesh.triangle(k).map(|p| inst.transform.transform_point(p));
                ray_triangle(&konstrukt_math::Ray::new(o, d), a, b, c)
            })
            .map(|h| h.t)
            .fold(f32::INFINITY, f32::min);
        if t < f32::INFINITY {
            out.push((t, inst.part));
        }
    }
    out
}

fn kit_scene() -> RenderScene {
    let teapot = teapot();
    let cube = Arc::new(StandardPart::Cube.generate());
    let cone = Arc::new(StandardPart::Cone.generate());
    let mut rs = RenderScene::new(vec![], 0.2, Camera::default());
    let mut rng = Rng(99);
    for i in 0..12 as PartId {
        let (mesh, s) = match i % 3 {
            0 => (teapot.clone(), 0.3),
            1 => (cube.clone(), 1.0),
            _ => (cone.clone(), 1.2),
        };
        let t = Transform::from_euler_degrees(
            rng.in_box(Vec3::splat(-4.0), Vec3::splat(4.0)),
            rng.in_box(Vec3::splat(-180.0), Vec3::splat(180.0)),
            Vec3::new(s, s * (0.5 + rng.next()), s),
        );
        rs.push(i, mesh, t, Material::default(), None);
    }
    rs
}

#[test]
fn two_level_closest_hit_equals_brute_force() {
    let rs = kit_scene();
    let accel = SceneAccel::new(&rs, &GeometrySettings::default());
    let b = rs.bounds();
    let mut hits = 0;
    for (o, d) in rays(1500, b.min, b.max, 3) {
        let got = accel.closest(o.into(), d.into(), f32::INFINITY);
        let per_part = world_brute_force(&rs, o, d);
        let nearest = per_part.iter().map(|h| h.0).fold(f32::INFINITY, f32::min);
        match got {
            Some(h) => {
                hits += 1;
                let tol = 2e-4 * nearest.max(1.0);
                assert!((h.t - nearest).abs() <= tol, "{} vs {nearest}", h.t);
                // The part reported is one that brute force hits at that distance
                // (parts may overlap, so a tie may go either way).
                let part = accel.part_of(&h);
                assert!(
                    per_part
                        .iter()
                        .any(|&(t, p)| p == part && (t - h.t).abs() <= tol),
                    "part {part} at {} not among {per_part:?}",
                    h.t
                );
                let p = accel.surface(o.into(), d.into(), &h).position;
                assert!((Vec3::from(p) - (o + d * h.t)).length() < 1e-3);
            }
            None => assert!(per_part.is_empty(), "ray {o:?} {d:?} missed {per_part:?}"),
        }
    }
    assert!(hits > 150, "{hits} hits");
}

/// The same hits, bit for bit, from two acceleration structures.
fn assert_same_hits(a: &SceneAccel, b: &SceneAccel, scene: &RenderScene, seed: u64) -> usize {
    let bounds = scene.bounds();
    let mut hits = 0;
    for (o, d) in rays(2000, bounds.min, bounds.max, seed) {
        let (o, d) = (Vec3A::from(o), Vec3A::from(d));
        let (ha, hb) = (
            a.closest(o, d, f32::INFINITY),
            b.closest(o, d, f32::INFINITY),
        );
        assert_eq!(ha.map(|h| h.t), hb.map(|h| h.t));
        assert_eq!(ha.map(|h| a.part_of(&h)), hb.map(|h| b.part_of(&h)));
        hits += ha.is_some() as usize;
        let l = Vec3A::new(0.0, 10.0, 0.0) - o;
        assert_eq!(
            a.transmittance(o, l.normalize(), l.length()),
            b.transmittance(o, l.normalize(), l.length())
        );
    }
    hits
}

#[test]
fn top_level_update_after_moving_a_part_equals_a_full_rebuild() {
    let mut rs = kit_scene();
    let mut cache = BvhCache::new();
    let before = cache.build(&rs, &GeometrySettings::default());
    let counts = cache.build_counts();
    assert_eq!(counts.meshes, 3, "one BVH per distinct mesh, not per part");

    // Move one part, turn another, and add a copy of a loaded mesh.
    rs.instances[0].transform.translation += Vec3::new(1.5, -0.5, 2.0);
    rs.instances[4].transform.rotation = Quat::from_rotation_y(0.7);
    let teapot = rs.meshes[rs.instances[0].mesh].clone();
    rs.push(
        100,
        teapot,
        Transform::new(Vec3::new(0.0, 6.0, 0.0), Quat::IDENTITY, Vec3::splat(0.5)),
        Material::default(),
        None,
    );
    let updated = cache.build(&rs, &GeometrySettings::default());
    assert_eq!(cache.build_counts().meshes, 3, "no mesh was rebuilt");
    assert_eq!(cache.build_counts().top, 2);

    let full = SceneAccel::new(&rs, &GeometrySettings::default());
    let hits = assert_same_hits(&updated, &full, &rs, 11);
    assert!(hits > 200, "{hits}");

    // And the move is visible: the old and new structures differ somewhere.
    let bounds = rs.bounds();
    let differ = rays(2000, bounds.min, bounds.max, 11)
        .iter()
        .any(|&(o, d)| {
            before
                .closest(o.into(), d.into(), f32::INFINITY)
                .map(|h| h.t)
                != updated
                    .closest(o.into(), d.into(), f32::INFINITY)
                    .map(|h| h.t)
        });
    assert!(differ);
}
