//! Edge lines: every mesh's type-2 lines and the type-5 lines that are a silhouette
//! from the camera, set up once a frame (clipped, projected, binned into bands) and
//! drawn into each band after the opaque parts and before the phantoms: depth-tested,
//! unlit, one output pixel wide.
//!
//! A line is drawn the way OpenGL draws an aliased wide line: along its major axis,
//! every sample column (or row) whose centre lies in the half-open span between its
//! ends gets a run of [`line_width`] samples across, centred on the line. Which samples
//! a line covers and their depths are computed from the line alone, the same way in
//! every band, so a line split over bands draws exactly the samples it would draw
//! whole, and the picture does not depend on the number of threads.
//!
//! Lines lie on their mesh's faces, so a face would hide half of each of its lines by
//! depth rounding and, where the face is seen at a grazing angle, by its depth slope
//! across the line's width. As LeoCAD does with `glPolygonOffset`, the faces of a mesh
//! with lines are pushed back by their steepest depth slope times half the line's width
//! plus one sample (`Item::depth_offset`), and each line moves [`LINE_DEPTH_BIAS`]
//! towards the viewer; an edge hidden behind other faces stays hidden.
//!
//! Most lines are a few samples long (a stud's edges), so a line's set-up would cost
//! more than its samples if it were done in every band it reaches. A short line (at
//! most [`MAX_LINE_SAMPLES`] columns or rows in the frame) is therefore walked once,
//! when it is binned: each of its samples goes, with its depth, to the chunk's list
//! ([`LineSample`]), each band keeps the runs of that list that fall in it, and a band
//! only depth-tests the samples of its runs. A longer line is binned whole, as one
//! marker entry in the runs of every band it reaches, and [`draw_line`] draws it band
//! by band. Either way a band draws in the lines' order and covers the samples
//! [`draw_line`] covers, at the same depths.

use crate::clip::clip_line;
use crate::fill::{Band, quantize};
use crate::frame::RenderSettings;
use crate::items::{Item, for_items};
use crate::viewport::{Viewport, ceil_i32, floor_i32};
use konstrukt_math::glam::{Vec3, Vec4};
use konstrukt_mesh::Paint as MeshPaint;

/// Lines per job of the line stage.
pub(crate) const LINE_CHUNK: usize = 2048;

/// The most columns (of an x-major line) or rows (of a y-major one) inside the frame
/// that a line may have to be set up as samples (see the module docs); a longer one is
/// drawn by [`draw_line`] in each band it reaches. It bounds a chunk's samples to
/// `LINE_CHUNK * MAX_LINE_SAMPLES` times the line width.
pub(crate) const MAX_LINE_SAMPLES: i32 = 64;

/// How far a line moves towards the viewer, in window depth, before its depth test:
/// some 16 units in the last place of depths near 1, more than the rounding of a face's
/// interpolated depth, far less than the depth between two parts.
pub(crate) const LINE_DEPTH_BIAS: f32 = 1.0e-6;

/// A line's width in samples: one output pixel.
pub(crate) fn line_width(settings: &RenderSettings) -> u32 {
    settings.line_width()
}

/// A line after setup: its ends in sample units with their window depths, its colour
/// and its part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ScreenLine {
    /// One end: x and y in samples, window depth.
    pub a: Vec3,
    /// The other end.
    pub b: Vec3,
    /// RGBA8.
    pub color: [u8; 4],
    /// The part it belongs to (written to the id buffer).
    pub id: u32,
}

impl ScreenLine {
    /// The line `ends` (in the mesh's frame) of `item` in `color`, clipped; `None` if
    /// none of it is in the frustum.
    #[inline]
    fn new(item: &Item<'_>, ends: &[Vec3; 2], color: [u8; 4], vp: &Viewport) -> Option<Self> {
        let (p, q) = clip_line(item.to_clip(ends[0]), item.to_clip(ends[1]), vp)?;
        Some(Self {
            a: vp.project_unsnapped(p),
            b: vp.project_unsnapped(q),
            color,
            id: item.id,
        })
    }

    /// The sample rows the line covers when `width` samples wide, in a frame of
    /// `vp`'s size; `None` if it covers no sample. A line with no sample centre in the
    /// span between its ends along its major axis (a line shorter than a sample, seen
    /// end-on) covers none, in any band: it is not set up (see [`draw_line`]). A
    /// y-major line covers the rows of that span exactly; an x-major one may reach
    /// half its width and a sample past its ends.
    fn rows(&self, width: u32, vp: &Viewport) -> Option<[usize; 2]> {
        let (w, h) = (vp.width as f32, vp.height as f32);
        let d = self.b - self.a;
        let (lo, hi) = (self.a.min(self.b), self.a.max(self.b));
        if d.x.abs() >= d.y.abs() {
            if d.x == 0.0 {
                return None;
            }
            let [c0, c1] = centres(lo.x, hi.x);
            if c0.max(0) > c1.min(vp.width as i32 - 1) {
                return None;
            }
        } else {
            let [r0, r1] = centres(lo.y, hi.y);
            let (r0, r1) = (r0.max(0), r1.min(vp.height as i32 - 1));
            if r0 > r1 {
                return None;
            }
            // Each row of the span gets a run of columns; none if all are off the frame.
            let reach = width as f32 * 0.5 + 1.0;
            if hi.x + reach < 0.0 || lo.x - reach >= w {
                return None;
            }
            return Some([r0 as usize, r1 as usize]);
        }
        let reach = width as f32 * 0.5 + 1.0;
        let lo = lo - Vec3::splat(reach);
        let hi = hi + Vec3::splat(reach);
        if hi.x < 0.0 || hi.y < 0.0 || lo.x >= w || lo.y >= h {
            return None;
        }
        Some([lo.y.max(0.0) as usize, (hi.y.min(h - 1.0)) as usize])
    }
}

impl ScreenLine {
    /// Calls `put(column, row, depth)` for every sample the line covers when `width`
    /// samples wide in a frame of `vp`'s size, in [`draw_line`]'s order and with its
    /// depths (before the bias), and returns `true`; or, if it has more than
    /// [`MAX_LINE_SAMPLES`] columns (rows) in the frame, returns `false` and calls
    /// nothing. It is [`draw_line`] into one band of the whole frame, without the
    /// per-band bounds.
    ///
    /// Only a line whose ends are within [`SHORT_REACH`] samples of the frame's origin
    /// (every line the pipeline sets up: the guard band bounds them) is walked here;
    /// any other is left to [`draw_line`].
    #[inline(always)]
    fn samples(&self, width: u32, vp: &Viewport, put: impl FnMut(i32, i32, f32)) -> bool {
        // Only x and y are rounded to samples; false for a NaN too.
        let (a, b) = (self.a, self.b);
        let xy = Vec4::new(a.x, a.y, b.x, b.y).abs();
        if !xy.cmplt(Vec4::splat(SHORT_REACH)).all() {
            return false;
        }
        if width == 1 {
            self.samples_of::<true>(1, vp, put)
        } else {
            self.samples_of::<false>(width, vp, put)
        }
    }

    /// [`Self::samples`], with the loop across the line unrolled when `THIN` (one
    /// sample wide).
    #[inline(always)]
    fn samples_of<const THIN: bool>(
        &self,
        width: u32,
        vp: &Viewport,
        mut put: impl FnMut(i32, i32, f32),
    ) -> bool {
        let (a, b) = (self.a, self.b);
        let d = b - a;
        let half = width as f32 * 0.5;
        let thick = if THIN { 1 } else { width as i32 };
        let (cols, rows) = (vp.width, vp.height);
        if d.x.abs() >= d.y.abs() {
            if d.x == 0.0 {
                return true; // seen end-on
            }
            let [c0, c1] = near_centres(a.x, b.x);
            let (c0, c1) = (c0.max(0), c1.min(cols as i32 - 1));
            if c1 - c0 >= MAX_LINE_SAMPLES {
                return false;
            }
            let inv = 1.0 / d.x;
            for c in c0..c1 + 1 {
                let t = (c as f32 + 0.5 - a.x) * inv;
                let y = a.y + t * d.y;
                let r0 = ceil_near(y - half - 0.5);
                if THIN {
                    if (r0 as u32) < rows {
                        put(c, r0, a.z + t * d.z);
                    }
                } else {
                    let z = a.z + t * d.z;
                    for r in across(r0, thick, rows) {
                        put(c, r, z);
                    }
                }
            }
        } else {
            let [r0, r1] = near_centres(a.y, b.y);
            let (r0, r1) = (r0.max(0), r1.min(rows as i32 - 1));
            if r1 - r0 >= MAX_LINE_SAMPLES {
                return false;
            }
            let inv = 1.0 / d.y;
            for r in r0..r1 + 1 {
                let t = (r as f32 + 0.5 - a.y) * inv;
                let x = a.x + t * d.x;
                let c0 = ceil_near(x - half - 0.5);
                if THIN {
                    if (c0 as u32) < cols {
                        put(c0, r, a.z + t * d.z);
                    }
                } else {
                    let z = a.z + t * d.z;
                    for c in across(c0, thick, cols) {
                        put(c, r, z);
                    }
                }
            }
        }
        true
    }
}

/// The samples `first..first + thick` that lie in `0..n`.
#[inline(always)]
fn across(first: i32, thick: i32, n: u32) -> std::ops::Range<i32> {
    first.max(0)..first.saturating_add(thick).min(n as i32)
}

/// How far from the frame's origin, in samples, the ends of a line walked by
/// [`ScreenLine::samples`] may be: the coordinates it rounds then stay below 2^22,
/// where [`ceil_near`] is [`ceil_i32`].
const SHORT_REACH: f32 = (1 << 20) as f32;

/// [`centres`] of the span between `p` and `q`, neither NaN and both of magnitude
/// below [`SHORT_REACH`], in fewer instructions.
#[inline(always)]
fn near_centres(p: f32, q: f32) -> [i32; 2] {
    let (lo, hi) = if p <= q { (p, q) } else { (q, p) };
    [ceil_near(lo - 0.5), ceil_near(hi - 0.5) - 1]
}

/// [`ceil_i32`] of a `v` of magnitude below 2^22, in fewer instructions than a
/// conversion: `v + 1.5·2^23` holds `v` rounded to the nearest integer in its low
/// mantissa bits, one more if that is below `v`. Another `v` gives another value,
/// without panicking.
#[inline(always)]
fn ceil_near(v: f32) -> i32 {
    const SHIFT: f32 = 12_582_912.0; // 1.5 · 2^23
    let m = v + SHIFT;
    let nearest = (m.to_bits() as i32).wrapping_sub(SHIFT.to_bits() as i32);
    nearest.wrapping_add(((m - SHIFT) < v) as i32)
}

/// The first and last sample (column or row) whose centre lies in the half-open span
/// `[lo, hi)`, unclamped (the first is past the last if there is none).
#[inline]
fn centres(lo: f32, hi: f32) -> [i32; 2] {
    [ceil_i32(lo - 0.5), ceil_i32(hi - 0.5) - 1]
}

/// An entry of a chunk's list: a sample of a short line, set up once, or a long line
/// that [`draw_line`] draws (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct LineSample {
    /// The sample's index in its band (row in the band times the frame's width plus
    /// column), or [`LONG_LINE`].
    pub at: u32,
    /// Its window depth less [`LINE_DEPTH_BIAS`], as [`draw_line`] tests it.
    pub z: f32,
    /// Its line, an index into [`LineBins::lines`].
    pub line: u32,
}

/// [`LineSample::at`] of a long line's entry: the band draws the whole line.
pub(crate) const LONG_LINE: u32 = u32::MAX;

/// The lines one chunk set up, and per band what of them it draws, in the chunk's
/// order.
#[derive(Default)]
pub(crate) struct LineBins {
    /// The short lines' samples and the long lines' entries, in the chunk's order.
    pub samples: Vec<LineSample>,
    /// Per band, the runs `[start, end)` of `samples` in it, in order. A long line's
    /// entry is in the runs of every band its rows reach.
    pub runs: Vec<Vec<[u32; 2]>>,
    /// The chunk's lines that are drawn.
    pub lines: Vec<ScreenLine>,
}

impl LineBins {
    /// Empties the bins and gives them `nbands` bands.
    fn reset(&mut self, nbands: usize) {
        self.runs.resize_with(nbands, Vec::new);
        self.runs.truncate(nbands);
        for b in &mut self.runs {
            b.clear();
        }
        self.samples.clear();
        self.lines.clear();
    }

    /// A writer that bins lines, `width` samples wide, into bands of `band_rows` rows
    /// of a frame of `vp`'s size, after those already in.
    fn writer<'b>(
        &'b mut self,
        width: u32,
        vp: &'b Viewport,
        band_rows: usize,
        behind: &'b [f32],
    ) -> LineWriter<'b> {
        let start = self.samples.len() as u32;
        LineWriter {
            bins: self,
            width,
            vp,
            behind,
            band_rows: band_rows as u32,
            band: 0,
            first: i32::MIN,
            start,
        }
    }

    /// Bins the one line `line` (see [`LineBins::writer`]).
    #[cfg(test)]
    fn push(&mut self, line: ScreenLine, width: u32, vp: &Viewport, band_rows: usize) {
        let mut writer = self.writer(width, vp, band_rows, &[]);
        writer.push(line);
        writer.finish();
    }
}

/// Appends the run `[start, end)` to a band's `runs`, joined to the last one if it
/// ends there.
#[inline]
fn add_run(runs: &mut Vec<[u32; 2]>, start: u32, end: u32) {
    match runs.last_mut() {
        Some(last) if last[1] == start => last[1] = end,
        _ => runs.push([start, end]),
    }
}

/// Bins lines in order: a short line's samples are appended to the chunk's samples,
/// each run of them in one band added to that band's runs when the run ends (at the
/// next band, the next long line, or [`LineWriter::finish`]); a long line is appended
/// as one [`LONG_LINE`] entry in the runs of every band its rows reach.
struct LineWriter<'b> {
    bins: &'b mut LineBins,
    /// The lines' width in samples.
    width: u32,
    vp: &'b Viewport,
    /// The frame's coarse buffer (`cull`), per sample: depths that the opaque parts,
    /// all drawn before any line, are sure to have drawn at or in front of; empty if
    /// there is none.
    behind: &'b [f32],
    band_rows: u32,
    /// The band of the samples since `start`, and its first row.
    band: usize,
    first: i32,
    start: u32,
}

impl LineWriter<'_> {
    /// Bins `line`; a line that covers no sample is left out.
    #[inline(always)]
    fn push(&mut self, line: ScreenLine) {
        let index = self.bins.lines.len() as u32;
        let before = self.bins.samples.len();
        if line.samples(self.width, self.vp, |c, r, z| self.put(c, r, z, index)) {
            if self.bins.samples.len() > before {
                self.bins.lines.push(line);
            }
            return;
        }
        let Some([r0, r1]) = line.rows(self.width, self.vp) else {
            return;
        };
        self.flush();
        let bins = &mut *self.bins;
        bins.lines.push(line);
        bins.samples.push(LineSample {
            at: LONG_LINE,
            z: 0.0,
            line: index,
        });
        let band_rows = self.band_rows as usize;
        for runs in &mut bins.runs[r0 / band_rows..=r1 / band_rows] {
            add_run(runs, self.start, self.start + 1);
        }
        self.start += 1;
    }

    /// Appends the sample at column `c`, row `r` of the frame, at depth `z`, of line
    /// `line`.
    #[inline(always)]
    fn put(&mut self, c: i32, r: i32, z: f32, line: u32) {
        debug_assert!(c >= 0 && r >= 0 && (c as u32) < self.vp.width);
        let z = z - LINE_DEPTH_BIAS;
        // A sample at or behind what the opaque parts draw there fails the depth test.
        if let Some(&far) = self
            .behind
            .get((r as u32 * self.vp.width + c as u32) as usize)
            && z >= far
        {
            return;
        }
        if r.wrapping_sub(self.first) as u32 >= self.band_rows {
            self.enter(r);
        }
        let at = (r - self.first) as u32 * self.vp.width + c as u32;
        self.bins.samples.push(LineSample { at, z, line });
    }

    /// Ends the run of the band so far and starts one in the band of row `r`.
    #[cold]
    fn enter(&mut self, r: i32) {
        self.flush();
        self.band = r as usize / self.band_rows as usize;
        self.first = (self.band * self.band_rows as usize) as i32;
    }

    /// Adds the samples since the last run to their band's runs.
    fn flush(&mut self) {
        let end = self.bins.samples.len() as u32;
        if end > self.start {
            add_run(&mut self.bins.runs[self.band], self.start, end);
        }
        self.start = end;
    }

    /// Adds the last run: the bins are complete.
    fn finish(mut self) {
        self.flush();
    }
}

/// Sets up the frame's lines `start..end` (each item's edges, then its conditional
/// edges that are a silhouette from the eye) and bins them into bands of `band_rows`
/// sample rows, leaving out the samples at or behind `behind` (the frame's coarse
/// buffer per sample, or empty).
#[allow(clippy::too_many_arguments)] // reason: one stage's inputs, called from one place
pub(crate) fn bin_lines(
    bins: &mut LineBins,
    nbands: usize,
    band_rows: usize,
    items: &[Item<'_>],
    start: usize,
    end: usize,
    vp: &Viewport,
    width: u32,
    behind: &[f32],
) {
    bins.reset(nbands);
    let mut writer = bins.writer(width, vp, band_rows, behind);
    for_items(items, start, end, Item::line_span, |item, lo, hi| {
        let mesh = item.mesh;
        let plain = mesh.edges.len();
        // The item's own colours, quantized once; a fixed colour per line.
        let rgba = |paint: MeshPaint| {
            let [r, g, b] = item.paint_rgb(paint).to_array().map(quantize);
            [r, g, b, 255]
        };
        let (main, edge) = (rgba(MeshPaint::Inherit), rgba(MeshPaint::InheritEdge));
        let color = |paint: MeshPaint| match paint {
            MeshPaint::Inherit => main,
            MeshPaint::InheritEdge => edge,
            fixed => rgba(fixed),
        };
        // Edges, then conditional edges, each read where it lies (one copy of the
        // ends merged from either list made every line's loads wait on its stores).
        let [k0, k1] = [item.line_base + lo, item.line_base + hi];
        for e in &mesh.edges[k0.min(plain)..k1.min(plain)] {
            if let Some(line) = ScreenLine::new(item, &e.ends, color(e.paint), vp) {
                writer.push(line);
            }
        }
        let conditional = &mesh.conditional_edges[k0.max(plain) - plain..k1.max(plain) - plain];
        for c in conditional.iter().filter(|c| c.is_visible_from(item.eye)) {
            if let Some(line) = ScreenLine::new(item, &c.ends, color(c.paint), vp) {
                writer.push(line);
            }
        }
    });
    writer.finish();
}

/// Draws what `bins` holds for band `index` into `band`, `width` samples wide: each
/// short line's samples depth-tested as [`draw_line`] tests them, each long line by
/// [`draw_line`].
pub(crate) fn draw_lines(band: &mut Band<'_>, bins: &LineBins, index: usize, width: u32) {
    for &[start, end] in &bins.runs[index] {
        for s in &bins.samples[start as usize..end as usize] {
            let i = s.at as usize;
            // A sample is always in the band; `LONG_LINE` never is.
            match band.depth.get(i) {
                Some(&depth) => {
                    if s.z < depth {
                        let line = &bins.lines[s.line as usize];
                        band.depth[i] = s.z;
                        band.color[i] = line.color;
                        band.ids[i] = line.id;
                    }
                }
                None => {
                    debug_assert_eq!(s.at, LONG_LINE);
                    if s.at == LONG_LINE {
                        draw_line(band, &bins.lines[s.line as usize], width);
                    }
                }
            }
        }
    }
}

/// Draws `line`, `width` samples wide, into the samples of `band` (see the module
/// docs): depth-tested with [`LINE_DEPTH_BIAS`], writing colour, depth and part id.
pub(crate) fn draw_line(band: &mut Band<'_>, line: &ScreenLine, width: u32) {
    let (a, b) = (line.a, line.b);
    let d = b - a;
    let half = width as f32 * 0.5;
    let (top, bottom) = (band.y0 as i32, (band.y0 + band.rows) as i32 - 1);
    let last_col = band.width as i32 - 1;
    let thick = width as i32;
    let mut put = |c: i32, r: i32, z: f32| {
        let i = (r - top) as usize * band.width + c as usize;
        let z = z - LINE_DEPTH_BIAS;
        if z < band.depth[i] {
            band.depth[i] = z;
            band.color[i] = line.color;
            band.ids[i] = line.id;
        }
    };
    if d.x.abs() >= d.y.abs() {
        // x-major: columns with centres in [min x, max x), a run of rows in each.
        if d.x == 0.0 {
            return; // seen end-on
        }
        let inv = 1.0 / d.x;
        let [c0, c1] = centres(a.x.min(b.x), a.x.max(b.x));
        let (mut c0, mut c1) = (c0.max(0), c1.min(last_col));
        // Only the columns whose run can reach the band's rows; a column more on
        // either side covers the rounding. The test per sample below decides.
        let slope = d.y * inv;
        let (ylo, yhi) = (top as f32 - half - 0.5, bottom as f32 + half + 1.5);
        if slope == 0.0 {
            if a.y < ylo || a.y > yhi {
                return;
            }
        } else {
            let xa = a.x + (ylo - a.y) / slope;
            let xb = a.x + (yhi - a.y) / slope;
            // Saturating: a nearly level line reaches far past `i32`'s range.
            c0 = c0.max(floor_i32(xa.min(xb)).saturating_sub(1));
            c1 = c1.min(ceil_i32(xa.max(xb)).saturating_add(1));
        }
        for c in c0..=c1 {
            let t = (c as f32 + 0.5 - a.x) * inv;
            let y = a.y + t * d.y;
            let z = a.z + t * d.z;
            let r0 = ceil_i32(y - half - 0.5);
            for r in r0.max(top)..=(r0 + thick - 1).min(bottom) {
                put(c, r, z);
            }
        }
    } else {
        // y-major: rows with centres in [min y, max y), a run of columns in each.
        let inv = 1.0 / d.y;
        let [r0, r1] = centres(a.y.min(b.y), a.y.max(b.y));
        let (r0, r1) = (r0.max(top), r1.min(bottom));
        for r in r0..=r1 {
            let t = (r as f32 + 0.5 - a.y) * inv;
            let x = a.x + t * d.x;
            let z = a.z + t * d.z;
            let c0 = ceil_i32(x - half - 0.5);
            for c in c0.max(0)..=(c0 + thick - 1).min(last_col) {
                put(c, r, z);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::NO_PART;

    /// A `w × h` sample buffer cut into bands of `rows`, every line drawn into each
    /// band; returns the colour buffer's red channel (255 where drawn) and depth.
    fn draw_banded(w: usize, h: usize, rows: usize, lines: &[ScreenLine], width: u32) -> Vec<u8> {
        let mut color = vec![[0u8; 4]; w * h];
        let mut depth = vec![1.0f32; w * h];
        let mut ids = vec![NO_PART; w * h];
        let (mut cs, mut ds, mut is) = (&mut color[..], &mut depth[..], &mut ids[..]);
        for y0 in (0..h).step_by(rows) {
            let n = rows.min(h - y0) * w;
            let (c, rest_c) = std::mem::take(&mut cs).split_at_mut(n);
            let (d, rest_d) = std::mem::take(&mut ds).split_at_mut(n);
            let (i, rest_i) = std::mem::take(&mut is).split_at_mut(n);
            (cs, ds, is) = (rest_c, rest_d, rest_i);
            let mut band = Band {
                width: w,
                y0,
                rows: rows.min(h - y0),
                color: c,
                depth: d,
                ids: i,
                tdepth: &mut [],
                pdepth: &mut [],
                pids: &mut [],
            };
            for l in lines {
                draw_line(&mut band, l, width);
            }
        }
        color.iter().map(|c| c[0]).collect()
    }

    fn line(a: [f32; 2], b: [f32; 2]) -> ScreenLine {
        ScreenLine {
            a: Vec3::new(a[0], a[1], 0.5),
            b: Vec3::new(b[0], b[1], 0.5),
            color: [255, 0, 0, 255],
            id: 1,
        }
    }

    #[test]
    fn a_horizontal_line_covers_its_columns_and_width_rows() {
        // From x 2.0 to 9.0 at y 5.0: columns whose centres are in [2, 9) are 2..=8.
        for width in [1, 2, 4] {
            let got = draw_banded(12, 12, 12, &[line([2.0, 5.2], [9.0, 5.2])], width);
            for r in 0..12 {
                for c in 0..12 {
                    // Rows whose centres are within half the width of y = 5.2.
                    let dy = r as f32 + 0.5 - 5.2;
                    let want = (2..=8).contains(&c)
                        && dy >= -(width as f32) / 2.0
                        && dy < width as f32 / 2.0;
                    assert_eq!(got[r * 12 + c] == 255, want, "({c}, {r}) width {width}");
                }
            }
            let drawn = got.iter().filter(|&&v| v == 255).count();
            assert_eq!(drawn, 7 * width as usize);
        }
    }

    #[test]
    fn bands_draw_the_same_samples_as_one_buffer() {
        // The oracle: every line drawn whole into one band must cover what the same
        // lines cover when drawn band by band (bands of 1, 3, 16 and 32 rows).
        let mut bits = crate::xorshift32(0x9e37_79b9);
        let mut next = || {
            let seed = bits();
            (seed % 4000) as f32 / 100.0 - 4.0
        };
        let lines: Vec<ScreenLine> = (0..60)
            .map(|_| line([next(), next()], [next(), next()]))
            .collect();
        for width in [1, 2, 4] {
            let whole = draw_banded(32, 32, 32, &lines, width);
            assert!(whole.iter().filter(|&&v| v == 255).count() > 200);
            for rows in [1, 3, 16, 32] {
                assert!(
                    draw_banded(32, 32, rows, &lines, width) == whole,
                    "bands of {rows}, width {width}"
                );
            }
        }
    }

    #[test]
    fn a_line_draws_only_in_the_rows_it_is_binned_to() {
        // The oracle: each line drawn alone into the whole buffer covers only rows
        // inside `rows`, and nothing where `rows` is `None` (most lines shorter than a
        // sample, some long ones off the frame).
        let mut next = crate::xorshift32(0x2545_f491);
        let (w, h) = (24usize, 20usize);
        let vp = Viewport::new(w as u32, h as u32);
        let (mut none, mut some) = (0, 0);
        for k in 0..4000 {
            let mut coord = |span: f32| (next() % 10_000) as f32 / 10_000.0 * span;
            let a = [coord(32.0) - 4.0, coord(28.0) - 4.0];
            let reach = if k % 2 == 0 { 1.5 } else { 30.0 };
            let b = [
                a[0] + coord(2.0 * reach) - reach,
                a[1] + coord(2.0 * reach) - reach,
            ];
            let l = line(a, b);
            for width in [1, 2, 4] {
                let got = draw_banded(w, h, h, &[l], width);
                let drawn: Vec<usize> = (0..h)
                    .filter(|&r| got[r * w..(r + 1) * w].contains(&255))
                    .collect();
                match l.rows(width, &vp) {
                    None => {
                        none += 1;
                        assert!(drawn.is_empty(), "{l:?} width {width}: {drawn:?}");
                    }
                    Some([r0, r1]) => {
                        some += 1;
                        assert!(r0 <= r1 && r1 < h, "{l:?}");
                        assert!(
                            drawn.iter().all(|r| (r0..=r1).contains(r)),
                            "{l:?} width {width}: {drawn:?} outside {r0}..={r1}"
                        );
                    }
                }
            }
        }
        assert!(none > 1000 && some > 1000, "{none} {some}");
    }

    /// A `w × h` frame's colour, depth and id buffers, cut into bands of `rows`; `draw`
    /// is called with each band and its index.
    fn banded(
        w: usize,
        h: usize,
        rows: usize,
        draw: impl FnMut(&mut Band<'_>, usize),
    ) -> (Vec<[u8; 4]>, Vec<u32>, Vec<u32>) {
        banded_over(w, h, rows, vec![1.0; w * h], draw)
    }

    /// [`banded`] over the depths `depth` (`w × h`) instead of the far plane.
    fn banded_over(
        w: usize,
        h: usize,
        rows: usize,
        mut depth: Vec<f32>,
        mut draw: impl FnMut(&mut Band<'_>, usize),
    ) -> (Vec<[u8; 4]>, Vec<u32>, Vec<u32>) {
        let mut color = vec![[0u8; 4]; w * h];
        let mut ids = vec![NO_PART; w * h];
        let bands = color
            .chunks_mut(rows * w)
            .zip(depth.chunks_mut(rows * w))
            .zip(ids.chunks_mut(rows * w));
        for (index, ((c, d), i)) in bands.enumerate() {
            let mut band = Band {
                width: w,
                y0: index * rows,
                rows: c.len() / w,
                color: c,
                depth: d,
                ids: i,
                tdepth: &mut [],
                pdepth: &mut [],
                pids: &mut [],
            };
            draw(&mut band, index);
        }
        (color, depth.iter().map(|z| z.to_bits()).collect(), ids)
    }

    #[test]
    fn binned_samples_and_long_lines_draw_what_draw_line_draws() {
        // The oracle: random lines (short and long, some off the frame, some seen
        // end-on, each its own colour, many at equal depths so that the order decides)
        // binned and drawn band by band give the colours, depths and ids that
        // `draw_line` gives drawing each line whole, in order, into one band.
        let (w, h) = (96usize, 80usize);
        let vp = Viewport::new(w as u32, h as u32);
        let lines = random_lines(0x6a09_e667);
        for width in [1, 2, 4] {
            let whole = banded(w, h, h, |band, _| {
                for l in &lines {
                    draw_line(band, l, width);
                }
            });
            assert!(whole.2.iter().filter(|&&id| id != NO_PART).count() > 1000);
            for rows in [1, 3, 16, 32, 80] {
                let mut bins = LineBins::default();
                bins.reset(h.div_ceil(rows));
                let mut writer = bins.writer(width, &vp, rows, &[]);
                for l in &lines {
                    writer.push(*l);
                }
                writer.finish();
                let entries = || {
                    bins.runs
                        .iter()
                        .flatten()
                        .flat_map(|&[s, e]| &bins.samples[s as usize..e as usize])
                };
                let long = entries().filter(|s| s.at == LONG_LINE).count();
                let short = entries().count() - long;
                assert!(long > 50 && short > 2000, "{long} {short}");
                let got = banded(w, h, rows, |band, index| {
                    draw_lines(band, &bins, index, width);
                });
                assert!(got == whole, "bands of {rows}, width {width}");
            }
        }
    }

    #[test]
    fn samples_behind_the_coarse_buffer_are_left_out_and_the_picture_stays() {
        // Over a depth buffer `drawn` (the opaque parts), lines binned with a coarse
        // buffer at or behind it (`behind >= drawn` everywhere, equal at many samples
        // and equal to the lines' own biased depth at some) draw what they draw binned
        // without it, and fewer samples are binned.
        let (w, h) = (96usize, 80usize);
        let vp = Viewport::new(w as u32, h as u32);
        let lines = random_lines(0x510e_527f);
        let mut bits = crate::xorshift32(0x9b05_688c);
        let mut drawn = vec![1.0f32; w * h];
        let mut behind = vec![1.0f32; w * h];
        for (d, b) in drawn.iter_mut().zip(&mut behind) {
            let seed = bits();
            *d = match seed % 4 {
                0 => 1.0,
                1 => 0.5 - LINE_DEPTH_BIAS, // a flat line's own depth
                _ => 0.3 + (seed >> 8) as f32 / (1 << 24) as f32 * 0.4,
            };
            *b = match (seed >> 4) % 3 {
                0 => *d,
                1 => (*d + 0.05).min(1.0),
                _ => 1.0,
            };
        }
        for width in [1, 2, 4] {
            let whole = banded_over(w, h, h, drawn.clone(), |band, _| {
                for l in &lines {
                    draw_line(band, l, width);
                }
            });
            for rows in [1, 16, 80] {
                let binned = |coarse: &[f32]| {
                    let mut bins = LineBins::default();
                    bins.reset(h.div_ceil(rows));
                    let mut writer = bins.writer(width, &vp, rows, coarse);
                    for l in &lines {
                        writer.push(*l);
                    }
                    writer.finish();
                    bins
                };
                let (all, fewer) = (binned(&[]), binned(&behind));
                assert!(
                    fewer.samples.len() * 10 < all.samples.len() * 9,
                    "{} of {}",
                    fewer.samples.len(),
                    all.samples.len()
                );
                let got = banded_over(w, h, rows, drawn.clone(), |band, index| {
                    draw_lines(band, &fewer, index, width);
                });
                assert!(got == whole, "bands of {rows}, width {width}");
            }
        }
    }

    /// 600 random lines in a 96 × 80 frame: short and long, some off the frame, some
    /// seen end-on, some beyond `SHORT_REACH`, each its own colour, many at equal
    /// depths.
    fn random_lines(seed: u32) -> Vec<ScreenLine> {
        let mut bits = crate::xorshift32(seed);
        let mut next = move || {
            let seed = bits();
            (seed % 10_000) as f32 / 10_000.0
        };
        (0..600u32)
            .map(|k| {
                let a = [next() * 120.0 - 12.0, next() * 100.0 - 10.0];
                let reach = [2.0, 6.0, 90.0, 300.0][k as usize % 4];
                let mut b = [
                    a[0] + (next() * 2.0 - 1.0) * reach,
                    a[1] + (next() * 2.0 - 1.0) * reach,
                ];
                if k % 37 == 0 {
                    b = a;
                }
                if k % 41 == 0 {
                    b[0] += 3.0e6; // beyond `SHORT_REACH`
                }
                let z = |flat: bool, v: f32| if flat { 0.5 } else { 0.3 + 0.4 * v };
                ScreenLine {
                    a: Vec3::new(a[0], a[1], z(k % 3 != 0, next())),
                    b: Vec3::new(b[0], b[1], z(k % 3 != 0, next())),
                    color: [k as u8, (k >> 8) as u8, 9, 255],
                    id: k,
                }
            })
            .collect()
    }

    #[test]
    fn ceil_near_is_ceil_i32_below_2_to_the_22() {
        let mut bits = crate::xorshift32(0x3c6e_f372);
        let edge = 4_194_304.0f32; // 2^22
        let mut values = vec![0.0, -0.0, 0.5, -0.5, 1.0, -1.0, -1.5, 2.5, edge.next_down()];
        values.push(-edge.next_down());
        for _ in 0..300_000 {
            let seed = bits();
            // Values near small integers and halves, and any below 2^22.
            values.push((seed % 2_000_000) as f32 / 256.0 - 4000.0);
            values.push((seed % 16_000) as f32 * 0.5 - 4000.0);
            let any = f32::from_bits(seed);
            if any.abs() < edge {
                values.push(any);
            }
            let _ = ceil_near(any); // no panic elsewhere
        }
        for v in values {
            assert_eq!(ceil_near(v), ceil_i32(v), "{v:e}");
        }
        for v in [f32::NAN, f32::INFINITY, -f32::MAX, 3.0e9] {
            let _ = ceil_near(v);
        }
    }

    #[test]
    fn a_short_line_bins_its_samples_in_order_and_a_long_one_a_marker() {
        let vp = Viewport::new(100, 40);
        let mut bins = LineBins::default();
        bins.reset(5);
        // From x 2.0 to 5.0 at y 7.5: columns 2, 3 and 4 of row 7, in band 0 of 8 rows.
        bins.push(line([2.0, 7.5], [5.0, 7.5]), 1, &vp, 8);
        // Down column 1 from y 6.0 to 10.0: rows 6 and 7 in band 0, 8 and 9 in band 1.
        bins.push(line([1.5, 6.0], [1.5, 10.0]), 1, &vp, 8);
        // Too short to cover a sample centre: left out.
        bins.push(line([3.1, 20.6], [3.4, 20.9]), 1, &vp, 8);
        // Across the frame: a marker in every band it reaches.
        bins.push(line([0.0, 30.2], [100.0, 38.7]), 1, &vp, 8);
        // Back in band 0: columns 10 and 11 of row 2.
        bins.push(line([10.0, 2.5], [12.0, 2.5]), 1, &vp, 8);
        assert_eq!(bins.lines.len(), 4);
        // Not walked: a NaN, and an end beyond `SHORT_REACH`.
        for far in [f32::NAN, 2.0e6] {
            assert!(!line([far, 2.5], [2.0, 2.5]).samples(1, &vp, |_, _, _| ()));
        }
        let ats = |b: usize| {
            bins.runs[b]
                .iter()
                .flat_map(|&[s, e]| &bins.samples[s as usize..e as usize])
                .map(|s| (s.at, s.line))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            ats(0),
            vec![
                (702, 0),
                (703, 0),
                (704, 0),
                (601, 1),
                (701, 1),
                (210, 3),
                (211, 3)
            ]
        );
        assert_eq!(ats(1), vec![(1, 1), (101, 1)]);
        assert!(ats(2).is_empty());
        assert_eq!(ats(3), vec![(LONG_LINE, 2)]);
        assert_eq!(ats(4), vec![(LONG_LINE, 2)]);
        assert_eq!(bins.samples[0].z, 0.5 - LINE_DEPTH_BIAS);
        // Lines 0 and 1 join in one run of band 0; line 1 goes on in band 1 and line 2
        // is in bands 3 and 4 before line 3 comes back to band 0.
        assert_eq!(bins.runs[0], vec![[0, 5], [8, 10]]);
        assert_eq!(bins.runs[1], vec![[5, 7]]);
        assert_eq!(bins.runs[3], vec![[7, 8]]);
        assert_eq!(bins.runs[4], vec![[7, 8]]);
    }

    #[test]
    fn lines_are_depth_tested_and_one_seen_end_on_draws_nothing() {
        let (w, h) = (8usize, 4usize);
        let mut color = vec![[0u8; 4]; w * h];
        let mut depth = vec![0.3f32; w * h];
        depth[..w].fill(1.0); // row 0 empty, the rest behind a face at 0.3
        let mut ids = vec![NO_PART; w * h];
        let mut band = Band {
            width: w,
            y0: 0,
            rows: h,
            color: &mut color,
            depth: &mut depth,
            ids: &mut ids,
            tdepth: &mut [],
            pdepth: &mut [],
            pids: &mut [],
        };
        // A vertical line at depth 0.5 down column 3: only row 0 shows it.
        draw_line(&mut band, &line([3.5, 0.0], [3.5, 4.0]), 1);
        let point = ScreenLine {
            a: Vec3::new(6.5, 1.5, 0.1),
            b: Vec3::new(6.5, 1.5, 0.2),
            ..line([0.0; 2], [0.0; 2])
        };
        draw_line(&mut band, &point, 1);
        let drawn: Vec<usize> = (0..w * h).filter(|&i| color[i][0] == 255).collect();
        assert_eq!(drawn, vec![3]);
        assert_eq!(ids[3], 1);
        assert!((depth[3] - (0.5 - LINE_DEPTH_BIAS)).abs() < 1e-7);
    }
}
