//! Soak: 10,000 random edits (placements through random phantoms of random parts,
//! deletions, moves, repaints, light and ambient changes, undo and redo) on one
//! document, with the scene's invariants checked after every step:
//!
//! - a placement never creates an overlap (the new part is in no overlapping pair;
//!   moves may make overlaps, which the editor allows and reports, so pairs made by
//!   moves are tracked, not forbidden);
//! - the connection graph is consistent: both ends exist and differ, the faces exist on
//!   the parts' meshes and still touch, no connection is listed twice;
//! - the scene is valid (`Scene::problem`) and round-trips through its file text (and
//!   every 500 steps through a real file on disk);
//! - undo gives back exactly the scene before the undone edit, redo the one after it,
//!   and a refused edit changes nothing.
//!
//! The edits come from a fixed xorshift sequence, so a failure names its step and
//! replays. `KONSTRUKT_SOAK_STEPS` runs longer (or shorter) soaks.

mod common;

use common::{Rng, assets, suzanne};
use konstrukt_math::glam::{Quat, Vec3};
use konstrukt_math::{Color, Transform};
use konstrukt_mesh::StandardPart;
use konstrukt_scene::{
    Assets, Document, Edit, Light, Material, NewPart, PartId, PartSource, REL_TOL, Scene, Snapper,
    faces_touch,
};
use konstrukt_testkit::Scratch;
use std::collections::{BTreeSet, HashSet};
use std::path::Path;

const STEPS: usize = 10_000;
/// Above this many parts, placements give way to deletions, so the scene stays a size
/// where 10,000 steps take seconds.
const MAX_PARTS: usize = 40;

/// A random part to add: a standard part or suzanne, turned by quarter turns and
/// scaled.
fn random_part(rng: &mut Rng) -> NewPart {
    let source = if rng.chance(8) {
        PartSource::File(suzanne())
    } else {
        PartSource::Standard(StandardPart::ALL[rng.below(StandardPart::ALL.len())])
    };
    let mut part = NewPart::new(source);
    let quarter = std::f32::consts::FRAC_PI_2;
    part.rotation = Quat::from_rotation_x(rng.below(4) as f32 * quarter)
        * Quat::from_rotation_y(rng.below(4) as f32 * quarter);
    part.scale = match rng.below(5) {
        0 => Vec3::splat(0.5),
        1 => Vec3::new(1.0, 2.0, 1.0),
        2 => Vec3::new(2.0, 0.5, 1.5),
        _ => Vec3::ONE,
    };
    part
}

/// What the step did, for the checks after it.
enum Step {
    Applied { placed: Option<PartId> },
    Refused,
    Undone,
    Redone,
    Nothing,
}

fn random_edit(rng: &mut Rng, doc: &Document, assets: &mut Assets) -> Option<Edit> {
    let scene = doc.scene();
    let n = scene.parts.len();
    let some_id = |rng: &mut Rng| scene.parts.get(rng.below(n)).map(|p| p.id);
    let roll = rng.below(100);
    Some(if roll < 45 && (n < MAX_PARTS || rng.chance(10)) {
        let part = random_part(rng);
        if n == 0 {
            Edit::place(&part, None, Material::default())
        } else {
            let phantoms = scene.phantoms(assets, &part).expect("phantoms");
            let k = rng.below(phantoms.len());
            // A part with no free place left: nothing to do this step.
            Edit::place(&part, Some(phantoms.get(k)?), Material::default())
        }
    } else if roll < 60 {
        Edit::Delete(some_id(rng)?)
    } else if roll < 70 {
        let id = some_id(rng)?;
        let mut t: Transform = scene.part(id)?.transform;
        let step = [-0.5, -0.25, 0.0, 0.25, 0.5];
        t.translation += Vec3::new(step[rng.below(5)], step[rng.below(5)], step[rng.below(5)]);
        if rng.chance(20) {
            t.rotation = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2) * t.rotation;
        }
        if rng.chance(3) {
            // A broken transform: must be refused.
            t.scale.x = if rng.chance(50) { 0.0 } else { f32::NAN };
        }
        Edit::SetTransform(id, t)
    } else if roll < 80 {
        let id = some_id(rng)?;
        let c = rng.below(256) as u8;
        Edit::SetMaterial(
            id,
            Material {
                color: Color::from_rgb8([c, 255 - c, c / 3]),
                specular: f32::from(c) / 255.0,
                reflectivity: if rng.chance(20) { 0.5 } else { 0.0 },
                transparency: if rng.chance(10) { 0.8 } else { 0.0 },
                // Out of range now and then: must be refused.
                ior: if rng.chance(3) { 0.5 } else { 1.5 },
                ..Material::default()
            },
        )
    } else if roll < 85 {
        match rng.below(3) {
            0 => Edit::AddLight(Light::white(Vec3::new(
                rng.below(10) as f32 - 5.0,
                6.0,
                rng.below(10) as f32 - 5.0,
            ))),
            1 => Edit::RemoveLight(rng.below(scene.lights.len() + 1)),
            _ => Edit::SetLight(
                rng.below(scene.lights.len() + 1),
                Light {
                    position: Vec3::new(1.0, 5.0, rng.below(8) as f32),
                    color: Color::grey(0.9),
                    intensity: if rng.chance(5) { -1.0 } else { 0.7 },
                },
            ),
        }
    } else {
        Edit::SetAmbient(rng.below(12) as f32 / 10.0)
    })
}

/// The connection graph's invariants.
fn check_connections(scene: &Scene, assets: &mut Assets, step: usize) {
    let mut seen = HashSet::new();
    for c in &scene.connections {
        assert!(
            seen.insert(*c),
            "step {step}: connection {c:?} listed twice"
        );
        assert_ne!(
            c.parent, c.child,
            "step {step}: {c:?} joins a part to itself"
        );
        let (Some(parent), Some(child)) = (scene.part(c.parent), scene.part(c.child)) else {
            panic!("step {step}: connection {c:?} names a part that is gone");
        };
        let ps = assets.shape(&parent.source).expect("parent shape");
        let cs = assets.shape(&child.source).expect("child shape");
        let (Some(pf), Some(cf)) = (
            ps.faces.get(c.parent_face as usize),
            cs.faces.get(c.child_face as usize),
        ) else {
            panic!("step {step}: connection {c:?} names a face that does not exist");
        };
        let size = |mesh_size: Vec3, t: &Transform| (mesh_size * t.scale.abs()).length();
        let tol = REL_TOL
            * size(ps.mesh.bounds().size(), &parent.transform)
                .min(size(cs.mesh.bounds().size(), &child.transform));
        assert!(
            faces_touch(
                &pf.transformed(&parent.transform),
                &cf.transformed(&child.transform),
                tol
            ),
            "step {step}: connection {c:?}: its faces no longer touch"
        );
    }
}

fn overlaps(scene: &Scene, assets: &mut Assets) -> BTreeSet<(PartId, PartId)> {
    Snapper::new(scene, assets)
        .expect("snapper")
        .overlaps()
        .into_iter()
        .collect()
}

fn round_trip(scene: &Scene, dir: &Path, step: usize) {
    let file = dir.join("soak.json");
    let back = Scene::from_json(&scene.to_json(dir), &file)
        .unwrap_or_else(|e| panic!("step {step}: the scene's own file text is refused: {e}"));
    assert_eq!(
        &back, scene,
        "step {step}: the file text does not round-trip"
    );
    if step.is_multiple_of(500) {
        scene.save(&file).expect("save");
        assert_eq!(
            &Scene::load(&file).expect("load"),
            scene,
            "step {step}: file"
        );
    }
}

#[test]
fn ten_thousand_random_edits_keep_every_invariant() {
    let steps = std::env::var("KONSTRUKT_SOAK_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(STEPS);
    let dir = Scratch::new("soak");
    let mut assets = assets();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut doc = Document::new(Scene::default());
    // The model of the history: every scene the document has been, and where it is.
    let mut states = vec![doc.scene().clone()];
    let mut at = 0usize;
    let (mut placed, mut refused, mut undone, mut redone) = (0, 0, 0, 0);

    for step in 0..steps {
        let before = doc.scene().clone();
        let roll = rng.below(100);
        let what = if roll < 12 {
            if doc.undo() {
                at -= 1;
                Step::Undone
            } else {
                assert_eq!(at, 0, "step {step}: undo refused with history left");
                Step::Nothing
            }
        } else if roll < 18 {
            if doc.redo() {
                at += 1;
                Step::Redone
            } else {
                assert_eq!(at + 1, states.len(), "step {step}: redo refused");
                Step::Nothing
            }
        } else {
            match random_edit(&mut rng, &doc, &mut assets) {
                None => Step::Nothing,
                Some(edit) => match doc.apply(edit.clone(), &mut assets) {
                    Ok(id) => {
                        states.truncate(at + 1);
                        states.push(doc.scene().clone());
                        at += 1;
                        Step::Applied {
                            placed: matches!(edit, Edit::Place { .. }).then_some(id).flatten(),
                        }
                    }
                    Err(_) => Step::Refused,
                },
            }
        };
        let scene = doc.scene();
        match what {
            Step::Refused => {
                refused += 1;
                assert_eq!(
                    scene, &before,
                    "step {step}: a refused edit changed the scene"
                );
            }
            Step::Undone | Step::Redone => {
                if matches!(what, Step::Undone) {
                    undone += 1;
                } else {
                    redone += 1;
                }
                assert_eq!(
                    scene, &states[at],
                    "step {step}: undo/redo gave another scene"
                );
            }
            Step::Applied { placed: Some(id) } => {
                placed += 1;
                let now = overlaps(scene, &mut assets);
                assert!(
                    now.iter().all(|&(a, b)| a != id && b != id),
                    "step {step}: placing part {id} made an overlap: {now:?}\n{:#?}",
                    now.iter()
                        .filter(|&&(a, b)| a == id || b == id)
                        .flat_map(|&(a, b)| [scene.part(a), scene.part(b)])
                        .collect::<Vec<_>>()
                );
            }
            Step::Applied { placed: None } | Step::Nothing => {}
        }
        assert_eq!(scene.problem(), None, "step {step}");
        check_connections(scene, &mut assets, step);
        round_trip(scene, &dir, step);
    }

    // Undoing everything gives the empty scene back; redoing everything, the end.
    let pairs = overlaps(doc.scene(), &mut assets);
    while doc.redo() {}
    let top = doc.scene().clone();
    let mut n = 0;
    while doc.undo() {
        n += 1;
    }
    assert_eq!(doc.scene(), &Scene::default());
    for _ in 0..n {
        assert!(doc.redo());
    }
    assert_eq!(doc.scene(), &top);
    assert_eq!(top, states[states.len() - 1]);

    // The soak must have exercised every kind of step.
    let (p, r, u, d) = (placed, refused, undone, redone);
    eprintln!(
        "soak: {steps} steps: {p} placements, {r} refused, {u} undos, {d} redos, {} overlapping pairs from moves at the end",
        pairs.len()
    );
    if steps >= 1000 {
        assert!(
            p > steps / 10 && r > 10 && u > steps / 20 && d > steps / 200,
            "{p} {r} {u} {d}"
        );
    }
}
