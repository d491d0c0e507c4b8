//! Studs in sockets: the connectors of placed LDraw parts in world space, a hash of
//! their quantised positions, and which of them are engaged — a male and a female of
//! mating shape ([`Connector::mates`]) at one place with their axes the same way, as a
//! stud (at a brick's top, axis up) meets the socket above it (at the upper brick's
//! bottom, axis up); or, in a model, on one line with their lengths overlapping (a
//! pin deep in a Technic hole, an arm in a minifigure's shoulder).

use konstrukt_ldraw::{Caps, Connector, ConnectorKind, Gender, PartConnectors};
use konstrukt_math::Transform;
use konstrukt_math::glam::{Mat3, Vec3};
use rustc_hash::FxHashMap as HashMap;

/// Two connectors are at one place when no coordinate differs by more than this (a
/// fifth of an LDU; models place parts on whole LDU, their rounding is far smaller).
pub(crate) const POSITION_TOL: f32 = 0.01;
/// Axes are the same way when their unit vectors' dot product is at least `1 - this`.
const AXIS_TOL: f32 = 1e-3;
/// The hash's cell edge: one LDU.
const CELL: f32 = 0.05;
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
    /// Male or female.
    pub(crate) gender: Gender,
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
        group: None,
        slide: false,
    }
}

/// Whether two plugs (already known to fit by shape) are engaged: male and female, at
/// one place, axes the same way.
pub(crate) fn aligned(a: &Plug, b: &Plug) -> bool {
    a.gender != b.gender
        && (a.position - b.position).abs().max_element() <= POSITION_TOL
        && a.axis.dot(b.axis) >= 1.0 - AXIS_TOL
}

/// Along a line, plugs are hashed by stretches of this length (one stud, in units), so
/// that a column of a thousand sockets on one line is not searched whole.
const SPAN: f32 = 1.0;
/// The most stretches one plug is hashed in: a longer one (over 64 studs) is found
/// only along its first 64.
const MAX_SPANS: i32 = 64;

/// The line a plug lies on, as a hash key: its direction turned to point into the
/// positive half-space (quantised to a thousandth), the line's point nearest the
/// origin, and the stretches of [`SPAN`] along the line the plug covers (widened by
/// [`POSITION_TOL`]).
fn line_of(p: &Plug) -> Option<([i32; 3], Vec3, std::ops::RangeInclusive<i32>)> {
    let d = p.axis;
    let first = [d.x, d.y, d.z].into_iter().find(|c| c.abs() > 1e-3)?;
    let d = if first < 0.0 { -d } else { d };
    let foot = p.position - d * p.position.dot(d);
    let q = (d * 1000.0).round();
    let t0 = p.position.dot(d);
    let t1 = t0 + p.length * p.axis.dot(d);
    let lo = ((t0.min(t1) - POSITION_TOL) / SPAN).floor();
    let hi = ((t0.max(t1) + POSITION_TOL) / SPAN).floor();
    if !(lo.is_finite() && hi.is_finite()) || lo.abs() > 1e9 || hi.abs() > 1e9 {
        return None;
    }
    let (lo, hi) = (lo as i32, hi as i32);
    Some((
        [q.x as i32, q.y as i32, q.z as i32],
        foot,
        lo..=hi.min(lo + MAX_SPANS - 1),
    ))
}

/// Whether `a` and `b` lie on one line (parallel either way round, the lines within
/// [`POSITION_TOL`]) and their lengths overlap by more than [`POSITION_TOL`].
fn collinear_overlap(a: &Plug, b: &Plug) -> bool {
    if a.axis.dot(b.axis).abs() < 1.0 - AXIS_TOL {
        return false;
    }
    let d = b.position - a.position;
    let off = d - a.axis * d.dot(a.axis);
    if off.length() > POSITION_TOL {
        return false;
    }
    // Both along a's axis, from a's start.
    let (a0, a1) = (0.0f32, a.length);
    let s = d.dot(a.axis);
    let e = s + b.length * b.axis.dot(a.axis).signum();
    let (b0, b1) = (s.min(e), s.max(e));
    a1.min(b1) - a0.max(b0) > POSITION_TOL
}

/// The round connectors of `part` under `t`, as plugs of class `class_of(index)`.
pub(crate) fn world_plugs(
    part: &PartConnectors,
    t: &Transform,
    placed: u32,
    mut class_of: impl FnMut(&Connector) -> u32,
) -> Vec<Plug> {
    part.connectors
        .iter()
        .enumerate()
        .filter(|(_, c)| c.kind == ConnectorKind::Cyl && !c.sections.is_empty())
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
        class: 0,
        connector: 0,
        part: 0,
    };
    probe(a).mates(&probe(b)) && aligned(&plug(a, ta), &plug(b, tb))
}

/// The placed parts' plugs, hashed by position, with the engaged pairs among them.
#[derive(Debug, Default)]
pub(crate) struct Studs {
    /// Distinct connector shapes (probes).
    classes: Vec<Connector>,
    /// `fits[a * n + b]`: whether class `a` mates class `b`.
    fits: Vec<bool>,
    /// Every placed part's plugs, in part order, then connector order.
    pub(crate) plugs: Vec<Plug>,
    /// Plug indices by quantised position.
    cells: HashMap<[i32; 3], Vec<u32>>,
    /// Per plug: whether a plug of another part is engaged with it.
    pub(crate) engaged: Vec<bool>,
    /// Engaged pairs of plugs `(male, female)`, in the male's order.
    pub(crate) pairs: Vec<(u32, u32)>,
}

fn cell_of(p: Vec3) -> [i32; 3] {
    let k = (p / CELL).floor();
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
            for mut p in world_plugs(c, t, i as u32, |_| 0) {
                p.class = classes[p.connector as usize];
                s.plugs.push(p);
            }
        }
        let n = s.classes.len();
        s.fits = (0..n * n)
            .map(|k| s.classes[k / n].mates(&s.classes[k % n]))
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
            if a.gender != Gender::Male {
                continue;
            }
            let mut found = Vec::new();
            s.near(a.position, |j| {
                let b = &s.plugs[j as usize];
                if b.part != a.part && s.fit(a.class, b.class) && aligned(&a, b) {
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

    /// The second way connectors engage in a model: a male and a female of mating
    /// shape on one line (parallel axes, either way round, the lines within
    /// [`POSITION_TOL`]) whose lengths overlap, though they do not start at one place —
    /// a pin deep in a Technic hole, a minifig's arm in its shoulder, a hand on its
    /// wrist, a bar through a holder. Females are hashed by the line they lie on
    /// (direction and the line's point nearest the origin), and each male looks up its
    /// own line.
    fn engage_along_axes(&mut self) {
        let mut lines: HashMap<([i32; 3], [i32; 3], i32), Vec<u32>> = HashMap::default();
        for (j, p) in self.plugs.iter().enumerate() {
            if p.gender == Gender::Female
                && let Some((dir, foot, span)) = line_of(p)
            {
                for k in span {
                    lines
                        .entry((dir, cell_of(foot), k))
                        .or_default()
                        .push(j as u32);
                }
            }
        }
        let known: rustc_hash::FxHashSet<(u32, u32)> = self.pairs.iter().copied().collect();
        let mut more = Vec::new();
        for (i, a) in self.plugs.iter().enumerate() {
            if a.gender != Gender::Male {
                continue;
            }
            let Some((dir, foot, span)) = line_of(a) else {
                continue;
            };
            let lo = cell_of(foot - Vec3::splat(POSITION_TOL));
            let hi = cell_of(foot + Vec3::splat(POSITION_TOL));
            let mut found: Vec<u32> = Vec::new();
            for k in span {
                for x in lo[0]..=hi[0] {
                    for y in lo[1]..=hi[1] {
                        for z in lo[2]..=hi[2] {
                            if let Some(list) = lines.get(&(dir, [x, y, z], k)) {
                                found.extend(list);
                            }
                        }
                    }
                }
            }
            found.sort_unstable();
            found.dedup();
            for j in found {
                let b = &self.plugs[j as usize];
                if b.part != a.part
                    && !known.contains(&(i as u32, j))
                    && self.fit(a.class, b.class)
                    && collinear_overlap(a, b)
                {
                    more.push((i as u32, j));
                }
            }
        }
        for (i, j) in more {
            self.engaged[i as usize] = true;
            self.engaged[j as usize] = true;
            self.pairs.push((i, j));
        }
        self.pairs.sort_unstable();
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
        assert!(pairs(at(0.05, -0.5)).is_empty(), "beside the line");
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
}
