//! Faulty and hostile peers cost only themselves: killed and stalled
//! workers, wrong tokens, garbage on the port, peers that quit, lie about
//! their pixels or leave out the AOVs asked for. Every frame still comes
//! whole and equal to `rtrt_core::render_image`.
//!
//! Tests:
//! * `worker_killed_mid_run_loses_no_frame`
//! * `wrong_token_is_rejected_and_others_keep_working`
//! * `worker_binary_with_wrong_token_exits_non_zero`
//! * `garbage_and_oversized_prefix_do_not_hurt_the_master`
//! * `stalled_worker_loses_its_leases`
//! * `copies_route_around_a_stalled_worker`
//! * `jobs_of_a_worker_that_quits_are_counted_as_abandoned`
//! * `verify_catches_a_lying_worker`
//! * `result_without_asked_aovs_costs_the_connection`

mod common;

use std::time::Duration;

use common::*;
use rtrt_master::CameraChoice;
use rtrt_worker::node::{self, NodeError};
use tokio::io::AsyncWriteExt;
use tokio_util::sync::CancellationToken;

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
