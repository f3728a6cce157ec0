//! One tile: its rectangle and its outputs, and the frustum test that skips a
//! tile whose rays all miss the scene.

use super::tracer::TileScratch;
use crate::scene::{Camera, PreparedScene};
use crate::shading::srgb;

/// One sRGB8 pixel.
pub type Rgb8 = [u8; 3];

/// A rectangle of pixels: x to the right, y downward.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TileRect {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width in pixels.
    pub w: u32,
    /// Height in pixels.
    pub h: u32,
}

impl TileRect {
    /// `w * h`.
    pub fn pixels(&self) -> usize {
        self.w as usize * self.h as usize
    }

    /// The tiles covering a `width` x `height` image, row by row.
    pub fn grid(width: u32, height: u32, tile: u32) -> Vec<TileRect> {
        let tile = tile.max(1);
        let mut v = Vec::new();
        for y in (0..height).step_by(tile as usize) {
            for x in (0..width).step_by(tile as usize) {
                v.push(TileRect { x, y, w: tile.min(width - x), h: tile.min(height - y) });
            }
        }
        v
    }
}

/// Optional per-pixel outputs beside the colour.
pub struct Aov<'a> {
    /// Distance from the eye to the primary hit (+inf on a miss), row-major.
    pub depth: &'a mut [f32],
    /// Shading normal at the primary hit (0 on a miss), row-major.
    pub normal: &'a mut [[f32; 3]],
}

/// Whether every primary ray of `rect` certainly misses the scene's bounds:
/// all eight corners of the box lie outside one side of the tile's frustum
/// (the cone of [`Camera::corner_directions`], which holds every ray of the
/// tile), by a margin that covers rounding. Never true when the
/// eye is inside the box.
pub fn tile_misses_scene(scene: &PreparedScene, camera: &Camera, rect: TileRect) -> bool {
    let b = scene.tree.bounds;
    let e = camera.eye;
    let margin = 1e-3 * b.diagonal().max(f32::MIN_POSITIVE);
    if (b.min - glam::Vec3::splat(margin)).cmple(e).all() && e.cmple(b.max + glam::Vec3::splat(margin)).all() {
        return false;
    }
    let (x0, y0, x1, y1) = (rect.x, rect.y, rect.x + rect.w - 1, rect.y + rect.h - 1);
    // Corners in order around the tile, so adjacent pairs span its sides.
    let c = camera.corner_directions(x0, y0, x1, y1);
    let centre = (c[0] + c[1] + c[2] + c[3]).normalize();
    let corners = (0..8).map(|i| {
        glam::Vec3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        ) - e
    });
    let corners: Vec<glam::Vec3> = corners.collect();
    for i in 0..4 {
        let mut n = c[i].cross(c[(i + 1) % 4]);
        if n.length_squared() < 1e-20 {
            continue; // a one-pixel-wide tile: that side is degenerate
        }
        n = n.normalize();
        if n.dot(centre) < 0.0 {
            n = -n; // face the inside of the frustum
        }
        if corners.iter().all(|p| n.dot(*p) < -margin) {
            return true;
        }
    }
    // Behind the eye: every corner on the far side of the image plane.
    corners.iter().all(|p| p.dot(camera.w) < -margin)
}

pub(super) fn fill_background(
    scene: &PreparedScene,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    aov: Option<Aov>,
) {
    let bg = scene.background;
    // Exactly what shading a miss gives: background * 1.0, through the same table.
    let px = [srgb::encode(bg.x * 1.0), srgb::encode(bg.y * 1.0), srgb::encode(bg.z * 1.0)];
    out.fill(px);
    if let Some(a) = aov {
        a.depth.fill(f32::INFINITY);
        a.normal.fill([0.0; 3]);
    }
    scratch.counters.primary += rect.pixels() as u64;
}

/// A primary hit as the peer harness records it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrimaryHit {
    /// Triangle index in the scene's kept triangles (`u32::MAX` on a miss);
    /// [`crate::prepared::ShadingData::source_index`] maps it to file order.
    pub prim: u32,
    /// Distance along the unit ray (+inf on a miss).
    pub t: f32,
}
