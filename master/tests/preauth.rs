//! What a peer that has not proved the token can cost the master: a real
//! master on loopback, hand-made hostile connections, and a real worker
//! that must still get through.

use std::time::{Duration, Instant};

use rtrt_master::gate::{MAX_BACKOFF, MAX_UNAUTHENTICATED_PER_ADDRESS};
use rtrt_master::{CameraChoice, Config, RunSummary};
use rtrt_worker::node::{self, NodeConfig, NodeError};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_util::sync::CancellationToken;

const TOKEN: &str = "test-token-0123456789";

struct Master {
    addr: String,
    handle: tokio::task::JoinHandle<anyhow::Result<RunSummary>>,
}

async fn start_master(frames: u64) -> Master {
    let mut cfg = Config::new("builtin:cornell", TOKEN);
    (cfg.width, cfg.height, cfg.frames, cfg.camera) = (64, 64, Some(frames), CameraChoice::Static);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let handle = tokio::spawn(rtrt_master::run(cfg, listener, CancellationToken::new()));
    Master { addr, handle }
}

fn worker(addr: &str, token: &str, cache: &std::path::Path) -> NodeConfig {
    let mut c = NodeConfig::new(addr, token);
    (c.threads, c.cache_dir, c.retry_for) = (1, cache.to_path_buf(), Duration::from_secs(10));
    c
}

async fn finish(m: Master) -> RunSummary {
    tokio::time::timeout(Duration::from_secs(60), m.handle).await.expect("in time").unwrap().expect("run succeeds")
}

/// Whether the master closes `s` within `within` (reading nothing back but EOF or a reset).
async fn closed_within(s: &mut TcpStream, within: Duration) -> bool {
    let mut buf = [0u8; 256];
    loop {
        match tokio::time::timeout(within, s.read(&mut buf)).await {
            Err(_) => return false,
            Ok(Ok(0)) | Ok(Err(_)) => return true,
            // A Reject frame may come first.
            Ok(Ok(_)) => continue,
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_large_frame_before_authentication_is_refused_at_once() {
    let m = start_master(2).await;
    // 15 MiB is under the frame limit of an authenticated peer, far over a handshake's.
    let mut big = TcpStream::connect(&m.addr).await.unwrap();
    big.write_all(&(15u32 << 20).to_le_bytes()).await.unwrap();
    big.write_all(&[0u8; 1024]).await.unwrap();
    assert!(closed_within(&mut big, Duration::from_secs(2)).await, "the master waited for 15 MiB");
    let cache = tempfile::tempdir().unwrap();
    let w = tokio::spawn(node::run(worker(&m.addr, TOKEN, cache.path()), CancellationToken::new()));
    let summary = finish(m).await;
    assert_eq!(summary.frames, 2);
    assert!(summary.stats["rejected_peers"].as_u64().unwrap() >= 1);
    w.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unauthenticated_connections_are_capped_per_address() {
    let m = start_master(2).await;
    let mut idle = Vec::new();
    for _ in 0..MAX_UNAUTHENTICATED_PER_ADDRESS {
        idle.push(TcpStream::connect(&m.addr).await.unwrap());
    }
    // Give the master time to take them all in.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut over = TcpStream::connect(&m.addr).await.unwrap();
    assert!(closed_within(&mut over, Duration::from_secs(2)).await, "a connection over the cap was kept");
    // Those held are closed by the handshake deadline at the latest; a real
    // worker from the same address gets in once they are gone.
    drop(idle);
    let cache = tempfile::tempdir().unwrap();
    let w = tokio::spawn(node::run(worker(&m.addr, TOKEN, cache.path()), CancellationToken::new()));
    let summary = finish(m).await;
    assert_eq!(summary.frames, 2);
    w.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failed_proofs_slow_the_next_guess_and_an_honest_worker_still_joins() {
    let m = start_master(2).await;
    let cache = tempfile::tempdir().unwrap();
    let start = Instant::now();
    for _ in 0..4 {
        let bad = node::run(worker(&m.addr, "not-the-token", cache.path()), CancellationToken::new());
        match tokio::time::timeout(Duration::from_secs(20), bad).await.unwrap() {
            Err(NodeError::Rejected(reason)) => assert!(reason.contains("authentication"), "{reason}"),
            other => panic!("expected a rejection, got {other:?}"),
        }
    }
    // Waits of 100, 200 and 400 ms before the second, third and fourth
    // guess (without them, four guesses take a few milliseconds).
    let took = start.elapsed();
    assert!(took >= Duration::from_millis(650), "four guesses in {took:?}: no back-off");
    assert!(took < MAX_BACKOFF * 4, "{took:?}");
    let w = tokio::spawn(node::run(worker(&m.addr, TOKEN, cache.path()), CancellationToken::new()));
    let summary = finish(m).await;
    assert_eq!(summary.frames, 2);
    assert!(summary.stats["rejected_peers"].as_u64().unwrap() >= 4);
    w.await.unwrap().unwrap();
}

/// CPU seconds (user and system) the process `pid` has used so far.
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).expect("the master's /proc entry");
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')').expect("a stat line") + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    // The kernel's USER_HZ, 100 on every Linux configuration of note.
    ticks / 100.0
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn out_of_file_descriptors_the_master_pauses_and_recovers() {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let stats = dir.path().join("stats.json");
    // The real binary, with 40 descriptors: a few dozen idle connections exhaust them.
    let mut master = Command::new("sh")
        .args(["-c", "ulimit -n 40 && exec \"$0\" \"$@\""])
        .arg(env!("CARGO_BIN_EXE_rtrt-master"))
        .args(["--headless", "--scene", "builtin:cornell", "--width", "64", "--height", "48", "--static-camera"])
        .args(["--listen", "127.0.0.1:0", "--frames", "3", "--stats-json"])
        .arg(&stats)
        .env("RTRT_TOKEN", TOKEN)
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = master.id();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let err = std::io::BufReader::new(master.stderr.take().unwrap());
    std::thread::spawn(move || {
        for line in err.lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut log = Vec::new();
    let next_line = |within: Duration, log: &mut Vec<String>| -> Option<String> {
        let line = rx.recv_timeout(within).ok()?;
        log.push(line.clone());
        Some(line)
    };
    let addr = loop {
        let line = next_line(Duration::from_secs(30), &mut log).expect("the master logs its address");
        if let Some(a) = line.split("addr=").nth(1).filter(|_| line.contains("listening for workers")) {
            break a.split_whitespace().next().unwrap().parse::<std::net::SocketAddr>().unwrap();
        }
    };
    // Idle connections from four loopback addresses (16 per address are
    // let into the handshake): more than the master has descriptors left.
    let mut idle = Vec::new();
    for i in 0..64u8 {
        let s = tokio::net::TcpSocket::new_v4().unwrap();
        s.bind(std::net::SocketAddr::from(([127, 0, 0, 2 + i % 4], 0))).unwrap();
        idle.push(s.connect(addr).await.unwrap());
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    while !log.iter().any(|l| l.contains("accept failed")) {
        let left = deadline.saturating_duration_since(Instant::now());
        assert!(next_line(left, &mut log).is_some(), "no accept failure logged: {log:#?}");
    }
    // Out of descriptors with connections waiting: no spinning, no flood.
    let (cpu0, lines0) = (cpu_seconds(pid), log.len());
    let watch = Instant::now() + Duration::from_secs(2);
    while let Some(left) = watch.checked_duration_since(Instant::now()) {
        if next_line(left, &mut log).is_none() {
            break;
        }
    }
    let cpu = cpu_seconds(pid) - cpu0;
    assert!(cpu < 0.5, "the master used {cpu:.2} s of CPU in 2 s while out of descriptors");
    assert!(log.len() - lines0 <= 3, "log lines while out of descriptors: {:#?}", &log[lines0..]);
    assert!(master.try_wait().unwrap().is_none(), "the master died: {log:#?}");
    // Once the idle connections are gone, a real worker joins and frames render.
    drop(idle);
    let cache = tempfile::tempdir().unwrap();
    let w = tokio::spawn(node::run(worker(&addr.to_string(), TOKEN, cache.path()), CancellationToken::new()));
    let give_up = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = master.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > give_up {
            let _ = master.kill();
            panic!("the master did not finish its frames after recovering: {log:#?}");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    while let Some(line) = next_line(Duration::from_millis(100), &mut log) {
        drop(line);
    }
    assert!(status.success(), "{status:?}: {log:#?}");
    assert!(log.iter().any(|l| l.contains("accepting again after")), "{log:#?}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(s["frames"], 3);
    w.await.unwrap().unwrap();
}
