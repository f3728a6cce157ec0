//! Triangle numbering in the order the tree's leaves reference them.
//!
//! Why: the records a ray tests leaf after leaf (the 36- or 48-byte
//! intersection records, indexed by triangle) otherwise lie wherever the
//! input file put their triangles. Numbered by first reference in the
//! depth-first item lists, which is also the order the near-first traversal
//! tends to visit leaves in, neighbouring leaves' records share cache lines
//! and pages. Measured in BENCHMARKS.md ("Triangle order").

use super::KdTree;

impl KdTree {
    /// Renumbers the triangles by their first reference in the item lists
    /// (triangles no leaf references come last, in their old order) and
    /// rewrites the item lists, keeping each leaf's list ascending. Returns
    /// the old index of each new one: `perm[new] = old`, for permuting every
    /// per-triangle array alike (see [`permute_in_place`]).
    pub fn renumber_by_leaves(&mut self, triangles: usize) -> Vec<u32> {
        let mut new_of = vec![u32::MAX; triangles];
        let mut perm = Vec::with_capacity(triangles);
        for &old in &self.items {
            let slot = &mut new_of[old as usize];
            if *slot == u32::MAX {
                *slot = perm.len() as u32;
                perm.push(old);
            }
        }
        for (old, slot) in new_of.iter_mut().enumerate() {
            if *slot == u32::MAX {
                *slot = perm.len() as u32;
                perm.push(old as u32);
            }
        }
        for item in &mut self.items {
            *item = new_of[*item as usize];
        }
        for n in &self.nodes {
            if n.is_leaf() {
                let (o, c) = (n.items_offset(), n.items_count());
                self.items[o..o + c].sort_unstable();
            }
        }
        perm
    }
}

/// Reorders `v` by `perm` (`new v[i] = old v[perm[i]]`) in place, without a
/// second copy of it (one bit per element of scratch), by following each
/// cycle of the permutation. An empty `v` (an array the scene does not
/// need) stays empty; otherwise `perm` must be a permutation of `0..v.len()`.
pub fn permute_in_place<T: Copy>(v: &mut [T], perm: &[u32]) {
    if v.is_empty() {
        return;
    }
    assert_eq!(v.len(), perm.len(), "a permutation of the whole array");
    let mut done = vec![0u64; v.len().div_ceil(64)];
    for start in 0..v.len() {
        if done[start / 64] >> (start % 64) & 1 != 0 {
            continue;
        }
        let first = v[start];
        let mut at = start;
        loop {
            done[at / 64] |= 1 << (at % 64);
            let from = perm[at] as usize;
            if from == start {
                v[at] = first;
                break;
            }
            v[at] = v[from];
            at = from;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permuting_in_place_gives_the_permuted_copy() {
        let mut seed = 12345u32;
        for n in [0usize, 1, 2, 3, 63, 64, 65, 1000] {
            let mut perm: Vec<u32> = (0..n as u32).collect();
            for i in (1..n).rev() {
                seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                perm.swap(i, (seed >> 8) as usize % (i + 1));
            }
            let v: Vec<u64> = (0..n as u64).map(|x| x * 7 + 3).collect();
            let mut w = v.clone();
            permute_in_place(&mut w, &perm);
            let copied: Vec<u64> = perm.iter().map(|&old| v[old as usize]).collect();
            assert_eq!(w, copied, "{n}");
        }
    }
}
