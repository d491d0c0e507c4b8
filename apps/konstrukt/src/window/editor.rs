//! The editor's document state as the window sees it: the document with its history,
//! its file, the selection, the part being placed with its phantoms, the design view's
//! rasterizer and the render view's background trace.
//!
//! Everything here calls into the crates: edits go through `konstrukt_scene::Document`,
//! phantoms come from `konstrukt_scene::Snapper`, pixels from `konstrukt_raster` and
//! `konstrukt_trace`. What stays here is the glue a window needs: caching per state,
//! deferring previews until the mouse is released, and the trace's life cycle.

use super::Startup;
use super::panels::UiState;
use super::recovery::RecoverySlot;
use anyhow::{Context as _, Result};
use konstrukt_math::glam::Vec3;
use konstrukt_math::{Camera, Color, Transform};
use konstrukt_mesh::Mesh;
use konstrukt_raster::{MAX_SAMPLES_PER_SIDE, Rasterizer, RenderSettings, Shading};
use konstrukt_scene::{
    Assets, Document, Edit, Light, Material, NewPart, Overlay, OverlayPhantom, PartId, PartSource,
    Phantom, Pick, RenderScene, Scene, Snapper,
};
use konstrukt_trace::{BvhCache, GeometrySettings, Image, RenderJob, RenderOptions};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long the view must be still before a trace starts.
const STILL_BEFORE_TRACE: Duration = Duration::from_millis(300);
/// The background of both views.
const BACKGROUND: Color = Color::rgb(0.36, 0.40, 0.48);
/// How soon after an edit unsaved work is written to the recovery file: edits in quick
/// succession share one write, and a kill loses at most this much work.
const RECOVERY_DELAY: Duration = Duration::from_millis(500);

/// Which view is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The z-buffer design view.
    Design,
    /// The ray-traced render, refined in tiles while nothing changes.
    Render,
}

/// The part the user is about to place, with the places it can go.
struct Placing {
    new: NewPart,
    material: Material,
    mesh: Arc<Mesh>,
    phantoms: Vec<Phantom>,
    hovered: Option<usize>,
}

/// A trace in progress or finished, for one state of the scene and one view size.
struct Trace {
    job: Option<RenderJob>,
    image: Image,
    tiles_done: usize,
    tiles_total: usize,
    key: (u64, u32, u32),
}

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
    raster: Rasterizer,
    /// What the last design frame showed (for picking), as (revision, camera revision).
    pixels: Vec<u8>,
    placing: Option<Placing>,
    hover: Option<(f32, f32)>,
    /// The selected part.
    pub selected: Option<PartId>,
    /// Which view is shown.
    pub mode: Mode,
    /// Design-view shading.
    pub shading: Shading,
    /// Supersampling, N×N (1, 2 or 4).
    pub ssaa: u32,
    trace: Option<Trace>,
    bvh_cache: BvhCache,
    last_change: Instant,
    /// When the scene last changed by an edit.
    edited_at: Instant,
    /// This editor's recovery file (none if no slot could be had).
    recovery: Option<RecoverySlot>,
    /// The revision last written to the recovery file.
    recovered_revision: Option<u64>,
    /// The last frame's time.
    pub frame_time: Duration,
    /// Frames drawn since the start.
    pub frames: u64,
    view_size: (u32, u32),
    last_error: Option<String>,
}

impl Editor {
    /// Opens the startup scene (a file, the demo, or an empty scene). A recovery file
    /// left by a killed session is offered through `ui`.
    pub fn open(startup: &Startup, ui: &mut UiState) -> Result<Self> {
        // Every mesh and texture is loaded now, so that a broken scene fails at the
        // start with one line naming the scene, the part and the file.
        let (scene, assets, path) = match (&startup.scene, startup.demo) {
            (Some(path), _) => {
                let (scene, assets) = crate::scene_cmds::open(path)?;
                (scene, assets, Some(path.clone()))
            }
            (None, demo) => {
                let mut assets = Assets::new(crate::parts::parts_dir()?);
                let scene = if demo {
                    crate::demo::demo_scene(&mut assets)?
                } else {
                    Scene::default()
                };
                RenderScene::from_scene(&scene, &mut assets)?;
                (scene, assets, None)
            }
        };
        let recovery = super::recovery::base_path().and_then(|b| RecoverySlot::claim(&b));
        ui.offer_recovery = recovery.as_ref().and_then(RecoverySlot::left_behind);
        ui.offer_source = ui
            .offer_recovery
            .as_deref()
            .and_then(super::recovery::source_of);
        let now = Instant::now();
        Ok(Self {
            doc: Document::new(scene),
            assets,
            path,
            revision: 0,
            saved_revision: 0,
            camera_revision: 0,
            render_cache: None,
            snapper_cache: None,
            raster: Rasterizer::new(),
            pixels: Vec::new(),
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
            recovered_revision: None,
            frame_time: Duration::ZERO,
            frames: 0,
            view_size: (0, 0),
            last_error: None,
        })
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
            .unwrap_or_else(|| self.scene().name.clone());
        format!("konstrukt — {name}{star}")
    }

    /// The scene as it is now.
    pub fn scene(&self) -> &Scene {
        self.doc.scene()
    }

    /// The camera, for moving it (not an edit: it is not undone).
    pub fn camera_mut(&mut self) -> &mut Camera {
        self.doc.camera_mut()
    }

    /// Called after the camera moved: a trace in progress is stale.
    pub fn camera_moved(&mut self) {
        self.camera_revision += 1;
        self.changed();
    }

    fn changed(&mut self) {
        self.last_change = Instant::now();
        if let Some(t) = self.trace.take()
            && let Some(job) = t.job
        {
            job.cancel();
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
    pub fn apply(&mut self, edit: Edit, ui: &mut UiState) -> Option<PartId> {
        match self.doc.apply(edit, &mut self.assets) {
            Ok(id) => {
                self.after_edit();
                ui.error = None;
                id
            }
            Err(e) => {
                ui.error = Some(e.to_string());
                None
            }
        }
    }

    fn after_edit(&mut self) {
        self.revision += 1;
        self.edited_at = Instant::now();
        self.changed();
        if let Some(id) = self.selected
            && self.doc.scene().part(id).is_none()
        {
            self.selected = None;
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
    pub fn add_part(
        &mut self,
        source: PartSource,
        degrees: Vec3,
        scale: Vec3,
        color: Color,
        ui: &mut UiState,
    ) {
        if let Err(e) = self.try_add_part(source, degrees, scale, color, ui) {
            ui.error = Some(format!("{e:#}"));
        }
    }

    fn try_add_part(
        &mut self,
        source: PartSource,
        degrees: Vec3,
        scale: Vec3,
        color: Color,
        ui: &mut UiState,
    ) -> Result<()> {
        anyhow::ensure!(
            scale.is_finite() && scale.cmpgt(Vec3::ZERO).all(),
            "the scale must be positive"
        );
        let mesh = self.assets.mesh(&source)?;
        let rotation = Transform::from_euler_degrees(Vec3::ZERO, degrees, Vec3::ONE).rotation;
        let new = NewPart {
            source,
            rotation,
            scale,
        };
        let material = Material {
            color,
            ..Material::default()
        };
        if self.doc.scene().parts.is_empty() {
            let id = self.apply(Edit::place(&new, None, material), ui);
            self.selected = id;
            self.placing = None;
            return Ok(());
        }
        let phantoms = {
            let rev = self.revision;
            let _ = self.snapper()?;
            let (r, snapper) = self.snapper_cache.as_ref().context("snapper")?;
            debug_assert_eq!(*r, rev);
            snapper.phantoms(&mut self.assets, &new)?
        };
        if phantoms.is_empty() {
            ui.error = Some("there is no free place for this part to attach".into());
            self.placing = None;
            return Ok(());
        }
        ui.error = None;
        ui.message = Some(format!(
            "{} places to attach: click one, Esc cancels",
            phantoms.len()
        ));
        self.placing = Some(Placing {
            new,
            material,
            mesh,
            phantoms,
            hovered: None,
        });
        self.changed();
        Ok(())
    }

    /// Starts placing a part loaded from an OBJ file (the Load field, or a dropped file).
    pub fn load_part(&mut self, path: &Path, ui: &mut UiState) {
        let source = PartSource::File(std::path::absolute(path).unwrap_or_else(|_| path.into()));
        let (deg, scale, color) = (ui.new_rotation, ui.new_scale, ui.new_color);
        self.add_part(source, deg, scale, color, ui);
    }

    /// Leaves placement mode.
    pub fn cancel_placement(&mut self) {
        if self.placing.take().is_some() {
            self.changed();
        }
    }

    /// Deletes the selected part.
    pub fn delete_selected(&mut self, ui: &mut UiState) {
        if let Some(id) = self.selected {
            self.apply(Edit::Delete(id), ui);
            self.selected = None;
        }
    }

    /// The cursor is over view pixel `at` (or outside the view).
    pub fn hover(&mut self, at: Option<(f32, f32)>) {
        self.hover = at;
    }

    /// A left click at view pixel `(x, y)`: places the highlighted phantom, or selects
    /// the part under the cursor.
    pub fn click(&mut self, x: f32, y: f32, ui: &mut UiState) {
        let pick: &dyn Pick = self.raster.frame();
        let (px, py) = (x as u32, y as u32);
        if let Some(placing) = &self.placing {
            if let Some(k) = pick.phantom_at(px, py) {
                let phantom = placing.phantoms[k].clone();
                let (new, material) = (placing.new.clone(), placing.material.clone());
                let id = self.apply(Edit::place(&new, Some(&phantom), material), ui);
                if id.is_some() {
                    self.selected = id;
                    self.placing = None;
                    ui.message = Some("placed".into());
                }
            }
            return;
        }
        self.selected = pick.part_at(px, py);
        self.changed();
    }

    /// Saves to the scene's file, or asks for one.
    pub fn save(&mut self, ui: &mut UiState) {
        match self.path.clone() {
            Some(path) => self.save_as(&path, ui),
            None => ui.save_dialog = Some("scene.json".into()),
        }
    }

    /// Saves to `path` (atomically) and makes it the scene's file. The scene takes the
    /// file's name; the edit history is kept.
    pub fn save_as(&mut self, path: &Path, ui: &mut UiState) {
        let mut scene = self.doc.scene().clone();
        if let Some(stem) = path.file_stem() {
            scene.name = stem.to_string_lossy().into_owned();
        }
        match scene.save(path) {
            Ok(()) => {
                self.path = Some(path.into());
                self.saved_revision = self.revision;
                ui.error = None;
                ui.message = Some(format!("saved {}", path.display()));
                // The last session's work, while still offered, is not this one's to
                // remove.
                if ui.offer_recovery.is_none() {
                    self.clear_recovery();
                }
            }
            Err(e) => ui.error = Some(e.to_string()),
        }
    }

    /// Opens a scene file; on error the current scene stays as it is.
    pub fn open_file(&mut self, path: &Path, ui: &mut UiState) {
        let result = crate::scene_cmds::open(path).map(|(scene, assets)| {
            self.assets = assets;
            scene
        });
        match result {
            Ok(scene) => self.replace_scene(scene, Some(path.into()), ui),
            Err(e) => ui.error = Some(format!("{e:#}")),
        }
    }

    fn replace_scene(&mut self, scene: Scene, path: Option<PathBuf>, ui: &mut UiState) {
        self.doc = Document::new(scene);
        self.path = path;
        self.revision += 1;
        self.saved_revision = self.revision;
        self.selected = None;
        self.placing = None;
        self.changed();
        ui.error = None;
        ui.message = Some(format!("opened {}", self.scene().name));
    }

    /// Brings back the scene from the recovery file; work on a named scene file
    /// (`source`) saves back to it.
    pub fn recover(&mut self, path: &Path, source: Option<PathBuf>, ui: &mut UiState) {
        match Scene::load(path) {
            Ok(scene) => {
                self.replace_scene(scene, source, ui);
                // Recovered work is unsaved until the user saves it.
                self.saved_revision = self.revision.wrapping_sub(1);
                ui.message = Some("recovered unsaved work".into());
            }
            Err(e) => ui.error = Some(e.to_string()),
        }
    }

    /// Writes the current view as a PNG (what is shown, at the view's size).
    pub fn export_png(&mut self, path: &Path, ui: &mut UiState) {
        let (w, h) = self.view_size;
        let result = if w == 0 || h == 0 {
            Err(anyhow::anyhow!("the view is empty"))
        } else {
            crate::output::write_png(path, w, h, &self.pixels)
        };
        match result {
            Ok(()) => ui.message = Some(format!("exported {}", path.display())),
            Err(e) => ui.error = Some(format!("{e:#}")),
        }
    }

    /// Switches between the design view and the ray-traced render.
    pub fn set_mode(&mut self, mode: Mode) {
        if self.mode != mode {
            self.mode = mode;
            self.changed();
        }
    }

    /// Draws the 3D view at `w × h` and returns its RGBA8 pixels.
    pub fn draw(&mut self, w: u32, h: u32, ui: &UiState) -> &[u8] {
        self.view_size = (w, h);
        if let Err(e) = self.draw_inner(w, h, ui) {
            // A broken file under the scene (deleted texture, say): show the message.
            self.pixels.clear();
            self.pixels.resize(w as usize * h as usize * 4, 40);
            self.last_error = Some(format!("{e:#}"));
        }
        &self.pixels
    }

    fn draw_inner(&mut self, w: u32, h: u32, ui: &UiState) -> Result<()> {
        let preview = ui.preview.clone();
        let revision = self.revision;
        let tracing = self.mode == Mode::Render && self.placing.is_none() && preview.is_none();
        if tracing {
            let key = (revision ^ (self.camera_revision << 32), w, h);
            if let Some(t) = self.trace.as_mut().filter(|t| t.key == key) {
                drain(t);
                self.pixels.clone_from(&t.image.rgba);
                return Ok(());
            }
            if self.last_change.elapsed() >= STILL_BEFORE_TRACE {
                self.draw_design(w, h, None)?;
                self.start_trace(key, w, h)?;
                return Ok(());
            }
        }
        self.draw_design(w, h, preview.as_ref())
    }

    fn draw_design(&mut self, w: u32, h: u32, preview: Option<&Edit>) -> Result<()> {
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
        let settings = RenderSettings {
            background: BACKGROUND,
            ..RenderSettings::new(w, h)
                .with_ssaa(ssaa)
                .with_shading(self.shading)
        };
        let mut scene = self.render_scene()?.clone();
        if let Some(edit) = preview {
            preview_edit(&mut scene, edit);
        }
        let frame = self.raster.render(&scene, &overlay, &settings);
        self.pixels.clear();
        self.pixels.extend_from_slice(frame.rgba());
        Ok(())
    }

    fn start_trace(&mut self, key: (u64, u32, u32), w: u32, h: u32) -> Result<()> {
        let scene = self.render_scene()?.clone();
        let accel = Arc::new(self.bvh_cache.build(&scene, &GeometrySettings::default()));
        let mut options = RenderOptions::new(w, h);
        options.ssaa = self.ssaa;
        options.adaptive = self.ssaa > 1;
        options.shade.background = BACKGROUND;
        let tiles_total = options.tiles().len();
        // Until tiles arrive, the design view stands in for them.
        let image = Image {
            width: w,
            height: h,
            rgba: self.pixels.clone(),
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

    /// Periodic work between frames: the recovery file.
    pub fn tick(&mut self, ui: &mut UiState) {
        // The recovery file of the last session is not overwritten while it is offered.
        if ui.offer_recovery.is_some() {
            return;
        }
        let pending = self.is_dirty() && self.recovered_revision != Some(self.revision);
        if pending && self.edited_at.elapsed() >= RECOVERY_DELAY {
            self.recovered_revision = Some(self.revision);
            if let Some(slot) = &self.recovery {
                // Best effort: a failed recovery write must not disturb the user.
                let _ = slot.save(self.doc.scene(), self.path.as_deref());
            }
        }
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
    pub fn clear_recovery(&self) {
        if let Some(slot) = &self.recovery {
            slot.clear();
        }
    }

    /// Stops background work before the process exits; a clean exit leaves no recovery
    /// file behind.
    pub fn shutdown(mut self, keep_recovery: bool) {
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

    /// Adds a white light above and in front of the model.
    pub fn add_light(&mut self, ui: &mut UiState) {
        let b = self.render_scene().map(|r| r.bounds()).ok();
        let pos = match b {
            Some(b) if !b.is_empty() => b.center() + Vec3::new(2.0, 4.0, 3.0) + b.size(),
            _ => Vec3::new(3.0, 6.0, 4.0),
        };
        self.apply(Edit::AddLight(Light::white(pos)), ui);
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

    /// The last drawing error, if any (shown in the status bar).
    pub fn take_error(&mut self) -> Option<String> {
        self.last_error.take()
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
        _ => {}
    }
}
