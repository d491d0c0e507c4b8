//! The asset cache: part files and textures loaded once and shared, with the snapping
//! data and collision shapes derived from each distinct mesh.

use crate::attach::AttachFace;
use crate::collide::{Collider, PartShape};
use crate::loader::{PartFileError, PartLoader};
use crate::scene::PartSource;
use konstrukt_math::glam::Vec3;
use konstrukt_mesh::{LoadOptions, Mesh, StandardPart, Texture, TextureError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A part file or texture that could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    /// A part's file.
    #[error(transparent)]
    Part(#[from] PartFileError),
    /// A part's texture.
    #[error(transparent)]
    Texture(#[from] TextureError),
}

/// Loads meshes and textures once and hands out shared copies.
///
/// Standard parts come from the parts folder (`assets/parts/`); other part files and
/// textures are resolved against the scene file's folder when their paths are
/// relative. Every part file is read through one [`PartLoader`], which picks the loader
/// by the file's extension.
#[derive(Debug)]
pub struct Assets {
    parts_dir: PathBuf,
    base_dir: PathBuf,
    loader: PartLoader,
    meshes: HashMap<PathBuf, Arc<Mesh>>,
    textures: HashMap<PathBuf, Arc<Texture>>,
    shapes: HashMap<PathBuf, Arc<PartShape>>,
    colliders: HashMap<(PathBuf, [u32; 3]), Arc<Collider>>,
}

impl Assets {
    /// A cache that finds the standard parts in `parts_dir`; relative paths resolve
    /// against the current directory until [`Self::set_base_dir`] says otherwise.
    pub fn new(parts_dir: impl Into<PathBuf>) -> Self {
        Self {
            parts_dir: parts_dir.into(),
            base_dir: PathBuf::new(),
            loader: PartLoader::new(LoadOptions::from_env()),
            meshes: HashMap::new(),
            textures: HashMap::new(),
            shapes: HashMap::new(),
            colliders: HashMap::new(),
        }
    }

    /// The folder relative paths are resolved against (the scene file's folder).
    pub fn set_base_dir(&mut self, dir: impl Into<PathBuf>) {
        self.base_dir = dir.into();
    }

    /// The folder relative paths are resolved against.
    pub fn base_dir(&self) -> &Path {
        &self.base_dir
    }

    /// The folder holding the standard parts.
    pub fn parts_dir(&self) -> &Path {
        &self.parts_dir
    }

    /// Sets the limits used when loading meshes.
    pub fn set_load_options(&mut self, options: LoadOptions) {
        self.loader = PartLoader::new(options);
    }

    /// A path from a scene file, made absolute against the base folder.
    pub fn resolve(&self, path: &Path) -> PathBuf {
        if path.is_absolute() {
            path.to_path_buf()
        } else {
            self.base_dir.join(path)
        }
    }

    /// The file a part source is loaded from.
    pub fn source_path(&self, source: &PartSource) -> PathBuf {
        match source {
            PartSource::Standard(p) => self.parts_dir.join(p.file_name()),
            PartSource::File(path) => self.resolve(path),
        }
    }

    /// The mesh of `source`, loaded on first use by the loader its file's extension
    /// names.
    pub fn mesh(&mut self, source: &PartSource) -> Result<Arc<Mesh>, PartFileError> {
        let path = self.source_path(source);
        if let Some(m) = self.meshes.get(&path) {
            return Ok(m.clone());
        }
        let mesh = Arc::new(self.loader.load(&path)?);
        self.meshes.insert(path, mesh.clone());
        Ok(mesh)
    }

    /// The snapping data of `source`'s mesh (attach faces, hull, convexity), computed
    /// on first use and shared by every part made from it.
    pub fn shape(&mut self, source: &PartSource) -> Result<Arc<PartShape>, PartFileError> {
        let path = self.source_path(source);
        if let Some(s) = self.shapes.get(&path) {
            return Ok(s.clone());
        }
        let shape = Arc::new(PartShape::new(self.mesh(source)?));
        self.shapes.insert(path, shape.clone());
        Ok(shape)
    }

    /// The attach faces of `source`'s mesh, in its own space.
    pub fn attach_faces(&mut self, source: &PartSource) -> Result<Vec<AttachFace>, PartFileError> {
        Ok(self.shape(source)?.faces.clone())
    }

    /// The collision shape of `source` under `scale`, built once per distinct mesh and
    /// scale and reused under every pose.
    pub(crate) fn collider(
        &mut self,
        source: &PartSource,
        scale: Vec3,
    ) -> Result<Arc<Collider>, PartFileError> {
        let path = self.source_path(source);
        let key = (path, scale.to_array().map(f32::to_bits));
        if let Some(c) = self.colliders.get(&key) {
            return Ok(c.clone());
        }
        let collider = Arc::new(self.shape(source)?.collider(scale));
        self.colliders.insert(key, collider.clone());
        Ok(collider)
    }

    /// The mesh of a standard part.
    pub fn standard(&mut self, part: StandardPart) -> Result<Arc<Mesh>, PartFileError> {
        self.mesh(&PartSource::Standard(part))
    }

    /// The texture at `path` (relative to the base folder), loaded on first use.
    pub fn texture(&mut self, path: &Path) -> Result<Arc<Texture>, TextureError> {
        let path = self.resolve(path);
        if let Some(t) = self.textures.get(&path) {
            return Ok(t.clone());
        }
        let tex = Arc::new(Texture::load(&path)?);
        self.textures.insert(path, tex.clone());
        Ok(tex)
    }
}
