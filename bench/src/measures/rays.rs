//! Secondary rays for the benches, made before timing from the primary hits:
//! shadow rays toward one light and incoherent (diffuse-bounce) rays, both
//! stored in 4x4-pixel-block order so consecutive rays are coherent, and
//! split into chunks (a multiple of 16 rays) that threads trace apart.

use crate::batch::{trace_nearest, trace_occlusion, BatchScratch, RayBatch};
use glam::Vec3;
use rayon::prelude::*;
use rtrt_core::geometry::offset_origin_scaled;
use rtrt_core::{Camera, PreparedScene, PrimaryHit, TraceMode, TriangleTestKind};

/// Rays per chunk: a multiple of every packet width (16), small enough that
/// two threads balance, large enough that scheduling costs nothing.
pub const CHUNK: usize = 1024;

/// Pixel indices of a `w` x `h` image in 4x4-block order: blocks row by
/// row, pixels inside a block row by row (partial blocks at the edges).
pub fn block_order(w: u32, h: u32) -> Vec<u32> {
    let mut out = Vec::with_capacity(w as usize * h as usize);
    for by in (0..h).step_by(4) {
        for bx in (0..w).step_by(4) {
            for y in by..(by + 4).min(h) {
                for x in bx..(bx + 4).min(w) {
                    out.push(y * w + x);
                }
            }
        }
    }
    out
}

/// A primary hit turned into a surface point: position and the unit
/// geometric normal facing the eye.
#[derive(Clone, Copy, Debug)]
pub struct Surface {
    /// Pixel index (row-major).
    pub pixel: u32,
    /// Hit point.
    pub p: Vec3,
    /// Unit geometric normal on the side the primary ray came from.
    pub n: Vec3,
}

/// The surfaces of every primary hit, in 4x4-block pixel order.
pub fn surfaces(scene: &PreparedScene, camera: &Camera, hits: &[PrimaryHit]) -> Vec<Surface> {
    let mut out = Vec::new();
    for px in block_order(camera.width, camera.height) {
        let h = hits[px as usize];
        if h.prim == u32::MAX {
            continue;
        }
        let d = camera.direction(px % camera.width, px / camera.width);
        let p = camera.eye + d * h.t;
        let mut n = scene.shading.corners[h.prim as usize].normal().try_normalize().unwrap_or(-d);
        if n.dot(d) > 0.0 {
            n = -n;
        }
        out.push(Surface { pixel: px, p, n });
    }
    out
}

fn chunked(rays: impl Iterator<Item = (Vec3, Vec3, f32)>) -> Vec<RayBatch> {
    let mut chunks = Vec::new();
    let mut cur = RayBatch::default();
    for (o, d, t) in rays {
        cur.push(o, d, t);
        if cur.len() == CHUNK {
            chunks.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        chunks.push(cur);
    }
    chunks
}

/// One shadow ray per surface toward `light`: origin offset along the
/// eye-facing normal as the renderer offsets it (`offset_scale` is the
/// scene's `PreparedScene::offset_scale`), `t_max` the distance to the light.
pub fn shadow_rays(surfaces: &[Surface], light: Vec3, offset_scale: f32) -> Vec<RayBatch> {
    chunked(surfaces.iter().map(|s| {
        let o = offset_origin_scaled(s.p, s.n, offset_scale);
        let to = light - o;
        let dist = to.length();
        (o, if dist > 0.0 { to / dist } else { s.n }, dist)
    }))
}

/// SplitMix64 of `x`: the deterministic per-pixel random numbers.
fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Two uniform numbers in [0, 1) from a pixel index.
pub fn hash2(pixel: u32) -> (f32, f32) {
    let r = splitmix(pixel as u64);
    let a = (r >> 40) as f32 / (1u64 << 24) as f32;
    let b = ((r >> 16) & 0xff_ffff) as f32 / (1u64 << 24) as f32;
    (a, b)
}

/// A cosine-distributed unit direction about the unit normal `n`.
pub fn cosine_dir(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let (t, b) = n.any_orthonormal_pair();
    let r = u1.sqrt();
    let phi = 2.0 * std::f32::consts::PI * u2;
    let z = (1.0 - u1).max(0.0).sqrt();
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z).normalize()
}

/// One diffuse-bounce ray per surface: a cosine-distributed direction about
/// the eye-facing normal (random numbers hashed from the pixel index).
pub fn incoherent_rays(surfaces: &[Surface], offset_scale: f32) -> Vec<RayBatch> {
    chunked(surfaces.iter().map(|s| {
        let (u1, u2) = hash2(s.pixel);
        (offset_origin_scaled(s.p, s.n, offset_scale), cosine_dir(s.n, u1, u2), f32::INFINITY)
    }))
}

/// Result buffers for tracing `chunks`.
pub struct Outputs {
    /// Per chunk: occluded flags.
    pub occluded: Vec<Vec<bool>>,
    /// Per chunk: nearest hits.
    pub nearest: Vec<Vec<PrimaryHit>>,
}

impl Outputs {
    /// Buffers sized for `chunks`.
    pub fn new(chunks: &[RayBatch]) -> Outputs {
        Outputs {
            occluded: chunks.iter().map(|c| vec![false; c.len()]).collect(),
            nearest: chunks.iter().map(|c| vec![PrimaryHit { prim: u32::MAX, t: 0.0 }; c.len()]).collect(),
        }
    }

    /// Occluded rays (after [`occlusion_pass`]).
    pub fn occluded_count(&self) -> usize {
        self.occluded.iter().flatten().filter(|&&b| b).count()
    }

    /// Rays that hit something (after [`nearest_pass`]).
    pub fn hit_count(&self) -> usize {
        self.nearest.iter().flatten().filter(|h| h.prim != u32::MAX).count()
    }
}

/// Rays in `chunks`.
pub fn ray_count(chunks: &[RayBatch]) -> usize {
    chunks.iter().map(RayBatch::len).sum()
}

/// Traces every chunk's occlusion on `pool` in `mode` with the triangle test `test`.
pub fn occlusion_pass(
    pool: &rayon::ThreadPool,
    scene: &PreparedScene,
    mode: TraceMode,
    test: TriangleTestKind,
    chunks: &[RayBatch],
    out: &mut [Vec<bool>],
) {
    pool.install(|| {
        chunks.par_iter().zip(out.par_iter_mut()).for_each_init(BatchScratch::default, |s, (c, o)| {
            trace_occlusion(scene, mode, test, c, s, o);
        })
    });
}

/// Traces every chunk's nearest hit on `pool` in `mode` with the triangle test `test`.
pub fn nearest_pass(
    pool: &rayon::ThreadPool,
    scene: &PreparedScene,
    mode: TraceMode,
    test: TriangleTestKind,
    chunks: &[RayBatch],
    out: &mut [Vec<PrimaryHit>],
) {
    pool.install(|| {
        chunks.par_iter().zip(out.par_iter_mut()).for_each_init(BatchScratch::default, |s, (c, o)| {
            trace_nearest(scene, mode, test, c, s, o);
        })
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_order_covers_every_pixel_once() {
        for (w, h) in [(8, 8), (5, 7), (1, 1), (17, 3)] {
            let mut v = block_order(w, h);
            assert_eq!(v.len(), (w * h) as usize);
            if w == 8 {
                assert_eq!(&v[..5], &[0, 1, 2, 3, 8]);
            }
            v.sort_unstable();
            v.dedup();
            assert_eq!(v.len(), (w * h) as usize);
        }
    }

    #[test]
    fn cosine_directions_are_unit_and_above_the_surface() {
        let n = Vec3::new(0.3, -0.8, 0.2).normalize();
        let mut mean_cos = 0.0;
        for px in 0..4000 {
            let (a, b) = hash2(px);
            assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
            let d = cosine_dir(n, a, b);
            assert!((d.length() - 1.0).abs() < 1e-4);
            assert!(d.dot(n) >= -1e-6);
            mean_cos += d.dot(n) / 4000.0;
        }
        // E[cos] = 2/3 for a cosine-weighted hemisphere.
        assert!((mean_cos - 2.0 / 3.0).abs() < 0.02, "{mean_cos}");
    }

    #[test]
    fn chunks_are_multiples_of_sixteen() {
        assert_eq!(CHUNK % 16, 0);
        let c = chunked((0..2500).map(|i| (Vec3::ZERO, Vec3::X, i as f32)));
        assert_eq!(c.len(), 3);
        assert_eq!(c[0].len(), CHUNK);
        assert_eq!(ray_count(&c), 2500);
    }
}
