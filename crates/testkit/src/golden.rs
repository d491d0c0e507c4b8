//! Golden images: small PNGs under `tests/golden/` that a render is compared with.
//!
//! # The pass rule
//!
//! One rule for every golden image of the workspace. A pixel *matches* its golden pixel
//! when each of its four 8-bit channels (red, green, blue and alpha) differs from the
//! golden's by at most [`Tolerance::channel`]. A render *passes* when it has the
//! golden's size and at most [`Tolerance::outliers_per_thousand`] of every thousand of
//! its pixels (rounded down) do not match; those few may differ by any amount. Each test
//! states its tolerance next to its goldens: the design view's are exact up to rounding
//! (`Tolerance::per_channel(2)`, no outliers); the ray tracer's allow a few pixels to
//! flip where another libm rounds a grazing shadow or refraction ray differently.
//!
//! # Blessing
//!
//! With `UPDATE_GOLDEN=1` in the environment, [`check`] writes the render as the new
//! golden instead of comparing, and passes; review the changed PNGs before committing
//! them. Otherwise a missing or unreadable golden fails the test: a golden is never
//! created silently. When a comparison fails, the render is saved under the temporary
//! folder (`konstrukt-golden-failures/`) and the message says where, to set beside the
//! golden.

use image::RgbaImage;
use std::path::{Path, PathBuf};

/// How far a render may be from its golden image (see the [module docs](self) for the
/// rule).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tolerance {
    /// The largest difference, in 8-bit units, that any one channel of a matching pixel
    /// may have.
    pub channel: u8,
    /// How many pixels in every thousand (rounded down) may fail to match.
    pub outliers_per_thousand: u32,
}

impl Tolerance {
    /// Every channel of every pixel equal.
    pub const EXACT: Self = Self::per_channel(0);

    /// Every channel of every pixel within `channel`; no outliers.
    pub const fn per_channel(channel: u8) -> Self {
        Self {
            channel,
            outliers_per_thousand: 0,
        }
    }

    /// The same per-channel limit, with up to `n` in every thousand pixels allowed to
    /// differ by more.
    pub const fn with_outliers_per_thousand(self, n: u32) -> Self {
        Self {
            outliers_per_thousand: n,
            ..self
        }
    }

    /// How many pixels of an image of `pixels` pixels may fail to match.
    pub fn outlier_limit(&self, pixels: u64) -> u64 {
        pixels * u64::from(self.outliers_per_thousand) / 1000
    }
}

/// How a render compares with its golden image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Comparison {
    /// Pixels with a channel off by more than the tolerance allows.
    pub mismatched: u64,
    /// How many such pixels the tolerance allows.
    pub allowed: u64,
    /// The largest channel difference anywhere, and the first pixel `(x, y)` with it.
    pub worst: (u8, u32, u32),
}

impl Comparison {
    /// Whether the render passes.
    pub fn passes(&self) -> bool {
        self.mismatched <= self.allowed
    }
}

/// Compares `actual` with `golden` pixel by pixel. Both must have the same size.
pub fn compare(actual: &RgbaImage, golden: &RgbaImage, tolerance: Tolerance) -> Comparison {
    assert_eq!(
        actual.dimensions(),
        golden.dimensions(),
        "images of different sizes"
    );
    let mut mismatched = 0;
    let mut worst = (0, 0, 0);
    for ((x, y, a), b) in actual.enumerate_pixels().zip(golden.pixels()) {
        let d =
            a.0.iter()
                .zip(b.0)
                .map(|(p, q)| p.abs_diff(q))
                .max()
                .unwrap_or(0);
        if d > tolerance.channel {
            mismatched += 1;
        }
        if d > worst.0 {
            worst = (d, x, y);
        }
    }
    let (w, h) = actual.dimensions();
    Comparison {
        mismatched,
        allowed: tolerance.outlier_limit(u64::from(w) * u64::from(h)),
        worst,
    }
}

/// Where the golden image `name` lives: `tests/golden/<name>.png` at the workspace
/// root (`name` is e.g. `"raster/gouraud"`).
pub fn path(name: &str) -> PathBuf {
    crate::workspace_root()
        .join("tests/golden")
        .join(format!("{name}.png"))
}

/// Checks `image` against the golden image `name` (see [`path`]) by the module's pass
/// rule, or re-blesses it when `UPDATE_GOLDEN=1`. Panics, with a message that says what
/// differs and where the render was saved, when it does not pass.
pub fn check(name: &str, image: &RgbaImage, tolerance: Tolerance) {
    let update = std::env::var_os("UPDATE_GOLDEN").is_some_and(|v| v == "1");
    let failures = std::env::temp_dir().join("konstrukt-golden-failures");
    let golden = Golden {
        path: &path(name),
        name,
        failures: &failures,
    };
    golden.check(image, tolerance, update);
}

/// [`check`] for an RGBA8 buffer of `width × height` pixels, rows top to bottom.
pub fn check_rgba(name: &str, width: u32, height: u32, rgba: &[u8], tolerance: Tolerance) {
    let image = RgbaImage::from_raw(width, height, rgba.to_vec())
        .unwrap_or_else(|| panic!("{name}: {} bytes are not {width}×{height} RGBA", rgba.len()));
    check(name, &image, tolerance);
}

/// One golden image: where it is, its name in messages, and where a failed render goes.
struct Golden<'a> {
    path: &'a Path,
    name: &'a str,
    failures: &'a Path,
}

impl Golden<'_> {
    fn check(&self, image: &RgbaImage, tolerance: Tolerance, update: bool) {
        let (golden, name) = (self.path, self.name);
        if update {
            if let Some(dir) = golden.parent() {
                std::fs::create_dir_all(dir)
                    .unwrap_or_else(|e| panic!("{}: cannot create the folder: {e}", dir.display()));
            }
            image.save(golden).unwrap_or_else(|e| {
                panic!("{}: cannot write the golden image: {e}", golden.display())
            });
            return;
        }
        let want = image::open(golden)
            .unwrap_or_else(|e| {
                panic!(
                    "{}: missing or unreadable golden image ({e}); run the test with \
                     UPDATE_GOLDEN=1 to create it",
                    golden.display()
                )
            })
            .into_rgba8();
        let ((w, h), (gw, gh)) = (image.dimensions(), want.dimensions());
        if (w, h) != (gw, gh) {
            panic!(
                "{name}: the render is {w}×{h}, the golden {} is {gw}×{gh}; this render is at {}",
                golden.display(),
                self.save_failure(image)
            );
        }
        let c = compare(image, &want, tolerance);
        if !c.passes() {
            let (d, x, y) = c.worst;
            panic!(
                "{name}: {} pixels differ from {} by more than {} (at most {} may); the \
                 worst, by {d}, is at ({x}, {y}); this render is at {}",
                c.mismatched,
                golden.display(),
                tolerance.channel,
                c.allowed,
                self.save_failure(image)
            );
        }
    }

    /// Saves a failed render where a reader can find it; returns where (or why not).
    fn save_failure(&self, image: &RgbaImage) -> String {
        let path = self.failures.join(format!("{}.png", self.name));
        let saved = path
            .parent()
            .map_or(Ok(()), std::fs::create_dir_all)
            .map_err(image::ImageError::IoError)
            .and_then(|()| image.save(&path));
        match saved {
            Ok(()) => path.display().to_string(),
            Err(e) => format!("nowhere ({}: {e})", path.display()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scratch;
    use image::Rgba;

    /// Checks `image` against `dir/<name>.png`, failed renders going to `dir/failed/`.
    fn check_in(dir: &Path, name: &str, image: &RgbaImage, t: Tolerance, update: bool) {
        let golden = Golden {
            path: &dir.join(format!("{name}.png")),
            name,
            failures: &dir.join("failed"),
        };
        golden.check(image, t, update);
    }

    fn grey(w: u32, h: u32, v: u8) -> RgbaImage {
        RgbaImage::from_pixel(w, h, Rgba([v, v, v, 255]))
    }

    #[test]
    fn within_the_channel_limit_everywhere_passes() {
        let (a, b) = (grey(10, 10, 100), grey(10, 10, 102));
        assert!(compare(&a, &b, Tolerance::per_channel(2)).passes());
        let c = compare(&a, &b, Tolerance::per_channel(1));
        assert_eq!((c.mismatched, c.allowed, c.worst.0), (100, 0, 2));
        assert!(!c.passes());
        assert!(compare(&a, &a, Tolerance::EXACT).passes());
    }

    #[test]
    fn alpha_counts_like_any_channel() {
        let a = grey(4, 4, 100);
        let mut b = a.clone();
        b.put_pixel(1, 2, Rgba([100, 100, 100, 0]));
        let c = compare(&a, &b, Tolerance::per_channel(2));
        assert_eq!((c.mismatched, c.worst), (1, (255, 1, 2)));
    }

    #[test]
    fn outliers_are_counted_per_thousand_rounded_down() {
        // 40 × 25 = 1000 pixels: 2 per thousand allows 2 outliers of any size.
        let a = grey(40, 25, 50);
        let mut b = a.clone();
        b.put_pixel(0, 0, Rgba([255, 0, 0, 255]));
        b.put_pixel(39, 24, Rgba([0, 0, 0, 255]));
        let t = Tolerance::per_channel(2).with_outliers_per_thousand(2);
        assert!(compare(&a, &b, t).passes());
        b.put_pixel(5, 5, Rgba([53, 50, 50, 255]));
        assert!(!compare(&a, &b, t).passes());
        // 499 pixels: 2 per thousand rounds down to none.
        assert_eq!(t.outlier_limit(499), 0);
        assert_eq!(t.outlier_limit(19_200), 38);
    }

    #[test]
    fn blessing_writes_the_golden_and_a_check_then_passes() {
        let dir = Scratch::new("testkit-golden-bless");
        let img = grey(3, 2, 7);
        check_in(&dir.join("sub"), "img", &img, Tolerance::EXACT, true);
        assert!(dir.join("sub/img.png").is_file());
        check_in(&dir.join("sub"), "img", &img, Tolerance::EXACT, false);
    }

    #[test]
    #[should_panic(expected = "missing or unreadable golden image")]
    fn a_missing_golden_fails() {
        let dir = Scratch::new("testkit-golden-missing");
        check_in(&dir, "none", &grey(2, 2, 0), Tolerance::EXACT, false);
    }

    #[test]
    #[should_panic(expected = "the render is 3×2")]
    fn a_different_size_fails() {
        let dir = Scratch::new("testkit-golden-size");
        check_in(&dir, "img", &grey(2, 3, 0), Tolerance::EXACT, true);
        check_in(&dir, "img", &grey(3, 2, 0), Tolerance::EXACT, false);
    }

    #[test]
    fn a_difference_beyond_the_tolerance_fails_and_keeps_the_render() {
        let dir = Scratch::new("testkit-golden-differ");
        let a = grey(4, 4, 10);
        check_in(&dir, "img", &a, Tolerance::EXACT, true);
        let mut b = a.clone();
        b.put_pixel(3, 3, Rgba([13, 10, 10, 255]));
        let failed = std::panic::catch_unwind(|| {
            check_in(&dir, "img", &b, Tolerance::per_channel(2), false);
        });
        let message = failed.expect_err("a difference of 3 fails");
        let message = message
            .downcast_ref::<String>()
            .expect("a formatted message");
        assert!(
            message.contains("1 pixels differ") && message.contains("by 3, is at (3, 3)"),
            "{message}"
        );
        let kept = image::open(dir.join("failed/img.png")).expect("the failed render is kept");
        assert_eq!(kept.into_rgba8(), b);
    }
}
