//! Projection to fixed-point sample coordinates, triangle setup with the top-left fill
//! rule, and scan conversion of one triangle into one band of the frame.
//!
//! Coverage is decided in exact integer arithmetic: vertices are snapped to 1/256 of a
//! sample (8 sub-sample bits, as Direct3D and llvmpipe do), and the three edge functions
//! are evaluated in `i64`, so two triangles that share an edge see exactly opposite
//! values at every sample centre and the fill rule gives each centre to exactly one of
//! them. Depth and the attributes are interpolated in `f32` from plane equations: depth
//! and `1/w` linearly in screen space, the other attributes as `a/w` divided by the
//! interpolated `1/w` (perspective-correct).

use konstrukt_math::glam::{Vec2, Vec4};
use konstrukt_mesh::Texture;

/// Sub-sample bits of the fixed-point coordinates.
pub(crate) const SUB_BITS: u32 = 8;
/// One sample in fixed-point units.
pub(crate) const SUB: i64 = 1 << SUB_BITS;
const HALF: i64 = SUB / 2;

/// How far outside the frame, in samples, triangles are left unclipped (the guard
/// band). With at most 32768 samples on a side every coordinate stays below 2^16
/// samples, i.e. 2^24 fixed-point units: exact in `f32`, and edge functions fit `i64`
/// with room to spare.
pub(crate) const GUARD_BAND: f32 = 16384.0;

/// The number of attributes carried to each sample: red, green, blue, u, v.
pub(crate) const ATTRS: usize = 5;

/// A vertex after projection: fixed-point sample position, window depth, `1/w`, and
/// the attributes multiplied by `1/w`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct ScreenVertex {
    /// x in 1/256 sample units from the frame's left edge.
    pub x: i32,
    /// y in 1/256 sample units from the frame's top edge.
    pub y: i32,
    /// Window depth, `0..=1`.
    pub z: f32,
    /// `1/w` of the clip-space position.
    pub q: f32,
    /// Attributes times `q`.
    pub aq: [f32; ATTRS],
}

/// Clip space to samples for one frame size, and the guard-band planes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Viewport {
    /// Samples across.
    pub width: u32,
    /// Samples down.
    pub height: u32,
    half_w: f32,
    half_h: f32,
    /// Guard-band limit of `|x/w|`.
    pub gx: f32,
    /// Guard-band limit of `|y/w|`.
    pub gy: f32,
}

/// Outcode bits: which clip planes a clip-space point is outside of.
pub(crate) mod plane {
    /// x < −gx·w
    pub const LEFT: u8 = 1;
    /// x > gx·w
    pub const RIGHT: u8 = 2;
    /// y < −gy·w
    pub const BOTTOM: u8 = 4;
    /// y > gy·w
    pub const TOP: u8 = 8;
    /// z < −w (in front of the near plane)
    pub const NEAR: u8 = 16;
    /// z > w (beyond the far plane)
    pub const FAR: u8 = 32;
}

impl Viewport {
    /// The viewport of a `width × height` sample grid.
    pub fn new(width: u32, height: u32) -> Self {
        let (w, h) = (width as f32, height as f32);
        Self {
            width,
            height,
            half_w: 0.5 * w,
            half_h: 0.5 * h,
            gx: 1.0 + 2.0 * GUARD_BAND / w,
            gy: 1.0 + 2.0 * GUARD_BAND / h,
        }
    }

    /// The planes `c` is outside of. Written with negated comparisons so that a NaN
    /// coordinate is outside every plane.
    #[inline]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // reason: NaN must count as outside
    pub fn outcode(&self, c: Vec4) -> u8 {
        let (gxw, gyw) = (self.gx * c.w, self.gy * c.w);
        let mut code = 0;
        code |= (!(c.x >= -gxw)) as u8 * plane::LEFT;
        code |= (!(c.x <= gxw)) as u8 * plane::RIGHT;
        code |= (!(c.y >= -gyw)) as u8 * plane::BOTTOM;
        code |= (!(c.y <= gyw)) as u8 * plane::TOP;
        code |= (!(c.z >= -c.w)) as u8 * plane::NEAR;
        code |= (!(c.z <= c.w)) as u8 * plane::FAR;
        code
    }

    /// Perspective divide and viewport transform of a point inside every plane.
    #[inline]
    pub fn project(&self, c: Vec4, attrs: &[f32; ATTRS]) -> ScreenVertex {
        debug_assert!(c.w > 0.0, "only points inside the near plane are projected");
        let q = 1.0 / c.w;
        let sx = (c.x * q + 1.0) * self.half_w;
        let sy = (1.0 - c.y * q) * self.half_h;
        ScreenVertex {
            x: to_fixed(sx),
            y: to_fixed(sy),
            z: c.z * q * 0.5 + 0.5,
            q,
            aq: attrs.map(|a| a * q),
        }
    }
}

/// Rounds a sample coordinate to the nearest 1/256 (halves up). Branch-free and without
/// `f32::round`, which is a library call on baseline x86-64.
#[inline]
fn to_fixed(v: f32) -> i32 {
    let s = v * SUB as f32 + 0.5;
    let t = s as i32;
    t - ((t as f32) > s) as i32
}

/// Twice the signed area in fixed-point units squared. Positive when the triangle runs
/// clockwise on screen (y grows downwards), which is a back face for counter-clockwise
/// meshes.
#[inline]
pub(crate) fn area2(v: &[ScreenVertex; 3]) -> i64 {
    let (x0, y0) = (v[0].x as i64, v[0].y as i64);
    (v[1].x as i64 - x0) * (v[2].y as i64 - y0) - (v[1].y as i64 - y0) * (v[2].x as i64 - x0)
}

/// Whether a triangle with `area2 = a` is drawn: not degenerate, and facing the camera
/// unless back faces are drawn too. `mirrored` flips what counts as front (a transform
/// with negative determinant turns a mesh's winding around).
#[inline]
pub(crate) fn is_drawn(a: i64, cull: bool, mirrored: bool) -> bool {
    a != 0 && !(cull && ((a > 0) != mirrored))
}

/// The inclusive ranges of sample columns and rows whose centres lie in the
/// triangle's bounding box, clipped to `width × height`; `None` if there are none.
#[inline]
pub(crate) fn sample_bounds(
    v: &[ScreenVertex; 3],
    width: u32,
    height: u32,
) -> Option<([i32; 2], [i32; 2])> {
    let xmin = v[0].x.min(v[1].x).min(v[2].x);
    let xmax = v[0].x.max(v[1].x).max(v[2].x);
    let ymin = v[0].y.min(v[1].y).min(v[2].y);
    let ymax = v[0].y.max(v[1].y).max(v[2].y);
    // Centre of column i is 256·i + 128: the first at or right of xmin, the last at or
    // left of xmax (arithmetic shifts round towards −∞).
    let c0 = ((xmin + (HALF as i32 - 1)) >> SUB_BITS).max(0);
    let c1 = ((xmax - HALF as i32) >> SUB_BITS).min(width as i32 - 1);
    let r0 = ((ymin + (HALF as i32 - 1)) >> SUB_BITS).max(0);
    let r1 = ((ymax - HALF as i32) >> SUB_BITS).min(height as i32 - 1);
    (c0 <= c1 && r0 <= r1).then_some(([c0, c1], [r0, r1]))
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
    /// Part ids.
    pub ids: &'a mut [u32],
    /// Depth of the nearest phantom (empty when there are no phantoms).
    pub pdepth: &'a mut [f32],
    /// Index of the nearest phantom (empty when there are no phantoms).
    pub pids: &'a mut [u32],
}

/// What a triangle is painted with, besides its vertices.
#[derive(Clone, Copy)]
pub(crate) struct Paint<'a> {
    /// The face colour for flat shading.
    pub flat: [f32; 3],
    /// The part's texture, multiplied with the colour.
    pub texture: Option<&'a Texture>,
    /// Written to the id buffer (a part id), or the phantom buffer (a phantom index).
    pub id: u32,
    /// Coverage of a blended (phantom) triangle.
    pub alpha: f32,
}

/// One edge function, biased by the fill rule so that "inside" is `e >= 0`.
#[derive(Clone, Copy)]
struct Edge {
    /// Value at the first sample of the current row.
    row: i64,
    /// Change per sample to the right.
    step_x: i64,
    /// Change per row down.
    step_y: i64,
}

impl Edge {
    /// The edge from `a` to `b` of a triangle with positive [`area2`], evaluated at the
    /// centre of sample `(c, r)`.
    #[inline]
    fn new(a: &ScreenVertex, b: &ScreenVertex, c: i32, r: i32) -> Self {
        let dx = b.x as i64 - a.x as i64;
        let dy = b.y as i64 - a.y as i64;
        let px = c as i64 * SUB + HALF;
        let py = r as i64 * SUB + HALF;
        // Top-left rule: with y down and positive area (clockwise on screen), a left
        // edge runs upwards and a top edge runs exactly rightwards. Centres on other
        // edges belong to the neighbour.
        let top_left = dy < 0 || (dy == 0 && dx > 0);
        let e = dx * (py - a.y as i64) - dy * (px - a.x as i64) - (!top_left) as i64;
        Self {
            row: e,
            step_x: -dy * SUB,
            step_y: dx * SUB,
        }
    }
}

/// A triangle made ready for scan conversion: oriented to positive area, its sample
/// bounds, and its three biased edge functions at the first sample.
#[derive(Clone, Copy)]
pub(crate) struct Setup {
    /// The corners, in positive (clockwise on screen) order.
    pub v: [ScreenVertex; 3],
    /// Twice the area, > 0.
    pub area: i64,
    /// First and last sample column.
    pub cols: [i32; 2],
    /// First and last sample row.
    pub rows: [i32; 2],
    edges: [Edge; 3],
}

impl Setup {
    /// Sets up `tri` for the samples of rows `rows_limit` (inclusive) of a frame
    /// `width` samples wide; `None` if it is degenerate or covers no sample there.
    #[inline(always)]
    pub fn new(tri: &[ScreenVertex; 3], width: u32, rows_limit: [i32; 2]) -> Option<Self> {
        let mut v = *tri;
        let mut area = area2(&v);
        if area == 0 {
            return None;
        }
        if area < 0 {
            v.swap(1, 2);
            area = -area;
        }
        let (cols, [r0, r1]) = sample_bounds(&v, width, rows_limit[1] as u32 + 1)?;
        let r0 = r0.max(rows_limit[0]);
        if r0 > r1 {
            return None;
        }
        let c0 = cols[0];
        Some(Self {
            v,
            area,
            cols,
            rows: [r0, r1],
            edges: [
                Edge::new(&v[0], &v[1], c0, r0),
                Edge::new(&v[1], &v[2], c0, r0),
                Edge::new(&v[2], &v[0], c0, r0),
            ],
        })
    }

    /// Calls `visit(row, first, last)` for every row's run of samples whose centres the
    /// triangle covers under the top-left rule (`first..=last` columns), top to bottom.
    ///
    /// A triangle is convex, so each row has one run: the columns where all three
    /// (biased) edge functions are `>= 0`. Each edge bounds the run on one side; the
    /// bound is estimated with a floating-point division and then corrected with the
    /// exact integer edge function, so the result is exactly that of testing every
    /// sample.
    #[inline(always)]
    pub fn spans(&self, mut visit: impl FnMut(i32, i32, i32)) {
        let [c0, c1] = self.cols;
        let last_col = (c1 - c0) as i64;
        let mut e = self.edges;
        if last_col < NARROW {
            // A few columns: step through them.
            let (s0, s1, s2) = (e[0].step_x, e[1].step_x, e[2].step_x);
            for r in self.rows[0]..=self.rows[1] {
                let [mut e0, mut e1, mut e2] = [e[0].row, e[1].row, e[2].row];
                let mut c = c0;
                while c <= c1 && (e0 | e1 | e2) < 0 {
                    (e0, e1, e2) = (e0 + s0, e1 + s1, e2 + s2);
                    c += 1;
                }
                let first = c;
                while c <= c1 && (e0 | e1 | e2) >= 0 {
                    (e0, e1, e2) = (e0 + s0, e1 + s1, e2 + s2);
                    c += 1;
                }
                if c > first {
                    visit(r, first, c - 1);
                }
                for edge in &mut e {
                    edge.row += edge.step_y;
                }
            }
            return;
        }
        // Wider: solve each edge for its end of the run. One division for all three.
        let steps = Vec4::new(
            e[0].step_x as f32,
            e[1].step_x as f32,
            e[2].step_x as f32,
            1.0,
        );
        let inv = (Vec4::ONE / steps).to_array();
        for r in self.rows[0]..=self.rows[1] {
            let (mut lo, mut hi) = (0i64, last_col);
            for (edge, &inv) in e.iter().zip(&inv) {
                let (v, s) = (edge.row, edge.step_x);
                if s > 0 {
                    if v < 0 {
                        lo = lo.max(first_inside(v, s, inv, last_col + 1));
                    }
                } else if v < 0 {
                    hi = -1; // decreasing or constant, and already outside
                } else if s < 0 {
                    hi = hi.min(last_inside(v, s, inv, last_col));
                }
            }
            if lo <= hi {
                visit(r, c0 + lo as i32, c0 + hi as i32);
            }
            for edge in &mut e {
                edge.row += edge.step_y;
            }
        }
    }

    /// Calls `visit(column, row)` for every covered sample (see [`Self::spans`]).
    #[cfg(test)]
    pub fn scan(&self, mut visit: impl FnMut(i32, i32)) {
        self.spans(|r, first, last| (first..=last).for_each(|c| visit(c, r)));
    }
}

/// Triangles fewer columns wide than this find their runs by stepping.
const NARROW: i64 = 8;

/// The first `k >= 0` with `v + k·s >= 0`, for `v < 0 < s`, at most `cap`. `inv ≈ 1/s`
/// only seeds the search; the exact test decides.
#[inline(always)]
fn first_inside(v: i64, s: i64, inv: f32, cap: i64) -> i64 {
    let mut k = ((-v) as f32 * inv) as i64;
    k = k.clamp(0, cap);
    while k < cap && v + k * s < 0 {
        k += 1;
    }
    while k > 0 && v + (k - 1) * s >= 0 {
        k -= 1;
    }
    k
}

/// The last `k >= 0` with `v + k·s >= 0`, for `s < 0 <= v`, at most `cap`.
#[inline(always)]
fn last_inside(v: i64, s: i64, inv: f32, cap: i64) -> i64 {
    let mut k = (v as f32 * -inv) as i64;
    k = k.clamp(0, cap);
    while k < cap && v + (k + 1) * s >= 0 {
        k += 1;
    }
    while k > 0 && v + k * s < 0 {
        k -= 1;
    }
    k
}

/// Draws one triangle into `band`.
///
/// `TEX`: multiply by the texture at the interpolated UV. `FLAT`: colour from
/// `paint.flat` instead of the interpolated vertex colour. `BLEND`: a phantom: depth
/// tested against the opaque parts but not written, colour blended with `paint.alpha`,
/// and the phantom buffer keeps the nearest phantom.
#[inline(never)]
pub(crate) fn draw_triangle<const TEX: bool, const FLAT: bool, const BLEND: bool>(
    band: &mut Band<'_>,
    tri: &[ScreenVertex; 3],
    paint: &Paint<'_>,
) {
    let limit = [band.y0 as i32, (band.y0 + band.rows) as i32 - 1];
    let Some(setup) = Setup::new(tri, band.width as u32, limit) else {
        return;
    };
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
    let lo = plane(lo(&v[0]), lo(&v[1]), lo(&v[2]));
    let hi = if FLAT && !TEX {
        Plane::default()
    } else {
        plane(hi(&v[0]), hi(&v[1]), hi(&v[2]))
    };

    let width = band.width;
    let y0 = band.y0;
    let dzdx = lo.ddx.x;
    setup.spans(|r, first, last| {
        let ky = (r - r0) as f32;
        let lo_row = lo.at + lo.ddy * ky;
        let hi_row = hi.at + hi.ddy * ky;
        let a = (r as usize - y0) * width + first as usize;
        let n = (last - first + 1) as usize;
        let depth = &mut band.depth[a..a + n];
        let color = &mut band.color[a..a + n];
        let mut kx = (first - c0) as f32;
        if BLEND {
            let pdepth = &mut band.pdepth[a..a + n];
            let pids = &mut band.pids[a..a + n];
            for j in 0..n {
                let z = lo_row.x + dzdx * kx;
                if z < depth[j] {
                    let px = shade::<TEX, FLAT>(lo_row, lo.ddx, hi_row, hi.ddx, kx, paint);
                    let dst = color[j];
                    let t = paint.alpha;
                    let mix = |d: u8, s: f32| (d as f32 * (1.0 - t) + s * 255.0 * t + 0.5) as u8;
                    color[j] = [
                        mix(dst[0], px[0]),
                        mix(dst[1], px[1]),
                        mix(dst[2], px[2]),
                        255,
                    ];
                    if z < pdepth[j] {
                        pdepth[j] = z;
                        pids[j] = paint.id;
                    }
                }
                kx += 1.0;
            }
        } else {
            let ids = &mut band.ids[a..a + n];
            if TEX {
                for j in 0..n {
                    let z = lo_row.x + dzdx * kx;
                    if z < depth[j] {
                        let px = shade::<TEX, FLAT>(lo_row, lo.ddx, hi_row, hi.ddx, kx, paint);
                        depth[j] = z;
                        ids[j] = paint.id;
                        color[j] = [quantize(px[0]), quantize(px[1]), quantize(px[2]), 255];
                    }
                    kx += 1.0;
                }
            } else {
                let rows = RowPlanes {
                    lo: lo_row,
                    lo_dx: lo.ddx,
                    hi: hi_row,
                    hi_dx: hi.ddx,
                };
                opaque_span::<FLAT>(depth, color, ids, &rows, kx, paint);
            }
        }
    });
}

/// A row's plane values and their change per column.
struct RowPlanes {
    lo: Vec4,
    lo_dx: Vec4,
    hi: Vec4,
    hi_dx: Vec4,
}

/// The hot loop of the design view and the benchmark: an opaque, untextured run of
/// samples, four at a time in `Vec4` lanes (SSE2 on x86-64, scalar elsewhere). `kx` is
/// the run's first column relative to the plane origin.
#[inline]
fn opaque_span<const FLAT: bool>(
    depth: &mut [f32],
    color: &mut [[u8; 4]],
    ids: &mut [u32],
    p: &RowPlanes,
    kx: f32,
    paint: &Paint<'_>,
) {
    let lanes = Vec4::new(0.0, 1.0, 2.0, 3.0);
    let splat = Vec4::splat;
    let (z0, dz) = (splat(p.lo.x), splat(p.lo_dx.x));
    let (q0, dq) = (splat(p.lo.y), splat(p.lo_dx.y));
    let (r0, dr) = (splat(p.lo.z), splat(p.lo_dx.z));
    let (g0, dg) = (splat(p.lo.w), splat(p.lo_dx.w));
    let (b0, db) = (splat(p.hi.x), splat(p.hi_dx.x));
    let flat = paint.flat.map(quantize);
    let flat = [flat[0], flat[1], flat[2], 255];
    let n = depth.len();
    let mut j = 0;
    while j < n {
        let m = (n - j).min(4);
        let k = splat(kx + j as f32) + lanes;
        let z = z0 + dz * k;
        let old = if m == 4 {
            Vec4::from_slice(&depth[j..j + 4])
        } else {
            // Lanes past the run never pass.
            let mut d = [f32::NEG_INFINITY; 4];
            for (l, x) in d.iter_mut().enumerate().take(m) {
                *x = depth[j + l];
            }
            Vec4::from_array(d)
        };
        let mask = z.cmplt(old).bitmask();
        if mask != 0 {
            let px = if FLAT {
                [flat; 4]
            } else {
                let w = Vec4::ONE / (q0 + dq * k);
                let r = quantize4((r0 + dr * k) * w);
                let g = quantize4((g0 + dg * k) * w);
                let b = quantize4((b0 + db * k) * w);
                [0, 1, 2, 3].map(|l| [r[l], g[l], b[l], 255])
            };
            let z = z.to_array();
            if mask == 0b1111 {
                depth[j..j + 4].copy_from_slice(&z);
                color[j..j + 4].copy_from_slice(&px);
                ids[j..j + 4].fill(paint.id);
            } else {
                for l in 0..m {
                    if mask & (1 << l) != 0 {
                        depth[j + l] = z[l];
                        color[j + l] = px[l];
                        ids[j + l] = paint.id;
                    }
                }
            }
        }
        j += 4;
    }
}

/// [`quantize`] on four lanes.
#[inline(always)]
fn quantize4(c: Vec4) -> [u8; 4] {
    let v = c.max(Vec4::ZERO).min(Vec4::ONE) * 255.0 + Vec4::splat(QUANTIZE_BIAS);
    v.to_array().map(|x| x.to_bits() as u8)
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
fn shade<const TEX: bool, const FLAT: bool>(
    lo_row: Vec4,
    lo_dx: Vec4,
    hi_row: Vec4,
    hi_dx: Vec4,
    kx: f32,
    paint: &Paint<'_>,
) -> [f32; 3] {
    if FLAT && !TEX {
        return paint.flat;
    }
    let l = lo_row + lo_dx * kx;
    let h = hi_row + hi_dx * kx;
    let w = 1.0 / l.y;
    let mut c = if FLAT {
        paint.flat
    } else {
        [l.z * w, l.w * w, h.x * w]
    };
    if TEX && let Some(tex) = paint.texture {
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

    fn sv(x: f32, y: f32) -> ScreenVertex {
        ScreenVertex {
            x: to_fixed(x),
            y: to_fixed(y),
            z: 0.5,
            q: 1.0,
            aq: [1.0; ATTRS],
        }
    }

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

    #[test]
    fn fixed_point_rounds_to_nearest() {
        assert_eq!(to_fixed(1.0), 256);
        assert_eq!(to_fixed(-1.0), -256);
        assert_eq!(to_fixed(0.5 / 256.0), 1);
        assert_eq!(to_fixed(-0.4 / 256.0), 0);
        assert_eq!(to_fixed(-0.6 / 256.0), -1);
        assert_eq!(to_fixed(-3.75), -960);
    }

    #[test]
    fn area_sign_follows_screen_winding() {
        // (0,0) → (1,0) → (0,1) runs clockwise on a y-down screen.
        assert!(area2(&[sv(0.0, 0.0), sv(1.0, 0.0), sv(0.0, 1.0)]) > 0);
        assert!(area2(&[sv(0.0, 0.0), sv(0.0, 1.0), sv(1.0, 0.0)]) < 0);
        assert!(!is_drawn(0, false, false));
        assert!(is_drawn(5, false, false));
        assert!(!is_drawn(5, true, false), "clockwise is a back face");
        assert!(is_drawn(-5, true, false));
        assert!(
            is_drawn(5, true, true),
            "mirrored parts swap front and back"
        );
    }

    #[test]
    fn sample_bounds_are_the_centres_inside_the_box() {
        // x from 0.5 to 2.5 holds centres 0.5, 1.5, 2.5 → columns 0..=2.
        let t = [sv(0.5, 0.5), sv(2.5, 0.5), sv(0.5, 1.49)];
        assert_eq!(sample_bounds(&t, 10, 10), Some(([0, 2], [0, 0])));
        // A sliver between centres covers none.
        let t = [sv(0.6, 0.6), sv(1.4, 0.6), sv(0.6, 1.4)];
        assert_eq!(sample_bounds(&t, 10, 10), None);
        // Clipped to the frame.
        let t = [sv(-5.0, -5.0), sv(50.0, -5.0), sv(-5.0, 50.0)];
        assert_eq!(sample_bounds(&t, 10, 8), Some(([0, 9], [0, 7])));
    }

    #[test]
    fn outcodes_and_projection() {
        let vp = Viewport::new(100, 50);
        assert_eq!(vp.outcode(Vec4::new(0.0, 0.0, 0.0, 1.0)), 0);
        assert_eq!(vp.outcode(Vec4::new(0.0, 0.0, -2.0, 1.0)), plane::NEAR);
        assert_eq!(vp.outcode(Vec4::new(0.0, 0.0, 2.0, 1.0)), plane::FAR);
        assert_eq!(vp.outcode(Vec4::new(1e9, 0.0, 0.0, 1.0)), plane::RIGHT);
        assert_eq!(
            vp.outcode(Vec4::new(f32::NAN, 0.0, 0.0, 1.0)),
            plane::LEFT | plane::RIGHT
        );
        let p = vp.project(Vec4::new(-2.0, 2.0, 0.0, 2.0), &[2.0; ATTRS]);
        // (-1, 1) in NDC is the top-left corner.
        assert_eq!((p.x, p.y), (0, 0));
        assert_eq!((p.z, p.q, p.aq[0]), (0.5, 0.5, 1.0));
    }

    fn fx(x: i32, y: i32) -> ScreenVertex {
        ScreenVertex {
            x,
            y,
            ..sv(0.0, 0.0)
        }
    }

    /// How many times each sample of a `w × h` frame is covered by `tris`, adding up
    /// (the additive blending of the coverage tests).
    fn coverage(tris: &[[ScreenVertex; 3]], w: u32, h: u32) -> Vec<u32> {
        let mut count = vec![0u32; (w * h) as usize];
        for t in tris {
            if let Some(s) = Setup::new(t, w, [0, h as i32 - 1]) {
                s.scan(|c, r| count[(r as u32 * w + c as u32) as usize] += 1);
            }
        }
        count
    }

    #[test]
    fn a_square_on_sample_centres_covers_its_top_left_half_open_rectangle() {
        // Corners on centres: (15.5, 15.5) .. (48.5, 48.5). Centres on the left and top
        // edges are in, those on the right and bottom edges are out.
        let (a, b) = (sv(15.5, 15.5), sv(48.5, 48.5));
        let (tr, bl) = (sv(48.5, 15.5), sv(15.5, 48.5));
        for tris in [[[a, tr, b], [a, b, bl]], [[a, b, tr], [bl, b, a]]] {
            let count = coverage(&tris, 64, 64);
            for r in 0..64 {
                for c in 0..64 {
                    let want = (15..48).contains(&c) && (15..48).contains(&r);
                    assert_eq!(count[r * 64 + c], want as u32, "sample ({c}, {r})");
                }
            }
        }
    }

    /// A deterministic pseudo-random sequence (xorshift).
    fn rng(seed: &mut u32) -> u32 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 17;
        *seed ^= *seed << 5;
        *seed
    }

    #[test]
    fn a_mesh_of_shared_edges_covers_every_sample_exactly_once() {
        // A 12×12 grid over (2, 2)..(62, 62) with jittered inner vertices; jitter is in
        // steps of 1/4 sample so that many vertices and edges pass exactly through
        // sample centres. Cells alternate diagonals and windings.
        let n = 12;
        let step = 5 * SUB as i32;
        let mut seed = 0x1234_5678;
        let mut grid = vec![[0i32; 2]; (n + 1) * (n + 1)];
        for j in 0..=n {
            for i in 0..=n {
                let mut p = [
                    2 * SUB as i32 + i as i32 * step,
                    2 * SUB as i32 + j as i32 * step,
                ];
                if i > 0 && i < n && j > 0 && j < n {
                    p[0] += (rng(&mut seed) % 13) as i32 * 64 - 6 * 64;
                    p[1] += (rng(&mut seed) % 13) as i32 * 64 - 6 * 64;
                }
                grid[j * (n + 1) + i] = p;
            }
        }
        let at = |i: usize, j: usize| {
            let [x, y] = grid[j * (n + 1) + i];
            fx(x, y)
        };
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                let pair = if (i + j) % 2 == 0 {
                    [[a, b, c], [a, c, d]]
                } else {
                    [[a, b, d], [b, c, d]]
                };
                for (k, mut t) in pair.into_iter().enumerate() {
                    if (i * 7 + j * 3 + k) % 3 == 0 {
                        t.swap(0, 1); // either winding must rasterize the same
                    }
                    tris.push(t);
                }
            }
        }
        // A fan of 16 triangles around a vertex exactly on a sample centre.
        let centre = sv(40.5, 40.5);
        let ring: Vec<ScreenVertex> = (0..16)
            .map(|k| {
                let a = k as f32 * std::f32::consts::TAU / 16.0;
                sv(40.5 + 7.0 * a.cos(), 40.5 + 7.0 * a.sin())
            })
            .collect();
        let mut fan = Vec::new();
        for k in 0..16 {
            fan.push([centre, ring[k], ring[(k + 1) % 16]]);
        }

        let count = coverage(&tris, 64, 64);
        assert!(count.iter().all(|&c| c <= 1), "a sample drawn twice");
        let (lo, hi) = (sv(2.0, 2.0), sv(62.0, 62.0));
        let whole = coverage(&[[lo, sv(62.0, 2.0), hi], [lo, hi, sv(2.0, 62.0)]], 64, 64);
        assert_eq!(
            count, whole,
            "the mesh covers what its outline covers: no gap"
        );

        let fan_count = coverage(&fan, 64, 64);
        assert!(
            fan_count.iter().all(|&c| c <= 1),
            "a fan sample drawn twice"
        );
        assert_eq!(
            fan_count[40 * 64 + 40],
            1,
            "the shared centre is drawn once"
        );
        let polygon: Vec<[ScreenVertex; 3]> =
            (1..15).map(|k| [ring[0], ring[k], ring[k + 1]]).collect();
        assert_eq!(fan_count, coverage(&polygon, 64, 64), "no gap in the fan");
    }

    /// The oracle: every sample centre tested directly against the three edge
    /// functions, no stepping, no spans.
    fn brute_force(t: &[ScreenVertex; 3], w: u32, h: u32) -> Vec<u32> {
        let mut v = *t;
        let a = area2(&v);
        if a < 0 {
            v.swap(1, 2);
        }
        let mut count = vec![0u32; (w * h) as usize];
        if a == 0 {
            return count;
        }
        for r in 0..h as i64 {
            for c in 0..w as i64 {
                let (px, py) = (c * SUB + HALF, r * SUB + HALF);
                let inside = (0..3).all(|k| {
                    let (p, q) = (v[k], v[(k + 1) % 3]);
                    let (dx, dy) = (q.x as i64 - p.x as i64, q.y as i64 - p.y as i64);
                    let e = dx * (py - p.y as i64) - dy * (px - p.x as i64);
                    e > 0 || (e == 0 && (dy < 0 || (dy == 0 && dx > 0)))
                });
                count[(r * w as i64 + c) as usize] = inside as u32;
            }
        }
        count
    }

    #[test]
    fn spans_agree_with_testing_every_sample() {
        let mut seed = 0x9e37_79b9;
        let (w, h) = (48u32, 40u32);
        for n in 0..3000 {
            // Mostly on-screen corners, some far off-screen, some snapped to sample
            // centres and edges so that ties occur.
            let mut corner = || {
                let far = rng(&mut seed).is_multiple_of(8);
                let range = if far {
                    400 * SUB as u32
                } else {
                    56 * SUB as u32
                };
                let mut x =
                    (rng(&mut seed) % range) as i32 - (if far { 180 } else { 4 }) * SUB as i32;
                let mut y =
                    (rng(&mut seed) % range) as i32 - (if far { 180 } else { 4 }) * SUB as i32;
                if rng(&mut seed).is_multiple_of(3) {
                    x = (x >> 7) << 7;
                    y = (y >> 7) << 7;
                }
                fx(x, y)
            };
            let t = [corner(), corner(), corner()];
            assert_eq!(
                coverage(&[t], w, h),
                brute_force(&t, w, h),
                "triangle {n}: {t:?}"
            );
        }
    }
}
