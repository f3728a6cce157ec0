//! The binned SAH of the upper levels (after Shevtsov, Soupikov and
//! Kapustin): a node's references counted into bins per axis, one pass and
//! no sort; the candidates are the bin boundaries and the two planes that
//! cut off the empty space around the content. Splitting clips the
//! straddlers as the sweep does.

use super::super::aabb::Aabb;
use super::clip::clipped_pair;
use super::types::{BinnedInput, Ctx, Ref, Split};
use glam::Vec3;

/// Bins per axis of a binned node, spread over the extent of its content.
const BINS: usize = 128;
/// Binned nodes with at least this many references bin and partition them in parallel chunks.
const PARALLEL_CHUNK: usize = 32 * 1024;

/// The root's references: every triangle's box.
pub(super) fn root_refs(tris: &[[Vec3; 3]], parallel: bool) -> Vec<Ref> {
    let make = |(i, t): (usize, &[Vec3; 3])| Ref { bounds: Aabb::of_points(t), tri: i as u32 };
    if parallel && tris.len() >= PARALLEL_CHUNK {
        use rayon::prelude::*;
        tris.par_iter().enumerate().map(make).collect()
    } else {
        tris.iter().enumerate().map(make).collect()
    }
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

/// The cheapest plane of a binned node: the bin boundaries over its
/// content, and the planes that cut off the empty space around it.
pub(super) fn best_split(ctx: &Ctx, input: &BinnedInput) -> Option<Split> {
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
        // The formula of `AxisSah`, rounded in its own order: the trees built
        // above the sweep are fixed by it.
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
pub(super) fn partition(ctx: &Ctx, input: BinnedInput, s: Split) -> (BinnedInput, BinnedInput) {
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
                let (bl, br) = clipped_pair(tri, &input.voxel, k, s.pos);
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
