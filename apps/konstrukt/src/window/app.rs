//! The winit application: window, surface, egui state, input routing and the frame.

use super::camera_keys::{CameraKeys, TURN_PER_PIXEL};
use super::editor::Editor;
use super::layout_file::LayoutFile;
use super::panels::{self, UiState};
use super::state::{Mode, ViewRect};
use anyhow::{Context as _, Result};
use egui_software_backend::{BufferMutRef, ColorFieldOrder, EguiSoftwareRender};
use std::num::NonZeroU32;
use std::process::ExitCode;
use std::rc::Rc;
use std::time::Instant;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, OwnedDisplayHandle};
use winit::keyboard::{KeyCode, ModifiersState, PhysicalKey};
use winit::window::{Window, WindowId};

/// Everything that exists only while the window does.
struct Gui {
    window: Rc<Window>,
    surface: softbuffer::Surface<OwnedDisplayHandle, Rc<Window>>,
    ctx: egui::Context,
    state: egui_winit::State,
    painter: EguiSoftwareRender,
    /// The title the window was given last (set again only when it changes).
    title: String,
}

/// The application: the editor's state plus the window around it.
pub struct App {
    context: softbuffer::Context<OwnedDisplayHandle>,
    gui: Option<Gui>,
    editor: Editor,
    ui: UiState,
    keys: CameraKeys,
    last_tick: Instant,
    cursor: Option<(f32, f32)>,
    looking: Option<(f32, f32)>,
    /// The middle button is held: a drag orbits the model instead of turning the view.
    orbiting: bool,
    modifiers: ModifiersState,
    fatal: Option<anyhow::Error>,
    /// `KONSTRUKT_TIMINGS`: a file that gets one JSON line per frame, for the
    /// browser's benchmark (scripts/bench-browser.py) and the frame's stages
    /// (scripts/editor-fps.sh).
    timings: Option<(std::fs::File, Instant)>,
    /// `KONSTRUKT_UI_LAYOUT`: where the widgets are, for end-to-end tests.
    layout_file: Option<LayoutFile>,
}

impl App {
    /// The application before its window exists.
    pub fn new(event_loop: &EventLoop<()>, editor: Editor) -> Result<Self> {
        let context = softbuffer::Context::new(event_loop.owned_display_handle())
            .map_err(|e| anyhow::anyhow!("cannot reach the display: {e}"))?;
        Ok(Self {
            context,
            gui: None,
            editor,
            ui: UiState::default(),
            keys: CameraKeys::default(),
            last_tick: Instant::now(),
            cursor: None,
            looking: None,
            orbiting: false,
            modifiers: ModifiersState::empty(),
            fatal: None,
            timings: std::env::var_os("KONSTRUKT_TIMINGS")
                .and_then(|p| std::fs::File::create(p).ok())
                .map(|f| (f, Instant::now())),
            layout_file: std::env::var_os("KONSTRUKT_UI_LAYOUT")
                .and_then(|p| LayoutFile::new(p.into())),
        })
    }

    /// The exit code after the event loop returns.
    pub fn finish(self) -> Result<ExitCode> {
        // A clean quit (confirmed or with nothing unsaved) needs no recovery file.
        self.editor.shutdown(self.fatal.is_some());
        match self.fatal {
            Some(e) => Err(e),
            None => Ok(ExitCode::SUCCESS),
        }
    }

    fn create_gui(&mut self, el: &ActiveEventLoop) -> Result<Gui> {
        let title = self.editor.title();
        let attrs = Window::default_attributes()
            .with_title(title.clone())
            .with_inner_size(winit::dpi::LogicalSize::new(1280.0, 720.0));
        let window = Rc::new(el.create_window(attrs).context("cannot open a window")?);
        let surface = softbuffer::Surface::new(&self.context, window.clone())
            .map_err(|e| anyhow::anyhow!("cannot draw into the window: {e}"))?;
        let ctx = egui::Context::default();
        let state = egui_winit::State::new(
            ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            None,
        );
        let painter = EguiSoftwareRender::new(ColorFieldOrder::Bgra);
        Ok(Gui {
            window,
            surface,
            ctx,
            state,
            painter,
            title,
        })
    }

    /// Draws one frame: egui first (it decides the viewport), then the 3D view into the
    /// buffer, then egui's pixels over it.
    fn redraw(&mut self) -> Result<()> {
        let now = Instant::now();
        let dt = now.duration_since(self.last_tick).as_secs_f32();
        self.last_tick = now;
        let Some(gui) = self.gui.as_mut() else {
            return Ok(());
        };
        if !gui.ctx.egui_wants_keyboard_input() && self.keys.moving() {
            let pivot = self.editor.orbit_pivot();
            let keys = &self.keys;
            self.editor
                .move_camera(|camera| keys.apply(camera, pivot, dt));
        }

        let mut lap = Lap::start();
        let mut stages = Stages::default();
        let raw_input = gui.state.take_egui_input(&gui.window);
        let editor = &mut self.editor;
        let ui_state = &mut self.ui;
        let mut view_rect = egui::Rect::NOTHING;
        let full = gui.ctx.run_ui(raw_input, |ui| {
            view_rect = panels::show(ui, editor, ui_state);
        });
        gui.state
            .handle_platform_output(&gui.window, full.platform_output);
        if full
            .viewport_output
            .get(&egui::ViewportId::ROOT)
            .is_some_and(|v| v.repaint_delay.is_zero())
        {
            gui.window.request_redraw();
        }

        stages.ui = lap.next();
        let size = gui.window.inner_size();
        let (w, h) = (size.width.max(1), size.height.max(1));
        let (nw, nh) = (NonZeroU32::new(w), NonZeroU32::new(h));
        let (Some(nw), Some(nh)) = (nw, nh) else {
            return Ok(());
        };
        gui.surface
            .resize(nw, nh)
            .map_err(|e| anyhow::anyhow!("cannot resize the window buffer: {e}"))?;
        let mut buffer = gui
            .surface
            .buffer_mut()
            .map_err(|e| anyhow::anyhow!("cannot draw into the window: {e}"))?;
        stages.surface = lap.next();

        let ppp = full.pixels_per_point;
        let view = ViewRect::from_points(view_rect, ppp, w, h);
        self.ui.view = view;
        let pixels: &[u8] = if view.w > 0 && view.h > 0 {
            self.editor.draw(view.w, view.h, self.ui.preview.as_ref())
        } else {
            &[]
        };
        stages.view = lap.next();
        compose(&mut buffer, w as usize, &view, pixels);
        stages.blit = lap.next();

        let prims = gui.ctx.tessellate(full.shapes, ppp);
        let data: &mut [[u8; 4]] = bytemuck::cast_slice_mut(&mut buffer);
        let mut target = BufferMutRef::new(data, w as usize, h as usize);
        gui.painter
            .render(&mut target, &prims, &full.textures_delta, ppp);
        stages.paint = lap.next();
        buffer
            .present()
            .map_err(|e| anyhow::anyhow!("cannot show the frame: {e}"))?;
        stages.present = lap.next();
        let title = self.editor.title();
        if title != gui.title {
            gui.window.set_title(&title);
            gui.title = title;
        }
        self.editor.frame_done(now.elapsed());
        if let Some(file) = &self.layout_file {
            file.write(layout_json(&self.editor, &self.ui, ppp));
        }
        stages.after = lap.next();
        if let Some((file, start)) = &mut self.timings {
            use std::io::Write as _;
            let b = &self.ui.browser;
            let line = serde_json::json!({
                "t_ms": start.elapsed().as_secs_f64() * 1000.0,
                "frame_ms": now.elapsed().as_secs_f64() * 1000.0,
                "query": b.query,
                "index_ready": b.index_ready(),
                "matches": b.matches().len(),
                "pictures": b.pictures_shown,
                "stages_ms": stages.json(),
            });
            let _ = writeln!(file, "{line}");
        }
        Ok(())
    }

    fn key(&mut self, el: &ActiveEventLoop, code: KeyCode, pressed: bool, repeat: bool) {
        let ctrl = self.modifiers.control_key();
        let shift = self.modifiers.shift_key();
        if pressed && !repeat && ctrl {
            match code {
                KeyCode::KeyZ if shift => self.editor.redo(),
                KeyCode::KeyZ => self.editor.undo(),
                KeyCode::KeyY => self.editor.redo(),
                KeyCode::KeyS => panels::save(&mut self.editor, &mut self.ui),
                KeyCode::KeyO => self.ui.open_dialog = Some(String::new()),
                KeyCode::KeyE => self.ui.export_dialog = Some("view.png".into()),
                KeyCode::KeyQ => self.request_quit(el),
                _ => {}
            }
            if code != KeyCode::ControlLeft && code != KeyCode::ControlRight {
                // A shortcut is not a camera move.
                self.keys.ctrl_used();
                return;
            }
        }
        if pressed && !repeat {
            match code {
                KeyCode::Escape => self.editor.cancel_placement(),
                KeyCode::Delete => self.editor.delete_selected(),
                KeyCode::KeyR => self.editor.turn_next_part(&mut self.ui.next_part),
                KeyCode::PageUp => self.editor.previous_step(),
                KeyCode::PageDown => self.editor.next_step(),
                _ => {}
            }
        }
        self.keys.set(code, pressed);
    }

    fn request_quit(&mut self, el: &ActiveEventLoop) {
        if self.editor.is_dirty() {
            self.ui.confirm_quit = true;
        } else {
            el.exit();
        }
    }
}

/// Where the named widgets, the view and the phantoms are, in window pixels, so that
/// an end-to-end test can click them with xdotool as a person would.
fn layout_json(editor: &Editor, ui: &UiState, ppp: f32) -> String {
    let rect = |r: &egui::Rect| {
        [r.min.x * ppp, r.min.y * ppp, r.max.x * ppp, r.max.y * ppp].map(|v| v.round() as i64)
    };
    let widgets: serde_json::Map<String, serde_json::Value> = ui
        .layout
        .iter()
        .map(|(name, r)| (name.to_string(), serde_json::json!(rect(r))))
        .collect();
    let v = &ui.view;
    let phantoms: Vec<_> = editor
        .phantom_pixels()
        .into_iter()
        .map(|p| p.map(|(x, y)| [v.x + x, v.y + y]))
        .collect();
    let json = serde_json::json!({
        "widgets": widgets,
        "view": [v.x, v.y, v.w, v.h],
        "phantoms": phantoms,
        "parts": editor.scene().parts.len(),
        "dirty": editor.is_dirty(),
        "render": editor.mode() == Mode::Render,
        "trace_finished": editor.trace_finished(),
        "error": editor.status().error(),
        "message": editor.status().message(),
        "step": editor.current_step().map(|k| k + 1),
        "steps": editor.step_count(),
        "book": editor.book_progress(),
        "matches": ui.browser.matches().iter().take(5).map(|e| e.file.as_str()).collect::<Vec<_>>(),
        "pictures": ui.browser.pictures_shown,
        "frames": editor.frames,
        "frame_ms": editor.frame_time.as_secs_f64() * 1000.0,
    });
    json.to_string()
}

/// A stopwatch read lap by lap.
struct Lap(Instant);

impl Lap {
    fn start() -> Self {
        Self(Instant::now())
    }

    /// Milliseconds since the start or the last lap.
    fn next(&mut self) -> f64 {
        let now = Instant::now();
        let ms = now.duration_since(self.0).as_secs_f64() * 1000.0;
        self.0 = now;
        ms
    }
}

/// Wall time of each stage of a frame, in milliseconds, for `KONSTRUKT_TIMINGS`
/// (scripts/editor-fps.sh reports their medians).
#[derive(Clone, Copy, Debug, Default)]
struct Stages {
    /// egui's input and layout of the panels (and the commands they ran).
    ui: f64,
    /// The window buffer: resized, waited for (the last present), cleared.
    surface: f64,
    /// The 3D view drawn (0 where the window has no room for it).
    view: f64,
    /// The view copied into the window buffer.
    blit: f64,
    /// egui's shapes tessellated and drawn over it.
    paint: f64,
    /// The buffer handed to the window system.
    present: f64,
    /// The title and the layout file.
    after: f64,
}

impl Stages {
    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "ui": self.ui,
            "surface": self.surface,
            "view": self.view,
            "blit": self.blit,
            "paint": self.paint,
            "present": self.present,
            "after": self.after,
        })
    }
}

/// The window's colour where neither the view nor a panel is, 0RGB.
const WINDOW_BACKGROUND: u32 = 0x0020_2228;

/// Writes every pixel of the window's 0RGB buffer (rows of `stride` pixels) once: the
/// view's RGBA8 pixels `rgba` in its rectangle, [`WINDOW_BACKGROUND`] around it and
/// where `rgba` has no row. (On the pool, row by row, it was no faster: its workers
/// have gone to sleep after the view's frame.)
fn compose(buffer: &mut [u32], stride: usize, view: &ViewRect, rgba: &[u8]) {
    let (x0, w) = (view.x as usize, view.w as usize);
    let src_rows = if w == 0 { 0 } else { rgba.len() / (w * 4) };
    buffer
        .chunks_mut(stride.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            let in_view = (y as u32).checked_sub(view.y).filter(|&r| r < view.h);
            let src = in_view
                .map(|r| r as usize)
                .filter(|&r| r < src_rows && x0 + w <= row.len())
                .map(|r| &rgba[r * w * 4..(r + 1) * w * 4]);
            let Some(src) = src else {
                row.fill(WINDOW_BACKGROUND);
                return;
            };
            let (left, rest) = row.split_at_mut(x0);
            let (mid, right) = rest.split_at_mut(w);
            left.fill(WINDOW_BACKGROUND);
            right.fill(WINDOW_BACKGROUND);
            // RGBA bytes to 0RGB words, whole words at a time (a loop over the bytes
            // was not vectorised: a tenth of the window thread's time).
            let (pixels, _) = src.as_chunks::<4>();
            for (d, s) in mid.iter_mut().zip(pixels) {
                let p = u32::from_le_bytes(*s);
                *d = ((p & 0xff) << 16) | (p & 0xff00) | ((p >> 16) & 0xff);
            }
        });
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gui.is_some() {
            return;
        }
        match self.create_gui(el) {
            Ok(gui) => {
                gui.window.request_redraw();
                self.gui = Some(gui);
            }
            Err(e) => {
                self.fatal = Some(e);
                el.exit();
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(gui) = self.gui.as_mut() else {
            return;
        };
        let response = gui.state.on_window_event(&gui.window, &event);
        if response.repaint {
            gui.window.request_redraw();
        }
        let egui_keys = gui.ctx.egui_wants_keyboard_input();
        // Over the UI: outside the view, or under a window (dialog) or a widget in use.
        let ppp = gui.ctx.pixels_per_point();
        let over_ui = gui.ctx.egui_is_using_pointer()
            || self.cursor.is_none_or(|(x, y)| {
                self.ui.view.local(x, y).is_none()
                    || gui
                        .ctx
                        .layer_id_at(egui::pos2(x / ppp, y / ppp))
                        .is_some_and(|l| l.order != egui::Order::Background)
            });
        match event {
            WindowEvent::CloseRequested => self.request_quit(el),
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.redraw() {
                    self.fatal = Some(e);
                    el.exit();
                }
            }
            WindowEvent::Resized(_) | WindowEvent::ScaleFactorChanged { .. } => {
                gui.window.request_redraw();
            }
            WindowEvent::Focused(false) => self.keys.release_all(),
            WindowEvent::ModifiersChanged(m) => self.modifiers = m.state(),
            WindowEvent::KeyboardInput { event, .. } => {
                if egui_keys {
                    self.keys.release_all();
                } else if let PhysicalKey::Code(code) = event.physical_key {
                    self.key(el, code, event.state == ElementState::Pressed, event.repeat);
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let p = (position.x as f32, position.y as f32);
                if let Some(last) = self.looking {
                    let (dx, dy) = (p.0 - last.0, p.1 - last.1);
                    let (yaw, pitch) = (-dx * TURN_PER_PIXEL, -dy * TURN_PER_PIXEL);
                    if self.orbiting {
                        // Dragging right turns the model right: the eye goes left.
                        let pivot = self.editor.orbit_pivot();
                        self.editor.move_camera(|camera| {
                            pivot.is_finite() && {
                                camera.orbit(pivot, yaw, pitch);
                                true
                            }
                        });
                    } else {
                        self.editor.move_camera(|camera| {
                            camera.turn(yaw, pitch);
                            true
                        });
                    }
                    self.looking = Some(p);
                }
                self.cursor = Some(p);
                let under_window = gui
                    .ctx
                    .layer_id_at(egui::pos2(p.0 / ppp, p.1 / ppp))
                    .is_some_and(|l| l.order != egui::Order::Background);
                let local = self.ui.view.local(p.0, p.1).filter(|_| !under_window);
                self.editor.hover(local);
                gui.window.request_redraw();
            }
            WindowEvent::CursorLeft { .. } => {
                self.cursor = None;
                self.editor.hover(None);
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let pressed = state == ElementState::Pressed;
                match button {
                    MouseButton::Right | MouseButton::Middle => {
                        self.looking = if pressed && !over_ui {
                            self.cursor
                        } else {
                            None
                        };
                        self.orbiting = button == MouseButton::Middle && self.looking.is_some();
                    }
                    MouseButton::Left if pressed && !over_ui => {
                        if let Some((x, y)) =
                            self.cursor.and_then(|(x, y)| self.ui.view.local(x, y))
                        {
                            self.editor.click(x, y);
                        }
                    }
                    _ => {}
                }
                gui.window.request_redraw();
            }
            WindowEvent::MouseWheel { delta, .. } if !over_ui => {
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.keys.wheel(steps);
            }
            WindowEvent::DroppedFile(path) => {
                self.editor.load_part(&path, &self.ui.next_part);
                gui.window.request_redraw();
            }
            _ => {}
        }
        if self.ui.quit_now {
            el.exit();
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        let Some(gui) = self.gui.as_ref() else {
            return;
        };
        // A book that ended, or one whose progress moves, is shown.
        if self.editor.tick() || self.editor.book_progress().is_some() {
            gui.window.request_redraw();
        }
        if self.keys.moving() || self.editor.wants_redraw() {
            gui.window.request_redraw();
            el.set_control_flow(ControlFlow::Poll);
        } else {
            // Wake now and then for the recovery file and the trace's stillness timer.
            el.set_control_flow(ControlFlow::wait_duration(
                std::time::Duration::from_millis(250),
            ));
        }
        if self.ui.quit_now {
            el.exit();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The window before: cleared to the background, then the view's rows copied in.
    fn fill_then_blit(buffer: &mut [u32], stride: usize, view: &ViewRect, rgba: &[u8]) {
        buffer.fill(WINDOW_BACKGROUND);
        let w = view.w as usize;
        if w == 0 {
            return;
        }
        for (row, src) in rgba.chunks_exact(w * 4).take(view.h as usize).enumerate() {
            let start = (view.y as usize + row) * stride + view.x as usize;
            for (d, s) in buffer[start..start + w].iter_mut().zip(src.chunks_exact(4)) {
                *d = (s[0] as u32) << 16 | (s[1] as u32) << 8 | s[2] as u32;
            }
        }
    }

    #[test]
    fn composing_the_window_writes_what_clearing_and_copying_wrote() {
        let (ww, wh) = (37usize, 23usize);
        let views = [
            ViewRect {
                x: 5,
                y: 3,
                w: 20,
                h: 11,
            },
            ViewRect {
                x: 0,
                y: 0,
                w: 37,
                h: 23,
            },
            ViewRect {
                x: 36,
                y: 22,
                w: 1,
                h: 1,
            },
            ViewRect {
                x: 10,
                y: 20,
                w: 27,
                h: 3,
            },
            ViewRect::default(),
        ];
        for view in views {
            let n = (view.w * view.h) as usize * 4;
            let rgba: Vec<u8> = (0..n).map(|i| (i * 37 % 251) as u8).collect();
            // The whole view, and a picture with fewer rows than the view.
            for len in [n, n / 2] {
                let rgba = &rgba[..len];
                let mut expected = vec![1u32; ww * wh];
                fill_then_blit(&mut expected, ww, &view, rgba);
                // Whatever the buffer held before (the last frame) is overwritten.
                let mut got: Vec<u32> = (0..ww * wh).map(|i| i as u32 * 7919).collect();
                compose(&mut got, ww, &view, rgba);
                assert_eq!(got, expected, "{view:?} with {len} bytes");
            }
        }
    }
}
