//! The konstrukt scene document, its snapping graph, and what renderers read of it.
//!
//! A [`Scene`] is plain data: parts (each a part source, a transform and a material),
//! point lights, the ambient level, the camera, and the connection graph's edges.
//! Meshes are not stored in it; they are resolved through an [`Assets`] cache, so a
//! mesh is loaded once and shared by every part made from it, and a [`RenderScene`] is
//! the renderer-facing snapshot with every mesh and texture resolved.
//!
//! # Modules
//!
//! Each file is named for what it holds:
//!
//! - `scene.rs` — [`Scene`] and its parts: [`Part`], [`PartSource`], [`Material`],
//!   [`Light`], [`Connection`];
//! - `file.rs` — the scene file (versioned JSON, paths relative to the file);
//!   `atomic.rs` — [`write_atomic`]; `export.rs` — the OBJ+MTL export;
//! - `loader.rs` — one way in for a part's geometry: [`PartLoader`] picks the loader by
//!   the file's extension ([`PartFormat`]);
//! - `assets.rs` — the [`Assets`] cache; `render_scene.rs` — [`RenderScene`];
//! - `geometry.rs` — the convex hull, vertex welding and the boundary to parry3d (the
//!   only file that names it: its types stay behind glam wrappers);
//! - `attach.rs` — [`AttachFace`] and [`attach_faces`]; `collide.rs` — [`PartShape`],
//!   the collision shapes, the overlap test and the contact tolerance ([`REL_TOL`]);
//! - `snap.rs` — the snapping graph, [`Snapper`]; `document.rs` — [`Document`] and
//!   [`Edit`], the undo history; `steps.rs` — automatic building steps
//!   ([`auto_steps`]) and their check against the connection graph ([`check_steps`]).
//!
//! # Why the snapping graph is built this way
//!
//! The construction set only ever places a part by attaching it, and never where it
//! would intersect a placed part. So:
//!
//! - **Attach faces come from geometry** ([`attach_faces`]): the maximal connected
//!   coplanar regions of a mesh that lie on its convex hull and are wide enough for its
//!   size. That gives a cube 6, a cylinder its 2 caps, a pyramid 5 and a cone 1 without
//!   a line of per-shape code, and works the same for any part file. A part with none
//!   (a sphere) falls back to its bounding box's 6 faces.
//! - **Phantoms only translate** the new part: its rotation and scale are the user's.
//!   Each free face of each placed part, paired with each opposite face of the new
//!   part, gives a flush placement, centred, or on a grid of the new part's footprint
//!   where the face is larger ([`Snapper::phantoms`]).
//! - **Overlap is decided exactly**, on parry3d: convex parts (all standard ones) by
//!   convex–convex penetration depth, other meshes through parry's triangle-mesh BVH
//!   plus point containment. Touching within a tolerance relative to the parts' size
//!   ([`REL_TOL`]) is not overlapping. Collision shapes are built once per distinct mesh
//!   and scale and reused under every pose; a BVH over the parts is the broad phase.
//! - **Edits are reversible data** ([`Document`]): each edit records what it changed,
//!   including connections it dropped, so undo and redo cannot fail.
//!
//! ```
//! use konstrukt_mesh::StandardPart;
//! use konstrukt_scene::{Assets, Document, Material, NewPart, PartSource, Scene, Snapper};
//!
//! let mut assets = Assets::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/parts"));
//! let cube = NewPart::new(PartSource::Standard(StandardPart::Cube));
//! let mut doc = Document::new(Scene::default());
//!
//! // The first part goes to the origin; the next attaches through a phantom.
//! doc.place(&mut assets, &cube, None, Material::default())?;
//! let phantoms = doc.scene().phantoms(&mut assets, &cube)?;
//! assert_eq!(phantoms.len(), 6); // flush on each face of the first cube
//! let top = phantoms.iter().find(|p| p.transform.translation.y > 0.5).ok_or("no top")?;
//! let id = doc.place(&mut assets, &cube, Some(top), Material::default())?;
//!
//! // Deleting the first part leaves the second where it is; undo brings it back.
//! doc.apply(konstrukt_scene::Edit::Delete(0), &mut assets)?;
//! assert_eq!(doc.scene().parts.len(), 1);
//! doc.undo();
//! let graph = Snapper::new(doc.scene(), &mut assets)?;
//! assert!(graph.floating().is_empty() && graph.overlaps().is_empty());
//!
//! // Scene files are versioned JSON, written atomically.
//! let file = std::env::temp_dir().join(format!("konstrukt-doc-{}.json", std::process::id()));
//! doc.scene().save(&file)?;
//! assert_eq!(&Scene::load(&file)?, doc.scene());
//! # std::fs::remove_file(&file)?;
//! # let _ = id;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod assets;
mod atomic;
mod attach;
mod collide;
mod depth;
mod document;
mod export;
mod file;
mod geometry;
mod ldraw;
mod loader;
mod overlay;
mod render_scene;
mod scene;
mod snap;
mod steps;
mod studs;
mod voxels;

pub use assets::{AssetError, Assets};
pub use atomic::{WriteError, check_writable, write_atomic};
pub use attach::{AttachFace, MIN_FACE_FRACTION, MIN_FLAT_FRACTION, attach_faces, bounds_faces};
pub use collide::{PartShape, REL_TOL};
pub use document::{Document, Edit, EditError};
pub use export::{ExportError, ExportStats, export_strings};
pub use file::{SCENE_VERSION, SceneFileError};
pub use ldraw::{LdrawExportError, LdrawLoadReport, direct_color_code};
pub use loader::{PartFileError, PartFormat, PartLoader, marker_mesh, merged_mesh};
pub use overlay::{Overlay, OverlayPhantom, Pick};
pub use render_scene::{Instance, RenderScene, default_edge_color};
pub use scene::{
    Connection, ConnectionKind, Group, LdrawOrigin, LdrawPart, Light, Material, Part, PartId,
    PartSource, Scene, transform_problem,
};
pub use snap::{
    Attachment, MAX_GRID_STEPS, MAX_ORIENTATIONS, NewPart, Orient, Phantom, SnapError, Snapper,
    faces_touch, stud_links_of,
};
pub use steps::{
    AutoSteps, StepCheck, StepOptions, auto_steps, auto_steps_with, check_steps, links, part_boxes,
};
