//! The `rtrt-worker` binary: argument parsing only; the work is in the library.

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use rtrt_core::{TraceMode, TriangleTestKind};
use rtrt_worker::{node, render_cmd};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// rtrt render node, and single-machine render, bench and accuracy commands.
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
    Bench(rtrt_bench::cli::BenchArgs),
    /// Serve a master as a render node (the same as `rtrt-worker --master HOST:PORT`).
    Node(node::NodeArgs),
    /// Measure each triangle test's error against the double-precision reference.
    Accuracy(rtrt_bench::cli::AccuracyArgs),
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

#[derive(Args, Debug)]
struct RenderArgs {
    #[command(flatten)]
    scene: rtrt_bench::cli::SceneArgs,
    /// Render threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Output image; the extension picks the format: PNG (.png), JPEG (.jpg, .jpeg), PPM (.ppm),
    /// BMP (.bmp) or OpenEXR (.exr: linear 32-bit float, or 16-bit half float with --exr-half, with
    /// the AOVs as 32-bit channels Z, N.X, N.Y, N.Z when --aov-dir is given too).
    #[arg(long, default_value = "frame.png")]
    out: PathBuf,
    /// Write an OpenEXR --out's colour as 16-bit half floats (half the size; the AOVs stay 32-bit).
    #[arg(long)]
    exr_half: bool,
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
    /// Samples per pixel: sample 0 through each pixel's centre, the others
    /// spread over the pixel, averaged in linear light; bit for bit the
    /// frame a master shows after its camera has rested for N frames.
    #[arg(long, default_value_t = 1, value_name = "N")]
    spp: u32,
    #[command(flatten)]
    tree_cache: node::TreeCacheArgs,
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
                exr_half: a.exr_half,
                aov_dir: a.aov_dir,
                mode: a.mode,
                triangle_test: a.triangle_test,
                max_depth: a.max_depth,
                tile_size: a.tile_size,
                spp: a.spp,
                tree_cache: a.tree_cache.choice().resolve(&node::scene_store::default_cache_dir()),
            })
        }),
        Some(Command::Bench(a)) => rtrt_bench::cli::bench(a),
        Some(Command::Node(a)) => node::run_cli(a),
        Some(Command::Health(a)) => {
            if !(a.max_age.is_finite() && a.max_age >= 0.0) {
                anyhow::bail!("--max-age must be a non-negative number of seconds");
            }
            node::health::check(&a.file, std::time::Duration::from_secs_f64(a.max_age)).map_err(anyhow::Error::msg)
        }
        None if cli.node.master.is_some() => node::run_cli(cli.node),
        Some(Command::Accuracy(a)) => rtrt_bench::cli::accuracy(a),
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
        // Colour codes only on a terminal: container logs and files get plain text.
        .with_ansi(std::io::stderr().is_terminal())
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
