//! Surface-area-heuristic kd-tree build in O(N log N), after Wald and Havran,
//! "On building fast kd-trees for ray tracing, and on doing that in
//! O(N log N)" (2006).
//!
//! Each node keeps, per axis, the list of split candidates ("events": where a
//! triangle's box starts, ends, or lies flat), sorted once where the sweep
//! begins (see below for the binned levels above it). A sweep
//! over a sorted list finds the best plane of that axis in one pass; after a
//! split the lists are partitioned without re-sorting, and only triangles that
//! straddle the plane are clipped to each child voxel ("perfect splits") and
//! get fresh events, which are sorted (few) and merged in. Termination is the
//! cost model: a node becomes a leaf when no split is cheaper than
//! intersecting all of its triangles; a depth limit only guards against
//! pathological input. Subtrees are built in parallel with `rayon::join`.
//!
//! Above [`BuildOptions::binned_min_tris`] triangle references a node
//! instead picks its plane from binned counts (after Shevtsov, Soupikov and
//! Kapustin, "Highly parallel fast kd-tree construction", 2007): each
//! reference is a triangle's box clipped to the node, counted into bins over the node's content per
//! axis; the candidates are the bin boundaries and the two planes that cut
//! off the empty space around the content, exactly. One pass per node, no
//! sort; straddlers are clipped as in the sweep. A node below the threshold
//! sorts its references' events once and is swept exactly from there, so
//! every leaf is decided by the exact cost. The smallest nodes (at most
//! 32 references) make the sweep's choices without event lists: every box
//! bound is a candidate, counted by compares over the node's boxes. Everything is a function of the
//! node's input alone (parallel counts are integer sums, parallel chunks are
//! joined in order): the tree does not depend on the number of threads.
//!
//! Build-time types (`Event`, `Ref`, `BuildNode`) never leave this module: the
//! result is plain arrays ([`KdNode`](super::KdNode)s and `u32` item lists).
//!
//! The files, bottom to top, each using only those below it: `options.rs`
//! (the cost model a caller chooses), `types.rs` (what the stages share:
//! context, events, references, node inputs, splits, the build tree),
//! `clip.rs` (a triangle clipped to a voxel), `sweep.rs` (the exact event
//! sweep and its partition), `binned.rs` (the binned choice and its
//! partition) and `small.rs` (the smallest nodes' exact choice and
//! partition, the sweep's without events), `tree.rs` (the built arrays and their statistics); this file
//! is the driver, which decides per node which stage runs and recurses.

mod binned;
mod clip;
mod options;
mod small;
mod sweep;
mod tree;
mod types;

pub use options::BuildOptions;
pub use tree::{BuildError, KdTree, TreeStats};

use super::aabb::Aabb;
use super::node::KdNode;
use super::progress::{BuildProgress, Share};
use glam::Vec3;
use std::time::Instant;
use tree::flatten;
use types::{BinnedInput, BuildNode, Ctx, FlatTree, NodeInput, Split, TRI_MASK};

/// Nodes with fewer triangles are built on the current thread.
const PARALLEL_MIN_TRIS: usize = 2048;

/// Builds the tree over triangles given by their corners. Triangles must be
/// non-degenerate and finite (see the prepared scene); their index in
/// `tris` is the index stored in leaves.
pub fn build(tris: &[[Vec3; 3]], opts: &BuildOptions) -> Result<KdTree, BuildError> {
    build_with_progress(tris, opts, None)
}

/// As [`build`], adding the finished part of the build to `progress` as it
/// goes (see [`BuildProgress`]); the tree is the same.
pub fn build_with_progress(
    tris: &[[Vec3; 3]],
    opts: &BuildOptions,
    progress: Option<&BuildProgress>,
) -> Result<KdTree, BuildError> {
    let start = Instant::now();
    if tris.len() >= TRI_MASK as usize {
        return Err(BuildError::TooManyTriangles(tris.len()));
    }
    let bounds = tris.iter().fold(Aabb::EMPTY, |b, t| b.union(Aabb::of_points(t)));
    let n = tris.len();
    let max_depth = opts.max_depth.unwrap_or_else(|| (8.0 + 1.3 * (n.max(1) as f64).log2()).round() as u32).min(60);
    let ctx = Ctx { tris, opts: *opts, max_depth, progress };
    let root = if n == 0 {
        Share::WHOLE.finish(progress);
        BuildNode::Leaf(Vec::new())
    } else {
        build_root(&ctx, bounds)
    };
    let mut tree = flatten(root, bounds, opts)?;
    tree.stats.build_ms = start.elapsed().as_secs_f64() * 1e3;
    Ok(tree)
}

/// Builds a node from binned counts, down to nodes small enough for the exact sweep.
fn build_binned(ctx: &Ctx, input: BinnedInput, share: Share) -> BuildNode {
    let n = input.refs.len();
    if n == 0 || input.depth >= ctx.max_depth {
        share.finish(ctx.progress);
        return BuildNode::Leaf(input.refs.iter().map(|r| r.tri).collect());
    }
    if n < ctx.opts.binned_min_tris.max(2) {
        return build_node(ctx, sweep::input(input, ctx.opts.parallel), share);
    }
    let leaf_cost = ctx.opts.intersect_cost as f64 * n as f64;
    let split = match binned::best_split(ctx, &input) {
        Some(s) if s.cost < leaf_cost => s,
        // Whether a node is a leaf is the exact sweep's decision.
        _ => return build_node(ctx, sweep::input(input, ctx.opts.parallel), share),
    };
    let (left, right) = binned::partition(ctx, input, split);
    build_children(ctx, n, split, left, right, share)
}

/// The root: as [`build_binned`], but where it bins, its references are
/// made from the triangles as each pass reads them, and the first partition
/// makes both children's lists (the root's list would be the largest of the build).
fn build_root(ctx: &Ctx, bounds: Aabb) -> BuildNode {
    let n = ctx.tris.len();
    if ctx.max_depth > 0 && n >= ctx.opts.binned_min_tris.max(2) {
        let leaf_cost = ctx.opts.intersect_cost as f64 * n as f64;
        if let Some(split) = binned::best_root_split(ctx, &bounds).filter(|s| s.cost < leaf_cost) {
            let (left, right) = binned::partition_root(ctx, &bounds, split);
            return build_children(ctx, n, split, left, right, Share::WHOLE);
        }
    }
    // A leaf, the exact sweep, or no cheaper binned plane: as any other node.
    let refs = binned::root_refs(ctx.tris, ctx.opts.parallel);
    build_binned(ctx, BinnedInput { refs, content: bounds, voxel: bounds, depth: 0 }, Share::WHOLE)
}

/// A binned node of `n` references split by `split` into `left` and `right`: both built, then the node.
fn build_children(ctx: &Ctx, n: usize, split: Split, left: BinnedInput, right: BinnedInput, share: Share) -> BuildNode {
    let (ls, rs, own) = share.split(n, left.refs.len(), right.refs.len());
    let (l, r) = if ctx.opts.parallel {
        rayon::join(|| build_binned(ctx, left, ls), || build_binned(ctx, right, rs))
    } else {
        (build_binned(ctx, left, ls), build_binned(ctx, right, rs))
    };
    own.finish(ctx.progress);
    BuildNode::Interior { axis: split.axis as u32, split: split.pos, children: Box::new([l, r]) }
}

/// Builds a node by the exact sweep, down to its leaves.
fn build_node(ctx: &Ctx, input: NodeInput, share: Share) -> BuildNode {
    let n = input.tris.len();
    if !(ctx.opts.parallel && n >= PARALLEL_MIN_TRIS) {
        // From here on one thread builds the subtree: straight into arrays.
        let mut t = FlatTree { nodes: vec![KdNode::leaf(0, 0)], items: Vec::new() };
        flat_node(ctx, input, share, 0, &mut t, &mut Scratch::default());
        t.nodes.shrink_to_fit();
        t.items.shrink_to_fit();
        return BuildNode::Flat(t);
    }
    let leaf_cost = ctx.opts.intersect_cost as f64 * n as f64;
    if n == 0 || input.depth >= ctx.max_depth {
        share.finish(ctx.progress);
        return BuildNode::Leaf(input.tris);
    }
    let split = match sweep::best_split(ctx, &input) {
        Some(s) if s.cost < leaf_cost => s,
        _ => {
            share.finish(ctx.progress);
            return BuildNode::Leaf(input.tris);
        }
    };
    let (left, right) = sweep::partition(ctx, input, split, &mut sweep::Scratch::default());
    let (ls, rs, own) = share.split(n, left.tris.len(), right.tris.len());
    let (l, r) = rayon::join(|| build_node(ctx, left, ls), || build_node(ctx, right, rs));
    own.finish(ctx.progress);
    BuildNode::Interior { axis: split.axis as u32, split: split.pos, children: Box::new([l, r]) }
}

/// One thread's buffers, reused from node to node: the sweep's and the small stage's.
#[derive(Default)]
struct Scratch {
    sweep: sweep::Scratch,
    small: small::Stack,
}

/// As [`build_node`] on one thread, into `t`: the node at `slot`, its
/// children pair appended, then the left subtree, then the right, as
/// `flatten` would lay them out. Consumed lists go back to `scratch`.
fn flat_node(ctx: &Ctx, input: NodeInput, share: Share, slot: usize, t: &mut FlatTree, scratch: &mut Scratch) {
    let n = input.tris.len();
    if n <= small::SMALL_MAX {
        // The same choices without event lists (a small subtree is below
        // the progress grain: its share is finished once, at its end).
        small::build(ctx, &input, slot, t, &mut scratch.small);
        scratch.sweep.recycle(input);
        share.finish(ctx.progress);
        return;
    }
    let leaf_cost = ctx.opts.intersect_cost as f64 * n as f64;
    let split = if n == 0 || input.depth >= ctx.max_depth {
        None
    } else {
        sweep::best_split(ctx, &input).filter(|s| s.cost < leaf_cost)
    };
    let Some(split) = split else {
        share.finish(ctx.progress);
        t.nodes[slot] = KdNode::leaf(t.items.len() as u32, n as u32);
        t.items.extend_from_slice(&input.tris);
        scratch.sweep.recycle(input);
        return;
    };
    let (left, right) = sweep::partition(ctx, input, split, &mut scratch.sweep);
    let (ls, rs, own) = share.split(n, left.tris.len(), right.tris.len());
    let first = t.nodes.len();
    t.nodes.extend([KdNode::leaf(0, 0); 2]);
    flat_node(ctx, left, ls, first, t, scratch);
    flat_node(ctx, right, rs, first + 1, t, scratch);
    own.finish(ctx.progress);
    let empty = |c: KdNode| c.is_leaf() && c.items_count() == 0;
    let children = [empty(t.nodes[first]), empty(t.nodes[first + 1])];
    t.nodes[slot] = KdNode::interior(split.axis as u32, split.pos, first as u32, children);
}

#[cfg(test)]
mod tests {
    use super::clip::clipped_pair;
    use super::small::{self, Small, SMALL_MAX};
    use super::types::Ref;
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Random small nodes (with flat boxes, shared corners and boxes
    /// reaching past the voxel): the small stage picks the sweep's plane.
    #[test]
    fn small_nodes_choose_the_sweeps_plane() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let grid = |rng: &mut rand::rngs::StdRng| rng.gen_range(0..9) as f32 * 0.25;
        for round in 0..3000 {
            let n = rng.gen_range(1..=SMALL_MAX);
            let tris: Vec<[Vec3; 3]> = (0..n)
                .map(|_| {
                    let a = Vec3::new(grid(&mut rng), grid(&mut rng), grid(&mut rng));
                    let mut t = [a, a + Vec3::new(0.3, 0.0, 0.5), a + Vec3::new(0.0, 0.7, 0.25)];
                    if rng.gen_bool(0.3) {
                        // Flat on one axis.
                        let k = rng.gen_range(0..3);
                        for c in &mut t {
                            c[k] = a[k];
                        }
                    }
                    t
                })
                .collect();
            let voxel = Aabb { min: Vec3::splat(0.1), max: Vec3::new(2.0, 1.7 + round as f32 * 1e-4, 2.1) };
            let refs: Vec<Ref> = tris
                .iter()
                .enumerate()
                .map(|(i, t)| Ref { bounds: Aabb::of_points(t).intersection(voxel), tri: i as u32 })
                .filter(|r| !r.bounds.is_empty())
                .collect();
            let content = refs.iter().fold(Aabb::EMPTY, |b, r| b.union(r.bounds));
            let opts = BuildOptions { empty_bonus: if round % 2 == 0 { 0.8 } else { 1.0 }, ..BuildOptions::default() };
            let ctx = Ctx { tris: &tris, opts, max_depth: 40, progress: None };
            let input = sweep::input(BinnedInput { refs, content, voxel, depth: 0 }, false);
            let mut s = Small::empty(voxel, 0);
            s.fill_from(&input);
            let key = |sp: Option<Split>| sp.map(|sp| (sp.axis, sp.pos.to_bits(), sp.planar_left, sp.cost.to_bits()));
            assert_eq!(key(small::best_split(&ctx, &s)), key(sweep::best_split(&ctx, &input)), "round {round}");
        }
    }

    /// Both children's lists made anew, reference by reference: what the
    /// in-place and chunked partitions must give.
    fn plain(ctx: &Ctx, refs: &[Ref], voxel: &Aabb, s: &Split) -> [(Vec<Ref>, Aabb); 2] {
        let (mut l, mut r) = (Vec::new(), Vec::new());
        for &rf in refs {
            let (to_left, to_right) = s.sides(rf.bounds.min[s.axis], rf.bounds.max[s.axis]);
            if to_left && to_right {
                let (bl, br) = clipped_pair(&ctx.tris[rf.tri as usize], voxel, s.axis, s.pos);
                l.push(Ref { bounds: bl, tri: rf.tri });
                r.push(Ref { bounds: br, tri: rf.tri });
            } else if to_left {
                l.push(rf);
            } else {
                r.push(rf);
            }
        }
        let content = |v: &[Ref]| v.iter().fold(Aabb::EMPTY, |b, r| b.union(r.bounds));
        let (lc, rc) = (content(&l), content(&r));
        [(l, lc), (r, rc)]
    }

    fn box_bits(a: &Aabb) -> [u32; 6] {
        [a.min.x, a.min.y, a.min.z, a.max.x, a.max.y, a.max.z].map(f32::to_bits)
    }

    fn same(got: &BinnedInput, want: &(Vec<Ref>, Aabb), what: &str) {
        let bits = |v: &[Ref]| v.iter().map(|r| (r.tri, box_bits(&r.bounds))).collect::<Vec<_>>();
        assert_eq!(bits(&got.refs), bits(&want.0), "{what}: references");
        assert_eq!(box_bits(&got.content), box_bits(&want.1), "{what}: content");
    }

    /// Triangles on a coarse grid (many boxes end, start or lie flat on a
    /// plane), partitioned at a grid plane, in one chunk and in several
    /// (the last one partial): the lists, their order and content are
    /// those of the plain partition, for the root as for any other node.
    #[test]
    fn partitions_give_the_plain_lists() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let grid = |rng: &mut rand::rngs::StdRng| rng.gen_range(0..16) as f32 * 0.5;
        for (n, parallel) in
            [(1, true), (300, false), (2 * binned::PARALLEL_CHUNK + 777, true), (2 * binned::PARALLEL_CHUNK + 5, false)]
        {
            let tris: Vec<[Vec3; 3]> = (0..n)
                .map(|_| {
                    let a = Vec3::new(grid(&mut rng), grid(&mut rng), grid(&mut rng));
                    let flat = rng.gen_range(0..4);
                    let mut t = [a, a + Vec3::new(1.0, 0.5, 0.0), a + Vec3::new(0.0, 1.5, 2.0)];
                    if flat < 3 {
                        for c in &mut t {
                            c[flat] = a[flat];
                        }
                    }
                    t
                })
                .collect();
            let opts = BuildOptions { parallel, ..BuildOptions::default() };
            let ctx = Ctx { tris: &tris, opts, max_depth: 40, progress: None };
            let bounds = tris.iter().fold(Aabb::EMPTY, |b, t| b.union(Aabb::of_points(t)));
            for round in 0..6 {
                let axis = round % 3;
                let s =
                    Split { axis, pos: grid(&mut rng) + 0.5 * (round % 2) as f32, planar_left: round < 3, cost: 0.0 };
                let want = plain(&ctx, &binned::root_refs(&tris, parallel), &bounds, &s);
                let (l, r) = binned::partition_root(&ctx, &bounds, s);
                same(&l, &want[0], &format!("root left, {n} {round}"));
                same(&r, &want[1], &format!("root right, {n} {round}"));
                // A node below the root: the root's left child, split again.
                let s2 = Split { axis: (axis + 1) % 3, pos: grid(&mut rng), planar_left: round % 2 == 0, cost: 0.0 };
                let want = plain(&ctx, &l.refs, &l.voxel, &s2);
                let (ll, lr) = binned::partition(&ctx, l, s2);
                same(&ll, &want[0], &format!("left, {n} {round}"));
                same(&lr, &want[1], &format!("right, {n} {round}"));
            }
        }
    }
}
