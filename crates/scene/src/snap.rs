//! The snapping graph: phantoms of a new part at every free attach face, placement
//! without overlap, the connection graph's occupancy and the overlap and floating
//! queries. It is a pure function of the scene (and the meshes its parts name).

use crate::assets::Assets;
use crate::attach::AttachFace;
use crate::collide::{self, PartShape, Posed, REL_TOL, contact_tolerance};
use crate::geometry::BoxTree;
use crate::loader::PartFileError;
use crate::scene::{Connection, ConnectionKind, PartId, PartSource, Scene};
use crate::studs::{Plug, Studs, aligned, world_plugs};
use konstrukt_ldraw::{ConnectorKind, PartConnectors};
use konstrukt_math::Transform;
use konstrukt_math::glam::{Quat, Vec2, Vec3};
use rayon::prelude::*;
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::{Arc, OnceLock};

/// Two faces face each other when their normals' dot product is below `-(1 - this)`.
const OPPOSITE_EPS: f32 = 1e-6;
/// The most grid steps along one direction of a face; a part much smaller than the face
/// gets this many rows and columns around the face's centre.
pub const MAX_GRID_STEPS: usize = 32;

/// The most rotations `Orient::Any` tries for one new part (each costs a phantom
/// search); the 24 quarter turns of a part on a stud grid fit well inside.
pub const MAX_ORIENTATIONS: usize = 96;

/// A stud phantom keeps the rotation the user chose, so one of its connectors mates a
/// free one only when their axes agree to this (`1 - cos`, about 0.26°): float noise
/// and the rounding of a model file's matrices are far smaller. A part upright on a
/// stud tilted further (the Kings Castle's drawbridge, 2°) would sink an edge into
/// the tilted part: such a candidate was always refused, after a mesh test that cost
/// more than all the other candidates together. The turned rotations of `--orient
/// any` line the part up with a tilted stud instead.
const PHANTOM_AXIS_TOL: f32 = 1e-5;

/// Which rotations of the new part its phantoms are offered in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Orient {
    /// Only the rotation the user chose.
    #[default]
    Chosen,
    /// Also every rotation that turns it to fit: about a mated connector's axis in
    /// quarter turns, and those that bring one of its connectors (or attach faces)
    /// onto each free one of the scene ([`Snapper::phantoms_in`]).
    Any,
}

/// Why the snapping graph could not be built: a part file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SnapError {
    /// A placed part's mesh.
    #[error("part {id} (`{name}`): {error}")]
    Part {
        /// The part.
        id: PartId,
        /// Its display name.
        name: String,
        /// What went wrong (it names the file).
        error: PartFileError,
    },
    /// The mesh of the part about to be placed.
    #[error("{0}")]
    NewPart(PartFileError),
}

/// The part about to be placed: its mesh and the rotation and scale chosen for it.
/// Phantoms only ever translate it.
#[derive(Clone, Debug, PartialEq)]
pub struct NewPart {
    /// Its mesh.
    pub source: PartSource,
    /// Its orientation.
    pub rotation: Quat,
    /// Its scale along its own axes.
    pub scale: Vec3,
}

impl NewPart {
    /// A part from `source`, unturned and unscaled.
    pub fn new(source: PartSource) -> Self {
        Self {
            source,
            rotation: Quat::IDENTITY,
            scale: Vec3::ONE,
        }
    }

    /// Its transform when its origin is at `translation`.
    pub fn transform_at(&self, translation: Vec3) -> Transform {
        // Not `Transform::new`: that renormalises, and phantoms keep the rotation exactly.
        Transform {
            translation,
            rotation: self.rotation,
            scale: self.scale,
            linear: None,
        }
    }
}

/// Which faces a placement puts flush together (or, for [`ConnectionKind::Connector`],
/// which connectors of two LDraw parts it engages: a stud in a socket).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Attachment {
    /// The placed part.
    pub parent: PartId,
    /// Its attach face (or connector).
    pub parent_face: u32,
    /// The new part's attach face (or connector).
    pub child_face: u32,
    /// What the two numbers index.
    pub kind: ConnectionKind,
}

/// One place the new part can go: flush against a free attach face, or with its
/// connectors engaged with free connectors of placed LDraw parts, overlapping nothing. Draw it as the new part's mesh under `transform`.
#[derive(Clone, Debug, PartialEq)]
pub struct Phantom {
    /// Its position in the list (what `konstrukt place --at` takes).
    pub index: usize,
    /// The part it attaches to (the first, when it touches several faces at once).
    pub parent: PartId,
    /// Where the new part goes: the chosen rotation and scale, and the translation.
    pub transform: Transform,
    /// Every face pair it puts together (coinciding placements are merged into one).
    pub attachments: Vec<Attachment>,
}

/// The pairs of parts of `scene` held together by engaged connectors, as
/// [`Snapper::stud_links`] gives them, without the rest of the snapping graph: no
/// collision shape is built, so this is what automatic steps use (on a model of many
/// distinct parts the shapes are most of [`Snapper::new`]'s time).
pub fn stud_links_of(scene: &Scene, assets: &mut Assets) -> Vec<(PartId, PartId, usize)> {
    let connectors: Vec<Option<Arc<PartConnectors>>> = scene
        .parts
        .iter()
        .map(|p| assets.connectors(&p.source))
        .collect();
    let studs = Studs::new(
        connectors
            .iter()
            .zip(&scene.parts)
            .map(|(c, p)| c.as_deref().map(|c| (c, &p.transform))),
    );
    part_links(&studs, |i| scene.parts[i].id)
}

/// `studs`' engaged pairs by part (`id` names part `i`): `(earlier, later, pairs)`
/// sorted by scene order.
fn part_links(studs: &Studs, id: impl Fn(usize) -> PartId) -> Vec<(PartId, PartId, usize)> {
    let mut count: HashMap<(usize, usize), usize> = HashMap::new();
    for &(a, b) in &studs.pairs {
        let (a, b) = (
            studs.plugs[a as usize].part as usize,
            studs.plugs[b as usize].part as usize,
        );
        *count.entry((a.min(b), a.max(b))).or_default() += 1;
    }
    let mut out: Vec<_> = count.into_iter().collect();
    out.sort_unstable();
    out.into_iter()
        .map(|((a, b), n)| (id(a), id(b), n))
        .collect()
}

struct Placed {
    id: PartId,
    transform: Transform,
    posed: Posed,
    shape: Arc<PartShape>,
    /// Attach faces in world space, transformed when first asked for: an LDraw part
    /// snaps by its connectors, and most of a model's faces are never looked at.
    faces: OnceLock<Vec<AttachFace>>,
    occupied: Vec<bool>,
}

impl Placed {
    fn faces(&self) -> &[AttachFace] {
        self.faces.get_or_init(|| {
            self.shape
                .faces
                .iter()
                .map(|f| f.transformed(&self.transform))
                .collect()
        })
    }
}

/// The snapping graph of one state of a scene: every part resolved to its attach faces
/// and collision shape in world space, with a BVH over the parts for the broad phase.
/// Build it after each edit; queries take `&self`.
pub struct Snapper {
    placed: Vec<Placed>,
    index: HashMap<PartId, usize>,
    tree: BoxTree,
    connections: Vec<Connection>,
    /// The placed LDraw parts' connectors in world space and the engaged pairs.
    studs: Studs,
}

impl std::fmt::Debug for Snapper {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Snapper")
            .field("parts", &self.placed.len())
            .field("connections", &self.connections.len())
            .field("stud_pairs", &self.studs.pairs.len())
            .finish()
    }
}

/// The world faces and collision shape of `source` under `t`.
fn resolve(
    assets: &mut Assets,
    source: &PartSource,
    t: &Transform,
) -> Result<(Arc<PartShape>, Posed, Vec<AttachFace>), PartFileError> {
    let shape = assets.shape(source)?;
    let collider = assets.collider(source, t.scale)?;
    let faces = shape.faces.iter().map(|f| f.transformed(t)).collect();
    Ok((shape, Posed::new(collider, t), faces))
}

impl Snapper {
    /// Resolves every part of `scene` through `assets` (meshes, faces and collision
    /// shapes are cached there, once per distinct mesh and scale).
    pub fn new(scene: &Scene, assets: &mut Assets) -> Result<Self, SnapError> {
        let mut placed = Vec::with_capacity(scene.parts.len());
        let mut index = HashMap::with_capacity(scene.parts.len());
        let mut connectors: Vec<Option<Arc<PartConnectors>>> =
            Vec::with_capacity(scene.parts.len());
        for part in &scene.parts {
            connectors.push(assets.connectors(&part.source));
            let part_error = |error| SnapError::Part {
                id: part.id,
                name: part.name.clone(),
                error,
            };
            let shape = assets.shape(&part.source).map_err(part_error)?;
            let collider = assets
                .collider(&part.source, part.transform.scale)
                .map_err(part_error)?;
            index.insert(part.id, placed.len());
            placed.push(Placed {
                id: part.id,
                transform: part.transform,
                occupied: vec![false; shape.faces.len()],
                posed: Posed::new(collider, &part.transform),
                shape,
                faces: OnceLock::new(),
            });
        }
        let tree = BoxTree::new(placed.iter().map(|p| p.posed.aabb));
        let studs = Studs::new(
            connectors
                .iter()
                .zip(&scene.parts)
                .map(|(c, p)| c.as_deref().map(|c| (c, &p.transform))),
        );
        let mut snapper = Self {
            placed,
            index,
            tree,
            connections: scene.connections.clone(),
            studs,
        };
        snapper.mark_occupied();
        Ok(snapper)
    }

    /// A face is occupied when a part connected through it covers it entirely: no
    /// flush placement there could avoid that part. A small part on a big plate leaves
    /// the plate's face free for its neighbours.
    fn mark_occupied(&mut self) {
        for c in &self.connections {
            let (Some(&pi), Some(&ci)) = (self.index.get(&c.parent), self.index.get(&c.child))
            else {
                continue;
            };
            if c.kind != ConnectionKind::Face {
                continue;
            }
            let (pf, cf) = (c.parent_face as usize, c.child_face as usize);
            let (Some(a), Some(b)) = (
                self.placed[pi].faces().get(pf),
                self.placed[ci].faces().get(cf),
            ) else {
                continue;
            };
            let tol = collide::tolerance(&self.placed[pi].posed, &self.placed[ci].posed);
            let a_covered = covers(b, a, tol);
            let b_covered = covers(a, b, tol);
            if a_covered {
                self.placed[pi].occupied[pf] = true;
            }
            if b_covered {
                self.placed[ci].occupied[cf] = true;
            }
        }
    }

    /// The number of parts.
    pub fn len(&self) -> usize {
        self.placed.len()
    }

    /// Whether the scene has no parts.
    pub fn is_empty(&self) -> bool {
        self.placed.is_empty()
    }

    /// The attach faces of part `id` in world space.
    pub fn faces(&self, id: PartId) -> Option<&[AttachFace]> {
        self.index.get(&id).map(|&i| self.placed[i].faces())
    }

    /// Whether face `face` of part `id` is taken by a connected part.
    pub fn is_occupied(&self, id: PartId, face: u32) -> bool {
        self.index
            .get(&id)
            .and_then(|&i| self.placed[i].occupied.get(face as usize))
            .copied()
            .unwrap_or(false)
    }

    /// Every place `new` can attach: for each free attach face of each placed part and
    /// each face of the new part turned opposite to it, the new part flush and centred
    /// on it — or, where the face is at least twice the new part's footprint along a
    /// direction, at each step of a grid of that footprint, centred on the face (so
    /// 1×1 cubes on a 4×4 plate stand at its 16 cells). Placements that coincide are
    /// merged; one that would overlap a placed part is left out. An empty scene has no
    /// phantoms: the first part goes to the origin.
    ///
    /// An LDraw part with connectors (see [`Assets::connectors`]) snaps by them
    /// instead (see `Snapper::stud_phantoms`), unless none of its connectors has a
    /// free place to engage: then its attach faces give the phantoms.
    pub fn phantoms(&self, assets: &mut Assets, new: &NewPart) -> Result<Vec<Phantom>, SnapError> {
        if self.placed.is_empty() {
            return Ok(Vec::new());
        }
        let t0 = new.transform_at(Vec3::ZERO);
        let (_, posed0, faces) = resolve(assets, &new.source, &t0).map_err(SnapError::NewPart)?;
        let collider = posed0.collider.clone();
        if let Some(connectors) = assets.connectors(&new.source) {
            let by_studs = self.stud_phantoms(new, &connectors, collider.clone());
            // A part with connection points but no free place for them (a Technic
            // beam, all holes, beside bricks that offer only studs) can still go
            // where its faces meet another part's.
            if !by_studs.is_empty() {
                return Ok(by_studs);
            }
        }
        let size = collider.size;

        let mut candidates: Vec<(Vec3, Vec<Attachment>)> = Vec::new();
        let mut merge = Merger::new(REL_TOL * size * 0.1);
        for p in &self.placed {
            for (fi, target) in p.faces().iter().enumerate() {
                if p.occupied[fi] {
                    continue;
                }
                for (gi, face) in faces.iter().enumerate() {
                    if face.normal.dot(target.normal) > -(1.0 - OPPOSITE_EPS) {
                        continue;
                    }
                    let tol = contact_tolerance(size, p.posed.collider.size);
                    for t in placements(target, face, tol) {
                        let a = Attachment {
                            parent: p.id,
                            parent_face: fi as u32,
                            child_face: gi as u32,
                            kind: ConnectionKind::Face,
                        };
                        match merge.find_or_insert(t, candidates.len()) {
                            Some(k) => {
                                if !candidates[k].1.contains(&a) {
                                    candidates[k].1.push(a);
                                }
                            }
                            None => candidates.push((t, vec![a])),
                        }
                    }
                }
            }
        }

        let mut out = Vec::new();
        for (translation, attachments) in candidates {
            let transform = new.transform_at(translation);
            let posed = Posed::new(collider.clone(), &transform);
            if self.overlaps_any(&posed, None, None) {
                continue;
            }
            out.push(Phantom {
                index: out.len(),
                parent: attachments[0].parent,
                transform,
                attachments,
            });
        }
        Ok(out)
    }

    /// The phantoms of `new` in the rotations `orient` allows. [`Orient::Chosen`] is
    /// [`Snapper::phantoms`]. [`Orient::Any`] adds, for an LDraw part with connectors,
    /// every rotation that turns one of its connectors' axes onto the axis of a free
    /// connector of the scene (the shortest arc), each in the four quarter turns
    /// about that axis; for other parts, every rotation that turns one of its attach
    /// faces against a free face (again in four quarter turns about the face's
    /// normal). The chosen rotation's phantoms come first, then each further
    /// rotation's in the order found; a pose already offered (the same convex hull
    /// in the same place and the same attachments, as a 2×4 brick turned 180°) is
    /// offered once. At most [`MAX_ORIENTATIONS`] rotations are tried.
    pub fn phantoms_in(
        &self,
        assets: &mut Assets,
        new: &NewPart,
        orient: Orient,
    ) -> Result<Vec<Phantom>, SnapError> {
        let mut out = self.phantoms(assets, new)?;
        if orient == Orient::Chosen || self.placed.is_empty() {
            return Ok(out);
        }
        let shape = assets.shape(&new.source).map_err(SnapError::NewPart)?;
        let hull: Vec<Vec3> = shape.hull_points().iter().map(|&p| p * new.scale).collect();
        let size = shape.size(new.scale).max(f32::MIN_POSITIVE);
        let key = |p: &Phantom| {
            let q = |v: Vec3| (v / (1e-3 * size)).round().to_array().map(|c| c as i64);
            let mut points: Vec<[i64; 3]> = hull
                .iter()
                .map(|&v| q(p.transform.rotation * v + p.transform.translation))
                .collect();
            points.sort_unstable();
            points.dedup();
            let mut attached: Vec<(PartId, u32)> = p
                .attachments
                .iter()
                .map(|a| (a.parent, a.parent_face))
                .collect();
            attached.sort_unstable();
            (points, attached)
        };
        let mut seen: HashSet<_> = out.iter().map(key).collect();
        // A part that snaps by its connectors in the chosen rotation turns only to
        // where they engage (not onto its faces, as a brick lying on its side).
        let by_studs = match assets.connectors(&new.source) {
            Some(c)
                if out.iter().any(|p| {
                    p.attachments
                        .iter()
                        .any(|a| a.kind == ConnectionKind::Connector)
                }) =>
            {
                Some(c)
            }
            _ => None,
        };
        for rotation in self.orientations(assets, new).into_iter().skip(1) {
            let turned = NewPart {
                rotation,
                ..new.clone()
            };
            let found = match &by_studs {
                Some(connectors) => {
                    let collider = assets
                        .collider(&new.source, new.scale)
                        .map_err(SnapError::NewPart)?;
                    self.stud_phantoms(&turned, connectors, collider)
                }
                None => self.phantoms(assets, &turned)?,
            };
            for p in found {
                if seen.insert(key(&p)) {
                    out.push(Phantom {
                        index: out.len(),
                        ..p
                    });
                }
            }
        }
        Ok(out)
    }

    /// The rotations [`Orient::Any`] tries, the chosen one first, each once.
    fn orientations(&self, assets: &mut Assets, new: &NewPart) -> Vec<Quat> {
        // Directions, each once (to a thousandth).
        fn distinct(dirs: impl Iterator<Item = Vec3>) -> Vec<Vec3> {
            let mut out: Vec<Vec3> = Vec::new();
            for d in dirs.filter_map(Vec3::try_normalize) {
                if !out.iter().any(|o| o.dot(d) > 1.0 - PHANTOM_AXIS_TOL) {
                    out.push(d);
                }
            }
            out
        }
        // Pairs (direction of the new part in the chosen rotation, direction of the
        // scene it must be turned onto).
        let mut targets: Vec<(Vec3, Vec3)> = Vec::new();
        if let Some(connectors) = assets.connectors(&new.source) {
            let t0 = new.transform_at(Vec3::ZERO);
            let plugs = world_plugs(&connectors, &t0, u32::MAX, |_| 0);
            let mine = distinct(plugs.iter().map(|p| p.axis));
            let free = distinct(
                self.studs
                    .plugs
                    .iter()
                    .zip(&self.studs.engaged)
                    .filter(|(p, e)| !**e && p.kind == ConnectorKind::Cyl)
                    .map(|(p, _)| p.axis),
            );
            for &a in &mine {
                targets.extend(free.iter().map(|&b| (a, b)));
            }
        }
        if let Ok(shape) = assets.shape(&new.source) {
            let mine = distinct(shape.faces.iter().map(|f| new.rotation * f.normal));
            let free = distinct(self.placed.iter().flat_map(|p| {
                p.faces()
                    .iter()
                    .zip(&p.occupied)
                    .filter(|(_, o)| !**o)
                    .map(|(f, _)| -f.normal)
            }));
            for &a in &mine {
                targets.extend(free.iter().map(|&b| (a, b)));
            }
        }
        let mut out = vec![new.rotation];
        let same = |a: Quat, b: Quat| a.dot(b).abs() > 1.0 - 1e-6;
        'all: for (a, b) in targets {
            let arc = Quat::from_rotation_arc(a, b);
            for k in 0..4 {
                let turn = Quat::from_axis_angle(b, k as f32 * std::f32::consts::FRAC_PI_2);
                let q = (turn * arc * new.rotation).normalize();
                if !out.iter().any(|&o| same(o, q)) {
                    if out.len() == MAX_ORIENTATIONS {
                        break 'all;
                    }
                    out.push(q);
                }
            }
        }
        out
    }

    /// The phantoms of an LDraw part by its connectors: every translation (in the
    /// chosen rotation) that puts one of its connectors on a *free* placed connector it
    /// mates — a socket onto a stud, a stud into a socket, at one place with the axes
    /// the same way — with every other free pair that then coincides engaged too.
    /// Translations are merged (one phantom per pose), kept in the order first found
    /// (placed part, then its connector, then the new part's), and each is offered
    /// only if the part there overlaps nothing. A placed connector engaged with
    /// another placed part's is not free.
    fn stud_phantoms(
        &self,
        new: &NewPart,
        connectors: &PartConnectors,
        collider: Arc<collide::Collider>,
    ) -> Vec<Phantom> {
        let studs = &self.studs;
        let t0 = new.transform_at(Vec3::ZERO);
        let mine: Vec<Plug> = world_plugs(connectors, &t0, u32::MAX, |_| 0);
        let fits: Vec<Vec<bool>> = mine
            .iter()
            .map(|p| studs.fits_of(&connectors.connectors[p.connector as usize]))
            .collect();
        let fit = |j: usize, class: u32| fits[j].get(class as usize).copied().unwrap_or(false);

        // Candidate translations, first found first.
        let mut translations: Vec<Vec3> = Vec::new();
        let mut merge = Merger::new(0.5 * crate::studs::POSITION_TOL);
        for (s, plug) in studs.plugs.iter().enumerate() {
            // Clips, fingers and generic shapes join placed parts but make no phantoms.
            if studs.engaged[s] || plug.kind != ConnectorKind::Cyl {
                continue;
            }
            for (j, m) in mine.iter().enumerate() {
                if m.gender == plug.gender
                    || !fit(j, plug.class)
                    || m.axis.dot(plug.axis) < 1.0 - PHANTOM_AXIS_TOL
                {
                    continue;
                }
                let t = plug.position - m.position;
                if merge.find_or_insert(t, translations.len()).is_none() {
                    translations.push(t);
                }
            }
        }

        // Each candidate is tested on its own (on every core; the list keeps the
        // candidates' order, so the result does not depend on the thread count).
        let memo = collide::LatticeMemo::default();
        let found: Vec<Option<(Transform, Vec<Attachment>)>> = translations
            .par_iter()
            .map(|&translation| {
                // The overlap test first: most candidates fail it, and the pair that
                // made the candidate is always among its attachments, so the list is
                // only worth building for the ones that stay.
                let transform = new.transform_at(translation);
                let posed = Posed::new(collider.clone(), &transform);
                if self.overlaps_any(&posed, None, Some(&memo)) {
                    return None;
                }
                let mut attachments = Vec::new();
                for (j, m) in mine.iter().enumerate() {
                    let here = Plug {
                        position: m.position + translation,
                        ..*m
                    };
                    studs.near(here.position, |s| {
                        let plug = &studs.plugs[s as usize];
                        if !studs.engaged[s as usize]
                            && plug.kind == ConnectorKind::Cyl
                            && fit(j, plug.class)
                            && aligned(&here, plug)
                        {
                            attachments.push((
                                plug.part,
                                Attachment {
                                    parent: self.placed[plug.part as usize].id,
                                    parent_face: plug.connector,
                                    child_face: m.connector,
                                    kind: ConnectionKind::Connector,
                                },
                            ));
                        }
                    });
                }
                if attachments.is_empty() {
                    return None;
                }
                attachments.sort_by_key(|(part, a)| (*part, a.parent_face, a.child_face));
                attachments.dedup();
                Some((transform, attachments.into_iter().map(|(_, a)| a).collect()))
            })
            .collect();
        found
            .into_iter()
            .flatten()
            .enumerate()
            .map(|(index, (transform, attachments))| Phantom {
                index,
                parent: attachments[0].parent,
                transform,
                attachments,
            })
            .collect()
    }

    /// Pairs of placed LDraw parts held together by engaged connectors (a stud in a
    /// socket), each as `(earlier, later)` in scene order, sorted, with the number of
    /// engaged connector pairs between them.
    pub fn stud_links(&self) -> Vec<(PartId, PartId, usize)> {
        part_links(&self.studs, |i| self.placed[i].id)
    }

    /// The number of engaged connector pairs (studs in sockets) between placed parts.
    pub fn engaged_pairs(&self) -> usize {
        self.studs.pairs.len()
    }

    /// The groups of parts held together, through any chain, by connections or
    /// engaged connectors: each group's parts in scene order, the groups by their
    /// first part.
    pub fn groups(&self) -> Vec<Vec<PartId>> {
        let n = self.placed.len();
        let mut adjacent = vec![Vec::new(); n];
        for c in &self.connections {
            if let (Some(&a), Some(&b)) = (self.index.get(&c.parent), self.index.get(&c.child)) {
                adjacent[a].push(b);
                adjacent[b].push(a);
            }
        }
        for &(a, b) in &self.studs.pairs {
            let (a, b) = (
                self.studs.plugs[a as usize].part as usize,
                self.studs.plugs[b as usize].part as usize,
            );
            adjacent[a].push(b);
            adjacent[b].push(a);
        }
        let mut group = vec![usize::MAX; n];
        let mut out: Vec<Vec<PartId>> = Vec::new();
        for start in 0..n {
            if group[start] != usize::MAX {
                continue;
            }
            let g = out.len();
            group[start] = g;
            let mut members = vec![start];
            let mut stack = vec![start];
            while let Some(a) = stack.pop() {
                for &b in &adjacent[a] {
                    if group[b] == usize::MAX {
                        group[b] = g;
                        members.push(b);
                        stack.push(b);
                    }
                }
            }
            members.sort_unstable();
            out.push(members.into_iter().map(|i| self.placed[i].id).collect());
        }
        out
    }

    /// The parts outside the largest group of [`Snapper::groups`] (of two equally
    /// large, the one with the earlier first part), in scene order: what `konstrukt
    /// check` calls floating in an LDraw model, whose first part need not be the base.
    pub fn outside_largest_group(&self) -> Vec<PartId> {
        let groups = self.groups();
        let Some(largest) = groups
            .iter()
            .enumerate()
            .max_by_key(|(i, g)| (g.len(), std::cmp::Reverse(*i)))
            .map(|(i, _)| i)
        else {
            return Vec::new();
        };
        let keep: HashSet<PartId> = groups[largest].iter().copied().collect();
        self.placed
            .iter()
            .map(|p| p.id)
            .filter(|id| !keep.contains(id))
            .collect()
    }

    /// Whether `posed` overlaps any placed part other than `skip`. The pairs that boxes
    /// and lattices decide go first, so a part sunk into one neighbour is refused
    /// before the mesh test of another it only touches.
    fn overlaps_any(
        &self,
        posed: &Posed,
        skip: Option<usize>,
        memo: Option<&collide::LatticeMemo>,
    ) -> bool {
        let mut unsure: Vec<usize> = Vec::new();
        for i in self.tree.intersecting(&posed.aabb) {
            if Some(i) == skip {
                continue;
            }
            match collide::quick_overlap(posed, &self.placed[i].posed, memo) {
                Some(true) => return true,
                Some(false) => {}
                None => unsure.push(i),
            }
        }
        unsure.into_iter().any(|i| {
            let other = &self.placed[i].posed;
            collide::meshes_overlap(posed, other, collide::tolerance(posed, other))
        })
    }

    /// Whether a part made from `source` and placed by `transform` would overlap any
    /// placed part other than `skip` (say, the part being moved).
    pub fn would_overlap(
        &self,
        assets: &mut Assets,
        source: &PartSource,
        transform: &Transform,
        skip: Option<PartId>,
    ) -> Result<bool, SnapError> {
        let collider = assets
            .collider(source, transform.scale)
            .map_err(SnapError::NewPart)?;
        let posed = Posed::new(collider, transform);
        Ok(self.overlaps_any(
            &posed,
            skip.and_then(|id| self.index.get(&id).copied()),
            None,
        ))
    }

    /// Pairs of parts that overlap (edits may make them; that is allowed, and reported),
    /// each as `(earlier, later)` in scene order, sorted.
    pub fn overlaps(&self) -> Vec<(PartId, PartId)> {
        let mut out = Vec::new();
        for (i, a) in self.placed.iter().enumerate() {
            let mut hits: Vec<usize> = self
                .tree
                .intersecting(&a.posed.aabb)
                .filter(|&j| j > i)
                .filter(|&j| collide::overlap(&a.posed, &self.placed[j].posed))
                .collect();
            hits.sort_unstable();
            out.extend(hits.into_iter().map(|j| (a.id, self.placed[j].id)));
        }
        out
    }

    /// Parts not connected, through any chain of connections or engaged connectors,
    /// to the first part.
    pub fn floating(&self) -> Vec<PartId> {
        let Some(root) = self.placed.first() else {
            return Vec::new();
        };
        let mut adjacent: HashMap<PartId, Vec<PartId>> = HashMap::new();
        for c in &self.connections {
            if self.index.contains_key(&c.parent) && self.index.contains_key(&c.child) {
                adjacent.entry(c.parent).or_default().push(c.child);
                adjacent.entry(c.child).or_default().push(c.parent);
            }
        }
        for (a, b, _) in self.stud_links() {
            adjacent.entry(a).or_default().push(b);
            adjacent.entry(b).or_default().push(a);
        }
        let mut seen = HashSet::from([root.id]);
        let mut queue = VecDeque::from([root.id]);
        while let Some(id) = queue.pop_front() {
            for &next in adjacent.get(&id).into_iter().flatten() {
                if seen.insert(next) {
                    queue.push_back(next);
                }
            }
        }
        self.placed
            .iter()
            .map(|p| p.id)
            .filter(|id| !seen.contains(id))
            .collect()
    }

    /// The transform of part `id`.
    pub fn transform(&self, id: PartId) -> Option<Transform> {
        self.index.get(&id).map(|&i| self.placed[i].transform)
    }
}

/// Whether face `a` is flush against face `b`: opposite normals, the same plane within
/// `tol`, and outlines that overlap in the plane by more than `tol` both ways.
pub fn faces_touch(a: &AttachFace, b: &AttachFace, tol: f32) -> bool {
    if a.normal.dot(b.normal) > -(1.0 - 1e-4) {
        return false;
    }
    if (b.center - a.center).dot(a.normal).abs() > tol {
        return false;
    }
    let (lo, hi) = a.footprint(&b.outline, a.center);
    let lo = lo.max(a.min);
    let hi = hi.min(a.max);
    (hi - lo).cmpgt(Vec2::splat(tol)).all()
}

/// Whether face `outer` covers face `inner` (every corner of `inner` within `outer`'s
/// outline, within `tol`), the two being flush.
fn covers(outer: &AttachFace, inner: &AttachFace, tol: f32) -> bool {
    inner
        .outline
        .iter()
        .all(|&p| outer.contains(outer.to_plane(p), tol))
}

/// Translations that put `face` (of the new part at the origin) flush against
/// `target`: centred, or on a grid of the face's footprint along each direction where
/// the target is at least twice as large.
fn placements(target: &AttachFace, face: &AttachFace, tol: f32) -> Vec<Vec3> {
    let (lo, hi) = target.footprint(&face.outline, face.center);
    let foot = hi - lo;
    let steps = |t_min: f32, t_max: f32, w: f32, lo: f32, hi: f32| -> Vec<f32> {
        let span = t_max - t_min;
        let k = if w > tol {
            ((span + tol) / w).floor()
        } else {
            1.0
        };
        if k.is_nan() || k < 2.0 {
            return vec![0.0];
        }
        let k = (k as usize).min(MAX_GRID_STEPS);
        let mid = 0.5 * (t_min + t_max);
        let own = 0.5 * (lo + hi);
        (0..k)
            .map(|i| mid + (i as f32 - (k as f32 - 1.0) * 0.5) * w - own)
            .collect()
    };
    let us = steps(target.min.x, target.max.x, foot.x, lo.x, hi.x);
    let vs = steps(target.min.y, target.max.y, foot.y, lo.y, hi.y);
    let base = target.center - face.center;
    let mut out = Vec::with_capacity(us.len() * vs.len());
    for &v in &vs {
        for &u in &us {
            // The new face's centroid must land on the target face.
            if target.contains(Vec2::new(u, v), tol) {
                out.push(base + target.u * u + target.v * v);
            }
        }
    }
    out
}

/// Finds translations within `eps` of one seen before, through a hash grid.
struct Merger {
    eps: f32,
    /// Cell edge: four times `eps`, cells centred on multiples of it, so a translation on
    /// a stud grid looks in one cell, and one near a cell's border in two per axis.
    cell: f32,
    /// Per cell, the last translation recorded in it (an index into `kept`).
    cells: rustc_hash::FxHashMap<[i64; 3], u32>,
    /// The translations recorded, each with its slot and the previous one of its cell
    /// (`u32::MAX` for none): one list per cell, with no allocation per cell.
    kept: Vec<(Vec3, usize, u32)>,
}

impl Merger {
    fn new(eps: f32) -> Self {
        let eps = eps.max(f32::MIN_POSITIVE);
        Self {
            eps,
            cell: 4.0 * eps,
            cells: rustc_hash::FxHashMap::default(),
            kept: Vec::new(),
        }
    }

    fn key(&self, t: Vec3) -> [i64; 3] {
        let k = (t / self.cell + 0.5).floor();
        [k.x as i64, k.y as i64, k.z as i64]
    }

    /// The slot of an earlier translation within `eps` of `t`, or `None` after
    /// recording `t` under `slot`.
    fn find_or_insert(&mut self, t: Vec3, slot: usize) -> Option<usize> {
        let lo = self.key(t - Vec3::splat(self.eps));
        let hi = self.key(t + Vec3::splat(self.eps));
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    // The cell's list runs newest first; the earliest match wins, as
                    // it did when each cell kept its own list in order.
                    let mut at = self.cells.get(&[x, y, z]).copied().unwrap_or(u32::MAX);
                    let mut earliest = None;
                    while let Some(&(p, s, previous)) = self.kept.get(at as usize) {
                        if (p - t).abs().max_element() <= self.eps {
                            earliest = Some(s);
                        }
                        at = previous;
                    }
                    if earliest.is_some() {
                        return earliest;
                    }
                }
            }
        }
        let index = u32::try_from(self.kept.len()).unwrap_or(u32::MAX);
        let previous = self.cells.insert(self.key(t), index).unwrap_or(u32::MAX);
        self.kept.push((t, slot, previous));
        None
    }
}

impl Scene {
    /// The phantoms of `new` in this scene (see [`Snapper::phantoms`]); build a
    /// [`Snapper`] instead to ask several questions of one scene state.
    pub fn phantoms(&self, assets: &mut Assets, new: &NewPart) -> Result<Vec<Phantom>, SnapError> {
        Snapper::new(self, assets)?.phantoms(assets, new)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Part};
    use konstrukt_mesh::StandardPart;

    pub(crate) fn assets() -> Assets {
        Assets::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/parts"))
    }

    fn scene_with(parts: &[(StandardPart, Transform)]) -> Scene {
        let mut s = Scene::default();
        for &(p, t) in parts {
            let id = s.next_id;
            s.parts.push(Part {
                group: None,
                step: 0,
                id,
                name: Scene::part_name(&PartSource::Standard(p), id),
                source: PartSource::Standard(p),
                transform: t,
                material: Material::default(),
            });
            s.next_id += 1;
        }
        s
    }

    fn cube() -> NewPart {
        NewPart::new(PartSource::Standard(StandardPart::Cube))
    }

    #[test]
    fn empty_scene_has_no_phantoms() {
        let mut a = assets();
        assert!(
            Scene::default()
                .phantoms(&mut a, &cube())
                .expect("ok")
                .is_empty()
        );
    }

    #[test]
    fn cube_on_cube_gives_six_flush_phantoms() {
        let mut a = assets();
        let s = scene_with(&[(StandardPart::Cube, Transform::IDENTITY)]);
        let ph = s.phantoms(&mut a, &cube()).expect("ok");
        assert_eq!(ph.len(), 6);
        let mut dirs: Vec<[i32; 3]> = ph
            .iter()
            .map(|p| {
                let t = p.transform.translation;
                assert!((t.length() - 1.0).abs() < 1e-5, "flush: {t:?}");
                t.round().as_ivec3().to_array()
            })
            .collect();
        dirs.sort();
        dirs.dedup();
        assert_eq!(dirs.len(), 6);
        assert!(
            ph.iter()
                .enumerate()
                .all(|(i, p)| p.index == i && p.parent == 0)
        );
    }

    #[test]
    fn small_cubes_on_a_plate_stand_on_its_sixteen_cells() {
        let mut a = assets();
        let plate = Transform::new(Vec3::ZERO, Quat::IDENTITY, Vec3::new(4.0, 0.5, 4.0));
        let s = scene_with(&[(StandardPart::Cube, plate)]);
        let ph = s.phantoms(&mut a, &cube()).expect("ok");
        let top: Vec<_> = ph
            .iter()
            .filter(|p| (p.transform.translation.y - 0.75).abs() < 1e-5)
            .collect();
        assert_eq!(top.len(), 16);
        let mut cells: Vec<(i32, i32)> = top
            .iter()
            .map(|p| {
                let t = p.transform.translation;
                ((t.x * 2.0).round() as i32, (t.z * 2.0).round() as i32)
            })
            .collect();
        cells.sort();
        let want: Vec<(i32, i32)> = [-3, -1, 1, 3]
            .iter()
            .flat_map(|&x| [-3, -1, 1, 3].map(|z| (x, z)))
            .collect();
        assert_eq!(cells, want);
    }

    #[test]
    fn occupied_spots_are_not_offered() {
        let mut a = assets();
        // Two cubes side by side, not connected: the face between them is free, but a
        // phantom there would overlap the neighbour.
        let s = scene_with(&[
            (StandardPart::Cube, Transform::IDENTITY),
            (
                StandardPart::Cube,
                Transform::new(Vec3::X * 2.0, Quat::IDENTITY, Vec3::ONE),
            ),
        ]);
        let ph = s.phantoms(&mut a, &cube()).expect("ok");
        // 6 + 6 faces, the two facing each other give the same spot (merged), which is
        // free: between them there is exactly room for one cube.
        assert_eq!(ph.len(), 11);
        let between = ph
            .iter()
            .find(|p| (p.transform.translation - Vec3::X).length() < 1e-5)
            .expect("the gap");
        assert_eq!(between.attachments.len(), 2, "merged: {between:?}");
        // Closer together, the gap is too narrow for a cube.
        let s = scene_with(&[
            (StandardPart::Cube, Transform::IDENTITY),
            (
                StandardPart::Cube,
                Transform::new(Vec3::X * 1.5, Quat::IDENTITY, Vec3::ONE),
            ),
        ]);
        let ph = s.phantoms(&mut a, &cube()).expect("ok");
        assert!(
            ph.iter()
                .all(|p| p.transform.translation.x < 0.4 || p.transform.translation.x > 1.1)
        );
    }

    #[test]
    fn covered_face_is_occupied() {
        let mut a = assets();
        let mut s = scene_with(&[
            (StandardPart::Cube, Transform::IDENTITY),
            (
                StandardPart::Cube,
                Transform::new(Vec3::Y, Quat::IDENTITY, Vec3::ONE),
            ),
        ]);
        let faces = a
            .shape(&PartSource::Standard(StandardPart::Cube))
            .expect("cube")
            .faces
            .clone();
        let top = faces.iter().position(|f| f.normal.y > 0.9).expect("top") as u32;
        let bottom = faces
            .iter()
            .position(|f| f.normal.y < -0.9)
            .expect("bottom") as u32;
        s.connections.push(Connection {
            parent: 0,
            parent_face: top,
            child: 1,
            child_face: bottom,
            kind: ConnectionKind::Face,
        });
        let snap = Snapper::new(&s, &mut a).expect("ok");
        assert!(snap.is_occupied(0, top));
        assert!(snap.is_occupied(1, bottom));
        assert!(snap.floating().is_empty());
        let ph = snap.phantoms(&mut a, &cube()).expect("ok");
        assert_eq!(ph.len(), 10);
    }

    #[test]
    fn sphere_uses_its_bounding_box() {
        let mut a = assets();
        let s = scene_with(&[(StandardPart::Cube, Transform::IDENTITY)]);
        let ph = s
            .phantoms(
                &mut a,
                &NewPart::new(PartSource::Standard(StandardPart::Sphere)),
            )
            .expect("ok");
        assert_eq!(ph.len(), 6);
        // And a cube on a sphere: the sphere's virtual faces.
        let s = scene_with(&[(StandardPart::Sphere, Transform::IDENTITY)]);
        let ph = s.phantoms(&mut a, &cube()).expect("ok");
        assert_eq!(ph.len(), 6);
    }

    #[test]
    fn cone_offers_only_its_base() {
        let mut a = assets();
        let s = scene_with(&[(StandardPart::Cone, Transform::IDENTITY)]);
        let ph = s.phantoms(&mut a, &cube()).expect("ok");
        assert_eq!(ph.len(), 1);
        assert!((ph[0].transform.translation - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-5);
    }

    #[test]
    fn rotation_and_scale_are_kept() {
        let mut a = assets();
        let s = scene_with(&[(StandardPart::Cube, Transform::IDENTITY)]);
        let mut new = cube();
        new.rotation = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        new.scale = Vec3::new(2.0, 1.0, 1.0);
        let ph = s.phantoms(&mut a, &new).expect("ok");
        assert_eq!(ph.len(), 6);
        for p in &ph {
            assert_eq!(p.transform.rotation, new.rotation);
            assert_eq!(p.transform.scale, new.scale);
        }
        // Turned a quarter about Y, the long axis lies along Z: it sticks out 1 in Z.
        assert!(
            ph.iter()
                .any(|p| (p.transform.translation - Vec3::new(0.0, 0.0, 1.5)).length() < 1e-5)
        );
        assert!(
            ph.iter()
                .any(|p| (p.transform.translation - Vec3::new(1.0, 0.0, 0.0)).length() < 1e-5)
        );
    }

    #[test]
    fn missing_part_file_is_an_error_naming_it() {
        let mut a = assets();
        let mut s = scene_with(&[(StandardPart::Cube, Transform::IDENTITY)]);
        s.parts[0].source = PartSource::File("/nonexistent/gone.obj".into());
        let err = Snapper::new(&s, &mut a).expect_err("missing");
        let msg = err.to_string();
        assert!(msg.contains("gone.obj") && msg.contains("part 0"), "{msg}");
    }

    #[test]
    fn overlaps_and_floating() {
        let mut a = assets();
        let s = scene_with(&[
            (StandardPart::Cube, Transform::IDENTITY),
            (
                StandardPart::Cube,
                Transform::new(Vec3::X * 0.5, Quat::IDENTITY, Vec3::ONE),
            ),
            (
                StandardPart::Cube,
                Transform::new(Vec3::X * 1.0, Quat::IDENTITY, Vec3::ONE),
            ),
            (
                StandardPart::Sphere,
                Transform::new(Vec3::Y * 5.0, Quat::IDENTITY, Vec3::ONE),
            ),
        ]);
        let snap = Snapper::new(&s, &mut a).expect("ok");
        assert_eq!(snap.overlaps(), vec![(0, 1), (1, 2)]);
        assert_eq!(snap.floating(), vec![1, 2, 3]);
    }

    #[test]
    fn merger_finds_neighbours_across_cells() {
        let mut m = Merger::new(0.01);
        assert_eq!(m.find_or_insert(Vec3::new(0.0099, 0.0, 0.0), 0), None);
        assert_eq!(m.find_or_insert(Vec3::new(0.0101, 0.0, 0.0), 1), Some(0));
        assert_eq!(m.find_or_insert(Vec3::new(0.5, 0.0, 0.0), 2), None);
        // Either side of a cell border (cells of 0.04 centred on multiples of it).
        assert_eq!(m.find_or_insert(Vec3::new(0.0, -0.0195, 0.0195), 3), None);
        assert_eq!(
            m.find_or_insert(Vec3::new(0.0, -0.0205, 0.0205), 4),
            Some(3)
        );
        assert_eq!(m.find_or_insert(Vec3::new(0.0, -0.0305, 0.0305), 5), None);
        assert!(m.find_or_insert(Vec3::new(0.0, -0.021, 0.021), 6).is_some());
        // Two translations of one cell near a third: the earlier one answers.
        let mut m = Merger::new(0.01);
        assert_eq!(m.find_or_insert(Vec3::ZERO, 0), None);
        assert_eq!(m.find_or_insert(Vec3::new(0.015, 0.0, 0.0), 1), None);
        assert_eq!(m.find_or_insert(Vec3::new(0.008, 0.0, 0.0), 2), Some(0));
    }

    /// Turned to fit, a cone goes onto every face of a cube base first, pointing
    /// outward (on the side too), which the chosen rotation offers only on top.
    #[test]
    fn turned_to_fit_a_cone_points_outward_from_every_face() {
        let mut a = assets();
        let scene = scene_with(&[(StandardPart::Cube, Transform::IDENTITY)]);
        let snapper = Snapper::new(&scene, &mut a).expect("snapper");
        let cone = NewPart::new(PartSource::Standard(StandardPart::Cone));
        let chosen = snapper
            .phantoms_in(&mut a, &cone, Orient::Chosen)
            .expect("phantoms");
        let any = snapper
            .phantoms_in(&mut a, &cone, Orient::Any)
            .expect("phantoms");
        assert_eq!(chosen.len(), 1, "on top");
        assert_eq!(any.len(), 6, "one on each face: {any:?}");
        for p in &any {
            // The apex (+Y in the cone's frame) points away from the cube.
            let apex = p.transform.rotation * Vec3::Y;
            let out = p.transform.translation.normalize();
            assert!(apex.dot(out) > 0.999, "{p:?}");
            assert!(
                !snapper
                    .would_overlap(&mut a, &cone.source, &p.transform, None)
                    .expect("overlap test")
            );
        }
    }
}
