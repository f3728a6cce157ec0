//! The 8x8 large-packet kernels: an 8x8 block of sub-packets traced under one
//! frustum while its rays share direction signs, then shaded sub-packet by
//! sub-packet.

use super::packets::{packet_rays, packet_shape, store, store_primary};
use super::tile::{Aov, PrimaryHit, Rgb8, TileRect};
use super::tracer::{PacketTracer, TileScratch};
use crate::geometry::TriangleTest;
use crate::kdtree::{Frustum, PacketHit};
use crate::lanes::{Mask, Real, MAX_LANES, V3};
use crate::scene::{Camera, PreparedScene};
use crate::shading::shade::{shade, HitLanes, RayTracer, ShadeParams};

/// An 8x8 block's `S` sub-packets (row by row): directions and active
/// lanes, and whether the whole block may be traced as one large packet (all
/// active rays share direction signs).
pub(super) struct LargeBlock<F: Real, const S: usize> {
    pub(super) dirs: [V3<F>; S],
    pub(super) active: [F::M; S],
    pub(super) offsets: [(u32, u32); S],
    pub(super) uniform: bool,
    pub(super) frustum: Frustum,
}

#[inline(always)]
pub(super) fn large_block<F: Real, const S: usize>(
    camera: &Camera,
    rect: TileRect,
    bx: u32,
    by: u32,
) -> LargeBlock<F, S> {
    debug_assert_eq!(S * F::LANES, 64, "S: the sub-packets of an 8x8 block");
    let (pw, ph) = packet_shape(F::LANES);
    let per_row = 8 / pw;
    let zero = F::splat(0.0);
    let mut dirs = [V3::new(zero, zero, zero); S];
    let mut active = [F::M::from_bits(0); S];
    let mut offsets = [(0, 0); S];
    let (mut neg, mut pos) = ([0u32; 3], [0u32; 3]);
    for s in 0..S {
        offsets[s] = ((s as u32 % per_row) * pw, (s as u32 / per_row) * ph);
        let (bits, dir) = packet_rays::<F>(camera, rect, bx + offsets[s].0, by + offsets[s].1);
        active[s] = F::M::from_bits(bits);
        dirs[s] = dir;
        for (k, d) in dirs[s].as_array().iter().enumerate() {
            let sb = d.sign_bit().bits();
            neg[k] |= sb & bits;
            pos[k] |= !sb & bits;
        }
    }
    let uniform = (0..3).all(|k| neg[k] == 0 || pos[k] == 0);
    let (x0, y0) = (rect.x + bx, rect.y + by);
    let (x1, y1) = (rect.x + (bx + 7).min(rect.w - 1), rect.y + (by + 7).min(rect.h - 1));
    let frustum = Frustum { origin: camera.eye, corners: camera.corner_directions(x0, y0, x1, y1) };
    LargeBlock { dirs, active, offsets, uniform, frustum }
}

#[inline(always)]
pub(super) fn to_hit_lanes<F: Real>(h: &PacketHit<F>) -> HitLanes<F> {
    let mut prim = [0u32; MAX_LANES];
    let m = h.mask.bits();
    for (i, p) in prim.iter_mut().enumerate().take(F::LANES) {
        if m >> i & 1 != 0 {
            *p = h.prim.lane_bits(i);
        }
    }
    HitLanes { mask: h.mask, t: h.t, u: h.u, v: h.v, prim }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn tile_large<
    F: Real,
    const S: usize,
    T: TriangleTest,
    const L: bool,
    const X: bool,
    const R: bool,
    const N: bool,
>(
    scene: &PreparedScene,
    camera: &Camera,
    params: ShadeParams,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    mut aov: Option<Aov>,
) {
    let (pw, _) = packet_shape(F::LANES);
    let eye = V3::<F>::splat(camera.eye);
    for by in (0..rect.h).step_by(8) {
        for bx in (0..rect.w).step_by(8) {
            let blk = large_block::<F, S>(camera, rect, bx, by);
            let hits = if blk.uniform {
                let h = scene.tree.intersect_large::<F, S, T>(
                    scene.accel(),
                    T::records(&scene.triangles()),
                    &eye,
                    &blk.dirs,
                    blk.active,
                    &blk.frustum,
                    &mut scratch.packet_mailbox,
                );
                Some(h)
            } else {
                None
            };
            for s in 0..S {
                let active = blk.active[s];
                if !active.any() {
                    continue;
                }
                let first = hits.as_ref().map(|h| to_hit_lanes(&h[s]));
                if first.is_some() {
                    scratch.counters.primary += active.bits().count_ones() as u64;
                }
                let mut tracer = PacketTracer::<T>::new(
                    scene,
                    &mut scratch.mailbox,
                    &mut scratch.packet_mailbox,
                    &mut scratch.counters,
                );
                tracer.depth0 = first.is_none();
                let sh = shade::<F, _, L, X, R, N>(scene, &mut tracer, &eye, &blk.dirs[s], active, params, first);
                let at = (bx + blk.offsets[s].0, by + blk.offsets[s].1);
                store(&sh, active.bits(), at, pw, rect.w, out, &mut aov);
            }
        }
    }
}

#[inline(always)]
#[allow(clippy::needless_range_loop)] // several arrays indexed by sub-packet
pub(super) fn primary_large<F: Real, const S: usize, T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    let eye = V3::<F>::splat(camera.eye);
    for by in (0..rect.h).step_by(8) {
        for bx in (0..rect.w).step_by(8) {
            let blk = large_block::<F, S>(camera, rect, bx, by);
            let zero = F::splat(0.0);
            let miss = HitLanes { mask: F::M::from_bits(0), t: zero, u: zero, v: zero, prim: [0; MAX_LANES] };
            let mut hits = [miss; S];
            if blk.uniform {
                let h = scene.tree.intersect_large::<F, S, T>(
                    scene.accel(),
                    T::records(&scene.triangles()),
                    &eye,
                    &blk.dirs,
                    blk.active,
                    &blk.frustum,
                    &mut scratch.packet_mailbox,
                );
                for s in 0..S {
                    scratch.counters.primary += blk.active[s].bits().count_ones() as u64;
                    hits[s] = to_hit_lanes(&h[s]);
                }
            } else {
                let mut t = PacketTracer::<T>::primary(
                    scene,
                    &mut scratch.mailbox,
                    &mut scratch.packet_mailbox,
                    &mut scratch.counters,
                );
                for s in 0..S {
                    t.depth0 = true;
                    hits[s] = t.intersect(&eye, &blk.dirs[s], blk.active[s]);
                }
            }
            for s in 0..S {
                let at = (bx + blk.offsets[s].0, by + blk.offsets[s].1);
                store_primary(&hits[s], blk.active[s].bits(), at, rect.w, out);
            }
        }
    }
}
