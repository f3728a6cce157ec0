//! The window: shows finished frames with a heads-up display, steers the
//! camera, takes screenshots and records camera paths.
//!
//! minifb must run on the main thread, so [`Display::run`] is a plain loop
//! there; the tokio runtime lives on other threads and talks to it through
//! channels (frames and rates in) and the [`SharedCamera`] (camera out).
//! The title shows frames per second, wire megabytes per second and the
//! number of workers, and the name of a worker the oldest frame has been
//! waiting for; the heads-up display (`hud.rs`) says more.
//!
//! Controls (the help page, F1, lists them): W/S or Up/Down move, A/D
//! sideways, Q/E down/up, at a speed in scene units per second (a tenth of
//! the scene's bounding-box diagonal to start with; +/- or the mouse wheel
//! change it, Shift moves four times as fast), Left/Right turn (60 degrees
//! per second), dragging with the left mouse button looks around. R resets
//! the view, H toggles the heads-up display, P writes a screenshot, C prints
//! the camera as a manifest line, K appends it to the camera-path file. Esc
//! or closing the window quits. Rates are per second, not per window update.
//!
//! The window is redrawn only when something changed (a frame, the rates, a
//! key), so a converged, resting view costs almost nothing.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use glam::{Quat, Vec3};
use minifb::{Key, KeyRepeat, MouseButton, MouseMode, Window, WindowOptions};
use rtrt_core::CameraDesc;
use tracing::{info, warn};

use crate::camera_path::parse_keyframes;
use crate::config::{SharedCamera, SharedSceneInfo, ShownFrame};
use crate::hud::{self, HudState};
use crate::stats::Rates;

/// Degrees per second the arrow keys turn.
const TURN_DEG_PER_S: f32 = 60.0;
/// Movement per second to start with, as a fraction of the scene's bounding-box diagonal.
const MOVE_PER_S: f32 = 0.1;
/// Speed factor while Shift is held.
const FAST: f32 = 4.0;
/// Speed factor of one +/- press or wheel step.
const SPEED_STEP: f32 = 1.25;
/// Milliseconds between input polls while nothing changes on screen.
const IDLE_POLL_MS: u64 = 12;
/// Path time between a recording's first keyframe and the file's last one.
const FIRST_KEY_GAP_S: f32 = 2.0;

/// What the window is told besides frames and rates.
#[derive(Clone, Debug)]
pub struct DisplayOptions {
    /// Samples per pixel at which a resting camera is converged.
    pub max_spp: u32,
    /// The run's settings, for a screenshot's text chunk.
    pub settings: String,
    /// The camera-path file K appends to.
    pub record_path: PathBuf,
    /// Where P writes screenshots.
    pub screenshot_dir: PathBuf,
    /// The scene's view and bounds, once loaded.
    pub scene_info: SharedSceneInfo,
}

/// An open window and what feeds it.
pub struct Display {
    /// The minifb window.
    window: Window,
    /// Image width.
    width: usize,
    /// Image height.
    height: usize,
    /// What is shown: the frame, then the overlays.
    buffer: Vec<u32>,
    /// The options it was opened with.
    opts: DisplayOptions,
    /// Whether the heads-up display is on.
    hud: bool,
    /// Whether the help page is on.
    help: bool,
    /// Movement speed relative to the starting one.
    speed_factor: f32,
    /// When the last keyframe was recorded, for the next one's time.
    last_key: Option<Instant>,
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
    if !shown_any {
        return format!("rtrt - {}", hud::loading_headline(&r));
    }
    let workers = format!("{} worker{}", r.workers, if r.workers == 1 { "" } else { "s" });
    if r.fps == 0.0 && r.wire_mb_per_s == 0.0 {
        // A still camera's frame is shown already: nothing is rendered.
        return format!("rtrt - at rest - {workers}");
    }
    let held = r.holding_back.map_or_else(String::new, |h| format!(" - waiting for {}", h.name));
    format!("rtrt - {:.1} fps - {:.2} MB/s - {workers}{held}", r.fps, r.wire_mb_per_s)
}

/// The camera as a scene manifest's `camera = {...}` line.
pub fn manifest_line(c: &CameraDesc) -> String {
    let v = |v: Vec3| format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z);
    format!(
        "camera = {{ eye = {}, look_at = {}, up = {}, fov_y_deg = {:?} }}",
        v(c.eye),
        v(c.look_at),
        v(c.up),
        c.fov_y_deg
    )
}

/// The camera as a keyframe line of a camera-path file at `time` seconds.
pub fn keyframe_line(time: f32, c: &CameraDesc) -> String {
    let v = |v: Vec3| format!("{:?} {:?} {:?}", v.x, v.y, v.z);
    format!("{time:?}  {}  {}  {}  {:?}", v(c.eye), v(c.look_at), v(c.up), c.fov_y_deg)
}

/// Appends `camera` to the camera-path file `path` as a keyframe:
/// `since_last` seconds after the file's last keyframe (or
/// [`FIRST_KEY_GAP_S`] when this is a new recording), at 0 in a new file.
/// Returns the keyframe's time. A file that does not parse is left alone.
pub fn append_keyframe(path: &Path, camera: &CameraDesc, since_last: Option<f32>) -> Result<f32, String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let last = if text.lines().any(|l| !l.split('#').next().unwrap_or("").trim().is_empty()) {
        let keys = parse_keyframes(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        keys.last().map(|k| k.time)
    } else {
        None
    };
    let time = match last {
        None => 0.0,
        // Times must increase strictly, however fast the keys come.
        Some(t) => t + since_last.unwrap_or(FIRST_KEY_GAP_S).max(1e-3),
    };
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = String::new();
    if text.is_empty() {
        out.push_str("# time  eye.x eye.y eye.z  look.x look.y look.z  up.x up.y up.z  fov_y_deg\n");
    } else if !text.ends_with('\n') {
        out.push('\n');
    }
    out.push_str(&keyframe_line(time, camera));
    out.push('\n');
    f.write_all(out.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(time)
}

/// Writes `frame` as a PNG with `settings` (and its camera and samples) in
/// a text chunk named "rtrt".
pub fn write_screenshot(path: &Path, frame: &ShownFrame, settings: &str) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), frame.frame.width, frame.frame.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let text = format!(
        "{settings}\nframe {}\nsamples per pixel {}\n{}",
        frame.frame.id,
        frame.samples,
        manifest_line(&frame.camera)
    );
    enc.add_text_chunk("rtrt".into(), text).map_err(|e| err(&e))?;
    let mut w = enc.write_header().map_err(|e| err(&e))?;
    w.write_image_data(frame.frame.pixels.as_flattened()).map_err(|e| err(&e))?;
    w.finish().map_err(|e| err(&e))
}

impl Display {
    /// Opens a `width x height` window, or returns why not (no display, ...).
    pub fn open(width: u32, height: u32, opts: DisplayOptions) -> Result<Self, String> {
        if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
            return Err("no DISPLAY set".into());
        }
        let (w, h) = (width as usize, height as usize);
        let title = "rtrt - loading the scene";
        let mut window = match Window::new(title, w, h, WindowOptions::default()) {
            // XMODIFIERS naming an input method that is not running (ibus
            // stopped, say) makes minifb's XOpenIM fail; the window's keys need
            // no input method, so it opens with Xlib's own. Still before any
            // thread of ours starts, so changing the environment races nothing.
            Err(minifb::Error::WindowCreate(why))
                if why.contains("XOpenIM") && std::env::var_os("XMODIFIERS").is_some() =>
            {
                std::env::set_var("XMODIFIERS", "@im=none");
                Window::new(title, w, h, WindowOptions::default())
            }
            other => other,
        }
        .map_err(|e| match e {
            minifb::Error::WindowCreate(why) => format!("cannot open a window: {why}"),
            other => format!("cannot open a window: {other}"),
        })?;
        window.set_target_fps(120);
        Ok(Display {
            window,
            width: w,
            height: h,
            buffer: vec![0; w * h],
            opts,
            hud: true,
            help: false,
            speed_factor: 1.0,
            last_key: None,
        })
    }

    /// Shows frames from `frames` and rates from `rates`, steering `camera`,
    /// until the window is closed, Esc is pressed, or `frames` disconnects
    /// (the run ended). Returns whether the user asked to quit.
    pub fn run(mut self, frames: Receiver<ShownFrame>, rates: Receiver<Rates>, camera: Option<SharedCamera>) -> bool {
        let mut last_mouse: Option<(f32, f32)> = None;
        let mut last_update = Instant::now();
        let mut shown: Option<ShownFrame> = None;
        let mut last_rates: Option<Rates> = None;
        let mut dirty = true;
        loop {
            if !self.window.is_open() || self.window.is_key_down(Key::Escape) {
                return true;
            }
            // Show the newest frame that arrived.
            loop {
                match frames.try_recv() {
                    Ok(f) => {
                        shown = Some(f);
                        dirty = true;
                    }
                    Err(std::sync::mpsc::TryRecvError::Empty) => break,
                    Err(std::sync::mpsc::TryRecvError::Disconnected) => return false,
                }
            }
            if let Some(r) = rates.try_iter().last() {
                self.window.set_title(&title(r.clone(), shown.is_some()));
                last_rates = Some(r);
                dirty = true;
            }
            dirty |= self.keys(camera.as_ref(), shown.as_ref());
            if let Some(shared) = &camera {
                let now = Instant::now();
                // At most a tenth of a second per update, so a stall does not jump.
                let dt = now.saturating_duration_since(last_update).as_secs_f32().min(0.1);
                last_update = now;
                dirty |= self.steer_camera(shared, &mut last_mouse, dt);
            }
            let drew = dirty;
            let ok = if dirty {
                dirty = false;
                self.compose(shown.as_ref(), last_rates.as_ref(), camera.as_ref());
                self.window.update_with_buffer(&self.buffer, self.width, self.height).is_ok()
            } else {
                self.window.update();
                true
            };
            if !ok {
                return true;
            }
            // An idle window polls its input less often: a resting view then
            // costs about 1 % of a core, and a key press still lasts several polls.
            std::thread::sleep(Duration::from_millis(if drew { 1 } else { IDLE_POLL_MS }));
        }
    }

    /// Sets the samples per pixel at which a resting camera is converged.
    pub fn set_max_spp(&mut self, max_spp: u32) {
        self.opts.max_spp = max_spp;
    }

    /// The movement speed now, in scene units per second.
    fn speed(&self, c: &CameraDesc) -> f32 {
        let base = match self.opts.scene_info.get() {
            Some(i) => (i.bounds.1 - i.bounds.0).length() * MOVE_PER_S,
            None => (c.look_at - c.eye).length() * MOVE_PER_S,
        };
        base.max(1e-6) * self.speed_factor
    }

    /// Draws the frame and the overlays into the buffer.
    fn compose(&mut self, shown: Option<&ShownFrame>, rates: Option<&Rates>, camera: Option<&SharedCamera>) {
        let scale = hud::scale_for(self.width);
        let Some(f) = shown.filter(|f| f.frame.width as usize == self.width && f.frame.height as usize == self.height)
        else {
            self.buffer.fill(0);
            let lines = hud::loading_lines(rates);
            hud::draw_panel(&mut self.buffer, self.width, self.height, 8, 8, &lines, scale);
            return;
        };
        for (dst, p) in self.buffer.iter_mut().zip(&f.frame.pixels) {
            *dst = (u32::from(p[0]) << 16) | (u32::from(p[1]) << 8) | u32::from(p[2]);
        }
        if self.help {
            let lines: Vec<String> = hud::HELP.iter().map(|s| s.to_string()).collect();
            hud::draw_panel(&mut self.buffer, self.width, self.height, 8, 8, &lines, scale);
        } else if self.hud {
            let cam = camera.and_then(|c| *c.lock().unwrap_or_else(|e| e.into_inner())).unwrap_or(f.camera);
            let state =
                HudState { samples: f.samples, max_spp: self.opts.max_spp, camera: cam, speed: self.speed(&cam) };
            let lines = hud::hud_lines(&rates.cloned().unwrap_or_default(), &state);
            hud::draw_panel(&mut self.buffer, self.width, self.height, 4, 4, &lines, scale);
        }
    }

    /// The keys that act once per press; returns whether the view must be redrawn.
    fn keys(&mut self, camera: Option<&SharedCamera>, shown: Option<&ShownFrame>) -> bool {
        let pressed = |w: &Window, keys: &[Key]| keys.iter().any(|&k| w.is_key_pressed(k, KeyRepeat::No));
        let mut redraw = false;
        if pressed(&self.window, &[Key::H]) {
            self.hud = !self.hud;
            redraw = true;
        }
        if pressed(&self.window, &[Key::F1, Key::Slash]) {
            self.help = !self.help;
            redraw = true;
        }
        let mut steps = 0i32;
        if pressed(&self.window, &[Key::Equal, Key::NumPadPlus]) {
            steps += 1;
        }
        if pressed(&self.window, &[Key::Minus, Key::NumPadMinus]) {
            steps -= 1;
        }
        if let Some((_, dy)) = self.window.get_scroll_wheel() {
            steps += dy.signum() as i32;
        }
        if steps != 0 {
            self.speed_factor = (self.speed_factor * SPEED_STEP.powi(steps)).clamp(1e-4, 1e4);
            redraw = true;
        }
        if pressed(&self.window, &[Key::P]) {
            match shown {
                Some(f) => {
                    let path = self.opts.screenshot_dir.join(format!("rtrt-frame-{:06}.png", f.frame.id));
                    match write_screenshot(&path, f, &self.opts.settings) {
                        Ok(()) => info!(path = %path.display(), samples = f.samples, "screenshot written"),
                        Err(e) => warn!("screenshot not written: {e}"),
                    }
                }
                None => warn!("no frame to take a screenshot of yet"),
            }
        }
        let Some(shared) = camera else { return redraw };
        let current = *shared.lock().unwrap_or_else(|e| e.into_inner());
        if pressed(&self.window, &[Key::R]) {
            if let Some(home) = self.opts.scene_info.get().map(|i| i.camera) {
                *shared.lock().unwrap_or_else(|e| e.into_inner()) = Some(home);
                self.speed_factor = 1.0;
                redraw = true;
            }
        }
        if let Some(c) = current {
            if pressed(&self.window, &[Key::C]) {
                println!("{}", manifest_line(&c));
            }
            if pressed(&self.window, &[Key::K]) {
                let since = self.last_key.map(|t| t.elapsed().as_secs_f32());
                match append_keyframe(&self.opts.record_path, &c, since) {
                    Ok(t) => {
                        self.last_key = Some(Instant::now());
                        info!(path = %self.opts.record_path.display(), time = t, "keyframe recorded");
                    }
                    Err(e) => warn!("keyframe not recorded: {e}"),
                }
            }
        }
        redraw
    }

    /// Applies keyboard and mouse input to the shared camera; returns
    /// whether it moved. `dt` is the time since the previous update: keys
    /// move and turn at a rate per second, whatever the window's update rate.
    fn steer_camera(&self, shared: &SharedCamera, last_mouse: &mut Option<(f32, f32)>, dt: f32) -> bool {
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
            return false;
        }
        let mut guard = shared.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = guard.as_mut() {
            let fast = if key(&[Key::LeftShift, Key::RightShift]) > 0.0 { FAST } else { 1.0 };
            let step = self.speed(c) * fast * dt;
            *c = steer(c, forward, right, up, yaw, pitch, step);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn title_says_loading_until_the_first_frame() {
        let w = |name: &str, loading_s| crate::stats::WorkerRate { name: name.into(), loading_s, ..Default::default() };
        let per_worker = vec![w("a", None), w("b", Some(2.0))];
        let r = Rates { fps: 12.5, wire_mb_per_s: 3.0, workers: 2, per_worker, ..Default::default() };
        assert_eq!(title(r.clone(), false), "rtrt - loading: 1 of 2 workers ready");
        assert_eq!(title(r, true), "rtrt - 12.5 fps - 3.00 MB/s - 2 workers");
        let idle = Rates { workers: 1, ..Default::default() };
        assert_eq!(title(idle, true), "rtrt - at rest - 1 worker");
    }

    #[test]
    fn recorded_keyframes_replay_as_a_camera_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("walk.txt");
        let a = CameraDesc { eye: Vec3::new(0.1, 1.0, 5.0), look_at: Vec3::Y, up: Vec3::Y, fov_y_deg: 40.0 };
        let b = CameraDesc { eye: Vec3::new(-2.5, 1.25, 3.0), ..a };
        assert_eq!(append_keyframe(&path, &a, None), Ok(0.0));
        assert_eq!(append_keyframe(&path, &b, Some(0.5)), Ok(0.5));
        assert_eq!(append_keyframe(&path, &b, None), Ok(0.5 + FIRST_KEY_GAP_S), "a new recording goes on after a gap");
        let keys = parse_keyframes(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(keys.len(), 3);
        assert_eq!((keys[0].camera, keys[1].camera), (a, b), "cameras come back bit for bit");
        std::fs::write(&path, "not a keyframe\n").unwrap();
        assert!(append_keyframe(&path, &a, None).is_err(), "a file that does not parse is left alone");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "not a keyframe\n");
    }

    #[test]
    fn manifest_line_is_the_manifest_camera_format() {
        let c = CameraDesc { eye: Vec3::new(278.0, 273.0, -800.0), look_at: Vec3::Z, up: Vec3::Y, fov_y_deg: 39.3 };
        assert_eq!(
            manifest_line(&c),
            "camera = { eye = [278.0, 273.0, -800.0], look_at = [0.0, 0.0, 1.0], up = [0.0, 1.0, 0.0], fov_y_deg = 39.3 }"
        );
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
