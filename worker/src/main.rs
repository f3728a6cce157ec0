//! The `rtrt-worker` binary: argument parsing only; the work is in the library.

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use rtrt_core::{TraceMode, TriangleTestKind};
use rtrt_worker::{accuracy, bench, node, render_cmd};
use std::path::PathBuf;
use std::process::ExitCode;

/// rtrt render node, and single-machine render and bench commands.
#[derive(Parser, Debug)]
#[command(name = "rtrt-worker", version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand: serve the master given by --master as a render node.
    #[command(flatten)]
    node: node::NodeArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render one image of a scene to a PNG file.
    Render(RenderArgs),
    /// Measure primary, shadow and incoherent ray throughput, shaded frame cost and memory (also a peer-harness tracer).
    Bench(BenchArgs),
    /// Serve a master as a render node (the same as `rtrt-worker --master HOST:PORT`).
    Node(node::NodeArgs),
    /// Measure each triangle test's error against the double-precision reference.
    Accuracy(AccuracyArgs),
    /// Container health check: succeed only if FILE (a master's or node's
    /// --health-file) was rewritten within --max-age seconds.
    Health(HealthArgs),
}

#[derive(Args, Debug)]
struct HealthArgs {
    /// The --health-file of the process to check.
    file: PathBuf,
    /// Seconds since its last rewrite after which the process is unhealthy.
    #[arg(long, default_value_t = 5.0)]
    max_age: f64,
}

/// Options shared by the single-machine commands.
#[derive(Args, Debug, Clone)]
struct SceneArgs {
    /// Scene: PATH/scenes.toml:NAME (a manifest entry), PATH/model.obj, builtin:cornell,
    /// builtin:terrain:N or builtin:default (the bundled scene).
    #[arg(long, default_value = "builtin:default")]
    scene: String,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    height: u32,
    /// Largest image accepted, in pixels (width x height), checked before any work.
    #[arg(long, default_value_t = rtrt_worker::image_size::DEFAULT_MAX_PIXELS)]
    max_pixels: u64,
}

impl SceneArgs {
    /// Refuses an image larger than --max-pixels before anything is loaded.
    fn check_size(&self) -> Result<()> {
        rtrt_worker::image_size::check(self.width, self.height, self.max_pixels).map_err(anyhow::Error::msg)
    }
}

#[derive(Args, Debug)]
struct RenderArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Render threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Output image; the extension picks the format: PNG (.png), JPEG (.jpg, .jpeg), PPM (.ppm),
    /// BMP (.bmp) or OpenEXR (.exr: linear float, with the AOVs as channels Z, N.X, N.Y, N.Z when
    /// --aov-dir is given too).
    #[arg(long, default_value = "frame.png")]
    out: PathBuf,
    /// Also write depth.pfm (distance to the primary hit, +inf on a miss) and
    /// normal.pfm (shading normal) into this directory.
    #[arg(long)]
    aov_dir: Option<PathBuf>,
    /// Trace mode: single, packet4 (2x2, SSE4.1), packet8 (4x2, AVX2), packet16 (4x4, AVX-512),
    /// large (8x8, AVX2 or AVX-512) or auto (the fastest this CPU runs). The pixels are the same in every mode.
    #[arg(long, default_value = "auto")]
    mode: TraceMode,
    /// Mirror-reflection bounces.
    #[arg(long, default_value_t = 3)]
    max_depth: u32,
    /// Ray/triangle test: watertight (Woop, Benthin and Wald 2013; no ray slips between triangles) or
    /// bary (the paper's projected barycentric test, 0-7 % faster in packets). Each gives the same pixels in every mode.
    #[arg(long, default_value = "watertight")]
    triangle_test: TriangleTestKind,
    /// Tile edge in pixels.
    #[arg(long, default_value_t = 32)]
    tile_size: u32,
}

#[derive(Args, Debug)]
struct BenchArgs {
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

fn bench_cmd(a: BenchArgs) -> Result<()> {
    a.scene.check_size()?;
    let modes = if a.modes.is_empty() { TraceMode::available_modes() } else { a.modes };
    if let Some(obj) = a.obj {
        use anyhow::Context;
        use bench::peer::parse_vec3;
        let eye = parse_vec3(a.eye.as_deref().context("--eye is required with --obj")?)?;
        let o = bench::peer::PeerOptions {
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
        bench::peer::run(&o)?;
        return Ok(());
    }
    let mut o = bench::BenchOptions::new(&a.scene.scene);
    o.width = a.scene.width;
    o.height = a.scene.height;
    o.threads = a.threads;
    o.modes = modes;
    o.runs = a.runs.max(1);
    o.min_time_s = a.min_time;
    o.max_lights = a.max_lights;
    o.fps_1024 = !a.no_1024;
    o.specialisations = !a.no_specialisations;
    o.triangle_test = a.triangle_test;
    let r = bench::run(&o)?;
    match a.json {
        Some(p) if p.as_os_str() == "-" => println!("{}", serde_json::to_string_pretty(&r)?),
        Some(p) => std::fs::write(&p, serde_json::to_string_pretty(&r)?)?,
        None => print!("{}", bench::table(&r)),
    }
    Ok(())
}

#[derive(Args, Debug)]
struct AccuracyArgs {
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

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Some(Command::Render(a)) => a.scene.check_size().and_then(|()| {
            render_cmd::run(&render_cmd::RenderOptions {
                scene: a.scene.scene,
                width: a.scene.width,
                height: a.scene.height,
                threads: a.threads,
                out: a.out,
                aov_dir: a.aov_dir,
                mode: a.mode,
                triangle_test: a.triangle_test,
                max_depth: a.max_depth,
                tile_size: a.tile_size,
            })
        }),
        Some(Command::Bench(a)) => bench_cmd(a),
        Some(Command::Node(a)) => node::run_cli(a),
        Some(Command::Health(a)) => {
            if !(a.max_age.is_finite() && a.max_age >= 0.0) {
                anyhow::bail!("--max-age must be a non-negative number of seconds");
            }
            node::health::check(&a.file, std::time::Duration::from_secs_f64(a.max_age)).map_err(anyhow::Error::msg)
        }
        None if cli.node.master.is_some() => node::run_cli(cli.node),
        Some(Command::Accuracy(a)) => {
            a.scene.check_size()?;
            let tests =
                if a.triangle_test.is_empty() { accuracy::TriangleTestKind::ALL.to_vec() } else { a.triangle_test };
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
        None => {
            use clap::CommandFactory;
            Cli::command().print_help()?;
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rtrt-worker: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
