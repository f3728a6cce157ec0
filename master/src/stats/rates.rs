//! The numbers of the last second, for the log, the window title and the
//! heads-up display.

use std::time::Instant;

use super::{LoadNote, Mark, Stats, WorkerId, LINK_100MBIT_BYTES_PER_S, LINK_1GBIT_BYTES_PER_S};

/// Bytes per frame over an interval, and the frame rates links would bound.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PerFrame {
    /// Pixel payload bytes per frame.
    pub wire_bytes: f64,
    /// Plain RGB8 bytes per frame.
    pub raw_bytes: f64,
    /// Framed result message bytes per frame.
    pub message_bytes: f64,
    /// Frames per second a 100 Mbit/s link would carry (`None` if nothing was sent).
    pub link_bound_fps_100mbit: Option<f64>,
    /// Frames per second a 1 Gbit/s link would carry (`None` if nothing was sent).
    pub link_bound_fps_1gbit: Option<f64>,
}

impl PerFrame {
    /// The byte counts over `frames` frames; `None` without frames.
    pub(super) fn new(frames: usize, wire: u64, raw: u64, message: u64) -> Option<PerFrame> {
        if frames == 0 {
            return None;
        }
        let f = frames as f64;
        let message_bytes = message as f64 / f;
        let bound = |link: f64| (message_bytes > 0.0).then(|| link / message_bytes);
        Some(PerFrame {
            wire_bytes: wire as f64 / f,
            raw_bytes: raw as f64 / f,
            message_bytes,
            link_bound_fps_100mbit: bound(LINK_100MBIT_BYTES_PER_S),
            link_bound_fps_1gbit: bound(LINK_1GBIT_BYTES_PER_S),
        })
    }
}

/// The worker the oldest frame in flight waits for.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct HoldingBack {
    /// Its id.
    pub worker: WorkerId,
    /// The name it announced.
    pub name: String,
    /// How long it has held the job the frame waits for, milliseconds.
    pub held_ms: u64,
}

/// The numbers of the last second, for the log and the window title.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rates {
    /// Frames per second.
    pub fps: f64,
    /// Pixel payload megabytes (10^6) per second.
    pub wire_mb_per_s: f64,
    /// Plain RGB8 megabytes per second.
    pub raw_mb_per_s: f64,
    /// Workers connected now.
    pub workers: usize,
    /// Bytes per frame and link bounds of the frames shown in the interval
    /// (`None` if none was).
    pub per_frame: Option<PerFrame>,
    /// The worker holding the oldest frame back: one whose job of it has been
    /// out for several median turnarounds (`None` if none is).
    pub holding_back: Option<HoldingBack>,
    /// Each connected worker, in the order they joined.
    pub per_worker: Vec<WorkerRate>,
}

/// One connected worker's share of the last interval, for the window.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WorkerRate {
    /// The name it announced.
    pub name: String,
    /// Tiles of it accepted per second.
    pub tiles_per_s: f64,
    /// Seconds it has been loading the scene, while it has not finished.
    pub loading_s: Option<f64>,
    /// What it last said about its load, while it has not finished.
    pub load: Option<LoadNote>,
}

impl Stats {
    /// The rates since the previous call.
    pub fn tick(&mut self, now: Instant) -> Rates {
        let last = self.last_tick;
        let dt = now.saturating_duration_since(last.at).as_secs_f64().max(1e-9);
        self.last_tick = Mark {
            at: now,
            frames: self.frames(),
            wire: self.wire_bytes,
            raw: self.raw_bytes,
            message: self.message_bytes,
        };
        let frames = self.frames() - last.frames;
        let per_worker = self
            .workers
            .values_mut()
            .filter(|w| w.left.is_none())
            .map(|w| {
                let tiles = w.tiles - std::mem::replace(&mut w.tiles_at_tick, w.tiles);
                WorkerRate {
                    name: w.name.clone(),
                    tiles_per_s: tiles as f64 / dt,
                    loading_s: (!w.ready).then(|| now.saturating_duration_since(w.joined).as_secs_f64()),
                    load: w.load.filter(|_| !w.ready),
                }
            })
            .collect();
        Rates {
            fps: frames as f64 / dt,
            wire_mb_per_s: (self.wire_bytes - last.wire) as f64 / dt / 1e6,
            raw_mb_per_s: (self.raw_bytes - last.raw) as f64 / dt / 1e6,
            workers: self.workers_connected(),
            per_frame: PerFrame::new(
                frames,
                self.wire_bytes - last.wire,
                self.raw_bytes - last.raw,
                self.message_bytes - last.message,
            ),
            holding_back: None,
            per_worker,
        }
    }
}
