//! A peer that stops reading costs only its own connection: the master's
//! writes to it time out, the connection (socket and queued data) is
//! released at once, and the other workers carry on.

use std::time::{Duration, Instant};

use rtrt_master::{CameraChoice, Config};
use rtrt_worker::node::{self, NodeConfig};
use tokio::io::AsyncReadExt;
use tokio_util::sync::CancellationToken;

const TOKEN: &str = "test-token-0123456789";

/// A bare OBJ of two triangles behind `pad` bytes of comment lines: a scene
/// file bigger than loopback's socket buffers, cheap to parse. The comments
/// are random letters, so that lz4 packs them little and the upload stays
/// that big on the wire too.
fn big_obj(dir: &std::path::Path, pad: usize) -> std::path::PathBuf {
    let mut text = String::with_capacity(pad + 1200);
    let mut x = 0x2545_f491_u32;
    while text.len() < pad {
        text.push_str("# ");
        for _ in 0..1000 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            text.push(char::from(b'a' + (x % 26) as u8));
        }
        text.push('\n');
    }
    text.push_str("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n");
    let path = dir.join("big.obj");
    std::fs::write(&path, text).unwrap();
    path
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn peer_that_stops_reading_is_dropped_and_others_carry_on() {
    use futures::{SinkExt, StreamExt};
    use rtrt_proto::*;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_test_writer()
        .try_init();
    let dir = tempfile::tempdir().unwrap();
    let obj = big_obj(dir.path(), 12 << 20);
    let mut cfg = Config::new(obj.to_str().unwrap(), TOKEN);
    cfg.width = 64;
    cfg.height = 64;
    cfg.tile_size = 32;
    cfg.camera = CameraChoice::Static;
    cfg.write_timeout = Duration::from_secs(1);
    let (tx, frames) = std::sync::mpsc::channel();
    cfg.frame_sink = Some(tx);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let shutdown = CancellationToken::new();
    let master = tokio::spawn(rtrt_master::run(cfg, listener, shutdown.clone()));

    // The peer asks for the scene's files and then only writes heartbeats,
    // on a socket with a small receive buffer.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut s = loop {
        let socket = tokio::net::TcpSocket::new_v4().unwrap();
        socket.set_recv_buffer_size(16 * 1024).unwrap();
        // The master may still be loading the scene.
        match socket.connect(addr.parse().unwrap()).await {
            Ok(s) => break s,
            Err(_) if Instant::now() < deadline => tokio::time::sleep(Duration::from_millis(50)).await,
            Err(e) => panic!("cannot connect: {e}"),
        }
    };
    s.set_nodelay(true).unwrap();
    let hello = WorkerHello {
        version: PROTOCOL_VERSION,
        name: "deaf".into(),
        threads: 1,
        simd: "none".into(),
        cached_scenes: vec![],
    };
    let joined = client_handshake(&mut s, &hello, TOKEN, Duration::from_secs(5)).await.unwrap();
    let mut f = tokio_util::codec::Framed::new(s, FrameCodec::<MasterMsg, WorkerMsg>::with_channel(joined.channel));
    let scene_id = loop {
        match f.next().await.unwrap().unwrap() {
            MasterMsg::LoadScene { scene_id, .. } => break scene_id,
            _ => continue,
        }
    };
    f.send(WorkerMsg::NeedSceneFiles { scene_id }).await.unwrap();

    // An honest worker that has the scene on disk renders meanwhile.
    let cache = tempfile::tempdir().unwrap();
    let mut wc = NodeConfig::new(&addr, TOKEN);
    wc.threads = 1;
    wc.cache_dir = cache.path().to_path_buf();
    wc.scenes_dir = Some(dir.path().to_path_buf());
    let stop = CancellationToken::new();
    let _worker = tokio::spawn(node::run(wc, stop.clone()));

    // Writing (the Framed only reads when asked), never reading, for
    // longer than the write timeout.
    let stuck_until = Instant::now() + Duration::from_secs(3);
    let mut seq = 0;
    while Instant::now() < stuck_until {
        seq += 1;
        if f.send(WorkerMsg::Heartbeat { seq, jobs_in_flight: 0 }).await.is_err() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let mut s = f.into_inner();
    // The master has given up on it: what it had written drains, then the
    // connection ends (under a second here; it would hang if it were open).
    let mut buf = vec![0u8; 1 << 20];
    let mut got = 0usize;
    let ended = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            match s.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => got += n,
            }
        }
    })
    .await;
    assert!(ended.is_ok(), "the master kept the connection open ({got} bytes read)");
    assert!(got < 12 << 20, "the whole scene was sent ({got} bytes): the peer was never stuck");

    // The honest worker carries on.
    let shown = frames.try_iter().count();
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut more = 0;
    while more < 3 {
        more += frames.try_iter().count();
        assert!(Instant::now() < deadline, "no frames after the peer was dropped ({shown} before)");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    shutdown.cancel();
    let summary = tokio::time::timeout(Duration::from_secs(30), master).await.unwrap().unwrap().unwrap();
    stop.cancel();
    assert_eq!(summary.stats["scene_uploads"], 1, "{}", summary.stats);
}
