//! LDraw models as scenes: a model opened from its file becomes parts, groups and
//! steps; a scene of LDraw parts is written back as LDraw text, keeping what the file
//! it came from said (submodels, steps, meta lines, embedded parts).
//!
//! A scene holds every part in world space (the editor moves, snaps and collides them
//! there). The model's structure is kept beside it in an [`LdrawOrigin`]: the parsed
//! document and, for each part that stands for a type-1 line, which line it is and the
//! frame of the submodel around it. Saving rewrites only the lines whose part changed,
//! drops the lines of deleted parts and appends new parts to the main model, so a
//! model that was only looked at is written back line for line.

use crate::assets::Assets;
use crate::scene::{
    Group, LdrawOrigin, LineStep, Link, OriginData, Part, PartId, PartSource, Scene,
};
use konstrukt_ldraw::{
    ColorCode, Command, Document, MAIN_COLOR, Model, Origin, Placement, Reference, Section,
};
use konstrukt_math::glam::{Mat3, Vec3};
use konstrukt_math::{Aabb, Camera, Transform};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The colour code `material`'s colour is written as when a part has no LDraw code:
/// a direct colour `0x2RRGGBB`.
pub fn direct_color_code(color: konstrukt_math::Color) -> ColorCode {
    let [r, g, b] = color.to_rgb8();
    0x0200_0000 | (r as u32) << 16 | (g as u32) << 8 | b as u32
}

/// What a model turned into a scene left out or could not find.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LdrawLoadReport {
    /// Files the model names that were not found (each drawn as a marker).
    pub missing: Vec<String>,
    /// One line each: skipped lines, unknown colours, parts left out.
    pub warnings: Vec<String>,
}

impl Scene {
    /// The scene of a loaded LDraw model: every placed part (submodels expanded) as a
    /// part of colour and placement as the model says, each submodel instance a
    /// [`Group`], the steps kept, a marker where a file is missing, and a camera and
    /// lights that frame the model. The model's part meshes are registered with
    /// `assets`, so embedded parts and parts beside the model draw as loaded.
    pub fn from_ldraw(model: &Model, assets: &mut Assets) -> (Scene, LdrawLoadReport) {
        for def in &model.parts {
            assets.register_ldraw(&def.name, def.mesh.clone());
        }
        let mut report = LdrawLoadReport {
            missing: model.stats.missing.clone(),
            warnings: model.warnings.iter().map(ToString::to_string).collect(),
        };
        let name = model.file.file_stem().map_or_else(
            || "LDraw model".into(),
            |s| s.to_string_lossy().into_owned(),
        );
        let mut scene = Scene {
            name,
            lights: Vec::new(),
            ..Scene::default()
        };
        let group_of = |instance: usize| instance.checked_sub(1).map(|g| g as u32);
        // Lines are rewritten through the first instance of each submodel that lives
        // in the document itself; later instances are copies of it.
        let mut first_instance: HashMap<usize, usize> = HashMap::new();
        for (i, inst) in model.instances.iter().enumerate() {
            first_instance.entry(inst.submodel).or_insert(i);
        }
        let line_index = |section: usize, number: usize| -> Option<usize> {
            model
                .document
                .sections
                .get(section)?
                .lines
                .iter()
                .position(|l| l.number == number && number > 0)
        };
        let mut group_links = HashMap::new();
        for (i, inst) in model.instances.iter().enumerate().skip(1) {
            let placing = inst.parent.zip(inst.item).and_then(|(parent, item)| {
                let sub = &model.submodels[model.instances[parent].submodel];
                Some((parent, sub, sub.items.get(item)?))
            });
            let step = placing.map_or(0, |(_, _, item)| item.step as u32);
            if let Some((parent, sub, item)) = placing
                && first_instance.get(&model.instances[parent].submodel) == Some(&parent)
                && let Origin::Section(section) = sub.origin
                && let Some(line) = line_index(section, item.line)
            {
                group_links.insert(
                    (i - 1) as u32,
                    LineStep {
                        section,
                        line,
                        step,
                    },
                );
            }
            scene.groups.push(Group {
                name: model.submodels[inst.submodel].name.clone(),
                parent: inst.parent.and_then(group_of),
                step,
            });
        }
        let mut links = HashMap::new();
        let mut copies = HashSet::new();
        let mut add = |scene: &mut Scene,
                       source: PartSource,
                       material: crate::Material,
                       world: &Placement,
                       instance: usize,
                       item: usize,
                       step: usize,
                       report: &mut LdrawLoadReport| {
            let affine = world.to_konstrukt();
            let m = Mat3::from(affine.matrix3);
            if !(m.determinant().abs() > 1e-12 && m.is_finite()) {
                report.warnings.push(format!(
                    "{}: `{}` has a singular matrix and is left out of the scene",
                    model.file.display(),
                    source.display_name()
                ));
                return;
            }
            let transform = Transform::from_linear(Vec3::from(affine.translation), m);
            let id = scene.next_id;
            scene.next_id += 1;
            let inst = &model.instances[instance];
            let sub = &model.submodels[inst.submodel];
            if first_instance.get(&inst.submodel) == Some(&instance)
                && let Origin::Section(section) = sub.origin
                && let Some(line) = line_index(section, sub.items[item].line)
            {
                links.insert(
                    id,
                    Link {
                        section,
                        line,
                        frame: inst.world,
                        frame_color: inst.color,
                        transform,
                        source: source.clone(),
                        step: step as u32,
                    },
                );
            } else {
                copies.insert(id);
            }
            scene.parts.push(Part {
                id,
                name: Scene::part_name(&source, id),
                source,
                transform,
                material,
                group: group_of(instance),
                step: step as u32,
            });
        };
        for p in &model.placed {
            let def = &model.parts[p.part];
            let source = PartSource::ldraw(def.name.clone(), p.color);
            let material = assets.ldraw_material(p.color);
            let step = model.submodels[model.instances[p.instance].submodel].items[p.item].step;
            add(
                &mut scene,
                source,
                material,
                &p.world,
                p.instance,
                p.item,
                step,
                &mut report,
            );
        }
        for m in &model.markers {
            let sub = &model.submodels[model.instances[m.instance].submodel];
            let item = &sub.items[m.item];
            let source = PartSource::ldraw(m.name.clone(), item.color);
            let material = crate::Material {
                color: konstrukt_math::Color::rgb(1.0, 0.0, 1.0),
                ..Default::default()
            };
            // The marker is as big as a 1×1 brick wherever the part would be.
            let mut world = m.world;
            world.matrix = konstrukt_math::glam::DMat3::IDENTITY;
            add(
                &mut scene,
                source,
                material,
                &world,
                m.instance,
                m.item,
                item.step,
                &mut report,
            );
            // Known missing: the marker mesh needs no second lookup.
            assets.register_ldraw(&m.name, Arc::new(crate::loader::marker_mesh()));
        }
        let corners: Vec<Vec3> = model
            .placed
            .iter()
            .flat_map(|p| {
                let b = model.parts[p.part].mesh.bounds();
                let a = p.world.to_konstrukt();
                (0..8).map(move |i| {
                    a.transform_point3(Vec3::new(
                        if i & 1 == 0 { b.min.x } else { b.max.x },
                        if i & 2 == 0 { b.min.y } else { b.max.y },
                        if i & 4 == 0 { b.min.z } else { b.max.z },
                    ))
                })
            })
            .filter(|p| p.is_finite())
            .collect();
        frame_model(&mut scene, model.stats.bounds, &corners);
        scene.ldraw = Some(LdrawOrigin(Arc::new(OriginData {
            file: model.file.clone(),
            document: model.document.clone(),
            links,
            copies,
            group_links,
        })));
        (scene, report)
    }
}

/// Puts the camera where it sees the whole model from the front, a little from above
/// and to the right (as LeoCAD's default view), close enough that every one of
/// `points` (the corners of the parts' boxes) is inside a square picture, and two lights
/// above it.
fn frame_model(scene: &mut Scene, bounds: Aabb, points: &[Vec3]) {
    scene.frame_view(bounds, points, 1.0);
}

impl Scene {
    /// Puts the camera where it sees `points` (inside `bounds`) from the front, a
    /// little from above and to the right, as close as a picture of `aspect`
    /// (width / height) allows, and two lights above them: how an LDraw model is
    /// first shown (the editor's view is about square; `konstrukt render` frames
    /// for its picture).
    pub fn frame_view(&mut self, bounds: Aabb, points: &[Vec3], aspect: f32) {
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            aspect
        } else {
            1.0
        };
        frame(self, bounds, points, aspect);
    }
}

fn frame(scene: &mut Scene, bounds: Aabb, points: &[Vec3], aspect: f32) {
    let (center, radius) = if bounds.is_empty() {
        (Vec3::ZERO, 1.0)
    } else {
        (bounds.center(), (bounds.diagonal() * 0.5).max(0.5))
    };
    let vfov = 40.0f32;
    let tan_v = (vfov.to_radians() * 0.5).tan();
    let tan_h = tan_v * aspect;
    let back = Vec3::new(0.55, 0.45, 0.7).normalize();
    let forward = -back;
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    // The nearest distance from the centre at which every corner of the box is inside
    // the view: |x| ≤ tan_h·(d + z) and |y| ≤ tan_v·(d + z), z the corner's depth.
    let mut distance = radius * 0.5;
    {
        for &p in points {
            let corner = p - center;
            let z = corner.dot(forward);
            distance = distance
                .max(corner.dot(right).abs() / tan_h - z)
                .max(corner.dot(up).abs() / tan_v - z);
        }
    }
    distance *= 1.08;
    let eye = center + back * distance;
    scene.camera = Camera::look_at(
        eye,
        center,
        Vec3::Y,
        vfov,
        (distance - radius * 1.5).max(distance * 1e-3),
        distance + radius * 2.0,
    );
    scene.lights = vec![
        crate::Light {
            intensity: 0.8,
            ..crate::Light::white(center + Vec3::new(1.0, 2.0, 1.5) * radius * 2.0)
        },
        crate::Light {
            intensity: 0.35,
            ..crate::Light::white(center + Vec3::new(-1.5, 1.5, -0.5) * radius * 2.0)
        },
    ];
    scene.ambient = 0.3;
}

/// Why a scene cannot be written as LDraw.
#[derive(Debug, thiserror::Error)]
pub enum LdrawExportError {
    /// The scene has parts LDraw cannot name.
    #[error(
        "{}: cannot write LDraw: {} {} not LDraw parts ({}); LDraw files can only place LDraw parts — export as .obj instead",
        path.display(),
        count,
        if *count == 1 { "part is" } else { "parts are" },
        names
    )]
    NotLdraw {
        /// The file that was to be written.
        path: PathBuf,
        /// How many parts.
        count: usize,
        /// The first few of their names.
        names: String,
    },
}

impl Scene {
    /// The scene as LDraw text for the file `path` (`.ldr` or `.mpd`). A scene opened
    /// from an LDraw file keeps its document: unchanged parts keep their lines,
    /// moved or recoloured parts get new ones, deleted parts lose theirs, new parts
    /// are appended to the main model (in their step, after the model's last). Other
    /// scenes become one model with a `0 STEP` between steps. A scene with standard
    /// or OBJ parts is refused with their names.
    pub fn to_ldraw(&self, path: &Path) -> Result<String, LdrawExportError> {
        let not_ldraw: Vec<&Part> = self
            .parts
            .iter()
            .filter(|p| !matches!(p.source, PartSource::Ldraw(_)))
            .collect();
        if !not_ldraw.is_empty() {
            let mut names: Vec<String> = not_ldraw
                .iter()
                .take(5)
                .map(|p| format!("`{}`", p.name))
                .collect();
            if not_ldraw.len() > 5 {
                names.push(format!("and {} more", not_ldraw.len() - 5));
            }
            return Err(LdrawExportError::NotLdraw {
                path: path.into(),
                count: not_ldraw.len(),
                names: names.join(", "),
            });
        }
        let mut document = match &self.ldraw {
            Some(origin) => self.rewrite(&origin.0),
            None => {
                let mut section = Section {
                    name: path
                        .file_name()
                        .map_or_else(|| "model.ldr".into(), |f| f.to_string_lossy().into_owned()),
                    lines: Vec::new(),
                };
                section.lines.push(meta(&self.name));
                section.lines.push(meta(&format!("Name: {}", section.name)));
                section.lines.push(meta("Author: konstrukt"));
                Document {
                    sections: vec![section],
                    mpd: false,
                }
            }
        };
        if self.ldraw.is_none() {
            let mut parts: Vec<&Part> = self.parts.iter().collect();
            parts.sort_by_key(|p| p.step);
            append_parts(&mut document.sections[0], &parts);
        }
        let wants_mpd = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mpd"));
        document.mpd |= wants_mpd;
        Ok(document.to_text())
    }

    fn rewrite(&self, origin: &OriginData) -> Document {
        let mut doc = origin.document.clone();
        let mut present: HashSet<PartId> = HashSet::new();
        let mut new_parts: Vec<&Part> = Vec::new();
        for part in &self.parts {
            match origin.links.get(&part.id) {
                Some(link) => {
                    present.insert(part.id);
                    if link.transform == part.transform && link.source == part.source {
                        continue;
                    }
                    let PartSource::Ldraw(p) = &part.source else {
                        continue;
                    };
                    let Some(line) = doc
                        .sections
                        .get_mut(link.section)
                        .and_then(|s| s.lines.get_mut(link.line))
                    else {
                        continue;
                    };
                    let world = placement_of(&part.transform);
                    let local = inverse(&link.frame).then(&world);
                    let color = if p.color == link.frame_color && link.frame_color != MAIN_COLOR {
                        MAIN_COLOR
                    } else {
                        p.color
                    };
                    let name = match &line.command {
                        Command::Reference(r) if same_name(&r.name, &p.name) => r.name.clone(),
                        _ => p.name.clone(),
                    };
                    line.command = Command::Reference(Reference {
                        color,
                        placement: rounded(local),
                        name,
                    });
                }
                None if origin.copies.contains(&part.id) => {}
                None => new_parts.push(part),
            }
        }
        // Lines whose part (or group) is now in another step move to its end; the
        // lines of deleted parts go; new parts join the main model in their step.
        let mut edits: HashMap<usize, SectionEdit> = HashMap::new();
        for (id, l) in &origin.links {
            if !present.contains(id) {
                edits.entry(l.section).or_default().removed.insert(l.line);
            }
        }
        for part in &self.parts {
            if let Some(link) = origin.links.get(&part.id)
                && link.step != part.step
            {
                edits
                    .entry(link.section)
                    .or_default()
                    .moved
                    .insert(link.line, part.step);
            }
        }
        for (g, l) in &origin.group_links {
            if let Some(group) = self.groups.get(*g as usize)
                && group.step != l.step
            {
                edits
                    .entry(l.section)
                    .or_default()
                    .moved
                    .insert(l.line, group.step);
            }
        }
        for part in new_parts {
            let PartSource::Ldraw(p) = &part.source else {
                continue;
            };
            edits.entry(0).or_default().added.push((
                part.step,
                line(Command::Reference(Reference {
                    color: p.color,
                    placement: rounded(placement_of(&part.transform)),
                    name: p.name.clone(),
                })),
            ));
        }
        for (index, edit) in edits {
            if let Some(section) = doc.sections.get_mut(index) {
                edit.apply(section);
            }
        }
        doc
    }
}

/// What saving changes in one section's lines: lines dropped, lines moved to another
/// step, new lines for a step.
#[derive(Default)]
struct SectionEdit {
    removed: HashSet<usize>,
    /// Line index to its new step.
    moved: HashMap<usize, u32>,
    added: Vec<(u32, konstrukt_ldraw::Line)>,
}

impl SectionEdit {
    /// Rewrites `section`: every line stays in order except the removed and moved ones;
    /// a step's moved and added lines come at its end, before the `0 STEP` that closes
    /// it; steps past the last one are appended. `0 STEP` lines left with nothing after
    /// them beyond the steps still used are dropped, so a model given fewer steps does
    /// not end in empty ones.
    fn apply(self, section: &mut Section) {
        let old = std::mem::take(&mut section.lines);
        let mut buckets: std::collections::BTreeMap<u32, Vec<konstrukt_ldraw::Line>> =
            Default::default();
        let mut kept = Vec::with_capacity(old.len());
        for (i, l) in old.into_iter().enumerate() {
            if self.removed.contains(&i) {
                continue;
            }
            match self.moved.get(&i) {
                Some(&step) => buckets.entry(step).or_default().push(l),
                None => kept.push(l),
            }
        }
        for (step, l) in self.added {
            buckets.entry(step).or_default().push(l);
        }
        let mut step = 0u32;
        let mut out = Vec::with_capacity(kept.len() + buckets.len());
        let mut needed = 0u32;
        for l in kept {
            if matches!(l.command, Command::Step) {
                if let Some(b) = buckets.remove(&step) {
                    out.extend(b);
                    needed = needed.max(step + 1);
                }
                step += 1;
            } else if matches!(l.command, Command::Reference(_)) {
                needed = needed.max(step + 1);
            }
            out.push(l);
        }
        let last = buckets.keys().next_back().copied();
        if let Some(last) = last {
            needed = needed.max(last + 1);
            // Trailing `0 STEP` lines beyond the steps used go before the new ones.
            while step < last {
                if let Some(b) = buckets.remove(&step) {
                    out.extend(b);
                }
                out.push(line(Command::Step));
                step += 1;
            }
            if let Some(b) = buckets.remove(&step) {
                out.extend(b);
            }
        }
        // Drop `0 STEP` lines after the last reference while there are more of them
        // than the steps used.
        let mut steps = out
            .iter()
            .filter(|l| matches!(l.command, Command::Step))
            .count() as u32;
        let mut i = out.len();
        while steps > needed && i > 0 {
            i -= 1;
            match out[i].command {
                Command::Step => {
                    out.remove(i);
                    steps -= 1;
                }
                Command::Reference(_) => break,
                _ => {}
            }
        }
        section.lines = out;
    }
}

/// Appends `parts` as type-1 lines in world placement, a `0 STEP` between steps.
fn append_parts(section: &mut Section, parts: &[&Part]) {
    if parts.is_empty() {
        return;
    }
    let mut step = parts[0].step;
    for part in parts {
        let PartSource::Ldraw(p) = &part.source else {
            continue;
        };
        if part.step != step {
            section.lines.push(line(Command::Step));
            step = part.step;
        }
        section.lines.push(line(Command::Reference(Reference {
            color: p.color,
            placement: rounded(placement_of(&part.transform)),
            name: p.name.clone(),
        })));
    }
}

fn line(command: Command) -> konstrukt_ldraw::Line {
    konstrukt_ldraw::Line { number: 0, command }
}

fn meta(text: &str) -> konstrukt_ldraw::Line {
    line(Command::Meta(konstrukt_mesh::one_line(text)))
}

fn same_name(a: &str, b: &str) -> bool {
    crate::loader::ldraw_key(a) == crate::loader::ldraw_key(b)
}

/// A scene transform as an LDraw placement (matrix and translation, LDU).
fn placement_of(t: &Transform) -> Placement {
    let m = t.linear_matrix();
    let affine = konstrukt_math::glam::Affine3A::from_mat3_translation(m, t.translation);
    Placement::from_konstrukt(&affine)
}

/// A placement rounded to what a scene's `f32` transforms can say: matrix entries to
/// 1e-6, coordinates to 1e-4 LDU, so a brick turned by 90° is written `0 0 1`, not
/// `-1.19e-7 0 1.0000001`.
fn rounded(p: Placement) -> Placement {
    let round = |v: f64, step: f64| {
        let r = (v / step).round() * step;
        // -0 is written as 0.
        if r == 0.0 { 0.0 } else { r }
    };
    Placement {
        matrix: konstrukt_math::glam::DMat3::from_cols_array(
            &p.matrix.to_cols_array().map(|v| round(v, 1e-6)),
        ),
        translation: p.translation.map(|v| round(v, 1e-4)),
    }
}

fn inverse(p: &Placement) -> Placement {
    let inv = p.matrix.inverse();
    if inv.is_finite() {
        Placement {
            matrix: inv,
            translation: -(inv * p.translation),
        }
    } else {
        Placement::IDENTITY
    }
}
