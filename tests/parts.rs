//! The standard parts in `assets/parts/` are exactly what the generators write, and
//! they load through the same `load_obj` as a user's part.
//!
//! `UPDATE_PARTS=1 cargo test --test parts` rewrites the files.

use konstrukt_mesh::{StandardPart, load_obj};
use std::path::PathBuf;

fn parts_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/parts")
}

fn file_text(part: StandardPart) -> String {
    format!(
        "# konstrukt standard part: {} (written by konstrukt-mesh; UPDATE_PARTS=1 cargo test --test parts rewrites it)\n{}",
        part.name(),
        part.generate().to_obj_string()
    )
}

#[test]
fn standard_part_files_match_the_generators() {
    let update = std::env::var_os("UPDATE_PARTS").is_some();
    for part in StandardPart::ALL {
        let path = parts_dir().join(part.file_name());
        let want = file_text(part);
        if update {
            std::fs::write(&path, &want).expect("write part file");
        }
        let have = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (run with UPDATE_PARTS=1)", path.display()));
        assert!(
            have == want,
            "{} differs from the generator; run with UPDATE_PARTS=1",
            path.display()
        );
    }
}

#[test]
fn standard_parts_load_back_identically() {
    for part in StandardPart::ALL {
        let loaded = load_obj(&parts_dir().join(part.file_name())).expect("loads");
        let generated = part.generate();
        assert_eq!(
            loaded.triangle_count(),
            generated.triangle_count(),
            "{part:?}"
        );
        // tobj numbers vertices in the order faces first use them, so compare corners.
        let corners = |m: &konstrukt_mesh::Mesh| -> Vec<_> {
            m.indices
                .iter()
                .flatten()
                .map(|&i| {
                    let i = i as usize;
                    (m.positions[i], m.normals[i], m.uvs[i])
                })
                .collect()
        };
        let (a, b) = (corners(&loaded), corners(&generated));
        let diff = a.iter().zip(&b).position(|(x, y)| x != y);
        assert!(
            a.len() == b.len() && diff.is_none(),
            "{part:?} corner {diff:?}: {:?}",
            diff.map(|d| (a[d], b[d]))
        );
        assert!(loaded.normals_given);
    }
    let sphere = load_obj(&parts_dir().join("sphere.obj")).expect("loads");
    assert_eq!(sphere.triangle_count(), 7080);
}
