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
//!
//! Beside this file: `rates.rs` (the last second's figures), `summary.rs`
//! (the `--stats-json` document and its closing lines) and `tests.rs`.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use rtrt_proto::LoadStage;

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
    /// Workers that were sent the built scene instead of its files.
    pub tree_uploads: u64,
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
            tree_uploads: 0,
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
}

mod rates;
mod summary;
#[cfg(test)]
mod tests;

pub use rates::{HoldingBack, PerFrame, Rates, WorkerRate};
pub use summary::summary_text;
