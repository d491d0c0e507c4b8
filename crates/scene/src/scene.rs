//! The scene: parts (each a part source, a transform and a material), lights, ambient
//! light, camera and the connection graph's edges, as plain data.

use konstrukt_ldraw::{ColorCode, Document, Placement};
use konstrukt_math::glam::Vec3;
use konstrukt_math::{Camera, Color, Transform};
use konstrukt_mesh::StandardPart;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::path::PathBuf;
use std::sync::Arc;

/// A part's stable identifier: never reused within a scene, kept across save and load.
pub type PartId = u32;

/// Where a part's mesh comes from. In a scene file: `{"standard": "cube"}`,
/// `{"file": "parts/wheel.obj"}` or `{"ldraw": {"name": "3001.dat", "color": 4}}`.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PartSource {
    /// One of the kit's standard parts, by its lower-case name.
    Standard(#[serde(with = "standard_name")] StandardPart),
    /// A part file of any format konstrukt reads, picked by its extension (see
    /// [`crate::PartFormat`]); relative paths are relative to the scene file's folder.
    File(PathBuf),
    /// A part of the LDraw library (or one embedded in the model it came from), by
    /// its LDraw name, drawn in an LDraw colour code.
    Ldraw(LdrawPart),
}

/// An LDraw part as a scene holds it: the name a model places it by and its colour.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LdrawPart {
    /// The name it is placed by (`3001.dat`, `s/3001s01.dat`), case as written.
    pub name: String,
    /// Its LDraw colour code (`4` red; `0x2RRGGBB` a direct colour).
    pub color: u32,
}

impl PartSource {
    /// An LDraw part by name and colour code.
    pub fn ldraw(name: impl Into<String>, color: u32) -> Self {
        Self::Ldraw(LdrawPart {
            name: name.into(),
            color,
        })
    }

    /// The name a part of this source is shown under, before its number: `Cube`, or the
    /// part file's stem.
    pub fn display_name(&self) -> String {
        match self {
            Self::Standard(p) => p.display_name().to_string(),
            Self::File(path) => path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "Part".into()),
            Self::Ldraw(p) => {
                let base = p.name.rsplit(['/', '\\']).next().unwrap_or(&p.name);
                let stem = match base.rfind('.') {
                    Some(i) if i > 0 => &base[..i],
                    _ => base,
                };
                stem.to_string()
            }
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
    /// What is wrong with the material, if anything: the first number that is not
    /// finite or not within its range.
    pub fn problem(&self) -> Option<String> {
        let unit = |name: &str, v: f32| {
            (!(0.0..=1.0).contains(&v)).then(|| format!("{name} {v} is not within 0..=1"))
        };
        if !self.color.is_finite() || self.color.0.cmplt(Vec3::ZERO).any() {
            return Some(format!(
                "colour {:?} is not three finite numbers >= 0",
                self.color.0.to_array()
            ));
        }
        unit("specular", self.specular)
            .or_else(|| {
                (!(self.shininess.is_finite() && self.shininess >= 0.0))
                    .then(|| format!("shininess {} is not a finite number >= 0", self.shininess))
            })
            .or_else(|| unit("reflectivity", self.reflectivity))
            .or_else(|| unit("transparency", self.transparency))
            .or_else(|| {
                (!(self.ior.is_finite() && self.ior >= 1.0))
                    .then(|| format!("ior {} is not a finite number >= 1", self.ior))
            })
    }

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
    /// Display name: the source's name and the part's id, "Cube 0", "Cone 3".
    pub name: String,
    /// The mesh it is made of.
    pub source: PartSource,
    /// Where it is.
    pub transform: Transform,
    /// How it looks.
    #[serde(default)]
    pub material: Material,
    /// The group (an LDraw submodel instance, index into [`Scene::groups`]) it
    /// belongs to; `None` for a part of the model itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<u32>,
    /// The building step it is placed in, counted from 0 within its group.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub step: u32,
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// A group of parts: one placed copy of an LDraw submodel. A submodel placed twice is
/// two groups of the same `name`; groups nest through `parent`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Group {
    /// The submodel's name (`wheel assembly.ldr`).
    pub name: String,
    /// The group it is placed in, `None` at the top.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<u32>,
    /// The building step of its parent (group or model) it is placed in, from 0: when
    /// the finished sub-assembly is added.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub step: u32,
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

    /// What is wrong with the light, if anything.
    pub fn problem(&self) -> Option<String> {
        if !self.position.is_finite() {
            Some(format!(
                "position {:?} is not finite",
                self.position.to_array()
            ))
        } else if !self.color.is_finite() || self.color.0.cmplt(Vec3::ZERO).any() {
            Some(format!(
                "colour {:?} is not three finite numbers >= 0",
                self.color.0.to_array()
            ))
        } else if !(self.intensity.is_finite() && self.intensity >= 0.0) {
            Some(format!(
                "intensity {} is not a finite number >= 0",
                self.intensity
            ))
        } else {
            None
        }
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
    /// What both views show where no part is (and what rays that leave the scene
    /// see).
    pub background: Color,
    /// The view.
    pub camera: Camera,
    /// The next part id to hand out.
    pub next_id: PartId,
    /// The connection graph's edges: which face of which part each part was attached
    /// to, in the order they were made.
    pub connections: Vec<Connection>,
    /// Groups of parts (LDraw submodel instances) for the parts list, parents before
    /// their children.
    pub groups: Vec<Group>,
    /// The LDraw file the scene was opened from, kept so that saving it as LDraw
    /// writes back its submodels, steps and meta lines; `None` for other scenes.
    pub ldraw: Option<LdrawOrigin>,
}

/// One edge of the connection graph: the child part was attached with its face
/// `child_face` flush against face `parent_face` of the parent part. Face numbers index
/// [`crate::attach_faces`] of each part's mesh; for a [`ConnectionKind::Connector`]
/// edge they index the two LDraw parts' connectors instead (a stud in its socket).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Connection {
    /// The part that was there first.
    pub parent: PartId,
    /// Its attach face (or connector).
    pub parent_face: u32,
    /// The part attached to it.
    pub child: PartId,
    /// The child's attach face (or connector).
    pub child_face: u32,
    /// What the two numbers index. Absent in a scene file for faces, so files written
    /// before connectors existed read unchanged and face edges are written as before.
    #[serde(default, skip_serializing_if = "ConnectionKind::is_face")]
    pub kind: ConnectionKind,
}

/// What a [`Connection`]'s (or an [`crate::Attachment`]'s) two numbers index.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConnectionKind {
    /// Attach faces, flush against each other.
    #[default]
    Face,
    /// Connectors of two LDraw parts (`konstrukt_ldraw::Library::connectors`), a male
    /// in a female, at one place with their axes the same way.
    Connector,
}

impl ConnectionKind {
    /// Whether it is [`ConnectionKind::Face`] (serde's test for leaving it out).
    pub fn is_face(&self) -> bool {
        *self == ConnectionKind::Face
    }
}

impl Connection {
    /// Whether the edge touches `id`.
    pub fn involves(&self, id: PartId) -> bool {
        self.parent == id || self.child == id
    }

    /// The face of `id` this edge uses, if `id` is one of its ends.
    pub fn face_of(&self, id: PartId) -> Option<u32> {
        if self.parent == id {
            Some(self.parent_face)
        } else if self.child == id {
            Some(self.child_face)
        } else {
            None
        }
    }
}

impl Default for Scene {
    /// An empty scene: the default camera, one white light above and in front, ambient 0.2.
    fn default() -> Self {
        Self {
            name: "Untitled".into(),
            parts: Vec::new(),
            lights: vec![Light::white(Vec3::new(5.0, 10.0, 7.0))],
            ambient: 0.2,
            background: Scene::DEFAULT_BACKGROUND,
            camera: Camera::default(),
            next_id: 0,
            connections: Vec::new(),
            groups: Vec::new(),
            ldraw: None,
        }
    }
}

impl Scene {
    /// The background of new scenes and of scene files that name none: the editor's
    /// blue-grey.
    pub const DEFAULT_BACKGROUND: Color = Color::rgb(0.36, 0.40, 0.48);

    /// The part with id `id`.
    pub fn part(&self, id: PartId) -> Option<&Part> {
        self.parts.iter().find(|p| p.id == id)
    }

    /// The part with id `id`, mutably.
    pub fn part_mut(&mut self, id: PartId) -> Option<&mut Part> {
        self.parts.iter_mut().find(|p| p.id == id)
    }

    /// Where the part with id `id` is in [`Self::parts`].
    pub fn part_index(&self, id: PartId) -> Option<usize> {
        self.parts.iter().position(|p| p.id == id)
    }

    /// The display name a new part from `source` gets when it receives id `id`:
    /// "Cube 0", "Cylinder 3".
    pub fn part_name(source: &PartSource, id: PartId) -> String {
        format!("{} {id}", source.display_name())
    }

    /// Checks everything a scene file could get wrong that serde does not: unique ids
    /// below `next_id`, finite transforms with no zero scale, materials and lights in
    /// range, a usable camera, and connections between existing parts. The message
    /// says which item is wrong and how.
    pub fn problem(&self) -> Option<String> {
        let mut seen = std::collections::HashSet::new();
        for (i, part) in self.parts.iter().enumerate() {
            let what = format!("part {i} (id {}, `{}`)", part.id, part.name);
            if !seen.insert(part.id) {
                return Some(format!("{what}: id {} is used twice", part.id));
            }
            if part.id >= self.next_id {
                return Some(format!(
                    "{what}: id {} is not below next_id {}",
                    part.id, self.next_id
                ));
            }
            if let Some(p) = transform_problem(&part.transform) {
                return Some(format!("{what}: transform: {p}"));
            }
            if let Some(p) = part.material.problem() {
                return Some(format!("{what}: material: {p}"));
            }
            if let Some(g) = part.group
                && g as usize >= self.groups.len()
            {
                return Some(format!("{what}: group {g} does not exist"));
            }
        }
        for (i, group) in self.groups.iter().enumerate() {
            if let Some(parent) = group.parent
                && parent as usize >= i
            {
                return Some(format!(
                    "group {i} (`{}`): its parent {parent} does not come before it",
                    group.name
                ));
            }
        }
        for (i, light) in self.lights.iter().enumerate() {
            if let Some(p) = light.problem() {
                return Some(format!("light {i}: {p}"));
            }
        }
        if !(self.ambient.is_finite() && (0.0..=1.0).contains(&self.ambient)) {
            return Some(format!("ambient {} is not within 0..=1", self.ambient));
        }
        if !self.background.is_finite() || self.background.0.cmplt(Vec3::ZERO).any() {
            return Some(format!(
                "background {:?} is not three finite numbers >= 0",
                self.background.0.to_array()
            ));
        }
        if !self.camera.is_valid() {
            return Some("camera: non-finite numbers, or near/far planes out of order".into());
        }
        for (i, c) in self.connections.iter().enumerate() {
            for end in [c.parent, c.child] {
                if !seen.contains(&end) {
                    return Some(format!("connection {i}: there is no part with id {end}"));
                }
            }
            if c.parent == c.child {
                return Some(format!(
                    "connection {i}: part {} is connected to itself",
                    c.parent
                ));
            }
        }
        None
    }
}

/// What is wrong with a part's transform, if anything.
pub fn transform_problem(t: &Transform) -> Option<String> {
    if !t.translation.is_finite() {
        Some(format!(
            "translation {:?} is not finite",
            t.translation.to_array()
        ))
    } else if !t.rotation.is_finite() || (t.rotation.length() - 1.0).abs() >= 1e-3 {
        Some(format!(
            "rotation {:?} is not a unit quaternion",
            t.rotation.to_array()
        ))
    } else if !t.scale.is_finite() || t.scale.cmpeq(Vec3::ZERO).any() {
        Some(format!(
            "scale {:?} is not finite or has a zero",
            t.scale.to_array()
        ))
    } else {
        None
    }
}

/// The LDraw file a scene was opened from: its document and where each part came from.
/// Cheap to clone (shared); two origins are equal when they are the same load.
#[derive(Clone, Debug)]
pub struct LdrawOrigin(pub(crate) Arc<OriginData>);

#[derive(Debug)]
pub(crate) struct OriginData {
    pub(crate) file: PathBuf,
    pub(crate) document: Document,
    pub(crate) links: HashMap<PartId, Link>,
    /// Parts that are copies of a line written once (later instances of a submodel,
    /// parts of a submodel in a file beside the model): saving leaves them to it.
    pub(crate) copies: HashSet<PartId>,
    /// For each group whose submodel reference is a line of the document (the first
    /// instance of each submodel): that line and the step it was in, so a group moved
    /// to another step moves its line.
    pub(crate) group_links: HashMap<u32, LineStep>,
}

/// A line of the document and the step it was loaded in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct LineStep {
    pub(crate) section: usize,
    pub(crate) line: usize,
    pub(crate) step: u32,
}

/// Where a scene part's type-1 line is, and what it was when loaded.
#[derive(Clone, Debug)]
pub(crate) struct Link {
    pub(crate) section: usize,
    pub(crate) line: usize,
    /// The frame of the submodel instance the line is in (LDraw, LDU).
    pub(crate) frame: Placement,
    /// The colour 16 stands for in that instance.
    pub(crate) frame_color: ColorCode,
    /// The part as it was made from the line: an unchanged part keeps its line.
    pub(crate) transform: Transform,
    pub(crate) source: PartSource,
    /// The step the line is in: a part moved to another step moves its line there.
    pub(crate) step: u32,
}

impl PartialEq for LdrawOrigin {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl LdrawOrigin {
    /// The file the model was read from.
    pub fn file(&self) -> &Path {
        &self.0.file
    }

    /// Whether the document has more than one section (is written as an MPD file).
    pub fn is_mpd(&self) -> bool {
        self.0.document.mpd || self.0.document.sections.len() > 1
    }
}
