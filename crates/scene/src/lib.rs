//! The konstrukt scene document and what renderers read of it.
//!
//! A [`Scene`] is plain data: parts (each a mesh source, a transform and a material),
//! point lights, the ambient level and the camera. Meshes are not stored in it; they
//! are resolved through an [`Assets`] cache, so a mesh is loaded once and shared by
//! every part made from it, and a [`RenderScene`] is the renderer-facing snapshot with
//! every mesh and texture resolved.
#![deny(missing_docs)]

mod atomic;
mod document;
mod render;

pub use atomic::{WriteError, check_writable, write_atomic};
pub use document::{Light, Material, Part, PartId, PartSource, Scene};
pub use render::{AssetError, Assets, Instance, RenderScene};
