//! Frame assembly: tiles in, whole frames out, in order.
//!
//! A frame is released only when every one of its tiles has arrived, and
//! frames are released strictly in id order, so the display never shows a
//! frame with tiles of two camera positions. Tiles for a frame the assembler
//! does not know (already released, or never begun) are refused, as are
//! tiles outside the image or a second copy of a tile. A frame begun with
//! AOVs takes a tile only with its depth and normal planes.

use std::collections::{BTreeMap, HashSet};
use std::time::Instant;

use rtrt_proto::AovPlanes;

use rtrt_core::TileRect;

use crate::queue::FrameId;

/// A finished frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Its id (display order).
    pub id: FrameId,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major sRGB8 pixels, top row first.
    pub pixels: Vec<[u8; 3]>,
    /// Primary-hit distances (+inf on a miss), when the frame asked for AOVs.
    pub depth: Option<Vec<f32>>,
    /// Primary-hit shading normals (zero on a miss), when the frame asked for AOVs.
    pub normal: Option<Vec<[f32; 3]>>,
}

/// Why a tile was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AssembleError {
    /// The frame is not being assembled (released already, or never begun).
    UnknownFrame(FrameId),
    /// The tile does not lie inside the image, or the pixel count is wrong,
    /// or its AOVs are missing, unwanted or of the wrong size.
    BadTile(TileRect),
    /// The tile was already filled for this frame.
    AlreadyFilled(TileRect),
}

impl std::fmt::Display for AssembleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AssembleError::UnknownFrame(id) => write!(f, "frame {id} is not being assembled"),
            AssembleError::BadTile(t) => {
                write!(f, "tile {t:?} does not fit the image or its pixels")
            }
            AssembleError::AlreadyFilled(t) => write!(f, "tile {t:?} was already filled"),
        }
    }
}

impl std::error::Error for AssembleError {}

/// A frame being filled.
#[derive(Debug)]
struct Partial {
    /// The pixels so far.
    pixels: Vec<[u8; 3]>,
    /// The AOVs so far, if the frame asked for them.
    aovs: Option<AovPlanes>,
    /// Tiles still missing.
    missing: usize,
    /// Tiles already filled (guards against double fills).
    filled: HashSet<TileRect>,
    /// When the frame was begun, for latency statistics.
    started: Instant,
}

/// Collects tiles into frames; see the module docs.
#[derive(Debug)]
pub struct FrameAssembler {
    /// Image width in pixels.
    width: u32,
    /// Image height in pixels.
    height: u32,
    /// Frames being filled, by id.
    frames: BTreeMap<FrameId, Partial>,
    /// The next frame to release; older ids are refused.
    next_release: FrameId,
}

impl FrameAssembler {
    /// An assembler for `width x height` frames whose first frame is `first`.
    pub fn new(width: u32, height: u32, first: FrameId) -> Self {
        FrameAssembler { width, height, frames: BTreeMap::new(), next_release: first }
    }

    /// Starts frame `id`, which will consist of `tiles` tiles, each with
    /// its depth and normal planes if `aovs`.
    pub fn begin(&mut self, id: FrameId, tiles: usize, aovs: bool, now: Instant) {
        if id < self.next_release {
            return;
        }
        let n = self.width as usize * self.height as usize;
        let pixels = vec![[0u8; 3]; n];
        let aovs = aovs.then(|| AovPlanes { depth: vec![0.0; n], normal: vec![[0.0; 3]; n] });
        self.frames.insert(id, Partial { pixels, aovs, missing: tiles, filled: HashSet::new(), started: now });
    }

    /// Frames begun and not yet released.
    pub fn in_progress(&self) -> usize {
        self.frames.len()
    }

    /// Copies one tile's row-major RGB8 bytes (3 per pixel), and its AOV
    /// planes (exactly when the frame was begun with AOVs), into frame `id`.
    pub fn insert(
        &mut self,
        id: FrameId,
        tile: TileRect,
        rgb: &[u8],
        aovs: Option<&AovPlanes>,
    ) -> Result<(), AssembleError> {
        let (width, height) = (self.width, self.height);
        let frame = self.frames.get_mut(&id).ok_or(AssembleError::UnknownFrame(id))?;
        let fits = tile.w > 0
            && tile.h > 0
            && tile.x.checked_add(tile.w).is_some_and(|r| r <= width)
            && tile.y.checked_add(tile.h).is_some_and(|b| b <= height)
            && rgb.len() == tile.pixels() * 3
            && match (&frame.aovs, aovs) {
                (None, None) => true,
                (Some(_), Some(a)) => a.depth.len() == tile.pixels() && a.normal.len() == tile.pixels(),
                _ => false,
            };
        if !fits {
            return Err(AssembleError::BadTile(tile));
        }
        if frame.missing == 0 || !frame.filled.insert(tile) {
            return Err(AssembleError::AlreadyFilled(tile));
        }
        let w = tile.w as usize;
        for (row, src) in rgb.chunks_exact(w * 3).enumerate() {
            let start = (tile.y as usize + row) * width as usize + tile.x as usize;
            for (dst, px) in frame.pixels[start..start + w].iter_mut().zip(src.chunks_exact(3)) {
                *dst = [px[0], px[1], px[2]];
            }
        }
        if let (Some(dst), Some(src)) = (frame.aovs.as_mut(), aovs) {
            for row in 0..tile.h as usize {
                let start = (tile.y as usize + row) * width as usize + tile.x as usize;
                dst.depth[start..start + w].copy_from_slice(&src.depth[row * w..(row + 1) * w]);
                dst.normal[start..start + w].copy_from_slice(&src.normal[row * w..(row + 1) * w]);
            }
        }
        frame.missing -= 1;
        Ok(())
    }

    /// Releases the next frame in order if it is complete, with the time it was begun.
    pub fn pop_ready(&mut self) -> Option<(Frame, Instant)> {
        let entry = self.frames.first_entry()?;
        if *entry.key() != self.next_release || entry.get().missing > 0 {
            return None;
        }
        let (id, partial) = entry.remove_entry();
        self.next_release = id + 1;
        let (depth, normal) = partial.aovs.map(|a| (a.depth, a.normal)).unzip();
        let frame = Frame { id, width: self.width, height: self.height, pixels: partial.pixels, depth, normal };
        Some((frame, partial.started))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::queue::{tiles_for, TileOrder};

    fn tile_pixels(t: TileRect, v: u8) -> Vec<u8> {
        (0..t.pixels()).flat_map(|i| [v, (t.x + (i as u32 % t.w)) as u8, (t.y + i as u32 / t.w) as u8]).collect()
    }

    #[test]
    fn frames_release_whole_and_in_order() {
        let now = Instant::now();
        let tiles = tiles_for(40, 20, 16, TileOrder::Morton);
        let mut a = FrameAssembler::new(40, 20, 0);
        a.begin(0, tiles.len(), false, now);
        a.begin(1, tiles.len(), false, now);
        // Frame 1 completes first, but must wait for frame 0.
        for &t in &tiles {
            a.insert(1, t, &tile_pixels(t, 1), None).unwrap();
        }
        assert!(a.pop_ready().is_none());
        for &t in tiles.iter().rev() {
            assert!(a.pop_ready().is_none(), "incomplete frame released");
            a.insert(0, t, &tile_pixels(t, 0), None).unwrap();
        }
        let (f0, _) = a.pop_ready().unwrap();
        let (f1, _) = a.pop_ready().unwrap();
        assert_eq!((f0.id, f1.id), (0, 1));
        assert!(a.pop_ready().is_none());
        for y in 0..20u32 {
            for x in 0..40u32 {
                let p = f0.pixels[(y * 40 + x) as usize];
                assert_eq!(p, [0, x as u8, y as u8]);
                assert_eq!(f1.pixels[(y * 40 + x) as usize][0], 1);
            }
        }
    }

    #[test]
    fn refuses_bad_late_and_double_tiles() {
        let now = Instant::now();
        let mut a = FrameAssembler::new(32, 32, 0);
        let t = TileRect { x: 0, y: 0, w: 32, h: 32 };
        a.begin(0, 1, false, now);
        let bad = TileRect { x: 16, y: 0, w: 32, h: 32 };
        assert_eq!(a.insert(0, bad, &tile_pixels(bad, 0), None), Err(AssembleError::BadTile(bad)));
        assert_eq!(a.insert(0, t, &[0; 9], None), Err(AssembleError::BadTile(t)));
        assert_eq!(a.insert(7, t, &tile_pixels(t, 0), None), Err(AssembleError::UnknownFrame(7)));
        a.insert(0, t, &tile_pixels(t, 0), None).unwrap();
        assert_eq!(a.insert(0, t, &tile_pixels(t, 0), None), Err(AssembleError::AlreadyFilled(t)));
        assert!(a.pop_ready().is_some());
        assert_eq!(a.insert(0, t, &tile_pixels(t, 0), None), Err(AssembleError::UnknownFrame(0)));
        // Beginning an already released frame is ignored.
        a.begin(0, 1, false, now);
        assert_eq!(a.in_progress(), 0);
    }

    #[test]
    fn aov_frames_take_tiles_only_with_their_planes() {
        let now = Instant::now();
        let tiles = tiles_for(40, 20, 16, TileOrder::Morton);
        let mut a = FrameAssembler::new(40, 20, 0);
        a.begin(0, tiles.len(), true, now);
        let t = tiles[0];
        let planes = |t: TileRect| AovPlanes {
            depth: (0..t.pixels()).map(|i| (t.x + (i as u32 % t.w)) as f32 + 0.5).collect(),
            normal: (0..t.pixels()).map(|i| [0.0, (t.y + i as u32 / t.w) as f32, -1.0]).collect(),
        };
        assert_eq!(a.insert(0, t, &tile_pixels(t, 0), None), Err(AssembleError::BadTile(t)));
        let short = AovPlanes { depth: vec![0.0; 3], normal: vec![[0.0; 3]; 3] };
        assert_eq!(a.insert(0, t, &tile_pixels(t, 0), Some(&short)), Err(AssembleError::BadTile(t)));
        for &t in &tiles {
            a.insert(0, t, &tile_pixels(t, 0), Some(&planes(t))).unwrap();
        }
        let (f, _) = a.pop_ready().unwrap();
        let (depth, normal) = (f.depth.unwrap(), f.normal.unwrap());
        for y in 0..20u32 {
            for x in 0..40u32 {
                let i = (y * 40 + x) as usize;
                assert_eq!((depth[i], normal[i]), (x as f32 + 0.5, [0.0, y as f32, -1.0]));
            }
        }
        // And a frame without AOVs refuses planes.
        a.begin(1, tiles.len(), false, now);
        assert_eq!(a.insert(1, t, &tile_pixels(t, 0), Some(&planes(t))), Err(AssembleError::BadTile(t)));
    }
}
