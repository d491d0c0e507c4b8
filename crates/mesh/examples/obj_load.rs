//! Loads an OBJ file once with konstrukt's loader or with tobj's own `load_obj` (single
//! index, triangulated: the same mesh) and prints its triangle and vertex counts: the
//! two sides of `scripts/bench-obj.sh`, timed as whole processes like `konstrukt
//! inspect` and `assimp info`.
//!
//! ```text
//! cargo run --release -p konstrukt-mesh --example obj_load -- konstrukt|tobj FILE.obj
//! ```

use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let (Some(which), Some(file)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: obj_load konstrukt|tobj FILE.obj");
        return ExitCode::FAILURE;
    };
    let path = Path::new(file);
    let counts = match which.as_str() {
        "konstrukt" => konstrukt_mesh::load_obj(path)
            .map(|m| (m.triangle_count(), m.vertex_count()))
            .map_err(|e| e.to_string()),
        "tobj" => {
            let options = tobj::LoadOptions {
                single_index: true,
                triangulate: true,
                ignore_points: true,
                ignore_lines: true,
            };
            tobj::load_obj(path, &options)
                .map(|(models, _)| {
                    models.iter().fold((0, 0), |(t, v), m| {
                        (t + m.mesh.indices.len() / 3, v + m.mesh.positions.len() / 3)
                    })
                })
                .map_err(|e| format!("{file}: {e}"))
        }
        _ => Err(format!("unknown loader `{which}`")),
    };
    match counts {
        Ok((t, v)) => {
            println!("{{\"loader\":\"{which}\",\"triangles\":{t},\"vertices\":{v}}}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
