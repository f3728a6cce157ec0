//! Linear to sRGB8 through a table, so every path quantises identically.

use crate::lanes::MAX_LANES;
use crate::lanes::{Real, V3};
use std::sync::OnceLock;

const STEPS: usize = 4096;

/// The sRGB8 code of each of the `STEPS + 1` steps of [0, 1].
pub(crate) fn table() -> &'static [u8; STEPS + 1] {
    static T: OnceLock<[u8; STEPS + 1]> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = [0u8; STEPS + 1];
        for (i, e) in t.iter_mut().enumerate() {
            let l = i as f64 / STEPS as f64;
            let s = if l <= 0.0031308 { 12.92 * l } else { 1.055 * l.powf(1.0 / 2.4) - 0.055 };
            *e = (s * 255.0 + 0.5).floor().clamp(0.0, 255.0) as u8;
        }
        t
    })
}

/// The sRGB8 code of a linear value (clamped to [0, 1]; NaN gives 0).
#[inline]
pub fn encode(linear: f32) -> u8 {
    encode_lanes(linear)[0]
}

/// [`encode`] of every lane (the first `F::LANES` entries): the clamp and
/// the table index in SIMD, one table read per lane.
#[inline(always)]
pub fn encode_lanes<F: Real>(linear: F) -> [u8; MAX_LANES] {
    let t = table();
    let zero = F::splat(0.0);
    let c = F::select(linear.gt(zero), linear.min(F::splat(1.0)), zero);
    // c is in [0, 1], so the index is in [0, STEPS] and the truncation exact.
    let idx = (c * F::splat(STEPS as f32) + F::splat(0.5)).trunc_i32();
    let mut out = [0u8; MAX_LANES];
    for (i, o) in out.iter_mut().enumerate().take(F::LANES) {
        *o = t[idx.lane_bits(i) as usize];
    }
    out
}

/// [`encode`] of each lane of a colour: the sRGB8 pixels of a packet.
#[inline(always)]
pub fn encode_rgb_lanes<F: Real>(c: &V3<F>) -> [[u8; 3]; MAX_LANES] {
    let (r, g, b) = (encode_lanes(c.x), encode_lanes(c.y), encode_lanes(c.z));
    let mut out = [[0u8; 3]; MAX_LANES];
    for (i, o) in out.iter_mut().enumerate().take(F::LANES) {
        *o = [r[i], g[i], b[i]];
    }
    out
}

/// The linear value of an sRGB8-encoded channel in [0, 1] (exact EOTF).
pub fn decode(s: f32) -> f32 {
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn ends_and_midpoint() {
        assert_eq!(super::encode(0.0), 0);
        assert_eq!(super::encode(1.0), 255);
        assert_eq!(super::encode(2.0), 255);
        assert_eq!(super::encode(f32::NAN), 0);
        assert_eq!(super::encode(-1.0), 0);
        assert!((super::encode(0.214) as i32 - 128).abs() <= 1);
    }
}
