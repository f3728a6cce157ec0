//! The tile work queue: which tile goes to which worker, and what happens when
//! a worker is slow, dies or answers twice.
//!
//! Pure logic, no I/O and no clock of its own (every call takes `now`), so the
//! invariants are unit-tested directly:
//!
//! * no tile is lost: a job stays in the queue until one result for it is
//!   accepted; a worker that disconnects ([`TileQueue::worker_gone`]) or lets a
//!   lease expire ([`TileQueue::expire`]) gives its jobs back;
//! * no tile is accepted twice: the first result wins, any later copy (a
//!   duplicate, or a result for a retired frame) is reported as
//!   [`Completion::Dropped`];
//! * oldest first: job ids grow with frame and tile order, and the pending set
//!   is ordered by job id, so requeued jobs of an old frame go out before new
//!   frames' tiles;
//! * tail duplicates: when nothing is pending and only a few jobs are still out,
//!   an idle worker gets a copy of the oldest outstanding job that has been
//!   out for at least [`QueuePolicy::duplicate_after`] times the measured
//!   turnaround, so one slow worker cannot hold a frame back, while a slow
//!   link (every job out long, results queued behind each other) is not
//!   loaded with copies that are dropped on arrival.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::time::{Duration, Instant};

/// Identifies a connected worker for the lifetime of its connection.
pub type WorkerId = u64;
/// Identifies a frame; frames are numbered from 0 in display order.
pub type FrameId = u64;
/// Identifies one tile of one frame; grows with frame and tile order.
pub type JobId = u64;

/// A rectangle of pixels, the unit of work.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Tile {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width in pixels.
    pub w: u32,
    /// Height in pixels.
    pub h: u32,
}

impl Tile {
    /// Number of pixels in the tile.
    pub fn pixels(&self) -> usize {
        self.w as usize * self.h as usize
    }
}

/// How tiles of a frame are ordered in the queue.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TileOrder {
    /// Row by row, left to right.
    RowMajor,
    /// Z-order over the tile grid: neighbouring jobs touch neighbouring parts
    /// of the image (and of the kd-tree), which keeps a worker's caches warm.
    #[default]
    Morton,
}

/// Splits a `width x height` image into tiles of at most `tile_size` pixels a
/// side, in the given order. Edge tiles are smaller.
pub fn tiles_for(width: u32, height: u32, tile_size: u32, order: TileOrder) -> Vec<Tile> {
    let ts = tile_size.max(1);
    let (nx, ny) = (width.div_ceil(ts), height.div_ceil(ts));
    let mut grid: Vec<(u32, u32)> = (0..ny).flat_map(|ty| (0..nx).map(move |tx| (tx, ty))).collect();
    if order == TileOrder::Morton {
        grid.sort_by_key(|&(tx, ty)| morton(tx, ty));
    }
    grid.into_iter()
        .map(|(tx, ty)| {
            let (x, y) = (tx * ts, ty * ts);
            Tile { x, y, w: ts.min(width - x), h: ts.min(height - y) }
        })
        .collect()
}

/// Interleaves the bits of `x` and `y` (x in the even bits).
fn morton(x: u32, y: u32) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut v = v as u64;
        v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
        v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        v = (v | (v << 1)) & 0x5555_5555_5555_5555;
        v
    }
    spread(x) | (spread(y) << 1)
}

/// Tuning of the queue's fault handling.
#[derive(Clone, Copy, Debug)]
pub struct QueuePolicy {
    /// How long a worker may hold a job without delivering any result before
    /// the job is taken back. Every result a worker delivers renews all of its
    /// leases, so a slow but live worker keeps its window.
    pub lease_timeout: Duration,
    /// Duplicates are handed out only when nothing is pending and at most this
    /// many jobs are still out.
    pub duplicate_tail: usize,
    /// At most this many workers hold the same job at once.
    pub max_copies: usize,
    /// A job is duplicated only once it has been out for at least this many
    /// times the mean turnaround (lease to accepted result, a moving average
    /// over recent jobs; before the first result, at once); 0: at once.
    /// Measured: at 10 Mbit/s every result waits for the link, and copying
    /// at once sent 1-2 copies per frame that came back for nothing, 7-13 %
    /// of the link (BENCHMARKS.md).
    pub duplicate_after: f64,
}

impl Default for QueuePolicy {
    fn default() -> Self {
        QueuePolicy { lease_timeout: Duration::from_secs(10), duplicate_tail: 8, max_copies: 2, duplicate_after: 2.0 }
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
    pub tile: Tile,
    /// Whether another worker already holds this job (a tail duplicate).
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
        tile: Tile,
        /// Whether this was the frame's last outstanding job.
        frame_done: bool,
    },
    /// A later copy of an accepted job, or a job the queue never issued:
    /// ignore the pixels.
    Dropped,
}

/// One outstanding job: not yet accepted.
#[derive(Debug)]
struct Job {
    /// Frame of the job.
    frame_id: FrameId,
    /// Its pixels.
    tile: Tile,
    /// Workers holding a lease on it, with the lease deadline. Empty: pending.
    holders: Vec<(WorkerId, Instant)>,
    /// When it left the pending set (while anyone holds it).
    out_since: Option<Instant>,
}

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
    /// Per frame in flight, the number of jobs not yet accepted.
    remaining: BTreeMap<FrameId, usize>,
    /// Next job id to assign.
    next_job: JobId,
    /// Moving average of the time from lease to accepted result, seconds
    /// (`None` until the first result).
    turnaround_s: Option<f64>,
}

impl TileQueue {
    /// An empty queue.
    pub fn new(policy: QueuePolicy) -> Self {
        TileQueue {
            policy,
            jobs: BTreeMap::new(),
            pending: BTreeSet::new(),
            leases: HashMap::new(),
            remaining: BTreeMap::new(),
            next_job: 0,
            turnaround_s: None,
        }
    }

    /// Adds a frame's tiles, in the given order, behind everything queued.
    /// Frames must be pushed in increasing id order. An empty frame is done at once
    /// and not recorded.
    pub fn push_frame(&mut self, frame_id: FrameId, tiles: &[Tile]) {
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

    /// Hands `worker` the oldest pending job. When nothing is pending, the tail
    /// is short and `allow_duplicate` is set (the worker is idle), hands it a
    /// copy of the oldest job it does not already hold that is late (out for
    /// the policy's multiple of the turnaround), instead.
    pub fn next_job(&mut self, worker: WorkerId, now: Instant, allow_duplicate: bool) -> Option<Lease> {
        let deadline = now + self.policy.lease_timeout;
        let (id, duplicate) = match self.pending.pop_first() {
            Some(id) => (id, false),
            None => {
                if !allow_duplicate || self.jobs.len() > self.policy.duplicate_tail {
                    return None;
                }
                let max = self.policy.max_copies;
                // Before the first result (a worker took the first frames and
                // stalled, say) nothing says what late is: any job may be copied.
                let min_age = self.turnaround_s.map_or(0.0, |t| self.policy.duplicate_after * t);
                let late =
                    |j: &Job| j.out_since.is_some_and(|t| now.saturating_duration_since(t).as_secs_f64() >= min_age);
                let id = self
                    .jobs
                    .iter()
                    .find(|(_, j)| j.holders.len() < max && j.holders.iter().all(|&(w, _)| w != worker) && late(j))
                    .map(|(&id, _)| id)?;
                (id, true)
            }
        };
        let job = self.jobs.get_mut(&id).expect("pending job is outstanding");
        if job.holders.is_empty() {
            job.out_since = Some(now);
        }
        job.holders.push((worker, deadline));
        self.leases.entry(worker).or_default().insert(id);
        Some(Lease { frame_id: job.frame_id, job_id: id, tile: job.tile, duplicate })
    }

    /// Records a result from `worker` for `job_id`. The first result for a job
    /// is accepted (whoever sent it, even a worker whose lease was taken back);
    /// every later one is dropped. Any result renews `worker`'s other leases.
    pub fn complete(&mut self, worker: WorkerId, job_id: JobId, now: Instant) -> Completion {
        self.renew(worker, now);
        let Some(job) = self.jobs.remove(&job_id) else {
            if let Some(set) = self.leases.get_mut(&worker) {
                set.remove(&job_id);
            }
            return Completion::Dropped;
        };
        self.pending.remove(&job_id);
        if let Some(t) = job.out_since {
            // A short memory (1/8 per result): the link or the view may change.
            let s = now.saturating_duration_since(t).as_secs_f64();
            self.turnaround_s = Some(self.turnaround_s.map_or(s, |m| m + (s - m) / 8.0));
        }
        for (w, _) in &job.holders {
            if let Some(set) = self.leases.get_mut(w) {
                set.remove(&job_id);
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

    /// Moves all of `worker`'s lease deadlines to `now + lease_timeout`.
    pub fn renew(&mut self, worker: WorkerId, now: Instant) {
        let deadline = now + self.policy.lease_timeout;
        if let Some(set) = self.leases.get(&worker) {
            for id in set {
                if let Some(job) = self.jobs.get_mut(id) {
                    for h in job.holders.iter_mut().filter(|h| h.0 == worker) {
                        h.1 = deadline;
                    }
                }
            }
        }
    }

    /// Takes back every lease whose deadline has passed. Returns the leases
    /// taken back (worker, job); jobs nobody else holds are pending again.
    pub fn expire(&mut self, now: Instant) -> Vec<(WorkerId, JobId)> {
        let mut expired = Vec::new();
        for (&id, job) in self.jobs.iter_mut() {
            job.holders.retain(|&(w, deadline)| {
                let keep = deadline > now;
                if !keep {
                    expired.push((w, id));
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
        }
        expired
    }

    /// Forgets `worker` (it disconnected or failed). Returns how many of its
    /// jobs became pending again (jobs another worker also holds stay out).
    pub fn worker_gone(&mut self, worker: WorkerId) -> usize {
        let Some(set) = self.leases.remove(&worker) else {
            return 0;
        };
        let mut requeued = 0;
        for id in set {
            if let Some(job) = self.jobs.get_mut(&id) {
                job.holders.retain(|&(w, _)| w != worker);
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    fn t0() -> Instant {
        Instant::now()
    }

    fn q() -> TileQueue {
        TileQueue::new(QueuePolicy {
            lease_timeout: Duration::from_secs(1),
            duplicate_tail: 2,
            max_copies: 2,
            duplicate_after: 0.0,
        })
    }

    #[test]
    fn tiles_cover_the_image_once() {
        for order in [TileOrder::RowMajor, TileOrder::Morton] {
            let tiles = tiles_for(100, 70, 32, order);
            assert_eq!(tiles.len(), 4 * 3);
            let mut seen = vec![0u8; 100 * 70];
            for t in &tiles {
                for y in t.y..t.y + t.h {
                    for x in t.x..t.x + t.w {
                        seen[(y * 100 + x) as usize] += 1;
                    }
                }
            }
            assert!(seen.iter().all(|&c| c == 1));
        }
    }

    #[test]
    fn morton_order_keeps_quads_together() {
        let tiles = tiles_for(128, 128, 32, TileOrder::Morton);
        let first: Vec<(u32, u32)> = tiles[..4].iter().map(|t| (t.x, t.y)).collect();
        assert_eq!(first, vec![(0, 0), (32, 0), (0, 32), (32, 32)]);
    }

    #[test]
    fn jobs_go_out_oldest_first_and_complete_once() {
        let now = t0();
        let mut q = q();
        q.push_frame(0, &tiles_for(64, 64, 32, TileOrder::RowMajor));
        q.push_frame(1, &tiles_for(64, 64, 32, TileOrder::RowMajor));
        let mut leases = Vec::new();
        while let Some(l) = q.next_job(1, now, false) {
            leases.push(l);
        }
        assert_eq!(leases.len(), 8);
        assert!(leases.windows(2).all(|w| w[0].job_id < w[1].job_id));
        assert_eq!(leases[3].frame_id, 0);
        assert_eq!(leases[4].frame_id, 1);
        for l in &leases[..3] {
            assert!(matches!(q.complete(1, l.job_id, now), Completion::Accepted { frame_done: false, .. }));
        }
        assert!(matches!(
            q.complete(1, leases[3].job_id, now),
            Completion::Accepted { frame_id: 0, frame_done: true, .. }
        ));
        assert_eq!(q.complete(1, leases[3].job_id, now), Completion::Dropped);
        assert_eq!(q.frames_in_flight(), 1);
    }

    #[test]
    fn disconnect_requeues_and_late_result_still_counts_once() {
        let now = t0();
        let mut q = q();
        q.push_frame(0, &tiles_for(64, 32, 32, TileOrder::RowMajor));
        let a = q.next_job(1, now, false).unwrap();
        let b = q.next_job(2, now, false).unwrap();
        assert_eq!(q.worker_gone(1), 1);
        assert_eq!(q.in_flight(1), 0);
        let again = q.next_job(2, now, false).unwrap();
        assert_eq!(again.job_id, a.job_id);
        assert!(matches!(q.complete(2, b.job_id, now), Completion::Accepted { .. }));
        assert!(matches!(q.complete(2, a.job_id, now), Completion::Accepted { frame_done: true, .. }));
        assert!(q.is_idle());
    }

    #[test]
    fn lease_expiry_requeues_and_results_renew() {
        let now = t0();
        let mut q = q();
        q.push_frame(0, &tiles_for(96, 32, 32, TileOrder::RowMajor));
        let a = q.next_job(1, now, false).unwrap();
        let b = q.next_job(1, now, false).unwrap();
        let c = q.next_job(2, now, false).unwrap();
        // Worker 1 delivers at 0.8 s (renewing b), worker 2 is silent.
        q.complete(1, a.job_id, now + Duration::from_millis(800));
        let expired = q.expire(now + Duration::from_millis(1200));
        assert_eq!(expired, vec![(2, c.job_id)]);
        assert_eq!(q.pending_len(), 1);
        assert_eq!(q.in_flight(1), 1);
        assert_eq!(q.in_flight(2), 0);
        // The expired worker answers anyway: first result wins, the requeued copy is void.
        assert!(matches!(q.complete(2, c.job_id, now), Completion::Accepted { .. }));
        assert_eq!(q.pending_len(), 0);
        assert!(q.next_job(1, now, false).is_none());
        assert!(matches!(q.complete(1, b.job_id, now), Completion::Accepted { frame_done: true, .. }));
    }

    #[test]
    fn duplicates_only_in_the_tail_and_first_wins() {
        let now = t0();
        let mut q = q();
        q.push_frame(0, &tiles_for(96, 32, 32, TileOrder::RowMajor));
        let a = q.next_job(1, now, false).unwrap();
        let _b = q.next_job(1, now, false).unwrap();
        let _c = q.next_job(1, now, false).unwrap();
        // Three out, tail limit two: no duplicate yet.
        assert!(q.next_job(2, now, true).is_none());
        q.complete(1, a.job_id, now);
        // Without permission there are no duplicates.
        assert!(q.next_job(2, now, false).is_none());
        let d = q.next_job(2, now, true).unwrap();
        assert!(d.duplicate);
        assert_eq!(d.job_id, _b.job_id, "oldest outstanding first");
        let e = q.next_job(2, now, true).unwrap();
        assert_eq!(e.job_id, _c.job_id);
        // Copies are capped: a third worker gets nothing.
        assert!(q.next_job(3, now, true).is_none());
        assert!(matches!(q.complete(2, d.job_id, now), Completion::Accepted { .. }));
        assert_eq!(q.complete(1, d.job_id, now), Completion::Dropped);
        assert_eq!(q.in_flight(1), 1);
        // A worker never gets two copies of the same job.
        assert!(q.next_job(2, now, true).is_none());
    }

    #[test]
    fn duplicates_wait_for_a_late_job() {
        let now = t0();
        let ms = Duration::from_millis;
        let mut q = TileQueue::new(QueuePolicy { duplicate_after: 2.0, ..QueuePolicy::default() });
        q.push_frame(0, &tiles_for(128, 32, 32, TileOrder::RowMajor));
        let [a, b, c] = [(); 3].map(|_| q.next_job(1, now, false).unwrap());
        let d = q.next_job(1, now + ms(60), false).unwrap();
        // No result yet, so no turnaround: any job may be copied.
        assert_eq!(q.next_job(2, now + ms(60), true).map(|l| l.job_id), Some(a.job_id));
        // Turnaround 100 ms: jobs out for 200 ms and more are late.
        q.complete(1, a.job_id, now + ms(100));
        assert!(q.next_job(3, now + ms(150), true).is_none(), "b and c are out 150 ms");
        assert_eq!(q.next_job(2, now + ms(250), true).map(|l| l.job_id), Some(b.job_id));
        assert_eq!(q.next_job(3, now + ms(250), true).map(|l| l.job_id), Some(c.job_id));
        assert!(q.next_job(4, now + ms(250), true).is_none(), "d is out 190 ms");
        assert_eq!(q.next_job(4, now + ms(300), true).map(|l| l.job_id), Some(d.job_id));
    }

    #[test]
    fn gone_worker_with_duplicated_job_does_not_requeue_it() {
        let now = t0();
        let mut q = q();
        q.push_frame(0, &tiles_for(32, 32, 32, TileOrder::RowMajor));
        let a = q.next_job(1, now, true).unwrap();
        let d = q.next_job(2, now, true).unwrap();
        assert_eq!(a.job_id, d.job_id);
        assert_eq!(q.worker_gone(1), 0);
        assert_eq!(q.pending_len(), 0);
        assert_eq!(q.worker_gone(2), 1);
        assert_eq!(q.pending_len(), 1);
    }

    #[test]
    fn cancelled_frame_drops_its_results() {
        let now = t0();
        let mut q = q();
        q.push_frame(0, &tiles_for(32, 32, 32, TileOrder::RowMajor));
        let a = q.next_job(1, now, false).unwrap();
        q.cancel_frame(0);
        assert!(q.is_idle());
        assert_eq!(q.complete(1, a.job_id, now), Completion::Dropped);
    }

    /// A tiny deterministic generator, so the randomised test needs no crate.
    struct XorShift(u64);
    impl XorShift {
        fn next(&mut self, n: u64) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0 % n
        }
    }

    /// Random joins, leaves, expiries, duplicates and out-of-order results:
    /// every frame completes with every tile accepted exactly once.
    #[test]
    fn randomised_no_tile_lost_none_twice() {
        for seed in 1..40u64 {
            let mut rng = XorShift(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let mut q = TileQueue::new(QueuePolicy {
                lease_timeout: Duration::from_millis(50),
                duplicate_tail: 4,
                max_copies: 2,
                duplicate_after: if seed % 2 == 0 { 0.0 } else { 2.0 },
            });
            let start = Instant::now();
            let tiles = tiles_for(80, 48, 16, TileOrder::Morton);
            let frames = 5u64;
            for f in 0..frames {
                q.push_frame(f, &tiles);
            }
            let mut held: Vec<(WorkerId, Lease)> = Vec::new();
            let mut accepted: HashMap<FrameId, HashSet<Tile>> = HashMap::new();
            let mut done_frames = HashSet::new();
            let mut t = 0u64;
            let mut steps = 0;
            while !q.is_idle() {
                steps += 1;
                assert!(steps < 100_000, "no progress");
                t += rng.next(5);
                let now = start + Duration::from_millis(t);
                match rng.next(10) {
                    0..=3 => {
                        let w = rng.next(4);
                        if let Some(l) = q.next_job(w, now, rng.next(2) == 0) {
                            held.push((w, l));
                        }
                    }
                    4..=7 if !held.is_empty() => {
                        let i = rng.next(held.len() as u64) as usize;
                        let (w, l) = held.swap_remove(i);
                        if let Completion::Accepted { frame_id, tile, frame_done } = q.complete(w, l.job_id, now) {
                            assert_eq!((frame_id, tile), (l.frame_id, l.tile));
                            assert!(accepted.entry(frame_id).or_default().insert(tile), "tile accepted twice");
                            if frame_done {
                                assert_eq!(accepted[&frame_id].len(), tiles.len());
                                assert!(done_frames.insert(frame_id));
                            }
                        }
                    }
                    8 => {
                        let w = rng.next(4);
                        q.worker_gone(w);
                        // The gone worker's in-hand jobs are simply never answered.
                        held.retain(|(hw, _)| *hw != w);
                    }
                    _ => {
                        q.expire(now);
                    }
                }
            }
            assert_eq!(done_frames.len(), frames as usize);
            for f in 0..frames {
                assert_eq!(accepted[&f].len(), tiles.len());
            }
        }
    }
}
