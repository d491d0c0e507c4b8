//! The konstrukt scene document and what renderers read of it.
//!
//! A [`Scene`] is plain data: parts (each a mesh source, a transform and a material),
//! point lights, the ambient level and the camera. Meshes are not stored in it; they
//! are resolved through an [`Assets`] cache, so a mesh is loaded once and shared by
//! every part made from it, and a [`RenderScene`] is the renderer-facing snapshot with
//! every mesh and texture resolved.
#![deny(missing_docs)]

mod atomic;
mod attach;
mod collide;
mod document;
mod file;
mod history;
mod render;
mod snap;

pub use atomic::{WriteError, check_writable, write_atomic};
pub use attach::{AttachFace, MIN_FACE_FRACTION, attach_faces, bounds_faces};
pub use collide::{PartShape, REL_TOL};
pub use document::{
    Connection, Light, Material, Part, PartId, PartSource, Scene, transform_problem,
};
pub use file::{SCENE_VERSION, SceneFileError};
pub use history::{Document, Edit, EditError};
pub use render::{AssetError, Assets, Instance, RenderScene};
pub use snap::{Attachment, MAX_GRID_STEPS, NewPart, Phantom, SnapError, Snapper, faces_touch};
