//! Linear RGB colour.

use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::ops::{Add, AddAssign, Mul, MulAssign};

/// A linear RGB colour, nominally `0..=1` per channel (light sums may exceed 1 until
/// they are written out). There is no gamma curve anywhere in konstrukt.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f32; 3]", into = "[f32; 3]")]
pub struct Color(pub Vec3);

impl From<[f32; 3]> for Color {
    fn from(c: [f32; 3]) -> Self {
        Self(Vec3::from(c))
    }
}

impl From<Color> for [f32; 3] {
    fn from(c: Color) -> Self {
        c.0.to_array()
    }
}

impl Color {
    /// Black.
    pub const BLACK: Self = Self(Vec3::ZERO);
    /// White.
    pub const WHITE: Self = Self(Vec3::ONE);

    /// A colour from its three channels.
    pub const fn rgb(r: f32, g: f32, b: f32) -> Self {
        Self(Vec3::new(r, g, b))
    }

    /// A grey of the given level.
    pub const fn grey(v: f32) -> Self {
        Self(Vec3::splat(v))
    }

    /// Red channel.
    pub fn r(self) -> f32 {
        self.0.x
    }

    /// Green channel.
    pub fn g(self) -> f32 {
        self.0.y
    }

    /// Blue channel.
    pub fn b(self) -> f32 {
        self.0.z
    }

    /// Parses `#RRGGBB` (the `#` is optional), or returns `None`.
    pub fn from_hex(s: &str) -> Option<Self> {
        let h = s.strip_prefix('#').unwrap_or(s);
        if h.len() != 6 || !h.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).ok();
        Some(Self::from_rgb8([byte(0)?, byte(2)?, byte(4)?]))
    }

    /// `#rrggbb`, each channel rounded from `0..=1`.
    pub fn to_hex(self) -> String {
        let [r, g, b] = self.to_rgb8();
        format!("#{r:02x}{g:02x}{b:02x}")
    }

    /// From 8-bit channels, `v / 255`.
    pub fn from_rgb8(c: [u8; 3]) -> Self {
        Self(Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) / 255.0)
    }

    /// To 8-bit channels: clamped to `0..=1`, then `round(c·255)` (NaN gives 0).
    pub fn to_rgb8(self) -> [u8; 3] {
        let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        [q(self.0.x), q(self.0.y), q(self.0.z)]
    }

    /// To 8-bit RGBA with opaque alpha.
    pub fn to_rgba8(self) -> [u8; 4] {
        let [r, g, b] = self.to_rgb8();
        [r, g, b, 255]
    }

    /// The largest channel.
    pub fn max_channel(self) -> f32 {
        self.0.max_element()
    }

    /// Whether every channel is finite.
    pub fn is_finite(self) -> bool {
        self.0.is_finite()
    }
}

impl Add for Color {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self(self.0 + o.0)
    }
}

impl AddAssign for Color {
    fn add_assign(&mut self, o: Self) {
        self.0 += o.0;
    }
}

impl Mul for Color {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self(self.0 * o.0)
    }
}

impl Mul<f32> for Color {
    type Output = Self;
    fn mul(self, k: f32) -> Self {
        Self(self.0 * k)
    }
}

impl MulAssign<f32> for Color {
    fn mul_assign(&mut self, k: f32) {
        self.0 *= k;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_round_trip() {
        let c = Color::from_hex("#ff8000").expect("valid hex");
        assert_eq!(c.to_rgb8(), [255, 128, 0]);
        assert_eq!(c.to_hex(), "#ff8000");
        assert_eq!(
            Color::from_hex("00FF00").map(Color::to_rgb8),
            Some([0, 255, 0])
        );
        assert_eq!(Color::from_hex("#12345"), None);
        assert_eq!(Color::from_hex("#12345g"), None);
        assert_eq!(Color::from_hex("#ééé"), None);
    }

    #[test]
    fn quantisation_rounds_and_clamps() {
        assert_eq!(Color::grey(0.8 * 0.15).to_rgb8(), [31, 31, 31]); // 30.6 -> 31
        assert_eq!(Color::rgb(-1.0, 2.0, f32::NAN).to_rgb8(), [0, 255, 0]);
    }

    #[test]
    fn arithmetic() {
        let c = Color::rgb(0.5, 0.25, 1.0) * Color::grey(0.5) + Color::grey(0.1) * 2.0;
        assert!((c.0 - Vec3::new(0.45, 0.325, 0.7)).length() < 1e-6);
        assert_eq!(c.max_channel(), c.b());
    }
}
