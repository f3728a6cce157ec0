//! Single-ray traversal: iterative, front to back, with a small fixed stack.
//!
//! Per interior node the ray's segment `[t_min, t_max]` is cut at the split
//! plane (`Cut`, the one step every walk shares, per ray or per lane): the
//! near child (by the sign of the direction) gets
//! `[t_min, min(t_split + pad, t_max)]`, the far child
//! `[max(t_split - pad, t_min), t_max]` (`pad` = [`SPLIT_PAD`] times the far
//! end of the ray's segment in the scene bounds, once per ray), and a child is
//! visited when its segment is not empty. After a leaf, traversal resumes with
//! the next stacked subtree that starts at or before the best hit (clamped to
//! it) and ends when none is left. The packet paths apply exactly these rules
//! per lane, so every ray visits the same leaves in the same order whatever
//! path traces it. A NaN `t_split` (a ray lying in the split plane) makes both
//! segments whole, so such a ray visits both sides.
//!
//! The clamps use [`Real::min`] and [`Real::max`] (`if a < b { a } else { b }`,
//! the packet lanes' `minps` rule), not `f32::min`: both give the whole
//! segment for a NaN `t_split`, but `f32::min` also checks its second operand
//! for NaN, a fix-up on every step's dependent chain (four more instructions
//! per clamp) that a segment end, never NaN, does not need.

use super::KdTree;
use crate::geometry::{Barycentric, TriAccel, TriangleTest};
use crate::lanes::{Mask, Real, V3};

/// Depth of the traversal stack; the build never makes deeper trees.
pub const MAX_STACK: usize = 64;

const MAILBOX_SLOTS: usize = 256;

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

/// Overlap of the two child segments at a split, relative to the far end of
/// the ray's segment in the scene bounds (finite: the ray was clipped to
/// them), computed once per ray.
pub const SPLIT_PAD: f32 = 1.0 / 1048576.0;

/// A segment cut at an interior node's split plane: the step every walk
/// (single ray, packet, large packet; nearest hit or occlusion) takes at an
/// interior node before it decides, by its own rule, which child to enter.
/// `F` is `f32` for one ray or a lane type for a packet's rays.
#[derive(Clone, Copy)]
pub(crate) struct Cut<F: Real> {
    /// The end of the near child's segment: `min(t_split + pad, t_far)`.
    pub(crate) near_hi: F,
    /// The start of the far child's segment: `max(t_split - pad, t_near)`.
    pub(crate) far_lo: F,
    /// The rays whose near segment is not empty.
    pub(crate) near: F::M,
    /// The rays whose far segment is not empty.
    pub(crate) far: F::M,
}

impl<F: Real> Cut<F> {
    /// The segments `[t_near, t_far]` of rays with origin `org` and reciprocal
    /// direction `inv` along the split axis, cut at the plane `split` with the
    /// children overlapping by `pad` on either side of it.
    #[inline(always)]
    pub(crate) fn at(split: F, org: F, inv: F, pad: F, t_near: F, t_far: F) -> Cut<F> {
        let t_split = (split - org) * inv;
        // Padded so both children overlap a little: where the ray passes
        // through a point shared by several split planes (a mesh vertex,
        // with perfect splits), rounding must not make the one cell that
        // holds the vertex's triangles look empty.
        let near_hi = (t_split + pad).min(t_far);
        let far_lo = (t_split - pad).max(t_near);
        Cut { near_hi, far_lo, near: t_near.le(near_hi), far: far_lo.le(t_far) }
    }
}

/// A per-thread mailbox (Wald 2001, section 2.3): a small hashed table of
/// (triangle, ray) pairs, so that a triangle referenced by several leaves is
/// tested once per ray. Collisions only cost a repeated test.
#[derive(Clone)]
pub struct Mailbox {
    slots: Box<[u64; MAILBOX_SLOTS]>,
    ray: u32,
}

impl Default for Mailbox {
    fn default() -> Self {
        Mailbox { slots: Box::new([u64::MAX; MAILBOX_SLOTS]), ray: 0 }
    }
}

impl Mailbox {
    /// Starts a new ray (or packet): earlier entries no longer match.
    #[inline]
    pub fn next_ray(&mut self) {
        self.ray = self.ray.wrapping_add(1);
        if self.ray == u32::MAX {
            self.slots.fill(u64::MAX);
            self.ray = 0;
        }
    }

    /// Whether `tri` was already tested for the current ray; marks it tested.
    #[inline(always)]
    pub fn check_and_mark(&mut self, tri: u32) -> bool {
        let key = ((tri as u64) << 32) | self.ray as u64;
        let slot = &mut self.slots[tri as usize & (MAILBOX_SLOTS - 1)];
        if *slot == key {
            true
        } else {
            *slot = key;
            false
        }
    }
}

/// A ray prepared for traversal.
#[derive(Clone, Copy, Debug)]
pub struct TravRay {
    /// Origin.
    pub org: V3<f32>,
    /// Direction (need not be unit length; t is measured in its units).
    pub dir: V3<f32>,
    /// 1 / dir per component (infinite for zero components).
    pub inv: V3<f32>,
}

impl TravRay {
    /// Prepares a ray.
    #[inline]
    pub fn new(org: V3<f32>, dir: V3<f32>) -> TravRay {
        TravRay { org, dir, inv: V3::new(1.0 / dir.x, 1.0 / dir.y, 1.0 / dir.z) }
    }
}

/// The nearest hit of one ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray direction.
    pub t: f32,
    /// Triangle index.
    pub prim: u32,
    /// Barycentric weight of vertex B.
    pub u: f32,
    /// Barycentric weight of vertex C.
    pub v: f32,
}

/// Clips `[t_min, t_max]` to the box `[lo, hi]`; the NaN-safe slab test (a NaN
/// slab, from a ray lying in a face plane, is ignored).
#[inline(always)]
pub(crate) fn clip_to_box<F: Real>(
    org: &V3<F>,
    inv: &V3<F>,
    lo: glam::Vec3,
    hi: glam::Vec3,
    t_min: F,
    t_max: F,
) -> (F, F) {
    let (mut t0, mut t1) = (t_min, t_max);
    for k in 0..3 {
        let a = (F::splat(lo[k]) - org.axis(k)) * inv.axis(k);
        let b = (F::splat(hi[k]) - org.axis(k)) * inv.axis(k);
        // A NaN (0 * inf: the ray lies in this face plane, so in the closed
        // slab) must not constrain. `min`/`max` alone do not ignore it: with
        // the origin on the low face, a.min(b) would give +inf.
        let ok = a.eq(a).and(b.eq(b));
        t0 = F::select(ok, a.min(b).max(t0), t0);
        t1 = F::select(ok, a.max(b).min(t1), t1);
    }
    (t0, t1)
}

impl KdTree {
    /// The nearest hit with `t` in `(t_min, t_max)`; among equal `t` the lower
    /// triangle index wins. The paper's test: [`KdTree::intersect_with`] with
    /// [`Barycentric`].
    pub fn intersect(&self, tris: &[TriAccel], ray: &TravRay, t_min: f32, t_max: f32, mb: &mut Mailbox) -> Option<Hit> {
        self.intersect_with::<Barycentric>(tris, ray, t_min, t_max, mb)
    }

    /// [`KdTree::intersect`] with the triangle test `T` on its records `tris`
    /// (indexed like the tree's items).
    pub fn intersect_with<T: TriangleTest>(
        &self,
        tris: &[T::Tri],
        ray: &TravRay,
        t_min: f32,
        t_max: f32,
        mb: &mut Mailbox,
    ) -> Option<Hit> {
        let (mut tn, mut tf) = clip_to_box(&ray.org, &ray.inv, self.bounds.min, self.bounds.max, t_min, t_max);
        if !(tn <= tf) {
            return None;
        }
        mb.next_ray();
        let tray = T::prepare::<f32>(&ray.org, &ray.dir);
        let pad = tf * SPLIT_PAD;
        let mut best = Hit { t: t_max, prim: u32::MAX, u: 0.0, v: 0.0 };
        let mut stack = TraversalStack::<(u32, f32, f32)>::new();
        let mut node = 0usize;
        let neg = [ray.dir.x.is_sign_negative(), ray.dir.y.is_sign_negative(), ray.dir.z.is_sign_negative()];
        loop {
            let n = self.nodes[node];
            if !n.is_leaf() {
                let k = n.axis();
                let Cut { near_hi, far_lo, near: go_near, far: go_far } =
                    Cut::at(n.split(), ray.org.axis(k), ray.inv.axis(k), pad, tn, tf);
                let [(near, near_empty), (far, far_empty)] = n.near_far(neg[k]);
                let go_far = go_far && !far_empty;
                if go_near {
                    if near_empty {
                        // Stepping into the empty near leaf would test
                        // nothing and then pop the far child: pop it here,
                        // with the pop's clamp to the best hit.
                        if go_far && far_lo <= best.t {
                            node = far;
                            tn = far_lo;
                            tf = Real::min(tf, best.t);
                            continue;
                        }
                    } else {
                        if go_far {
                            stack.push((far as u32, far_lo, tf));
                        }
                        node = near;
                        tf = near_hi;
                        continue;
                    }
                } else if go_far {
                    node = far;
                    tn = far_lo;
                    continue;
                }
            } else {
                for prim in self.leaf_prims(n) {
                    if mb.check_and_mark(prim) {
                        continue;
                    }
                    let h = T::intersect::<f32>(&tris[prim as usize], &tray, t_min, best.t);
                    // Equal t: the lower triangle index wins, whatever the test order.
                    let tie = h.inside && h.t == best.t && best.prim != u32::MAX && prim < best.prim;
                    if h.mask || tie {
                        best = Hit { t: h.t, prim, u: h.u, v: h.v };
                    }
                }
            }
            // Resume with the next subtree that can still hold a nearer or tied
            // hit, rather than stopping at the first leaf whose range holds the
            // hit: a ray lying in a split plane (NaN t_split) gives both
            // children the whole segment, so the stack can hold a sibling that
            // starts before the hit; and with padded segments a triangle of the
            // next leaf may round to a t just before the hit.
            loop {
                let Some((nd, a, b)) = stack.pop() else {
                    return (best.prim != u32::MAX).then_some(best);
                };
                if a <= best.t {
                    node = nd as usize;
                    tn = a;
                    tf = Real::min(b, best.t);
                    break;
                }
            }
        }
    }

    /// Whether anything blocks the ray within `(t_min, t_max)`; stops at the
    /// first blocker. The paper's test: [`KdTree::occluded_with`] with [`Barycentric`].
    pub fn occluded(&self, tris: &[TriAccel], ray: &TravRay, t_min: f32, t_max: f32, mb: &mut Mailbox) -> bool {
        self.occluded_with::<Barycentric>(tris, ray, t_min, t_max, mb)
    }

    /// [`KdTree::occluded`] with the triangle test `T` on its records `tris`.
    pub fn occluded_with<T: TriangleTest>(
        &self,
        tris: &[T::Tri],
        ray: &TravRay,
        t_min: f32,
        t_max: f32,
        mb: &mut Mailbox,
    ) -> bool {
        let (mut tn, mut tf) = clip_to_box(&ray.org, &ray.inv, self.bounds.min, self.bounds.max, t_min, t_max);
        if !(tn <= tf) {
            return false;
        }
        mb.next_ray();
        let tray = T::prepare::<f32>(&ray.org, &ray.dir);
        let pad = tf * SPLIT_PAD;
        let mut stack = TraversalStack::<(u32, f32, f32)>::new();
        let mut node = 0usize;
        let neg = [ray.dir.x.is_sign_negative(), ray.dir.y.is_sign_negative(), ray.dir.z.is_sign_negative()];
        loop {
            let n = self.nodes[node];
            if !n.is_leaf() {
                let k = n.axis();
                let Cut { near_hi, far_lo, near: go_near, far: go_far } =
                    Cut::at(n.split(), ray.org.axis(k), ray.inv.axis(k), pad, tn, tf);
                let [(near, near_empty), (far, far_empty)] = n.near_far(neg[k]);
                // An empty child is never entered: entering it would test
                // nothing, and an occlusion pop has no clamp to apply.
                let go_near = go_near && !near_empty;
                let go_far = go_far && !far_empty;
                if go_near {
                    if go_far {
                        stack.push((far as u32, far_lo, tf));
                    }
                    node = near;
                    tf = near_hi;
                    continue;
                } else if go_far {
                    node = far;
                    tn = far_lo;
                    continue;
                }
            } else {
                for prim in self.leaf_prims(n) {
                    if mb.check_and_mark(prim) {
                        continue;
                    }
                    if T::intersect::<f32>(&tris[prim as usize], &tray, t_min, t_max).mask {
                        return true;
                    }
                }
            }
            let Some((nd, a, b)) = stack.pop() else {
                return false;
            };
            node = nd as usize;
            tn = a;
            tf = b;
        }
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
