//! Texture sampling: bilinear with wrap-around addressing, one texel at a
//! time ([`Texture::sample_bilinear`], the reference) or for a vector of
//! lanes at once ([`sample_lanes`], what the packet shader runs).

use crate::lanes::{Mask, Real, V3};
use crate::scene::Texture;
use crate::shade::MAX_LANES;
use glam::Vec3;

/// A lane of [`sample_lanes`] with no texture: its colour is white.
pub(crate) const NO_TEXTURE: u32 = u32::MAX;

/// Per lane `i`, the colour of texture `tex[i]` (an index into `textures`,
/// or [`NO_TEXTURE`]: white) at `(u[i], v[i])`: bit for bit what
/// [`Texture::sample_bilinear`] gives, for every lane width.
///
/// The wrap and the filter weights run in SIMD: the scalar form's
/// `rem_euclid(1.0)` is a call to `fmodf` per coordinate, which a profile of
/// the textured terrain put at a fifth of its shading. `x - floor(x)` is the
/// same number: both are the one rounding of the same exact value (for
/// integers the scalar form may give -0.0 where this gives +0.0, and every
/// later use maps the two to the same result). Only the four texel loads per
/// lane stay scalar.
#[inline(always)]
pub(crate) fn sample_lanes<F: Real>(textures: &[Texture], tex: &[u32; MAX_LANES], u: F, v: F) -> V3<F> {
    let zero = F::splat(0.0);
    let one = F::splat(1.0);
    let (mut w, mut h) = ([1.0f32; MAX_LANES], [1.0f32; MAX_LANES]);
    let (mut white, mut black) = (0u32, 0u32);
    for i in 0..F::LANES {
        match textures.get(tex[i] as usize) {
            None => white |= 1 << i,
            Some(t) if t.texels.is_empty() || !(u.lane(i).is_finite() && v.lane(i).is_finite()) => black |= 1 << i,
            Some(t) => (w[i], h[i]) = (t.width as i64 as f32, t.height as i64 as f32),
        }
    }
    let skip = F::M::from_bits(white | black);
    // Finite stand-ins where the lane's result is fixed, so no NaN reaches the indices.
    let (u, v) = (F::select(skip, zero, u), F::select(skip, zero, v));
    let (wf, hf) = (F::load(&w), F::load(&h));
    let x = (u - u.floor()) * wf - F::splat(0.5);
    let y = (one - (v - v.floor())) * hf - F::splat(0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    // Texel (corner c, channel k) of lane i at texels[c * 3 + k][i].
    let mut texels = [[0.0f32; MAX_LANES]; 12];
    let fixed = white | black;
    for i in 0..F::LANES {
        if fixed >> i & 1 != 0 {
            continue;
        }
        let t = &textures[tex[i] as usize];
        let (tw, th) = (t.width as i64, t.height as i64);
        let (xi, yi) = (x0.lane(i) as i64, y0.lane(i) as i64);
        for (c, (dx, dy)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
            let texel = t.texels[((yi + dy).rem_euclid(th) * tw + (xi + dx).rem_euclid(tw)) as usize];
            for k in 0..3 {
                texels[c * 3 + k][i] = texel[k];
            }
        }
    }
    let top = corner(&texels, 0).scale(one - fx).add(corner(&texels, 1).scale(fx));
    let bottom = corner(&texels, 2).scale(one - fx).add(corner(&texels, 3).scale(fx));
    let c = top.scale(one - fy).add(bottom.scale(fy));
    let c = V3::select(F::M::from_bits(black), V3::splat(Vec3::ZERO), c);
    V3::select(F::M::from_bits(white), V3::splat(Vec3::ONE), c)
}

/// Corner `c`'s texels of every lane, as [`sample_lanes`] stores them.
#[inline(always)]
fn corner<F: Real>(texels: &[[f32; MAX_LANES]; 12], c: usize) -> V3<F> {
    V3::new(F::load(&texels[c * 3]), F::load(&texels[c * 3 + 1]), F::load(&texels[c * 3 + 2]))
}

impl Texture {
    /// The bilinearly filtered colour at texture coordinates (u, v), wrapping
    /// in both directions; v = 0 is the bottom row (OBJ convention). Non-finite
    /// coordinates give black.
    pub fn sample_bilinear(&self, u: f32, v: f32) -> Vec3 {
        if !(u.is_finite() && v.is_finite()) || self.texels.is_empty() {
            return Vec3::ZERO;
        }
        let (w, h) = (self.width as i64, self.height as i64);
        // Reduce first so huge coordinates keep their fraction.
        let x = u.rem_euclid(1.0) * w as f32 - 0.5;
        let y = (1.0 - v.rem_euclid(1.0)) * h as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let at = |xi: i64, yi: i64| {
            let t = self.texels[(yi.rem_euclid(h) * w + xi.rem_euclid(w)) as usize];
            Vec3::from(t)
        };
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Texture {
        Texture { name: "c".into(), width: 2, height: 2, texels: vec![[1.0; 3], [0.0; 3], [0.0; 3], [1.0; 3]] }
    }

    #[test]
    fn texel_centres_and_wrap() {
        let t = checker();
        // Texel (0, 0) is the top-left: u = 0.25, v = 0.75.
        assert_eq!(t.sample_bilinear(0.25, 0.75), Vec3::ONE);
        assert_eq!(t.sample_bilinear(0.75, 0.75), Vec3::ZERO);
        assert_eq!(t.sample_bilinear(1.25, -0.25), Vec3::ONE);
        let mid = t.sample_bilinear(0.5, 0.75);
        assert!((mid - Vec3::splat(0.5)).length() < 1e-6);
        assert_eq!(t.sample_bilinear(f32::NAN, 0.0), Vec3::ZERO);
    }

    fn ramp(width: u32, height: u32) -> Texture {
        let texels =
            (0..width * height).map(|i| [i as f32 / 7.0, (i * i) as f32 * 0.013, 1.0 / (i + 1) as f32]).collect();
        Texture { name: "r".into(), width, height, texels }
    }

    /// (texture, u, v) cases: awkward coordinates on every texture, then random ones.
    fn cases(textures: usize) -> Vec<(u32, f32, f32)> {
        use rand::{Rng, SeedableRng};
        let edges = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            1e-10,
            -1e-10,
            0.99999994,
            -0.99999994,
            1e30,
            -1e30,
            8388607.5,
            -8388607.5,
            16777217.0,
            -7.25,
            123.456,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        let mut out = Vec::new();
        for t in (0..textures as u32).chain([NO_TEXTURE]) {
            for &u in &edges {
                for &v in &edges {
                    out.push((t, u, v));
                }
            }
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for _ in 0..4000 {
            let scale = [1.0, 10.0, 1e4][rng.gen_range(0..3)];
            out.push((rng.gen_range(0..textures as u32), rng.gen_range(-scale..scale), rng.gen_range(-scale..scale)));
        }
        out
    }

    fn expected(textures: &[Texture], (t, u, v): (u32, f32, f32)) -> [u32; 3] {
        let c = if t == NO_TEXTURE { Vec3::ONE } else { textures[t as usize].sample_bilinear(u, v) };
        c.to_array().map(f32::to_bits)
    }

    /// Runs `sample_lanes::<F>` over `cases` in chunks of its width; lane results as bits.
    #[inline(always)]
    fn run<F: Real>(textures: &[Texture], cases: &[(u32, f32, f32)]) -> Vec<[u32; 3]> {
        let mut out = Vec::new();
        for chunk in cases.chunks(F::LANES) {
            let mut tex = [NO_TEXTURE; MAX_LANES];
            let (mut u, mut v) = ([0.0f32; MAX_LANES], [0.0f32; MAX_LANES]);
            for (i, &(t, a, b)) in chunk.iter().enumerate() {
                (tex[i], u[i], v[i]) = (t, a, b);
            }
            let c = sample_lanes::<F>(textures, &tex, F::load(&u), F::load(&v));
            out.extend((0..chunk.len()).map(|i| c.lane(i).to_array().map(f32::to_bits)));
        }
        out
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "sse4.1")]
    fn run_sse(textures: &[Texture], cases: &[(u32, f32, f32)]) -> Vec<[u32; 3]> {
        run::<crate::simd::sse::F32x4>(textures, cases)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(textures: &[Texture], cases: &[(u32, f32, f32)]) -> Vec<[u32; 3]> {
        run::<crate::simd::avx2::F32x8>(textures, cases)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn run_avx512(textures: &[Texture], cases: &[(u32, f32, f32)]) -> Vec<[u32; 3]> {
        run::<crate::simd::avx512::F32x16>(textures, cases)
    }

    #[test]
    fn every_lane_width_samples_exactly_as_the_scalar_sampler() {
        let empty = Texture { name: "e".into(), width: 1, height: 1, texels: Vec::new() };
        let textures = vec![checker(), ramp(3, 5), ramp(7, 2), ramp(1, 1), empty];
        let cases = cases(textures.len());
        let want: Vec<[u32; 3]> = cases.iter().map(|&c| expected(&textures, c)).collect();
        let check = |name: &str, got: Vec<[u32; 3]>| {
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_eq!(g, w, "{name}: case {:?}", cases[i]);
            }
        };
        check("f32", run::<f32>(&textures, &cases));
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY (each call): the instruction set was detected just before.
            if is_x86_feature_detected!("sse4.1") {
                check("sse4.1", unsafe { run_sse(&textures, &cases) });
            }
            if is_x86_feature_detected!("avx2") {
                check("avx2", unsafe { run_avx2(&textures, &cases) });
            }
            if is_x86_feature_detected!("avx512f") {
                check("avx512f", unsafe { run_avx512(&textures, &cases) });
            }
        }
    }
}
