//! The window: shows finished frames, steers the camera, shows the rates.
//!
//! minifb must run on the main thread, so [`Display::run`] is a plain loop
//! there; the tokio runtime lives on other threads and talks to it through
//! channels (frames and rates in) and the [`SharedCamera`] (camera out).
//! The title shows frames per second, wire megabytes per second and the
//! number of workers, as in the paper's video, and the name of a worker
//! the oldest frame has been waiting for.
//!
//! Controls: W/S or Up/Down move forward/back, A/D move sideways, Q/E move
//! down/up (a quarter of the eye's distance to its look-at point per
//! second, four times that with Shift), Left/Right turn (60 degrees per
//! second), dragging with the left mouse button looks around, Esc or
//! closing the window quits. Rates are per second, not per window update.

use std::sync::mpsc::Receiver;
use std::time::Duration;

use glam::{Quat, Vec3};
use minifb::{Key, MouseButton, MouseMode, Window, WindowOptions};
use rtrt_core::CameraDesc;

use crate::config::{SharedCamera, ShownFrame};
use crate::stats::Rates;

/// Degrees per second the arrow keys turn.
const TURN_DEG_PER_S: f32 = 60.0;
/// Movement per second, as a fraction of the eye's distance to its look-at point.
const MOVE_PER_S: f32 = 0.25;
/// Speed factor while Shift is held.
const FAST: f32 = 4.0;

/// An open window and what feeds it.
pub struct Display {
    /// The minifb window.
    window: Window,
    /// Image width.
    width: usize,
    /// Image height.
    height: usize,
    /// The frame being shown, as 0RGB words.
    buffer: Vec<u32>,
}

impl std::fmt::Debug for Display {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Display({}x{})", self.width, self.height)
    }
}

/// Moves `c` by the keys held and the mouse drag `(dx, dy)` in pixels.
/// `step` is the distance of one move, in scene units.
pub fn steer(c: &CameraDesc, forward: f32, right: f32, up: f32, yaw_deg: f32, pitch_deg: f32, step: f32) -> CameraDesc {
    let world_up = c.up.normalize_or_zero();
    let view = c.look_at - c.eye;
    let dist = view.length().max(1e-6);
    let dir = view / dist;
    let side = dir.cross(world_up).normalize_or_zero();
    // Turn: yaw about the up axis, pitch about the side axis (not past vertical).
    let mut new_dir = Quat::from_axis_angle(world_up, -yaw_deg.to_radians()) * dir;
    let pitched = Quat::from_axis_angle(side, -pitch_deg.to_radians()) * new_dir;
    if pitched.dot(world_up).abs() < 0.99 && side != Vec3::ZERO {
        new_dir = pitched;
    }
    let eye = c.eye + (dir * forward + side * right + world_up * up) * step;
    CameraDesc { eye, look_at: eye + new_dir.normalize() * dist, ..*c }
}

/// The window title: frame rate, wire traffic and workers (and the worker a
/// frame waits for) once frames come; until the first one, that the scene is
/// still loading, so a slow start does not look like a hang.
fn title(r: Rates, shown_any: bool) -> String {
    let workers = format!("{} worker{}", r.workers, if r.workers == 1 { "" } else { "s" });
    if !shown_any {
        return format!("rtrt - loading the scene - {workers} connected");
    }
    if r.fps == 0.0 && r.wire_mb_per_s == 0.0 {
        // A still camera's frame is shown already: nothing is rendered.
        return format!("rtrt - at rest - {workers}");
    }
    let held = r.holding_back.map_or_else(String::new, |h| format!(" - waiting for {}", h.name));
    format!("rtrt - {:.1} fps - {:.2} MB/s - {workers}{held}", r.fps, r.wire_mb_per_s)
}

impl Display {
    /// Opens a `width x height` window, or returns why not (no display, ...).
    pub fn open(width: u32, height: u32) -> Result<Self, String> {
        if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
            return Err("no DISPLAY set".into());
        }
        let (w, h) = (width as usize, height as usize);
        let mut window = Window::new("rtrt - loading the scene", w, h, WindowOptions::default())
            .map_err(|e| format!("cannot open a window: {e}"))?;
        window.set_target_fps(120);
        Ok(Display { window, width: w, height: h, buffer: vec![0; w * h] })
    }

    /// Shows frames from `frames` and rates from `rates`, steering `camera`,
    /// until the window is closed, Esc is pressed, or `frames` disconnects
    /// (the run ended). Returns whether the user asked to quit.
    pub fn run(mut self, frames: Receiver<ShownFrame>, rates: Receiver<Rates>, camera: Option<SharedCamera>) -> bool {
        let mut last_mouse: Option<(f32, f32)> = None;
        let mut last_update = std::time::Instant::now();
        let mut shown_any = false;
        loop {
            if !self.window.is_open() || self.window.is_key_down(Key::Escape) {
                return true;
            }
            // Show the newest frame that arrived.
            let mut newest = None;
            loop {
                match frames.try_recv() {
                    Ok(f) => newest = Some(f),
                    Err(std::sync::mpsc::TryRecvError::Empty) => break,
                    Err(std::sync::mpsc::TryRecvError::Disconnected) => return false,
                }
            }
            shown_any |= newest.is_some();
            if let Some(f) = newest {
                if f.frame.width as usize == self.width && f.frame.height as usize == self.height {
                    for (dst, p) in self.buffer.iter_mut().zip(&f.frame.pixels) {
                        *dst = (u32::from(p[0]) << 16) | (u32::from(p[1]) << 8) | u32::from(p[2]);
                    }
                }
            }
            if let Some(r) = rates.try_iter().last() {
                self.window.set_title(&title(r, shown_any));
            }
            if let Some(shared) = &camera {
                let now = std::time::Instant::now();
                // At most a tenth of a second per update, so a stall does not jump.
                let dt = now.saturating_duration_since(last_update).as_secs_f32().min(0.1);
                last_update = now;
                self.steer_camera(shared, &mut last_mouse, dt);
            }
            if self.window.update_with_buffer(&self.buffer, self.width, self.height).is_err() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Applies keyboard and mouse input to the shared camera.
    /// `dt` is the time since the previous update: keys move and turn at a
    /// rate per second, whatever the window's update rate.
    fn steer_camera(&self, shared: &SharedCamera, last_mouse: &mut Option<(f32, f32)>, dt: f32) {
        let w = &self.window;
        let key = |k: &[Key]| k.iter().any(|&k| w.is_key_down(k)) as i32 as f32;
        let forward = key(&[Key::W, Key::Up]) - key(&[Key::S, Key::Down]);
        let right = key(&[Key::D]) - key(&[Key::A]);
        let up = key(&[Key::E]) - key(&[Key::Q]);
        let mut yaw = (key(&[Key::Right]) - key(&[Key::Left])) * TURN_DEG_PER_S * dt;
        let mut pitch = 0.0;
        let mouse = w.get_mouse_pos(MouseMode::Pass);
        if w.get_mouse_down(MouseButton::Left) {
            if let (Some((x0, y0)), Some((x1, y1))) = (*last_mouse, mouse) {
                yaw += (x1 - x0) * 0.25;
                pitch += (y1 - y0) * 0.25;
            }
            *last_mouse = mouse;
        } else {
            *last_mouse = None;
        }
        if forward == 0.0 && right == 0.0 && up == 0.0 && yaw == 0.0 && pitch == 0.0 {
            return;
        }
        let mut guard = shared.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = guard.as_mut() {
            let fast = if key(&[Key::LeftShift, Key::RightShift]) > 0.0 { FAST } else { 1.0 };
            let step = (c.look_at - c.eye).length() * MOVE_PER_S * fast * dt;
            *c = steer(c, forward, right, up, yaw, pitch, step);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn title_says_loading_until_the_first_frame() {
        let r = Rates { fps: 12.5, wire_mb_per_s: 3.0, workers: 2, ..Default::default() };
        assert_eq!(title(r.clone(), false), "rtrt - loading the scene - 2 workers connected");
        assert_eq!(title(r, true), "rtrt - 12.5 fps - 3.00 MB/s - 2 workers");
        let idle = Rates { workers: 1, ..Default::default() };
        assert_eq!(title(idle, true), "rtrt - at rest - 1 worker");
    }

    #[test]
    fn steering_moves_and_turns_without_rolling() {
        let c = CameraDesc {
            eye: Vec3::new(0.0, 1.0, 5.0),
            look_at: Vec3::new(0.0, 1.0, 0.0),
            up: Vec3::Y,
            fov_y_deg: 40.0,
        };
        let f = steer(&c, 1.0, 0.0, 0.0, 0.0, 0.0, 0.5);
        assert!((f.eye - Vec3::new(0.0, 1.0, 4.5)).length() < 1e-5);
        assert!((f.look_at - Vec3::new(0.0, 1.0, -0.5)).length() < 1e-5);
        let t = steer(&c, 0.0, 0.0, 0.0, 90.0, 0.0, 0.5);
        assert_eq!(t.eye, c.eye);
        assert!((t.look_at - Vec3::new(5.0, 1.0, 5.0)).length() < 1e-4, "{:?}", t.look_at);
        // Pitching past vertical is refused.
        let p = steer(&c, 0.0, 0.0, 0.0, 0.0, 95.0, 0.5);
        assert!((p.look_at - p.eye).normalize().dot(Vec3::Y).abs() < 0.99);
        assert_eq!(p.up, c.up);
    }
}
