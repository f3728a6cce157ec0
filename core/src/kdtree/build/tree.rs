//! The built tree (nodes, item lists, statistics) and `flatten`, which lays
//! the build tree out as those arrays, children pairs adjacent.

use super::super::aabb::Aabb;
use super::super::node::{KdNode, MAX_NODES};
use super::options::BuildOptions;
use super::types::{BuildNode, TRI_MASK};

/// What a built tree looks like: the statistics a tree report prints.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TreeStats {
    /// All nodes (interior and leaves).
    pub nodes: usize,
    /// Leaves, empty ones included.
    pub leaves: usize,
    /// Leaves without triangles.
    pub empty_leaves: usize,
    /// Deepest leaf (root = 0).
    pub max_depth: u32,
    /// Mean leaf depth.
    pub avg_depth: f64,
    /// Mean triangles per non-empty leaf.
    pub avg_leaf_tris: f64,
    /// Total item-list entries (triangle references).
    pub item_refs: usize,
    /// Expected cost of a random ray by the surface area heuristic.
    pub sah_cost: f64,
    /// Wall time of the build in milliseconds.
    pub build_ms: f64,
    /// Bytes of nodes plus item lists.
    pub memory_bytes: usize,
}

/// The built tree: nodes, item lists, and the scene bounds.
#[derive(Clone, Debug)]
pub struct KdTree {
    /// Nodes; the root is node 0, children of an interior node are adjacent.
    pub nodes: Vec<KdNode>,
    /// Leaf item lists: triangle indices, ascending within a leaf.
    pub items: Vec<u32>,
    /// Bounds of all triangles.
    pub bounds: Aabb,
    /// Statistics of the build.
    pub stats: TreeStats,
}

impl KdTree {
    /// Bytes the nodes and item lists of a tree take: its
    /// [`TreeStats::memory_bytes`].
    pub fn arrays_bytes(nodes: &[KdNode], items: &[u32]) -> usize {
        std::mem::size_of_val(nodes) + std::mem::size_of_val(items)
    }
}

/// Why a kd-tree cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildError {
    /// More triangles than the 30-bit triangle numbers can hold.
    TooManyTriangles(usize),
    /// The tree would need more nodes than the 28-bit child indices address
    /// ([`MAX_NODES`]).
    TooManyNodes,
}

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BuildError::TooManyTriangles(n) => write!(f, "{n} triangles: at most {} fit a kd-tree", TRI_MASK - 1),
            BuildError::TooManyNodes => write!(f, "the kd-tree would need more than {} nodes", MAX_NODES),
        }
    }
}

impl std::error::Error for BuildError {}

/// Nodes and items a build tree lays out into.
fn sizes(node: &BuildNode) -> (usize, usize) {
    match node {
        BuildNode::Leaf(tris) => (1, tris.len()),
        BuildNode::Interior { children, .. } => {
            let ((ln, li), (rn, ri)) = (sizes(&children[0]), sizes(&children[1]));
            (1 + ln + rn, li + ri)
        }
        BuildNode::Flat(t) => (t.nodes.len(), t.items.len()),
    }
}

/// The statistics of a leaf of `count` items, or an interior node, whose
/// voxel's surface area is `p` of the root's.
fn count_node(
    stats: &mut TreeStats,
    depth_sum: &mut u64,
    opts: &BuildOptions,
    p: f64,
    depth: u32,
    leaf: Option<usize>,
) {
    match leaf {
        Some(count) => {
            stats.leaves += 1;
            if count == 0 {
                stats.empty_leaves += 1;
            }
            stats.max_depth = stats.max_depth.max(depth);
            *depth_sum += depth as u64;
            stats.sah_cost += p * opts.intersect_cost as f64 * count as f64;
        }
        None => stats.sah_cost += p * opts.traversal_cost as f64,
    }
}

/// Lays the build tree out as arrays (children pairs adjacent) and gathers
/// statistics. The arrays are allocated once at their final size, and each
/// part of the build tree is freed as soon as it is laid out.
pub(super) fn flatten(root: BuildNode, bounds: Aabb, opts: &BuildOptions) -> Result<KdTree, BuildError> {
    let (n_nodes, n_items) = sizes(&root);
    if n_nodes > MAX_NODES {
        return Err(BuildError::TooManyNodes);
    }
    let mut nodes = Vec::with_capacity(n_nodes);
    nodes.push(KdNode::leaf(0, 0));
    let mut items = Vec::with_capacity(n_items);
    let mut stats = TreeStats::default();
    let root_sa = bounds.surface_area().max(f64::MIN_POSITIVE);
    let mut depth_sum = 0u64;
    // (build node, slot in `nodes`, voxel, depth)
    let mut stack = vec![(root, 0usize, bounds, 0u32)];
    while let Some((node, slot, voxel, depth)) = stack.pop() {
        let p = voxel.surface_area() / root_sa;
        match node {
            BuildNode::Leaf(tris) => {
                count_node(&mut stats, &mut depth_sum, opts, p, depth, Some(tris.len()));
                nodes[slot] = KdNode::leaf(items.len() as u32, tris.len() as u32);
                items.extend_from_slice(&tris);
            }
            BuildNode::Interior { axis, split, children } => {
                count_node(&mut stats, &mut depth_sum, opts, p, depth, None);
                let first = nodes.len();
                nodes.push(KdNode::leaf(0, 0));
                nodes.push(KdNode::leaf(0, 0));
                let [l, r] = *children;
                let empty = |c: &BuildNode| match c {
                    BuildNode::Leaf(t) => t.is_empty(),
                    BuildNode::Flat(t) => t.nodes[0].is_leaf() && t.nodes[0].items_count() == 0,
                    BuildNode::Interior { .. } => false,
                };
                nodes[slot] = KdNode::interior(axis, split, first as u32, [empty(&l), empty(&r)]);
                let (mut lv, mut rv) = (voxel, voxel);
                lv.max[axis as usize] = split;
                rv.min[axis as usize] = split;
                stack.push((r, first + 1, rv, depth + 1));
                stack.push((l, first, lv, depth + 1));
            }
            BuildNode::Flat(t) => {
                // Laid out where the walk above would have put it: its root
                // at `slot`, the rest next; the statistics in the same order.
                let (node_base, item_base) = (nodes.len() as u32 - 1, items.len() as u32);
                let rebase = |n: KdNode| {
                    if n.is_leaf() {
                        KdNode::leaf(n.items_offset() as u32 + item_base, n.items_count() as u32)
                    } else {
                        let empty = [n.child_is_empty(0), n.child_is_empty(1)];
                        KdNode::interior(n.axis() as u32, n.split(), n.first_child() as u32 + node_base, empty)
                    }
                };
                nodes[slot] = rebase(t.nodes[0]);
                nodes.extend(t.nodes[1..].iter().map(|&n| rebase(n)));
                items.extend_from_slice(&t.items);
                let mut walk = vec![(0usize, voxel, depth)];
                while let Some((i, voxel, depth)) = walk.pop() {
                    let n = t.nodes[i];
                    let p = voxel.surface_area() / root_sa;
                    if n.is_leaf() {
                        count_node(&mut stats, &mut depth_sum, opts, p, depth, Some(n.items_count()));
                        continue;
                    }
                    count_node(&mut stats, &mut depth_sum, opts, p, depth, None);
                    let (k, split, first) = (n.axis(), n.split(), n.first_child());
                    let (mut lv, mut rv) = (voxel, voxel);
                    lv.max[k] = split;
                    rv.min[k] = split;
                    walk.push((first + 1, rv, depth + 1));
                    walk.push((first, lv, depth + 1));
                }
            }
        }
    }
    stats.nodes = nodes.len();
    stats.item_refs = items.len();
    stats.avg_depth = depth_sum as f64 / stats.leaves.max(1) as f64;
    let non_empty = stats.leaves - stats.empty_leaves;
    stats.avg_leaf_tris = items.len() as f64 / non_empty.max(1) as f64;
    stats.memory_bytes = KdTree::arrays_bytes(&nodes, &items);
    Ok(KdTree { nodes, items, bounds, stats })
}
