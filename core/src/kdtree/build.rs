//! Surface-area-heuristic kd-tree build in O(N log N), after Wald and Havran,
//! "On building fast kd-trees for ray tracing, and on doing that in
//! O(N log N)" (2006).
//!
//! Each node keeps, per axis, the list of split candidates ("events": where a
//! triangle's box starts, ends, or lies flat) sorted once at the root. A sweep
//! over a sorted list finds the best plane of that axis in one pass; after a
//! split the lists are partitioned without re-sorting, and only triangles that
//! straddle the plane are clipped to each child voxel ("perfect splits") and
//! get fresh events, which are sorted (few) and merged in. Termination is the
//! cost model: a node becomes a leaf when no split is cheaper than
//! intersecting all of its triangles; a depth limit only guards against
//! pathological input. Subtrees are built in parallel with `rayon::join`.
//!
//! Build-time types (`Event`, `BuildNode`) never leave this module: the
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
        let events = root_events(tris, opts.parallel);
        let root = NodeInput { tris: (0..n as u32).collect(), events, voxel: bounds, depth: 0 };
        build_node(&ctx, root, Share::WHOLE)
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

fn root_events(tris: &[[Vec3; 3]], parallel: bool) -> [Vec<Event>; 3] {
    let mut events: [Vec<Event>; 3] = std::array::from_fn(|_| Vec::with_capacity(tris.len() * 2));
    for (i, t) in tris.iter().enumerate() {
        push_box_events(&mut events, &Aabb::of_points(t), i as u32);
    }
    let [mut a, mut b, mut c] = events;
    if parallel {
        rayon::join(
            || sort_events(&mut a, true),
            || rayon::join(|| sort_events(&mut b, true), || sort_events(&mut c, true)),
        );
    } else {
        sort_events(&mut a, false);
        sort_events(&mut b, false);
        sort_events(&mut c, false);
    }
    [a, b, c]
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
    let cost = |pl: f64, pr: f64, nl: usize, nr: usize| -> f64 {
        let lambda = if nl == 0 || nr == 0 { bonus } else { 1.0 };
        lambda * (kt + ki * (pl * nl as f64 + pr * nr as f64))
    };
    let ev = &input.events[k];
    let n = input.tris.len();
    let (mut nl, mut nr) = (0usize, n);
    let mut best: Option<Split> = None;
    let mut i = 0;
    while i < ev.len() {
        let p = ev[i].pos();
        let (mut pe, mut pp, mut ps) = (0, 0, 0);
        while i < ev.len() && ev[i].pos() == p && ev[i].kind() == END {
            pe += 1;
            i += 1;
        }
        while i < ev.len() && ev[i].pos() == p && ev[i].kind() == PLANAR {
            pp += 1;
            i += 1;
        }
        while i < ev.len() && ev[i].pos() == p && ev[i].kind() == START {
            ps += 1;
            i += 1;
        }
        let np = pp;
        nr -= pp + pe;
        if p > lo && p < hi {
            let wl = (p as f64 - lo as f64).max(0.0);
            let wr = (hi as f64 - p as f64).max(0.0);
            let pl = 2.0 * (cap + wl * perim) / sa;
            let pr = 2.0 * (cap + wr * perim) / sa;
            let c_left = cost(pl, pr, nl + np, nr);
            let c_right = cost(pl, pr, nl, nr + np);
            let (c, planar_left) = if c_left <= c_right { (c_left, true) } else { (c_right, false) };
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
    let split_axis = |k: usize| {
        let (mut lk, mut rk) = (Vec::with_capacity(2 * left_only), Vec::with_capacity(2 * right_only));
        for &e in &input.events[k] {
            let t = e.tri();
            match side[t] {
                LEFT => lk.push(e.with_tri(left_idx[t])),
                RIGHT => rk.push(e.with_tri(right_idx[t])),
                _ => {}
            }
        }
        (merge(lk, &lnew[k]), merge(rk, &rnew[k]))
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

fn merge(a: Vec<Event>, b: &[Event]) -> Vec<Event> {
    if b.is_empty() {
        return a;
    }
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] <= b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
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
