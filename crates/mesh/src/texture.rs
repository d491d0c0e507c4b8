//! Texture images: loading with a size limit, and bilinear sampling.

use crate::error::one_line;
use konstrukt_math::Color;
use konstrukt_math::glam::{Vec2, Vec3};
use std::path::{Path, PathBuf};

/// Why a texture could not be loaded; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    /// The file does not exist.
    #[error("{}: no such file", path.display())]
    NotFound {
        /// The file.
        path: PathBuf,
    },
    /// The path names a directory.
    #[error("{}: is a directory, not an image", path.display())]
    IsDirectory {
        /// The path.
        path: PathBuf,
    },
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file is not a PNG or JPEG image, or is damaged.
    #[error("{}: not a readable PNG or JPEG image ({what})", path.display())]
    NotImage {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        what: String,
    },
    /// The image is larger than [`Texture::MAX_SIZE`] on a side.
    #[error("{}: image is {width}×{height}; textures may be at most {max}×{max} pixels", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The limit.
        max: u32,
    },
}

/// An RGB texture in linear `0..=1` values (bytes divided by 255, no gamma curve,
/// like every colour in konstrukt). Row 0 is the top of the image.
///
/// Texels are kept as the image's bytes, three per texel, so the largest texture
/// allowed (8192×8192) takes 201 MB rather than four times that as `f32`s.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: u32,
    height: u32,
    /// Row-major RGB bytes.
    rgb: Vec<u8>,
}

/// A byte as a linear value, `b / 255`, by table (the same value the division gives).
const BYTE_TO_UNIT: [f32; 256] = {
    let mut t = [0.0f32; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = i as f32 / 255.0;
        i += 1;
    }
    t
};

impl Texture {
    /// The largest accepted width or height, in pixels.
    pub const MAX_SIZE: u32 = 8192;

    /// A texture from RGB texels, row-major from the top-left. Each is rounded to 8 bits
    /// a channel (clamped to `0..=1`), as a texture loaded from a file is.
    pub fn from_texels(width: u32, height: u32, texels: Vec<Color>) -> Self {
        assert!(
            width > 0 && height > 0,
            "a texture needs at least one texel"
        );
        assert_eq!(
            texels.len(),
            width as usize * height as usize,
            "texel count"
        );
        Self {
            width,
            height,
            rgb: texels.into_iter().flat_map(|c| c.to_rgb8()).collect(),
        }
    }

    /// Width in texels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in texels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The texel at column `x`, row `y` (from the top).
    pub fn texel(&self, x: u32, y: u32) -> Color {
        Color(self.unit(y as usize * self.width as usize + x as usize))
    }

    /// Texel `i` (row-major) as linear values.
    #[inline]
    fn unit(&self, i: usize) -> Vec3 {
        let p = &self.rgb[3 * i..3 * i + 3];
        Vec3::new(
            BYTE_TO_UNIT[p[0] as usize],
            BYTE_TO_UNIT[p[1] as usize],
            BYTE_TO_UNIT[p[2] as usize],
        )
    }

    /// Loads a PNG or JPEG file, refusing images above [`Self::MAX_SIZE`] before they
    /// are decoded.
    pub fn load(path: &Path) -> Result<Self, TextureError> {
        let meta = std::fs::metadata(path).map_err(|e| io_error(path, e))?;
        if meta.is_dir() {
            return Err(TextureError::IsDirectory { path: path.into() });
        }
        let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
        Self::decode(&bytes, path)
    }

    /// Decodes PNG or JPEG bytes; `path` is used in error messages.
    pub fn decode(bytes: &[u8], path: &Path) -> Result<Self, TextureError> {
        // Decoder messages may end in a line break (zune-jpeg's do) or quote the file.
        let not_image = |e: image::ImageError| TextureError::NotImage {
            path: path.into(),
            what: one_line(&e.to_string()),
        };
        let reader = || {
            image::ImageReader::new(std::io::Cursor::new(bytes))
                .with_guessed_format()
                .map_err(|e| TextureError::Io {
                    path: path.into(),
                    source: e,
                })
        };
        // The header alone gives the size, so a huge image is refused before decoding.
        let (width, height) = reader()?.into_dimensions().map_err(not_image)?;
        if width > Self::MAX_SIZE || height > Self::MAX_SIZE {
            return Err(TextureError::TooLarge {
                path: path.into(),
                width,
                height,
                max: Self::MAX_SIZE,
            });
        }
        if width == 0 || height == 0 {
            return Err(TextureError::NotImage {
                path: path.into(),
                what: "the image has no pixels".into(),
            });
        }
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(Self::MAX_SIZE);
        limits.max_image_height = Some(Self::MAX_SIZE);
        limits.max_alloc = Some(1 << 30);
        let mut probe = reader()?;
        probe.limits(limits);
        let rgb = probe.decode().map_err(not_image)?.into_rgb8();
        Ok(Self {
            width: rgb.width(),
            height: rgb.height(),
            rgb: rgb.into_raw(),
        })
    }

    /// Bilinear sample at texture coordinate `uv`, OBJ convention (v = 0 at the bottom
    /// of the image), repeating outside `0..=1`. Texel centres are at half-integers.
    #[inline]
    pub fn sample(&self, uv: Vec2) -> Color {
        let (w, h) = (self.width as f32, self.height as f32);
        let x = uv.x * w - 0.5;
        let y = (1.0 - uv.y) * h - 0.5;
        if !(x.is_finite() && y.is_finite()) {
            return Color(self.unit(0));
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |v: f32, n: u32| (v as i64).rem_euclid(n as i64) as u32;
        let (xa, xb) = (wrap(x0, self.width), wrap(x0 + 1.0, self.width));
        let (ya, yb) = (wrap(y0, self.height), wrap(y0 + 1.0, self.height));
        let t = |x: u32, y: u32| self.unit(y as usize * self.width as usize + x as usize);
        let top = t(xa, ya).lerp(t(xb, ya), fx);
        let bottom = t(xa, yb).lerp(t(xb, yb), fx);
        Color(top.lerp(bottom, fy))
    }
}

fn io_error(path: &Path, e: std::io::Error) -> TextureError {
    match e.kind() {
        std::io::ErrorKind::NotFound => TextureError::NotFound { path: path.into() },
        std::io::ErrorKind::IsADirectory => TextureError::IsDirectory { path: path.into() },
        _ => TextureError::Io {
            path: path.into(),
            source: e,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Texture {
        // 2×2: top row black, white; bottom row red, green.
        Texture::from_texels(
            2,
            2,
            vec![
                Color::BLACK,
                Color::WHITE,
                Color::rgb(1.0, 0.0, 0.0),
                Color::rgb(0.0, 1.0, 0.0),
            ],
        )
    }

    #[test]
    fn texel_centres_sample_exactly() {
        let t = checker();
        // Top-left texel centre is u = 0.25, v = 0.75 (v = 1 is the top).
        assert_eq!(t.sample(Vec2::new(0.25, 0.75)), Color::BLACK);
        assert_eq!(t.sample(Vec2::new(0.75, 0.75)), Color::WHITE);
        assert_eq!(t.sample(Vec2::new(0.25, 0.25)), Color::rgb(1.0, 0.0, 0.0));
    }

    #[test]
    fn bilinear_between_centres() {
        let t = checker();
        let c = t.sample(Vec2::new(0.5, 0.75));
        assert!((c.0 - Vec3::splat(0.5)).length() < 1e-6);
        let mid = t.sample(Vec2::new(0.5, 0.5));
        assert!((mid.0 - Vec3::new(0.5, 0.5, 0.25)).length() < 1e-6);
        // Repeats outside 0..1.
        assert_eq!(t.sample(Vec2::new(1.25, 0.75)), Color::BLACK);
        assert_eq!(t.sample(Vec2::new(f32::NAN, 0.0)), Color::BLACK);
    }

    #[test]
    fn bad_bytes_are_not_an_image() {
        let e = Texture::decode(b"hello, not a png", Path::new("x.png")).expect_err("not an image");
        assert!(
            e.to_string()
                .starts_with("x.png: not a readable PNG or JPEG image")
        );
        let e = Texture::load(Path::new("/nonexistent/t.png")).expect_err("missing");
        assert!(matches!(e, TextureError::NotFound { .. }));
    }

    #[test]
    fn png_round_trip_and_size_limit() {
        let mut png = Vec::new();
        let img =
            image::RgbImage::from_fn(3, 2, |x, y| image::Rgb([x as u8 * 100, y as u8 * 200, 7]));
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("encode");
        let t = Texture::decode(&png, Path::new("ok.png")).expect("decodes");
        assert_eq!((t.width(), t.height()), (3, 2));
        assert_eq!(t.texel(2, 1).to_rgb8(), [200, 200, 7]);

        let mut big = Vec::new();
        let img = image::GrayImage::new(Texture::MAX_SIZE + 1, 1);
        img.write_to(&mut std::io::Cursor::new(&mut big), image::ImageFormat::Png)
            .expect("encode");
        let e = Texture::decode(&big, Path::new("big.png")).expect_err("too large");
        assert!(
            matches!(e, TextureError::TooLarge { width: 8193, .. }),
            "{e}"
        );
    }
}
