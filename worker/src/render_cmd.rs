//! `rtrt-worker render`: one image of a scene, to an image file (and AOVs).

use crate::image_out::{self, OutputFormat, Planes};
use crate::{pfm, scene_setup};
use anyhow::{bail, Context, Result};
use rtrt_core::{render_samples_in, thread_pool, Camera, RenderSettings, TraceMode, TriangleTestKind};
use std::path::PathBuf;
use std::time::Instant;

/// What to render and where to write it.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// Scene spec (manifest entry, OBJ, builtin).
    pub scene: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Render threads (0 = all cores).
    pub threads: usize,
    /// Output image; its extension chooses the format ([`OutputFormat`]).
    pub out: PathBuf,
    /// OpenEXR colour in half floats ([`OutputFormat::half_float`]).
    pub exr_half: bool,
    /// Directory for depth.pfm and normal.pfm, if wanted.
    pub aov_dir: Option<PathBuf>,
    /// Trace mode; the pixels are the same in every mode.
    pub mode: TraceMode,
    /// Ray/triangle test (`watertight` by default).
    pub triangle_test: TriangleTestKind,
    /// Mirror bounces traced per primary ray at most (3 by default, 0: none).
    pub max_depth: u32,
    /// Tile edge in pixels (32 by default); the pixels do not depend on it.
    pub tile_size: u32,
    /// Samples per pixel: the image is the mean of samples 0..spp, as a
    /// master shows a camera that has rested for `spp` frames.
    pub spp: u32,
    /// The tree cache folder (`None`: build afresh, save nothing).
    pub tree_cache: Option<PathBuf>,
}

/// Renders and writes the image; prints the statistics to stdout.
pub fn run(o: &RenderOptions) -> Result<()> {
    if o.width == 0 || o.height == 0 {
        bail!("--width and --height must be at least 1");
    }
    if o.spp == 0 {
        bail!("--spp must be at least 1");
    }
    let format = OutputFormat::for_path(&o.out).and_then(|f| f.half_float(o.exr_half)).map_err(anyhow::Error::msg)?;
    let setup = scene_setup::load_and_prepare(&o.scene, o.tree_cache.as_deref())?;
    print!("{}", scene_setup::report(&setup));
    let scene = &setup.scene;
    let camera = Camera::new(&scene.camera_desc(), o.width, o.height).context("the scene's camera")?;
    let settings = RenderSettings {
        width: o.width,
        height: o.height,
        max_depth: o.max_depth,
        tile_size: o.tile_size,
        mode: o.mode,
        triangle_test: o.triangle_test,
        ..Default::default()
    };
    let pool = thread_pool(o.threads);
    let t = Instant::now();
    // The same running mean a master keeps for a resting camera, sample by
    // sample in the same order; the AOVs are those of the last sample.
    let img = render_samples_in(&pool, scene, &camera, &settings, o.spp, o.aov_dir.is_some());
    let secs = t.elapsed().as_secs_f64();
    let c = img.counters;
    println!(
        "render       {}x{} at {} spp on {} threads, mode {}, triangle test {}: {:.1} ms, {:.3} us per primary ray (shaded)",
        o.width,
        o.height,
        o.spp,
        pool.current_num_threads(),
        o.mode.resolve(),
        o.triangle_test,
        secs * 1e3,
        secs * 1e6 / (o.width as f64 * o.height as f64 * o.spp as f64)
    );
    println!(
        "rays         {} primary, {} shadow, {} secondary: {} total, {:.2} Mrays/s",
        c.primary,
        c.shadow,
        c.secondary,
        c.total(),
        c.total() as f64 / secs / 1e6
    );
    let planes = Planes {
        width: o.width,
        height: o.height,
        rgb: &img.pixels,
        depth: img.depth.as_deref(),
        normal: img.normal.as_deref(),
    };
    image_out::write(&o.out, format, &planes).map_err(anyhow::Error::msg)?;
    println!("wrote        {}", o.out.display());
    if let Some(dir) = &o.aov_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let (d, n) = (img.depth.as_ref().expect("asked for AOVs"), img.normal.as_ref().expect("asked for AOVs"));
        let (depth, normal) = (dir.join("depth.pfm"), dir.join("normal.pfm"));
        pfm::write_gray(&depth, o.width, o.height, d).with_context(|| format!("writing {}", depth.display()))?;
        pfm::write_rgb(&normal, o.width, o.height, n).with_context(|| format!("writing {}", normal.display()))?;
        println!("wrote        {}, {}", depth.display(), normal.display());
    }
    Ok(())
}
