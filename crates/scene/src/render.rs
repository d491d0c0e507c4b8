//! What a renderer reads: the scene with every mesh and texture resolved.

use crate::collide::Collider;
use crate::{Light, Material, PartId, PartShape, PartSource, Scene};
use konstrukt_math::glam::Vec3;
use konstrukt_math::{Camera, Transform};
use konstrukt_mesh::{LoadOptions, Mesh, MeshError, StandardPart, Texture, TextureError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A mesh or texture that could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    /// A part's mesh.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// A part's texture.
    #[error(transparent)]
    Texture(#[from] TextureError),
}

/// Loads meshes and textures once and hands out shared copies.
///
/// Standard parts come from the parts folder (`assets/parts/`); a user's files are
/// resolved against the scene file's folder when their paths are relative.
#[derive(Debug)]
pub struct Assets {
    parts_dir: PathBuf,
    base_dir: PathBuf,
    options: LoadOptions,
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
            options: LoadOptions::from_env(),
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
        self.options = options;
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

    /// The mesh of `source`, loaded on first use.
    pub fn mesh(&mut self, source: &PartSource) -> Result<Arc<Mesh>, MeshError> {
        let path = self.source_path(source);
        if let Some(m) = self.meshes.get(&path) {
            return Ok(m.clone());
        }
        let mesh = Arc::new(konstrukt_mesh::load_obj_with(&path, &self.options)?);
        self.meshes.insert(path, mesh.clone());
        Ok(mesh)
    }

    /// The snapping data of `source`'s mesh (attach faces, hull, convexity), computed
    /// on first use and shared by every part made from it.
    pub fn shape(&mut self, source: &PartSource) -> Result<Arc<PartShape>, MeshError> {
        let path = self.source_path(source);
        if let Some(s) = self.shapes.get(&path) {
            return Ok(s.clone());
        }
        let shape = Arc::new(PartShape::new(self.mesh(source)?));
        self.shapes.insert(path, shape.clone());
        Ok(shape)
    }

    /// The attach faces of `source`'s mesh, in its own space.
    pub fn attach_faces(
        &mut self,
        source: &PartSource,
    ) -> Result<Vec<crate::AttachFace>, MeshError> {
        Ok(self.shape(source)?.faces.clone())
    }

    /// The collision shape of `source` under `scale`, built once per distinct mesh and
    /// scale and reused under every pose.
    pub(crate) fn collider(
        &mut self,
        source: &PartSource,
        scale: Vec3,
    ) -> Result<Arc<Collider>, MeshError> {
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
    pub fn standard(&mut self, part: StandardPart) -> Result<Arc<Mesh>, MeshError> {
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

/// One part as a renderer sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// The part it draws (for picking).
    pub part: PartId,
    /// Index into [`RenderScene::meshes`].
    pub mesh: usize,
    /// Object to world.
    pub transform: Transform,
    /// Its material (the texture path is resolved into `texture`).
    pub material: Material,
    /// Index into [`RenderScene::textures`].
    pub texture: Option<usize>,
}

/// A snapshot of a scene for rendering: distinct meshes and textures, each once, and
/// the instances that use them. Two instances of one mesh share its index, which lets
/// the ray tracer build one BVH per distinct mesh.
#[derive(Clone, Debug, Default)]
pub struct RenderScene {
    /// Distinct meshes.
    pub meshes: Vec<Arc<Mesh>>,
    /// Distinct textures.
    pub textures: Vec<Arc<Texture>>,
    /// The parts.
    pub instances: Vec<Instance>,
    /// Point lights.
    pub lights: Vec<Light>,
    /// Ambient intensity.
    pub ambient: f32,
    /// The view.
    pub camera: Camera,
}

impl RenderScene {
    /// An empty snapshot with the given lights, ambient level and camera.
    pub fn new(lights: Vec<Light>, ambient: f32, camera: Camera) -> Self {
        Self {
            lights,
            ambient,
            camera,
            ..Default::default()
        }
    }

    /// Resolves every part of `scene` through `assets`.
    pub fn from_scene(scene: &Scene, assets: &mut Assets) -> Result<Self, AssetError> {
        let mut out = Self::new(scene.lights.clone(), scene.ambient, scene.camera);
        for part in &scene.parts {
            let mesh = assets.mesh(&part.source)?;
            let texture = match &part.material.texture {
                Some(path) => Some(assets.texture(path)?),
                None => None,
            };
            out.push(
                part.id,
                mesh,
                part.transform,
                part.material.clone(),
                texture,
            );
        }
        Ok(out)
    }

    /// Adds an instance, sharing the mesh and texture slots with earlier instances of
    /// the same `Arc`.
    pub fn push(
        &mut self,
        part: PartId,
        mesh: Arc<Mesh>,
        transform: Transform,
        material: Material,
        texture: Option<Arc<Texture>>,
    ) -> usize {
        let mesh = slot(&mut self.meshes, mesh);
        let texture = texture.map(|t| slot(&mut self.textures, t));
        self.instances.push(Instance {
            part,
            mesh,
            transform,
            material,
            texture,
        });
        self.instances.len() - 1
    }

    /// Triangles over all instances.
    pub fn triangle_count(&self) -> usize {
        self.instances
            .iter()
            .map(|i| self.meshes[i.mesh].triangle_count())
            .sum()
    }

    /// The box around every instance, in world space.
    pub fn bounds(&self) -> konstrukt_math::Aabb {
        self.instances
            .iter()
            .map(|i| {
                self.meshes[i.mesh]
                    .bounds()
                    .transformed(&i.transform.matrix())
            })
            .fold(konstrukt_math::Aabb::EMPTY, konstrukt_math::Aabb::union)
    }
}

fn slot<T>(items: &mut Vec<Arc<T>>, item: Arc<T>) -> usize {
    if let Some(i) = items.iter().position(|x| Arc::ptr_eq(x, &item)) {
        i
    } else {
        items.push(item);
        items.len() - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_math::glam::Vec3;

    #[test]
    fn instances_share_meshes() {
        let cube = Arc::new(StandardPart::Cube.generate());
        let cone = Arc::new(StandardPart::Cone.generate());
        let mut rs = RenderScene::new(vec![], 0.2, Camera::default());
        let t = Transform::IDENTITY;
        rs.push(0, cube.clone(), t, Material::default(), None);
        rs.push(1, cone, t, Material::default(), None);
        let mut moved = t;
        moved.translation = Vec3::new(0.0, 1.0, 0.0);
        rs.push(2, cube, moved, Material::default(), None);
        assert_eq!(rs.meshes.len(), 2);
        assert_eq!(rs.instances[2].mesh, 0);
        assert_eq!(rs.triangle_count(), 12 + 64 + 12);
        assert_eq!(rs.bounds().max.y, 1.5);
    }
}
