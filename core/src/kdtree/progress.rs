//! How far a kd-tree build has got, for a progress display: a counter the
//! build adds to as parts of the tree are finished, read from any thread
//! while it runs.
//!
//! Each node of the build carries a [`Share`] of the whole: the root holds
//! all of it, a split hands it on to the two children in proportion to
//! their triangle counts (a child's triangles are roughly its part of the
//! work left), and a finished leaf adds its share to the counter. The
//! leaves' shares sum to the whole exactly (the right child takes what the
//! left did not), so the fraction reaches 1 when, and only when, the last
//! leaf is made, and it never goes back. Below [`GRAIN`] triangles a node
//! keeps its share and adds it once its whole subtree is done, so the
//! counter sees one relaxed atomic add per small subtree rather than per
//! leaf. Nothing here decides anything about the tree: a build with or
//! without a counter makes the same tree.

use std::sync::atomic::{AtomicU64, Ordering};

/// Nodes with fewer triangles report their share once, when their subtree
/// is done, instead of through their leaves.
const GRAIN: usize = 1024;

/// The whole build's share; a power of two far below `u64::MAX`, so that
/// sums of shares never overflow.
const WHOLE: u64 = 1 << 60;

/// A counter of the finished part of a kd-tree build, shared between the
/// building threads and whoever shows progress (see the module docs).
#[derive(Debug, Default)]
pub struct BuildProgress {
    done: AtomicU64,
}

impl BuildProgress {
    /// A counter at 0.
    pub const fn new() -> BuildProgress {
        BuildProgress { done: AtomicU64::new(0) }
    }

    /// The finished fraction of the build, from 0 to 1 (exactly 1 once the
    /// last leaf is made).
    pub fn fraction(&self) -> f64 {
        (self.done.load(Ordering::Relaxed).min(WHOLE) as f64) / WHOLE as f64
    }

    /// [`BuildProgress::fraction`] in thousandths, rounded down: 1000 only
    /// once the build is finished.
    pub fn permille(&self) -> u16 {
        (self.fraction() * 1000.0).floor() as u16
    }

    fn add(&self, share: Share) {
        if share.0 != 0 {
            self.done.fetch_add(share.0, Ordering::Relaxed);
        }
    }
}

/// The part of the whole build one node stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Share(u64);

impl Share {
    /// The root's share: the whole build.
    pub(super) const WHOLE: Share = Share(WHOLE);

    /// Hands a node of `n` triangles on to children of `left` and `right`
    /// triangles: the children's shares, and what the node itself must
    /// [`Share::finish`] once both children are built (all of it below
    /// [`GRAIN`], else nothing).
    pub(super) fn split(self, n: usize, left: usize, right: usize) -> (Share, Share, Share) {
        if n < GRAIN {
            return (Share(0), Share(0), self);
        }
        let total = (left + right).max(1) as u128;
        let l = (self.0 as u128 * left as u128 / total) as u64;
        (Share(l), Share(self.0 - l), Share(0))
    }

    /// Adds this share to the counter, if there is one: the node it stands
    /// for is finished.
    pub(super) fn finish(self, progress: Option<&BuildProgress>) {
        if let Some(p) = progress {
            p.add(self);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Splits like a build would, finishing leaves and small subtrees.
    fn walk(share: Share, n: usize, depth: u32, seed: &mut u64, p: &BuildProgress) {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        if n == 0 || depth > 40 || (*seed >> 60) == 0 {
            share.finish(Some(p));
            return;
        }
        // Straddlers go to both sides, so children may hold more than n together.
        let left = ((*seed >> 33) as usize) % (n + 1);
        let right = (n - left) + ((*seed >> 20) as usize) % (n / 8 + 1);
        let (l, r, own) = share.split(n, left, right);
        walk(l, left, depth + 1, seed, p);
        walk(r, right, depth + 1, seed, p);
        own.finish(Some(p));
    }

    #[test]
    fn shares_of_a_finished_build_sum_to_exactly_one() {
        for s in 0..50u64 {
            let p = BuildProgress::new();
            assert_eq!(p.fraction(), 0.0);
            let mut seed = s;
            walk(Share::WHOLE, 100_000 + 997 * s as usize, 0, &mut seed, &p);
            assert_eq!(p.fraction(), 1.0, "seed {s}");
        }
    }

    #[test]
    fn a_build_with_a_counter_makes_the_same_tree_and_ends_at_one() {
        use super::super::build::{build, build_with_progress, BuildOptions};
        use glam::Vec3;
        let mut seed = 7u64;
        let mut r = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let tris: Vec<[Vec3; 3]> = (0..6000)
            .map(|_| {
                let c = Vec3::new(r(), r(), r()) * 10.0;
                [c, c + Vec3::new(r(), r(), 0.1), c + Vec3::new(0.1, r(), r())]
            })
            .collect();
        let opts = BuildOptions::default();
        let plain = build(&tris, &opts).unwrap();
        let p = BuildProgress::new();
        let seen = std::sync::Mutex::new(Vec::new());
        let done = std::sync::atomic::AtomicBool::new(false);
        let counted = std::thread::scope(|s| {
            s.spawn(|| {
                while !done.load(Ordering::Relaxed) {
                    seen.lock().unwrap().push(p.fraction());
                    std::thread::yield_now();
                }
            });
            let t = build_with_progress(&tris, &opts, Some(&p)).unwrap();
            done.store(true, Ordering::Relaxed);
            t
        });
        assert_eq!(p.fraction(), 1.0);
        assert_eq!(plain.nodes, counted.nodes);
        assert_eq!(plain.items, counted.items);
        let seen = seen.into_inner().unwrap();
        assert!(seen.windows(2).all(|w| w[0] <= w[1]), "progress went back");
    }

    #[test]
    fn a_big_node_passes_its_share_on_in_proportion_and_keeps_nothing() {
        let (l, r, own) = Share::WHOLE.split(4096, 1024, 3072);
        assert_eq!((l.0, r.0, own.0), (WHOLE / 4, WHOLE / 4 * 3, 0));
        let (l, r, own) = Share(12).split(GRAIN - 1, 5, 5);
        assert_eq!((l.0, r.0, own.0), (0, 0, 12));
        // No counter: finishing is harmless.
        Share::WHOLE.finish(None);
    }
}
