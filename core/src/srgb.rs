//! Linear to sRGB8 through a table, so every path quantises identically.

use std::sync::OnceLock;

const STEPS: usize = 4096;

fn table() -> &'static [u8; STEPS + 1] {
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
    let c = if linear > 0.0 { linear.min(1.0) } else { 0.0 };
    table()[(c * STEPS as f32 + 0.5) as usize]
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
