//! What a protocol frame computes at a hit before its shadow ray is traced: the shadow
//! ray and the diffuse factor `N·L`, for one hit ([`shadow_setup`]) or, on x86-64 with
//! AVX2, for the eight hits of a packet at once ([`shadow_setup8_avx2`]).
//!
//! The eight-wide form does glam's `Vec3A` operations (SSE) lane by lane, written out
//! per component in the same order, with no fused multiply-add, and obvhs's
//! `Ray::new` for the inverse direction, so each lane gives the bits of the one-hit
//! form (unit-tested on random hits with zero, tiny and huge normals).

use crate::shade::offset_scale;
use crate::triangle::RtTri;
use konstrukt_math::glam::{Vec3, Vec3A};
use obvhs::ray::Ray;

/// One hit as [`shadow_setup`] needs it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit<'a> {
    /// The ray that hit.
    pub ray: &'a Ray,
    /// The triangle it hit.
    pub tri: &'a RtTri,
    /// The vertex normals of the triangle's corners `v0, v1, v2`.
    pub normals: [Vec3; 3],
}

/// Eight hits as [`shadow_setup8`] needs them: lane `i` is ray `rays[i]` on
/// triangle `tris[i]`, whose corners have the vertex normals `normals[k]` for `k` in
/// `corners[i]`; the lanes in `lanes` (bit `i` for lane `i`) are the ones wanted.
///
/// (The normals are looked up where they are used: copied into an array of `Vec3`s
/// first, each was written as 8- and 4-byte stores and read back wider, a stall of
/// its own per lane that was a third of a protocol frame's per-pixel time.)
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hits8<'a> {
    /// The rays.
    pub rays: &'a [Ray; 8],
    /// The triangles they hit.
    pub tris: [&'a RtTri; 8],
    /// The triangles' vertex indices into `normals`.
    pub corners: [[u32; 3]; 8],
    /// The mesh's vertex normals.
    pub normals: &'a [Vec3],
    /// The lanes whose answers are written.
    pub lanes: u8,
}

impl<'a> Hits8<'a> {
    /// Lane `i` of the eight.
    #[inline(always)]
    pub(crate) fn lane(&self, i: usize) -> Hit<'a> {
        Hit {
            ray: &self.rays[i],
            tri: self.tris[i],
            normals: self.corners[i].map(|k| self.normals[k as usize]),
        }
    }
}

/// The shadow ray of a hit towards `light`, and `max(0, N·L)`.
///
/// At the barycentrics `(u, v)` of the hit, the point `P`, the shading normal `N`
/// interpolated from the vertex normals, and the shadow ray from `P` moved
/// `1e-4·(1 + max|P|)` along the geometric normal to the side the ray came from,
/// towards the light, up to the light's distance; `L = normalize(light − P)`.
#[inline(always)]
pub(crate) fn shadow_setup(hit: &Hit, light: Vec3A) -> (Ray, f32) {
    let (ray, tri) = (hit.ray, hit.tri);
    let uv = tri.barycentrics(ray);
    // `MeshBvh::position`.
    let p = tri.v0 - tri.e1 * uv.x + tri.e2 * uv.y;
    let [na, nb, nc] = hit.normals;
    let n = Vec3A::from(na * (1.0 - uv.x - uv.y) + nb * uv.x + nc * uv.y).normalize_or_zero();
    // `ng` is minus the counter-clockwise normal; either way round, turn it to the
    // side the ray came from.
    let ng = tri.ng.normalize_or_zero();
    let ng = if ng.dot(ray.direction) > 0.0 { -ng } else { ng };
    let origin = p + ng * offset_scale(p);
    let to_light = light - origin;
    let dist = to_light.length();
    let shadow = Ray::new(origin, to_light / dist, 0.0, dist);
    let l = (light - p).normalize_or_zero();
    (shadow, n.dot(l).max(0.0))
}

/// [`shadow_setup`] for the lanes `hits.lanes` of eight hits, one after the other
/// (for kernels without AVX2): lane `i` into `shadows[i]` and `n_dot_l[i]`; the
/// other lanes are left as they are.
#[inline(always)]
pub(crate) fn shadow_setup8(
    hits: &Hits8,
    light: Vec3A,
    shadows: &mut [Ray; 8],
    n_dot_l: &mut [f32; 8],
) {
    for i in 0..8 {
        if hits.lanes >> i & 1 == 1 {
            (shadows[i], n_dot_l[i]) = shadow_setup(&hits.lane(i), light);
        }
    }
}

/// [`shadow_setup8`] in 8-wide AVX2 vectors, lane `i` for `hits[i]`: the same bits.
///
/// # Safety
///
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn shadow_setup8_avx2(
    hits: &Hits8,
    light: Vec3A,
    shadows: &mut [Ray; 8],
    n_dot_l: &mut [f32; 8],
) {
    use avx2::*;
    use std::arch::x86_64::*;
    let (rays, tris) = (hits.rays, &hits.tris);
    let o = transpose(std::array::from_fn(|i| rays[i].origin.into()));
    let d = transpose(std::array::from_fn(|i| rays[i].direction.into()));
    let v0 = transpose(std::array::from_fn(|i| tris[i].v0.into()));
    let e1 = transpose(std::array::from_fn(|i| tris[i].e1.into()));
    let e2 = transpose(std::array::from_fn(|i| tris[i].e2.into()));
    let ng = transpose(std::array::from_fn(|i| tris[i].ng.into()));
    // `RtTri::barycentrics`.
    let c = sub3(v0, o);
    let r = cross(d, c);
    let inv_det = _mm256_div_ps(_mm256_set1_ps(1.0), dot(ng, d));
    let u = _mm256_mul_ps(dot(r, e2), inv_det);
    let v = _mm256_mul_ps(dot(r, e1), inv_det);
    let p = add3(sub3(v0, scale(e1, u)), scale(e2, v));
    let w = _mm256_sub_ps(_mm256_sub_ps(_mm256_set1_ps(1.0), u), v);
    let normal = |k: usize| normals(hits, k);
    let n = add3(
        add3(scale(normal(0), w), scale(normal(1), u)),
        scale(normal(2), v),
    );
    let n = normalize_or_zero(n);
    let ng = normalize_or_zero(ng);
    let away = _mm256_cmp_ps::<_CMP_GT_OQ>(dot(ng, d), _mm256_setzero_ps());
    let sign = _mm256_and_ps(away, _mm256_set1_ps(-0.0));
    let ng = [0, 1, 2].map(|k| _mm256_xor_ps(ng[k], sign));
    // `offset_scale(p)`: `1e-4 · (1 + max|p|)`, with SSE's `max` as glam's.
    let m = _mm256_max_ps(_mm256_max_ps(abs(p[0]), abs(p[1])), abs(p[2]));
    let s = _mm256_mul_ps(_mm256_set1_ps(1e-4), _mm256_add_ps(_mm256_set1_ps(1.0), m));
    let origin = add3(p, scale(ng, s));
    let light = [light.x, light.y, light.z].map(|c| _mm256_set1_ps(c));
    let to_light = sub3(light, origin);
    let dist = _mm256_sqrt_ps(dot(to_light, to_light));
    let dir = to_light.map(|t| _mm256_div_ps(t, dist));
    let inv = dir.map(|c| safe_inverse(c));
    let l = normalize_or_zero(sub3(light, p));
    let mut n_l = [0f32; 8];
    let mut tmax = [0f32; 8];
    // SAFETY: each array holds 8 floats.
    unsafe {
        _mm256_storeu_ps(n_l.as_mut_ptr(), dot(n, l));
        _mm256_storeu_ps(tmax.as_mut_ptr(), dist);
    }
    let (origin, dir, inv) = (rows(origin), rows(dir), rows(inv));
    for i in 0..8 {
        if hits.lanes >> i & 1 == 1 {
            shadows[i] = Ray {
                origin: origin[i],
                direction: dir[i],
                inv_direction: inv[i],
                tmin: 0.0,
                tmax: tmax[i],
            };
            n_dot_l[i] = n_l[i].max(0.0);
        }
    }
}

/// glam's `Vec3A` operations on eight vectors held as three 8-wide components.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Hits8;
    use konstrukt_math::glam::Vec3A;
    use std::arch::x86_64::*;

    /// Eight 3-vectors: the `x`, `y` and `z` of lanes 0–7.
    pub(super) type V3 = [__m256; 3];

    /// Eight `Vec3A`s (as `__m128`, the fourth lane ignored) as components.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn transpose(v: [__m128; 8]) -> V3 {
        // Row `i` in the low half, row `i + 4` in the high half: then the 4×4
        // transpose of each half.
        let r = |i: usize| _mm256_set_m128(v[i + 4], v[i]);
        let (r0, r1, r2, r3) = (r(0), r(1), r(2), r(3));
        let t0 = _mm256_unpacklo_ps(r0, r1);
        let t1 = _mm256_unpacklo_ps(r2, r3);
        let t2 = _mm256_unpackhi_ps(r0, r1);
        let t3 = _mm256_unpackhi_ps(r2, r3);
        [
            _mm256_shuffle_ps::<0x44>(t0, t1),
            _mm256_shuffle_ps::<0xee>(t0, t1),
            _mm256_shuffle_ps::<0x44>(t2, t3),
        ]
    }

    /// The eight vectors back as `Vec3A`s (whose fourth lane repeats `z`, as
    /// `Vec3A::new` makes it).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn rows(v: V3) -> [Vec3A; 8] {
        let t0 = _mm256_unpacklo_ps(v[0], v[1]);
        let t1 = _mm256_unpackhi_ps(v[0], v[1]);
        let t2 = _mm256_unpacklo_ps(v[2], v[2]);
        let t3 = _mm256_unpackhi_ps(v[2], v[2]);
        let pairs = [
            _mm256_shuffle_ps::<0x44>(t0, t2),
            _mm256_shuffle_ps::<0xee>(t0, t2),
            _mm256_shuffle_ps::<0x44>(t1, t3),
            _mm256_shuffle_ps::<0xee>(t1, t3),
        ];
        std::array::from_fn(|i| {
            let pair = pairs[i % 4];
            let row = if i < 4 {
                _mm256_castps256_ps128(pair)
            } else {
                _mm256_extractf128_ps::<1>(pair)
            };
            Vec3A::from(row)
        })
    }

    /// The vertex normals of corner `k` of the eight hits' triangles.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn normals(hits: &Hits8, k: usize) -> V3 {
        transpose(std::array::from_fn(|i| {
            Vec3A::from(hits.normals[hits.corners[i][k] as usize]).into()
        }))
    }

    /// `a + b`.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn add3(a: V3, b: V3) -> V3 {
        [0, 1, 2].map(|k| _mm256_add_ps(a[k], b[k]))
    }

    /// `a − b`.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn sub3(a: V3, b: V3) -> V3 {
        [0, 1, 2].map(|k| _mm256_sub_ps(a[k], b[k]))
    }

    /// `a · s` (`Vec3A * f32`).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn scale(a: V3, s: __m256) -> V3 {
        a.map(|c| _mm256_mul_ps(c, s))
    }

    /// glam's `dot`: `(a.x·b.x + a.y·b.y) + a.z·b.z`.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn dot(a: V3, b: V3) -> __m256 {
        let xy = _mm256_add_ps(_mm256_mul_ps(a[0], b[0]), _mm256_mul_ps(a[1], b[1]));
        _mm256_add_ps(xy, _mm256_mul_ps(a[2], b[2]))
    }

    /// glam's `cross`: `x = a.y·b.z − a.z·b.y`, and so on.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn cross(a: V3, b: V3) -> V3 {
        let (mul, sub) = (_mm256_mul_ps, _mm256_sub_ps);
        [
            sub(mul(a[1], b[2]), mul(a[2], b[1])),
            sub(mul(a[2], b[0]), mul(a[0], b[2])),
            sub(mul(a[0], b[1]), mul(a[1], b[0])),
        ]
    }

    /// `|x|`, glam's way (the sign bit cleared).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn abs(x: __m256) -> __m256 {
        _mm256_andnot_ps(_mm256_set1_ps(-0.0), x)
    }

    /// glam's `normalize_or_zero`: `a · (1 / sqrt(a·a))` where that factor is finite
    /// and positive, else zero.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn normalize_or_zero(a: V3) -> V3 {
        let rcp = _mm256_div_ps(_mm256_set1_ps(1.0), _mm256_sqrt_ps(dot(a, a)));
        // `is_finite() && > 0`: `0 < rcp < ∞` (false for NaN).
        let ok = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(rcp, _mm256_setzero_ps()),
            _mm256_cmp_ps::<_CMP_LT_OQ>(rcp, _mm256_set1_ps(f32::INFINITY)),
        );
        a.map(|c| _mm256_and_ps(ok, _mm256_mul_ps(c, rcp)))
    }

    /// obvhs's `safe_inverse`: `1 / x`, or `signum(x) / ε` (`±2^23`, exact) where
    /// `|x| <= ε` (never for NaN, which gets `1 / NaN` there too).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn safe_inverse(x: __m256) -> __m256 {
        let small = _mm256_cmp_ps::<_CMP_LE_OQ>(abs(x), _mm256_set1_ps(f32::EPSILON));
        let signed = _mm256_or_ps(
            _mm256_and_ps(x, _mm256_set1_ps(-0.0)),
            _mm256_set1_ps(1.0 / f32::EPSILON),
        );
        _mm256_blendv_ps(_mm256_div_ps(_mm256_set1_ps(1.0), x), signed, small)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (xorshift32), so failures reproduce.
    struct Rng(u32);

    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 17;
            self.0 ^= self.0 << 5;
            (self.0 >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
        }
        fn vec(&mut self, scale: f32) -> Vec3 {
            Vec3::new(self.next(), self.next(), self.next()) * scale
        }
    }

    /// The bits of a ray and a factor, for comparisons that tell `-0.0` from `0.0`.
    /// Every NaN counts as one: a ray parallel to the triangle's plane gets NaNs (it
    /// cannot hit it), whose sign the order of an operation's operands may decide.
    fn bits(r: &Ray, f: f32) -> [u32; 12] {
        let b = |x: f32| if x.is_nan() { u32::MAX } else { x.to_bits() };
        let v = [r.origin, r.direction, r.inv_direction].map(|v| v.to_array());
        let mut out = [0u32; 12];
        for (k, x) in v
            .as_flattened()
            .iter()
            .chain(&[r.tmin, r.tmax, f])
            .enumerate()
        {
            out[k] = b(*x);
        }
        out
    }

    /// Rays aimed at (or near) random triangles, with special cases mixed in: zero,
    /// tiny and huge normals, directions along an axis, a light at the aimed-at point
    /// and one so far away that the shadow ray's inverse takes obvhs's guard.
    fn cases(rng: &mut Rng, n: usize) -> Vec<(Ray, RtTri, [Vec3; 3], Vec3A)> {
        (0..n)
            .map(|k| {
                let scale = [0.01, 1.0, 300.0][k % 3];
                let v0 = rng.vec(scale);
                let (v1, v2) = (v0 + rng.vec(scale), v0 + rng.vec(scale));
                let tri = RtTri::new(v0, v1, v2);
                let target = (v0 + v1 + v2) / 3.0 + rng.vec(scale * 0.3);
                let origin = target + rng.vec(scale * 4.0);
                let mut dir = (target - origin).normalize();
                if k % 11 == 0 {
                    dir = [Vec3::X, Vec3::NEG_Y, Vec3::Z][k % 3];
                }
                let ray = Ray::new(origin.into(), dir.into(), 0.0, f32::INFINITY);
                let mut normals = [rng.vec(1.0), rng.vec(1.0), rng.vec(1.0)];
                match k % 13 {
                    0 => normals = [Vec3::ZERO; 3],
                    1 => normals[1] = Vec3::splat(1e30),
                    2 => normals = [Vec3::splat(1e-30); 3],
                    _ => {}
                }
                // A group of eight shares lane 0's light. One far above the scene
                // gives shadow rays whose `x` and `z` are below `f32::EPSILON`.
                let light = match k / 8 % 5 {
                    0 => Vec3A::new(0.0, 1e12, 0.0),
                    1 => Vec3A::from(target),
                    _ => Vec3A::from(rng.vec(scale * 10.0)),
                };
                (ray, tri, normals, light)
            })
            .collect()
    }

    /// The eight-wide set-up gives the one-hit bits in every lane.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn eight_hits_at_once_are_the_one_hit_set_up() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = Rng(0x2545_f491);
        let all = cases(&mut rng, 8 * 4_000);
        let (mut clamped, mut guarded) = (0, 0);
        for group in all.chunks(8) {
            let light = group[0].3;
            let rays: [Ray; 8] = std::array::from_fn(|i| group[i].0);
            let normals: Vec<Vec3> = group.iter().flat_map(|c| c.2).collect();
            let lanes = (group.len() as u8).wrapping_mul(31); // most lanes, not all
            let hits = Hits8 {
                rays: &rays,
                tris: std::array::from_fn(|i| &group[i].1),
                corners: std::array::from_fn(|i| [0, 1, 2].map(|k| (3 * i + k) as u32)),
                normals: &normals,
                lanes,
            };
            let fill = Ray::new(Vec3A::ONE, Vec3A::X, 0.5, 2.0);
            let (mut wide, mut wide_f) = ([fill; 8], [-1.0; 8]);
            // SAFETY: AVX2 was detected above.
            unsafe { shadow_setup8_avx2(&hits, light, &mut wide, &mut wide_f) };
            let (mut each, mut each_f) = ([fill; 8], [-1.0; 8]);
            shadow_setup8(&hits, light, &mut each, &mut each_f);
            for i in 0..8 {
                let (want, f) = if lanes >> i & 1 == 1 {
                    shadow_setup(&hits.lane(i), light)
                } else {
                    (fill, -1.0)
                };
                assert_eq!(bits(&wide[i], wide_f[i]), bits(&want, f), "lane {i}");
                assert_eq!(bits(&each[i], each_f[i]), bits(&want, f), "lane {i}");
                clamped += (f == 0.0) as usize;
                guarded += (want.inv_direction.abs().max_element() >= 1.0 / f32::EPSILON) as usize;
            }
        }
        assert!(clamped > 1_000 && guarded > 1_000, "{clamped} {guarded}");
    }
}
