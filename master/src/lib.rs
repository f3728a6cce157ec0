//! `rtrt-master`: the display host of the render cluster.
//!
//! What it is: a TCP server ([`server`], its shared state in [`hub`]) that
//! hands tile jobs from a [`queue::TileQueue`] to workers that pull them,
//! assembles their results into whole frames ([`assembler::FrameAssembler`]),
//! shows them ([`display`]) and counts everything ([`stats`]). The binary adds the
//! command line ([`config`]) and local worker processes ([`local_workers`]).
//!
//! What it is not: it renders nothing itself and never touches the wire
//! format directly (that is `rtrt-proto`); it loads a scene only to learn its
//! camera and to serve its files.
//!
//! Where to start reading: [`run`], then [`server`], then [`queue`].
//!
//! Invariants: a frame is shown only whole and in order; every job is a
//! lease that is taken back when its worker disconnects, errs or goes
//! silent; the first result for a job wins; no lock is held across an
//! await; a misbehaving peer costs its own connection, never the server.

pub mod assembler;
pub mod camera_path;
pub mod config;
pub mod display;
pub mod gate;
pub mod hub;
pub mod hud;
pub mod liveness;
pub mod local_workers;
pub mod queue;
pub mod scene;
pub mod server;
pub mod stats;
pub mod window;

use std::time::{Duration, Instant};

use rtrt_worker::image_out::{self, OutputFormat, Planes};
use tokio::net::TcpListener;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{info, warn};

pub use config::{Args, CameraChoice, Config, SceneInfo, SharedCamera, SharedSceneInfo, ShownFrame};

/// What a finished run leaves behind.
#[derive(Debug)]
pub struct RunSummary {
    /// The `--stats-json` document.
    pub stats: serde_json::Value,
    /// Frames shown.
    pub frames: u64,
    /// The last frame shown.
    pub last_frame: Option<ShownFrame>,
    /// Whether the run ended because every requested frame was shown (not
    /// by `shutdown`).
    pub all_frames_done: bool,
}

/// Serves `config.scene` to workers connecting to `listener` until
/// `config.frames` frames are shown or `shutdown` fires; then dismisses the
/// workers, writes `--stats-json`/`--out`/`--aov-dir` if configured, and returns.
pub async fn run(config: Config, listener: TcpListener, shutdown: CancellationToken) -> anyhow::Result<RunSummary> {
    // A name that cannot be written is an error before any work, not after it.
    let out_format = (config.out.as_deref().map(OutputFormat::for_path).transpose())
        .and_then(|f| f.map(|f| f.half_float(config.exr_half)).transpose())
        .map_err(anyhow::Error::msg)?;
    let spec = config.scene.clone();
    let scene = tokio::task::spawn_blocking(move || scene::prepare(&spec))
        .await?
        .map_err(|e| anyhow::anyhow!("cannot load scene {}: {e}", config.scene))?;
    if let Some(info) = &config.scene_info {
        let _ = info.set(SceneInfo { camera: scene.camera, bounds: scene.bounds });
    }
    info!(
        scene = %scene.spec,
        triangles_loaded = scene.triangles,
        files = scene.files.len(),
        hash = %scene.hash,
        addr = %listener.local_addr()?,
        "serving"
    );
    let (stats_json, out, stats_interval) = (config.stats_json.clone(), config.out.clone(), config.stats_interval);
    let aov_dir = config.aov_dir.clone();
    let rates_sink = config.rates_sink.clone();
    let health_file = config.health_file.clone();
    let finished = CancellationToken::new();
    let stop = CancellationToken::new();
    let (token, channel) = (config.token.clone(), config.channel);
    let hub = hub::Hub::new(config, &scene, finished.clone());
    let shared = server::Shared::new(hub, scene, token, channel, stop.clone());
    let tracker = TaskTracker::new();
    tracker.spawn(server::accept_loop(listener, shared.clone(), tracker.clone()));

    // Lease expiry, late jobs and the once-a-second statistics line. The
    // tick is short because a job that turns late while every fast worker
    // waits idle is copied only when a connection is woken.
    let ticker_shared = shared.clone();
    let ticker_stop = stop.clone();
    tracker.spawn(async move {
        let mut expiry = tokio::time::interval(Duration::from_millis(10));
        let mut last_stats = Instant::now();
        let mut last_health: Option<Instant> = None;
        loop {
            tokio::select! {
                _ = ticker_stop.cancelled() => break,
                _ = expiry.tick() => {}
            }
            let now = Instant::now();
            if let Some(path) = &health_file {
                if last_health.is_none_or(|t| now - t >= Duration::from_secs(1)) {
                    last_health = Some(now);
                    rtrt_worker::node::health::touch(path);
                }
            }
            let (expired, copy_due, rates, extra) = {
                let mut hub = ticker_shared.lock();
                let expired = hub.expire(now);
                // A window camera that moved after a rest is work again, too.
                let copy_due = hub.queue.copy_due(now) || hub.window_camera_moved();
                let rates = (now - last_stats >= stats_interval).then(|| {
                    last_stats = now;
                    hub.sync_paces(now);
                    let mut r = hub.stats.tick(now);
                    r.holding_back = hub.holding_back(now);
                    r
                });
                let extra = (hub.stats.frames(), hub.stats.lost_jobs, hub.stats.tiles_unchanged, hub.stats.tiles);
                (expired, copy_due, rates, extra)
            };
            if expired > 0 || copy_due {
                ticker_shared.bump();
            }
            if let Some(r) = rates {
                let (frames, lost, unchanged, tiles) = extra;
                let holding_back = r.holding_back.as_ref().map_or_else(
                    || "-".to_string(),
                    |h| format!("{} (worker {}, job out {} ms)", h.name, h.worker, h.held_ms),
                );
                let p = r.per_frame.unwrap_or_default();
                let bound = |b: Option<f64>| b.map_or_else(|| "-".to_string(), |v| format!("{v:.0}"));
                info!(
                    fps = format_args!("{:.1}", r.fps),
                    wire_mb_s = format_args!("{:.2}", r.wire_mb_per_s),
                    raw_mb_s = format_args!("{:.2}", r.raw_mb_per_s),
                    wire_kb_frame = format_args!("{:.1}", p.wire_bytes / 1e3),
                    raw_kb_frame = format_args!("{:.1}", p.raw_bytes / 1e3),
                    msg_kb_frame = format_args!("{:.1}", p.message_bytes / 1e3),
                    fps_bound_100mbit = %bound(p.link_bound_fps_100mbit),
                    fps_bound_1gbit = %bound(p.link_bound_fps_1gbit),
                    workers = r.workers,
                    frames,
                    lost_jobs = lost,
                    unchanged_tiles = unchanged,
                    tiles,
                    holding_back = %holding_back,
                    "stats"
                );
                if r.per_worker.iter().any(|w| w.loading_s.is_some()) {
                    info!("{}", hud::loading_headline(&r));
                }
                if let Some(sink) = &rates_sink {
                    let _ = sink.send(r);
                }
            }
        }
    });

    tokio::select! {
        _ = shutdown.cancelled() => info!("shutting down"),
        _ = finished.cancelled() => info!("all frames done"),
    }
    let all_frames_done = finished.is_cancelled();
    stop.cancel();
    tracker.close();
    if tokio::time::timeout(Duration::from_secs(5), tracker.wait()).await.is_err() {
        warn!("some worker connections did not close in time");
    }
    let (stats, frames, last_frame) = {
        let mut hub = shared.lock();
        hub.sync_paces(Instant::now());
        (hub.stats.summary(Instant::now()), hub.stats.frames() as u64, hub.last_frame.clone())
    };
    if let Some(path) = stats_json {
        let text = serde_json::to_string_pretty(&stats)?;
        std::fs::write(&path, text).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    }
    if let (Some(path), Some(format), Some(f)) = (out, out_format, &last_frame) {
        let frame = f.frame.clone();
        tokio::task::spawn_blocking(move || {
            let planes = Planes {
                width: frame.width,
                height: frame.height,
                rgb: &frame.pixels,
                depth: frame.depth.as_deref(),
                normal: frame.normal.as_deref(),
            };
            image_out::write(&path, format, &planes)
        })
        .await?
        .map_err(anyhow::Error::msg)?;
    }
    if let Some(dir) = aov_dir {
        match &last_frame {
            Some(f) => {
                let frame = f.frame.clone();
                tokio::task::spawn_blocking(move || write_aovs(&dir, &frame)).await??;
            }
            None => warn!("no frame was finished: no AOVs to write to {}", dir.display()),
        }
    }
    Ok(RunSummary { stats, frames, last_frame, all_frames_done })
}

/// Writes `frame`'s AOVs as `dir/depth.pfm` and `dir/normal.pfm`, with the
/// writer `rtrt-worker render --aov-dir` uses, so the files are byte for byte
/// the same for the same scene, camera and size.
fn write_aovs(dir: &std::path::Path, frame: &assembler::Frame) -> anyhow::Result<()> {
    use anyhow::Context;
    let (Some(depth), Some(normal)) = (&frame.depth, &frame.normal) else {
        anyhow::bail!("frame {} carries no AOVs", frame.id);
    };
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let (w, h) = (frame.width, frame.height);
    rtrt_worker::pfm::write_gray(&dir.join("depth.pfm"), w, h, depth)
        .with_context(|| format!("cannot write {}", dir.join("depth.pfm").display()))?;
    rtrt_worker::pfm::write_rgb(&dir.join("normal.pfm"), w, h, normal)
        .with_context(|| format!("cannot write {}", dir.join("normal.pfm").display()))?;
    info!(
        depth = %dir.join("depth.pfm").display(),
        normal = %dir.join("normal.pfm").display(),
        frame = frame.id,
        "wrote the last frame's AOVs"
    );
    Ok(())
}
