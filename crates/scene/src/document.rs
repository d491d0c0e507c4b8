//! The editor's model: a scene with its edit history, every edit undoable.
//!
//! Every edit is validated and turned into a [`Change`] that records both the state
//! before and the state after (including connections dropped along the way), so undo and
//! redo are plain data moves: they need no meshes and cannot fail, and undoing every
//! edit gives the original scene back exactly.

use crate::assets::Assets;
use crate::collide::contact_tolerance;
use crate::file::{absolute, normalize};
use crate::loader::PartFileError;
use crate::scene::{
    Connection, ConnectionKind, Light, Material, Part, PartId, PartSource, Scene, transform_problem,
};
use crate::snap::{Attachment, NewPart, Phantom, faces_touch};
use konstrukt_math::glam::Vec3;
use konstrukt_math::{Camera, Transform};

/// One change to a scene, as the editor asks for it.
#[derive(Clone, Debug, PartialEq)]
pub enum Edit {
    /// Add a part. Into an empty scene it goes with no attachments (and, by
    /// [`Edit::place`], at the origin); otherwise it must attach to placed parts.
    Place {
        /// Its mesh.
        source: PartSource,
        /// Where it goes.
        transform: Transform,
        /// How it looks.
        material: Material,
        /// The faces it attaches with (from its phantom).
        attachments: Vec<Attachment>,
    },
    /// Remove a part and its connections; the parts attached to it stay where they are.
    Delete(PartId),
    /// Move, turn or scale a part; connections whose faces no longer touch are dropped.
    SetTransform(PartId, Transform),
    /// Change a part's material.
    SetMaterial(PartId, Material),
    /// Give an LDraw part an LDraw colour: its colour code and the material that code
    /// stands for (colour, transparency, the shine of chrome and metal); its texture
    /// stays.
    SetLdrawColor(PartId, u32),
    /// Add a point light.
    AddLight(Light),
    /// Remove the light at an index.
    RemoveLight(usize),
    /// Replace the light at an index.
    SetLight(usize, Light),
    /// Set the ambient intensity.
    SetAmbient(f32),
    /// Set the background colour.
    SetBackground(konstrukt_math::Color),
    /// Move parts to a building step (of the group, or model, each is in).
    SetStep(Vec<PartId>, u32),
    /// Give many parts and groups their steps at once (automatic steps): `parts` as
    /// `(id, step)`, `groups` as `(group index, step in its parent)`.
    SetSteps {
        /// Parts and their new steps.
        parts: Vec<(PartId, u32)>,
        /// Groups and the steps of their parents they are added in.
        groups: Vec<(u32, u32)>,
    },
    /// Insert an empty step at `at` in `group` (`None`: the model itself): what was in
    /// step `at` and after moves one step later.
    InsertStep {
        /// The group whose steps change.
        group: Option<u32>,
        /// Where the empty step goes.
        at: u32,
    },
    /// Remove step `at` of `group`: its parts join the step before (step 0's join the
    /// next), later steps move one earlier.
    RemoveStep {
        /// The group whose steps change.
        group: Option<u32>,
        /// The step that goes.
        at: u32,
    },
}

impl Edit {
    /// Placing `new` through `phantom`, or at the origin when there is none (the first
    /// part of a scene).
    pub fn place(new: &NewPart, phantom: Option<&Phantom>, material: Material) -> Self {
        match phantom {
            Some(p) => Self::Place {
                source: new.source.clone(),
                transform: p.transform,
                material,
                attachments: p.attachments.clone(),
            },
            None => Self::Place {
                source: new.source.clone(),
                transform: new.transform_at(Vec3::ZERO),
                material,
                attachments: Vec::new(),
            },
        }
    }
}

/// Why an edit was refused. The scene is unchanged.
#[derive(Debug, thiserror::Error)]
pub enum EditError {
    /// No part has this id.
    #[error("there is no part with id {0}")]
    NoPart(PartId),
    /// No light has this index.
    #[error("there is no light {index} (the scene has {count})")]
    NoLight {
        /// The index asked for.
        index: usize,
        /// How many lights there are.
        count: usize,
    },
    /// A number is out of range or not finite.
    #[error("{0}")]
    Invalid(String),
    /// A part placed into a non-empty scene must attach to something.
    #[error("a part can only be placed by attaching it to a placed part (use a phantom)")]
    NotAttached,
    /// The first part of a scene attaches to nothing.
    #[error("the first part of a scene attaches to nothing; place it with no phantom")]
    FirstAttached,
    /// An attachment names a face that does not exist.
    #[error("attachment to part {part}: it has no attach face {face} (it has {count})")]
    NoFace {
        /// The part.
        part: PartId,
        /// The face asked for.
        face: u32,
        /// How many faces it has.
        count: usize,
    },
    /// A part file could not be loaded.
    #[error("{0}")]
    PartFile(#[from] PartFileError),
}

/// What an applied edit did: enough to do it again and to undo it.
#[derive(Clone, Debug, PartialEq)]
enum Change {
    Place {
        part: Part,
        connections: Vec<Connection>,
        next_id_before: PartId,
    },
    Delete {
        index: usize,
        part: Part,
        /// Removed connections with their former positions, ascending.
        removed: Vec<(usize, Connection)>,
    },
    SetTransform {
        id: PartId,
        before: Transform,
        after: Transform,
        removed: Vec<(usize, Connection)>,
    },
    SetMaterial {
        id: PartId,
        before: Material,
        after: Material,
        /// An LDraw part's source before and after: a new colour is a new colour code.
        source: Option<(PartSource, PartSource)>,
    },
    AddLight(Light),
    RemoveLight {
        index: usize,
        light: Light,
    },
    SetLight {
        index: usize,
        before: Light,
        after: Light,
    },
    SetAmbient {
        before: f32,
        after: f32,
    },
    SetBackground {
        before: konstrukt_math::Color,
        after: konstrukt_math::Color,
    },
    /// Parts as `(id, before, after)` and groups as `(index, before, after)`.
    Steps {
        parts: Vec<(PartId, u32, u32)>,
        groups: Vec<(u32, u32, u32)>,
    },
}

fn set_steps(
    scene: &mut Scene,
    parts: &[(PartId, u32, u32)],
    groups: &[(u32, u32, u32)],
    after: bool,
) {
    for &(id, b, a) in parts {
        if let Some(p) = scene.part_mut(id) {
            p.step = if after { a } else { b };
        }
    }
    for &(g, b, a) in groups {
        if let Some(group) = scene.groups.get_mut(g as usize) {
            group.step = if after { a } else { b };
        }
    }
}

fn remove_connections(scene: &mut Scene, removed: &[(usize, Connection)]) {
    for &(i, _) in removed.iter().rev() {
        scene.connections.remove(i);
    }
}

fn restore_connections(scene: &mut Scene, removed: &[(usize, Connection)]) {
    for &(i, c) in removed {
        scene.connections.insert(i.min(scene.connections.len()), c);
    }
}

fn set_transform(scene: &mut Scene, id: PartId, t: Transform) {
    if let Some(p) = scene.part_mut(id) {
        p.transform = t;
    }
}

fn set_material(scene: &mut Scene, id: PartId, m: &Material, source: Option<&PartSource>) {
    if let Some(p) = scene.part_mut(id) {
        p.material = m.clone();
        if let Some(s) = source {
            p.source = s.clone();
        }
    }
}

impl Change {
    fn redo(&self, scene: &mut Scene) {
        match self {
            Self::Place {
                part, connections, ..
            } => {
                scene.next_id = scene.next_id.max(part.id + 1);
                scene.parts.push(part.clone());
                scene.connections.extend_from_slice(connections);
            }
            Self::Delete { index, removed, .. } => {
                scene.parts.remove(*index);
                remove_connections(scene, removed);
            }
            Self::SetTransform {
                id, after, removed, ..
            } => {
                set_transform(scene, *id, *after);
                remove_connections(scene, removed);
            }
            Self::SetMaterial {
                id, after, source, ..
            } => set_material(scene, *id, after, source.as_ref().map(|s| &s.1)),
            Self::AddLight(l) => scene.lights.push(l.clone()),
            Self::RemoveLight { index, .. } => {
                scene.lights.remove(*index);
            }
            Self::SetLight { index, after, .. } => scene.lights[*index] = after.clone(),
            Self::SetAmbient { after, .. } => scene.ambient = *after,
            Self::SetBackground { after, .. } => scene.background = *after,
            Self::Steps { parts, groups } => set_steps(scene, parts, groups, true),
        }
    }

    fn undo(&self, scene: &mut Scene) {
        match self {
            Self::Place {
                connections,
                next_id_before,
                ..
            } => {
                scene.parts.pop();
                let keep = scene.connections.len() - connections.len();
                scene.connections.truncate(keep);
                scene.next_id = *next_id_before;
            }
            Self::Delete {
                index,
                part,
                removed,
            } => {
                scene.parts.insert(*index, part.clone());
                restore_connections(scene, removed);
            }
            Self::SetTransform {
                id,
                before,
                removed,
                ..
            } => {
                set_transform(scene, *id, *before);
                restore_connections(scene, removed);
            }
            Self::SetMaterial {
                id, before, source, ..
            } => set_material(scene, *id, before, source.as_ref().map(|s| &s.0)),
            Self::AddLight(_) => {
                scene.lights.pop();
            }
            Self::RemoveLight { index, light } => scene.lights.insert(*index, light.clone()),
            Self::SetLight { index, before, .. } => scene.lights[*index] = before.clone(),
            Self::SetAmbient { before, .. } => scene.ambient = *before,
            Self::SetBackground { before, .. } => scene.background = *before,
            Self::Steps { parts, groups } => set_steps(scene, parts, groups, false),
        }
    }
}

impl Scene {
    /// The number of building steps of `group` (`None`: the model itself): one past
    /// the last step any of its parts or sub-groups is in, at least 1.
    pub fn step_count(&self, group: Option<u32>) -> u32 {
        let parts = self
            .parts
            .iter()
            .filter(|p| p.group == group)
            .map(|p| p.step);
        let groups = self
            .groups
            .iter()
            .filter(|g| g.parent == group)
            .map(|g| g.step);
        parts.chain(groups).max().map_or(1, |s| s + 1)
    }

    /// The change that maps every step of `group`'s parts and sub-groups through `f`.
    fn restep(&self, group: Option<u32>, f: impl Fn(u32) -> u32) -> Change {
        let parts = self
            .parts
            .iter()
            .filter(|p| p.group == group)
            .filter(|p| f(p.step) != p.step)
            .map(|p| (p.id, p.step, f(p.step)))
            .collect();
        let groups = self
            .groups
            .iter()
            .enumerate()
            .filter(|(_, g)| g.parent == group && f(g.step) != g.step)
            .map(|(i, g)| (i as u32, g.step, f(g.step)))
            .collect();
        Change::Steps { parts, groups }
    }
}

/// A scene with its edit history: the editor's model. All changes except camera moves
/// go through [`Document::apply`], so [`Document::undo`] and [`Document::redo`] can
/// step through them.
#[derive(Clone, Debug, Default)]
pub struct Document {
    scene: Scene,
    done: Vec<Change>,
    undone: Vec<Change>,
    /// The step a placed part goes into; `None`: the model's last.
    place_step: Option<u32>,
}

impl Document {
    /// A document with no history.
    pub fn new(scene: Scene) -> Self {
        Self {
            scene,
            done: Vec::new(),
            undone: Vec::new(),
            place_step: None,
        }
    }

    /// Sets the building step of the model that [`Edit::Place`] puts parts into (the
    /// editor's current step); `None` puts them into the model's last step.
    pub fn set_place_step(&mut self, step: Option<u32>) {
        self.place_step = step;
    }

    /// The number of building steps of `group` (`None`: the model itself): one past
    /// the last step any of its parts or sub-groups is in, at least 1.
    pub fn step_count(&self, group: Option<u32>) -> u32 {
        self.scene.step_count(group)
    }

    /// The scene as it is now.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The scene, giving up the history.
    pub fn into_scene(self) -> Scene {
        self.scene
    }

    /// The camera, to move freely: views are not edits, so this is not recorded.
    pub fn camera_mut(&mut self) -> &mut Camera {
        &mut self.scene.camera
    }

    /// Whether there is an edit to undo.
    pub fn can_undo(&self) -> bool {
        !self.done.is_empty()
    }

    /// Whether there is an undone edit to redo.
    pub fn can_redo(&self) -> bool {
        !self.undone.is_empty()
    }

    /// Validates `edit`, applies it and records it; a new edit forgets what was undone.
    /// Returns the id of the part a [`Edit::Place`] added. Needs `assets` to check a new
    /// part's mesh and faces and to re-check the connections of a moved part.
    pub fn apply(&mut self, edit: Edit, assets: &mut Assets) -> Result<Option<PartId>, EditError> {
        let change = self.prepare(edit, assets)?;
        let placed = match &change {
            Change::Place { part, .. } => Some(part.id),
            _ => None,
        };
        change.redo(&mut self.scene);
        self.done.push(change);
        self.undone.clear();
        Ok(placed)
    }

    /// Places `new` through `phantom` (or at the origin into an empty scene).
    pub fn place(
        &mut self,
        assets: &mut Assets,
        new: &NewPart,
        phantom: Option<&Phantom>,
        material: Material,
    ) -> Result<PartId, EditError> {
        let id = self.apply(Edit::place(new, phantom, material), assets)?;
        id.ok_or(EditError::NotAttached)
    }

    /// Undoes the last edit; `false` when there is none.
    pub fn undo(&mut self) -> bool {
        match self.done.pop() {
            Some(c) => {
                c.undo(&mut self.scene);
                self.undone.push(c);
                true
            }
            None => false,
        }
    }

    /// Redoes the last undone edit; `false` when there is none.
    pub fn redo(&mut self) -> bool {
        match self.undone.pop() {
            Some(c) => {
                c.redo(&mut self.scene);
                self.done.push(c);
                true
            }
            None => false,
        }
    }

    fn prepare(&self, edit: Edit, assets: &mut Assets) -> Result<Change, EditError> {
        let scene = &self.scene;
        let part = |id: PartId| scene.part(id).ok_or(EditError::NoPart(id));
        let light = |index: usize| {
            scene.lights.get(index).ok_or(EditError::NoLight {
                index,
                count: scene.lights.len(),
            })
        };
        let check_transform = |t: &Transform| match transform_problem(t) {
            Some(p) => Err(EditError::Invalid(format!("transform: {p}"))),
            None => Ok(()),
        };
        let check_material = |m: &Material| match m.problem() {
            Some(p) => Err(EditError::Invalid(format!("material: {p}"))),
            None => Ok(()),
        };
        let check_light = |l: &Light| match l.problem() {
            Some(p) => Err(EditError::Invalid(format!("light: {p}"))),
            None => Ok(()),
        };
        Ok(match edit {
            Edit::Place {
                source,
                transform,
                material,
                attachments,
            } => {
                check_transform(&transform)?;
                check_material(&material)?;
                let source = match source {
                    PartSource::File(p) => PartSource::File(settled(&p, assets)),
                    standard => standard,
                };
                let material = settle_texture(material, assets);
                let faces = assets.shape(&source)?.faces.len();
                let plugs = assets.connectors(&source).map_or(0, |c| c.connectors.len());
                if scene.parts.is_empty() && !attachments.is_empty() {
                    return Err(EditError::FirstAttached);
                }
                if !scene.parts.is_empty() && attachments.is_empty() {
                    return Err(EditError::NotAttached);
                }
                let id = scene.next_id;
                let mut connections = Vec::with_capacity(attachments.len());
                for a in &attachments {
                    let parent = part(a.parent)?;
                    let (count, mine, what) = match a.kind {
                        ConnectionKind::Face => (
                            assets.shape(&parent.source)?.faces.len(),
                            faces,
                            "attach face",
                        ),
                        ConnectionKind::Connector => (
                            assets
                                .connectors(&parent.source)
                                .map_or(0, |c| c.connectors.len()),
                            plugs,
                            "connector",
                        ),
                    };
                    if a.parent_face as usize >= count {
                        return Err(match a.kind {
                            ConnectionKind::Face => EditError::NoFace {
                                part: a.parent,
                                face: a.parent_face,
                                count,
                            },
                            ConnectionKind::Connector => EditError::Invalid(format!(
                                "part {} has no connector {} (it has {count})",
                                a.parent, a.parent_face
                            )),
                        });
                    }
                    if a.child_face as usize >= mine {
                        return Err(EditError::Invalid(format!(
                            "the new part has no {what} {} (it has {mine})",
                            a.child_face
                        )));
                    }
                    connections.push(Connection {
                        parent: a.parent,
                        parent_face: a.parent_face,
                        child: id,
                        child_face: a.child_face,
                        kind: a.kind,
                    });
                }
                Change::Place {
                    part: Part {
                        id,
                        name: Scene::part_name(&source, id),
                        source,
                        transform,
                        material,
                        group: None,
                        // The current step, else the model's last.
                        step: self
                            .place_step
                            .unwrap_or_else(|| scene.step_count(None) - 1),
                    },
                    connections,
                    next_id_before: scene.next_id,
                }
            }
            Edit::Delete(id) => {
                let index = scene.part_index(id).ok_or(EditError::NoPart(id))?;
                let removed = scene
                    .connections
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|(_, c)| c.involves(id))
                    .collect();
                Change::Delete {
                    index,
                    part: scene.parts[index].clone(),
                    removed,
                }
            }
            Edit::SetTransform(id, after) => {
                check_transform(&after)?;
                let before = part(id)?.transform;
                let removed = self.broken_connections(id, &after, assets)?;
                Change::SetTransform {
                    id,
                    before,
                    after,
                    removed,
                }
            }
            Edit::SetMaterial(id, after) => {
                check_material(&after)?;
                let after = settle_texture(after, assets);
                let p = part(id)?;
                // An LDraw part given a colour of its own is drawn in that colour as
                // an LDraw direct colour, which a saved model keeps.
                let source = match &p.source {
                    PartSource::Ldraw(l) if after.color != p.material.color => {
                        let mut new = l.clone();
                        new.color = crate::ldraw::direct_color_code(after.color);
                        Some((p.source.clone(), PartSource::Ldraw(new)))
                    }
                    _ => None,
                };
                Change::SetMaterial {
                    id,
                    before: p.material.clone(),
                    after,
                    source,
                }
            }
            Edit::SetLdrawColor(id, code) => {
                let p = part(id)?;
                let PartSource::Ldraw(l) = &p.source else {
                    return Err(EditError::Invalid(format!(
                        "part {id} is not an LDraw part: it has no LDraw colour"
                    )));
                };
                let mut new = l.clone();
                new.color = code;
                let after = Material {
                    texture: p.material.texture.clone(),
                    ..assets.ldraw_material(code)
                };
                Change::SetMaterial {
                    id,
                    before: p.material.clone(),
                    after,
                    source: Some((p.source.clone(), PartSource::Ldraw(new))),
                }
            }
            Edit::AddLight(l) => {
                check_light(&l)?;
                Change::AddLight(l)
            }
            Edit::RemoveLight(index) => Change::RemoveLight {
                index,
                light: light(index)?.clone(),
            },
            Edit::SetLight(index, after) => {
                check_light(&after)?;
                Change::SetLight {
                    index,
                    before: light(index)?.clone(),
                    after,
                }
            }
            Edit::SetAmbient(after) => {
                if !(after.is_finite() && (0.0..=1.0).contains(&after)) {
                    return Err(EditError::Invalid(format!(
                        "ambient {after} is not within 0..=1"
                    )));
                }
                Change::SetAmbient {
                    before: scene.ambient,
                    after,
                }
            }
            Edit::SetBackground(after) => {
                if !after.is_finite() || after.0.cmplt(Vec3::ZERO).any() {
                    return Err(EditError::Invalid(format!(
                        "background {:?} is not three finite numbers >= 0",
                        after.0.to_array()
                    )));
                }
                Change::SetBackground {
                    before: scene.background,
                    after,
                }
            }
            Edit::SetStep(ids, step) => {
                let mut parts = Vec::with_capacity(ids.len());
                for id in ids {
                    parts.push((id, part(id)?.step, step));
                }
                Change::Steps {
                    parts,
                    groups: Vec::new(),
                }
            }
            Edit::SetSteps {
                parts: p,
                groups: g,
            } => {
                let mut parts = Vec::with_capacity(p.len());
                for (id, step) in p {
                    parts.push((id, part(id)?.step, step));
                }
                let mut groups = Vec::with_capacity(g.len());
                for (index, step) in g {
                    let group = scene
                        .groups
                        .get(index as usize)
                        .ok_or_else(|| EditError::Invalid(format!("there is no group {index}")))?;
                    groups.push((index, group.step, step));
                }
                Change::Steps { parts, groups }
            }
            Edit::InsertStep { group, at } => {
                scene.restep(group, |s| if s >= at { s + 1 } else { s })
            }
            Edit::RemoveStep { group, at } => scene.restep(group, |s| match s.cmp(&at) {
                std::cmp::Ordering::Greater => s - 1,
                std::cmp::Ordering::Equal => s.saturating_sub(1),
                std::cmp::Ordering::Less => s,
            }),
        })
    }

    /// The connections of `id` whose faces no longer touch once it has transform `t`.
    fn broken_connections(
        &self,
        id: PartId,
        t: &Transform,
        assets: &mut Assets,
    ) -> Result<Vec<(usize, Connection)>, EditError> {
        let scene = &self.scene;
        let mut out = Vec::new();
        for (i, c) in scene.connections.iter().enumerate() {
            if !c.involves(id) {
                continue;
            }
            let other_id = if c.parent == id { c.child } else { c.parent };
            let (Some(me), Some(other)) = (scene.part(id), scene.part(other_id)) else {
                out.push((i, *c));
                continue;
            };
            if c.kind == ConnectionKind::Connector {
                // The stud stays in its socket only if the two connectors still meet.
                let mine = assets.connectors(&me.source);
                let theirs = assets.connectors(&other.source);
                let held = match (c.face_of(id), c.face_of(other_id), mine, theirs) {
                    (Some(a), Some(b), Some(mine), Some(theirs)) => {
                        match (
                            mine.connectors.get(a as usize),
                            theirs.connectors.get(b as usize),
                        ) {
                            (Some(a), Some(b)) => crate::studs::engaged(a, t, b, &other.transform),
                            _ => false,
                        }
                    }
                    _ => false,
                };
                if !held {
                    out.push((i, *c));
                }
                continue;
            }
            let my_shape = assets.shape(&me.source)?;
            let other_shape = assets.shape(&other.source)?;
            let my_face = c.face_of(id).and_then(|f| my_shape.faces.get(f as usize));
            let other_face = c
                .face_of(other_id)
                .and_then(|f| other_shape.faces.get(f as usize));
            let touching = match (my_face, other_face) {
                (Some(a), Some(b)) => {
                    let a = a.transformed(t);
                    let b = b.transformed(&other.transform);
                    let tol = contact_tolerance(
                        my_shape.size(t.scale),
                        other_shape.size(other.transform.scale),
                    );
                    faces_touch(&a, &b, tol)
                }
                _ => false,
            };
            if !touching {
                out.push((i, *c));
            }
        }
        Ok(out)
    }
}

/// A file path as the scene keeps it in memory: absolute (against the assets' base
/// folder) and without `.` or `..`, which is also how a saved file loads back, so that
/// a scene round-trips through its file unchanged.
fn settled(path: &std::path::Path, assets: &Assets) -> std::path::PathBuf {
    normalize(&absolute(&assets.resolve(path)))
}

fn settle_texture(mut m: Material, assets: &Assets) -> Material {
    if let Some(t) = &m.texture {
        m.texture = Some(settled(t, assets));
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snap::Snapper;
    use konstrukt_math::Color;
    use konstrukt_math::glam::Quat;
    use konstrukt_mesh::StandardPart;
    use proptest::prelude::*;

    fn assets() -> Assets {
        Assets::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/parts"))
    }

    fn new(p: StandardPart) -> NewPart {
        NewPart::new(PartSource::Standard(p))
    }

    /// A tower: a cube at the origin and `n` cubes stacked on its top.
    fn tower(a: &mut Assets, n: usize) -> Document {
        let mut doc = Document::new(Scene::default());
        doc.place(a, &new(StandardPart::Cube), None, Material::default())
            .expect("first");
        for _ in 0..n {
            let ph = doc
                .scene()
                .phantoms(a, &new(StandardPart::Cube))
                .expect("ph");
            let top = ph
                .iter()
                .max_by(|x, y| {
                    x.transform
                        .translation
                        .y
                        .total_cmp(&y.transform.translation.y)
                })
                .expect("a phantom on top");
            doc.place(a, &new(StandardPart::Cube), Some(top), Material::default())
                .expect("place");
        }
        doc
    }

    #[test]
    fn first_part_goes_to_the_origin_and_later_ones_attach() {
        let mut a = assets();
        let doc = tower(&mut a, 3);
        let s = doc.scene();
        assert_eq!(s.parts.len(), 4);
        assert_eq!(s.parts[0].transform.translation, Vec3::ZERO);
        assert_eq!(s.parts[3].transform.translation, Vec3::new(0.0, 3.0, 0.0));
        assert_eq!(s.parts[2].name, "Cube 2");
        assert_eq!(s.connections.len(), 3);
        let mut doc2 = Document::new(Scene::default());
        let err = doc2
            .apply(
                Edit::Place {
                    source: PartSource::Standard(StandardPart::Cube),
                    transform: Transform::IDENTITY,
                    material: Material::default(),
                    attachments: vec![Attachment {
                        parent: 0,
                        parent_face: 0,
                        child_face: 0,
                        kind: ConnectionKind::Face,
                    }],
                },
                &mut a,
            )
            .expect_err("first part attaches to nothing");
        assert!(matches!(err, EditError::FirstAttached));
        let mut doc3 = tower(&mut a, 0);
        let err = doc3
            .place(&mut a, &new(StandardPart::Cube), None, Material::default())
            .expect_err("second part must attach");
        assert!(matches!(err, EditError::NotAttached));
    }

    #[test]
    fn deleting_a_middle_part_leaves_the_top_floating_until_undo() {
        let mut a = assets();
        let mut doc = tower(&mut a, 4);
        let floating =
            |doc: &Document, a: &mut Assets| Snapper::new(doc.scene(), a).expect("snap").floating();
        assert!(floating(&doc, &mut a).is_empty());
        doc.apply(Edit::Delete(2), &mut a).expect("delete");
        assert_eq!(floating(&doc, &mut a), vec![3, 4]);
        // The parts above stay where they were.
        assert_eq!(doc.scene().part(4).expect("4").transform.translation.y, 4.0);
        assert!(doc.undo());
        assert!(floating(&doc, &mut a).is_empty());
        assert!(doc.redo());
        assert_eq!(floating(&doc, &mut a), vec![3, 4]);
    }

    #[test]
    fn moving_a_part_drops_only_the_connections_that_no_longer_touch() {
        let mut a = assets();
        let mut doc = tower(&mut a, 2);
        // Sliding the middle cube by a quarter keeps both faces touching.
        let mut t = doc.scene().part(1).expect("1").transform;
        t.translation.x += 0.25;
        doc.apply(Edit::SetTransform(1, t), &mut a).expect("slide");
        assert_eq!(doc.scene().connections.len(), 2);
        // Lifting it breaks both.
        t.translation.y += 0.5;
        doc.apply(Edit::SetTransform(1, t), &mut a).expect("lift");
        assert!(doc.scene().connections.is_empty());
        let snap = Snapper::new(doc.scene(), &mut a).expect("snap");
        assert_eq!(snap.floating(), vec![1, 2]);
        assert_eq!(snap.overlaps(), vec![(1, 2)]);
        assert!(doc.undo());
        assert_eq!(doc.scene().connections.len(), 2);
    }

    #[test]
    fn the_background_is_an_undoable_edit() {
        let mut a = assets();
        let mut doc = tower(&mut a, 1);
        let red = konstrukt_math::Color::rgb(1.0, 0.0, 0.0);
        assert_eq!(doc.scene().background, Scene::DEFAULT_BACKGROUND);
        doc.apply(Edit::SetBackground(red), &mut a).expect("red");
        assert_eq!(doc.scene().background, red);
        assert!(doc.undo());
        assert_eq!(doc.scene().background, Scene::DEFAULT_BACKGROUND);
        assert!(doc.redo());
        assert_eq!(doc.scene().background, red);
    }

    #[test]
    fn bad_edits_are_refused_and_change_nothing() {
        let mut a = assets();
        let mut doc = tower(&mut a, 1);
        let before = doc.scene().clone();
        let mut t = Transform::IDENTITY;
        t.translation.x = f32::NAN;
        assert!(doc.apply(Edit::SetTransform(0, t), &mut a).is_err());
        assert!(
            doc.apply(Edit::SetTransform(9, Transform::IDENTITY), &mut a)
                .is_err()
        );
        let m = Material {
            transparency: 2.0,
            ..Material::default()
        };
        let err = doc.apply(Edit::SetMaterial(0, m), &mut a).expect_err("bad");
        assert!(err.to_string().contains("transparency"), "{err}");
        assert!(doc.apply(Edit::RemoveLight(5), &mut a).is_err());
        assert!(doc.apply(Edit::SetAmbient(f32::INFINITY), &mut a).is_err());
        assert!(
            doc.apply(
                Edit::SetBackground(konstrukt_math::Color::rgb(0.0, f32::NAN, 0.0)),
                &mut a
            )
            .is_err()
        );
        assert_eq!(doc.scene(), &before);
        assert!(doc.can_undo());
    }

    #[derive(Clone, Debug)]
    enum Op {
        Place(usize, usize, u8),
        Delete(usize),
        Move(usize, i8, i8, i8),
        Paint(usize, u8),
        AddLight(i8),
        RemoveLight(usize),
        EditLight(usize, u8),
        Ambient(u8),
        Undo,
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            3 => (0..5usize, 0..64usize, 0..4u8).prop_map(|(p, k, r)| Op::Place(p, k, r)),
            1 => (0..16usize).prop_map(Op::Delete),
            2 => (0..16usize, -2..3i8, -2..3i8, -2..3i8).prop_map(|(i, x, y, z)| Op::Move(i, x, y, z)),
            1 => (0..16usize, 0..255u8).prop_map(|(i, c)| Op::Paint(i, c)),
            1 => (-5..5i8).prop_map(Op::AddLight),
            1 => (0..3usize).prop_map(Op::RemoveLight),
            1 => (0..3usize, 0..255u8).prop_map(|(i, c)| Op::EditLight(i, c)),
            1 => (0..=10u8).prop_map(Op::Ambient),
            1 => Just(Op::Undo),
        ]
    }

    fn edit_for(op: &Op, doc: &Document, a: &mut Assets) -> Option<Edit> {
        let s = doc.scene();
        let id_at = |i: usize| s.parts.get(i % s.parts.len().max(1)).map(|p| p.id);
        Some(match *op {
            Op::Place(p, k, r) => {
                let mut n = new(StandardPart::ALL[p]);
                n.rotation = Quat::from_rotation_x(f32::from(r) * std::f32::consts::FRAC_PI_2);
                let ph = s.phantoms(a, &n).ok()?;
                if s.parts.is_empty() {
                    Edit::place(&n, None, Material::default())
                } else {
                    Edit::place(&n, Some(ph.get(k % ph.len().max(1))?), Material::default())
                }
            }
            Op::Delete(i) => Edit::Delete(id_at(i)?),
            Op::Move(i, x, y, z) => {
                let id = id_at(i)?;
                let mut t = s.part(id)?.transform;
                t.translation += Vec3::new(f32::from(x), f32::from(y), f32::from(z)) * 0.5;
                Edit::SetTransform(id, t)
            }
            Op::Paint(i, c) => {
                let id = id_at(i)?;
                Edit::SetMaterial(
                    id,
                    Material {
                        color: Color::from_rgb8([c, 255 - c, c / 2]),
                        reflectivity: f32::from(c) / 255.0,
                        ..Material::default()
                    },
                )
            }
            Op::AddLight(x) => Edit::AddLight(Light::white(Vec3::new(f32::from(x), 5.0, 1.0))),
            Op::RemoveLight(i) => Edit::RemoveLight(i),
            Op::EditLight(i, c) => Edit::SetLight(
                i,
                Light {
                    position: Vec3::splat(f32::from(c)),
                    color: Color::grey(f32::from(c) / 255.0),
                    intensity: 0.5,
                },
            ),
            Op::Ambient(v) => Edit::SetAmbient(f32::from(v) / 10.0),
            Op::Undo => return None,
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

        #[test]
        fn undo_all_restores_and_redo_all_replays(ops in proptest::collection::vec(op(), 1..24)) {
            let mut a = assets();
            let original = tower(&mut a, 2).into_scene();
            let mut doc = Document::new(original.clone());
            for op in &ops {
                if matches!(op, Op::Undo) {
                    doc.undo();
                    continue;
                }
                if let Some(edit) = edit_for(op, &doc, &mut a) {
                    // Refused edits (a light index out of range) change nothing.
                    let before = doc.scene().clone();
                    if doc.apply(edit, &mut a).is_err() {
                        prop_assert_eq!(doc.scene(), &before);
                    }
                }
            }
            // Drop whatever was undone along the way so the end state is the top.
            while doc.redo() {}
            let end = doc.scene().clone();
            let mut steps = 0;
            while doc.undo() {
                steps += 1;
            }
            prop_assert_eq!(doc.scene(), &original);
            for _ in 0..steps {
                prop_assert!(doc.redo());
            }
            prop_assert!(!doc.redo());
            prop_assert_eq!(doc.scene(), &end);
        }
    }
}
