//! The trace-time texel store: each texture of the scene as level 0, kept
//! compactly where that loses nothing, with its mip-map chain, and the one
//! texel addressing rule (wrap-around) both samplers use. Sampling at lane
//! width is shading's (`crate::shading::texture`); here is the scalar
//! bilinear filter, the reference it is checked against.

use super::desc::Texture;
use glam::Vec3;
use std::collections::HashMap;

/// A texture as the renderer keeps it: the scene's [`Texture`] as level 0,
/// stored compactly where that loses nothing, and its mip-map chain (each
/// level the 2x2 box filter of the one before, down to 1x1).
///
/// Shading fetches four texels per lane at scattered places (a minified
/// texture: every pixel lands somewhere else), so texel memory is cache
/// misses; a profile of the textured terrain put a sixth of its shaded frame
/// on them. Nearly every texture comes from 8-bit images, whose channels take
/// at most 256 distinct values: those are kept as one byte per channel into a
/// 256-entry table of the exact `f32` values (3 bytes per texel against 12),
/// so every fetch returns the very value the scene held. The smaller levels
/// are averages, usually of more than 256 values: they are quantised to 256
/// even steps between their least and greatest channel value (below 8-bit
/// output precision for colours in [0, 1]).
#[derive(Clone, Debug)]
pub struct PackedTexture {
    /// Name (usually the file), for diagnostics only.
    pub name: String,
    /// Width of level 0 in texels.
    pub width: u32,
    /// Height of level 0 in texels.
    pub height: u32,
    pub(crate) levels: Vec<Level>,
}

/// One mip level.
#[derive(Clone, Debug)]
pub(crate) struct Level {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) texels: Texels,
}

/// A level's texels, compact or whole.
#[derive(Clone, Debug)]
pub(crate) enum Texels {
    /// Channel codes into `values`, three per texel (R, G, B), no pad byte.
    Table { values: Box<[f32; 256]>, codes: Vec<u8> },
    /// Texels as given (more than 256 distinct channel values at level 0, or
    /// a non-finite value).
    Full(Vec<[f32; 3]>),
}

/// Most mip levels a texture gets (level 0 included): enough for 32768^2.
pub(crate) const MAX_LEVELS: usize = 16;

impl Texels {
    /// `texels` exactly, as codes into a table where at most 256 distinct values occur.
    fn exact(texels: &[[f32; 3]]) -> Texels {
        let mut code: HashMap<u32, u8> = HashMap::new();
        let mut values = Box::new([0.0f32; 256]);
        let fits = texels.iter().flatten().all(|c| {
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
        if !fits {
            return Texels::Full(texels.to_vec());
        }
        let codes = texels.iter().flat_map(|p| p.map(|c| code[&c.to_bits()]));
        Texels::Table { values, codes: codes.collect() }
    }

    /// `texels` exactly where they fit a table, else quantised to 256 even
    /// steps between their extremes (kept whole if any is not finite).
    fn quantised(texels: &[[f32; 3]]) -> Texels {
        let exact = Texels::exact(texels);
        let all = || texels.iter().flatten().copied();
        if matches!(exact, Texels::Table { .. }) || !all().all(f32::is_finite) {
            return exact;
        }
        let (lo, hi) = all().fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), c| (l.min(c), h.max(c)));
        let step = (hi - lo) / 255.0;
        let mut values = Box::new([0.0f32; 256]);
        for (k, v) in values.iter_mut().enumerate() {
            *v = lo + step * k as f32;
        }
        let code = |c: f32| ((c - lo) / step).round().clamp(0.0, 255.0) as u8;
        let codes = texels.iter().flat_map(|p| p.map(code)).collect();
        Texels::Table { values, codes }
    }

    pub(crate) fn len(&self) -> usize {
        match self {
            Texels::Table { codes, .. } => codes.len() / 3,
            Texels::Full(t) => t.len(),
        }
    }

    fn bytes(&self) -> usize {
        match self {
            Texels::Table { values, codes } => std::mem::size_of_val(values.as_slice()) + codes.len(),
            Texels::Full(t) => std::mem::size_of_val(t.as_slice()),
        }
    }

    #[inline(always)]
    pub(crate) fn get(&self, i: usize) -> [f32; 3] {
        match self {
            Texels::Table { values, codes } => {
                let c = &codes[3 * i..3 * i + 3];
                [values[c[0] as usize], values[c[1] as usize], values[c[2] as usize]]
            }
            Texels::Full(t) => t[i],
        }
    }
}

/// The 2x2 box filter of a `w` x `h` level: `(w / 2) x (h / 2)` texels (at
/// least 1 each way); an odd last row or column is left out, as a texel
/// whose block would wrap around.
pub(crate) fn downsample(w: u32, h: u32, texels: &[[f32; 3]]) -> (u32, u32, Vec<[f32; 3]>) {
    let (w2, h2) = ((w / 2).max(1), (h / 2).max(1));
    let at = |x: u32, y: u32| texels[(y.min(h - 1) * w + x.min(w - 1)) as usize];
    let mut out = Vec::with_capacity((w2 * h2) as usize);
    for y in 0..h2 {
        for x in 0..w2 {
            let (a, b, c, d) = (at(2 * x, 2 * y), at(2 * x + 1, 2 * y), at(2 * x, 2 * y + 1), at(2 * x + 1, 2 * y + 1));
            out.push(std::array::from_fn(|k| (a[k] + b[k] + c[k] + d[k]) * 0.25));
        }
    }
    (w2, h2, out)
}

impl PackedTexture {
    /// The texels of `t` (in the compact form when it is exact) and its mip
    /// chain. `t` holds `width * height` texels, or none (a black texture), as
    /// [`crate::SceneDesc::validate`] checks; a texture without exactly
    /// `width * height` texels gets no chain.
    pub fn new(t: &Texture) -> PackedTexture {
        let mut levels = vec![Level { width: t.width, height: t.height, texels: Texels::exact(&t.texels) }];
        let (mut w, mut h) = (t.width, t.height);
        let mut texels = std::borrow::Cow::Borrowed(t.texels.as_slice());
        let whole = w >= 1 && h >= 1 && texels.len() == w as usize * h as usize;
        while whole && (w > 1 || h > 1) && levels.len() < MAX_LEVELS {
            let (w2, h2, next) = downsample(w, h, &texels);
            levels.push(Level { width: w2, height: h2, texels: Texels::quantised(&next) });
            (w, h, texels) = (w2, h2, std::borrow::Cow::Owned(next));
        }
        PackedTexture { name: t.name.clone(), width: t.width, height: t.height, levels }
    }

    /// Whether level 0 is in the one-byte-per-channel form.
    pub fn is_compact(&self) -> bool {
        matches!(self.levels[0].texels, Texels::Table { .. })
    }

    /// Mip levels, level 0 included.
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Bytes of texel storage, every level.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(|l| l.texels.bytes()).sum()
    }

    pub(crate) fn len(&self) -> usize {
        self.levels[0].texels.len()
    }

    /// Texel `i` of level 0 (row-major from the top row), exactly as the
    /// scene's texture holds it.
    #[inline(always)]
    pub fn texel(&self, i: usize) -> [f32; 3] {
        self.levels[0].texels.get(i)
    }

    /// [`Texture::sample_bilinear`] of the texture this was made from (level 0).
    pub fn sample_bilinear(&self, u: f32, v: f32) -> Vec3 {
        bilinear(self.width, self.height, self.len(), |i| self.texel(i), u, v)
    }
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
pub(crate) fn wrapped_index(w: i64, h: i64, xi: i64, yi: i64) -> usize {
    (wrap(yi, h) * w + wrap(xi, w)) as usize
}

/// `i.rem_euclid(n)` (for `n > 0`), without the division where `i` lies
/// within one period of `[0, n)`, as a bilinear corner always does (its
/// texel coordinate is in `-1..=n`): two 64-bit `idiv`s per corner, eight
/// per textured lane, were the costliest instructions of the sampler.
#[inline(always)]
pub(crate) fn wrap(i: i64, n: i64) -> i64 {
    if (0..n).contains(&i) {
        i
    } else if (-n..0).contains(&i) {
        i + n
    } else if i >= n && i - n < n {
        i - n
    } else {
        i.rem_euclid(n)
    }
}
