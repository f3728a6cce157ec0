//! Interleaved timing: a warm-up round, then rounds in which every entry
//! runs once, so a slow spell of a shared machine hits all entries alike.

use serde::Serialize;
use std::time::Instant;

/// When to stop timing.
#[derive(Clone, Copy, Debug)]
pub struct Plan {
    /// Samples per entry (at least).
    pub runs: usize,
    /// Seconds timed per entry (at least).
    pub min_time_s: f64,
    /// Past this instant, stop as soon as every entry has `min(runs, 5)`
    /// samples, whatever `min_time_s` says.
    pub deadline: Option<Instant>,
    /// Never more samples than this.
    pub max_runs: usize,
}

impl Plan {
    /// `runs` samples and `min_time_s` seconds, at most 200 samples.
    pub fn new(runs: usize, min_time_s: f64) -> Plan {
        Plan { runs: runs.max(1), min_time_s, deadline: None, max_runs: 200 }
    }
}

/// Summary of one entry's samples.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Stats {
    /// Median seconds.
    pub median_s: f64,
    /// Fastest sample.
    pub min_s: f64,
    /// Slowest sample.
    pub max_s: f64,
    /// Samples.
    pub n: usize,
}

/// Median of `v` (sorted in place); NaN for an empty slice.
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

impl Stats {
    /// The summary of `samples` (seconds).
    pub fn of(samples: &[f64]) -> Stats {
        let mut v = samples.to_vec();
        Stats {
            median_s: median(&mut v),
            min_s: v.first().copied().unwrap_or(f64::NAN),
            max_s: v.last().copied().unwrap_or(f64::NAN),
            n: v.len(),
        }
    }
}

/// Times `f(i)` for `i` in `0..n` interleaved under `plan`; one warm-up
/// round is not counted. Returns each entry's statistics.
pub fn interleaved(n: usize, plan: &Plan, mut f: impl FnMut(usize)) -> Vec<Stats> {
    let mut samples = vec![Vec::new(); n];
    if n == 0 {
        return Vec::new();
    }
    for i in 0..n {
        f(i);
    }
    let mut timed = vec![0.0; n];
    loop {
        let late = plan.deadline.is_some_and(|d| Instant::now() >= d);
        let need = if late { plan.runs.min(5) } else { plan.runs };
        let more = samples.iter().zip(&timed).any(|(s, &t)| s.len() < need || (!late && t < plan.min_time_s));
        if !more || samples[0].len() >= plan.max_runs {
            break;
        }
        for i in 0..n {
            let t = Instant::now();
            f(i);
            let s = t.elapsed().as_secs_f64();
            samples[i].push(s);
            timed[i] += s;
        }
    }
    samples.iter().map(|s| Stats::of(s)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_stats() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        let s = Stats::of(&[3.0, 1.0, 2.0]);
        assert_eq!((s.min_s, s.max_s, s.n), (1.0, 3.0, 3));
    }

    #[test]
    fn every_entry_gets_the_runs_and_rounds_interleave() {
        let mut order = Vec::new();
        let st = interleaved(3, &Plan::new(4, 0.0), |i| order.push(i));
        assert!(st.iter().all(|s| s.n == 4));
        assert_eq!(&order[..6], &[0, 1, 2, 0, 1, 2]);
        assert_eq!(order.len(), 15, "one warm-up round and four timed rounds");
    }

    #[test]
    fn a_passed_deadline_cuts_to_five() {
        let plan = Plan { runs: 9, min_time_s: 100.0, deadline: Some(Instant::now()), max_runs: 200 };
        let st = interleaved(2, &plan, |_| {});
        assert!(st.iter().all(|s| s.n == 5));
    }
}
