//! The egui panels: catalog and settings on the left, parts and parameters on the
//! right, a status bar below; the central panel is left empty for the 3D view.
//!
//! Widgets never change the scene directly. A slider or colour picker being dragged
//! sets a *preview* edit that the view shows at once; the edit is applied (and so
//! becomes one undo step) when the mouse button is released.
//!
//! The panels read the editor (its scene, status line and recovery offer) and call its
//! commands; what they keep themselves is only what a person is in the middle of
//! typing or choosing, in [`UiState`].

use super::browser::Browser;
use super::editor::{Editor, MAX_PER_STEP, StepMove};
use super::i18n::{Lang, tr};
use super::state::{Mode, NextPart, SWATCH_GROUPS, Swatch, ViewRect};
use konstrukt_math::Color;
use konstrukt_math::glam::Vec3;
use konstrukt_mesh::StandardPart;
use konstrukt_raster::Shading;
use konstrukt_scene::{Edit, Material, PartId, PartSource};
use std::path::PathBuf;

/// What the panels remember between frames (dialogs, text fields, the new part).
#[derive(Debug)]
pub struct UiState {
    /// The 3D view's rectangle in window pixels, as last laid out.
    pub view: ViewRect,
    /// The Open dialog's path field, while it is open.
    pub open_dialog: Option<String>,
    /// The Save dialog's path field, while it is open.
    pub save_dialog: Option<String>,
    /// The Export dialog's path field, while it is open.
    pub export_dialog: Option<String>,
    /// The instruction book dialog's path field, while it is open.
    pub book_dialog: Option<String>,
    /// The most parts in an automatic step (1 to [`MAX_PER_STEP`]).
    pub max_per_step: u32,
    /// The "unsaved changes" question before quitting.
    pub confirm_quit: bool,
    /// Set when the user confirmed quitting.
    pub quit_now: bool,
    /// The standard part the Add button adds.
    pub catalog: StandardPart,
    /// Rotation, scale and colour of the next part.
    pub next_part: NextPart,
    /// The Load part path field.
    pub load_path: String,
    /// The texture path field of the selected part.
    pub texture_path: String,
    /// An edit shown but not yet applied (a drag in progress).
    pub preview: Option<Edit>,
    /// Rectangles of named widgets in window pixels, for `KONSTRUKT_UI_LAYOUT`.
    pub layout: Vec<(String, egui::Rect)>,
    /// The parts browser.
    pub browser: Browser,
}

impl Default for UiState {
    fn default() -> Self {
        Self {
            view: ViewRect::default(),
            open_dialog: None,
            save_dialog: None,
            export_dialog: None,
            book_dialog: None,
            max_per_step: MAX_PER_STEP,
            confirm_quit: false,
            quit_now: false,
            catalog: StandardPart::Cube,
            next_part: NextPart::default(),
            load_path: String::new(),
            texture_path: String::new(),
            preview: None,
            browser: Browser::default(),
            layout: Vec::new(),
        }
    }
}

impl UiState {
    fn record(&mut self, name: impl Into<String>, r: &egui::Response) {
        self.layout.push((name.into(), r.rect));
    }
}

/// Saves to the scene's file, or opens the Save dialog when it has none.
pub fn save(editor: &mut Editor, state: &mut UiState) {
    if !editor.save() {
        state.save_dialog = Some("scene.json".into());
    }
}

/// Lays out every panel and returns the rectangle left for the 3D view, in points.
pub fn show(ui: &mut egui::Ui, editor: &mut Editor, state: &mut UiState) -> egui::Rect {
    state.layout.clear();
    status_bar(ui, editor, state);
    egui::Panel::left("catalog")
        .default_size(230.0)
        .show_inside(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| left_panel(ui, editor, state));
        });
    egui::Panel::right("parts")
        .default_size(250.0)
        .show_inside(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| right_panel(ui, editor, state));
        });
    let rect = egui::CentralPanel::no_frame()
        .show_inside(ui, |ui| ui.max_rect())
        .inner;
    dialogs(ui.ctx(), editor, state);

    // A preview becomes an edit once no button is held (drag released, value typed).
    let released = !ui.ctx().input(|i| i.pointer.any_down());
    if released && let Some(edit) = state.preview.take() {
        editor.apply(edit);
    }
    rect
}

fn status_bar(ui: &mut egui::Ui, editor: &mut Editor, state: &mut UiState) {
    egui::Panel::bottom("status").show_inside(ui, |ui| {
        ui.horizontal(|ui| {
            let lang = editor.lang();
            let mode = lang.tr(match editor.mode() {
                Mode::Design => "mode-design",
                Mode::Render => "mode-render",
            });
            let parts = tr!(lang, "status-parts", n = editor.scene().parts.len());
            let triangles = tr!(lang, "status-triangles", n = editor.triangles());
            let ms = format!("{:.1}", editor.frame_time.as_secs_f64() * 1000.0);
            ui.label(tr!(
                lang,
                "status-line",
                mode = mode,
                parts = parts,
                triangles = triangles,
                ms = ms
            ));
            // The render's tiles, the instruction book's pages.
            let bar = |ui: &mut egui::Ui, (done, all): (usize, usize), key| {
                ui.separator();
                ui.add(
                    egui::ProgressBar::new(done as f32 / all.max(1) as f32)
                        .desired_width(130.0)
                        .text(tr!(lang, key, done = done, all = all)),
                );
            };
            if let Some(tiles) = editor.progress() {
                bar(ui, tiles, "status-tiles");
            }
            if let Some(pages) = editor.book_progress() {
                bar(ui, pages, "book-pages");
                let cancel = ui.small_button(lang.tr("cancel"));
                state.record("book_cancel", &cancel);
                if cancel.clicked() {
                    editor.cancel_book();
                }
            }
            ui.separator();
            let status = editor.status();
            if let Some(e) = status.error() {
                ui.colored_label(egui::Color32::from_rgb(255, 120, 110), e);
            } else if let Some(m) = status.message() {
                ui.label(m);
            }
        });
    });
}

fn left_panel(ui: &mut egui::Ui, editor: &mut Editor, state: &mut UiState) {
    let lang = editor.lang();
    let mut palette_rects = Vec::new();
    let open = egui::CollapsingHeader::new(lang.tr("browser-heading"))
        .id_salt("browser")
        .default_open(false)
        .show(ui, |ui| {
            let shown = super::browser::show(ui, editor, &mut state.browser, &state.next_part);
            // The LDraw colours sit with the LDraw parts, so that finding a part and
            // its colour is one place.
            new_part_palette(ui, editor, &mut state.next_part, &mut palette_rects);
            shown
        });
    // The window test and the browser trial pick colours by these names.
    for (name, rect) in palette_rects {
        state.layout.push((format!("next_{name}"), rect));
    }
    state.record("browser", &open.header_response);
    if let Some((search, first)) = &open.body_returned {
        state.record("browser_search", search);
        if let Some(first) = first {
            state.record("browser_first", first);
        }
    }
    ui.separator();
    ui.heading(lang.tr("load-heading"));
    ui.horizontal(|ui| {
        let field = ui.add(
            egui::TextEdit::singleline(&mut state.load_path)
                .hint_text(lang.tr("load-hint"))
                .desired_width(140.0),
        );
        state.record("load_path", &field);
        let load = ui.button(lang.tr("load"));
        state.record("load", &load);
        let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if (load.clicked() || enter) && !state.load_path.trim().is_empty() {
            let path = PathBuf::from(state.load_path.trim());
            editor.load_part(&path, &state.next_part);
        }
    });
    ui.label(lang.tr("load-help"));
    ui.separator();

    ui.heading(lang.tr("standard-heading"));
    for p in StandardPart::ALL {
        let r = ui.radio_value(&mut state.catalog, p, lang.tr(part_text(p)));
        state.record(part_key(p), &r);
    }
    let add = ui.button(lang.tr("add"));
    state.record("add", &add);
    if add.clicked() {
        editor.add_part(PartSource::Standard(state.catalog), &state.next_part);
    }
    if editor.placing().is_some() && ui.button(lang.tr("cancel-placing")).clicked() {
        editor.cancel_placement();
    }
    ui.label(lang.tr("new-part"));
    let turn = ui.button(lang.tr("turn-part"));
    state.record("turn", &turn);
    if turn.clicked() {
        editor.turn_next_part(&mut state.next_part);
    }
    let fit = ui.checkbox(&mut state.next_part.turn_to_fit, lang.tr("turn-to-fit"));
    state.record("turn_to_fit", &fit);
    if fit.changed() {
        editor.refresh_placing(&state.next_part);
    }
    let next = &mut state.next_part;
    vec3_row(ui, &lang.tr("rotation"), &mut next.rotation, 1.0);
    vec3_row(ui, &lang.tr("scale"), &mut next.scale, 0.05);
    next.scale = next.scale.max(Vec3::splat(0.01));
    ui.horizontal(|ui| {
        ui.label(lang.tr("colour"));
        let before = next.color;
        color_edit(ui, &mut next.color);
        if next.color != before {
            // A freely picked colour: an LDraw part gets it as a direct colour.
            next.ldraw_color = None;
        }
        if let Some(code) = next.ldraw_color {
            ui.label(tr!(lang, "ldraw-code", code = code));
        }
    });
    ui.separator();

    ui.heading(lang.tr("lights-heading"));
    let lights = editor.scene().lights.clone();
    for (k, light) in lights.iter().enumerate() {
        let mut l = match &state.preview {
            Some(Edit::SetLight(i, p)) if *i == k => p.clone(),
            _ => light.clone(),
        };
        let before = l.clone();
        let mut remove = false;
        ui.horizontal(|ui| {
            ui.label(tr!(lang, "light", n = k));
            color_edit(ui, &mut l.color);
            ui.add(
                egui::DragValue::new(&mut l.intensity)
                    .range(0.0..=10.0)
                    .speed(0.02),
            );
            remove = ui.small_button(lang.tr("remove")).clicked();
        });
        vec3_row(ui, &lang.tr("light-at"), &mut l.position, 0.1);
        if remove {
            editor.apply(Edit::RemoveLight(k));
            return;
        }
        if l != before {
            state.preview = Some(Edit::SetLight(k, l));
        }
    }
    let add_light = ui.button(lang.tr("add-light"));
    state.record("add_light", &add_light);
    if add_light.clicked() {
        editor.add_light();
    }
    ui.separator();

    ui.heading(lang.tr("ambient-heading"));
    let mut ambient = match &state.preview {
        Some(Edit::SetAmbient(a)) => *a,
        _ => editor.scene().ambient,
    };
    if ui.add(egui::Slider::new(&mut ambient, 0.0..=1.0)).changed() {
        state.preview = Some(Edit::SetAmbient(ambient));
    }
    ui.horizontal(|ui| {
        ui.label(lang.tr("background"));
        let mut background = match &state.preview {
            Some(Edit::SetBackground(c)) => *c,
            _ => editor.scene().background,
        };
        let before = background;
        color_edit(ui, &mut background);
        if background != before {
            state.preview = Some(Edit::SetBackground(background));
        }
    });
    ui.separator();

    ui.heading(lang.tr("view-heading"));
    let mut render = editor.mode() == Mode::Render;
    let toggle = ui.toggle_value(&mut render, lang.tr("render"));
    state.record("render", &toggle);
    if toggle.changed() {
        editor.set_mode(if render { Mode::Render } else { Mode::Design });
    }
    ui.label(lang.tr("anti-aliasing"));
    ui.horizontal(|ui| {
        let mut ssaa = editor.ssaa();
        ui.radio_value(&mut ssaa, 1, "1×");
        ui.radio_value(&mut ssaa, 2, "2×2");
        ui.radio_value(&mut ssaa, 4, "4×4");
        editor.set_ssaa(ssaa);
    });
    ui.horizontal(|ui| {
        let mut shading = editor.shading();
        ui.radio_value(&mut shading, Shading::Gouraud, lang.tr("shading-gouraud"));
        ui.radio_value(&mut shading, Shading::Flat, lang.tr("shading-flat"));
        editor.set_shading(shading);
    });
    ui.horizontal(|ui| {
        ui.label(lang.tr("language"));
        let mut chosen = lang;
        let combo = egui::ComboBox::from_id_salt("language")
            .selected_text(chosen.native_name())
            .show_ui(ui, |ui| {
                for l in Lang::ALL {
                    ui.selectable_value(&mut chosen, l, l.native_name());
                }
            });
        state.record("language", &combo.response);
        if chosen != lang {
            editor.set_lang(chosen);
        }
    });
}

/// The parts list as a tree: the model's own parts, then each group (an LDraw
/// submodel instance) with its parts and the groups placed in it.
struct PartsTree {
    /// Parts by group (`None`: the model itself), as (id, name) in scene order.
    parts: std::collections::HashMap<Option<u32>, Vec<(PartId, String)>>,
    /// Child groups of each group.
    groups: std::collections::HashMap<Option<u32>, Vec<u32>>,
    names: Vec<String>,
}

impl PartsTree {
    fn of(scene: &konstrukt_scene::Scene, lang: Lang) -> Self {
        let mut parts: std::collections::HashMap<Option<u32>, Vec<(PartId, String)>> =
            Default::default();
        for p in &scene.parts {
            parts
                .entry(p.group)
                .or_default()
                .push((p.id, shown_name(lang, &p.name)));
        }
        let mut groups: std::collections::HashMap<Option<u32>, Vec<u32>> = Default::default();
        for (i, g) in scene.groups.iter().enumerate() {
            groups.entry(g.parent).or_default().push(i as u32);
        }
        let names = scene.groups.iter().map(|g| g.name.clone()).collect();
        Self {
            parts,
            groups,
            names,
        }
    }

    fn show(&self, ui: &mut egui::Ui, editor: &mut Editor, group: Option<u32>) {
        // Only the rows in sight are laid out; the others are space of a row's height
        // (a model of 3,000 parts spent a third of each frame in this list).
        let mut row: Option<f32> = None;
        let mut skipped = 0.0;
        for (id, name) in self.parts.get(&group).into_iter().flatten() {
            if let Some(h) = row {
                let top = ui.cursor().top() + skipped;
                let clip = ui.clip_rect();
                if top + h < clip.top() || top > clip.bottom() {
                    skipped += h;
                    continue;
                }
            }
            if skipped > 0.0 {
                ui.add_space(skipped);
                skipped = 0.0;
            }
            let response = ui.selectable_label(editor.selected() == Some(*id), name);
            row.get_or_insert(response.rect.height() + ui.spacing().item_spacing.y);
            if response.clicked() {
                editor.select(Some(*id));
            }
        }
        if skipped > 0.0 {
            // The last row has no spacing after it.
            ui.add_space(skipped - ui.spacing().item_spacing.y);
        }
        for &child in self.groups.get(&group).into_iter().flatten() {
            let name = self.names.get(child as usize).map_or("", String::as_str);
            egui::CollapsingHeader::new(name)
                .id_salt(("group", child))
                .default_open(false)
                .show(ui, |ui| self.show(ui, editor, Some(child)));
        }
    }
}

fn right_panel(ui: &mut egui::Ui, editor: &mut Editor, state: &mut UiState) {
    let lang = editor.lang();
    ui.heading(lang.tr("parts-heading"));
    let tree = PartsTree::of(editor.scene(), lang);
    egui::ScrollArea::vertical()
        .id_salt("part list")
        .max_height(180.0)
        .show(ui, |ui| tree.show(ui, editor, None));
    let delete = ui.add_enabled(
        editor.selected().is_some(),
        egui::Button::new(lang.tr("delete")),
    );
    state.record("delete", &delete);
    if delete.clicked() {
        editor.delete_selected();
    }
    ui.separator();
    steps_section(ui, editor, state);
    ui.separator();

    let Some(id) = editor.selected() else {
        ui.label(lang.tr("select-hint"));
        return;
    };
    let Some(part) = editor.scene().part(id).cloned() else {
        return;
    };
    ui.heading(lang.tr("parameters-heading"));
    let mut t = match &state.preview {
        Some(Edit::SetTransform(p, t)) if *p == id => *t,
        _ => part.transform,
    };
    let before = t;
    // + 0 writes -0 as 0.
    let mut degrees = t.euler_degrees() + Vec3::ZERO;
    let deg_before = degrees;
    vec3_row(ui, &lang.tr("position"), &mut t.translation, 0.05);
    vec3_row(ui, &lang.tr("rotation"), &mut degrees, 1.0);
    let scale_before = t.scale;
    vec3_row(ui, &lang.tr("scale"), &mut t.scale, 0.02);
    // At least 0.01 either way: a mirrored part (an LDraw placement) keeps its sign.
    t.scale = Vec3::select(
        t.scale.cmplt(Vec3::ZERO),
        t.scale.min(Vec3::splat(-0.01)),
        t.scale.max(Vec3::splat(0.01)),
    );
    if t.scale != scale_before
        && let Some(l) = t.linear
    {
        // A whole linear part (mirror, shear) scales with the fields.
        t.linear = Some(l * konstrukt_math::glam::Mat3::from_diagonal(t.scale / scale_before));
    }
    if degrees != deg_before {
        t.set_euler_degrees(degrees);
    }
    if t != before && t.is_valid() {
        state.preview = Some(Edit::SetTransform(id, t));
    }
    ui.separator();

    let mut m: Material = match &state.preview {
        Some(Edit::SetMaterial(p, m)) if *p == id => m.clone(),
        _ => part.material.clone(),
    };
    let m_before = m.clone();
    ui.heading(lang.tr("texture-heading"));
    ui.label(
        m.texture
            .as_deref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| lang.tr("texture-none")),
    );
    ui.horizontal(|ui| {
        ui.add(
            egui::TextEdit::singleline(&mut state.texture_path)
                .hint_text(lang.tr("texture-hint"))
                .desired_width(130.0),
        );
        if ui.button(lang.tr("choose")).clicked() && !state.texture_path.trim().is_empty() {
            let p = PathBuf::from(state.texture_path.trim());
            let p = std::path::absolute(&p).unwrap_or(p);
            match konstrukt_mesh::Texture::load(&p) {
                Ok(_) => m.texture = Some(p),
                Err(e) => editor.set_error(super::errors::describe_error(lang, &e)),
            }
        }
        if ui.button(lang.tr("remove")).clicked() {
            m.texture = None;
        }
    });
    ui.separator();
    ui.heading(lang.tr("colour"));
    color_edit(ui, &mut m.color);
    if let PartSource::Ldraw(l) = &part.source {
        let (id, current) = (part.id, l.color);
        ui.label(match konstrukt_ldraw::direct(current) {
            Some(([r, g, b], _)) => {
                let hex = format!("{r:02X}{g:02X}{b:02X}");
                tr!(lang, "ldraw-direct-colour", hex = hex)
            }
            None => tr!(lang, "ldraw-colour", code = current),
        });
        if let (Some(code), _) = ldraw_palette(
            ui,
            lang,
            "selection palette",
            editor.palette(),
            Some(current),
        ) && code != current
        {
            editor.set_ldraw_color(id, code);
        }
    }
    ui.separator();
    ui.heading(lang.tr("material-heading"));
    egui::Grid::new("material").num_columns(2).show(ui, |ui| {
        ui.label(lang.tr("specular"));
        ui.add(egui::Slider::new(&mut m.specular, 0.0..=1.0));
        ui.end_row();
        ui.label(lang.tr("shininess"));
        ui.add(egui::Slider::new(&mut m.shininess, 1.0..=256.0).logarithmic(true));
        ui.end_row();
        ui.label(lang.tr("reflectivity"));
        ui.add(egui::Slider::new(&mut m.reflectivity, 0.0..=1.0));
        ui.end_row();
        ui.label(lang.tr("transparency"));
        ui.add(egui::Slider::new(&mut m.transparency, 0.0..=1.0));
        ui.end_row();
        ui.label(lang.tr("refraction"));
        ui.add(egui::Slider::new(&mut m.ior, 1.0..=3.0));
        ui.end_row();
    });
    if m != m_before {
        state.preview = Some(Edit::SetMaterial(id, m));
    }
}

/// The building steps: the current step (buttons, a slider whose last place is "all
/// steps"), inserting and deleting a step, moving the selected part, automatic steps
/// and the instruction book.
fn steps_section(ui: &mut egui::Ui, editor: &mut Editor, state: &mut UiState) {
    let lang = editor.lang();
    ui.heading(lang.tr("steps-heading"));
    let levels = editor.levels();
    if levels.len() > 1 {
        // Whose steps: the model's, or a sub-assembly's (shown on its own).
        ui.horizontal(|ui| {
            ui.label(lang.tr("steps-level"));
            let mut level = editor.level();
            let name = |l: &(Option<u32>, String)| match l.0 {
                None => lang.tr("steps-level-model"),
                Some(_) => l.1.clone(),
            };
            let shown = levels
                .iter()
                .find(|l| l.0 == level)
                .map_or_else(String::new, name);
            let combo = egui::ComboBox::from_id_salt("step_level")
                .selected_text(shown)
                .truncate()
                .show_ui(ui, |ui| {
                    for l in &levels {
                        ui.selectable_value(&mut level, l.0, name(l));
                    }
                });
            state.record("step_level", &combo.response);
            if level != editor.level() {
                editor.set_level(level);
            }
        });
    }
    let n = editor.step_count();
    let current = editor.current_step();
    ui.horizontal(|ui| {
        let prev = ui.add_enabled(current != Some(0), egui::Button::new("◀"));
        state.record("step_prev", &prev);
        if prev.clicked() {
            editor.previous_step();
        }
        let text = match current {
            Some(k) => tr!(lang, "step-of", k = k + 1, n = n),
            None => tr!(lang, "steps-all", n = n),
        };
        let label = ui.label(text);
        state.record("step_label", &label);
        let next = ui.add_enabled(current.is_some(), egui::Button::new("▶"));
        state.record("step_next", &next);
        if next.clicked() {
            editor.next_step();
        }
    });
    // Places 1..=n are the steps, n + 1 is "all steps".
    let mut place = current.map_or(n + 1, |k| k + 1);
    let slider = ui.add(egui::Slider::new(&mut place, 1..=n + 1).show_value(false));
    state.record("step_slider", &slider);
    if slider.changed() {
        editor.set_step((place <= n).then(|| place - 1));
    }
    ui.label(lang.tr("steps-keys"));
    ui.horizontal(|ui| {
        let insert = ui.button(lang.tr("step-insert"));
        state.record("step_insert", &insert);
        if insert.clicked() {
            editor.insert_step();
        }
        let delete = ui.add_enabled(
            editor.can_delete_step(),
            egui::Button::new(lang.tr("step-delete")),
        );
        state.record("step_delete", &delete);
        if delete.clicked() {
            editor.delete_step();
        }
    });
    let selected = editor.selected().is_some();
    ui.label(lang.tr("step-move"));
    ui.horizontal_wrapped(|ui| {
        for (name, key, to, enabled) in [
            (
                "step_move_here",
                "step-move-here",
                StepMove::Current,
                current.is_some(),
            ),
            (
                "step_move_earlier",
                "step-move-earlier",
                StepMove::Earlier,
                true,
            ),
            ("step_move_later", "step-move-later", StepMove::Later, true),
        ] {
            let b = ui.add_enabled(selected && enabled, egui::Button::new(lang.tr(key)));
            state.record(name, &b);
            if b.clicked() {
                editor.move_selected_to(to);
            }
        }
    });
    ui.horizontal(|ui| {
        let auto = ui.button(lang.tr("steps-auto"));
        state.record("auto_steps", &auto);
        let max = ui.add(egui::DragValue::new(&mut state.max_per_step).range(1..=MAX_PER_STEP));
        state.record("auto_steps_max", &max);
        ui.label(lang.tr("steps-auto-max"));
        if auto.clicked() {
            editor.auto_steps(state.max_per_step);
        }
    });
    let book = ui.add_enabled(
        editor.book_progress().is_none(),
        egui::Button::new(lang.tr("book")),
    );
    state.record("book", &book);
    if book.clicked() {
        state.book_dialog = Some("book.pdf".into());
    }
}

fn dialogs(ctx: &egui::Context, editor: &mut Editor, state: &mut UiState) {
    let lang = editor.lang();
    let dialog = |field, title, action| path_dialog(ctx, lang, title, action, field);
    if let Some(path) = dialog(&mut state.open_dialog, "open-title", "open") {
        editor.open_file(&path);
    }
    if let Some(path) = dialog(&mut state.save_dialog, "save-title", "save") {
        editor.save_as(&path);
    }
    if let Some(path) = dialog(&mut state.export_dialog, "export-title", "export") {
        editor.export_png(&path);
    }
    if let Some(path) = dialog(&mut state.book_dialog, "book-title", "book-write") {
        editor.write_book(&path);
    }
    if let Some(offer) = editor.recovery_offer().cloned() {
        // The title is the window's id: it stays the same in every language.
        egui::Window::new(lang.tr("recover-title"))
            .id(egui::Id::new("recover dialog"))
            .collapsible(false)
            .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
            .show(ctx, |ui| {
                ui.label(lang.tr("recover-crashed"));
                let path = offer.file.display().to_string();
                match &offer.source {
                    Some(scene) => {
                        let scene = scene.display().to_string();
                        ui.label(tr!(lang, "recover-kept-scene", scene = scene, path = path))
                    }
                    None => ui.label(tr!(lang, "recover-kept", path = path)),
                };
                ui.horizontal(|ui| {
                    let recover = ui.button(lang.tr("recover"));
                    let discard = ui.button(lang.tr("discard"));
                    state.record("recover", &recover);
                    state.record("discard", &discard);
                    if recover.clicked() {
                        editor.recover();
                    }
                    if discard.clicked() {
                        editor.discard_recovery();
                    }
                });
            });
    }
    if state.confirm_quit {
        egui::Window::new(lang.tr("quit-title"))
            .id(egui::Id::new("quit dialog"))
            .collapsible(false)
            .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
            .show(ctx, |ui| {
                ui.label(lang.tr("quit-unsaved"));
                ui.horizontal(|ui| {
                    if ui.button(lang.tr("save")).clicked() {
                        save(editor, state);
                        state.confirm_quit = false;
                        state.quit_now = !editor.is_dirty();
                    }
                    if ui.button(lang.tr("quit")).clicked() {
                        state.quit_now = true;
                    }
                    if ui.button(lang.tr("cancel")).clicked() {
                        state.confirm_quit = false;
                    }
                });
            });
    }
}

/// A window with a path field, an action button and Cancel, shown while `field` holds
/// the path being typed; `title` and `action` are message keys. Returns the path when
/// the action is chosen (button or Enter); the dialog then closes, as it does on
/// Cancel or Escape.
fn path_dialog(
    ctx: &egui::Context,
    lang: Lang,
    title: &'static str,
    action: &'static str,
    field: &mut Option<String>,
) -> Option<PathBuf> {
    let mut path = field.take()?;
    let mut keep = true;
    let mut chosen = None;
    let window = egui::Window::new(lang.tr(title)).id(egui::Id::new(title));
    window.collapsible(false).show(ctx, |ui| {
        ui.text_edit_singleline(&mut path).request_focus();
        let enter = ui.input(|i| i.key_pressed(egui::Key::Enter));
        ui.horizontal(|ui| {
            if ui.button(lang.tr(action)).clicked() || enter {
                chosen = Some(PathBuf::from(path.trim()));
                keep = false;
            }
            if ui.button(lang.tr("cancel")).clicked()
                || ui.input(|i| i.key_pressed(egui::Key::Escape))
            {
                keep = false;
            }
        });
    });
    if keep {
        *field = Some(path);
    }
    chosen
}

fn part_key(p: StandardPart) -> &'static str {
    match p {
        StandardPart::Cube => "part_cube",
        StandardPart::Cylinder => "part_cylinder",
        StandardPart::Pyramid => "part_pyramid",
        StandardPart::Cone => "part_cone",
        StandardPart::Sphere => "part_sphere",
    }
}

/// A part's name as the list shows it: the names the program gives ("Cube 3", the
/// standard part and the id) in the chosen language; names from a file or typed by
/// the user as they are.
pub fn shown_name(lang: Lang, name: &str) -> String {
    for p in StandardPart::ALL {
        if let Some(id) = name
            .strip_prefix(p.display_name())
            .and_then(|rest| rest.strip_prefix(' '))
            .filter(|id| !id.is_empty() && id.chars().all(|c| c.is_ascii_digit()))
        {
            return format!("{} {id}", lang.tr(part_text(p)));
        }
    }
    name.to_string()
}

/// The message key of a standard part's name.
fn part_text(p: StandardPart) -> &'static str {
    match p {
        StandardPart::Cube => "part-cube",
        StandardPart::Cylinder => "part-cylinder",
        StandardPart::Pyramid => "part-pyramid",
        StandardPart::Cone => "part-cone",
        StandardPart::Sphere => "part-sphere",
    }
}

fn vec3_row(ui: &mut egui::Ui, label: &str, v: &mut Vec3, speed: f64) {
    ui.horizontal(|ui| {
        ui.label(label);
        for (axis, c) in ["X", "Y", "Z"].iter().zip([&mut v.x, &mut v.y, &mut v.z]) {
            ui.add(
                egui::DragValue::new(c)
                    .speed(speed)
                    .prefix(format!("{axis} ")),
            );
        }
    });
}

/// The colours a child reaches for most, always one click away above the whole palette:
/// white, black, red, blue, yellow, green, the two bluish greys, tan, reddish brown,
/// orange, and the transparent clear, red and light blue.
const COMMON_COLOURS: [u32; 14] = [15, 0, 4, 1, 14, 2, 71, 72, 19, 70, 25, 47, 36, 43];

/// The new part's LDraw colour: a row of the common colours, then the whole palette.
/// Where each swatch is goes into `rects`.
fn new_part_palette(
    ui: &mut egui::Ui,
    editor: &mut Editor,
    next: &mut NextPart,
    rects: &mut Vec<(String, egui::Rect)>,
) {
    let lang = editor.lang();
    let swatches = editor.palette().to_vec();
    let mut picked = None;
    ui.horizontal_wrapped(|ui| {
        ui.spacing_mut().item_spacing = egui::vec2(2.0, 2.0);
        ui.label(lang.tr("palette-common"));
        for code in COMMON_COLOURS {
            if let Some(s) = swatches.iter().find(|s| s.code == code) {
                let r = swatch_button(ui, s, next.ldraw_color == Some(code));
                rects.push((format!("swatch_{code}"), r.rect));
                if r.clicked() {
                    picked = Some(code);
                }
            }
        }
    });
    let (code, all) = ldraw_palette(ui, lang, "new part palette", &swatches, next.ldraw_color);
    // A swatch in the common row is found there first.
    let common: Vec<String> = rects.iter().map(|(n, _)| n.clone()).collect();
    rects.extend(all.into_iter().filter(|(n, _)| !common.contains(n)));
    if let Some(code) = picked.or(code) {
        next.ldraw_color = Some(code);
        if let Some(s) = swatches.iter().find(|s| s.code == code) {
            next.color = Color::from_rgb8([s.rgba[0], s.rgba[1], s.rgba[2]]);
        }
    }
}

/// One colour swatch, named in its tooltip; outlined when `selected`.
fn swatch_button(ui: &mut egui::Ui, s: &Swatch, selected: bool) -> egui::Response {
    let [r, g, b, a] = s.rgba;
    let fill = egui::Color32::from_rgba_unmultiplied(r, g, b, a.max(96));
    let mut button = egui::Button::new("")
        .fill(fill)
        .min_size(egui::vec2(14.0, 14.0));
    if selected {
        button = button.stroke(egui::Stroke::new(2.0, egui::Color32::WHITE));
    }
    let name = s.name.replace('_', " ");
    ui.add(button).on_hover_text(format!("{name} ({})", s.code))
}

/// A colour button. konstrukt writes colour values to pixels without a gamma curve, so
/// the picker edits the bytes that will be shown.
/// The LDraw palette: one small swatch per colour, grouped by finish, each named in
/// its tooltip; `selected` is outlined. Returns the code of a swatch clicked, and where
/// the header (`palette`) and each swatch shown (`swatch_<code>`) are.
fn ldraw_palette(
    ui: &mut egui::Ui,
    lang: Lang,
    id: &str,
    swatches: &[Swatch],
    selected: Option<u32>,
) -> (Option<u32>, Vec<(String, egui::Rect)>) {
    let mut clicked = None;
    let mut rects = Vec::new();
    let header = egui::CollapsingHeader::new(lang.tr("palette"))
        .id_salt(id)
        .default_open(false)
        .show(ui, |ui| {
            for group in SWATCH_GROUPS {
                let in_group: Vec<&Swatch> = swatches.iter().filter(|s| s.group == group).collect();
                if in_group.is_empty() {
                    continue;
                }
                ui.label(lang.tr(&format!("finish-{}", group.to_lowercase())));
                ui.horizontal_wrapped(|ui| {
                    ui.spacing_mut().item_spacing = egui::vec2(2.0, 2.0);
                    for s in in_group {
                        let r = swatch_button(ui, s, selected == Some(s.code));
                        rects.push((format!("swatch_{}", s.code), r.rect));
                        if r.clicked() {
                            clicked = Some(s.code);
                        }
                    }
                });
            }
        });
    rects.push(("palette".into(), header.header_response.rect));
    (clicked, rects)
}

fn color_edit(ui: &mut egui::Ui, c: &mut Color) {
    let mut rgb = c.to_rgb8();
    if ui.color_edit_button_srgb(&mut rgb).changed() {
        *c = Color::from_rgb8(rgb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parts list of a big model lays out only the rows in sight, and the list is
    /// as tall as if it laid out every row (so scrolling reaches them all).
    #[test]
    fn the_parts_list_lays_out_only_the_rows_in_sight() {
        use konstrukt_mesh::StandardPart;
        use konstrukt_scene::{Part, PartId, PartSource, Scene};
        let list = |n: u64, scroll: f32| {
            let mut scene = Scene::default();
            for i in 0..n {
                scene.parts.push(Part {
                    id: i as PartId,
                    name: format!("Cube {i}"),
                    source: PartSource::Standard(StandardPart::Cube),
                    transform: Default::default(),
                    material: Default::default(),
                    group: None,
                    step: 0,
                });
            }
            let assets = konstrukt_scene::Assets::new(crate::parts::parts_dir().expect("parts"));
            let mut editor = Editor::new(scene, assets, None, None);
            let tree = PartsTree::of(editor.scene(), Lang::En);
            let ctx = egui::Context::default();
            let (mut height, mut labels) = (0.0, 0);
            for _ in 0..2 {
                let out = ctx.run_ui(egui::RawInput::default(), |ui| {
                    let area = egui::ScrollArea::vertical()
                        .id_salt("part list")
                        .max_height(180.0)
                        .vertical_scroll_offset(scroll)
                        .show(ui, |ui| tree.show(ui, &mut editor, None));
                    height = area.content_size.y;
                });
                labels = out
                    .shapes
                    .iter()
                    .filter(|s| matches!(s.shape, egui::epaint::Shape::Text(_)))
                    .count();
            }
            (height, labels)
        };
        // Every row laid out, the same widgets in the same scroll area.
        let full = |n: u64| {
            let ctx = egui::Context::default();
            let mut height = 0.0;
            for _ in 0..2 {
                let _ = ctx.run_ui(egui::RawInput::default(), |ui| {
                    let area = egui::ScrollArea::vertical()
                        .id_salt("part list")
                        .max_height(180.0)
                        .show(ui, |ui| {
                            for i in 0..n {
                                let _ = ui.selectable_label(false, format!("Cube {i}"));
                            }
                        });
                    height = area.content_size.y;
                });
            }
            height
        };
        let (h2000, shown) = list(2000, 0.0);
        let (h2000_scrolled, shown_scrolled) = list(2000, 20_000.0);
        assert_eq!(h2000, full(2000));
        assert_eq!(h2000_scrolled, h2000);
        assert_eq!(list(5, 0.0).0, full(5));
        assert!((1..=20).contains(&shown), "{shown} rows laid out");
        assert!(
            (1..=21).contains(&shown_scrolled),
            "{shown_scrolled} rows laid out"
        );
    }

    #[test]
    fn the_names_the_program_gives_are_shown_in_the_chosen_language() {
        assert_eq!(shown_name(Lang::Ru, "Cube 3"), "Кубик 3");
        assert_eq!(shown_name(Lang::Ru, "Sphere 12"), "Шар 12");
        assert_eq!(shown_name(Lang::En, "Cube 3"), "Cube 3");
        // Names from a file or typed by the user stay as they are.
        for name in ["Cube", "Cube 3a", "Cubes 3", "3001", "Мой домик 2"] {
            assert_eq!(shown_name(Lang::Ru, name), name);
        }
    }
}
