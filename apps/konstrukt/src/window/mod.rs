//! The editor window: a winit 0.30 `ApplicationHandler` drawing into a softbuffer
//! surface. The 3D view is drawn by konstrukt-raster (design mode) or konstrukt-trace
//! (render mode) into the buffer first; the egui panels are then drawn over it in
//! software by egui_software_backend, so the whole frame is one CPU buffer.
//!
//! The modules import one way: `app` (window and input) drives `panels` and `editor`,
//! `panels` reads the editor and calls its commands, and `editor` (the model, which
//! owns the status line) knows neither. The plain data they share is in `state`.

mod app;
mod book;
mod browser;
mod camera_keys;
mod editor;
mod errors;
mod i18n;
mod layout_file;
mod panels;
mod recovery;
mod state;
mod thumbs;
mod warnings;

use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// What the window starts with.
#[derive(Debug, Default)]
pub struct Startup {
    /// A scene file to open.
    pub scene: Option<PathBuf>,
    /// Open the demo model instead.
    pub demo: Option<crate::cli::Demo>,
}

/// Opens the editor and runs until the user quits. Without a display it prints one
/// line naming `konstrukt render` and exits with code 2.
pub fn run(startup: Startup) -> Result<ExitCode> {
    crate::memory::keep_freed_memory();
    let no_display = || {
        eprintln!(
            "konstrukt: no display (neither DISPLAY nor WAYLAND_DISPLAY is set, or the window \
             system cannot be reached); use `konstrukt render` for headless use"
        );
        Ok(ExitCode::from(2))
    };
    // The scene is opened first, so that a broken file is reported as such (exit 1)
    // with or without a display.
    let editor = editor::Editor::open(&startup)?;
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        return no_display();
    }
    let event_loop = match winit::event_loop::EventLoop::new() {
        Ok(el) => el,
        Err(_) => return no_display(),
    };
    let mut app = app::App::new(&event_loop, editor)?;
    if event_loop.run_app(&mut app).is_err() {
        return no_display();
    }
    app.finish()
}
