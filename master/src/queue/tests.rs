//! The queue against the failures it exists for: late, duplicate and lost
//! results, disconnects, stalls, and slow or hoarding workers.

use super::*;
use std::collections::HashSet;

fn t0() -> Instant {
    Instant::now()
}

fn q() -> TileQueue {
    TileQueue::new(QueuePolicy {
        lease_timeout: Duration::from_secs(1),
        max_copies: 2,
        max_speculative: 2,
        duplicate_after: 0.0,
        ..QueuePolicy::default()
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
    assert!(matches!(q.complete(1, leases[3].job_id, now), Completion::Accepted { frame_id: 0, frame_done: true, .. }));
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
fn lease_expiry_requeues_and_a_result_renews_only_its_own_job() {
    let now = t0();
    let ms = Duration::from_millis;
    let mut q = q();
    q.push_frame(0, &tiles_for(96, 32, 32, TileOrder::RowMajor));
    let a = q.next_job(1, now, false).unwrap();
    let b = q.next_job(1, now, false).unwrap();
    let c = q.next_job(2, now + ms(500), false).unwrap();
    // Worker 1 delivers a at 0.8 s: b's lease still ends at 1 s.
    q.complete(1, a.job_id, now + ms(800));
    let expired = q.expire(now + ms(1200));
    assert_eq!(expired, vec![(1, b.job_id)]);
    assert_eq!(q.pending_len(), 1);
    assert_eq!(q.in_flight(1), 0);
    assert_eq!(q.in_flight(2), 1);
    let r = q.pace_report(1, now + ms(1200)).unwrap();
    assert_eq!((r.taken_back, r.results, r.holding), (1, 1, 1));
    // The expired worker answers anyway: first result wins, the requeued copy is void.
    assert!(matches!(q.complete(1, b.job_id, now + ms(1300)), Completion::Accepted { .. }));
    assert_eq!(q.pending_len(), 0);
    assert!(q.next_job(1, now, false).is_none());
    assert!(matches!(q.complete(2, c.job_id, now + ms(1300)), Completion::Accepted { frame_done: true, .. }));
}

#[test]
fn copies_wait_for_older_frames_only_and_first_wins() {
    let now = t0();
    let mut q = q();
    q.push_frame(0, &tiles_for(96, 32, 32, TileOrder::RowMajor));
    q.push_frame(1, &tiles_for(96, 32, 32, TileOrder::RowMajor));
    let a = q.next_job(1, now, false).unwrap();
    let b = q.next_job(1, now, false).unwrap();
    // Frame 0 still has a pending job: it goes out, not a copy.
    let c = q.next_job(2, now, true).unwrap();
    assert!(!c.duplicate);
    assert_eq!(c.frame_id, 0);
    assert!(matches!(q.complete(2, c.job_id, now), Completion::Accepted { .. }));
    // Now frame 0's jobs are all out, frame 1's pending: copies of frame 0
    // go ahead of them, oldest first, to a worker faster than the holder.
    let d = q.next_job(2, now, true).unwrap();
    assert!(d.duplicate);
    assert_eq!(d.job_id, a.job_id, "oldest outstanding first");
    // Without permission there are no copies.
    let e = q.next_job(2, now, false).unwrap();
    assert!(!e.duplicate && e.frame_id == 1);
    let f = q.next_job(2, now, true).unwrap();
    assert_eq!(f.job_id, b.job_id);
    // Copies in flight are bounded (two): a third worker gets a pending job.
    let g = q.next_job(3, now, true).unwrap();
    assert!(!g.duplicate);
    assert!(matches!(q.complete(2, d.job_id, now), Completion::Accepted { .. }));
    assert_eq!(q.complete(1, d.job_id, now), Completion::Dropped);
    assert_eq!(q.in_flight(1), 1);
    // A worker never gets two copies of the same job.
    assert_ne!(q.next_job(2, now, true).map(|l| l.job_id), Some(b.job_id));
    let r1 = q.pace_report(1, now).unwrap();
    let r2 = q.pace_report(2, now).unwrap();
    assert_eq!((r2.copies_sent, r2.copies_won, r2.copies_lost), (2, 1, 0));
    assert_eq!(r1.outrun, 1);
    assert!(matches!(q.complete(1, b.job_id, now), Completion::Accepted { .. }));
    assert_eq!(q.pace_report(2, now).unwrap().copies_lost, 1);
}

#[test]
fn copies_wait_for_a_late_job() {
    let now = t0();
    let ms = Duration::from_millis;
    let mut q = TileQueue::new(QueuePolicy { duplicate_after: 2.0, ..QueuePolicy::default() });
    q.push_frame(0, &tiles_for(160, 32, 32, TileOrder::RowMajor));
    let [a, b, c] = [(); 3].map(|_| q.next_job(1, now, false).unwrap());
    let e = q.next_job(2, now, true).unwrap();
    assert!(!e.duplicate, "pending jobs go first");
    q.complete(2, e.job_id, now + ms(20));
    let d = q.next_job(1, now + ms(60), false).unwrap();
    // Worker 1 delivers b after 100 ms: expected turnaround 100 ms, so
    // its jobs are late from 200 ms on.
    q.complete(1, b.job_id, now + ms(100));
    assert!(q.next_job(2, now + ms(150), true).is_none(), "a and c are out 150 ms");
    assert_eq!(q.next_job(2, now + ms(250), true).map(|l| l.job_id), Some(a.job_id));
    assert_eq!(q.next_job(2, now + ms(250), true).map(|l| l.job_id), Some(c.job_id));
    assert!(q.next_job(2, now + ms(250), true).is_none(), "d is out 190 ms");
    assert_eq!(q.next_job(2, now + ms(300), true).map(|l| l.job_id), Some(d.job_id));
}

/// A queue with a fast worker 1 and a worker 2 measured at a tenth of its
/// speed, each answering one job; returns the queue and the time.
fn fast_and_slow() -> (TileQueue, Instant) {
    let now = t0();
    let ms = Duration::from_millis;
    let mut q = TileQueue::new(QueuePolicy::default());
    for f in 0..40 {
        q.push_frame(f, &tiles_for(128, 128, 32, TileOrder::RowMajor));
    }
    let a = q.next_job(1, now, false).unwrap();
    let b = q.next_job(2, now, false).unwrap();
    q.complete(1, a.job_id, now + ms(10));
    q.complete(2, b.job_id, now + ms(100));
    (q, now + ms(100))
}

#[test]
fn windows_follow_measured_speed_not_claims() {
    let (mut q, now) = fast_and_slow();
    // Speeds 100 and 10 tiles/s; neither had a full window yet.
    assert_eq!(q.window(1, 100, now), 2);
    assert_eq!(q.window(2, 100, now), 2);
    // The fast one earns more with each result while its window is full.
    let mut t = now;
    for _ in 0..20 {
        let w = q.window(1, 100, t);
        let mut held = Vec::new();
        while q.in_flight(1) < w {
            held.push(q.next_job(1, t, false).unwrap());
        }
        for l in held {
            t += Duration::from_millis(10);
            q.complete(1, l.job_id, t);
        }
    }
    let fast = q.window(1, 100, t);
    let slow = q.window(2, 100, t);
    assert!(fast > 10, "the fast worker earned a big window: {fast}");
    // The slow worker's share: about a tenth of the jobs in flight at best.
    let share = (q.jobs.len() as f64 / 10.0).ceil() as usize;
    assert!(slow <= share.max(1) && slow <= 3, "slow window {slow}, share {share}");
    // The cap from the link bounds both.
    assert_eq!(q.window(1, 4, t), 4);
    // A new worker starts with the initial window.
    assert_eq!(q.window(9, 100, t), QueuePolicy::default().initial_window);
}

#[test]
fn a_slow_worker_gets_its_measured_share_whatever_it_earned() {
    let (mut q, now) = fast_and_slow();
    for p in q.paces.values_mut() {
        p.earned = 10_000;
    }
    // 638 jobs in flight, speeds 100 and 10 tiles/s: shares 10/11 and 1/11.
    let slow = q.window(2, 10_000, now);
    let fast = q.window(1, 10_000, now);
    assert!((58..=59).contains(&slow), "{slow}");
    assert!((580..=581).contains(&fast), "{fast}");
}

#[test]
fn a_stalled_worker_is_slow_at_once_and_demoted_by_expiry() {
    let (mut q, now) = fast_and_slow();
    let ms = Duration::from_millis;
    let before = q.speed(1, now).unwrap();
    let held = q.next_job(1, now, false).unwrap();
    assert!(q.speed(1, now + ms(500)).unwrap() < before / 10.0, "500 ms without a result");
    let expired = q.expire(now + q.policy.lease_timeout + ms(1));
    assert_eq!(expired, vec![(1, held.job_id)]);
    assert_eq!(q.window(1, 100, now), 1, "demoted to one job");
    assert_eq!(q.pace_report(1, now).unwrap().taken_back, 1);
}

#[test]
fn copies_go_only_to_faster_workers() {
    let (mut q, now) = fast_and_slow();
    let ms = Duration::from_millis;
    // Drain the pending jobs so copies may go out.
    let mut t = now;
    while let Some(l) = q.next_job(3, t, false) {
        t += ms(1);
        q.complete(3, l.job_id, t);
        if q.pending_len() == 1 {
            break;
        }
    }
    // The slow worker 2 takes the last pending job and sits on it.
    let last = q.next_job(2, t, false).unwrap();
    let late = t + ms(500);
    // The fast worker 1 is not asked yet; worker 2 cannot copy its own job.
    assert!(q.next_job(2, late, true).is_none());
    let copy = q.next_job(1, late, true).unwrap();
    assert!(copy.duplicate);
    assert_eq!(copy.job_id, last.job_id);
    // Worker 3 (fast too) may not pile on: two holders already.
    assert!(q.next_job(3, late, true).is_none());
    assert!(matches!(q.complete(1, copy.job_id, late + ms(5)), Completion::Accepted { frame_done: true, .. }));
    assert_eq!(q.complete(2, last.job_id, late + ms(900)), Completion::Dropped);
    assert_eq!(q.pace_report(1, late).unwrap().copies_won, 1);
    assert_eq!(q.pace_report(2, late).unwrap().outrun, 1);
}

#[test]
fn a_silent_worker_is_probed_and_its_job_copied_before_it_is_late() {
    let ms = Duration::from_millis;
    let now = t0();
    let mut q = TileQueue::new(QueuePolicy::default());
    q.push_frame(0, &tiles_for(64, 64, 32, TileOrder::RowMajor));
    q.push_frame(1, &tiles_for(64, 64, 32, TileOrder::RowMajor));
    // Both workers measured at 10 ms a tile.
    let a = q.next_job(1, now, false).unwrap();
    let b = q.next_job(2, now, false).unwrap();
    q.complete(1, a.job_id, now + ms(10));
    q.complete(2, b.job_id, now + ms(10));
    let t = now + ms(10);
    // Worker 1 takes frame 0's third tile and stops; worker 2 finishes the last.
    let held = q.next_job(1, t, false).unwrap();
    let other = q.next_job(2, t, false).unwrap();
    q.complete(2, other.job_id, t + ms(10));
    assert_eq!((held.frame_id, other.frame_id), (0, 0));
    assert!(!q.probe_due(1, t + ms(15)), "silent for one and a half gaps: not yet");
    assert!(q.probe_due(1, t + ms(25)));
    assert!(!q.probe_due(2, t + ms(25)), "worker 2 holds nothing");
    // Not late by turnaround yet (3 x 10 ms): worker 2 gets new work, no copy.
    let next = q.next_job(2, t + ms(25), true).unwrap();
    assert!(!next.duplicate && next.frame_id == 1);
    // The probe goes unanswered: the held job is late at once.
    assert!(q.set_unresponsive(1, true));
    assert!(!q.set_unresponsive(1, true), "counted once");
    assert!(!q.probe_due(1, t + ms(30)), "already known silent");
    assert!(q.copy_due(t + ms(26)));
    let copy = q.next_job(2, t + ms(26), true).unwrap();
    assert!(copy.duplicate && copy.job_id == held.job_id);
    assert!(matches!(q.complete(2, copy.job_id, t + ms(36)), Completion::Accepted { frame_done: true, .. }));
    // It wakes: its result is dropped and it counts as running again.
    assert_eq!(q.complete(1, held.job_id, t + ms(200)), Completion::Dropped);
    assert!(!q.unresponsive(1));
    assert_eq!(q.pace_report(1, t + ms(200)).unwrap().stalls, 1);
    // A worker not yet measured goes by the others' gaps.
    let fresh = q.next_job(3, t + ms(200), false).unwrap();
    assert_eq!(fresh.frame_id, 1);
    assert!(!q.probe_due(3, t + ms(210)));
    assert!(q.probe_due(3, t + ms(230)));
    // Before any result, nobody is probed.
    let mut q = TileQueue::new(QueuePolicy::default());
    q.push_frame(0, &tiles_for(64, 64, 32, TileOrder::RowMajor));
    q.next_job(1, now, false).unwrap();
    assert!(!q.probe_due(1, now + ms(5000)));
}

#[test]
fn holding_back_names_the_worker_with_the_oldest_late_job() {
    let (mut q, now) = fast_and_slow();
    let ms = Duration::from_millis;
    let mut held = Vec::new();
    while let Some(l) = q.next_job(1, now, false) {
        held.push(l);
        if held.len() == 13 {
            break;
        }
    }
    let slow = q.next_job(2, now, false).unwrap();
    for l in held {
        q.complete(1, l.job_id, now + ms(10));
    }
    assert_eq!(slow.frame_id, 0);
    assert_eq!(q.holding_back(now + ms(11)), None, "not late yet");
    assert_eq!(q.holding_back(now + ms(400)).map(|(w, _)| w), Some(2));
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
            max_copies: 2,
            max_speculative: 4,
            duplicate_after: if seed % 2 == 0 { 0.0 } else { 2.0 },
            ..QueuePolicy::default()
        });
        let start = Instant::now();
        let tiles = tiles_for(80, 48, 16, TileOrder::Morton);
        let frames = 5u64;
        for f in 0..frames {
            q.push_frame(f, &tiles);
        }
        let mut held: Vec<(WorkerId, Lease)> = Vec::new();
        let mut accepted: HashMap<FrameId, HashSet<TileRect>> = HashMap::new();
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
