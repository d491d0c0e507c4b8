//! `konstrukt inspect FILE`: one JSON line describing an OBJ mesh (with the number of
//! attach faces the snapping graph finds on it) or an LDraw file or library part
//! (triangles, parts, submodels, steps, exact bounds, missing files; for a part also
//! its connectors from the LDCad Shadow Library and whether the library covers it).

use anyhow::Result;
use konstrukt_ldraw::{Connector, Library, Limits, PartConnectors};
use konstrukt_mesh::{LoadOptions, load_obj_with};
use serde_json::{Value, json};
use std::path::Path;

/// Loads the file and prints its counts and bounds.
pub fn run(file: &Path) -> Result<()> {
    if crate::scene_cmds::is_ldraw_file(file) {
        let lib = crate::library::library()?;
        let what = file.to_string_lossy();
        let limits = Limits::from_env();
        let model = lib.load(&what, &limits)?;
        let stats = model.stats.to_json();
        let line = match part_connectors(&lib, file, &limits)? {
            Some(part) => {
                for w in part.warnings.iter().take(10) {
                    eprintln!(
                        "konstrukt: warning: {}",
                        konstrukt_mesh::one_line(&w.to_string())
                    );
                }
                with_connectors(&stats, &part)
            }
            None => stats,
        };
        crate::output::print_line(line)?;
        return Ok(());
    }
    let mut mesh = load_obj_with(file, &LoadOptions::from_env())?;
    // The attach faces need positions and triangles only: the normals' memory goes
    // back before they are found (a million-triangle file holds 6 MB of them).
    let has_normals = mesh.normals_given;
    mesh.normals = Vec::new();
    // The search finds the bounds first as well: on both cores at once, they cost one.
    let (b, faces) = rayon::join(|| mesh.bounds(), || konstrukt_scene::attach_faces(&mesh));
    let line = json!({
        "triangles": mesh.triangle_count(),
        "vertices": mesh.vertex_count(),
        "has_normals": has_normals,
        "has_uvs": mesh.has_uvs(),
        "bounds": {"min": b.min.to_array(), "max": b.max.to_array()},
        "attach_faces": faces.len(),
    });
    crate::output::print_line(line)?;
    Ok(())
}

/// A part's connectors: a `.dat` file by path (its own shadow lines found by its
/// name), or a library part by name. `None` for a model (`.ldr`, `.mpd`), whose
/// connectors are its parts'.
fn part_connectors(lib: &Library, file: &Path, limits: &Limits) -> Result<Option<PartConnectors>> {
    let is_part = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("dat"));
    if !is_part {
        return Ok(None);
    }
    if file.is_file() {
        let bytes = std::fs::read(file)?;
        return Ok(Some(lib.file_connectors(&bytes, file, limits)?));
    }
    let part = lib.connectors(&file.to_string_lossy(), limits)?;
    Ok(Some((*part).clone()))
}

/// The stats line with `"connectors"` and `"covered"` added after its keys.
fn with_connectors(stats: &str, part: &PartConnectors) -> String {
    let list: Vec<Value> = part.connectors.iter().map(connector_json).collect();
    let extra = format!(
        ",\"connectors\":{},\"covered\":{}}}",
        Value::Array(list),
        part.covered
    );
    match stats.strip_suffix('}') {
        Some(head) => format!("{head}{extra}"),
        None => stats.to_string(),
    }
}

/// Rounded to 1e-4 of a unit (0.002 LDU), without a negative zero.
fn round(v: f32) -> f64 {
    (v as f64 * 1e4).round() / 1e4 + 0.0
}

fn connector_json(c: &Connector) -> Value {
    let v = |p: konstrukt_math::glam::Vec3| json!([round(p.x), round(p.y), round(p.z)]);
    let first = c.sections.first();
    json!({
        "kind": c.kind.name(),
        "gender": c.gender.letter(),
        "position": v(c.position),
        "axis": v(c.axis()),
        "shape": first.map(|s| s.shape.code()),
        "radius": first.map(|s| round(s.radius)),
    })
}
