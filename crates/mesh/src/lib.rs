//! Triangle meshes for konstrukt: the [`Mesh`] type, OBJ loading with clear errors,
//! smooth normal generation and the generators of the standard parts.
//!
//! A part is always a [`Mesh`]: one index per vertex (positions, normals and UVs share
//! it), so renderers can read a vertex with a single lookup. The standard parts (cube,
//! cylinder, pyramid, cone, sphere) are written by [`StandardPart::generate`] into
//! `assets/parts/*.obj` and loaded back through [`load_obj`], the same path a user's
//! own part takes; what the loader accepts is therefore what the kit is made of.
//!
//! [`load_obj`] never panics: the file is streamed through a one-pass parser that
//! checks every line as it reads it, so a bad file yields a [`MeshError`] that names
//! the file, the line where it is known, and the problem. A file without normals gets
//! creased ones ([`Mesh::generate_creased_normals`]): smooth across shallow edges,
//! sharp at the corners of a box or the rim of a stud.
//!
//! ```
//! use konstrukt_mesh::{StandardPart, parse_obj};
//!
//! let sphere = StandardPart::Sphere.generate();
//! assert_eq!(sphere.triangle_count(), 7080);
//!
//! let text = sphere.to_obj_string();
//! let back = parse_obj(text.as_bytes(), "sphere.obj".as_ref(), &Default::default())
//!     .expect("a generated part loads");
//! assert_eq!(back.triangle_count(), 7080);
//! ```
#![deny(missing_docs)]

mod error;
mod mesh;
mod obj;
#[cfg(test)]
mod obj_reference;
mod primitives;
mod texture;

pub use error::{MeshError, one_line};
pub use mesh::{
    ConditionalLine, DEFAULT_CREASE_DEGREES, EdgeLine, Mesh, Paint, Rgba, StudKind, StudRun,
};
pub use obj::{
    LoadOptions, MissingNormals, load_obj, load_obj_normals, load_obj_with, parse_obj,
    parse_obj_normals,
};
pub use primitives::{StandardPart, cone, cube, cylinder, pyramid, uv_sphere};
pub use texture::{Texture, TextureError};
