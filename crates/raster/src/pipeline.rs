//! The frame pipeline: vertex stage, binning of triangles and edge lines into bands,
//! band rasterization (opaque parts, then lines, then translucent parts and phantoms),
//! overlays.
//!
//! Every stage is split into work units whose boundaries depend only on the scene and
//! the frame size (never on the number of threads), and every unit writes only its own
//! slice of the output: vertex jobs their vertices, binning chunks their own bins,
//! bands their own rows. Bands draw triangles and lines in submission order, because
//! each band reads the chunks' bins in chunk order and each bin in the order it was
//! filled. The picture is therefore the same bytes on one thread or sixteen.
use crate::clip::{MAX_CORNERS, clip_triangle};
use crate::clusters::ClusterCache;
use crate::cull::{CoarseStore, RenderStats, cull};
use crate::fill::{Band, Paint, draw_triangle};
use crate::frame::{Frame, NO_PART, NO_PHANTOM, RenderSettings, Shading};
use crate::items::{
    Faces, Item, Lighting, build_draws, clip_vertex, face_color, for_items, items_of, number_items,
    vertex_job,
};
use crate::lines::{LINE_CHUNK, LineBins, bin_lines, draw_lines, line_width};
use crate::lod::LodView;
use crate::overlay::{MARKER_RADIUS, OUTLINE_WIDTH};
use crate::post;
use crate::setup::{area2, is_drawn, sample_bounds};
use crate::viewport::{ScreenVertex, Viewport};
use konstrukt_scene::{Overlay, RenderScene};
use rayon::prelude::*;
use std::ops::Range;

/// Rows of samples per band: the unit of parallel rasterization. Small enough that a
/// band's colour, depth and ids stay in a core's L2 cache (480 KiB at 1280 samples
/// wide) and that a frame has a few dozen bands to share out, large enough that most
/// small triangles and lines fall in one band and are set up once (16 rows took some
/// 5 % longer on the brick model of `scripts/brick-model.py`).
const BAND_ROWS: usize = 32;
/// Vertices per job of the vertex stage.
const VERTEX_JOB: usize = 2048;
/// Triangles per binning chunk.
const TRI_CHUNK: usize = 2048;
/// Marks a bin entry that refers to a clipped sub-triangle.
const CLIPPED: u32 = 1 << 31;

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
/// use konstrukt_raster::{Rasterizer, RenderSettings};
/// use konstrukt_scene::{Overlay, Pick, RenderScene};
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
    line_bins: Vec<LineBins>,
    samples: Frame,
    tdepth: Vec<f32>,
    pdepth: Vec<f32>,
    frame: Frame,
    stats: RenderStats,
    clusters: ClusterCache,
    coarse: CoarseStore,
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

    /// What the last frame drew and what culling skipped.
    pub fn stats(&self) -> RenderStats {
        self.stats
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
        let lighting = Lighting::new(scene);
        let culling = settings.culling.frustum || settings.culling.occlusion;
        let shapes = if culling {
            self.clusters.get(&scene.meshes)
        } else {
            Vec::new()
        };
        let draws = build_draws(scene, overlay, settings, view_proj);
        let mut items = items_of(&draws);
        let mut stats = RenderStats {
            meshes: items.len(),
            triangles: items.iter().map(|it| it.mesh.triangle_count()).sum(),
            lines: items.iter().map(|it| it.line_count).sum(),
            ..RenderStats::default()
        };
        if culling {
            let camera = &scene.camera;
            let lod = (settings.stud_lod > 0.0 || settings.stud_cap > 0.0).then(|| LodView {
                eye: camera.position,
                forward: camera.forward(),
                focal: 0.5 * settings.height as f32 / (0.5 * camera.vfov_deg.to_radians()).tan(),
                near: camera.near,
                pixels: settings.stud_lod,
                cap_pixels: settings.stud_cap,
                skip_inner: settings.skip_inner,
            });
            let store = &mut self.coarse;
            cull(
                &mut items,
                &shapes,
                settings,
                &vp,
                camera.position,
                lod.as_ref(),
                &mut stats,
                store,
            );
        }
        number_items(&mut items);
        stats.triangles_drawn = items.last().map_or(0, Item::tri_end);
        stats.lines_drawn = items.last().map_or(0, Item::line_end);
        self.stats = stats;
        let gouraud = settings.shading == Shading::Gouraud;
        let nverts = items.last().map_or(0, Item::vertex_end);
        let ntris = items.last().map_or(0, Item::tri_end);
        let nlines = items.last().map_or(0, Item::line_end);
        // Opaque parts' triangles come first; lines are drawn between them and the
        // blended ones (translucent parts', then phantoms').
        let part_tris = items
            .iter()
            .find(|it| it.alpha.is_some())
            .map_or(ntris, |it| it.first_tri);
        assert!(
            ntris < CLIPPED as usize && nverts <= u32::MAX as usize,
            "too many triangles in one frame"
        );

        let Self {
            verts,
            codes,
            faces,
            bins,
            line_bins,
            samples,
            tdepth,
            pdepth,
            frame,
            stats: _,
            clusters: _,
            coarse,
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
                                fs[item.first_tri + t - start] =
                                    face_color(item, &lighting, item.tri_base + t);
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

        // Edge lines: set up and binned in chunks, as the triangles; a sample behind the
        // coarse buffer is left out (it would fail the depth test).
        let line_w = line_width(settings);
        let behind = coarse.behind();
        let nline_chunks = nlines.div_ceil(LINE_CHUNK);
        line_bins.resize_with(nline_chunks, LineBins::default);
        line_bins[..nline_chunks]
            .par_iter_mut()
            .enumerate()
            .for_each(|(chunk, b)| {
                let start = chunk * LINE_CHUNK;
                let end = (start + LINE_CHUNK).min(nlines);
                bin_lines(
                    b, nbands, BAND_ROWS, &items, start, end, &vp, line_w, behind,
                );
            });
        let line_bins = &line_bins[..nline_chunks];

        // Rasterization, band by band.
        let target = if n == 1 { &mut *frame } else { &mut *samples };
        let with_phantoms = !overlay.phantoms.is_empty();
        // The part ids are kept unless the settings leave them out and nothing needs
        // them: a selection's outline and the box filter read them.
        let with_ids = settings.part_ids || n > 1 || overlay.selected.is_some();
        resize_frame(target, sw, sh, with_phantoms, with_ids);
        pdepth.resize(if with_phantoms { target.color.len() } else { 0 }, 1.0);
        let with_translucent = items.iter().any(|it| it.alpha.is_some() && !it.phantom);
        tdepth.resize(
            if with_translucent {
                target.color.len()
            } else {
                0
            },
            1.0,
        );
        let background = settings.background.to_rgba8();
        let bands = split_bands(target, tdepth, pdepth, sw as usize, nbands);
        let bins = &bins[..nchunks];
        let first_items: Vec<usize> = (0..nchunks)
            .map(|c| items.partition_point(|it| it.tri_end() <= c * TRI_CHUNK))
            .collect();
        bands
            .into_par_iter()
            .enumerate()
            .for_each(|(index, mut band)| {
                band.clear(background);
                let draw = |band: &mut Band<'_>| {
                    let tris = |range| BandTriangles {
                        bins,
                        first_items: &first_items,
                        items: &items,
                        verts,
                        faces,
                        range,
                    };
                    raster_band(band, index, &tris(0..part_tris));
                    for chunk in line_bins {
                        draw_lines(band, chunk, index, line_w);
                    }
                    if part_tris < ntris {
                        raster_band(band, index, &tris(part_tris..ntris));
                    }
                };
                if with_ids || line_bins.is_empty() {
                    // Without part ids and lines the fill writes no ids (or to its own
                    // scratch).
                    draw(&mut band);
                } else {
                    // Without part ids the lines' ids go to the worker's scratch.
                    band.with_scratch_ids(draw);
                }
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
            resize_frame(frame, settings.width, settings.height, with_phantoms, true);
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
        let faces = item.faces;
        for k in lo..hi {
            let t = item.tri_base + k;
            if faces != Faces::All && !faces.draws(item.mesh, t) {
                continue; // drawn by the mesh's other item
            }
            let idx = item.mesh.indices[t];
            let [a, b, c] = idx.map(|i| item.frame_vertex(i));
            let (ca, cb, cc) = (codes[a], codes[b], codes[c]);
            if ca & cb & cc != 0 {
                continue; // wholly outside one plane
            }
            let global = (item.first_tri + k) as u32;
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

/// The binned triangles of a frame, and which of them a pass draws.
struct BandTriangles<'a, 'i> {
    bins: &'a [ChunkBins],
    /// Per chunk, the first item it draws.
    first_items: &'a [usize],
    items: &'a [Item<'i>],
    verts: &'a [ScreenVertex],
    faces: &'a [[f32; 3]],
    /// The frame's triangles this pass draws.
    range: Range<usize>,
}

/// Draws the triangles of `tris.range` binned to band `index`, in submission order.
#[inline(never)]
fn raster_band<'i>(band: &mut Band<'_>, index: usize, tris: &BandTriangles<'_, 'i>) {
    let BandTriangles {
        bins,
        first_items,
        items,
        verts,
        faces,
        ref range,
    } = *tris;
    let flat = !faces.is_empty();
    // What stays the same over an item's triangles; the face colour is set per triangle.
    let paint_of = |item: &Item<'i>| Paint {
        flat: flat.then_some([0.0; 3]),
        texture: item.texture,
        alpha: item.alpha,
        phantom: item.phantom,
        id: item.id,
        tint: None,
        depth_offset: item.depth_offset,
    };
    for (chunk, &first) in bins.iter().zip(first_items).skip(range.start / TRI_CHUNK) {
        let entries = &chunk.bands[index];
        let number = |e: u32| {
            if e & CLIPPED != 0 {
                chunk.clipped[(e & !CLIPPED) as usize].tri as usize
            } else {
                e as usize
            }
        };
        // Bins hold increasing triangle numbers, and chunks follow in order.
        let from = match range.start {
            0 => 0,
            start => entries.partition_point(|&e| number(e) < start),
        };
        let mut cur = first;
        let mut item = &items[cur];
        let mut paint = paint_of(item);
        for &e in &entries[from..] {
            let clipped = (e & CLIPPED != 0).then(|| &chunk.clipped[(e & !CLIPPED) as usize]);
            let global = clipped.map_or(e, |c| c.tri) as usize;
            if global >= range.end {
                return;
            }
            if item.tri_end() <= global {
                while items[cur].tri_end() <= global {
                    cur += 1;
                }
                item = &items[cur];
                paint = paint_of(item);
            }
            if flat {
                paint.flat = Some(faces[global]);
            } else if item.tinted {
                paint.tint = Some(item.face_rgb(item.mesh_tri(global)).to_array());
            }
            if item.glazed && item.alpha.is_some() {
                paint.alpha = Some(item.face_alpha(item.mesh_tri(global)));
            }
            // Each corner read into place once: a triangle merged from the clipped list
            // or the vertices was copied again, and its loads waited on the stores.
            match clipped {
                Some(c) => draw_triangle(band, &c.v, &paint),
                None => {
                    let [a, b, c] = item.mesh.indices[item.mesh_tri(global)];
                    let corner = |i: u32| verts[item.frame_vertex(i)];
                    draw_triangle(band, &[corner(a), corner(b), corner(c)], &paint);
                }
            }
        }
    }
}

fn resize_frame(f: &mut Frame, width: u32, height: u32, with_phantoms: bool, with_ids: bool) {
    let len = width as usize * height as usize;
    f.width = width;
    f.height = height;
    f.color.resize(len, [0, 0, 0, 255]);
    f.depth.resize(len, 1.0);
    f.ids.resize(if with_ids { len } else { 0 }, NO_PART);
    f.phantoms
        .resize(if with_phantoms { len } else { 0 }, NO_PHANTOM);
}

/// Cuts the sample buffers into bands of [`BAND_ROWS`] rows (the part ids too, unless
/// the frame has none).
fn split_bands<'a>(
    f: &'a mut Frame,
    tdepth: &'a mut [f32],
    pdepth: &'a mut [f32],
    width: usize,
    nbands: usize,
) -> Vec<Band<'a>> {
    let height = f.height as usize;
    let mut color = f.color.as_mut_slice();
    let mut depth = f.depth.as_mut_slice();
    let mut ids = f.ids.as_mut_slice();
    let with_ids = !ids.is_empty();
    let mut td = tdepth;
    let with_translucent = !td.is_empty();
    let mut pd = pdepth;
    let mut pids = f.phantoms.as_mut_slice();
    let with_phantoms = !pids.is_empty();
    (0..nbands)
        .map(|b| {
            let y0 = b * BAND_ROWS;
            let rows = BAND_ROWS.min(height - y0);
            let len = rows * width;
            let tlen = if with_translucent { len } else { 0 };
            let plen = if with_phantoms { len } else { 0 };
            Band {
                width,
                y0,
                rows,
                color: take(&mut color, len),
                depth: take(&mut depth, len),
                ids: take(&mut ids, if with_ids { len } else { 0 }),
                tdepth: take(&mut td, tlen),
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
