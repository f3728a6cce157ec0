//! The trace-time kd-tree node: 8 bytes, children adjacent.

/// One kd-tree node, 8 bytes (after Wald 2001, section 4, and pbrt's `KdTreeNode`).
///
/// `word` holds 2 flag bits (0, 1, 2: split axis; 3: leaf) and, shifted left
/// by 2, the index of the first child (interior: the second child is at
/// `first + 1`, so a pair shares a cache line) or the offset of the leaf's
/// item list. `value` is the split position (interior) or the number of items
/// (leaf, as `u32` bits).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct KdNode {
    value: u32,
    word: u32,
}

const _: () = assert!(std::mem::size_of::<KdNode>() == 8);

const LEAF: u32 = 3;

impl KdNode {
    /// An interior node splitting `axis` at `split`, first child at `first_child`.
    pub fn interior(axis: u32, split: f32, first_child: u32) -> KdNode {
        debug_assert!(axis < 3 && first_child < (1 << 30));
        KdNode { value: split.to_bits(), word: (first_child << 2) | axis }
    }

    /// A leaf whose `count` items start at `offset` in the item list.
    pub fn leaf(offset: u32, count: u32) -> KdNode {
        debug_assert!(offset < (1 << 30));
        KdNode { value: count, word: (offset << 2) | LEAF }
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
        (self.word >> 2) as usize
    }

    /// Offset of the item list (leaves).
    #[inline(always)]
    pub fn items_offset(self) -> usize {
        (self.word >> 2) as usize
    }

    /// Number of items (leaves).
    #[inline(always)]
    pub fn items_count(self) -> usize {
        self.value as usize
    }
}
