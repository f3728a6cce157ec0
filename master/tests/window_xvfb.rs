//! The real window on a virtual X display: the master opens it, keys reach
//! it, and what it shows changes as a user would see it.
//!
//! Needs `Xvfb`, `xdotool` and `xwd` on the PATH; installs nothing and says
//! that it skipped where one is missing.
//!
//! Tests: `window_shows_the_scene_moves_with_keys_and_toggles_the_hud`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()))
}

/// Kills and reaps the child when dropped, so a failing test leaves no process.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// An RGB screenshot of the X display `display`, read from `xwd`'s output
/// (ZPixmap, 24 or 32 bits per pixel, either byte order).
struct Shot {
    width: usize,
    height: usize,
    rgb: Vec<[u8; 3]>,
}

impl Shot {
    fn take(display: &str) -> Shot {
        let out = Command::new("xwd").args(["-root", "-silent", "-display", display]).output().expect("xwd runs");
        assert!(out.status.success(), "xwd: {}", String::from_utf8_lossy(&out.stderr));
        let b = out.stdout;
        let field = |i: usize| u32::from_be_bytes([b[i * 4], b[i * 4 + 1], b[i * 4 + 2], b[i * 4 + 3]]) as usize;
        let (header, width, height, byte_order) = (field(0), field(4), field(5), field(7));
        let (bpp, line, ncolors) = (field(11), field(12), field(19));
        let (rmask, gmask, bmask) = (field(14) as u32, field(15) as u32, field(16) as u32);
        assert!(bpp == 32 || bpp == 24, "{bpp} bits per pixel");
        let data = &b[header + ncolors * 12..];
        let shift = |m: u32| m.trailing_zeros();
        let mut rgb = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                let at = y * line + x * bpp / 8;
                let mut bytes = [0u8; 4];
                bytes[..bpp / 8].copy_from_slice(&data[at..at + bpp / 8]);
                let v =
                    if byte_order == 0 { u32::from_le_bytes(bytes) } else { u32::from_be_bytes(bytes) >> (32 - bpp) };
                let c = |m: u32| ((v & m) >> shift(m)) as u8;
                rgb.push([c(rmask), c(gmask), c(bmask)]);
            }
        }
        Shot { width, height, rgb }
    }

    /// The pixels of the rectangle `w` x `h` at the top left.
    fn crop(&self, w: usize, h: usize) -> Vec<[u8; 3]> {
        (0..h.min(self.height))
            .flat_map(|y| self.rgb[y * self.width..y * self.width + w.min(self.width)].to_vec())
            .collect()
    }
}

fn xdotool(display: &str, args: &[&str]) -> String {
    let out = Command::new("xdotool").args(args).env("DISPLAY", display).output().expect("xdotool runs");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// Presses and releases `key`, held long enough for the window's next
/// update to see it down (as a person's press is).
fn tap(display: &str, key: &str) {
    xdotool(display, &["keydown", key]);
    std::thread::sleep(Duration::from_millis(150));
    xdotool(display, &["keyup", key]);
}

/// Waits until `f` holds, or fails naming `what` and showing the end of `log`.
fn wait_for(what: &str, timeout: Duration, log: &Path, mut f: impl FnMut() -> bool) {
    let end = Instant::now() + timeout;
    while !f() {
        if Instant::now() >= end {
            let text = std::fs::read_to_string(log).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(20).collect();
            panic!(
                "timed out waiting for {what}; the master's log ends:\n{}",
                tail.into_iter().rev().collect::<Vec<_>>().join("\n")
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn master_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_rtrt-master"))
}

/// How many pixels of the HUD's text colour the top-left corner holds.
fn hud_pixels(region: &[[u8; 3]]) -> usize {
    region.iter().filter(|p| **p == [0xf0, 0xf0, 0xf0]).count()
}

#[test]
fn window_shows_the_scene_moves_with_keys_and_toggles_the_hud() {
    let missing: Vec<&str> = ["Xvfb", "xdotool", "xwd"].into_iter().filter(|t| !on_path(t)).collect();
    if !missing.is_empty() {
        eprintln!("skipped: {} not installed", missing.join(", "));
        return;
    }
    assert!(rtrt_tests::bin("rtrt-worker").is_file(), "the worker binary is built");
    // Xvfb picks a free display and writes its number to our pipe.
    let mut xvfb = Command::new("Xvfb")
        .args(["-displayfd", "1", "-screen", "0", "400x300x24", "-nolisten", "tcp"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("Xvfb starts");
    let mut number = String::new();
    {
        use std::io::BufRead;
        let out = xvfb.stdout.take().unwrap();
        std::io::BufReader::new(out).read_line(&mut number).expect("Xvfb names its display");
    }
    let _xvfb = Reaped(xvfb);
    let display = format!(":{}", number.trim());
    assert!(display.len() > 1, "Xvfb named no display");
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("master.log");
    // The master opens its window once and runs headless if that fails, so
    // it starts only when the display serves a client.
    wait_for("the display to answer", Duration::from_secs(30), &log, || {
        Command::new("xdotool")
            .arg("getdisplaygeometry")
            .env("DISPLAY", &display)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    });
    let master = Command::new(master_bin())
        .args(["--scene", "builtin:default", "--width", "320", "--height", "240", "--max-spp", "4"])
        .args(["--local-workers", "2", "--worker-threads", "1"])
        .arg("--screenshot-dir")
        .arg(dir.path())
        .env("DISPLAY", &display)
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("RTRT_TOKEN")
        // A desktop whose input method is not running still gets the window.
        .env("XMODIFIERS", "@im=not-running")
        .env("XDG_CACHE_HOME", dir.path().join("cache"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("the master starts");
    let _master = Reaped(master);
    let mut window = String::new();
    wait_for("the window", Duration::from_secs(30), &log, || {
        window = xdotool(&display, &["search", "--name", "^rtrt"]);
        !window.is_empty()
    });
    let window = window.lines().next().unwrap().to_string();
    // The title leaves "loading" once the first frame is shown and the rates come.
    wait_for("the first frame", Duration::from_secs(60), &log, || {
        let t = xdotool(&display, &["getwindowname", &window]);
        t.starts_with("rtrt") && !t.contains("loading")
    });
    std::thread::sleep(Duration::from_millis(1500));
    let (w, h) = (320, 240);
    let before = Shot::take(&display).crop(w, h);
    let lit = before.iter().filter(|p| p.iter().any(|&c| c > 16)).count();
    assert!(lit > w * h / 4, "the window shows the scene, not black: {lit} lit pixels");
    assert!(hud_pixels(&before[..w * 60]) > 50, "the heads-up display is drawn");

    // Hold W: the camera moves, the view changes.
    xdotool(&display, &["windowfocus", "--sync", &window]);
    xdotool(&display, &["keydown", "w"]);
    std::thread::sleep(Duration::from_millis(700));
    xdotool(&display, &["keyup", "w"]);
    std::thread::sleep(Duration::from_millis(1500));
    let after = Shot::take(&display).crop(w, h);
    let changed = before.iter().zip(&after).filter(|(a, b)| a != b).count();
    assert!(changed > w * h / 10, "W moves the camera: {changed} pixels changed");

    // H hides the heads-up display.
    tap(&display, "h");
    std::thread::sleep(Duration::from_millis(800));
    let plain = Shot::take(&display).crop(w, h);
    assert!(hud_pixels(&plain[..w * 60]) < 10, "H hides the heads-up display");

    // P writes a screenshot of the frame, numbered.
    tap(&display, "p");
    wait_for("the screenshot", Duration::from_secs(10), &log, || {
        std::fs::read_dir(dir.path()).unwrap().flatten().any(|e| {
            let n = e.file_name().to_string_lossy().to_string();
            n.starts_with("rtrt-frame-") && n.ends_with(".png")
        })
    });
}
