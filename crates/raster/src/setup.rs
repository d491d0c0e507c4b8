//! Triangle setup with the top-left fill rule, and edge walking: which sample centres
//! of a band a triangle covers, row by row.
//!
//! Coverage is decided in exact integer arithmetic on the fixed-point vertices of
//! `viewport`: the three edge functions are evaluated in `i64`, so two triangles that
//! share an edge see exactly opposite values at every sample centre and the fill rule
//! gives each centre to exactly one of them.

use crate::viewport::{HALF, SUB, SUB_BITS, ScreenVertex};
use konstrukt_math::glam::Vec4;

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
        if let Some(edges) = self.block_edges() {
            self.block_spans(edges, visit);
            return;
        }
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

    /// [`Self::spans`] of a triangle at most [`BLOCK_COLS`] columns wide whose edge
    /// functions are exact in `f32` (`edges`, [`Self::block_edges`]): each row's eight
    /// columns tested at once, four lanes at a time. The same integers, the same test,
    /// so the same samples; and a row's covered columns are one run (the triangle is
    /// convex), from its first to its last.
    #[inline(always)]
    fn block_spans(&self, edges: [[f32; 3]; 3], mut visit: impl FnMut(i32, i32, i32)) {
        let [c0, c1] = self.cols;
        const _: () = assert!(BLOCK_COLS == 8);
        let (lo, hi) = (Vec4::new(0.0, 1.0, 2.0, 3.0), Vec4::new(4.0, 5.0, 6.0, 7.0));
        // Per edge, its values at the first row's eight columns: every value and
        // partial sum is an integer below 2^24 (`block_edges`), so exact.
        let mut at = edges.map(|[v, sx, _]| [Vec4::splat(v) + lo * sx, Vec4::splat(v) + hi * sx]);
        let down = edges.map(|[_, _, sy]| Vec4::splat(sy));
        let columns = (1u32 << (c1 - c0 + 1)) - 1;
        for r in self.rows[0]..=self.rows[1] {
            let zero = Vec4::ZERO;
            let inside = |h: usize| {
                (at[0][h].cmpge(zero) & at[1][h].cmpge(zero) & at[2][h].cmpge(zero)).bitmask()
            };
            let mask = (inside(0) | inside(1) << 4) & columns;
            if mask != 0 {
                let first = mask.trailing_zeros() as i32;
                let last = 31 - mask.leading_zeros() as i32;
                visit(r, c0 + first, c0 + last);
            }
            for (e, d) in at.iter_mut().zip(&down) {
                *e = [e[0] + *d, e[1] + *d];
            }
        }
    }

    /// For a triangle at most [`BLOCK_COLS`] sample columns wide, its three biased edge
    /// functions as `f32`, each `[value at the first sample of the first row, change
    /// per column, change per row]`, such that every value a fill of the
    /// [`BLOCK_COLS`]-column block from the first column over its rows reaches by
    /// sums of these (and every partial sum on the way) is an integer below 2^24 in
    /// magnitude: exact in `f32`, so the same integers as the `i64` edge functions and
    /// the same test. `None` for a wider triangle, or one whose values could be
    /// larger there.
    #[inline(always)]
    pub fn block_edges(&self) -> Option<[[f32; 3]; 3]> {
        if self.cols[1] - self.cols[0] >= BLOCK_COLS as i32 {
            return None;
        }
        let rows = (self.rows[1] - self.rows[0]) as i64;
        let mut out = [[0.0; 3]; 3];
        for (o, e) in out.iter_mut().zip(&self.edges) {
            // The largest value anywhere in the block, by the triangle inequality; and
            // the sums are taken only inside it (see `fill::opaque_block`).
            let reach =
                e.row.abs() + (BLOCK_COLS as i64 - 1) * e.step_x.abs() + rows * e.step_y.abs();
            if reach >= 1 << f32::MANTISSA_DIGITS {
                return None;
            }
            *o = [e.row as f32, e.step_x as f32, e.step_y as f32];
        }
        Some(out)
    }

    /// Calls `visit(column, row)` for every covered sample (see [`Self::spans`]).
    #[cfg(test)]
    pub fn scan(&self, mut visit: impl FnMut(i32, i32)) {
        self.spans(|r, first, last| (first..=last).for_each(|c| visit(c, r)));
    }
}

/// Triangles fewer columns wide than this find their runs by stepping.
const NARROW: i64 = 8;

/// The widest triangle, in sample columns, that [`Setup::block_edges`] gives: the
/// fill loop tests such a triangle's samples four columns at a time, with no search
/// for the ends of each row's run.
pub(crate) const BLOCK_COLS: usize = 8;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::viewport::{ATTRS, to_fixed};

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
