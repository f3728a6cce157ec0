//! The real master and real workers over loopback TCP, in one process: the
//! frames they assemble, whatever the workers' modes and the camera.
//!
//! Every test starts `rtrt_master::run` on 127.0.0.1:0 and
//! `rtrt_worker::node::run` tasks against it (`common/`), renders a few
//! frames of a small scene, and checks the assembled frames against
//! `rtrt_core::render_image` bit for bit. Scene delivery and loading are in
//! `cluster_joining.rs`, faulty and hostile peers in `cluster_faults.rs`.
//!
//! Tests:
//! * `one_worker_orbit_matches_render_image`
//! * `bary_cluster_matches_bary_render`
//! * `three_workers_mixed_modes_static_matches_render_image`
//! * `verify_passes_honest_workers`
//! * `aovs_of_every_frame_match_render_image`
//! * `a_still_window_camera_is_rendered_once`
//! * `a_resting_window_camera_converges_then_goes_quiet`

mod common;

use std::time::Duration;

use common::*;
use rtrt_core::{Camera, PreparedScene, RenderSettings, TraceMode, TriangleTestKind};
use rtrt_master::CameraChoice;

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
