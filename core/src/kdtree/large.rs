//! Large packets: `S` sub-packets of `F` lanes (e.g. 8x8 pixels as four 4x4
//! packets) walk the tree together, so one node fetch and one branch serve
//! them all; and for rays from one origin (primary rays) a whole-packet test
//! skips triangles that no ray of the packet can hit.
//!
//! Each lane keeps exactly the segments of the single-ray traversal (see
//! [`super::packet`]), so the hits stay bit-identical.
//!
//! The whole-packet test: for rays `e + t d`, the projected barycentric
//! `lambda` of the paper's test times the plane denominator `D.d` is linear
//! in `d`, and for hits in front of the origin `D.d` has the sign of the
//! plane offset `N`; so if that linear function is negative (with a margin
//! for rounding) at the four corner directions of the packet, it is negative
//! for every ray in between (they are positive combinations of the corners)
//! and none of them hits. The same holds for `mu` and `1 - lambda - mu`.
//! The test reads the paper's records whatever triangle test traces the
//! packet: it bounds the exact triangle, and its margin (1e-4 of the
//! coefficients) is far wider than the rounding of either test, so it culls
//! only triangles that no ray of the packet hits by the watertight test either.

use super::traverse::{clip_to_box, Cut, TraversalStack, SPLIT_PAD};
use super::KdTree;
use crate::geometry::{TriAccel, TriangleTest, MOD3};
use crate::lanes::{Mask, Real, V3};
use glam::Vec3;

/// The corner directions of a common-origin packet, for the whole-packet test.
#[derive(Clone, Copy, Debug)]
pub struct Frustum {
    /// The common origin.
    pub origin: Vec3,
    /// Four directions whose positive combinations hold every ray of the packet.
    pub corners: [Vec3; 4],
}

impl Frustum {
    /// Whether no ray of the packet can hit `tri` in front of the origin.
    #[inline(always)]
    fn misses(&self, tri: &TriAccel) -> bool {
        let k = tri.k as usize;
        let (u, v) = (MOD3[k + 1], MOD3[k + 2]);
        let e = self.origin;
        let (ek, eu, ev) = (e[k], e[u], e[v]);
        let n = tri.n_d - ek - tri.n_u * eu - tri.n_v * ev;
        let lam_e = tri.b_nu * eu + tri.b_nv * ev + tri.b_d;
        let mu_e = tri.c_nu * eu + tri.c_nv * ev + tri.c_d;
        // Linear functions of d = (d_k, d_u, d_v) whose signs (times sign(N)) are those of lambda, mu, 1 - lambda - mu.
        let l = [lam_e, lam_e * tri.n_u + n * tri.b_nu, lam_e * tri.n_v + n * tri.b_nv];
        let m = [mu_e, mu_e * tri.n_u + n * tri.c_nu, mu_e * tri.n_v + n * tri.c_nv];
        let den = [1.0, tri.n_u, tri.n_v];
        let w = [den[0] - l[0] - m[0], den[1] - l[1] - m[1], den[2] - l[2] - m[2]];
        let s = if n < 0.0 { -1.0 } else { 1.0 };
        let outside = |c: [f32; 3]| {
            let margin = 1e-4 * (c[0].abs() + c[1].abs() + c[2].abs());
            self.corners.iter().all(|d| s * (c[0] * d[k] + c[1] * d[u] + c[2] * d[v]) < -margin)
        };
        outside(l) || outside(m) || outside(w)
    }
}

impl KdTree {
    /// Nearest hits of `S` sub-packets sharing one origin and all direction
    /// signs, with the triangle test `T` on its records `tris`; `frustum`
    /// bounds every ray (see the module doc) and culls with the paper's
    /// records `accel` (indexed like `tris`) whatever the test.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn intersect_large<F: Real, const S: usize, T: TriangleTest>(
        &self,
        accel: &[TriAccel],
        tris: &[T::Tri],
        org: &V3<F>,
        dir: &[V3<F>; S],
        active: [F::M; S],
        frustum: &Frustum,
        mb: &mut super::PacketMailbox,
    ) -> [super::PacketHit<F>; S] {
        let zero = F::splat(0.0);
        let inf = F::splat(f32::INFINITY);
        // Loops, not `array::from_fn`: its closure would not inline into the
        // `#[target_feature]` entry point and would lose the instruction set.
        let mut inv = [V3::new(zero, zero, zero); S];
        for s in 0..S {
            inv[s] = V3::new(F::splat(1.0) / dir[s].x, F::splat(1.0) / dir[s].y, F::splat(1.0) / dir[s].z);
        }
        let mut out: [super::PacketHit<F>; S] =
            [super::PacketHit { mask: F::M::from_bits(0), t: inf, u: zero, v: zero, prim: F::splat_bits(u32::MAX) }; S];
        let mut tn = [zero; S];
        let mut tf = [zero; S];
        let mut alive = active;
        let mut any = false;
        for s in 0..S {
            let (a, b) = clip_to_box(org, &inv[s], self.bounds.min, self.bounds.max, zero, inf);
            tn[s] = a;
            tf[s] = b;
            alive[s] = active[s].and(a.le(b));
            any |= alive[s].any();
        }
        if !any {
            return out;
        }
        mb.next_packet();
        let lane0 = (0..S).find(|&s| alive[s].any()).unwrap_or(0);
        let l0 = alive[lane0].bits().trailing_zeros() as usize;
        let neg = [
            dir[lane0].x.lane_bits(l0) >> 31 != 0,
            dir[lane0].y.lane_bits(l0) >> 31 != 0,
            dir[lane0].z.lane_bits(l0) >> 31 != 0,
        ];
        let mut pad = [zero; S];
        for s in 0..S {
            pad[s] = tf[s] * F::splat(SPLIT_PAD);
        }
        // Per sub-packet, as the 4x4 traversal prepares each packet.
        let mut rays = [T::prepare::<F>(org, &dir[0]); S];
        for s in 1..S {
            rays[s] = T::prepare::<F>(org, &dir[s]);
        }
        type Entry<F, const S: usize> = (u32, [u32; S], [F; S], [F; S]);
        let mut stack = TraversalStack::<Entry<F, S>>::new();
        let mut node = 0usize;
        loop {
            let n = self.nodes[node];
            if !n.is_leaf() {
                let k = n.axis();
                let split = F::splat(n.split());
                let ok = org.axis(k);
                let mut go_near = [F::M::from_bits(0); S];
                let mut go_far = [F::M::from_bits(0); S];
                let mut near_hi = [zero; S];
                let mut far_lo = [zero; S];
                let (mut any_near, mut any_far) = (false, false);
                for s in 0..S {
                    if !alive[s].any() {
                        continue;
                    }
                    let cut = Cut::at(split, ok, inv[s].axis(k), pad[s], tn[s], tf[s]);
                    near_hi[s] = cut.near_hi;
                    far_lo[s] = cut.far_lo;
                    go_near[s] = alive[s].and(cut.near);
                    go_far[s] = alive[s].and(cut.far);
                    any_near |= go_near[s].any();
                    any_far |= go_far[s].any();
                }
                let [(near, near_empty), (far, far_empty)] = n.near_far(neg[k]);
                let any_far = any_far && !far_empty;
                if any_near && near_empty {
                    // Stepping into the empty near leaf would test nothing
                    // and then pop the far child: pop it here, with the
                    // pop's clamp to each lane's best hit.
                    if any_far {
                        let mut any = false;
                        for s in 0..S {
                            go_far[s] = go_far[s].and(far_lo[s].le(out[s].t));
                            any |= go_far[s].any();
                        }
                        if any {
                            node = far;
                            tn = far_lo;
                            for s in 0..S {
                                tf[s] = tf[s].min(out[s].t);
                            }
                            alive = go_far;
                            continue;
                        }
                    }
                } else if any_near {
                    if any_far {
                        let mut m = [0u32; S];
                        for s in 0..S {
                            m[s] = go_far[s].bits();
                        }
                        stack.push((far as u32, m, far_lo, tf));
                    }
                    node = near;
                    tf = near_hi;
                    alive = go_near;
                    continue;
                } else if any_far {
                    node = far;
                    tn = far_lo;
                    alive = go_far;
                    continue;
                }
            } else {
                let mut bits = 0u64;
                for (s, a) in alive.iter().enumerate() {
                    bits |= (a.bits() as u64) << (s * F::LANES);
                }
                for prim in self.leaf_prims(n) {
                    if mb.check_and_mark(prim, bits) {
                        continue;
                    }
                    if frustum.misses(&accel[prim as usize]) {
                        continue;
                    }
                    let tri = &tris[prim as usize];
                    for s in 0..S {
                        if !alive[s].any() {
                            continue;
                        }
                        let h = T::intersect::<F>(tri, &rays[s], zero, out[s].t);
                        let upd = h.mask.and(alive[s]);
                        let o = &mut out[s];
                        if upd.any() {
                            o.t = F::select(upd, h.t, o.t);
                            o.u = F::select(upd, h.u, o.u);
                            o.v = F::select(upd, h.v, o.v);
                            o.prim = F::select(upd, F::splat_bits(prim), o.prim);
                            o.mask = o.mask.or(upd);
                        }
                        let tie = h.inside.and(alive[s]).and(o.mask).and(h.t.eq(o.t)).and_not(upd);
                        if tie.any() {
                            let tb = tie.bits();
                            let mut fb = 0u32;
                            for i in 0..F::LANES {
                                if tb >> i & 1 != 0 && prim < o.prim.lane_bits(i) {
                                    fb |= 1 << i;
                                }
                            }
                            if fb != 0 {
                                let m = F::M::from_bits(fb);
                                o.u = F::select(m, h.u, o.u);
                                o.v = F::select(m, h.v, o.v);
                                o.prim = F::select(m, F::splat_bits(prim), o.prim);
                            }
                        }
                    }
                }
            }
            loop {
                let Some((nd, m, a, b)) = stack.pop() else {
                    return out;
                };
                let mut any = false;
                for s in 0..S {
                    alive[s] = F::M::from_bits(m[s]).and(a[s].le(out[s].t));
                    any |= alive[s].any();
                }
                if any {
                    node = nd as usize;
                    tn = a;
                    for s in 0..S {
                        tf[s] = b[s].min(out[s].t);
                    }
                    break;
                }
            }
        }
    }
}
