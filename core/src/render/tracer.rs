//! The tracers shading runs on: the single-ray path and the packet path as
//! [`RayTracer`]s, the per-thread scratch they share, and their ray counts.

use crate::geometry::TriangleTest;
use crate::kdtree::traverse::TravRay;
use crate::kdtree::{Mailbox, OctantGroups, PacketMailbox};
use crate::lanes::{Mask, Real, MAX_LANES, V3};
use crate::scene::PreparedScene;
use crate::shading::shade::{HitLanes, RayTracer};
use std::marker::PhantomData;

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounters {
    /// Rays from the camera.
    pub primary: u64,
    /// Occlusion rays toward lights.
    pub shadow: u64,
    /// Mirror-reflection rays.
    pub secondary: u64,
}

impl RayCounters {
    /// All rays.
    pub fn total(&self) -> u64 {
        self.primary + self.shadow + self.secondary
    }
    /// Adds another count.
    pub fn add(&mut self, o: &RayCounters) {
        self.primary += o.primary;
        self.shadow += o.shadow;
        self.secondary += o.secondary;
    }
}

/// Per-thread scratch reused across tiles: nothing is allocated per tile.
#[derive(Clone, Default)]
pub struct TileScratch {
    pub(super) mailbox: Mailbox,
    pub(super) packet_mailbox: PacketMailbox,
    /// Rays traced with this scratch so far.
    pub counters: RayCounters,
}

impl TileScratch {
    /// Fresh scratch.
    pub fn new() -> TileScratch {
        TileScratch::default()
    }
}

/// The single-ray path as a one-lane [`RayTracer`], with triangle test `T`.
pub(super) struct SingleTracer<'a, T: TriangleTest> {
    pub(super) scene: &'a PreparedScene,
    pub(super) tris: &'a [T::Tri],
    pub(super) mailbox: &'a mut Mailbox,
    pub(super) counters: &'a mut RayCounters,
    pub(super) depth0: bool,
}

impl<'a, T: TriangleTest> SingleTracer<'a, T> {
    #[inline(always)]
    pub(super) fn new(scene: &'a PreparedScene, mailbox: &'a mut Mailbox, counters: &'a mut RayCounters) -> Self {
        SingleTracer { scene, tris: T::records(&scene.triangles()), mailbox, counters, depth0: true }
    }
}

impl<T: TriangleTest> RayTracer<f32> for SingleTracer<'_, T> {
    #[inline]
    fn intersect(&mut self, org: &V3<f32>, dir: &V3<f32>, active: bool) -> HitLanes<f32> {
        let mut out = HitLanes { mask: false, t: f32::INFINITY, u: 0.0, v: 0.0, prim: [0; MAX_LANES] };
        if !active {
            return out;
        }
        if self.depth0 {
            self.counters.primary += 1;
            self.depth0 = false;
        } else {
            self.counters.secondary += 1;
        }
        let ray = TravRay::new(*org, *dir);
        if let Some(h) = self.scene.tree.intersect_with::<T>(self.tris, &ray, 0.0, f32::INFINITY, self.mailbox) {
            out = HitLanes { mask: true, t: h.t, u: h.u, v: h.v, prim: [0; MAX_LANES] };
            out.prim[0] = h.prim;
        }
        out
    }

    #[inline]
    fn occluded(&mut self, org: &V3<f32>, dir: &V3<f32>, t_max: f32, active: bool) -> bool {
        if !active {
            return false;
        }
        self.counters.shadow += 1;
        let ray = TravRay::new(*org, *dir);
        self.scene.tree.occluded_with::<T>(self.tris, &ray, 0.0, t_max, self.mailbox)
    }
}

/// Lanes below this count are traced as single rays rather than as a packet.
pub(super) const MIN_PACKET_LANES: u32 = 2;

/// A packet path as a [`RayTracer`] with triangle test `T`: lanes are
/// grouped by direction signs, groups traced as packets, tiny groups as
/// single rays (by the same test). Public for tools that trace rays of their
/// own; call it only inside a `#[target_feature]` function of `F`'s
/// instruction set, as the renderer does.
pub struct PacketTracer<'a, T: TriangleTest> {
    pub(super) scene: &'a PreparedScene,
    pub(super) tris: &'a [T::Tri],
    pub(super) mailbox: &'a mut Mailbox,
    pub(super) packet_mailbox: &'a mut PacketMailbox,
    pub(super) counters: &'a mut RayCounters,
    pub(super) depth0: bool,
    pub(super) test: PhantomData<T>,
}

impl<'a, T: TriangleTest> PacketTracer<'a, T> {
    /// A tracer whose rays all count as secondary (for batches).
    #[inline(always)]
    pub fn new(
        scene: &'a PreparedScene,
        mailbox: &'a mut Mailbox,
        packet_mailbox: &'a mut PacketMailbox,
        counters: &'a mut RayCounters,
    ) -> Self {
        PacketTracer {
            scene,
            tris: T::records(&scene.triangles()),
            mailbox,
            packet_mailbox,
            counters,
            depth0: false,
            test: PhantomData,
        }
    }

    /// A tracer whose first traced vector counts as primary rays.
    #[inline(always)]
    pub(super) fn primary(
        scene: &'a PreparedScene,
        mailbox: &'a mut Mailbox,
        packet_mailbox: &'a mut PacketMailbox,
        counters: &'a mut RayCounters,
    ) -> Self {
        PacketTracer { depth0: true, ..Self::new(scene, mailbox, packet_mailbox, counters) }
    }
}

impl<F: Real, T: TriangleTest> RayTracer<F> for PacketTracer<'_, T> {
    #[inline(always)]
    fn intersect(&mut self, org: &V3<F>, dir: &V3<F>, active: F::M) -> HitLanes<F> {
        let zero = F::splat(0.0);
        let mut out =
            HitLanes { mask: F::M::from_bits(0), t: F::splat(f32::INFINITY), u: zero, v: zero, prim: [0; MAX_LANES] };
        let n = active.bits().count_ones() as u64;
        if self.depth0 {
            self.counters.primary += n;
            self.depth0 = false;
        } else {
            self.counters.secondary += n;
        }
        if n == 0 {
            return out;
        }
        let inv = V3::new(F::splat(1.0) / dir.x, F::splat(1.0) / dir.y, F::splat(1.0) / dir.z);
        let (scene, tris, mb, pmb) = (self.scene, self.tris, &mut *self.mailbox, &mut *self.packet_mailbox);
        let mut prim_bits = F::splat_bits(0);
        let mut groups = OctantGroups::new(dir, active);
        while let Some(group) = groups.next_group() {
            if group.bits().count_ones() < MIN_PACKET_LANES {
                for i in 0..F::LANES {
                    if group.bits() >> i & 1 == 0 {
                        continue;
                    }
                    let ray = TravRay::new(V3::splat(org.lane(i)), V3::splat(dir.lane(i)));
                    if let Some(h) = scene.tree.intersect_with::<T>(tris, &ray, 0.0, f32::INFINITY, mb) {
                        let m = F::M::from_bits(1 << i);
                        out.mask = out.mask.or(m);
                        out.t = F::select(m, F::splat(h.t), out.t);
                        out.u = F::select(m, F::splat(h.u), out.u);
                        out.v = F::select(m, F::splat(h.v), out.v);
                        prim_bits = F::select(m, F::splat_bits(h.prim), prim_bits);
                    }
                }
            } else {
                let h = scene.tree.intersect_packet_with::<F, T>(tris, org, dir, &inv, group, pmb);
                let m = h.mask;
                out.mask = out.mask.or(m);
                out.t = F::select(m, h.t, out.t);
                out.u = F::select(m, h.u, out.u);
                out.v = F::select(m, h.v, out.v);
                prim_bits = F::select(m, h.prim, prim_bits);
            }
        }
        let mb = out.mask.bits();
        for (i, p) in out.prim.iter_mut().enumerate().take(F::LANES) {
            *p = if mb >> i & 1 != 0 { prim_bits.lane_bits(i) } else { 0 };
        }
        out
    }

    #[inline(always)]
    fn occluded(&mut self, org: &V3<F>, dir: &V3<F>, t_max: F, active: F::M) -> F::M {
        self.counters.shadow += active.bits().count_ones() as u64;
        let inv = V3::new(F::splat(1.0) / dir.x, F::splat(1.0) / dir.y, F::splat(1.0) / dir.z);
        let (scene, tris, mb, pmb) = (self.scene, self.tris, &mut *self.mailbox, &mut *self.packet_mailbox);
        let mut blocked = F::M::from_bits(0);
        let mut groups = OctantGroups::new(dir, active);
        while let Some(group) = groups.next_group() {
            if group.bits().count_ones() < MIN_PACKET_LANES {
                for i in 0..F::LANES {
                    if group.bits() >> i & 1 == 0 {
                        continue;
                    }
                    let ray = TravRay::new(V3::splat(org.lane(i)), V3::splat(dir.lane(i)));
                    if scene.tree.occluded_with::<T>(tris, &ray, 0.0, t_max.lane(i), mb) {
                        blocked = blocked.or(F::M::from_bits(1 << i));
                    }
                }
            } else {
                blocked = blocked.or(scene.tree.occluded_packet_with::<F, T>(tris, org, dir, &inv, t_max, group, pmb));
            }
        }
        blocked
    }
}
