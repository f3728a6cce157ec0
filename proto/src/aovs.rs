//! Tile AOV planes (depth and normal) on the wire: raw `f32` bits, lz4 when
//! it pays, lengths checked exactly on the receiving side.
//!
//! The values travel as their little-endian bit patterns, never through a
//! text or lossy form, so the master's image of a frame's AOVs is bit for bit
//! what the worker's tracer wrote (NaNs, infinities and signed zeros included).

use crate::error::{ProtoError, Result};
use crate::hash::pixels_hash_continue;
use crate::messages::Compression;
use crate::messages::{PlaneEncoding, TileAovs};

/// Bytes of one pixel's depth on the wire.
pub const DEPTH_BYTES_PER_PIXEL: usize = 4;
/// Bytes of one pixel's normal on the wire.
pub const NORMAL_BYTES_PER_PIXEL: usize = 12;

/// Encodes one plane: `Lz4` if asked for and strictly smaller, else `Raw`.
pub fn encode_plane(bytes: Vec<u8>, compress: Compression) -> PlaneEncoding {
    if compress == Compression::Lz4 {
        let packed = lz4_flex::block::compress(&bytes);
        if packed.len() < bytes.len() {
            return PlaneEncoding::Lz4(packed);
        }
    }
    PlaneEncoding::Raw(bytes)
}

/// Decodes one plane to exactly `expected` bytes (take it from the rect,
/// never from the wire); errors otherwise.
pub fn decode_plane(enc: &PlaneEncoding, expected: usize) -> Result<Vec<u8>> {
    match enc {
        PlaneEncoding::Raw(bytes) => {
            if bytes.len() != expected {
                return Err(ProtoError::Pixels(format!("raw AOV plane is {} bytes, expected {expected}", bytes.len())));
            }
            Ok(bytes.clone())
        }
        PlaneEncoding::Lz4(packed) => {
            let mut out = vec![0u8; expected];
            // `out` is exactly the expected size, so lz4_flex cannot write more.
            let n = lz4_flex::block::decompress_into(packed, &mut out).map_err(|e| {
                ProtoError::Pixels(format!("lz4 AOV block does not decompress to {expected} bytes: {e}"))
            })?;
            if n != expected {
                return Err(ProtoError::Pixels(format!(
                    "lz4 AOV block decompressed to {n} bytes, expected {expected}"
                )));
            }
            Ok(out)
        }
    }
}

/// The decoded AOVs of one tile, row-major like its pixels.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AovPlanes {
    /// Distance to the primary hit (`+inf` on a miss).
    pub depth: Vec<f32>,
    /// Shading normal at the primary hit (zero on a miss).
    pub normal: Vec<[f32; 3]>,
}

impl TileAovs {
    /// Encodes a tile's depth and normal planes (equal lengths) as their raw bits.
    pub fn encode(depth: &[f32], normal: &[[f32; 3]], compress: Compression) -> TileAovs {
        assert_eq!(depth.len(), normal.len(), "one depth and one normal per pixel");
        let d: Vec<u8> = depth.iter().flat_map(|v| v.to_le_bytes()).collect();
        let n: Vec<u8> = normal.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let hash = pixels_hash_continue(pixels_hash_continue(crate::hash::FNV_OFFSET, &d), &n);
        TileAovs { depth: encode_plane(d, compress), normal: encode_plane(n, compress), hash }
    }

    /// Decodes the planes of a tile of `pixels` pixels (take it from the job's
    /// rect, never from the wire) and checks `hash`.
    pub fn decode(&self, pixels: usize) -> Result<AovPlanes> {
        let too_large = || ProtoError::Pixels(format!("{pixels} pixels of AOVs do not fit in memory"));
        let d = decode_plane(&self.depth, pixels.checked_mul(DEPTH_BYTES_PER_PIXEL).ok_or_else(too_large)?)?;
        let n = decode_plane(&self.normal, pixels.checked_mul(NORMAL_BYTES_PER_PIXEL).ok_or_else(too_large)?)?;
        let got = pixels_hash_continue(pixels_hash_continue(crate::hash::FNV_OFFSET, &d), &n);
        if got != self.hash {
            return Err(ProtoError::Pixels(format!(
                "AOV hash mismatch: sender said {:016x}, decoded {got:016x}",
                self.hash
            )));
        }
        let f = |q: &[u8]| f32::from_le_bytes([q[0], q[1], q[2], q[3]]);
        let depth = d.chunks_exact(4).map(f).collect();
        let normal = n.chunks_exact(12).map(|q| [f(&q[0..4]), f(&q[4..8]), f(&q[8..12])]).collect();
        Ok(AovPlanes { depth, normal })
    }

    /// Bytes the two planes occupy in the message (their payload).
    pub fn wire_len(&self) -> usize {
        self.depth.wire_len() + self.normal.wire_len()
    }
}
