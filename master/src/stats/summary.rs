//! The `--stats-json` document and the lines a headless run prints from it.

use std::time::Instant;

use serde_json::{json, Value};

use super::{PerFrame, Stats};

/// The value at quantile `q` (0..=1) of `sorted` (nearest rank).
pub(super) fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

impl Stats {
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
            "tree_uploads": self.tree_uploads,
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
