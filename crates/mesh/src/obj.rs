//! Loading Wavefront OBJ files through tobj, with every problem reported by line.
//!
//! The loader works in two steps. First our own pass reads the text line by line:
//! it refuses binary data, non-finite numbers and bad face indices with the line they
//! are on, counts triangles against the limit, applies `w` coordinates, drops what a
//! part does not use (materials, lines, points, vertex colours, comments), and writes a
//! clean copy. Then tobj triangulates and de-duplicates the clean copy into a single
//! index per vertex. tobj alone reports no line numbers and treats some legal files
//! (vertex colours on some vertices only, trailing comments) as errors; the first pass
//! is what makes every error name its line.

use crate::error::one_line;
use crate::{Mesh, MeshError};
use konstrukt_math::glam::{Vec2, Vec3};
use std::fmt::Write as _;
use std::path::Path;

/// Limits applied while loading.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadOptions {
    /// Files with more triangles than this are refused before any mesh memory is
    /// allocated.
    pub max_triangles: u64,
}

impl LoadOptions {
    /// The default triangle limit: ten million.
    pub const DEFAULT_MAX_TRIANGLES: u64 = 10_000_000;

    /// The defaults, with the triangle limit taken from `KONSTRUKT_MAX_TRIANGLES` where
    /// that variable holds a positive number.
    pub fn from_env() -> Self {
        let max_triangles = std::env::var("KONSTRUKT_MAX_TRIANGLES")
            .ok()
            .and_then(|v| v.trim().parse::<u64>().ok())
            .filter(|&n| n > 0)
            .unwrap_or(Self::DEFAULT_MAX_TRIANGLES);
        Self { max_triangles }
    }
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            max_triangles: Self::DEFAULT_MAX_TRIANGLES,
        }
    }
}

/// Loads an OBJ file as one mesh with the default limits.
///
/// Quads and polygons are fan-triangulated, all objects and groups are merged,
/// negative (relative) indices and `w` coordinates are accepted, materials are ignored
/// (a missing or broken `.mtl` is not an error), and smooth area-weighted normals are
/// generated where the file has none.
pub fn load_obj(path: &Path) -> Result<Mesh, MeshError> {
    load_obj_with(path, &LoadOptions::default())
}

/// [`load_obj`] with explicit limits.
pub fn load_obj_with(path: &Path, options: &LoadOptions) -> Result<Mesh, MeshError> {
    let meta = std::fs::metadata(path).map_err(|e| io_error(path, e))?;
    if meta.is_dir() {
        return Err(MeshError::IsDirectory { path: path.into() });
    }
    let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
    parse_obj(&bytes, path, options)
}

fn io_error(path: &Path, e: std::io::Error) -> MeshError {
    match e.kind() {
        std::io::ErrorKind::NotFound => MeshError::NotFound { path: path.into() },
        std::io::ErrorKind::IsADirectory => MeshError::IsDirectory { path: path.into() },
        _ => MeshError::Io {
            path: path.into(),
            source: e,
        },
    }
}

/// Parses OBJ data held in memory; `path` is only used in error messages.
pub fn parse_obj(bytes: &[u8], path: &Path, options: &LoadOptions) -> Result<Mesh, MeshError> {
    let clean = Cleaner::new(path).run(bytes, options)?;
    let load = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _materials) = tobj::load_obj_buf(&mut clean.as_bytes(), &load, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| MeshError::Parse {
        path: path.into(),
        line: None,
        what: one_line(&format!("tobj could not read the file: {e}")),
    })?;
    let mesh = merge(models);
    if mesh.indices.is_empty() {
        return Err(MeshError::NoTriangles { path: path.into() });
    }
    Ok(mesh)
}

/// Joins tobj's models into one mesh and settles normals and UVs.
fn merge(models: Vec<tobj::Model>) -> Mesh {
    let mut mesh = Mesh::default();
    let mut normals_complete = true;
    let mut uvs_complete = true;
    for model in models {
        let m = model.mesh;
        let base = mesh.positions.len() as u32;
        let n = m.positions.len() / 3;
        mesh.positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        normals_complete &= m.normals.len() == n * 3;
        uvs_complete &= m.texcoords.len() == n * 2;
        if normals_complete {
            mesh.normals.extend(
                m.normals
                    .chunks_exact(3)
                    .map(|p| unit(Vec3::new(p[0], p[1], p[2]))),
            );
        }
        if uvs_complete {
            mesh.uvs
                .extend(m.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0], t[1])));
        }
        mesh.indices.extend(
            m.indices
                .chunks_exact(3)
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    if !uvs_complete {
        mesh.uvs.clear();
    }
    if normals_complete && mesh.normals.iter().all(|n| *n != Vec3::ZERO) {
        mesh.normals_given = true;
    } else {
        mesh.generate_normals();
    }
    mesh
}

/// Normalises `n` unless it already is unit length, so that normals written by
/// [`Mesh::to_obj_string`] load back bit for bit.
fn unit(n: Vec3) -> Vec3 {
    if (n.length_squared() - 1.0).abs() < 1e-6 {
        n
    } else {
        n.normalize_or_zero()
    }
}

/// The first pass: validation with line numbers, and a clean copy for tobj.
struct Cleaner<'a> {
    path: &'a Path,
    counts: [usize; 3],
    /// Largest positive index per kind, with the line where it first appeared.
    max_ref: [(i64, usize); 3],
    triangles: u64,
    out: String,
}

const KINDS: [&str; 3] = ["vertex", "texture coordinate", "normal"];

impl<'a> Cleaner<'a> {
    fn new(path: &'a Path) -> Self {
        Self {
            path,
            counts: [0; 3],
            max_ref: [(0, 0); 3],
            triangles: 0,
            out: String::new(),
        }
    }

    fn run(mut self, bytes: &[u8], options: &LoadOptions) -> Result<String, MeshError> {
        if let Some(line) = first_binary_line(bytes) {
            return Err(MeshError::NotText {
                path: self.path.into(),
                line,
            });
        }
        self.out.reserve(bytes.len());
        let text = String::from_utf8_lossy(bytes);
        for (i, raw) in text.split('\n').enumerate() {
            let line = raw.split('#').next().unwrap_or("");
            self.line(line, i + 1)?;
        }
        for (k, &(index, line)) in self.max_ref.iter().enumerate() {
            if index as u64 > self.counts[k] as u64 {
                return Err(self.out_of_range(line, k, index));
            }
        }
        if self.triangles > options.max_triangles {
            return Err(MeshError::TooManyTriangles {
                path: self.path.into(),
                count: self.triangles,
                limit: options.max_triangles,
            });
        }
        if self.triangles == 0 {
            return Err(MeshError::NoTriangles {
                path: self.path.into(),
            });
        }
        Ok(self.out)
    }

    fn line(&mut self, line: &str, n: usize) -> Result<(), MeshError> {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let v = self.numbers(words, n, 3, 7, "a vertex needs x, y and z")?;
                // x y z, x y z w, or x y z r g b (colours are dropped).
                let (x, y, z) = match v.len() {
                    3 | 6 | 7 => (v[0], v[1], v[2]),
                    4 => {
                        if v[3] == 0.0 {
                            return Err(self.parse(n, "vertex has w = 0"));
                        }
                        (v[0] / v[3], v[1] / v[3], v[2] / v[3])
                    }
                    _ => return Err(self.parse(n, "a vertex has 3 coordinates, a w, or 3 colours")),
                };
                self.check_range(&[x, y, z], n, line)?;
                let _ = writeln!(self.out, "v {} {} {}", x as f32, y as f32, z as f32);
                self.counts[0] += 1;
            }
            Some("vt") => {
                let v = self.numbers(words, n, 1, 3, "a texture coordinate needs u")?;
                let _ = writeln!(
                    self.out,
                    "vt {} {}",
                    v[0] as f32,
                    v.get(1).copied().unwrap_or(0.0) as f32
                );
                self.counts[1] += 1;
            }
            Some("vn") => {
                let v = self.numbers(words, n, 3, 3, "a normal needs x, y and z")?;
                let _ = writeln!(
                    self.out,
                    "vn {} {} {}",
                    v[0] as f32, v[1] as f32, v[2] as f32
                );
                self.counts[2] += 1;
            }
            Some("f") => self.face(words, n)?,
            // Everything else (o, g, s, mtllib, usemtl, l, p, unknown) does not shape a part.
            _ => {}
        }
        Ok(())
    }

    fn numbers<'w>(
        &self,
        words: impl Iterator<Item = &'w str>,
        line: usize,
        min: usize,
        max: usize,
        too_few: &str,
    ) -> Result<Vec<f64>, MeshError> {
        let mut v = Vec::with_capacity(max);
        for w in words {
            if v.len() == max {
                return Err(self.parse(line, &format!("more than {max} numbers")));
            }
            let x: f64 = w
                .parse()
                .map_err(|_| self.parse(line, &format!("`{w}` is not a number")))?;
            if !x.is_finite() || x.abs() > f32::MAX as f64 {
                return Err(MeshError::NonFinite {
                    path: self.path.into(),
                    line,
                    value: one_line(w),
                });
            }
            v.push(x);
        }
        if v.len() < min {
            return Err(self.parse(line, too_few));
        }
        Ok(v)
    }

    fn check_range(&self, v: &[f64], line: usize, text: &str) -> Result<(), MeshError> {
        if v.iter()
            .all(|x| x.is_finite() && x.abs() <= f32::MAX as f64)
        {
            Ok(())
        } else {
            Err(MeshError::NonFinite {
                path: self.path.into(),
                line,
                value: one_line(text),
            })
        }
    }

    fn face<'w>(
        &mut self,
        words: impl Iterator<Item = &'w str>,
        n: usize,
    ) -> Result<(), MeshError> {
        let mut corners = 0u64;
        let mut clean = String::from("f");
        for word in words {
            clean.push(' ');
            let mut parts = word.split('/');
            for k in 0..3 {
                let Some(part) = parts.next() else { break };
                if k > 0 {
                    clean.push('/');
                }
                if part.is_empty() {
                    if k == 0 {
                        return Err(
                            self.parse(n, &format!("face corner `{word}` has no vertex index"))
                        );
                    }
                    continue;
                }
                let index: i64 = part
                    .parse()
                    .map_err(|_| self.parse(n, &format!("face corner `{word}` is not an index")))?;
                let resolved = self.resolve(index, k, n)?;
                let _ = write!(clean, "{resolved}");
            }
            if parts.next().is_some() {
                return Err(self.parse(n, &format!("face corner `{word}` has more than 3 indices")));
            }
            corners += 1;
        }
        if corners >= 3 {
            self.triangles += corners - 2;
            self.out.push_str(&clean);
            self.out.push('\n');
        }
        Ok(())
    }

    /// Turns an OBJ index into a positive 1-based one, checking what can be checked now.
    fn resolve(&mut self, index: i64, kind: usize, line: usize) -> Result<i64, MeshError> {
        match index {
            0 => Err(MeshError::ZeroIndex {
                path: self.path.into(),
                line,
            }),
            i if i < 0 => {
                let r = self.counts[kind] as i64 + i + 1;
                if r < 1 {
                    Err(self.out_of_range(line, kind, i))
                } else {
                    Ok(r)
                }
            }
            i => {
                if i > self.max_ref[kind].0 {
                    self.max_ref[kind] = (i, line);
                }
                Ok(i)
            }
        }
    }

    fn out_of_range(&self, line: usize, kind: usize, index: i64) -> MeshError {
        MeshError::IndexOutOfRange {
            path: self.path.into(),
            line,
            kind: KINDS[kind],
            index,
            count: self.counts[kind],
        }
    }

    fn parse(&self, line: usize, what: &str) -> MeshError {
        MeshError::Parse {
            path: self.path.into(),
            line: Some(line),
            what: one_line(what),
        }
    }
}

/// The 1-based line of the first byte that no text file holds: NUL or another control
/// character than tab, line feed, vertical tab, form feed and carriage return.
fn first_binary_line(bytes: &[u8]) -> Option<usize> {
    let pos = bytes.iter().position(|&b| {
        b < 0x20 && !matches!(b, b'\t' | b'\n' | 0x0b | 0x0c | b'\r') || b == 0x7f
    })?;
    Some(bytes[..pos].iter().filter(|&&b| b == b'\n').count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Mesh, MeshError> {
        parse_obj(text.as_bytes(), Path::new("t.obj"), &LoadOptions::default())
    }

    #[test]
    fn quads_and_polygons_are_fanned() {
        let m = parse("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 1 0\nf 1 2 3 4\nf 1 2 3 4 5\n")
            .expect("loads");
        assert_eq!(m.triangle_count(), 5);
        assert!(!m.normals_given);
        assert!(m.normals.iter().all(|n| (*n - Vec3::Z).length() < 1e-6));
    }

    #[test]
    fn negative_indices_crlf_w_and_comments() {
        let m = parse("v 0 0 0 2\r\nv 2 0 0 2\r\nv 0 2 0 2 # a comment\r\nf -3 -2 -1\r\n")
            .expect("loads");
        assert_eq!(m.triangle_count(), 1);
        assert_eq!(m.bounds().max, Vec3::new(1.0, 1.0, 0.0));
    }

    #[test]
    fn objects_and_groups_are_merged_and_materials_ignored() {
        let text = "mtllib missing.mtl\no a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n\
                    g b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 4 5 6\n";
        let m = parse(text).expect("loads");
        assert_eq!(m.triangle_count(), 2);
    }

    #[test]
    fn given_normals_and_uvs_are_kept() {
        let text =
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 2\nf 1/1/1 2/2/1 3/3/1\n";
        let m = parse(text).expect("loads");
        assert!(m.normals_given);
        assert_eq!(m.normals[0], Vec3::Z);
        assert_eq!(m.uvs[1], Vec2::new(1.0, 0.0));
    }

    #[test]
    fn vertex_colours_on_some_vertices_only() {
        let m = parse("v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").expect("loads");
        assert_eq!(m.triangle_count(), 1);
    }

    #[test]
    fn errors_carry_their_line() {
        let e = |t: &str| parse(t).expect_err("must fail").to_string();
        assert_eq!(
            e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
            "t.obj: line 4: face index 0 is invalid (OBJ indices start at 1)"
        );
        assert_eq!(
            e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
            "t.obj: line 4: face refers to vertex 9, but the file has 3"
        );
        assert_eq!(
            e("v 0 0 0\nf -1 -2 -3\n"),
            "t.obj: line 2: face refers to vertex -2, but the file has 1"
        );
        assert!(e("v 0 nan 0\n").starts_with("t.obj: line 1: coordinate `nan`"));
        assert!(e("v 0 0 1e39\n").contains("line 1"));
        assert!(e("v 0 0 inf\n").contains("not a finite number"));
        assert!(e("v 0 0 0\nv 1 0 0\nl 1 2\np 1\n").contains("no triangles"));
        assert!(e("").contains("no triangles"));
        assert!(e("v 0 0 0\n\0\0\n").contains("line 2: not a text file"));
        assert!(e("v 0 zero 0\n").contains("line 1: `zero` is not a number"));
        assert!(e("v 0 0 0\nf 1/1/1/1 1 1\n").contains("more than 3 indices"));
        assert!(e("v 0 0 0 0\n").contains("w = 0"));
        assert!(e("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/4 2 3\n").contains("texture coordinate 4"));
    }

    #[test]
    fn triangle_limit() {
        let opts = LoadOptions { max_triangles: 1 };
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3 4\n";
        let e =
            parse_obj(text.as_bytes(), Path::new("big.obj"), &opts).expect_err("over the limit");
        assert!(matches!(
            e,
            MeshError::TooManyTriangles {
                count: 2,
                limit: 1,
                ..
            }
        ));
    }

    #[test]
    fn latin1_comments_are_text() {
        let mut bytes = b"# caf\xe9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec();
        bytes.push(b'\n');
        assert!(parse_obj(&bytes, Path::new("l.obj"), &LoadOptions::default()).is_ok());
    }
}
