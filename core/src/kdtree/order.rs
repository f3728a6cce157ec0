//! Triangle numbering in the order the tree's leaves reference them.
//!
//! Why: the records a ray tests leaf after leaf (the 36- or 48-byte
//! intersection records, indexed by triangle) otherwise lie wherever the
//! input file put their triangles. Numbered by first reference in the
//! depth-first item lists, which is also the order the near-first traversal
//! tends to visit leaves in, neighbouring leaves' records share cache lines
//! and pages. Measured in BENCHMARKS.md ("Triangle order"). A leaf whose
//! triangles the numbering made consecutive becomes a run (see
//! [`KdNode`](super::KdNode)), and its list leaves the item array.

use super::{KdNode, KdTree};

impl KdTree {
    /// Renumbers the triangles by their first reference in the item lists
    /// (triangles no leaf references come last, in their old order) and
    /// rewrites the item lists, keeping each leaf's list ascending; a leaf
    /// whose triangles are then consecutive becomes a run. Returns
    /// the new number of each old triangle, `new_of[old] = new`, for
    /// permuting every per-triangle array alike (see [`Cycles`]).
    pub fn renumber_by_leaves(&mut self, triangles: usize) -> Vec<u32> {
        let mut new_of = vec![u32::MAX; triangles];
        let mut next = 0u32;
        for &old in &self.items {
            let slot = &mut new_of[old as usize];
            if *slot == u32::MAX {
                *slot = next;
                next += 1;
            }
        }
        for slot in new_of.iter_mut().filter(|s| **s == u32::MAX) {
            *slot = next;
            next += 1;
        }
        for item in &mut self.items {
            *item = new_of[*item as usize];
        }
        // Lists are moved down over the runs' (in the order the nodes hold
        // them, so a list is never overwritten before it is read).
        let mut kept = 0;
        let mut leaves: Vec<usize> = (0..self.nodes.len()).filter(|&i| self.nodes[i].is_leaf()).collect();
        leaves.sort_unstable_by_key(|&i| self.nodes[i].items_offset());
        for i in leaves {
            let n = self.nodes[i];
            let (o, c) = (n.items_offset(), n.items_count());
            let list = &mut self.items[o..o + c];
            list.sort_unstable();
            if c > 0 && list.windows(2).all(|w| w[1] == w[0] + 1) {
                self.nodes[i] = KdNode::run_leaf(list[0], c as u32);
            } else {
                self.items.copy_within(o..o + c, kept);
                self.nodes[i] = KdNode::leaf(kept as u32, c as u32);
                kept += c;
            }
        }
        self.items.truncate(kept);
        self.items.shrink_to_fit();
        self.stats.memory_bytes = KdTree::arrays_bytes(&self.nodes, &self.items);
        new_of
    }

    /// The triangles of leaf `n`, ascending.
    #[inline(always)]
    pub fn leaf_prims(&self, n: KdNode) -> LeafPrims<'_> {
        let (o, c) = (n.items_offset(), n.items_count());
        if n.is_run() {
            LeafPrims::Run(o as u32..(o + c) as u32)
        } else {
            LeafPrims::List(self.items[o..o + c].iter())
        }
    }
}

/// A leaf's triangles ([`KdTree::leaf_prims`]).
pub enum LeafPrims<'a> {
    /// A run: consecutive triangles.
    Run(std::ops::Range<u32>),
    /// An item list.
    List(std::slice::Iter<'a, u32>),
}

impl Iterator for LeafPrims<'_> {
    type Item = u32;

    #[inline(always)]
    fn next(&mut self) -> Option<u32> {
        match self {
            LeafPrims::Run(r) => r.next(),
            LeafPrims::List(l) => l.next().copied(),
        }
    }
}

/// A permutation as the walk along its cycles, for applying it to several
/// arrays in place: [`Cycles::apply`] moves each element once and needs no
/// second copy of an array.
///
/// Why the walk is kept: following a cycle through `new_of` waits at each step
/// for the load before it (a cache miss per element once the arrays outgrow
/// the caches: 1.5 s per array for 8M triangles). Walked once and written
/// down, the steps read their indices in sequence, so the core overlaps the
/// array's loads, and each array is a pass of its own.
pub struct Cycles {
    /// Each cycle of length at least 2 as the indices it visits, its first
    /// index marked with [`CYCLE_START`]; fixed points are left out.
    walk: Vec<u32>,
    len: usize,
}

/// Marks the first index of a cycle in [`Cycles::walk`] (arrays stay below
/// 2^31 elements: the tree numbers triangles below that).
const CYCLE_START: u32 = 1 << 31;

impl Cycles {
    /// The cycles of `new_of` (element `i` moves to `new_of[i]`), which
    /// must be a permutation of `0..new_of.len()` with fewer than 2^31
    /// elements.
    pub fn of(new_of: &[u32]) -> Cycles {
        assert!(new_of.len() < CYCLE_START as usize, "too many elements to permute");
        let mut done = vec![0u64; new_of.len().div_ceil(64)];
        let mut walk = Vec::with_capacity(new_of.len());
        for start in 0..new_of.len() {
            if done[start / 64] >> (start % 64) & 1 != 0 || new_of[start] as usize == start {
                continue;
            }
            walk.push(start as u32 | CYCLE_START);
            done[start / 64] |= 1 << (start % 64);
            let mut at = new_of[start] as usize;
            while at != start {
                done[at / 64] |= 1 << (at % 64);
                walk.push(at as u32);
                at = new_of[at] as usize;
            }
        }
        Cycles { walk, len: new_of.len() }
    }

    /// Moves each element of `v` to its new place (`new v[new_of[i]] = old
    /// v[i]`) in place. An empty `v` (an array the scene does not need)
    /// stays empty; otherwise it must have the permutation's length.
    pub fn apply<T: Copy>(&self, v: &mut [T]) {
        if v.is_empty() {
            return;
        }
        assert_eq!(v.len(), self.len, "a permutation of the whole array");
        let Some(&first) = self.walk.first() else { return };
        // The element in hand moves on to the next place of its cycle.
        let mut start = (first & !CYCLE_START) as usize;
        let mut carried = v[start];
        for &step in &self.walk[1..] {
            let at = (step & !CYCLE_START) as usize;
            if step & CYCLE_START != 0 {
                // The cycle closes where it began.
                v[start] = carried;
                (start, carried) = (at, v[at]);
            } else {
                carried = std::mem::replace(&mut v[at], carried);
            }
        }
        v[start] = carried;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kdtree::{build, BuildOptions};
    use glam::Vec3;

    /// After renumbering, each leaf holds the same triangles under their new
    /// numbers, whether it became a run or kept a list; some of each exist.
    #[test]
    fn renumbered_leaves_hold_the_same_triangles_as_runs_or_lists() {
        let mut seed = 99u32;
        let mut rnd = || {
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            (seed >> 8) as f32 / (1 << 24) as f32
        };
        let tris: Vec<[Vec3; 3]> = (0..3000)
            .map(|_| {
                let a = Vec3::new(rnd(), rnd(), rnd()) * 10.0;
                let s = if rnd() < 0.2 { 3.0 } else { 0.3 };
                [a, a + Vec3::new(rnd(), rnd(), 0.0) * s, a + Vec3::new(0.0, rnd(), rnd()) * s]
            })
            .collect();
        let mut tree = build(&tris, &BuildOptions::default()).expect("builds");
        let before: Vec<Vec<u32>> = tree
            .nodes
            .iter()
            .map(|n| if n.is_leaf() { tree.items[n.items_offset()..][..n.items_count()].to_vec() } else { Vec::new() })
            .collect();
        let new_of = tree.renumber_by_leaves(tris.len());
        let (mut runs, mut lists) = (0, 0);
        for (n, old) in tree.nodes.iter().zip(&before) {
            if !n.is_leaf() || old.is_empty() {
                continue;
            }
            if n.is_run() {
                runs += 1
            } else {
                lists += 1
            }
            let mut want: Vec<u32> = old.iter().map(|&o| new_of[o as usize]).collect();
            want.sort_unstable();
            assert_eq!(tree.leaf_prims(*n).collect::<Vec<_>>(), want);
        }
        assert!(runs > 0 && lists > 0, "runs {runs}, lists {lists}");
        let listed: usize = tree.nodes.iter().filter(|n| n.is_leaf() && !n.is_run()).map(|n| n.items_count()).sum();
        assert_eq!(tree.items.len(), listed, "the item array holds the lists only");
    }

    #[test]
    fn permuting_gives_the_permuted_copy() {
        let mut seed = 12345u32;
        for n in [0usize, 1, 2, 3, 63, 64, 65, 1000] {
            // Shuffled, with some fixed points left (they are not walked).
            let mut new_of: Vec<u32> = (0..n as u32).collect();
            for i in (1..n).rev() {
                seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                new_of.swap(i, (seed >> 8) as usize % (i + 1));
            }
            let v: Vec<u64> = (0..n as u64).map(|x| x * 7 + 3).collect();
            let mut w = v.clone();
            Cycles::of(&new_of).apply(&mut w);
            let mut moved = vec![0u64; n];
            for (old, &new) in new_of.iter().enumerate() {
                moved[new as usize] = v[old];
            }
            assert_eq!(w, moved, "{n}");
        }
    }
}
