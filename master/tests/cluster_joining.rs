//! Workers joining a cluster: late, with the scene to fetch or in a cache,
//! still loading (and telling the master how far they are), over a cut
//! connection, and leaving when the master vanishes.
//!
//! Tests:
//! * `worker_joining_mid_run_gets_work`
//! * `file_scene_is_uploaded_once_then_cached`
//! * `a_fresh_worker_takes_the_built_scene_and_refuses_a_bad_one`
//! * `worker_still_loading_does_not_hold_back_others`
//! * `loading_workers_tell_the_master_how_far_they_are`
//! * `load_progress_out_of_range_costs_only_that_connection`
//! * `worker_reconnects_after_a_cut_connection`
//! * `worker_exits_cleanly_when_the_master_vanishes`

mod common;

use std::time::Duration;

use common::*;
use rtrt_master::stats::{LoadNote, Rates};
use rtrt_master::CameraChoice;
use rtrt_proto::LoadStage;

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
async fn a_fresh_worker_takes_the_built_scene_and_refuses_a_bad_one() {
    use rtrt_worker::tree_cache::{self, TreeKey};
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("room.obj");
    std::fs::write(
        &obj,
        "mtllib room.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nv 0 1 0\nv 0 0.5 -2\n\
         usemtl red\nf 1 2 3 4\nf 1 2 5\nf 2 3 5\nf 4 1 6\n",
    )
    .unwrap();
    std::fs::write(obj.with_extension("mtl"), "newmtl red\nKd 0.8 0.2 0.2\nKa 0.1 0.1 0.1\n").unwrap();
    let spec = obj.display().to_string();
    // The master's tree cache holds the scene as this program built it
    // (the workers below run in this process: the same program).
    let trees = tempfile::tempdir().unwrap();
    let (scene_ref, hash, _) = rtrt_worker::scene_setup::scene_identity(&spec).unwrap();
    let key = TreeKey::new(&hash, &scene_ref, &rtrt_core::BuildOptions::default());
    let built = rtrt_core::PreparedScene::build(rtrt_scenes::load_scene(&spec).unwrap().desc).unwrap();
    let (file, _) = tree_cache::save(trees.path(), &key, &built).unwrap();
    let good = std::fs::read(&file).unwrap();
    let mut garbled = good.clone();
    let mid = garbled.len() / 2;
    garbled[mid] ^= 0x40;
    let mut foreign = good.clone();
    foreign[60] ^= 1; // inside the writing program's digest
                      // (tree file, built scenes sent, file uploads)
    let rounds = [("good", good.clone(), 1, 0), ("garbled", garbled, 1, 1), ("foreign", foreign, 0, 1)];
    for (what, bytes, trees_sent, uploads) in rounds {
        std::fs::write(&file, &bytes).unwrap();
        let m =
            start_master_with(&spec, Some(2), CameraChoice::Static, |c| c.tree_cache = Some(trees.path().into())).await;
        let cache = tempfile::tempdir().unwrap();
        let (w, _) = start_worker(worker_config(&m.addr, TOKEN, 2, cache.path()));
        let (summary, frames) = finish(m).await;
        // The pixels of a worker that built the scene itself.
        assert_frames_exact(&spec, &frames);
        assert_eq!(
            (summary.stats["tree_uploads"].as_u64(), summary.stats["scene_uploads"].as_u64()),
            (Some(trees_sent), Some(uploads)),
            "{what}"
        );
        tokio::time::timeout(Duration::from_secs(10), w).await.unwrap().unwrap().unwrap();
        // The worker keeps a sound tree, the one sent or its own, and nothing half received.
        // (A worker that built the scene saves it while it renders: wait for that.)
        let (worker_trees, deadline) =
            (cache.path().join("trees"), std::time::Instant::now() + Duration::from_secs(20));
        let listing = || -> Vec<_> { std::fs::read_dir(&worker_trees).unwrap().flatten().map(|e| e.path()).collect() };
        while listing() != vec![key.path_in(&worker_trees)] && std::time::Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let kept = listing();
        assert_eq!(kept, vec![key.path_in(&worker_trees)], "{what}");
        assert!(tree_cache::load(&worker_trees, &key).unwrap().is_some(), "{what}");
        if what == "good" {
            assert_eq!(std::fs::read(&kept[0]).unwrap(), good, "the tree sent is kept as it came");
        }
    }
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
