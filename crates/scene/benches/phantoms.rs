//! Phantoms against a scene of 200 placed parts: the editor computes them each time a
//! part is picked, so they must come well within a frame.

use criterion::{Criterion, criterion_group, criterion_main};
use konstrukt_mesh::StandardPart;
use konstrukt_scene::{Assets, Document, Material, NewPart, PartSource, Scene, Snapper};
use std::hint::black_box;

fn assets() -> Assets {
    Assets::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/parts"))
}

/// A sprawl of `n` standard parts, each placed at a pseudo-random phantom of the scene
/// so far (a fixed xorshift sequence, so every run measures the same scene).
pub fn sprawl(assets: &mut Assets, n: usize) -> Scene {
    let mut doc = Document::new(Scene::default());
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let cube = NewPart::new(PartSource::Standard(StandardPart::Cube));
    doc.place(assets, &cube, None, Material::default())
        .expect("first part");
    while doc.scene().parts.len() < n {
        let part = StandardPart::ALL[(next() % 5) as usize];
        let new = NewPart::new(PartSource::Standard(part));
        let phantoms = doc.scene().phantoms(assets, &new).expect("phantoms");
        if phantoms.is_empty() {
            continue;
        }
        let k = (next() % phantoms.len() as u64) as usize;
        doc.place(assets, &new, Some(&phantoms[k]), Material::default())
            .expect("place");
    }
    doc.into_scene()
}

fn bench(c: &mut Criterion) {
    let mut a = assets();
    let scene = sprawl(&mut a, 200);
    let snapper = Snapper::new(&scene, &mut a).expect("snapper");
    for part in [StandardPart::Sphere, StandardPart::Cube] {
        let new = NewPart::new(PartSource::Standard(part));
        let count = snapper.phantoms(&mut a, &new).expect("phantoms").len();
        eprintln!("{} on 200 parts: {count} phantoms", part.name());
        c.bench_function(&format!("phantoms/{}_200_parts", part.name()), |b| {
            b.iter(|| black_box(scene.phantoms(&mut a, &new).expect("phantoms")))
        });
        c.bench_function(
            &format!("phantoms/{}_200_parts_prebuilt_graph", part.name()),
            |b| b.iter(|| black_box(snapper.phantoms(&mut a, &new).expect("phantoms"))),
        );
    }
    c.bench_function("graph/build_200_parts", |b| {
        b.iter(|| black_box(Snapper::new(&scene, &mut a).expect("snapper")))
    });
    c.bench_function("graph/overlaps_200_parts", |b| {
        b.iter(|| black_box(snapper.overlaps()))
    });
    let sphere = StandardPart::Sphere.generate();
    c.bench_function("attach_faces/sphere", |b| {
        b.iter(|| black_box(konstrukt_scene::attach_faces(&sphere)))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
