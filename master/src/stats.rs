//! Run statistics: frame rate, latency, wire traffic, fault counters and
//! per-worker throughput.
//!
//! The server records events here (under its state lock, never across an
//! await); once a second [`Stats::tick`] yields a one-line report for the log
//! and the window title, and at exit [`Stats::summary`] gives the
//! `--stats-json` document.
//!
//! `wire_bytes` counts the pixel payload bytes of tile results as they
//! arrived (lz4 or raw; zero for "unchanged"), `raw_bytes` what the same
//! tiles weigh as plain RGB8, so `compression_ratio = raw_bytes / wire_bytes`.
//! `message_bytes` counts the whole framed result messages (payloads, AOV
//! planes, header fields and length prefixes): what the link from the
//! workers carries, before TCP/IP. The link bounds divide a link's bytes per
//! second by the message bytes per frame shown: the frame rate a 100 Mbit/s
//! or 1 Gbit/s link would allow if it carried nothing else.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use rtrt_proto::LoadStage;
use serde_json::{json, Value};

use crate::queue::{PaceReport, WorkerId};

/// What is known about one worker connection.
#[derive(Clone, Debug)]
pub struct WorkerStats {
    /// The name the worker announced.
    pub name: String,
    /// Render threads it announced (for `busy_frac`).
    pub threads: u32,
    /// Tiles it delivered that were accepted.
    pub tiles: u64,
    /// Sum of its reported render times, microseconds.
    pub busy_us: u64,
    /// When it joined.
    pub joined: Instant,
    /// When it left, if it did.
    pub left: Option<Instant>,
    /// Its measured pace and fault counters, as last copied from the queue.
    pub pace: PaceReport,
    /// Whether it has loaded the scene (it gets jobs only then).
    pub ready: bool,
    /// What it last said about its load, while it loads.
    pub load: Option<LoadNote>,
    /// Liveness probes it was sent (`pace.stalls` of them went unanswered).
    pub probes: u64,
    /// The answer time its last probe was given, milliseconds.
    pub answer_ms: f64,
    /// `tiles` at the previous [`Stats::tick`].
    tiles_at_tick: u64,
}

impl WorkerStats {
    /// Seconds connected up to `now` (or until it left).
    fn seconds(&self, now: Instant) -> f64 {
        self.left.unwrap_or(now).saturating_duration_since(self.joined).as_secs_f64().max(1e-9)
    }
}

/// What a loading worker last said it was doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct LoadNote {
    /// The step.
    pub stage: LoadStage,
    /// Thousandths of the step done, where known (at most 1000).
    pub permille: Option<u16>,
}

/// The counters of a run; see the module docs.
#[derive(Debug)]
pub struct Stats {
    /// When the run started.
    started: Instant,
    /// When each frame was shown (or otherwise released), in order.
    frame_shown: Vec<Instant>,
    /// Per frame, milliseconds from its first job going out to its release.
    latencies_ms: Vec<f64>,
    /// Pixel payload bytes received.
    pub wire_bytes: u64,
    /// The same tiles as plain RGB8.
    pub raw_bytes: u64,
    /// AOV plane payload bytes received.
    pub aov_wire_bytes: u64,
    /// The same AOVs as plain `f32` (16 bytes per pixel).
    pub aov_raw_bytes: u64,
    /// Framed result messages received, in bytes (see the module docs).
    pub message_bytes: u64,
    /// Accepted tiles sent as "unchanged".
    pub tiles_unchanged: u64,
    /// Accepted tiles in total.
    pub tiles: u64,
    /// Jobs taken back from a worker (disconnect, error, lease expiry).
    pub lost_jobs: u64,
    /// Jobs a worker took and had not answered when its connection ended
    /// (error, silence, disconnect): re-queued, or already finished by a
    /// tail copy.
    pub abandoned_jobs: u64,
    /// Workers that connected again under a name seen before.
    pub reconnects: u64,
    /// Speculative copies handed out.
    pub duplicates_sent: u64,
    /// Results dropped because another copy won or their frame was gone.
    pub results_dropped: u64,
    /// Verification renders compared.
    pub verify_checked: u64,
    /// Verification renders whose pixel hash differed.
    pub verify_mismatches: u64,
    /// Peers refused at the handshake (bad token, garbage, wrong version).
    pub rejected_peers: u64,
    /// Workers that were sent the scene's files (they had no matching copy).
    pub scene_uploads: u64,
    /// Per worker connection.
    workers: BTreeMap<WorkerId, WorkerStats>,
    /// State at the previous [`Stats::tick`].
    last_tick: Mark,
}

/// The counters [`Stats::tick`] takes differences of.
#[derive(Clone, Copy, Debug)]
struct Mark {
    /// When.
    at: Instant,
    /// Frames shown.
    frames: usize,
    /// Pixel payload bytes.
    wire: u64,
    /// Plain RGB8 bytes.
    raw: u64,
    /// Framed result message bytes.
    message: u64,
}

/// Bytes per second of a 100 Mbit/s link.
pub const LINK_100MBIT_BYTES_PER_S: f64 = 100e6 / 8.0;
/// Bytes per second of a 1 Gbit/s link.
pub const LINK_1GBIT_BYTES_PER_S: f64 = 1e9 / 8.0;

/// What one tile result brought, in bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ResultBytes {
    /// Pixel payload as it arrived (lz4 or raw; zero for "unchanged").
    pub wire: u64,
    /// The pixels as plain RGB8.
    pub raw: u64,
    /// AOV plane payload as it arrived (zero without AOVs).
    pub aov_wire: u64,
    /// The AOVs as plain `f32` (zero without AOVs).
    pub aov_raw: u64,
    /// The whole framed message, length prefix included.
    pub message: u64,
}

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
    fn new(frames: usize, wire: u64, raw: u64, message: u64) -> Option<PerFrame> {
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

/// The value at quantile `q` (0..=1) of `sorted` (nearest rank).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

impl Stats {
    /// Empty counters for a run starting `now`.
    pub fn new(now: Instant) -> Self {
        Stats {
            started: now,
            frame_shown: Vec::new(),
            latencies_ms: Vec::new(),
            wire_bytes: 0,
            raw_bytes: 0,
            aov_wire_bytes: 0,
            aov_raw_bytes: 0,
            message_bytes: 0,
            tiles_unchanged: 0,
            tiles: 0,
            lost_jobs: 0,
            abandoned_jobs: 0,
            reconnects: 0,
            duplicates_sent: 0,
            results_dropped: 0,
            verify_checked: 0,
            verify_mismatches: 0,
            rejected_peers: 0,
            scene_uploads: 0,
            workers: BTreeMap::new(),
            last_tick: Mark { at: now, frames: 0, wire: 0, raw: 0, message: 0 },
        }
    }

    /// A worker finished its handshake.
    pub fn worker_joined(&mut self, id: WorkerId, name: &str, threads: u32, now: Instant) {
        if self.workers.values().any(|w| w.name == name) {
            self.reconnects += 1;
        }
        let ws = WorkerStats {
            name: name.to_string(),
            threads,
            tiles: 0,
            busy_us: 0,
            joined: now,
            left: None,
            pace: PaceReport::default(),
            ready: false,
            load: None,
            probes: 0,
            answer_ms: 0.0,
            tiles_at_tick: 0,
        };
        self.workers.insert(id, ws);
    }

    /// A worker has loaded the scene.
    pub fn worker_ready(&mut self, id: WorkerId) {
        if let Some(w) = self.workers.get_mut(&id) {
            w.ready = true;
            w.load = None;
        }
    }

    /// A loading worker said how far it has got (ignored once it is ready).
    pub fn worker_loading(&mut self, id: WorkerId, note: LoadNote) {
        if let Some(w) = self.workers.get_mut(&id).filter(|w| !w.ready) {
            w.load = Some(note);
        }
    }

    /// A worker's connection ended.
    pub fn worker_left(&mut self, id: WorkerId, now: Instant) {
        if let Some(w) = self.workers.get_mut(&id) {
            w.left.get_or_insert(now);
        }
    }

    /// `id` was sent a liveness probe that may go unanswered for `answer`.
    pub fn probe_sent(&mut self, id: WorkerId, answer: std::time::Duration) {
        if let Some(w) = self.workers.get_mut(&id) {
            w.probes += 1;
            w.answer_ms = answer.as_secs_f64() * 1e3;
        }
    }

    /// Records `id`'s latest pace and fault counters.
    pub fn set_pace(&mut self, id: WorkerId, pace: PaceReport) {
        if let Some(w) = self.workers.get_mut(&id) {
            w.pace = pace;
        }
    }

    /// Ids of the workers connected now.
    pub fn connected_ids(&self) -> Vec<WorkerId> {
        self.workers.iter().filter(|(_, w)| w.left.is_none()).map(|(&id, _)| id).collect()
    }

    /// The name `id` announced.
    pub fn worker_name(&self, id: WorkerId) -> Option<&str> {
        self.workers.get(&id).map(|w| w.name.as_str())
    }

    /// Speculative copies won and lost, over all workers.
    pub fn copies_won_lost(&self) -> (u64, u64) {
        self.workers.values().fold((0, 0), |(w, l), s| (w + s.pace.copies_won, l + s.pace.copies_lost))
    }

    /// Workers connected now.
    pub fn workers_connected(&self) -> usize {
        self.workers.values().filter(|w| w.left.is_none()).count()
    }

    /// A tile result was received (accepted or not): traffic and busy time.
    pub fn result_received(&mut self, id: WorkerId, bytes: ResultBytes, render_us: u64) {
        self.wire_bytes += bytes.wire;
        self.raw_bytes += bytes.raw;
        self.aov_wire_bytes += bytes.aov_wire;
        self.aov_raw_bytes += bytes.aov_raw;
        self.message_bytes += bytes.message;
        if let Some(w) = self.workers.get_mut(&id) {
            w.busy_us += render_us;
        }
    }

    /// A tile result was accepted into a frame.
    pub fn tile_accepted(&mut self, id: WorkerId, unchanged: bool) {
        self.tiles += 1;
        self.tiles_unchanged += unchanged as u64;
        if let Some(w) = self.workers.get_mut(&id) {
            w.tiles += 1;
        }
    }

    /// A frame was released `latency` after its first job went out.
    pub fn frame_shown(&mut self, now: Instant, latency: Duration) {
        self.frame_shown.push(now);
        self.latencies_ms.push(latency.as_secs_f64() * 1e3);
    }

    /// Frames released so far.
    pub fn frames(&self) -> usize {
        self.frame_shown.len()
    }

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

    /// The `--stats-json` document.
    pub fn summary(&self, now: Instant) -> Value {
        let mut fps: Vec<f64> = self
            .frame_shown
            .windows(2)
            .map(|w| 1.0 / w[1].saturating_duration_since(w[0]).as_secs_f64().max(1e-9))
            .collect();
        fps.sort_by(f64::total_cmp);
        let fps_mean = match (self.frame_shown.first(), self.frame_shown.last()) {
            (Some(a), Some(b)) if self.frame_shown.len() > 1 => {
                (self.frame_shown.len() - 1) as f64 / b.saturating_duration_since(*a).as_secs_f64().max(1e-9)
            }
            _ => 0.0,
        };
        let mut lat = self.latencies_ms.clone();
        lat.sort_by(f64::total_cmp);
        let lat_mean = if lat.is_empty() { 0.0 } else { lat.iter().sum::<f64>() / lat.len() as f64 };
        let secs = now.saturating_duration_since(self.started).as_secs_f64().max(1e-9);
        let per_frame = PerFrame::new(self.frames(), self.wire_bytes, self.raw_bytes, self.message_bytes);
        let workers: Vec<Value> = self
            .workers
            .values()
            .map(|w| {
                let s = w.seconds(now);
                json!({
                    "name": w.name,
                    "threads": w.threads,
                    "tiles": w.tiles,
                    "tiles_per_s": w.tiles as f64 / s,
                    "busy_frac": (w.busy_us as f64 / 1e6 / (s * w.threads.max(1) as f64)).min(1.0),
                    "seconds": s,
                    "measured_tiles_per_s": w.pace.tiles_per_s,
                    "window": w.pace.window,
                    "results": w.pace.results,
                    "jobs_taken_back": w.pace.taken_back,
                    "jobs_outrun": w.pace.outrun,
                    "copies_sent": w.pace.copies_sent,
                    "copies_won": w.pace.copies_won,
                    "copies_lost": w.pace.copies_lost,
                    "probes": w.probes,
                    "stalls": w.pace.stalls,
                    "probe_answer_ms": w.answer_ms,
                })
            })
            .collect();
        json!({
            "frames": self.frames(),
            "seconds": secs,
            "fps_mean": fps_mean,
            "fps_median": quantile(&fps, 0.5),
            "fps_p5": quantile(&fps, 0.05),
            "frame_latency_ms": { "mean": lat_mean, "median": quantile(&lat, 0.5) },
            "tiles": self.tiles,
            "wire_bytes": self.wire_bytes,
            "raw_bytes": self.raw_bytes,
            "wire_mb_per_s": self.wire_bytes as f64 / secs / 1e6,
            "raw_mb_per_s": self.raw_bytes as f64 / secs / 1e6,
            "compression_ratio": if self.wire_bytes == 0 { 0.0 } else { self.raw_bytes as f64 / self.wire_bytes as f64 },
            "wire_bytes_per_frame": per_frame.map(|p| p.wire_bytes),
            "raw_bytes_per_frame": per_frame.map(|p| p.raw_bytes),
            "message_bytes": self.message_bytes,
            "message_bytes_per_frame": per_frame.map(|p| p.message_bytes),
            "link_bound_fps_100mbit": per_frame.and_then(|p| p.link_bound_fps_100mbit),
            "link_bound_fps_1gbit": per_frame.and_then(|p| p.link_bound_fps_1gbit),
            "aov_wire_bytes": self.aov_wire_bytes,
            "aov_raw_bytes": self.aov_raw_bytes,
            "tiles_unchanged": self.tiles_unchanged,
            "lost_jobs": self.lost_jobs,
            "abandoned_jobs": self.abandoned_jobs,
            "reconnects": self.reconnects,
            "duplicates_sent": self.duplicates_sent,
            "copies_won": self.copies_won_lost().0,
            "copies_lost": self.copies_won_lost().1,
            "jobs_taken_back": self.workers.values().map(|w| w.pace.taken_back).sum::<u64>(),
            "jobs_outrun": self.workers.values().map(|w| w.pace.outrun).sum::<u64>(),
            "probes": self.workers.values().map(|w| w.probes).sum::<u64>(),
            "stalls": self.workers.values().map(|w| w.pace.stalls).sum::<u64>(),
            "results_dropped": self.results_dropped,
            "verify_checked": self.verify_checked,
            "verify_mismatches": self.verify_mismatches,
            "rejected_peers": self.rejected_peers,
            "scene_uploads": self.scene_uploads,
            "workers": workers,
        })
    }
}

/// The few lines a headless run prints at its end, from a
/// [`Stats::summary`] document: frames, frame rate, wire megabytes per
/// second, and each worker's share of the tiles.
pub fn summary_text(summary: &Value) -> String {
    use std::fmt::Write;
    let num = |v: &Value| v.as_f64().unwrap_or(0.0);
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{} frames in {:.1} s: {:.1} fps, {:.2} MB/s of pixels over the wire ({:.1}x compression)",
        summary["frames"].as_u64().unwrap_or(0),
        num(&summary["seconds"]),
        num(&summary["fps_mean"]),
        num(&summary["wire_mb_per_s"]),
        num(&summary["compression_ratio"]),
    );
    let workers = summary["workers"].as_array().map(Vec::as_slice).unwrap_or_default();
    let total: f64 = workers.iter().map(|w| num(&w["tiles"])).sum();
    for w in workers {
        let tiles = num(&w["tiles"]);
        let _ = writeln!(
            o,
            "  {:<16} {:>8} tiles {:>5.1} % {:>8.1} tiles/s",
            w["name"].as_str().unwrap_or("?"),
            tiles,
            if total > 0.0 { 100.0 * tiles / total } else { 0.0 },
            num(&w["tiles_per_s"]),
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 5.0);
        assert_eq!(quantile(&[], 0.5), 0.0);
    }

    #[test]
    fn no_frames_no_per_frame_figures() {
        let t = Instant::now();
        let j = Stats::new(t).summary(t);
        for key in ["wire_bytes_per_frame", "message_bytes_per_frame", "link_bound_fps_100mbit", "link_bound_fps_1gbit"]
        {
            assert!(j[key].is_null(), "{key}: {j}");
        }
    }

    #[test]
    fn summary_has_the_documented_fields() {
        let t = Instant::now();
        let mut s = Stats::new(t);
        s.worker_joined(1, "a", 2, t);
        s.worker_left(1, t + Duration::from_secs(1));
        s.worker_joined(2, "a", 2, t + Duration::from_secs(1));
        for i in 0..5u64 {
            s.result_received(2, ResultBytes { wire: 100, raw: 300, message: 150, ..Default::default() }, 200_000);
            s.tile_accepted(2, i == 0);
            s.frame_shown(t + Duration::from_millis(100 * i), Duration::from_millis(10 + i));
        }
        let r = s.tick(t + Duration::from_secs(1));
        assert!((r.fps - 5.0).abs() < 1e-9);
        assert_eq!(r.workers, 1);
        let p = r.per_frame.unwrap();
        assert_eq!((p.wire_bytes, p.raw_bytes, p.message_bytes), (100.0, 300.0, 150.0));
        assert!((p.link_bound_fps_100mbit.unwrap() - 12.5e6 / 150.0).abs() < 1e-6);
        assert!((p.link_bound_fps_1gbit.unwrap() - 125e6 / 150.0).abs() < 1e-6);
        // A second without frames has no per-frame figures.
        assert_eq!(s.tick(t + Duration::from_secs(2)).per_frame, None);
        let j = s.summary(t + Duration::from_secs(2));
        assert_eq!(j["frames"], 5);
        assert_eq!(j["reconnects"], 1);
        assert!((j["fps_mean"].as_f64().unwrap() - 10.0).abs() < 1e-6);
        assert!((j["fps_median"].as_f64().unwrap() - 10.0).abs() < 1e-6);
        assert!((j["frame_latency_ms"]["median"].as_f64().unwrap() - 12.0).abs() < 1e-9);
        assert_eq!(j["compression_ratio"], 3.0);
        assert_eq!(j["tiles_unchanged"], 1);
        assert_eq!(j["wire_bytes_per_frame"], 100.0);
        assert_eq!(j["raw_bytes_per_frame"], 300.0);
        assert_eq!(j["message_bytes_per_frame"], 150.0);
        assert!((j["link_bound_fps_1gbit"].as_f64().unwrap() - 125e6 / 150.0).abs() < 1e-6);
        assert!((j["link_bound_fps_100mbit"].as_f64().unwrap() - 12.5e6 / 150.0).abs() < 1e-6);
        let text = summary_text(&j);
        assert!(text.starts_with("5 frames in 2.0 s: 10.0 fps"), "{text}");
        assert!(text.contains("a                       0 tiles   0.0 %"), "{text}");
        assert!(text.contains("a                       5 tiles 100.0 %"), "{text}");
        let w = &j["workers"][1];
        assert_eq!(w["name"], "a");
        assert_eq!(w["tiles"], 5);
        assert!((w["busy_frac"].as_f64().unwrap() - 0.5).abs() < 1e-6);
        for key in [
            "fps_p5",
            "wire_bytes",
            "raw_bytes",
            "wire_mb_per_s",
            "raw_mb_per_s",
            "lost_jobs",
            "abandoned_jobs",
            "duplicates_sent",
            "verify_mismatches",
            "message_bytes",
            "aov_wire_bytes",
            "aov_raw_bytes",
        ] {
            assert!(!j[key].is_null(), "{key}");
        }
    }
}
