//! Diffuse textures: decoding (PNG, JPEG, TGA, PPM, BMP), sRGB to linear, and
//! a cache so a file shared by many materials is read once.

use std::collections::HashMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::ImageReader;

use rtrt_core::Texture;

use crate::source::FileSource;

/// The sRGB electro-optical transfer function (IEC 61966-2-1): an 8-bit-style
/// encoded value in [0, 1] to linear light in [0, 1].
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Widest or tallest texture accepted, in texels.
pub const MAX_TEXTURE_SIDE: u32 = 16384;

/// Most texels one texture may have (32 Mi, e.g. 8192 x 4096): about
/// 384 MiB once stored as linear RGB `f32`.
pub const MAX_TEXTURE_TEXELS: u64 = 32 << 20;

/// Most texels all the textures of one scene may have together (128 Mi,
/// about 1.5 GiB as linear RGB `f32`); textures past it are not loaded.
pub const MAX_SCENE_TEXELS: u64 = 128 << 20;

/// Most bytes the image decoder may allocate for one texture.
const MAX_DECODE_BYTES: u64 = 512 << 20;

/// The image reader for `bytes`. The format is sniffed from the content,
/// since model files often lie about it; the extension only decides for
/// formats without a signature (TGA).
fn reader<'a>(path: &Path, bytes: &'a [u8]) -> Result<ImageReader<Cursor<&'a [u8]>>, String> {
    let format = match image::guess_format(bytes) {
        Ok(f) => f,
        Err(_) => image::ImageFormat::from_path(path).map_err(|e| e.to_string())?,
    };
    let mut r = ImageReader::with_format(Cursor::new(bytes), format);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_SIDE);
    limits.max_image_height = Some(MAX_TEXTURE_SIDE);
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    r.limits(limits);
    Ok(r)
}

/// A texture's size from its header alone, refused when it has no pixels
/// or is beyond [`MAX_TEXTURE_SIDE`] or [`MAX_TEXTURE_TEXELS`]: what
/// decoding would cost is known before any of it is spent.
pub(crate) fn probe(path: &Path, bytes: &[u8]) -> Result<(u32, u32), String> {
    let (width, height) = reader(path, bytes)?.into_dimensions().map_err(|e| e.to_string())?;
    if width == 0 || height == 0 {
        return Err("image has no pixels".into());
    }
    let texels = u64::from(width) * u64::from(height);
    if width > MAX_TEXTURE_SIDE || height > MAX_TEXTURE_SIDE || texels > MAX_TEXTURE_TEXELS {
        return Err(format!(
            "{width}x{height} is larger than a texture may be ({MAX_TEXTURE_SIDE} texels a side, \
             {MAX_TEXTURE_TEXELS} texels in all)"
        ));
    }
    Ok((width, height))
}

/// Decodes an image file's bytes into a linear-RGB texture, row 0 at the top
/// (the `image` crate's row order), within the limits of [`probe`].
pub(crate) fn decode(path: &Path, bytes: &[u8]) -> Result<Texture, String> {
    let name = path.display().to_string();
    probe(path, bytes)?;
    let img = reader(path, bytes)?.decode().map_err(|e| e.to_string())?;
    let (width, height) = (img.width(), img.height());
    if width == 0 || height == 0 {
        return Err("image has no pixels".into());
    }
    let texels: Vec<[f32; 3]> = match img {
        image::DynamicImage::ImageRgb16(_)
        | image::DynamicImage::ImageRgba16(_)
        | image::DynamicImage::ImageLuma16(_)
        | image::DynamicImage::ImageLumaA16(_)
        | image::DynamicImage::ImageRgb32F(_)
        | image::DynamicImage::ImageRgba32F(_) => {
            img.to_rgb32f().pixels().map(|p| p.0.map(|c| srgb_to_linear(c.clamp(0.0, 1.0)))).collect()
        }
        _ => {
            // Nearly every texture is 8-bit: a table keeps big ones cheap.
            let lut: Vec<f32> = (0..256).map(|i| srgb_to_linear(i as f32 / 255.0)).collect();
            img.to_rgb8().pixels().map(|p| p.0.map(|c| lut[c as usize])).collect()
        }
    };
    Ok(Texture { name: name.to_string(), width, height, texels })
}

/// Textures loaded so far, by resolved path. Failed loads are remembered too,
/// so a missing file is warned about and counted once.
#[derive(Default)]
pub(crate) struct TextureCache {
    by_path: HashMap<PathBuf, Option<u32>>,
    /// Loaded textures; materials index into this.
    pub textures: Vec<Texture>,
    /// Distinct texture files that could not be read or decoded.
    pub missing: usize,
    /// Texture files that were used (on disk only): a file that fails to
    /// decode, or lies outside the root, is not among them.
    pub files: Vec<PathBuf>,
    /// Texels of the textures accepted so far, against [`MAX_SCENE_TEXELS`].
    texels: u64,
}

impl TextureCache {
    /// The texture at `path`, loading it on first use; `None` (with a warning)
    /// when it cannot be read or decoded, so the caller falls back to Kd.
    /// With `decode` false only the header is read (and a slot number is
    /// still given): what [`crate::scene_files`] needs to list the same
    /// files a load uses.
    pub fn get(&mut self, path: &Path, src: &dyn FileSource, decode_texels: bool) -> Option<u32> {
        if let Some(&hit) = self.by_path.get(path) {
            return hit;
        }
        let name = path.display().to_string();
        let budget = MAX_SCENE_TEXELS - self.texels;
        let result = match src.read(path) {
            Err(e) => Err(format!("cannot read: {e}")),
            // A decoder bug on a hostile file must not take the caller down.
            Ok(bytes) => std::panic::catch_unwind(|| -> Result<(u64, Option<Texture>), String> {
                let (w, h) = probe(path, &bytes)?;
                let texels = u64::from(w) * u64::from(h);
                if texels > budget {
                    return Err(format!("the scene's textures would pass the limit of {MAX_SCENE_TEXELS} texels"));
                }
                let t = if decode_texels { Some(decode(path, &bytes)?) } else { None };
                Ok((texels, t))
            })
            .unwrap_or_else(|_| Err("the image decoder failed on this file".into())),
        };
        let slot = match result {
            Ok((texels, t)) => {
                self.texels += texels;
                self.files.extend(src.recorded(path));
                match t {
                    Some(t) => self.textures.push(t),
                    None => self.textures.push(Texture { name, width: 0, height: 0, texels: Vec::new() }),
                }
                Some(self.textures.len() as u32 - 1)
            }
            Err(e) => {
                tracing::warn!("texture {name}: {e}; using the diffuse colour instead");
                self.missing += 1;
                None
            }
        };
        self.by_path.insert(path.to_path_buf(), slot);
        slot
    }
}
