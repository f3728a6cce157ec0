//! What every stage of the build shares: the context of one build, a
//! node's input to the binned stage (references) and to the exact sweep
//! (sorted events), the chosen split and the build tree. Types only; the
//! stages that make and consume them are the files above.

use super::super::aabb::Aabb;
use super::super::node::KdNode;
use super::super::progress::BuildProgress;
use super::options::BuildOptions;
use glam::Vec3;

/// Event kinds, in sweep order at one position.
pub(super) const END: u32 = 0;
pub(super) const PLANAR: u32 = 1;
pub(super) const START: u32 = 2;
/// Local triangle indices (of an [`Event`]) and global ones (of a leaf) fit in 30 bits.
pub(super) const TRI_MASK: u32 = (1 << 30) - 1;

/// A split candidate on one axis: where a (clipped) triangle box starts, ends
/// or lies flat. One `u64` whose natural order is the sweep order: the
/// position (as order-preserving bits) above, then the kind (end < planar <
/// start), then the local triangle index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(super) struct Event(pub(super) u64);

impl Event {
    pub(super) fn new(pos: f32, kind: u32, tri: u32) -> Event {
        // +0.0 for -0.0 so that equal positions sort together.
        let b = (pos + 0.0).to_bits();
        let ordered = if b & 0x8000_0000 != 0 { !b } else { b | 0x8000_0000 };
        Event(((ordered as u64) << 32) | ((kind << 30) | tri) as u64)
    }
    #[inline]
    pub(super) fn pos(self) -> f32 {
        let o = (self.0 >> 32) as u32;
        f32::from_bits(if o & 0x8000_0000 != 0 { o & 0x7fff_ffff } else { !o })
    }
    #[inline]
    pub(super) fn kind(self) -> u32 {
        (self.0 as u32) >> 30
    }
    #[inline]
    pub(super) fn tri(self) -> usize {
        (self.0 as u32 & TRI_MASK) as usize
    }
    /// The same event for another local triangle index.
    #[inline]
    pub(super) fn with_tri(self, tri: u32) -> Event {
        Event((self.0 & !(TRI_MASK as u64)) | tri as u64)
    }
}

/// A triangle reference of a binned node: its box clipped to the node's voxel.
#[derive(Clone, Copy, Debug)]
pub(super) struct Ref {
    pub(super) bounds: Aabb,
    pub(super) tri: u32,
}

/// The references of one binned node, with the union of their boxes.
pub(super) struct BinnedInput {
    pub(super) refs: Vec<Ref>,
    pub(super) content: Aabb,
    pub(super) voxel: Aabb,
    pub(super) depth: u32,
}

/// A node of the build tree, before `flatten` lays it out as arrays. The
/// upper levels, where subtrees are built in parallel, are nodes of their
/// own; a subtree built on one thread is already laid out ([`FlatTree`]),
/// so the build never holds a heap node per tree node.
pub(super) enum BuildNode {
    Leaf(Vec<u32>),
    Interior { axis: u32, split: f32, children: Box<[BuildNode; 2]> },
    Flat(FlatTree),
}

/// A subtree laid out as `flatten` lays out the whole tree: its root at 0,
/// children pairs allocated depth first (left subtree first), item lists in
/// leaf order; child and item indices are the subtree's own.
pub(super) struct FlatTree {
    pub(super) nodes: Vec<KdNode>,
    pub(super) items: Vec<u32>,
}

/// The triangles of one node: global indices and per-axis sorted events over local indices.
pub(super) struct NodeInput {
    pub(super) tris: Vec<u32>,
    pub(super) events: [Vec<Event>; 3],
    pub(super) voxel: Aabb,
    pub(super) depth: u32,
}

/// One build's triangles, options and limits, shared by every node.
pub(super) struct Ctx<'a> {
    pub(super) tris: &'a [[Vec3; 3]],
    pub(super) opts: BuildOptions,
    pub(super) max_depth: u32,
    pub(super) progress: Option<&'a BuildProgress>,
}

/// A chosen plane: its axis and position, which side takes the triangles
/// lying in it, and its SAH cost.
#[derive(Clone, Copy)]
pub(super) struct Split {
    pub(super) axis: usize,
    pub(super) pos: f32,
    pub(super) planar_left: bool,
    pub(super) cost: f64,
}
