//! Single-ray traversal: iterative, front to back, with a small fixed stack.
//!
//! Per interior node the ray's segment `[t_min, t_max]` is cut at the split
//! plane: the near child (by the sign of the direction) gets
//! `[t_min, min(t_split + pad, t_max)]`, the far child
//! `[max(t_split - pad, t_min), t_max]` (`pad` = [`SPLIT_PAD`] times the far
//! end of the ray's segment in the scene bounds, once per ray), and a child is
//! visited when its segment is not empty. After a leaf, traversal resumes with
//! the next stacked subtree that starts at or before the best hit (clamped to
//! it) and ends when none is left. The packet paths apply exactly these rules
//! per lane, through the same interior step (`step.rs`), so every ray visits
//! the same leaves in the same order whatever path traces it. A NaN `t_split` (a ray lying in the split plane) makes both
//! segments whole, so such a ray visits both sides.
//!
//! The clamps use [`Real::min`] and [`Real::max`] (`if a < b { a } else { b }`,
//! the packet lanes' `minps` rule), not `f32::min`: both give the whole
//! segment for a NaN `t_split`, but `f32::min` also checks its second operand
//! for NaN, a fix-up on every step's dependent chain (four more instructions
//! per clamp) that a segment end, never NaN, does not need.

use super::step::{nearest_step, occluded_step, resume_nearest, Segments, Span, SplitRays, TraversalStack};
use super::KdTree;
use crate::geometry::{Barycentric, TriAccel, TriangleTest};
use crate::lanes::{Mask, Real, V3};

const MAILBOX_SLOTS: usize = 256;

/// Overlap of the two child segments at a split, relative to the far end of
/// the ray's segment in the scene bounds (finite: the ray was clipped to
/// them), computed once per ray.
pub const SPLIT_PAD: f32 = 1.0 / 1048576.0;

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
        let (tn, tf) = clip_to_box(&ray.org, &ray.inv, self.bounds.min, self.bounds.max, t_min, t_max);
        if !(tn <= tf) {
            return None;
        }
        mb.next_ray();
        let tray = T::prepare::<f32>(&ray.org, &ray.dir);
        let rays = SplitRays { org: ray.org, inv: ray.inv, pad: tf * SPLIT_PAD };
        let mut seg = Span { tn, tf };
        let mut best = Hit { t: t_max, prim: u32::MAX, u: 0.0, v: 0.0 };
        let mut stack = TraversalStack::<<Span as Segments>::Entry>::new();
        let mut node = 0usize;
        let neg = [ray.dir.x.is_sign_negative(), ray.dir.y.is_sign_negative(), ray.dir.z.is_sign_negative()];
        loop {
            let n = self.nodes[node];
            if !n.is_leaf() {
                if let Some(next) = nearest_step(n, &neg, &rays, &mut seg, &best.t, &mut stack) {
                    node = next;
                    continue;
                }
            } else {
                let (o, c) = (n.items_offset(), n.items_count());
                for &prim in &self.items[o..o + c] {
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
            let Some((next, s)) = resume_nearest(&mut stack, &best.t) else {
                return (best.prim != u32::MAX).then_some(best);
            };
            (node, seg) = (next, s);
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
        let (tn, tf) = clip_to_box(&ray.org, &ray.inv, self.bounds.min, self.bounds.max, t_min, t_max);
        if !(tn <= tf) {
            return false;
        }
        mb.next_ray();
        let tray = T::prepare::<f32>(&ray.org, &ray.dir);
        let rays = SplitRays { org: ray.org, inv: ray.inv, pad: tf * SPLIT_PAD };
        let mut seg = Span { tn, tf };
        let mut stack = TraversalStack::<<Span as Segments>::Entry>::new();
        let mut node = 0usize;
        let neg = [ray.dir.x.is_sign_negative(), ray.dir.y.is_sign_negative(), ray.dir.z.is_sign_negative()];
        loop {
            let n = self.nodes[node];
            if !n.is_leaf() {
                if let Some(next) = occluded_step(n, &neg, &rays, &mut seg, &mut stack) {
                    node = next;
                    continue;
                }
            } else {
                let (o, c) = (n.items_offset(), n.items_count());
                for &prim in &self.items[o..o + c] {
                    if mb.check_and_mark(prim) {
                        continue;
                    }
                    if T::intersect::<f32>(&tris[prim as usize], &tray, t_min, t_max).mask {
                        return true;
                    }
                }
            }
            let Some(e) = stack.pop() else {
                return false;
            };
            (node, seg) = Span::from_entry(e);
        }
    }
}
