//! What a renderer reads: the scene with every mesh and texture resolved, each
//! distinct one once.

use crate::assets::{AssetError, Assets};
use crate::scene::{Light, Material, PartId, Scene};
use konstrukt_math::glam::Vec3;
use konstrukt_math::{Aabb, Camera, Color, Transform};
use konstrukt_mesh::{Mesh, Texture};
use std::sync::Arc;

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
    /// The colour of its edge lines and of faces painted [`konstrukt_mesh::Paint::InheritEdge`]
    /// (an LDraw part's edge colour; [`default_edge_color`] of the material's colour
    /// for other parts).
    pub edge_color: Color,
}

/// The edge colour of a part that has no edge colour of its own: dark grey lines on
/// light parts, mid grey on dark ones (as LDraw's palette does for black).
pub fn default_edge_color(color: Color) -> Color {
    if color.0.dot(Vec3::new(0.2126, 0.7152, 0.0722)) < 0.05 {
        Color::grey(0.5)
    } else {
        Color::grey(0.2)
    }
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
    /// What shows where no part is ([`Scene::background`]; black for a snapshot made
    /// with [`RenderScene::new`]).
    pub background: Color,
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
        out.background = scene.background;
        for part in &scene.parts {
            let mesh = assets.mesh(&part.source)?;
            let texture = match &part.material.texture {
                Some(path) => Some(assets.texture(path)?),
                None => None,
            };
            let edge = assets.edge_color(&part.source, &part.material);
            let i = out.push(
                part.id,
                mesh,
                part.transform,
                part.material.clone(),
                texture,
            );
            out.instances[i].edge_color = edge;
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
        let edge_color = default_edge_color(material.color);
        self.instances.push(Instance {
            part,
            mesh,
            transform,
            material,
            texture,
            edge_color,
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

    /// Camera, lights and ambient as [`Scene::frame_view`] puts them for the corners of
    /// every instance's box, for a picture of `aspect` (width / height): how `konstrukt
    /// render` frames an LDraw model.
    pub fn frame(&mut self, aspect: f32) {
        let corners: Vec<Vec3> = self
            .instances
            .iter()
            .flat_map(|i| {
                let m = i.transform.matrix();
                self.meshes[i.mesh]
                    .bounds()
                    .corners()
                    .map(move |c| m.transform_point3(c))
            })
            .filter(|p| p.is_finite())
            .collect();
        let mut framed = Scene::default();
        framed.frame_view(self.bounds(), &corners, aspect);
        self.camera = framed.camera;
        self.lights = framed.lights;
        self.ambient = framed.ambient;
    }

    /// The box around every instance, in world space.
    pub fn bounds(&self) -> Aabb {
        self.instances
            .iter()
            .map(|i| {
                self.meshes[i.mesh]
                    .bounds()
                    .transformed(&i.transform.matrix())
            })
            .fold(Aabb::EMPTY, Aabb::union)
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
    use konstrukt_mesh::StandardPart;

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
