//! The trace-time kd-tree node: 8 bytes, children adjacent.

/// One kd-tree node, 8 bytes (after Wald 2001, section 4, and pbrt's `KdTreeNode`).
///
/// `word` holds 2 flag bits (0, 1, 2: split axis; 3: leaf). A leaf keeps the
/// offset of its item list above them (shifted left by 2). An interior node
/// keeps two more bits, whether its first and its second child is an empty
/// leaf (so traversal need not step into one), and above those (shifted
/// left by 4) the index of the first child: the second child is at
/// `first + 1`, so a pair shares a cache line. `value` is the split
/// position (interior) or the number of items (leaf, as `u32` bits). A
/// leaf whose triangles are numbered one after the other (a "run", which
/// the leaf-order numbering makes common) keeps its first triangle in
/// place of an item offset, flagged by the top bit of `value`: its walk
/// skips the item list's load.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct KdNode {
    value: u32,
    word: u32,
}

const _: () = assert!(std::mem::size_of::<KdNode>() == 8);

const LEAF: u32 = 3;
/// In a leaf's `value`: the leaf is a run (see [`KdNode`]).
const RUN: u32 = 1 << 31;

/// Nodes a tree may have: interior nodes index their children in 28 bits.
pub const MAX_NODES: usize = 1 << 28;

impl KdNode {
    /// An interior node splitting `axis` at `split`, first child at
    /// `first_child` (below [`MAX_NODES`]); `empty[i]`: child `i` is an
    /// empty leaf.
    pub fn interior(axis: u32, split: f32, first_child: u32, empty: [bool; 2]) -> KdNode {
        debug_assert!(axis < 3 && (first_child as usize) < MAX_NODES);
        let flags = (empty[0] as u32) << 2 | (empty[1] as u32) << 3;
        KdNode { value: split.to_bits(), word: (first_child << 4) | flags | axis }
    }

    /// A leaf whose `count` items start at `offset` in the item list.
    pub fn leaf(offset: u32, count: u32) -> KdNode {
        debug_assert!(offset < (1 << 30) && count < RUN);
        KdNode { value: count, word: (offset << 2) | LEAF }
    }

    /// A leaf of the `count` triangles `first..first + count`, with no item list.
    pub fn run_leaf(first: u32, count: u32) -> KdNode {
        debug_assert!(first < (1 << 30) && count < RUN);
        KdNode { value: count | RUN, word: (first << 2) | LEAF }
    }

    /// Whether this is a leaf.
    #[inline(always)]
    pub fn is_leaf(self) -> bool {
        self.word & 3 == LEAF
    }

    /// Split axis (interior nodes).
    #[inline(always)]
    pub fn axis(self) -> usize {
        (self.word & 3) as usize
    }

    /// Split position (interior nodes).
    #[inline(always)]
    pub fn split(self) -> f32 {
        f32::from_bits(self.value)
    }

    /// Index of the first child (interior nodes); the second is the next one.
    #[inline(always)]
    pub fn first_child(self) -> usize {
        (self.word >> 4) as usize
    }

    /// Whether child `i` (0: first, 1: second) is an empty leaf (interior nodes).
    #[inline(always)]
    pub fn child_is_empty(self, i: usize) -> bool {
        self.word >> (2 + i) & 1 != 0
    }

    /// The children in the order a ray meets them, `[near, far]`, each as
    /// (index, whether it is an empty leaf); `neg`: the ray's direction along
    /// the split axis is negative, so the second child comes first
    /// (interior nodes).
    #[inline(always)]
    pub fn near_far(self, neg: bool) -> [(usize, bool); 2] {
        let (first, n) = (self.first_child(), neg as usize);
        [(first + n, self.child_is_empty(n)), (first + 1 - n, self.child_is_empty(1 - n))]
    }

    /// Offset of the item list (leaves), or the first triangle (runs).
    #[inline(always)]
    pub fn items_offset(self) -> usize {
        (self.word >> 2) as usize
    }

    /// Number of items (leaves).
    #[inline(always)]
    pub fn items_count(self) -> usize {
        (self.value & !RUN) as usize
    }

    /// Whether this leaf is a run: its triangles are
    /// `items_offset()..items_offset() + items_count()`, with no item list.
    #[inline(always)]
    pub fn is_run(self) -> bool {
        self.value & RUN != 0
    }

    /// The node's two words, `[value, word]`, as a saved tree stores them.
    pub fn to_raw(self) -> [u32; 2] {
        [self.value, self.word]
    }

    /// A node from [`KdNode::to_raw`]'s words. Any words make a node; whether
    /// a tree of them is sound is for its reader to check.
    pub fn from_raw([value, word]: [u32; 2]) -> KdNode {
        KdNode { value, word }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interior_nodes_keep_axis_split_child_and_flags_apart() {
        for axis in 0..3 {
            for first in [0u32, 1, 12345, (MAX_NODES - 2) as u32] {
                for empty in [[false, false], [true, false], [false, true], [true, true]] {
                    let n = KdNode::interior(axis, -2.5, first, empty);
                    assert!(!n.is_leaf());
                    assert_eq!((n.axis(), n.split(), n.first_child()), (axis as usize, -2.5, first as usize));
                    assert_eq!([n.child_is_empty(0), n.child_is_empty(1)], empty);
                }
            }
        }
        let l = KdNode::leaf((1 << 30) - 1, 7);
        assert!(l.is_leaf() && !l.is_run());
        assert_eq!((l.items_offset(), l.items_count()), ((1 << 30) - 1, 7));
        let r = KdNode::run_leaf((1 << 30) - 1, 7);
        assert!(r.is_leaf() && r.is_run());
        assert_eq!((r.items_offset(), r.items_count()), ((1 << 30) - 1, 7));
    }
}
