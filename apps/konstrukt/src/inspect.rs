//! `konstrukt inspect FILE.obj`: one JSON line describing a mesh, with the number of
//! attach faces the snapping graph finds on it.

use anyhow::Result;
use konstrukt_mesh::{LoadOptions, load_obj_with};
use serde_json::json;
use std::path::Path;

/// Loads the file and prints its counts and bounds.
pub fn run(file: &Path) -> Result<()> {
    let mesh = load_obj_with(file, &LoadOptions::from_env())?;
    let b = mesh.bounds();
    let line = json!({
        "triangles": mesh.triangle_count(),
        "vertices": mesh.vertex_count(),
        "has_normals": mesh.normals_given,
        "has_uvs": mesh.has_uvs(),
        "bounds": {"min": b.min.to_array(), "max": b.max.to_array()},
        "attach_faces": konstrukt_scene::attach_faces(&mesh).len(),
    });
    println!("{line}");
    Ok(())
}
