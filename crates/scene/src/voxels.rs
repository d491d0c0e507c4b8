//! The solid of an LDraw part on the LDU lattice, and the fast overlap test it gives.
//!
//! LDraw parts are modelled on whole LDU: a brick's walls, a plate's height, the stud
//! grid and every placement of a real model lie on integer LDU (one LDU is
//! [`CELL`] konstrukt units), and a part is turned only by quarter turns. On that lattice
//! two posed parts overlap exactly when some lattice point — the centre of a 1-LDU
//! cell — lies inside both solids, so the test becomes an AND of bit rows. Flush faces
//! share no cell centre (they lie on cell borders), a stud inside its socket fills the
//! socket's empty cells and none of the brick's, and a brick's body inside another's
//! (or inside a slope, which is not convex) shares whole cells. The rule needs no list
//! of engaged connectors: a connector's volume is empty space in its mate.
//!
//! **Inside** is decided once per part by ray parity along the three axes, one ray
//! through every row of cell centres, and a vote: a cell is solid when more of the
//! rays through it say inside than outside. A ray with an odd number of crossings
//! (it passed through an internal face, as under a stud standing on a brick's top, or
//! through a hole in the mesh) abstains for its whole row. A point on a triangle edge
//! shared by two triangles counts once (a consistent edge rule), and a centre within
//! [`EPS`] of a surface is outside, so touching along a face through cell centres (a
//! 45° slope's) is not an overlap.
//!
//! A part turned by some other angle (a minifigure's head, a hinged flap, a submodel
//! tilted by its author) has its solid **resampled** on the world lattice in its pose,
//! once per rotation and sub-cell offset (`collide.rs`): the same rule, a cell centre
//! inside both. Its faces now lie anywhere between centres, so an interpenetration
//! thinner than a cell could miss every centre: where its cells and the other part's
//! are neighbours (the parts touch, or come within a cell) the mesh test decides, and
//! only parts whose cells are not even neighbours are apart without it. Parts too large
//! for [`MAX_CELLS`] keep the mesh test.

use konstrukt_math::Aabb;
use konstrukt_math::glam::{DVec2, Mat3, Quat, Vec3};

/// The lattice step: one LDU in konstrukt units.
pub(crate) const CELL: f32 = 1.0 / 20.0;
/// A cell centre closer than this to a part's surface (in LDU) is outside it.
const EPS: f64 = 1e-3;
/// How far (in cells) a pose's translation may be from the lattice and still count as
/// on it: float noise of a scene's `f32` transforms, far below any real offset.
pub(crate) const SNAP: f32 = 1e-3;
/// The largest grid built (cells): 64 M cells are 8 MB of bits, a 48×48 baseplate has
/// about 11 M. A larger part keeps the mesh test.
pub(crate) const MAX_CELLS: u64 = 64 << 20;

/// A box of lattice cells, one bit a cell, in rows along x.
#[derive(Debug, Clone)]
pub(crate) struct Voxels {
    /// Index of the first cell on each axis (cell `i` spans `[i, i + 1]` LDU).
    min: [i32; 3],
    dims: [usize; 3],
    /// Words per row along x.
    wpr: usize,
    bits: Vec<u64>,
}

/// A quarter-turn rotation as a signed permutation of axes: world axis `k` is local
/// axis `axis[k]`, negated where `neg[k]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Turn {
    axis: [usize; 3],
    neg: [bool; 3],
}

impl Turn {
    /// No turn.
    pub(crate) const IDENTITY: Turn = Turn {
        axis: [0, 1, 2],
        neg: [false; 3],
    };

    /// The signed permutation `q` is, if it is one (within float noise).
    pub(crate) fn of(q: Quat) -> Option<Turn> {
        let m = Mat3::from_quat(q);
        let mut axis = [0; 3];
        let mut neg = [false; 3];
        for (k, (a, n)) in axis.iter_mut().zip(&mut neg).enumerate() {
            let row = m.row(k).to_array();
            let j = (0..3).find(|&j| row[j].abs() > 1.0 - 1e-4)?;
            if (0..3).any(|i| i != j && row[i].abs() > 1e-4) {
                return None;
            }
            *a = j;
            *n = row[j] < 0.0;
        }
        Some(Turn { axis, neg })
    }

    /// An index in `0..48` (6 permutations × 8 sign patterns).
    pub(crate) fn index(self) -> usize {
        let perm = self.axis[0] * 2 + usize::from(self.axis[1] > self.axis[2]);
        perm * 8
            + self
                .neg
                .iter()
                .enumerate()
                .map(|(k, &n)| usize::from(n) << k)
                .sum::<usize>()
    }
}

/// The whole-cell offsets that decide two lattice solids whose origins lie `d` cells
/// apart (per axis): the nearest whole number when `d` is within `slack` of it (float
/// noise and touching within the contact tolerance), else both neighbours. Solids made
/// of whole cells overlap at an offset between two whole ones exactly when they overlap
/// at one of them (two cells' interiors meet only if their indices differ by less than
/// one), so testing every combination of neighbours is exact. `None` for an offset too
/// large to be a real pose.
pub(crate) fn offsets(d: Vec3, slack: f32) -> Option<Offsets> {
    let mut axes = [[0i32; 2]; 3];
    let mut n = [1usize; 3];
    for (k, v) in d.to_array().into_iter().enumerate() {
        if !v.is_finite() || v.abs() > 1e9 {
            return None;
        }
        let r = v.round();
        if (v - r).abs() <= slack.max(SNAP) {
            axes[k][0] = r as i32;
        } else {
            axes[k] = [v.floor() as i32, v.ceil() as i32];
            n[k] = 2;
        }
    }
    let mut out = Offsets {
        list: [[0; 3]; 8],
        len: 0,
    };
    for &x in &axes[0][..n[0]] {
        for &y in &axes[1][..n[1]] {
            for &z in &axes[2][..n[2]] {
                out.list[out.len] = [x, y, z];
                out.len += 1;
            }
        }
    }
    Some(out)
}

/// The one to eight offsets of [`offsets`], kept inline: a phantom search asks for them
/// once per pair of parts it tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Offsets {
    list: [[i32; 3]; 8],
    len: usize,
}

impl std::ops::Deref for Offsets {
    type Target = [[i32; 3]];

    fn deref(&self) -> &[[i32; 3]] {
        &self.list[..self.len]
    }
}

impl Voxels {
    fn empty(min: [i32; 3], dims: [usize; 3]) -> Self {
        let wpr = dims[0].div_ceil(64);
        Self {
            min,
            dims,
            wpr,
            bits: vec![0; wpr * dims[1] * dims[2]],
        }
    }

    fn row_start(&self, y: usize, z: usize) -> usize {
        (z * self.dims[1] + y) * self.wpr
    }

    fn set(&mut self, c: [usize; 3]) {
        let r = self.row_start(c[1], c[2]);
        self.bits[r + c[0] / 64] |= 1 << (c[0] % 64);
    }

    fn get(&self, c: [usize; 3]) -> bool {
        let r = self.row_start(c[1], c[2]);
        self.bits[r + c[0] / 64] >> (c[0] % 64) & 1 == 1
    }

    /// Number of solid cells.
    #[cfg(test)]
    pub(crate) fn count(&self) -> usize {
        self.bits.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Whether the cell with lattice index `c` (in the grid's own frame) is solid.
    pub(crate) fn solid_at(&self, c: [i32; 3]) -> bool {
        let mut u = [0; 3];
        for k in 0..3 {
            let i = c[k] - self.min[k];
            if i < 0 || i as usize >= self.dims[k] {
                return false;
            }
            u[k] = i as usize;
        }
        self.get(u)
    }

    /// What the lattice says of the point `p` (konstrukt units, the grid's own frame):
    /// `Some(true)` when the cell it lies in and its 26 neighbours are all solid,
    /// `Some(false)` when they are all empty, `None` (ask the mesh) near the surface.
    pub(crate) fn around(&self, p: Vec3) -> Option<bool> {
        let k = (p / CELL).floor();
        if !k.is_finite() || k.abs().max_element() > 1.0e8 {
            return Some(false);
        }
        self.uniform_around([k.x as i32, k.y as i32, k.z as i32])
    }

    /// Whether cell `c` (lattice index) and its 26 neighbours are all solid
    /// (`Some(true)`), all empty (`Some(false)`), or mixed (`None`).
    fn uniform_around(&self, c: [i32; 3]) -> Option<bool> {
        let first = self.solid_at(c);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if self.solid_at([c[0] + dx, c[1] + dy, c[2] + dz]) != first {
                        return None;
                    }
                }
            }
        }
        Some(first)
    }

    /// The solid of the triangle soup `tris` over `positions` (konstrukt units, inside
    /// `bounds`), or `None` when it would take more than [`MAX_CELLS`] cells.
    pub(crate) fn from_mesh(positions: &[Vec3], tris: &[[u32; 3]], bounds: &Aabb) -> Option<Self> {
        let mut min = [0i32; 3];
        let mut dims = [0usize; 3];
        let mut cells = 1u64;
        for k in 0..3 {
            let lo = (bounds.min[k] / CELL).floor();
            let hi = (bounds.max[k] / CELL).ceil();
            if !(lo.is_finite() && hi.is_finite()) || hi - lo > 1e7 {
                return None;
            }
            min[k] = lo as i32;
            dims[k] = ((hi - lo) as usize).max(1);
            cells = cells.saturating_mul(dims[k] as u64);
        }
        if cells > MAX_CELLS {
            return None;
        }
        // LDU, relative to the grid's first cell corner, in f64.
        let origin = Vec3::new(min[0] as f32, min[1] as f32, min[2] as f32);
        let ldu: Vec<[f64; 3]> = positions
            .iter()
            .map(|&p| (p / CELL - origin).as_dvec3().to_array())
            .collect();
        let mut inside = [
            Self::empty(min, dims),
            Self::empty(min, dims),
            Self::empty(min, dims),
        ];
        let mut valid = inside.clone();
        for a in 0..3 {
            cast(a, &ldu, tris, dims, &mut inside[a], &mut valid[a]);
        }
        let mut out = Self::empty(min, dims);
        for (w, o) in out.bits.iter_mut().enumerate() {
            let i = [inside[0].bits[w], inside[1].bits[w], inside[2].bits[w]];
            let out_votes = [
                valid[0].bits[w] & !i[0],
                valid[1].bits[w] & !i[1],
                valid[2].bits[w] & !i[2],
            ];
            let two_in = (i[0] & i[1]) | (i[0] & i[2]) | (i[1] & i[2]);
            let some_in = i[0] | i[1] | i[2];
            let some_out = out_votes[0] | out_votes[1] | out_votes[2];
            *o = two_in | (some_in & !some_out);
        }
        Some(out)
    }

    /// This grid turned by `turn` about the lattice origin.
    pub(crate) fn turned(&self, turn: Turn) -> Self {
        let mut min = [0; 3];
        let mut dims = [0; 3];
        for k in 0..3 {
            let j = turn.axis[k];
            dims[k] = self.dims[j];
            // Cell i → i (kept) or -i - 1 (negated): the box's low end is the old high.
            min[k] = if turn.neg[k] {
                -(self.min[j] + self.dims[j] as i32)
            } else {
                self.min[j]
            };
        }
        let mut out = Self::empty(min, dims);
        self.each_solid(|c| {
            let d = std::array::from_fn(|k| {
                let j = turn.axis[k];
                if turn.neg[k] {
                    self.dims[j] - 1 - c[j]
                } else {
                    c[j]
                }
            });
            out.set(d);
        });
        out
    }

    /// Calls `f` with the grid coordinates of every solid cell, row by row.
    fn each_solid(&self, mut f: impl FnMut([usize; 3])) {
        for z in 0..self.dims[2] {
            for y in 0..self.dims[1] {
                let r = self.row_start(y, z);
                for (wi, &word) in self.bits[r..r + self.wpr].iter().enumerate() {
                    let mut word = word;
                    while word != 0 {
                        let x = wi * 64 + word.trailing_zeros() as usize;
                        word &= word - 1;
                        f([x, y, z]);
                    }
                }
            }
        }
    }

    /// Every cell of this grid and every cell touching one (its 26 neighbours): the
    /// grid grown by one cell on each side.
    pub(crate) fn dilated(&self) -> Self {
        let dims = self.dims.map(|d| d + 2);
        let mut out = Self::empty(self.min.map(|m| m - 1), dims);
        self.each_solid(|[x, y, z]| {
            // Cell (x, y, z) is (x + 1, y + 1, z + 1) in `out`.
            for dz in 0..3 {
                for dy in 0..3 {
                    for dx in 0..3 {
                        out.set([x + dx, y + dy, z + dz]);
                    }
                }
            }
        });
        out
    }

    /// The cells of this grid whose 26 neighbours are all in it too: cells whose centre
    /// lies a cell's width or more inside the solid (as far as the lattice can tell).
    pub(crate) fn eroded(&self) -> Self {
        let mut out = Self::empty(self.min, self.dims);
        self.each_solid(|u| {
            let c = std::array::from_fn(|k| u[k] as i32 + self.min[k]);
            if self.uniform_around(c) == Some(true) {
                out.set(u);
            }
        });
        out
    }

    /// `len` (≤ 64) bits of row `r` from bit `start`.
    fn bits_at(&self, r: usize, start: usize, len: usize) -> u64 {
        let w = start / 64;
        let s = start % 64;
        let mut v = self.bits[r + w] >> s;
        if s != 0 && w + 1 < self.wpr {
            v |= self.bits[r + w + 1] << (64 - s);
        }
        if len < 64 { v & ((1u64 << len) - 1) } else { v }
    }
}

/// Whether grid `a` moved by `oa` cells and grid `b` moved by `ob` share a solid cell.
pub(crate) fn overlap(a: &Voxels, oa: [i32; 3], b: &Voxels, ob: [i32; 3]) -> bool {
    shared(a, oa, b, ob, |_| true)
}

/// Visits the solid cells grids `a` (moved by `oa`) and `b` (moved by `ob`) share, as
/// indices of the common frame, until `f` returns true; whether it did.
pub(crate) fn shared(
    a: &Voxels,
    oa: [i32; 3],
    b: &Voxels,
    ob: [i32; 3],
    mut f: impl FnMut([i64; 3]) -> bool,
) -> bool {
    let mut lo = [0i64; 3];
    let mut hi = [0i64; 3];
    for k in 0..3 {
        let a0 = a.min[k] as i64 + oa[k] as i64;
        let b0 = b.min[k] as i64 + ob[k] as i64;
        lo[k] = a0.max(b0);
        hi[k] = (a0 + a.dims[k] as i64).min(b0 + b.dims[k] as i64);
        if lo[k] >= hi[k] {
            return false;
        }
    }
    let local =
        |g: &Voxels, o: [i32; 3], k: usize, v: i64| (v - g.min[k] as i64 - o[k] as i64) as usize;
    let n = (hi[0] - lo[0]) as usize;
    for z in lo[2]..hi[2] {
        for y in lo[1]..hi[1] {
            let ra = a.row_start(local(a, oa, 1, y), local(a, oa, 2, z));
            let rb = b.row_start(local(b, ob, 1, y), local(b, ob, 2, z));
            let xa = local(a, oa, 0, lo[0]);
            let xb = local(b, ob, 0, lo[0]);
            let mut done = 0;
            while done < n {
                let len = (n - done).min(64);
                let mut both = a.bits_at(ra, xa + done, len) & b.bits_at(rb, xb + done, len);
                while both != 0 {
                    let x = lo[0] + (done + both.trailing_zeros() as usize) as i64;
                    both &= both - 1;
                    if f([x, y, z]) {
                        return true;
                    }
                }
                done += len;
            }
        }
    }
    false
}

/// Casts one ray along axis `a` through every row of cell centres, marking the cells
/// each ray finds inside (`inside`) and the rows whose rays are trustworthy (`valid`:
/// an even number of crossings).
fn cast(
    a: usize,
    ldu: &[[f64; 3]],
    tris: &[[u32; 3]],
    dims: [usize; 3],
    inside: &mut Voxels,
    valid: &mut Voxels,
) {
    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
    let (nu, nv) = (dims[u], dims[v]);
    let mut hits: Vec<(u32, f64)> = Vec::new();
    for t in tris {
        let p = t.map(|i| ldu[i as usize]);
        let q = p.map(|p| DVec2::new(p[u], p[v]));
        let area = (q[1] - q[0]).perp_dot(q[2] - q[0]);
        if area == 0.0 {
            continue; // edge-on to the rays
        }
        // The plane: n·x = d, solved for the coordinate along `a`.
        let e1 = [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]];
        let e2 = [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]];
        let n = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        if n[a] == 0.0 {
            continue;
        }
        let d = n[0] * p[0][0] + n[1] * p[0][1] + n[2] * p[0][2];
        let lo = q[0].min(q[1]).min(q[2]);
        let hi = q[0].max(q[1]).max(q[2]);
        // Centres at i + 0.5 inside [lo, hi].
        let first = |x: f64| (x - 0.5).ceil().max(0.0) as usize;
        let last = |x: f64, n: usize| ((x - 0.5).floor().min(n as f64 - 1.0)) as isize;
        let (iu0, iu1) = (first(lo.x), last(hi.x, nu));
        let (iv0, iv1) = (first(lo.y), last(hi.y, nv));
        if iu1 < iu0 as isize || iv1 < iv0 as isize {
            continue;
        }
        let sign = area.signum();
        for iv in iv0..=iv1 as usize {
            for iu in iu0..=iu1 as usize {
                let c = DVec2::new(iu as f64 + 0.5, iv as f64 + 0.5);
                if covers(&q, sign, c) {
                    let t = (d - n[u] * c.x - n[v] * c.y) / n[a];
                    hits.push(((iv * nu + iu) as u32, t));
                }
            }
        }
    }
    hits.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
    let cell = |iu: usize, iv: usize, ia: usize| {
        let mut c = [0; 3];
        c[u] = iu;
        c[v] = iv;
        c[a] = ia;
        c
    };
    let na = dims[a];
    let mut rows_hit = vec![false; nu * nv];
    for line in hits.chunk_by(|x, y| x.0 == y.0) {
        let l = line[0].0 as usize;
        rows_hit[l] = true;
        if line.len() % 2 == 1 {
            continue; // abstains
        }
        let (iu, iv) = (l % nu, l / nu);
        for ia in 0..na {
            valid.set(cell(iu, iv, ia));
        }
        for pair in line.chunks(2) {
            let (t0, t1) = (pair[0].1 + EPS, pair[1].1 - EPS);
            // Centres ia + 0.5 strictly between t0 and t1.
            let from = ((t0 - 0.5).floor() + 1.0).max(0.0);
            let to = ((t1 - 0.5).ceil() - 1.0).min(na as f64 - 1.0);
            let mut ia = from;
            while ia <= to {
                inside.set(cell(iu, iv, ia as usize));
                ia += 1.0;
            }
        }
    }
    // A row no triangle crosses is outside, and sure of it.
    for (l, _) in rows_hit.iter().enumerate().filter(|(_, h)| !**h) {
        let (iu, iv) = (l % nu, l / nu);
        for ia in 0..na {
            valid.set(cell(iu, iv, ia));
        }
    }
}

/// Whether the projected triangle `q` (wound by `sign`) covers the point `c`, with each
/// edge computed from its endpoints in one canonical order so that a point on an edge
/// two triangles share belongs to exactly one of them.
fn covers(q: &[DVec2; 3], sign: f64, c: DVec2) -> bool {
    for k in 0..3 {
        let (a, b) = (q[k], q[(k + 1) % 3]);
        let (lo, hi, flip) = if (a.x, a.y) <= (b.x, b.y) {
            (a, b, 1.0)
        } else {
            (b, a, -1.0)
        };
        let e = (hi - lo).perp_dot(c - lo) * flip * sign;
        if e < 0.0 || (e == 0.0 && flip * sign < 0.0) {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed box from `lo` to `hi` (LDU), as konstrukt-unit triangles.
    fn cuboid(lo: Vec3, hi: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let p: Vec<Vec3> = (0..8)
            .map(|i| {
                Vec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                ) * CELL
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let tris = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        (p, tris)
    }

    fn grid(lo: Vec3, hi: Vec3) -> Voxels {
        let (p, t) = cuboid(lo, hi);
        Voxels::from_mesh(&p, &t, &Aabb::from_points(p.iter().copied())).expect("small")
    }

    #[test]
    fn dilation_adds_the_neighbours_of_every_cell() {
        let g = grid(Vec3::new(0.0, 0.0, 0.0), Vec3::new(3.0, 2.0, 1.0));
        let d = g.dilated();
        assert_eq!(d.count(), 5 * 4 * 3);
        assert!(d.solid_at([-1, -1, -1]) && d.solid_at([3, 2, 1]));
        assert!(!d.solid_at([4, 0, 0]) && !d.solid_at([0, -2, 0]));
        // Flush boxes: not overlapping, but neighbours.
        let h = grid(Vec3::new(3.0, 0.0, 0.0), Vec3::new(4.0, 1.0, 1.0));
        assert!(!overlap(&g, [0; 3], &h, [0; 3]));
        assert!(overlap(&d, [0; 3], &h, [0; 3]));
        assert!(
            !overlap(&d, [0; 3], &h, [1, 0, 0]),
            "one cell of room between"
        );
        // Erosion keeps the cells a cell inside: none of a slab two cells thick.
        assert_eq!(d.eroded().count(), 3 * 2);
        assert!(d.eroded().solid_at([0, 0, 0]) && !d.eroded().solid_at([-1, 0, 0]));
        assert_eq!(g.eroded().count(), 0);
    }

    #[test]
    fn a_box_fills_exactly_its_cells() {
        let g = grid(Vec3::new(-10.0, 0.0, -20.0), Vec3::new(10.0, 24.0, 20.0));
        assert_eq!(g.count(), 20 * 24 * 40);
        assert!(g.solid_at([-10, 0, -20]) && g.solid_at([9, 23, 19]));
        assert!(!g.solid_at([10, 0, 0]) && !g.solid_at([0, -1, 0]));
    }

    #[test]
    fn flush_boxes_do_not_overlap_shifted_by_one_cell_they_do() {
        let a = grid(Vec3::ZERO, Vec3::splat(20.0));
        assert!(!overlap(&a, [0, 0, 0], &a, [20, 0, 0]));
        assert!(!overlap(&a, [0, 0, 0], &a, [0, 20, 7]));
        assert!(overlap(&a, [0, 0, 0], &a, [19, 0, 0]));
        assert!(overlap(&a, [0, 0, 0], &a, [-19, 19, 19]));
        // Rows longer than a word, offsets not word aligned.
        let long = grid(Vec3::ZERO, Vec3::new(200.0, 2.0, 2.0));
        assert!(!overlap(&long, [0, 0, 0], &long, [200, 0, 0]));
        assert!(overlap(&long, [0, 0, 0], &long, [199, 0, 0]));
        assert!(overlap(&long, [3, 0, 0], &long, [-130, 1, 1]));
    }

    #[test]
    fn a_hollow_box_has_room_inside() {
        // Outer box with an inner box wound the other way: a shell 4 LDU thick.
        let (mut p, mut t) = cuboid(Vec3::ZERO, Vec3::splat(40.0));
        let (q, mut u) = cuboid(Vec3::splat(4.0), Vec3::splat(36.0));
        u.iter_mut().for_each(|t| t.swap(1, 2));
        let base = p.len() as u32;
        p.extend(q);
        t.extend(u.iter().map(|t| t.map(|i| i + base)));
        let g = Voxels::from_mesh(&p, &t, &Aabb::from_points(p.iter().copied())).expect("small");
        assert_eq!(g.count(), 40 * 40 * 40 - 32 * 32 * 32);
        let small = grid(Vec3::ZERO, Vec3::splat(10.0));
        assert!(!overlap(&g, [0, 0, 0], &small, [10, 10, 10]));
        assert!(overlap(&g, [0, 0, 0], &small, [0, 10, 10]));
    }

    #[test]
    fn turning_moves_cells_like_the_rotation() {
        let g = grid(Vec3::new(0.0, 0.0, 0.0), Vec3::new(3.0, 2.0, 1.0));
        for q in [
            Quat::from_rotation_y(std::f32::consts::FRAC_PI_2),
            Quat::from_rotation_x(std::f32::consts::PI),
            Quat::from_rotation_z(-std::f32::consts::FRAC_PI_2)
                * Quat::from_rotation_y(std::f32::consts::FRAC_PI_2),
        ] {
            let turn = Turn::of(q).expect("a quarter turn");
            let r = g.turned(turn);
            assert_eq!(r.count(), g.count());
            // Every solid cell's centre, rotated, is the centre of a solid turned cell.
            for x in 0..3 {
                for y in 0..2 {
                    let c = q * (Vec3::new(x as f32, y as f32, 0.0) + 0.5);
                    let i = (c - 0.5).round().to_array().map(|v| v as i32);
                    assert!(r.solid_at(i), "{q:?} {x} {y}");
                }
            }
        }
        assert!(Turn::of(Quat::from_rotation_y(0.3)).is_none());
        let mut seen = std::collections::HashSet::new();
        for a in 0..4 {
            for b in 0..4 {
                for c in 0..4 {
                    let q = Quat::from_rotation_x(a as f32 * std::f32::consts::FRAC_PI_2)
                        * Quat::from_rotation_y(b as f32 * std::f32::consts::FRAC_PI_2)
                        * Quat::from_rotation_z(c as f32 * std::f32::consts::FRAC_PI_2);
                    seen.insert(Turn::of(q).expect("a quarter turn").index());
                }
            }
        }
        assert_eq!(seen.len(), 24);
    }

    #[test]
    fn offsets_round_within_the_slack_and_bracket_otherwise() {
        let list = |d: Vec3, slack: f32| offsets(d, slack).map(|o| o.to_vec());
        assert_eq!(
            list(Vec3::new(20.0, -8.0001, 1.0), 0.0),
            Some(vec![[20, -8, 1]])
        );
        assert_eq!(list(Vec3::new(0.02, 3.0, 0.0), 0.05), Some(vec![[0, 3, 0]]));
        assert_eq!(
            list(Vec3::new(0.5, 3.0, -1.5), 0.05),
            Some(vec![[0, 3, -2], [0, 3, -1], [1, 3, -2], [1, 3, -1]])
        );
        assert_eq!(
            list(Vec3::new(0.5, -0.5, 2.5), 0.05).map(|l| l.len()),
            Some(8)
        );
        assert_eq!(list(Vec3::new(f32::NAN, 0.0, 0.0), 0.0), None);
    }

    #[test]
    fn a_half_cell_shift_overlaps_as_its_neighbours_say() {
        let a = grid(Vec3::ZERO, Vec3::splat(20.0));
        let any = |d: Vec3| {
            offsets(d, 0.05)
                .expect("a real offset")
                .iter()
                .any(|&o| overlap(&a, [0, 0, 0], &a, o))
        };
        assert!(any(Vec3::new(19.5, 0.0, 0.0)), "sunk half an LDU");
        assert!(!any(Vec3::new(20.5, 0.0, 0.0)), "half an LDU apart");
        assert!(
            !any(Vec3::new(19.98, 0.0, 0.0)),
            "touching within the slack"
        );
        assert!(!any(Vec3::new(20.0, 20.5, 19.5)), "apart along y");
    }
}
