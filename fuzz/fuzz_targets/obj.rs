//! Fuzzes the OBJ loader: any bytes give a consistent mesh or a one-line error naming
//! the file, and a loaded mesh survives a write and reload unchanged.
#![no_main]

use konstrukt_mesh::{LoadOptions, parse_obj};
use konstrukt_testkit::assert_one_line_naming;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

/// Small enough that no input can make the fuzzer run out of memory.
const MAX_TRIANGLES: u64 = 100_000;

fuzz_target!(|bytes: &[u8]| {
    let options = LoadOptions {
        max_triangles: MAX_TRIANGLES,
    };
    let mesh = match parse_obj(bytes, Path::new("fuzz.obj"), &options) {
        Ok(mesh) => mesh,
        Err(e) => {
            assert_one_line_naming(&e, "fuzz.obj");
            return;
        }
    };
    assert!(mesh.is_consistent(), "inconsistent mesh: {mesh:?}");
    assert!(mesh.triangle_count() > 0, "Ok with no triangles");
    assert!(
        mesh.triangle_count() as u64 <= MAX_TRIANGLES,
        "over the limit"
    );
    for n in &mesh.normals {
        assert!(
            (n.length() - 1.0).abs() < 1e-3,
            "normal {n} is not unit length"
        );
    }

    // What the mesh writes, it reads back: same vertices, UVs and triangles.
    let text = mesh.to_obj_string();
    let back = parse_obj(text.as_bytes(), Path::new("again.obj"), &options)
        .unwrap_or_else(|e| panic!("a loaded mesh does not load again: {e}"));
    assert_eq!(
        back.positions, mesh.positions,
        "positions changed on reload"
    );
    assert_eq!(back.uvs, mesh.uvs, "UVs changed on reload");
    assert_eq!(back.indices, mesh.indices, "triangles changed on reload");
});
