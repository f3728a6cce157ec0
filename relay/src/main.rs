//! `rtrt-relay --listen ADDR --to HOST:PORT --delay-ms D`: forwards every TCP
//! connection made to ADDR on to HOST:PORT, holding each byte for D
//! milliseconds in each direction, so a round trip costs 2D more. Once it
//! listens it prints `listening on IP:PORT` (the port the OS chose, for an
//! ADDR with port 0) on stdout.
//!
//! Why by hand: the usual tool for added latency is the kernel's `netem`
//! queueing discipline, which some hosts (this project's container hosts
//! among them) do not have, and no maintained crate is a delay line. The
//! relay adds latency only; the bandwidth cap stays with `tc tbf`
//! (`docker/shape-link.sh`), which every kernel has.
//!
//! Each direction is a delay line: a reader stamps every chunk it receives
//! with the time it may leave, and a writer sends chunks in order once their
//! time has come. Chunks in flight are bounded, so a fast sender meets
//! back-pressure instead of growing the relay's memory.

use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
use tokio::time::Instant;
use tracing::{info, warn};

/// Relays TCP connections with a fixed added delay each way.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Address to accept connections on, e.g. 0.0.0.0:7878.
    #[arg(long)]
    listen: String,
    /// Where to forward them, HOST:PORT (resolved at each connection).
    #[arg(long)]
    to: String,
    /// Milliseconds added to each direction.
    #[arg(long, default_value_t = 0.0)]
    delay_ms: f64,
}

/// Chunks a direction may hold in flight (each at most `CHUNK` bytes).
const IN_FLIGHT: usize = 1024;
/// Read size of one chunk.
const CHUNK: usize = 64 * 1024;

#[tokio::main]
async fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let args = Args::parse();
    if !(args.delay_ms.is_finite() && args.delay_ms >= 0.0) {
        anyhow::bail!("--delay-ms must be a non-negative number");
    }
    let delay = Duration::from_secs_f64(args.delay_ms / 1e3);
    let listener = TcpListener::bind(&args.listen).await.with_context(|| format!("listen on {}", args.listen))?;
    let local = listener.local_addr().context("the bound address")?;
    info!(listen = %local, to = %args.to, delay_ms = args.delay_ms, "relaying");
    // The bound address on stdout, for whoever asked for port 0.
    println!("listening on {local}");
    loop {
        let (inbound, peer) = listener.accept().await?;
        let to = args.to.clone();
        tokio::spawn(async move {
            match TcpStream::connect(&to).await {
                Ok(outbound) => {
                    info!(%peer, %to, "connection");
                    relay(inbound, outbound, delay).await;
                    info!(%peer, "closed");
                }
                Err(e) => warn!(%peer, %to, "cannot reach the target: {e}"),
            }
        });
    }
}

/// Pumps both directions until both have ended.
async fn relay(a: TcpStream, b: TcpStream, delay: Duration) {
    let _ = (a.set_nodelay(true), b.set_nodelay(true));
    let (ar, aw) = a.into_split();
    let (br, bw) = b.into_split();
    tokio::join!(delay_line(ar, bw, delay), delay_line(br, aw, delay));
}

/// Copies `from` to `to`, each chunk `delay` after it arrived; ends at EOF or
/// an error on either side, passing the end (shutdown) on.
async fn delay_line(mut from: OwnedReadHalf, mut to: OwnedWriteHalf, delay: Duration) {
    let (tx, mut rx) = mpsc::channel::<(Instant, Vec<u8>)>(IN_FLIGHT);
    let reader = async move {
        loop {
            let mut buf = vec![0u8; CHUNK];
            match from.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    buf.truncate(n);
                    if tx.send((Instant::now() + delay, buf)).await.is_err() {
                        break;
                    }
                }
            }
        }
    };
    let writer = async move {
        while let Some((due, bytes)) = rx.recv().await {
            tokio::time::sleep_until(due).await;
            if to.write_all(&bytes).await.is_err() {
                return;
            }
        }
        let _ = to.shutdown().await;
    };
    tokio::join!(reader, writer);
}
