//! The editor's document state as the window sees it: the document with its history,
//! its file, the selection, the part being placed with its phantoms, the design view's
//! rasterizer, the render view's background trace, the recovery file and the status
//! line.
//!
//! Everything here calls into the crates: edits go through `konstrukt_scene::Document`,
//! phantoms come from `konstrukt_scene::Snapper`, pixels from `konstrukt_raster` and
//! `konstrukt_trace`. What stays here is the glue a window needs: caching per state,
//! drawing a preview edit that is not yet applied, and the trace's life cycle.
//!
//! The editor owns its status as helix's editor does: every command reports success or
//! failure into [`Status`], and the panels only read it. Nothing here knows the panels
//! or the window.

use super::Startup;
use super::book::BookJob;
use super::errors::{describe, describe_error};
use super::i18n::{Lang, tr};
use super::recovery::RecoverySlot;
use super::state::{Mode, NextPart, RecoveryOffer, Status, Swatch};
use anyhow::{Context as _, Result};
use konstrukt_math::glam::Vec3;
use konstrukt_math::{Camera, Transform};
use konstrukt_mesh::Mesh;
use konstrukt_raster::{
    MAX_SAMPLES_PER_SIDE, Rasterizer, RenderSettings, STUD_CAP_PIXELS, STUD_LOD_PIXELS, Shading,
};
use konstrukt_scene::{
    Assets, Document, Edit, Light, Material, NewPart, Overlay, OverlayPhantom, PartId, PartSource,
    Phantom, Pick, RenderScene, Scene, Snapper,
};
use konstrukt_trace::{BvhCache, GeometrySettings, Image, RenderJob, RenderOptions};
use std::borrow::Cow;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How wide the current step's parts are outlined, in view pixels.
const STEP_OUTLINE_WIDTH: u32 = 2;
/// How long the view must be still before a trace starts.
const STILL_BEFORE_TRACE: Duration = Duration::from_millis(300);
/// How soon after an edit unsaved work is written to the recovery file: edits in quick
/// succession share one write, and a kill loses at most this much work.
const RECOVERY_DELAY: Duration = Duration::from_millis(500);

/// The part the user is about to place, with the places it can go.
struct Placing {
    new: NewPart,
    material: Material,
    mesh: Arc<Mesh>,
    /// Every place, whatever the current step shows.
    all: Vec<Phantom>,
    /// The places offered: on a part the current step shows.
    phantoms: Vec<Phantom>,
    hovered: Option<usize>,
}

/// Where [`Editor::move_selected_to`] moves the selected part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepMove {
    /// Into the current step.
    Current,
    /// One step before its own.
    Earlier,
    /// One step after its own.
    Later,
}

/// The most parts an automatic step may hold in the editor's field.
pub const MAX_PER_STEP: u32 = 8;

/// A trace in progress or finished, for one state of the scene and one view size.
struct Trace {
    job: Option<RenderJob>,
    image: Image,
    tiles_done: usize,
    tiles_total: usize,
    key: TraceKey,
}

/// What a trace shows: the scene's revision, the camera's, the current step and the
/// view's size.
type TraceKey = (u64, u64, (Option<u32>, Option<u32>), u32, u32);

/// What a design-view frame shows when no part is being placed and no edit previewed:
/// the trace's key, the selection, the shading and the supersampling. A frame whose
/// key is that of the last one is not drawn again.
type DesignKey = (TraceKey, Option<PartId>, Shading, u32);

/// The open document and everything the panels show about it.
pub struct Editor {
    doc: Document,
    assets: Assets,
    path: Option<PathBuf>,
    /// Bumped on every change of the document (not on camera moves).
    revision: u64,
    saved_revision: u64,
    /// Bumped on every camera move.
    camera_revision: u64,
    render_cache: Option<(u64, RenderScene)>,
    snapper_cache: Option<(u64, Snapper)>,
    /// The orbit's pivot at a revision (see [`Self::orbit_pivot`]).
    pivot_cache: Option<(u64, Vec3)>,
    raster: Rasterizer,
    /// What the view showed last, RGBA8 (for the PNG export), unless
    /// `shown_in_frame`.
    pixels: Vec<u8>,
    /// The view shows the rasterizer's last frame as it is (no step outline, no
    /// trace, no error): its pixels are not copied into `pixels`.
    shown_in_frame: bool,
    /// The key of the design view shown (see [`Self::shown`]), if it can be shown
    /// again as it is (see [`DesignKey`]).
    design_key: Option<DesignKey>,
    /// Design-view frames rasterized (the others were shown again as they were).
    design_draws: u64,
    placing: Option<Placing>,
    hover: Option<(f32, f32)>,
    selected: Option<PartId>,
    mode: Mode,
    shading: Shading,
    /// Supersampling, N×N (1, 2 or 4).
    ssaa: u32,
    trace: Option<Trace>,
    bvh_cache: BvhCache,
    last_change: Instant,
    /// When the scene last changed by an edit.
    edited_at: Instant,
    /// This editor's recovery file (none if no slot could be had).
    recovery: Option<RecoverySlot>,
    /// The last session's work left in `recovery`, while it is offered.
    offer: Option<RecoveryOffer>,
    /// The revision last written to the recovery file.
    recovered_revision: Option<u64>,
    /// The last frame's time.
    pub frame_time: Duration,
    /// Frames drawn since the start.
    pub frames: u64,
    view_size: (u32, u32),
    status: Status,
    /// The LDraw palette, read from the library's colours on first use.
    palette: Option<Vec<Swatch>>,
    /// LDraw parts placed lately, newest first (at most [`RECENT_PARTS`]).
    recent: Vec<String>,
    /// The language of the window's texts and of the status line.
    lang: Lang,
    /// Where the language chosen is kept for the next start.
    lang_setting: Option<PathBuf>,
    /// Whose steps are walked: `None` the model's, a group those of that
    /// sub-assembly (the first instance of a submodel), shown on its own.
    level: Option<u32>,
    /// The camera the model was seen from when a sub-assembly's steps were chosen:
    /// back to it when the model's are.
    model_camera: Option<Camera>,
    /// The building step of the level shown (from 0); `None`: all steps.
    step: Option<u32>,
    /// Each part's step at the level (`None`: not in it), by scene index, for a
    /// revision and level.
    steps_cache: Option<(u64, Option<u32>, Vec<Option<u32>>)>,
    /// The instruction book being made.
    book: Option<BookJob>,
}

/// How many recently used LDraw parts the browser keeps one click away.
pub const RECENT_PARTS: usize = 8;

impl Editor {
    /// Opens the startup scene (a file, the demo, or an empty scene). A recovery file
    /// left by a killed session is offered ([`Editor::recovery_offer`]).
    pub fn open(startup: &Startup) -> Result<Self> {
        // Every mesh and texture is loaded now, so that a broken scene fails at the
        // start with one line naming the scene, the part and the file.
        let mut warnings = crate::scene_cmds::OpenWarnings::default();
        let (scene, assets, path) = match (&startup.scene, startup.demo) {
            (Some(path), _) => {
                let (scene, assets, w) = crate::scene_cmds::open_reporting(path)?;
                warnings = w;
                (scene, assets, Some(path.clone()))
            }
            (None, demo) => {
                let mut assets = Assets::new(crate::parts::parts_dir()?);
                let scene = match demo {
                    Some(demo) => crate::demo::scene(demo, &mut assets)?,
                    None => Scene::default(),
                };
                RenderScene::from_scene(&scene, &mut assets)?;
                (scene, assets, None)
            }
        };
        let recovery = super::recovery::base_path().and_then(|b| RecoverySlot::claim(&b));
        let mut editor = Self::new(scene, assets, path, recovery);
        editor.lang_setting = super::recovery::language_path();
        editor.lang = Lang::from_env(editor.lang_setting.as_deref());
        editor.report_warnings(&warnings);
        Ok(editor)
    }

    /// An editor of `scene` (from the file `path`, if any) keeping its unsaved work in
    /// `recovery`.
    pub(super) fn new(
        scene: Scene,
        assets: Assets,
        path: Option<PathBuf>,
        recovery: Option<RecoverySlot>,
    ) -> Self {
        let offer = recovery
            .as_ref()
            .and_then(RecoverySlot::left_behind)
            .map(|file| RecoveryOffer {
                source: super::recovery::source_of(&file),
                file,
            });
        let now = Instant::now();
        Self {
            doc: Document::new(scene),
            assets,
            path,
            revision: 0,
            saved_revision: 0,
            camera_revision: 0,
            render_cache: None,
            snapper_cache: None,
            pivot_cache: None,
            raster: Rasterizer::new(),
            pixels: Vec::new(),
            shown_in_frame: false,
            design_key: None,
            design_draws: 0,
            placing: None,
            hover: None,
            selected: None,
            mode: Mode::Design,
            shading: Shading::Gouraud,
            ssaa: 1,
            trace: None,
            bvh_cache: BvhCache::new(),
            last_change: now,
            edited_at: now,
            recovery,
            offer,
            recovered_revision: None,
            frame_time: Duration::ZERO,
            frames: 0,
            view_size: (0, 0),
            lang: Lang::default(),
            lang_setting: None,
            status: Status::default(),
            palette: None,
            recent: Vec::new(),
            step: None,
            level: None,
            model_camera: None,
            steps_cache: None,
            book: None,
        }
    }

    /// The LDraw library the scene's parts come from, opened (and given to the asset
    /// cache) on first use.
    pub fn ldraw_library(&mut self) -> Result<std::sync::Arc<konstrukt_ldraw::Library>> {
        if let Some(lib) = self.assets.library() {
            return Ok(lib.clone());
        }
        let lib = crate::library::library()?;
        self.assets.set_library(lib.clone());
        Ok(lib)
    }

    /// LDraw parts placed lately, newest first.
    pub fn recent_parts(&self) -> &[String] {
        &self.recent
    }

    /// The LDraw colours as swatches, grouped by finish: the library's `LDConfig.ldr`
    /// (the built-in table when no library can be opened), without the "main" and
    /// "edge" colours 16 and 24.
    pub fn palette(&mut self) -> &[Swatch] {
        if self.palette.is_none() {
            let lib = self
                .assets
                .library()
                .cloned()
                .or_else(|| crate::library::library().ok());
            let builtin;
            let table = match &lib {
                Some(lib) => lib.colors(),
                None => {
                    builtin = konstrukt_ldraw::ColorTable::builtin();
                    &builtin
                }
            };
            let mut swatches: Vec<Swatch> = table
                .colors()
                .into_iter()
                .filter(|c| c.code != 16 && c.code != 24)
                .map(|c| Swatch {
                    code: c.code,
                    name: c.name.clone(),
                    rgba: [c.value[0], c.value[1], c.value[2], c.alpha],
                    group: match c.finish {
                        _ if c.alpha < 255 => "Transparent",
                        konstrukt_ldraw::Finish::Plastic => "Solid",
                        konstrukt_ldraw::Finish::Chrome => "Chrome",
                        konstrukt_ldraw::Finish::Metal | konstrukt_ldraw::Finish::MatteMetallic => {
                            "Metal"
                        }
                        konstrukt_ldraw::Finish::Pearlescent => "Pearlescent",
                        konstrukt_ldraw::Finish::Rubber => "Rubber",
                        konstrukt_ldraw::Finish::Material(_) => "Other",
                    },
                })
                .collect();
            swatches.sort_by_key(|s| s.code);
            self.palette = Some(swatches);
        }
        self.palette.as_deref().unwrap_or_default()
    }

    /// Gives the LDraw part `id` the LDraw colour `code` (undoable).
    pub fn set_ldraw_color(&mut self, id: PartId, code: u32) {
        self.apply(Edit::SetLdrawColor(id, code));
    }

    /// What the status bar says: the last message and the last error.
    pub fn status(&self) -> &Status {
        &self.status
    }

    /// Reports a failure of the panels' own (a texture that cannot be read, say).
    pub fn set_error(&mut self, error: impl Into<String>) {
        self.status.set_error(error);
    }

    /// The language the window speaks.
    pub fn lang(&self) -> Lang {
        self.lang
    }

    /// Changes the language of the window's texts; it is kept for the next start.
    pub fn set_lang(&mut self, lang: Lang) {
        self.lang = lang;
        if let Some(file) = &self.lang_setting
            && let Err(e) = lang.save(file)
        {
            let file = file.display().to_string();
            let error = e.to_string();
            self.status.set_error(tr!(
                lang,
                "error-language-not-kept",
                file = file,
                error = error
            ));
        }
    }

    /// The window title: "konstrukt — `name`", with a star when unsaved. A scene
    /// saved to a file is named after it.
    pub fn title(&self) -> String {
        let star = if self.is_dirty() { " *" } else { "" };
        let name = self
            .path
            .as_deref()
            .and_then(Path::file_stem)
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| match self.scene().name.as_str() {
                // The name a new scene gets, in the chosen language.
                "Untitled" => self.lang.tr("scene-untitled"),
                name => name.to_string(),
            });
        format!("konstrukt — {name}{star}")
    }

    /// The scene as it is now.
    pub fn scene(&self) -> &Scene {
        self.doc.scene()
    }

    /// Moves the camera with `turn` (not an edit: it is not undone), which returns
    /// whether it moved it; if so, the picture is out of date.
    pub fn move_camera(&mut self, turn: impl FnOnce(&mut Camera) -> bool) {
        if turn(self.doc.camera_mut()) {
            self.camera_revision += 1;
            self.invalidate_render();
        }
    }

    /// What the view shows has changed: a trace in progress is cancelled, and the next
    /// one waits until the view has been still for a moment again.
    fn invalidate_render(&mut self) {
        self.last_change = Instant::now();
        self.design_key = None;
        if let Some(t) = self.trace.take()
            && let Some(job) = t.job
        {
            job.cancel();
        }
    }

    /// The selected part.
    pub fn selected(&self) -> Option<PartId> {
        self.selected
    }

    /// Selects part `id` (or none).
    pub fn select(&mut self, id: Option<PartId>) {
        self.selected = id;
        self.invalidate_render();
    }

    /// Which view is shown.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The design view's shading.
    pub fn shading(&self) -> Shading {
        self.shading
    }

    /// Sets the design view's shading.
    pub fn set_shading(&mut self, shading: Shading) {
        if self.shading != shading {
            self.shading = shading;
            self.invalidate_render();
        }
    }

    /// Supersampling, N×N.
    pub fn ssaa(&self) -> u32 {
        self.ssaa
    }

    /// Sets supersampling to N×N (1, 2 or 4) for both views.
    pub fn set_ssaa(&mut self, n: u32) {
        if self.ssaa != n {
            self.ssaa = n;
            self.invalidate_render();
        }
    }

    /// Whether there are unsaved changes.
    pub fn is_dirty(&self) -> bool {
        self.revision != self.saved_revision
    }

    /// Whether a part is being placed, and how many places it has.
    pub fn placing(&self) -> Option<usize> {
        self.placing.as_ref().map(|p| p.phantoms.len())
    }

    /// Triangles in the scene.
    pub fn triangles(&mut self) -> usize {
        self.render_scene().map(|r| r.triangle_count()).unwrap_or(0)
    }

    /// Render progress: tiles done and in all, while in render mode.
    pub fn progress(&self) -> Option<(usize, usize)> {
        self.trace.as_ref().map(|t| (t.tiles_done, t.tiles_total))
    }

    /// The point the camera orbits (Q and E, the middle mouse button): the centre of the
    /// model's box, or NaN for an empty scene, which leaves the camera where it is.
    /// Kept per revision: the box goes over every vertex of every part.
    pub fn orbit_pivot(&mut self) -> Vec3 {
        if let Some((rev, p)) = self.pivot_cache
            && rev == self.revision
        {
            return p;
        }
        let p = match self.render_scene().map(|r| r.bounds()) {
            Ok(b) if !b.is_empty() => b.center(),
            _ => Vec3::NAN,
        };
        self.pivot_cache = Some((self.revision, p));
        p
    }

    fn render_scene(&mut self) -> Result<&RenderScene> {
        if self.render_cache.as_ref().map(|c| c.0) != Some(self.revision) {
            let rs = RenderScene::from_scene(self.doc.scene(), &mut self.assets)?;
            self.render_cache = Some((self.revision, rs));
        }
        let (_, rs) = self.render_cache.as_mut().context("render cache")?;
        rs.camera = self.doc.scene().camera;
        Ok(rs)
    }

    fn snapper(&mut self) -> Result<&Snapper> {
        if self.snapper_cache.as_ref().map(|c| c.0) != Some(self.revision) {
            let s = Snapper::new(self.doc.scene(), &mut self.assets)?;
            self.snapper_cache = Some((self.revision, s));
        }
        Ok(&self.snapper_cache.as_ref().context("snapper cache")?.1)
    }

    /// Applies an edit; an error goes to the status bar and leaves the scene unchanged.
    pub fn apply(&mut self, edit: Edit) -> Option<PartId> {
        self.try_apply(edit).flatten()
    }

    /// [`Editor::apply`], saying whether the edit was made (`Some`, with the id of a
    /// placed part).
    fn try_apply(&mut self, edit: Edit) -> Option<Option<PartId>> {
        match self.doc.apply(edit, &mut self.assets) {
            Ok(id) => {
                self.after_edit();
                self.status.clear_error();
                Some(id)
            }
            Err(e) => {
                self.status.set_error(describe_error(self.lang, &e));
                None
            }
        }
    }

    fn after_edit(&mut self) {
        self.revision += 1;
        self.edited_at = Instant::now();
        self.invalidate_render();
        if let Some(id) = self.selected
            && self.doc.scene().part(id).is_none()
        {
            self.selected = None;
        }
        // The current step stays, unless the edit (or its undo) took the steps after
        // it away: then the last one (an empty step just after the last stays).
        if self
            .level
            .is_some_and(|g| g as usize >= self.doc.scene().groups.len())
        {
            self.level = None;
        }
        let n = self.doc.step_count(self.level);
        if let Some(k) = self.step
            && k > n
        {
            self.step = Some(n - 1);
            self.doc.set_place_step(if self.level.is_none() {
                self.step
            } else {
                None
            });
        }
    }

    /// Undoes the last edit.
    pub fn undo(&mut self) {
        self.placing = None;
        if self.doc.undo() {
            self.after_edit();
        }
    }

    /// Redoes the last undone edit.
    pub fn redo(&mut self) {
        self.placing = None;
        if self.doc.redo() {
            self.after_edit();
        }
    }

    /// Starts placing a new part: straight to the origin in an empty scene, otherwise
    /// showing its phantoms.
    pub fn add_part(&mut self, source: PartSource, next: &NextPart) {
        if let Err(e) = self.try_add_part(source, next) {
            self.status.set_error(describe(self.lang, &e));
        }
    }

    fn try_add_part(&mut self, source: PartSource, next: &NextPart) -> Result<()> {
        let NextPart {
            rotation: degrees,
            scale,
            color,
            turn_to_fit,
            ..
        } = *next;
        let orient = if turn_to_fit {
            konstrukt_scene::Orient::Any
        } else {
            konstrukt_scene::Orient::Chosen
        };
        anyhow::ensure!(
            scale.is_finite() && scale.cmpgt(Vec3::ZERO).all(),
            "{}",
            self.lang.tr("error-scale")
        );
        let mesh = self.assets.mesh(&source)?;
        if let PartSource::Ldraw(p) = &source
            && self.assets.missing().contains(&p.name)
        {
            anyhow::bail!(tr!(self.lang, "error-no-such-part", part = p.name.as_str()));
        }
        // Parts are placed into the model: its steps are walked again.
        self.set_level(None);
        let rotation = Transform::from_euler_degrees(Vec3::ZERO, degrees, Vec3::ONE).rotation;
        let new = NewPart {
            source,
            rotation,
            scale,
        };
        let material = match &new.source {
            PartSource::Ldraw(p) => self.assets.ldraw_material(p.color),
            _ => Material {
                color,
                ..Material::default()
            },
        };
        if self.doc.scene().parts.is_empty() {
            let id = self.apply(Edit::place(&new, None, material));
            self.selected = id;
            self.placing = None;
            return Ok(());
        }
        let phantoms = {
            let rev = self.revision;
            let _ = self.snapper()?;
            let (r, snapper) = self.snapper_cache.as_ref().context("snapper")?;
            debug_assert_eq!(*r, rev);
            snapper.phantoms_in(&mut self.assets, &new, orient)?
        };
        let shown = self.visible_phantoms(&phantoms);
        if shown.is_empty() {
            self.status.set_error(self.lang.tr("error-no-free-place"));
            self.placing = None;
            return Ok(());
        }
        self.status
            .set_status(tr!(self.lang, "status-places", n = shown.len()));
        self.placing = Some(Placing {
            new,
            material,
            mesh,
            all: phantoms,
            phantoms: shown,
            hovered: None,
        });
        self.invalidate_render();
        Ok(())
    }

    /// The phantoms of `all` that attach to a part the current step shows. Every one
    /// of them overlaps no part at all, shown or hidden: the snapping graph is the
    /// whole scene's.
    fn visible_phantoms(&mut self, all: &[Phantom]) -> Vec<Phantom> {
        if self.step.is_none() && self.level.is_none() {
            return all.to_vec();
        }
        let k = self.step.unwrap_or(u32::MAX);
        let steps = self.level_steps().to_vec();
        let scene = self.doc.scene();
        let shown: HashSet<PartId> = scene
            .parts
            .iter()
            .zip(steps)
            .filter(|(_, s)| s.is_some_and(|s| s <= k))
            .map(|(p, _)| p.id)
            .collect();
        all.iter()
            .filter(|ph| ph.attachments.iter().any(|a| shown.contains(&a.parent)))
            .cloned()
            .collect()
    }

    /// Starts placing a part loaded from a part file (the Load field, or a dropped
    /// file), or an LDraw library part by name (`3001.dat`).
    pub fn load_part(&mut self, path: &Path, next: &NextPart) {
        let source = if crate::scene_cmds::is_ldraw_file(path) && !path.exists() {
            if self.assets.library().is_none() {
                match crate::library::library() {
                    Ok(lib) => self.assets.set_library(lib),
                    Err(e) => return self.status.set_error(describe(self.lang, &e)),
                }
            }
            PartSource::ldraw(
                path.to_string_lossy(),
                next.ldraw_color
                    .unwrap_or_else(|| konstrukt_scene::direct_color_code(next.color)),
            )
        } else {
            if crate::scene_cmds::is_ldraw_file(path) && self.assets.library().is_none() {
                match crate::library::library() {
                    Ok(lib) => self.assets.set_library(lib),
                    Err(e) => return self.status.set_error(describe(self.lang, &e)),
                }
            }
            PartSource::File(std::path::absolute(path).unwrap_or_else(|_| path.into()))
        };
        let name = match &source {
            PartSource::Ldraw(p) => Some(p.name.clone()),
            _ => None,
        };
        self.add_part(source, next);
        if let Some(name) = name
            && self.status.error().is_none()
        {
            self.recent.retain(|n| !n.eq_ignore_ascii_case(&name));
            self.recent.insert(0, name);
            self.recent.truncate(RECENT_PARTS);
        }
    }

    /// Turns the next part a quarter turn about the vertical axis (the R key): its
    /// rotation in `next` changes, and while a part is being placed its phantoms are
    /// found again at once in the new rotation.
    pub fn turn_next_part(&mut self, next: &mut NextPart) {
        let y = next.rotation.y + 90.0;
        next.rotation.y = if y > 180.0 { y - 360.0 } else { y };
        self.refresh_placing(next);
    }

    /// Finds the phantoms of the part being placed again, for a changed `next` (the
    /// "Turn to fit" toggle); nothing when no part is being placed.
    pub fn refresh_placing(&mut self, next: &NextPart) {
        if let Some(p) = &self.placing {
            let source = p.new.source.clone();
            self.add_part(source, next);
        }
    }

    /// Leaves placement mode.
    pub fn cancel_placement(&mut self) {
        if self.placing.take().is_some() {
            self.invalidate_render();
        }
    }

    /// Deletes the selected part.
    pub fn delete_selected(&mut self) {
        if let Some(id) = self.selected {
            self.apply(Edit::Delete(id));
            self.selected = None;
        }
    }

    /// The cursor is over view pixel `at` (or outside the view).
    pub fn hover(&mut self, at: Option<(f32, f32)>) {
        self.hover = at;
    }

    /// A left click at view pixel `(x, y)`: places the highlighted phantom, or selects
    /// the part under the cursor.
    pub fn click(&mut self, x: f32, y: f32) {
        let pick: &dyn Pick = self.raster.frame();
        let (px, py) = (x as u32, y as u32);
        if self.placing.is_some() {
            if let Some(k) = pick.phantom_at(px, py) {
                self.place_phantom(k);
            }
            return;
        }
        self.selected = pick.part_at(px, py);
        self.invalidate_render();
    }

    /// Places the part being placed through the `k`th phantom offered (into the
    /// current step); the new part is selected.
    fn place_phantom(&mut self, k: usize) {
        let Some(placing) = &self.placing else {
            return;
        };
        let Some(phantom) = placing.phantoms.get(k).cloned() else {
            return;
        };
        let (new, material) = (placing.new.clone(), placing.material.clone());
        let id = self.apply(Edit::place(&new, Some(&phantom), material));
        if id.is_some() {
            self.selected = id;
            self.placing = None;
            self.status.set_message(self.lang.tr("status-placed"));
        }
    }

    /// Saves to the scene's file. Returns false, saving nothing, when the scene has no
    /// file yet: the caller asks for one and calls [`Editor::save_as`].
    #[must_use]
    pub fn save(&mut self) -> bool {
        match self.path.clone() {
            Some(path) => {
                self.save_as(&path);
                true
            }
            None => false,
        }
    }

    /// Saves to `path` (atomically) and makes it the scene's file. The scene takes the
    /// file's name; the edit history is kept.
    pub fn save_as(&mut self, path: &Path) {
        let mut scene = self.doc.scene().clone();
        if let Some(stem) = path.file_stem() {
            scene.name = stem.to_string_lossy().into_owned();
        }
        match crate::scene_cmds::save(&scene, path) {
            Ok(()) => {
                self.path = Some(path.into());
                self.saved_revision = self.revision;
                let path = path.display().to_string();
                self.status
                    .set_status(tr!(self.lang, "status-saved", path = path));
                // The last session's work, while still offered, is not this one's to
                // remove.
                if self.offer.is_none() {
                    self.clear_recovery();
                }
            }
            Err(e) => self.status.set_error(describe(self.lang, &e)),
        }
    }

    /// Opens a scene file or an LDraw model; on error the current scene stays as it
    /// is. A model's missing parts are named in the status bar.
    pub fn open_file(&mut self, path: &Path) {
        let result = crate::scene_cmds::open_reporting(path).map(|(scene, assets, warnings)| {
            self.assets = assets;
            (scene, warnings)
        });
        match result {
            Ok((scene, warnings)) => {
                self.replace_scene(scene, Some(path.into()));
                self.report_warnings(&warnings);
            }
            Err(e) => self.status.set_error(describe(self.lang, &e)),
        }
    }

    /// Shows the first of a model's warnings (missing parts come first) in the status
    /// bar, with how many more there are.
    fn report_warnings(&mut self, warned: &crate::scene_cmds::OpenWarnings) {
        // Missing files first, then the library's warnings, in the chosen language.
        let mut lines = Vec::new();
        if !warned.missing.is_empty() {
            let names = warned.missing.join(", ");
            lines.push(tr!(
                self.lang,
                "status-missing-files",
                file = warned.path.as_str(),
                n = warned.missing.len(),
                names = names
            ));
        }
        lines.extend(
            warned
                .warnings
                .iter()
                .map(|w| super::warnings::describe_warning(self.lang, w)),
        );
        if let Some(first) = lines.first() {
            let more = match lines.len() - 1 + warned.more {
                0 => String::new(),
                n => tr!(self.lang, "status-more-warnings", n = n),
            };
            self.status.set_error(format!("{first}{more}"));
        }
    }

    fn replace_scene(&mut self, scene: Scene, path: Option<PathBuf>) {
        self.doc = Document::new(scene);
        self.path = path;
        self.revision += 1;
        self.saved_revision = self.revision;
        self.selected = None;
        self.placing = None;
        self.level = None;
        self.model_camera = None;
        self.step = None;
        self.invalidate_render();
        let name = self.doc.scene().name.clone();
        self.status
            .set_status(tr!(self.lang, "status-opened", name = name));
    }

    /// The last session's unsaved work, while it is offered (until
    /// [`Editor::recover`] or [`Editor::discard_recovery`]).
    pub fn recovery_offer(&self) -> Option<&RecoveryOffer> {
        self.offer.as_ref()
    }

    /// Answers the offer by bringing back the scene from the recovery file; work on a
    /// named scene file saves back to it.
    pub fn recover(&mut self) {
        let Some(offer) = self.offer.take() else {
            return;
        };
        match Scene::load(&offer.file) {
            Ok(scene) => {
                let has_ldraw = scene
                    .parts
                    .iter()
                    .any(|p| matches!(p.source, PartSource::Ldraw(_)));
                if has_ldraw && self.assets.library().is_none() {
                    match crate::library::library() {
                        Ok(lib) => self.assets.set_library(lib),
                        Err(e) => return self.status.set_error(describe(self.lang, &e)),
                    }
                }
                // The recovery file is a scene file: an LDraw model's submodels and meta
                // lines are not in it, so saving it over the model would flatten the
                // model. It is saved under a new name instead.
                let from_model = offer
                    .source
                    .as_deref()
                    .is_some_and(crate::scene_cmds::is_ldraw_file);
                let source = if from_model {
                    None
                } else {
                    offer.source.clone()
                };
                self.replace_scene(scene, source);
                // Recovered work is unsaved until the user saves it.
                self.saved_revision = self.revision.wrapping_sub(1);
                match offer.source.as_deref() {
                    Some(model) if from_model => {
                        let model = model.display().to_string();
                        self.status.set_message(tr!(
                            self.lang,
                            "status-recovered-model",
                            model = model
                        ));
                    }
                    _ => self.status.set_message(self.lang.tr("status-recovered")),
                }
            }
            Err(e) => self.status.set_error(describe_error(self.lang, &e)),
        }
    }

    /// Answers the offer by removing the recovery file; the scene stays as it is.
    pub fn discard_recovery(&mut self) {
        self.clear_recovery();
        self.offer = None;
    }

    /// Writes the current view as a PNG (what is shown, at the view's size).
    pub fn export_png(&mut self, path: &Path) {
        let (w, h) = self.view_size;
        let result = if w == 0 || h == 0 {
            Err(anyhow::anyhow!("{}", self.lang.tr("error-view-empty")))
        } else {
            crate::output::write_png(path, w, h, self.shown())
        };
        match result {
            Ok(()) => {
                let path = path.display().to_string();
                self.status
                    .set_message(tr!(self.lang, "status-exported", path = path));
            }
            Err(e) => self.status.set_error(describe(self.lang, &e)),
        }
    }

    /// Switches between the design view and the ray-traced render.
    pub fn set_mode(&mut self, mode: Mode) {
        if self.mode != mode {
            self.mode = mode;
            self.invalidate_render();
        }
    }

    /// Draws the 3D view at `w × h` with `preview` (an edit not yet applied) shown,
    /// and returns its RGBA8 pixels.
    pub fn draw(&mut self, w: u32, h: u32, preview: Option<&Edit>) -> &[u8] {
        self.view_size = (w, h);
        if let Err(e) = self.draw_inner(w, h, preview) {
            // A broken file under the scene (deleted texture, say): show the message.
            self.design_key = None;
            self.shown_in_frame = false;
            self.pixels.clear();
            self.pixels.resize(w as usize * h as usize * 4, 40);
            self.status.set_error(describe(self.lang, &e));
        }
        self.shown()
    }

    /// The RGBA8 pixels the view shows now.
    fn shown(&self) -> &[u8] {
        if self.shown_in_frame {
            self.raster.frame().rgba()
        } else {
            &self.pixels
        }
    }

    fn draw_inner(&mut self, w: u32, h: u32, preview: Option<&Edit>) -> Result<()> {
        let revision = self.revision;
        let tracing = self.mode == Mode::Render && self.placing.is_none() && preview.is_none();
        if tracing {
            let key = (
                revision,
                self.camera_revision,
                (self.level, self.step),
                w,
                h,
            );
            if let Some(t) = self.trace.as_mut().filter(|t| t.key == key) {
                drain(t);
                self.pixels.clone_from(&t.image.rgba);
                self.shown_in_frame = false;
                return Ok(());
            }
            if self.last_change.elapsed() >= STILL_BEFORE_TRACE {
                self.draw_design(w, h, None)?;
                self.start_trace(key, w, h)?;
                return Ok(());
            }
        }
        self.draw_design(w, h, preview)
    }

    fn draw_design(&mut self, w: u32, h: u32, preview: Option<&Edit>) -> Result<()> {
        // Nothing changed since the last frame (the window asked for a redraw for the
        // panels or the cursor): the pixels are still right. Only in the design view,
        // where nothing else writes them, and without phantoms, which follow the cursor.
        let key = (self.mode == Mode::Design && self.placing.is_none() && preview.is_none())
            .then_some((
                (
                    self.revision,
                    self.camera_revision,
                    (self.level, self.step),
                    w,
                    h,
                ),
                self.selected,
                self.shading,
                self.ssaa,
            ));
        if key.is_some() && key == self.design_key {
            return Ok(());
        }
        self.design_key = None;
        self.design_draws += 1;
        // Highlight the phantom under the cursor in the previous frame.
        let hover_phantom = {
            let pick: &dyn Pick = self.raster.frame();
            self.hover
                .and_then(|(x, y)| pick.phantom_at(x as u32, y as u32))
        };
        let mut overlay = Overlay {
            selected: self.selected,
            show_lights: true,
            ..Overlay::none()
        };
        if let Some(p) = self.placing.as_mut() {
            p.hovered = hover_phantom;
            overlay.phantoms = p
                .phantoms
                .iter()
                .enumerate()
                .map(|(k, ph)| OverlayPhantom {
                    mesh: p.mesh.clone(),
                    transform: ph.transform,
                    color: p.material.color,
                    highlighted: Some(k) == hover_phantom,
                })
                .collect();
        }
        // The rasterizer takes at most MAX_SAMPLES_PER_SIDE samples on a side: a huge
        // window gets less supersampling rather than a panic.
        let mut ssaa = self.ssaa;
        while ssaa > 1 && w.max(h) * ssaa > MAX_SAMPLES_PER_SIDE {
            ssaa /= 2;
        }
        let shading = self.shading;
        // The rasterizer is taken out while the scene, borrowed from the cache, is drawn.
        let mut raster = std::mem::take(&mut self.raster);
        let drawn = self.view_scene().map(|(mut scene, new)| {
            if let Some(edit) = preview {
                preview_edit(scene.to_mut(), edit);
            }
            // Small studs drawn with fewer sides (the bound on the picture is in
            // PERFORMANCE.md, "Stud level of detail"); books and thumbnails draw them
            // whole.
            let settings = RenderSettings {
                background: scene.background,
                ..RenderSettings::new(w, h)
                    .with_ssaa(ssaa)
                    .with_shading(shading)
                    .with_stud_lod(STUD_LOD_PIXELS)
                    .with_stud_cap(STUD_CAP_PIXELS)
            };
            raster.render(&scene, &overlay, &settings);
            new
        });
        self.raster = raster;
        let new = drawn?;
        let frame = self.raster.frame();
        self.shown_in_frame = new.is_empty();
        if !new.is_empty() {
            self.pixels.clear();
            self.pixels.extend_from_slice(frame.rgba());
            // The current step's parts, outlined as the book outlines a step's new parts.
            let mask = crate::instructions::IdSet::new(new.iter().copied()).mask(frame.ids());
            let size = (frame.width() as usize, frame.height() as usize);
            crate::instructions::outline(
                &mut self.pixels,
                4,
                size,
                &mask,
                STEP_OUTLINE_WIDTH,
                crate::instructions::OUTLINE,
            );
        }
        self.design_key = key;
        Ok(())
    }

    /// What the view shows, and the ids of the parts it outlines: the whole scene at
    /// "all steps"; at a step, the model up to it (later parts left out, earlier ones
    /// faded as in the book) with the step's own parts outlined. The whole scene is
    /// borrowed from the cache, not copied.
    fn view_scene(&mut self) -> Result<(Cow<'_, RenderScene>, HashSet<PartId>)> {
        if self.step.is_none() && self.level.is_none() {
            return Ok((Cow::Borrowed(self.render_scene()?), HashSet::new()));
        }
        // A sub-assembly at all its steps is shown on its own, as it is.
        let k = self.step.unwrap_or(u32::MAX);
        let steps = self.level_steps().to_vec();
        let at = |i: usize| steps[i].filter(|&s| s <= k);
        let shown: Vec<usize> = (0..steps.len()).filter(|&i| at(i).is_some()).collect();
        let new: HashSet<usize> = shown
            .iter()
            .copied()
            .filter(|&i| at(i) == Some(k))
            .collect();
        let fade = self.step.is_some();
        let rs = self.render_scene()?;
        let ids = new
            .iter()
            .filter_map(|&i| rs.instances.get(i))
            .map(|inst| inst.part)
            .collect();
        Ok((
            Cow::Owned(crate::instructions::step_scene(rs, &shown, &new, fade)),
            ids,
        ))
    }

    fn start_trace(&mut self, key: TraceKey, w: u32, h: u32) -> Result<()> {
        let scene = self.view_scene()?.0.into_owned();
        let accel = Arc::new(self.bvh_cache.build(&scene, &GeometrySettings::default()));
        let mut options = RenderOptions::new(w, h);
        options.ssaa = self.ssaa;
        options.adaptive = self.ssaa > 1;
        options.shade.background = scene.background;
        let tiles_total = options.tiles().len();
        // Until tiles arrive, the design view stands in for them.
        let image = Image {
            width: w,
            height: h,
            rgba: self.shown().to_vec(),
        };
        self.trace = Some(Trace {
            job: Some(RenderJob::spawn(accel, options)),
            image,
            tiles_done: 0,
            tiles_total,
            key,
        });
        Ok(())
    }

    /// Periodic work between frames: the recovery file, and the instruction book's
    /// end. Returns whether something the window shows changed.
    pub fn tick(&mut self) -> bool {
        let finished = self.poll_book();
        // The recovery file of the last session is not overwritten while it is offered.
        if self.offer.is_some() {
            return finished;
        }
        let pending = self.is_dirty() && self.recovered_revision != Some(self.revision);
        if pending && self.edited_at.elapsed() >= RECOVERY_DELAY {
            self.recovered_revision = Some(self.revision);
            if let Some(slot) = &self.recovery {
                // Best effort: a failed recovery write must not disturb the user.
                let _ = slot.save(self.doc.scene(), self.path.as_deref());
            }
        }
        finished
    }

    /// Whether the view needs frames without input: a trace in progress or waiting to
    /// start.
    pub fn wants_redraw(&self) -> bool {
        if self.mode != Mode::Render || self.placing.is_some() {
            return false;
        }
        match &self.trace {
            Some(t) => t.job.is_some(),
            None => true,
        }
    }

    /// Records the time a frame took.
    pub fn frame_done(&mut self, t: Duration) {
        self.frame_time = t;
        self.frames += 1;
    }

    /// Removes this editor's recovery file (after a save, a clean quit, or Discard).
    fn clear_recovery(&self) {
        if let Some(slot) = &self.recovery {
            slot.clear();
        }
    }

    /// Stops background work before the process exits. A clean exit leaves no recovery
    /// file behind; a crash (`crashed`) or an offer not yet answered keeps it for the
    /// next start.
    pub fn shutdown(mut self, crashed: bool) {
        let keep_recovery = crashed || self.offer.is_some();
        if let Some(book) = self.book.take() {
            // A book not finished is not written: the file is only ever replaced whole.
            book.cancel();
            let _ = book.finish();
        }
        if let Some(t) = self.trace.take()
            && let Some(job) = t.job
        {
            job.cancel();
            let _ = job.wait();
        }
        if !keep_recovery {
            self.clear_recovery();
        }
    }

    /// Each part's step at the level walked, by scene index (a part of a
    /// sub-assembly inside it: the step that sub-assembly is added in; `None`: a part
    /// outside the level).
    fn level_steps(&mut self) -> &[Option<u32>] {
        let key = (self.revision, self.level);
        if self.steps_cache.as_ref().map(|c| (c.0, c.1)) != Some(key) {
            let steps = crate::instructions::level_steps(self.doc.scene(), self.level);
            self.steps_cache = Some((key.0, key.1, steps));
        }
        self.steps_cache.as_ref().map_or(&[], |c| &c.2)
    }

    /// The levels whose steps can be walked: the model, then each submodel (its
    /// first instance), with their names.
    pub fn levels(&self) -> Vec<(Option<u32>, String)> {
        crate::instructions::levels(self.doc.scene())
    }

    /// Whose steps are walked: `None` the model's, a group a sub-assembly's.
    pub fn level(&self) -> Option<u32> {
        self.level
    }

    /// Walks the steps of `level` (`None`: the model; a group: that sub-assembly,
    /// shown on its own and framed by the camera), from all its steps. Back at the
    /// model, the camera is where it was. Placing a part goes back to the model.
    pub fn set_level(&mut self, level: Option<u32>) {
        let level = level.filter(|&g| (g as usize) < self.doc.scene().groups.len());
        if level == self.level {
            return;
        }
        if self.level.is_none() {
            self.model_camera = Some(self.doc.scene().camera);
        }
        self.level = level;
        self.go_to_step(None);
        if level.is_some() {
            if let Ok((rs, _)) = self.view_scene() {
                let b = rs.bounds();
                if !b.is_empty() {
                    let (center, radius) = (b.center(), b.size().length() * 0.5);
                    self.move_camera(|camera| {
                        let half = (camera.vfov_deg.to_radians() * 0.5).sin().max(0.05);
                        let distance = radius / half * 1.1;
                        camera.position = center - camera.forward() * distance;
                        camera.near = (distance - radius * 2.0).max(distance * 0.01);
                        camera.far = distance + radius * 4.0;
                        true
                    });
                }
            }
        } else if let Some(camera) = self.model_camera.take() {
            self.move_camera(|c| {
                *c = camera;
                true
            });
        }
    }

    /// The level's building steps as the step slider counts them: the document's,
    /// and an empty step just after the last while it is the current one (it is kept
    /// once a part is placed in it).
    pub fn step_count(&self) -> u32 {
        let n = self.doc.step_count(self.level);
        self.step.map_or(n, |k| n.max(k + 1))
    }

    /// The step shown, from 0; `None`: all steps, everything shown as it is.
    pub fn current_step(&self) -> Option<u32> {
        self.step
    }

    /// Shows step `step` (from 0, at most the last) or all steps (`None`). A part
    /// placed goes into that step (at all steps: into the last).
    pub fn set_step(&mut self, step: Option<u32>) {
        let step = step.map(|k| k.min(self.step_count() - 1));
        if step != self.step {
            self.go_to_step(step);
        }
    }

    /// Makes `step` current, unchecked: the phantoms offered follow it.
    fn go_to_step(&mut self, step: Option<u32>) {
        self.step = step;
        // Parts are placed into the model: at a sub-assembly's step, into its last.
        self.doc
            .set_place_step(if self.level.is_none() { step } else { None });
        if let Some(mut p) = self.placing.take() {
            p.phantoms = self.visible_phantoms(&p.all);
            p.hovered = None;
            self.status
                .set_status(tr!(self.lang, "status-places", n = p.phantoms.len()));
            self.placing = Some(p);
        }
        self.invalidate_render();
    }

    /// The next step (Page Down): after the last, all steps.
    pub fn next_step(&mut self) {
        match self.step {
            None => {}
            Some(k) if k + 1 < self.step_count() => self.set_step(Some(k + 1)),
            Some(_) => self.set_step(None),
        }
    }

    /// The step before (Page Up): from all steps, the last.
    pub fn previous_step(&mut self) {
        match self.step {
            None => self.set_step(Some(self.step_count() - 1)),
            Some(k) => self.set_step(Some(k.saturating_sub(1))),
        }
    }

    /// Inserts an empty step after the current one (at all steps: after the last) and
    /// makes it current; what came after it moves one step later (undoable).
    pub fn insert_step(&mut self) {
        let n = self.doc.step_count(self.level);
        let at = self.step.map_or(n, |k| k + 1);
        let group = self.level;
        // A step after the last has nothing to move: it exists once a part is in it.
        if at < n && self.try_apply(Edit::InsertStep { group, at }).is_none() {
            return;
        }
        self.go_to_step(Some(at));
        self.status
            .set_status(tr!(self.lang, "status-step-inserted", n = at + 1));
    }

    /// Whether the current step can be deleted: a step is shown and there is another.
    pub fn can_delete_step(&self) -> bool {
        self.step.is_some() && self.step_count() > 1
    }

    /// Deletes the current step: its parts join the step before (the first step's
    /// join the next), later steps move one earlier (undoable). The step before
    /// becomes current.
    pub fn delete_step(&mut self) {
        let Some(k) = self.step.filter(|_| self.can_delete_step()) else {
            return;
        };
        let group = self.level;
        if k < self.doc.step_count(group)
            && self.try_apply(Edit::RemoveStep { group, at: k }).is_none()
        {
            return;
        }
        self.go_to_step(Some(k.saturating_sub(1)));
        self.status
            .set_status(tr!(self.lang, "status-step-deleted", n = k + 1));
    }

    /// Moves the selected part to another step of the level walked (undoable). A part
    /// of a sub-assembly inside the level moves that whole sub-assembly: a level's
    /// steps add sub-assemblies whole. A part outside the level is not moved.
    pub fn move_selected_to(&mut self, to: StepMove) {
        let Some(index) = self.selected.and_then(|id| self.doc.scene().part_index(id)) else {
            return;
        };
        let Some(now) = self.level_steps().get(index).copied().flatten() else {
            return;
        };
        let target = match to {
            StepMove::Current => self.step,
            StepMove::Earlier => now.checked_sub(1),
            StepMove::Later => Some(now + 1),
        };
        let Some(target) = target.filter(|&t| t != now) else {
            return;
        };
        let scene = self.doc.scene();
        let part = &scene.parts[index];
        let edit = match crate::instructions::node_group(scene, self.level, index) {
            None => Edit::SetStep(vec![part.id], target),
            Some(g) => Edit::SetSteps {
                parts: Vec::new(),
                groups: vec![(g, target)],
            },
        };
        if self.try_apply(edit).is_some() {
            self.status
                .set_status(tr!(self.lang, "status-step-moved", n = target + 1));
        }
    }

    /// Gives the model automatic building steps, at most `max_per_step` parts each
    /// (`konstrukt steps`, one undoable edit); the first step becomes current.
    pub fn auto_steps(&mut self, max_per_step: u32) {
        if let Err(e) = self.try_auto_steps(max_per_step.clamp(1, MAX_PER_STEP)) {
            self.status.set_error(describe(self.lang, &e));
        }
    }

    fn try_auto_steps(&mut self, max_per_step: u32) -> Result<()> {
        if self.doc.scene().parts.is_empty() {
            anyhow::bail!("{}", self.lang.tr("error-no-parts"));
        }
        let _ = self.snapper()?;
        let (_, snapper) = self.snapper_cache.as_ref().context("snapper")?;
        let scene = self.doc.scene();
        let graph =
            crate::steps_cmds::StepGraph::new(scene, &snapper.stud_links(), &mut self.assets);
        let (edit, _) = crate::steps_cmds::auto_edit(scene, &graph, max_per_step);
        if self.try_apply(edit).is_some() {
            self.go_to_step(Some(0));
            let n = self.doc.step_count(None);
            self.status
                .set_status(tr!(self.lang, "status-auto-steps", n = n));
        }
        Ok(())
    }

    /// Starts writing the instruction book of the scene to `path` (what `konstrukt
    /// instructions SCENE -o PATH` writes) on a background thread; the status bar
    /// shows its progress, then the pages written or the error.
    pub fn write_book(&mut self, path: &Path) {
        if let Err(e) = self.try_write_book(path) {
            self.status.set_error(describe(self.lang, &e));
        }
    }

    fn try_write_book(&mut self, path: &Path) -> Result<()> {
        if self.book.is_some() {
            anyhow::bail!("{}", self.lang.tr("error-book-running"));
        }
        if self.doc.scene().parts.is_empty() {
            anyhow::bail!("{}", self.lang.tr("error-no-parts"));
        }
        konstrukt_scene::check_writable(path)?;
        let options = crate::instructions::BookOptions::default();
        let scene = self.doc.scene().clone();
        let (scene, _) = crate::instructions::book_scene(scene, &mut self.assets, &options)?;
        // Steps change no part: the view's snapshot is the book's.
        let rs = self.render_scene()?.clone();
        let bom = crate::instructions::bom(&scene, &self.assets);
        self.book = Some(BookJob::spawn(scene, rs, bom, options, path)?);
        let path = path.display().to_string();
        self.status
            .set_status(tr!(self.lang, "status-book-started", path = path));
        Ok(())
    }

    /// The instruction book's progress, pages drawn and in all, while it is made.
    pub fn book_progress(&self) -> Option<(usize, usize)> {
        self.book.as_ref().map(BookJob::progress)
    }

    /// Stops the instruction book being made; its file is not written.
    pub fn cancel_book(&mut self) {
        if let Some(book) = &self.book {
            book.cancel();
        }
    }

    /// Reports the instruction book's end; true when it ended now.
    fn poll_book(&mut self) -> bool {
        if !self.book.as_ref().is_some_and(BookJob::is_finished) {
            return false;
        }
        let Some(book) = self.book.take() else {
            return false;
        };
        let path = book.path().display().to_string();
        match book.finish() {
            Ok(pages) => self.status.set_status(tr!(
                self.lang,
                "status-book-written",
                n = pages,
                path = path
            )),
            Err(e) if e.is::<crate::instructions::Cancelled>() => {
                self.status
                    .set_status(self.lang.tr("status-book-cancelled"));
            }
            Err(e) => self.status.set_error(describe(self.lang, &e)),
        }
        true
    }

    /// Adds a white light above and in front of the model.
    pub fn add_light(&mut self) {
        let b = self.render_scene().map(|r| r.bounds()).ok();
        let pos = match b {
            Some(b) if !b.is_empty() => b.center() + Vec3::new(2.0, 4.0, 3.0) + b.size(),
            _ => Vec3::new(3.0, 6.0, 4.0),
        };
        self.apply(Edit::AddLight(Light::white(pos)));
    }

    /// For each phantom, a view pixel where it is drawn (and picked): the middle one of
    /// its pixels in scan order. For tests that drive the window as a person would.
    pub fn phantom_pixels(&self) -> Vec<Option<(u32, u32)>> {
        let Some(p) = &self.placing else {
            return Vec::new();
        };
        let frame = self.raster.frame();
        let pick: &dyn Pick = frame;
        let mut hits: Vec<Vec<(u32, u32)>> = vec![Vec::new(); p.phantoms.len()];
        for y in 0..frame.height() {
            for x in 0..frame.width() {
                if let Some(k) = pick.phantom_at(x, y)
                    && let Some(v) = hits.get_mut(k)
                {
                    v.push((x, y));
                }
            }
        }
        hits.into_iter()
            .map(|v| v.get(v.len() / 2).copied())
            .collect()
    }

    /// Whether the trace of the current view has finished.
    pub fn trace_finished(&self) -> bool {
        self.trace
            .as_ref()
            .is_some_and(|t| t.job.is_none() && t.tiles_done == t.tiles_total)
    }
}

/// Moves finished tiles from the job into the image.
fn drain(t: &mut Trace) {
    let Some(job) = &t.job else { return };
    while let Ok(tile) = job.tiles.try_recv() {
        t.image.blit(&tile);
        t.tiles_done += 1;
    }
    if job.is_finished()
        && let Some(job) = t.job.take()
        && let Some(img) = job.wait()
    {
        t.image = img;
        t.tiles_done = t.tiles_total;
    }
}

/// Applies an edit's visible effect to a render snapshot, for previews while a slider
/// is being dragged (the edit itself is applied on release).
fn preview_edit(scene: &mut RenderScene, edit: &Edit) {
    match edit {
        Edit::SetTransform(id, t) => {
            for i in scene.instances.iter_mut().filter(|i| i.part == *id) {
                i.transform = *t;
            }
        }
        Edit::SetMaterial(id, m) => {
            for i in scene.instances.iter_mut().filter(|i| i.part == *id) {
                let texture = i.texture;
                i.material = m.clone();
                i.texture = texture;
            }
        }
        Edit::SetLight(k, light) => {
            if let Some(l) = scene.lights.get_mut(*k) {
                *l = light.clone();
            }
        }
        Edit::SetAmbient(a) => scene.ambient = *a,
        Edit::SetBackground(c) => scene.background = *c,
        // Applied at once (a click on a swatch), never previewed.
        Edit::SetLdrawColor(..) => {}
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use konstrukt_mesh::StandardPart;

    fn cube() -> PartSource {
        PartSource::Standard(StandardPart::Cube)
    }

    fn editor(recovery: Option<RecoverySlot>) -> Editor {
        let assets = Assets::new(crate::parts::parts_dir().expect("the standard parts"));
        Editor::new(Scene::default(), assets, None, recovery)
    }

    #[test]
    fn ldraw_bricks_take_palette_colours_undoably() {
        let mut ed = editor(None);
        let palette = ed.palette().to_vec();
        let group = |code: u32| palette.iter().find(|s| s.code == code).map(|s| s.group);
        assert_eq!(group(4), Some("Solid"), "red");
        assert_eq!(group(47), Some("Transparent"), "trans-clear");
        assert_eq!(group(383), Some("Chrome"), "chrome silver");
        assert_eq!(group(16), None, "the main colour is not a swatch");
        // Every colour of the starter library's LDConfig.ldr, read here line by line,
        // is a swatch, once.
        let config = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../assets/ldraw/LDConfig.ldr"
        ))
        .expect("LDConfig.ldr");
        let codes: Vec<u32> = config
            .lines()
            .filter(|l| l.trim_start().starts_with("0 !COLOUR"))
            .filter_map(|l| {
                let w: Vec<&str> = l.split_whitespace().collect();
                let at = w.iter().position(|&t| t == "CODE")?;
                w.get(at + 1)?.parse().ok()
            })
            .filter(|&c| c != 16 && c != 24)
            .collect();
        assert!(codes.len() > 150, "{} colours", codes.len());
        assert_eq!(palette.len(), codes.len());
        for code in &codes {
            assert!(group(*code).is_some(), "colour {code} is in the palette");
        }
        // A brick from the library by name, in the palette's red.
        let red = NextPart {
            ldraw_color: Some(4),
            ..NextPart::default()
        };
        ed.load_part(Path::new("3001.dat"), &red);
        assert_eq!(ed.status().error(), None);
        let code = |ed: &Editor| match &ed.scene().parts[0].source {
            PartSource::Ldraw(p) => p.color,
            other => panic!("not LDraw: {other:?}"),
        };
        assert_eq!(code(&ed), 4);
        let red_material = ed.scene().parts[0].material.clone();
        // Trans-clear glass: the code and the material change together, and undo
        // brings both back.
        ed.set_ldraw_color(0, 47);
        assert_eq!(code(&ed), 47);
        assert!(ed.scene().parts[0].material.transparency > 0.3);
        ed.undo();
        assert_eq!(code(&ed), 4);
        assert_eq!(ed.scene().parts[0].material, red_material);
    }

    #[test]
    fn a_model_with_missing_parts_names_them_in_the_chosen_language() {
        let dir = temp_dir("missing-parts");
        let model = dir.join("two.ldr");
        std::fs::write(
            &model,
            "0 Two\n1 4 0 0 0 1 0 0 0 1 0 0 0 1 3001.dat\n1 4 0 -24 0 1 0 0 0 1 0 0 0 1 nosuch.dat\n",
        )
        .expect("written");
        for (lang, words) in [
            (Lang::En, "1 file was not found"),
            (Lang::Ru, "не найден 1 файл"),
        ] {
            let mut ed = editor(None);
            ed.set_lang(lang);
            ed.open_file(&model);
            let error = ed.status().error().expect("a warning").to_owned();
            assert!(error.contains(words), "{error}");
            assert!(
                error.contains("nosuch.dat") && error.contains("two.ldr"),
                "{error}"
            );
            assert_eq!(
                ed.scene().parts.len(),
                2,
                "the missing part stays, as a marker"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("konstrukt-editor-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    #[test]
    fn a_failed_command_shows_its_error_until_a_command_succeeds() {
        let dir = temp_dir("status");
        let mut ed = editor(None);
        assert_eq!(ed.status(), &Status::default());

        let flat = NextPart {
            scale: Vec3::new(1.0, 0.0, 1.0),
            ..NextPart::default()
        };
        ed.add_part(cube(), &flat);
        assert_eq!(ed.status().error(), Some("the scale must be positive"));
        assert!(
            ed.scene().parts.is_empty(),
            "a failed command changes nothing"
        );

        // The first part goes straight to the origin: a success clears the error.
        ed.add_part(cube(), &NextPart::default());
        assert_eq!(ed.scene().parts.len(), 1);
        assert_eq!(ed.status().error(), None);

        // The second part shows its phantoms, and the status line says how many.
        ed.add_part(cube(), &NextPart::default());
        let places = ed.placing().expect("placing the second cube");
        let expected = format!("{places} places to attach: click one, Esc cancels");
        assert_eq!(ed.status().message(), Some(expected.as_str()));
        ed.cancel_placement();

        // Nothing drawn yet: the export fails, naming why, and the message stays.
        ed.export_png(&dir.join("view.png"));
        assert_eq!(ed.status().error(), Some("the view is empty"));
        assert_eq!(ed.status().message(), Some(expected.as_str()));

        let missing = dir.join("missing.json");
        ed.open_file(&missing);
        let error = ed.status().error().expect("an error").to_owned();
        assert!(error.contains("missing.json"), "{error}");
        assert_eq!(ed.scene().parts.len(), 1, "the open scene stays");

        let file = dir.join("castle.json");
        ed.save_as(&file);
        let saved = format!("saved {}", file.display());
        assert_eq!(ed.status().error(), None);
        assert_eq!(ed.status().message(), Some(saved.as_str()));
        assert!(!ed.is_dirty());
        assert_eq!(ed.title(), "konstrukt — castle");
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn the_last_sessions_work_is_offered_and_kept_until_it_is_answered() {
        let dir = temp_dir("recovery");
        let base = dir.join("state/recovery.json");
        let castle = dir.join("castle.json");
        // A killed session left one cube, opened from castle.json.
        {
            let slot = RecoverySlot::claim(&base).expect("slot");
            let mut killed = editor(None);
            killed.add_part(cube(), &NextPart::default());
            slot.save(killed.scene(), Some(&castle))
                .expect("recovery file");
        }
        let left = std::fs::read(&base).expect("the recovery file");

        let mut ed = editor(RecoverySlot::claim(&base));
        let offer = ed.recovery_offer().expect("an offer").clone();
        assert_eq!(offer.file, base);
        assert_eq!(offer.source.as_deref(), Some(castle.as_path()));
        // While it is offered, this session's own work neither overwrites nor removes it.
        ed.add_light();
        assert!(ed.is_dirty());
        std::thread::sleep(RECOVERY_DELAY);
        ed.tick();
        ed.save_as(&dir.join("other.json"));
        assert_eq!(std::fs::read(&base).expect("kept"), left);

        ed.recover();
        assert!(ed.recovery_offer().is_none());
        assert_eq!(ed.scene().parts.len(), 1);
        assert!(ed.is_dirty(), "recovered work is unsaved");
        assert_eq!(ed.title(), "konstrukt — castle *");
        assert_eq!(ed.status().message(), Some("recovered unsaved work"));
        // A clean exit after that removes the file.
        ed.shutdown(false);
        assert!(!base.exists());

        // Discard removes the file and keeps the scene; a crash keeps a file.
        {
            let slot = RecoverySlot::claim(&base).expect("slot");
            slot.save(&Scene::default(), None).expect("recovery file");
        }
        let mut ed = editor(RecoverySlot::claim(&base));
        assert_eq!(ed.recovery_offer().map(|o| o.source.clone()), Some(None));
        ed.discard_recovery();
        assert!(ed.recovery_offer().is_none() && !base.exists());
        ed.add_light();
        std::thread::sleep(RECOVERY_DELAY);
        ed.tick();
        assert!(
            base.exists(),
            "unanswered no more, unsaved work is kept again"
        );
        ed.shutdown(true);
        assert!(base.exists());
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    /// R turns a 1×2 brick being placed on a 2×4 brick: its phantoms follow at once
    /// (along the 2×4 the 1×2 has 5 places in each of 2 rows, overhanging by a stud at
    /// either end; across it 3 in each of 4 columns; as many underneath as on top), and
    /// a half turn gives the first set back.
    #[test]
    fn turning_the_next_part_finds_its_phantoms_again() {
        let mut ed = editor(None);
        let mut next = NextPart::default();
        ed.load_part(Path::new("3001.dat"), &next);
        assert_eq!(ed.scene().parts.len(), 1);
        ed.load_part(Path::new("3004.dat"), &next);
        let count = |ed: &Editor| ed.placing.as_ref().map(|p| p.phantoms.len());
        let along = count(&ed).expect("placing");
        ed.turn_next_part(&mut next);
        assert_eq!(next.rotation.y, 90.0);
        let across = count(&ed).expect("still placing");
        assert_eq!(along, 2 * 5 * 2, "along, on top and underneath");
        assert_eq!(across, 2 * 3 * 4, "across");
        ed.turn_next_part(&mut next);
        assert_eq!(next.rotation.y, 180.0);
        assert_eq!(
            count(&ed),
            Some(along),
            "a half turn of a 1×2 is the same set"
        );
        ed.turn_next_part(&mut next);
        ed.turn_next_part(&mut next);
        assert_eq!(next.rotation.y, 0.0);
    }

    /// Places a cube through the first phantom offered (the first one at the origin).
    fn place_cube(ed: &mut Editor) -> PartId {
        let before = ed.scene().parts.len();
        ed.add_part(cube(), &NextPart::default());
        if ed.placing().is_some() {
            ed.place_phantom(0);
        }
        assert_eq!(ed.scene().parts.len(), before + 1, "{:?}", ed.status());
        ed.scene().parts[before].id
    }

    /// Three cubes in steps 1, 2 and 3 (0, 1, 2 from 0), each placed into a step
    /// inserted after the last.
    fn three_steps() -> (Editor, [PartId; 3]) {
        let mut ed = editor(None);
        let a = place_cube(&mut ed);
        ed.set_step(Some(0));
        ed.insert_step();
        assert_eq!(ed.current_step(), Some(1));
        let b = place_cube(&mut ed);
        ed.insert_step();
        let c = place_cube(&mut ed);
        let steps: Vec<u32> = ed.scene().parts.iter().map(|p| p.step).collect();
        assert_eq!(steps, vec![0, 1, 2], "each placed into the current step");
        (ed, [a, b, c])
    }

    #[test]
    fn the_current_step_stays_in_bounds_and_page_keys_walk_it() {
        let (mut ed, [a, ..]) = three_steps();
        assert_eq!(ed.step_count(), 3);
        ed.set_step(Some(10));
        assert_eq!(ed.current_step(), Some(2), "at most the last");
        ed.set_step(None);
        let mut walked = Vec::new();
        for _ in 0..4 {
            ed.previous_step();
            walked.push(ed.current_step());
        }
        assert_eq!(walked, vec![Some(2), Some(1), Some(0), Some(0)], "Page Up");
        walked.clear();
        for _ in 0..4 {
            ed.next_step();
            walked.push(ed.current_step());
        }
        assert_eq!(walked, vec![Some(1), Some(2), None, None], "Page Down");

        // At the first step only the first cube shows: phantoms attach to it alone,
        // and the part placed goes into that step.
        ed.add_part(cube(), &NextPart::default());
        let everywhere = ed.placing().expect("placing");
        ed.set_step(Some(0));
        let on_first = ed.placing().expect("still placing");
        assert!(
            on_first > 0 && on_first < everywhere,
            "{on_first} of {everywhere}"
        );
        let parents: HashSet<PartId> = ed
            .placing
            .as_ref()
            .map(|p| {
                p.phantoms
                    .iter()
                    .flat_map(|ph| ph.attachments.iter().map(|x| x.parent))
                    .collect()
            })
            .unwrap_or_default();
        assert_eq!(parents, HashSet::from([a]));
        ed.place_phantom(0);
        assert_eq!(ed.scene().parts.last().map(|p| p.step), Some(0));
        // Undoing the parts that made the later steps brings the current one back in
        // bounds (after the cube of step 3 goes, step 3 stays, empty, while current).
        ed.set_step(Some(2));
        for _ in 0..3 {
            ed.undo();
        }
        assert_eq!(ed.current_step(), Some(0), "{:?}", ed.status());
    }

    #[test]
    fn parts_move_between_steps_undoably_and_the_steps_are_saved() {
        let dir = temp_dir("steps");
        let (mut ed, [a, b, c]) = three_steps();
        let step_of = |ed: &Editor, id| ed.scene().part(id).map(|p| p.step);
        ed.select(Some(c));
        ed.set_step(Some(0));
        ed.move_selected_to(StepMove::Current);
        assert_eq!(step_of(&ed, c), Some(0));
        ed.undo();
        assert_eq!(step_of(&ed, c), Some(2));
        ed.redo();
        assert_eq!(step_of(&ed, c), Some(0));
        ed.move_selected_to(StepMove::Earlier);
        assert_eq!(step_of(&ed, c), Some(0), "nothing before the first step");
        ed.move_selected_to(StepMove::Later);
        ed.move_selected_to(StepMove::Later);
        assert_eq!(step_of(&ed, c), Some(2));

        // Deleting step 2 puts its cube into step 1; undo brings the step back.
        ed.set_step(Some(1));
        ed.delete_step();
        assert_eq!(ed.current_step(), Some(0));
        assert_eq!((step_of(&ed, b), step_of(&ed, c)), (Some(0), Some(1)));
        ed.undo();
        assert_eq!((step_of(&ed, b), step_of(&ed, c)), (Some(1), Some(2)));

        let file = dir.join("steps.json");
        ed.save_as(&file);
        assert_eq!(ed.status().error(), None);
        let mut again = editor(None);
        again.open_file(&file);
        assert_eq!(again.status().error(), None);
        let steps: Vec<u32> = again.scene().parts.iter().map(|p| p.step).collect();
        assert_eq!(steps, vec![0, 1, 2]);
        assert_eq!((again.current_step(), again.step_count()), (None, 3));
        assert_eq!(step_of(&again, a), Some(0));
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn automatic_steps_are_one_undoable_edit() {
        let mut ed = editor(None);
        for _ in 0..3 {
            place_cube(&mut ed);
        }
        assert_eq!(ed.step_count(), 1, "placed at all steps: into the last");
        ed.auto_steps(1);
        assert_eq!(ed.status().error(), None);
        assert_eq!(ed.step_count(), 3, "one cube a step");
        assert_eq!(ed.current_step(), Some(0));
        ed.undo();
        assert_eq!(ed.step_count(), 1);
        assert_eq!(ed.current_step(), Some(0));
        ed.redo();
        assert_eq!(ed.step_count(), 3);
    }

    #[test]
    fn the_design_view_is_drawn_again_only_when_something_changed() {
        let mut ed = editor(None);
        let a = place_cube(&mut ed);
        place_cube(&mut ed);
        let first = ed.draw(160, 120, None).to_vec();
        assert_eq!(ed.design_draws, 1);
        assert_eq!(ed.draw(160, 120, None), &first[..], "shown again as it was");
        assert_eq!(ed.design_draws, 1, "not rasterized again");
        // Each change draws once more, and the picture is what a fresh editor draws.
        ed.select(Some(a));
        let selected = ed.draw(160, 120, None).to_vec();
        assert_eq!(ed.design_draws, 2);
        assert_ne!(selected, first, "the selection is outlined");
        ed.move_camera(|c| {
            c.turn(0.3, 0.0);
            true
        });
        ed.draw(160, 120, None);
        ed.draw(160, 120, None);
        assert_eq!(ed.design_draws, 3);
        ed.draw(80, 60, None);
        assert_eq!(ed.design_draws, 4, "a new size");
        place_cube(&mut ed);
        let edited = ed.draw(80, 60, None).to_vec();
        assert_eq!(ed.design_draws, 5, "an edit");
        ed.design_key = None;
        assert_eq!(ed.draw(80, 60, None), &edited[..], "the same as drawn anew");
        // While a part is being placed its phantoms follow the cursor: every frame.
        ed.add_part(cube(), &NextPart::default());
        assert!(ed.placing().is_some());
        ed.draw(80, 60, None);
        ed.draw(80, 60, None);
        assert_eq!(ed.design_draws, 8);
    }

    #[test]
    fn a_step_shows_earlier_parts_faded_hides_later_ones_and_outlines_its_own() {
        let (mut ed, _) = three_steps();
        let outlined = |px: &[u8]| {
            px.chunks_exact(4)
                .filter(|p| p[..3] == crate::instructions::OUTLINE)
                .count()
        };
        ed.set_step(None);
        let all = ed.draw(160, 120, None).to_vec();
        assert_eq!(outlined(&all), 0, "all steps: nothing outlined");
        ed.set_step(Some(0));
        let first = ed.draw(160, 120, None).to_vec();
        ed.set_step(Some(1));
        let second = ed.draw(160, 120, None).to_vec();
        assert!(outlined(&first) > 20 && outlined(&second) > 20);
        let background = |px: &[u8]| px.chunks_exact(4).filter(|p| p[..3] == all[..3]).count();
        assert!(
            background(&first) > background(&second) && background(&second) > background(&all),
            "later steps show more"
        );
    }

    #[test]
    fn a_sub_assemblys_own_steps_are_walked_and_edited_on_their_own() {
        let dir = temp_dir("levels");
        // The model: a plate, then (step 2) the tower twice. The tower: a brick, then
        // (its step 2) two bricks on it.
        let model = dir.join("towers.mpd");
        std::fs::write(
            &model,
            "0 FILE main.ldr\n0 Towers\n1 1 0 0 0 1 0 0 0 1 0 0 0 1 3034.dat\n0 STEP\n\
             1 16 -30 -8 0 1 0 0 0 1 0 0 0 1 tower.ldr\n\
             1 16 30 -8 0 1 0 0 0 1 0 0 0 1 tower.ldr\n0 STEP\n\
             0 FILE tower.ldr\n0 Tower\n1 4 0 0 0 1 0 0 0 1 0 0 0 1 3003.dat\n0 STEP\n\
             1 14 0 -24 0 1 0 0 0 1 0 0 0 1 3003.dat\n\
             1 14 0 -48 0 1 0 0 0 1 0 0 0 1 3003.dat\n0 STEP\n",
        )
        .expect("written");
        let mut ed = editor(None);
        ed.open_file(&model);
        assert_eq!(ed.status().error(), None);
        assert_eq!(ed.scene().parts.len(), 7);
        let levels = ed.levels();
        assert_eq!(levels.len(), 2, "the model and the tower once: {levels:?}");
        assert_eq!(ed.step_count(), 2, "the model's steps");
        let tower = levels[1].0;
        assert!(tower.is_some());
        let model_camera = ed.scene().camera;
        ed.set_level(tower);
        assert_eq!((ed.level(), ed.current_step()), (tower, None));
        assert!(
            ed.scene().camera.position.distance(model_camera.position) > 1.0,
            "the camera frames the tower"
        );
        assert_eq!(ed.step_count(), 2, "the tower's own steps");
        // At the tower's first step: one brick shows, outlined; at its second, three.
        let outlined = |px: &[u8]| {
            px.chunks_exact(4)
                .filter(|p| p[..3] == crate::instructions::OUTLINE)
                .count()
        };
        ed.set_step(Some(0));
        let (rs, new) = ed.view_scene().expect("the view");
        assert_eq!((rs.instances.len(), new.len()), (1, 1));
        assert!(outlined(ed.draw(160, 120, None)) > 0);
        ed.next_step();
        let (rs, new) = ed.view_scene().expect("the view");
        assert_eq!((rs.instances.len(), new.len()), (3, 2));
        ed.next_step();
        assert_eq!(
            ed.current_step(),
            None,
            "after the last: all the tower's steps"
        );
        let (rs, new) = ed.view_scene().expect("the view");
        assert_eq!(
            (rs.instances.len(), new.len()),
            (3, 0),
            "the tower on its own"
        );

        // A top brick of the tower moved to its first step, undoably; the plate, not
        // in the tower, is not moved.
        let top = ed.scene().parts[3].id;
        assert_eq!(ed.scene().parts[3].group, tower);
        ed.select(Some(top));
        ed.set_step(Some(1));
        ed.move_selected_to(StepMove::Earlier);
        assert_eq!(ed.scene().parts[3].step, 0);
        ed.undo();
        assert_eq!(ed.scene().parts[3].step, 1);
        let plate = ed.scene().parts[0].id;
        ed.select(Some(plate));
        ed.move_selected_to(StepMove::Later);
        assert_eq!(ed.scene().parts[0].step, 0, "outside the level");

        // A step inserted into the tower before its second: the model keeps its two.
        ed.set_step(Some(0));
        ed.insert_step();
        assert_eq!((ed.current_step(), ed.step_count()), (Some(1), 3));
        ed.set_level(None);
        assert_eq!(ed.step_count(), 2);
        assert_eq!(
            ed.scene().camera,
            model_camera,
            "back where the model was seen from"
        );
        ed.undo();
        ed.set_level(tower);
        assert_eq!(ed.step_count(), 2);

        // Placing a part walks the model's steps again.
        ed.add_part(cube(), &NextPart::default());
        assert_eq!(ed.level(), None);
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    /// Two bricks stacked, in two steps.
    const TWO_BRICKS: &str = "0 Two\n1 4 0 0 0 1 0 0 0 1 0 0 0 1 3001.dat\n0 STEP\n1 1 0 -24 0 1 0 0 0 1 0 0 0 1 3001.dat\n";

    /// Ticks `ed` until its instruction book has ended.
    fn wait_for_book(ed: &mut Editor) {
        let start = Instant::now();
        while !ed.tick() {
            assert!(
                start.elapsed() < Duration::from_secs(300),
                "the book never ended"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Asserts that the book the editor writes of its scene is the bytes `konstrukt
    /// instructions MODEL -o BOOK.pdf` writes (both written into `dir`).
    fn books_agree(ed: &mut Editor, model: &Path, dir: &Path) {
        let from_editor = dir.join("editor.pdf");
        ed.write_book(&from_editor);
        wait_for_book(ed);
        assert_eq!(ed.status().error(), None);
        let from_cli = dir.join("cli.pdf");
        let words = ["konstrukt", "instructions"].map(std::ffi::OsString::from);
        let words = words
            .into_iter()
            .chain([model.into(), "-o".into(), from_cli.clone().into()]);
        let cli = <crate::cli::Cli as clap::Parser>::try_parse_from(words).expect("parses");
        let Some(crate::cli::Command::Instructions(args)) = cli.command else {
            panic!("not the instructions command");
        };
        crate::instructions::run(&args).expect("the command line's book");
        assert!(
            std::fs::read(&from_editor).expect("the editor's book")
                == std::fs::read(&from_cli).expect("the command line's book"),
            "the two books differ"
        );
    }

    #[test]
    fn an_edited_models_book_is_the_book_of_the_saved_file() {
        let dir = temp_dir("edited");
        let model = dir.join("two.ldr");
        std::fs::write(&model, TWO_BRICKS).expect("written");
        let mut ed = editor(None);
        ed.open_file(&model);
        let yellow = NextPart {
            ldraw_color: Some(14),
            ..NextPart::default()
        };
        ed.load_part(Path::new("3003.dat"), &yellow);
        assert!(ed.placing().is_some_and(|n| n > 3), "{:?}", ed.status());
        ed.place_phantom(3);
        assert!(ed.save(), "{:?}", ed.status());
        books_agree(&mut ed, &model, &dir);
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn the_instruction_book_is_written_in_the_background() {
        let dir = temp_dir("book");
        let (mut ed, _) = three_steps();
        let book = dir.join("book.pdf");
        ed.write_book(&book);
        assert!(ed.book_progress().is_some());
        ed.write_book(&book);
        assert_eq!(
            ed.status().error(),
            Some("an instruction book is being written already")
        );
        wait_for_book(&mut ed);
        assert_eq!(ed.book_progress(), None);
        // The cover, a page a step, the bill of materials.
        let said = format!("instruction book written: 5 pages, {}", book.display());
        assert_eq!(
            (ed.status().error(), ed.status().message()),
            (None, Some(said.as_str()))
        );
        let pdf = std::fs::read(&book).expect("the book");
        assert!(pdf.starts_with(b"%PDF"));

        // An LDraw model with steps of its own: the editor's book is the bytes
        // `konstrukt instructions MODEL -o BOOK.pdf` writes.
        let model = dir.join("two.ldr");
        std::fs::write(&model, TWO_BRICKS).expect("written");
        ed.open_file(&model);
        books_agree(&mut ed, &model, &dir);

        let cancelled = dir.join("cancelled.pdf");
        ed.write_book(&cancelled);
        ed.cancel_book();
        wait_for_book(&mut ed);
        assert_eq!(
            ed.status().message(),
            Some("the instruction book was cancelled; nothing was written")
        );
        assert!(!cancelled.exists());

        let nowhere = dir.join("no such folder/book.pdf");
        ed.write_book(&nowhere);
        let error = ed.status().error().expect("an error").to_owned();
        assert!(
            error.contains("no such folder") && !error.contains('\n'),
            "{error}"
        );
        assert!(ed.book_progress().is_none());
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
