//! Tracing arbitrary batches of rays: what the benches time (shadow and
//! incoherent rays made before timing) and what other tools can call.
//!
//! Consecutive groups of `LANES` rays are traced together as a packet (split
//! by direction signs, tiny groups as single rays), so a batch in a coherent
//! order (e.g. 4x4 pixel blocks) gets packet speed and a random batch falls
//! back to single rays. Results do not depend on the mode. The large-packet
//! mode traces batches as packets of its sub-packets' width (4x4 with
//! AVX-512, 4x2 with AVX2): its frustum test needs one origin.

use glam::Vec3;
use rtrt_core::geometry::Watertight;
use rtrt_core::geometry::{Barycentric, TriangleTest, TriangleTestKind};
use rtrt_core::kdtree::traverse::TravRay;
use rtrt_core::kdtree::Mailbox;
use rtrt_core::lanes::{dispatch, LaneKernel, Mask, Real, V3};
use rtrt_core::render::{PacketTracer, PrimaryHit, RayCounters, TraceMode};
use rtrt_core::scene::PreparedScene;
use rtrt_core::shading::shade::RayTracer;
use std::marker::PhantomData;

/// Rays to trace: origins, unit directions and the far end of each segment.
#[derive(Clone, Debug, Default)]
pub struct RayBatch {
    /// Origins.
    pub org: Vec<Vec3>,
    /// Directions (unit length for distances in scene units).
    pub dir: Vec<Vec3>,
    /// Segment ends: hits and blockers count only at `t` in `(0, t_max)`.
    pub t_max: Vec<f32>,
}

impl RayBatch {
    /// Number of rays.
    pub fn len(&self) -> usize {
        self.org.len()
    }
    /// Whether there are no rays.
    pub fn is_empty(&self) -> bool {
        self.org.is_empty()
    }
    /// Adds a ray.
    pub fn push(&mut self, org: Vec3, dir: Vec3, t_max: f32) {
        self.org.push(org);
        self.dir.push(dir);
        self.t_max.push(t_max);
    }
}

/// Per-thread state for batch tracing.
#[derive(Clone, Default)]
pub struct BatchScratch {
    mailbox: Mailbox,
    packet_mailbox: rtrt_core::kdtree::PacketMailbox,
    /// Rays traced.
    pub counters: RayCounters,
}

#[inline(always)]
fn load<F: Real>(b: &RayBatch, start: usize) -> (V3<F>, V3<F>, F, F::M) {
    let n = (b.len() - start).min(F::LANES);
    let at = |i: usize| start + i.min(n - 1);
    let org = V3::new(F::from_fn(|i| b.org[at(i)].x), F::from_fn(|i| b.org[at(i)].y), F::from_fn(|i| b.org[at(i)].z));
    let dir = V3::new(F::from_fn(|i| b.dir[at(i)].x), F::from_fn(|i| b.dir[at(i)].y), F::from_fn(|i| b.dir[at(i)].z));
    let t_max = F::from_fn(|i| b.t_max[at(i)]);
    (org, dir, t_max, F::M::from_bits(u32::MAX >> (32 - n)))
}

#[inline(always)]
fn occluded_generic<F: Real, T: TriangleTest>(
    scene: &PreparedScene,
    b: &RayBatch,
    s: &mut BatchScratch,
    out: &mut [bool],
) {
    let mut tracer = PacketTracer::<T>::new(scene, &mut s.mailbox, &mut s.packet_mailbox, &mut s.counters);
    let mut start = 0;
    while start < b.len() {
        let (org, dir, t_max, active) = load::<F>(b, start);
        let blocked = tracer.occluded(&org, &dir, t_max, active).bits();
        for (i, o) in out[start..(start + F::LANES).min(b.len())].iter_mut().enumerate() {
            *o = blocked >> i & 1 != 0;
        }
        start += F::LANES;
    }
}

#[inline(always)]
fn nearest_generic<F: Real, T: TriangleTest>(
    scene: &PreparedScene,
    b: &RayBatch,
    s: &mut BatchScratch,
    out: &mut [PrimaryHit],
) {
    let mut tracer = PacketTracer::<T>::new(scene, &mut s.mailbox, &mut s.packet_mailbox, &mut s.counters);
    let mut start = 0;
    while start < b.len() {
        let (org, dir, _t_max, active) = load::<F>(b, start);
        let h = tracer.intersect(&org, &dir, active);
        let m = h.mask.bits();
        for (i, o) in out[start..(start + F::LANES).min(b.len())].iter_mut().enumerate() {
            *o = if m >> i & 1 != 0 {
                PrimaryHit { prim: h.prim[i], t: h.t.lane(i) }
            } else {
                PrimaryHit { prim: u32::MAX, t: f32::INFINITY }
            };
        }
        start += F::LANES;
    }
}

/// A batch to trace for blockers, as [`dispatch`] runs it.
struct Occlusion<'a, T> {
    scene: &'a PreparedScene,
    b: &'a RayBatch,
    s: &'a mut BatchScratch,
    out: &'a mut [bool],
    test: PhantomData<T>,
}

impl<T: TriangleTest> LaneKernel for Occlusion<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run<F: Real, const S: usize>(self) {
        let (scene, b, s, out) = (self.scene, self.b, self.s, self.out);
        if const { F::LANES > 1 } {
            return occluded_generic::<F, T>(scene, b, s, out);
        }
        let tris = T::records(&scene.triangles());
        for (i, o) in out.iter_mut().enumerate() {
            let ray = TravRay::new(V3::splat(b.org[i]), V3::splat(b.dir[i]));
            s.counters.shadow += 1;
            *o = scene.tree.occluded_with::<T>(tris, &ray, 0.0, b.t_max[i], &mut s.mailbox);
        }
    }
}

/// A batch to trace for nearest hits, as [`dispatch`] runs it.
struct Nearest<'a, T> {
    scene: &'a PreparedScene,
    b: &'a RayBatch,
    s: &'a mut BatchScratch,
    out: &'a mut [PrimaryHit],
    test: PhantomData<T>,
}

impl<T: TriangleTest> LaneKernel for Nearest<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run<F: Real, const S: usize>(self) {
        let (scene, b, s, out) = (self.scene, self.b, self.s, self.out);
        if const { F::LANES > 1 } {
            return nearest_generic::<F, T>(scene, b, s, out);
        }
        let tris = T::records(&scene.triangles());
        for (i, o) in out.iter_mut().enumerate() {
            let ray = TravRay::new(V3::splat(b.org[i]), V3::splat(b.dir[i]));
            s.counters.secondary += 1;
            *o = match scene.tree.intersect_with::<T>(tris, &ray, 0.0, f32::INFINITY, &mut s.mailbox) {
                Some(h) => PrimaryHit { prim: h.prim, t: h.t },
                None => PrimaryHit { prim: u32::MAX, t: f32::INFINITY },
            };
        }
    }
}

/// For each ray of `b`, whether something blocks it within `(0, t_max)`,
/// with the triangle test `test`.
pub fn trace_occlusion(
    scene: &PreparedScene,
    mode: TraceMode,
    test: TriangleTestKind,
    b: &RayBatch,
    s: &mut BatchScratch,
    out: &mut [bool],
) {
    assert_eq!(out.len(), b.len(), "result buffer size");
    match test {
        TriangleTestKind::Bary => occlusion_with::<Barycentric>(scene, mode, b, s, out),
        TriangleTestKind::Watertight => occlusion_with::<Watertight>(scene, mode, b, s, out),
    }
}

fn occlusion_with<T: TriangleTest>(
    scene: &PreparedScene,
    mode: TraceMode,
    b: &RayBatch,
    s: &mut BatchScratch,
    out: &mut [bool],
) {
    // Large packets trace batches at their sub-packets' width.
    dispatch(mode.resolve().lanes_isa(), Occlusion { scene, b, s, out, test: PhantomData::<T> })
}

/// For each ray of `b`, the nearest hit in `(0, inf)` (`t_max` is ignored),
/// with the triangle test `test`.
pub fn trace_nearest(
    scene: &PreparedScene,
    mode: TraceMode,
    test: TriangleTestKind,
    b: &RayBatch,
    s: &mut BatchScratch,
    out: &mut [PrimaryHit],
) {
    assert_eq!(out.len(), b.len(), "result buffer size");
    match test {
        TriangleTestKind::Bary => nearest_with::<Barycentric>(scene, mode, b, s, out),
        TriangleTestKind::Watertight => nearest_with::<Watertight>(scene, mode, b, s, out),
    }
}

fn nearest_with<T: TriangleTest>(
    scene: &PreparedScene,
    mode: TraceMode,
    b: &RayBatch,
    s: &mut BatchScratch,
    out: &mut [PrimaryHit],
) {
    // Large packets trace batches at their sub-packets' width.
    dispatch(mode.resolve().lanes_isa(), Nearest { scene, b, s, out, test: PhantomData::<T> })
}
