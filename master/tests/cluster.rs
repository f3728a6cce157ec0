//! The real master and real workers over loopback TCP, in one process.
//!
//! Every test starts `rtrt_master::run` on 127.0.0.1:0 and
//! `rtrt_worker::node::run` tasks against it, renders a few frames of a small
//! scene, and checks the assembled frames against `rtrt_core::render_image`
//! bit for bit.
//!
//! Tests:
//! * `one_worker_orbit_matches_render_image`, `three_workers_mixed_modes_static_matches_render_image`
//! * `worker_killed_mid_run_loses_no_frame`
//! * `wrong_token_is_rejected_and_others_keep_working`
//! * `garbage_and_oversized_prefix_do_not_hurt_the_master`
//! * `worker_joining_mid_run_gets_work`
//! * `file_scene_is_uploaded_once_then_cached`
//! * `worker_still_loading_does_not_hold_back_others`
//! * `worker_reconnects_after_a_cut_connection`
//! * `worker_exits_cleanly_when_the_master_vanishes`
//! * `stalled_worker_loses_its_leases`, `copies_route_around_a_stalled_worker`,
//!   `verify_catches_a_lying_worker`, `verify_passes_honest_workers`
//! * `aovs_of_every_frame_match_render_image`, `result_without_asked_aovs_costs_the_connection`
//! * `a_still_window_camera_is_rendered_once`, `a_resting_window_camera_converges_then_goes_quiet`
//! * `worker_binary_with_wrong_token_exits_non_zero` (needs the rtrt-worker binary built)

use std::sync::mpsc::Receiver;
use std::time::Duration;

use rtrt_core::{Camera, PreparedScene, RenderSettings, TraceMode, TriangleTestKind};
use rtrt_master::stats::{LoadNote, Rates};
use rtrt_master::{CameraChoice, Config, RunSummary, ShownFrame};
use rtrt_proto::LoadStage;
use rtrt_worker::node::{self, NodeConfig, NodeError};
use tokio::io::AsyncWriteExt;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;

const TOKEN: &str = "test-token-0123456789";
const SIZE: u32 = 128;

/// A running master.
struct Master {
    addr: String,
    handle: JoinHandle<anyhow::Result<RunSummary>>,
    shutdown: CancellationToken,
    frames: Receiver<ShownFrame>,
}

async fn start_master(scene: &str, frames: Option<u64>, camera: CameraChoice) -> Master {
    start_master_with(scene, frames, camera, |_| {}).await
}

async fn start_master_with(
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

fn worker_config(addr: &str, token: &str, threads: usize, cache: &std::path::Path) -> NodeConfig {
    let mut c = NodeConfig::new(addr, token);
    c.threads = threads;
    c.cache_dir = cache.to_path_buf();
    c.retry_for = Duration::from_secs(2);
    c
}

fn start_worker(cfg: NodeConfig) -> (JoinHandle<Result<(), NodeError>>, CancellationToken) {
    let stop = CancellationToken::new();
    (tokio::spawn(node::run(cfg, stop.clone())), stop)
}

async fn finish(m: Master) -> (RunSummary, Vec<ShownFrame>) {
    let summary = tokio::time::timeout(Duration::from_secs(60), m.handle)
        .await
        .expect("the run finishes in time")
        .unwrap()
        .expect("the run succeeds");
    (summary, m.frames.try_iter().collect())
}

/// Waits until `n` frames have been shown, collecting them.
async fn wait_frames(rx: &Receiver<ShownFrame>, seen: &mut Vec<ShownFrame>, n: usize) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    while seen.len() < n {
        seen.extend(rx.try_iter());
        assert!(tokio::time::Instant::now() < deadline, "only {} frames in time", seen.len());
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// Every frame equals a whole-image render of its camera, bit for bit, and ids run 0.. in order.
fn assert_frames_exact(spec: &str, frames: &[ShownFrame]) {
    assert_frames_exact_with(spec, frames, TriangleTestKind::default());
}

/// As [`assert_frames_exact`], for frames rendered with `test`.
fn assert_frames_exact_with(spec: &str, frames: &[ShownFrame], test: TriangleTestKind) {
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_worker_orbit_matches_render_image() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", Some(4), CameraChoice::Orbit(5.0)).await;
    let (w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (summary, frames) = finish(m).await;
    assert_eq!(frames.len(), 4);
    assert_frames_exact("builtin:cornell", &frames);
    assert_ne!(frames[0].frame.pixels, frames[3].frame.pixels, "the orbit moves the camera");
    assert_eq!(summary.stats["frames"], 4);
    // Nobody asked for AOVs: none were rendered or sent.
    assert!(frames.iter().all(|f| f.frame.depth.is_none() && f.frame.normal.is_none()));
    assert_eq!(summary.stats["aov_wire_bytes"], 0);
    assert!(summary.stats["message_bytes_per_frame"].as_f64().unwrap() > 0.0);
    // Dismissed by the master: the worker ends cleanly.
    tokio::time::timeout(Duration::from_secs(10), w).await.unwrap().unwrap().unwrap();
}

/// The master's `--triangle-test` reaches every worker: asked for the
/// paper's test (not the default), the frames equal a bary render, in
/// whatever mode each worker traces.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bary_cluster_matches_bary_render() {
    let cache = tempfile::tempdir().unwrap();
    let spec = "builtin:default";
    let m = start_master_with(spec, Some(3), CameraChoice::Orbit(7.0), |c| {
        c.triangle_test = TriangleTestKind::Bary;
    })
    .await;
    let mut single = worker_config(&m.addr, TOKEN, 1, cache.path());
    single.mode = Some(TraceMode::Single);
    let (_a, _) = start_worker(single);
    let (_b, _) = start_worker(worker_config(&m.addr, TOKEN, 1, cache.path()));
    let (_, frames) = finish(m).await;
    assert_eq!(frames.len(), 3);
    assert_frames_exact_with(spec, &frames, TriangleTestKind::Bary);
    // The test can tell: the default (watertight) test gives other pixels on these views.
    let scene = PreparedScene::build(rtrt_scenes::load_scene(spec).unwrap().desc).unwrap();
    let default = RenderSettings { width: SIZE, height: SIZE, mode: TraceMode::Single, ..Default::default() };
    assert_eq!(default.triangle_test, TriangleTestKind::Watertight);
    let differs = frames.iter().any(|f| {
        let camera = Camera::new(&f.camera, SIZE, SIZE).unwrap();
        rtrt_core::render_image(&scene, &camera, &default, 2) != f.frame.pixels
    });
    assert!(differs, "bary and watertight agree on every pixel here: the test proves nothing");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_workers_mixed_modes_static_matches_render_image() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", Some(10), CameraChoice::Static).await;
    // Mixed trace modes (as --local-worker-modes gives; a mode the CPU lacks
    // falls back to a narrower one): the pixels must not care.
    let modes = [Some(TraceMode::Single), Some(TraceMode::Packet16), Some(TraceMode::Auto)];
    let workers: Vec<_> = modes
        .into_iter()
        .map(|mode| {
            let mut c = worker_config(&m.addr, TOKEN, 1, cache.path());
            c.mode = mode;
            start_worker(c)
        })
        .collect();
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    let s = &summary.stats;
    assert_eq!(s["frames"], 10);
    assert!(s["tiles_unchanged"].as_u64().unwrap() > 0, "a static camera sends unchanged tiles: {s}");
    assert!(s["compression_ratio"].as_f64().unwrap() > 1.0, "{s}");
    // A fast run may end before the last worker has even connected.
    assert!((1..=3).contains(&s["workers"].as_array().unwrap().len()), "{s}");
    for (w, _) in workers {
        tokio::time::timeout(Duration::from_secs(10), w).await.unwrap().unwrap().unwrap();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn worker_killed_mid_run_loses_no_frame() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", None, CameraChoice::Orbit(3.0)).await;
    let mut vc = worker_config(&m.addr, TOKEN, 1, cache.path());
    vc.name = "victim".into();
    let (victim, _) = start_worker(vc);
    let others: Vec<_> = (0..2).map(|_| start_worker(worker_config(&m.addr, TOKEN, 1, cache.path()))).collect();
    let mut seen = Vec::new();
    wait_frames(&m.frames, &mut seen, 3).await;
    // Abrupt death: the task and its socket vanish without a goodbye.
    victim.abort();
    let target = seen.len() + 8;
    wait_frames(&m.frames, &mut seen, target).await;
    m.shutdown.cancel();
    let (summary, rest) = finish(m).await;
    seen.extend(rest);
    assert_frames_exact("builtin:cornell", &seen);
    let workers = summary.stats["workers"].as_array().unwrap().clone();
    assert!(workers.iter().any(|w| w["name"] == "victim"), "{workers:?}");
    drop(others);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_token_is_rejected_and_others_keep_working() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", None, CameraChoice::Static).await;
    let bad = node::run(worker_config(&m.addr, "not-the-token", 1, cache.path()), CancellationToken::new());
    match tokio::time::timeout(Duration::from_secs(10), bad).await.unwrap() {
        Err(NodeError::Rejected(reason)) => assert!(reason.contains("authentication"), "{reason}"),
        other => panic!("expected a rejection, got {other:?}"),
    }
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let mut seen = Vec::new();
    wait_frames(&m.frames, &mut seen, 2).await;
    m.shutdown.cancel();
    let (summary, _) = finish(m).await;
    assert!(summary.stats["rejected_peers"].as_u64().unwrap() >= 1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn garbage_and_oversized_prefix_do_not_hurt_the_master() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", Some(3), CameraChoice::Static).await;
    let mut garbage = tokio::net::TcpStream::connect(&m.addr).await.unwrap();
    let noise: Vec<u8> = (0..4096u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
    garbage.write_all(&noise).await.unwrap();
    let mut huge = tokio::net::TcpStream::connect(&m.addr).await.unwrap();
    huge.write_all(&u32::MAX.to_le_bytes()).await.unwrap();
    huge.write_all(&[0u8; 64]).await.unwrap();
    let mut half = tokio::net::TcpStream::connect(&m.addr).await.unwrap();
    half.write_all(&[8, 0]).await.unwrap();
    drop(half);
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    assert!(summary.stats["rejected_peers"].as_u64().unwrap() >= 2, "{}", summary.stats);
    drop((garbage, huge));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn worker_joining_mid_run_gets_work() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", None, CameraChoice::Orbit(1.0)).await;
    let (_first, _) = start_worker(worker_config(&m.addr, TOKEN, 1, cache.path()));
    let mut seen = Vec::new();
    wait_frames(&m.frames, &mut seen, 2).await;
    let mut late = worker_config(&m.addr, TOKEN, 1, cache.path());
    late.name = "late".into();
    let (_second, _) = start_worker(late);
    // It needs a moment to load the scene, and its first jobs may be copied
    // by the warm first worker while it starts: give it a second of frames.
    let target = seen.len() + 12;
    wait_frames(&m.frames, &mut seen, target).await;
    tokio::time::sleep(Duration::from_secs(1)).await;
    m.shutdown.cancel();
    let (summary, _) = finish(m).await;
    let workers = summary.stats["workers"].as_array().unwrap().clone();
    let late = workers.iter().find(|w| w["name"] == "late").expect("the late worker is listed");
    assert!(late["tiles"].as_u64().unwrap() > 0, "{workers:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn file_scene_is_uploaded_once_then_cached() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("models").join("room.obj");
    std::fs::create_dir_all(obj.parent().unwrap()).unwrap();
    std::fs::write(
        &obj,
        "mtllib room.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nv 0 1 0\n\
         usemtl red\nf 1 2 3 4\nf 1 2 5\nf 2 3 5\n",
    )
    .unwrap();
    std::fs::write(obj.with_extension("mtl"), "newmtl red\nKd 0.8 0.2 0.2\nKa 0.1 0.1 0.1\n").unwrap();
    let spec = obj.display().to_string();
    // A worker-side copy that differs from the master's (another colour).
    // The master's scene root is the OBJ's folder (it holds every file).
    let stale = tempfile::tempdir().unwrap();
    std::fs::copy(&obj, stale.path().join("room.obj")).unwrap();
    std::fs::write(stale.path().join("room.mtl"), "newmtl red\nKd 0.2 0.8 0.2\n").unwrap();
    let root = obj.parent().unwrap();
    let cache = tempfile::tempdir().unwrap();
    let empty_cache = tempfile::tempdir().unwrap();
    // (scenes dir, cache, uploads expected)
    let rounds = [
        (Some(stale.path()), cache.path(), 1), // stale local copy: upload into the cache
        (Some(stale.path()), cache.path(), 0), // restarted: found in the cache
        (Some(root), empty_cache.path(), 0),   // matching local copy: used in place
    ];
    for (round, (scenes_dir, cache_dir, expected)) in rounds.into_iter().enumerate() {
        let m = start_master(&spec, Some(2), CameraChoice::Static).await;
        let mut wc = worker_config(&m.addr, TOKEN, 2, cache_dir);
        wc.scenes_dir = scenes_dir.map(|p| p.to_path_buf());
        // The scene files' cache is under test: no built scene may stand in for them.
        wc.tree_cache = rtrt_worker::node::TreeCacheDir::Off;
        let (w, _) = start_worker(wc);
        let (summary, frames) = finish(m).await;
        assert_frames_exact(&spec, &frames);
        assert_eq!(summary.stats["scene_uploads"], expected, "round {round}");
        tokio::time::timeout(Duration::from_secs(10), w).await.unwrap().unwrap().unwrap();
        if round == 1 {
            // Corrupt the cache entry: the next worker using it must notice and fetch again.
            let entry = std::fs::read_dir(cache.path()).unwrap().flatten().find(|e| e.path().is_dir()).unwrap();
            std::fs::write(entry.path().join("room.mtl"), "newmtl red\nKd 0 0 1\n").unwrap();
        }
    }
    let m = start_master(&spec, Some(2), CameraChoice::Static).await;
    let mut wc = worker_config(&m.addr, TOKEN, 2, cache.path());
    wc.tree_cache = rtrt_worker::node::TreeCacheDir::Off;
    let (w, _) = start_worker(wc);
    let (summary, frames) = finish(m).await;
    assert_frames_exact(&spec, &frames);
    assert_eq!(summary.stats["scene_uploads"], 1, "a corrupted cache entry is replaced");
    tokio::time::timeout(Duration::from_secs(10), w).await.unwrap().unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn worker_binary_with_wrong_token_exits_non_zero() {
    let Some(bin) = worker_bin() else {
        eprintln!("skipped: the rtrt-worker binary is not built (cargo build -p rtrt-worker)");
        return;
    };
    let m = start_master("builtin:cornell", None, CameraChoice::Static).await;
    let out = tokio::process::Command::new(bin)
        .args(["--master", &m.addr, "--threads", "1"])
        .env("RTRT_TOKEN", "wrong")
        .output();
    let out = tokio::time::timeout(Duration::from_secs(20), out).await.unwrap().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("rejected by master"), "{stderr}");
    m.shutdown.cancel();
    finish(m).await;
}

/// `rtrt-worker` in the same target folder as this test's master binary.
fn worker_bin() -> Option<std::path::PathBuf> {
    let master = std::path::PathBuf::from(env!("CARGO_BIN_EXE_rtrt-master"));
    let p = master.with_file_name(format!("rtrt-worker{}", std::env::consts::EXE_SUFFIX));
    p.is_file().then_some(p)
}

/// How a hand-made protocol peer misbehaves after joining properly.
#[derive(Clone, Copy)]
enum Fake {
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

/// A worker written directly against rtrt-proto, to misbehave on purpose.
async fn fake_worker(addr: &str, name: &str, how: Fake) -> JoinHandle<()> {
    use futures::{SinkExt, StreamExt};
    use rtrt_proto::*;
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    // As real workers do: without it Nagle holds small results for a delayed ACK.
    s.set_nodelay(true).unwrap();
    let hello = WorkerHello {
        version: PROTOCOL_VERSION,
        name: name.into(),
        threads: 1,
        simd: "none".into(),
        cached_scenes: vec![],
    };
    let joined = client_handshake(&mut s, &hello, TOKEN, Duration::from_secs(5)).await.unwrap();
    let mut f = tokio_util::codec::Framed::new(s, FrameCodec::<MasterMsg, WorkerMsg>::with_channel(joined.channel));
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stalled_worker_loses_its_leases() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master_with("builtin:cornell", Some(4), CameraChoice::Orbit(2.0), |c| {
        c.policy.lease_timeout = Duration::from_millis(300);
        // No speculative copies: only lease expiry can free the hoarded jobs.
        c.policy.max_speculative = 0;
    })
    .await;
    // The staller joins first and grabs the first jobs of frame 0.
    let staller = fake_worker(&m.addr, "staller", Fake::Stall).await;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    assert!(summary.stats["lost_jobs"].as_u64().unwrap() >= 1, "{}", summary.stats);
    staller.abort();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn copies_route_around_a_stalled_worker() {
    let cache = tempfile::tempdir().unwrap();
    // Leases would take a minute to expire: copies must finish the frames.
    let m = start_master_with("builtin:cornell", Some(3), CameraChoice::Orbit(2.0), |c| {
        c.policy.lease_timeout = Duration::from_secs(60);
    })
    .await;
    let staller = fake_worker(&m.addr, "staller", Fake::Stall).await;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    assert!(summary.stats["duplicates_sent"].as_u64().unwrap() >= 1, "{}", summary.stats);
    assert!(summary.stats["copies_won"].as_u64().unwrap() >= 1, "{}", summary.stats);
    assert_eq!(summary.stats["lost_jobs"], 0);
    staller.abort();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_of_a_worker_that_quits_are_counted_as_abandoned() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", Some(3), CameraChoice::Orbit(2.0)).await;
    // The quitter takes the first jobs and drops its connection unanswered.
    let quitter = fake_worker(&m.addr, "quitter", Fake::Stall).await;
    tokio::time::sleep(Duration::from_millis(100)).await;
    quitter.abort();
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    assert!(summary.stats["abandoned_jobs"].as_u64().unwrap() >= 1, "{}", summary.stats);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn worker_still_loading_does_not_hold_back_others() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", Some(3), CameraChoice::Static).await;
    let loader = fake_worker(&m.addr, "loader", Fake::NeverReady).await;
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    assert_eq!(summary.stats["lost_jobs"], 0);
    loader.abort();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn loading_workers_tell_the_master_how_far_they_are() {
    use rtrt_master::hud::loading_headline;
    let cache = tempfile::tempdir().unwrap();
    // A scene whose build takes long enough (about half a second) to be seen.
    let scene = "builtin:terrain:100000";
    let (rates_tx, rates_rx) = std::sync::mpsc::channel();
    let m = start_master_with(scene, None, CameraChoice::Orbit(2.0), |c| {
        c.stats_interval = Duration::from_millis(20);
        c.rates_sink = Some(rates_tx);
    })
    .await;
    let fake = fake_worker(&m.addr, "fake", Fake::Building).await;
    let mut cfg = worker_config(&m.addr, TOKEN, 1, cache.path());
    cfg.name = "real".into();
    cfg.progress_every = Duration::from_millis(10);
    let (_w, _) = start_worker(cfg);
    // Until the real worker is ready and renders while the fake one still builds.
    let mut rates: Vec<Rates> = Vec::new();
    let mut seen = Vec::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    while !rates.iter().any(|r| loading_headline(r) == "loading: 1 of 2 workers ready, building 40 %") {
        rates.extend(rates_rx.try_iter());
        let headlines: Vec<String> = rates.iter().map(loading_headline).collect();
        assert!(tokio::time::Instant::now() < deadline, "{headlines:?}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    wait_frames(&m.frames, &mut seen, 1).await;
    m.shutdown.cancel();
    finish(m).await;
    let load_of = |r: &Rates, name: &str| r.per_worker.iter().find(|w| w.name == name).and_then(|w| w.load);
    let real: Vec<LoadNote> = rates.iter().filter_map(|r| load_of(r, "real")).collect();
    let building: Vec<u16> =
        real.iter().filter(|n| n.stage == LoadStage::Building).filter_map(|n| n.permille).collect();
    assert!(!building.is_empty(), "the real worker's build was seen: {real:?}");
    assert!(building.windows(2).all(|w| w[0] <= w[1]), "the build only goes forward: {building:?}");
    let headlines: Vec<String> = rates.iter().map(loading_headline).collect();
    assert!(headlines.iter().any(|h| h.starts_with("loading: 0 of 2 workers ready, building ")), "{headlines:?}");
    fake.abort();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn load_progress_out_of_range_costs_only_that_connection() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", Some(3), CameraChoice::Static).await;
    let liar = fake_worker(&m.addr, "liar", Fake::BadProgress).await;
    // The master drops the liar: its task ends when the connection closes.
    tokio::time::timeout(Duration::from_secs(10), liar).await.expect("the connection is closed").unwrap();
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (_, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn verify_catches_a_lying_worker() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master_with("builtin:cornell", Some(4), CameraChoice::Static, |c| {
        c.verify_every = Some(1);
        // No copies: the liar's tiles must be its own, however slow.
        c.policy.max_speculative = 0;
    })
    .await;
    let liar = fake_worker(&m.addr, "liar", Fake::Lie).await;
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (summary, _) = finish(m).await;
    let s = &summary.stats;
    assert!(s["verify_checked"].as_u64().unwrap() > 0, "{s}");
    assert!(s["verify_mismatches"].as_u64().unwrap() > 0, "{s}");
    liar.abort();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn verify_passes_honest_workers() {
    let cache = tempfile::tempdir().unwrap();
    let m =
        start_master_with("builtin:cornell", Some(12), CameraChoice::Orbit(2.0), |c| c.verify_every = Some(2)).await;
    let _workers: Vec<_> = (0..2).map(|_| start_worker(worker_config(&m.addr, TOKEN, 1, cache.path()))).collect();
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    let s = &summary.stats;
    assert!(s["verify_checked"].as_u64().unwrap() > 0, "{s}");
    assert_eq!(s["verify_mismatches"], 0, "{s}");
}

/// The bits of a float plane, so that comparisons are bit for bit (NaN and -0 included).
fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn aovs_of_every_frame_match_render_image() {
    let cache = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("aov");
    let d = dir.clone();
    // 48-pixel tiles cut the 128-pixel frame into tiles 48 and 32 wide and
    // high, so each worker thread's reused pixel and AOV buffers grow and
    // shrink from job to job.
    let m = start_master_with("builtin:cornell", Some(3), CameraChoice::Orbit(20.0), |c| {
        c.aov_dir = Some(d);
        c.tile_size = 48;
    })
    .await;
    let _workers: Vec<_> = (0..2).map(|_| start_worker(worker_config(&m.addr, TOKEN, 1, cache.path()))).collect();
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    let scene = PreparedScene::build(rtrt_scenes::load_scene("builtin:cornell").unwrap().desc).unwrap();
    let settings = RenderSettings { width: SIZE, height: SIZE, mode: TraceMode::Single, ..Default::default() };
    let pool = rtrt_core::thread_pool(2);
    for f in &frames {
        let camera = Camera::new(&f.camera, SIZE, SIZE).unwrap();
        let reference = rtrt_core::render_image_in(&pool, &scene, &camera, &settings, true);
        let (depth, normal) = (f.frame.depth.as_ref().unwrap(), f.frame.normal.as_ref().unwrap());
        assert_eq!(bits(depth), bits(reference.depth.as_ref().unwrap()), "frame {} depth", f.frame.id);
        assert_eq!(
            bits(normal.as_flattened()),
            bits(reference.normal.as_ref().unwrap().as_flattened()),
            "frame {} normals",
            f.frame.id
        );
    }
    // The files hold the last frame.
    let last = &frames.last().unwrap().frame;
    let (w, h, c, depth) = rtrt_worker::pfm::read(&dir.join("depth.pfm")).unwrap();
    assert_eq!((w, h, c), (SIZE, SIZE, 1));
    assert_eq!(bits(&depth), bits(last.depth.as_ref().unwrap()));
    let (_, _, c, normal) = rtrt_worker::pfm::read(&dir.join("normal.pfm")).unwrap();
    assert_eq!(c, 3);
    assert_eq!(bits(&normal), bits(last.normal.as_ref().unwrap().as_flattened()));
    let s = &summary.stats;
    assert!(s["aov_wire_bytes"].as_u64().unwrap() > 0, "{s}");
    // Every tile once, tail duplicates on top.
    assert!(s["aov_raw_bytes"].as_u64().unwrap() >= 3 * 16 * u64::from(SIZE * SIZE), "{s}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn result_without_asked_aovs_costs_the_connection() {
    let cache = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let d = out.path().to_path_buf();
    let m = start_master_with("builtin:cornell", Some(3), CameraChoice::Static, |c| c.aov_dir = Some(d)).await;
    // Answers with plain results (and black pixels): dropped at its first result.
    let liar = fake_worker(&m.addr, "no-aovs", Fake::Lie).await;
    let (_w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let (summary, frames) = finish(m).await;
    assert_frames_exact("builtin:cornell", &frames);
    assert!(frames.iter().all(|f| f.frame.depth.is_some()));
    let s = &summary.stats;
    assert!(s["workers"].as_array().unwrap().iter().any(|w| w["name"] == "no-aovs" && w["tiles"] == 0), "{s}");
    liar.abort();
}

/// A TCP proxy to `target`; notifying the returned `Notify` cuts every
/// connection open at that moment (later ones pass normally).
async fn cutting_proxy(target: String) -> (String, std::sync::Arc<tokio::sync::Notify>, JoinHandle<()>) {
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn worker_reconnects_after_a_cut_connection() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", None, CameraChoice::Orbit(2.0)).await;
    let (proxy, cut, _acceptor) = cutting_proxy(m.addr.clone()).await;
    let (_w, _) = start_worker(worker_config(&proxy, TOKEN, 2, cache.path()));
    let mut seen = Vec::new();
    wait_frames(&m.frames, &mut seen, 2).await;
    cut.notify_waiters();
    let target = seen.len() + 6;
    wait_frames(&m.frames, &mut seen, target).await;
    m.shutdown.cancel();
    let (summary, rest) = finish(m).await;
    seen.extend(rest);
    assert_frames_exact("builtin:cornell", &seen);
    assert!(summary.stats["reconnects"].as_u64().unwrap() >= 1, "{}", summary.stats);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn worker_exits_cleanly_when_the_master_vanishes() {
    let cache = tempfile::tempdir().unwrap();
    let m = start_master("builtin:cornell", None, CameraChoice::Static).await;
    // The worker sees the master only through a proxy, which can vanish.
    let (proxy, cut, acceptor) = cutting_proxy(m.addr.clone()).await;
    let mut wc = worker_config(&proxy, TOKEN, 1, cache.path());
    wc.retry_for = Duration::from_millis(500);
    let (w, _) = start_worker(wc);
    let mut seen = Vec::new();
    wait_frames(&m.frames, &mut seen, 1).await;
    // No Shutdown message: the port closes and the connection drops.
    acceptor.abort();
    let _ = acceptor.await;
    cut.notify_waiters();
    let r = tokio::time::timeout(Duration::from_secs(10), w).await.expect("the worker gives up in time");
    assert!(r.unwrap().is_ok(), "a vanished master is not an error");
    m.shutdown.cancel();
    finish(m).await;
}

/// A window camera that does not move costs one frame, not a frame per
/// update; moving it starts frames again.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_still_window_camera_is_rendered_once() {
    let cache = tempfile::tempdir().unwrap();
    let shared: rtrt_master::SharedCamera = std::sync::Arc::new(std::sync::Mutex::new(None));
    let m = start_master("builtin:cornell", None, CameraChoice::Interactive(shared.clone())).await;
    let (w, _) = start_worker(worker_config(&m.addr, TOKEN, 1, cache.path()));
    let mut seen = Vec::new();
    wait_frames(&m.frames, &mut seen, 1).await;
    tokio::time::sleep(Duration::from_millis(800)).await;
    seen.extend(m.frames.try_iter());
    assert_eq!(seen.len(), 1, "a resting camera is rendered once");
    {
        let mut c = shared.lock().unwrap();
        let cam = c.as_mut().unwrap();
        cam.eye.x += 10.0;
    }
    wait_frames(&m.frames, &mut seen, 2).await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    seen.extend(m.frames.try_iter());
    assert_eq!(seen.len(), 2, "one more frame for the moved camera");
    assert_ne!(seen[0].camera, seen[1].camera);
    m.shutdown.cancel();
    finish(m).await;
    let _ = w.await;
}

/// A resting window camera gathers `max_spp` samples, one frame each, every
/// frame the running mean (as `Accumulator` over `render_image` of each
/// sample); then no frame is requested and no tile is sent until the
/// camera moves, which starts again at one sample.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_resting_window_camera_converges_then_goes_quiet() {
    let cache = tempfile::tempdir().unwrap();
    let shared: rtrt_master::SharedCamera = std::sync::Arc::new(std::sync::Mutex::new(None));
    let m =
        start_master_with("builtin:cornell", None, CameraChoice::Interactive(shared.clone()), |c| c.max_spp = 4).await;
    let (w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
    let mut seen = Vec::new();
    wait_frames(&m.frames, &mut seen, 4).await;
    // Tiles sent so far, then a quiet spell: the statistics must not move.
    tokio::time::sleep(Duration::from_millis(800)).await;
    seen.extend(m.frames.try_iter());
    assert_eq!(seen.len(), 4, "a converged camera is rendered no more");
    assert_eq!(seen.iter().map(|f| f.samples).collect::<Vec<_>>(), [1, 2, 3, 4]);
    let scene = PreparedScene::build(rtrt_scenes::load_scene("builtin:cornell").unwrap().desc).unwrap();
    let settings = RenderSettings { width: SIZE, height: SIZE, mode: TraceMode::Single, ..Default::default() };
    let camera = Camera::new(&seen[0].camera, SIZE, SIZE).unwrap();
    let mut acc = rtrt_core::Accumulator::new((SIZE * SIZE) as usize);
    let mut mean = Vec::new();
    for (s, f) in seen.iter().enumerate() {
        acc.add(&rtrt_core::render_image(&scene, &camera.with_sample(s as u32), &settings, 2));
        acc.mean_into(&mut mean);
        assert!(f.frame.pixels == mean, "frame {s} is the mean of samples 0..={s}");
    }
    assert_ne!(seen[0].frame.pixels, seen[3].frame.pixels, "samples smooth the edges");
    {
        let mut c = shared.lock().unwrap();
        c.as_mut().unwrap().eye.x += 1.0;
    }
    wait_frames(&m.frames, &mut seen, 8).await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    seen.extend(m.frames.try_iter());
    assert_eq!(seen.len(), 8, "the moved camera converges again, then rests");
    assert_eq!(seen[4].samples, 1, "a move starts again at one sample");
    let moved = Camera::new(&seen[4].camera, SIZE, SIZE).unwrap();
    assert!(seen[4].frame.pixels == rtrt_core::render_image(&scene, &moved, &settings, 2));
    m.shutdown.cancel();
    let (summary, _) = finish(m).await;
    assert_eq!(summary.stats["frames"], 8);
    let _ = w.await;
}
