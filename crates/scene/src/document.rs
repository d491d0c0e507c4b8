//! The scene document: parts, materials, lights, ambient light and camera.

use konstrukt_math::glam::Vec3;
use konstrukt_math::{Camera, Color, Transform};
use konstrukt_mesh::StandardPart;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A part's stable identifier: never reused within a scene, kept across save and load.
pub type PartId = u32;

/// Where a part's mesh comes from.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PartSource {
    /// One of the kit's standard parts, by its lower-case name.
    Standard(#[serde(with = "standard_name")] StandardPart),
    /// A user's OBJ file; relative paths are relative to the scene file's folder.
    File(PathBuf),
}

impl PartSource {
    /// The name a part of this source is shown under, before its number: `Cube`, or the
    /// OBJ file's stem.
    pub fn display_name(&self) -> String {
        match self {
            Self::Standard(p) => p.display_name().to_string(),
            Self::File(path) => path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "Part".into()),
        }
    }
}

mod standard_name {
    use konstrukt_mesh::StandardPart;
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(p: &StandardPart, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(p.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<StandardPart, D::Error> {
        let name = String::deserialize(d)?;
        StandardPart::from_name(&name).ok_or_else(|| {
            D::Error::custom(format!(
                "unknown standard part `{name}` (expected cube, cylinder, pyramid, cone or sphere)"
            ))
        })
    }
}

/// How a part's surface looks. The defaults give a matte, opaque light-grey part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Material {
    /// Base (diffuse) colour.
    pub color: Color,
    /// An image multiplied with the colour, through the mesh's UVs; relative paths are
    /// relative to the scene file's folder.
    pub texture: Option<PathBuf>,
    /// Phong specular strength k_s, `0..=1`.
    pub specular: f32,
    /// Phong exponent N.
    pub shininess: f32,
    /// Mirror reflection k_r, `0..=1`.
    pub reflectivity: f32,
    /// Transmission k_t, `0..=1`.
    pub transparency: f32,
    /// Index of refraction of the part's inside.
    pub ior: f32,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            color: Color::grey(0.8),
            texture: None,
            specular: 0.0,
            shininess: 32.0,
            reflectivity: 0.0,
            transparency: 0.0,
            ior: 1.5,
        }
    }
}

impl Material {
    /// Whether every number is finite and within its range.
    pub fn is_valid(&self) -> bool {
        let unit = |v: f32| (0.0..=1.0).contains(&v);
        self.color.is_finite()
            && self.color.0.cmpge(Vec3::ZERO).all()
            && unit(self.specular)
            && self.shininess.is_finite()
            && self.shininess >= 0.0
            && unit(self.reflectivity)
            && unit(self.transparency)
            && self.ior.is_finite()
            && self.ior >= 1.0
    }
}

/// One placed part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    /// Stable identifier.
    pub id: PartId,
    /// Display name, numbered like the coursework's object list: "Cube 0", "Cone 3".
    pub name: String,
    /// The mesh it is made of.
    pub source: PartSource,
    /// Where it is.
    pub transform: Transform,
    /// How it looks.
    #[serde(default)]
    pub material: Material,
}

/// A point light.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Where it is.
    pub position: Vec3,
    /// Its colour.
    #[serde(default = "white")]
    pub color: Color,
    /// Its strength (multiplies the colour).
    #[serde(default = "one")]
    pub intensity: f32,
}

fn white() -> Color {
    Color::WHITE
}

fn one() -> f32 {
    1.0
}

impl Light {
    /// A white light of intensity 1 at `position`.
    pub fn white(position: Vec3) -> Self {
        Self {
            position,
            color: Color::WHITE,
            intensity: 1.0,
        }
    }

    /// Colour times intensity.
    pub fn radiance(&self) -> Color {
        self.color * self.intensity
    }
}

/// The scene document: everything a scene file holds except the connection graph's
/// derived data.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The scene's name (shown in the window title).
    pub name: String,
    /// Placed parts, in the order they were placed.
    pub parts: Vec<Part>,
    /// Point lights.
    pub lights: Vec<Light>,
    /// Ambient intensity k_a·I_a, `0..=1`.
    pub ambient: f32,
    /// The view.
    pub camera: Camera,
    /// The next part id to hand out.
    pub next_id: PartId,
}

impl Default for Scene {
    /// An empty scene: the default camera, one white light above and in front, ambient 0.2.
    fn default() -> Self {
        Self {
            name: "Untitled".into(),
            parts: Vec::new(),
            lights: vec![Light::white(Vec3::new(5.0, 10.0, 7.0))],
            ambient: 0.2,
            camera: Camera::default(),
            next_id: 0,
        }
    }
}

impl Scene {
    /// The part with id `id`.
    pub fn part(&self, id: PartId) -> Option<&Part> {
        self.parts.iter().find(|p| p.id == id)
    }

    /// The part with id `id`, mutably.
    pub fn part_mut(&mut self, id: PartId) -> Option<&mut Part> {
        self.parts.iter_mut().find(|p| p.id == id)
    }
}
