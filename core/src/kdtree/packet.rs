//! Packet traversal (Wald 2001, section 4): one walk of the tree for a
//! vector of rays whose directions share their signs.
//!
//! Per interior node the split distances of all rays and their comparisons
//! against each ray's `[t_near, t_far]` are computed in SIMD; the packet goes
//! to a child if any ray needs it, and each ray's segment is clipped per child
//! by exactly the rule of the single-ray traversal ([`super::traverse`]).
//! A ray whose segment in a child is empty is masked off there, and a ray
//! that found its nearest hit is masked off for good, so every ray is tested
//! against exactly the triangles the single-ray path tests: the hits are bit
//! for bit the same. Mailboxing is per packet, remembering which lanes tested
//! a triangle.

use super::traverse::{clip_to_box, Cut, TraversalStack, SPLIT_PAD};
use super::KdTree;
use crate::geometry::{Barycentric, TriAccel, TriangleTest};
use crate::lanes::{Mask, Real, V3};

const SLOTS: usize = 256;

/// Per-thread mailbox for packets (up to 64 lanes, so large packets share
/// it): (triangle, packet) keys with the lanes that tested the triangle.
#[derive(Clone)]
pub struct PacketMailbox {
    keys: Box<[u64; SLOTS]>,
    lanes: Box<[u64; SLOTS]>,
    packet: u32,
}

impl Default for PacketMailbox {
    fn default() -> Self {
        PacketMailbox { keys: Box::new([u64::MAX; SLOTS]), lanes: Box::new([0; SLOTS]), packet: 0 }
    }
}

impl PacketMailbox {
    #[inline(always)]
    pub(crate) fn next_packet(&mut self) {
        self.packet = self.packet.wrapping_add(1);
        if self.packet == u32::MAX {
            self.keys.fill(u64::MAX);
            self.packet = 0;
        }
    }

    /// Whether every lane of `lanes` already tested `tri`; records them as tested.
    #[inline(always)]
    pub(crate) fn check_and_mark(&mut self, tri: u32, lanes: u64) -> bool {
        let key = ((tri as u64) << 32) | self.packet as u64;
        let s = tri as usize & (SLOTS - 1);
        if self.keys[s] == key {
            let seen = self.lanes[s];
            self.lanes[s] = seen | lanes;
            lanes & !seen == 0
        } else {
            self.keys[s] = key;
            self.lanes[s] = lanes;
            false
        }
    }
}

/// Nearest hits of a packet: lanes that hit, and per lane t, barycentrics and
/// the triangle (as bits).
#[derive(Clone, Copy, Debug)]
pub struct PacketHit<F: Real> {
    /// Lanes with a hit.
    pub mask: F::M,
    /// Distance.
    pub t: F,
    /// Barycentric of vertex B.
    pub u: F,
    /// Barycentric of vertex C.
    pub v: F,
    /// Triangle index per lane, as `u32` bits (`u32::MAX` on a miss).
    pub prim: F,
}

#[inline(always)]
fn direction_signs<F: Real>(dir: &V3<F>, active: F::M) -> [bool; 3] {
    let lane = active.bits().trailing_zeros() as usize;
    [dir.x.lane_bits(lane) >> 31 != 0, dir.y.lane_bits(lane) >> 31 != 0, dir.z.lane_bits(lane) >> 31 != 0]
}

impl KdTree {
    /// Nearest hits in `(0, inf)` of the `active` lanes, which must all have
    /// the same direction signs (see [`OctantGroups`]), with the paper's test:
    /// [`KdTree::intersect_packet_with`] with [`Barycentric`].
    #[inline(always)]
    pub fn intersect_packet<F: Real>(
        &self,
        tris: &[TriAccel],
        org: &V3<F>,
        dir: &V3<F>,
        inv: &V3<F>,
        active: F::M,
        mb: &mut PacketMailbox,
    ) -> PacketHit<F> {
        self.intersect_packet_with::<F, Barycentric>(tris, org, dir, inv, active, mb)
    }

    /// [`KdTree::intersect_packet`] with the triangle test `T` on its records
    /// `tris`: every lane gets exactly the hit of
    /// [`KdTree::intersect_with`] for `T`.
    #[inline(always)]
    pub fn intersect_packet_with<F: Real, T: TriangleTest>(
        &self,
        tris: &[T::Tri],
        org: &V3<F>,
        dir: &V3<F>,
        inv: &V3<F>,
        active: F::M,
        mb: &mut PacketMailbox,
    ) -> PacketHit<F> {
        let zero = F::splat(0.0);
        let inf = F::splat(f32::INFINITY);
        let (mut tn, mut tf) = clip_to_box(org, inv, self.bounds.min, self.bounds.max, zero, inf);
        let mut alive = active.and(tn.le(tf));
        let mut out = PacketHit { mask: F::M::from_bits(0), t: inf, u: zero, v: zero, prim: F::splat_bits(u32::MAX) };
        if !alive.any() {
            return out;
        }
        mb.next_packet();
        let tray = T::prepare::<F>(org, dir);
        let neg = direction_signs(dir, alive);
        let pad = tf * F::splat(SPLIT_PAD);
        let mut stack = TraversalStack::<(u32, u32, F, F)>::new();
        let mut node = 0usize;
        loop {
            let n = self.nodes[node];
            if !n.is_leaf() {
                let k = n.axis();
                let cut = Cut::at(F::splat(n.split()), org.axis(k), inv.axis(k), pad, tn, tf);
                let (near_hi, far_lo) = (cut.near_hi, cut.far_lo);
                let go_near = alive.and(cut.near);
                let go_far = alive.and(cut.far);
                let [(near, near_empty), (far, far_empty)] = n.near_far(neg[k]);
                let go_far = if far_empty { F::M::from_bits(0) } else { go_far };
                if go_near.any() {
                    if near_empty {
                        // Stepping into the empty near leaf would test
                        // nothing and then pop the far child: pop it here,
                        // with the pop's clamp to each lane's best hit.
                        if go_far.any() {
                            let a = go_far.and(far_lo.le(out.t));
                            if a.any() {
                                node = far;
                                tn = far_lo;
                                tf = tf.min(out.t);
                                alive = a;
                                continue;
                            }
                        }
                    } else {
                        if go_far.any() {
                            stack.push((far as u32, go_far.bits(), far_lo, tf));
                        }
                        node = near;
                        tf = near_hi;
                        alive = go_near;
                        continue;
                    }
                } else if go_far.any() {
                    node = far;
                    tn = far_lo;
                    alive = go_far;
                    continue;
                }
            } else {
                let bits = alive.bits();
                for prim in self.leaf_prims(n) {
                    if mb.check_and_mark(prim, bits as u64) {
                        continue;
                    }
                    let h = T::intersect::<F>(&tris[prim as usize], &tray, zero, out.t);
                    let upd = h.mask.and(alive);
                    if upd.any() {
                        out.t = F::select(upd, h.t, out.t);
                        out.u = F::select(upd, h.u, out.u);
                        out.v = F::select(upd, h.v, out.v);
                        out.prim = F::select(upd, F::splat_bits(prim), out.prim);
                        out.mask = out.mask.or(upd);
                    }
                    // Equal t: the lower triangle index wins (rare: scalar fix-up).
                    let tie = h.inside.and(alive).and(out.mask).and(h.t.eq(out.t)).and_not(upd);
                    if tie.any() {
                        let tb = tie.bits();
                        let mut fb = 0u32;
                        for i in 0..F::LANES {
                            if tb >> i & 1 != 0 && prim < out.prim.lane_bits(i) {
                                fb |= 1 << i;
                            }
                        }
                        if fb != 0 {
                            let m = F::M::from_bits(fb);
                            out.u = F::select(m, h.u, out.u);
                            out.v = F::select(m, h.v, out.v);
                            out.prim = F::select(m, F::splat_bits(prim), out.prim);
                        }
                    }
                }
            }
            // Pop the next subtree that starts at or before a lane's best hit
            // (clamped to it), as the single-ray traversal does per ray.
            loop {
                let Some((nd, m, a, b)) = stack.pop() else {
                    return out;
                };
                alive = F::M::from_bits(m).and(a.le(out.t));
                if alive.any() {
                    node = nd as usize;
                    tn = a;
                    tf = b.min(out.t);
                    break;
                }
            }
        }
    }

    /// Lanes of `active` (same direction signs) blocked within `(0, t_max)`,
    /// with the paper's test: [`KdTree::occluded_packet_with`] with [`Barycentric`].
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn occluded_packet<F: Real>(
        &self,
        tris: &[TriAccel],
        org: &V3<F>,
        dir: &V3<F>,
        inv: &V3<F>,
        t_max: F,
        active: F::M,
        mb: &mut PacketMailbox,
    ) -> F::M {
        self.occluded_packet_with::<F, Barycentric>(tris, org, dir, inv, t_max, active, mb)
    }

    /// [`KdTree::occluded_packet`] with the triangle test `T` on its records `tris`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn occluded_packet_with<F: Real, T: TriangleTest>(
        &self,
        tris: &[T::Tri],
        org: &V3<F>,
        dir: &V3<F>,
        inv: &V3<F>,
        t_max: F,
        active: F::M,
        mb: &mut PacketMailbox,
    ) -> F::M {
        let zero = F::splat(0.0);
        let (mut tn, mut tf) = clip_to_box(org, inv, self.bounds.min, self.bounds.max, zero, t_max);
        let mut alive = active.and(tn.le(tf));
        let mut blocked = F::M::from_bits(0);
        if !alive.any() {
            return blocked;
        }
        mb.next_packet();
        let tray = T::prepare::<F>(org, dir);
        let neg = direction_signs(dir, alive);
        let pad = tf * F::splat(SPLIT_PAD);
        let mut stack = TraversalStack::<(u32, u32, F, F)>::new();
        let mut node = 0usize;
        loop {
            let n = self.nodes[node];
            if !n.is_leaf() {
                let k = n.axis();
                let cut = Cut::at(F::splat(n.split()), org.axis(k), inv.axis(k), pad, tn, tf);
                let (near_hi, far_lo) = (cut.near_hi, cut.far_lo);
                let go_near = alive.and(cut.near);
                let go_far = alive.and(cut.far);
                let [(near, near_empty), (far, far_empty)] = n.near_far(neg[k]);
                // An empty child is never entered: entering it would test
                // nothing, and an occlusion pop has no clamp to apply.
                let go_near = if near_empty { F::M::from_bits(0) } else { go_near };
                let go_far = if far_empty { F::M::from_bits(0) } else { go_far };
                if go_near.any() {
                    if go_far.any() {
                        stack.push((far as u32, go_far.bits(), far_lo, tf));
                    }
                    node = near;
                    tf = near_hi;
                    alive = go_near;
                    continue;
                } else if go_far.any() {
                    node = far;
                    tn = far_lo;
                    alive = go_far;
                    continue;
                }
            } else {
                for prim in self.leaf_prims(n) {
                    if mb.check_and_mark(prim, alive.bits() as u64) {
                        continue;
                    }
                    let h = T::intersect::<F>(&tris[prim as usize], &tray, zero, t_max);
                    let b = h.mask.and(alive);
                    if b.any() {
                        blocked = blocked.or(b);
                        alive = alive.and_not(b);
                        if !alive.any() {
                            break;
                        }
                    }
                }
                if !active.and_not(blocked).any() {
                    return blocked;
                }
            }
            loop {
                let Some((nd, m, a, b)) = stack.pop() else {
                    return blocked;
                };
                alive = F::M::from_bits(m).and_not(blocked);
                if alive.any() {
                    node = nd as usize;
                    tn = a;
                    tf = b;
                    break;
                }
            }
        }
    }
}

/// The groups of lanes of a mask whose directions share all three signs
/// (the paper's rule for packets). An explicit iterator rather than a
/// callback: a closure would not be inlined into the `#[target_feature]`
/// entry point and would lose its instruction set.
pub struct OctantGroups<F: Real> {
    signs: [F::M; 3],
    all: F::M,
    remaining: F::M,
}

impl<F: Real> OctantGroups<F> {
    /// The groups of `active` by the signs of `dir`.
    #[inline(always)]
    pub fn new(dir: &V3<F>, active: F::M) -> Self {
        OctantGroups {
            signs: [dir.x.sign_bit(), dir.y.sign_bit(), dir.z.sign_bit()],
            all: F::M::from_bits(u32::MAX >> (32 - F::LANES)),
            remaining: active,
        }
    }

    /// The next group, or `None` when every lane has had its group.
    #[inline(always)]
    pub fn next_group(&mut self) -> Option<F::M> {
        if !self.remaining.any() {
            return None;
        }
        let lane = self.remaining.bits().trailing_zeros();
        let mut g = self.remaining;
        for s in self.signs {
            g = g.and(if s.bits() >> lane & 1 != 0 { s } else { self.all.and_not(s) });
        }
        self.remaining = self.remaining.and_not(g);
        Some(g)
    }
}
