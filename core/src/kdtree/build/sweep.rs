//! The exact SAH sweep (Wald and Havran): a node's per-axis events,
//! sorted once where the sweep begins, give the best plane of each axis in
//! one pass; the split partitions them between the children without
//! re-sorting, with fresh events only for the clipped straddlers.

use super::super::aabb::Aabb;
use super::clip::clipped_pair;
use super::types::{AxisSah, BinnedInput, Ctx, Event, NodeInput, Split, END, PLANAR, START};

/// Nodes with at least this many triangles also sweep and partition their three axes in parallel.
const PARALLEL_AXES_MIN_TRIS: usize = 32 * 1024;

/// A box's events on each axis: a start and an end, or one planar event where it is flat.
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

/// Sorts one axis's events into sweep order, in parallel for long lists.
fn sort_events(list: &mut [Event], parallel: bool) {
    if parallel && list.len() > 1 << 16 {
        use rayon::slice::ParallelSliceMut;
        list.par_sort_unstable();
    } else {
        list.sort_unstable();
    }
}

/// The sweep's input for a node of references: per-axis sorted events over local indices.
pub(super) fn input(input: BinnedInput, parallel: bool) -> NodeInput {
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

/// The cheapest plane of a node over its three axes (ties: the lower axis).
pub(super) fn best_split(ctx: &Ctx, input: &NodeInput) -> Option<Split> {
    let n = input.tris.len();
    // Near the root a node is most of the work: sweep its three axes in parallel.
    if ctx.opts.parallel && n >= PARALLEL_AXES_MIN_TRIS {
        use rayon::prelude::*;
        (0..3usize)
            .into_par_iter()
            .filter_map(|k| best_split_on_axis(ctx, input, k))
            .min_by(|a, b| a.cost.total_cmp(&b.cost).then(a.axis.cmp(&b.axis)))
    } else {
        (0..3).filter_map(|k| best_split_on_axis(ctx, input, k)).min_by(|a, b| a.cost.total_cmp(&b.cost))
    }
}

/// The cheapest plane on axis `k` by one sweep over its sorted events.
fn best_split_on_axis(ctx: &Ctx, input: &NodeInput, k: usize) -> Option<Split> {
    let sah = AxisSah::new(ctx, &input.voxel, k)?;
    let (lo, hi) = (sah.lo, sah.hi);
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
            let areas = sah.areas(p);
            let cost = |nl: usize, nr: usize| sah.cost(areas, nl as f64, nr as f64);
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

/// Buffers that one thread's partitions reuse from node to node: the
/// per-triangle sides and new indices, the straddlers' fresh events, and the
/// lists of consumed nodes, so that a subtree built on one thread rarely
/// calls the allocator (per-node buffers made the build allocation-bound).
#[derive(Default)]
pub(super) struct Scratch {
    side: Vec<u8>,
    left_idx: Vec<u32>,
    right_idx: Vec<u32>,
    lnew: [Vec<Event>; 3],
    rnew: [Vec<Event>; 3],
    events: Vec<Vec<Event>>,
    tris: Vec<Vec<u32>>,
}

/// A recycled list is reused only up to this many times the length asked
/// for (plus a page's worth), so that reuse never holds much more than tight lists would.
const REUSE_SLACK: usize = 4;

/// A list from `pool` with room for `cap` items, empty.
fn take<T>(pool: &mut Vec<Vec<T>>, cap: usize) -> Vec<T> {
    match pool.pop() {
        Some(mut v) if v.capacity() <= REUSE_SLACK * cap + 1024 => {
            v.clear();
            v.reserve(cap);
            v
        }
        _ => Vec::with_capacity(cap),
    }
}

impl Scratch {
    /// Keeps a consumed node's lists for the next partitions.
    pub(super) fn recycle(&mut self, input: NodeInput) {
        self.tris.push(input.tris);
        self.events.extend(input.events);
    }
}

/// Merges the sorted `fresh` events into the sorted `list`, from the back
/// (in place; no two events are equal, as no two share a triangle and kind).
fn merge_in(list: &mut Vec<Event>, fresh: &[Event]) {
    if fresh.is_empty() {
        return;
    }
    let (mut i, mut j) = (list.len(), fresh.len());
    list.resize(i + j, Event(0));
    let mut w = i + j;
    while j > 0 {
        w -= 1;
        if i > 0 && list[i - 1] > fresh[j - 1] {
            list[w] = list[i - 1];
            i -= 1;
        } else {
            list[w] = fresh[j - 1];
            j -= 1;
        }
    }
}

/// Splits a node's triangles and events between its children, reusing
/// `scratch`'s buffers (the children's lists are the caller's to recycle).
pub(super) fn partition(ctx: &Ctx, input: NodeInput, s: Split, scratch: &mut Scratch) -> (NodeInput, NodeInput) {
    let n = input.tris.len();
    let side = &mut scratch.side;
    side.clear();
    side.resize(n, BOTH);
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
    let (left_idx, right_idx) = (&mut scratch.left_idx, &mut scratch.right_idx);
    left_idx.clear();
    left_idx.resize(n, u32::MAX);
    right_idx.clear();
    right_idx.resize(n, u32::MAX);
    // Tight capacities (at most two events per axis per one-sided triangle):
    // sizing both children like the parent made the build page-fault-bound.
    let left_only = side.iter().filter(|&&sd| sd == LEFT).count();
    let right_only = side.iter().filter(|&&sd| sd == RIGHT).count();
    let mut ltris = take(&mut scratch.tris, n - right_only);
    let mut rtris = take(&mut scratch.tris, n - left_only);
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
    let (lnew, rnew) = (&mut scratch.lnew, &mut scratch.rnew);
    for list in lnew.iter_mut().chain(rnew.iter_mut()) {
        list.clear();
    }
    for (t, &sd) in side.iter().enumerate() {
        if sd == BOTH {
            let tri = &ctx.tris[input.tris[t] as usize];
            let (lb, rb) = clipped_pair(tri, &input.voxel, s.axis, s.pos);
            push_box_events(lnew, &lb, left_idx[t]);
            push_box_events(rnew, &rb, right_idx[t]);
        }
    }
    for k in 0..3 {
        lnew[k].sort_unstable();
        rnew[k].sort_unstable();
    }
    // Per axis: the one-sided events, renumbered, kept in order, then the
    // children's fresh (sorted) events merged in.
    let (side, left_idx, right_idx) = (&scratch.side, &scratch.left_idx, &scratch.right_idx);
    let (lnew, rnew) = (&scratch.lnew, &scratch.rnew);
    let split_axis = |k: usize, mut lk: Vec<Event>, mut rk: Vec<Event>| {
        let events = &input.events[k];
        {
            // Both lists are written at every event and only the one whose
            // side it is advances: no branch on a side, which is random on
            // the other axes. The buffers have room for one write past the end.
            let (lbuf, rbuf) = (lk.spare_capacity_mut(), rk.spare_capacity_mut());
            let (mut li, mut ri) = (0, 0);
            for &e in events {
                let t = e.tri();
                let sd = side[t];
                lbuf[li].write(e.with_tri(left_idx[t]));
                rbuf[ri].write(e.with_tri(right_idx[t]));
                li += (sd == LEFT) as usize;
                ri += (sd == RIGHT) as usize;
            }
            // SAFETY: the first `li` (`ri`) slots were written above.
            unsafe {
                lk.set_len(li);
                rk.set_len(ri);
            }
        }
        merge_in(&mut lk, &lnew[k]);
        merge_in(&mut rk, &rnew[k]);
        (lk, rk)
    };
    let mut bufs: [(Vec<Event>, Vec<Event>); 3] = Default::default();
    for (k, b) in bufs.iter_mut().enumerate() {
        b.0 = take(&mut scratch.events, 2 * left_only + lnew[k].len() + 1);
        b.1 = take(&mut scratch.events, 2 * right_only + rnew[k].len() + 1);
    }
    let [b0, b1, b2] = bufs;
    let [(l0, r0), (l1, r1), (l2, r2)]: [(Vec<Event>, Vec<Event>); 3] =
        if ctx.opts.parallel && n >= PARALLEL_AXES_MIN_TRIS {
            let (a, (b, c)) = rayon::join(
                || split_axis(0, b0.0, b0.1),
                || rayon::join(|| split_axis(1, b1.0, b1.1), || split_axis(2, b2.0, b2.1)),
            );
            [a, b, c]
        } else {
            [split_axis(0, b0.0, b0.1), split_axis(1, b1.0, b1.1), split_axis(2, b2.0, b2.1)]
        };
    let (levents, revents) = ([l0, l1, l2], [r0, r1, r2]);
    let depth = input.depth + 1;
    scratch.recycle(input);
    (
        NodeInput { tris: ltris, events: levents, voxel: lvox, depth },
        NodeInput { tris: rtris, events: revents, voxel: rvox, depth },
    )
}
