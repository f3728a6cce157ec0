//! The smallest nodes (at most [`SMALL_MAX`] references): the exact sweep's
//! choices without its sorted event lists. A node keeps its references'
//! boxes in fixed arrays; every box's lower and upper bound on an axis is a
//! candidate plane, and each candidate's counts are compares over all the
//! boxes (quadratic, but the boxes are few, and there is no sort, no event
//! bookkeeping and no branch on a box's side). The counts, costs and ties
//! are the sweep's, so the tree is the one the sweep builds.

use super::super::aabb::Aabb;
use super::super::node::KdNode;
use super::clip::clipped_pair;
use super::types::{AxisSah, Ctx, FlatTree, NodeInput, Split, END, START};
use glam::Vec3;

/// Nodes of at most this many references are built here.
pub(super) const SMALL_MAX: usize = 32;

/// Candidates per axis: each box's two bounds.
const CANDS: usize = 2 * SMALL_MAX;
/// Candidates are counted this many at a time (one vector's worth).
const LANES: usize = 8;

/// A small node: its references' triangles and boxes (per axis, lower and
/// upper bounds), its voxel and depth.
#[derive(Clone, Copy)]
pub(super) struct Small {
    n: usize,
    tris: [u32; SMALL_MAX],
    lo: [[f32; SMALL_MAX]; 3],
    hi: [[f32; SMALL_MAX]; 3],
    voxel: Aabb,
    depth: u32,
}

impl Small {
    pub(super) fn empty(voxel: Aabb, depth: u32) -> Small {
        Small { n: 0, tris: [0; SMALL_MAX], lo: [[0.0; SMALL_MAX]; 3], hi: [[0.0; SMALL_MAX]; 3], voxel, depth }
    }

    fn push(&mut self, tri: u32, b: &Aabb) {
        self.set(self.n, tri, b);
        self.n += 1;
    }

    fn set(&mut self, i: usize, tri: u32, b: &Aabb) {
        self.tris[i] = tri;
        for k in 0..3 {
            self.lo[k][i] = b.min[k];
            self.hi[k][i] = b.max[k];
        }
    }

    /// The boxes a sweep node's events describe (at most [`SMALL_MAX`] triangles).
    pub(super) fn fill_from(&mut self, input: &NodeInput) {
        let n = input.tris.len();
        debug_assert!(n <= SMALL_MAX);
        (self.n, self.voxel, self.depth) = (n, input.voxel, input.depth);
        self.tris[..n].copy_from_slice(&input.tris);
        for k in 0..3 {
            for e in &input.events[k] {
                let (t, p) = (e.tri(), e.pos());
                match e.kind() {
                    START => self.lo[k][t] = p,
                    END => self.hi[k][t] = p,
                    _ => {
                        self.lo[k][t] = p;
                        self.hi[k][t] = p;
                    }
                }
            }
        }
    }
}

/// The cheapest plane of a small node: the sweep's choice (the lowest cost;
/// ties: the lower axis, then the lower position; planar boxes go left
/// unless right is cheaper).
pub(super) fn best_split(ctx: &Ctx, s: &Small) -> Option<Split> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { best_split_avx2(ctx, s) };
    }
    best_split_in(ctx, s)
}

/// [`best_split`] with 8-lane compares.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn best_split_avx2(ctx: &Ctx, s: &Small) -> Option<Split> {
    best_split_in(ctx, s)
}

#[inline(always)]
fn best_split_in(ctx: &Ctx, s: &Small) -> Option<Split> {
    let n = s.n;
    let m = 2 * n;
    let chunks = m.div_ceil(LANES);
    let mut best: Option<Split> = None;
    for k in 0..3 {
        let Some(sah) = AxisSah::new(ctx, &s.voxel, k) else { continue };
        let (lo, hi) = (sah.lo, sah.hi);
        let (mins, maxs) = (&s.lo[k][..n], &s.hi[k][..n]);
        // Candidates (+0.0 for -0.0, as events store them); NaN past the
        // end, which no compare counts and the range test drops.
        let mut cand = [f32::NAN; CANDS];
        let mut flats = [0f32; SMALL_MAX];
        let mut nf = 0;
        for j in 0..n {
            cand[j] = mins[j] + 0.0;
            cand[n + j] = maxs[j] + 0.0;
            flats[nf] = mins[j];
            nf += (mins[j] == maxs[j]) as usize;
        }
        let flats = &flats[..nf];
        // Per candidate p: boxes starting before it (left), ending at or
        // before it (not right), and flat in it (either side).
        let (mut before, mut ended, mut flat) = ([0u32; CANDS], [0u32; CANDS], [0u32; CANDS]);
        for c in 0..chunks {
            let cs: &[f32; LANES] = cand[c * LANES..][..LANES].try_into().unwrap();
            let (mut bs, mut es, mut fs) = ([0u32; LANES], [0u32; LANES], [0u32; LANES]);
            for (&bl, &bh) in mins.iter().zip(maxs) {
                for l in 0..LANES {
                    bs[l] += (bl < cs[l]) as u32;
                    es[l] += (bh <= cs[l]) as u32;
                }
            }
            for &f in flats {
                for l in 0..LANES {
                    fs[l] += (f == cs[l]) as u32;
                }
            }
            before[c * LANES..][..LANES].copy_from_slice(&bs);
            ended[c * LANES..][..LANES].copy_from_slice(&es);
            flat[c * LANES..][..LANES].copy_from_slice(&fs);
        }
        // Every candidate's cost, without a branch (a dropped one costs
        // infinity), then the cheapest, the lower position on a tie.
        let cost_at = |c: usize| -> (f64, bool) {
            let (nl, nr, pp) = (before[c] as i32 as f64, (n as i32 - ended[c] as i32) as f64, flat[c] as i32 as f64);
            let areas = sah.areas(cand[c]);
            let cost = |nl: f64, nr: f64| sah.cost(areas, nl, nr);
            // Without planar boxes both are the same cost, and left wins.
            let (c_left, c_right) = (cost(nl + pp, nr), cost(nl, nr + pp));
            if c_left <= c_right {
                (c_left, true)
            } else {
                (c_right, false)
            }
        };
        let mut costs = [f64::INFINITY; CANDS];
        for (c, out) in costs[..m].iter_mut().enumerate() {
            let p = cand[c];
            let cost = cost_at(c).0;
            *out = if p > lo && p < hi { cost } else { f64::INFINITY };
        }
        let bc = costs[..m].iter().fold(f64::INFINITY, |a, &c| a.min(c));
        if bc == f64::INFINITY || best.is_some_and(|b| bc >= b.cost) {
            continue;
        }
        let mut bi = 0;
        for c in 0..m {
            if costs[c] == bc && (costs[bi] != bc || cand[c] < cand[bi]) {
                bi = c;
            }
        }
        let planar_left = cost_at(bi).1;
        best = Some(Split { axis: k, pos: cand[bi], planar_left, cost: bc });
    }
    best
}

/// Splits a small node's references between its children by the sweep's
/// rules, clipping the straddlers to each child: the left child into
/// `left`, the right one in place of the node (a reference is written at or
/// before where it was read).
fn partition(ctx: &Ctx, s: &mut Small, left: &mut Small, sp: Split) {
    let k = sp.axis;
    let (mut lvox, mut rvox) = (s.voxel, s.voxel);
    lvox.max[k] = sp.pos;
    rvox.min[k] = sp.pos;
    (left.n, left.voxel, left.depth) = (0, lvox, s.depth + 1);
    let (mut j, mut r) = (0, 0);
    while j < s.n {
        let tri = s.tris[j];
        let b = Aabb {
            min: Vec3::new(s.lo[0][j], s.lo[1][j], s.lo[2][j]),
            max: Vec3::new(s.hi[0][j], s.hi[1][j], s.hi[2][j]),
        };
        let (to_left, to_right) = sp.sides(b.min[k], b.max[k]);
        if to_left && to_right {
            let (lb, rb) = clipped_pair(&ctx.tris[tri as usize], &s.voxel, k, sp.pos);
            left.push(tri, &lb);
            s.set(r, tri, &rb);
            r += 1;
        } else if to_left {
            left.push(tri, &b);
        } else {
            s.set(r, tri, &b);
            r += 1;
        }
        j += 1;
    }
    (s.n, s.voxel, s.depth) = (r, rvox, s.depth + 1);
}

/// The nodes of one small subtree on its way down: the node being split at
/// some index, its left child at the next, its right child in its place.
#[derive(Default)]
pub(super) struct Stack(Vec<Small>);

/// Builds a sweep node of at most [`SMALL_MAX`] triangles down to its
/// leaves into `t`, as the sweep's `flat_node` would: the node at `slot`,
/// its children pair appended, then the left subtree, then the right.
pub(super) fn build(ctx: &Ctx, input: &NodeInput, slot: usize, t: &mut FlatTree, stack: &mut Stack) {
    if stack.0.is_empty() {
        stack.0.push(Small::empty(input.voxel, 0));
    }
    stack.0[0].fill_from(input);
    build_at(ctx, &mut stack.0, 0, slot, t);
}

fn build_at(ctx: &Ctx, stack: &mut Vec<Small>, i: usize, slot: usize, t: &mut FlatTree) {
    let s = &stack[i];
    let n = s.n;
    let leaf_cost = ctx.opts.intersect_cost as f64 * n as f64;
    let split =
        if n == 0 || s.depth >= ctx.max_depth { None } else { best_split(ctx, s).filter(|sp| sp.cost < leaf_cost) };
    let Some(split) = split else {
        t.nodes[slot] = KdNode::leaf(t.items.len() as u32, n as u32);
        t.items.extend_from_slice(&s.tris[..n]);
        return;
    };
    if stack.len() < i + 2 {
        let v = stack[i].voxel;
        stack.push(Small::empty(v, 0));
    }
    let (node, rest) = stack.split_at_mut(i + 1);
    partition(ctx, &mut node[i], &mut rest[0], split);
    let first = t.nodes.len();
    t.nodes.extend([KdNode::leaf(0, 0); 2]);
    build_at(ctx, stack, i + 1, first, t);
    build_at(ctx, stack, i, first + 1, t);
    let empty = |c: KdNode| c.is_leaf() && c.items_count() == 0;
    let children = [empty(t.nodes[first]), empty(t.nodes[first + 1])];
    t.nodes[slot] = KdNode::interior(split.axis as u32, split.pos, first as u32, children);
}
