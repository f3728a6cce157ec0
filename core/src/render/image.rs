//! Whole images on a thread pool: tiles in parallel into one tile-major
//! buffer, then scattered into the row-major image.

use super::accumulate::Accumulator;
use super::kernels::{render_tile_aov, trace_primary_tile};
use super::settings::RenderSettings;
use super::tile::{Aov, PrimaryHit, Rgb8, TileRect};
use super::tracer::{RayCounters, TileScratch};
use crate::scene::{Camera, PreparedScene};
use rayon::prelude::*;

/// A whole rendered image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major sRGB8 pixels, top row first.
    pub pixels: Vec<Rgb8>,
    /// Primary-hit distances (+inf on a miss), when AOVs were asked for.
    pub depth: Option<Vec<f32>>,
    /// Primary-hit shading normals, when AOVs were asked for.
    pub normal: Option<Vec<[f32; 3]>>,
    /// Rays traced.
    pub counters: RayCounters,
}

/// The mean of samples `0..spp` of the image (`spp` at least 1), each
/// rendered by [`render_image_in`] with [`Camera::with_sample`] and added to
/// an [`Accumulator`] in order: the frame a master shows after its camera
/// has rested for `spp` frames, bit for bit. The counters are those of all
/// samples, the AOVs (when asked for) those of the last sample.
pub fn render_samples_in(
    pool: &rayon::ThreadPool,
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    spp: u32,
    with_aov: bool,
) -> Image {
    let spp = spp.max(1);
    let mut img = render_image_in(pool, scene, camera, settings, with_aov && spp == 1);
    if spp == 1 {
        return img;
    }
    let mut acc = Accumulator::new(img.pixels.len());
    acc.add(&img.pixels);
    for s in 1..spp {
        let last = s + 1 == spp;
        let next = render_image_in(pool, scene, &camera.with_sample(s), settings, with_aov && last);
        acc.add(&next.pixels);
        img.counters.add(&next.counters);
        if last {
            (img.depth, img.normal) = (next.depth, next.normal);
        }
    }
    acc.mean_into(&mut img.pixels);
    img
}

/// Renders the whole image on `pool`, tile by tile (all tiles in parallel).
pub fn render_image_in(
    pool: &rayon::ThreadPool,
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    with_aov: bool,
) -> Image {
    let (w, h) = (settings.width, settings.height);
    let tiles = TileRect::grid(w, h, settings.tile_size);
    let n = w as usize * h as usize;
    // Tiles render into one tile-major buffer per plane (no allocation per
    // tile), which is then scattered into the row-major image.
    let mut px = vec![[0u8; 3]; n];
    let (mut d, mut nn) = if with_aov { (vec![0.0; n], vec![[0.0; 3]; n]) } else { (Vec::new(), Vec::new()) };
    let px_tiles = split_tile_major(&mut px, &tiles);
    let mut aov_tiles: Vec<_> = if with_aov {
        split_tile_major(&mut d, &tiles).into_iter().zip(split_tile_major(&mut nn, &tiles)).map(Some).collect()
    } else {
        tiles.iter().map(|_| None).collect()
    };
    let counters: Vec<RayCounters> = pool.install(|| {
        tiles
            .par_iter()
            .zip(px_tiles)
            .zip(aov_tiles.par_iter_mut())
            .map_init(TileScratch::new, |scratch, ((&rect, px), aov)| {
                let before = scratch.counters;
                let aov = aov.as_mut().map(|(d, n)| Aov { depth: d, normal: n });
                render_tile_aov(scene, camera, settings, rect, scratch, px, aov);
                let mut c = scratch.counters;
                c.primary -= before.primary;
                c.shadow -= before.shadow;
                c.secondary -= before.secondary;
                c
            })
            .collect()
    });
    drop(aov_tiles);
    let mut img = Image {
        width: w,
        height: h,
        pixels: scatter_tile_major(&px, &tiles, w, h),
        depth: with_aov.then(|| scatter_tile_major(&d, &tiles, w, h)),
        normal: with_aov.then(|| scatter_tile_major(&nn, &tiles, w, h)),
        counters: RayCounters::default(),
    };
    for c in &counters {
        img.counters.add(c);
    }
    img
}

/// `buf` (at least as long as the tiles' pixels) cut into one slice per tile,
/// in `tiles`' order, each as long as its tile: a tile-major frame buffer.
pub(super) fn split_tile_major<'a, T>(mut buf: &'a mut [T], tiles: &[TileRect]) -> Vec<&'a mut [T]> {
    tiles
        .iter()
        .map(|t| {
            let (tile, rest) = std::mem::take(&mut buf).split_at_mut(t.pixels());
            buf = rest;
            tile
        })
        .collect()
}

/// The row-major `w` x `h` image of a tile-major buffer made by
/// [`split_tile_major`] over `tiles` (which cover the image).
pub(super) fn scatter_tile_major<T: Copy>(src: &[T], tiles: &[TileRect], w: u32, h: u32) -> Vec<T> {
    let (w, mut start) = (w as usize, 0);
    let Some(&first) = src.first() else { return Vec::new() };
    let mut img = vec![first; w * h as usize];
    for rect in tiles {
        let len = rect.w as usize;
        for row in 0..rect.h as usize {
            let dst = (rect.y as usize + row) * w + rect.x as usize;
            img[dst..dst + len].copy_from_slice(&src[start + row * len..start + (row + 1) * len]);
        }
        start += rect.pixels();
    }
    img
}

/// Renders the whole image on `threads` threads (0 = all cores).
pub fn render_image(scene: &PreparedScene, camera: &Camera, settings: &RenderSettings, threads: usize) -> Vec<Rgb8> {
    let pool = thread_pool(threads);
    render_image_in(&pool, scene, camera, settings, false).pixels
}

/// A rayon pool of `threads` threads (0 = one per core).
pub fn thread_pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool can be built")
}

/// [`trace_primary_tile`] over the whole image on `pool`; row-major hits.
pub fn trace_primary_image(
    pool: &rayon::ThreadPool,
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
) -> Vec<PrimaryHit> {
    let (w, h) = (settings.width, settings.height);
    let tiles = TileRect::grid(w, h, settings.tile_size);
    let mut hits = vec![PrimaryHit { prim: u32::MAX, t: f32::INFINITY }; w as usize * h as usize];
    let tile_hits = split_tile_major(&mut hits, &tiles);
    pool.install(|| {
        tiles.par_iter().zip(tile_hits).for_each_init(TileScratch::new, |scratch, (&rect, out)| {
            trace_primary_tile(scene, camera, settings.mode, settings.triangle_test, rect, scratch, out);
        })
    });
    scatter_tile_major(&hits, &tiles, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_major_buffers_scatter_to_the_row_major_image() {
        // Sizes that do not divide into whole tiles, so edge tiles are short.
        for (w, h, tile) in [(37u32, 21u32, 8u32), (5, 3, 16), (64, 64, 32), (1, 9, 4)] {
            let tiles = TileRect::grid(w, h, tile);
            let mut buf = vec![(u32::MAX, u32::MAX); w as usize * h as usize];
            for (rect, part) in tiles.iter().zip(split_tile_major(&mut buf, &tiles)) {
                assert_eq!(part.len(), rect.pixels());
                for (i, p) in part.iter_mut().enumerate() {
                    *p = (rect.x + i as u32 % rect.w, rect.y + i as u32 / rect.w);
                }
            }
            let img = scatter_tile_major(&buf, &tiles, w, h);
            let expected: Vec<_> = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).collect();
            assert_eq!(img, expected, "{w}x{h}, tiles of {tile}");
        }
    }
}
