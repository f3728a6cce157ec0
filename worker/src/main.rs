//! `rtrt-worker`: a render node for an rtrt master (`--master HOST:PORT`),
//! also the home of the single-machine commands.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use rtrt_worker::node;

/// rtrt render worker.
#[derive(Parser, Debug)]
#[command(version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    /// What to do; without a subcommand, serve the master given by --master.
    #[command(subcommand)]
    command: Option<Command>,
    /// Network node options (the default mode).
    #[command(flatten)]
    node: node::NodeArgs,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
enum Command {
    /// Serve a master as a render node (the same as giving --master without a subcommand).
    Node(node::NodeArgs),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .init();
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Node(args)) => run_node(args),
        None => run_node(cli.node),
    }
}

/// Runs the network node until it is dismissed; non-zero on refusal or error.
fn run_node(args: node::NodeArgs) -> ExitCode {
    let config = match node::NodeConfig::from_args(args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("rtrt-worker: {e}");
            return ExitCode::from(2);
        }
    };
    let rt = match tokio::runtime::Runtime::new() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("rtrt-worker: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let shutdown = tokio_util::sync::CancellationToken::new();
    let on_signal = shutdown.clone();
    rt.spawn(async move {
        if tokio::signal::ctrl_c().await.is_ok() {
            on_signal.cancel();
        }
    });
    match rt.block_on(node::run(config, shutdown)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(node::NodeError::Rejected(reason)) => {
            eprintln!("rtrt-worker: rejected by master: {reason}");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("rtrt-worker: {e}");
            ExitCode::FAILURE
        }
    }
}
