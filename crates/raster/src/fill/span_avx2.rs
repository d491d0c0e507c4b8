//! The opaque, untextured run of samples ([`super::opaque_span`]) eight samples at a
//! time with AVX2, and the small triangles' fill ([`super::opaque_block`]) one row of
//! its eight columns at a time, for the CPUs that have it (chosen at run time,
//! [`Avx2::detect`]). A larger triangle's rows find their runs here too, from its
//! edge functions in `f64` lanes ([`RowEdges`]): the same runs as [`Setup::spans`].
//!
//! Every lane takes the operations of [`super::OpaqueLanes`] in the same order on the
//! same `f32` values (no fused multiply-add; `max`, `min` and the depth test with the
//! operand order of glam's SSE2 `Vec4`), so a sample gets the same depth and colour
//! bytes on either path; the unit tests below check it against the four-lane loop.
//!
//! The kernel is safe code: arithmetic intrinsics are safe inside a function compiled
//! for AVX2, and memory is read and written through slices (via glam's `Vec4`), not
//! raw pointers. The `unsafe` is the calls into it, one per dispatch (a small
//! triangle's block, a larger triangle's rows), made only with an [`Avx2`] token,
//! which exists only on a CPU with AVX2 (the tests have one more, for a single run).

use super::row_edges::RowEdges;
use super::{Band, Look, Paint, Plane, QUANTIZE_BIAS, RowPlanes, blocks_allowed, planes, quantize};
use crate::setup::{BLOCK_COLS, Setup};
use crate::viewport::ScreenVertex;
use konstrukt_math::glam::Vec4;
use std::arch::x86_64::*;

/// Proof that this CPU has AVX2: only [`Avx2::detect`] makes one.
#[derive(Clone, Copy)]
pub(super) struct Avx2 {
    _detected: (),
}

#[cfg(test)]
thread_local! {
    /// Set by a test to take the four-lane loop even on a CPU with AVX2.
    pub(super) static NO_AVX2: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

impl Avx2 {
    /// The token, if this CPU has AVX2 (the standard library caches the answer).
    #[inline(always)]
    pub(super) fn detect() -> Option<Self> {
        #[cfg(test)]
        if NO_AVX2.get() {
            return None;
        }
        std::arch::is_x86_feature_detected!("avx2").then_some(Self { _detected: () })
    }

    /// [`super::fill`] of an opaque, untextured triangle: the same set-up and planes,
    /// then a small triangle's block a row a step, or each row's run (found by
    /// [`RowEdges`]) eight samples a step. The same bytes written. `false` (nothing
    /// drawn) for a triangle whose edge functions are too large for [`RowEdges`],
    /// which the caller then draws by the four-lane loop.
    #[inline(always)]
    pub(super) fn fill_opaque<const FLAT: bool, const TINT: bool, const IDS: bool>(
        self,
        band: &mut Band<'_>,
        tri: &[ScreenVertex; 3],
        paint: &Paint<'_>,
    ) -> bool {
        let limit = [band.y0 as i32, (band.y0 + band.rows) as i32 - 1];
        let Some(setup) = Setup::new(tri, band.width as u32, limit) else {
            return true;
        };
        let (lo, hi) = planes::<false, FLAT>(&setup, paint);
        let look = Look::new::<TINT>(paint);
        if blocks_allowed()
            && let Some(edges) = setup.block_edges()
        {
            // SAFETY: `self` exists, so the CPU has AVX2 (`detect`).
            unsafe {
                opaque_block8::<FLAT, TINT, IDS>(band, &setup, edges, (&lo, &hi), &look, paint.id)
            };
            return true;
        }
        let Some(edges) = RowEdges::new(&setup) else {
            return false;
        };
        let t = Triangle {
            planes: (lo, hi),
            look,
            origin: [setup.cols[0], setup.rows[0]],
            last_row: setup.rows[1],
            id: paint.id,
        };
        // SAFETY: `self` exists, so the CPU has AVX2 (`detect`).
        unsafe { opaque_rows8::<FLAT, TINT, IDS>(band, &edges, &t) };
        true
    }

    /// [`super::opaque_span`] for the row tests: the same arguments, the same bytes.
    #[cfg(test)]
    #[allow(clippy::too_many_arguments)] // reason: the span's arguments, as the four-lane loop's
    fn opaque_span<const FLAT: bool, const TINT: bool>(
        self,
        depth: &mut [f32],
        color: &mut [[u8; 4]],
        ids: &mut [u32],
        p: &RowPlanes,
        kx: f32,
        look: &Look<'_>,
        id: u32,
    ) {
        let row = Row::new::<FLAT>(p, look);
        // SAFETY: `self` exists, so the CPU has AVX2 (`detect`).
        unsafe { opaque_span8::<FLAT, TINT, true>(depth, color, ids, &row, kx, id) }
    }
}

/// What the runs of one triangle are drawn with.
struct Triangle<'a> {
    /// [`super::planes`]: `lo` and `hi`.
    planes: (Plane, Plane),
    look: Look<'a>,
    /// The sample the planes start at: the first column and row.
    origin: [i32; 2],
    /// The triangle's last row in the band.
    last_row: i32,
    id: u32,
}

/// The triangle `t` row by row: each row's run of covered samples from the edge
/// functions `edges` ([`RowEdges`]), drawn by [`opaque_span8`] with the planes of its
/// row ([`RowPlanes::at`]). The runs of up to [`BATCH`] rows are found first, in a
/// loop without branches, so that their divisions overlap instead of each row's
/// waiting for the end of the row before it.
#[target_feature(enable = "avx2")]
fn opaque_rows8<const FLAT: bool, const TINT: bool, const IDS: bool>(
    band: &mut Band<'_>,
    edges: &RowEdges,
    t: &Triangle<'_>,
) {
    let [c0, r0] = t.origin;
    let (lo, hi) = &t.planes;
    let mut search = RunSearch::new(edges);
    let mut runs = [[0; 2]; BATCH];
    let mut r = r0;
    while r <= t.last_row {
        let n = ((t.last_row - r + 1) as usize).min(BATCH);
        for run in &mut runs[..n] {
            *run = search.next_run();
        }
        for (&[first, last], r) in runs[..n].iter().zip(r..) {
            if first > last {
                continue;
            }
            let (first, last) = (c0 + first, c0 + last);
            let row = Row::new::<FLAT>(&RowPlanes::at(lo, hi, (r - r0) as f32), &t.look);
            let a = (r as usize - band.y0) * band.width + first as usize;
            let n = (last - first + 1) as usize;
            let ids: &mut [u32] = if IDS {
                &mut band.ids[a..a + n]
            } else {
                &mut []
            };
            let (depth, color) = (&mut band.depth[a..a + n], &mut band.color[a..a + n]);
            opaque_span8::<FLAT, TINT, IDS>(depth, color, ids, &row, (first - c0) as f32, t.id);
        }
        r += n as i32;
    }
}

/// Rows whose runs [`opaque_rows8`] finds before it draws them: a band's (32).
const BATCH: usize = 32;

/// [`RowEdges`] in lanes, walking down a triangle's rows.
struct RunSearch {
    /// The edges' values at the current row's first sample.
    v: __m256d,
    /// Their change per row.
    down: __m256d,
    /// Per edge, its change per column (a tiny positive number for none, [`TINY`]).
    divisor: __m256d,
    /// The edges that grow along a row (or stay): they bound its start.
    rising: __m256d,
    /// The last column, relative to the first.
    last_col: __m128d,
}

impl RunSearch {
    /// The search from the first row of `edges`.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn new(edges: &RowEdges) -> Self {
        let load = |a: &[f64; 4]| _mm256_setr_pd(a[0], a[1], a[2], a[3]);
        let zero = _mm256_setzero_pd();
        let step_x = load(&edges.step_x);
        // An edge that stays along the row is divided by a tiny number instead of 0:
        // its bound is then 0 or below where it is inside, and past the row where not.
        let flat = _mm256_cmp_pd::<_CMP_EQ_OQ>(step_x, zero);
        Self {
            v: load(&edges.at),
            down: load(&edges.step_y),
            divisor: _mm256_blendv_pd(step_x, _mm256_set1_pd(TINY), flat),
            rising: _mm256_cmp_pd::<_CMP_GE_OQ>(step_x, zero),
            last_col: _mm_set_sd(edges.last_col),
        }
    }

    /// The current row's run `[first, last]` (relative to the first column; empty
    /// when `first > last`), and a step down to the next row.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn next_run(&mut self) -> [i32; 2] {
        // Per edge, the column offset where it is 0: ceil for a start, floor for an end.
        let k = _mm256_div_pd(_mm256_sub_pd(_mm256_setzero_pd(), self.v), self.divisor);
        let ceil = _mm256_round_pd::<{ _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC }>(k);
        let floor = _mm256_round_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(k);
        let starts = _mm256_blendv_pd(_mm256_set1_pd(f64::NEG_INFINITY), ceil, self.rising);
        let ends = _mm256_blendv_pd(floor, _mm256_set1_pd(f64::INFINITY), self.rising);
        self.v = _mm256_add_pd(self.v, self.down);
        // Clamped to the row (-1 and the last column + 1 at most past it), so that the
        // conversions are exact.
        let past = _mm_add_sd(self.last_col, _mm_set_sd(1.0));
        let first = _mm_min_sd(_mm_max_sd(max4(starts), _mm_setzero_pd()), past);
        let end = _mm_max_sd(_mm_min_sd(min4(ends), self.last_col), _mm_set_sd(-1.0));
        [_mm_cvttsd_si32(first), _mm_cvttsd_si32(end)]
    }
}

/// The divisor of an edge that does not change along a row: a power of two, so that
/// the quotient is exact, small enough that it is past any row where the edge is out.
const TINY: f64 = 1.0 / (1u64 << 60) as f64;

/// The largest of the four lanes, in the low lane.
#[target_feature(enable = "avx2")]
#[inline]
fn max4(x: __m256d) -> __m128d {
    let halves = _mm_max_pd(_mm256_castpd256_pd128(x), _mm256_extractf128_pd::<1>(x));
    _mm_max_sd(halves, _mm_unpackhi_pd(halves, halves))
}

/// The smallest of the four lanes, in the low lane.
#[target_feature(enable = "avx2")]
#[inline]
fn min4(x: __m256d) -> __m128d {
    let halves = _mm_min_pd(_mm256_castpd256_pd128(x), _mm256_extractf128_pd::<1>(x));
    _mm_min_sd(halves, _mm_unpackhi_pd(halves, halves))
}

/// A row's values as the kernel takes them: per plane, its value at the row's origin
/// and its change per column; the tint; the flat colour's packed word.
struct Row {
    z: [f32; 2],
    q: [f32; 2],
    r: [f32; 2],
    g: [f32; 2],
    b: [f32; 2],
    tint: [f32; 3],
    flat: u32,
}

impl Row {
    /// The values of [`super::OpaqueLanes::new`], one lane's worth (the flat colour
    /// only where `FLAT`).
    #[inline(always)]
    fn new<const FLAT: bool>(p: &RowPlanes, look: &Look<'_>) -> Self {
        let [r, g, b] = if FLAT {
            look.flat.map(quantize)
        } else {
            [0; 3]
        };
        Self {
            z: [p.lo.x, p.lo_dx.x],
            q: [p.lo.y, p.lo_dx.y],
            r: [p.lo.z, p.lo_dx.z],
            g: [p.lo.w, p.lo_dx.w],
            b: [p.hi.x, p.hi_dx.x],
            tint: look.tint,
            flat: u32::from_le_bytes([r, g, b, 255]),
        }
    }
}

/// The run `depth`, `color`, `ids` (of equal length; `ids` empty unless `IDS`),
/// starting `kx` columns right of the row's origin: each sample whose depth is below
/// the buffer's gets its depth, colour and (where `IDS`) `id`.
#[target_feature(enable = "avx2")]
fn opaque_span8<const FLAT: bool, const TINT: bool, const IDS: bool>(
    depth: &mut [f32],
    color: &mut [[u8; 4]],
    ids: &mut [u32],
    row: &Row,
    kx: f32,
    id: u32,
) {
    let (add, mul, s) = (_mm256_add_ps, _mm256_mul_ps, _mm256_set1_ps);
    let lanes = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    let (z0, dz) = (s(row.z[0]), s(row.z[1]));
    let n = depth.len();
    // Column offsets: `kx + j` and the lane are whole numbers below 2^24, so their
    // sums are exact and lane `4 + l` here is exactly lane `l` of the four-lane loop's
    // next step.
    let mut k = add(s(kx), lanes);
    let mut j = 0;
    while j < n {
        let z = add(z0, mul(dz, k));
        // Lanes past the run are -∞: they fail the test.
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(z, load8(depth, j))) as u32;
        if mask != 0 {
            let px = if FLAT {
                [row.flat; 8]
            } else {
                words(colors::<TINT>(row, k))
            };
            store8::<IDS>(
                (&mut *depth, &mut *color, &mut *ids),
                j,
                mask,
                &lanes_of(z),
                &px,
                id,
            );
        }
        j += 8;
        k = add(k, s(8.0));
    }
}

/// The fill of an opaque, untextured triangle at most [`BLOCK_COLS`] columns wide from
/// its exact edge functions (`edges`, [`Setup::block_edges`]): per row, the three
/// edges' values at the block's eight columns, tested together with depth. The values
/// are whole numbers below 2^24, exact in `f32`, so lane `l` holds exactly what the
/// four-lane fill reaches in its own steps; the planes are those of [`RowPlanes::at`].
#[target_feature(enable = "avx2")]
fn opaque_block8<const FLAT: bool, const TINT: bool, const IDS: bool>(
    band: &mut Band<'_>,
    setup: &Setup,
    edges: [[f32; 3]; 3],
    (lo, hi): (&Plane, &Plane),
    look: &Look<'_>,
    id: u32,
) {
    const _: () = assert!(BLOCK_COLS == 8, "one row of a block is one vector");
    let (add, mul, s) = (_mm256_add_ps, _mm256_mul_ps, _mm256_set1_ps);
    let [c0, c1] = setup.cols;
    let [r0, r1] = setup.rows;
    let columns = 0xff_u32 >> (BLOCK_COLS - (c1 - c0 + 1) as usize);
    let lanes = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    let mut at_row = edges.map(|[v, sx, _]| add(s(v), mul(lanes, s(sx))));
    let down = edges.map(|[_, _, sy]| s(sy));
    let ge0 = |e: __m256| _mm256_cmp_ps::<_CMP_GE_OQ>(e, _mm256_setzero_ps());
    for r in r0..=r1 {
        let [e0, e1, e2] = at_row.map(ge0);
        let inside = _mm256_movemask_ps(_mm256_and_ps(_mm256_and_ps(e0, e1), e2)) as u32 & columns;
        if inside != 0 {
            let row = Row::new::<FLAT>(&RowPlanes::at(lo, hi, (r - r0) as f32), look);
            let first = (r as usize - band.y0) * band.width + c0 as usize;
            let z = add(s(row.z[0]), mul(s(row.z[1]), lanes));
            let less = _mm256_cmp_ps::<_CMP_LT_OQ>(z, load8(band.depth, first));
            let mask = inside & _mm256_movemask_ps(less) as u32;
            if mask != 0 {
                let px = if FLAT {
                    [row.flat; 8]
                } else {
                    words(colors::<TINT>(&row, lanes))
                };
                let buffers = (&mut *band.depth, &mut *band.color, &mut *band.ids);
                store8::<IDS>(buffers, first, mask, &lanes_of(z), &px, id);
            }
        }
        if r < r1 {
            at_row = [0, 1, 2].map(|i| add(at_row[i], down[i]));
        }
    }
}

/// The packed colour words at column offsets `k`: the perspective-correct interpolated
/// colour (times the tint), quantised as [`super::biased4`] does, each channel's low
/// byte in its place and alpha 255.
#[target_feature(enable = "avx2")]
#[inline]
fn colors<const TINT: bool>(row: &Row, k: __m256) -> __m256i {
    let (add, mul, s) = (_mm256_add_ps, _mm256_mul_ps, _mm256_set1_ps);
    let one_over_w = _mm256_div_ps(s(1.0), add(s(row.q[0]), mul(s(row.q[1]), k)));
    let mut w = [one_over_w; 3];
    if TINT {
        w = [0, 1, 2].map(|c| mul(w[c], s(row.tint[c])));
    }
    let channel =
        |plane: [f32; 2], w: __m256| biased(mul(add(s(plane[0]), mul(s(plane[1]), k)), w));
    // A biased channel's bits are 0x4b00_00nn (the byte `nn` in the low mantissa
    // bits, the rest of the mantissa 0), so shifting green and blue into place drops
    // their exponent bits, and alpha's 0xff covers red's.
    let r = channel(row.r, w[0]);
    let g = _mm256_slli_epi32::<8>(channel(row.g, w[1]));
    let b = _mm256_slli_epi32::<16>(channel(row.b, w[2]));
    let ra = _mm256_or_si256(r, _mm256_set1_epi32(0xff00_0000_u32 as i32));
    _mm256_or_si256(ra, _mm256_or_si256(g, b))
}

/// The bits of `clamp(c, 0, 1) · 255 + 2^23` per lane ([`super::biased4`]).
#[target_feature(enable = "avx2")]
#[inline]
fn biased(c: __m256) -> __m256i {
    let clamped = _mm256_min_ps(_mm256_max_ps(c, _mm256_setzero_ps()), _mm256_set1_ps(1.0));
    let v = _mm256_add_ps(
        _mm256_mul_ps(clamped, _mm256_set1_ps(255.0)),
        _mm256_set1_ps(QUANTIZE_BIAS),
    );
    _mm256_castps_si256(v)
}

/// The depths of `depth[at..]`, eight of them; lanes past the buffer's end are `-∞`.
#[target_feature(enable = "avx2")]
#[inline]
fn load8(depth: &[f32], at: usize) -> __m256 {
    let d = depths8(depth, at);
    let lo: __m128 = Vec4::from_slice(&d[..4]).into();
    let hi: __m128 = Vec4::from_slice(&d[4..]).into();
    _mm256_set_m128(hi, lo)
}

/// [`load8`]'s lanes, in plain code (a run's last, partial step reads lane by lane
/// rather than through a call to `memcpy`).
#[inline(always)]
fn depths8(depth: &[f32], at: usize) -> [f32; 8] {
    match depth.get(at..at + 8) {
        Some(run) => std::array::from_fn(|l| run[l]),
        None => std::array::from_fn(|l| depth.get(at + l).copied().unwrap_or(f32::NEG_INFINITY)),
    }
}

/// The eight lanes of `v` as an array.
#[target_feature(enable = "avx2")]
#[inline]
fn lanes_of(v: __m256) -> [f32; 8] {
    let lo = Vec4::from(_mm256_castps256_ps128(v)).to_array();
    let hi = Vec4::from(_mm256_extractf128_ps::<1>(v)).to_array();
    [lo[0], lo[1], lo[2], lo[3], hi[0], hi[1], hi[2], hi[3]]
}

/// The eight words of `v` as an array.
#[target_feature(enable = "avx2")]
#[inline]
fn words(v: __m256i) -> [u32; 8] {
    lanes_of(_mm256_castsi256_ps(v)).map(f32::to_bits)
}

/// Writes the lanes of `mask` (bit `l` for lane `l`) from `at`: depth, colour, and
/// where `IDS`, the id (a frame without part ids has none to write).
/// Plain code on arrays (no intrinsics), so that it is always inlined.
#[inline(always)]
fn store8<const IDS: bool>(
    (depth, color, ids): (&mut [f32], &mut [[u8; 4]], &mut [u32]),
    at: usize,
    mask: u32,
    z: &[f32; 8],
    px: &[u32; 8],
    id: u32,
) {
    if mask == 0xff {
        depth[at..at + 8].copy_from_slice(z);
        for (c, &w) in color[at..at + 8].iter_mut().zip(px) {
            *c = w.to_le_bytes();
        }
        if IDS {
            ids[at..at + 8].fill(id);
        }
    } else {
        for l in 0..8 {
            if mask & (1 << l) != 0 {
                depth[at + l] = z[l];
                color[at + l] = px[l].to_le_bytes();
                if IDS {
                    ids[at + l] = id;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fill::opaque_span;
    use crate::viewport::to_fixed;

    /// The runs [`RunSearch`] finds are [`RowEdges::run`]'s (integer division), on
    /// random triangles from a sample to the guard band across, with corners on the
    /// half-sample grid and edges along a row or a column.
    #[test]
    fn the_run_search_divides_as_integers_do() {
        if Avx2::detect().is_none() {
            eprintln!("no AVX2 on this CPU: the search is not used");
            return;
        }
        let mut bits = crate::xorshift32(0x5eed_1234);
        let mut next = || (bits() % 1_000_000) as f32 / 1_000_000.0;
        let (mut runs, mut empty) = (0, 0);
        for round in 0..20_000 {
            let size = [2.0, 9.0, 30.0, 200.0, 2000.0, 30_000.0][round % 6];
            let grid = round % 3 == 0;
            let at = |c: f32| if grid { (c * 2.0).round() * 0.5 } else { c };
            let (cx, cy) = (next() * 300.0 - 20.0, next() * 200.0);
            let mut t = [0; 3].map(|_| ScreenVertex {
                x: to_fixed(at(cx + (next() - 0.5) * size)),
                y: to_fixed(at(cy + (next() - 0.5) * size)),
                ..ScreenVertex::default()
            });
            match round % 5 {
                1 => t[1].y = t[0].y,
                2 => t[2].x = t[1].x,
                _ => {}
            }
            let y0 = (next() * 150.0) as i32;
            let Some(setup) = Setup::new(&t, 256, [y0, y0 + 31]) else {
                continue;
            };
            let Some(edges) = RowEdges::new(&setup) else {
                continue;
            };
            // SAFETY: the CPU has AVX2 (`detect` above).
            let mut search = unsafe { RunSearch::new(&edges) };
            for i in 0..=setup.rows[1] - setup.rows[0] {
                // SAFETY: as above.
                let [first, last] = unsafe { search.next_run() };
                let got = (first <= last).then_some([first, last]);
                assert_eq!(got, edges.run(i), "round {round}, row {i}: {t:?}");
                runs += got.is_some() as u32;
                empty += got.is_none() as u32;
            }
        }
        assert!(
            runs > 80_000 && empty > 10_000,
            "{runs} runs, {empty} empty rows"
        );
    }

    /// The oracle: random rows (planes, looks, runs of 1 to 40 samples, depth buffers
    /// with ties, NaN-free and with ±0, colours out of `0..=1` that clamp), drawn by the
    /// four-lane loop and by the AVX2 one, give the same depth, colour and id bytes in
    /// every variant.
    #[test]
    fn eight_lanes_write_what_four_lanes_write() {
        let Some(avx2) = Avx2::detect() else {
            eprintln!("no AVX2 on this CPU: only the four-lane loop runs");
            return;
        };
        let mut bits = crate::xorshift32(0x1357_9bdf);
        let mut next = || (bits() % 1_000_000) as f32 / 1_000_000.0;
        let mut written = 0;
        for round in 0..4000 {
            let n = 1 + (next() * 40.0) as usize;
            // Colours from -0.2 to 1.2 across the run, 1/w from 0.3 to 2.
            let q = 0.3 + next() * 1.7;
            let c = [0; 3].map(|_| (next() * 1.4 - 0.2) * q);
            let lo = Vec4::new(next(), q, c[0], c[1]);
            let hi = Vec4::new(c[2], 0.0, 0.0, 0.0);
            let slope = |v: f32| (v - 0.5) * 0.05;
            let p = RowPlanes {
                lo,
                lo_dx: Vec4::new(
                    slope(next()),
                    slope(next()) * q,
                    slope(next()),
                    slope(next()),
                ),
                hi,
                hi_dx: Vec4::new(slope(next()), 0.0, 0.0, 0.0),
            };
            let look = Look {
                flat: [next() * 1.2 - 0.1, next(), next()],
                tint: [next(), next(), next() * 1.5],
                texture: None,
            };
            let kx = (next() * 300.0).floor();
            let depth0: Vec<f32> = (0..n)
                .map(|_| match (next() * 4.0) as u32 {
                    0 => 1.0,
                    1 => -0.0,
                    _ => next(),
                })
                .collect();
            let id = round as u32;
            let run = |wide: bool, flat: bool, tint: bool| {
                let mut depth = depth0.clone();
                let mut color = vec![[7u8; 4]; n];
                let mut ids = vec![u32::MAX; n];
                let (d, c, i) = (&mut depth[..], &mut color[..], &mut ids[..]);
                match (wide, flat, tint) {
                    (true, true, _) => avx2.opaque_span::<true, false>(d, c, i, &p, kx, &look, id),
                    (true, false, true) => {
                        avx2.opaque_span::<false, true>(d, c, i, &p, kx, &look, id)
                    }
                    (true, false, false) => {
                        avx2.opaque_span::<false, false>(d, c, i, &p, kx, &look, id)
                    }
                    (false, true, _) => opaque_span::<true, false>(d, c, i, &p, kx, &look, id),
                    (false, false, true) => opaque_span::<false, true>(d, c, i, &p, kx, &look, id),
                    (false, false, false) => {
                        opaque_span::<false, false>(d, c, i, &p, kx, &look, id)
                    }
                }
                (
                    depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
                    color,
                    ids,
                )
            };
            for (flat, tint) in [(false, false), (false, true), (true, false)] {
                let four = run(false, flat, tint);
                written += four.2.iter().filter(|&&i| i == id).count();
                assert!(
                    four == run(true, flat, tint),
                    "round {round}, flat {flat}, tint {tint}"
                );
            }
        }
        assert!(written > 100_000, "{written}");
    }
}
