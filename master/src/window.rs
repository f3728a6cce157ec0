//! How many jobs a worker may hold at once: enough that its threads never
//! wait for the network.
//!
//! A thread finishing a tile has to have its next one already waiting, so a
//! connection needs about `threads x (1 + RTT / tile time)` jobs in flight
//! (Little's law). A fixed window (`--jobs-per-thread`, 3 by default) covers
//! loopback and a LAN; over a link with real latency it starves the worker:
//! measured with 20 ms added each way, four workers with a window of 3 per
//! thread drew 1.1 frames per second where they rendered 7 without the delay
//! (BENCHMARKS.md). [`JobWindow`] therefore starts at the fixed window and
//! grows it by the measured round trip (heartbeat echoes) over the measured
//! tile time (the render time each result reports).
//!
//! This is the most a connection may hold; what it is given is smaller
//! until it has earned it, and never more than its measured share of the
//! jobs in flight (`TileQueue::window`): the claimed thread count sets only
//! this cap.
//!
//! The round trip is the minimum of the last few echoes: an echo that waited
//! behind a queue of results on a saturated link would otherwise inflate the
//! window without bound, as each larger window queues more.

use std::time::Duration;

/// Round-trip samples kept; the estimate is their minimum.
const RTT_SAMPLES: usize = 8;
/// Most jobs per render thread, whatever the measurements say.
pub const MAX_JOBS_PER_THREAD: usize = 64;

/// The job window of one connection.
#[derive(Clone, Debug)]
pub struct JobWindow {
    threads: usize,
    base: usize,
    rtts: [Option<Duration>; RTT_SAMPLES],
    next_rtt: usize,
    /// Smoothed render time of one tile on one thread, microseconds.
    tile_us: Option<f64>,
}

impl JobWindow {
    /// A window of `jobs_per_thread` per thread until round trips are measured.
    pub fn new(threads: usize, jobs_per_thread: usize) -> Self {
        let threads = threads.max(1);
        JobWindow {
            threads,
            base: threads * jobs_per_thread.clamp(1, MAX_JOBS_PER_THREAD),
            rtts: [None; RTT_SAMPLES],
            next_rtt: 0,
            tile_us: None,
        }
    }

    /// Records a measured round trip (a heartbeat and its echo).
    pub fn on_round_trip(&mut self, rtt: Duration) {
        self.rtts[self.next_rtt] = Some(rtt);
        self.next_rtt = (self.next_rtt + 1) % RTT_SAMPLES;
    }

    /// Records the render time a result reported for its tile.
    pub fn on_tile(&mut self, render_us: u32) {
        let us = f64::from(render_us.max(1));
        self.tile_us = Some(match self.tile_us {
            None => us,
            Some(t) => t + (us - t) / 16.0,
        });
    }

    /// The connection's render time per tile, all its threads together
    /// (the smoothed tile time over the thread count), once a result said.
    pub fn tile_time(&self) -> Option<Duration> {
        self.tile_us.map(|us| Duration::from_secs_f64(us * 1e-6 / self.threads as f64))
    }

    /// The round-trip estimate, once there is one.
    pub fn round_trip(&self) -> Option<Duration> {
        self.rtts.iter().flatten().min().copied()
    }

    /// Jobs the connection may hold now.
    pub fn size(&self) -> usize {
        let extra = match (self.round_trip(), self.tile_us) {
            (Some(rtt), Some(tile_us)) => (rtt.as_secs_f64() * 1e6 / tile_us).ceil() as usize * self.threads,
            _ => 0,
        };
        (self.base + extra).min(self.threads * MAX_JOBS_PER_THREAD)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_window_until_measured() {
        let mut w = JobWindow::new(4, 3);
        assert_eq!(w.size(), 12);
        w.on_tile(2000);
        assert_eq!(w.size(), 12, "a tile time alone says nothing about the link");
    }

    #[test]
    fn grows_by_round_trip_over_tile_time() {
        let mut w = JobWindow::new(2, 3);
        w.on_tile(2000);
        w.on_round_trip(Duration::from_millis(40));
        // 40 ms / 2 ms = 20 more jobs per thread.
        assert_eq!(w.size(), 2 * 3 + 2 * 20);
        // Loopback: a 50 us round trip adds one job per thread.
        let mut w = JobWindow::new(2, 3);
        w.on_tile(2000);
        w.on_round_trip(Duration::from_micros(50));
        assert_eq!(w.size(), 2 * 3 + 2);
    }

    #[test]
    fn queued_echoes_do_not_inflate_it() {
        let mut w = JobWindow::new(1, 3);
        w.on_tile(1000);
        w.on_round_trip(Duration::from_millis(10));
        for _ in 0..RTT_SAMPLES - 1 {
            w.on_round_trip(Duration::from_millis(500));
        }
        assert_eq!(w.round_trip(), Some(Duration::from_millis(10)));
        assert_eq!(w.size(), 3 + 10);
        // Once the low sample ages out, the window follows the link.
        w.on_round_trip(Duration::from_millis(500));
        assert_eq!(w.size(), MAX_JOBS_PER_THREAD);
    }

    #[test]
    fn bounded_per_thread() {
        let mut w = JobWindow::new(3, 3);
        w.on_tile(1);
        w.on_round_trip(Duration::from_secs(5));
        assert_eq!(w.size(), 3 * MAX_JOBS_PER_THREAD);
    }
}
