//! Rendering a tile or tracing its primary rays: the public entry points, the
//! `#[target_feature]` entry points, and the one place that picks among them
//! per tile: the triangle test, the scene's shading specialisation and the
//! trace mode's instruction set.

use super::large::{large_subs, primary_large, tile_large};
use super::mode::TraceMode;
use super::packets::{primary_packets, tile_packets, tile_single};
use super::settings::RenderSettings;
use super::tile::{fill_background, tile_misses_scene, Aov, PrimaryHit, Rgb8, TileRect};
use super::tracer::TileScratch;
use crate::geometry::{Barycentric, TriangleTest, TriangleTestKind, Watertight};
use crate::lanes::Isa;
use crate::scene::{Camera, PreparedScene};
use crate::shading::shade::ShadeParams;

/// One `#[target_feature]` entry point per packet width and kind (packets,
/// large packets): the generic kernel is inlined into it, so all of it is
/// compiled for that instruction set. `$kernel[$lead]` names the kernel and
/// its generic arguments before the triangle test (the lane type, and for
/// large packets the sub-packet count).
macro_rules! packet_entry {
    ($name:ident, $feature:literal, $kernel:ident[$($lead:tt)*]) => {
        /// # Safety
        /// The CPU must support the instruction set (checked by [`TraceMode::resolve`]).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $name<T: TriangleTest, const L: bool, const X: bool, const R: bool, const N: bool>(
            scene: &PreparedScene,
            camera: &Camera,
            params: ShadeParams,
            rect: TileRect,
            scratch: &mut TileScratch,
            out: &mut [Rgb8],
            aov: Option<Aov>,
        ) {
            $kernel::<$($lead)*, T, L, X, R, N>(scene, camera, params, rect, scratch, out, aov)
        }
    };
}
packet_entry!(tile_sse41, "sse4.1", tile_packets[crate::lanes::sse::F32x4]);
packet_entry!(tile_avx2, "avx2", tile_packets[crate::lanes::avx2::F32x8]);
packet_entry!(tile_avx512, "avx512f", tile_packets[crate::lanes::avx512::F32x16]);
packet_entry!(tile_large_avx2, "avx2", tile_large[crate::lanes::avx2::F32x8, { large_subs(8) }]);
packet_entry!(tile_large_avx512, "avx512f", tile_large[crate::lanes::avx512::F32x16, { large_subs(16) }]);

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
    let f = scene.features;
    let force = settings.force;
    let mode = settings.mode.resolve();
    // Once per tile, for every kernel: the only part of the settings they read.
    let params = ShadeParams::new(camera, settings.max_depth);
    macro_rules! go {
        ($l:literal, $x:literal, $r:literal, $n:literal) => {
            match (mode, mode.lanes_isa()) {
                // SAFETY (all): `lanes_isa` of a resolved mode is one this CPU has.
                #[cfg(target_arch = "x86_64")]
                (TraceMode::Large, Isa::Avx512) => unsafe {
                    tile_large_avx512::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                #[cfg(target_arch = "x86_64")]
                (TraceMode::Large, _) => unsafe {
                    tile_large_avx2::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                #[cfg(target_arch = "x86_64")]
                (_, Isa::Sse41) => unsafe {
                    tile_sse41::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                #[cfg(target_arch = "x86_64")]
                (_, Isa::Avx2) => unsafe {
                    tile_avx2::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                #[cfg(target_arch = "x86_64")]
                (_, Isa::Avx512) => unsafe {
                    tile_avx512::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                _ => tile_single::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov),
            }
        };
    }
    let refl = (f.reflections || force.reflections) && settings.max_depth > 0;
    match (f.lights || force.lights, f.textures || force.textures, refl, f.vertex_normals || force.vertex_normals) {
        (false, false, false, false) => go!(false, false, false, false),
        (false, false, false, true) => go!(false, false, false, true),
        (false, false, true, false) => go!(false, false, true, false),
        (false, false, true, true) => go!(false, false, true, true),
        (false, true, false, false) => go!(false, true, false, false),
        (false, true, false, true) => go!(false, true, false, true),
        (false, true, true, false) => go!(false, true, true, false),
        (false, true, true, true) => go!(false, true, true, true),
        (true, false, false, false) => go!(true, false, false, false),
        (true, false, false, true) => go!(true, false, false, true),
        (true, false, true, false) => go!(true, false, true, false),
        (true, false, true, true) => go!(true, false, true, true),
        (true, true, false, false) => go!(true, true, false, false),
        (true, true, false, true) => go!(true, true, false, true),
        (true, true, true, false) => go!(true, true, true, false),
        (true, true, true, true) => go!(true, true, true, true),
    }
}

pub(super) fn primary_with<T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    mode: TraceMode,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    let mode = mode.resolve();
    match (mode, mode.lanes_isa()) {
        // SAFETY (all): `lanes_isa` of a resolved mode is one this CPU has.
        #[cfg(target_arch = "x86_64")]
        (TraceMode::Large, Isa::Avx512) => unsafe { primary_large_avx512::<T>(scene, camera, rect, scratch, out) },
        #[cfg(target_arch = "x86_64")]
        (TraceMode::Large, _) => unsafe { primary_large_avx2::<T>(scene, camera, rect, scratch, out) },
        #[cfg(target_arch = "x86_64")]
        (_, Isa::Sse41) => unsafe { primary_sse41::<T>(scene, camera, rect, scratch, out) },
        #[cfg(target_arch = "x86_64")]
        (_, Isa::Avx2) => unsafe { primary_avx2::<T>(scene, camera, rect, scratch, out) },
        #[cfg(target_arch = "x86_64")]
        (_, Isa::Avx512) => unsafe { primary_avx512::<T>(scene, camera, rect, scratch, out) },
        _ => primary_packets::<f32, T>(scene, camera, rect, scratch, out),
    }
}

/// `$kernel[$lead]` as for [`packet_entry!`].
macro_rules! primary_entry {
    ($name:ident, $feature:literal, $kernel:ident[$($lead:tt)*]) => {
        /// # Safety
        /// The CPU must support the instruction set (checked by [`TraceMode::resolve`]).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name<T: TriangleTest>(
            scene: &PreparedScene,
            camera: &Camera,
            rect: TileRect,
            scratch: &mut TileScratch,
            out: &mut [PrimaryHit],
        ) {
            $kernel::<$($lead)*, T>(scene, camera, rect, scratch, out)
        }
    };
}
primary_entry!(primary_sse41, "sse4.1", primary_packets[crate::lanes::sse::F32x4]);
primary_entry!(primary_avx2, "avx2", primary_packets[crate::lanes::avx2::F32x8]);
primary_entry!(primary_avx512, "avx512f", primary_packets[crate::lanes::avx512::F32x16]);
primary_entry!(primary_large_avx2, "avx2", primary_large[crate::lanes::avx2::F32x8, { large_subs(8) }]);
primary_entry!(primary_large_avx512, "avx512f", primary_large[crate::lanes::avx512::F32x16, { large_subs(16) }]);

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
