//! Rendering a tile or tracing its primary rays: the public entry points and
//! the kernels they pick per tile, by the triangle test, the scene's shading
//! flags ([`ShadeFlags::specialise`]) and the trace mode's instruction set
//! ([`dispatch`], which compiles each kernel for it).

use super::large::{primary_large, tile_large};
use super::mode::TraceMode;
use super::packets::{primary_packets, tile_packets, tile_single};
use super::settings::RenderSettings;
use super::tile::{fill_background, tile_misses_scene, Aov, PrimaryHit, Rgb8, TileRect};
use super::tracer::TileScratch;
use crate::geometry::{Barycentric, TriangleTest, TriangleTestKind, Watertight};
use crate::lanes::{dispatch, Isa, LaneKernel, Real};
use crate::scene::{Camera, PreparedScene};
use crate::shading::shade::ShadeParams;
use crate::shading::{ShadeFlags, Specialised};
use std::marker::PhantomData;

/// One tile to shade, with what the kernels read of the settings.
struct TileJob<'a, T> {
    scene: &'a PreparedScene,
    camera: &'a Camera,
    params: ShadeParams,
    rect: TileRect,
    scratch: &'a mut TileScratch,
    out: &'a mut [Rgb8],
    aov: Option<Aov<'a>>,
    /// Large packets (8x8 blocks of `isa`'s packets) rather than packets.
    large: bool,
    isa: Isa,
    test: PhantomData<T>,
}

impl<T: TriangleTest> Specialised for TileJob<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run<const L: bool, const X: bool, const R: bool, const N: bool>(self) {
        dispatch(self.isa, ShadeTile::<T, L, X, R, N>(self))
    }
}

/// A [`TileJob`] for the shading flags `L`, `X`, `R`, `N`, at a lane width.
struct ShadeTile<'a, T, const L: bool, const X: bool, const R: bool, const N: bool>(TileJob<'a, T>);

impl<T: TriangleTest, const L: bool, const X: bool, const R: bool, const N: bool> LaneKernel
    for ShadeTile<'_, T, L, X, R, N>
{
    type Output = ();
    #[inline(always)]
    fn run<F: Real, const S: usize>(self) {
        let j = self.0;
        let (scene, camera, params, rect, scratch, out, aov) =
            (j.scene, j.camera, j.params, j.rect, j.scratch, j.out, j.aov);
        // `const` conditions, so that no width gets kernels it never runs.
        if const { F::LANES == 1 } {
            tile_single::<T, L, X, R, N>(scene, camera, params, rect, scratch, out, aov)
        } else if const { F::LANES >= 8 } {
            if j.large {
                tile_large::<F, S, T, L, X, R, N>(scene, camera, params, rect, scratch, out, aov)
            } else {
                tile_packets::<F, T, L, X, R, N>(scene, camera, params, rect, scratch, out, aov)
            }
        } else {
            tile_packets::<F, T, L, X, R, N>(scene, camera, params, rect, scratch, out, aov)
        }
    }
}

/// [`render_tile_aov`] specialised for the triangle test `T`, then for the
/// scene's features and the trace mode.
#[allow(clippy::too_many_arguments)]
pub(super) fn tile_with<T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    aov: Option<Aov>,
) {
    let (f, force) = (scene.features, settings.force);
    let mode = settings.mode.resolve();
    let flags = ShadeFlags {
        lights: f.lights || force.lights,
        textures: f.textures || force.textures,
        reflections: (f.reflections || force.reflections) && settings.max_depth > 0,
        vertex_normals: f.vertex_normals || force.vertex_normals,
    };
    flags.specialise(TileJob {
        scene,
        camera,
        // Once per tile, for every kernel: the only part of the settings they read.
        params: ShadeParams::new(camera, settings.max_depth),
        rect,
        scratch,
        out,
        aov,
        large: mode == TraceMode::Large,
        isa: mode.lanes_isa(),
        test: PhantomData::<T>,
    })
}

/// One tile's primary rays, traced without shading.
struct PrimaryTile<'a, T> {
    scene: &'a PreparedScene,
    camera: &'a Camera,
    rect: TileRect,
    scratch: &'a mut TileScratch,
    out: &'a mut [PrimaryHit],
    large: bool,
    test: PhantomData<T>,
}

impl<T: TriangleTest> LaneKernel for PrimaryTile<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run<F: Real, const S: usize>(self) {
        let (scene, camera, rect, scratch, out) = (self.scene, self.camera, self.rect, self.scratch, self.out);
        if const { F::LANES >= 8 } && self.large {
            return primary_large::<F, S, T>(scene, camera, rect, scratch, out);
        }
        primary_packets::<F, T>(scene, camera, rect, scratch, out)
    }
}

fn primary_with<T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    mode: TraceMode,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    let mode = mode.resolve();
    let large = mode == TraceMode::Large;
    dispatch(mode.lanes_isa(), PrimaryTile { scene, camera, rect, scratch, out, large, test: PhantomData::<T> })
}

/// Renders one tile into `out` (`rect.w * rect.h` pixels, row-major).
///
/// # Panics
/// If `out` (or an AOV buffer) has the wrong length: a caller bug, not input.
pub fn render_tile(
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
) {
    render_tile_aov(scene, camera, settings, rect, scratch, out, None)
}

/// [`render_tile`] that also writes depth and normal AOVs.
#[allow(clippy::too_many_arguments)]
pub fn render_tile_aov(
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    aov: Option<Aov>,
) {
    assert_eq!(out.len(), rect.pixels(), "tile buffer size");
    if let Some(a) = &aov {
        assert!(a.depth.len() == rect.pixels() && a.normal.len() == rect.pixels(), "AOV buffer size");
    }
    if !settings.force.empty_tiles && tile_misses_scene(scene, camera, rect) {
        fill_background(scene, rect, scratch, out, aov);
        return;
    }
    match settings.triangle_test {
        TriangleTestKind::Bary => tile_with::<Barycentric>(scene, camera, settings, rect, scratch, out, aov),
        TriangleTestKind::Watertight => tile_with::<Watertight>(scene, camera, settings, rect, scratch, out, aov),
    }
}

/// Traces the primary rays of one tile without shading (the "primary rays
/// only" measure and the per-pixel hits other tracers are compared on), in
/// `mode`; every mode gives the same hits.
pub fn trace_primary_tile(
    scene: &PreparedScene,
    camera: &Camera,
    mode: TraceMode,
    test: TriangleTestKind,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    assert_eq!(out.len(), rect.pixels(), "tile buffer size");
    match test {
        TriangleTestKind::Bary => primary_with::<Barycentric>(scene, camera, mode, rect, scratch, out),
        TriangleTestKind::Watertight => primary_with::<Watertight>(scene, camera, mode, rect, scratch, out),
    }
}
