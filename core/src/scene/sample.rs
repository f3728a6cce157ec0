//! Where in its pixel each sample's primary ray goes.
//!
//! Sample 0 goes through the pixel centre, so a one-sample image is the
//! plain one. Sample `s >= 1` of pixel (x, y) is point `s` of the R2
//! sequence (Roberts 2018: `s * (1/g, 1/g^2)` modulo 1, `g` the plastic
//! number), shifted modulo 1 by a per-pixel offset hashed from (x, y) (a
//! Cranley-Patterson rotation), so neighbouring pixels do not share their
//! error pattern. Everything is 32-bit integer arithmetic on fixed-point
//! fractions, so every machine, thread and trace mode places sample `s` of a
//! pixel at the same offset, bit for bit.

/// `1/g` and `1/g^2` of the R2 sequence as 0.32 fixed-point fractions.
const R2: [u32; 2] = [3_242_174_889, 2_447_445_413];

/// A 32-bit integer hash with good avalanche (Wellons' "lowbias32").
#[inline(always)]
fn mix(mut v: u32) -> u32 {
    v ^= v >> 16;
    v = v.wrapping_mul(0x7feb_352d);
    v ^= v >> 15;
    v = v.wrapping_mul(0x846c_a68b);
    v ^ (v >> 16)
}

/// The offset of sample `sample` of pixel (`x`, `y`) from the pixel's
/// top-left corner, in pixels: (0.5, 0.5) for sample 0, otherwise each
/// coordinate in [0, 1) (a multiple of 2^-24, so exact in `f32`).
#[inline(always)]
pub fn subpixel_offset(x: u32, y: u32, sample: u32) -> (f32, f32) {
    if sample == 0 {
        return (0.5, 0.5);
    }
    let h = mix(x.wrapping_mul(0x9e37_79b9) ^ mix(y.wrapping_add(0x632b_e5ab)));
    let rot = [h, mix(h ^ 0x5bd1_e995)];
    let frac = |k: usize| (rot[k].wrapping_add(sample.wrapping_mul(R2[k])) >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
    (frac(0), frac(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_zero_is_the_centre_and_others_stay_inside_the_pixel() {
        assert_eq!(subpixel_offset(7, 3, 0), (0.5, 0.5));
        for s in 1..200 {
            let (ox, oy) = subpixel_offset(s * 13, s * 7, s);
            assert!((0.0..1.0).contains(&ox) && (0.0..1.0).contains(&oy), "{s}: {ox} {oy}");
        }
    }

    #[test]
    fn samples_of_a_pixel_cover_it_evenly_and_pixels_differ() {
        // 64 samples of one pixel: every cell of a 4x4 grid holds 2 to 6 of
        // them (uniform would be 4), which random points would often miss.
        for (x, y) in [(0, 0), (511, 3), (100, 200)] {
            let mut cells = [0u32; 16];
            for s in 0..64 {
                let (ox, oy) = subpixel_offset(x, y, s);
                cells[(oy * 4.0) as usize * 4 + (ox * 4.0) as usize] += 1;
            }
            assert!(cells.iter().all(|&c| (2..=6).contains(&c)), "pixel ({x}, {y}): {cells:?}");
        }
        // Neighbours are rotated differently.
        assert_ne!(subpixel_offset(10, 10, 1), subpixel_offset(11, 10, 1));
        assert_ne!(subpixel_offset(10, 10, 1), subpixel_offset(10, 11, 1));
    }
}
