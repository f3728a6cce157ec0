//! The running mean of an image's samples: the one place where samples are
//! added up and turned back into sRGB8, so every program that averages
//! samples (the single-machine render, the cluster's master) shows the same
//! pixels for the same samples, bit for bit.
//!
//! Each sample arrives as sRGB8 (what tiles are made of and what travels);
//! its linear value is added in `f32`, samples in order, and the mean is
//! encoded back by rounding in sRGB space (exactly: through the 255
//! boundaries between codes), so one sample, or many equal ones, give back
//! their own code. Quantising each sample before averaging costs at most
//! half a code of the mean.

use super::tile::Rgb8;
use std::sync::OnceLock;

/// The exact linear value of each sRGB8 code.
fn decode_table() -> &'static [f32; 256] {
    static T: OnceLock<[f32; 256]> = OnceLock::new();
    T.get_or_init(|| std::array::from_fn(|c| eotf(c as f64 / 255.0) as f32))
}

/// `bounds[c]`: the linear value halfway (in sRGB) between codes `c` and
/// `c + 1`; a mean below it encodes to at most `c`.
fn bounds_table() -> &'static [f32; 255] {
    static T: OnceLock<[f32; 255]> = OnceLock::new();
    T.get_or_init(|| std::array::from_fn(|c| eotf((c as f64 + 0.5) / 255.0) as f32))
}

/// Steps of the coarse table that [`encode_mean`] starts from.
const GUESS_STEPS: usize = 1024;

/// For each of `GUESS_STEPS` equal steps of [0, 1], the code of its low end.
fn guess_table() -> &'static [u8; GUESS_STEPS] {
    static T: OnceLock<[u8; GUESS_STEPS]> = OnceLock::new();
    T.get_or_init(|| std::array::from_fn(|i| exact_code(i as f32 / GUESS_STEPS as f32)))
}

fn eotf(s: f64) -> f64 {
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// The code whose interval of [`bounds_table`] holds `linear`, by search.
fn exact_code(linear: f32) -> u8 {
    bounds_table().partition_point(|&b| b <= linear) as u8
}

/// The sRGB8 code of a linear mean: the code whose sRGB value is nearest
/// (ties up), clamped to [0, 255]; NaN gives 0. Equal to
/// `round(255 * oetf(linear))` up to the rounding of the boundaries to `f32`.
#[inline]
pub fn encode_mean(linear: f32) -> u8 {
    let bounds = bounds_table();
    if linear.is_nan() || linear <= 0.0 {
        return 0;
    }
    let i = ((linear.min(1.0) * GUESS_STEPS as f32) as usize).min(GUESS_STEPS - 1);
    // The guess is the code of the step's low end: at most a few codes low.
    let mut c = guess_table()[i] as usize;
    while c < 255 && linear >= bounds[c] {
        c += 1;
    }
    c as u8
}

/// The sum of an image's samples so far, per pixel and channel (linear).
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulator {
    sum: Vec<[f32; 3]>,
    samples: u32,
}

impl Accumulator {
    /// An empty accumulator for images of `pixels` pixels.
    pub fn new(pixels: usize) -> Accumulator {
        Accumulator { sum: vec![[0.0; 3]; pixels], samples: 0 }
    }

    /// Samples added since the last [`Accumulator::clear`].
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.sum.fill([0.0; 3]);
        self.samples = 0;
    }

    /// Adds one sample of every pixel.
    ///
    /// # Panics
    /// If `pixels` is not as long as the accumulator's image: a caller bug.
    pub fn add(&mut self, pixels: &[Rgb8]) {
        assert_eq!(pixels.len(), self.sum.len(), "sample image size");
        let d = decode_table();
        for (s, p) in self.sum.iter_mut().zip(pixels) {
            s[0] += d[p[0] as usize];
            s[1] += d[p[1] as usize];
            s[2] += d[p[2] as usize];
        }
        self.samples += 1;
    }

    /// Writes the mean of the samples so far as sRGB8 into `out` (resized to
    /// the image); all black before the first sample.
    pub fn mean_into(&self, out: &mut Vec<Rgb8>) {
        out.resize(self.sum.len(), [0; 3]);
        let n = self.samples.max(1) as f32;
        for (o, s) in out.iter_mut().zip(&self.sum) {
            *o = [encode_mean(s[0] / n), encode_mean(s[1] / n), encode_mean(s[2] / n)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_sample_or_many_equal_ones_give_back_their_codes() {
        let px: Vec<Rgb8> = (0..256).map(|c| [c as u8, 255 - c as u8, (c * 7 % 256) as u8]).collect();
        let mut acc = Accumulator::new(px.len());
        let mut out = Vec::new();
        for n in 1..=70 {
            acc.add(&px);
            if [1, 2, 3, 7, 64, 70].contains(&n) {
                acc.mean_into(&mut out);
                assert_eq!(out, px, "after {n} equal samples");
            }
        }
    }

    #[test]
    fn the_mean_is_taken_in_linear_light() {
        // Black and white average to linear 0.5: sRGB code 188, not 128.
        let mut acc = Accumulator::new(1);
        acc.add(&[[0, 0, 0]]);
        acc.add(&[[255, 255, 255]]);
        let mut out = Vec::new();
        acc.mean_into(&mut out);
        assert_eq!(out, vec![[188, 188, 188]]);
        acc.clear();
        assert_eq!(acc.samples(), 0);
        acc.add(&[[10, 20, 30]]);
        acc.mean_into(&mut out);
        assert_eq!(out, vec![[10, 20, 30]]);
    }

    #[test]
    fn encoding_rounds_to_the_nearest_srgb_code() {
        for i in 0..=10_000 {
            let l = i as f32 / 10_000.0;
            let s = if l <= 0.0031308 { 12.92 * l as f64 } else { 1.055 * (l as f64).powf(1.0 / 2.4) - 0.055 };
            let want = (s * 255.0).round();
            let got = encode_mean(l) as f64;
            // Off by one only where the value sits on a boundary.
            assert!(got == want || ((s * 255.0).fract() - 0.5).abs() < 1e-4, "{l}: {got} vs {want}");
        }
        assert_eq!(encode_mean(f32::NAN), 0);
        assert_eq!(encode_mean(-1.0), 0);
        assert_eq!(encode_mean(2.0), 255);
    }
}
