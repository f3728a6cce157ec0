//! The command lines of the measurement tools, shared by the `rtrt-bench`
//! binary and the `rtrt-worker bench` and `rtrt-worker accuracy` fronts.

use crate::{accuracy, measures};
use anyhow::Result;
use clap::Args;
use rtrt_core::{TraceMode, TriangleTestKind};
use std::path::PathBuf;

/// The scene and image size every measure takes, and `rtrt-worker render` too.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// Scene: PATH/scenes.toml:NAME (a manifest entry), PATH/model.obj, builtin:cornell,
    /// builtin:terrain:N or builtin:default (the bundled scene).
    #[arg(long, default_value = "builtin:default")]
    pub scene: String,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    pub height: u32,
    /// Largest image accepted, in pixels (width x height), checked before any work.
    #[arg(long, default_value_t = rtrt_scenes::image_size::DEFAULT_MAX_PIXELS)]
    pub max_pixels: u64,
}

impl SceneArgs {
    /// Refuses an image larger than --max-pixels before anything is loaded.
    pub fn check_size(&self) -> Result<()> {
        rtrt_scenes::image_size::check(self.width, self.height, self.max_pixels).map_err(anyhow::Error::msg)
    }
}

/// `bench` options: the measures of one scene, or with `--obj` the peer harness's run.
#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Thread counts to measure, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Trace modes to measure, comma-separated (default: all this CPU runs).
    #[arg(long, value_delimiter = ',')]
    modes: Vec<TraceMode>,
    /// Ray/triangle test every measure runs: watertight or bary (with --obj, the harness mode, always
    /// bary: the fastest test, as the peers' defaults are not watertight either).
    #[arg(long, default_value = "watertight")]
    triangle_test: TriangleTestKind,
    /// Timed passes per measure (the median is reported); `--reps` is the peer harness's name.
    #[arg(long, alias = "reps", default_value_t = 5)]
    runs: usize,
    /// Keep timing each measure until this many seconds were spent on it.
    #[arg(long, default_value_t = 0.5)]
    min_time: f64,
    /// Print one JSON object instead of a table; with a FILE (as the peer harness passes it), write the
    /// harness's JSON there.
    #[arg(long, num_args = 0..=1, default_missing_value = "-", value_name = "FILE")]
    json: Option<PathBuf>,
    /// Keep only the first N lights of the scene (e.g. 1 for a one-light frame rate).
    #[arg(long)]
    max_lights: Option<usize>,
    /// Skip the 1024x1024 frame rate.
    #[arg(long)]
    no_1024: bool,
    /// Skip timing what each shading specialisation saves.
    #[arg(long)]
    no_specialisations: bool,
    /// Also time shaded images of N accumulated samples per pixel (the frame a
    /// resting camera shows after N frames, the same pixels as `rtrt-worker
    /// render --spp N`), per mode and thread count: ms per image and per sample.
    #[arg(long, value_name = "N")]
    spp: Option<u32>,
    /// Peer-harness mode: the mesh (camera and light from the options below, the harness's JSON to
    /// `--json FILE`, hits to `--out-dir DIR/<json stem>_hits.bin`).
    #[arg(long)]
    obj: Option<PathBuf>,
    /// Harness mode: camera position x,y,z (write `--eye=-1,2,3` for negative values).
    #[arg(long, allow_hyphen_values = true)]
    eye: Option<String>,
    /// Harness mode: point looked at, x,y,z.
    #[arg(long, allow_hyphen_values = true)]
    look: Option<String>,
    /// Harness mode: up vector, x,y,z.
    #[arg(long, allow_hyphen_values = true, default_value = "0,1,0")]
    up: String,
    /// Harness mode: vertical field of view in degrees.
    #[arg(long, default_value_t = 50.0)]
    fov: f32,
    /// Harness mode: the point light, x,y,z (default: at the eye).
    #[arg(long, allow_hyphen_values = true)]
    light: Option<String>,
    /// Harness mode: soft budget in seconds; past it, repetitions drop to 5.
    #[arg(long, default_value_t = 180.0)]
    budget: f64,
    /// Harness mode: directory for the hits file.
    #[arg(long)]
    out_dir: Option<PathBuf>,
}

/// Runs `bench`: prints a table or JSON, or writes the harness's files.
pub fn bench(a: BenchArgs) -> Result<()> {
    a.scene.check_size()?;
    let modes = if a.modes.is_empty() { TraceMode::available_modes() } else { a.modes };
    if let Some(obj) = a.obj {
        use anyhow::Context;
        anyhow::ensure!(a.spp.is_none(), "--spp is not an option of the peer harness's run (--obj)");
        use measures::peer::parse_vec3;
        let eye = parse_vec3(a.eye.as_deref().context("--eye is required with --obj")?)?;
        let o = measures::peer::PeerOptions {
            obj,
            eye,
            look: parse_vec3(a.look.as_deref().context("--look is required with --obj")?)?,
            up: parse_vec3(&a.up)?,
            fov_deg: a.fov,
            width: a.scene.width,
            height: a.scene.height,
            light: a.light.as_deref().map(parse_vec3).transpose()?.unwrap_or(eye),
            reps: a.runs.max(1),
            min_time_s: a.min_time,
            budget_s: a.budget,
            out_dir: a.out_dir,
            json: a.json.filter(|p| p.as_os_str() != "-").context("--json FILE is required with --obj")?,
            modes,
            threads: a.threads,
        };
        measures::peer::run(&o)?;
        return Ok(());
    }
    let r = measures::run(&measures::BenchOptions {
        scene: a.scene.scene,
        width: a.scene.width,
        height: a.scene.height,
        threads: a.threads,
        modes,
        runs: a.runs.max(1),
        min_time_s: a.min_time,
        max_lights: a.max_lights,
        fps_1024: !a.no_1024,
        specialisations: !a.no_specialisations,
        triangle_test: a.triangle_test,
        spp: a.spp,
    })?;
    match a.json {
        Some(p) if p.as_os_str() == "-" => println!("{}", serde_json::to_string_pretty(&r)?),
        Some(p) => std::fs::write(&p, serde_json::to_string_pretty(&r)?)?,
        None => print!("{}", measures::table(&r)),
    }
    Ok(())
}

/// `accuracy` options.
#[derive(Args, Debug)]
pub struct AccuracyArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Triangle tests to measure, comma-separated: bary, watertight (default: both).
    #[arg(long, value_delimiter = ',')]
    triangle_test: Vec<accuracy::TriangleTestKind>,
    /// Mirror-reflection bounces of the shaded images.
    #[arg(long, default_value_t = 3)]
    max_depth: u32,
    /// Add this to every coordinate (scene, camera, lights) before the build.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    translate: f32,
    /// Multiply every coordinate by this (before translating).
    #[arg(long, default_value_t = 1.0)]
    scale: f32,
    /// Random rays from inside the scene bounds for the escape count.
    #[arg(long, default_value_t = 100_000)]
    random_rays: usize,
    /// Also trace this many rays from inside each of a set of closed meshes (icospheres, a
    /// subdivided box, a room holding two blocks) per triangle test and mode, and count the rays
    /// that escape (0: skip).
    #[arg(long, default_value_t = 0)]
    closed_mesh_rays: u64,
    /// Trace modes to measure, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    modes: Vec<TraceMode>,
    /// Seconds of timing per throughput figure.
    #[arg(long, default_value_t = 0.5)]
    min_time: f64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs `accuracy`: prints a table or JSON.
pub fn accuracy(a: AccuracyArgs) -> Result<()> {
    a.scene.check_size()?;
    let tests = if a.triangle_test.is_empty() { accuracy::TriangleTestKind::ALL.to_vec() } else { a.triangle_test };
    let r = accuracy::run(&accuracy::AccuracyOptions {
        scene: a.scene.scene,
        width: a.scene.width,
        height: a.scene.height,
        threads: a.threads,
        max_depth: a.max_depth,
        tests,
        translate: a.translate,
        scale: a.scale,
        random_rays: a.random_rays,
        min_time_s: a.min_time,
        closed_mesh_rays: a.closed_mesh_rays,
        modes: if a.modes.is_empty() { TraceMode::ALL.to_vec() } else { a.modes },
    })?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", accuracy::table(&r));
    }
    Ok(())
}

/// `fuzz` options.
#[derive(Args, Debug)]
pub struct FuzzArgs {
    /// Targets to fuzz, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    target: Vec<crate::fuzz::Target>,
    /// Inputs per target.
    #[arg(long, default_value_t = 100_000)]
    inputs: u64,
    /// Seed of the input generator: the same seed gives the same inputs.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder where inputs that fail are saved, for `--replay`.
    #[arg(long, default_value = "fuzz-failures")]
    save_dir: PathBuf,
    /// Feed this one saved input to the (single) target and say what it did.
    #[arg(long)]
    replay: Option<PathBuf>,
    /// Print one JSON array instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs `fuzz`: a table (or JSON) of inputs, rate, panics and peak
/// allocation per target; an error when any target found something.
pub fn fuzz(a: FuzzArgs) -> Result<()> {
    use crate::fuzz::{self, Target};
    let targets = if a.target.is_empty() { Target::ALL.to_vec() } else { a.target };
    if let Some(path) = a.replay {
        let [target] = targets[..] else { anyhow::bail!("--replay needs exactly one --target") };
        let input = std::fs::read(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        println!("{}", fuzz::replay(target, &input));
        return Ok(());
    }
    let mut reports = Vec::new();
    if !a.json {
        println!(
            "{:<10} {:>10} {:>10} {:>9} {:>7} {:>10} {:>11} {:>13} {:>9}",
            "target", "inputs", "accepted", "inputs/s", "panics", "violations", "over limit", "peak alloc", "max input"
        );
    }
    for t in targets {
        let r = fuzz::run(t, a.inputs, a.seed, Some(&a.save_dir));
        if !a.json {
            let peak = r.peak_alloc.map_or("-".into(), |p| format!("{:.1} KiB", p as f64 / 1024.0));
            println!(
                "{:<10} {:>10} {:>10} {:>9.0} {:>7} {:>10} {:>11} {:>13} {:>9}",
                r.target,
                r.inputs,
                r.accepted,
                r.rate(),
                r.panics,
                r.violations,
                r.over_limit,
                peak,
                r.max_input
            );
            for (p, why) in &r.failures {
                println!("  {}: {why}", p.display());
            }
        }
        reports.push(r);
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    }
    let bad: Vec<&str> = reports.iter().filter(|r| !r.clean()).map(|r| r.target.as_str()).collect();
    if !bad.is_empty() {
        anyhow::bail!("findings in {} (inputs saved under {})", bad.join(", "), a.save_dir.display());
    }
    Ok(())
}
