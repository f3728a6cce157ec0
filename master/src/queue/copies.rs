//! Speculative copies: which late job an idle worker may take a copy of, and
//! which worker holds the oldest frame back.

use std::time::{Duration, Instant};

use super::{Hold, Job, JobId, TileQueue, WorkerId};

impl TileQueue {
    /// The oldest late job `worker` may take a copy of: out long enough,
    /// not already held by it, held by workers all slower than it, of a frame
    /// older than any pending job's, with room for one more copy.
    pub(super) fn late_job_for(&self, worker: WorkerId, now: Instant) -> Option<JobId> {
        let p = &self.policy;
        if !self.room_for_a_copy() {
            return None;
        }
        // Pending jobs of the same frame go first: copying is for frames
        // that are otherwise done.
        let before = self.pending.first().map(|id| self.jobs[id].frame_id);
        let mine = self.speed(worker, now);
        let held = self.paces.get(&worker).map(|p| &p.out);
        let faster = |h: &Hold| {
            self.unresponsive(h.worker)
                || match (mine, self.speed(h.worker, now)) {
                    // A holder that never returned anything is slower than anyone.
                    (_, None) => true,
                    (None, Some(_)) => false,
                    (Some(a), Some(b)) => a >= p.faster_by * b,
                }
        };
        self.jobs
            .iter()
            .take_while(|(_, j)| before.is_none_or(|f| j.frame_id < f))
            .find(|(id, j)| {
                j.holders.len() < p.max_copies
                    && !held.is_some_and(|o| o.contains_key(id))
                    && j.holders.iter().all(|h| h.worker != worker && faster(h))
                    && self.is_late(j, now)
            })
            .map(|(&id, _)| id)
    }

    /// Whether `j` is out and has been for `duplicate_after` times its
    /// expected turnaround (see [`QueuePolicy::duplicate_after`](super::QueuePolicy::duplicate_after)).
    fn is_late(&self, j: &Job, now: Instant) -> bool {
        let Some(since) = j.out_since else { return false };
        if j.holders.is_empty() {
            return false;
        }
        if j.holders.iter().all(|h| self.unresponsive(h.worker)) {
            return true;
        }
        let expected = j
            .holders
            .iter()
            .filter_map(|h| self.paces.get(&h.worker).and_then(|p| p.turnaround_s))
            .chain(self.turnaround.get())
            .min_by(f64::total_cmp);
        now.saturating_duration_since(since).as_secs_f64() >= expected.map_or(0.0, |e| self.policy.duplicate_after * e)
    }

    /// Whether some job is late and another copy may go out: an idle worker
    /// faster than its holders should be offered work now.
    pub fn copy_due(&self, now: Instant) -> bool {
        self.room_for_a_copy()
            && self.jobs.values().any(|j| j.holders.len() < self.policy.max_copies && self.is_late(j, now))
    }

    /// Whether the policy allows copies and fewer than
    /// [`QueuePolicy::max_speculative`](super::QueuePolicy::max_speculative) are out.
    fn room_for_a_copy(&self) -> bool {
        let p = &self.policy;
        let copies: usize = self.jobs.values().map(|j| j.holders.len().saturating_sub(1)).sum();
        p.max_copies >= 2 && copies < p.max_speculative
    }

    /// The worker holding the oldest job of the oldest frame in flight, and
    /// for how long it has held it, if that is longer than `duplicate_after`
    /// median turnarounds: the worker holding frames back.
    pub fn holding_back(&self, now: Instant) -> Option<(WorkerId, Duration)> {
        let (_, job) = self.jobs.iter().find(|(_, j)| !j.holders.is_empty())?;
        let oldest = self.jobs.values().next()?.frame_id;
        if job.frame_id != oldest {
            return None;
        }
        let age = now.saturating_duration_since(job.out_since?);
        let late = self.turnaround.get().map_or(f64::INFINITY, |m| self.policy.duplicate_after.max(1.0) * m);
        let holder = job.holders.first()?.worker;
        (age.as_secs_f64() > late).then_some((holder, age))
    }
}
