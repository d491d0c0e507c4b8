//! Rendering an image in tiles: supersampling, progress reports and cancellation.

use crate::accel::SceneAccel;
use crate::kernel::{self, Kernel, KernelJob};
use crate::shade::{HitShading, ShadeSettings, radiance};
use konstrukt_math::Color;
use konstrukt_math::glam::{Vec2, Vec3A};
use obvhs::ray::Ray;
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

/// What to render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Supersampling: `ssaa × ssaa` samples per pixel on a regular grid (the
    /// usual 1, 4 or 16 samples are `ssaa` = 1, 2 or 4).
    pub ssaa: u32,
    /// Adaptive supersampling: trace one sample at every pixel's centre first and the
    /// full grid only where a pixel differs from a neighbour by more than
    /// [`Self::ADAPTIVE_THRESHOLD`] (edges, shadows, highlights). Off: every pixel
    /// gets the full grid.
    pub adaptive: bool,
    /// Side of the square tiles the image is cut into (the last row and column may be
    /// smaller).
    pub tile_size: u32,
    /// Recursion depth, cut-off and background.
    pub shade: ShadeSettings,
}

impl RenderOptions {
    /// The largest channel difference (in `0..=1`) between neighbours that adaptive
    /// supersampling leaves at one sample.
    pub const ADAPTIVE_THRESHOLD: f32 = 1.0 / 32.0;

    /// One sample per pixel, 32-pixel tiles, default shading.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            ssaa: 1,
            adaptive: false,
            tile_size: 32,
            shade: ShadeSettings::default(),
        }
    }

    /// The tiles, in the order they are numbered: row by row from the top left.
    pub fn tiles(&self) -> Vec<TileRect> {
        assert!(self.tile_size > 0, "tiles need a size");
        let s = self.tile_size;
        let mut out = Vec::new();
        for y in (0..self.height).step_by(s as usize) {
            for x in (0..self.width).step_by(s as usize) {
                out.push(TileRect {
                    index: out.len(),
                    x,
                    y,
                    width: s.min(self.width - x),
                    height: s.min(self.height - y),
                });
            }
        }
        out
    }
}

/// Where a tile lies in the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileRect {
    /// Its number in [`RenderOptions::tiles`].
    pub index: usize,
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

/// A finished tile: its place and its pixels, RGBA8 row by row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Tile {
    /// Where it goes.
    pub rect: TileRect,
    /// `rect.width × rect.height × 4` bytes.
    pub rgba: Vec<u8>,
}

/// An RGBA8 image, row 0 at the top.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 4` bytes.
    pub rgba: Vec<u8>,
}

impl Image {
    /// A black (transparent) image.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            rgba: vec![0; width as usize * height as usize * 4],
        }
    }

    /// Copies a tile into its place.
    pub fn blit(&mut self, tile: &Tile) {
        let r = tile.rect;
        assert!(r.x + r.width <= self.width && r.y + r.height <= self.height);
        let row = r.width as usize * 4;
        for j in 0..r.height as usize {
            let dst = ((r.y as usize + j) * self.width as usize + r.x as usize) * 4;
            self.rgba[dst..dst + row].copy_from_slice(&tile.rgba[j * row..(j + 1) * row]);
        }
    }

    /// The pixel at column `x`, row `y`.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = (y as usize * self.width as usize + x as usize) * 4;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }
}

/// Renders `scene` as `options` say, tiles in parallel on the current rayon pool.
///
/// `on_tile` is called once for every finished tile, from the worker that finished it
/// (so it must be `Sync`; an `mpsc::Sender` or an atomic counter will do). When
/// `cancel` becomes true, no further tile starts and tiles in progress stop at their
/// next row; the render then returns `None`. Otherwise it returns the whole image,
/// whose bytes do not depend on the number of threads: every pixel is computed by the
/// same arithmetic from the same inputs whichever worker does it.
pub fn render(
    scene: &SceneAccel,
    options: &RenderOptions,
    cancel: &AtomicBool,
    on_tile: impl Fn(&Tile) + Sync,
) -> Option<Image> {
    assert!(
        options.width > 0 && options.height > 0,
        "an image needs at least one pixel"
    );
    assert!(
        (1..=16).contains(&options.ssaa),
        "supersampling must be 1..=16 per axis"
    );
    render_with(scene, options, cancel, on_tile, crate::protocol::packets())
}

/// [`render`], with samples traced in packets where the scene allows it, or one ray at
/// a time.
fn render_with(
    scene: &SceneAccel,
    options: &RenderOptions,
    cancel: &AtomicBool,
    on_tile: impl Fn(&Tile) + Sync,
    packets: bool,
) -> Option<Image> {
    let renderer = TileRenderer::new(scene, options, packets);
    let tiles: Vec<Option<Tile>> = options
        .tiles()
        .into_par_iter()
        .map(|rect| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let tile = renderer.tile(rect, cancel)?;
            // A tile that finished after the flag went up is not reported.
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            on_tile(&tile);
            Some(tile)
        })
        .collect();
    if cancel.load(Ordering::Relaxed) {
        return None;
    }
    let mut image = Image::new(options.width, options.height);
    for tile in tiles {
        image.blit(&tile?);
    }
    Some(image)
}

/// A render running on its own thread (its tiles on the global rayon pool), for the
/// editor: poll [`Self::tiles`] every frame to show tiles as they finish, and call
/// [`Self::cancel`] on every edit.
#[derive(Debug)]
pub struct RenderJob {
    /// Finished tiles, in the order they finish.
    pub tiles: mpsc::Receiver<Tile>,
    cancel: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<Option<Image>>,
}

impl RenderJob {
    /// Starts rendering `scene`.
    pub fn spawn(scene: Arc<SceneAccel>, options: RenderOptions) -> Self {
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::channel();
        let flag = Arc::clone(&cancel);
        let thread = std::thread::spawn(move || {
            render(&scene, &options, &flag, |tile| {
                // The window may have dropped the receiver; the render then just ends.
                let _ = tx.send(tile.clone());
            })
        });
        Self {
            tiles: rx,
            cancel,
            thread,
        }
    }

    /// Asks the render to stop; it does within about one tile's time.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// The flag [`Self::cancel`] raises, for whoever else should be able to stop it.
    pub fn cancel_flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.cancel)
    }

    /// Whether the render has ended (finished or cancelled).
    pub fn is_finished(&self) -> bool {
        self.thread.is_finished()
    }

    /// Waits for the end: the image, or `None` when cancelled.
    pub fn wait(self) -> Option<Image> {
        self.thread.join().unwrap_or(None)
    }
}

/// The per-image state every tile shares.
struct TileRenderer<'a> {
    scene: &'a SceneAccel,
    options: RenderOptions,
    rays: konstrukt_math::RayGenerator,
    /// Whether samples are traced eight at a time (see [`Self::samples`]).
    packets: bool,
}

/// Up to eight samples as work for [`kernel::dispatch`].
struct Samples8<'a, 'r> {
    renderer: &'a TileRenderer<'r>,
    points: &'a [Vec2],
}

impl KernelJob for Samples8<'_, '_> {
    type Output = [Color; 8];
    #[inline(always)]
    fn run<K: Kernel>(self, kernel: K) -> [Color; 8] {
        self.renderer.samples8(kernel, self.points)
    }
}

impl<'a> TileRenderer<'a> {
    fn new(scene: &'a SceneAccel, options: &RenderOptions, packets: bool) -> Self {
        Self {
            scene,
            options: *options,
            rays: scene.camera.ray_generator(options.width, options.height),
            // Glass (see `SceneAccel::packets_agree`) and more than eight lights are
            // traced one ray at a time.
            packets: packets && scene.packets_agree() && scene.lights.len() <= 8,
        }
    }

    /// The light through image point `(x, y)` (pixel units).
    #[inline]
    fn sample(&self, x: f32, y: f32) -> Color {
        let ray = self.rays.ray(x, y);
        radiance(
            self.scene,
            &self.options.shade,
            Vec3A::from(ray.origin),
            Vec3A::from(ray.dir),
        )
    }

    /// The light through each image point of `points` (pixel units) into `out`, as
    /// [`Self::sample`] gives it: eight at a time as packets (primary rays together,
    /// then each light's shadow rays together) where the scene allows it, with the
    /// same bytes.
    fn samples(&self, points: &[Vec2], out: &mut Vec<Color>) {
        out.clear();
        if !self.packets {
            out.extend(points.iter().map(|p| self.sample(p.x, p.y)));
            return;
        }
        for chunk in points.chunks(8) {
            out.extend_from_slice(
                &kernel::dispatch(Samples8 {
                    renderer: self,
                    points: chunk,
                })[..chunk.len()],
            );
        }
    }

    /// [`Self::samples`] of up to eight points with `kernel` (see [`Samples8`]).
    #[inline(always)]
    fn samples8<K: Kernel>(&self, kernel: K, points: &[Vec2]) -> [Color; 8] {
        let (scene, shade) = (self.scene, &self.options.shade);
        debug_assert!(points.len() <= 8 && scene.lights.len() <= 8);
        let mut rays = [Ray::new(Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY); 8];
        let mut active = 0u8;
        for (i, p) in points.iter().enumerate() {
            let r = self.rays.ray(p.x, p.y);
            rays[i] = Ray::new(r.origin.into(), r.dir.into(), 0.0, f32::INFINITY);
            active |= 1 << i;
        }
        let hits = scene.closest8_with(kernel, &rays, active);
        let shading: [Option<HitShading>; 8] = std::array::from_fn(|i| {
            let hit = hits[i].as_ref()?;
            Some(HitShading::new(
                scene,
                rays[i].origin,
                rays[i].direction,
                hit,
            ))
        });
        // Bit `i` of `blocked[light]`: the shadow ray of sample `i` to that light.
        let mut blocked = [0u8; 8];
        for (li, light) in scene.lights.iter().enumerate() {
            let mut shadows = rays;
            let mut want = 0u8;
            for (i, s) in shading.iter().enumerate() {
                if let Some((ray, _)) = s.as_ref().and_then(|s| s.shadow_ray(light)) {
                    shadows[i] = Ray::new(ray.origin, ray.dir, 0.0, ray.dist);
                    want |= 1 << i;
                }
            }
            if want != 0 {
                blocked[li] = scene.occluded8_with(kernel, &shadows, want);
            }
        }
        std::array::from_fn(|i| match &shading[i] {
            None => shade.background,
            Some(s) => s.finish(scene, shade, 0, 1.0, |li, _| {
                if blocked[li] >> i & 1 == 1 { 0.0 } else { 1.0 }
            }),
        })
    }

    /// The sample points of the regular `n × n` grid in pixel `(px, py)`, in the order
    /// [`Self::mean`] sums them.
    fn grid_points(&self, px: u32, py: u32, out: &mut Vec<Vec2>) {
        let n = self.options.ssaa;
        if n == 1 {
            out.push(Vec2::new(px as f32 + 0.5, py as f32 + 0.5));
            return;
        }
        let step = 1.0 / n as f32;
        for j in 0..n {
            for i in 0..n {
                out.push(Vec2::new(
                    px as f32 + (i as f32 + 0.5) * step,
                    py as f32 + (j as f32 + 0.5) * step,
                ));
            }
        }
    }

    /// The mean of one pixel's grid samples (from [`Self::grid_points`]), summed in a
    /// fixed order.
    fn mean(&self, samples: &[Color]) -> Color {
        let n = self.options.ssaa;
        if n == 1 {
            return samples[0];
        }
        let step = 1.0 / n as f32;
        let mut sum = Color::BLACK;
        for &c in samples {
            sum += c;
        }
        sum * (step * step)
    }

    /// The mean over the regular `n × n` grid in pixel `(px, py)`.
    fn grid(&self, px: u32, py: u32, points: &mut Vec<Vec2>, colors: &mut Vec<Color>) -> Color {
        points.clear();
        self.grid_points(px, py, points);
        self.samples(points, colors);
        self.mean(colors)
    }

    fn tile(&self, r: TileRect, cancel: &AtomicBool) -> Option<Tile> {
        if self.options.adaptive && self.options.ssaa > 1 {
            return self.adaptive_tile(r, cancel);
        }
        let (w, h) = (r.width as usize, r.height as usize);
        let per_pixel = (self.options.ssaa * self.options.ssaa) as usize;
        let mut rgba = vec![0u8; w * h * 4];
        let (mut points, mut colors) = (Vec::new(), Vec::new());
        // Blocks of 4×2 pixels, so that a packet's rays are neighbours.
        for j in (0..h).step_by(2) {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            for i in (0..w).step_by(4) {
                let mut block = [(0usize, 0usize); 8];
                let mut count = 0;
                for k in 0..8 {
                    let (x, y) = (i + k % 4, j + k / 4);
                    if x < w && y < h {
                        block[count] = (x, y);
                        count += 1;
                    }
                }
                let block = &block[..count];
                points.clear();
                for &(x, y) in block {
                    self.grid_points(r.x + x as u32, r.y + y as u32, &mut points);
                }
                self.samples(&points, &mut colors);
                for (k, &(x, y)) in block.iter().enumerate() {
                    let c = self.mean(&colors[k * per_pixel..(k + 1) * per_pixel]);
                    rgba[(y * w + x) * 4..(y * w + x) * 4 + 4].copy_from_slice(&c.to_rgba8());
                }
            }
        }
        Some(Tile { rect: r, rgba })
    }

    /// Centre samples over the tile and a one-pixel border (traced here, not taken from
    /// the neighbouring tile, so the result does not depend on which tile ran first),
    /// then the full grid where a pixel stands out from a neighbour.
    fn adaptive_tile(&self, r: TileRect, cancel: &AtomicBool) -> Option<Tile> {
        let (x0, y0) = (r.x as i64 - 1, r.y as i64 - 1);
        let (w, h) = (r.width as i64 + 2, r.height as i64 + 2);
        let (iw, ih) = (self.options.width as i64, self.options.height as i64);
        let mut centre = vec![None; (w * h) as usize];
        let (mut points, mut colors) = (Vec::new(), Vec::new());
        let mut cells = Vec::with_capacity(8);
        // In blocks of 4×2, as in `tile`.
        for j in (0..h).step_by(2) {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            for i in (0..w).step_by(4) {
                points.clear();
                cells.clear();
                for k in 0..8 {
                    let (ci, cj) = (i + k % 4, j + k / 4);
                    let (x, y) = (x0 + ci, y0 + cj);
                    if ci < w && cj < h && x >= 0 && y >= 0 && x < iw && y < ih {
                        points.push(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                        cells.push((cj * w + ci) as usize);
                    }
                }
                self.samples(&points, &mut colors);
                for (&cell, &c) in cells.iter().zip(&colors) {
                    centre[cell] = Some(c);
                }
            }
        }
        let at = |i: i64, j: i64| centre[(j * w + i) as usize];
        let mut rgba = Vec::with_capacity(r.width as usize * r.height as usize * 4);
        for j in 1..h - 1 {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            for i in 1..w - 1 {
                let c = at(i, j).unwrap_or(Color::BLACK);
                let differs = [(-1, 0), (1, 0), (0, -1), (0, 1)].iter().any(|&(di, dj)| {
                    at(i + di, j + dj).is_some_and(|n| {
                        (n.0 - c.0).abs().max_element() > RenderOptions::ADAPTIVE_THRESHOLD
                    })
                });
                let px = if differs {
                    self.grid((x0 + i) as u32, (y0 + j) as u32, &mut points, &mut colors)
                } else {
                    c
                };
                rgba.extend_from_slice(&px.to_rgba8());
            }
        }
        Some(Tile { rect: r, rgba })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::accel::GeometrySettings;
    use konstrukt_math::glam::{Quat, Vec3};
    use konstrukt_math::{Camera, Transform};
    use konstrukt_mesh::StandardPart;
    use konstrukt_scene::{Light, Material, RenderScene};

    /// Opaque parts that shadow each other, a mirror, a sphere, two lights, and a cube
    /// placed twice at the same spot (every ray that meets it meets two faces at the
    /// same distance, which packets must resolve as single rays do).
    fn opaque_model() -> RenderScene {
        let part = |p: StandardPart| Arc::new(p.generate());
        let cube = part(StandardPart::Cube);
        let camera = Camera::look_at(
            Vec3::new(3.0, 2.8, 5.2),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::Y,
            50.0,
            0.1,
            100.0,
        );
        let lights = vec![
            Light {
                intensity: 0.7,
                ..Light::white(Vec3::new(4.0, 6.0, 5.0))
            },
            Light {
                intensity: 0.4,
                ..Light::white(Vec3::new(-5.0, 3.0, 2.0))
            },
        ];
        let mut rs = RenderScene::new(lights, 0.15, camera);
        let at =
            |x: f32, y: f32, z: f32, s: Vec3| Transform::new(Vec3::new(x, y, z), Quat::IDENTITY, s);
        let mat = |r: f32, g: f32, b: f32| Material {
            color: Color::rgb(r, g, b),
            specular: 0.3,
            shininess: 20.0,
            ..Material::default()
        };
        let floor = at(0.0, -0.1, 0.0, Vec3::new(8.0, 0.2, 8.0));
        rs.push(0, cube.clone(), floor, mat(0.7, 0.7, 0.6), None);
        rs.push(
            1,
            cube.clone(),
            at(-1.0, 0.5, 0.2, Vec3::ONE),
            mat(0.9, 0.1, 0.1),
            None,
        );
        rs.push(
            2,
            cube.clone(),
            at(-1.0, 0.5, 0.2, Vec3::ONE),
            mat(0.1, 0.1, 0.9),
            None,
        );
        let turned = Transform::from_euler_degrees(
            Vec3::new(-1.0, 1.3, 0.2),
            Vec3::new(10.0, 30.0, 0.0),
            Vec3::splat(0.6),
        );
        rs.push(3, cube.clone(), turned, mat(0.9, 0.9, 0.2), None);
        let cylinder = at(-1.9, 0.5, -1.0, Vec3::ONE);
        rs.push(
            4,
            part(StandardPart::Cylinder),
            cylinder,
            mat(0.1, 0.7, 0.2),
            None,
        );
        let sphere = at(0.8, 0.5, 0.9, Vec3::ONE);
        rs.push(
            5,
            part(StandardPart::Sphere),
            sphere,
            mat(0.8, 0.8, 0.8),
            None,
        );
        let mirror = Material {
            reflectivity: 0.8,
            ..mat(0.9, 0.9, 0.9)
        };
        let panel = at(0.0, 0.9, -1.9, Vec3::new(3.0, 1.8, 0.1));
        rs.push(6, cube, panel, mirror, None);
        rs
    }

    fn draw(accel: &SceneAccel, options: &RenderOptions, packets: bool) -> Image {
        render_with(accel, options, &AtomicBool::new(false), |_| {}, packets)
            .expect("not cancelled")
    }

    #[test]
    fn packets_draw_the_single_ray_picture_on_any_number_of_threads() {
        let on = |n: usize, f: &(dyn Fn() -> Image + Sync)| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .expect("a thread pool")
                .install(f)
        };
        for analytic_spheres in [false, true] {
            let accel = SceneAccel::new(&opaque_model(), &GeometrySettings { analytic_spheres });
            for (ssaa, adaptive) in [(1, false), (2, false), (3, true)] {
                let options = RenderOptions {
                    ssaa,
                    adaptive,
                    tile_size: 13,
                    ..RenderOptions::new(123, 77)
                };
                assert!(TileRenderer::new(&accel, &options, true).packets);
                let single = on(1, &|| draw(&accel, &options, false));
                let dark = single.rgba.chunks(4).filter(|p| p[0] < 40).count();
                assert!(dark > 100, "some shadow: {dark}");
                for threads in [1, 2] {
                    let packed = on(threads, &|| draw(&accel, &options, true));
                    assert!(
                        single.rgba == packed.rgba,
                        "ssaa {ssaa} adaptive {adaptive} analytic {analytic_spheres} \
                         on {threads} threads"
                    );
                }
            }
        }
    }

    #[test]
    fn glass_is_traced_one_ray_at_a_time() {
        let mut rs = opaque_model();
        rs.instances[5].material.transparency = 0.9;
        let accel = SceneAccel::new(&rs, &GeometrySettings::default());
        assert!(!TileRenderer::new(&accel, &RenderOptions::new(8, 8), true).packets);
    }

    #[test]
    fn tiles_cover_the_image_once() {
        let o = RenderOptions {
            tile_size: 16,
            ..RenderOptions::new(40, 20)
        };
        let tiles = o.tiles();
        assert_eq!(tiles.len(), 3 * 2);
        let area: u32 = tiles.iter().map(|t| t.width * t.height).sum();
        assert_eq!(area, 40 * 20);
        assert_eq!(tiles[2].width, 8);
        assert_eq!(tiles[5].height, 4);
        assert!(tiles.iter().enumerate().all(|(i, t)| t.index == i));
    }

    #[test]
    fn blit_places_rows() {
        let mut img = Image::new(4, 3);
        let rect = TileRect {
            index: 0,
            x: 2,
            y: 1,
            width: 2,
            height: 2,
        };
        img.blit(&Tile {
            rect,
            rgba: (1..=16).collect(),
        });
        assert_eq!(img.pixel(2, 1), [1, 2, 3, 4]);
        assert_eq!(img.pixel(3, 2), [13, 14, 15, 16]);
        assert_eq!(img.pixel(0, 0), [0, 0, 0, 0]);
    }
}
