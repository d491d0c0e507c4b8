//! Criterion benchmark of OBJ loading beside its peer: konstrukt's one-pass loader and
//! tobj's own `load_obj` (single index, triangulated: the mesh konstrukt builds) on the
//! same file. `KONSTRUKT_BENCH_OBJ` names the file (docs/PERFORMANCE.md uses the
//! protocol's `spheres:141`, about a million triangles); by default the ogre from
//! `tests/data/meshes`.
#![allow(missing_docs)] // criterion's macros generate undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use konstrukt_mesh::load_obj;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

fn file() -> PathBuf {
    std::env::var_os("KONSTRUKT_BENCH_OBJ")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/meshes/ogre.obj")
        })
}

fn benches(c: &mut Criterion) {
    let path = file();
    let mut group = c.benchmark_group("obj_load");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    group.bench_function("konstrukt", |b| {
        b.iter(|| load_obj(black_box(&path)).expect("loads"))
    });
    let options = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    group.bench_function("tobj", |b| {
        b.iter(|| tobj::load_obj(black_box(&path), &options).expect("loads"))
    });
    group.finish();
}

criterion_group!(obj, benches);
criterion_main!(obj);
