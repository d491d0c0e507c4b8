//! Flattening: a part's own lines plus, transformed, everything it references, down
//! to triangles and lines in the part's frame, wound by BFC, then one [`Mesh`].
//!
//! Each file is flattened once into a [`Flat`] in its own frame (LDU), with colours
//! kept relative ([`Col::Main`] for 16, [`Col::Edge`] for 24), and a parent copies its
//! children's flats through their matrices. So `stud.dat` is read and flattened once
//! however many bricks use it.
//!
//! **Winding.** A certified file's triangles are stored counter-clockwise seen from
//! the front (`CW` ones reversed). A reference whose matrix mirrors (`det < 0`) or
//! that follows `0 BFC INVERTNEXT` reverses its child's triangles (both: no change).
//! The result may be back-face culled only when every file down the tree is certified
//! and none of it is under `0 BFC NOCLIP`; otherwise the mesh is two-sided.
//!
//! **Studs.** What a reference to a stud primitive (`stud.dat`, `stud2.dat`, ...; see
//! [`stud_kind`]) adds is remembered as one run with the stud's placement, carried up
//! through every parent and into [`Mesh::studs`], so a renderer may draw a stud that
//! is a pixel wide with fewer triangles. A stud inside a stud is part of the outer run.

use crate::colors::ColorTable;
use crate::coords::vec_to_konstrukt;
use crate::parse::{Bfc, ColorCode, Command, EDGE_COLOR, MAIN_COLOR, Section, Winding};
use konstrukt_math::glam::{Affine3A, Mat3, Vec3};
use konstrukt_mesh::{
    ConditionalLine, DEFAULT_CREASE_DEGREES, EdgeLine, Mesh, Paint, StudKind, StudRun,
};

/// Where an element's colour comes from, relative to the file it is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Col {
    /// 16: the colour the file is placed with.
    Main,
    /// 24: the edge colour of the colour the file is placed with.
    Edge,
    /// A fixed colour code.
    Code(ColorCode),
    /// The edge colour of a fixed colour code.
    EdgeOf(ColorCode),
}

impl Col {
    pub(crate) fn of(code: ColorCode) -> Col {
        match code {
            MAIN_COLOR => Col::Main,
            EDGE_COLOR => Col::Edge,
            c => Col::Code(c),
        }
    }

    /// This colour, in a file placed with colour `parent`.
    fn inside(self, parent: Col) -> Col {
        match self {
            Col::Main => parent,
            Col::Edge => match parent {
                Col::Main | Col::Edge => Col::Edge,
                Col::Code(c) | Col::EdgeOf(c) => Col::EdgeOf(c),
            },
            fixed => fixed,
        }
    }

    fn paint(self, colors: &ColorTable) -> Paint {
        match self {
            Col::Main => Paint::Inherit,
            Col::Edge => Paint::InheritEdge,
            Col::Code(c) => Paint::Fixed(colors.rgba(c)),
            Col::EdgeOf(c) => Paint::Fixed(colors.edge_rgba(c)),
        }
    }
}

/// A file's geometry with every reference expanded, in the file's frame, LDU.
#[derive(Clone, Debug, Default)]
pub(crate) struct Flat {
    pub tris: Vec<[Vec3; 3]>,
    pub tri_cols: Vec<Col>,
    pub edges: Vec<[Vec3; 2]>,
    pub edge_cols: Vec<Col>,
    pub conds: Vec<[Vec3; 4]>,
    pub cond_cols: Vec<Col>,
    /// Every triangle is wound counter-clockwise seen from outside.
    pub certified: bool,
    /// The runs that came from stud primitives, in order.
    pub studs: Vec<FlatStud>,
}

/// What one placed stud primitive added to a [`Flat`]: ranges of its `tris`, `edges`
/// and `conds`, and the stud's placement in the flat's frame (LDU).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FlatStud {
    pub kind: StudKind,
    pub tris: [u32; 2],
    pub edges: [u32; 2],
    pub conds: [u32; 2],
    pub matrix: Mat3,
    pub translation: Vec3,
}

/// The kind of stud primitive a reference names (`stud.dat`, `8\stud.dat`,
/// `STUD2A.DAT`, ...), or `None` for any other file.
pub(crate) fn stud_kind(name: &str) -> Option<StudKind> {
    let name = name.to_ascii_lowercase().replace('\\', "/");
    let name = name.strip_prefix("p/").unwrap_or(&name);
    let name = name
        .strip_prefix("8/")
        .or_else(|| name.strip_prefix("48/"))
        .unwrap_or(name);
    let stem = name.strip_suffix(".dat")?;
    match stem {
        "stud" => Some(StudKind::Solid),
        s if s.starts_with("stud-logo") => Some(StudKind::Solid),
        "stud2" | "stud2a" => Some(StudKind::Hollow),
        s if s.starts_with("stud2-logo") => Some(StudKind::Hollow),
        "stud4" | "stud4a" => Some(StudKind::Tube),
        "stud3" | "stud3a" => Some(StudKind::Post),
        _ => None,
    }
}

impl Flat {
    /// Adds `child` placed with `m` and `t` in `color`; `stud` when the child is a stud
    /// primitive (all it adds becomes one run of that kind).
    fn add(
        &mut self,
        child: &Flat,
        color: Col,
        m: Mat3,
        t: Vec3,
        reverse: bool,
        stud: Option<StudKind>,
    ) {
        let base = [self.tris.len(), self.edges.len(), self.conds.len()].map(|n| n as u32);
        match stud {
            Some(kind) => self.studs.push(FlatStud {
                kind,
                tris: [base[0], base[0] + child.tris.len() as u32],
                edges: [base[1], base[1] + child.edges.len() as u32],
                conds: [base[2], base[2] + child.conds.len() as u32],
                matrix: m,
                translation: t,
            }),
            None => self.studs.extend(child.studs.iter().map(|s| FlatStud {
                kind: s.kind,
                tris: s.tris.map(|i| i + base[0]),
                edges: s.edges.map(|i| i + base[1]),
                conds: s.conds.map(|i| i + base[2]),
                matrix: m * s.matrix,
                translation: m * s.translation + t,
            })),
        }
        let p = |v: Vec3| m * v + t;
        self.tris.extend(child.tris.iter().map(|[a, b, c]| {
            if reverse {
                [p(*a), p(*c), p(*b)]
            } else {
                [p(*a), p(*b), p(*c)]
            }
        }));
        self.tri_cols
            .extend(child.tri_cols.iter().map(|c| c.inside(color)));
        self.edges.extend(child.edges.iter().map(|e| e.map(p)));
        self.edge_cols
            .extend(child.edge_cols.iter().map(|c| c.inside(color)));
        self.conds.extend(child.conds.iter().map(|e| e.map(p)));
        self.cond_cols
            .extend(child.cond_cols.iter().map(|c| c.inside(color)));
    }
}

/// Flattens one section. `children` gives, for each type-1 line in order, the child's
/// flat (`None`: missing, or not to be expanded here, as a model's placed parts).
pub(crate) fn flatten_section(section: &Section, children: &[Option<&Flat>]) -> Flat {
    let mut out = Flat::default();
    let mut certified = false;
    let mut clip = true;
    let mut two_sided = false;
    let mut winding = Winding::Ccw;
    let mut invert_next = false;
    let mut child_index = 0;
    let mut all_children_certified = true;
    for line in &section.lines {
        let cw = certified && winding == Winding::Cw;
        match &line.command {
            Command::Bfc(b) => match *b {
                Bfc::Certify(w) => {
                    certified = true;
                    winding = w.unwrap_or(Winding::Ccw);
                }
                Bfc::NoCertify => certified = false,
                Bfc::Winding(w) => winding = w,
                Bfc::Clip(w) => {
                    clip = true;
                    if let Some(w) = w {
                        winding = w;
                    }
                }
                Bfc::NoClip => clip = false,
                Bfc::InvertNext => invert_next = true,
            },
            Command::Reference(r) => {
                let child = children.get(child_index).copied().flatten();
                child_index += 1;
                if let Some(child) = child {
                    let m = r.placement.matrix;
                    let mirrored = m.determinant() < 0.0;
                    // An inverted stud is inside out: not a stud a renderer may
                    // redraw.
                    let stud = stud_kind(&r.name).filter(|_| !invert_next);
                    out.add(
                        child,
                        Col::of(r.color),
                        m.as_mat3(),
                        r.placement.translation.as_vec3(),
                        mirrored != invert_next,
                        stud,
                    );
                    all_children_certified &= child.certified || child.tris.is_empty();
                    two_sided |= !clip && !child.tris.is_empty();
                }
                invert_next = false;
            }
            Command::Triangle { color, points } => {
                let [a, b, c] = *points;
                out.tris.push(if cw { [a, c, b] } else { [a, b, c] });
                out.tri_cols.push(Col::of(*color));
                two_sided |= !clip;
                invert_next = false;
            }
            Command::Quad { color, points } => {
                let [a, b, c, d] = *points;
                if cw {
                    out.tris.push([a, c, b]);
                    out.tris.push([a, d, c]);
                } else {
                    out.tris.push([a, b, c]);
                    out.tris.push([a, c, d]);
                }
                out.tri_cols.extend([Col::of(*color); 2]);
                two_sided |= !clip;
                invert_next = false;
            }
            Command::Line { color, points } => {
                out.edges.push(*points);
                out.edge_cols.push(Col::of(*color));
            }
            Command::Optional { color, points } => {
                out.conds.push(*points);
                out.cond_cols.push(Col::of(*color));
            }
            Command::Blank | Command::Meta(_) | Command::Step => {}
        }
    }
    out.certified = (certified || section_has_no_own_triangles(section))
        && all_children_certified
        && !two_sided;
    out
}

/// Whether a section draws no triangles of its own (only references and lines): such a
/// file cannot make its parent two-sided by being uncertified.
fn section_has_no_own_triangles(section: &Section) -> bool {
    !section
        .lines
        .iter()
        .any(|l| matches!(l.command, Command::Triangle { .. } | Command::Quad { .. }))
}

/// Distance below which two corners count as one point when normals are smoothed:
/// 0.002 LDU, far below LDraw's precision (files give 3 or 4 decimals).
const WELD: f32 = 1e-4;

/// The flattened part as a konstrukt mesh: konstrukt units and frame, per-face colours
/// (empty when all inherit), lines, smooth normals across edges that are not type-2
/// lines and meet at less than [`DEFAULT_CREASE_DEGREES`], zero-area triangles
/// dropped.
pub(crate) fn to_mesh(flat: &Flat, colors: &ColorTable) -> Mesh {
    let tris: Vec<[Vec3; 3]> = flat.tris.iter().map(|t| t.map(vec_to_konstrukt)).collect();
    let paints: Vec<Paint> = if flat.tri_cols.iter().all(|c| *c == Col::Main) {
        Vec::new()
    } else {
        flat.tri_cols.iter().map(|c| c.paint(colors)).collect()
    };
    let hard: Vec<[Vec3; 2]> = flat.edges.iter().map(|e| e.map(vec_to_konstrukt)).collect();
    let (mut mesh, kept) =
        Mesh::from_triangles_kept(&tris, &paints, &hard, DEFAULT_CREASE_DEGREES, WELD);
    // Lines of zero length are dropped; `*_before[i]` is how many of the flat's first
    // `i` lines are kept, to carry the studs' ranges over.
    let conds: Vec<[Vec3; 4]> = flat.conds.iter().map(|p| p.map(vec_to_konstrukt)).collect();
    let edge_kept: Vec<bool> = hard.iter().map(|e| e[0] != e[1]).collect();
    let cond_kept: Vec<bool> = conds.iter().map(|p| p[0] != p[1]).collect();
    let kept_before = |kept: &[bool]| -> Vec<u32> {
        let mut out = vec![0u32];
        for &keep in kept {
            out.push(out[out.len() - 1] + keep as u32);
        }
        out
    };
    let edges_before = kept_before(&edge_kept);
    let conds_before = kept_before(&cond_kept);
    let tris_before = |i: u32| kept.partition_point(|&t| t < i as usize) as u32;
    mesh.studs = flat
        .studs
        .iter()
        .map(|s| StudRun {
            kind: s.kind,
            triangles: s.tris.map(tris_before),
            edges: s.edges.map(|i| edges_before[i as usize]),
            conditional_edges: s.conds.map(|i| conds_before[i as usize]),
            placement: placement_to_konstrukt(s.matrix, s.translation),
        })
        .filter(|r| !r.is_empty() && r.placement.is_finite())
        .collect();
    mesh.edges = hard
        .iter()
        .zip(&flat.edge_cols)
        .zip(&edge_kept)
        .filter(|(_, kept)| **kept)
        .map(|((e, c), _)| EdgeLine {
            ends: *e,
            paint: c.paint(colors),
        })
        .collect();
    mesh.conditional_edges = conds
        .iter()
        .zip(&flat.cond_cols)
        .zip(&cond_kept)
        .filter(|(_, kept)| **kept)
        .map(|((p, c), _)| ConditionalLine {
            ends: [p[0], p[1]],
            controls: [p[2], p[3]],
            paint: c.paint(colors),
        })
        .collect();
    mesh.cull_back_faces = flat.certified && !mesh.indices.is_empty();
    mesh
}

/// A placement in LDU and LDraw's frame as an affine map into konstrukt's frame:
/// `p ↦ S·(m·p + t)/20`, the primitive's own coordinates staying LDraw's.
fn placement_to_konstrukt(m: Mat3, t: Vec3) -> Affine3A {
    let to = |v: Vec3| vec_to_konstrukt(v);
    Affine3A::from_mat3_translation(
        Mat3::from_cols(to(m.x_axis), to(m.y_axis), to(m.z_axis)),
        to(t),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse_document;

    fn flat(text: &str, children: &[Option<&Flat>]) -> Flat {
        let doc = parse_document(text.as_bytes(), "t.dat")
            .expect("parses")
            .document;
        flatten_section(&doc.sections[0], children)
    }

    fn normal(t: &[Vec3; 3]) -> Vec3 {
        (t[1] - t[0]).cross(t[2] - t[0]).normalize()
    }

    #[test]
    fn colours_compose_through_references() {
        assert_eq!(Col::Main.inside(Col::Code(4)), Col::Code(4));
        assert_eq!(Col::Edge.inside(Col::Code(4)), Col::EdgeOf(4));
        assert_eq!(Col::Edge.inside(Col::Main), Col::Edge);
        assert_eq!(Col::Code(1).inside(Col::Code(4)), Col::Code(1));
        assert_eq!(Col::EdgeOf(1).inside(Col::Main), Col::EdgeOf(1));
    }

    #[test]
    fn cw_files_are_turned_to_ccw() {
        let ccw = flat("0 BFC CERTIFY CCW\n3 16 0 0 0 1 0 0 0 1 0\n", &[]);
        let cw = flat("0 BFC CERTIFY CW\n3 16 0 0 0 1 0 0 0 1 0\n", &[]);
        assert!(ccw.certified && cw.certified);
        assert!((normal(&ccw.tris[0]) - Vec3::Z).length() < 1e-6);
        assert!((normal(&cw.tris[0]) + Vec3::Z).length() < 1e-6);
        let none = flat("3 16 0 0 0 1 0 0 0 1 0\n", &[]);
        assert!(!none.certified);
    }

    #[test]
    fn mirrors_and_invertnext_reverse_children() {
        let child = flat("0 BFC CERTIFY CCW\n3 16 0 0 0 1 0 0 0 1 0\n", &[]);
        let parent = |refs: &str| flat(&format!("0 BFC CERTIFY CCW\n{refs}"), &[Some(&child)]);
        let plain = parent("1 16 0 0 0 1 0 0 0 1 0 0 0 1 c.dat\n");
        assert!((normal(&plain.tris[0]) - Vec3::Z).length() < 1e-6);
        // Mirrored in z: the triangle (in z = 0) keeps its corners, but a mirrored
        // part's outside is the mirror image of the original's, so its front is -Z.
        let mirror_z = parent("1 16 0 0 0 1 0 0 0 1 0 0 0 -1 c.dat\n");
        assert!(
            (normal(&mirror_z.tris[0]) + Vec3::Z).length() < 1e-6,
            "outward is now -Z"
        );
        let inverted = parent("0 BFC INVERTNEXT\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 c.dat\n");
        assert!((normal(&inverted.tris[0]) + Vec3::Z).length() < 1e-6);
        let both = parent("0 BFC INVERTNEXT\n1 16 0 0 0 1 0 0 0 1 0 0 0 -1 c.dat\n");
        assert!((normal(&both.tris[0]) - Vec3::Z).length() < 1e-6);
        assert!(plain.certified && both.certified);
    }

    #[test]
    fn an_uncertified_child_or_noclip_makes_the_part_two_sided() {
        let loose = flat("3 16 0 0 0 1 0 0 0 1 0\n", &[]);
        let p = flat(
            "0 BFC CERTIFY CCW\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 c.dat\n",
            &[Some(&loose)],
        );
        assert!(!p.certified);
        let noclip = flat(
            "0 BFC CERTIFY CCW\n0 BFC NOCLIP\n3 16 0 0 0 1 0 0 0 1 0\n",
            &[],
        );
        assert!(!noclip.certified);
    }

    #[test]
    fn stud_primitives_are_named_in_any_spelling() {
        assert_eq!(stud_kind("stud.dat"), Some(StudKind::Solid));
        assert_eq!(stud_kind("STUD.DAT"), Some(StudKind::Solid));
        assert_eq!(stud_kind("8\\stud.dat"), Some(StudKind::Solid));
        assert_eq!(stud_kind("p\\48\\stud-logo4.dat"), Some(StudKind::Solid));
        assert_eq!(stud_kind("stud2a.dat"), Some(StudKind::Hollow));
        assert_eq!(stud_kind("stud4.dat"), Some(StudKind::Tube));
        assert_eq!(stud_kind("stud3.dat"), Some(StudKind::Post));
        for other in [
            "stud10.dat",
            "studline.dat",
            "stud",
            "3001.dat",
            "s\\stud.dat.ldr",
            "",
        ] {
            assert_eq!(stud_kind(other), None, "{other}");
        }
    }

    /// A stud-like primitive: two triangles, an edge and a conditional line.
    const STUD: &str = "0 BFC CERTIFY CCW\n3 16 0 0 0 1 0 0 0 0 1\n3 16 1 0 0 1 0 1 0 0 1\n\
                        2 24 0 0 0 1 0 0\n5 24 0 0 0 0 1 0 1 0 0 1 0 1\n";

    #[test]
    fn studs_are_runs_carried_through_parents_with_their_placement() {
        let stud = flat(STUD, &[]);
        assert!(stud.studs.is_empty(), "a file does not tag itself");
        // A subpart with a triangle, then two studs (the second at x = 20).
        let sub_text = "0 BFC CERTIFY CCW\n3 16 0 0 0 0 0 1 0 1 0\n\
                        1 16 0 0 0 1 0 0 0 1 0 0 0 1 stud.dat\n\
                        1 16 20 0 0 1 0 0 0 1 0 0 0 1 STUD.DAT\n";
        let sub = flat(sub_text, &[Some(&stud), Some(&stud)]);
        assert_eq!(sub.tris.len(), 5);
        assert_eq!(sub.studs.len(), 2);
        assert_eq!(sub.studs[1].tris, [3, 5]);
        assert_eq!(sub.studs[1].edges, [1, 2]);
        assert_eq!(sub.studs[1].conds, [1, 2]);
        assert_eq!(sub.studs[1].translation, Vec3::new(20.0, 0.0, 0.0));
        // The part places the subpart turned a quarter about Y and moved up 24.
        let part = flat(
            "0 BFC CERTIFY CCW\n1 16 0 -24 0 0 0 1 0 1 0 -1 0 0 s\\sub.dat\n\
             0 BFC INVERTNEXT\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 stud.dat\n",
            &[Some(&sub), Some(&stud)],
        );
        assert_eq!(part.studs.len(), 2, "an inverted stud is not tagged");
        let s = part.studs[1];
        assert_eq!(s.tris, [3, 5]);
        assert_eq!(s.kind, StudKind::Solid);
        let at = s.matrix * Vec3::ZERO + s.translation;
        assert!((at - Vec3::new(0.0, -24.0, -20.0)).length() < 1e-5, "{at}");
        // Each run's triangles are the stud's, placed as the run says.
        for run in &part.studs {
            let placed = stud.tris[0].map(|p| run.matrix * p + run.translation);
            assert_eq!(part.tris[run.tris[0] as usize], placed);
        }

        // Into the mesh: a dropped degenerate triangle and a zero-length line before
        // a stud move its runs, and the placement is in konstrukt's frame.
        let model = flat(
            "0 BFC CERTIFY CCW\n3 16 0 0 0 1 0 0 2 0 0\n2 24 1 1 1 1 1 1\n\
             1 16 0 0 0 1 0 0 0 1 0 0 0 1 s\\sub.dat\n",
            &[Some(&sub)],
        );
        let mesh = to_mesh(&model, &ColorTable::default());
        assert_eq!(mesh.triangle_count(), 5);
        assert!(mesh.is_consistent());
        assert_eq!(mesh.studs.len(), 2);
        let run = mesh.studs[1];
        assert_eq!(run.triangles, [3, 5]);
        assert_eq!(run.edges, [1, 2]);
        assert_eq!(run.conditional_edges, [1, 2]);
        let corner = run.placement.transform_point3(Vec3::new(0.0, 0.0, 1.0));
        assert!((corner - vec_to_konstrukt(Vec3::new(20.0, 0.0, 1.0))).length() < 1e-6);
        let [a, _, _] = mesh.triangle(3);
        let ldraw_corners = stud.tris[0].map(|p| run.placement.transform_point3(p));
        assert!(ldraw_corners.iter().any(|c| (*c - a).length() < 1e-6));
    }
}
