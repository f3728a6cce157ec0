//! The tile work queue: which tile goes to which worker, how much each worker
//! may hold, and what happens when a worker is slow, stalls, dies or answers
//! twice.
//!
//! Pure logic, no I/O and no clock of its own (every call takes `now`), so the
//! invariants are unit-tested directly:
//!
//! * no tile is lost: a job stays in the queue until one result for it is
//!   accepted; a worker that disconnects ([`TileQueue::worker_gone`]) or lets a
//!   lease expire ([`TileQueue::expire`]) gives its jobs back;
//! * no tile is accepted twice: the first result wins, any later copy (a
//!   speculative copy, or a result for a retired frame) is reported as
//!   [`Completion::Dropped`];
//! * oldest first: job ids grow with frame and tile order, and the pending set
//!   is ordered by job id, so requeued jobs of an old frame go out before new
//!   frames' tiles;
//! * leases per job: each job's lease runs from when it was handed out; a
//!   result renews nothing else, so a worker that returns one result now and
//!   then still loses every job it holds without progress within one lease;
//! * shares by measured speed: each worker's pace (seconds between its
//!   results while it holds work, a moving average, stretched by the time
//!   since its last result) sets its share of the jobs in flight
//!   ([`TileQueue::window`]); a new worker starts with
//!   [`QueuePolicy::initial_window`] jobs and earns one more with each result
//!   it returns while its window is full; an expired lease sets it back to
//!   one. Results queued behind each other on a slow link come back slowly,
//!   so the link's time is part of the pace;
//! * speculative copies: a job out for [`QueuePolicy::duplicate_after`] times
//!   the expected turnaround (the shorter of its holder's and the median over
//!   recent results) is copied to an idle worker that is faster than every
//!   holder, at any point of the frame (ahead of pending jobs of newer
//!   frames), with at most [`QueuePolicy::max_speculative`] copies in flight;
//! * stalls found by asking: a worker that holds jobs and has returned
//!   nothing for [`QueuePolicy::probe_after`] times its usual gap between
//!   results is sent a liveness probe ([`TileQueue::probe_due`]); while it
//!   leaves the probe unanswered ([`TileQueue::set_unresponsive`]) every job
//!   it holds alone is late and it counts as slower than anyone, so a stopped
//!   process or a dead link is copied around within tens of milliseconds,
//!   not after a lease or a few turnarounds.
//!
//! Beside this file: `tiles.rs` (a frame's tiles and their order), `pace.rs`
//! (a worker's pace and the running medians), `copies.rs` (which late job
//! gets a speculative copy) and `tests.rs`.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::time::{Duration, Instant};

use rtrt_core::TileRect;

/// Identifies a connected worker for the lifetime of its connection.
pub type WorkerId = u64;
/// Identifies a frame; frames are numbered from 0 in display order.
pub type FrameId = u64;
/// Identifies one tile of one frame; grows with frame and tile order.
pub type JobId = u64;

/// Tuning of the queue's fault handling and shares.
#[derive(Clone, Copy, Debug)]
pub struct QueuePolicy {
    /// How long a worker may hold a job before it is taken back, counted from
    /// when the job was handed out; results for other jobs do not renew it.
    pub lease_timeout: Duration,
    /// At most this many workers hold the same job at once.
    pub max_copies: usize,
    /// At most this many speculative copies are out at once over the whole
    /// queue (0: none).
    pub max_speculative: usize,
    /// A job is copied only once it has been out for at least this many
    /// times the expected turnaround (lease to result: the shorter of its
    /// holder's moving average and the median of recent results; before the
    /// first result, at once); 0: at once.
    /// Not at once: on a slow link every result waits for the link, and
    /// copies sent at once would come back for nothing and take its bytes.
    pub duplicate_after: f64,
    /// A copy goes only to a worker whose measured speed is at least this
    /// many times that of every holder of the job.
    pub faster_by: f64,
    /// Jobs a worker may hold before it has returned anything.
    pub initial_window: usize,
    /// A worker holding jobs is probed once it has returned nothing for this
    /// many times its expected gap between results (the shorter of its own
    /// moving average and the median over recent results of all workers).
    pub probe_after: f64,
}

impl Default for QueuePolicy {
    fn default() -> Self {
        QueuePolicy {
            lease_timeout: Duration::from_secs(10),
            max_copies: 2,
            max_speculative: 4,
            duplicate_after: 3.0,
            faster_by: 1.5,
            initial_window: 2,
            probe_after: 2.0,
        }
    }
}

/// A job handed to a worker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Lease {
    /// Frame the tile belongs to.
    pub frame_id: FrameId,
    /// The job, to be quoted back in the result.
    pub job_id: JobId,
    /// The pixels to render.
    pub tile: TileRect,
    /// Whether another worker already holds this job (a speculative copy).
    pub duplicate: bool,
}

/// What became of a result handed to [`TileQueue::complete`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Completion {
    /// The first result for this job: use its pixels.
    Accepted {
        /// Frame of the job.
        frame_id: FrameId,
        /// Tile of the job (as the queue knows it, not as the worker claims).
        tile: TileRect,
        /// Whether this was the frame's last outstanding job.
        frame_done: bool,
    },
    /// A later copy of an accepted job, or a job the queue never issued:
    /// ignore the pixels.
    Dropped,
}

/// One worker's hold on a job.
#[derive(Clone, Copy, Debug)]
struct Hold {
    /// Who.
    worker: WorkerId,
    /// When the lease ends.
    deadline: Instant,
    /// Whether it was handed out as a speculative copy.
    copy: bool,
}

/// One outstanding job: not yet accepted.
#[derive(Debug)]
struct Job {
    /// Frame of the job.
    frame_id: FrameId,
    /// Its pixels.
    tile: TileRect,
    /// Workers holding a lease on it. Empty: pending.
    holders: Vec<Hold>,
    /// When it left the pending set (while anyone holds it).
    out_since: Option<Instant>,
}

/// No probe is sent before a worker has been silent this long, whatever its
/// pace: below it, a busy host's scheduler alone makes silences.
const MIN_PROBE_SILENCE_S: f64 = 0.002;

/// The queue of tile jobs over all frames in flight; see the module docs.
#[derive(Debug)]
pub struct TileQueue {
    /// Fault-handling knobs.
    policy: QueuePolicy,
    /// Every job not yet accepted, by id (so: oldest first).
    jobs: BTreeMap<JobId, Job>,
    /// Jobs nobody holds, oldest first.
    pending: BTreeSet<JobId>,
    /// Per worker, the jobs it holds a lease on.
    leases: HashMap<WorkerId, BTreeSet<JobId>>,
    /// Per worker that has asked for work, its pace.
    paces: HashMap<WorkerId, Pace>,
    /// Per frame in flight, the number of jobs not yet accepted.
    remaining: BTreeMap<FrameId, usize>,
    /// Next job id to assign.
    next_job: JobId,
    /// Seconds from lease to accepted result of the last few jobs.
    turnaround: RecentMedian,
    /// Seconds between a worker's results (time it held no work left out)
    /// over the last few results of all workers.
    gap: RecentMedian,
}

impl TileQueue {
    /// An empty queue.
    pub fn new(policy: QueuePolicy) -> Self {
        TileQueue {
            policy,
            jobs: BTreeMap::new(),
            pending: BTreeSet::new(),
            leases: HashMap::new(),
            paces: HashMap::new(),
            remaining: BTreeMap::new(),
            next_job: 0,
            turnaround: RecentMedian::default(),
            gap: RecentMedian::default(),
        }
    }

    /// Adds a frame's tiles, in the given order, behind everything queued.
    /// Frames must be pushed in increasing id order. An empty frame is done at once
    /// and not recorded.
    pub fn push_frame(&mut self, frame_id: FrameId, tiles: &[TileRect]) {
        debug_assert!(self.remaining.keys().next_back().copied() < Some(frame_id));
        if tiles.is_empty() {
            return;
        }
        for &tile in tiles {
            let id = self.next_job;
            self.next_job += 1;
            self.jobs.insert(id, Job { frame_id, tile, holders: Vec::new(), out_since: None });
            self.pending.insert(id);
        }
        self.remaining.insert(frame_id, tiles.len());
    }

    /// Jobs nobody holds yet.
    pub fn pending_len(&self) -> usize {
        self.pending.len()
    }

    /// Jobs handed out but not yet accepted.
    pub fn outstanding_len(&self) -> usize {
        self.jobs.len() - self.pending.len()
    }

    /// Frames with at least one job not yet accepted.
    pub fn frames_in_flight(&self) -> usize {
        self.remaining.len()
    }

    /// Whether every pushed job has been accepted.
    pub fn is_idle(&self) -> bool {
        self.jobs.is_empty()
    }

    /// Number of leases `worker` holds.
    pub fn in_flight(&self, worker: WorkerId) -> usize {
        self.leases.get(&worker).map_or(0, BTreeSet::len)
    }

    /// `worker`'s measured speed in tiles per second (`None` before its first result).
    pub fn speed(&self, worker: WorkerId, now: Instant) -> Option<f64> {
        self.paces.get(&worker).and_then(|p| p.speed(now))
    }

    /// `worker`'s moving average of the time between its results while it
    /// held work (`None` before its first result).
    pub fn result_gap(&self, worker: WorkerId) -> Option<Duration> {
        self.paces.get(&worker)?.interval_s.map(Duration::from_secs_f64)
    }

    /// `worker`'s pace and fault counters.
    pub fn pace_report(&self, worker: WorkerId, now: Instant) -> Option<PaceReport> {
        let p = self.paces.get(&worker)?;
        Some(PaceReport { tiles_per_s: p.speed(now), holding: p.out.len(), ..p.report })
    }

    /// How many jobs `worker` may hold at once: what it has earned, at most
    /// `cap` (what its link needs, from the connection), and at most its
    /// share of the jobs in flight by speed. A worker not yet measured
    /// counts at the mean measured speed in the shares (so a newcomer finds
    /// jobs left for it), less if it has sat on a job for long.
    pub fn window(&mut self, worker: WorkerId, cap: usize, now: Instant) -> usize {
        let in_flight = self.jobs.len();
        let initial = self.policy.initial_window;
        let measured: Vec<f64> = self.paces.values().filter_map(|p| p.speed(now)).collect();
        let typical = (!measured.is_empty()).then(|| measured.iter().sum::<f64>() / measured.len() as f64);
        let total: Option<f64> = typical.map(|t| self.paces.values().map(|p| p.share_speed(now, t)).sum());
        let new = !self.paces.contains_key(&worker);
        let pace = self.paces.entry(worker).or_insert_with(|| Pace::new(initial));
        let mut window = pace.earned.min(cap.max(1));
        if let (Some(t), Some(total)) = (typical, total) {
            let mine = pace.share_speed(now, t);
            let total = total + if new { mine } else { 0.0 };
            let share = (in_flight as f64 * mine / total.max(1e-9)).ceil() as usize;
            window = window.min(share.max(1));
        }
        // Reported while there is work to hand out: when a frame drains,
        // every share shrinks with it, and that says nothing of the worker.
        if !self.pending.is_empty() {
            pace.report.window = window;
        }
        window
    }

    /// Hands `worker` a job: a speculative copy of a late job when
    /// `allow_copy` is set (the worker is idle) and one qualifies (see the
    /// module docs), else the oldest pending job.
    pub fn next_job(&mut self, worker: WorkerId, now: Instant, allow_copy: bool) -> Option<Lease> {
        let initial = self.policy.initial_window;
        self.paces.entry(worker).or_insert_with(|| Pace::new(initial));
        let copy = if allow_copy { self.late_job_for(worker, now) } else { None };
        let (id, duplicate) = match copy {
            Some(id) => (id, true),
            None => {
                // Not a job it still holds from an expired lease: it will
                // answer that one, and one job is never sent twice to a worker.
                let out = &self.paces[&worker].out;
                let id = *self.pending.iter().find(|id| !out.contains_key(id))?;
                self.pending.remove(&id);
                (id, false)
            }
        };
        let job = self.jobs.get_mut(&id).expect("pending job is outstanding");
        if job.holders.is_empty() {
            job.out_since = Some(now);
        }
        job.holders.push(Hold { worker, deadline: now + self.policy.lease_timeout, copy: duplicate });
        self.leases.entry(worker).or_default().insert(id);
        let pace = self.paces.get_mut(&worker).expect("pace made above");
        pace.out.insert(id, (now, duplicate));
        pace.report.copies_sent += duplicate as u64;
        Some(Lease { frame_id: job.frame_id, job_id: id, tile: job.tile, duplicate })
    }

    /// Records a result from `worker` for `job_id`. The first result for a job
    /// is accepted (whoever sent it, even a worker whose lease was taken back);
    /// every later one is dropped. Either way it measures `worker`'s pace.
    pub fn complete(&mut self, worker: WorkerId, job_id: JobId, now: Instant) -> Completion {
        let mut gap_seen = None;
        let sent = self.paces.get_mut(&worker).map(|pace| {
            // A result is an answer: whatever it left unanswered, it runs.
            pace.unresponsive = false;
            let full = pace.out.len() >= pace.earned;
            let sent = pace.out.remove(&job_id);
            if let Some((since, _)) = sent {
                // The interval runs from the later of its last result and
                // this job's lease: time it had nothing to do is not slowness.
                let start = pace.last_result.map_or(since, |r| r.max(since));
                let gap = now.saturating_duration_since(start).as_secs_f64();
                gap_seen = Some(gap);
                let turnaround = now.saturating_duration_since(since).as_secs_f64();
                // A plain mean over the first results (so a slow first job,
                // a cold start, fades fast), then a short memory (1/8 per
                // result): the link or the view may change.
                pace.report.results += 1;
                let k = 1.0 / (pace.report.results.min(8) as f64);
                pace.interval_s = Some(pace.interval_s.map_or(gap, |m| m + (gap - m) * k));
                pace.turnaround_s = Some(pace.turnaround_s.map_or(turnaround, |m| m + (turnaround - m) * k));
                pace.last_result = Some(now);
                if full {
                    pace.earned += 1;
                }
            }
            sent
        });
        if let Some(g) = gap_seen {
            self.gap.record(g);
        }
        let copy = sent.flatten().is_some_and(|(_, copy)| copy);
        let Some(job) = self.jobs.remove(&job_id) else {
            if let Some(set) = self.leases.get_mut(&worker) {
                set.remove(&job_id);
            }
            return Completion::Dropped;
        };
        self.pending.remove(&job_id);
        if let Some((since, _)) = sent.flatten() {
            self.turnaround.record(now.saturating_duration_since(since).as_secs_f64());
        }
        if let Some(pace) = self.paces.get_mut(&worker) {
            pace.report.copies_won += copy as u64;
        }
        for h in &job.holders {
            if let Some(set) = self.leases.get_mut(&h.worker) {
                set.remove(&job_id);
            }
            if h.worker != worker {
                if let Some(pace) = self.paces.get_mut(&h.worker) {
                    if h.copy {
                        pace.report.copies_lost += 1;
                    } else {
                        pace.report.outrun += 1;
                    }
                }
            }
        }
        if let Some(set) = self.leases.get_mut(&worker) {
            set.remove(&job_id);
        }
        let left = self.remaining.get_mut(&job.frame_id).expect("frame of an outstanding job is in flight");
        *left -= 1;
        let frame_done = *left == 0;
        if frame_done {
            self.remaining.remove(&job.frame_id);
        }
        Completion::Accepted { frame_id: job.frame_id, tile: job.tile, frame_done }
    }

    /// The median turnaround of recent accepted jobs, seconds.
    pub fn median_turnaround(&self) -> Option<f64> {
        self.turnaround.get()
    }

    /// Whether `worker` should be asked whether it is alive: it holds jobs,
    /// is not already known to be silent, and has returned nothing for
    /// [`QueuePolicy::probe_after`] times its expected gap between results.
    /// A worker not yet measured goes by the median alone; before any
    /// result of any worker, nobody is probed.
    pub fn probe_due(&self, worker: WorkerId, now: Instant) -> bool {
        let Some(p) = self.paces.get(&worker) else { return false };
        if p.unresponsive || self.policy.probe_after <= 0.0 {
            return false;
        }
        let Some(silent) = p.silent_for(now) else { return false };
        let Some(expected) = p.interval_s.into_iter().chain(self.gap.get()).min_by(f64::total_cmp) else {
            return false;
        };
        silent >= (self.policy.probe_after * expected).max(MIN_PROBE_SILENCE_S)
    }

    /// Records that `worker` left a liveness probe unanswered (`true`) or
    /// said something again (`false`). While it is silent, the jobs only it
    /// holds are late and it is slower than every other worker, so they are
    /// copied to the next worker with room. Returns whether this changed
    /// anything.
    pub fn set_unresponsive(&mut self, worker: WorkerId, unresponsive: bool) -> bool {
        let Some(p) = self.paces.get_mut(&worker) else { return false };
        if p.unresponsive == unresponsive {
            return false;
        }
        p.unresponsive = unresponsive;
        p.report.stalls += unresponsive as u64;
        true
    }

    fn unresponsive(&self, worker: WorkerId) -> bool {
        self.paces.get(&worker).is_some_and(|p| p.unresponsive)
    }

    /// Takes back every lease whose deadline has passed, and sets each such
    /// worker's window back to one job. Returns the leases taken back
    /// (worker, job); jobs nobody else holds are pending again.
    pub fn expire(&mut self, now: Instant) -> Vec<(WorkerId, JobId)> {
        let mut expired = Vec::new();
        for (&id, job) in self.jobs.iter_mut() {
            if job.holders.is_empty() {
                continue;
            }
            job.holders.retain(|h| {
                let keep = h.deadline > now;
                if !keep {
                    expired.push((h.worker, id));
                }
                keep
            });
            if job.holders.is_empty() {
                job.out_since = None;
                self.pending.insert(id);
            }
        }
        for &(w, id) in &expired {
            if let Some(set) = self.leases.get_mut(&w) {
                set.remove(&id);
            }
            if let Some(pace) = self.paces.get_mut(&w) {
                pace.report.taken_back += 1;
                pace.earned = 1;
            }
        }
        expired
    }

    /// Forgets `worker` (it disconnected or failed). Returns how many of its
    /// jobs became pending again (jobs another worker also holds stay out).
    pub fn worker_gone(&mut self, worker: WorkerId) -> usize {
        self.paces.remove(&worker);
        let Some(set) = self.leases.remove(&worker) else {
            return 0;
        };
        let mut requeued = 0;
        for id in set {
            if let Some(job) = self.jobs.get_mut(&id) {
                job.holders.retain(|h| h.worker != worker);
                if job.holders.is_empty() {
                    job.out_since = None;
                    if self.pending.insert(id) {
                        requeued += 1;
                    }
                }
            }
        }
        requeued
    }

    /// Forgets `frame_id`'s unaccepted jobs (e.g. on shutdown); later results
    /// for them are dropped.
    pub fn cancel_frame(&mut self, frame_id: FrameId) {
        let ids: Vec<JobId> = self.jobs.iter().filter(|(_, j)| j.frame_id == frame_id).map(|(&id, _)| id).collect();
        for id in ids {
            self.jobs.remove(&id);
            self.pending.remove(&id);
            for set in self.leases.values_mut() {
                set.remove(&id);
            }
        }
        self.remaining.remove(&frame_id);
    }
}

mod copies;
mod pace;
#[cfg(test)]
mod tests;
mod tiles;

pub use pace::PaceReport;
use pace::{Pace, RecentMedian};
pub use tiles::{tiles_for, TileOrder};
