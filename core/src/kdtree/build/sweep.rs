//! The exact SAH sweep (Wald and Havran): a node's per-axis events,
//! sorted once where the sweep begins, give the best plane of each axis in
//! one pass; the split partitions them between the children without
//! re-sorting, with fresh events only for the clipped straddlers.

use super::super::aabb::Aabb;
use super::clip::clipped_bounds;
use super::types::{BinnedInput, Ctx, Event, NodeInput, Split, END, PLANAR, START};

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
pub(super) fn partition(ctx: &Ctx, input: NodeInput, s: Split) -> (NodeInput, NodeInput) {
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
