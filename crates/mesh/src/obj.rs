//! Loading Wavefront OBJ files in one pass, with every problem reported by line.
//!
//! The file is read in blocks and parsed as it streams in, so the text is never held
//! whole: peak memory is the mesh and its raw attribute lists, not the file. Each line
//! is checked as it is parsed (binary data, non-finite numbers, bad face indices, all
//! with the line they are on); triangles are counted against the limit, and once past
//! it nothing more is stored, though the rest is still checked, so the error is the
//! same as for a file read whole. Face corners become one index per vertex as tobj's
//! `single_index` makes them (one vertex per distinct position/UV/normal triple, in
//! the order faces first use them, polygons fanned from their first corner), so a file
//! loads to the same mesh, bit for bit, as it did through the old validating pass and
//! tobj (kept as the oracle in `obj_reference.rs` for the tests).
//!
//! Which error a bad file gets is fixed, whatever the block size: binary data anywhere
//! first, then the first bad line, then an index past the end of its list (naming the
//! line where the largest one first appears), then the triangle limit, then a file
//! without triangles.

mod fast;

use crate::{Mesh, MeshError, one_line};
use konstrukt_math::glam::{Vec2, Vec3};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// Limits applied while loading.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadOptions {
    /// Files with more triangles than this are refused; nothing more is stored once a
    /// file passes it, so memory stays bounded by the limit.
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

/// How the normals of a file without (complete) normals are made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MissingNormals {
    /// Smooth across edges where the faces meet at less than this many degrees, sharp
    /// (the vertex split) elsewhere: [`Mesh::generate_creased_normals`]. What a part
    /// loaded into a scene gets, with [`crate::DEFAULT_CREASE_DEGREES`].
    Creased(f32),
    /// Smooth everywhere, averaged over every face at a position:
    /// [`Mesh::generate_normals`], the benchmark protocol's rule.
    Smooth,
}

impl Default for MissingNormals {
    fn default() -> Self {
        Self::Creased(crate::DEFAULT_CREASE_DEGREES)
    }
}

/// Loads an OBJ file as one mesh with the default limits.
///
/// Quads and polygons are fan-triangulated, all objects and groups are merged,
/// negative (relative) indices and `w` coordinates are accepted, materials are ignored
/// (a missing or broken `.mtl` is not an error), and where the file has no normals,
/// normals are generated smooth across shallow edges and sharp across creases
/// ([`MissingNormals::Creased`] at [`crate::DEFAULT_CREASE_DEGREES`]), so the studs and
/// box edges of a brick stay crisp.
pub fn load_obj(path: &Path) -> Result<Mesh, MeshError> {
    load_obj_with(path, &LoadOptions::default())
}

/// [`load_obj`] with explicit limits.
pub fn load_obj_with(path: &Path, options: &LoadOptions) -> Result<Mesh, MeshError> {
    load_obj_normals(path, options, MissingNormals::default())
}

/// [`load_obj_with`], choosing how missing normals are made.
pub fn load_obj_normals(
    path: &Path,
    options: &LoadOptions,
    missing: MissingNormals,
) -> Result<Mesh, MeshError> {
    let meta = std::fs::metadata(path).map_err(|e| io_error(path, e))?;
    if meta.is_dir() {
        return Err(MeshError::IsDirectory { path: path.into() });
    }
    let file = std::fs::File::open(path).map_err(|e| io_error(path, e))?;
    parse_stream(file, path, options, missing, BLOCK)
}

/// Parses OBJ text read from `reader` `block` bytes at a time (more for a longer line).
pub(crate) fn parse_stream(
    reader: impl Read + Send,
    path: &Path,
    options: &LoadOptions,
    missing: MissingNormals,
    block: usize,
) -> Result<Mesh, MeshError> {
    parse_stream_pieces(reader, path, options, missing, block, MIN_PIECE)
}

/// [`parse_stream`], each block cut into pieces of at least `min_piece` bytes (whole
/// lines) that are parsed on all cores while the block before is merged and the next
/// one is read.
pub(crate) fn parse_stream_pieces(
    mut reader: impl Read + Send,
    path: &Path,
    options: &LoadOptions,
    missing: MissingNormals,
    block: usize,
    min_piece: usize,
) -> Result<Mesh, MeshError> {
    let mut merger = Merger::new(path, options);
    let mut buf = vec![0u8; block.max(1)];
    let mut next = Vec::new();
    let mut filled = read_full(&mut reader, &mut buf, 0).map_err(|e| io_error(path, e))?;
    // Lines before the text in `buf`.
    let mut line = 0;
    // The pieces of the block before, merged while this block is parsed.
    let mut parsed: Vec<Piece> = Vec::new();
    loop {
        // A buffer not filled holds the end of the file.
        let last = filled < buf.len();
        let end = if last {
            filled
        } else {
            match buf[..filled].iter().rposition(|&b| b == b'\n') {
                Some(i) => i + 1,
                None => {
                    // A line longer than the buffer: make room for the rest of it.
                    buf.resize(buf.len() * 2, 0);
                    filled =
                        read_full(&mut reader, &mut buf, filled).map_err(|e| io_error(path, e))?;
                    continue;
                }
            }
        };
        // The next block starts with the rest of this one's last line.
        next.resize(buf.len(), 0);
        let rest = filled - end;
        next[..rest].copy_from_slice(&buf[end..filled]);
        let text = &buf[..end];
        let before = std::mem::take(&mut parsed);
        let ((merged, (pieces, lines)), read) = rayon::join(
            || {
                rayon::join(
                    || merger.add_all(before),
                    || parse_pieces(text, line, last, path, min_piece),
                )
            },
            || {
                if last {
                    Ok(rest)
                } else {
                    read_full(&mut reader, &mut next, rest)
                }
            },
        );
        merged?;
        parsed = pieces;
        line += lines;
        if last {
            break;
        }
        filled = read.map_err(|e| io_error(path, e))?;
        std::mem::swap(&mut buf, &mut next);
    }
    drop((buf, next));
    merger.add_all(parsed)?;
    merger.finish(missing)
}

/// Reads into `buf[filled..]` until `buf` is full or the reader is at its end; how
/// much of `buf` is filled then.
fn read_full(reader: &mut impl Read, buf: &mut [u8], mut filled: usize) -> std::io::Result<usize> {
    while filled < buf.len() {
        match reader.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

/// Bytes read at a time: large enough that reading costs nothing next to parsing,
/// small next to any mesh worth measuring.
const BLOCK: usize = 1 << 20;

/// The least text a piece parsed on a core of its own gets: below it, sharing the
/// work out costs more than it saves.
const MIN_PIECE: usize = 1 << 18;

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
    parse_obj_normals(bytes, path, options, MissingNormals::default())
}

/// [`parse_obj`], choosing how missing normals are made.
pub fn parse_obj_normals(
    bytes: &[u8],
    path: &Path,
    options: &LoadOptions,
    missing: MissingNormals,
) -> Result<Mesh, MeshError> {
    parse_obj_pieces(bytes, path, options, missing, MIN_PIECE)
}

/// [`parse_obj_normals`] with pieces of at least `min_piece` bytes.
pub(crate) fn parse_obj_pieces(
    bytes: &[u8],
    path: &Path,
    options: &LoadOptions,
    missing: MissingNormals,
    min_piece: usize,
) -> Result<Mesh, MeshError> {
    let mut merger = Merger::new(path, options);
    merger.add_all(parse_pieces(bytes, 0, true, path, min_piece).0)?;
    merger.finish(missing)
}

/// Cuts `text` (whole lines, the first of them line `line + 1`; the last may lack its
/// line feed only when `last`) into pieces at line feeds and parses them in parallel.
/// Pieces of the same text give the same mesh and errors however it is cut. Also the
/// number of line feeds in `text`.
fn parse_pieces(
    text: &[u8],
    line: usize,
    last: bool,
    path: &Path,
    min_piece: usize,
) -> (Vec<Piece>, usize) {
    use rayon::prelude::*;
    let min_piece = min_piece.max(1);
    let wanted = (text.len() / min_piece).clamp(1, 2 * rayon::current_num_threads().max(1));
    let mut cuts = vec![0];
    for k in 1..wanted {
        let at = (text.len() * k / wanted).max(*cuts.last().unwrap_or(&0));
        match text[at..].iter().position(|&b| b == b'\n') {
            Some(i) if at + i + 1 < text.len() => cuts.push(at + i + 1),
            _ => break,
        }
    }
    cuts.dedup();
    cuts.push(text.len());
    // The line each piece starts after, from the pieces' lines counted on all cores.
    let lines: Vec<usize> = cuts
        .par_windows(2)
        .map(|w| count_lines(&text[w[0]..w[1]]))
        .collect();
    let starts: Vec<usize> = lines
        .iter()
        .scan(line, |l, &n| {
            let start = *l;
            *l += n;
            Some(start)
        })
        .collect();
    let count = cuts.len() - 1;
    let pieces = (0..count)
        .into_par_iter()
        .map(|k| {
            let piece = &text[cuts[k]..cuts[k + 1]];
            Parser::new(path, starts[k]).run(piece, last && k + 1 == count)
        })
        .collect();
    (pieces, lines.iter().sum())
}

/// Marks an absent texture coordinate or normal in a corner's index triple.
const MISSING: u32 = u32::MAX;

const KINDS: [&str; 3] = ["vertex", "texture coordinate", "normal"];

/// A face corner as a piece read it, 16 bytes (a million-triangle file has three
/// million): for each of `[v, vt, vn]` the 0-based index as the mesh takes it
/// ([`MISSING`] where not given), or for a relative one (bit `k` of `relative`) the
/// index from the piece's start, which the number of elements of its kind before the
/// piece still has to be added to: as an `i32`, or where it does not fit one (bit
/// `k + 3`), the place in [`Piece::far`] of the `i64` it is.
#[derive(Clone, Copy)]
struct RawCorner {
    index: [u32; 3],
    relative: u8,
}

impl RawCorner {
    /// A corner with no index given yet.
    const NONE: Self = Self {
        index: [MISSING; 3],
        relative: 0,
    };

    /// The 0-based index of kind `k`, `before` elements of its kind before the piece:
    /// [`MISSING`] where absent, [`MISSING`]` - 1` where past what a mesh can index.
    #[inline]
    fn resolved(&self, k: usize, before: usize, far: &[i64]) -> u32 {
        let index = self.index[k];
        if self.relative & (1 << k) == 0 {
            return index;
        }
        let from_start = if self.relative & (8 << k) != 0 {
            far.get(index as usize).copied().unwrap_or(i64::MIN)
        } else {
            i64::from(index as i32)
        };
        // Positive and past the end only until the end of the file, where that is an
        // error; a vertex index that large never reaches a mesh.
        let i = (before as i64).saturating_add(from_start);
        u32::try_from(i).unwrap_or(MISSING - 1).min(MISSING - 1)
    }
}

/// A relative index that reaches before its piece: it is bad when the elements before
/// the piece are fewer than `-reach`.
struct Pending {
    line: usize,
    kind: usize,
    index: i64,
    /// Elements of the kind read in the piece before this line.
    local: usize,
    /// The index relative to the piece's start (< 1).
    reach: i64,
}

/// What one piece of the file gives, parsed on its own: its lists, its faces with
/// indices that may still depend on what came before, and its first error.
struct Piece {
    /// The first binary byte's line.
    binary: Option<usize>,
    /// The first bad line's error (no line after it was parsed).
    error: Option<MeshError>,
    /// Relative indices reaching before the piece, in order, all before `error`.
    pending: Vec<Pending>,
    /// `v`, `vt` and `vn` lines.
    counts: [usize; 3],
    /// Largest positive index per kind, with the line where it first appeared.
    max_ref: [(i64, usize); 3],
    positions: Vec<Vec3>,
    texcoords: Vec<Vec2>,
    normals: Vec<Vec3>,
    /// All faces' corners, in order.
    corners: Vec<RawCorner>,
    /// Relative indices from the piece's start too far back for an `i32` (see
    /// [`RawCorner`]).
    far: Vec<i64>,
    /// The number of corners of each face.
    faces: Vec<u32>,
}

/// Parses one piece: validation with line numbers, and the piece's raw lists.
struct Parser<'a> {
    path: &'a Path,
    /// Lines seen so far (the number of the line being parsed, once it is counted).
    line: usize,
    piece: Piece,
}

impl<'a> Parser<'a> {
    fn new(path: &'a Path, line: usize) -> Self {
        Self {
            path,
            line,
            piece: Piece {
                binary: None,
                error: None,
                pending: Vec::new(),
                counts: [0; 3],
                max_ref: [(0, 0); 3],
                positions: Vec::new(),
                texcoords: Vec::new(),
                normals: Vec::new(),
                corners: Vec::new(),
                far: Vec::new(),
                faces: Vec::new(),
            },
        }
    }

    /// Parses `block`, whole lines of the file (the last one may lack its line feed
    /// only when `last`). Only binary data is looked for after the first bad line.
    fn run(mut self, block: &[u8], last: bool) -> Piece {
        if let Some(pos) = first_binary_byte(block) {
            self.piece.binary = Some(self.line + count_lines(&block[..pos]) + 1);
            return self.piece;
        }
        let mut rest = block;
        loop {
            // The common lines in one pass over their bytes; the rest word by word.
            if let Some((parsed, used)) = fast::read_line(rest)
                && self.store(parsed, self.line + 1).is_some()
            {
                self.line += 1;
                rest = &rest[used..];
                continue;
            }
            let (line, next) = match rest.iter().position(|&b| b == b'\n') {
                Some(i) => (&rest[..i], Some(&rest[i + 1..])),
                None => (rest, None),
            };
            let Some(next) = next else {
                // The text after the last line feed is a line of its own only at the
                // end of the file (the old loader's `split('\n')`).
                if last {
                    self.line += 1;
                    if let Err(e) = self.parse_line(line) {
                        self.piece.error = Some(e);
                    }
                }
                return self.piece;
            };
            self.line += 1;
            if let Err(e) = self.parse_line(line) {
                self.piece.error = Some(e);
                return self.piece;
            }
            rest = next;
        }
    }

    fn parse_line(&mut self, raw: &[u8]) -> Result<(), MeshError> {
        let line = match raw.iter().position(|&b| b == b'#') {
            Some(i) => &raw[..i],
            None => raw,
        };
        if line.is_ascii() {
            // ASCII is valid UTF-8, and its whitespace is what `split_whitespace` splits
            // at (the control characters that remain after the binary check included).
            let text = std::str::from_utf8(line).unwrap_or_default();
            if self.fast_line(text).is_some() {
                return Ok(());
            }
            self.line_words(text, AsciiWords(text.as_bytes(), text))
        } else {
            // What the old loader read: the line decoded lossily, split at Unicode
            // whitespace.
            let text = String::from_utf8_lossy(line);
            self.line_words(&text, text.split_whitespace())
        }
    }

    /// The common lines (`v`, `vt`, `vn`, `f` with well-formed numbers and indices)
    /// of an ASCII line, read word by word, with what [`Self::line_words`] would store.
    /// `None` when the line is anything else, or has anything wrong with it: then
    /// nothing was stored, and `line_words` reads it (and says what is wrong).
    fn fast_line(&mut self, line: &str) -> Option<()> {
        let bytes = line.as_bytes();
        let mut words = bytes
            .split(|&b| matches!(b, b' ' | b'\t' | b'\n' | 0x0b | 0x0c | b'\r'))
            .filter(|w| !w.is_empty())
            .map(|w| {
                // The word as text: the same bytes of `line`, found by their offset.
                let at = w.as_ptr() as usize - bytes.as_ptr() as usize;
                line.get(at..at + w.len()).unwrap_or_default()
            });
        let number = |w: &str| -> Option<f64> {
            let x: f64 = w.parse().ok()?;
            (x.is_finite() && x.abs() <= f32::MAX as f64).then_some(x)
        };
        let parsed = match words.next()? {
            "v" => {
                let (v, len) = fast_numbers::<7>(words, number)?;
                fast::Line::Vertex(v, len)
            }
            "vt" => {
                let (v, len) = fast_numbers::<3>(words, number)?;
                fast::Line::TexCoord(v, len)
            }
            "vn" => match fast_numbers::<3>(words, number)? {
                (v, 3) => fast::Line::Normal(v),
                _ => return None,
            },
            "f" => {
                let mut corners = [[0i64; 3]; 16];
                let mut len = 0;
                for w in words {
                    *corners.get_mut(len)? = fast_corner(w)?;
                    len += 1;
                }
                fast::Line::Face(corners, len)
            }
            _ => return None,
        };
        self.store(parsed, self.line)
    }

    /// Stores a common line read by [`Self::fast_line`] or [`fast::read_line`] (line
    /// `n`), as [`Self::line_words`] would; `None`, with nothing stored, when the line
    /// needs `line_words` to say what is wrong with it.
    #[inline]
    fn store(&mut self, parsed: fast::Line, n: usize) -> Option<()> {
        match parsed {
            fast::Line::Vertex(v, len) => {
                let (x, y, z) = match len {
                    3 | 6 | 7 => (v[0], v[1], v[2]),
                    4 if v[3] != 0.0 => (v[0] / v[3], v[1] / v[3], v[2] / v[3]),
                    _ => return None,
                };
                if ![x, y, z]
                    .iter()
                    .all(|x| x.is_finite() && x.abs() <= f32::MAX as f64)
                {
                    return None;
                }
                self.piece
                    .positions
                    .push(Vec3::new(x as f32, y as f32, z as f32));
                self.piece.counts[0] += 1;
            }
            fast::Line::TexCoord(v, len) => {
                if len == 0 {
                    return None;
                }
                let second = if len > 1 { v[1] } else { 0.0 };
                self.piece
                    .texcoords
                    .push(Vec2::new(v[0] as f32, second as f32));
                self.piece.counts[1] += 1;
            }
            fast::Line::Normal(v) => {
                self.piece
                    .normals
                    .push(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32));
                self.piece.counts[2] += 1;
            }
            fast::Line::Face(corners, len) => {
                // Every corner was checked before anything is stored.
                let first = self.piece.corners.len();
                for c in &corners[..len] {
                    let mut corner = RawCorner::NONE;
                    for (k, &i) in c.iter().enumerate() {
                        if i != 0 {
                            // Zero (absent here) was refused before.
                            self.resolve(i, k, n, &mut corner).ok()?;
                        }
                    }
                    self.piece.corners.push(corner);
                }
                let count = self.piece.corners.len() - first;
                self.piece.faces.push(count as u32);
            }
        }
        Some(())
    }

    fn line_words<'w>(
        &mut self,
        line: &str,
        mut words: impl Iterator<Item = &'w str>,
    ) -> Result<(), MeshError> {
        let n = self.line;
        match words.next() {
            Some("v") => {
                let mut v = [0f64; 7];
                let len = self.numbers(words, &mut v, 3, "a vertex needs x, y and z")?;
                // x y z, x y z w, or x y z r g b (colours are dropped).
                let (x, y, z) = match len {
                    3 | 6 | 7 => (v[0], v[1], v[2]),
                    4 => {
                        if v[3] == 0.0 {
                            return Err(self.parse(n, "vertex has w = 0"));
                        }
                        (v[0] / v[3], v[1] / v[3], v[2] / v[3])
                    }
                    _ => return Err(self.parse(n, "a vertex has 3 coordinates, a w, or 3 colours")),
                };
                if ![x, y, z]
                    .iter()
                    .all(|x| x.is_finite() && x.abs() <= f32::MAX as f64)
                {
                    return Err(MeshError::NonFinite {
                        path: self.path.into(),
                        line: n,
                        value: one_line(line),
                    });
                }
                self.piece
                    .positions
                    .push(Vec3::new(x as f32, y as f32, z as f32));
                self.piece.counts[0] += 1;
            }
            Some("vt") => {
                let mut v = [0f64; 3];
                let len = self.numbers(words, &mut v, 1, "a texture coordinate needs u")?;
                let second = if len > 1 { v[1] } else { 0.0 };
                self.piece
                    .texcoords
                    .push(Vec2::new(v[0] as f32, second as f32));
                self.piece.counts[1] += 1;
            }
            Some("vn") => {
                let mut v = [0f64; 3];
                self.numbers(words, &mut v, 3, "a normal needs x, y and z")?;
                self.piece
                    .normals
                    .push(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32));
                self.piece.counts[2] += 1;
            }
            Some("f") => self.face(words, n)?,
            // Everything else (o, g, s, mtllib, usemtl, l, p, unknown) does not shape a part.
            _ => {}
        }
        Ok(())
    }

    /// Reads the numbers after the keyword into `out` (at most its length), returning
    /// how many there were.
    fn numbers<'w>(
        &self,
        words: impl Iterator<Item = &'w str>,
        out: &mut [f64],
        min: usize,
        too_few: &str,
    ) -> Result<usize, MeshError> {
        let line = self.line;
        let max = out.len();
        let mut len = 0;
        for w in words {
            if len == max {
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
            out[len] = x;
            len += 1;
        }
        if len < min {
            return Err(self.parse(line, too_few));
        }
        Ok(len)
    }

    fn face<'w>(
        &mut self,
        words: impl Iterator<Item = &'w str>,
        n: usize,
    ) -> Result<(), MeshError> {
        let first = self.piece.corners.len();
        for word in words {
            let mut corner = RawCorner::NONE;
            let mut parts = word.split('/');
            for k in 0..3 {
                let Some(part) = parts.next() else { break };
                if part.is_empty() {
                    if k == 0 {
                        return Err(
                            self.parse(n, &format!("face corner `{word}` has no vertex index"))
                        );
                    }
                    continue;
                }
                let index = parse_index(part).ok_or_else(|| {
                    self.parse(n, &format!("face corner `{word}` is not an index"))
                })?;
                self.resolve(index, k, n, &mut corner)?;
            }
            if parts.next().is_some() {
                return Err(self.parse(n, &format!("face corner `{word}` has more than 3 indices")));
            }
            self.piece.corners.push(corner);
        }
        let corners = self.piece.corners.len() - first;
        self.piece.faces.push(corners as u32);
        Ok(())
    }

    /// Puts an OBJ index into slot `kind` of `corner`, checking what can be checked
    /// now: zero, a positive index (the largest is checked at the end of the file),
    /// a relative one (within the piece now, or before it once that is known).
    fn resolve(
        &mut self,
        index: i64,
        kind: usize,
        line: usize,
        corner: &mut RawCorner,
    ) -> Result<(), MeshError> {
        match index {
            0 => Err(MeshError::ZeroIndex {
                path: self.path.into(),
                line,
            }),
            i if i < 0 => {
                let local = self.piece.counts[kind];
                let reach = local as i64 + i + 1;
                if reach < 1 {
                    self.piece.pending.push(Pending {
                        line,
                        kind,
                        index: i,
                        local,
                        reach,
                    });
                }
                // The index from the piece's start, 0-based.
                let from_start = reach - 1;
                corner.relative |= 1 << kind;
                match i32::try_from(from_start) {
                    Ok(i) => corner.index[kind] = i as u32,
                    Err(_) => {
                        corner.relative |= 8 << kind;
                        corner.index[kind] = self.piece.far.len() as u32;
                        self.piece.far.push(from_start);
                    }
                }
                Ok(())
            }
            i => {
                if i > self.piece.max_ref[kind].0 {
                    self.piece.max_ref[kind] = (i, line);
                }
                // What the mesh takes: 0-based, at most `MISSING - 1` (an index past
                // the end is an error at the end of the file).
                corner.index[kind] = u32::try_from(i - 1).unwrap_or(MISSING - 1).min(MISSING - 1);
                Ok(())
            }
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

/// At most `N` numbers read by `number` from `words`, and how many there were; `None`
/// for more, or for a word `number` refuses.
#[inline]
fn fast_numbers<'w, const N: usize>(
    words: impl Iterator<Item = &'w str>,
    number: impl Fn(&str) -> Option<f64>,
) -> Option<([f64; N], usize)> {
    let mut v = [0f64; N];
    let mut len = 0;
    for w in words {
        *v.get_mut(len)? = number(w)?;
        len += 1;
    }
    Some((v, len))
}

/// A face corner `v`, `v/vt`, `v//vn` or `v/vt/vn` of indices as [`parse_index`] reads
/// them, none of them zero, with 0 for the absent ones; `None` for anything else.
#[inline]
fn fast_corner(word: &str) -> Option<[i64; 3]> {
    let mut out = [0i64; 3];
    let mut parts = word.split('/');
    for (k, slot) in out.iter_mut().enumerate() {
        let Some(part) = parts.next() else { break };
        if part.is_empty() && k > 0 {
            continue;
        }
        *slot = parse_index(part).filter(|&i| i != 0)?;
    }
    parts.next().is_none().then_some(out)
}

/// `str::parse::<i64>`, with the common case (a few ASCII digits, perhaps a sign)
/// read directly.
#[inline]
fn parse_index(text: &str) -> Option<i64> {
    let bytes = text.as_bytes();
    let (negative, digits) = match bytes.first() {
        Some(b'-') => (true, &bytes[1..]),
        Some(b'+') => (false, &bytes[1..]),
        _ => (false, bytes),
    };
    if digits.is_empty() || digits.len() > 18 {
        return text.parse().ok();
    }
    let mut value: i64 = 0;
    for &b in digits {
        if !b.is_ascii_digit() {
            return None;
        }
        value = value * 10 + (b - b'0') as i64;
    }
    Some(if negative { -value } else { value })
}

/// The pieces put together in file order: the whole file's checks and the mesh.
struct Merger<'a> {
    path: &'a Path,
    max_triangles: u64,
    /// `v`, `vt` and `vn` lines so far.
    counts: [usize; 3],
    /// Largest positive index per kind, with the line where it first appeared.
    max_ref: [(i64, usize); 3],
    triangles: u64,
    /// The first bad line's error; after it only binary data counts.
    error: Option<MeshError>,
    /// Whether the mesh is still being built (false past the triangle limit).
    store: bool,
    positions: Vec<Vec3>,
    texcoords: Vec<Vec2>,
    normals: Vec<Vec3>,
    vertices: Vertices,
    /// The current face's corners, resolved to 0-based `[v, vt, vn]`.
    corners: Vec<[u32; 3]>,
}

impl<'a> Merger<'a> {
    fn new(path: &'a Path, options: &LoadOptions) -> Self {
        Self {
            path,
            max_triangles: options.max_triangles,
            counts: [0; 3],
            max_ref: [(0, 0); 3],
            triangles: 0,
            error: None,
            store: true,
            positions: Vec::new(),
            texcoords: Vec::new(),
            normals: Vec::new(),
            vertices: Vertices::default(),
            corners: Vec::new(),
        }
    }

    fn add_all(&mut self, pieces: Vec<Piece>) -> Result<(), MeshError> {
        pieces.into_iter().try_for_each(|p| self.add(p))
    }

    /// Adds the next piece. Fails at once only on binary data, which no other error
    /// outranks.
    fn add(&mut self, piece: Piece) -> Result<(), MeshError> {
        if let Some(line) = piece.binary {
            return Err(MeshError::NotText {
                path: self.path.into(),
                line,
            });
        }
        if self.error.is_some() {
            return Ok(());
        }
        // A relative index reaching past the file's start is the first error in the
        // piece where it is: the piece stopped at its own first error, after it.
        if let Some(p) = piece
            .pending
            .iter()
            .find(|p| self.counts[p.kind] as i64 + p.reach < 1)
        {
            self.error = Some(MeshError::IndexOutOfRange {
                path: self.path.into(),
                line: p.line,
                kind: KINDS[p.kind],
                index: p.index,
                count: self.counts[p.kind] + p.local,
            });
            return Ok(());
        }
        if let Some(e) = piece.error {
            self.error = Some(e);
            return Ok(());
        }
        for (mine, theirs) in self.max_ref.iter_mut().zip(piece.max_ref) {
            if theirs.0 > mine.0 {
                *mine = theirs;
            }
        }
        let before = self.counts;
        for (c, n) in self.counts.iter_mut().zip(piece.counts) {
            *c += n;
        }
        if self.store {
            let first = &mut self.vertices.first;
            first.resize(first.len() + piece.positions.len(), MISSING);
            self.positions.extend_from_slice(&piece.positions);
            self.texcoords.extend_from_slice(&piece.texcoords);
            self.normals.extend_from_slice(&piece.normals);
        }
        drop((piece.positions, piece.texcoords, piece.normals));
        let mut at = 0;
        for &count in &piece.faces {
            let face = &piece.corners[at..at + count as usize];
            at += count as usize;
            let corners = count as u64;
            if corners < 3 {
                continue;
            }
            self.triangles += corners - 2;
            if self.triangles > self.max_triangles && self.store {
                // Past the limit: keep checking, stop storing.
                self.store = false;
                self.positions = Vec::new();
                self.texcoords = Vec::new();
                self.normals = Vec::new();
                self.vertices = Vertices::default();
            }
            if !self.store {
                continue;
            }
            self.corners.clear();
            let far = &piece.far;
            self.corners.extend(
                face.iter()
                    .map(|c| std::array::from_fn(|k| c.resolved(k, before[k], far))),
            );
            let vertices = &mut self.vertices;
            let first = vertices.vertex(self.corners[0]);
            let mut prev = vertices.vertex(self.corners[1]);
            for &c in &self.corners[2..] {
                let next = vertices.vertex(c);
                vertices.indices.push([first, prev, next]);
                prev = next;
            }
        }
        Ok(())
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

    /// The checks that need the whole file, then the mesh.
    fn finish(mut self, missing: MissingNormals) -> Result<Mesh, MeshError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        for (k, &(index, line)) in self.max_ref.iter().enumerate() {
            if index as u64 > self.counts[k] as u64 {
                return Err(self.out_of_range(line, k, index));
            }
        }
        if self.triangles > self.max_triangles {
            return Err(MeshError::TooManyTriangles {
                path: self.path.into(),
                count: self.triangles,
                limit: self.max_triangles,
            });
        }
        if self.triangles == 0 {
            return Err(MeshError::NoTriangles {
                path: self.path.into(),
            });
        }
        let mut mesh = self.vertices.into_mesh(
            std::mem::take(&mut self.positions),
            std::mem::take(&mut self.texcoords),
            std::mem::take(&mut self.normals),
        );
        if !mesh.normals_given {
            match missing {
                MissingNormals::Creased(degrees) => mesh.generate_creased_normals(degrees),
                MissingNormals::Smooth => mesh.generate_normals(),
            }
        }
        Ok(mesh)
    }
}

/// The words of an ASCII line: what `str::split_whitespace` gives, found byte by byte.
struct AsciiWords<'a>(&'a [u8], &'a str);

impl<'a> Iterator for AsciiWords<'a> {
    type Item = &'a str;

    #[inline]
    fn next(&mut self) -> Option<&'a str> {
        let is_space = |b: u8| matches!(b, b' ' | b'\t' | b'\n' | 0x0b | 0x0c | b'\r');
        let bytes = self.0;
        let start = bytes.iter().position(|&b| !is_space(b))?;
        let len = bytes[start..]
            .iter()
            .position(|&b| is_space(b))
            .unwrap_or(bytes.len() - start);
        let word = self.1.get(start..start + len);
        let rest = start + len;
        self.0 = &bytes[rest..];
        self.1 = self.1.get(rest..).unwrap_or_default();
        word
    }
}

/// One vertex per distinct `[v, vt, vn]` triple, numbered in the order faces first use
/// them (tobj's `single_index`), and the triangles over them.
#[derive(Default)]
struct Vertices {
    /// For each position read so far, the first vertex made from it (`MISSING`: none).
    /// Nearly every position has one triple, so this finds most corners without
    /// hashing.
    first: Vec<u32>,
    /// The triple of each vertex.
    triples: Vec<[u32; 3]>,
    /// Vertices made from a position that already had another triple, or from a
    /// position not read yet (a forward reference).
    others: HashMap<[u32; 3], u32>,
    indices: Vec<[u32; 3]>,
}

impl Vertices {
    #[inline]
    fn vertex(&mut self, triple: [u32; 3]) -> u32 {
        let v = triple[0] as usize;
        let first = self.first.get(v).copied();
        if let Some(f) = first
            && f != MISSING
            && self.triples[f as usize] == triple
        {
            return f;
        }
        if (first.is_some_and(|f| f != MISSING) || !self.others.is_empty())
            && let Some(&i) = self.others.get(&triple)
        {
            return i;
        }
        let i = self.triples.len() as u32;
        self.triples.push(triple);
        match first {
            Some(MISSING) => self.first[v] = i,
            _ => {
                self.others.insert(triple, i);
            }
        }
        i
    }

    /// The mesh: each vertex's attributes gathered from the raw lists, one list at a
    /// time so that only one raw list and its gathered copy are alive at once. Normals
    /// and UVs are kept only where every vertex has one.
    fn into_mesh(self, positions: Vec<Vec3>, texcoords: Vec<Vec2>, normals: Vec<Vec3>) -> Mesh {
        let Self {
            first,
            triples,
            others,
            indices,
        } = self;
        drop((first, others));
        let gather = |k: usize, list_empty: bool| -> bool {
            !list_empty && triples.iter().all(|t| t[k] != MISSING)
        };
        let uvs_complete = gather(1, texcoords.is_empty());
        let normals_complete = gather(2, normals.is_empty());
        // Where vertex `i` takes element `i` (files whose faces use each position once,
        // with its normal of the same number), the list is the gathered one: no copy.
        let identity = |len: usize, k: usize| {
            len == triples.len() && triples.iter().enumerate().all(|(i, t)| t[k] as usize == i)
        };
        fn pick<T: Copy + Default>(
            list: Vec<T>,
            k: usize,
            triples: &[[u32; 3]],
            identity: impl Fn(usize, usize) -> bool,
        ) -> Vec<T> {
            if identity(list.len(), k) {
                return list;
            }
            triples
                .iter()
                .map(|t| list.get(t[k] as usize).copied().unwrap_or_default())
                .collect()
        }
        let out_positions = pick(positions, 0, &triples, identity);
        let uvs = if uvs_complete {
            pick(texcoords, 1, &triples, identity)
        } else {
            Vec::new()
        };
        // The lists grew by doubling while the file streamed in: give back the rest.
        let mut indices = indices;
        indices.shrink_to_fit();
        let mut out_positions = out_positions;
        out_positions.shrink_to_fit();
        let mut uvs = uvs;
        uvs.shrink_to_fit();
        let mut mesh = Mesh {
            positions: out_positions,
            uvs,
            indices,
            ..Mesh::default()
        };
        if normals_complete {
            let mut given = pick(normals, 2, &triples, identity);
            for n in &mut given {
                *n = unit(*n);
            }
            if given.iter().all(|n| *n != Vec3::ZERO) {
                given.shrink_to_fit();
                mesh.normals = given;
                mesh.normals_given = true;
            }
        }
        mesh
    }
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

/// Whether no text file holds byte `b`: NUL or another control character than tab,
/// line feed, vertical tab, form feed and carriage return, or DEL.
#[inline]
fn is_binary(b: u8) -> bool {
    b < 0x20 && !matches!(b, b'\t' | b'\n' | 0x0b | 0x0c | b'\r') || b == 0x7f
}

/// The offset of the first binary byte in `bytes`, tested 64 bytes at a time (a loop
/// without early exit, which the compiler vectorises).
fn first_binary_byte(bytes: &[u8]) -> Option<usize> {
    let mut chunks = bytes.chunks(64);
    let mut offset = 0;
    for chunk in &mut chunks {
        if chunk.iter().fold(false, |any, &b| any | is_binary(b)) {
            return chunk.iter().position(|&b| is_binary(b)).map(|i| offset + i);
        }
        offset += chunk.len();
    }
    None
}

fn count_lines(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count()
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
    fn corners_resolve_as_the_indices_they_were() {
        // Built by the parser: a relative index within the piece, one reaching before
        // it, and one too far back for an `i32`.
        let mut p = Parser::new(Path::new("t.obj"), 0);
        p.piece.counts[0] = 10;
        let mut c = RawCorner::NONE;
        p.resolve(-1, 0, 1, &mut c).expect("relative");
        p.resolve(7, 1, 1, &mut c).expect("absolute");
        assert_eq!(c.resolved(0, 5, &p.piece.far), 5 + 9);
        assert_eq!(c.resolved(1, 5, &p.piece.far), 6);
        assert_eq!(c.resolved(2, 5, &p.piece.far), MISSING);
        let mut far = RawCorner::NONE;
        p.resolve(-3_000_000_000, 0, 2, &mut far).expect("far back");
        p.resolve(-20, 2, 2, &mut far).expect("before the piece");
        assert_eq!(p.piece.far, [10 - 3_000_000_000]);
        assert_eq!(far.resolved(0, 3_500_000_000, &p.piece.far), 500_000_010);
        assert_eq!(
            far.resolved(0, 5, &p.piece.far),
            MISSING - 1,
            "before the file"
        );
        assert_eq!(far.resolved(2, 100, &p.piece.far), 80);
        assert_eq!(p.piece.pending.len(), 2, "both reach before the piece");
        let mut big = RawCorner::NONE;
        p.resolve(i64::MAX, 0, 3, &mut big).expect("past the end");
        assert_eq!(big.resolved(0, 0, &p.piece.far), MISSING - 1);
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3000000000 1 2\n").expect_err("bad");
        assert_eq!(
            e.to_string(),
            "t.obj: line 4: face refers to vertex -3000000000, but the file has 3"
        );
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
