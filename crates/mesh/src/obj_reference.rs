//! The OBJ loader as it was before the one-pass parser: a validating pass that writes a
//! clean copy, then tobj. Kept for tests only, as the oracle the parser must agree with
//! (the same mesh, bit for bit, and the same error) on every input.

use crate::error::one_line;
use crate::{LoadOptions, Mesh, MeshError};
use konstrukt_math::glam::{Vec2, Vec3};
use std::fmt::Write as _;
use std::path::Path;

/// Parses OBJ data held in memory; `path` is only used in error messages.
pub(crate) fn parse_obj(
    bytes: &[u8],
    path: &Path,
    options: &LoadOptions,
) -> Result<Mesh, MeshError> {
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
        mesh.generate_creased_normals(crate::DEFAULT_CREASE_DEGREES);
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

    /// A small deterministic generator (xorshift), so every run checks the same files.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
        fn pick<'a>(&mut self, items: &[&'a str]) -> &'a str {
            items[self.below(items.len() as u64) as usize]
        }
    }

    fn number(r: &mut Rng) -> String {
        match r.below(24) {
            0 => r
                .pick(&[
                    "nan", "inf", "-inf", "1e39", "-0", "+2", ".5", "5.", "1e-50", "x", "0x1",
                    "1,5",
                ])
                .into(),
            1 => format!("{}e{}", r.below(1000) as f64 / 7.0, r.below(80) as i64 - 40),
            2 => "0".into(),
            _ => format!("{:.6}", (r.below(2_000_001) as f64 - 1_000_000.0) / 1e5),
        }
    }

    fn index(r: &mut Rng, count: u64) -> String {
        match r.below(40) {
            0 => "0".into(),
            1 => format!("{}", count + 1 + r.below(3)),
            2 => format!("-{}", count + 1 + r.below(3)),
            3 => r
                .pick(&["a", "1.5", "99999999999999999999", "+1", "-"])
                .into(),
            4..=12 if count > 0 => format!("-{}", 1 + r.below(count)),
            _ => format!("{}", 1 + r.below(count.max(1))),
        }
    }

    fn corner(r: &mut Rng, counts: [u64; 3]) -> String {
        let v = index(r, counts[0]);
        match r.below(30) {
            0 => format!("/{v}"),
            1 => format!("{v}/1/1/1"),
            2 => format!("{v}/"),
            3..=10 => format!("{v}//{}", index(r, counts[2])),
            11..=16 => format!("{v}/{}", index(r, counts[1])),
            17..=22 => format!("{v}/{}/{}", index(r, counts[1]), index(r, counts[2])),
            _ => v,
        }
    }

    /// A file of mostly well-formed lines with the occasional mistake, odd spacing,
    /// comment, non-ASCII text or binary byte.
    fn random_obj(r: &mut Rng) -> Vec<u8> {
        let mut out = String::new();
        let mut counts = [0u64; 3];
        // Files with one kind of face corner, as exporters write them, and mixed ones.
        let style = r.below(4);
        let lines = 1 + r.below(60);
        for _ in 0..lines {
            let sp = r.pick(&[" ", " ", " ", "  ", "\t", " \u{0b}", "\u{a0}"]);
            let line = match r.below(20) {
                0..=5 => {
                    counts[0] += 1;
                    let mut l = format!("v{sp}{}{sp}{}{sp}{}", number(r), number(r), number(r));
                    match r.below(12) {
                        0 => l += &format!(" {}", r.pick(&["1", "2", "0", "0.5"])),
                        1 => l += " 0.1 0.2 0.3",
                        2 => l += " 0.1 0.2",
                        3 => l = format!("v {}", number(r)),
                        _ => {}
                    }
                    l
                }
                6 | 7 => {
                    counts[1] += 1;
                    match r.below(5) {
                        0 => format!("vt {}", number(r)),
                        1 => format!("vt {} {} {}", number(r), number(r), number(r)),
                        _ => format!("vt{sp}{}{sp}{}", number(r), number(r)),
                    }
                }
                8 | 9 => {
                    counts[2] += 1;
                    if r.below(10) == 0 {
                        format!("vn {} {}", number(r), number(r))
                    } else {
                        format!("vn{sp}{}{sp}{}{sp}{}", number(r), number(r), number(r))
                    }
                }
                10..=15 => {
                    let n = 1 + r.below(6);
                    let mut l = String::from("f");
                    for _ in 0..n {
                        l.push_str(sp);
                        let c = match style {
                            0 => index(r, counts[0]),
                            1 => format!("{}//{}", index(r, counts[0]), index(r, counts[2])),
                            2 => format!("{}/{}", index(r, counts[0]), index(r, counts[1])),
                            _ => corner(r, counts),
                        };
                        l.push_str(&c);
                    }
                    l
                }
                16 => r
                    .pick(&[
                        "o a",
                        "g b c",
                        "usemtl red",
                        "mtllib x.mtl",
                        "s 1",
                        "l 1 2",
                        "p 1",
                        "",
                    ])
                    .into(),
                17 => r
                    .pick(&["# a comment", "v 1 2 3 # café", "f 1 2 3é", "vé 1 2 3", "#"])
                    .into(),
                18 => r
                    .pick(&["v 1 2 3\u{2003}4", "f 1\u{3000}2 3", "\u{feff}v 0 0 0"])
                    .into(),
                _ => "   ".into(),
            };
            out.push_str(&line);
            out.push_str(r.pick(&["\n", "\n", "\n", "\r\n"]));
        }
        let mut bytes = out.into_bytes();
        match r.below(40) {
            0 => {
                let at = r.below(bytes.len() as u64 + 1) as usize;
                bytes.insert(at, r.pick(&["\0", "\u{7f}", "\u{1}"]).as_bytes()[0]);
            }
            1 => {
                let at = r.below(bytes.len() as u64 + 1) as usize;
                bytes.insert(at, 0xe9); // Latin-1, not UTF-8
            }
            2 => {
                bytes.pop(); // no final line feed
            }
            _ => {}
        }
        bytes
    }

    /// The one-pass parser and the old validating pass with tobj agree on every file:
    /// the same mesh, bit for bit, or the same error message; streamed in blocks of
    /// any size as well as parsed whole.
    #[test]
    fn the_parser_agrees_with_the_old_loader() {
        let path = Path::new("r.obj");
        let mut r = Rng(0x9e37_79b9_7f4a_7c15);
        let (mut meshes, mut errors) = (0, 0);
        for case in 0..4000 {
            let bytes = random_obj(&mut r);
            let options = LoadOptions {
                max_triangles: if r.below(8) == 0 {
                    1 + r.below(6)
                } else {
                    1000
                },
            };
            let want = parse_obj(&bytes, path, &options);
            let got = crate::parse_obj(&bytes, path, &options);
            let block = 1 + r.below(40) as usize;
            let streamed =
                crate::obj::parse_stream(&bytes[..], path, &options, Default::default(), block);
            // Cut into pieces of a few lines, parsed in parallel and merged.
            let piece = 1 + r.below(60) as usize;
            let pieces =
                crate::obj::parse_obj_pieces(&bytes, path, &options, Default::default(), piece);
            let block = 8 + r.below(200) as usize;
            let streamed_pieces = crate::obj::parse_stream_pieces(
                &bytes[..],
                path,
                &options,
                Default::default(),
                block,
                piece,
            );
            let text = String::from_utf8_lossy(&bytes);
            for (how, got) in [
                ("whole", got),
                ("streamed", streamed),
                ("pieces", pieces),
                ("streamed pieces", streamed_pieces),
            ] {
                match (&want, got) {
                    (Ok(a), Ok(b)) => {
                        assert!(*a == b, "case {case} ({how}): meshes differ for\n{text}")
                    }
                    (Err(a), Err(b)) => {
                        assert_eq!(a.to_string(), b.to_string(), "case {case} ({how}):\n{text}")
                    }
                    (a, b) => panic!("case {case} ({how}): {a:?} against {b:?} for\n{text}"),
                }
            }
            match want {
                Ok(_) => meshes += 1,
                Err(_) => errors += 1,
            }
        }
        // The generator reaches both outcomes often enough to mean something.
        assert!(
            meshes > 40 && errors > 400,
            "{meshes} meshes, {errors} errors"
        );
    }

    #[test]
    fn the_parser_agrees_on_the_real_meshes() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/meshes");
        for file in ["suzanne.obj", "spot.obj", "beast.obj", "teapot.obj"] {
            let bytes = std::fs::read(dir.join(file)).expect("test mesh");
            let options = LoadOptions::default();
            let want = parse_obj(&bytes, Path::new(file), &options).expect("loads");
            let got = crate::parse_obj(&bytes, Path::new(file), &options).expect("loads");
            assert!(want == got, "{file}");
            let streamed = crate::obj::parse_stream(
                &bytes[..],
                Path::new(file),
                &options,
                Default::default(),
                4096,
            )
            .expect("loads");
            assert!(want == streamed, "{file}");
            for piece in [1, 100, 5000] {
                let pieces = crate::obj::parse_obj_pieces(
                    &bytes,
                    Path::new(file),
                    &options,
                    Default::default(),
                    piece,
                )
                .expect("loads");
                assert!(want == pieces, "{file}, pieces of {piece}");
            }
        }
    }
}
