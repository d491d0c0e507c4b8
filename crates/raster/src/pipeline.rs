//! The frame pipeline: vertex stage, binning into bands, band rasterization, overlays.
//!
//! Every stage is split into work units whose boundaries depend only on the scene and
//! the frame size (never on the number of threads), and every unit writes only its own
//! slice of the output: vertex jobs their vertices, binning chunks their own bins,
//! bands their own rows. Bands draw triangles in submission order, because each band
//! reads the chunks' bins in chunk order and each bin in the order it was filled. The
//! picture is therefore the same bytes on one thread or sixteen.

use crate::clip::{ClipVertex, MAX_CORNERS, clip_triangle};
use crate::frame::{Frame, NO_PART, NO_PHANTOM, RenderSettings, Shading};
use crate::overlay::{
    HIGHLIGHT_ALPHA, HIGHLIGHT_LIFT, MARKER_RADIUS, OUTLINE_WIDTH, Overlay, PHANTOM_ALPHA,
    PHANTOM_LIFT,
};
use crate::post;
use crate::setup::{
    ATTRS, Band, Paint, ScreenVertex, Viewport, area2, draw_triangle, is_drawn, sample_bounds,
};
use konstrukt_math::glam::{Mat3, Mat4, Vec2, Vec3};
use konstrukt_math::{Color, Transform};
use konstrukt_mesh::{Mesh, Texture};
use konstrukt_scene::RenderScene;
use rayon::prelude::*;

/// Rows of samples per band: the unit of parallel rasterization. Small enough that a
/// band's colour, depth and ids stay in a core's L2 cache, large enough that most small
/// triangles fall in one band.
const BAND_ROWS: usize = 16;
/// Vertices per job of the vertex stage.
const VERTEX_JOB: usize = 2048;
/// Triangles per binning chunk.
const TRI_CHUNK: usize = 2048;
/// Marks a bin entry that refers to a clipped sub-triangle.
const CLIPPED: u32 = 1 << 31;

/// One mesh to draw this frame: a part or a phantom.
struct Item<'a> {
    mesh: &'a Mesh,
    model: Mat4,
    mvp: Mat4,
    normal: Mat3,
    /// The transform has a negative determinant (turns the winding around).
    mirrored: bool,
    color: Vec3,
    /// How far the lit colour is pushed towards white.
    lift: f32,
    texture: Option<&'a Texture>,
    /// Part id, or phantom index for blended items.
    id: u32,
    alpha: f32,
    blend: bool,
    cull: bool,
    first_vertex: usize,
    first_tri: usize,
}

impl<'a> Item<'a> {
    #[allow(clippy::too_many_arguments)] // reason: a private constructor, every field named once
    fn new(
        mesh: &'a Mesh,
        transform: &Transform,
        view_proj: Mat4,
        color: Color,
        texture: Option<&'a Texture>,
        id: u32,
        blend: Option<(f32, f32)>,
        cull: bool,
    ) -> Self {
        assert_eq!(
            mesh.normals.len(),
            mesh.positions.len(),
            "a mesh needs one normal per vertex"
        );
        assert!(
            mesh.uvs.is_empty() || mesh.uvs.len() == mesh.positions.len(),
            "a mesh needs one UV per vertex or none"
        );
        let model = transform.matrix();
        let (alpha, lift) = blend.unwrap_or((1.0, 0.0));
        Self {
            mesh,
            model,
            mvp: view_proj * model,
            normal: transform.normal_matrix(),
            mirrored: model.determinant() < 0.0,
            color: color.0,
            lift,
            texture,
            id,
            alpha,
            blend: blend.is_some(),
            cull,
            first_vertex: 0,
            first_tri: 0,
        }
    }

    fn tri_end(&self) -> usize {
        self.first_tri + self.mesh.triangle_count()
    }

    fn vertex_end(&self) -> usize {
        self.first_vertex + self.mesh.vertex_count()
    }

    fn vertex_span(&self) -> (usize, usize) {
        (self.first_vertex, self.vertex_end())
    }

    fn tri_span(&self) -> (usize, usize) {
        (self.first_tri, self.tri_end())
    }
}

/// Ambient light and point lights as (position, radiance).
struct Lighting {
    ambient: f32,
    lights: Vec<(Vec3, Vec3)>,
}

impl Lighting {
    /// Lambert: ambient plus every light's colour times `max(0, N·L)`.
    #[inline]
    fn at(&self, p: Vec3, n: Vec3) -> Vec3 {
        let mut c = Vec3::splat(self.ambient);
        for &(pos, radiance) in &self.lights {
            let l = (pos - p).normalize_or_zero();
            c += radiance * n.dot(l).max(0.0);
        }
        c
    }

    /// The clamped colour of a surface point of `item`.
    #[inline]
    fn shade(&self, item: &Item<'_>, p: Vec3, n: Vec3) -> Vec3 {
        let c = self.at(p, n) * item.color;
        (c + (Vec3::ONE - c) * item.lift).clamp(Vec3::ZERO, Vec3::ONE)
    }
}

/// A clipped sub-triangle, kept by the chunk that clipped it.
#[derive(Clone, Copy)]
struct Clipped {
    tri: u32,
    v: [ScreenVertex; 3],
}

/// The bins one chunk of triangles fills: per band, its triangles in order.
#[derive(Default)]
struct ChunkBins {
    bands: Vec<Vec<u32>>,
    clipped: Vec<Clipped>,
}

/// A reusable rasterizer: it keeps its buffers between frames, so drawing a frame of
/// the same size allocates nothing but a small list of the meshes to draw.
///
/// ```
/// use konstrukt_raster::{Overlay, Rasterizer, RenderSettings};
/// use konstrukt_scene::RenderScene;
///
/// let scene = RenderScene::default(); // nothing in it
/// let mut raster = Rasterizer::new();
/// let frame = raster.render(&scene, &Overlay::none(), &RenderSettings::new(8, 4));
/// assert_eq!(frame.rgba().len(), 8 * 4 * 4);
/// assert_eq!(frame.part_at(3, 2), None);
/// ```
#[derive(Default)]
pub struct Rasterizer {
    verts: Vec<ScreenVertex>,
    codes: Vec<u8>,
    faces: Vec<[f32; 3]>,
    bins: Vec<ChunkBins>,
    samples: Frame,
    pdepth: Vec<f32>,
    frame: Frame,
}

impl std::fmt::Debug for Rasterizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rasterizer")
            .field("width", &self.frame.width)
            .field("height", &self.frame.height)
            .finish_non_exhaustive()
    }
}

impl Rasterizer {
    /// A rasterizer with no buffers yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The last frame drawn.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// Draws `scene` with `overlay` on top and returns the frame. Runs on the current
    /// rayon pool.
    ///
    /// Panics if the settings are out of range (see [`RenderSettings`]) or an instance
    /// refers to a mesh or texture the scene does not have.
    pub fn render(
        &mut self,
        scene: &RenderScene,
        overlay: &Overlay,
        settings: &RenderSettings,
    ) -> &Frame {
        settings.check();
        let n = settings.ssaa;
        let (sw, sh) = (settings.width * n, settings.height * n);
        let vp = Viewport::new(sw, sh);
        let view_proj = scene
            .camera
            .view_projection(settings.width, settings.height);
        let lighting = Lighting {
            ambient: scene.ambient,
            lights: scene
                .lights
                .iter()
                .map(|l| (l.position, l.radiance().0))
                .collect(),
        };
        let items = build_items(scene, overlay, settings, view_proj);
        let gouraud = settings.shading == Shading::Gouraud;
        let nverts = items.last().map_or(0, Item::vertex_end);
        let ntris = items.last().map_or(0, Item::tri_end);
        assert!(
            ntris < CLIPPED as usize && nverts <= u32::MAX as usize,
            "too many triangles in one frame"
        );

        let Self {
            verts,
            codes,
            faces,
            bins,
            samples,
            pdepth,
            frame,
        } = self;

        // Vertex stage.
        verts.resize(nverts, ScreenVertex::default());
        codes.resize(nverts, 0);
        verts
            .par_chunks_mut(VERTEX_JOB)
            .zip(codes.par_chunks_mut(VERTEX_JOB))
            .enumerate()
            .for_each(|(job, (vs, cs))| {
                vertex_job(&items, &lighting, &vp, gouraud, job * VERTEX_JOB, vs, cs);
            });

        // Flat shading: one colour per triangle.
        if gouraud {
            faces.clear();
        } else {
            faces.resize(ntris, [0.0; 3]);
            faces
                .par_chunks_mut(TRI_CHUNK)
                .enumerate()
                .for_each(|(job, fs)| {
                    let start = job * TRI_CHUNK;
                    for_items(
                        &items,
                        start,
                        start + fs.len(),
                        Item::tri_span,
                        |item, lo, hi| {
                            for t in lo..hi {
                                fs[item.first_tri + t - start] = face_color(item, &lighting, t);
                            }
                        },
                    );
                });
        }

        // Binning.
        let nbands = (sh as usize).div_ceil(BAND_ROWS);
        let nchunks = ntris.div_ceil(TRI_CHUNK);
        bins.resize_with(nchunks, ChunkBins::default);
        bins.par_iter_mut().enumerate().for_each(|(chunk, b)| {
            let start = chunk * TRI_CHUNK;
            let end = (start + TRI_CHUNK).min(ntris);
            bin_chunk(
                b, nbands, &items, start, end, verts, codes, &vp, &lighting, gouraud,
            );
        });

        // Rasterization, band by band.
        let target = if n == 1 { &mut *frame } else { &mut *samples };
        let with_phantoms = !overlay.phantoms.is_empty();
        resize_frame(target, sw, sh, with_phantoms);
        pdepth.resize(if with_phantoms { target.color.len() } else { 0 }, 1.0);
        let background = settings.background.to_rgba8();
        let bands = split_bands(target, pdepth, sw as usize, nbands);
        let bins = &bins[..nchunks];
        let first_items: Vec<usize> = (0..nchunks)
            .map(|c| items.partition_point(|it| it.tri_end() <= c * TRI_CHUNK))
            .collect();
        bands
            .into_par_iter()
            .enumerate()
            .for_each(|(index, mut band)| {
                band.color.fill(background);
                band.depth.fill(1.0);
                band.ids.fill(NO_PART);
                band.pdepth.fill(1.0);
                band.pids.fill(NO_PHANTOM);
                raster_band(&mut band, index, bins, &first_items, &items, verts, faces);
            });

        // Overlays at sample resolution, then the box filter.
        if let Some(sel) = overlay.selected {
            post::outline(target, sel, OUTLINE_WIDTH * n);
        }
        if overlay.show_lights {
            let markers: Vec<post::Marker> = scene
                .lights
                .iter()
                .filter_map(|l| post::Marker::project(l, view_proj, &vp))
                .collect();
            post::light_markers(target, &markers, MARKER_RADIUS * n, n);
        }
        if n > 1 {
            resize_frame(frame, settings.width, settings.height, with_phantoms);
            post::downsample(samples, n, frame);
        }
        frame
    }
}

/// Draws `scene` with `overlay` into a new frame (a one-off [`Rasterizer`]).
pub fn render(scene: &RenderScene, overlay: &Overlay, settings: &RenderSettings) -> Frame {
    let mut r = Rasterizer::new();
    r.render(scene, overlay, settings);
    r.frame
}

/// Parts first, in the scene's order, then phantoms: bands draw in this order, so
/// phantoms blend over every opaque part.
fn build_items<'a>(
    scene: &'a RenderScene,
    overlay: &'a Overlay,
    settings: &RenderSettings,
    view_proj: Mat4,
) -> Vec<Item<'a>> {
    let mut items = Vec::with_capacity(scene.instances.len() + overlay.phantoms.len());
    for inst in &scene.instances {
        let texture = inst.texture.map(|t| &*scene.textures[t]);
        items.push(Item::new(
            &scene.meshes[inst.mesh],
            &inst.transform,
            view_proj,
            inst.material.color,
            texture,
            inst.part,
            None,
            settings.cull_back_faces,
        ));
    }
    for (index, p) in overlay.phantoms.iter().enumerate() {
        let (alpha, lift) = if p.highlighted {
            (HIGHLIGHT_ALPHA, HIGHLIGHT_LIFT)
        } else {
            (PHANTOM_ALPHA, PHANTOM_LIFT)
        };
        // Back faces of a translucent part would blend twice; a phantom is a closed
        // part, so only its front is drawn.
        items.push(Item::new(
            &p.mesh,
            &p.transform,
            view_proj,
            p.color,
            None,
            index as u32,
            Some((alpha, lift)),
            true,
        ));
    }
    let (mut v, mut t) = (0, 0);
    for it in &mut items {
        it.first_vertex = v;
        it.first_tri = t;
        v = it.vertex_end();
        t = it.tri_end();
    }
    items
}

/// Calls `f(item, lo, hi)` for every item overlapping the global range `start..end`,
/// with the overlap as a local range of that item. `span` gives an item's global range
/// (of vertices or of triangles); items are in increasing order of it.
#[inline]
fn for_items<'a>(
    items: &[Item<'a>],
    start: usize,
    end: usize,
    span: fn(&Item<'a>) -> (usize, usize),
    mut f: impl FnMut(&Item<'a>, usize, usize),
) {
    let first = items.partition_point(|it| span(it).1 <= start);
    for item in &items[first..] {
        let (begin, stop) = span(item);
        if begin >= end {
            break;
        }
        let (lo, hi) = (start.max(begin) - begin, end.min(stop) - begin);
        if lo < hi {
            f(item, lo, hi);
        }
    }
}

/// Transforms, lights and projects the vertices `start..start + vs.len()`.
#[inline(never)]
fn vertex_job(
    items: &[Item<'_>],
    lighting: &Lighting,
    vp: &Viewport,
    gouraud: bool,
    start: usize,
    vs: &mut [ScreenVertex],
    cs: &mut [u8],
) {
    for_items(
        items,
        start,
        start + vs.len(),
        Item::vertex_span,
        |item, lo, hi| {
            for i in lo..hi {
                let g = item.first_vertex + i - start;
                let cv = clip_vertex(item, lighting, i, gouraud);
                let code = vp.outcode(cv.pos);
                cs[g] = code;
                vs[g] = if code == 0 {
                    vp.project(cv.pos, &cv.attrs)
                } else {
                    ScreenVertex::default()
                };
            }
        },
    );
}

/// Vertex `i` of `item` in clip space, with its lit colour (Gouraud) and UV.
#[inline]
fn clip_vertex(item: &Item<'_>, lighting: &Lighting, i: usize, gouraud: bool) -> ClipVertex {
    let mesh = item.mesh;
    let p = mesh.positions[i];
    let pos = item.mvp * p.extend(1.0);
    let rgb = if gouraud {
        let world = item.model.transform_point3(p);
        let n = (item.normal * mesh.normals[i]).normalize_or_zero();
        lighting.shade(item, world, n)
    } else {
        Vec3::ZERO
    };
    let uv = if mesh.has_uvs() {
        mesh.uvs[i]
    } else {
        Vec2::ZERO
    };
    ClipVertex {
        pos,
        attrs: [rgb.x, rgb.y, rgb.z, uv.x, uv.y],
    }
}

/// The flat colour of triangle `t` of `item`: lit at its centroid with its geometric
/// normal (outward for a counter-clockwise mesh, also under a mirroring transform).
fn face_color(item: &Item<'_>, lighting: &Lighting, t: usize) -> [f32; 3] {
    let [a, b, c] = item
        .mesh
        .triangle(t)
        .map(|p| item.model.transform_point3(p));
    let mut n = (b - a).cross(c - a).normalize_or_zero();
    if item.mirrored {
        n = -n;
    }
    lighting.shade(item, (a + b + c) / 3.0, n).to_array()
}

/// The rows a drawn triangle covers, or `None` if it is culled or covers no sample.
#[inline]
fn covered_rows(tri: &[ScreenVertex; 3], item: &Item<'_>, vp: &Viewport) -> Option<[i32; 2]> {
    if !is_drawn(area2(tri), item.cull, item.mirrored) {
        return None;
    }
    sample_bounds(tri, vp.width, vp.height).map(|(_, rows)| rows)
}

#[inline]
fn push(bins: &mut ChunkBins, entry: u32, rows: [i32; 2]) {
    for band in rows[0] as usize / BAND_ROWS..=rows[1] as usize / BAND_ROWS {
        bins.bands[band].push(entry);
    }
}

/// Sorts the triangles `start..end` into bands; clips those that need it.
#[inline(never)]
#[allow(clippy::too_many_arguments)] // reason: one stage's inputs, called from one place
fn bin_chunk(
    bins: &mut ChunkBins,
    nbands: usize,
    items: &[Item<'_>],
    start: usize,
    end: usize,
    verts: &[ScreenVertex],
    codes: &[u8],
    vp: &Viewport,
    lighting: &Lighting,
    gouraud: bool,
) {
    bins.bands.resize_with(nbands, Vec::new);
    bins.bands.truncate(nbands);
    for b in &mut bins.bands {
        b.clear();
    }
    bins.clipped.clear();
    for_items(items, start, end, Item::tri_span, |item, lo, hi| {
        let fv = item.first_vertex;
        for t in lo..hi {
            let idx = item.mesh.indices[t];
            let [a, b, c] = idx.map(|i| i as usize + fv);
            let (ca, cb, cc) = (codes[a], codes[b], codes[c]);
            if ca & cb & cc != 0 {
                continue; // wholly outside one plane
            }
            let global = (item.first_tri + t) as u32;
            if ca | cb | cc == 0 {
                let tri = [verts[a], verts[b], verts[c]];
                if let Some(rows) = covered_rows(&tri, item, vp) {
                    push(bins, global, rows);
                }
                continue;
            }
            let corners = idx.map(|i| clip_vertex(item, lighting, i as usize, gouraud));
            let poly = clip_triangle(corners, ca | cb | cc, vp);
            let mut sv = [ScreenVertex::default(); MAX_CORNERS];
            for (s, c) in sv.iter_mut().zip(poly.corners()) {
                *s = vp.project(c.pos, &c.attrs);
            }
            for k in 1..poly.len.saturating_sub(1) {
                let tri = [sv[0], sv[k], sv[k + 1]];
                if let Some(rows) = covered_rows(&tri, item, vp) {
                    let entry = CLIPPED | bins.clipped.len() as u32;
                    bins.clipped.push(Clipped {
                        tri: global,
                        v: tri,
                    });
                    push(bins, entry, rows);
                }
            }
        }
    });
}

/// Draws every triangle binned to band `index`, in submission order.
#[inline(never)]
fn raster_band(
    band: &mut Band<'_>,
    index: usize,
    bins: &[ChunkBins],
    first_items: &[usize],
    items: &[Item<'_>],
    verts: &[ScreenVertex],
    faces: &[[f32; 3]],
) {
    let flat = !faces.is_empty();
    for (chunk, &first) in bins.iter().zip(first_items) {
        let entries = &chunk.bands[index];
        let mut cur = first;
        for &e in entries {
            let clipped = (e & CLIPPED != 0).then(|| &chunk.clipped[(e & !CLIPPED) as usize]);
            let global = clipped.map_or(e, |c| c.tri) as usize;
            while items[cur].tri_end() <= global {
                cur += 1;
            }
            let item = &items[cur];
            let tri = match clipped {
                Some(c) => c.v,
                None => item.mesh.indices[global - item.first_tri]
                    .map(|i| verts[i as usize + item.first_vertex]),
            };
            let paint = Paint {
                flat: if flat { faces[global] } else { [0.0; 3] },
                texture: item.texture,
                id: item.id,
                alpha: item.alpha,
            };
            match (item.texture.is_some(), flat, item.blend) {
                (false, false, false) => draw_triangle::<false, false, false>(band, &tri, &paint),
                (false, true, false) => draw_triangle::<false, true, false>(band, &tri, &paint),
                (true, false, false) => draw_triangle::<true, false, false>(band, &tri, &paint),
                (true, true, false) => draw_triangle::<true, true, false>(band, &tri, &paint),
                (false, false, true) => draw_triangle::<false, false, true>(band, &tri, &paint),
                (false, true, true) => draw_triangle::<false, true, true>(band, &tri, &paint),
                (true, false, true) => draw_triangle::<true, false, true>(band, &tri, &paint),
                (true, true, true) => draw_triangle::<true, true, true>(band, &tri, &paint),
            }
        }
    }
}

fn resize_frame(f: &mut Frame, width: u32, height: u32, with_phantoms: bool) {
    let len = width as usize * height as usize;
    f.width = width;
    f.height = height;
    f.color.resize(len, [0, 0, 0, 255]);
    f.depth.resize(len, 1.0);
    f.ids.resize(len, NO_PART);
    f.phantoms
        .resize(if with_phantoms { len } else { 0 }, NO_PHANTOM);
}

/// Cuts the sample buffers into bands of [`BAND_ROWS`] rows.
fn split_bands<'a>(
    f: &'a mut Frame,
    pdepth: &'a mut [f32],
    width: usize,
    nbands: usize,
) -> Vec<Band<'a>> {
    let height = f.height as usize;
    let mut color = f.color.as_mut_slice();
    let mut depth = f.depth.as_mut_slice();
    let mut ids = f.ids.as_mut_slice();
    let mut pd = pdepth;
    let mut pids = f.phantoms.as_mut_slice();
    let with_phantoms = !pids.is_empty();
    (0..nbands)
        .map(|b| {
            let y0 = b * BAND_ROWS;
            let rows = BAND_ROWS.min(height - y0);
            let len = rows * width;
            let plen = if with_phantoms { len } else { 0 };
            Band {
                width,
                y0,
                rows,
                color: take(&mut color, len),
                depth: take(&mut depth, len),
                ids: take(&mut ids, len),
                pdepth: take(&mut pd, plen),
                pids: take(&mut pids, plen),
            }
        })
        .collect()
}

/// Splits the first `n` elements off `s`.
fn take<'a, T>(s: &mut &'a mut [T], n: usize) -> &'a mut [T] {
    let (head, tail) = std::mem::take(s).split_at_mut(n);
    *s = tail;
    head
}

/// Keeps [`ATTRS`] honest: the clip vertex carries exactly the attributes the screen
/// vertex does.
const _: () = assert!(ATTRS == 5);
