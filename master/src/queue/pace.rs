//! One worker's measured pace (the figures its share and its lateness are
//! judged by) and the running medians the queue keeps over all workers.

use std::collections::BTreeMap;
use std::time::Instant;

use super::JobId;

/// What the queue knows of one worker's pace and faults, for statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PaceReport {
    /// Measured tiles per second through its link (`None` before its first result).
    pub tiles_per_s: Option<f64>,
    /// The window it was last given while jobs were pending (jobs it may hold at once).
    pub window: usize,
    /// Jobs it holds now (answered or not by others).
    pub holding: usize,
    /// Results it returned (accepted or dropped).
    pub results: u64,
    /// Its leases that expired (the job went back to the queue).
    pub taken_back: u64,
    /// Jobs it held that another worker's result finished first.
    pub outrun: u64,
    /// Speculative copies it was given.
    pub copies_sent: u64,
    /// Its copies whose result came first.
    pub copies_won: u64,
    /// Its copies finished first by another worker.
    pub copies_lost: u64,
    /// Liveness probes it left unanswered while holding jobs (stopped,
    /// swapped out, or its link went dead).
    pub stalls: u64,
}

/// How fast one worker returns results; see the module docs.
#[derive(Debug)]
pub(super) struct Pace {
    /// Jobs it was sent and has not answered, with when and whether as a
    /// copy (expired and outrun ones included: it may still answer them).
    pub(super) out: BTreeMap<JobId, (Instant, bool)>,
    /// Moving average of the seconds between its results while it held work.
    pub(super) interval_s: Option<f64>,
    /// Moving average of its jobs' seconds from lease to result.
    pub(super) turnaround_s: Option<f64>,
    /// When its last result came.
    pub(super) last_result: Option<Instant>,
    /// Jobs it has earned the right to hold.
    pub(super) earned: usize,
    /// Whether it has left a liveness probe unanswered (and said nothing since).
    pub(super) unresponsive: bool,
    /// Counters and the last window, for statistics.
    pub(super) report: PaceReport,
}

impl Pace {
    /// A worker that has not returned anything yet.
    pub(super) fn new(initial_window: usize) -> Self {
        Pace {
            out: BTreeMap::new(),
            interval_s: None,
            turnaround_s: None,
            last_result: None,
            earned: initial_window.max(1),
            unresponsive: false,
            report: PaceReport::default(),
        }
    }

    /// When its oldest unanswered job was sent (`None`: it holds nothing).
    fn oldest_out(&self) -> Option<Instant> {
        self.out.values().map(|&(t, _)| t).min()
    }

    /// Seconds since it last made progress while holding work: since its
    /// last result or its oldest job's lease, whichever is later (`None`:
    /// it holds nothing, so silence says nothing).
    pub(super) fn silent_for(&self, now: Instant) -> Option<f64> {
        let oldest = self.oldest_out()?;
        let since = self.last_result.map_or(oldest, |r| r.max(oldest));
        Some(now.saturating_duration_since(since).as_secs_f64())
    }

    /// Measured tiles per second at `now`: the moving average of the
    /// interval between results, or its silence while holding work if that
    /// is longer (a worker that just stopped is slow now, not after its
    /// next result).
    pub(super) fn speed(&self, now: Instant) -> Option<f64> {
        let ema = self.interval_s?;
        Some(1.0 / ema.max(self.silent_for(now).unwrap_or(0.0)).max(1e-6))
    }

    /// The speed its share is computed from: the measured one, or for a
    /// worker without a measurement `typical`, at most one job per the
    /// time it has held its oldest.
    pub(super) fn share_speed(&self, now: Instant, typical: f64) -> f64 {
        self.speed(now).unwrap_or_else(|| match self.oldest_out() {
            Some(oldest) => typical.min(1.0 / now.saturating_duration_since(oldest).as_secs_f64().max(1e-6)),
            None => typical,
        })
    }
}

/// Recent samples kept for a [`RecentMedian`].
const RECENT_SAMPLES: usize = 31;

/// The median of the last [`RECENT_SAMPLES`] values recorded.
#[derive(Debug, Default)]
pub(super) struct RecentMedian {
    samples: std::collections::VecDeque<f64>,
    median: Option<f64>,
}

impl RecentMedian {
    pub(super) fn record(&mut self, v: f64) {
        if self.samples.len() == RECENT_SAMPLES {
            self.samples.pop_front();
        }
        self.samples.push_back(v);
        let mut sorted = [0.0; RECENT_SAMPLES];
        let n = self.samples.len();
        for (d, s) in sorted.iter_mut().zip(&self.samples) {
            *d = *s;
        }
        sorted[..n].sort_by(f64::total_cmp);
        self.median = Some(sorted[n / 2]);
    }

    /// `None` until the first value.
    pub(super) fn get(&self) -> Option<f64> {
        self.median
    }
}
