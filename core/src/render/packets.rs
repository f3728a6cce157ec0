//! The per-packet kernels: the rays of one packet, their shading or primary
//! hits, and where each lane's result goes in the tile. A single ray is a
//! one-lane packet, so every path shoots, stores and quantises alike.

use super::tile::{Aov, PrimaryHit, Rgb8, TileRect};
use super::tracer::TileScratch;
use super::tracer::{PacketTracer, SingleTracer};
use crate::geometry::TriangleTest;
use crate::lanes::{Mask, Real, V3};
use crate::scene::{Camera, PreparedScene};
use crate::shading::shade::{shade, HitLanes, RayTracer, ShadeParams, Shaded};
use crate::shading::srgb;

/// Packet shape (width x height in pixels) for a lane count, a power of
/// two: as wide as high, or twice as wide (1x1, 2x2, 4x2, 4x4, 8x4, ...).
pub(super) const fn packet_shape(lanes: usize) -> (u32, u32) {
    let w = 1u32 << lanes.trailing_zeros().div_ceil(2);
    (w, lanes as u32 / w)
}

/// The packet whose top-left pixel is (`x`, `y`) of `rect` (tile-relative):
/// the lanes that fall inside the tile, as bits, and every lane's primary
/// direction; lane `i` is pixel (`x + i % pw`, `y + i / pw`) for the
/// [`packet_shape`] `pw`. Every packet path builds its rays here, so every
/// path shoots the same rays.
#[inline(always)]
pub(super) fn packet_rays<F: Real>(camera: &Camera, rect: TileRect, x: u32, y: u32) -> (u32, V3<F>) {
    let (pw, _) = packet_shape(F::LANES);
    let mut bits = 0u32;
    for i in 0..F::LANES as u32 {
        if x + i % pw < rect.w && y + i / pw < rect.h {
            bits |= 1 << i;
        }
    }
    let lx = F::from_fn(|i| (i as u32 % pw) as f32);
    let ly = F::from_fn(|i| (i as u32 / pw) as f32);
    (bits, camera.directions::<F>(lx + F::splat((rect.x + x) as f32), ly + F::splat((rect.y + y) as f32)))
}

/// Writes the primary hits of the lanes `bits` of a packet whose top-left
/// pixel is `at` into a tile `w` pixels wide (the lane layout of
/// [`packet_rays`]); a lane without a hit gets `prim` `u32::MAX` and an
/// infinite `t`.
#[inline(always)]
pub(super) fn store_primary<F: Real>(h: &HitLanes<F>, bits: u32, at: (u32, u32), w: u32, out: &mut [PrimaryHit]) {
    let (pw, _) = packet_shape(F::LANES);
    let m = h.mask.bits();
    for i in 0..F::LANES as u32 {
        if bits >> i & 1 == 0 {
            continue;
        }
        let idx = ((at.1 + i / pw) * w + at.0 + i % pw) as usize;
        out[idx] = if m >> i & 1 != 0 {
            PrimaryHit { prim: h.prim[i as usize], t: h.t.lane(i as usize) }
        } else {
            PrimaryHit { prim: u32::MAX, t: f32::INFINITY }
        };
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn tile_packets<F: Real, T: TriangleTest, const L: bool, const X: bool, const R: bool, const N: bool>(
    scene: &PreparedScene,
    camera: &Camera,
    params: ShadeParams,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    mut aov: Option<Aov>,
) {
    let (pw, ph) = packet_shape(F::LANES);
    let eye = V3::<F>::splat(camera.eye);
    let mut y = 0;
    while y < rect.h {
        let mut x = 0;
        while x < rect.w {
            let (bits, dir) = packet_rays::<F>(camera, rect, x, y);
            let active = F::M::from_bits(bits);
            let mut tracer = PacketTracer::<T>::primary(
                scene,
                &mut scratch.mailbox,
                &mut scratch.packet_mailbox,
                &mut scratch.counters,
            );
            let s = shade::<F, _, L, X, R, N>(scene, &mut tracer, &eye, &dir, active, params, None);
            store(&s, bits, (x, y), pw, rect.w, out, &mut aov);
            x += pw;
        }
        y += ph;
    }
}

/// Writes the lanes `bits` of a shaded packet into a tile `w` pixels wide:
/// lane `i` is pixel (`x + i % pw`, `y + i / pw`), as sRGB8 and, when asked,
/// its depth and normal. Every path stores through here (a single ray is a
/// one-lane packet), so every path quantises alike.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn store<F: Real>(
    s: &Shaded<F>,
    bits: u32,
    (x, y): (u32, u32),
    pw: u32,
    w: u32,
    out: &mut [Rgb8],
    aov: &mut Option<Aov>,
) {
    let rgb = srgb::encode_rgb_lanes(&s.color);
    for i in 0..F::LANES as u32 {
        if bits >> i & 1 == 0 {
            continue;
        }
        let idx = ((y + i / pw) * w + x + i % pw) as usize;
        out[idx] = rgb[i as usize];
        if let Some(a) = aov.as_mut() {
            a.depth[idx] = s.t.lane(i as usize);
            a.normal[idx] = s.normal.lane(i as usize).to_array();
        }
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn tile_single<T: TriangleTest, const L: bool, const X: bool, const R: bool, const N: bool>(
    scene: &PreparedScene,
    camera: &Camera,
    params: ShadeParams,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    mut aov: Option<Aov>,
) {
    let eye = V3::<f32>::splat(camera.eye);
    for y in 0..rect.h {
        for x in 0..rect.w {
            let (px, py) = ((rect.x + x) as f32, (rect.y + y) as f32);
            let dir = camera.directions::<f32>(px, py);
            let mut tracer = SingleTracer::<T>::new(scene, &mut scratch.mailbox, &mut scratch.counters);
            let s = shade::<f32, _, L, X, R, N>(scene, &mut tracer, &eye, &dir, true, params, None);
            store(&s, 1, (x, y), 1, rect.w, out, &mut aov);
        }
    }
}

#[inline(always)]
pub(super) fn primary_packets<F: Real, T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    let (pw, ph) = packet_shape(F::LANES);
    let eye = V3::<F>::splat(camera.eye);
    let mut y = 0;
    while y < rect.h {
        let mut x = 0;
        while x < rect.w {
            let (bits, dir) = packet_rays::<F>(camera, rect, x, y);
            let h = if F::LANES == 1 {
                // One lane: the single-ray path (F is f32 here).
                let mut t = SingleTracer::<T>::new(scene, &mut scratch.mailbox, &mut scratch.counters);
                let r = t.intersect(&V3::splat(eye.lane(0)), &V3::splat(dir.lane(0)), true);
                let m = F::M::from_bits(r.mask as u32);
                HitLanes { mask: m, t: F::splat(r.t), u: F::splat(r.u), v: F::splat(r.v), prim: r.prim }
            } else {
                let mut t = PacketTracer::<T>::primary(
                    scene,
                    &mut scratch.mailbox,
                    &mut scratch.packet_mailbox,
                    &mut scratch.counters,
                );
                t.intersect(&eye, &dir, F::M::from_bits(bits))
            };
            store_primary(&h, bits, (x, y), rect.w, out);
            x += pw;
        }
        y += ph;
    }
}
