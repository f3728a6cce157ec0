//! What the cluster tests share: a master started in this process on
//! 127.0.0.1:0, real worker tasks against it, hand-made protocol peers that
//! misbehave on purpose, a proxy that cuts connections, and the check that
//! every assembled frame equals `rtrt_core::render_image` bit for bit.

// Each test file uses its own part of this module.
#![allow(dead_code)]

use std::sync::mpsc::Receiver;
use std::time::Duration;

use rtrt_core::{Camera, PreparedScene, RenderSettings, TraceMode, TriangleTestKind};
use rtrt_master::{CameraChoice, Config, RunSummary, ShownFrame};
use rtrt_worker::node::{self, NodeConfig, NodeError};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;

pub const TOKEN: &str = "test-token-0123456789";
pub const SIZE: u32 = 128;

/// A running master.
pub struct Master {
    pub addr: String,
    pub handle: JoinHandle<anyhow::Result<RunSummary>>,
    pub shutdown: CancellationToken,
    pub frames: Receiver<ShownFrame>,
}

pub async fn start_master(scene: &str, frames: Option<u64>, camera: CameraChoice) -> Master {
    start_master_with(scene, frames, camera, |_| {}).await
}

pub async fn start_master_with(
    scene: &str,
    frames: Option<u64>,
    camera: CameraChoice,
    tweak: impl FnOnce(&mut Config),
) -> Master {
    // RUST_LOG=debug shows the master's and workers' logs of a failing test.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_test_writer()
        .try_init();
    let mut cfg = Config::new(scene, TOKEN);
    cfg.width = SIZE;
    cfg.height = SIZE;
    // Four tiles a frame, so workers share frames and leases can be lost.
    cfg.tile_size = 64;
    cfg.frames = frames;
    cfg.camera = camera;
    cfg.policy.lease_timeout = Duration::from_secs(2);
    let (tx, rx) = std::sync::mpsc::channel();
    cfg.frame_sink = Some(tx);
    tweak(&mut cfg);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let shutdown = CancellationToken::new();
    let handle = tokio::spawn(rtrt_master::run(cfg, listener, shutdown.clone()));
    Master { addr, handle, shutdown, frames: rx }
}

pub fn worker_config(addr: &str, token: &str, threads: usize, cache: &std::path::Path) -> NodeConfig {
    let mut c = NodeConfig::new(addr, token);
    c.threads = threads;
    c.cache_dir = cache.to_path_buf();
    c.retry_for = Duration::from_secs(2);
    c
}

pub fn start_worker(cfg: NodeConfig) -> (JoinHandle<Result<(), NodeError>>, CancellationToken) {
    let stop = CancellationToken::new();
    (tokio::spawn(node::run(cfg, stop.clone())), stop)
}

/// Stops a master that renders until shut down; see [`finish`].
pub async fn shut_down(m: Master) -> (RunSummary, Vec<ShownFrame>) {
    m.shutdown.cancel();
    finish(m).await
}

/// Waits for the master's run to end; returns its summary and every frame it showed.
pub async fn finish(m: Master) -> (RunSummary, Vec<ShownFrame>) {
    let summary = tokio::time::timeout(Duration::from_secs(60), m.handle)
        .await
        .expect("the run finishes in time")
        .unwrap()
        .expect("the run succeeds");
    (summary, m.frames.try_iter().collect())
}

/// Waits until `n` frames have been shown, collecting them.
pub async fn wait_frames(rx: &Receiver<ShownFrame>, seen: &mut Vec<ShownFrame>, n: usize) {
    wait_frames_until(rx, seen, |shown| shown >= n).await
}

/// Waits until `until` holds for the number of frames shown so far
/// (at most 60 s), collecting them.
pub async fn wait_frames_until(
    rx: &Receiver<ShownFrame>,
    seen: &mut Vec<ShownFrame>,
    mut until: impl FnMut(usize) -> bool,
) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
    while !until(seen.len()) {
        seen.extend(rx.try_iter());
        assert!(tokio::time::Instant::now() < deadline, "only {} frames in time", seen.len());
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// Every frame equals a whole-image render of its camera, bit for bit, and ids run 0.. in order.
pub fn assert_frames_exact(spec: &str, frames: &[ShownFrame]) {
    assert_frames_exact_with(spec, frames, TriangleTestKind::default());
}

/// As [`assert_frames_exact`], for frames rendered with `test`.
pub fn assert_frames_exact_with(spec: &str, frames: &[ShownFrame], test: TriangleTestKind) {
    let desc = rtrt_scenes::load_scene(spec).unwrap().desc;
    let scene = PreparedScene::build(desc).unwrap();
    let settings = RenderSettings {
        width: SIZE,
        height: SIZE,
        mode: TraceMode::Single,
        triangle_test: test,
        ..Default::default()
    };
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.frame.id, i as u64, "frames in order, none skipped");
        let camera = Camera::new(&f.camera, SIZE, SIZE).unwrap();
        let reference = rtrt_core::render_image(&scene, &camera, &settings, 2);
        assert!(f.frame.pixels == reference, "frame {i} differs from render_image");
    }
}

/// `rtrt-worker` in the same target folder as this test's master binary.
pub fn worker_bin() -> Option<std::path::PathBuf> {
    let master = std::path::PathBuf::from(env!("CARGO_BIN_EXE_rtrt-master"));
    let p = master.with_file_name(format!("rtrt-worker{}", std::env::consts::EXE_SUFFIX));
    p.is_file().then_some(p)
}

/// How a hand-made protocol peer misbehaves after joining properly.
#[derive(Clone, Copy)]
pub enum Fake {
    /// Takes jobs and never answers (but keeps heartbeating).
    Stall,
    /// Answers every job, a little slowly, with black pixels (correctly hashed).
    Lie,
    /// Never finishes loading the scene.
    NeverReady,
    /// Says it is building, 40 % done, and never gets ready.
    Building,
    /// Says it has done more than all of its load.
    BadProgress,
}

/// A peer's connection to the master at `addr`, through the handshake, as a
/// worker called `name` that claims `threads` threads.
pub async fn join_as(
    addr: &str,
    name: &str,
    threads: u32,
) -> tokio_util::codec::Framed<
    tokio::net::TcpStream,
    rtrt_proto::FrameCodec<rtrt_proto::MasterMsg, rtrt_proto::WorkerMsg>,
> {
    use rtrt_proto::*;
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    // As real workers do: without it Nagle holds small results for a delayed ACK.
    s.set_nodelay(true).unwrap();
    let hello = WorkerHello {
        version: PROTOCOL_VERSION,
        name: name.into(),
        threads,
        simd: "none".into(),
        cached_scenes: vec![],
    };
    let joined = client_handshake(&mut s, &hello, TOKEN, Duration::from_secs(5)).await.unwrap();
    tokio_util::codec::Framed::new(s, FrameCodec::<MasterMsg, WorkerMsg>::with_channel(joined.channel))
}

/// A worker written directly against rtrt-proto, to misbehave on purpose.
pub async fn fake_worker(addr: &str, name: &str, how: Fake) -> JoinHandle<()> {
    use futures::{SinkExt, StreamExt};
    use rtrt_proto::*;
    let mut f = join_as(addr, name, 1).await;
    tokio::spawn(async move {
        while let Some(Ok(msg)) = f.next().await {
            let reply = match msg {
                MasterMsg::LoadScene { scene_id, .. } => match how {
                    Fake::NeverReady => None,
                    Fake::Building | Fake::BadProgress => {
                        let permille = Some(if matches!(how, Fake::Building) { 400 } else { 5000 });
                        Some(WorkerMsg::LoadProgress(LoadProgress { scene_id, stage: LoadStage::Building, permille }))
                    }
                    _ => Some(WorkerMsg::SceneReady { scene_id, stats: BuildStatsMsg::default() }),
                },
                MasterMsg::Heartbeat { seq } => Some(WorkerMsg::Heartbeat { seq, jobs_in_flight: 0 }),
                MasterMsg::TileJob { frame_id, job_id, rect } => match how {
                    Fake::Stall | Fake::NeverReady | Fake::Building | Fake::BadProgress => None,
                    Fake::Lie => {
                        // Slow enough that the honest worker gets ready and shares the work.
                        tokio::time::sleep(Duration::from_millis(3)).await;
                        let black = vec![0u8; rect.rgb_len().unwrap()];
                        Some(WorkerMsg::TileResult(TileResult {
                            frame_id,
                            job_id,
                            rect,
                            pixels_hash: pixels_hash(&black),
                            encoding: PixelEncoding::Raw(black),
                            render_us: 1,
                        }))
                    }
                },
                MasterMsg::Shutdown { .. } => break,
                _ => None,
            };
            if let Some(r) = reply {
                if f.send(r).await.is_err() {
                    break;
                }
            }
        }
    })
}

/// A TCP proxy to `target`; notifying the returned `Notify` cuts every
/// connection open at that moment (later ones pass normally).
pub async fn cutting_proxy(target: String) -> (String, std::sync::Arc<tokio::sync::Notify>, JoinHandle<()>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let cut = std::sync::Arc::new(tokio::sync::Notify::new());
    let cut2 = cut.clone();
    let acceptor = tokio::spawn(async move {
        while let Ok((mut inbound, _)) = listener.accept().await {
            let Ok(mut outbound) = tokio::net::TcpStream::connect(&target).await else { continue };
            let _ = inbound.set_nodelay(true);
            let _ = outbound.set_nodelay(true);
            let cut = cut2.clone();
            tokio::spawn(async move {
                tokio::select! {
                    _ = tokio::io::copy_bidirectional(&mut inbound, &mut outbound) => {}
                    _ = cut.notified() => {}
                }
            });
        }
    });
    (addr, cut, acceptor)
}

/// The bits of a float plane, so that comparisons are bit for bit (NaN and -0 included).
pub fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}
