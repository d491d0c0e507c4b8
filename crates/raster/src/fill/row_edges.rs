//! A set-up triangle's three edge functions in `f64`, for finding each row's run of
//! covered samples by one division per edge instead of [`Setup::spans`]' search.
//!
//! The edge functions are the ones `setup` evaluates in `i64` (the same top-left
//! bias), taken only where every value a triangle's rows reach is an integer below
//! 2^53 in magnitude: then each is exact in `f64`, and so is the first or last column
//! an edge lets in, `ceil(−v/s)` or `floor(−v/s)` of a correctly rounded quotient (a
//! quotient `a/b` of integers with `|a| < 2^53` that is not a whole number lies at
//! least `1/b` from one, farther than its rounding error `|a/b|·2^−53`). So the runs
//! are exactly those of [`Setup::spans`]; the tests check it against both it and an
//! integer division.

use crate::setup::Setup;
use crate::viewport::{HALF, SUB, ScreenVertex};

/// The edge functions of a triangle at the centre of its first sample (first column,
/// first row), with their change per column and per row: lane `i < 3` is the edge
/// from corner `i` to corner `i + 1`, lane 3 repeats lane 0 (so that four lanes can be
/// taken at once without changing a run).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct RowEdges {
    /// Values at the first sample.
    pub at: [f64; 4],
    /// Change per column.
    pub step_x: [f64; 4],
    /// Change per row.
    pub step_y: [f64; 4],
    /// The last column, relative to the first.
    pub last_col: f64,
}

/// Magnitudes below this are whole numbers exact in `f64`, and so are their sums.
const EXACT: u128 = 1 << f64::MANTISSA_DIGITS;

impl RowEdges {
    /// The edge functions of `setup`, or `None` if a value on its rows could be too
    /// large to be exact in `f64` (never inside the viewport's guard band).
    pub fn new(setup: &Setup) -> Option<Self> {
        let [c0, c1] = setup.cols;
        let [r0, r1] = setup.rows;
        let v = &setup.v;
        let rows = (r1 - r0) as u128;
        let mut edges = [[0.0; 3]; 4];
        for (i, out) in edges.iter_mut().take(3).enumerate() {
            let [e, sx, sy] = edge(&v[i], &v[(i + 1) % 3], c0, r0)?;
            // The largest value on the rows, and every partial sum on the way there.
            let reach = e.unsigned_abs() as u128 + rows * sy.unsigned_abs() as u128;
            if reach >= EXACT || sx.unsigned_abs() as u128 >= EXACT {
                return None;
            }
            *out = [e as f64, sx as f64, sy as f64];
        }
        edges[3] = edges[0];
        Some(Self {
            at: edges.map(|e| e[0]),
            step_x: edges.map(|e| e[1]),
            step_y: edges.map(|e| e[2]),
            last_col: (c1 - c0) as f64,
        })
    }

    /// The covered columns of row `i` below the first, relative to the first column,
    /// by integer division: the oracle for the kernels that take these edges.
    #[cfg(test)]
    pub fn run(&self, i: i32) -> Option<[i32; 2]> {
        let (mut lo, mut hi) = (0i128, self.last_col as i128);
        for l in 0..3 {
            let v = self.at[l] as i128 + i as i128 * self.step_y[l] as i128;
            let s = self.step_x[l] as i128;
            match s.signum() {
                // The first k with v + k·s >= 0: ceil(−v / s).
                1 => lo = lo.max((-v).div_euclid(s) + ((-v).rem_euclid(s) != 0) as i128),
                // The last: floor(v / −s).
                -1 => hi = hi.min(v.div_euclid(-s)),
                _ if v < 0 => return None,
                _ => {}
            }
        }
        (lo <= hi).then_some([lo as i32, hi as i32])
    }
}

/// `setup`'s biased edge function from `a` to `b` (`Edge::new` in `setup`), at the
/// centre of sample `(c, r)`: its value, change per column and per row; `None` if the
/// value overflows `i64` (far outside the guard band).
fn edge(a: &ScreenVertex, b: &ScreenVertex, c: i32, r: i32) -> Option<[i64; 3]> {
    let dx = b.x as i64 - a.x as i64;
    let dy = b.y as i64 - a.y as i64;
    let px = c as i64 * SUB + HALF;
    let py = r as i64 * SUB + HALF;
    // Top-left rule: centres on an edge belong to the triangle only on a left edge
    // (running upwards) or a top edge (running exactly rightwards).
    let top_left = dy < 0 || (dy == 0 && dx > 0);
    let along = dx.checked_mul(py - a.y as i64)?;
    let across = dy.checked_mul(px - a.x as i64)?;
    let e = along.checked_sub(across)?.checked_sub((!top_left) as i64)?;
    Some([e, -dy * SUB, dx * SUB])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::viewport::to_fixed;

    /// A random triangle's corners within `size` samples of `(cx, cy)`; a third of
    /// them on the half-sample grid (so that centres lie on edges), a third with two
    /// corners on one row or column (edges that do not change along a row).
    fn random_triangle(
        next: &mut impl FnMut() -> f32,
        size: f32,
        cx: f32,
        cy: f32,
    ) -> [ScreenVertex; 3] {
        let kind = (next() * 3.0) as u32;
        let at = |c: f32| {
            if kind == 0 {
                (c * 2.0).round() * 0.5
            } else {
                c
            }
        };
        let mut v = [0, 1, 2].map(|_| ScreenVertex {
            x: to_fixed(at(cx + (next() - 0.5) * size)),
            y: to_fixed(at(cy + (next() - 0.5) * size)),
            ..ScreenVertex::default()
        });
        if kind == 2 {
            if next() < 0.5 {
                v[1].y = v[0].y;
            } else {
                v[2].x = v[1].x;
            }
        }
        v
    }

    /// The runs by division are those of [`Setup::spans`], on random triangles from a
    /// sample to the guard band across, in bands cut through them.
    #[test]
    fn runs_by_division_are_the_setups_runs() {
        let mut bits = crate::xorshift32(0x7531_eca8);
        let mut next = || (bits() % 1_000_000) as f32 / 1_000_000.0;
        let (mut rows, mut exact) = (0, 0);
        for round in 0..20_000 {
            let size = [3.0, 9.0, 30.0, 200.0, 2000.0, 30_000.0][round % 6];
            let (cx, cy) = (next() * 300.0 - 20.0, next() * 200.0);
            let t = random_triangle(&mut next, size, cx, cy);
            let y0 = (next() * 150.0) as i32;
            let Some(setup) = Setup::new(&t, 256, [y0, y0 + 31]) else {
                continue;
            };
            let mut want = Vec::new();
            setup.spans(|r, first, last| want.push((r, first, last)));
            let Some(edges) = RowEdges::new(&setup) else {
                continue;
            };
            exact += 1;
            let [c0, _] = setup.cols;
            let mut got = Vec::new();
            for r in setup.rows[0]..=setup.rows[1] {
                if let Some([lo, hi]) = edges.run(r - setup.rows[0]) {
                    got.push((r, c0 + lo, c0 + hi));
                }
            }
            rows += want.len();
            assert_eq!(got, want, "round {round}: {t:?}");
        }
        assert!(
            exact > 5_000 && rows > 80_000,
            "{exact} triangles, {rows} runs"
        );
    }

    /// A triangle whose edge values leave `f64`'s whole numbers gets no edges.
    #[test]
    fn edges_too_large_for_f64_are_refused() {
        let far = |x: i32, y: i32| ScreenVertex {
            x,
            y,
            ..ScreenVertex::default()
        };
        let big = 1 << 30;
        let t = [far(-big, -big), far(big, -big + 7), far(0, big)];
        let setup = Setup::new(&t, 1280, [0, 719]).expect("covers the frame");
        assert_eq!(RowEdges::new(&setup), None);
        let small = [far(0, 0), far(5000, 100), far(300, 4000)];
        let setup = Setup::new(&small, 1280, [0, 719]).expect("covers samples");
        assert!(RowEdges::new(&setup).is_some());
    }
}
