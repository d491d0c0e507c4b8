//! Studs in sockets: the connectors of placed LDraw parts in world space, a hash of
//! their quantised positions, and which of them are engaged ([`Connector::mates`] says
//! which shapes fit):
//!
//! - a male and a female round connector at one place with their axes the same way,
//!   as a stud (at a brick's top, axis up) meets the socket above it (at the upper
//!   brick's bottom, axis up); in a model, also with the axes up to 20° apart (a
//!   minifigure's raised arm, [`TILTED_COS`]);
//! - or, in a model, on one line with their lengths overlapping (a pin deep in a
//!   Technic hole, an arm in a minifigure's shoulder);
//! - a clip on one line with a bar, over a stretch of the bar of the clip's radius;
//! - two finger sets (hinge halves) on one line whose fingers interleave;
//! - two generic shapes (a tyre on its wheel, a tow ball in its socket) at one place.
//!
//! Only round connectors make phantoms; the others only join placed parts.
//!
//! "On one line" and "at one place" allow [`MODEL_TOL`] between the lines or places:
//! a loaded model's coordinates are its author's, and published ones are off by more
//! than float noise (the Space Shuttle's upright submodels are tilted 1° by their
//! positions only, its parts' matrices left square, which moves a connector by up to
//! 1.3 LDU off its partner's line).

use konstrukt_ldraw::{
    Caps, Connector, ConnectorKind, CylSection, Gender, PartConnectors, SectionShape,
};
use konstrukt_math::Transform;
use konstrukt_math::glam::{Mat3, Vec3};
use rustc_hash::FxHashMap as HashMap;

/// Two connectors are at one place when no coordinate differs by more than this (a
/// fifth of an LDU; models place parts on whole LDU, their rounding is far smaller).
pub(crate) const POSITION_TOL: f32 = 0.01;
/// Axes are the same way when their unit vectors' dot product is at least `1 - this`.
const AXIS_TOL: f32 = 1e-3;
/// How far apart (in units) the lines of an engaged pair along one line, or the places
/// of two generic connectors, may be: 1.5 LDU. Any two places a stud can take under a
/// socket grid are at least half a stud (10 LDU) apart, so this never joins a stud to
/// the wrong socket, and it is more than the worst error of the shared models (1.3
/// LDU).
pub(crate) const MODEL_TOL: f32 = 0.075;
/// At one place (within [`POSITION_TOL`]), a male and a female round connector of a
/// model engage with axes up to 20° apart (the cosine): a minifigure's shoulder socket
/// is tilted 9.8° in the torso, and files turn a raised arm about the body's x axis
/// instead, which leaves the arm's pin starting in its socket with its axis off by up
/// to twice that. Two connectors that start at one place that askew can only be one
/// in the other.
const TILTED_COS: f32 = 0.94;
/// The hash's cell edge: one LDU (cells centred on whole LDU: [`cell_of`]).
const CELL: f32 = 0.05;
/// The cell edge of the hash of lines (the lines' points nearest the origin): four
/// LDU, at least twice [`MODEL_TOL`], so a look-up spans two cells per axis at most.
const LINE_CELL: f32 = 0.2;
/// Positions beyond this (in units) are not hashed: no model is that large, and the
/// quantised key stays far inside `i32`.
const MAX_POSITION: f32 = 1.0e6;

/// One connector of a placed part (or of the part about to be placed), in world space.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Plug {
    /// Where its first section starts.
    pub(crate) position: Vec3,
    /// The unit vector its sections run along.
    pub(crate) axis: Vec3,
    /// How far its sections run (world units).
    pub(crate) length: f32,
    /// Male or female (fingers: the gender of the first finger).
    pub(crate) gender: Gender,
    /// A stud or socket, a clip, fingers or a generic shape.
    pub(crate) kind: ConnectorKind,
    /// Its shape class (an index into [`Studs`]' classes).
    pub(crate) class: u32,
    /// Its index in the part's [`PartConnectors::connectors`].
    pub(crate) connector: u32,
    /// The placed part's index in the snapper (unused for a new part's plugs).
    pub(crate) part: u32,
}

/// A connector stripped of where it is: what [`Connector::mates`] compares.
fn probe(c: &Connector) -> Connector {
    Connector {
        kind: c.kind,
        gender: c.gender,
        position: Vec3::ZERO,
        orientation: Mat3::IDENTITY,
        sections: c.sections.clone(),
        caps: Caps::One,
        id: None,
        group: c.group.clone(),
        slide: false,
        generic: c.generic.clone(),
    }
}

/// Whether two plugs (already known to fit by shape) are engaged: male and female, at
/// one place, axes the same way.
pub(crate) fn aligned(a: &Plug, b: &Plug) -> bool {
    a.gender != b.gender
        && (a.position - b.position).abs().max_element() <= POSITION_TOL
        && a.axis.dot(b.axis) >= 1.0 - AXIS_TOL
}

/// Whether two plugs (known to fit by shape) start at one place with axes the same
/// way within [`TILTED_COS`]: how a minifigure's arm sits in its shoulder in a model.
fn tilted(a: &Plug, b: &Plug) -> bool {
    a.gender != b.gender
        && (a.position - b.position).abs().max_element() <= POSITION_TOL
        && a.axis.dot(b.axis) >= TILTED_COS
}

/// Along a line, plugs are hashed by stretches of this length (one stud, in units), so
/// that a column of a thousand sockets on one line is not searched whole.
const SPAN: f32 = 1.0;
/// The most stretches one plug is hashed in: a longer one (over 64 studs) is found
/// only along its first 64.
const MAX_SPANS: i32 = 64;

/// The lines a plug lies on, as hash keys: the world axis its direction runs most
/// along (both, where two nearly tie: a 45° line), the line's point nearest the origin
/// (the same whichever way the axis points), and the stretches of [`SPAN`] of that
/// world coordinate the plug covers (widened by [`POSITION_TOL`]). Nothing of the key
/// is quantised from the direction itself, so two lines a hair apart in direction
/// (matrices written to three decimals) share their keys.
fn lines_of(p: &Plug) -> Vec<(u8, Vec3, std::ops::RangeInclusive<i32>)> {
    let d = p.axis;
    let foot = p.position - d * p.position.dot(d);
    let size = d.abs().to_array();
    let most = size.iter().copied().fold(0.0f32, f32::max);
    let mut out = Vec::new();
    for (k, &c) in size.iter().enumerate() {
        if c < most - 0.02 || c <= 0.0 {
            continue;
        }
        let t0 = p.position[k];
        let t1 = t0 + p.length * d[k];
        let lo = ((t0.min(t1) - POSITION_TOL) / SPAN).floor();
        let hi = ((t0.max(t1) + POSITION_TOL) / SPAN).floor();
        if !(lo.is_finite() && hi.is_finite() && foot.is_finite())
            || lo.abs() > 1e9
            || hi.abs() > 1e9
        {
            continue;
        }
        let (lo, hi) = (lo as i32, hi as i32);
        out.push((k as u8, foot, lo..=hi.min(lo + MAX_SPANS - 1)));
    }
    out
}

/// Whether `a` and `b` lie on one line: parallel either way round, `b`'s start within
/// [`MODEL_TOL`] of `a`'s line.
fn on_one_line(a: &Plug, b: &Plug) -> bool {
    if a.axis.dot(b.axis).abs() < 1.0 - AXIS_TOL {
        return false;
    }
    let d = b.position - a.position;
    (d - a.axis * d.dot(a.axis)).length() <= MODEL_TOL
}

/// Where the stretch `from..from + length` of `p` lies along `a`'s axis, measured from
/// `a`'s start: `(low, high)`.
fn along(a: &Plug, p: &Plug, from: f32, length: f32) -> (f32, f32) {
    let s = (p.position - a.position).dot(a.axis);
    let sign = p.axis.dot(a.axis).signum();
    let (u, v) = (s + sign * from, s + sign * (from + length));
    (u.min(v), u.max(v))
}

/// How much two stretches overlap (negative when apart).
fn overlap_of(a: (f32, f32), b: (f32, f32)) -> f32 {
    a.1.min(b.1) - a.0.max(b.0)
}

/// Whether `a` and `b` lie on one line ([`on_one_line`]) and their lengths overlap by
/// more than [`POSITION_TOL`].
fn collinear_overlap(a: &Plug, b: &Plug) -> bool {
    on_one_line(a, b) && overlap_of((0.0, a.length), along(a, b, 0.0, b.length)) > POSITION_TOL
}

/// A connector's sections in world lengths: `(start, length, section)` from the
/// plug's start, scaled as the plug is.
fn stretches<'a>(
    p: &Plug,
    class: &'a Connector,
) -> impl Iterator<Item = (f32, f32, &'a CylSection)> + 'a {
    let total = class.length();
    let scale = if total > 0.0 { p.length / total } else { 1.0 };
    let mut at = 0.0;
    class.sections.iter().map(move |s| {
        let start = at;
        at += s.length * scale;
        (start, s.length * scale, s)
    })
}

/// Whether a male round section fits a female one: the same radius, and round in
/// round or square, an axle in an axle hole or a round one (a Technic axle through a
/// brick's pin hole turns in it but holds it), otherwise the same shape; chamfers
/// (`L_`, `_L`) fit nothing.
fn sections_fit(m: &CylSection, f: &CylSection) -> bool {
    use SectionShape::{Axle, FlexNext, FlexPrev, Round, Square};
    let shapes = match (m.shape, f.shape) {
        (FlexNext | FlexPrev, _) | (_, FlexNext | FlexPrev) => false,
        (Round, Round | Square) | (Axle, Round) => true,
        (Axle, Axle) | (Square, Square) => true,
        _ => false,
    };
    shapes && (m.radius - f.radius).abs() <= 1e-4 * m.radius.abs().max(1.0)
}

/// Whether a male and a female round connector have sections that fit
/// ([`sections_fit`]), though maybe not their first ones: an axle through a round
/// brick, whose hole is round for a stud's length and then an axle's cross.
fn round_sections_fit(a: &Connector, b: &Connector) -> bool {
    let (male, female) = match (a.gender, b.gender) {
        (Gender::Male, Gender::Female) => (a, b),
        (Gender::Female, Gender::Male) => (b, a),
        _ => return false,
    };
    a.kind == ConnectorKind::Cyl
        && b.kind == ConnectorKind::Cyl
        && male
            .sections
            .iter()
            .any(|m| female.sections.iter().any(|f| sections_fit(m, f)))
}

/// Whether a male `a` and a female `b` round connector lie on one line with a male
/// section overlapping a female section it fits ([`sections_fit`]) by more than
/// [`POSITION_TOL`].
fn sections_meet(a: &Plug, a_class: &Connector, b: &Plug, b_class: &Connector) -> bool {
    if !on_one_line(a, b) {
        return false;
    }
    let female: Vec<((f32, f32), &CylSection)> = stretches(b, b_class)
        .map(|(start, length, s)| (along(a, b, start, length), s))
        .collect();
    stretches(a, a_class).any(|(start, length, m)| {
        female.iter().any(|&(range, f)| {
            sections_fit(m, f) && overlap_of((start, start + length), range) > POSITION_TOL
        })
    })
}

/// Whether the clip `clip` holds the bar `bar` (shapes known to fit): on one line,
/// and the clip's length overlaps a round stretch of the bar of the clip's radius.
fn clip_holds(bar: &Plug, bar_class: &Connector, clip: &Plug, clip_class: &Connector) -> bool {
    let Some(grip) = clip_class.sections.first() else {
        return false;
    };
    if !on_one_line(bar, clip) {
        return false;
    }
    let held = along(bar, clip, 0.0, clip.length);
    stretches(bar, bar_class).any(|(start, length, s)| {
        s.shape == SectionShape::Round
            && (s.radius - grip.radius).abs() <= 1e-4 * grip.radius.abs().max(1.0)
            && overlap_of((start, start + length), held) > POSITION_TOL
    })
}

/// Whether two finger sets (shapes known to fit) interleave: on one line, their
/// lengths overlapping, and no male finger of one overlapping a male finger of the
/// other by more than [`MODEL_TOL`]. Fingers alternate in gender from the plug's.
fn fingers_interleave(a: &Plug, a_class: &Connector, b: &Plug, b_class: &Connector) -> bool {
    if !on_one_line(a, b) || overlap_of((0.0, a.length), along(a, b, 0.0, b.length)) <= POSITION_TOL
    {
        return false;
    }
    let males = |p: &Plug, class: &Connector| -> Vec<(f32, f32)> {
        stretches(p, class)
            .enumerate()
            .filter(|(i, _)| (i % 2 == 0) == (p.gender == Gender::Male))
            .map(|(_, (start, length, _))| along(a, p, start, length))
            .collect()
    };
    let (ma, mb) = (males(a, a_class), males(b, b_class));
    !ma.iter()
        .any(|&x| mb.iter().any(|&y| overlap_of(x, y) > MODEL_TOL))
}

/// Whether two generic shapes (known to fit) are engaged: at one place (within
/// [`MODEL_TOL`]), their axes parallel either way round unless either may turn freely.
fn generics_meet(a: &Plug, a_class: &Connector, b: &Plug, b_class: &Connector) -> bool {
    let free = |c: &Connector| c.generic.as_ref().is_some_and(|g| g.free);
    (a.position - b.position).abs().max_element() <= MODEL_TOL
        && (free(a_class) || free(b_class) || a.axis.dot(b.axis).abs() >= 1.0 - AXIS_TOL)
}

/// The round connectors of `part` under `t`, as plugs of class `class_of(index)`:
/// what a new part snaps by.
pub(crate) fn world_plugs(
    part: &PartConnectors,
    t: &Transform,
    placed: u32,
    class_of: impl FnMut(&Connector) -> u32,
) -> Vec<Plug> {
    let mut out = placed_plugs(part, t, placed, class_of);
    out.retain(|p| p.kind == ConnectorKind::Cyl);
    out
}

/// Every usable connector of `part` under `t` (round ones, clips and fingers with
/// sections, generic shapes with their bounding), as plugs of class `class_of(index)`.
fn placed_plugs(
    part: &PartConnectors,
    t: &Transform,
    placed: u32,
    mut class_of: impl FnMut(&Connector) -> u32,
) -> Vec<Plug> {
    part.connectors
        .iter()
        .enumerate()
        .filter(|(_, c)| match c.kind {
            ConnectorKind::Generic => c.generic.is_some(),
            _ => !c.sections.is_empty(),
        })
        .filter_map(|(i, c)| {
            let position = t.transform_point(c.position);
            let run = t.transform_vector(c.axis() * c.length());
            let axis = t.transform_vector(c.axis()).normalize_or_zero();
            let length = run.length();
            let ok = position.is_finite()
                && position.abs().max_element() < MAX_POSITION
                && axis != Vec3::ZERO
                && length.is_finite();
            ok.then(|| Plug {
                position,
                axis,
                length,
                gender: c.gender,
                kind: c.kind,
                class: class_of(c),
                connector: i as u32,
                part: placed,
            })
        })
        .collect()
}

/// Whether connector `a` of a part under `ta` and connector `b` of another under `tb`
/// are engaged (see the module docs).
pub(crate) fn engaged(a: &Connector, ta: &Transform, b: &Connector, tb: &Transform) -> bool {
    let plug = |c: &Connector, t: &Transform| Plug {
        position: t.transform_point(c.position),
        axis: t.transform_vector(c.axis()).normalize_or_zero(),
        length: 0.0,
        gender: c.gender,
        kind: c.kind,
        class: 0,
        connector: 0,
        part: 0,
    };
    a.kind == ConnectorKind::Cyl
        && b.kind == ConnectorKind::Cyl
        && probe(a).mates(&probe(b))
        && aligned(&plug(a, ta), &plug(b, tb))
}

/// The placed parts' plugs, hashed by position, with the engaged pairs among them.
#[derive(Debug, Default)]
pub(crate) struct Studs {
    /// Distinct connector shapes (probes).
    classes: Vec<Connector>,
    /// `fits[a * n + b]`: whether class `a` mates class `b`.
    fits: Vec<bool>,
    /// `fits_along[a * n + b]`: whether class `a` may engage class `b` along one
    /// line: [`Studs::fits`], or for round connectors some sections that fit
    /// ([`sections_fit`]).
    fits_along: Vec<bool>,
    /// Every placed part's plugs, in part order, then connector order.
    pub(crate) plugs: Vec<Plug>,
    /// Plug indices by quantised position.
    cells: HashMap<[i32; 3], Vec<u32>>,
    /// Per plug: whether a plug of another part is engaged with it.
    pub(crate) engaged: Vec<bool>,
    /// Engaged pairs of plugs `(male, female)`, in the male's order.
    pub(crate) pairs: Vec<(u32, u32)>,
}

/// The cell of `p`. Cells are centred on whole LDU, where connectors lie, so a look-up
/// within [`POSITION_TOL`] of one visits one cell, not the eight around a corner.
fn cell_of(p: Vec3) -> [i32; 3] {
    let k = (p / CELL + 0.5).floor();
    [k.x as i32, k.y as i32, k.z as i32]
}

impl Studs {
    /// The class of a connector's shape, added if new.
    fn intern(&mut self, c: &Connector) -> u32 {
        let p = probe(c);
        if let Some(i) = self.classes.iter().position(|k| *k == p) {
            return i as u32;
        }
        self.classes.push(p);
        (self.classes.len() - 1) as u32
    }

    /// The plugs of every part (`parts[i]` the connectors and transform of placed part
    /// `i`, `None` for a part that has none), hashed, with their engaged pairs.
    pub(crate) fn new<'a>(
        parts: impl Iterator<Item = Option<(&'a PartConnectors, &'a Transform)>>,
    ) -> Self {
        let mut s = Studs::default();
        // A model places the same few parts many times: their classes once per part.
        let mut interned: HashMap<*const PartConnectors, Vec<u32>> = HashMap::default();
        for (i, part) in parts.enumerate() {
            let Some((c, t)) = part else { continue };
            let classes = match interned.entry(std::ptr::from_ref(c)) {
                std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::hash_map::Entry::Vacant(e) => {
                    e.insert(c.connectors.iter().map(|k| s.intern(k)).collect())
                }
            };
            for mut p in placed_plugs(c, t, i as u32, |_| 0) {
                p.class = classes[p.connector as usize];
                s.plugs.push(p);
            }
        }
        let n = s.classes.len();
        s.fits = (0..n * n)
            .map(|k| s.classes[k / n].mates(&s.classes[k % n]))
            .collect();
        s.fits_along = (0..n * n)
            .map(|k| {
                let (a, b) = (&s.classes[k / n], &s.classes[k % n]);
                s.fits[k] || round_sections_fit(a, b)
            })
            .collect();
        for (i, p) in s.plugs.iter().enumerate() {
            s.cells
                .entry(cell_of(p.position))
                .or_default()
                .push(i as u32);
        }
        s.engaged = vec![false; s.plugs.len()];
        for i in 0..s.plugs.len() {
            let a = s.plugs[i];
            if a.gender != Gender::Male || a.kind != ConnectorKind::Cyl {
                continue;
            }
            let mut found = Vec::new();
            s.near(a.position, |j| {
                let b = &s.plugs[j as usize];
                if b.part != a.part
                    && b.kind == ConnectorKind::Cyl
                    && s.fit(a.class, b.class)
                    && (aligned(&a, b) || tilted(&a, b))
                {
                    found.push(j);
                }
            });
            found.sort_unstable();
            for j in found {
                s.engaged[i] = true;
                s.engaged[j as usize] = true;
                s.pairs.push((i as u32, j));
            }
        }
        s.engage_along_axes();
        s
    }

    /// The other ways connectors engage in a model, along a line: a male and a female
    /// round connector of mating shape on one line ([`on_one_line`]) whose lengths
    /// overlap, though they do not start at one place — a pin deep in a Technic hole,
    /// a minifig's arm in its shoulder, a hand on its wrist, a bar through a holder; a
    /// clip on a bar; two finger sets that interleave. Then generic shapes at one
    /// place. Females, clips and fingers are hashed by the line they lie on (direction
    /// and the line's point nearest the origin), and each male or finger set looks up
    /// its own line.
    fn engage_along_axes(&mut self) {
        let takes = |p: &Plug| match p.kind {
            ConnectorKind::Cyl => p.gender == Gender::Female,
            ConnectorKind::Clip | ConnectorKind::Finger => true,
            ConnectorKind::Generic => false,
        };
        let seeks = |p: &Plug| match p.kind {
            ConnectorKind::Cyl => p.gender == Gender::Male,
            ConnectorKind::Finger => true,
            ConnectorKind::Clip | ConnectorKind::Generic => false,
        };
        let line_cell = |p: Vec3| {
            let k = (p / LINE_CELL).floor();
            [k.x as i32, k.y as i32, k.z as i32]
        };
        let mut lines: HashMap<(u8, [i32; 3], i32), Vec<u32>> = HashMap::default();
        for (j, p) in self.plugs.iter().enumerate() {
            if !takes(p) {
                continue;
            }
            for (axis, foot, span) in lines_of(p) {
                for k in span {
                    lines
                        .entry((axis, line_cell(foot), k))
                        .or_default()
                        .push(j as u32);
                }
            }
        }
        let known: rustc_hash::FxHashSet<(u32, u32)> = self.pairs.iter().copied().collect();
        let mut more = Vec::new();
        for (i, a) in self.plugs.iter().enumerate() {
            if !seeks(a) {
                continue;
            }
            let mut found: Vec<u32> = Vec::new();
            for (axis, foot, span) in lines_of(a) {
                let lo = line_cell(foot - Vec3::splat(MODEL_TOL));
                let hi = line_cell(foot + Vec3::splat(MODEL_TOL));
                for k in span {
                    for x in lo[0]..=hi[0] {
                        for y in lo[1]..=hi[1] {
                            for z in lo[2]..=hi[2] {
                                if let Some(list) = lines.get(&(axis, [x, y, z], k)) {
                                    found.extend(list);
                                }
                            }
                        }
                    }
                }
            }
            found.sort_unstable();
            found.dedup();
            for j in found {
                let b = &self.plugs[j as usize];
                let n = self.classes.len();
                let fits = self
                    .fits_along
                    .get(a.class as usize * n + b.class as usize)
                    .copied()
                    .unwrap_or(false);
                if b.part == a.part || known.contains(&(i as u32, j)) || !fits {
                    continue;
                }
                let (ca, cb) = (
                    &self.classes[a.class as usize],
                    &self.classes[b.class as usize],
                );
                let engaged = match (a.kind, b.kind) {
                    (ConnectorKind::Cyl, ConnectorKind::Cyl) => {
                        if self.fit(a.class, b.class) {
                            collinear_overlap(a, b)
                        } else {
                            sections_meet(a, ca, b, cb)
                        }
                    }
                    (ConnectorKind::Cyl, ConnectorKind::Clip) => clip_holds(a, ca, b, cb),
                    // Each pair once: from the earlier set.
                    (ConnectorKind::Finger, ConnectorKind::Finger) => {
                        (i as u32) < j && fingers_interleave(a, ca, b, cb)
                    }
                    _ => false,
                };
                if engaged {
                    more.push((i as u32, j));
                }
            }
        }
        more.extend(self.engage_generics());
        for (i, j) in more {
            self.engaged[i as usize] = true;
            self.engaged[j as usize] = true;
            self.pairs.push((i, j));
        }
        self.pairs.sort_unstable();
    }

    /// Generic shapes of mating kind at one place ([`generics_meet`]), as `(male,
    /// female)` pairs. Males look up females hashed by position.
    fn engage_generics(&self) -> Vec<(u32, u32)> {
        let cell = |p: Vec3| {
            let k = (p / LINE_CELL).floor();
            [k.x as i32, k.y as i32, k.z as i32]
        };
        let mut females: HashMap<[i32; 3], Vec<u32>> = HashMap::default();
        for (j, p) in self.plugs.iter().enumerate() {
            if p.kind == ConnectorKind::Generic && p.gender == Gender::Female {
                females.entry(cell(p.position)).or_default().push(j as u32);
            }
        }
        let mut out = Vec::new();
        if females.is_empty() {
            return out;
        }
        for (i, a) in self.plugs.iter().enumerate() {
            if a.kind != ConnectorKind::Generic || a.gender != Gender::Male {
                continue;
            }
            let lo = cell(a.position - Vec3::splat(MODEL_TOL));
            let hi = cell(a.position + Vec3::splat(MODEL_TOL));
            let mut found = Vec::new();
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        found.extend(females.get(&[x, y, z]).into_iter().flatten());
                    }
                }
            }
            found.sort_unstable();
            for j in found {
                let b = &self.plugs[j as usize];
                let (ca, cb) = (
                    &self.classes[a.class as usize],
                    &self.classes[b.class as usize],
                );
                if b.part != a.part && self.fit(a.class, b.class) && generics_meet(a, ca, b, cb) {
                    out.push((i as u32, j));
                }
            }
        }
        out
    }

    /// Whether classes `a` and `b` mate.
    pub(crate) fn fit(&self, a: u32, b: u32) -> bool {
        let n = self.classes.len();
        self.fits
            .get(a as usize * n + b as usize)
            .copied()
            .unwrap_or(false)
    }

    /// For a connector of a new part: which of the placed classes it mates.
    pub(crate) fn fits_of(&self, c: &Connector) -> Vec<bool> {
        let p = probe(c);
        self.classes.iter().map(|k| p.mates(k)).collect()
    }

    /// Calls `f` with every plug within [`POSITION_TOL`] of cells around `p` (a
    /// superset of the plugs at `p`; the caller checks [`aligned`]).
    pub(crate) fn near(&self, p: Vec3, mut f: impl FnMut(u32)) {
        if !p.is_finite() || p.abs().max_element() >= MAX_POSITION {
            return;
        }
        let lo = cell_of(p - Vec3::splat(POSITION_TOL));
        let hi = cell_of(p + Vec3::splat(POSITION_TOL));
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    if let Some(list) = self.cells.get(&[x, y, z]) {
                        list.iter().copied().for_each(&mut f);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_ldraw::{CylSection, SectionShape};

    fn cyl(gender: Gender, y: f32) -> Connector {
        Connector {
            kind: ConnectorKind::Cyl,
            gender,
            position: Vec3::new(0.5, y, 0.5),
            orientation: Mat3::IDENTITY,
            sections: vec![CylSection {
                shape: SectionShape::Round,
                radius: 0.3,
                length: 0.2,
            }],
            caps: Caps::One,
            id: None,
            group: None,
            slide: false,
            generic: None,
        }
    }

    fn part(cs: Vec<Connector>) -> PartConnectors {
        PartConnectors {
            connectors: cs,
            covered: true,
            warnings: Vec::new(),
        }
    }

    #[test]
    fn a_stud_under_a_socket_is_engaged_and_a_shifted_one_is_not() {
        let brick = part(vec![cyl(Gender::Male, 0.0), cyl(Gender::Female, -1.2)]);
        let low = Transform::IDENTITY;
        let up = Transform::new(
            Vec3::Y * 1.2,
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::ONE,
        );
        let s = Studs::new([Some((&brick, &low)), Some((&brick, &up))].into_iter());
        assert_eq!(s.plugs.len(), 4);
        assert_eq!(s.pairs, vec![(0, 3)]);
        assert_eq!(s.engaged, vec![true, false, false, true]);
        // A hair beside (within the tolerance) still engages; a tenth of a unit does not.
        for (dx, want) in [(0.004, 1), (0.1, 0)] {
            let up = Transform::new(
                Vec3::new(dx, 1.2, 0.0),
                konstrukt_math::glam::Quat::IDENTITY,
                Vec3::ONE,
            );
            let s = Studs::new([Some((&brick, &low)), Some((&brick, &up))].into_iter());
            assert_eq!(s.pairs.len(), want, "dx {dx}");
        }
        // Upside down, the axes point opposite ways: no engagement.
        let flipped = Transform::new(
            Vec3::Y * 1.2,
            konstrukt_math::glam::Quat::from_rotation_x(std::f32::consts::PI),
            Vec3::ONE,
        );
        let s = Studs::new([Some((&brick, &low)), Some((&brick, &flipped))].into_iter());
        assert!(s.pairs.is_empty());
        assert!(engaged(
            &brick.connectors[0],
            &low,
            &brick.connectors[1],
            &up
        ));
        assert!(!engaged(
            &brick.connectors[0],
            &low,
            &brick.connectors[0],
            &up
        ));
    }

    /// A pin two units long pushed half way through a hole one unit long engages
    /// though they do not start at one place; beside the hole's line, or past its
    /// end, it does not.
    #[test]
    fn a_pin_deep_in_a_hole_is_engaged_along_the_axis() {
        let long = |gender: Gender, length: f32| Connector {
            sections: vec![CylSection {
                shape: SectionShape::Round,
                radius: 0.3,
                length,
            }],
            ..cyl(gender, 0.0)
        };
        let pin = part(vec![long(Gender::Male, 2.0)]);
        let hole = part(vec![long(Gender::Female, 1.0)]);
        let at = |x: f32, y: f32| {
            Transform::new(
                Vec3::new(x, y, 0.0),
                konstrukt_math::glam::Quat::IDENTITY,
                Vec3::ONE,
            )
        };
        let pairs = |pin_at: Transform| {
            let beam = at(0.0, 0.0);
            Studs::new([Some((&hole, &beam)), Some((&pin, &pin_at))].into_iter()).pairs
        };
        assert_eq!(pairs(at(0.0, -0.5)), vec![(1, 0)], "half way in");
        assert_eq!(
            pairs(at(0.0, 0.9)),
            vec![(1, 0)],
            "a tenth of its length in"
        );
        assert!(
            pairs(at(0.0, 1.0 + 2.0 * POSITION_TOL)).is_empty(),
            "past the end"
        );
        assert!(
            pairs(at(0.0, -2.0 - 2.0 * POSITION_TOL)).is_empty(),
            "short of it"
        );
        // A model's placement error (up to [`MODEL_TOL`] off the line) still engages;
        // twice that, well short of the 10 LDU to the next place a pin can be, does
        // not.
        assert_eq!(
            pairs(at(0.05, -0.5)),
            vec![(1, 0)],
            "an LDU beside the line"
        );
        assert!(
            pairs(at(2.0 * MODEL_TOL, -0.5)).is_empty(),
            "beside the line"
        );
    }

    #[test]
    fn the_hash_finds_plugs_across_cell_borders() {
        let brick = part(vec![cyl(Gender::Male, 0.0)]);
        let t = Transform::new(
            Vec3::splat(0.05 - 1e-4),
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::ONE,
        );
        let s = Studs::new([Some((&brick, &t))].into_iter());
        let mut hits = Vec::new();
        s.near(Vec3::new(0.55, 0.05, 0.55) + Vec3::splat(0.004), |i| {
            hits.push(i)
        });
        assert_eq!(hits, vec![0]);
        s.near(Vec3::splat(f32::NAN), |_| panic!("no plug at NaN"));
    }

    fn at_x(x: f32) -> Transform {
        Transform::new(
            Vec3::new(x, 0.0, 0.0),
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::ONE,
        )
    }

    fn round(radius: f32, length: f32) -> CylSection {
        CylSection {
            shape: SectionShape::Round,
            radius,
            length,
        }
    }

    /// A connector along +X starting at the origin.
    fn along_x(kind: ConnectorKind, gender: Gender, sections: Vec<CylSection>) -> Connector {
        Connector {
            kind,
            gender,
            position: Vec3::ZERO,
            orientation: Mat3::from_quat(konstrukt_math::glam::Quat::from_rotation_arc(
                Vec3::Y,
                Vec3::X,
            )),
            sections,
            ..cyl(gender, 0.0)
        }
    }

    fn pairs_of(a: &PartConnectors, ta: Transform, b: &PartConnectors, tb: Transform) -> usize {
        Studs::new([Some((a, &ta)), Some((b, &tb))].into_iter())
            .pairs
            .len()
    }

    /// A clip 0.4 long (8 LDU) of radius 0.2 on a bar whose first 0.5 are thicker
    /// (radius 0.3) and whose next 2 have the clip's radius: it holds the bar over the
    /// thin stretch (0.5 to 2.5 along it), either way round, and not past its end, on
    /// the thick stretch, nor a stud's width beside it.
    #[test]
    fn a_clip_holds_a_bar_of_its_radius_along_the_thin_stretch() {
        let bar = part(vec![along_x(
            ConnectorKind::Cyl,
            Gender::Male,
            vec![round(0.3, 0.5), round(0.2, 2.0)],
        )]);
        let clip = part(vec![along_x(
            ConnectorKind::Clip,
            Gender::Female,
            vec![round(0.2, 0.4)],
        )]);
        let hold = |x: f32| pairs_of(&bar, at_x(0.0), &clip, at_x(x));
        for (x, want, why) in [
            (1.0, 1, "in the middle"),
            (0.2, 1, "half on the thin stretch"),
            (2.3, 1, "half off the end"),
            (-0.1, 0, "on the thick stretch"),
            (2.5 + 2.0 * POSITION_TOL, 0, "past the end"),
        ] {
            assert_eq!(hold(x), want, "clip at {x}: {why}");
        }
        // Turned end for end, the clip still holds it.
        let flipped = Transform::new(
            Vec3::new(1.4, 0.0, 0.0),
            konstrukt_math::glam::Quat::from_rotation_z(std::f32::consts::PI),
            Vec3::ONE,
        );
        assert_eq!(pairs_of(&bar, at_x(0.0), &clip, flipped), 1);
        let beside = Transform::new(
            Vec3::new(1.0, 2.0 * MODEL_TOL, 0.0),
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::ONE,
        );
        assert_eq!(pairs_of(&bar, at_x(0.0), &clip, beside), 0, "beside");
        // A clip of another radius does not.
        let wide = part(vec![along_x(
            ConnectorKind::Clip,
            Gender::Female,
            vec![round(0.3, 0.4)],
        )]);
        assert_eq!(pairs_of(&bar, at_x(0.0), &wide, at_x(1.0)), 0);
    }

    /// A hinge: one half has fingers F 0.9, M 0.2, F 0.9 (a gap, a finger, a gap, as
    /// 3937's `seq=18 4 18`), the other M 0.9, F 0.2, M 0.9 (3938). On a common axis
    /// they interleave, at any turn about it; shifted along it by 0.2 their fingers
    /// collide; a single finger M 0.2 (4593 in 4592) sits in a gap, not on a finger.
    #[test]
    fn hinge_fingers_interleave_at_any_angle_and_not_when_they_collide() {
        let fingers = |gender: Gender, seq: &[f32]| {
            part(vec![along_x(
                ConnectorKind::Finger,
                gender,
                seq.iter().map(|&l| round(0.2, l)).collect(),
            )])
        };
        let base = fingers(Gender::Female, &[0.9, 0.2, 0.9]);
        let top = fingers(Gender::Male, &[0.9, 0.2, 0.9]);
        let turned = |x: f32, angle: f32| {
            Transform::new(
                Vec3::new(x, 0.0, 0.0),
                konstrukt_math::glam::Quat::from_rotation_x(angle),
                Vec3::ONE,
            )
        };
        for angle in [0.0, 0.7, 2.0] {
            assert_eq!(pairs_of(&base, at_x(0.0), &top, turned(0.0, angle)), 1);
        }
        assert_eq!(
            pairs_of(&base, at_x(0.0), &top, at_x(0.2)),
            0,
            "fingers collide"
        );
        assert_eq!(
            pairs_of(&base, at_x(0.0), &base, at_x(0.0)),
            0,
            "gaps meet gaps"
        );
        let stick = fingers(Gender::Male, &[0.2]);
        assert_eq!(
            pairs_of(&top, at_x(0.0), &stick, at_x(0.9)),
            1,
            "in the gap"
        );
        assert_eq!(
            pairs_of(&top, at_x(0.0), &stick, at_x(0.0)),
            0,
            "on a finger"
        );
        assert_eq!(pairs_of(&base, at_x(0.0), &stick, at_x(0.3)), 1, "in a gap");
        assert_eq!(
            pairs_of(&base, at_x(0.0), &stick, at_x(0.9)),
            0,
            "on its finger"
        );
        assert_eq!(
            pairs_of(&top, at_x(0.0), &stick, at_x(2.5)),
            0,
            "past the end"
        );
    }

    /// A tyre on its wheel: generic shapes of one group at one place engage, not 2
    /// LDU apart nor with the axes across (neither turns freely).
    #[test]
    fn a_tyre_meets_its_wheel_at_one_place() {
        let generic = |gender: Gender, group: &str| {
            part(vec![Connector {
                kind: ConnectorKind::Generic,
                sections: Vec::new(),
                group: Some(group.into()),
                generic: Some(konstrukt_ldraw::Generic {
                    bounding: konstrukt_ldraw::Bounding::Cylinder {
                        radius: 0.4,
                        length: 0.15,
                    },
                    match_size: false,
                    free: false,
                }),
                ..along_x(ConnectorKind::Generic, gender, Vec::new())
            }])
        };
        let wheel = generic(Gender::Male, "rim8_6");
        let tyre = generic(Gender::Female, "rim8_6");
        assert_eq!(pairs_of(&wheel, at_x(0.0), &tyre, at_x(0.0)), 1);
        assert_eq!(pairs_of(&wheel, at_x(0.0), &tyre, at_x(0.01)), 1);
        assert_eq!(
            pairs_of(&wheel, at_x(0.0), &tyre, at_x(0.1)),
            0,
            "2 LDU apart"
        );
        let across = Transform::new(
            Vec3::ZERO,
            konstrukt_math::glam::Quat::from_rotation_z(std::f32::consts::FRAC_PI_2),
            Vec3::ONE,
        );
        assert_eq!(pairs_of(&wheel, at_x(0.0), &tyre, across), 0, "across");
        let other = generic(Gender::Female, "rim");
        assert_eq!(pairs_of(&wheel, at_x(0.0), &other, at_x(0.0)), 0, "group");
    }

    /// A minifigure's raised arm: the pin starts in the shoulder socket, its axis 8°
    /// off the socket's: engaged; 30° off, or the pin a tenth of a unit away, not.
    #[test]
    fn a_pin_at_its_socket_engages_a_little_askew() {
        let pin = part(vec![along_x(
            ConnectorKind::Cyl,
            Gender::Male,
            vec![round(0.25, 0.1)],
        )]);
        let socket = part(vec![along_x(
            ConnectorKind::Cyl,
            Gender::Female,
            vec![round(0.25, 0.1), round(0.3, 0.25)],
        )]);
        let askew = |degrees: f32, y: f32| {
            Transform::new(
                Vec3::new(0.0, y, 0.0),
                konstrukt_math::glam::Quat::from_rotation_z(degrees.to_radians()),
                Vec3::ONE,
            )
        };
        assert_eq!(pairs_of(&socket, at_x(0.0), &pin, askew(8.0, 0.0)), 1);
        assert_eq!(pairs_of(&socket, at_x(0.0), &pin, askew(30.0, 0.0)), 0);
        assert_eq!(pairs_of(&socket, at_x(0.0), &pin, askew(8.0, 0.1)), 0);
    }

    /// Two lines a hair apart in direction, far from the origin (a spear in a
    /// minifigure's hand, their matrices written to three decimals): the clip holds
    /// the bar, though their directions round differently at a thousandth.
    #[test]
    fn lines_a_hair_apart_in_direction_are_one_line() {
        let dir = |d: Vec3| {
            Mat3::from_quat(konstrukt_math::glam::Quat::from_rotation_arc(
                Vec3::Y,
                d.normalize(),
            ))
        };
        let clip = part(vec![Connector {
            orientation: dir(Vec3::new(0.0861, 0.9630, 0.2554)),
            ..along_x(ConnectorKind::Clip, Gender::Female, vec![round(0.2, 0.55)])
        }]);
        let bar = part(vec![Connector {
            orientation: dir(Vec3::new(-0.0871, -0.9629, -0.2553)),
            ..along_x(ConnectorKind::Cyl, Gender::Male, vec![round(0.2, 5.0)])
        }]);
        let far = Transform::new(
            Vec3::new(39.0, 2.0, -6.0),
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::ONE,
        );
        // The bar starts 3 units up the clip's axis and runs back down through it.
        let up = Vec3::new(0.0861, 0.9630, 0.2554).normalize() * 3.0;
        let bar_at = Transform::new(
            far.translation + up,
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::ONE,
        );
        assert_eq!(pairs_of(&clip, far, &bar, bar_at), 1);
        let aside = Transform::new(
            bar_at.translation + Vec3::X * 2.0 * MODEL_TOL,
            konstrukt_math::glam::Quat::IDENTITY,
            Vec3::ONE,
        );
        assert_eq!(pairs_of(&clip, far, &bar, aside), 0);
    }
}
