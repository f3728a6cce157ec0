//! What every walk shares: the traversal stack and the interior-node step.
//!
//! The single-ray, packet and large-packet walks differ only in what a
//! "segment" is: one ray's `[t_near, t_far]`, a packet's per-lane segments
//! with the lanes still in them, or one such per sub-packet. [`Segments`]
//! cuts each kind at a split plane by the rule of [`super::traverse`]; the
//! steps below decide near, far or both on it, the same for every kind, so
//! every path visits a ray's leaves in the same order.

use super::KdNode;
use crate::lanes::{Mask, Real, V3};

/// Depth of the traversal stack; the build never makes deeper trees.
pub const MAX_STACK: usize = 64;

/// A traversal's stack of deferred subtrees, [`MAX_STACK`] deep (the build
/// caps tree depth below it, and a walk pushes at most once per level).
///
/// Written by hand rather than as an initialised array: a 4x4 packet's
/// entry holds two 16-lane vectors, and zeroing all 64 entries (about 12 KB)
/// on every walk, one per packet and one more per light for its shadow rays,
/// is a large share of a small scene's shaded frame.
pub(crate) struct TraversalStack<T: Copy> {
    entries: [std::mem::MaybeUninit<T>; MAX_STACK],
    len: usize,
}

impl<T: Copy> TraversalStack<T> {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        TraversalStack { entries: [const { std::mem::MaybeUninit::uninit() }; MAX_STACK], len: 0 }
    }

    /// Defers `entry`; panics (rather than writing out of bounds) past
    /// [`MAX_STACK`], which no tree the build makes can reach.
    #[inline(always)]
    pub(crate) fn push(&mut self, entry: T) {
        self.entries[self.len].write(entry);
        self.len += 1;
    }

    /// The most recently deferred entry, or `None` when the walk is done.
    #[inline(always)]
    pub(crate) fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: entries below `len` were written by `push` and `T: Copy`.
        Some(unsafe { self.entries[self.len].assume_init() })
    }
}

/// The segments of the rays of a walk, as the interior step sees them.
pub(crate) trait Segments: Copy {
    /// What cutting needs besides the segments: origins, reciprocal
    /// directions and split pads.
    type Rays;
    /// The best hit of each ray so far, which nearest-hit walks clamp to.
    type Best;
    /// A deferred subtree on the stack: the node and these segments.
    type Entry: Copy;
    /// The segments on the near and on the far side of the plane at `split`
    /// on axis `k`.
    fn cut(&self, rays: &Self::Rays, k: usize, split: f32) -> Cut<Self>;
    /// These segments ended at each ray's best hit, keeping only the rays
    /// whose segment starts at or before it; `None` when none does.
    fn clamp(&self, best: &Self::Best) -> Option<Self>;
    /// The stack entry for `node` with these segments.
    fn entry(self, node: usize) -> Self::Entry;
    /// The node and segments of a stack entry.
    fn from_entry(e: Self::Entry) -> (usize, Self);
}

/// Segments cut at a split plane.
pub(crate) struct Cut<S> {
    near: S,
    far: S,
    /// Whether some ray's near segment is not empty.
    any_near: bool,
    /// Whether some ray's far segment is not empty.
    any_far: bool,
}

/// The interior-node step of a nearest-hit walk: the next node, with `seg`
/// its segments, and the far child pushed when both are entered; `None`
/// when neither is (resume with [`resume_nearest`]).
#[inline(always)]
pub(crate) fn nearest_step<S: Segments>(
    n: KdNode,
    neg: &[bool; 3],
    rays: &S::Rays,
    seg: &mut S,
    best: &S::Best,
    stack: &mut TraversalStack<S::Entry>,
) -> Option<usize> {
    let k = n.axis();
    let cut = seg.cut(rays, k, n.split());
    let [(near, near_empty), (far, far_empty)] = n.near_far(neg[k]);
    let go_far = cut.any_far && !far_empty;
    if cut.any_near {
        if near_empty {
            // Stepping into the empty near leaf would test nothing and then
            // pop the far child: pop it here, with the pop's clamp.
            if go_far {
                if let Some(c) = cut.far.clamp(best) {
                    *seg = c;
                    return Some(far);
                }
            }
        } else {
            if go_far {
                stack.push(cut.far.entry(far));
            }
            *seg = cut.near;
            return Some(near);
        }
    } else if go_far {
        *seg = cut.far;
        return Some(far);
    }
    None
}

/// The interior-node step of an occlusion walk, as [`nearest_step`]; an
/// empty child is never entered, since it would test nothing and an
/// occlusion walk has no clamp to apply.
#[inline(always)]
pub(crate) fn occluded_step<S: Segments>(
    n: KdNode,
    neg: &[bool; 3],
    rays: &S::Rays,
    seg: &mut S,
    stack: &mut TraversalStack<S::Entry>,
) -> Option<usize> {
    let k = n.axis();
    let cut = seg.cut(rays, k, n.split());
    let [(near, near_empty), (far, far_empty)] = n.near_far(neg[k]);
    let go_near = cut.any_near && !near_empty;
    let go_far = cut.any_far && !far_empty;
    if go_near {
        if go_far {
            stack.push(cut.far.entry(far));
        }
        *seg = cut.near;
        Some(near)
    } else if go_far {
        *seg = cut.far;
        Some(far)
    } else {
        None
    }
}

/// The next deferred subtree of a nearest-hit walk that can still hold a
/// nearer or tied hit, clamped to the best hits; `None` when the walk is
/// done. Resuming, rather than stopping at the first leaf whose range holds
/// the hit: a ray lying in a split plane (NaN `t_split`) gives both children
/// the whole segment, so the stack can hold a sibling that starts before the
/// hit; and with padded segments a triangle of the next leaf may round to a
/// `t` just before the hit.
#[inline(always)]
pub(crate) fn resume_nearest<S: Segments>(stack: &mut TraversalStack<S::Entry>, best: &S::Best) -> Option<(usize, S)> {
    loop {
        let (node, seg) = S::from_entry(stack.pop()?);
        if let Some(c) = seg.clamp(best) {
            return Some((node, c));
        }
    }
}

/// What cutting a segment needs of its ray (or packet of rays).
#[derive(Clone, Copy)]
pub(crate) struct SplitRays<F> {
    pub(crate) org: V3<F>,
    pub(crate) inv: V3<F>,
    /// Overlap of the two child segments (see [`super::traverse::SPLIT_PAD`]).
    pub(crate) pad: F,
}

/// One ray's segment.
#[derive(Clone, Copy)]
pub(crate) struct Span {
    pub(crate) tn: f32,
    pub(crate) tf: f32,
}

impl Segments for Span {
    type Rays = SplitRays<f32>;
    type Best = f32;
    type Entry = (u32, f32, f32);
    #[inline(always)]
    fn cut(&self, r: &SplitRays<f32>, k: usize, split: f32) -> Cut<Span> {
        let t_split = (split - r.org.axis(k)) * r.inv.axis(k);
        // Padded so both children overlap a little: where the ray passes
        // through a point shared by several split planes (a mesh vertex,
        // with perfect splits), rounding must not make the one cell that
        // holds the vertex's triangles look empty.
        let near_hi = Real::min(t_split + r.pad, self.tf);
        let far_lo = Real::max(t_split - r.pad, self.tn);
        Cut {
            near: Span { tn: self.tn, tf: near_hi },
            far: Span { tn: far_lo, tf: self.tf },
            any_near: self.tn <= near_hi,
            any_far: far_lo <= self.tf,
        }
    }
    #[inline(always)]
    fn clamp(&self, best: &f32) -> Option<Span> {
        (self.tn <= *best).then(|| Span { tn: self.tn, tf: Real::min(self.tf, *best) })
    }
    #[inline(always)]
    fn entry(self, node: usize) -> (u32, f32, f32) {
        (node as u32, self.tn, self.tf)
    }
    #[inline(always)]
    fn from_entry((node, tn, tf): (u32, f32, f32)) -> (usize, Span) {
        (node as usize, Span { tn, tf })
    }
}

/// A packet's segments and the lanes still in them.
#[derive(Clone, Copy)]
pub(crate) struct Lanes<F: Real> {
    pub(crate) tn: F,
    pub(crate) tf: F,
    pub(crate) alive: F::M,
}

impl<F: Real> Segments for Lanes<F> {
    type Rays = SplitRays<F>;
    type Best = F;
    type Entry = (u32, u32, F, F);
    #[inline(always)]
    fn cut(&self, r: &SplitRays<F>, k: usize, split: f32) -> Cut<Self> {
        let t_split = (F::splat(split) - r.org.axis(k)) * r.inv.axis(k);
        let near_hi = (t_split + r.pad).min(self.tf);
        let far_lo = (t_split - r.pad).max(self.tn);
        let go_near = self.alive.and(self.tn.le(near_hi));
        let go_far = self.alive.and(far_lo.le(self.tf));
        Cut {
            near: Lanes { tn: self.tn, tf: near_hi, alive: go_near },
            far: Lanes { tn: far_lo, tf: self.tf, alive: go_far },
            any_near: go_near.any(),
            any_far: go_far.any(),
        }
    }
    #[inline(always)]
    fn clamp(&self, best: &F) -> Option<Self> {
        let alive = self.alive.and(self.tn.le(*best));
        alive.any().then(|| Lanes { tn: self.tn, tf: self.tf.min(*best), alive })
    }
    #[inline(always)]
    fn entry(self, node: usize) -> (u32, u32, F, F) {
        (node as u32, self.alive.bits(), self.tn, self.tf)
    }
    #[inline(always)]
    fn from_entry((node, m, tn, tf): (u32, u32, F, F)) -> (usize, Self) {
        (node as usize, Lanes { tn, tf, alive: F::M::from_bits(m) })
    }
}

/// What cutting the segments of `S` sub-packets from one origin needs.
#[derive(Clone, Copy)]
pub(crate) struct GroupRays<F, const S: usize> {
    pub(crate) org: V3<F>,
    pub(crate) inv: [V3<F>; S],
    pub(crate) pad: [F; S],
}

/// The segments of `S` sub-packets and the lanes still in them.
#[derive(Clone, Copy)]
pub(crate) struct Group<F: Real, const S: usize> {
    pub(crate) tn: [F; S],
    pub(crate) tf: [F; S],
    pub(crate) alive: [F::M; S],
}

// Loops over sub-packets, not `array::from_fn`: its closure would not inline
// into the `#[target_feature]` entry point and would lose the instruction set.
#[allow(clippy::needless_range_loop)]
impl<F: Real, const S: usize> Segments for Group<F, S> {
    type Rays = GroupRays<F, S>;
    /// The sub-packets' best hit distances.
    type Best = [F; S];
    type Entry = (u32, [u32; S], [F; S], [F; S]);
    #[inline(always)]
    fn cut(&self, r: &GroupRays<F, S>, k: usize, split: f32) -> Cut<Self> {
        let zero = F::splat(0.0);
        let (split, ok) = (F::splat(split), r.org.axis(k));
        let none = F::M::from_bits(0);
        let mut near = Group { tn: self.tn, tf: [zero; S], alive: [none; S] };
        let mut far = Group { tn: [zero; S], tf: self.tf, alive: [none; S] };
        let (mut any_near, mut any_far) = (false, false);
        for s in 0..S {
            if !self.alive[s].any() {
                continue;
            }
            let t_split = (split - ok) * r.inv[s].axis(k);
            near.tf[s] = (t_split + r.pad[s]).min(self.tf[s]);
            far.tn[s] = (t_split - r.pad[s]).max(self.tn[s]);
            near.alive[s] = self.alive[s].and(self.tn[s].le(near.tf[s]));
            far.alive[s] = self.alive[s].and(far.tn[s].le(self.tf[s]));
            any_near |= near.alive[s].any();
            any_far |= far.alive[s].any();
        }
        Cut { near, far, any_near, any_far }
    }
    #[inline(always)]
    fn clamp(&self, best: &[F; S]) -> Option<Self> {
        let mut c = *self;
        let mut any = false;
        for s in 0..S {
            c.alive[s] = self.alive[s].and(self.tn[s].le(best[s]));
            any |= c.alive[s].any();
        }
        if !any {
            return None;
        }
        for s in 0..S {
            c.tf[s] = self.tf[s].min(best[s]);
        }
        Some(c)
    }
    #[inline(always)]
    fn entry(self, node: usize) -> Self::Entry {
        let mut m = [0u32; S];
        for s in 0..S {
            m[s] = self.alive[s].bits();
        }
        (node as u32, m, self.tn, self.tf)
    }
    #[inline(always)]
    fn from_entry((node, m, tn, tf): Self::Entry) -> (usize, Self) {
        let mut alive = [F::M::from_bits(0); S];
        for s in 0..S {
            alive[s] = F::M::from_bits(m[s]);
        }
        (node as usize, Group { tn, tf, alive })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traversal_stack_is_last_in_first_out_and_refuses_to_overflow() {
        let mut s = TraversalStack::<(u32, f32)>::new();
        assert_eq!(s.pop(), None);
        for i in 0..MAX_STACK as u32 {
            s.push((i, i as f32));
        }
        let overflow = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| s.push((0, 0.0))));
        assert!(overflow.is_err(), "a push past MAX_STACK must panic, not write out of bounds");
        for i in (0..MAX_STACK as u32).rev() {
            assert_eq!(s.pop(), Some((i, i as f32)));
        }
        assert_eq!(s.pop(), None);
    }
}
