//! Tile pixel encoding: choose between unchanged, LZ4 and raw on the
//! sending side; validate lengths exactly on the receiving side.

use crate::error::{ProtoError, Result};
use crate::hash::pixels_hash;
use crate::messages::{Compression, PixelEncoding, TileResult};

/// Encodes a tile's RGB8 pixels.
///
/// * `Unchanged` if `allow_unchanged` and `previous` holds exactly these bytes;
/// * else `Lz4` if `compress` is [`Compression::Lz4`] and the compressed
///   block is strictly smaller than the raw bytes;
/// * else `Raw` (compression did not pay, or was not asked for).
pub fn encode_pixels(
    rgb: &[u8],
    previous: Option<&[u8]>,
    allow_unchanged: bool,
    compress: Compression,
) -> PixelEncoding {
    if allow_unchanged && previous == Some(rgb) {
        return PixelEncoding::Unchanged;
    }
    if compress == Compression::Lz4 {
        let packed = lz4_flex::block::compress(rgb);
        if packed.len() < rgb.len() {
            return PixelEncoding::Lz4(packed);
        }
    }
    PixelEncoding::Raw(rgb.to_vec())
}

/// Decodes into `out`, whose length is the expected raw length (take it from
/// [`crate::TileRect::rgb_len`], never from the wire). Errors unless the
/// encoding yields exactly `out.len()` bytes; `Unchanged` needs `previous`
/// of that length. On error `out`'s contents are unspecified.
pub fn decode_pixels_into(enc: &PixelEncoding, out: &mut [u8], previous: Option<&[u8]>) -> Result<()> {
    let expected = out.len();
    match enc {
        PixelEncoding::Raw(bytes) => {
            if bytes.len() != expected {
                return Err(ProtoError::Pixels(format!("raw pixels are {} bytes, expected {expected}", bytes.len())));
            }
            out.copy_from_slice(bytes);
        }
        PixelEncoding::Lz4(packed) => {
            // `out` is exactly the expected size, so lz4_flex can never write
            // (or allocate) more than that, whatever the block claims.
            let n = lz4_flex::block::decompress_into(packed, out)
                .map_err(|e| ProtoError::Pixels(format!("lz4 block does not decompress to {expected} bytes: {e}")))?;
            if n != expected {
                return Err(ProtoError::Pixels(format!("lz4 block decompressed to {n} bytes, expected {expected}")));
            }
        }
        PixelEncoding::Unchanged => match previous {
            Some(prev) if prev.len() == expected => out.copy_from_slice(prev),
            Some(prev) => {
                return Err(ProtoError::Pixels(format!(
                    "unchanged tile but previous pixels are {} bytes, expected {expected}",
                    prev.len()
                )))
            }
            None => return Err(ProtoError::Pixels("unchanged tile but no previous pixels to reuse".into())),
        },
    }
    Ok(())
}

/// Decodes to a new buffer of exactly `expected_len` bytes; see [`decode_pixels_into`].
pub fn decode_pixels(enc: &PixelEncoding, expected_len: usize, previous: Option<&[u8]>) -> Result<Vec<u8>> {
    // Raw: check before allocating, so a bogus expected_len costs nothing.
    if let PixelEncoding::Raw(bytes) = enc {
        if bytes.len() != expected_len {
            return Err(ProtoError::Pixels(format!("raw pixels are {} bytes, expected {expected_len}", bytes.len())));
        }
        return Ok(bytes.clone());
    }
    let mut out = vec![0u8; expected_len];
    decode_pixels_into(enc, &mut out, previous)?;
    Ok(out)
}

impl TileResult {
    /// Decodes into `out` (exactly `rect.rgb_len()` bytes) and checks
    /// `pixels_hash`: the master's one-call way to accept a result.
    pub fn decode_into(&self, out: &mut [u8], previous: Option<&[u8]>) -> Result<()> {
        let expected =
            self.rect.rgb_len().ok_or_else(|| ProtoError::Pixels(format!("rect {:?} is too large", self.rect)))?;
        if out.len() != expected {
            return Err(ProtoError::Pixels(format!("output buffer is {} bytes, rect needs {expected}", out.len())));
        }
        decode_pixels_into(&self.encoding, out, previous)?;
        let got = pixels_hash(out);
        if got != self.pixels_hash {
            return Err(ProtoError::Pixels(format!(
                "pixel hash mismatch: sender said {:016x}, decoded {got:016x}",
                self.pixels_hash
            )));
        }
        Ok(())
    }
}
