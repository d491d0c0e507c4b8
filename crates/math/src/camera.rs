//! A pinhole camera: view, projection and viewport matrices, and primary rays.

use crate::Ray;
use glam::{Mat3, Mat4, Quat, Vec3, Vec4};
use serde::{Deserialize, Serialize};

/// A perspective camera. It looks down its local −Z axis with +Y up, like OpenGL's.
///
/// The projection follows `gluPerspective` (vertical field of view, depth mapped to
/// `-1..=1`), and primary rays follow the benchmark protocol (`docs/BENCHMARKS.md`), so
/// the rasterizer and the ray tracer see the same picture.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// The eye point.
    pub position: Vec3,
    /// Orientation: takes the camera's local axes (right = X, up = Y, back = Z) to world.
    pub orientation: Quat,
    /// Vertical field of view in degrees.
    pub vfov_deg: f32,
    /// Distance to the near clipping plane (> 0).
    pub near: f32,
    /// Distance to the far clipping plane (> near).
    pub far: f32,
}

impl Default for Camera {
    /// A camera a few units back and above the origin, looking at it.
    fn default() -> Self {
        Self::look_at(
            Vec3::new(4.0, 4.0, 8.0),
            Vec3::ZERO,
            Vec3::Y,
            60.0,
            0.1,
            1000.0,
        )
    }
}

impl Camera {
    /// A camera at `eye` looking at `target`, like `gluLookAt`:
    /// `f = normalize(target − eye)`, `r = normalize(f × up)`, `u = r × f`.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, vfov_deg: f32, near: f32, far: f32) -> Self {
        let f = (target - eye).normalize();
        let r = f.cross(up).normalize();
        let u = r.cross(f);
        assert!(
            f.is_finite() && r.is_finite(),
            "look_at needs eye != target and up not parallel to the view direction"
        );
        Self {
            position: eye,
            orientation: Quat::from_mat3(&Mat3::from_cols(r, u, -f)).normalize(),
            vfov_deg,
            near,
            far,
        }
    }

    /// Unit vector the camera looks along.
    pub fn forward(&self) -> Vec3 {
        self.orientation * Vec3::NEG_Z
    }

    /// Unit vector to the camera's right.
    pub fn right(&self) -> Vec3 {
        self.orientation * Vec3::X
    }

    /// Unit vector up in the camera's picture.
    pub fn up(&self) -> Vec3 {
        self.orientation * Vec3::Y
    }

    /// World → eye space.
    pub fn view_matrix(&self) -> Mat4 {
        Mat4::from_rotation_translation(self.orientation, self.position).inverse()
    }

    /// Eye → clip space, as `gluPerspective(vfov, aspect, near, far)`.
    pub fn projection_matrix(&self, aspect: f32) -> Mat4 {
        // Built by hand from the gluPerspective man page: f = cot(fovy/2).
        let f = 1.0 / (self.vfov_deg.to_radians() * 0.5).tan();
        let (n, far) = (self.near, self.far);
        Mat4::from_cols(
            Vec4::new(f / aspect, 0.0, 0.0, 0.0),
            Vec4::new(0.0, f, 0.0, 0.0),
            Vec4::new(0.0, 0.0, (far + n) / (n - far), -1.0),
            Vec4::new(0.0, 0.0, 2.0 * far * n / (n - far), 0.0),
        )
    }

    /// Projection times view, for an image of `width × height` pixels.
    pub fn view_projection(&self, width: u32, height: u32) -> Mat4 {
        self.projection_matrix(width as f32 / height as f32) * self.view_matrix()
    }

    /// Normalised device coordinates → pixels: x from the left, y from the top,
    /// depth from `-1..=1` to `0..=1`.
    pub fn viewport_matrix(width: u32, height: u32) -> Mat4 {
        let (w, h) = (width as f32, height as f32);
        Mat4::from_cols(
            Vec4::new(w / 2.0, 0.0, 0.0, 0.0),
            Vec4::new(0.0, -h / 2.0, 0.0, 0.0),
            Vec4::new(0.0, 0.0, 0.5, 0.0),
            Vec4::new(w / 2.0, h / 2.0, 0.5, 1.0),
        )
    }

    /// The primary ray through image point `(x, y)` of a `width × height` image, in
    /// pixel units from the top-left corner; a pixel's centre is at `(i + 0.5, j + 0.5)`.
    pub fn ray_through(&self, x: f32, y: f32, width: u32, height: u32) -> Ray {
        self.ray_generator(width, height).ray(x, y)
    }

    /// Precomputes what [`Self::ray_through`] needs, for many rays of one image.
    pub fn ray_generator(&self, width: u32, height: u32) -> RayGenerator {
        assert!(width > 0 && height > 0, "an image needs at least one pixel");
        let ty = (self.vfov_deg.to_radians() * 0.5).tan();
        let tx = ty * width as f32 / height as f32;
        RayGenerator {
            origin: self.position,
            forward: self.forward(),
            right: self.right() * tx,
            up: self.up() * ty,
            sx_scale: 2.0 / width as f32,
            sy_scale: 2.0 / height as f32,
        }
    }

    /// Moves the camera by `delta` given in its own axes (x right, y world up, z forward).
    /// Up and down follow the world's Y axis, as the editor's Space and Ctrl keys do.
    pub fn move_local(&mut self, delta: Vec3) {
        let fwd = self.forward();
        self.position += self.right() * delta.x + Vec3::Y * delta.y + fwd * delta.z;
    }

    /// Turns the camera: `yaw` radians about the world's Y axis (positive turns left),
    /// then `pitch` radians about its own right axis (positive looks up). Pitch stops
    /// short of straight up or down so that the horizon never flips.
    pub fn turn(&mut self, yaw: f32, pitch: f32) {
        let current_pitch = self.forward().y.clamp(-1.0, 1.0).asin();
        let limit = 89f32.to_radians();
        let pitch = (current_pitch + pitch).clamp(-limit, limit) - current_pitch;
        let yawed = Quat::from_rotation_y(yaw) * self.orientation;
        self.orientation = (yawed * Quat::from_rotation_x(pitch)).normalize();
    }

    /// Orbits the camera about `pivot`: the turn of [`Self::turn`] (`yaw` about the
    /// world's Y axis, then `pitch` about the camera's right axis, with the same limit),
    /// applied to the eye's offset from the pivot too, so the pivot stays at the same
    /// place in the picture and at the same distance. Positive `yaw` carries the eye to
    /// its right, positive `pitch` below the pivot.
    pub fn orbit(&mut self, pivot: Vec3, yaw: f32, pitch: f32) {
        let before = self.orientation;
        self.turn(yaw, pitch);
        let rotation = self.orientation * before.inverse();
        self.position = pivot + rotation * (self.position - pivot);
    }

    /// Whether every field is finite and the clipping planes make sense.
    pub fn is_valid(&self) -> bool {
        self.position.is_finite()
            && self.orientation.is_finite()
            && (self.orientation.length() - 1.0).abs() < 1e-3
            && self.vfov_deg > 0.0
            && self.vfov_deg < 180.0
            && self.near > 0.0
            && self.far > self.near
            && self.far.is_finite()
    }
}

/// Primary rays of one image, with the per-image work done once.
#[derive(Clone, Copy, Debug)]
pub struct RayGenerator {
    origin: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    sx_scale: f32,
    sy_scale: f32,
}

impl RayGenerator {
    /// The ray through image point `(x, y)` (pixel units, top-left origin):
    /// `d = normalize(f + sx·r + sy·u)` with `sx = (2x/W − 1)·tan(vfov/2)·W/H` and
    /// `sy = (1 − 2y/H)·tan(vfov/2)`.
    #[inline]
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        let sx = x * self.sx_scale - 1.0;
        let sy = 1.0 - y * self.sy_scale;
        Ray::new(
            self.origin,
            (self.forward + self.right * sx + self.up * sy).normalize(),
        )
    }

    /// The eye point every ray starts from.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn protocol_camera() -> Camera {
        Camera::look_at(
            Vec3::new(0.0, 6.0, 14.0),
            Vec3::ZERO,
            Vec3::Y,
            60.0,
            0.1,
            1000.0,
        )
    }

    #[test]
    fn look_at_basis_matches_glu() {
        let c = protocol_camera();
        let f = Vec3::new(0.0, -6.0, -14.0).normalize();
        assert!((c.forward() - f).length() < 1e-6);
        assert!((c.right() - Vec3::X).length() < 1e-6);
        assert!((c.up() - Vec3::X.cross(f)).length() < 1e-6);
    }

    #[test]
    fn pixel_centre_ray_of_the_protocol_camera() {
        // Pixel (0, 0) of 1280×720 by hand: sx = (2·0.5/1280 − 1)·tan30°·16/9,
        // sy = (1 − 2·0.5/720)·tan30°, d = normalize(f + sx·r + sy·u).
        let c = protocol_camera();
        let ray = c.ray_through(0.5, 0.5, 1280, 720);
        let t = (30f64).to_radians().tan();
        let sx = (1.0 / 1280.0 - 1.0) * t * 1280.0 / 720.0;
        let sy = (1.0 - 1.0 / 720.0) * t;
        let len = (14.0f64 * 14.0 + 36.0).sqrt();
        let f = [0.0, -6.0 / len, -14.0 / len];
        let u = [0.0, 14.0 / len, -6.0 / len];
        let d = [f[0] + sx, f[1] + sy * u[1], f[2] + sy * u[2]];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let want = Vec3::new((d[0] / n) as f32, (d[1] / n) as f32, (d[2] / n) as f32);
        assert!(
            (ray.dir - want).length() < 1e-6,
            "{:?} vs {want:?}",
            ray.dir
        );
        assert_eq!(ray.origin, Vec3::new(0.0, 6.0, 14.0));
    }

    #[test]
    fn projection_agrees_with_rays() {
        // A point on the ray through a pixel centre projects back onto that pixel.
        let c = protocol_camera();
        let (w, h) = (1280, 720);
        let m = Camera::viewport_matrix(w, h) * c.view_projection(w, h);
        for &(x, y) in &[(0.5f32, 0.5f32), (640.5, 360.5), (1000.5, 77.5)] {
            let p = c.ray_through(x, y, w, h).at(9.0);
            let clip = m * p.extend(1.0);
            let s = clip.truncate() / clip.w;
            assert!((s.x - x).abs() < 1e-3 && (s.y - y).abs() < 1e-3, "{s:?}");
            assert!(s.z > 0.0 && s.z < 1.0);
        }
    }

    #[test]
    fn perspective_is_glu_perspective() {
        let c = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 90.0, 1.0, 3.0);
        let p = c.projection_matrix(2.0);
        // gluPerspective: f = cot(fovy/2) = 1; m00 = f/aspect; m22 = (far+near)/(near-far).
        assert!((p.x_axis.x - 0.5).abs() < 1e-6);
        assert!((p.y_axis.y - 1.0).abs() < 1e-6);
        assert!((p.z_axis.z + 2.0).abs() < 1e-6);
        assert!((p.w_axis.z + 3.0).abs() < 1e-6);
        assert!((p.z_axis.w + 1.0).abs() < 1e-6);
    }

    #[test]
    fn orbiting_keeps_the_pivot_in_place() {
        let pivot = Vec3::new(1.0, 2.0, -3.0);
        let start = Camera::look_at(Vec3::new(1.0, 6.0, 7.0), pivot, Vec3::Y, 60.0, 0.1, 100.0);
        let (w, h) = (640, 480);
        let project = |c: &Camera| {
            let p = c.view_projection(w, h) * pivot.extend(1.0);
            p.truncate() / p.w
        };
        let mut c = start;
        c.orbit(pivot, 0.7, -0.3);
        // The pivot stays where it was in the picture, at the same distance.
        assert!((project(&c) - project(&start)).length() < 1e-4);
        assert!(((c.position - pivot).length() - (start.position - pivot).length()).abs() < 1e-4);
        assert!(c.is_valid());
        // A positive yaw carries the eye to its right; the eye went round, not along.
        assert!((c.position - start.position).dot(start.right()) > 0.5);
        // Pitch stops short of the pole: the view never flips over the top.
        let mut top = start;
        for _ in 0..100 {
            top.orbit(pivot, 0.0, -0.1);
        }
        assert!(top.forward().y > -1.0 && top.forward().y < -0.99);
        assert!(top.up().y > 0.0);
        assert!(((top.position - pivot).length() - (start.position - pivot).length()).abs() < 1e-3);
    }

    #[test]
    fn turning_and_moving() {
        let mut c = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 60.0, 0.1, 10.0);
        c.turn(std::f32::consts::FRAC_PI_2, 0.0);
        assert!((c.forward() - Vec3::NEG_X).length() < 1e-5);
        c.move_local(Vec3::new(0.0, 1.0, 2.0));
        assert!((c.position - Vec3::new(-2.0, 1.0, 0.0)).length() < 1e-5);
        c.turn(0.0, 10.0);
        assert!(c.forward().y < 1.0 && c.up().y > 0.0, "pitch is clamped");
        assert!(c.is_valid());
    }
}
