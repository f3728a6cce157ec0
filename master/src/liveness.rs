//! How long a worker may take to answer a liveness probe before its jobs
//! are copied to others.
//!
//! A probe goes to a worker that holds jobs and has been silent past its
//! usual gap between results (`TileQueue::probe_due`); any message answers
//! it. An answer can be late for three reasons: the process is stopped or
//! its link is dead (its jobs must go to others at once), its network
//! thread waits for a CPU (on a host shared with other busy processes), or
//! the answer queues behind results on a slow link. The last two are not
//! stalls: measured with four workers and the master on two cores, a fixed
//! 12 ms answer time saw 4-19 such false stalls a second, and each one's
//! copies were CPU taken from the other workers.
//!
//! [`AnswerClock`] therefore allows each connection the longest answer it
//! gave recently, with a margin, at least [`ANSWER_FLOOR`] and at most
//! [`ANSWER_CAP`] (or four round trips, if longer). An answer later than
//! the cap is a stop, not a delay, and is not remembered: a process stopped
//! again and again keeps the short answer time and is still caught within
//! a frame each time.
//!
//! A worker whose results wait for its link ([`link_wait`]: they arrive
//! well apart, though it renders each one quickly) answers a probe only
//! once the results it sent before have crossed, one per gap between its
//! results: it is allowed [`LINK_GAPS`] such gaps, whatever the cap. Measured
//! at 2 Mbit/s, the cap alone called such a worker stalled 40-60 times in
//! 400 frames, and every call sent its jobs to others as copies while its
//! own results for them still took its link. Such a worker, stopped, is
//! caught once the results it had sent are in and three gaps have passed.

use std::time::Duration;

/// Answer delays remembered per connection; the answer time follows the
/// longest of them.
const SAMPLES: usize = 32;
/// The answer time allowed at least: more than a busy host's scheduler
/// usually delays a running process's network thread, far less than a lease.
pub const ANSWER_FLOOR: Duration = Duration::from_millis(12);
/// The answer time allowed at most (unless four round trips are longer):
/// a probe unanswered this long is a stopped process or a dead link.
pub const ANSWER_CAP: Duration = Duration::from_millis(60);
/// The answer time is this many times the longest recent answer.
const MARGIN: u32 = 2;

/// How many of its gaps between results a link-bound worker may take to answer.
pub const LINK_GAPS: u32 = 3;
/// A worker counts as link-bound when its results come at least this many
/// times further apart than it renders them.
const LINK_BOUND_RATIO: f64 = 2.0;

/// The answer time a worker needs because its results queue on its link:
/// [`LINK_GAPS`] times `result_gap` (its moving average between results
/// while it held work), when that is at least [`LINK_BOUND_RATIO`] times
/// `tile_time` (its render time per tile over all its threads); `None` for
/// a worker its rendering paces, or before both are measured.
pub fn link_wait(result_gap: Option<Duration>, tile_time: Option<Duration>) -> Option<Duration> {
    let (gap, tile) = (result_gap?, tile_time?);
    (gap.as_secs_f64() >= LINK_BOUND_RATIO * tile.as_secs_f64()).then(|| gap * LINK_GAPS)
}

/// The answer delays of one connection's recent liveness probes; see the
/// module docs.
#[derive(Clone, Debug, Default)]
pub struct AnswerClock {
    delays: [Duration; SAMPLES],
    next: usize,
}

impl AnswerClock {
    /// Records how long a probe waited for its answer. Answers later than
    /// [`ANSWER_CAP`] are stops and are not remembered.
    pub fn on_answer(&mut self, delay: Duration) {
        if delay < ANSWER_CAP {
            self.delays[self.next] = delay;
            self.next = (self.next + 1) % SAMPLES;
        }
    }

    /// How long a probe sent now may go unanswered before the worker counts
    /// as silent, given the connection's minimum round trip and the wait
    /// its link puts before the answer ([`link_wait`]).
    pub fn answer_time(&self, round_trip: Option<Duration>, link: Option<Duration>) -> Duration {
        let longest = self.delays.iter().max().copied().unwrap_or_default();
        let own = (longest * MARGIN).clamp(ANSWER_FLOOR, ANSWER_CAP);
        let own = round_trip.map_or(own, |r| own.max(4 * r));
        link.map_or(own, |l| own.max(l))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn a_prompt_worker_gets_the_floor() {
        let mut c = AnswerClock::default();
        assert_eq!(c.answer_time(None, None), ANSWER_FLOOR);
        for _ in 0..100 {
            c.on_answer(MS / 4);
        }
        assert_eq!(c.answer_time(Some(MS / 10), None), ANSWER_FLOOR);
    }

    #[test]
    fn a_descheduled_worker_is_given_time_until_its_delays_age_out() {
        let mut c = AnswerClock::default();
        c.on_answer(MS);
        c.on_answer(14 * MS);
        assert_eq!(c.answer_time(None, None), 28 * MS, "twice the longest recent answer");
        c.on_answer(45 * MS);
        assert_eq!(c.answer_time(None, None), ANSWER_CAP);
        for _ in 0..SAMPLES - 1 {
            c.on_answer(MS);
        }
        assert_eq!(c.answer_time(None, None), ANSWER_CAP, "45 ms is still among the last answers");
        c.on_answer(MS);
        assert_eq!(c.answer_time(None, None), ANSWER_FLOOR);
    }

    #[test]
    fn a_stopped_workers_late_answers_do_not_lengthen_it() {
        let mut c = AnswerClock::default();
        for _ in 0..10 {
            c.on_answer(MS);
            c.on_answer(160 * MS);
            c.on_answer(ANSWER_CAP);
        }
        assert_eq!(c.answer_time(None, None), ANSWER_FLOOR);
    }

    #[test]
    fn a_worker_waiting_for_its_link_gets_three_of_its_gaps() {
        // Results 60 ms apart, each rendered in 10 ms: the link paces it.
        let link = link_wait(Some(60 * MS), Some(10 * MS));
        assert_eq!(link, Some(180 * MS));
        let c = AnswerClock::default();
        assert_eq!(c.answer_time(None, link), 180 * MS, "past the cap");
        // A worker its rendering paces (a stopped and continued one
        // included: its stops are in its render times) keeps the short time.
        assert_eq!(link_wait(Some(60 * MS), Some(40 * MS)), None);
        assert_eq!(link_wait(None, Some(10 * MS)), None);
        assert_eq!(link_wait(Some(60 * MS), None), None);
        assert_eq!(c.answer_time(None, None), ANSWER_FLOOR);
    }

    #[test]
    fn a_long_link_gets_four_round_trips() {
        let c = AnswerClock::default();
        assert_eq!(c.answer_time(Some(40 * MS), None), 160 * MS);
        assert_eq!(c.answer_time(Some(2 * MS), None), ANSWER_FLOOR);
    }
}
