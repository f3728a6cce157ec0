//! Texture sampling at lane width: per lane, the mip level from the pixel's
//! footprint and a bilinear lookup with wrap-around addressing
//! ([`sample_lanes`], what the packet shader runs), on the scene's texel
//! store [`PackedTexture`]. For a zero footprint it gives bit for bit what
//! the scalar reference [`crate::scene::Texture::sample_bilinear`] gives.

use crate::lanes::{Mask, Real, MAX_LANES, V3};
use crate::scene::texels::{wrapped_index, PackedTexture, MAX_LEVELS};
use glam::Vec3;

impl PackedTexture {
    /// The filtered colour at (u, v) for a pixel whose footprint is
    /// `uv_width` wide in texture coordinates: exactly one lane of
    /// [`sample_lanes`] (see there for the level rule).
    pub fn sample(&self, u: f32, v: f32, uv_width: f32) -> Vec3 {
        let textures = std::slice::from_ref(self);
        let mut tex = [NO_TEXTURE; MAX_LANES];
        tex[0] = 0;
        sample_lanes::<f32>(textures, &tex, u, v, uv_width).lane(0)
    }
}

/// A lane of [`sample_lanes`] with no texture: its colour is white.
pub(crate) const NO_TEXTURE: u32 = u32::MAX;

/// Per lane, the mip level for a footprint `texels` wide at level 0 of a
/// `w` x `h` texture, and that level's size: the level is `floor(log2)` of
/// the footprint (0 below 2 texels, and for NaN), clamped to the chain
/// (level `k` exists while `max(w, h) >= 2^k`), and its size is
/// `max(1, floor(w / 2^k))` by `max(1, floor(h / 2^k))`, as
/// [`PackedTexture::new`] halves them. Counted by comparisons, so every lane
/// width gets the same level from the same number, and in SIMD, so no lane
/// waits on a texture's level table.
#[inline(always)]
fn level_of<F: Real>(texels: F, w: F, h: F) -> (F, F, F) {
    let (zero, one) = (F::splat(0.0), F::splat(1.0));
    let largest = w.max(h);
    let (mut level, mut lw, mut lh) = (zero, w, h);
    for k in 1..MAX_LEVELS as i32 {
        let size = F::splat(2f32.powi(k));
        let deeper = texels.ge(size).and(largest.ge(size));
        if !deeper.any() {
            // Footprints only fall short of larger powers too.
            break;
        }
        let inv = F::splat(2f32.powi(-k));
        level = level + F::select(deeper, one, zero);
        lw = F::select(deeper, (w * inv).floor().max(one), lw);
        lh = F::select(deeper, (h * inv).floor().max(one), lh);
    }
    (level, lw, lh)
}

/// Per lane `i`, the colour of texture `tex[i]` (an index into `textures`,
/// or [`NO_TEXTURE`]: white) at `(u[i], v[i])`, for a pixel footprint
/// `uv_width[i]` wide in texture coordinates (1 = the whole texture): the
/// same bits for every lane width.
///
/// The level is `floor(log2(uv_width * sqrt(width * height)))` of level 0's
/// size (the footprint in level-0 texels; level 0 below two texels),
/// clamped to the chain; the level is sampled bilinearly. So a footprint of
/// zero (or NaN) samples level 0, bit for bit what
/// [`crate::scene::Texture::sample_bilinear`] gives.
///
/// The wrap and the filter weights run in SIMD: the scalar form's
/// `rem_euclid(1.0)` is a call to `fmodf` per coordinate, which a profile of
/// the textured terrain put at a fifth of its shading. `x - floor(x)` is the
/// same number: both are the one rounding of the same exact value (for
/// integers the scalar form may give -0.0 where this gives +0.0, and every
/// later use maps the two to the same result). Only the four texel loads per
/// lane stay scalar.
#[inline(always)]
pub(crate) fn sample_lanes<F: Real>(
    textures: &[PackedTexture],
    tex: &[u32; MAX_LANES],
    u: F,
    v: F,
    uv_width: F,
) -> V3<F> {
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
    let (w0, h0) = (F::load(&w), F::load(&h));
    let (level, wf, hf) = level_of((w0 * h0).sqrt() * uv_width, w0, h0);
    let fixed = white | black;
    let skip = F::M::from_bits(fixed);
    // Finite stand-ins where the lane's result is fixed, so no NaN reaches the indices.
    let (u, v) = (F::select(skip, zero, u), F::select(skip, zero, v));
    let x = (u - u.floor()) * wf - F::splat(0.5);
    let y = (one - (v - v.floor())) * hf - F::splat(0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    // Texel (corner c, channel k) of lane i at texels[c * 3 + k][i].
    let mut texels = [[0.0f32; MAX_LANES]; 12];
    for i in 0..F::LANES {
        if fixed >> i & 1 != 0 {
            continue;
        }
        let l = &textures[tex[i] as usize].levels[level.lane(i) as usize];
        let (tw, th) = (l.width as i64, l.height as i64);
        let (xi, yi) = (x0.lane(i) as i64, y0.lane(i) as i64);
        for (c, (dx, dy)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
            let texel = l.texels.get(wrapped_index(tw, th, xi + dx, yi + dy));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{dispatch, Isa, LaneKernel};
    use crate::scene::texels::{downsample, wrap};
    use crate::scene::Texture;

    fn checker() -> Texture {
        Texture { name: "c".into(), width: 2, height: 2, texels: vec![[1.0; 3], [0.0; 3], [0.0; 3], [1.0; 3]] }
    }

    #[test]
    fn wrap_is_rem_euclid_everywhere() {
        for n in [1i64, 2, 3, 7, 64, 1000, 1 << 31, i64::MAX] {
            let edges = [-n, -n - 1, n - 1, n, n.saturating_add(1), n.saturating_mul(2), i64::MIN, i64::MAX];
            for i in (-3 * n.min(50)..3 * n.min(50)).chain(edges) {
                assert_eq!(wrap(i, n), i.rem_euclid(n), "wrap({i}, {n})");
            }
        }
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

    /// (texture, u, v, footprint) cases: awkward coordinates on every
    /// texture at level 0, then random ones at random footprints.
    fn cases(textures: usize) -> Vec<(u32, f32, f32, f32)> {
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
                    out.push((t, u, v, 0.0));
                }
            }
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let footprints = [0.0, 1e-3, 0.05, 0.1, 0.26, 0.5, 1.0, 40.0, -1.0, f32::NAN, f32::INFINITY];
        for _ in 0..4000 {
            let scale = [1.0, 10.0, 1e4][rng.gen_range(0..3)];
            let (u, v) = (rng.gen_range(-scale..scale), rng.gen_range(-scale..scale));
            let footprint = if rng.gen_bool(0.5) { footprints[rng.gen_range(0..footprints.len())] } else { rng.gen() };
            out.push((rng.gen_range(0..textures as u32), u, v, footprint));
        }
        out
    }

    /// Level 0 is the scene's texture exactly; a smaller level is what the
    /// one-lane sampler gives (its contents are checked on their own below).
    fn expected(textures: &[Texture], packed: &[PackedTexture], (t, u, v, f): (u32, f32, f32, f32)) -> [u32; 3] {
        let c = match textures.get(t as usize) {
            None => Vec3::ONE,
            Some(tx) if !(f * ((tx.width * tx.height) as f32).sqrt() >= 2.0) => tx.sample_bilinear(u, v),
            Some(_) => packed[t as usize].sample(u, v, f),
        };
        c.to_array().map(f32::to_bits)
    }

    /// Runs `sample_lanes::<F>` over `cases` in chunks of its width; lane results as bits.
    #[inline(always)]
    fn run<F: Real>(textures: &[PackedTexture], cases: &[(u32, f32, f32, f32)]) -> Vec<[u32; 3]> {
        let mut out = Vec::new();
        for chunk in cases.chunks(F::LANES) {
            let mut tex = [NO_TEXTURE; MAX_LANES];
            let (mut u, mut v, mut f) = ([0.0f32; MAX_LANES], [0.0f32; MAX_LANES], [0.0f32; MAX_LANES]);
            for (i, &(t, a, b, c)) in chunk.iter().enumerate() {
                (tex[i], u[i], v[i], f[i]) = (t, a, b, c);
            }
            let c = sample_lanes::<F>(textures, &tex, F::load(&u), F::load(&v), F::load(&f));
            out.extend((0..chunk.len()).map(|i| c.lane(i).to_array().map(f32::to_bits)));
        }
        out
    }

    /// [`run`] as [`dispatch`] runs it.
    struct Runs<'a>(&'a [PackedTexture], &'a [(u32, f32, f32, f32)]);

    impl LaneKernel for Runs<'_> {
        type Output = Vec<[u32; 3]>;
        #[inline(always)]
        fn run<F: Real, const S: usize>(self) -> Self::Output {
            run::<F>(self.0, self.1)
        }
    }

    #[test]
    fn every_lane_width_samples_exactly_as_the_scalar_sampler() {
        let empty = Texture { name: "e".into(), width: 1, height: 1, texels: Vec::new() };
        let textures = vec![checker(), ramp(3, 5), ramp(7, 2), ramp(1, 1), empty, ramp(20, 20)];
        let packed: Vec<PackedTexture> = textures.iter().map(PackedTexture::new).collect();
        // The small ones fit the byte table; 400 distinct values do not.
        assert!(packed[..5].iter().all(PackedTexture::is_compact) && !packed[5].is_compact());
        // An 8-bit image with its whole chain takes less than half its f32 texels.
        let texels = (0..256 * 256).map(|i| [(i % 251) as f32 / 255.0, (i % 13) as f32 / 255.0, 0.5]).collect();
        let image = Texture { name: "8bit".into(), width: 256, height: 256, texels };
        let p = PackedTexture::new(&image);
        assert_eq!(p.levels(), 9);
        assert!(p.is_compact() && p.bytes() < std::mem::size_of_val(image.texels.as_slice()) / 2, "{}", p.bytes());
        let cases = cases(textures.len());
        let want: Vec<[u32; 3]> = cases.iter().map(|&c| expected(&textures, &packed, c)).collect();
        let check = |name: &str, got: Vec<[u32; 3]>| {
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_eq!(g, w, "{name}: case {:?}", cases[i]);
            }
        };
        let level0: Vec<[u32; 3]> = cases
            .iter()
            .map(|&(t, u, v, _)| packed.get(t as usize).map_or(Vec3::ONE, |p| p.sample_bilinear(u, v)))
            .map(|c| c.to_array().map(f32::to_bits))
            .collect();
        for (i, c) in cases.iter().enumerate().filter(|(_, c)| c.3 == 0.0) {
            assert_eq!(level0[i], want[i], "packed level 0: case {c:?}");
        }
        // The footprints reach past level 0 in a good share of the cases.
        let deeper = cases.iter().zip(&want).zip(&level0).filter(|((c, w), l)| c.0 != NO_TEXTURE && w != l).count();
        assert!(deeper > 1000, "only {deeper} cases sampled a smaller level");
        for &isa in Isa::ALL.iter().filter(|i| i.available()) {
            check(isa.name(), dispatch(isa, Runs(&packed, &cases)));
        }
    }

    #[test]
    fn the_level_is_the_floor_of_log2_of_the_footprint_in_texels_within_the_chain() {
        let big = 65536.0;
        for (texels, level) in
            [(0.0, 0), (1.99, 0), (2.0, 1), (3.9, 1), (4.0, 2), (1023.0, 9), (1024.0, 10), (1e30, 15), (-5.0, 0)]
        {
            assert_eq!(level_of::<f32>(texels, big, big).0, level as f32, "{texels}");
        }
        assert_eq!(level_of::<f32>(f32::NAN, big, big).0, 0.0);
        assert_eq!(level_of::<f32>(f32::INFINITY, big, big).0, (MAX_LEVELS - 1) as f32);
        // Clamped to the chain, with each level's size as the build halves it.
        for (w, h) in [(1u32, 1u32), (7, 2), (8, 4), (300, 5), (256, 256), (3, 1000)] {
            let tex = Texture { name: "t".into(), width: w, height: h, texels: vec![[0.5; 3]; (w * h) as usize] };
            let p = PackedTexture::new(&tex);
            for texels in [0.0, 2.0, 5.0, 64.0, 1e9] {
                let (level, lw, lh) = level_of::<f32>(texels, w as f32, h as f32);
                let want = (texels.log2().floor().max(0.0) as usize).min(p.levels() - 1);
                assert_eq!(level as usize, want, "{w}x{h} at {texels} texels");
                let l = &p.levels[want];
                assert_eq!((lw, lh), (l.width as f32, l.height as f32), "{w}x{h} level {want}");
            }
        }
    }

    #[test]
    fn mip_levels_average_the_texels_so_a_minified_checker_turns_grey() {
        // An 8x4 checker of single texels: every 2x2 block averages to 0.5.
        let texels = (0..32).map(|i| [((i % 8 + i / 8) % 2) as f32; 3]).collect();
        let t = PackedTexture::new(&Texture { name: "c".into(), width: 8, height: 4, texels });
        let sizes: Vec<(u32, u32)> = t.levels.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, [(8, 4), (4, 2), (2, 1), (1, 1)]);
        for l in &t.levels[1..] {
            assert!((0..l.texels.len()).all(|i| l.texels.get(i) == [0.5; 3]), "{l:?}");
        }
        // At level 0 the texel centres alternate black and white ...
        assert_eq!(t.sample(1.0 / 16.0, 1.0 - 1.0 / 8.0, 0.0), Vec3::ZERO);
        assert_eq!(t.sample(3.0 / 16.0, 1.0 - 1.0 / 8.0, 0.0), Vec3::ONE);
        // ... and a footprint half the texture wide (2.8 level-0 texels)
        // reads level 1: grey wherever it lands.
        for k in 0..16 {
            let u = k as f32 / 16.0 + 0.01;
            let c = t.sample(u, 0.3, 0.5);
            assert!((c - Vec3::splat(0.5)).abs().max_element() < 1e-6, "u = {u}: {c}");
        }
        // Levels that are averages of many values stay within a 256th of the range.
        let packed = PackedTexture::new(&ramp(20, 20));
        let exact = downsample(20, 20, &(0..400).map(|i| packed.texel(i)).collect::<Vec<_>>()).2;
        let range = exact.iter().flatten().fold(0.0f32, |m, &c| m.max(c.abs()));
        for (i, e) in exact.iter().enumerate() {
            let got = packed.levels[1].texels.get(i);
            assert!((0..3).all(|k| (got[k] - e[k]).abs() <= range / 255.0), "{got:?} against {e:?}");
        }
    }
}
