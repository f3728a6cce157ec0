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
    /// per-triangle array alike (see [`permute`]).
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

/// `v` reordered by `perm` (`out[new] = v[perm[new]]`); an empty `v` (an
/// array the scene does not need) stays empty.
pub fn permute<T: Copy>(v: &[T], perm: &[u32]) -> Vec<T> {
    if v.is_empty() {
        return Vec::new();
    }
    perm.iter().map(|&old| v[old as usize]).collect()
}
