//! Diffuse textures: decoding (PNG, JPEG, TGA, PPM, BMP), sRGB to linear, and
//! a cache so a file shared by many materials is read once.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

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

/// Decodes an image file's bytes into a linear-RGB texture, row 0 at the top
/// (the `image` crate's row order). The format is sniffed from the content,
/// since model files often lie about it; the extension only decides for
/// formats without a signature (TGA).
pub(crate) fn decode(path: &Path, bytes: &[u8]) -> Result<Texture, String> {
    let name = path.display().to_string();
    let img = match image::guess_format(bytes) {
        Ok(format) => image::load_from_memory_with_format(bytes, format),
        Err(_) => match image::ImageFormat::from_path(path) {
            Ok(format) => image::load_from_memory_with_format(bytes, format),
            Err(e) => Err(e),
        },
    }
    .map_err(|e| e.to_string())?;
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
    /// Texture files that were read (on disk only).
    pub files: Vec<PathBuf>,
}

impl TextureCache {
    /// The texture at `path`, loading it on first use; `None` (with a warning)
    /// when it cannot be read or decoded, so the caller falls back to Kd.
    pub fn get(&mut self, path: &Path, src: &dyn FileSource) -> Option<u32> {
        if let Some(&hit) = self.by_path.get(path) {
            return hit;
        }
        let name = path.display().to_string();
        let result = match src.read(path) {
            Err(e) => Err(format!("cannot read: {e}")),
            Ok(bytes) => {
                if src.on_disk() {
                    self.files.push(path.to_path_buf());
                }
                // A decoder bug on a hostile file must not take the caller down.
                std::panic::catch_unwind(|| decode(path, &bytes))
                    .unwrap_or_else(|_| Err("the image decoder failed on this file".into()))
            }
        };
        let slot = match result {
            Ok(t) => {
                self.textures.push(t);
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
