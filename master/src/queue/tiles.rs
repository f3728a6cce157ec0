//! A frame's tiles and the order they enter the queue in.

use rtrt_core::TileRect;

/// How tiles of a frame are ordered in the queue.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TileOrder {
    /// Row by row, left to right.
    RowMajor,
    /// Z-order over the tile grid: neighbouring jobs touch neighbouring parts
    /// of the image (and of the kd-tree), which keeps a worker's caches warm.
    #[default]
    Morton,
}

/// Splits a `width x height` image into tiles of at most `tile_size` pixels a
/// side, in the given order. Edge tiles are smaller.
pub fn tiles_for(width: u32, height: u32, tile_size: u32, order: TileOrder) -> Vec<TileRect> {
    let ts = tile_size.max(1);
    let mut tiles = TileRect::grid(width, height, ts);
    if order == TileOrder::Morton {
        // Stable, and no two tiles share a code: row-major ties cannot arise.
        tiles.sort_by_key(|t| morton(t.x / ts, t.y / ts));
    }
    tiles
}

/// Interleaves the bits of `x` and `y` (x in the even bits).
fn morton(x: u32, y: u32) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut v = v as u64;
        v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
        v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        v = (v | (v << 1)) & 0x5555_5555_5555_5555;
        v
    }
    spread(x) | (spread(y) << 1)
}
