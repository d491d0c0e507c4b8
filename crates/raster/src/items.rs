//! The meshes one frame draws (the opaque parts, then the translucent ones, then every
//! phantom), their lighting, and the vertex stage: transform, Lambert lighting per
//! vertex or per face, projection.
//!
//! A part is translucent when its material lets light through
//! (`Material::transparency` > 0): it is drawn after every opaque part, blended with
//! coverage `1 - transparency` (times the alpha of a face's own colour). A mesh with
//! some faces of a translucent colour ([`MeshPaint::Fixed`] with alpha below 1, a
//! window pane) on an opaque part is drawn as two items, each transforming the
//! vertices: its opaque faces among the opaque parts, its translucent faces among the
//! translucent parts, blended with their colour's alpha. Translucent items are drawn
//! back to front by the distance of their origin from the camera, ties in the scene's
//! order: a fixed order, so the blend does not depend on the thread count.
//!
//! A mesh with colours per face (LDraw's printed and multi-coloured parts) is *tinted*:
//! its vertices carry the light alone, not yet multiplied by a colour, and each
//! triangle multiplies the interpolated light by its face's colour per sample (Gouraud)
//! or is lit in its face's colour (flat). Meshes in one colour keep multiplying at the
//! vertices, so their pictures do not change.

use crate::clip::ClipVertex;
use crate::frame::RenderSettings;
use crate::overlay::{HIGHLIGHT_ALPHA, HIGHLIGHT_LIFT, PHANTOM_ALPHA, PHANTOM_LIFT};
use crate::viewport::{ATTRS, ScreenVertex, Viewport};
use konstrukt_math::glam::{Mat3A, Mat4, Vec2, Vec3, Vec3A, Vec4};
use konstrukt_math::{Color, Transform};
use konstrukt_mesh::{Mesh, Paint as MeshPaint, Texture};
use konstrukt_scene::{Instance, Overlay, RenderScene};

/// A part or a phantom to draw this frame: its transform, colours and how it is
/// blended, shared by every [`Item`] culling cuts it into (an item derefs to it).
pub(crate) struct Draw<'a> {
    /// The instance's mesh, which its whole item draws.
    source: &'a Mesh,
    /// Which of the mesh's triangles its whole item draws.
    all_faces: Faces,
    /// How many lines its whole item draws (see [`Item::line_count`]).
    all_lines: usize,
    /// The instance's transform.
    pub model: Mat4,
    mvp: Mat4,
    /// The normal matrix, in SIMD lanes (`Mat3A`: the same operations per lane as
    /// `Mat3`, so the same bits).
    normal: Mat3A,
    /// The transform has a negative determinant (turns the winding around).
    pub mirrored: bool,
    /// The material's colour ([`MeshPaint::Inherit`]).
    color: Vec3,
    /// The instance's edge colour ([`MeshPaint::InheritEdge`]).
    edge_color: Vec3,
    /// How far the lit colour is pushed towards white.
    lift: f32,
    /// The mesh has colours per face: vertices carry light only, each triangle its
    /// colour (see the module docs).
    pub tinted: bool,
    /// The camera's position in the mesh's frame (for conditional lines).
    pub eye: Vec3,
    pub texture: Option<&'a Texture>,
    /// Part id, or phantom index for blended items.
    pub id: u32,
    /// Its mesh's index in the scene's meshes; `None` for a phantom.
    pub slot: Option<usize>,
    /// A translucent part's or a phantom's coverage (it is blended); `None` for an
    /// opaque part.
    pub alpha: Option<f32>,
    /// A phantom (its nearest samples go to the phantom buffer), not a part.
    pub phantom: bool,
    /// Some of the mesh's faces have a translucent colour: a blended item takes each
    /// triangle's coverage from [`Item::face_alpha`].
    pub glazed: bool,
    /// Whether back faces are skipped.
    pub cull: bool,
    /// Polygon offset of its faces, in samples of depth slope (`Paint::depth_offset`
    /// of the fill loop): non-zero only when it draws lines.
    pub depth_offset: f32,
}

/// One mesh to draw this frame, or a run of its clusters: of a part or a phantom (its
/// [`Draw`], which it derefs to).
///
/// An item draws the mesh's triangles `tri_base..tri_base + tri_count` and transforms
/// its vertices `vert_base..vert_base + vert_count`, which those triangles use (the
/// whole mesh unless culling split it into runs of clusters, see `cull`). Items are
/// small, so that culling's pieces and each stage's walk over them move little memory.
#[derive(Clone)]
pub(crate) struct Item<'a> {
    draw: &'a Draw<'a>,
    pub mesh: &'a Mesh,
    /// Which of the mesh's triangles it draws.
    pub faces: Faces,
    /// Its first vertex among all the frame's vertices.
    pub first_vertex: usize,
    /// Its first triangle among all the frame's triangles.
    pub first_tri: usize,
    /// The mesh's first triangle it draws.
    pub tri_base: usize,
    /// How many of the mesh's triangles it draws, from `tri_base`.
    pub tri_count: usize,
    /// The mesh's first vertex it transforms.
    pub vert_base: usize,
    /// How many of the mesh's vertices it transforms, from `vert_base`.
    pub vert_count: usize,
    /// How many lines it draws: its edges, then its conditional edges (0 when lines
    /// are off, and for phantoms).
    pub line_count: usize,
    /// The mesh's first line it draws (edges, then conditional edges, counted on).
    pub line_base: usize,
    /// Its first line among all the frame's lines.
    pub first_line: usize,
}

impl<'a> std::ops::Deref for Item<'a> {
    type Target = Draw<'a>;

    #[inline]
    fn deref(&self) -> &Draw<'a> {
        self.draw
    }
}

impl<'a> Draw<'a> {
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
        Self {
            source: mesh,
            all_faces: Faces::All,
            all_lines: 0,
            model,
            mvp: view_proj * model,
            normal: Mat3A::from(transform.normal_matrix()),
            mirrored: model.determinant() < 0.0,
            color: color.0,
            edge_color: color.0,
            lift: blend.map_or(0.0, |(_, lift)| lift),
            tinted: false,
            eye: Vec3::ZERO,
            texture,
            id,
            slot: None,
            alpha: blend.map(|(alpha, _)| alpha),
            phantom: false,
            glazed: false,
            cull,
            depth_offset: 0.0,
        }
    }
}

impl<'a> Item<'a> {
    /// All of what `draw` draws: its mesh's triangles and vertices, and its lines.
    pub fn whole(draw: &'a Draw<'a>) -> Self {
        Self {
            draw,
            mesh: draw.source,
            faces: draw.all_faces,
            first_vertex: 0,
            first_tri: 0,
            tri_base: 0,
            tri_count: draw.source.triangle_count(),
            vert_base: 0,
            vert_count: draw.source.vertex_count(),
            line_count: draw.all_lines,
            line_base: 0,
            first_line: 0,
        }
    }

    /// A point of the mesh in clip space.
    #[inline]
    pub fn to_clip(&self, p: Vec3) -> Vec4 {
        self.mvp * p.extend(1.0)
    }

    /// The corners of `b` (a box in the mesh's frame) in clip space, in the order of
    /// `Aabb::corners`: one corner transformed, the others reached from it by the
    /// box's edges. Each may differ from [`Item::to_clip`] of the corner by the
    /// rounding of those few additions, a few units in the last place.
    #[inline]
    pub fn clip_corners(&self, b: &konstrukt_math::Aabb) -> [Vec4; 8] {
        let c0 = self.to_clip(b.min);
        let d = b.max - b.min;
        let (dx, dy, dz) = (
            self.mvp.x_axis * d.x,
            self.mvp.y_axis * d.y,
            self.mvp.z_axis * d.z,
        );
        let (c1, c2, c4) = (c0 + dx, c0 + dy, c0 + dz);
        let (c3, c5, c6) = (c1 + dy, c1 + dz, c2 + dz);
        [c0, c1, c2, c3, c4, c5, c6, c3 + dz]
    }

    /// The colour `paint` stands for on this item (unlit).
    #[inline]
    pub fn paint_rgb(&self, paint: MeshPaint) -> Vec3 {
        match paint {
            MeshPaint::Inherit => self.color,
            MeshPaint::InheritEdge => self.edge_color,
            // A translucent colour's alpha is its face's coverage (see `face_alpha`).
            MeshPaint::Fixed(c) => c.rgb.0,
        }
    }

    /// The colour of triangle `t` (local index), unlit.
    #[inline]
    pub fn face_rgb(&self, t: usize) -> Vec3 {
        self.paint_rgb(self.mesh.face_paint(t))
    }

    /// The coverage of triangle `t` (local index) of a blended item: the item's, times
    /// its face colour's alpha.
    #[inline]
    pub fn face_alpha(&self, t: usize) -> f32 {
        let alpha = self.alpha.unwrap_or(1.0);
        match self.mesh.face_paint(t) {
            MeshPaint::Fixed(c) => alpha * c.alpha.clamp(0.0, 1.0),
            _ => alpha,
        }
    }

    /// One past its last line among all the frame's lines.
    pub fn line_end(&self) -> usize {
        self.first_line + self.line_count
    }

    /// Its range of the frame's lines.
    pub fn line_span(&self) -> (usize, usize) {
        (self.first_line, self.line_end())
    }

    /// One past its last triangle among all the frame's triangles.
    pub fn tri_end(&self) -> usize {
        self.first_tri + self.tri_count
    }

    /// One past its last vertex among all the frame's vertices.
    pub fn vertex_end(&self) -> usize {
        self.first_vertex + self.vert_count
    }

    /// The mesh's index of the triangle numbered `global` in the frame.
    #[inline]
    pub fn mesh_tri(&self, global: usize) -> usize {
        debug_assert!((self.first_tri..self.tri_end()).contains(&global));
        global - self.first_tri + self.tri_base
    }

    /// The frame's number of the mesh's vertex `i` (one this item transforms).
    #[inline]
    pub fn frame_vertex(&self, i: u32) -> usize {
        debug_assert!((self.vert_base..self.vert_base + self.vert_count).contains(&(i as usize)));
        i as usize - self.vert_base + self.first_vertex
    }

    /// Its range of the frame's vertices.
    pub fn vertex_span(&self) -> (usize, usize) {
        (self.first_vertex, self.vertex_end())
    }

    /// Its range of the frame's triangles.
    pub fn tri_span(&self) -> (usize, usize) {
        (self.first_tri, self.tri_end())
    }
}

/// Which triangles of its mesh an item draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Faces {
    /// Every triangle.
    All,
    /// Only those whose colour is opaque (the first item of a mesh with translucent
    /// faces).
    Opaque,
    /// Only those whose colour is translucent (its second item).
    Translucent,
}

impl Faces {
    /// Whether triangle `t` of `mesh` is drawn.
    #[inline]
    pub fn draws(self, mesh: &Mesh, t: usize) -> bool {
        match self {
            Faces::All => true,
            Faces::Opaque => !is_translucent(mesh.face_paint(t)),
            Faces::Translucent => is_translucent(mesh.face_paint(t)),
        }
    }
}

/// Whether a face colour lets light through.
#[inline]
fn is_translucent(paint: MeshPaint) -> bool {
    matches!(paint, MeshPaint::Fixed(c) if c.alpha < 1.0)
}

/// Ambient light and point lights as (position, radiance).
///
/// In `Vec3A` lanes: glam's `Vec3A` does each of `Vec3`'s operations lane by lane in
/// the same order (the dot product's sums, `max` and `min` taking the second operand
/// when the first is not greater or less, the reciprocal of the square root), so the
/// light has the same bits as with `Vec3`, in fewer instructions.
pub(crate) struct Lighting {
    ambient: f32,
    lights: Vec<(Vec3A, Vec3A)>,
}

impl Lighting {
    /// The scene's ambient level and point lights.
    pub fn new(scene: &RenderScene) -> Self {
        Self {
            ambient: scene.ambient,
            lights: scene
                .lights
                .iter()
                .map(|l| (Vec3A::from(l.position), Vec3A::from(l.radiance().0)))
                .collect(),
        }
    }

    /// Lambert: ambient plus every light's colour times `max(0, N·L)` ([`positive`]).
    #[inline]
    fn at(&self, p: Vec3A, n: Vec3A) -> Vec3A {
        let mut c = Vec3A::splat(self.ambient);
        for &(pos, radiance) in &self.lights {
            let l = (pos - p).normalize_or_zero();
            c += radiance * positive(n.dot(l));
        }
        c
    }

    /// [`Lighting::at`] of four points and normals, one per lane (`p[axis]`,
    /// `n[axis]`): per channel of the colour, the same operations as `at` in the same
    /// order, so the same bits.
    #[inline(always)]
    fn at4(&self, p: &[Vec4; 3], n: &[Vec4; 3]) -> [Vec4; 3] {
        let mut c = [Vec4::splat(self.ambient); 3];
        for &(pos, radiance) in &self.lights {
            let to = |a: usize| Vec4::splat(pos[a]) - p[a];
            let l = normalize_or_zero4([to(0), to(1), to(2)]);
            let d = (n[0] * l[0] + n[1] * l[1]) + n[2] * l[2];
            let m = Vec4::select(d.cmpgt(Vec4::ZERO), d, Vec4::ZERO);
            for (a, c) in c.iter_mut().enumerate() {
                *c += Vec4::splat(radiance[a]) * m;
            }
        }
        c
    }

    /// The clamped colour of a surface point of `item` in `color`.
    #[inline]
    fn shade(&self, item: &Item<'_>, color: Vec3, p: Vec3A, n: Vec3A) -> Vec3A {
        let c = self.at(p, n) * Vec3A::from(color);
        (c + (Vec3A::ONE - c) * item.lift).clamp(Vec3A::ZERO, Vec3A::ONE)
    }
}

/// `d` where it is greater than zero, else zero (NaN and −0 too): what a lane
/// comparison and select give, so that [`Lighting::at4`] has `at`'s bits.
#[inline(always)]
fn positive(d: f32) -> f32 {
    if d > 0.0 { d } else { 0.0 }
}

/// glam's `Vec3A::normalize_or_zero` of four vectors, one per lane (`v[axis]`): the
/// squared length summed x, y, then z, the reciprocal of its square root, and zero
/// where that is not finite and positive.
#[inline(always)]
fn normalize_or_zero4(v: [Vec4; 3]) -> [Vec4; 3] {
    let rcp = Vec4::ONE / ((v[0] * v[0] + v[1] * v[1]) + v[2] * v[2]).sqrt();
    let ok = rcp.is_finite_mask() & rcp.cmpgt(Vec4::ZERO);
    v.map(|c| Vec4::select(ok, c * rcp, Vec4::ZERO))
}

/// Rows `0..N` of `m` applied to the four points `(x, y, z, 1)` given by lanes, as
/// glam's `Mat4 * Vec4` sums them (x, y, z, then w): the last column times 1 is the
/// column itself.
#[inline(always)]
fn rows4<const N: usize>(m: &Mat4, x: Vec4, y: Vec4, z: Vec4) -> [Vec4; N] {
    let row = |r: usize| {
        let (a, b, c, d) = (m.x_axis[r], m.y_axis[r], m.z_axis[r], m.w_axis[r]);
        ((Vec4::splat(a) * x + Vec4::splat(b) * y) + Vec4::splat(c) * z) + Vec4::splat(d)
    };
    let mut out = [Vec4::ZERO; N];
    for (r, o) in out.iter_mut().enumerate() {
        *o = row(r);
    }
    out
}

/// Opaque parts first, in the scene's order, then translucent parts back to front,
/// then phantoms: bands draw in this order, so translucent parts and phantoms blend
/// over every opaque part. Their items: [`items_of`].
pub(crate) fn build_draws<'a>(
    scene: &'a RenderScene,
    overlay: &'a Overlay,
    settings: &RenderSettings,
    view_proj: Mat4,
) -> Vec<Draw<'a>> {
    let mut draws = Vec::with_capacity(scene.instances.len() + overlay.phantoms.len());
    // Per distinct mesh, once a frame: whether it is tinted, whether some faces are
    // translucent.
    let tinted: Vec<bool> = scene.meshes.iter().map(|m| m.has_face_colors()).collect();
    let glazed: Vec<bool> = scene
        .meshes
        .iter()
        .map(|m| m.face_colors.iter().any(|p| is_translucent(*p)))
        .collect();
    let part = |inst: &'a Instance, blend: Option<(f32, f32)>, faces: Faces, lines: bool| {
        let texture = inst.texture.map(|t| &*scene.textures[t]);
        let mesh = &*scene.meshes[inst.mesh];
        let mut draw = Draw::new(
            mesh,
            &inst.transform,
            view_proj,
            inst.material.color,
            texture,
            inst.part,
            blend,
            settings.cull_back_faces || (settings.culling.back_faces && mesh.cull_back_faces),
        );
        draw.all_faces = faces;
        draw.slot = Some(inst.mesh);
        draw.glazed = glazed[inst.mesh];
        draw.edge_color = inst.edge_color.0;
        draw.tinted = tinted[inst.mesh];
        if lines && settings.edge_lines {
            draw.all_lines = mesh.edges.len() + mesh.conditional_edges.len();
            if draw.all_lines > 0 {
                draw.depth_offset = settings.face_depth_offset();
            }
            if !mesh.conditional_edges.is_empty() {
                // A full affine inverse: right for mirrored and non-uniform transforms.
                draw.eye = draw.model.inverse().transform_point3(scene.camera.position);
            }
        }
        draw
    };
    // Translucent instances, and those with translucent faces, are drawn (again)
    // after the opaque ones.
    let mut later: Vec<(f32, usize)> = Vec::new();
    for (k, inst) in scene.instances.iter().enumerate() {
        let translucent = inst.material.transparency > 0.0;
        if translucent || glazed[inst.mesh] {
            let origin = inst.transform.matrix().w_axis.truncate();
            later.push((origin.distance_squared(scene.camera.position), k));
        }
        if !translucent {
            let faces = if glazed[inst.mesh] {
                Faces::Opaque
            } else {
                Faces::All
            };
            draws.push(part(inst, None, faces, true));
        }
    }
    // Far to near; a stable sort keeps the scene's order between equals.
    later.sort_by(|a, b| b.0.total_cmp(&a.0));
    for &(_, k) in &later {
        let inst = &scene.instances[k];
        let draw = if inst.material.transparency > 0.0 {
            let alpha = 1.0 - inst.material.transparency.min(1.0);
            let mut draw = part(inst, Some((alpha, 0.0)), Faces::All, true);
            // Back faces of a translucent part would blend twice; as a phantom, it is
            // taken for a closed part and only its front is drawn.
            draw.cull = true;
            draw
        } else {
            // Its opaque faces and lines were drawn with the opaque parts; its panes are
            // culled as the rest of the mesh (a pane is often one-sided geometry).
            part(inst, Some((1.0, 0.0)), Faces::Translucent, false)
        };
        draws.push(draw);
    }
    for (index, p) in overlay.phantoms.iter().enumerate() {
        let (alpha, lift) = if p.highlighted {
            (HIGHLIGHT_ALPHA, HIGHLIGHT_LIFT)
        } else {
            (PHANTOM_ALPHA, PHANTOM_LIFT)
        };
        // Back faces of a translucent part would blend twice; a phantom is a closed
        // part, so only its front is drawn.
        let mut draw = Draw::new(
            &p.mesh,
            &p.transform,
            view_proj,
            p.color,
            None,
            index as u32,
            Some((alpha, lift)),
            true,
        );
        draw.phantom = true;
        draws.push(draw);
    }
    draws
}

/// The whole items of `draws`, in their order, not numbered yet ([`number_items`]).
pub(crate) fn items_of<'a>(draws: &'a [Draw<'a>]) -> Vec<Item<'a>> {
    draws.iter().map(Item::whole).collect()
}

/// Numbers the items' vertices, triangles and lines one after the other, in order.
pub(crate) fn number_items(items: &mut [Item<'_>]) {
    let (mut v, mut t, mut l) = (0, 0, 0);
    for it in items {
        it.first_vertex = v;
        it.first_tri = t;
        it.first_line = l;
        v = it.vertex_end();
        t = it.tri_end();
        l = it.line_end();
    }
}

/// Calls `f(item, lo, hi)` for every item overlapping the global range `start..end`,
/// with the overlap as a local range of that item. `span` gives an item's global range
/// (of vertices or of triangles); items are in increasing order of it.
#[inline]
pub(crate) fn for_items<'a>(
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
pub(crate) fn vertex_job(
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
            let mut put = |i: usize, cv: ClipVertex| {
                let g = item.first_vertex + i - start;
                let code = vp.outcode(cv.pos);
                cs[g] = code;
                vs[g] = if code == 0 {
                    vp.project(cv.pos, &cv.attrs)
                } else {
                    ScreenVertex::default()
                };
            };
            let mut i = lo;
            while i + 4 <= hi {
                clip_vertices4(item, lighting, item.vert_base + i, gouraud, |k, cv| {
                    put(i + k, cv)
                });
                i += 4;
            }
            for i in i..hi {
                put(i, clip_vertex(item, lighting, item.vert_base + i, gouraud));
            }
        },
    );
}

/// Calls `put(k, clip_vertex(item, lighting, i + k, gouraud))` for `k` in `0..4`,
/// computing the four vertices one per lane: the same operations in the same order,
/// so the same bits (glam's `Mat4 * Vec4` and `transform_point3a` sum x, y, z, then
/// w; `Mat3A * Vec3A` x, y, then z; see [`Lighting::at4`] and [`normalize_or_zero4`]).
#[inline(always)]
fn clip_vertices4(
    item: &Item<'_>,
    lighting: &Lighting,
    i: usize,
    gouraud: bool,
    mut put: impl FnMut(usize, ClipVertex),
) {
    let mesh = item.mesh;
    let lanes = |v: &[Vec3]| {
        let v = &v[i..i + 4];
        let axis = |a: usize| Vec4::new(v[0][a], v[1][a], v[2][a], v[3][a]);
        [axis(0), axis(1), axis(2)]
    };
    let [px, py, pz] = lanes(&mesh.positions);
    let pos: [Vec4; 4] = rows4(&item.mvp, px, py, pz);
    let rgb = if gouraud {
        let world: [Vec4; 3] = rows4(&item.model, px, py, pz);
        let [nx, ny, nz] = lanes(&mesh.normals);
        let m = &item.normal;
        let row = |r: usize| {
            let (a, b, c) = (m.x_axis[r], m.y_axis[r], m.z_axis[r]);
            (Vec4::splat(a) * nx + Vec4::splat(b) * ny) + Vec4::splat(c) * nz
        };
        let n = normalize_or_zero4([row(0), row(1), row(2)]);
        let light = lighting.at4(&world, &n);
        if item.tinted {
            light
        } else {
            // `Lighting::shade`, channel by channel.
            let lift = Vec4::splat(item.lift);
            let shade = |ch: usize| {
                let c = light[ch] * Vec4::splat(item.color[ch]);
                (c + (Vec4::ONE - c) * lift).max(Vec4::ZERO).min(Vec4::ONE)
            };
            [shade(0), shade(1), shade(2)]
        }
    } else {
        [Vec4::ZERO; 3]
    };
    // One vertex a column, transposed in registers (through memory, the lanes' loads
    // waited on the stores of whole vectors they straddle).
    let [p0, p1, p2, p3] = pos;
    let at = Mat4::from_cols(p0, p1, p2, p3).transpose();
    let [r, g, b] = rgb;
    let lit = Mat4::from_cols(r, g, b, Vec4::ZERO).transpose();
    for k in 0..4 {
        let uv = if mesh.has_uvs() {
            mesh.uvs[i + k]
        } else {
            Vec2::ZERO
        };
        let c = lit.col(k);
        put(
            k,
            ClipVertex {
                pos: at.col(k),
                attrs: [c.x, c.y, c.z, uv.x, uv.y],
            },
        );
    }
}

/// Vertex `i` of `item` in clip space, with its lit colour (Gouraud; the light alone,
/// unclamped, for a tinted item) and UV.
#[inline(always)]
pub(crate) fn clip_vertex(
    item: &Item<'_>,
    lighting: &Lighting,
    i: usize,
    gouraud: bool,
) -> ClipVertex {
    let mesh = item.mesh;
    let p = mesh.positions[i];
    let pos = item.mvp * p.extend(1.0);
    let rgb = if gouraud {
        let world = item.model.transform_point3a(Vec3A::from(p));
        let n = (item.normal * Vec3A::from(mesh.normals[i])).normalize_or_zero();
        if item.tinted {
            lighting.at(world, n)
        } else {
            lighting.shade(item, item.color, world, n)
        }
    } else {
        Vec3A::ZERO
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

/// The flat colour of triangle `t` of `item`: its face's colour (the item's for an
/// untinted one), lit at its centroid with its geometric normal (outward for a
/// counter-clockwise mesh, also under a mirroring transform).
pub(crate) fn face_color(item: &Item<'_>, lighting: &Lighting, t: usize) -> [f32; 3] {
    let [a, b, c] = item
        .mesh
        .triangle(t)
        .map(|p| item.model.transform_point3(p));
    let mut n = (b - a).cross(c - a).normalize_or_zero();
    if item.mirrored {
        n = -n;
    }
    let color = if item.tinted {
        item.face_rgb(t)
    } else {
        item.color
    };
    let centroid = Vec3A::from((a + b + c) / 3.0);
    (lighting.shade(item, color, centroid, Vec3A::from(n))).to_array()
}

/// Keeps [`ATTRS`] honest: the clip vertex carries exactly the attributes the screen
/// vertex does.
const _: () = assert!(ATTRS == 5);

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_math::glam::Mat3;

    /// The oracle for [`clip_vertices4`]: four vertices in lanes are, bit for bit,
    /// [`clip_vertex`] of each (position, colour and UV), for random transforms,
    /// lights, colours and lifts, tinted or not, with and without UVs, Gouraud or
    /// flat, with zero-length, huge, infinite and NaN normals and points among them.
    #[test]
    fn four_vertices_in_lanes_are_four_vertices_one_by_one() {
        let mut bits = crate::xorshift32(0x1f83_d9ab);
        let mut next = || {
            let seed = bits();
            (seed % 2_000_000) as f32 / 1_000_000.0 - 1.0
        };
        let mut compared = 0;
        for round in 0..400 {
            let count = 4 + round % 7;
            let mut v3 = |scale: f32, k: usize| match (round + k) % 23 {
                0 => Vec3::ZERO,
                1 => Vec3::splat(f32::NAN),
                2 => Vec3::splat(3.0e38),
                3 => Vec3::new(f32::INFINITY, 1.0, 0.0),
                _ => Vec3::new(next(), next(), next()) * scale,
            };
            let mesh = Mesh {
                positions: (0..count).map(|k| v3(50.0, k)).collect(),
                normals: (0..count).map(|k| v3(1.0, k + 5)).collect(),
                uvs: if round % 3 == 0 {
                    Vec::new()
                } else {
                    (0..count).map(|_| Vec2::new(next(), next())).collect()
                },
                ..Mesh::default()
            };
            let transform = Transform::from_euler_degrees(
                Vec3::new(next(), next(), next()) * 40.0,
                Vec3::new(next(), next(), next()) * 180.0,
                Vec3::new(next(), next(), next()) * 2.0,
            );
            // Any matrix will do: the lanes must follow the scalars whatever it is.
            let view_proj = Mat4::from_cols_array(&std::array::from_fn(|_| next() * 3.0));
            let color = Color(Vec3::new(next(), next(), next()).abs());
            let blend = (round % 4 == 1).then(|| (0.5, next().abs() * 0.5));
            let mut draw = Draw::new(&mesh, &transform, view_proj, color, None, 7, blend, true);
            draw.tinted = round % 5 == 2;
            let item = Item::whole(&draw);
            let lighting = Lighting {
                ambient: next().abs(),
                lights: (0..round % 3)
                    .map(|_| {
                        let p = Vec3A::new(next(), next(), next()) * 300.0;
                        (p, Vec3A::new(next(), next(), next()).abs())
                    })
                    .collect(),
            };
            let gouraud = round % 7 != 3;
            for i in 0..=count - 4 {
                let mut lanes = Vec::new();
                clip_vertices4(&item, &lighting, i, gouraud, |k, cv| lanes.push((k, cv)));
                assert_eq!(lanes.len(), 4);
                for (k, got) in lanes {
                    let want = clip_vertex(&item, &lighting, i + k, gouraud);
                    let bits = |c: &ClipVertex| {
                        (
                            c.pos.to_array().map(f32::to_bits),
                            c.attrs.map(f32::to_bits),
                        )
                    };
                    assert_eq!(bits(&got), bits(&want), "round {round}, vertex {}", i + k);
                    compared += 1;
                }
            }
        }
        assert!(compared > 2000);
    }

    /// The oracle for [`Lighting`] in `Vec3A` lanes: the same vertex light, bit for
    /// bit, as the same formula in `Vec3` (the transform of the point and the normal,
    /// the normalisations, the lights' sum, the clamp), on random points, normals and
    /// lights, with zero-length, huge and NaN normals among them.
    #[test]
    fn the_light_in_lanes_is_the_light_in_scalars() {
        let mut bits = crate::xorshift32(0x9e37_79b9);
        let mut next = || {
            let seed = bits();
            (seed % 2_000_000) as f32 / 1_000_000.0 - 1.0
        };
        for round in 0..2000 {
            let lights: Vec<(Vec3, Vec3)> = (0..1 + round % 3)
                .map(|_| {
                    let p = Vec3::new(next(), next(), next()) * 300.0;
                    (p, Vec3::new(next(), next(), next()).abs())
                })
                .collect();
            let ambient = next().abs();
            let lanes = Lighting {
                ambient,
                lights: lights
                    .iter()
                    .map(|&(p, r)| (Vec3A::from(p), Vec3A::from(r)))
                    .collect(),
            };
            let model = Mat4::from_cols_array(&std::array::from_fn(|k| match k {
                3 | 7 | 11 => 0.0,
                15 => 1.0,
                _ => next() * 2.0,
            }));
            let normal = Mat3::from_mat4(model).inverse().transpose();
            let (color, lift) = (Vec3::new(next(), next(), next()).abs(), next().abs() * 0.5);
            let p = Vec3::new(next(), next(), next()) * 100.0;
            let n = match round % 50 {
                0 => Vec3::ZERO,
                1 => Vec3::splat(f32::NAN),
                2 => Vec3::splat(3.0e38),
                _ => Vec3::new(next(), next(), next()),
            };
            // The scalar formula, as it was written with `Vec3`.
            let world = model.transform_point3(p);
            let ns = (normal * n).normalize_or_zero();
            let mut c = Vec3::splat(ambient);
            for &(pos, radiance) in &lights {
                let l = (pos - world).normalize_or_zero();
                c += radiance * ns.dot(l).max(0.0);
            }
            let c = c * color;
            let want = (c + (Vec3::ONE - c) * lift).clamp(Vec3::ZERO, Vec3::ONE);
            // In lanes, as `clip_vertex` does it.
            let wa = model.transform_point3a(Vec3A::from(p));
            let na = (Mat3A::from(normal) * Vec3A::from(n)).normalize_or_zero();
            let c = lanes.at(wa, na) * Vec3A::from(color);
            let got = (c + (Vec3A::ONE - c) * lift).clamp(Vec3A::ZERO, Vec3A::ONE);
            assert_eq!(
                want.to_array().map(f32::to_bits),
                got.to_array().map(f32::to_bits),
                "round {round}"
            );
        }
    }
}
