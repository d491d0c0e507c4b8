//! Plain data the window's modules share: the view's rectangle, which view is shown,
//! the status line, the next part's settings and the recovery offer.
//!
//! The modules import one way, `app → panels → editor`, and all of them import this
//! one, which imports none of them.

use konstrukt_math::Color;
use konstrukt_math::glam::Vec3;
use std::path::PathBuf;

/// The 3D view's rectangle in physical pixels of the window.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ViewRect {
    /// Left edge.
    pub x: u32,
    /// Top edge.
    pub y: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

impl ViewRect {
    /// The rectangle `r` in points (egui's units) as whole pixels, cut to the
    /// `w × h` window; empty when `r` is.
    pub fn from_points(r: egui::Rect, ppp: f32, w: u32, h: u32) -> Self {
        if !r.is_positive() || !r.is_finite() {
            return Self::default();
        }
        let x0 = (r.min.x * ppp).round().clamp(0.0, w as f32) as u32;
        let y0 = (r.min.y * ppp).round().clamp(0.0, h as f32) as u32;
        let x1 = (r.max.x * ppp).round().clamp(0.0, w as f32) as u32;
        let y1 = (r.max.y * ppp).round().clamp(0.0, h as f32) as u32;
        Self {
            x: x0,
            y: y0,
            w: x1.saturating_sub(x0),
            h: y1.saturating_sub(y0),
        }
    }

    /// The point `(px, py)` of the window in view pixels, if it is inside the view.
    pub fn local(&self, px: f32, py: f32) -> Option<(f32, f32)> {
        let (lx, ly) = (px - self.x as f32, py - self.y as f32);
        (lx >= 0.0 && ly >= 0.0 && lx < self.w as f32 && ly < self.h as f32).then_some((lx, ly))
    }
}

/// Which view is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The z-buffer design view.
    Design,
    /// The ray-traced render, refined in tiles while nothing changes.
    Render,
}

/// What the status bar says besides the counts: the last message and the last error.
/// They are kept apart so that an error stands until something succeeds, while the
/// message under it is remembered. (Render progress is read from the trace itself,
/// `Editor::progress`, so there is no second copy of it to go stale.)
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Status {
    message: Option<String>,
    error: Option<String>,
}

impl Status {
    /// A success: the error clears and `message` is shown.
    pub fn set_status(&mut self, message: impl Into<String>) {
        self.error = None;
        self.message = Some(message.into());
    }

    /// A new message that leaves a standing error in front of it.
    pub fn set_message(&mut self, message: impl Into<String>) {
        self.message = Some(message.into());
    }

    /// A failure: shown instead of the message until it is cleared.
    pub fn set_error(&mut self, error: impl Into<String>) {
        self.error = Some(error.into());
    }

    /// A success with nothing to say: the error clears, the message stays.
    pub fn clear_error(&mut self) {
        self.error = None;
    }

    /// The last message that is not an error.
    pub fn message(&self) -> Option<&str> {
        self.message.as_deref()
    }

    /// The error standing, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }
}

/// How the next part is added: its rotation, scale and colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NextPart {
    /// Rotation, degrees about X, Y, Z.
    pub rotation: Vec3,
    /// Scale.
    pub scale: Vec3,
    /// Colour.
    pub color: Color,
    /// The LDraw colour code picked from the palette, for an LDraw part; `None` when
    /// the colour was picked freely (an LDraw part then gets it as a direct colour).
    pub ldraw_color: Option<u32>,
    /// Whether phantoms are also offered in every rotation that turns the part to fit
    /// (the "Turn to fit" toggle), not only in [`NextPart::rotation`].
    pub turn_to_fit: bool,
}

impl Default for NextPart {
    fn default() -> Self {
        Self {
            rotation: Vec3::ZERO,
            scale: Vec3::ONE,
            color: Color::rgb(0.85, 0.25, 0.2),
            ldraw_color: None,
            turn_to_fit: false,
        }
    }
}

/// One colour of the LDraw palette.
#[derive(Clone, Debug, PartialEq)]
pub struct Swatch {
    /// Its LDraw colour code.
    pub code: u32,
    /// Its name (`Bright_Green`).
    pub name: String,
    /// Its colour as sRGB bytes, with its opacity.
    pub rgba: [u8; 4],
    /// The palette group it is shown in: Solid, Transparent, Chrome, Metal,
    /// Pearlescent, Rubber, Other.
    pub group: &'static str,
}

/// The palette groups, in the order they are shown.
pub const SWATCH_GROUPS: [&str; 7] = [
    "Solid",
    "Transparent",
    "Chrome",
    "Metal",
    "Pearlescent",
    "Rubber",
    "Other",
];

/// Unsaved work a killed session left in this editor's recovery slot, offered until
/// the user answers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecoveryOffer {
    /// The recovery file.
    pub file: PathBuf,
    /// The scene file the work was opened from, if it had one.
    pub source: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_stands_in_front_of_the_message_until_a_success() {
        let mut s = Status::default();
        s.set_status("saved a.json");
        s.set_error("b.json: not found");
        assert_eq!(s.error(), Some("b.json: not found"));
        s.set_message("exported c.png");
        assert_eq!(
            s.error(),
            Some("b.json: not found"),
            "a message leaves the error"
        );
        assert_eq!(s.message(), Some("exported c.png"));
        s.clear_error();
        assert_eq!((s.error(), s.message()), (None, Some("exported c.png")));
        s.set_error("again");
        s.set_status("placed");
        assert_eq!((s.error(), s.message()), (None, Some("placed")));
    }

    #[test]
    fn a_point_is_local_only_inside_the_view() {
        let r = egui::Rect::from_min_max(egui::pos2(10.0, 5.0), egui::pos2(60.0, 45.0));
        let v = ViewRect::from_points(r, 2.0, 100, 80);
        assert_eq!(
            v,
            ViewRect {
                x: 20,
                y: 10,
                w: 80,
                h: 70
            }
        );
        assert_eq!(v.local(20.0, 10.0), Some((0.0, 0.0)));
        assert_eq!(v.local(99.5, 79.5), Some((79.5, 69.5)));
        assert_eq!(v.local(100.0, 50.0), None);
        assert_eq!(v.local(19.0, 50.0), None);
        assert_eq!(
            ViewRect::from_points(egui::Rect::NOTHING, 1.0, 100, 80),
            ViewRect::default()
        );
    }
}
