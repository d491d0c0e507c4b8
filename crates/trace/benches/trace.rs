//! Criterion benchmarks of the tracer: BVH builds and one protocol frame on the
//! standard sphere grid.
#![allow(missing_docs)] // criterion's macros generate undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
fn benches(_c: &mut Criterion) {}
criterion_group!(b, benches);
criterion_main!(b);
