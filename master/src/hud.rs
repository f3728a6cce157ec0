//! Text drawn into the window's frame: the heads-up display, the help page
//! and the loading notice, in an 8x8 bitmap font over a darkened panel.
//!
//! What it is: the lines each overlay says ([`hud_lines`], [`HELP`],
//! [`loading_lines`], plain functions of what the window knows, so they can
//! be tested) and the drawing of lines into a 0RGB buffer ([`draw_panel`]).
//! What it is not: the window or its keys (`display.rs`).

use rtrt_core::CameraDesc;

use crate::stats::{LoadNote, Rates, WorkerRate};

/// Every key of the window and what it does, as the help page lists them.
pub const HELP: &[&str] = &[
    "keys",
    "W/S, Up/Down   move forward / back",
    "A/D            move left / right",
    "Q/E            move down / up",
    "Left/Right     turn; drag (left button) to look",
    "Shift          move 4x faster",
    "+/-, wheel     movement speed up / down",
    "R              reset the view",
    "H              heads-up display on / off",
    "F1 or ?        this help",
    "P              screenshot (PNG, frame number in the name)",
    "C              print the camera as a manifest line",
    "K              append the camera to the camera-path file",
    "Esc            quit",
];

/// What the heads-up display reports besides the rates.
#[derive(Clone, Debug, PartialEq)]
pub struct HudState {
    /// Samples per pixel of the frame shown.
    pub samples: u32,
    /// Samples at which a resting camera stops.
    pub max_spp: u32,
    /// The camera of the frame shown.
    pub camera: CameraDesc,
    /// Movement speed, scene units per second.
    pub speed: f32,
}

/// The heads-up display's lines: rates of the last second, samples per
/// pixel, each worker's pace (or that it is loading), the camera.
pub fn hud_lines(r: &Rates, s: &HudState) -> Vec<String> {
    let ms = if r.fps > 0.0 { format!("{:.1} ms/frame", 1e3 / r.fps) } else { "- ms/frame".into() };
    let spp = if s.samples >= s.max_spp {
        format!("{} spp, converged", s.samples)
    } else {
        format!("{}/{} spp", s.samples, s.max_spp)
    };
    let mut lines = vec![format!("{:.1} fps  {ms}  {:.2} MB/s", r.fps, r.wire_mb_per_s), spp];
    lines.push(format!("{} worker{}", r.workers, if r.workers == 1 { "" } else { "s" }));
    for w in &r.per_worker {
        lines.push(match w.loading_s {
            Some(t) => format!("  {}  {} ({t:.0} s)", w.name, load_words(w.load)),
            None => format!("  {}  {:.0} tiles/s", w.name, w.tiles_per_s),
        });
    }
    let e = s.camera.eye;
    lines.push(format!("eye {:.2} {:.2} {:.2}  speed {:.3}/s", e.x, e.y, e.z, s.speed));
    lines.push("H: hide  F1: help".into());
    lines
}

/// A loading worker's step in a few words: "building 40 %", "reading the
/// scene files"; "loading the scene" before it has said.
pub fn load_words(note: Option<LoadNote>) -> String {
    let Some(n) = note else { return "loading the scene".into() };
    match n.permille {
        Some(p) => format!("{} {} %", n.stage.verb(), p.min(1000) / 10),
        None => format!("{} the scene files", n.stage.verb()),
    }
}

/// One line for the log and the window while workers load: how many are
/// ready, and the step of the one furthest on (the next to be ready), e.g.
/// "loading: 1 of 3 workers ready, building 40 %".
pub fn loading_headline(r: &Rates) -> String {
    if r.per_worker.is_empty() {
        return "loading: waiting for workers".into();
    }
    let loading: Vec<&WorkerRate> = r.per_worker.iter().filter(|w| w.loading_s.is_some()).collect();
    let n = r.per_worker.len();
    let mut line = format!("loading: {} of {n} worker{} ready", n - loading.len(), if n == 1 { "" } else { "s" });
    if let Some(furthest) = loading.iter().filter_map(|w| w.load).max() {
        line += &format!(", {}", load_words(Some(furthest)));
    }
    line
}

/// What the window says before its first frame: the headline of
/// [`loading_headline`], then each worker's step and how long it has been
/// at it.
pub fn loading_lines(r: Option<&Rates>) -> Vec<String> {
    let Some(r) = r else { return vec![loading_headline(&Rates::default())] };
    let mut lines = vec![loading_headline(r)];
    for w in &r.per_worker {
        lines.push(match w.loading_s {
            Some(t) => format!("  {}: {} ({t:.0} s)", w.name, load_words(w.load)),
            None => format!("  {}: ready", w.name),
        });
    }
    lines
}

/// Pixel scale of the font for a window `width` pixels wide.
pub fn scale_for(width: usize) -> usize {
    if width >= 1200 {
        2
    } else {
        1
    }
}

/// Draws `lines` at (`x`, `y`) of a `w` x `h` 0RGB buffer over a darkened
/// panel that fits them (clipped to the buffer), the font enlarged `scale`
/// times.
pub fn draw_panel(buf: &mut [u32], w: usize, h: usize, x: usize, y: usize, lines: &[String], scale: usize) {
    let scale = scale.max(1);
    let (cw, lh) = (8 * scale, 10 * scale);
    let cols = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let (pw, ph) = (cols * cw + 8 * scale, lines.len() * lh + 6 * scale);
    for py in y..(y + ph).min(h) {
        for p in &mut buf[py * w + x.min(w)..py * w + (x + pw).min(w)] {
            // A quarter of the brightness: white text stays readable on any frame.
            *p = (*p >> 2) & 0x3f3f3f;
        }
    }
    for (i, line) in lines.iter().enumerate() {
        draw_text(buf, w, h, x + 4 * scale, y + 3 * scale + i * lh, line, 0xf0f0f0, scale);
    }
}

/// Draws `text` with its top-left at (`x`, `y`), clipped to the buffer;
/// characters outside ASCII show as `?`.
#[allow(clippy::too_many_arguments)]
fn draw_text(buf: &mut [u32], w: usize, h: usize, x: usize, y: usize, text: &str, colour: u32, scale: usize) {
    for (i, ch) in text.chars().enumerate() {
        let code = if ch.is_ascii() { ch as usize } else { b'?' as usize };
        let glyph = font8x8::legacy::BASIC_LEGACY[code];
        let gx = x + i * 8 * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits >> col & 1 == 0 {
                    continue;
                }
                for dy in 0..scale {
                    for dx in 0..scale {
                        let (px, py) = (gx + col * scale + dx, y + row * scale + dy);
                        if px < w && py < h {
                            buf[py * w + px] = colour;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use rtrt_proto::LoadStage;

    fn state(samples: u32) -> HudState {
        let camera = CameraDesc { eye: Vec3::new(1.0, 2.5, -3.0), look_at: Vec3::ZERO, up: Vec3::Y, fov_y_deg: 45.0 };
        HudState { samples, max_spp: 64, camera, speed: 0.5 }
    }

    #[test]
    fn hud_says_rates_samples_workers_and_camera() {
        let r = Rates {
            fps: 20.0,
            wire_mb_per_s: 1.5,
            workers: 2,
            per_worker: vec![
                WorkerRate { name: "a".into(), tiles_per_s: 120.0, loading_s: None, load: None },
                WorkerRate { name: "b".into(), tiles_per_s: 0.0, loading_s: Some(3.2), load: None },
            ],
            ..Default::default()
        };
        let l = hud_lines(&r, &state(16));
        assert_eq!(l[0], "20.0 fps  50.0 ms/frame  1.50 MB/s");
        assert_eq!(l[1], "16/64 spp");
        assert_eq!(l[3], "  a  120 tiles/s");
        assert_eq!(l[4], "  b  loading the scene (3 s)");
        let mut building = r.clone();
        building.per_worker[1].load = Some(LoadNote { stage: LoadStage::Building, permille: Some(405) });
        assert_eq!(hud_lines(&building, &state(16))[4], "  b  building 40 % (3 s)");
        assert_eq!(l[5], "eye 1.00 2.50 -3.00  speed 0.500/s");
        assert_eq!(hud_lines(&r, &state(64))[1], "64 spp, converged");
        let idle = hud_lines(&Rates::default(), &state(64));
        assert_eq!(idle[0], "0.0 fps  - ms/frame  0.00 MB/s");
    }

    #[test]
    fn loading_says_how_many_workers_are_ready_and_how_far_the_next_one_is() {
        let worker = |name: &str, loading_s: Option<f64>, load: Option<(LoadStage, Option<u16>)>| WorkerRate {
            name: name.into(),
            tiles_per_s: 0.0,
            loading_s,
            load: load.map(|(stage, permille)| LoadNote { stage, permille }),
        };
        let rates = |per_worker: Vec<WorkerRate>| Rates { workers: per_worker.len(), per_worker, ..Default::default() };
        assert_eq!(loading_lines(None), vec!["loading: waiting for workers"]);
        assert_eq!(loading_lines(Some(&rates(vec![]))), vec!["loading: waiting for workers"]);
        let r = rates(vec![
            worker("a", None, None),
            worker("b", Some(4.0), Some((LoadStage::Building, Some(400)))),
            worker("c", Some(2.6), Some((LoadStage::Building, Some(129)))),
            worker("d", Some(1.0), Some((LoadStage::Receiving, None))),
            worker("e", Some(0.2), None),
        ]);
        assert_eq!(
            loading_lines(Some(&r)),
            vec![
                "loading: 1 of 5 workers ready, building 40 %",
                "  a: ready",
                "  b: building 40 % (4 s)",
                "  c: building 12 % (3 s)",
                "  d: receiving the scene files (1 s)",
                "  e: loading the scene (0 s)",
            ]
        );
        let early = rates(vec![worker("d", Some(1.0), Some((LoadStage::Reading, None))), worker("e", Some(0.2), None)]);
        assert_eq!(loading_headline(&early), "loading: 0 of 2 workers ready, reading the scene files");
        let one = rates(vec![worker("e", Some(0.2), None)]);
        assert_eq!(loading_headline(&one), "loading: 0 of 1 worker ready");
        let done =
            rates(vec![worker("a", None, None), worker("b", Some(9.0), Some((LoadStage::Building, Some(1000))))]);
        assert_eq!(loading_headline(&done), "loading: 1 of 2 workers ready, building 100 %");
    }

    #[test]
    fn help_lists_every_key_the_window_reads() {
        let text = HELP.join("\n");
        for key in ["W/S", "A/D", "Q/E", "Shift", "+/-", "wheel", "R ", "H ", "F1", "P ", "C ", "K ", "Esc"] {
            assert!(text.contains(key), "{key} in the help");
        }
    }

    #[test]
    fn panels_darken_and_text_is_drawn_inside_the_buffer() {
        let (w, h) = (64, 32);
        let mut buf = vec![0x808080u32; w * h];
        draw_panel(&mut buf, w, h, 2, 2, &["Hi".to_string(), "a very long line that is clipped".into()], 1);
        assert!(buf.contains(&0xf0f0f0), "text drawn");
        assert!(buf.contains(&0x202020), "panel darkened");
        assert_eq!(buf[0], 0x808080, "outside the panel untouched");
        // Past the edges: clipped, no panic.
        draw_panel(&mut buf, w, h, 60, 30, &["clipped".to_string()], 2);
    }
}
