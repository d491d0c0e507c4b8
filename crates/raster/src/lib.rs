//! The konstrukt design view: a parallel, deterministic z-buffer rasterizer.
//!
//! It draws a [`RenderScene`] (parts, lights, ambient light, camera) and an [`Overlay`]
//! (phantoms, the selected part, light markers) into a [`Frame`]: RGBA8 colour, `f32`
//! window depth and a `u32` part-id buffer, so the editor can ask which part is under
//! the cursor and which phantom, through the scene crate's [`Pick`]. What to show is
//! the scene crate's; how to draw it is this crate's, so another renderer can show the
//! same scene and overlay and answer the same questions.
//!
//! # Why it is built this way
//!
//! - **A software pipeline, the classic one.** Model–view–projection, clipping in
//!   homogeneous space against the near and far planes and a guard band (a triangle
//!   reaching behind the eye is cut, never dropped or wrapped around), perspective
//!   divide, viewport, then triangle setup in fixed point with the Direct3D/OpenGL
//!   top-left fill rule, a `LESS` depth test, and perspective-correct interpolation.
//!   The conventions are Mesa's and the benchmark protocol's (docs/BENCHMARKS.md), so
//!   the picture can be compared with Mesa's llvmpipe pixel for pixel.
//! - **Exact coverage.** Vertices snap to 1/256 of a sample and edge functions are
//!   evaluated in `i64`: two triangles sharing an edge cover every sample on it exactly
//!   once, so meshes have no cracks and translucent parts and phantoms no
//!   double-blended seams.
//! - **Sort-middle parallelism with rayon.** Vertices are transformed in parallel jobs,
//!   triangles are binned in parallel chunks into horizontal bands of 32 sample rows,
//!   and each band is rasterized by one worker that owns its rows of every buffer
//!   (`par_chunks_mut`-style splitting, no locks, no `unsafe` in it). Work units are
//!   fixed by the scene and frame size and each band draws in submission order, so
//!   **the output does not depend on the number of threads**: one core or sixteen give
//!   the same bytes. The crate's only `unsafe` code is the calls into the AVX2 fill of
//!   opaque triangles (one per dispatch), made only after the CPU is found to have AVX2
//!   (the SSE2 fill serves the others); it writes the same bytes as the SSE2 fill.
//! - **Lambert lighting**, ambient plus every point light in its colour, either per
//!   vertex and interpolated ([`Shading::Gouraud`], the default) or per face
//!   ([`Shading::Flat`]); a part's texture (bilinear, perspective-correct UVs) multiplies
//!   its colour. Supersampling ([`RenderSettings::ssaa`]: 1, 2×2 or 4×4) draws at the
//!   higher resolution and box-filters, at most [`MAX_SAMPLES_PER_SIDE`] samples on a
//!   side.
//! - **LDraw's look.** A mesh with colours per face draws each triangle in its face's
//!   colour ([`Paint`]: the instance's colour, its edge colour, or a colour of its own),
//!   lit as any other; its vertices carry the light alone and each triangle multiplies
//!   it by its colour, while meshes in one colour keep the one-colour path and its
//!   pictures. Edge lines ([`Mesh::edges`], and [`Mesh::conditional_edges`] where they
//!   are a silhouette from the eye, tested in the mesh's frame with the full inverse of
//!   the instance's transform) are binned into the bands like triangles and drawn after
//!   the opaque parts, unlit, one output pixel wide, depth-tested against faces pushed
//!   back by a slope-scaled polygon offset, as LeoCAD does; hidden edges stay hidden
//!   ([`RenderSettings::edge_lines`] turns them off). Meshes that are consistently
//!   wound ([`Mesh::cull_back_faces`]) skip their back faces, the winding test flipped
//!   for mirrored instances.
//! - **Translucent parts, as LeoCAD draws them.** A part whose material lets light
//!   through (`Material::transparency` above 0: LDraw's colours with an alpha, a
//!   windscreen, a trans-clear plate) and a face whose colour has an alpha below 1 (a
//!   window pane in an opaque part) are drawn after every opaque part and the edge
//!   lines, blended over them with coverage `1 - transparency` (or the colour's alpha),
//!   depth-tested against them but not writing depth. Their order is fixed: back to
//!   front by the distance of each part's origin from the eye, ties in the scene's
//!   order, so the blend is the same on any number of threads. A translucent part is
//!   taken for a closed one and only its front faces are drawn, so its back faces do
//!   not blend twice; translucent faces of an opaque mesh are culled as the mesh says.
//!   Picking answers with a translucent part where it is the nearest translucent
//!   thing over the opaque parts or the background, so a pane can be clicked on (see
//!   [`Frame`]). Scenes without translucent parts draw exactly as before.
//! - **Only what can be seen.** Before a mesh's vertices are transformed it is tested
//!   whole ([`Culling`], all on by default): a mesh whose box is outside the view is
//!   skipped (frustum culling), and so is one whose box lies behind a coarse depth
//!   buffer (per sample and per 8×8-sample tile) drawn from the largest faces of every
//!   opaque mesh (occlusion culling). A mesh that stays is tested again per cluster of
//!   up to 64 consecutive triangles and per run of lines, each with its own box (cut
//!   once per mesh and kept between frames), so the studs inside the brick above and
//!   the tubes inside a brick are not transformed either. Both are conservative to the sample: a skipped mesh would
//!   only have drawn fragments that fail the depth test, so **the picture is the same
//!   bytes with culling on or off** (`tests/culling.rs` checks it on real models).
//!   [`Rasterizer::stats`] says what was skipped. The benchmark protocol's task turns
//!   culling off ([`Culling::NONE`]) and draws every triangle.
//! - **Less detail for small studs, only when asked.** With culling on and
//!   [`RenderSettings::stud_lod`] set (the design view's [`STUD_LOD_PIXELS`] and
//!   [`STUD_CAP_PIXELS`]), a solid stud that the mesh tags ([`Mesh::studs`]) and that
//!   projects below a few pixels is drawn with 8 sides instead of 16, or as its top
//!   disc alone, in its place in the mesh's order; and the tubes and posts under an
//!   opaque brick ([`RenderSettings::skip_inner`]), with the faces inside it, are
//!   not drawn where the eye is on the closed side of their free end, so that the
//!   brick's walls and top hide them. This is the one thing that changes the picture,
//!   by a bound that `tests/lod.rs` checks; it is off by default, so golden images,
//!   books and `Culling::NONE` frames draw every stud and tube in full.
//! - **Overlays last.** Phantoms are blended after every part, opaque and translucent,
//!   depth-tested against the opaque ones but not writing depth, the highlighted one
//!   brighter; the selected part gets an outline
//!   and lights small markers, both drawn at sample resolution before the filter.
//!
//! The references: Juan Pineda, *A Parallel Algorithm for Polygon Rasterization*
//! (SIGGRAPH 1988) for edge functions; Fabian Giesen, *Triangle rasterization in
//! practice* (2013) for the fixed-point setup and fill rule; Sutherland and Hodgman,
//! *Reentrant Polygon Clipping* (1974) for the clipper.
//!
//! # Example
//!
//! ```
//! use std::sync::Arc;
//! use konstrukt_math::{Camera, Color, Transform, glam::Vec3};
//! use konstrukt_mesh::StandardPart;
//! use konstrukt_raster::{Rasterizer, RenderSettings};
//! use konstrukt_scene::{Light, Material, Overlay, Pick, RenderScene};
//!
//! let camera = Camera::look_at(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 60.0, 0.1, 100.0);
//! let mut scene = RenderScene::new(vec![Light::white(Vec3::new(2.0, 3.0, 4.0))], 0.2, camera);
//! let red = Material { color: Color::rgb(1.0, 0.0, 0.0), ..Material::default() };
//! let cube = Arc::new(StandardPart::Cube.generate());
//! scene.push(7, cube, Transform::IDENTITY, red, None);
//!
//! let mut raster = Rasterizer::new(); // keep it: it reuses its buffers every frame
//! let frame = raster.render(&scene, &Overlay::none(), &RenderSettings::new(64, 48));
//! assert_eq!(frame.part_at(32, 24), Some(7)); // picking
//! assert_eq!(frame.part_at(0, 0), None);
//! let [r, g, b, _] = frame.pixel(32, 24);
//! assert!(r > 100 && g == 0 && b == 0);
//! ```
//!
//! [`RenderScene`]: konstrukt_scene::RenderScene
//! [`Overlay`]: konstrukt_scene::Overlay
//! [`Pick`]: konstrukt_scene::Pick
//! [`Paint`]: konstrukt_mesh::Paint
//! [`Mesh::edges`]: konstrukt_mesh::Mesh::edges
//! [`Mesh::conditional_edges`]: konstrukt_mesh::Mesh::conditional_edges
//! [`Mesh::cull_back_faces`]: konstrukt_mesh::Mesh::cull_back_faces
//! [`Mesh::studs`]: konstrukt_mesh::Mesh::studs
#![deny(missing_docs)]

mod clip;
mod clusters;
mod cull;
mod fill;
mod frame;
mod items;
mod lines;
mod lod;
mod overlay;
mod pipeline;
mod post;
mod setup;
mod viewport;

pub use cull::{Culling, RenderStats};
pub use frame::{
    Frame, MAX_SAMPLES_PER_SIDE, NO_PART, NO_PHANTOM, RenderSettings, STUD_CAP_PIXELS,
    STUD_LOD_PIXELS, Shading,
};
pub use pipeline::{Rasterizer, render};

#[cfg(test)]
pub(crate) use konstrukt_testkit::xorshift32;
