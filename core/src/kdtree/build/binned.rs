//! The binned SAH of the upper levels (after Shevtsov, Soupikov and
//! Kapustin): a node's references counted into bins per axis, one pass and
//! no sort; the candidates are the bin boundaries and the two planes that
//! cut off the empty space around the content. Splitting clips the
//! straddlers as the sweep does, in place: the left child keeps the
//! parent's list (the largest lists of the build are never there twice),
//! and the root's references are made from the triangles where they are read.

use super::super::aabb::Aabb;
use super::clip::clipped_pair;
use super::types::{BinnedInput, Ctx, Ref, Split};
use glam::Vec3;
use std::mem::MaybeUninit;
use std::ops::Range;

/// Bins per axis of a binned node, spread over the extent of its content.
const BINS: usize = 128;
/// Binned nodes with at least this many references bin and partition them in parallel chunks.
pub(super) const PARALLEL_CHUNK: usize = 32 * 1024;

/// The root's references, every triangle's box, as a list: for a root
/// that does not bin (see [`best_root_split`] for one that does).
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

    fn fill(&self, boxes: impl Iterator<Item = Aabb>, bins: &mut Bins) {
        let top = (BINS - 1) as f32;
        for b in boxes {
            // `as usize` saturates (NaN to 0); the clamp keeps the upper end in the last bin.
            let lo = ((b.min - self.min) * self.scale).min(Vec3::splat(top));
            let hi = ((b.max - self.min) * self.scale).min(Vec3::splat(top));
            for k in 0..3 {
                bins.starts[k][lo[k] as usize] += 1;
                bins.ends[k][hi[k] as usize] += 1;
            }
        }
    }
}

/// A binned node's references: listed, or (the root's) every triangle's
/// box, made where it is read, so that the root's list never exists.
#[derive(Clone, Copy)]
enum Source<'a> {
    Refs(&'a [Ref]),
    Tris(&'a [[Vec3; 3]]),
}

impl Source<'_> {
    fn len(&self) -> usize {
        match self {
            Source::Refs(r) => r.len(),
            Source::Tris(t) => t.len(),
        }
    }

    /// Reference `i`.
    #[inline]
    fn get(&self, i: usize) -> Ref {
        match self {
            Source::Refs(r) => r[i],
            Source::Tris(t) => Ref { bounds: Aabb::of_points(&t[i]), tri: i as u32 },
        }
    }

    /// The boxes of references `range`.
    fn boxes(&self, range: Range<usize>) -> impl Iterator<Item = Aabb> + '_ {
        range.map(move |i| self.get(i).bounds)
    }
}

/// The cheapest plane of a binned node: the bin boundaries over its
/// content, and the planes that cut off the empty space around it.
pub(super) fn best_split(ctx: &Ctx, input: &BinnedInput) -> Option<Split> {
    split_of(ctx, Source::Refs(&input.refs), &input.content, &input.voxel)
}

/// [`best_split`] of the root, whose references are all triangles' boxes
/// and whose content and voxel are their bounds.
pub(super) fn best_root_split(ctx: &Ctx, bounds: &Aabb) -> Option<Split> {
    split_of(ctx, Source::Tris(ctx.tris), bounds, bounds)
}

fn split_of(ctx: &Ctx, src: Source, content: &Aabb, v: &Aabb) -> Option<Split> {
    let n = src.len();
    let binning = Binning::new(content);
    let bins = if ctx.opts.parallel && n >= 2 * PARALLEL_CHUNK {
        use rayon::prelude::*;
        // Integer counts: the sum is the same in any order.
        (0..n.div_ceil(PARALLEL_CHUNK))
            .into_par_iter()
            .fold(Bins::new, |mut b, c| {
                binning.fill(src.boxes(c * PARALLEL_CHUNK..n.min((c + 1) * PARALLEL_CHUNK)), &mut b);
                b
            })
            .reduce(Bins::new, |mut a, b| {
                a.add(&b);
                a
            })
    } else {
        let mut b = Bins::new();
        binning.fill(src.boxes(0..n), &mut b);
        b
    };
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
        let (cmin, cmax) = (content.min[k], content.max[k]);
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

/// Which children a reference goes to ([`Split::sides`]).
#[inline]
fn sides(rf: &Ref, s: &Split) -> (bool, bool) {
    s.sides(rf.bounds.min[s.axis], rf.bounds.max[s.axis])
}

/// How many references of `range` go left and how many right.
fn count(src: Source, s: &Split, range: Range<usize>) -> (usize, usize) {
    range.fold((0, 0), |(l, r), i| {
        let (a, b) = sides(&src.get(i), s);
        (l + a as usize, r + b as usize)
    })
}

/// The chunks a node of `n` references is partitioned in, the same on any
/// number of threads for the same `parallel`.
fn chunk_len(ctx: &Ctx, n: usize) -> usize {
    if ctx.opts.parallel && n >= 2 * PARALLEL_CHUNK {
        PARALLEL_CHUNK
    } else {
        n.max(1)
    }
}

/// Per chunk of `chunk` references, how many go left and right.
fn counts(src: Source, s: &Split, chunk: usize) -> Vec<(usize, usize)> {
    let n = src.len();
    let range = |c: usize| c * chunk..n.min((c + 1) * chunk);
    if chunk < n {
        use rayon::prelude::*;
        (0..n.div_ceil(chunk)).into_par_iter().map(|c| count(src, s, range(c))).collect()
    } else {
        vec![count(src, s, 0..n)]
    }
}

/// `spare` cut into consecutive pieces of `lens` slots.
fn pieces(mut spare: &mut [MaybeUninit<Ref>], lens: impl Iterator<Item = usize>) -> Vec<&mut [MaybeUninit<Ref>]> {
    let mut out = Vec::new();
    for len in lens {
        let (head, tail) = spare.split_at_mut(len);
        out.push(head);
        spare = tail;
    }
    out
}

/// One chunk's references sent to their sides: `left` (a straddler's
/// clipped box as its left reference) and each right one written to `right`
/// in order; returns how many went left and both sides' content. Panics
/// unless exactly `right.len()` go right (as counted by the same rule).
fn route(
    ctx: &Ctx,
    voxel: &Aabb,
    s: &Split,
    refs: impl Iterator<Item = Ref>,
    mut left: impl FnMut(usize, Ref),
    right: &mut [MaybeUninit<Ref>],
) -> (usize, Aabb, Aabb) {
    let (mut li, mut ri) = (0, 0);
    let (mut lc, mut rc) = (Aabb::EMPTY, Aabb::EMPTY);
    for rf in refs {
        match sides(&rf, s) {
            (true, true) => {
                let (bl, br) = clipped_pair(&ctx.tris[rf.tri as usize], voxel, s.axis, s.pos);
                lc = lc.union(bl);
                rc = rc.union(br);
                left(li, Ref { bounds: bl, tri: rf.tri });
                li += 1;
                right[ri].write(Ref { bounds: br, tri: rf.tri });
                ri += 1;
            }
            (true, false) => {
                lc = lc.union(rf.bounds);
                left(li, rf);
                li += 1;
            }
            _ => {
                rc = rc.union(rf.bounds);
                right[ri].write(rf);
                ri += 1;
            }
        }
    }
    assert_eq!(ri, right.len(), "right references as counted");
    (li, lc, rc)
}

/// The children's voxels of a split of `voxel`.
fn child_voxels(voxel: &Aabb, s: &Split) -> (Aabb, Aabb) {
    let (mut l, mut r) = (*voxel, *voxel);
    l.max[s.axis] = s.pos;
    r.min[s.axis] = s.pos;
    (l, r)
}

/// Splits a binned node's references between its children, clipping those
/// that straddle the plane. The left child's list is the parent's, compacted
/// in place (in order); only the right child's is allocated, at its exact
/// size: a parent and both its children are never there at once.
pub(super) fn partition(ctx: &Ctx, input: BinnedInput, s: Split) -> (BinnedInput, BinnedInput) {
    let (lvox, rvox) = child_voxels(&input.voxel, &s);
    let mut refs = input.refs;
    let n = refs.len();
    let chunk = chunk_len(ctx, n);
    let counts = counts(Source::Refs(&refs), &s, chunk);
    let nr: usize = counts.iter().map(|c| c.1).sum();
    let mut right: Vec<Ref> = Vec::with_capacity(nr);
    let outs = pieces(&mut right.spare_capacity_mut()[..nr], counts.iter().map(|c| c.1));
    // Each chunk's left references move to its front, in order: a chunk
    // writes left only where it has read.
    let voxel = input.voxel;
    let part = |(refs, out): (&mut [Ref], &mut [MaybeUninit<Ref>])| {
        let len = refs.len();
        let base = refs.as_mut_ptr();
        // SAFETY: slot `li` is written only after reference `i >= li` was read.
        let it = (0..len).map(|i| unsafe { *base.add(i) });
        route(ctx, &voxel, &s, it, |li, rf| unsafe { *base.add(li) = rf }, out)
    };
    let parts: Vec<(usize, Aabb, Aabb)> = if chunk < n {
        use rayon::prelude::*;
        refs.par_chunks_mut(chunk).zip(outs.into_par_iter()).map(part).collect()
    } else {
        refs.chunks_mut(chunk).zip(outs).map(part).collect()
    };
    // SAFETY: `route` wrote every slot of each piece of the first `nr`.
    unsafe { right.set_len(nr) };
    // The chunks' left parts moved together in order: the same lists on any number of threads.
    let (mut nl, mut lc, mut rc) = (0, Aabb::EMPTY, Aabb::EMPTY);
    for (c, &(w, l, r)) in parts.iter().enumerate() {
        refs.copy_within(c * chunk..c * chunk + w, nl);
        nl += w;
        lc = lc.union(l);
        rc = rc.union(r);
    }
    refs.truncate(nl);
    refs.shrink_to_fit();
    let depth = input.depth + 1;
    (
        BinnedInput { refs, content: lc, voxel: lvox, depth },
        BinnedInput { refs: right, content: rc, voxel: rvox, depth },
    )
}

/// [`partition`] of the root, whose references are made from the
/// triangles as they are read: both children's lists at their exact size,
/// no list of the root's own.
pub(super) fn partition_root(ctx: &Ctx, bounds: &Aabb, s: Split) -> (BinnedInput, BinnedInput) {
    let (lvox, rvox) = child_voxels(bounds, &s);
    let src = Source::Tris(ctx.tris);
    let n = src.len();
    let chunk = chunk_len(ctx, n);
    let counts = counts(src, &s, chunk);
    let (nl, nr) = counts.iter().fold((0, 0), |(a, b), c| (a + c.0, b + c.1));
    let (mut left, mut right): (Vec<Ref>, Vec<Ref>) = (Vec::with_capacity(nl), Vec::with_capacity(nr));
    let louts = pieces(&mut left.spare_capacity_mut()[..nl], counts.iter().map(|c| c.0));
    let routs = pieces(&mut right.spare_capacity_mut()[..nr], counts.iter().map(|c| c.1));
    type Piece<'a> = &'a mut [MaybeUninit<Ref>];
    let part = |(c, (lo, ro)): (usize, (Piece, Piece))| {
        let it = (c * chunk..n.min((c + 1) * chunk)).map(|i| src.get(i));
        let (li, lc, rc) = route(ctx, bounds, &s, it, |li, rf| _ = lo[li].write(rf), ro);
        assert_eq!(li, lo.len(), "left references as counted");
        (lc, rc)
    };
    let parts: Vec<(Aabb, Aabb)> = if chunk < n {
        use rayon::prelude::*;
        louts.into_par_iter().zip(routs).enumerate().map(part).collect()
    } else {
        louts.into_iter().zip(routs).enumerate().map(part).collect()
    };
    // SAFETY: `route` wrote every slot of each piece of both (asserted above and in `route`).
    unsafe {
        left.set_len(nl);
        right.set_len(nr);
    }
    let (lc, rc) = parts.iter().fold((Aabb::EMPTY, Aabb::EMPTY), |(a, b), p| (a.union(p.0), b.union(p.1)));
    (
        BinnedInput { refs: left, content: lc, voxel: lvox, depth: 1 },
        BinnedInput { refs: right, content: rc, voxel: rvox, depth: 1 },
    )
}
