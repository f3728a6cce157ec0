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
    /// the old index of each new one: `perm[new] = old`, for permuting every
    /// per-triangle array alike (see [`Cycles`]).
    pub fn renumber_by_leaves(&mut self, triangles: usize) -> Vec<u32> {
        // One array: each old triangle's new number, then turned in place
        // into its inverse, the returned `perm` (not both at once).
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
        invert_in_place(&mut new_of);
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

/// Turns the permutation `p` of `0..p.len()` (below 2^31) into its inverse
/// in place, cycle by cycle; the top bit marks the entries already written.
fn invert_in_place(p: &mut [u32]) {
    const DONE: u32 = 1 << 31;
    for start in 0..p.len() {
        if p[start] & DONE != 0 {
            continue;
        }
        // Along the cycle start -> p[start] -> ...: inverse[p[i]] = i.
        let (mut prev, mut cur) = (start as u32, p[start]);
        while cur as usize != start {
            let next = p[cur as usize];
            p[cur as usize] = prev | DONE;
            (prev, cur) = (cur, next);
        }
        p[start] = prev | DONE;
    }
    for v in p {
        *v &= !DONE;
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
/// Why the walk is kept: following a cycle through `perm` waits at each step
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
    /// The cycles of `perm` (`new v[i] = old v[perm[i]]`), which must be a
    /// permutation of `0..perm.len()` with fewer than 2^31 elements.
    pub fn of(perm: &[u32]) -> Cycles {
        assert!(perm.len() < CYCLE_START as usize, "too many elements to permute");
        let mut done = vec![0u64; perm.len().div_ceil(64)];
        let mut walk = Vec::with_capacity(perm.len());
        for start in 0..perm.len() {
            if done[start / 64] >> (start % 64) & 1 != 0 || perm[start] as usize == start {
                continue;
            }
            walk.push(start as u32 | CYCLE_START);
            done[start / 64] |= 1 << (start % 64);
            let mut at = perm[start] as usize;
            while at != start {
                done[at / 64] |= 1 << (at % 64);
                walk.push(at as u32);
                at = perm[at] as usize;
            }
        }
        Cycles { walk, len: perm.len() }
    }

    /// Reorders `v` by the permutation (`new v[i] = old v[perm[i]]`) in
    /// place. An empty `v` (an array the scene does not need) stays empty;
    /// otherwise it must have the permutation's length.
    pub fn apply<T: Copy>(&self, v: &mut [T]) {
        if v.is_empty() {
            return;
        }
        assert_eq!(v.len(), self.len, "a permutation of the whole array");
        let mut steps = self.walk.iter().map(|&i| (i & CYCLE_START != 0, (i & !CYCLE_START) as usize));
        let Some((_, mut at)) = steps.next() else { return };
        let mut first = v[at];
        for (starts, from) in steps {
            if starts {
                // The cycle closes where it began.
                v[at] = first;
                first = v[from];
            } else {
                v[at] = v[from];
            }
            at = from;
        }
        v[at] = first;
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
        let perm = tree.renumber_by_leaves(tris.len());
        let mut new_of = vec![0u32; tris.len()];
        for (new, &old) in perm.iter().enumerate() {
            new_of[old as usize] = new as u32;
        }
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
    fn inverting_in_place_gives_the_inverse() {
        let mut seed = 99u32;
        for n in [0usize, 1, 2, 3, 64, 1000] {
            let mut p: Vec<u32> = (0..n as u32).collect();
            for i in (1..n).rev() {
                seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                p.swap(i, (seed >> 8) as usize % (i + 1));
            }
            let mut inv = p.clone();
            invert_in_place(&mut inv);
            for (i, &x) in p.iter().enumerate() {
                assert_eq!(inv[x as usize], i as u32, "{n}");
            }
        }
    }

    #[test]
    fn permuting_gives_the_permuted_copy() {
        let mut seed = 12345u32;
        for n in [0usize, 1, 2, 3, 63, 64, 65, 1000] {
            // Shuffled, with some fixed points left (they are not walked).
            let mut perm: Vec<u32> = (0..n as u32).collect();
            for i in (1..n).rev() {
                seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                perm.swap(i, (seed >> 8) as usize % (i + 1));
            }
            let v: Vec<u64> = (0..n as u64).map(|x| x * 7 + 3).collect();
            let mut w = v.clone();
            Cycles::of(&perm).apply(&mut w);
            let copied: Vec<u64> = perm.iter().map(|&old| v[old as usize]).collect();
            assert_eq!(w, copied, "{n}");
        }
    }
}
