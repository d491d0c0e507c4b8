//! Property tests: whatever the bytes, `parse_obj` returns `Ok` or `Err`, never panics,
//! and an `Ok` mesh is always consistent.

use konstrukt_mesh::{LoadOptions, parse_obj};
use proptest::prelude::*;
use std::path::Path;

const VALID: &str = "# a quad and a triangle\nmtllib x.mtl\no thing\nv 0 0 0\nv 1 0 0 1\nv 1 1 0\nv 0 1 0\n\
vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\ng side\nusemtl m\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf -4//1 -3//1 -2//1\n\
s off\nl 1 2\nf 1 2 3 4 1\n";

fn check(bytes: &[u8]) {
    let opts = LoadOptions {
        max_triangles: 10_000,
    };
    if let Ok(mesh) = parse_obj(bytes, Path::new("p.obj"), &opts) {
        assert!(mesh.is_consistent());
        assert!(mesh.triangle_count() > 0);
    }
}

/// One edit of the valid text: replace, insert or delete a character drawn from the
/// characters OBJ files are made of.
fn mutation() -> impl Strategy<Value = (usize, u8, u8)> {
    let alphabet = b"0123456789 -+./\nvtnfoglsp#e\r\t\0xX";
    (
        0..VALID.len(),
        0u8..3,
        proptest::sample::select(alphabet.to_vec()),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        check(&bytes);
    }

    #[test]
    fn random_text_lines_never_panic(lines in proptest::collection::vec("(v|vt|vn|f|l|o|g) [-0-9./ eE+naif]{0,24}", 0..24)) {
        check(lines.join("\n").as_bytes());
    }

    #[test]
    fn mutated_valid_files_never_panic(edits in proptest::collection::vec(mutation(), 1..12)) {
        let mut bytes = VALID.as_bytes().to_vec();
        for (pos, op, ch) in edits {
            let pos = pos.min(bytes.len());
            match op {
                0 if pos < bytes.len() => bytes[pos] = ch,
                1 => bytes.insert(pos, ch),
                _ if pos < bytes.len() => { bytes.remove(pos); }
                _ => {}
            }
        }
        check(&bytes);
    }
}

#[test]
fn the_valid_seed_loads() {
    let m = parse_obj(
        VALID.as_bytes(),
        Path::new("p.obj"),
        &LoadOptions::default(),
    )
    .expect("valid");
    // quad = 2, triangle = 1, pentagon fan = 3.
    assert_eq!(m.triangle_count(), 6);
}
