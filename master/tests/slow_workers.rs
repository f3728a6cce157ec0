//! Slow, stopped and hoarding workers against a real master on loopback:
//! the frames still come whole, in order and bit for bit equal to
//! `render_image`, and the slow worker gets only its measured share.
//!
//! The workers are the real `rtrt-worker` binary (one is stopped and
//! continued by the test on a duty cycle) and a peer written against
//! `rtrt-proto` that takes jobs and sits on them. The assertions are on
//! counts (windows, leases taken back, copies won and lost, tiles per
//! worker), never on wall-clock frame rates.
//!
//! Tests:
//! * `stopped_worker_costs_only_its_share`
//! * `hoarding_peer_is_outrun_by_copies`, `hoarding_peer_loses_its_leases_and_is_demoted`

use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rtrt_core::{Camera, PreparedScene, RenderSettings, Rgb8, TraceMode};
use rtrt_master::{CameraChoice, Config, ShownFrame};
use serde_json::Value;

mod common;

use common::{join_as, shut_down, start_master_with, wait_frames_until, Master, SIZE, TOKEN};

const SCENE: &str = "builtin:cornell";

/// A master of 16 tiles a frame and a static camera, frames until shut down.
async fn start_master(tweak: impl FnOnce(&mut Config)) -> Master {
    start_master_with(SCENE, None, CameraChoice::Static, |c| {
        c.tile_size = 32;
        tweak(c)
    })
    .await
}

/// The scene's own camera rendered whole on this machine.
fn reference() -> Vec<Rgb8> {
    let desc = rtrt_scenes::load_scene(SCENE).unwrap().desc;
    let camera = desc.camera.unwrap();
    let scene = PreparedScene::build(desc).unwrap();
    let settings = RenderSettings { width: SIZE, height: SIZE, mode: TraceMode::Single, ..Default::default() };
    rtrt_core::render_image(&scene, &Camera::new(&camera, SIZE, SIZE).unwrap(), &settings, 2)
}

/// All frames shown run 0.. in order and equal the reference bit for bit.
fn assert_frames_exact(frames: &[ShownFrame], reference: &[Rgb8]) {
    assert!(!frames.is_empty());
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.frame.id, i as u64, "frames in order, none skipped");
        assert!(f.frame.pixels == reference, "frame {i} differs from render_image");
    }
}

/// The `--stats-json` record of the worker called `name`.
fn worker<'a>(stats: &'a Value, name: &str) -> &'a Value {
    stats["workers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["name"] == name)
        .unwrap_or_else(|| panic!("no worker {name} in {stats}"))
}

/// A `rtrt-worker` process serving the master at `addr`; killed on drop.
struct WorkerProcess(Child);

impl WorkerProcess {
    /// The binary, built first if needed: call before the master starts, so
    /// that no build runs while a test's clock does.
    fn binary() -> std::path::PathBuf {
        rtrt_tests::bin("rtrt-worker")
    }

    fn start(addr: &str, name: &str, cache: &std::path::Path) -> Self {
        let child = Command::new(Self::binary())
            .args(["--master", addr, "--threads", "1", "--name", name, "--retry-for", "5"])
            .arg("--cache-dir")
            .arg(cache)
            .env("RTRT_TOKEN", TOKEN)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("rtrt-worker starts");
        WorkerProcess(child)
    }

    /// Sends `signal` to the process.
    fn signal(&self, signal: libc::c_int) {
        // SAFETY: kill(2) on our own child's pid has no memory effects.
        unsafe {
            libc::kill(self.0.id() as libc::pid_t, signal);
        }
    }
}

impl Drop for WorkerProcess {
    fn drop(&mut self) {
        self.signal(libc::SIGCONT);
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A worker that runs 10 ms in every 100 ms: stopped 90 ms, continued 10 ms,
/// until `stop` is set. Returns the cycles run.
fn duty_cycle(w: Arc<WorkerProcess>, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u32> {
    std::thread::spawn(move || {
        let mut cycles = 0;
        while !stop.load(Ordering::Relaxed) {
            w.signal(libc::SIGSTOP);
            std::thread::sleep(Duration::from_millis(90));
            w.signal(libc::SIGCONT);
            std::thread::sleep(Duration::from_millis(10));
            cycles += 1;
        }
        w.signal(libc::SIGCONT);
        cycles
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stopped_worker_costs_only_its_share() {
    let reference = reference();
    WorkerProcess::binary();
    let cache = tempfile::tempdir().unwrap();
    // Leases of a minute: only copies can finish what the stopped worker holds.
    let m = start_master(|c| c.policy.lease_timeout = Duration::from_secs(60)).await;
    // The slow worker first, at full speed, until it has delivered frames alone.
    let slow = Arc::new(WorkerProcess::start(&m.addr, "slow", cache.path()));
    let mut seen = Vec::new();
    wait_frames_until(&m.frames, &mut seen, |n| n >= 2).await;
    let stop = Arc::new(AtomicBool::new(false));
    let cycler = duty_cycle(slow.clone(), stop.clone());
    let _fast = WorkerProcess::start(&m.addr, "fast", cache.path());
    let before = seen.len();
    let throttled = Instant::now();
    wait_frames_until(&m.frames, &mut seen, |n| n >= before + 30 && throttled.elapsed() >= Duration::from_millis(1500))
        .await;
    // The summary is taken while the worker is still being stopped and continued.
    let (summary, rest) = shut_down(m).await;
    stop.store(true, Ordering::Relaxed);
    let cycles = cycler.join().unwrap();
    seen.extend(rest);
    assert_frames_exact(&seen, &reference);
    let s = &summary.stats;
    let (fast, slow_stats) = (worker(s, "fast"), worker(s, "slow"));
    assert!(cycles >= 10, "the worker was stopped and continued ({cycles} cycles)");
    // The stopped worker's jobs were finished by the fast one's copies...
    assert!(fast["copies_won"].as_u64().unwrap() >= 1, "{s}");
    assert!(slow_stats["jobs_outrun"].as_u64().unwrap() >= 1, "{s}");
    // ...because its stops were found by liveness probes it left unanswered...
    assert!(slow_stats["stalls"].as_u64().unwrap() >= 1, "{s}");
    // No lease expired. (`lost_jobs` also counts the jobs a worker still holds
    // when its connection fails, which a stopped worker's can at shutdown.)
    assert_eq!(slow_stats["jobs_taken_back"], 0, "{s}");
    assert_eq!(s["jobs_taken_back"], 0, "{s}");
    // ...and its measured share kept it to a small part of the tiles (its
    // speed and window at the moment of the summary depend on where in its
    // cycle it was, so they are not compared).
    assert!(slow_stats["measured_tiles_per_s"].as_f64().is_some(), "{s}");
    assert!(slow_stats["tiles"].as_u64().unwrap() * 4 < s["tiles"].as_u64().unwrap(), "{s}");
}

/// A peer that joins properly, claims 64 threads, and then sits on its jobs,
/// answering (with correct pixels) only its oldest job every `every`.
/// Returns the count of jobs it received.
async fn hoarder(addr: &str, every: Duration, reference: Arc<Vec<Rgb8>>) -> Arc<AtomicUsize> {
    use futures::{SinkExt, StreamExt};
    use rtrt_proto::*;
    let received = Arc::new(AtomicUsize::new(0));
    let count = received.clone();
    let mut f = join_as(addr, "hoarder", 64).await;
    tokio::spawn(async move {
        let mut held = std::collections::VecDeque::new();
        let mut tick = tokio::time::interval(every);
        tick.tick().await;
        loop {
            let reply = tokio::select! {
                m = f.next() => match m {
                    Some(Ok(MasterMsg::LoadScene { scene_id, .. })) => {
                        Some(WorkerMsg::SceneReady { scene_id, stats: BuildStatsMsg::default() })
                    }
                    Some(Ok(MasterMsg::Heartbeat { seq })) => {
                        Some(WorkerMsg::Heartbeat { seq, jobs_in_flight: held.len() as u32 })
                    }
                    Some(Ok(MasterMsg::TileJob { frame_id, job_id, rect })) => {
                        count.fetch_add(1, Ordering::Relaxed);
                        held.push_back((frame_id, job_id, rect));
                        None
                    }
                    Some(Ok(MasterMsg::Shutdown { .. })) | None | Some(Err(_)) => break,
                    Some(Ok(_)) => None,
                },
                _ = tick.tick() => held.pop_front().map(|(frame_id, job_id, rect): (u64, u64, TileRect)| {
                    let mut px = Vec::with_capacity(rect.rgb_len().unwrap());
                    for y in rect.y..rect.y + rect.h {
                        let row = (y * SIZE) as usize;
                        for p in &reference[row + rect.x as usize..row + (rect.x + rect.w) as usize] {
                            px.extend_from_slice(p);
                        }
                    }
                    WorkerMsg::TileResult(TileResult {
                        frame_id,
                        job_id,
                        rect,
                        pixels_hash: pixels_hash(&px),
                        encoding: PixelEncoding::Raw(px),
                        render_us: 1_000,
                    })
                }),
            };
            if let Some(r) = reply {
                if f.send(r).await.is_err() {
                    break;
                }
            }
        }
    });
    received
}

/// The hoarder joins first, then a real worker; runs until `frames` frames
/// and at least `hold` of time. Returns the summary, frames and jobs the
/// hoarder received.
async fn run_with_hoarder(tweak: impl FnOnce(&mut Config), frames: usize, hold: Duration) -> (Value, usize) {
    let reference = Arc::new(reference());
    WorkerProcess::binary();
    let cache = tempfile::tempdir().unwrap();
    let m = start_master(tweak).await;
    let received = hoarder(&m.addr, Duration::from_millis(700), reference.clone()).await;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let started = Instant::now();
    let _fast = WorkerProcess::start(&m.addr, "fast", cache.path());
    let mut seen = Vec::new();
    wait_frames_until(&m.frames, &mut seen, |n| n >= frames && started.elapsed() >= hold).await;
    let (summary, rest) = shut_down(m).await;
    seen.extend(rest);
    assert_frames_exact(&seen, &reference);
    (summary.stats, received.load(Ordering::Relaxed))
}

/// Its 64 claimed threads bought the hoarder nothing: it started with two
/// jobs, and each result freed one and earned at most one more; its window
/// ends at its measured share; the real worker did nearly all the tiles.
fn assert_hoarder_kept_small(s: &Value, received: usize) {
    let (fast, hoarder) = (worker(s, "fast"), worker(s, "hoarder"));
    let results = hoarder["results"].as_u64().unwrap();
    assert!(received as u64 <= 2 + 2 * results, "the hoarder was sent {received} jobs: {s}");
    // Far below the 192 jobs its claimed threads would buy (it may earn a
    // few while the real worker starts and is not yet measured).
    assert!(hoarder["window"].as_u64().unwrap() <= 6, "{s}");
    let tiles = s["tiles"].as_u64().unwrap();
    assert!(fast["tiles"].as_u64().unwrap() * 10 >= tiles * 9, "{s}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hoarding_peer_is_outrun_by_copies() {
    // Leases of a minute: copies alone keep the frames coming.
    let (s, received) =
        run_with_hoarder(|c| c.policy.lease_timeout = Duration::from_secs(60), 20, Duration::from_secs(2)).await;
    let (fast, hoarder) = (worker(&s, "fast"), worker(&s, "hoarder"));
    assert!(fast["copies_won"].as_u64().unwrap() >= 1, "{s}");
    assert!(hoarder["jobs_outrun"].as_u64().unwrap() >= 1, "{s}");
    assert_hoarder_kept_small(&s, received);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hoarding_peer_loses_its_leases_and_is_demoted() {
    // No copies: only per-job leases free what it sits on, although it
    // returns a result more often than a lease lasts.
    let (rates_tx, rates) = std::sync::mpsc::channel();
    let (s, received) = run_with_hoarder(
        |c| {
            c.policy.lease_timeout = Duration::from_secs(1);
            c.policy.max_speculative = 0;
            c.rates_sink = Some(rates_tx);
            c.stats_interval = Duration::from_millis(100);
        },
        6,
        Duration::from_millis(2500),
    )
    .await;
    let hoarder = worker(&s, "hoarder");
    assert!(hoarder["jobs_taken_back"].as_u64().unwrap() >= 1, "{s}");
    assert!(s["lost_jobs"].as_u64().unwrap() >= 1, "{s}");
    assert_eq!(s["duplicates_sent"], 0, "{s}");
    assert_hoarder_kept_small(&s, received);
    // The once-a-second figures (here ten a second), which the log and the
    // window title show, named it while a frame waited for it.
    let named: Vec<_> = rates.try_iter().filter_map(|r| r.holding_back).collect();
    assert!(named.iter().any(|h| h.name == "hoarder"), "{named:?}");
}
