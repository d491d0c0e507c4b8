//! The konstrukt render view: a Whitted ray tracer over a two-level BVH.
//!
//! # Why it is built this way
//!
//! - **Two levels.** A construction set is many copies of a few meshes, moved one at a
//!   time. Each distinct mesh gets a bottom-level BVH in its own object space (an
//!   obvhs [`CwBvh`](obvhs::cwbvh::CwBvh): a [PLOC] build converted to the 8-wide
//!   compressed nodes of [Ylitie et al. 2017][cwbvh], by our own conversion, and for
//!   meshes of 32,768 triangles or more from four parts built in parallel, split by
//!   the mesh alone so the BVH is the same on any number of threads); a top-level BVH over the
//!   parts' world-space boxes points at them. Rays are moved into a part's object space
//!   (without renormalising, so `t` still measures world distance), which is also what
//!   lets a standard sphere be intersected as an exact sphere
//!   ([`GeometrySettings::analytic_spheres`]). A [`BvhCache`] keeps the bottom levels
//!   across edits keyed by the mesh's `Arc`, so moving a part or adding another copy of
//!   a loaded mesh rebuilds only the top level, a few microseconds.
//! - **Triangles in BVH order.** After a build the triangles are precomputed for the
//!   Möller–Trumbore test ([`RtTri`], obvhs's `RtTriangle` layout) and stored in leaf
//!   order, so the hot loop reads them sequentially with no index indirection.
//! - **Whitted shading** ([`radiance`]): the Whitted illumination model with a Phong
//!   specular term: ambient, Lambert with shadow rays to every light, Phong specular,
//!   mirror reflection and refraction by Snell's law with total internal reflection, to a maximum depth with a cut-off
//!   on contributions too small to change a byte.
//! - **Tiles.** [`render`] cuts the image into tiles traced in parallel by rayon; each
//!   finished tile is handed to a callback (a progress bar, a window) and a cancel flag
//!   stops the work within a tile. A pixel's value depends only on its own samples,
//!   summed in a fixed order, so the image is byte-identical on any number of threads.
//!   Where no part lets light through, samples are traced eight at a time: the primary
//!   rays walk both levels together, then each light's shadow rays; a ray that meets
//!   two faces at about the same distance (where the first found wins) is traced again
//!   alone, so the picture is the one of one ray at a time, byte for byte.
//! - **The benchmark** ([`protocol_frame`]) traces a frame of the benchmark protocol in
//!   docs/BENCHMARKS.md (task `trace`) on a single bottom-level BVH, the same kernel the scene tracer's inner loop runs.
//!   With AVX2 it traces 4×2-pixel packets of eight rays through the BVH together, primary
//!   rays and then their shadow rays, giving the same bytes as one ray at a time.
//!
//! Numeric code here does not return `Result`: a [`RenderScene`] comes from the scene
//! crate with its inputs already checked, and preconditions (valid transforms, a
//! non-empty image) are asserted at the API boundary.
//!
//! [PLOC]: https://meistdan.github.io/publications/ploc/paper.pdf
//! [cwbvh]: https://research.nvidia.com/sites/default/files/publications/ylitie2017hpg-paper.pdf
//!
//! # Example
//!
//! A progressive, cancellable render of a red cube on a grey floor:
//!
//! ```
//! use konstrukt_math::{Camera, Color, Transform, glam::{Quat, Vec3}};
//! use konstrukt_mesh::StandardPart;
//! use konstrukt_scene::{Light, Material, RenderScene};
//! use konstrukt_trace::{BvhCache, GeometrySettings, RenderOptions, render};
//! use std::sync::{Arc, atomic::{AtomicBool, AtomicUsize, Ordering}};
//!
//! let cube = Arc::new(StandardPart::Cube.generate());
//! let camera = Camera::look_at(Vec3::new(0.0, 2.0, 4.0), Vec3::ZERO, Vec3::Y, 60.0, 0.1, 100.0);
//! let mut scene = RenderScene::new(vec![Light::white(Vec3::new(2.0, 5.0, 3.0))], 0.2, camera);
//! let floor = Transform::new(Vec3::new(0.0, -1.0, 0.0), Quat::IDENTITY, Vec3::new(6.0, 1.0, 6.0));
//! scene.push(0, cube.clone(), floor, Material::default(), None);
//! let red = Material { color: Color::rgb(0.9, 0.1, 0.1), ..Material::default() };
//! scene.push(1, cube, Transform::IDENTITY, red, None);
//!
//! // One cache for the editor's lifetime: later edits rebuild only the top level.
//! let mut cache = BvhCache::new();
//! let accel = cache.build(&scene, &GeometrySettings::default());
//!
//! let options = RenderOptions { tile_size: 16, ..RenderOptions::new(64, 48) };
//! let cancel = AtomicBool::new(false);
//! let done = AtomicUsize::new(0);
//! let image = render(&accel, &options, &cancel, |_tile| {
//!     done.fetch_add(1, Ordering::Relaxed);
//! })
//! .expect("not cancelled");
//! assert_eq!(done.into_inner(), options.tiles().len());
//! let [r, g, _, _] = image.pixel(32, 24); // the cube's front face
//! assert!(r > 2 * g);
//! ```
#![deny(missing_docs)]

mod accel;
mod blas;
mod build;
mod convert;
mod kernel;
mod protocol;
mod render;
mod shade;
mod shadow;
mod triangle;

pub use accel::{
    BuildCounts, BvhCache, Face, GeometrySettings, Hit, SceneAccel, Surface, is_standard_sphere,
};
pub use blas::{BUILD_PARAMS, MeshBvh, MeshSurface};
pub use protocol::{ProtocolView, protocol_frame};
pub use render::{Image, RenderJob, RenderOptions, Tile, TileRect, render};
pub use shade::{ShadeSettings, offset_scale, radiance};
pub use triangle::{EDGE_TOLERANCE, RtTri};

#[doc(no_inline)]
pub use konstrukt_scene::RenderScene;

#[cfg(test)]
pub(crate) use konstrukt_testkit::xorshift32;

/// For tests: [`xorshift32`]'s states as numbers in `0..=1`.
#[cfg(test)]
pub(crate) fn unit_f32(seed: u32) -> impl FnMut() -> f32 {
    let mut bits = xorshift32(seed);
    move || bits() as f32 / u32::MAX as f32
}
