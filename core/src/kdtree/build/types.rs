//! What every stage of the build shares: the context of one build, a
//! node's input to the binned stage (references) and to the exact sweep
//! (sorted events), the SAH's cost of a cut, the chosen split and the build
//! tree. The stages that make and consume them are the files above.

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

/// The surface-area heuristic for cuts of one voxel across one axis, the
/// same arithmetic for every stage: a cut at `p` gives children whose area
/// ratios to the voxel are `c0 + w c1` (`w` the child's length along the
/// axis; the factors once per axis, not per plane), and with `nl` and `nr`
/// references it costs `lambda (kt + ki (pl nl + pr nr))`, lambda the empty
/// bonus where a side is empty.
pub(super) struct AxisSah {
    /// The voxel's extent along the axis; only cuts strictly inside count.
    pub(super) lo: f32,
    pub(super) hi: f32,
    c0: f64,
    c1: f64,
    kt: f64,
    ki: f64,
    bonus: f64,
}

impl AxisSah {
    /// `None` where the voxel is flat along axis `k` or has no area.
    pub(super) fn new(ctx: &Ctx, v: &Aabb, k: usize) -> Option<AxisSah> {
        let (lo, hi) = (v.min[k], v.max[k]);
        if !(lo < hi) {
            return None;
        }
        let sa = v.surface_area();
        if sa <= 0.0 {
            return None;
        }
        let d = (v.max - v.min).as_dvec3();
        let (a, b) = (d[(k + 1) % 3], d[(k + 2) % 3]);
        let o = &ctx.opts;
        Some(AxisSah {
            lo,
            hi,
            c0: 2.0 * (a * b) / sa,
            c1: 2.0 * (a + b) / sa,
            kt: o.traversal_cost as f64,
            ki: o.intersect_cost as f64,
            bonus: o.empty_bonus as f64,
        })
    }

    /// The left and right children's area ratios for a cut at `p`.
    #[inline]
    pub(super) fn areas(&self, p: f32) -> (f64, f64) {
        let pl = self.c0 + (p as f64 - self.lo as f64).max(0.0) * self.c1;
        let pr = self.c0 + (self.hi as f64 - p as f64).max(0.0) * self.c1;
        (pl, pr)
    }

    /// The cost of a cut with children's area ratios `(pl, pr)` holding `nl`
    /// and `nr` references.
    #[inline]
    pub(super) fn cost(&self, (pl, pr): (f64, f64), nl: f64, nr: f64) -> f64 {
        let lambda = if nl == 0.0 || nr == 0.0 { self.bonus } else { 1.0 };
        lambda * (self.kt + self.ki * (pl * nl + pr * nr))
    }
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

impl Split {
    /// Which children a box spanning `lo..=hi` on the split axis goes to,
    /// `(left, right)`: an end on the plane is left, a start on it right,
    /// a flat box goes where the split says.
    #[inline]
    pub(super) fn sides(&self, lo: f32, hi: f32) -> (bool, bool) {
        if lo == hi {
            let left = lo < self.pos || (lo == self.pos && self.planar_left);
            (left, !left)
        } else {
            (lo < self.pos, hi > self.pos)
        }
    }
}
