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
//! every leaf is decided by the exact cost. Everything is a function of the
//! node's input alone (parallel counts are integer sums, parallel chunks are
//! joined in order): the tree does not depend on the number of threads.
//!
//! Build-time types (`Event`, `Ref`, `BuildNode`) never leave this module: the
//! result is plain arrays ([`KdNode`]s and `u32` item lists).

use super::aabb::Aabb;
use super::node::{KdNode, MAX_NODES};
use super::progress::{BuildProgress, Share};
use glam::{DVec3, Vec3};
use std::time::Instant;

/// Cost-model constants and limits of the build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildOptions {
    /// Cost of one traversal step (Wald and Havran's K_T).
    pub traversal_cost: f32,
    /// Cost of one triangle test (K_I).
    pub intersect_cost: f32,
    /// Factor (< 1) on the cost of a split that cuts off empty space.
    pub empty_bonus: f32,
    /// Depth limit; `None` = `8 + 1.3 log2 N` (a guard, not the rule).
    pub max_depth: Option<u32>,
    /// Nodes with at least this many triangle references choose their plane
    /// among binned candidates (the bin boundaries and the planes that cut
    /// off empty space); smaller ones by the exact event sweep, which also
    /// decides every leaf. `usize::MAX`: the exact sweep everywhere.
    pub binned_min_tris: usize,
    /// Build subtrees on all rayon threads.
    pub parallel: bool,
    /// Number the triangles in the order the leaves reference them
    /// ([`KdTree::renumber_by_leaves`], applied by
    /// [`crate::PreparedScene::build_with`]).
    pub leaf_order: bool,
}

impl Default for BuildOptions {
    /// K_T = 45, K_I = 20: three times Wald and Havran's traversal cost (15,
    /// tuned for single rays), because a 16-lane packet's traversal step is
    /// dearer against its 16-lane triangle test, and a shaded frame's shadow
    /// rays, which start inside the model and walk out of it, pay for every
    /// level of a deep tree. Measured with `trace_loop` and `RTRT_KD_COSTS`
    /// (BENCHMARKS.md, "SAH cost constants"): against K_T = 30, packet16
    /// shaded frames 4-21 % faster on bunny, dragon and hawaii (two sweeps),
    /// within 1 % on sponza, conference, teapot and faerie, 8 % slower on the
    /// 36-triangle cornell box (primary rays alone: hawaii +6-26 %,
    /// conference up to 7 % and cornell 12 % slower); trees with 35-45 %
    /// fewer nodes.
    fn default() -> Self {
        BuildOptions {
            traversal_cost: 45.0,
            intersect_cost: 20.0,
            empty_bonus: 0.8,
            max_depth: None,
            binned_min_tris: 4096,
            parallel: true,
            leaf_order: true,
        }
    }
}

/// What a built tree looks like: the statistics a tree report prints.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TreeStats {
    /// All nodes (interior and leaves).
    pub nodes: usize,
    /// Leaves.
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

const END: u32 = 0;
const PLANAR: u32 = 1;
const START: u32 = 2;
const TRI_MASK: u32 = (1 << 30) - 1;
/// Nodes with fewer triangles are built on the current thread.
const PARALLEL_MIN_TRIS: usize = 2048;
/// Nodes with at least this many triangles also sweep and partition their three axes in parallel.
const PARALLEL_AXES_MIN_TRIS: usize = 32 * 1024;
/// Bins per axis of a binned node, spread over the extent of its content.
const BINS: usize = 128;
/// Binned nodes with at least this many references bin and partition them in parallel chunks.
const PARALLEL_CHUNK: usize = 32 * 1024;

/// A split candidate on one axis: where a (clipped) triangle box starts, ends
/// or lies flat. One `u64` whose natural order is the sweep order: the
/// position (as order-preserving bits) above, then the kind (end < planar <
/// start), then the local triangle index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Event(u64);

impl Event {
    fn new(pos: f32, kind: u32, tri: u32) -> Event {
        // +0.0 for -0.0 so that equal positions sort together.
        let b = (pos + 0.0).to_bits();
        let ordered = if b & 0x8000_0000 != 0 { !b } else { b | 0x8000_0000 };
        Event(((ordered as u64) << 32) | ((kind << 30) | tri) as u64)
    }
    #[inline]
    fn pos(self) -> f32 {
        let o = (self.0 >> 32) as u32;
        f32::from_bits(if o & 0x8000_0000 != 0 { o & 0x7fff_ffff } else { !o })
    }
    #[inline]
    fn kind(self) -> u32 {
        (self.0 as u32) >> 30
    }
    #[inline]
    fn tri(self) -> usize {
        (self.0 as u32 & TRI_MASK) as usize
    }
    /// The same event for another local triangle index.
    #[inline]
    fn with_tri(self, tri: u32) -> Event {
        Event((self.0 & !(TRI_MASK as u64)) | tri as u64)
    }
}

/// A triangle reference of a binned node: its box clipped to the node's voxel.
#[derive(Clone, Copy, Debug)]
struct Ref {
    bounds: Aabb,
    tri: u32,
}

/// The references of one binned node, with the union of their boxes.
struct BinnedInput {
    refs: Vec<Ref>,
    content: Aabb,
    voxel: Aabb,
    depth: u32,
}

enum BuildNode {
    Leaf(Vec<u32>),
    Interior { axis: u32, split: f32, children: Box<[BuildNode; 2]> },
}

/// The triangles of one node: global indices and per-axis sorted events over local indices.
struct NodeInput {
    tris: Vec<u32>,
    events: [Vec<Event>; 3],
    voxel: Aabb,
    depth: u32,
}

struct Ctx<'a> {
    tris: &'a [[Vec3; 3]],
    opts: BuildOptions,
    max_depth: u32,
    progress: Option<&'a BuildProgress>,
}

#[derive(Clone, Copy)]
struct Split {
    axis: usize,
    pos: f32,
    planar_left: bool,
    cost: f64,
}

/// Why a kd-tree cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildError {
    /// More triangles than the 30-bit triangle numbers can hold.
    TooManyTriangles(usize),
    /// The tree would need more nodes than the 28-bit child indices address
    /// ([`MAX_NODES`](super::MAX_NODES)).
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
        let refs = root_refs(tris, opts.parallel);
        build_binned(&ctx, BinnedInput { refs, content: bounds, voxel: bounds, depth: 0 }, Share::WHOLE)
    };
    let mut tree = flatten(root, bounds, opts)?;
    tree.stats.build_ms = start.elapsed().as_secs_f64() * 1e3;
    Ok(tree)
}

fn push_box_events(out: &mut [Vec<Event>; 3], b: &Aabb, tri: u32) {
    for (k, list) in out.iter_mut().enumerate() {
        let (lo, hi) = (b.min[k], b.max[k]);
        if lo == hi {
            list.push(Event::new(lo, PLANAR, tri));
        } else {
            list.push(Event::new(lo, START, tri));
            list.push(Event::new(hi, END, tri));
        }
    }
}

fn sort_events(list: &mut [Event], parallel: bool) {
    if parallel && list.len() > 1 << 16 {
        use rayon::slice::ParallelSliceMut;
        list.par_sort_unstable();
    } else {
        list.sort_unstable();
    }
}

fn root_refs(tris: &[[Vec3; 3]], parallel: bool) -> Vec<Ref> {
    let make = |(i, t): (usize, &[Vec3; 3])| Ref { bounds: Aabb::of_points(t), tri: i as u32 };
    if parallel && tris.len() >= PARALLEL_CHUNK {
        use rayon::prelude::*;
        tris.par_iter().enumerate().map(make).collect()
    } else {
        tris.iter().enumerate().map(make).collect()
    }
}

/// The sweep's input for a node of references: per-axis sorted events over local indices.
fn sweep_input(input: BinnedInput, parallel: bool) -> NodeInput {
    let n = input.refs.len();
    let mut events: [Vec<Event>; 3] = std::array::from_fn(|_| Vec::with_capacity(n * 2));
    let mut tris = Vec::with_capacity(n);
    for (i, r) in input.refs.iter().enumerate() {
        push_box_events(&mut events, &r.bounds, i as u32);
        tris.push(r.tri);
    }
    drop(input.refs);
    let [mut a, mut b, mut c] = events;
    if parallel && n >= PARALLEL_AXES_MIN_TRIS {
        rayon::join(
            || sort_events(&mut a, true),
            || rayon::join(|| sort_events(&mut b, true), || sort_events(&mut c, true)),
        );
    } else {
        sort_events(&mut a, false);
        sort_events(&mut b, false);
        sort_events(&mut c, false);
    }
    NodeInput { tris, events: [a, b, c], voxel: input.voxel, depth: input.depth }
}

/// Where a binned node's content starts and ends in each bin, per axis.
#[derive(Clone)]
struct Bins {
    starts: [[u32; BINS]; 3],
    ends: [[u32; BINS]; 3],
}

impl Bins {
    fn new() -> Bins {
        Bins { starts: [[0; BINS]; 3], ends: [[0; BINS]; 3] }
    }

    fn add(&mut self, o: &Bins) {
        for k in 0..3 {
            for i in 0..BINS {
                self.starts[k][i] += o.starts[k][i];
                self.ends[k][i] += o.ends[k][i];
            }
        }
    }
}

/// Maps a position to its bin over the content's extent on each axis.
#[derive(Clone, Copy)]
struct Binning {
    min: Vec3,
    scale: Vec3,
}

impl Binning {
    fn new(content: &Aabb) -> Binning {
        let d = content.max - content.min;
        let scale = Vec3::select(d.cmpgt(Vec3::ZERO), Vec3::splat(BINS as f32) / d, Vec3::ZERO);
        Binning { min: content.min, scale }
    }

    fn fill(&self, refs: &[Ref], bins: &mut Bins) {
        let top = (BINS - 1) as f32;
        for r in refs {
            // `as usize` saturates (NaN to 0); the clamp keeps the upper end in the last bin.
            let lo = ((r.bounds.min - self.min) * self.scale).min(Vec3::splat(top));
            let hi = ((r.bounds.max - self.min) * self.scale).min(Vec3::splat(top));
            for k in 0..3 {
                bins.starts[k][lo[k] as usize] += 1;
                bins.ends[k][hi[k] as usize] += 1;
            }
        }
    }
}

/// Builds a node from binned counts, down to nodes small enough for the exact sweep.
fn build_binned(ctx: &Ctx, input: BinnedInput, share: Share) -> BuildNode {
    let n = input.refs.len();
    if n == 0 || input.depth >= ctx.max_depth {
        share.finish(ctx.progress);
        return BuildNode::Leaf(input.refs.iter().map(|r| r.tri).collect());
    }
    if n < ctx.opts.binned_min_tris.max(2) {
        return build_node(ctx, sweep_input(input, ctx.opts.parallel), share);
    }
    let leaf_cost = ctx.opts.intersect_cost as f64 * n as f64;
    let split = match binned_split(ctx, &input) {
        Some(s) if s.cost < leaf_cost => s,
        // Whether a node is a leaf is the exact sweep's decision.
        _ => return build_node(ctx, sweep_input(input, ctx.opts.parallel), share),
    };
    let (left, right) = partition_refs(ctx, input, split);
    let (ls, rs, own) = share.split(n, left.refs.len(), right.refs.len());
    let (l, r) = if ctx.opts.parallel {
        rayon::join(|| build_binned(ctx, left, ls), || build_binned(ctx, right, rs))
    } else {
        (build_binned(ctx, left, ls), build_binned(ctx, right, rs))
    };
    own.finish(ctx.progress);
    BuildNode::Interior { axis: split.axis as u32, split: split.pos, children: Box::new([l, r]) }
}

/// The cheapest plane of a binned node: the bin boundaries over its
/// content, and the planes that cut off the empty space around it.
fn binned_split(ctx: &Ctx, input: &BinnedInput) -> Option<Split> {
    let n = input.refs.len();
    let binning = Binning::new(&input.content);
    let bins = if ctx.opts.parallel && n >= 2 * PARALLEL_CHUNK {
        use rayon::prelude::*;
        // Integer counts: the sum is the same in any order.
        input
            .refs
            .par_chunks(PARALLEL_CHUNK)
            .fold(Bins::new, |mut b, c| {
                binning.fill(c, &mut b);
                b
            })
            .reduce(Bins::new, |mut a, b| {
                a.add(&b);
                a
            })
    } else {
        let mut b = Bins::new();
        binning.fill(&input.refs, &mut b);
        b
    };
    let v = &input.voxel;
    let sa = v.surface_area();
    if sa <= 0.0 {
        return None;
    }
    let (kt, ki, bonus) = (ctx.opts.traversal_cost as f64, ctx.opts.intersect_cost as f64, ctx.opts.empty_bonus as f64);
    let mut best: Option<Split> = None;
    for k in 0..3 {
        let (lo, hi) = (v.min[k], v.max[k]);
        if !(lo < hi) {
            continue;
        }
        let d = (v.max - v.min).as_dvec3();
        let (a, b) = (d[(k + 1) % 3], d[(k + 2) % 3]);
        let (cap, perim) = (a * b, a + b);
        let mut consider = |p: f32, nl: usize, nr: usize, planar_left: bool| {
            if !(p > lo && p < hi) {
                return;
            }
            let pl = 2.0 * (cap + (p as f64 - lo as f64) * perim) / sa;
            let pr = 2.0 * (cap + (hi as f64 - p as f64) * perim) / sa;
            let lambda = if nl == 0 || nr == 0 { bonus } else { 1.0 };
            let c = lambda * (kt + ki * (pl * nl as f64 + pr * nr as f64));
            if best.is_none_or(|b| c < b.cost) {
                best = Some(Split { axis: k, pos: p, planar_left, cost: c });
            }
        };
        let (cmin, cmax) = (input.content.min[k], input.content.max[k]);
        // Empty space on either side of the content: exact counts.
        consider(cmin, 0, n, false);
        consider(cmax, n, 0, true);
        if !(cmin < cmax) {
            continue;
        }
        let (mut nl, mut ended) = (0usize, 0usize);
        let step = (cmax - cmin) / BINS as f32;
        for i in 1..BINS {
            nl += bins.starts[k][i - 1] as usize;
            ended += bins.ends[k][i - 1] as usize;
            consider(cmin + step * i as f32, nl, n - ended, true);
        }
    }
    best
}

/// Splits a binned node's references between its children, clipping those that straddle the plane.
fn partition_refs(ctx: &Ctx, input: BinnedInput, s: Split) -> (BinnedInput, BinnedInput) {
    let k = s.axis;
    let mut lvox = input.voxel;
    lvox.max[k] = s.pos;
    let mut rvox = input.voxel;
    rvox.min[k] = s.pos;
    let part = |refs: &[Ref]| {
        let (mut l, mut r) = (Vec::new(), Vec::new());
        let (mut lc, mut rc) = (Aabb::EMPTY, Aabb::EMPTY);
        for &rf in refs {
            let (lo, hi) = (rf.bounds.min[k], rf.bounds.max[k]);
            // The sweep's rules: an end on the plane is left, a start on it
            // right, a flat box goes where the split says.
            let (to_left, to_right) = if lo == hi {
                let left = lo < s.pos || (lo == s.pos && s.planar_left);
                (left, !left)
            } else {
                (lo < s.pos, hi > s.pos)
            };
            if to_left && to_right {
                let tri = &ctx.tris[rf.tri as usize];
                let (bl, br) = (clipped_bounds(tri, &lvox), clipped_bounds(tri, &rvox));
                lc = lc.union(bl);
                rc = rc.union(br);
                l.push(Ref { bounds: bl, tri: rf.tri });
                r.push(Ref { bounds: br, tri: rf.tri });
            } else if to_left {
                lc = lc.union(rf.bounds);
                l.push(rf);
            } else {
                rc = rc.union(rf.bounds);
                r.push(rf);
            }
        }
        (l, r, lc, rc)
    };
    let n = input.refs.len();
    let (l, r, lc, rc) = if ctx.opts.parallel && n >= 2 * PARALLEL_CHUNK {
        use rayon::prelude::*;
        // Chunks in order, concatenated in order: the same lists on any number of threads.
        let parts: Vec<_> = input.refs.par_chunks(PARALLEL_CHUNK).map(part).collect();
        let (nl, nr) = parts.iter().fold((0, 0), |(a, b), p| (a + p.0.len(), b + p.1.len()));
        let (mut l, mut r) = (Vec::with_capacity(nl), Vec::with_capacity(nr));
        let (mut lc, mut rc) = (Aabb::EMPTY, Aabb::EMPTY);
        for p in parts {
            l.extend_from_slice(&p.0);
            r.extend_from_slice(&p.1);
            lc = lc.union(p.2);
            rc = rc.union(p.3);
        }
        (l, r, lc, rc)
    } else {
        part(&input.refs)
    };
    drop(input.refs);
    let depth = input.depth + 1;
    (BinnedInput { refs: l, content: lc, voxel: lvox, depth }, BinnedInput { refs: r, content: rc, voxel: rvox, depth })
}

fn build_node(ctx: &Ctx, input: NodeInput, share: Share) -> BuildNode {
    let n = input.tris.len();
    let leaf_cost = ctx.opts.intersect_cost as f64 * n as f64;
    if n == 0 || input.depth >= ctx.max_depth {
        share.finish(ctx.progress);
        return BuildNode::Leaf(input.tris);
    }
    // Near the root a node is most of the work: sweep its three axes in parallel.
    let best = if ctx.opts.parallel && n >= PARALLEL_AXES_MIN_TRIS {
        use rayon::prelude::*;
        (0..3usize)
            .into_par_iter()
            .filter_map(|k| best_split_on_axis(ctx, &input, k))
            .min_by(|a, b| a.cost.total_cmp(&b.cost).then(a.axis.cmp(&b.axis)))
    } else {
        (0..3).filter_map(|k| best_split_on_axis(ctx, &input, k)).min_by(|a, b| a.cost.total_cmp(&b.cost))
    };
    let split = match best {
        Some(s) if s.cost < leaf_cost => s,
        _ => {
            share.finish(ctx.progress);
            return BuildNode::Leaf(input.tris);
        }
    };
    let (left, right) = partition(ctx, input, split);
    let (ls, rs, own) = share.split(n, left.tris.len(), right.tris.len());
    let (l, r) = if ctx.opts.parallel && n >= PARALLEL_MIN_TRIS {
        rayon::join(|| build_node(ctx, left, ls), || build_node(ctx, right, rs))
    } else {
        (build_node(ctx, left, ls), build_node(ctx, right, rs))
    };
    own.finish(ctx.progress);
    BuildNode::Interior { axis: split.axis as u32, split: split.pos, children: Box::new([l, r]) }
}

/// The cheapest plane on axis `k` by one sweep over its sorted events.
fn best_split_on_axis(ctx: &Ctx, input: &NodeInput, k: usize) -> Option<Split> {
    let v = &input.voxel;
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
    let cap = a * b; // area of the cut face
    let perim = a + b;
    let (kt, ki, bonus) = (ctx.opts.traversal_cost as f64, ctx.opts.intersect_cost as f64, ctx.opts.empty_bonus as f64);
    // pl = 2 (cap + wl perim) / sa, and likewise pr: the factors once per axis, not per plane.
    let (c0, c1) = (2.0 * cap / sa, 2.0 * perim / sa);
    let ev = &input.events[k];
    let n = input.tris.len();
    let (mut nl, mut nr) = (0usize, n);
    let mut best: Option<Split> = None;
    let mut i = 0;
    while i < ev.len() {
        // Events of one position are adjacent (its bits are the key's top half), ends first.
        let key = ev[i].0 >> 32;
        let p = ev[i].pos();
        let (mut pe, mut pp, mut ps) = (0usize, 0usize, 0usize);
        while i < ev.len() && ev[i].0 >> 32 == key {
            let kind = ev[i].kind();
            pe += (kind == END) as usize;
            pp += (kind == PLANAR) as usize;
            ps += (kind == START) as usize;
            i += 1;
        }
        nr -= pp + pe;
        if p > lo && p < hi {
            let pl = c0 + (p as f64 - lo as f64).max(0.0) * c1;
            let pr = c0 + (hi as f64 - p as f64).max(0.0) * c1;
            let cost = |nl: usize, nr: usize| -> f64 {
                let lambda = if nl == 0 || nr == 0 { bonus } else { 1.0 };
                lambda * (kt + ki * (pl * nl as f64 + pr * nr as f64))
            };
            let c_left = cost(nl + pp, nr);
            let (c, planar_left) = if pp == 0 {
                (c_left, true)
            } else {
                let c_right = cost(nl, nr + pp);
                if c_left <= c_right {
                    (c_left, true)
                } else {
                    (c_right, false)
                }
            };
            if best.is_none_or(|b| c < b.cost) {
                best = Some(Split { axis: k, pos: p, planar_left, cost: c });
            }
        }
        nl += ps + pp;
    }
    best
}

const BOTH: u8 = 0;
const LEFT: u8 = 1;
const RIGHT: u8 = 2;

/// Splits a node's triangles and events between its children.
fn partition(ctx: &Ctx, input: NodeInput, s: Split) -> (NodeInput, NodeInput) {
    let n = input.tris.len();
    let mut side = vec![BOTH; n];
    for e in &input.events[s.axis] {
        let t = e.tri();
        match e.kind() {
            END if e.pos() <= s.pos => side[t] = LEFT,
            START if e.pos() >= s.pos => side[t] = RIGHT,
            PLANAR => {
                side[t] = if e.pos() < s.pos || (e.pos() == s.pos && s.planar_left) { LEFT } else { RIGHT };
            }
            _ => {}
        }
    }
    // New local indices in each child; u32::MAX = not there.
    let mut left_idx = vec![u32::MAX; n];
    let mut right_idx = vec![u32::MAX; n];
    // Tight capacities (at most two events per axis per one-sided triangle):
    // sizing both children like the parent made the build page-fault-bound.
    let left_only = side.iter().filter(|&&sd| sd == LEFT).count();
    let right_only = side.iter().filter(|&&sd| sd == RIGHT).count();
    let (mut ltris, mut rtris) = (Vec::with_capacity(n - right_only), Vec::with_capacity(n - left_only));
    for (t, &sd) in side.iter().enumerate() {
        if sd != RIGHT {
            left_idx[t] = ltris.len() as u32;
            ltris.push(input.tris[t]);
        }
        if sd != LEFT {
            right_idx[t] = rtris.len() as u32;
            rtris.push(input.tris[t]);
        }
    }
    let mut lvox = input.voxel;
    lvox.max[s.axis] = s.pos;
    let mut rvox = input.voxel;
    rvox.min[s.axis] = s.pos;

    // Fresh events for straddling triangles, clipped to each child voxel.
    let mut lnew: [Vec<Event>; 3] = Default::default();
    let mut rnew: [Vec<Event>; 3] = Default::default();
    for (t, &sd) in side.iter().enumerate() {
        if sd == BOTH {
            let tri = &ctx.tris[input.tris[t] as usize];
            push_box_events(&mut lnew, &clipped_bounds(tri, &lvox), left_idx[t]);
            push_box_events(&mut rnew, &clipped_bounds(tri, &rvox), right_idx[t]);
        }
    }
    for k in 0..3 {
        lnew[k].sort_unstable();
        rnew[k].sort_unstable();
    }
    // One pass per axis: the one-sided events, renumbered, merged with the
    // children's fresh (sorted) events as they go.
    let split_axis = |k: usize| {
        let (ln, rn) = (&lnew[k], &rnew[k]);
        let mut lk = Vec::with_capacity(2 * left_only + ln.len());
        let mut rk = Vec::with_capacity(2 * right_only + rn.len());
        let (mut i, mut j) = (0, 0);
        for &e in &input.events[k] {
            let t = e.tri();
            match side[t] {
                LEFT => {
                    let e = e.with_tri(left_idx[t]);
                    while i < ln.len() && ln[i] < e {
                        lk.push(ln[i]);
                        i += 1;
                    }
                    lk.push(e);
                }
                RIGHT => {
                    let e = e.with_tri(right_idx[t]);
                    while j < rn.len() && rn[j] < e {
                        rk.push(rn[j]);
                        j += 1;
                    }
                    rk.push(e);
                }
                _ => {}
            }
        }
        lk.extend_from_slice(&ln[i..]);
        rk.extend_from_slice(&rn[j..]);
        (lk, rk)
    };
    let [(l0, r0), (l1, r1), (l2, r2)]: [(Vec<Event>, Vec<Event>); 3] =
        if ctx.opts.parallel && n >= PARALLEL_AXES_MIN_TRIS {
            let (a, (b, c)) = rayon::join(|| split_axis(0), || rayon::join(|| split_axis(1), || split_axis(2)));
            [a, b, c]
        } else {
            [split_axis(0), split_axis(1), split_axis(2)]
        };
    let (levents, revents) = ([l0, l1, l2], [r0, r1, r2]);
    drop(input.events);
    let depth = input.depth + 1;
    (
        NodeInput { tris: ltris, events: levents, voxel: lvox, depth },
        NodeInput { tris: rtris, events: revents, voxel: rvox, depth },
    )
}

/// Bounds of the part of the triangle inside `voxel` (Sutherland-Hodgman in
/// f64), rounded outward to f32 and kept inside the voxel, so a triangle is
/// never missing from a cell it touches.
fn clipped_bounds(tri: &[Vec3; 3], voxel: &Aabb) -> Aabb {
    // A triangle clipped by 6 planes has at most 9 corners: fixed arrays, no allocation.
    let mut poly = [DVec3::ZERO; 10];
    let mut n = 3;
    for (i, p) in tri.iter().enumerate() {
        poly[i] = p.as_dvec3();
    }
    let (vmin, vmax) = (voxel.min.as_dvec3(), voxel.max.as_dvec3());
    for k in 0..3 {
        for (bound, keep_below) in [(vmin[k], false), (vmax[k], true)] {
            if n == 0 {
                break;
            }
            let inside = |p: &DVec3| if keep_below { p[k] <= bound } else { p[k] >= bound };
            // A plane the polygon lies wholly inside would copy it unchanged; most
            // straddlers cross only the split plane.
            if poly[..n].iter().all(inside) {
                continue;
            }
            let mut out = [DVec3::ZERO; 10];
            let mut m = 0;
            for i in 0..n {
                let (a, b) = (poly[i], poly[(i + 1) % n]);
                let (ia, ib) = (inside(&a), inside(&b));
                if ia {
                    out[m] = a;
                    m += 1;
                }
                if ia != ib {
                    let t = (bound - a[k]) / (b[k] - a[k]);
                    let mut p = a + (b - a) * t;
                    p[k] = bound;
                    out[m] = p;
                    m += 1;
                }
            }
            poly = out;
            n = m;
        }
    }
    let b = if n == 0 {
        // Rounding lost a sliver: fall back to the plain box, which is conservative.
        Aabb::of_points(tri)
    } else {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &poly[..n] {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let down = |x: f64| {
            let f = x as f32;
            if f as f64 > x {
                f.next_down()
            } else {
                f
            }
        };
        let up = |x: f64| {
            let f = x as f32;
            if (f as f64) < x {
                f.next_up()
            } else {
                f
            }
        };
        Aabb { min: Vec3::new(down(lo.x), down(lo.y), down(lo.z)), max: Vec3::new(up(hi.x), up(hi.y), up(hi.z)) }
    };
    let mut c = b.intersection(*voxel);
    // Keep the box non-empty (a straddler belongs to both children).
    for k in 0..3 {
        if c.min[k] > c.max[k] {
            let m = c.min[k].clamp(voxel.min[k], voxel.max[k]);
            c.min[k] = m;
            c.max[k] = m;
        }
    }
    c
}

/// Lays the build tree out as arrays (children pairs adjacent) and gathers statistics.
fn flatten(root: BuildNode, bounds: Aabb, opts: &BuildOptions) -> Result<KdTree, BuildError> {
    let mut nodes = vec![KdNode::leaf(0, 0)];
    let mut items = Vec::new();
    let mut stats = TreeStats::default();
    let root_sa = bounds.surface_area().max(f64::MIN_POSITIVE);
    let mut depth_sum = 0u64;
    // (build node, slot in `nodes`, voxel, depth)
    let mut stack = vec![(root, 0usize, bounds, 0u32)];
    while let Some((node, slot, voxel, depth)) = stack.pop() {
        let p = voxel.surface_area() / root_sa;
        match node {
            BuildNode::Leaf(tris) => {
                stats.leaves += 1;
                if tris.is_empty() {
                    stats.empty_leaves += 1;
                }
                stats.max_depth = stats.max_depth.max(depth);
                depth_sum += depth as u64;
                stats.sah_cost += p * opts.intersect_cost as f64 * tris.len() as f64;
                nodes[slot] = KdNode::leaf(items.len() as u32, tris.len() as u32);
                items.extend_from_slice(&tris);
            }
            BuildNode::Interior { axis, split, children } => {
                stats.sah_cost += p * opts.traversal_cost as f64;
                let first = nodes.len();
                if first + 2 > MAX_NODES {
                    return Err(BuildError::TooManyNodes);
                }
                nodes.push(KdNode::leaf(0, 0));
                nodes.push(KdNode::leaf(0, 0));
                let [l, r] = *children;
                let empty = |c: &BuildNode| matches!(c, BuildNode::Leaf(t) if t.is_empty());
                nodes[slot] = KdNode::interior(axis, split, first as u32, [empty(&l), empty(&r)]);
                let (mut lv, mut rv) = (voxel, voxel);
                lv.max[axis as usize] = split;
                rv.min[axis as usize] = split;
                stack.push((r, first + 1, rv, depth + 1));
                stack.push((l, first, lv, depth + 1));
            }
        }
    }
    stats.nodes = nodes.len();
    stats.item_refs = items.len();
    stats.avg_depth = depth_sum as f64 / stats.leaves.max(1) as f64;
    let non_empty = stats.leaves - stats.empty_leaves;
    stats.avg_leaf_tris = items.len() as f64 / non_empty.max(1) as f64;
    stats.memory_bytes = nodes.len() * std::mem::size_of::<KdNode>() + items.len() * 4;
    Ok(KdTree { nodes, items, bounds, stats })
}
