//! Bricks snap by their studs: phantoms of LDraw parts from their connectors, counted
//! by hand from the stud grid and checked against an independent oracle (points
//! sampled inside the bricks' body boxes, not the crate's collision code), and a soak
//! of random bricks, plates and slopes placed through random phantoms.

mod common;

use common::Rng;
use common::ldraw_assets as assets;
use konstrukt_math::Transform;
use konstrukt_math::glam::{Quat, Vec3};
use konstrukt_scene::{
    Assets, ConnectionKind, Document, Edit, Material, NewPart, Orient, PartSource, Phantom, Scene,
    Snapper,
};
use std::collections::BTreeSet;

/// A brick's or plate's size in studs (x, z) and body height in units (a brick 1.2,
/// a plate 0.4), by hand from the part's name.
fn size(name: &str) -> (i32, i32, f32) {
    match name {
        "3005.dat" => (1, 1, 1.2),
        "3004.dat" => (2, 1, 1.2),
        "3003.dat" => (2, 2, 1.2),
        "3001.dat" => (4, 2, 1.2),
        "3022.dat" => (2, 2, 0.4),
        "3023.dat" => (2, 1, 0.4),
        other => panic!("no size for {other}"),
    }
}

/// The stud centres of a brick on the grid (x, z) under a quarter turn `turned`.
fn grid(name: &str, turned: bool) -> Vec<(f32, f32)> {
    let (w, d, _) = size(name);
    let (w, d) = if turned { (d, w) } else { (w, d) };
    let mut out = Vec::new();
    for i in 0..w {
        for k in 0..d {
            out.push((
                i as f32 - (w - 1) as f32 / 2.0,
                k as f32 - (d - 1) as f32 / 2.0,
            ));
        }
    }
    out
}

/// The body box (studs left out) of a brick with its origin (top centre) at `t`.
fn body(name: &str, turned: bool, t: Vec3) -> (Vec3, Vec3) {
    let (w, d, h) = size(name);
    let (w, d) = if turned { (d, w) } else { (w, d) };
    let half = Vec3::new(w as f32 / 2.0, 0.0, d as f32 / 2.0);
    (
        t + Vec3::new(-half.x, -h, -half.z),
        t + Vec3::new(half.x, 0.0, half.z),
    )
}

/// Whether a point sampled inside box `a` lies strictly inside box `b` (a 9×9×9
/// lattice of points, each a hair inside `a`).
fn sampled_overlap(a: (Vec3, Vec3), b: (Vec3, Vec3)) -> bool {
    let eps = 1e-3;
    let n = 9;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let f = Vec3::new(i as f32, j as f32, k as f32) / (n - 1) as f32;
                let p = a.0 + Vec3::splat(eps) + (a.1 - a.0 - Vec3::splat(2.0 * eps)) * f;
                if p.cmpgt(b.0 + Vec3::splat(eps)).all() && p.cmplt(b.1 - Vec3::splat(eps)).all() {
                    return true;
                }
            }
        }
    }
    false
}

/// Whether the two closed boxes share part of a face (touch) without overlapping.
fn touch(a: (Vec3, Vec3), b: (Vec3, Vec3)) -> bool {
    let lo = a.0.max(b.0);
    let hi = a.1.min(b.1);
    let d = hi - lo;
    let eps = 1e-4;
    d.cmpge(Vec3::splat(-eps)).all()
        && d.to_array().iter().filter(|&&x| x > eps).count() == 2
        && !sampled_overlap(a, b)
        && !sampled_overlap(b, a)
}

fn turn(turned: bool) -> Quat {
    if turned {
        Quat::from_rotation_y(std::f32::consts::FRAC_PI_2)
    } else {
        Quat::IDENTITY
    }
}

fn lone(name: &str, a: &mut Assets) -> Scene {
    let mut doc = Document::new(Scene::default());
    doc.apply(
        Edit::place(
            &NewPart::new(PartSource::ldraw(name, 4)),
            None,
            Material::default(),
        ),
        a,
    )
    .expect("the first part");
    doc.into_scene()
}

fn new_part(name: &str, turned: bool) -> NewPart {
    NewPart {
        rotation: turn(turned),
        ..NewPart::new(PartSource::ldraw(name, 1))
    }
}

fn key(t: Vec3) -> [i32; 3] {
    (t * 100.0).round().as_ivec3().to_array()
}

/// The translations where `upper` stands on `lower` (at the origin, unturned) or hangs
/// under it, one socket on one stud at least, by the stud grid: every stud position
/// of one less every socket position of the other, the height from the bodies; only
/// those whose bodies do not overlap (by the sampled oracle).
fn by_hand(lower: &str, upper: &str, turned: bool) -> BTreeSet<[i32; 3]> {
    let (_, _, h_low) = size(lower);
    let (_, _, h_up) = size(upper);
    let mut out = BTreeSet::new();
    for &(sx, sz) in &grid(lower, false) {
        for &(kx, kz) in &grid(upper, turned) {
            // On top: the upper's socket (its body's bottom) on the lower's stud.
            out.insert(key(Vec3::new(sx - kx, h_up, sz - kz)));
            // Underneath: the upper's stud in the lower's socket.
            out.insert(key(Vec3::new(sx - kx, -h_low, sz - kz)));
        }
    }
    out.retain(|k| {
        let t = Vec3::new(k[0] as f32, k[1] as f32, k[2] as f32) / 100.0;
        let a = body(lower, false, Vec3::ZERO);
        let b = body(upper, turned, t);
        !sampled_overlap(a, b) && !sampled_overlap(b, a)
    });
    out
}

fn check_phantoms(lower: &str, upper: &str, turned: bool) -> Vec<Phantom> {
    let mut a = assets();
    let scene = lone(lower, &mut a);
    let ph = scene
        .phantoms(&mut a, &new_part(upper, turned))
        .expect("phantoms");
    let got: BTreeSet<[i32; 3]> = ph.iter().map(|p| key(p.transform.translation)).collect();
    assert_eq!(got.len(), ph.len(), "one phantom per pose");
    assert_eq!(got, by_hand(lower, upper, turned), "{upper} on {lower}");
    for p in &ph {
        assert_eq!(p.transform.rotation, turn(turned));
        assert!(!p.attachments.is_empty());
        assert!(
            p.attachments
                .iter()
                .all(|a| a.kind == ConnectionKind::Connector && a.parent == 0)
        );
        let b = body(upper, turned, p.transform.translation);
        assert!(
            touch(body(lower, false, Vec3::ZERO), b),
            "phantom {p:?} touches the brick"
        );
    }
    ph
}

#[test]
fn a_1x1_brick_on_a_1x1_brick_goes_on_top_or_underneath() {
    let ph = check_phantoms("3005.dat", "3005.dat", false);
    assert_eq!(ph.len(), 2);
}

#[test]
fn a_2x2_plate_on_a_2x2_brick_at_every_stud_offset() {
    let ph = check_phantoms("3003.dat", "3022.dat", false);
    // (2 + 1)² offsets on top and as many underneath.
    assert_eq!(ph.len(), 18);
    let full = ph
        .iter()
        .find(|p| key(p.transform.translation) == key(Vec3::new(0.0, 0.4, 0.0)))
        .expect("squarely on top");
    assert_eq!(
        full.attachments.len(),
        4,
        "all four sockets on all four studs"
    );
}

#[test]
fn a_1x2_brick_on_a_2x4_brick_in_both_orientations() {
    // Along the long side: 5 × 2 offsets on top and underneath.
    assert_eq!(check_phantoms("3001.dat", "3004.dat", false).len(), 20);
    // Turned a quarter: 4 × 3.
    assert_eq!(check_phantoms("3001.dat", "3004.dat", true).len(), 24);
}

#[test]
fn placing_through_a_stud_phantom_records_the_engaged_studs_and_survives_a_save() {
    let mut a = assets();
    let scene = lone("3001.dat", &mut a);
    let new = new_part("3001.dat", false);
    let ph = scene.phantoms(&mut a, &new).expect("phantoms");
    let on_top = ph
        .iter()
        .find(|p| key(p.transform.translation) == key(Vec3::new(0.0, 1.2, 0.0)))
        .expect("squarely on top");
    assert_eq!(on_top.attachments.len(), 8);
    let mut doc = Document::new(scene);
    let id = doc
        .apply(Edit::place(&new, Some(on_top), Material::default()), &mut a)
        .expect("placed")
        .expect("an id");
    let scene = doc.scene().clone();
    assert_eq!(scene.connections.len(), 8);
    assert!(
        scene
            .connections
            .iter()
            .all(|c| c.child == id && c.parent == 0 && c.kind == ConnectionKind::Connector)
    );
    let snap = Snapper::new(&scene, &mut a).expect("snapper");
    assert_eq!(snap.engaged_pairs(), 8);
    assert_eq!(snap.stud_links(), vec![(0, id, 8)]);
    assert!(snap.overlaps().is_empty(), "{:?}", snap.overlaps());
    assert!(snap.outside_largest_group().is_empty());
    // The studs it covers are no longer free: the top has no phantom straight up.
    let ph = snap.phantoms(&mut a, &new).expect("phantoms");
    assert!(
        ph.iter()
            .all(|p| key(p.transform.translation) != key(Vec3::new(0.0, 1.2, 0.0)))
    );
    // Moved off, the connections break.
    let mut doc = Document::new(scene.clone());
    doc.apply(
        Edit::SetTransform(
            id,
            Transform::new(Vec3::new(10.0, 0.0, 0.0), Quat::IDENTITY, Vec3::ONE),
        ),
        &mut a,
    )
    .expect("moved");
    assert!(doc.scene().connections.is_empty());
    // Saved and loaded, the connector edges come back as they were.
    let dir = std::env::temp_dir().join(format!("konstrukt-studs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("two.json");
    scene.save(&file).expect("saved");
    let back = Scene::load(&file).expect("loaded");
    assert_eq!(back.connections, scene.connections);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_brick_is_never_offered_inside_another() {
    // Two bricks side by side with a one-stud gap: a 2x4 brick on top may bridge
    // them, but no phantom may put a body inside either.
    let mut a = assets();
    let mut doc = Document::new(lone("3001.dat", &mut a));
    let new = new_part("3001.dat", false);
    let ph = doc.scene().phantoms(&mut a, &new).expect("phantoms");
    let beside = ph
        .iter()
        .find(|p| key(p.transform.translation) == key(Vec3::new(2.0, -1.2, 0.0)))
        .expect("underneath, half over");
    doc.apply(Edit::place(&new, Some(beside), Material::default()), &mut a)
        .expect("placed");
    let scene = doc.scene();
    let ph = scene.phantoms(&mut a, &new).expect("phantoms");
    let bodies: Vec<(Vec3, Vec3)> = scene
        .parts
        .iter()
        .map(|p| body("3001.dat", false, p.transform.translation))
        .collect();
    assert!(!ph.is_empty());
    for p in &ph {
        let b = body("3001.dat", false, p.transform.translation);
        assert!(
            bodies
                .iter()
                .all(|&o| !sampled_overlap(o, b) && !sampled_overlap(b, o)),
            "{p:?}"
        );
        assert!(bodies.iter().any(|&o| touch(o, b)), "{p:?}");
    }
}

/// The parts of the soak: bricks, plates and slopes.
const SOAK_PARTS: [&str; 8] = [
    "3005.dat",
    "3004.dat",
    "3003.dat",
    "3001.dat",
    "3022.dat",
    "3023.dat",
    "3040b.dat",
    "3039.dat",
];

#[test]
fn random_bricks_plates_and_slopes_placed_through_random_phantoms() {
    let mut a = assets();
    let mut rng = Rng(0x5eed_57d5);
    let mut doc = Document::new(lone("3001.dat", &mut a));
    let mut placed = 1;
    for step in 0..60 {
        let name = SOAK_PARTS[rng.below(SOAK_PARTS.len())];
        let quarter = rng.below(4) as f32 * std::f32::consts::FRAC_PI_2;
        let new = NewPart {
            rotation: Quat::from_rotation_y(quarter),
            ..NewPart::new(PartSource::ldraw(name, 4))
        };
        let ph = doc.scene().phantoms(&mut a, &new).expect("phantoms");
        if ph.is_empty() {
            continue;
        }
        let p = &ph[rng.below(ph.len())];
        doc.apply(Edit::place(&new, Some(p), Material::default()), &mut a)
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        placed += 1;
        let scene = doc.scene();
        let snap = Snapper::new(scene, &mut a).expect("snapper");
        assert!(
            snap.overlaps().is_empty(),
            "step {step}: {:?}",
            snap.overlaps()
        );
        // Every recorded stud edge is an engaged pair the graph finds, and everything
        // placed through a phantom is held.
        let links: BTreeSet<(u32, u32)> =
            snap.stud_links().iter().map(|&(p, c, _)| (p, c)).collect();
        for c in &scene.connections {
            assert_eq!(c.kind, ConnectionKind::Connector);
            let pair = (c.parent.min(c.child), c.parent.max(c.child));
            assert!(links.contains(&pair), "step {step}: {c:?} not engaged");
        }
        assert!(snap.outside_largest_group().is_empty(), "step {step}");
        // The oracle: no two brick or plate bodies overlap (slopes are not boxes).
        let bodies: Vec<(Vec3, Vec3)> = scene
            .parts
            .iter()
            .filter_map(|p| {
                let PartSource::Ldraw(l) = &p.source else {
                    return None;
                };
                if l.name.starts_with("30") && !l.name.starts_with("3040") && l.name != "3039.dat" {
                    let q = p.transform.rotation * Vec3::X;
                    Some(body(&l.name, q.x.abs() < 0.5, p.transform.translation))
                } else {
                    None
                }
            })
            .collect();
        for (i, &x) in bodies.iter().enumerate() {
            for &y in &bodies[i + 1..] {
                assert!(!sampled_overlap(x, y), "step {step}: {x:?} {y:?}");
            }
        }
    }
    assert!(placed > 30, "only {placed} parts placed");
}

/// Turned to fit, a 1×2 brick on a 2×4 finds its places along the 2×4 (the chosen
/// rotation, first) and across it (a quarter turn), each pose once: the half turns
/// give the same poses again.
#[test]
fn turned_to_fit_a_1x2_brick_finds_both_orientations_once_each() {
    let mut a = assets();
    let scene = lone("3001.dat", &mut a);
    let snapper = Snapper::new(&scene, &mut a).expect("snapper");
    let new = new_part("3004.dat", false);
    let chosen = snapper
        .phantoms_in(&mut a, &new, Orient::Chosen)
        .expect("phantoms");
    let any = snapper
        .phantoms_in(&mut a, &new, Orient::Any)
        .expect("phantoms");
    assert_eq!(chosen.len(), 20);
    assert_eq!(any.len(), 20 + 24);
    for (c, p) in chosen.iter().zip(&any) {
        assert_eq!(
            c.transform, p.transform,
            "the chosen rotation's phantoms first"
        );
    }
    let across: BTreeSet<[i32; 3]> = any[20..]
        .iter()
        .map(|p| key(p.transform.translation))
        .collect();
    assert_eq!(across, by_hand("3001.dat", "3004.dat", true));
    for (i, p) in any.iter().enumerate() {
        assert_eq!(p.index, i);
        let turned = i >= 20;
        // A quarter turn about the vertical either way: the brick's x lies along z.
        let x = p.transform.rotation * Vec3::X;
        assert!(
            if turned {
                x.z.abs() > 0.999
            } else {
                x.x.abs() > 0.999
            },
            "phantom {i}: {x}"
        );
        let b = body("3004.dat", turned, p.transform.translation);
        assert!(touch(body("3001.dat", false, Vec3::ZERO), b), "phantom {i}");
    }
}

/// A 1×1 plate turned to fit goes onto the side stud of a 1×1 brick with a stud on
/// one side (87087), its socket on the stud, which the chosen rotation cannot.
#[test]
fn turned_to_fit_a_plate_goes_onto_a_side_stud() {
    let mut a = assets();
    let scene = lone("87087.dat", &mut a);
    let snapper = Snapper::new(&scene, &mut a).expect("snapper");
    let new = new_part("3024.dat", false);
    let chosen = snapper
        .phantoms_in(&mut a, &new, Orient::Chosen)
        .expect("phantoms");
    let any = snapper
        .phantoms_in(&mut a, &new, Orient::Any)
        .expect("phantoms");
    let upright = |p: &Phantom| (p.transform.rotation * Vec3::Y).y > 0.999;
    assert_eq!(chosen.len(), 2, "on top and underneath");
    assert!(chosen.iter().all(upright));
    let side: Vec<&Phantom> = any.iter().filter(|p| !upright(p)).collect();
    assert_eq!(side.len(), 1, "one pose on the side stud: {any:?}");
    let p = side[0];
    // The plate's up turned horizontal, its centre a plate's height from the side.
    let up = p.transform.rotation * Vec3::Y;
    assert!(up.y.abs() < 1e-3, "lying on its side: {up}");
    assert!((p.transform.translation * Vec3::new(1.0, 0.0, 1.0)).length() > 0.5 - 1e-3);
    assert!(
        p.attachments
            .iter()
            .all(|a| a.kind == ConnectionKind::Connector)
    );
    for p in &any {
        assert!(
            !snapper
                .would_overlap(&mut a, &new.source, &p.transform, None)
                .expect("overlap test"),
            "{p:?}"
        );
    }
}

/// A brick tilted 2° (as the Kings Castle's drawbridge is) offers no stud to an
/// upright brick: its studs' axes are not the new brick's, and upright on them the
/// new brick would sink an end into it (what is left are the faces: its two ends,
/// which a tilt about x leaves square). Turned to fit, the new brick takes the tilt
/// and finds every place it finds on an untilted brick, each touching and not
/// overlapping the tilted one in the tilted frame (by the sampled oracle).
#[test]
fn a_tilted_brick_offers_phantoms_only_to_a_brick_tilted_alike() {
    let mut a = assets();
    let tilt = Quat::from_rotation_x(2f32.to_radians());
    let mut doc = Document::new(Scene::default());
    let lower = NewPart {
        rotation: tilt,
        ..NewPart::new(PartSource::ldraw("3001.dat", 4))
    };
    doc.apply(Edit::place(&lower, None, Material::default()), &mut a)
        .expect("the tilted brick");
    let scene = doc.into_scene();
    let snapper = Snapper::new(&scene, &mut a).expect("snapper");
    let new = new_part("3001.dat", false);
    let chosen = snapper
        .phantoms_in(&mut a, &new, Orient::Chosen)
        .expect("phantoms");
    assert!(
        chosen.iter().all(|p| p
            .attachments
            .iter()
            .all(|a| a.kind != ConnectionKind::Connector)),
        "upright on tilted studs: {chosen:?}"
    );
    let any = snapper
        .phantoms_in(&mut a, &new, Orient::Any)
        .expect("phantoms");
    // The phantoms tilted alike and not turned about the brick's own vertical.
    let tilted: BTreeSet<[i32; 3]> = any
        .iter()
        .filter(|p| p.transform.rotation.dot(tilt).abs() > 1.0 - 1e-6)
        .map(|p| {
            let t = tilt.inverse() * p.transform.translation;
            let b = body("3001.dat", false, t);
            assert!(touch(body("3001.dat", false, Vec3::ZERO), b), "{t}");
            key(t)
        })
        .collect();
    assert_eq!(tilted, by_hand("3001.dat", "3001.dat", false));
}
