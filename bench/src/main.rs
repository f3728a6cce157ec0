//! The `rtrt-bench` binary: argument parsing only; the work is in the library.

use anyhow::Result;
use clap::{Parser, Subcommand};
use rtrt_bench::cli;
use std::process::ExitCode;

/// rtrt measurements: throughput (also a peer-harness tracer) and accuracy.
#[derive(Parser, Debug)]
#[command(name = "rtrt-bench", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Measure primary, shadow and incoherent ray throughput, shaded frame cost and memory (also a peer-harness tracer).
    Bench(cli::BenchArgs),
    /// Measure each triangle test's error against the double-precision reference.
    Accuracy(cli::AccuracyArgs),
    /// Fuzz the decoders of peer data and scene files: panics, broken promises, peak allocation.
    Fuzz(cli::FuzzArgs),
}

// Counts heap bytes, so `fuzz` can bound each input's allocation.
#[global_allocator]
static ALLOC: rtrt_bench::fuzz::CountingAlloc = rtrt_bench::fuzz::CountingAlloc;

fn run(c: Cli) -> Result<()> {
    match c.command {
        Command::Bench(a) => cli::bench(a),
        Command::Accuracy(a) => cli::accuracy(a),
        Command::Fuzz(a) => cli::fuzz(a),
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rtrt-bench: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
