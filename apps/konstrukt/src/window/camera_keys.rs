//! Camera motion from held keys and mouse drags, independent of the frame rate.

use konstrukt_math::Camera;
use konstrukt_math::glam::Vec3;
use std::time::{Duration, Instant};
use winit::keyboard::KeyCode;

/// Ctrl is both "down" and the shortcut modifier: it moves the camera only once it has
/// been held this long with no other key, so Ctrl+S never nudges the view.
const CTRL_DELAY: Duration = Duration::from_millis(250);

/// Which movement keys are down, and how fast the camera goes.
#[derive(Debug)]
pub struct CameraKeys {
    forward: bool,
    back: bool,
    left: bool,
    right: bool,
    up: bool,
    /// Q and E: the camera orbits the model's centre to its left or right.
    orbit_left: bool,
    orbit_right: bool,
    /// When Ctrl went down, while it is held and has not been used for a shortcut.
    ctrl_since: Option<Instant>,
    /// Units per second.
    pub speed: f32,
}

impl Default for CameraKeys {
    fn default() -> Self {
        Self {
            forward: false,
            back: false,
            left: false,
            right: false,
            up: false,
            orbit_left: false,
            orbit_right: false,
            ctrl_since: None,
            speed: 4.0,
        }
    }
}

/// Radians the view turns per pixel of mouse drag.
pub const TURN_PER_PIXEL: f32 = 0.004;

/// Radians per second the camera orbits while Q or E is held (a turn in about 8 s).
pub const ORBIT_SPEED: f32 = 0.8;

impl CameraKeys {
    /// Records a key going down or up; returns whether it is a movement key.
    pub fn set(&mut self, key: KeyCode, down: bool) -> bool {
        let slot = match key {
            KeyCode::KeyW => &mut self.forward,
            KeyCode::KeyS => &mut self.back,
            KeyCode::KeyA => &mut self.left,
            KeyCode::KeyD => &mut self.right,
            KeyCode::Space => &mut self.up,
            KeyCode::KeyQ => &mut self.orbit_left,
            KeyCode::KeyE => &mut self.orbit_right,
            KeyCode::ControlLeft | KeyCode::ControlRight => {
                if !down {
                    self.ctrl_since = None;
                } else if self.ctrl_since.is_none() {
                    self.ctrl_since = Some(Instant::now());
                }
                return true;
            }
            _ => return false,
        };
        *slot = down;
        true
    }

    /// Ctrl was used for a shortcut: it stops meaning "down" until it is released.
    pub fn ctrl_used(&mut self) {
        self.ctrl_since = Some(Instant::now() + Duration::from_secs(3600 * 24));
    }

    fn down(&self) -> bool {
        self.ctrl_since.is_some_and(|t| t.elapsed() >= CTRL_DELAY)
    }

    /// Releases every key (when the window loses focus, or a text field takes it).
    pub fn release_all(&mut self) {
        let speed = self.speed;
        *self = Self {
            speed,
            ..Self::default()
        };
    }

    /// Whether any movement key is held.
    pub fn moving(&self) -> bool {
        self.forward
            || self.back
            || self.left
            || self.right
            || self.up
            || self.orbit_left
            || self.orbit_right
            || self.ctrl_since.is_some()
    }

    /// Moves `camera` for `dt` seconds of held keys, orbiting about `pivot` (the model's
    /// centre) for Q and E; returns whether it moved.
    pub fn apply(&self, camera: &mut Camera, pivot: Vec3, dt: f32) -> bool {
        let axis = |pos: bool, neg: bool| (pos as i32 - neg as i32) as f32;
        let dir = Vec3::new(
            axis(self.right, self.left),
            axis(self.up, self.down()),
            axis(self.forward, self.back),
        );
        let orbit = axis(self.orbit_right, self.orbit_left);
        if (dir == Vec3::ZERO && orbit == 0.0) || dt.is_nan() || dt <= 0.0 {
            return false;
        }
        // Clamp dt so that a stall does not fling the camera away.
        let dt = dt.min(0.1);
        if dir != Vec3::ZERO {
            camera.move_local(dir.normalize() * self.speed * dt);
        }
        if orbit != 0.0 && pivot.is_finite() {
            camera.orbit(pivot, orbit * ORBIT_SPEED * dt, 0.0);
        }
        true
    }

    /// Changes the speed by wheel `steps` (positive: faster), within sensible bounds.
    pub fn wheel(&mut self, steps: f32) {
        self.speed = (self.speed * 1.25f32.powf(steps)).clamp(0.1, 200.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motion_is_frame_rate_independent() {
        let start = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 60.0, 0.1, 100.0);
        let mut keys = CameraKeys::default();
        assert!(keys.set(KeyCode::KeyW, true));
        let mut a = start;
        keys.apply(&mut a, Vec3::ZERO, 0.05);
        let mut b = start;
        for _ in 0..5 {
            keys.apply(&mut b, Vec3::ZERO, 0.01);
        }
        assert!((a.position - b.position).length() < 1e-5);
        assert!((a.position - Vec3::new(0.0, 0.0, -0.2)).length() < 1e-5);
    }

    #[test]
    fn space_and_ctrl_go_up_and_down() {
        let mut c = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 60.0, 0.1, 100.0);
        let mut keys = CameraKeys::default();
        keys.set(KeyCode::Space, true);
        keys.apply(&mut c, Vec3::ZERO, 0.1);
        assert!(c.position.y > 0.0);
        keys.release_all();
        assert!(!keys.moving());
        keys.set(KeyCode::ControlLeft, true);
        let y = c.position.y;
        keys.apply(&mut c, Vec3::ZERO, 0.05);
        assert_eq!(c.position.y, y, "Ctrl alone moves only after a moment");
        std::thread::sleep(CTRL_DELAY);
        keys.apply(&mut c, Vec3::ZERO, 0.05);
        assert!(c.position.y < y, "held Ctrl goes down");
        keys.ctrl_used();
        let y = c.position.y;
        keys.apply(&mut c, Vec3::ZERO, 0.2);
        assert_eq!(c.position.y, y, "Ctrl used for a shortcut does not move");
        keys.wheel(1.0);
        assert!(keys.speed > 4.0);
    }

    #[test]
    fn q_and_e_orbit_the_pivot() {
        let pivot = Vec3::new(0.0, 0.0, -10.0);
        let start = Camera::look_at(Vec3::ZERO, pivot, Vec3::Y, 60.0, 0.1, 100.0);
        let mut keys = CameraKeys::default();
        assert!(keys.set(KeyCode::KeyE, true));
        assert!(keys.moving());
        let mut c = start;
        assert!(keys.apply(&mut c, pivot, 0.05));
        // To the right, at the same distance, still looking at the pivot.
        assert!(c.position.x > 0.0);
        assert!(((c.position - pivot).length() - 10.0).abs() < 1e-4);
        assert!(c.forward().dot((pivot - c.position).normalize()) > 0.9999);
        // Q undoes E; both held cancel out.
        keys.set(KeyCode::KeyE, false);
        keys.set(KeyCode::KeyQ, true);
        keys.apply(&mut c, pivot, 0.05);
        assert!((c.position - start.position).length() < 1e-4);
        keys.set(KeyCode::KeyE, true);
        assert!(!keys.apply(&mut c, pivot, 0.05));
        // No pivot (an empty scene gives none that is finite): no orbit, no NaN.
        keys.set(KeyCode::KeyQ, false);
        let before = c;
        keys.apply(&mut c, Vec3::NAN, 0.05);
        assert_eq!(c, before);
    }
}
