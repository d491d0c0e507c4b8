//! The per-sample loops: one triangle's depth and attribute planes, and the runs of
//! samples it covers in one band, depth-tested, shaded and written (or blended).
//!
//! Depth and the attributes are interpolated in `f32` from plane equations: depth and
//! `1/w` linearly in screen space, the other attributes as `a/w` divided by the
//! interpolated `1/w` (perspective-correct).

use crate::frame::{NO_PART, NO_PHANTOM};
use crate::setup::Setup;
use crate::viewport::{SUB, ScreenVertex};
use konstrukt_math::glam::{Vec2, Vec4};
use konstrukt_mesh::Texture;

#[cfg(target_arch = "x86_64")]
mod row_edges;
#[cfg(target_arch = "x86_64")]
mod span_avx2;
#[cfg(target_arch = "x86_64")]
use span_avx2::Avx2;

/// Elsewhere there is no AVX2 kernel: no token is ever made.
#[cfg(not(target_arch = "x86_64"))]
#[derive(Clone, Copy)]
enum Avx2 {}

#[cfg(not(target_arch = "x86_64"))]
impl Avx2 {
    fn detect() -> Option<Self> {
        None
    }

    fn fill_opaque<const FLAT: bool, const TINT: bool, const IDS: bool>(
        self,
        _: &mut Band<'_>,
        _: &[ScreenVertex; 3],
        _: &Paint<'_>,
    ) -> bool {
        match self {}
    }
}

/// One band of rows of the sample buffers, owned by one worker.
pub(crate) struct Band<'a> {
    /// Samples per row.
    pub width: usize,
    /// The band's first row in the frame.
    pub y0: usize,
    /// Rows in the band.
    pub rows: usize,
    /// RGBA8 colour.
    pub color: &'a mut [[u8; 4]],
    /// Window depth.
    pub depth: &'a mut [f32],
    /// Part ids; empty in a frame without them (see `RenderSettings::part_ids`), where
    /// the opaque parts' AVX2 fill writes none (the other fills lend themselves a
    /// scratch band; the lines need the pipeline to lend them one).
    pub ids: &'a mut [u32],
    /// Depth of the nearest translucent part in front of the opaque ones (empty when
    /// there are no translucent parts).
    pub tdepth: &'a mut [f32],
    /// Depth of the nearest phantom (empty when there are no phantoms).
    pub pdepth: &'a mut [f32],
    /// Index of the nearest phantom (empty when there are no phantoms).
    pub pids: &'a mut [u32],
}

impl Band<'_> {
    /// The same band, borrowed again (to swap one of its buffers for a while).
    pub(crate) fn reborrow(&mut self) -> Band<'_> {
        Band {
            width: self.width,
            y0: self.y0,
            rows: self.rows,
            color: self.color,
            depth: self.depth,
            ids: self.ids,
            tdepth: self.tdepth,
            pdepth: self.pdepth,
            pids: self.pids,
        }
    }

    /// `draw` of this band with its part ids swapped for this thread's scratch ids:
    /// for a band of a frame without them ([`Band::ids`] empty), whose loops write ids
    /// all the same. The scratch is written, never read (so never cleared), and stays
    /// in the cache. Not re-entered: inside it, the band has ids.
    pub(crate) fn with_scratch_ids<R>(&mut self, draw: impl FnOnce(&mut Band<'_>) -> R) -> R {
        SCRATCH_IDS.with_borrow_mut(|scratch| {
            let len = self.color.len();
            scratch.resize(scratch.len().max(len), NO_PART);
            draw(&mut Band {
                ids: &mut scratch[..len],
                ..self.reborrow()
            })
        })
    }

    /// Clears the band for a new frame: the background colour, depth 1 (and the
    /// translucent parts' and phantoms' depths), no part, no phantom.
    pub(crate) fn clear(&mut self, background: [u8; 4]) {
        fill_by_copies(self.color, background);
        fill_by_copies(self.depth, 1.0);
        self.ids.fill(NO_PART);
        fill_by_copies(self.tdepth, 1.0);
        fill_by_copies(self.pdepth, 1.0);
        self.pids.fill(NO_PHANTOM);
    }
}

/// Sets every element of `buf` to `value`, copying blocks of 8 KiB from one made on
/// the stack. The same bytes as `buf.fill(value)`, which for a value whose bytes
/// differ (the colour, depth 1) is a loop of 16-byte stores; the copy is the C
/// library's, whose large-block path wrote a band's colour and depth some 20 % faster
/// here (the part ids, all bytes 0xff, are a `memset` already).
fn fill_by_copies<T: Copy>(buf: &mut [T], value: T) {
    const BLOCK: usize = 2048;
    let block = [value; BLOCK];
    for chunk in buf.chunks_mut(BLOCK) {
        chunk.copy_from_slice(&block[..chunk.len()]);
    }
}

/// What a triangle is painted with, besides its vertices. Each option picks a variant
/// of the fill loop (see [`draw_triangle`]).
#[derive(Clone, Copy)]
pub(crate) struct Paint<'a> {
    /// Flat shading's face colour; `None` interpolates the vertex colours (Gouraud).
    pub flat: Option<[f32; 3]>,
    /// The part's texture, multiplied with the colour.
    pub texture: Option<&'a Texture>,
    /// A translucent part's or a phantom's coverage: blended over the opaque parts,
    /// depth-tested against them without writing depth, and kept in the id buffer (a
    /// part, see [`Paint::phantom`]) or the phantom buffer (a phantom) where it is the
    /// nearest of its kind. `None`: opaque.
    pub alpha: Option<f32>,
    /// A blended triangle is a phantom's, not a translucent part's.
    pub phantom: bool,
    /// Written to the id buffer (a part id), or the phantom buffer (a phantom index).
    pub id: u32,
    /// A tinted triangle's colour (see `items`), multiplying the interpolated vertex
    /// colours, which hold the light alone. `None`: the vertex colours are final. Only
    /// for Gouraud-shaded triangles (flat shading lights the face's colour).
    pub tint: Option<[f32; 3]>,
    /// Polygon offset: the triangle's depth is pushed away by this many samples' worth
    /// of its steepest depth slope, so that edge lines drawn on it stay in front of it.
    /// 0 for meshes without lines.
    pub depth_offset: f32,
}

/// Draws one triangle into `band`.
///
/// Every option of `paint` is a const parameter of the fill loop, so the loop tests none
/// of them per sample. They become parameters one at a time, each step passing on the
/// ones already chosen: another option adds one step here, where a match over every
/// combination would double.
#[inline(always)]
pub(crate) fn draw_triangle(band: &mut Band<'_>, tri: &[ScreenVertex; 3], paint: &Paint<'_>) {
    if paint.texture.is_some() {
        choose_flat::<true>(band, tri, paint);
    } else {
        choose_flat::<false>(band, tri, paint);
    }
}

#[inline(always)]
fn choose_flat<const TEX: bool>(band: &mut Band<'_>, tri: &[ScreenVertex; 3], paint: &Paint<'_>) {
    if paint.flat.is_some() {
        choose_blend::<TEX, true>(band, tri, paint);
    } else {
        choose_blend::<TEX, false>(band, tri, paint);
    }
}

#[inline(always)]
fn choose_blend<const TEX: bool, const FLAT: bool>(
    band: &mut Band<'_>,
    tri: &[ScreenVertex; 3],
    paint: &Paint<'_>,
) {
    if paint.alpha.is_some() {
        if !FLAT && paint.tint.is_some() {
            fill::<TEX, false, true, true>(band, tri, paint);
        } else {
            fill::<TEX, FLAT, true, false>(band, tri, paint);
        }
    } else if !FLAT && paint.tint.is_some() {
        fill::<TEX, false, false, true>(band, tri, paint);
    } else {
        fill::<TEX, FLAT, false, false>(band, tri, paint);
    }
}

/// The fill loop for one choice of options. `TEX`: multiply by the texture at the
/// interpolated UV. `FLAT`: the face colour instead of the interpolated vertex colour.
/// `BLEND`: a translucent part or a phantom (see [`Paint::alpha`]). `TINT`: multiply the interpolated colour
/// by [`Paint::tint`].
#[inline(never)]
fn fill<const TEX: bool, const FLAT: bool, const BLEND: bool, const TINT: bool>(
    band: &mut Band<'_>,
    tri: &[ScreenVertex; 3],
    paint: &Paint<'_>,
) {
    let ids = !band.ids.is_empty();
    if !BLEND
        && !TEX
        && let Some(avx2) = Avx2::detect()
        && match ids {
            true => avx2.fill_opaque::<FLAT, TINT, true>(band, tri, paint),
            false => avx2.fill_opaque::<FLAT, TINT, false>(band, tri, paint),
        }
    {
        return;
    }
    if !ids && !band.color.is_empty() {
        // A frame without part ids: the loops below write them all the same.
        return band.with_scratch_ids(|band| fill::<TEX, FLAT, BLEND, TINT>(band, tri, paint));
    }
    let limit = [band.y0 as i32, (band.y0 + band.rows) as i32 - 1];
    let Some(setup) = Setup::new(tri, band.width as u32, limit) else {
        return;
    };
    let [c0, _] = setup.cols;
    let [r0, _] = setup.rows;
    let (lo, hi) = planes::<TEX, FLAT>(&setup, paint);
    let look = Look::new::<TINT>(paint);
    let alpha = paint.alpha.unwrap_or(1.0);
    let id = paint.id;

    if !BLEND
        && !TEX
        && blocks_allowed()
        && let Some(edges) = setup.block_edges()
    {
        opaque_block::<FLAT, TINT>(band, &setup, edges, &lo, &hi, &look, id);
        return;
    }
    let width = band.width;
    let y0 = band.y0;
    setup.spans(|r, first, last| {
        let row = RowPlanes::at(&lo, &hi, (r - r0) as f32);
        let a = (r as usize - y0) * width + first as usize;
        let n = (last - first + 1) as usize;
        let depth = &mut band.depth[a..a + n];
        let color = &mut band.color[a..a + n];
        let kx = (first - c0) as f32;
        if BLEND {
            let nearest = if paint.phantom {
                NearestRun {
                    depth: &mut band.pdepth[a..a + n],
                    ids: &mut band.pids[a..a + n],
                    alpha,
                }
            } else {
                NearestRun {
                    depth: &mut band.tdepth[a..a + n],
                    ids: &mut band.ids[a..a + n],
                    alpha,
                }
            };
            blended_span::<TEX, FLAT, TINT>(depth, color, nearest, &row, kx, &look, id);
        } else {
            let ids = &mut band.ids[a..a + n];
            if TEX {
                textured_span::<FLAT, TINT>(depth, color, ids, &row, kx, &look, id);
            } else {
                opaque_span::<FLAT, TINT>(depth, color, ids, &row, kx, &look, id);
            }
        }
    });
}

thread_local! {
    /// A thread's scratch part ids ([`Band::with_scratch_ids`]): written, never read.
    static SCRATCH_IDS: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A set-up triangle's planes, in sample units from sample `(cols[0], rows[0])`:
/// depth (pushed back by the polygon offset), `1/w` and the first two attributes over
/// `1/w` (`lo`); the other three (`hi`, unused by an untextured flat fill).
#[inline(always)]
fn planes<const TEX: bool, const FLAT: bool>(setup: &Setup, paint: &Paint<'_>) -> (Plane, Plane) {
    let v = &setup.v;
    let [c0, _] = setup.cols;
    let [r0, _] = setup.rows;
    // Plane equations in sample units, origin at vertex 0, then moved to sample (c0, r0).
    let s = 1.0 / SUB as f32;
    let x0 = v[0].x as f32 * s;
    let y0 = v[0].y as f32 * s;
    let (d1x, d1y) = ((v[1].x - v[0].x) as f32 * s, (v[1].y - v[0].y) as f32 * s);
    let (d2x, d2y) = ((v[2].x - v[0].x) as f32 * s, (v[2].y - v[0].y) as f32 * s);
    let inv_area = 1.0 / (setup.area as f32 * s * s);
    let lo = |p: &ScreenVertex| Vec4::new(p.z, p.q, p.aq[0], p.aq[1]);
    let hi = |p: &ScreenVertex| Vec4::new(p.aq[2], p.aq[3], p.aq[4], 0.0);
    let ox = c0 as f32 + 0.5 - x0;
    let oy = r0 as f32 + 0.5 - y0;
    let plane = |f0: Vec4, f1: Vec4, f2: Vec4| {
        let (g1, g2) = (f1 - f0, f2 - f0);
        let ddx = (g1 * d2y - g2 * d1y) * inv_area;
        let ddy = (g2 * d1x - g1 * d2x) * inv_area;
        Plane {
            at: f0 + ddx * ox + ddy * oy,
            ddx,
            ddy,
        }
    };
    let mut lo = plane(lo(&v[0]), lo(&v[1]), lo(&v[2]));
    if paint.depth_offset > 0.0 {
        lo.at.x += paint.depth_offset * lo.ddx.x.abs().max(lo.ddy.x.abs());
    }
    let hi = if FLAT && !TEX {
        Plane::default()
    } else {
        plane(hi(&v[0]), hi(&v[1]), hi(&v[2]))
    };
    (lo, hi)
}

/// What a sample's colour is made of besides the interpolated planes.
struct Look<'a> {
    /// The face colour, used when the loop is flat-shaded.
    flat: [f32; 3],
    /// The tint, used when the loop is tinted.
    tint: [f32; 3],
    /// The texture, used when the loop is textured.
    texture: Option<&'a Texture>,
}

impl<'a> Look<'a> {
    /// What `paint` gives the fill loop (the tint only where `TINT`).
    #[inline(always)]
    fn new<const TINT: bool>(paint: &Paint<'a>) -> Self {
        Self {
            flat: paint.flat.unwrap_or_default(),
            tint: match paint.tint {
                Some(t) if TINT => t,
                _ => [1.0; 3],
            },
            texture: paint.texture,
        }
    }
}

/// One run of the buffers that keep the nearest blended thing (a translucent part's
/// depth and the part ids, or the phantom buffers), and the blended coverage.
struct NearestRun<'a> {
    depth: &'a mut [f32],
    ids: &'a mut [u32],
    alpha: f32,
}

/// A translucent part's or a phantom's run of samples: blended where it is in front
/// of the opaque parts, and kept in `nearest` where it is the nearest of its kind.
#[inline(always)]
fn blended_span<const TEX: bool, const FLAT: bool, const TINT: bool>(
    depth: &[f32],
    color: &mut [[u8; 4]],
    nearest: NearestRun<'_>,
    p: &RowPlanes,
    mut kx: f32,
    look: &Look<'_>,
    id: u32,
) {
    let dzdx = p.lo_dx.x;
    let t = nearest.alpha;
    for j in 0..depth.len() {
        let z = p.lo.x + dzdx * kx;
        if z < depth[j] {
            let px = shade::<TEX, FLAT, TINT>(p, kx, look);
            let dst = color[j];
            let mix = |d: u8, s: f32| (d as f32 * (1.0 - t) + s * 255.0 * t + 0.5) as u8;
            color[j] = [
                mix(dst[0], px[0]),
                mix(dst[1], px[1]),
                mix(dst[2], px[2]),
                255,
            ];
            if z < nearest.depth[j] {
                nearest.depth[j] = z;
                nearest.ids[j] = id;
            }
        }
        kx += 1.0;
    }
}

/// An opaque, textured run of samples, one at a time.
#[inline(always)]
fn textured_span<const FLAT: bool, const TINT: bool>(
    depth: &mut [f32],
    color: &mut [[u8; 4]],
    ids: &mut [u32],
    p: &RowPlanes,
    mut kx: f32,
    look: &Look<'_>,
    id: u32,
) {
    let dzdx = p.lo_dx.x;
    for j in 0..depth.len() {
        let z = p.lo.x + dzdx * kx;
        if z < depth[j] {
            let px = shade::<true, FLAT, TINT>(p, kx, look);
            depth[j] = z;
            ids[j] = id;
            color[j] = [quantize(px[0]), quantize(px[1]), quantize(px[2]), 255];
        }
        kx += 1.0;
    }
}

/// A row's plane values and their change per column.
struct RowPlanes {
    lo: Vec4,
    lo_dx: Vec4,
    hi: Vec4,
    hi_dx: Vec4,
}

impl RowPlanes {
    /// The planes `lo` and `hi` at row `ky` below their origin.
    #[inline(always)]
    fn at(lo: &Plane, hi: &Plane, ky: f32) -> Self {
        Self {
            lo: lo.at + lo.ddy * ky,
            lo_dx: lo.ddx,
            hi: hi.at + hi.ddy * ky,
            hi_dx: hi.ddx,
        }
    }
}

#[cfg(test)]
thread_local! {
    /// Set by a test to draw every triangle by its runs ([`Setup::spans`]).
    static NO_BLOCKS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether small triangles are filled by [`opaque_block`] (always, but in the test
/// that compares it with the runs).
#[inline(always)]
fn blocks_allowed() -> bool {
    #[cfg(test)]
    return !NO_BLOCKS.get();
    #[cfg(not(test))]
    true
}

/// An opaque, untextured row's values four columns at a time: each lane's depth and
/// colour at column offset `k` from the plane origin (`Vec4` lanes: SSE2 on x86-64,
/// scalar elsewhere). [`opaque_span`] and [`opaque_block`] both take their samples'
/// values from here, so a sample gets the same bytes whichever of them draws it.
struct OpaqueLanes {
    z: [Vec4; 2],
    q: [Vec4; 2],
    r: [Vec4; 2],
    g: [Vec4; 2],
    b: [Vec4; 2],
    tint: [Vec4; 3],
    flat: [u8; 4],
}

impl OpaqueLanes {
    /// The lanes of the row `p` ([`RowPlanes`]) with the look `look`.
    #[inline(always)]
    fn new(p: &RowPlanes, look: &Look<'_>) -> Self {
        let splat = Vec4::splat;
        let flat = look.flat.map(quantize);
        Self {
            z: [splat(p.lo.x), splat(p.lo_dx.x)],
            q: [splat(p.lo.y), splat(p.lo_dx.y)],
            r: [splat(p.lo.z), splat(p.lo_dx.z)],
            g: [splat(p.lo.w), splat(p.lo_dx.w)],
            b: [splat(p.hi.x), splat(p.hi_dx.x)],
            tint: look.tint.map(splat),
            flat: [flat[0], flat[1], flat[2], 255],
        }
    }

    /// The depths at column offsets `k`.
    #[inline(always)]
    fn depth(&self, k: Vec4) -> Vec4 {
        self.z[0] + self.z[1] * k
    }

    /// The colours at column offsets `k`: the flat colour, or the perspective-correct
    /// interpolated one (times the tint).
    #[inline(always)]
    fn colors<const FLAT: bool, const TINT: bool>(&self, k: Vec4) -> [[u8; 4]; 4] {
        if FLAT {
            return [self.flat; 4];
        }
        let mut w = [Vec4::ONE / (self.q[0] + self.q[1] * k); 3];
        if TINT {
            w = [
                w[0] * self.tint[0],
                w[1] * self.tint[1],
                w[2] * self.tint[2],
            ];
        }
        let r = biased4((self.r[0] + self.r[1] * k) * w[0]);
        let g = biased4((self.g[0] + self.g[1] * k) * w[1]);
        let b = biased4((self.b[0] + self.b[1] * k) * w[2]);
        // Each channel's byte is the low byte of its biased value's bits
        // (as [`quantize`] takes it), packed as one word per sample.
        [0, 1, 2, 3].map(|l| {
            let word = (r[l] & 0xff) | (g[l] & 0xff) << 8 | (b[l] & 0xff) << 16 | 0xff << 24;
            word.to_le_bytes()
        })
    }
}

/// The depths of `depth[at..]`, four of them; lanes past the buffer's end are
/// `-∞`, so that no depth test passes there.
#[inline(always)]
fn load4(depth: &[f32], at: usize) -> Vec4 {
    match depth.get(at..at + 4) {
        Some(d) => Vec4::from_slice(d),
        None => {
            let mut d = [f32::NEG_INFINITY; 4];
            for (x, &v) in d.iter_mut().zip(depth.get(at..).unwrap_or_default()) {
                *x = v;
            }
            Vec4::from_array(d)
        }
    }
}

/// Writes the lanes of `mask` (bit `l` for lane `l`) from `at`: depth, colour, id.
#[inline(always)]
fn store4(
    (depth, color, ids): (&mut [f32], &mut [[u8; 4]], &mut [u32]),
    at: usize,
    mask: u32,
    z: Vec4,
    px: &[[u8; 4]; 4],
    id: u32,
) {
    let z = z.to_array();
    if mask == 0b1111 {
        depth[at..at + 4].copy_from_slice(&z);
        color[at..at + 4].copy_from_slice(px);
        ids[at..at + 4].fill(id);
    } else {
        for l in 0..4 {
            if mask & (1 << l) != 0 {
                depth[at + l] = z[l];
                color[at + l] = px[l];
                ids[at + l] = id;
            }
        }
    }
}

/// The hot loop of the design view and the benchmark for larger triangles: an
/// opaque, untextured run of samples, four at a time ([`OpaqueLanes`]). `kx` is the
/// run's first column relative to the plane origin. On a CPU with AVX2 the fill of an
/// opaque, untextured triangle is `span_avx2`'s instead, which writes the same bytes.
#[inline]
fn opaque_span<const FLAT: bool, const TINT: bool>(
    depth: &mut [f32],
    color: &mut [[u8; 4]],
    ids: &mut [u32],
    p: &RowPlanes,
    kx: f32,
    look: &Look<'_>,
    id: u32,
) {
    let lanes = Vec4::new(0.0, 1.0, 2.0, 3.0);
    let row = OpaqueLanes::new(p, look);
    let n = depth.len();
    let mut j = 0;
    while j < n {
        let k = Vec4::splat(kx + j as f32) + lanes;
        let z = row.depth(k);
        // Lanes past the run are -∞ (`load4`): they fail the test.
        let mask = z.cmplt(load4(depth, j)).bitmask();
        if mask != 0 {
            let px = row.colors::<FLAT, TINT>(k);
            store4((&mut *depth, &mut *color, &mut *ids), j, mask, z, &px, id);
        }
        j += 4;
    }
}

/// The fill of an opaque, untextured triangle at most [`BLOCK_COLS`](crate::setup::BLOCK_COLS) columns wide
/// (most of a brick model's, a few samples each), from its edge functions in `i32`
/// (`edges`, [`Setup::block_edges`]): each row of its columns is tested four samples
/// at a time, coverage and depth together, with no search for the ends of the row's
/// run. The samples covered are exactly those [`Setup::spans`] gives (the same
/// integers, the same test), and each gets the values [`opaque_span`] gives it
/// ([`OpaqueLanes`] at the same column offset), so the bytes are the same.
#[inline(always)]
#[allow(clippy::too_many_arguments)] // reason: the fill loop's state, from one caller
fn opaque_block<const FLAT: bool, const TINT: bool>(
    band: &mut Band<'_>,
    setup: &Setup,
    edges: [[f32; 3]; 3],
    lo: &Plane,
    hi: &Plane,
    look: &Look<'_>,
    id: u32,
) {
    let [c0, c1] = setup.cols;
    let [r0, r1] = setup.rows;
    let ncols = (c1 - c0 + 1) as usize;
    let lanes = Vec4::new(0.0, 1.0, 2.0, 3.0);
    // Per edge, its values at the first four columns of the row (exact: every value
    // and partial sum taken is an integer below 2^24, `block_edges`).
    let mut at_row = edges.map(|[v, sx, _]| Vec4::splat(v) + lanes * sx);
    let right = edges.map(|[_, sx, _]| Vec4::splat(4.0 * sx));
    let down = edges.map(|[_, _, sy]| Vec4::splat(sy));
    let buffers = (&mut *band.depth, &mut *band.color, &mut *band.ids);
    for r in r0..=r1 {
        let p = RowPlanes::at(lo, hi, (r - r0) as f32);
        let first = (r as usize - band.y0) * band.width + c0 as usize;
        let mut e = at_row;
        let mut row: Option<OpaqueLanes> = None;
        // Two steps at most (`BLOCK_COLS`); a plain loop, which `step_by` is not.
        let mut j = 0;
        while j < ncols {
            // Inside where all three are >= 0, in the block's columns.
            let zero = Vec4::ZERO;
            let inside = (e[0].cmpge(zero) & e[1].cmpge(zero) & e[2].cmpge(zero)).bitmask()
                & (0b1111 >> (4 - (ncols - j).min(4)));
            if inside != 0 {
                let row = row.get_or_insert_with(|| OpaqueLanes::new(&p, look));
                let k = Vec4::splat(j as f32) + lanes;
                let z = row.depth(k);
                let mask = inside & z.cmplt(load4(buffers.0, first + j)).bitmask();
                if mask != 0 {
                    let px = row.colors::<FLAT, TINT>(k);
                    store4(
                        (&mut *buffers.0, &mut *buffers.1, &mut *buffers.2),
                        first + j,
                        mask,
                        z,
                        &px,
                        id,
                    );
                }
            }
            if j + 4 < ncols {
                e = [0, 1, 2].map(|i| e[i] + right[i]);
            }
            j += 4;
        }
        if r < r1 {
            at_row = [0, 1, 2].map(|i| at_row[i] + down[i]);
        }
    }
}

/// [`quantize`] four lanes at a time (the fill packs [`biased4`]'s low bytes itself).
#[cfg(test)]
fn quantize4(c: Vec4) -> [u8; 4] {
    biased4(c).map(|x| x as u8)
}

/// The bits of `clamp(c, 0, 1) · 255 + 2^23` per lane: [`quantize`]'s bytes are their
/// low bytes.
#[inline(always)]
fn biased4(c: Vec4) -> [u32; 4] {
    let v = c.max(Vec4::ZERO).min(Vec4::ONE) * 255.0 + Vec4::splat(QUANTIZE_BIAS);
    v.to_array().map(f32::to_bits)
}

/// Adding 2^23 to a value in `0..=255` leaves its nearest integer in the low mantissa
/// bits: rounding without a float-to-int conversion.
const QUANTIZE_BIAS: f32 = 8_388_608.0;

/// Four interpolated values: at the first sample, and their change per column and row.
#[derive(Clone, Copy, Default)]
struct Plane {
    at: Vec4,
    ddx: Vec4,
    ddy: Vec4,
}

/// The colour of one sample `kx` columns right of a row's plane values, `0..=1` per
/// channel before quantisation.
#[inline(always)]
fn shade<const TEX: bool, const FLAT: bool, const TINT: bool>(
    p: &RowPlanes,
    kx: f32,
    look: &Look<'_>,
) -> [f32; 3] {
    if FLAT && !TEX {
        return look.flat;
    }
    let l = p.lo + p.lo_dx * kx;
    let h = p.hi + p.hi_dx * kx;
    let w = 1.0 / l.y;
    let mut c = if FLAT {
        look.flat
    } else {
        [l.z * w, l.w * w, h.x * w]
    };
    if TINT {
        c = [
            c[0] * look.tint[0],
            c[1] * look.tint[1],
            c[2] * look.tint[2],
        ];
    }
    if TEX && let Some(tex) = look.texture {
        let t = tex.sample(Vec2::new(h.y * w, h.z * w));
        c = [c[0] * t.r(), c[1] * t.g(), c[2] * t.b()];
    }
    c
}

/// `round(clamp(c, 0, 1) · 255)`, ties to even (NaN gives 0).
#[inline(always)]
#[allow(clippy::manual_clamp)] // reason: `clamp` keeps NaN; `max` then `min` maps it to 0
pub(crate) fn quantize(c: f32) -> u8 {
    ((c.max(0.0).min(1.0) * 255.0 + QUANTIZE_BIAS).to_bits() & 0xff) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::viewport::to_fixed;

    #[test]
    fn quantisation_rounds_and_clamps() {
        let cases = [
            (0.0, 0),
            (1.0, 255),
            (0.5, 128),
            (-1.0, 0),
            (2.0, 255),
            (0.12, 31),
        ];
        for (c, q) in cases {
            assert_eq!(quantize(c), q, "{c}");
            assert_eq!(quantize4(Vec4::splat(c)), [q; 4], "{c}");
        }
        assert_eq!(quantize(f32::NAN), 0);
        assert_eq!(quantize(0.8 * (0.15 + 0.5)), 133); // 132.6
    }

    /// [`Band::clear`] sets every sample of every buffer, whatever the band's length
    /// against the copied block's, and nothing else.
    #[test]
    fn a_cleared_band_holds_the_clear_values() {
        for len in [1, 7, 2047, 2048, 2049, 6000] {
            let mut color = vec![[9u8; 4]; len + 1];
            let mut depth = vec![0.25f32; len + 1];
            let mut ids = vec![3u32; len];
            let (mut tdepth, mut pdepth) = (vec![0.5f32; len], vec![0.75f32; len]);
            let mut pids = vec![5u32; len];
            let mut band = Band {
                width: 1,
                y0: 0,
                rows: len,
                color: &mut color[..len],
                depth: &mut depth[..len],
                ids: &mut ids,
                tdepth: &mut tdepth,
                pdepth: &mut pdepth,
                pids: &mut pids,
            };
            band.clear([1, 2, 3, 255]);
            assert!(color[..len].iter().all(|&c| c == [1, 2, 3, 255]), "{len}");
            assert!(depth[..len].iter().all(|&d| d == 1.0), "{len}");
            assert_eq!(
                (color[len], depth[len]),
                ([9; 4], 0.25),
                "{len}: past the band"
            );
            assert!(ids.iter().all(|&i| i == NO_PART), "{len}");
            assert!(tdepth.iter().chain(&pdepth).all(|&d| d == 1.0), "{len}");
            assert!(pids.iter().all(|&p| p == NO_PHANTOM), "{len}");
        }
    }

    /// A random triangle about `size` samples across around `(cx, cy)`, with random
    /// depth, `1/w` and colours; half of them have their corners on sample centres and
    /// halves, so that samples lie exactly on edges (the fill rule).
    fn random_triangle(
        next: &mut impl FnMut() -> f32,
        size: f32,
        (cx, cy): (f32, f32),
    ) -> [ScreenVertex; 3] {
        let on_grid = next() < 0.5;
        let at = |c: f32| match on_grid {
            true => (c * 2.0).round() * 0.5,
            false => c,
        };
        [0, 1, 2].map(|_| {
            let q = 0.5 + next();
            ScreenVertex {
                x: to_fixed(at(cx + (next() - 0.5) * size)),
                y: to_fixed(at(cy + (next() - 0.5) * size)),
                z: next(),
                q,
                aq: [next() * q, next() * q, next() * q, 0.0, 0.0],
            }
        })
    }

    /// A random opaque, untextured look for round `round`: flat, tinted or plain,
    /// with or without a polygon offset.
    fn random_paint(next: &mut impl FnMut() -> f32, round: u32) -> Paint<'static> {
        Paint {
            flat: round.is_multiple_of(3).then(|| [next(), next(), next()]),
            texture: None,
            alpha: None,
            phantom: false,
            id: round,
            tint: (round % 4 == 1).then(|| [next(), next(), next()]),
            depth_offset: if round.is_multiple_of(2) { 0.0 } else { 1.5 },
        }
    }

    /// `tris` drawn in order with `paint` (the `k`-th with id `64 · paint.id + k`) into
    /// a band `w` samples wide of `rows` rows from row `y0`: its colour, depth bits and
    /// ids.
    fn draw_band(
        tris: &[[ScreenVertex; 3]],
        paint: &Paint<'_>,
        dims: (usize, usize, usize),
    ) -> (Vec<[u8; 4]>, Vec<u32>, Vec<u32>) {
        draw_band_ids(tris, paint, dims, true)
    }

    /// [`draw_band`], with part ids or without (an empty [`Band::ids`]).
    fn draw_band_ids(
        tris: &[[ScreenVertex; 3]],
        paint: &Paint<'_>,
        (w, rows, y0): (usize, usize, usize),
        with_ids: bool,
    ) -> (Vec<[u8; 4]>, Vec<u32>, Vec<u32>) {
        let mut color = vec![[9u8; 4]; w * rows];
        let mut depth = vec![0.9f32; w * rows];
        let mut ids = vec![u32::MAX; if with_ids { w * rows } else { 0 }];
        let mut tdepth = vec![1.0f32; w * rows];
        let mut band = Band {
            width: w,
            y0,
            rows,
            color: &mut color,
            depth: &mut depth,
            ids: &mut ids,
            tdepth: &mut tdepth,
            pdepth: &mut [],
            pids: &mut [],
        };
        for (k, t) in tris.iter().enumerate() {
            let paint = Paint {
                id: paint.id * 64 + k as u32,
                ..*paint
            };
            draw_triangle(&mut band, t, &paint);
        }
        (color, depth.iter().map(|d| d.to_bits()).collect(), ids)
    }

    /// A band without part ids (an empty [`Band::ids`], a frame drawn without them)
    /// gets the same colour and depth bytes as one with them, whichever loop draws it:
    /// the AVX2 fill that writes no ids, or the four-lane runs and blocks and the
    /// blended fill, which write them to a scratch band.
    #[test]
    fn a_band_without_ids_gets_the_same_colour_and_depth() {
        let mut bits = crate::xorshift32(0x1d5_0ff);
        let mut next = || (bits() % 1_000_000) as f32 / 1_000_000.0;
        let dims = (77usize, 32usize, 32usize);
        let y0 = dims.2;
        for round in 0..150 {
            let tris: Vec<[ScreenVertex; 3]> = (0..30)
                .map(|_| {
                    let size = [5.0, 12.0, 40.0, 150.0][(next() * 4.0) as usize];
                    let centre = (next() * 90.0 - 6.0, y0 as f32 + next() * 44.0 - 6.0);
                    random_triangle(&mut next, size, centre)
                })
                .collect();
            let mut paint = random_paint(&mut next, round);
            if round % 5 == 4 {
                paint.alpha = Some(0.4);
            }
            // Four lanes, four lanes by runs alone, and (where the CPU has it) AVX2.
            for lanes in [4, 40, 8] {
                let draw = |with_ids: bool| {
                    #[cfg(target_arch = "x86_64")]
                    span_avx2::NO_AVX2.set(lanes != 8);
                    NO_BLOCKS.set(lanes == 40);
                    let drawn = draw_band_ids(&tris, &paint, dims, with_ids);
                    #[cfg(target_arch = "x86_64")]
                    span_avx2::NO_AVX2.set(false);
                    NO_BLOCKS.set(false);
                    drawn
                };
                let (with, without) = (draw(true), draw(false));
                assert!(with.2.iter().any(|&i| i != u32::MAX), "round {round}");
                assert!(without.2.is_empty());
                assert!(
                    with.0 == without.0 && with.1 == without.1,
                    "round {round}, {lanes} lanes"
                );
            }
        }
    }

    /// The oracle for [`opaque_block`]: random triangles, small and large, across the
    /// band's edges and the frame's, drawn into one band with and without it, in every
    /// opaque untextured variant, give the same colour, depth and id bytes.
    #[test]
    fn small_triangles_fill_as_their_runs_do() {
        let mut bits = crate::xorshift32(0x2468_ace1);
        let mut next = || {
            let seed = bits();
            (seed % 1_000_000) as f32 / 1_000_000.0
        };
        let (w, rows, y0) = (45usize, 32usize, 96usize);
        let mut blocks = 0;
        for round in 0..300 {
            let tris: Vec<[ScreenVertex; 3]> = (0..40)
                .map(|_| {
                    let size = if next() < 0.8 { 9.0 } else { 60.0 };
                    let centre = (next() * 55.0 - 5.0, y0 as f32 + next() * 44.0 - 6.0);
                    random_triangle(&mut next, size, centre)
                })
                .collect();
            blocks += tris
                .iter()
                .filter_map(|t| Setup::new(t, w as u32, [y0 as i32, (y0 + rows) as i32 - 1]))
                .filter(|s| s.block_edges().is_some())
                .count();
            let paint = random_paint(&mut next, round);
            let draw = |no_blocks: bool| {
                NO_BLOCKS.set(no_blocks);
                let drawn = draw_band(&tris, &paint, (w, rows, y0));
                NO_BLOCKS.set(false);
                drawn
            };
            let (by_runs, by_blocks) = (draw(true), draw(false));
            assert!(by_runs.2.iter().any(|&i| i != u32::MAX));
            assert!(by_runs == by_blocks, "round {round}");
        }
        assert!(blocks > 3000, "{blocks}");
    }

    /// The oracle for the AVX2 fills (`span_avx2`, runs and blocks): random triangles
    /// from a few samples to a few hundred across, across the band's edges and the
    /// frame's, drawn into one band with the AVX2 loops and with the four-lane ones, in
    /// every opaque untextured variant, give the same colour, depth and id bytes.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wide_runs_fill_as_four_lane_runs_do() {
        if Avx2::detect().is_none() {
            eprintln!("no AVX2 on this CPU: only the four-lane loop runs");
            return;
        }
        let mut bits = crate::xorshift32(0x0bad_cafe);
        let mut next = || (bits() % 1_000_000) as f32 / 1_000_000.0;
        let (w, y0) = (203usize, 64usize);
        let mut covered = 0;
        for round in 0..200 {
            // Every fourth band is taller than a batch of runs (`span_avx2`).
            let rows = if round % 4 == 3 { 75 } else { 32 };
            let tris: Vec<[ScreenVertex; 3]> = (0..30)
                .map(|_| {
                    let size = [6.0, 12.0, 40.0, 150.0, 500.0][(next() * 5.0) as usize];
                    let centre = (next() * 223.0 - 10.0, y0 as f32 + next() * 52.0 - 10.0);
                    random_triangle(&mut next, size, centre)
                })
                .collect();
            let paint = random_paint(&mut next, round);
            let draw = |no_avx2: bool| {
                span_avx2::NO_AVX2.set(no_avx2);
                let drawn = draw_band(&tris, &paint, (w, rows, y0));
                span_avx2::NO_AVX2.set(false);
                drawn
            };
            let (four, eight) = (draw(true), draw(false));
            let drawn = four.2.iter().filter(|&&i| i != u32::MAX).count();
            assert!(drawn > 0, "round {round}: nothing drawn");
            covered += drawn;
            assert!(four == eight, "round {round}");
        }
        assert!(covered > 200 * w * 32 / 3, "{covered} samples drawn");
    }
}
