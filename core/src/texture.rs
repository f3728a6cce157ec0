//! Texture sampling: bilinear with wrap-around addressing, one texel at a
//! time ([`Texture::sample_bilinear`], the reference) or for a vector of
//! lanes at once ([`sample_lanes`], what the packet shader runs), on the
//! trace-time texel store [`PackedTexture`].

use crate::lanes::{Mask, Real, V3};
use crate::scene::Texture;
use crate::shade::MAX_LANES;
use glam::Vec3;
use std::collections::HashMap;

/// A texture as the renderer keeps it: the same texels as the scene's
/// [`Texture`], stored compactly where that loses nothing.
///
/// Shading fetches four texels per lane at scattered places (a minified
/// texture: every pixel lands somewhere else), so texel memory is cache
/// misses; a profile of the textured terrain put a sixth of its shaded frame
/// on them. Nearly every texture comes from 8-bit images, whose channels take
/// at most 256 distinct values: those are kept as one byte per channel into a
/// 256-entry table of the exact `f32` values (4 bytes per texel against 12),
/// so every fetch returns the very value the scene held.
#[derive(Clone, Debug)]
pub struct PackedTexture {
    /// Name (usually the file), for diagnostics only.
    pub name: String,
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    texels: Texels,
}

#[derive(Clone, Debug)]
enum Texels {
    /// Channel codes into `values`: RGB and a pad byte, so a texel is one 4-byte load.
    Table { values: Box<[f32; 256]>, codes: Vec<[u8; 4]> },
    /// More than 256 distinct channel values: the texels as given.
    Full(Vec<[f32; 3]>),
}

impl PackedTexture {
    /// The texels of `t`, in the compact form when it is exact.
    pub fn new(t: &Texture) -> PackedTexture {
        let mut code: HashMap<u32, u8> = HashMap::new();
        let mut values = Box::new([0.0f32; 256]);
        let fits = t.texels.iter().flatten().all(|c| {
            let n = code.len();
            match code.get(&c.to_bits()) {
                Some(_) => true,
                None if n < 256 => {
                    code.insert(c.to_bits(), n as u8);
                    values[n] = *c;
                    true
                }
                None => false,
            }
        });
        let texels = if fits {
            let codes = t.texels.iter().map(|p| {
                let [r, g, b] = p.map(|c| code[&c.to_bits()]);
                [r, g, b, 0]
            });
            Texels::Table { values, codes: codes.collect() }
        } else {
            Texels::Full(t.texels.clone())
        };
        PackedTexture { name: t.name.clone(), width: t.width, height: t.height, texels }
    }

    /// Whether the texels are in the one-byte-per-channel form.
    pub fn is_compact(&self) -> bool {
        matches!(self.texels, Texels::Table { .. })
    }

    /// Bytes of texel storage.
    pub fn bytes(&self) -> usize {
        match &self.texels {
            Texels::Table { values, codes } => std::mem::size_of_val(values.as_slice()) + codes.len() * 4,
            Texels::Full(t) => std::mem::size_of_val(t.as_slice()),
        }
    }

    fn len(&self) -> usize {
        match &self.texels {
            Texels::Table { codes, .. } => codes.len(),
            Texels::Full(t) => t.len(),
        }
    }

    /// Texel `i` (row-major from the top row), exactly as the scene's texture holds it.
    #[inline(always)]
    pub fn texel(&self, i: usize) -> [f32; 3] {
        match &self.texels {
            Texels::Table { values, codes } => {
                let c = codes[i];
                [values[c[0] as usize], values[c[1] as usize], values[c[2] as usize]]
            }
            Texels::Full(t) => t[i],
        }
    }

    /// [`Texture::sample_bilinear`] of the texture this was made from.
    pub fn sample_bilinear(&self, u: f32, v: f32) -> Vec3 {
        bilinear(self.width, self.height, self.len(), |i| self.texel(i), u, v)
    }
}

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
pub(crate) fn sample_lanes<F: Real>(textures: &[PackedTexture], tex: &[u32; MAX_LANES], u: F, v: F) -> V3<F> {
    let zero = F::splat(0.0);
    let one = F::splat(1.0);
    let (mut w, mut h) = ([1.0f32; MAX_LANES], [1.0f32; MAX_LANES]);
    let (mut white, mut black) = (0u32, 0u32);
    for i in 0..F::LANES {
        match textures.get(tex[i] as usize) {
            None => white |= 1 << i,
            Some(t) if t.len() == 0 || !(u.lane(i).is_finite() && v.lane(i).is_finite()) => black |= 1 << i,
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
            let texel = t.texel(wrapped_index(tw, th, xi + dx, yi + dy));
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
        bilinear(self.width, self.height, self.texels.len(), |i| self.texels[i], u, v)
    }
}

/// The scalar bilinear filter over `len` texels fetched by `texel`.
#[inline(always)]
fn bilinear(width: u32, height: u32, len: usize, texel: impl Fn(usize) -> [f32; 3], u: f32, v: f32) -> Vec3 {
    if !(u.is_finite() && v.is_finite()) || len == 0 {
        return Vec3::ZERO;
    }
    let (w, h) = (width as i64, height as i64);
    // Reduce first so huge coordinates keep their fraction.
    let x = u.rem_euclid(1.0) * w as f32 - 0.5;
    let y = (1.0 - v.rem_euclid(1.0)) * h as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let at = |xi: i64, yi: i64| Vec3::from(texel(wrapped_index(w, h, xi, yi)));
    let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
    let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// The row-major index of texel (xi, yi) of a `w` x `h` texture, wrapped
/// into it: the one addressing rule of both samplers.
#[inline(always)]
fn wrapped_index(w: i64, h: i64, xi: i64, yi: i64) -> usize {
    (yi.rem_euclid(h) * w + xi.rem_euclid(w)) as usize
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
    fn run<F: Real>(textures: &[PackedTexture], cases: &[(u32, f32, f32)]) -> Vec<[u32; 3]> {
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
    fn run_sse(textures: &[PackedTexture], cases: &[(u32, f32, f32)]) -> Vec<[u32; 3]> {
        run::<crate::simd::sse::F32x4>(textures, cases)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(textures: &[PackedTexture], cases: &[(u32, f32, f32)]) -> Vec<[u32; 3]> {
        run::<crate::simd::avx2::F32x8>(textures, cases)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn run_avx512(textures: &[PackedTexture], cases: &[(u32, f32, f32)]) -> Vec<[u32; 3]> {
        run::<crate::simd::avx512::F32x16>(textures, cases)
    }

    #[test]
    fn every_lane_width_samples_exactly_as_the_scalar_sampler() {
        let empty = Texture { name: "e".into(), width: 1, height: 1, texels: Vec::new() };
        let textures = vec![checker(), ramp(3, 5), ramp(7, 2), ramp(1, 1), empty, ramp(20, 20)];
        let packed: Vec<PackedTexture> = textures.iter().map(PackedTexture::new).collect();
        // The small ones fit the byte table; 400 distinct values do not.
        assert!(packed[..5].iter().all(PackedTexture::is_compact) && !packed[5].is_compact());
        assert!(packed[1].bytes() < std::mem::size_of_val(textures[1].texels.as_slice()) + 1024);
        let cases = cases(textures.len());
        let want: Vec<[u32; 3]> = cases.iter().map(|&c| expected(&textures, c)).collect();
        let check = |name: &str, got: Vec<[u32; 3]>| {
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_eq!(g, w, "{name}: case {:?}", cases[i]);
            }
        };
        check("f32", run::<f32>(&packed, &cases));
        let scalar: Vec<[u32; 3]> = cases
            .iter()
            .map(|&(t, u, v)| packed.get(t as usize).map_or(Vec3::ONE, |p| p.sample_bilinear(u, v)))
            .map(|c| c.to_array().map(f32::to_bits))
            .collect();
        check("packed scalar", scalar);
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY (each call): the instruction set was detected just before.
            if is_x86_feature_detected!("sse4.1") {
                check("sse4.1", unsafe { run_sse(&packed, &cases) });
            }
            if is_x86_feature_detected!("avx2") {
                check("avx2", unsafe { run_avx2(&packed, &cases) });
            }
            if is_x86_feature_detected!("avx512f") {
                check("avx512f", unsafe { run_avx512(&packed, &cases) });
            }
        }
    }
}
