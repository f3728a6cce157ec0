//! Writing a rendered image to the file format its name asks for.
//!
//! [`OutputFormat::for_path`] is called before any work starts, so a name
//! whose extension is not written, or whose folder does not exist, is an
//! error at once instead of after the render. [`write`] then writes the
//! sRGB8 pixels (PNG, JPEG, PPM, BMP) or, for OpenEXR, linear RGB decoded
//! from them, as 32-bit floats or, asked for ([`OutputFormat::half_float`]),
//! 16-bit half floats, with the depth and normal AOVs as extra channels
//! (`Z`, `N.X`, `N.Y`, `N.Z`) when they are given. The AOVs stay 32-bit in a
//! half-float file: a half's 11-bit significand and 65504 range would cut
//! the depth of any large scene to a few steps.

use std::path::Path;

/// The formats `--out` writes, with their extensions, for `--help` texts and errors.
pub const FORMATS_HELP: &str =
    "PNG (.png), JPEG (.jpg, .jpeg), PPM (.ppm), BMP (.bmp) or OpenEXR (.exr, linear float, half float with --exr-half)";

/// An image file format [`write`] can produce.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    /// PNG, sRGB8.
    Png,
    /// JPEG, sRGB8 (lossy).
    Jpeg,
    /// Binary PPM (P6), sRGB8.
    Ppm,
    /// BMP, sRGB8.
    Bmp,
    /// OpenEXR, linear 32-bit float, AOVs as extra channels.
    Exr,
    /// OpenEXR, linear RGB as 16-bit half floats (half the bytes of
    /// [`OutputFormat::Exr`]), AOVs as extra 32-bit channels.
    ExrHalf,
}

impl OutputFormat {
    /// The format `path`'s extension names, checked together with the folder
    /// it goes into (which must exist); the error says what is wrong and
    /// which formats are written.
    pub fn for_path(path: &Path) -> Result<OutputFormat, String> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let format = match ext.as_deref() {
            Some("png") => OutputFormat::Png,
            Some("jpg" | "jpeg") => OutputFormat::Jpeg,
            Some("ppm") => OutputFormat::Ppm,
            Some("bmp") => OutputFormat::Bmp,
            Some("exr") => OutputFormat::Exr,
            Some(other) => return Err(format!("{}: cannot write .{other} images; use {FORMATS_HELP}", path.display())),
            None => return Err(format!("{}: no file extension; use {FORMATS_HELP}", path.display())),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                return Err(format!("{}: the folder {} does not exist", path.display(), dir.display()));
            }
        }
        Ok(format)
    }

    /// This format with its colour in half floats if `half` (`--exr-half`):
    /// only OpenEXR has them, so any other format is then an error.
    pub fn half_float(self, half: bool) -> Result<OutputFormat, String> {
        match (self, half) {
            (_, false) => Ok(self),
            (OutputFormat::Exr | OutputFormat::ExrHalf, true) => Ok(OutputFormat::ExrHalf),
            (_, true) => Err("--exr-half needs an OpenEXR output (a file name ending in .exr)".into()),
        }
    }
}

/// A `width` x `height` image, row-major, top row first.
#[derive(Clone, Copy, Debug)]
pub struct Planes<'a> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// sRGB8 pixels.
    pub rgb: &'a [[u8; 3]],
    /// Primary-hit distances (+inf on a miss), written only to OpenEXR.
    pub depth: Option<&'a [f32]>,
    /// Shading normals, written only to OpenEXR.
    pub normal: Option<&'a [[f32; 3]]>,
}

/// Writes `planes` to `path` as `format`.
pub fn write(path: &Path, format: OutputFormat, planes: &Planes<'_>) -> Result<(), String> {
    let fail = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
    let (w, h) = (planes.width, planes.height);
    let flat: &[u8] = planes.rgb.as_flattened();
    let image_format = match format {
        OutputFormat::Png => image::ImageFormat::Png,
        OutputFormat::Jpeg => image::ImageFormat::Jpeg,
        OutputFormat::Ppm => return write_ppm(path, flat, w, h).map_err(|e| fail(&e)),
        OutputFormat::Bmp => image::ImageFormat::Bmp,
        OutputFormat::Exr => return write_exr(path, planes, false).map_err(|e| fail(&e)),
        OutputFormat::ExrHalf => return write_exr(path, planes, true).map_err(|e| fail(&e)),
    };
    image::save_buffer_with_format(path, flat, w, h, image::ExtendedColorType::Rgb8, image_format).map_err(|e| fail(&e))
}

/// Binary PPM (P6): the `image` crate's default PNM encoder writes PAM (P7),
/// which most PPM readers refuse, so the subtype is named.
fn write_ppm(path: &Path, rgb: &[u8], w: u32, h: u32) -> image::ImageResult<()> {
    use image::codecs::pnm::{PnmEncoder, PnmSubtype, SampleEncoding};
    use image::ImageEncoder;
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    PnmEncoder::new(file).with_subtype(PnmSubtype::Pixmap(SampleEncoding::Binary)).write_image(
        rgb,
        w,
        h,
        image::ExtendedColorType::Rgb8,
    )
}

/// OpenEXR through the `exr` crate (the `image` crate's EXR writer has no
/// extra channels): linear RGB (in half floats if `half`) plus the AOVs
/// that are present.
fn write_exr(path: &Path, p: &Planes<'_>, half: bool) -> exr::error::UnitResult {
    use exr::prelude::*;
    // Each code's linear value once, not per pixel.
    let table: [f32; 256] = std::array::from_fn(|c| rtrt_core::shading::srgb::decode(c as f32 / 255.0));
    let linear = |c: usize| -> FlatSamples {
        if half {
            let table = table.map(f16::from_f32);
            FlatSamples::F16(p.rgb.iter().map(|px| table[px[c] as usize]).collect())
        } else {
            FlatSamples::F32(p.rgb.iter().map(|px| table[px[c] as usize]).collect())
        }
    };
    let mut list: Vec<AnyChannel<FlatSamples>> =
        vec![AnyChannel::new("R", linear(0)), AnyChannel::new("G", linear(1)), AnyChannel::new("B", linear(2))];
    if let Some(d) = p.depth {
        list.push(AnyChannel::new("Z", FlatSamples::F32(d.to_vec())));
    }
    if let Some(n) = p.normal {
        for (c, name) in ["N.X", "N.Y", "N.Z"].into_iter().enumerate() {
            list.push(AnyChannel::new(name, FlatSamples::F32(n.iter().map(|v| v[c]).collect())));
        }
    }
    let channels = AnyChannels::sort(SmallVec::from_vec(list));
    let layer = Layer::new(
        (p.width as usize, p.height as usize),
        LayerAttributes::named("rtrt"),
        Encoding::FAST_LOSSLESS,
        channels,
    );
    Image::from_layer(layer).write().to_file(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extensions_and_folders_are_checked_up_front() {
        assert_eq!(OutputFormat::for_path(Path::new("a.PNG")), Ok(OutputFormat::Png));
        assert_eq!(OutputFormat::for_path(Path::new("a.jpeg")), Ok(OutputFormat::Jpeg));
        assert_eq!(OutputFormat::for_path(Path::new("a.exr")), Ok(OutputFormat::Exr));
        let e = OutputFormat::for_path(Path::new("a.tif")).unwrap_err();
        assert!(e.contains(".tif") && e.contains("OpenEXR"), "{e}");
        assert!(OutputFormat::for_path(Path::new("noext")).unwrap_err().contains("extension"));
        let e = OutputFormat::for_path(Path::new("/no/such/folder/a.png")).unwrap_err();
        assert!(e.contains("does not exist"), "{e}");
    }

    #[test]
    fn ppm_is_a_p6_pixmap_that_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.ppm");
        let rgb = [[255u8, 0, 188], [1, 2, 3]];
        let planes = Planes { width: 2, height: 1, rgb: &rgb, depth: None, normal: None };
        write(&path, OutputFormat::Ppm, &planes).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.starts_with(b"P6"), "header {:?}", String::from_utf8_lossy(&bytes[..8.min(bytes.len())]));
        assert!(bytes.ends_with(&[255, 0, 188, 1, 2, 3]));
        let back = image::open(&path).unwrap().to_rgb8();
        assert_eq!(back.as_raw(), rgb.as_flattened());
    }

    #[test]
    fn exr_holds_linear_rgb_and_the_aovs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.exr");
        let rgb = [[255u8, 0, 188], [0, 0, 0]];
        let planes = Planes {
            width: 2,
            height: 1,
            rgb: &rgb,
            depth: Some(&[1.5, f32::INFINITY]),
            normal: Some(&[[0.0, 1.0, 0.0], [0.0; 3]]),
        };
        write(&path, OutputFormat::Exr, &planes).unwrap();
        let img = exr::prelude::read_all_flat_layers_from_file(&path).unwrap();
        let ch = &img.layer_data[0].channel_data.list;
        let get = |name: &str| {
            let c = ch.iter().find(|c| c.name.to_string() == name).unwrap_or_else(|| panic!("channel {name}"));
            c.sample_data.values_as_f32().collect::<Vec<f32>>()
        };
        assert_eq!(get("R"), [1.0, 0.0]);
        let b = get("B")[0];
        assert!((b - 0.5).abs() < 0.01, "sRGB 188 decodes to about 0.5 linear, not {b}");
        assert_eq!(get("Z"), [1.5, f32::INFINITY]);
        assert_eq!(get("N.Y"), [1.0, 0.0]);
    }

    #[test]
    fn half_float_exr_holds_half_rgb_and_full_float_aovs() {
        use exr::prelude::{f16, FlatSamples};
        let dir = tempfile::tempdir().unwrap();
        let (full, half) = (dir.path().join("f.exr"), dir.path().join("h.exr"));
        // Every code once, so each code's half value is checked.
        let rgb: Vec<[u8; 3]> = (0..=255u8).map(|c| [c, 255 - c, c / 2]).collect();
        let depth: Vec<f32> = (0..256).map(|i| 1000.0 + i as f32 * 0.001).collect();
        let planes = Planes { width: 16, height: 16, rgb: &rgb, depth: Some(&depth), normal: None };
        let format = OutputFormat::for_path(&half).unwrap().half_float(true).unwrap();
        assert_eq!(format, OutputFormat::ExrHalf);
        write(&half, format, &planes).unwrap();
        write(&full, OutputFormat::Exr, &planes).unwrap();
        let read = |p: &Path| exr::prelude::read_all_flat_layers_from_file(p).unwrap().layer_data.remove(0);
        let (h, f) = (read(&half), read(&full));
        let channel = |l: &exr::prelude::Layer<exr::prelude::AnyChannels<FlatSamples>>, name: &str| -> FlatSamples {
            let list = &l.channel_data.list;
            list.iter().find(|c| c.name.to_string() == name).unwrap_or_else(|| panic!("{name}")).sample_data.clone()
        };
        for name in ["R", "G", "B"] {
            let (FlatSamples::F16(hs), FlatSamples::F32(fs)) = (channel(&h, name), channel(&f, name)) else {
                panic!("{name}: half in the half file, full float in the other");
            };
            let want: Vec<f16> = fs.iter().map(|&v| f16::from_f32(v)).collect();
            assert_eq!(hs, want, "{name}: the nearest half of the linear value");
        }
        let FlatSamples::F32(z) = channel(&h, "Z") else { panic!("depth stays full float") };
        assert_eq!(z, depth, "depth bit for bit");
        assert!(std::fs::metadata(&half).unwrap().len() < std::fs::metadata(&full).unwrap().len());
        assert!(OutputFormat::Png.half_float(true).unwrap_err().contains("--exr-half"));
        assert_eq!(OutputFormat::Png.half_float(false), Ok(OutputFormat::Png));
    }
}
