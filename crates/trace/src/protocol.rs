//! A frame of the benchmark protocol in docs/BENCHMARKS.md (task `trace`): one mesh
//! in world space, one primary ray per pixel and one shadow ray per hit.

use crate::blas::MeshBvh;
use crate::kernel::{self, Kernel, KernelJob};
use crate::shadow::{Hit, Hits8, shadow_setup};
use konstrukt_math::Camera;
use konstrukt_math::glam::{Vec3, Vec3A};
use obvhs::ray::Ray;
use rayon::prelude::*;

/// The protocol's view of a mesh: camera, image size, the one white light and the
/// ambient term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProtocolView {
    /// The pinhole camera.
    pub camera: Camera,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// The white point light.
    pub light: Vec3,
    /// The ambient term.
    pub ambient: f32,
}

/// Rows per parallel work item; each band is traced in 8×8-pixel blocks so that
/// neighbouring rays walk the same BVH nodes.
const BAND: usize = 8;

/// Renders one protocol frame into `rgba` (`width × height × 4` bytes) on the current
/// rayon pool and returns the number of shadow rays traced.
///
/// Per pixel: the ray through its centre; on a hit at barycentrics `(u, v)`, the point
/// `P` from the barycentrics, the shading normal `N` interpolated from the vertex
/// normals, and one shadow ray from `P` moved `1e-4·(1 + max|P|)` along the geometric
/// normal to the side the ray came from, towards the light, up to the light's distance.
/// Colour `0.8·(ambient + vis·max(0, N·L))` with `L = normalize(light − P)`, written as
/// `round(c·255)`; background black.
pub fn protocol_frame(bvh: &MeshBvh, view: &ProtocolView, rgba: &mut [u8]) -> u64 {
    frame_with(bvh, view, rgba, packets())
}

/// [`protocol_frame`], traced in packets or one ray at a time.
fn frame_with(bvh: &MeshBvh, view: &ProtocolView, rgba: &mut [u8], packets: bool) -> u64 {
    let (w, h) = (view.width as usize, view.height as usize);
    assert_eq!(rgba.len(), w * h * 4, "the buffer must hold the image");
    let frame = Frame {
        bvh,
        rays: view.camera.ray_generator(view.width, view.height),
        rays8: Rays8::new(&view.camera, view.width, view.height),
        light: Vec3A::from(view.light),
        ambient: view.ambient,
        width: w,
        packets,
    };
    rgba.par_chunks_mut(w * 4 * BAND)
        .enumerate()
        .map(|(band, out)| {
            kernel::dispatch(Band {
                frame: &frame,
                y0: band * BAND,
                out,
            })
        })
        .sum()
}

/// One band of rows as work for [`kernel::dispatch`].
struct Band<'a, 'f> {
    frame: &'a Frame<'f>,
    y0: usize,
    out: &'a mut [u8],
}

impl KernelJob for Band<'_, '_> {
    type Output = u64;
    #[inline(always)]
    fn run<K: Kernel>(self, kernel: K) -> u64 {
        self.frame.band(kernel, self.y0, self.out)
    }
}

/// What every band of a frame shares.
struct Frame<'a> {
    bvh: &'a MeshBvh,
    rays: konstrukt_math::RayGenerator,
    rays8: Rays8,
    light: Vec3A,
    ambient: f32,
    width: usize,
    /// Whether to trace 4×2-pixel packets rather than one ray at a time.
    packets: bool,
}

impl Frame<'_> {
    /// Traces the rows from `y0` into `out`; returns the number of shadow rays.
    #[inline(always)]
    fn band<K: Kernel>(&self, kernel: K, y0: usize, out: &mut [u8]) -> u64 {
        if self.packets {
            self.band_packets(kernel, y0, out)
        } else {
            self.band_single(kernel, y0, out)
        }
    }

    /// The primary ray through the centre of pixel `(x, y)`.
    #[inline(always)]
    fn primary(&self, x: usize, y: usize) -> Ray {
        let r = self.rays.ray(x as f32 + 0.5, y as f32 + 0.5);
        Ray::new(r.origin.into(), r.dir.into(), 0.0, f32::INFINITY)
    }

    /// What a hit needs for its colour: the shadow ray, and `N·L` clamped at zero.
    #[inline(always)]
    fn at_hit(&self, ray: &Ray, slot: u32) -> (Ray, f32) {
        shadow_setup(&self.hit(ray, slot), self.light)
    }

    /// The hit of `ray` on the triangle in BVH slot `slot`, as the shadow set-up
    /// wants it.
    #[inline(always)]
    fn hit<'r>(&'r self, ray: &'r Ray, slot: u32) -> Hit<'r> {
        let normals = &self.bvh.mesh().normals;
        Hit {
            ray,
            tri: self.bvh.triangle(slot),
            normals: self.bvh.vertex_indices(slot).map(|k| normals[k as usize]),
        }
    }

    /// [`Self::at_hit`] for the rays of a packet that hit, in one call of the
    /// kernel's [`Kernel::shadow_setup8`] (the same bits): ray `i`'s shadow ray and
    /// `N·L` into `shadows[i]` and `n_dot_l[i]` where it hit (the other lanes are left
    /// as they are); returns the mask of those (bit `i` for `rays[i]`).
    #[inline(always)]
    fn at_hits<K: Kernel>(
        &self,
        kernel: K,
        rays: &[Ray; 8],
        hits: &[Option<(f32, u32)>; 8],
        shadows: &mut [Ray; 8],
        n_dot_l: &mut [f32; 8],
    ) -> u8 {
        let lanes = (0..8).fold(0u8, |m, i| m | u8::from(hits[i].is_some()) << i);
        let Some(&(_, any)) = hits.iter().flatten().next() else {
            return 0;
        };
        // Lanes without a hit take another lane's triangle: real numbers, not written.
        let bvh = self.bvh;
        let slot = |i: usize| hits[i].map_or(any, |h| h.1);
        let wanted = Hits8 {
            rays,
            tris: std::array::from_fn(|i| bvh.triangle(slot(i))),
            corners: std::array::from_fn(|i| bvh.vertex_indices(slot(i))),
            normals: &bvh.mesh().normals,
            lanes,
        };
        kernel.shadow_setup8(&wanted, self.light, shadows, n_dot_l);
        lanes
    }

    /// The protocol's grey for a hit.
    #[inline(always)]
    fn grey(&self, lit: bool, n_dot_l: f32) -> [u8; 4] {
        let diffuse = if lit { n_dot_l } else { 0.0 };
        let v = ((0.8 * (self.ambient + diffuse)).clamp(0.0, 1.0) * 255.0).round() as u8;
        [v, v, v, 255]
    }

    /// [`Self::band`] in 4×2-pixel packets: the eight primary rays traced together,
    /// then the shadow rays of those that hit, together. The same bytes as
    /// [`Self::band_single`] (the kernels' packet queries give the single-ray answers).
    #[inline(always)]
    fn band_packets<K: Kernel>(&self, kernel: K, y0: usize, out: &mut [u8]) -> u64 {
        let (bvh, w) = (self.bvh, self.width);
        let rows = out.len() / (w * 4);
        let mut shadow_rays = 0u64;
        for bx in (0..w).step_by(8) {
            let x_end = (bx + 8).min(w);
            for j in (0..rows).step_by(2) {
                for x0 in (bx..x_end).step_by(4) {
                    // Lane `i` is pixel (x0 + i % 4, j + i / 4); lane 0 always exists.
                    let at = |i: usize| (x0 + i % 4, j + i / 4);
                    let mut active = 1u8;
                    for i in 1..8 {
                        let (x, jj) = at(i);
                        if x < x_end && jj < rows {
                            active |= 1 << i;
                        }
                    }
                    // Lanes off get lane 0's pixel, so that every ray is a real one.
                    let pixel = |i: usize| {
                        let (x, jj) = if active >> i & 1 == 1 { at(i) } else { at(0) };
                        ((x as f32 + 0.5), ((y0 + jj) as f32 + 0.5))
                    };
                    let rays = self.rays8.rays(std::array::from_fn(pixel));
                    let first = rays[0];
                    let hits = bvh.closest8_with(kernel, &rays, active);
                    let mut shadows = [first; 8];
                    let mut n_dot_l = [0f32; 8];
                    let hit = self.at_hits(kernel, &rays, &hits, &mut shadows, &mut n_dot_l);
                    shadow_rays += hit.count_ones() as u64;
                    let blocked = bvh.occluded8_with(kernel, &shadows, hit);
                    for (i, &n_dot_l) in n_dot_l.iter().enumerate() {
                        if active >> i & 1 == 0 {
                            continue;
                        }
                        let (x, jj) = at(i);
                        let px = if hit >> i & 1 == 1 {
                            self.grey(blocked >> i & 1 == 0, n_dot_l)
                        } else {
                            [0, 0, 0, 255]
                        };
                        out[(jj * w + x) * 4..(jj * w + x) * 4 + 4].copy_from_slice(&px);
                    }
                }
            }
        }
        shadow_rays
    }

    /// [`Self::band`] one ray at a time, in 8×8-pixel blocks.
    #[inline(always)]
    fn band_single<K: Kernel>(&self, kernel: K, y0: usize, out: &mut [u8]) -> u64 {
        let (bvh, w) = (self.bvh, self.width);
        let rows = out.len() / (w * 4);
        let mut shadow_rays = 0u64;
        for bx in (0..w).step_by(8) {
            for j in 0..rows {
                for x in bx..(bx + 8).min(w) {
                    let ray = self.primary(x, y0 + j);
                    let px = &mut out[(j * w + x) * 4..(j * w + x) * 4 + 4];
                    let Some((_, slot)) = bvh.closest_with(kernel, &ray) else {
                        px.copy_from_slice(&[0, 0, 0, 255]);
                        continue;
                    };
                    let (shadow, n_dot_l) = self.at_hit(&ray, slot);
                    shadow_rays += 1;
                    let lit = !bvh.occluded_with(kernel, &shadow);
                    px.copy_from_slice(&self.grey(lit, n_dot_l));
                }
            }
        }
        shadow_rays
    }
}

/// [`konstrukt_math::RayGenerator`] for eight pixels at once: the same arithmetic
/// (glam's `Vec3` operations written out per component, in their order, and obvhs's
/// `Ray::new` for the inverse direction) on arrays, which the compiler turns into
/// 8-wide instructions, so the same bits as [`Frame::primary`] (unit-tested).
#[derive(Clone, Copy, Debug)]
struct Rays8 {
    origin: Vec3A,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    sx_scale: f32,
    sy_scale: f32,
}

impl Rays8 {
    /// As `Camera::ray_generator` computes its fields.
    fn new(camera: &Camera, width: u32, height: u32) -> Self {
        let ty = (camera.vfov_deg.to_radians() * 0.5).tan();
        let tx = ty * width as f32 / height as f32;
        Self {
            origin: camera.position.into(),
            forward: camera.forward(),
            right: camera.right() * tx,
            up: camera.up() * ty,
            sx_scale: 2.0 / width as f32,
            sy_scale: 2.0 / height as f32,
        }
    }

    /// The primary rays through the image points `points` (pixel units).
    #[inline(always)]
    fn rays(&self, points: [(f32, f32); 8]) -> [Ray; 8] {
        let (f, r, u) = (self.forward, self.right, self.up);
        let mut d = [[0f32; 8]; 3];
        let mut inv = [[0f32; 8]; 3];
        for (i, &(x, y)) in points.iter().enumerate() {
            let sx = x * self.sx_scale - 1.0;
            let sy = 1.0 - y * self.sy_scale;
            // `(f + r·sx + u·sy).normalize()`: `v · (1 / sqrt(v·v))`.
            let v = [
                f.x + r.x * sx + u.x * sy,
                f.y + r.y * sx + u.y * sy,
                f.z + r.z * sx + u.z * sy,
            ];
            let rcp = 1.0 / (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            for k in 0..3 {
                let dk = v[k] * rcp;
                d[k][i] = dk;
                // obvhs's `safe_inverse`.
                inv[k][i] = if dk.abs() <= f32::EPSILON {
                    dk.signum() / f32::EPSILON
                } else {
                    1.0 / dk
                };
            }
        }
        std::array::from_fn(|i| Ray {
            origin: self.origin,
            direction: Vec3A::new(d[0][i], d[1][i], d[2][i]),
            inv_direction: Vec3A::new(inv[0][i], inv[1][i], inv[2][i]),
            tmin: 0.0,
            tmax: f32::INFINITY,
        })
    }
}

/// Whether frames and renders are traced in packets (the default) or one ray at a time
/// (`KONSTRUKT_TRACE_PACKETS=0`, for comparisons; the pictures are the same).
pub(crate) fn packets() -> bool {
    use std::sync::OnceLock;
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| std::env::var_os("KONSTRUKT_TRACE_PACKETS").is_none_or(|v| v != "0"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_mesh::StandardPart;
    use std::sync::Arc;

    /// Packets and single rays give the same bytes and counts, on a grid of spheres
    /// that shadow each other, with a partial packet at the right and bottom edges.
    #[test]
    fn packets_draw_the_single_ray_picture() {
        let one = konstrukt_mesh::uv_sphere(1.0, 24, 24);
        let mut mesh = konstrukt_mesh::Mesh::default();
        for i in 0..9 {
            let offset = Vec3::new((i % 3) as f32 - 1.0, 0.0, (i / 3) as f32 - 1.0) * 2.5;
            let base = mesh.positions.len() as u32;
            mesh.positions
                .extend(one.positions.iter().map(|p| *p + offset));
            mesh.normals.extend_from_slice(&one.normals);
            mesh.indices
                .extend(one.indices.iter().map(|t| t.map(|k| k + base)));
        }
        let bvh = MeshBvh::build(Arc::new(mesh));
        let view = ProtocolView {
            camera: Camera::look_at(
                Vec3::new(0.0, 4.0, 7.0),
                Vec3::ZERO,
                Vec3::Y,
                60.0,
                0.1,
                100.0,
            ),
            width: 101,
            height: 67,
            light: Vec3::new(-12.0, 5.0, 3.0),
            ambient: 0.15,
        };
        let mut single = vec![0u8; 101 * 67 * 4];
        let mut packed = vec![1u8; 101 * 67 * 4];
        let a = frame_with(&bvh, &view, &mut single, false);
        let b = frame_with(&bvh, &view, &mut packed, true);
        assert_eq!(a, b);
        assert!(single == packed, "the pictures differ");
        // Ambient only: turned away from the light, or in another sphere's shadow.
        let dark = single
            .chunks(4)
            .filter(|p| p[0] > 0 && p[0] <= (0.8f32 * 0.15 * 255.0).round() as u8)
            .count();
        assert!(dark > 100, "{dark}");
    }

    /// The eight-wide ray generation gives the bits of the camera's own, on odd sizes,
    /// wide and narrow fields of view, and cameras looking along the axes (where
    /// direction components are zero and the inverse takes obvhs's guard).
    #[test]
    fn eight_rays_at_once_are_the_cameras_rays() {
        let cameras = [
            (Vec3::new(0.0, 6.0, 14.0), Vec3::ZERO, 60.0, 1280, 720),
            (
                Vec3::new(3.0, -2.0, 1.0),
                Vec3::new(-1.0, 0.5, 2.0),
                17.0,
                101,
                67,
            ),
            (Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, 90.0, 64, 64),
            (Vec3::new(2.0, 0.0, 0.0), Vec3::ZERO, 45.0, 33, 7),
        ];
        let mut checked = 0;
        for (eye, target, fov, w, h) in cameras {
            let camera = Camera::look_at(eye, target, Vec3::Y, fov, 0.1, 100.0);
            let generator = camera.ray_generator(w, h);
            let rays8 = Rays8::new(&camera, w, h);
            for y in (0..h).step_by(3) {
                for x in (0..w).step_by(8) {
                    let pts: [(f32, f32); 8] = std::array::from_fn(|i| {
                        ((x + i as u32).min(w - 1) as f32 + 0.5, y as f32 + 0.5)
                    });
                    for (p, got) in pts.iter().zip(rays8.rays(pts)) {
                        let r = generator.ray(p.0, p.1);
                        let want = Ray::new(r.origin.into(), r.dir.into(), 0.0, f32::INFINITY);
                        let bits = |r: &Ray| {
                            [r.origin, r.direction, r.inv_direction]
                                .map(|v| v.to_array().map(f32::to_bits))
                        };
                        assert_eq!(bits(&got), bits(&want), "pixel {p:?}");
                        assert_eq!((got.tmin, got.tmax), (want.tmin, want.tmax));
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 10_000, "{checked}");
    }

    #[test]
    fn a_lit_sphere_and_its_counts() {
        let bvh = MeshBvh::build(Arc::new(StandardPart::Sphere.generate()));
        let view = ProtocolView {
            camera: Camera::look_at(
                Vec3::new(0.0, 0.0, 3.0),
                Vec3::ZERO,
                Vec3::Y,
                30.0,
                0.1,
                100.0,
            ),
            width: 64,
            height: 48,
            light: Vec3::new(0.0, 0.0, 10.0),
            ambient: 0.15,
        };
        let mut rgba = vec![0u8; 64 * 48 * 4];
        let shadow = protocol_frame(&bvh, &view, &mut rgba);
        let lit = rgba.chunks(4).filter(|p| p[0] > 0).count() as u64;
        assert_eq!(shadow, lit, "one shadow ray per hit, and every hit is lit");
        // Near the centre the sphere faces the light: 0.8·(0.15 + ~1) ≈ 0.92 → 234.6.
        let centre = (24 * 64 + 32) * 4;
        assert!((233..=235).contains(&rgba[centre]), "{}", rgba[centre]);
        assert_eq!(&rgba[0..4], &[0, 0, 0, 255]);
        // A disc of angular radius asin(0.5/3) in a 30° field of view.
        let r = (0.5f32 / 3.0).asin().tan() / 15f32.to_radians().tan() * 24.0;
        let expect = std::f32::consts::PI * r * r;
        assert!(
            (lit as f32 - expect).abs() / expect < 0.05,
            "{lit} vs {expect}"
        );
    }
}
