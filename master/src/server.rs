//! The TCP side: the accept loop, one task per worker connection, and the
//! shared `Hub` (queue, assembler, statistics) they all work on.
//!
//! Concurrency rules: the hub sits behind a `std::sync::Mutex` that is only
//! ever held for short, synchronous stretches (never across an `.await`);
//! pixel decoding happens outside it. Each connection has a writer task fed by
//! a bounded queue, so a connection's reader never blocks on its own writes
//! and a peer that does not read costs a bounded amount of memory: the
//! window is filled only as far as the queue has room, scene files are
//! read from the shared copy a chunk at a time as the socket drains, every
//! write has a timeout, and a dropped connection's socket and queue are
//! released at once. Connections learn that new work exists through a `watch` counter
//! the hub bumps (new frame, requeued jobs, a finished tile).

use std::collections::{BTreeSet, HashMap};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use futures::{SinkExt, StreamExt};
use rtrt_proto::aovs::{DEPTH_BYTES_PER_PIXEL, NORMAL_BYTES_PER_PIXEL};
use rtrt_proto::{
    chunk_scene_files, frame_len, server_handshake_with, tree_chunk, ChannelMode, Compression, FrameCodec, MasterMsg,
    PixelEncoding, ProtoError, TileAovs, TileRect, TileResult, WorkerMsg, DEFAULT_HANDSHAKE_TIMEOUT, SCENE_CHUNK_BYTES,
};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, watch};
use tokio_util::codec::Framed;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{debug, info, warn};

use crate::gate::{accept_error_pause, Gate, Pass};
use crate::hub::{ConnJobs, Hub, SentKind, SCENE_ID};
use crate::liveness::{link_wait, AnswerClock};
use crate::queue::WorkerId;
use crate::scene::ServedScene;
use crate::stats::{LoadNote, ResultBytes};
use crate::window::JobWindow;

/// Messages queued for one connection's writer at most. The window is
/// filled only as far as the queue has room, so only a peer that has not
/// taken its messages for long fills it.
const SEND_QUEUE: usize = 1024;
/// Room kept in the send queue for heartbeats and the goodbye.
const SEND_RESERVE: usize = 16;
/// How long a goodbye may take to leave when the master shuts down.
const GOODBYE_GRACE_STOP: std::time::Duration = std::time::Duration::from_secs(2);
/// How long a goodbye may take to leave a dropped worker.
const GOODBYE_GRACE_DROP: std::time::Duration = std::time::Duration::from_millis(500);
/// How often a connection holding jobs checks whether its worker is due a
/// liveness probe, or has left one unanswered (in the answer time its
/// [`AnswerClock`] gives).
const PROBE_TICK: std::time::Duration = std::time::Duration::from_millis(4);

/// Everything the connection tasks share.
pub(crate) struct Shared {
    /// The run's state (queue, assembler, statistics), behind the one lock.
    pub(crate) hub: Mutex<Hub>,
    /// Bumped whenever there may be new work.
    work: watch::Sender<u64>,
    /// The scene served.
    scene: ServedScene,
    /// The shared secret.
    token: String,
    /// How frames are protected after the handshake.
    channel: ChannelMode,
    /// The id the next connection gets (ids are never reused in a run).
    next_id: AtomicU32,
    /// Tells connections to say goodbye.
    stop: CancellationToken,
}

impl Shared {
    /// Shared state for a run.
    pub(crate) fn new(
        hub: Hub,
        scene: ServedScene,
        token: String,
        channel: ChannelMode,
        stop: CancellationToken,
    ) -> Arc<Self> {
        Arc::new(Shared {
            hub: Mutex::new(hub),
            work: watch::channel(0).0,
            scene,
            token,
            channel,
            next_id: AtomicU32::new(1),
            stop,
        })
    }

    /// The hub, even if a panicking holder poisoned the lock.
    pub(crate) fn lock(&self) -> MutexGuard<'_, Hub> {
        self.hub.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Wakes connections that wait for work.
    pub(crate) fn bump(&self) {
        self.work.send_modify(|g| *g = g.wrapping_add(1));
    }
}

/// Accepts workers until `shared.stop` fires; each gets its own task. A
/// connection the [`Gate`] turns away is closed before a byte is read.
pub(crate) async fn accept_loop(listener: TcpListener, shared: Arc<Shared>, tracker: TaskTracker) {
    let gate = Arc::new(Gate::default());
    let mut errors_in_a_row = 0u32;
    let mut turned_away = 0u64;
    loop {
        let accepted = tokio::select! {
            _ = shared.stop.cancelled() => break,
            r = listener.accept() => r,
        };
        match accepted {
            Ok((stream, peer)) => {
                if errors_in_a_row > 0 {
                    info!("accepting again after {errors_in_a_row} failed accepts");
                    errors_in_a_row = 0;
                }
                let pass = match gate.admit(peer.ip(), Instant::now()) {
                    Ok(p) => p,
                    Err(why) => {
                        // Said once per power of two, so a flood does not flood the log too.
                        turned_away += 1;
                        if turned_away.is_power_of_two() {
                            warn!(%peer, "turned away an unauthenticated connection ({why:?}; {turned_away} so far)");
                        }
                        shared.lock().stats.rejected_peers += 1;
                        continue;
                    }
                };
                let _ = stream.set_nodelay(true);
                let shared = shared.clone();
                tracker.spawn(async move { serve(stream, peer, pass, shared).await });
            }
            Err(e) => {
                // E.g. out of file descriptors: pause longer each time
                // instead of spinning, and say so once per run of errors.
                if errors_in_a_row == 0 {
                    warn!("accept failed: {e}; pausing until it works again");
                }
                let pause = accept_error_pause(errors_in_a_row);
                errors_in_a_row = errors_in_a_row.saturating_add(1);
                tokio::select! {
                    _ = shared.stop.cancelled() => break,
                    _ = tokio::time::sleep(pause) => {}
                }
            }
        }
    }
}

/// Why a connection ended, for the log.
enum ConnEnd {
    /// We are shutting down.
    Stopped,
    /// The worker left or the connection broke.
    Gone(String),
    /// The worker misbehaved.
    Failed(String),
    /// The writer gave up (the reason is its result).
    WriteFailed,
}

/// One worker connection, from handshake to goodbye.
async fn serve(mut stream: TcpStream, peer: SocketAddr, pass: Pass, shared: Arc<Shared>) {
    let id_source = &shared.next_id;
    let handshake = tokio::select! {
        _ = shared.stop.cancelled() => return,
        r = async {
            // An address whose proofs failed waits before it is answered.
            tokio::time::sleep(pass.delay).await;
            server_handshake_with(
                &mut stream,
                &shared.token,
                shared.channel,
                DEFAULT_HANDSHAKE_TIMEOUT,
                |_| Ok(id_source.fetch_add(1, Ordering::Relaxed)),
                // Counted before the refusal goes out, so the next guess already waits.
                || pass.failed(Instant::now()),
            )
            .await
        } => r,
    };
    let (hello, wid, channel) = match handshake {
        Ok(a) => (a.hello, a.worker_id, a.channel),
        Err(e) => {
            warn!(%peer, "refused a peer: {e}");
            shared.lock().stats.rejected_peers += 1;
            return;
        }
    };
    pass.succeeded();
    drop(pass);
    let id = WorkerId::from(wid);
    let threads = hello.threads.clamp(1, 1024) as usize;
    info!(%peer, worker = id, name = %hello.name, threads, simd = %hello.simd, "worker joined");
    shared.lock().stats.worker_joined(id, &hello.name, threads as u32, Instant::now());

    let (mut sink, mut source) = Framed::new(stream, FrameCodec::<WorkerMsg, MasterMsg>::with_channel(channel)).split();
    let (tx, mut rx) = mpsc::channel::<Outgoing>(SEND_QUEUE);
    let (write_timeout, compression) = {
        let hub = shared.lock();
        (hub.cfg.write_timeout, hub.cfg.compression)
    };
    let files = shared.scene.files.clone();
    let writer_gone = CancellationToken::new();
    let gone = writer_gone.clone();
    let writer = tokio::spawn(async move {
        let r = write_loop(&mut sink, &mut rx, &files, compression, write_timeout).await;
        gone.cancel();
        r
    });
    let mut conn = {
        let hub = shared.lock();
        let window = JobWindow::new(threads, hub.cfg.jobs_per_thread);
        ConnJobs { id, window, aovs: hub.wants_aovs(), announced: BTreeSet::new(), sent: HashMap::new() }
    };
    let mut end = connection_loop(&shared, &hello.name, &mut conn, &tx, &mut source, &writer_gone).await;
    let abort = writer.abort_handle();
    let mut writer = Some(writer);
    if matches!(end, ConnEnd::WriteFailed) {
        let why = match writer.take().expect("writer not yet awaited").await {
            Ok(Err(why)) => why,
            _ => "its writer ended".to_string(),
        };
        end = ConnEnd::Failed(why);
    }
    // Queue jobs it took and never answered: re-queued below, or already
    // finished by a copy (which is why this differs from the re-queued
    // count).
    let unanswered = conn.sent.values().filter(|(_, _, kind)| matches!(kind, SentKind::Queue)).count();
    match &end {
        ConnEnd::Stopped => {
            let _ = tx.try_send(Outgoing::Msg(MasterMsg::Shutdown { reason: "the master is shutting down".into() }));
        }
        ConnEnd::Gone(why) => info!(worker = id, name = %hello.name, "worker left: {why}"),
        ConnEnd::Failed(why) => {
            warn!(worker = id, name = %hello.name, "dropping worker: {why}");
            let _ = tx.try_send(Outgoing::Msg(MasterMsg::Shutdown { reason: why.clone() }));
        }
        ConnEnd::WriteFailed => unreachable!("replaced above"),
    }
    {
        let mut hub = shared.lock();
        hub.sync_pace(id, Instant::now());
        let requeued = hub.queue.worker_gone(id);
        // Jobs still out when the run ends are not lost, just unwanted.
        if !matches!(end, ConnEnd::Stopped) {
            hub.stats.lost_jobs += requeued as u64;
            hub.stats.abandoned_jobs += unanswered as u64;
            if unanswered > 0 {
                info!(worker = id, "left {unanswered} jobs unanswered, {requeued} of them back in the queue");
            }
        }
        hub.stats.worker_left(id, Instant::now());
    }
    shared.bump();
    drop(tx);
    drop(conn);
    // The goodbye gets a moment to leave; then the socket and whatever is
    // still queued for it go, whether or not the peer reads.
    let grace = if matches!(end, ConnEnd::Stopped) { GOODBYE_GRACE_STOP } else { GOODBYE_GRACE_DROP };
    if let Some(w) = writer {
        if tokio::time::timeout(grace, w).await.is_err() {
            abort.abort();
        }
    }
}

/// Messages a connection's writer takes, in order.
enum Outgoing {
    /// One message.
    Msg(MasterMsg),
    /// Every file of the served scene, chunk by chunk as the socket drains.
    SceneFiles,
    /// A built scene (a tree-cache file, open, and its length), chunk by
    /// chunk as the socket drains.
    SceneTree(std::fs::File, u64),
}

/// Writes what the connection queues until the queue closes or a
/// [`MasterMsg::Shutdown`] is written. Every write must finish within
/// `timeout`: a peer that does not read fills its socket and then costs
/// only the time it takes to notice. Scene files are read from the shared
/// copy one chunk at a time, so a connection never holds more than one.
async fn write_loop(
    sink: &mut futures::stream::SplitSink<Framed<TcpStream, FrameCodec<WorkerMsg, MasterMsg>>, MasterMsg>,
    rx: &mut mpsc::Receiver<Outgoing>,
    files: &[rtrt_proto::SceneFile],
    compression: Compression,
    timeout: std::time::Duration,
) -> Result<(), String> {
    async fn timed(
        timeout: std::time::Duration,
        f: impl std::future::Future<Output = Result<(), ProtoError>>,
    ) -> Result<(), String> {
        match tokio::time::timeout(timeout, f).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(format!("cannot write to it: {e}")),
            Err(_) => Err(format!("a write to it blocked for {timeout:?} (it does not read)")),
        }
    }
    while let Some(first) = rx.recv().await {
        // Batch what is queued into one flush; stop after a shutdown.
        let mut next = Some(first);
        let mut last = false;
        while let Some(item) = next.take() {
            match item {
                Outgoing::Msg(msg) => {
                    last = matches!(msg, MasterMsg::Shutdown { .. });
                    timed(timeout, sink.feed(msg)).await?;
                }
                Outgoing::SceneFiles => {
                    let (started, mut wire) = (Instant::now(), 0usize);
                    for chunk in chunk_scene_files(SCENE_ID, files, compression) {
                        wire += chunk.data.wire_len();
                        timed(timeout, sink.send(MasterMsg::SceneFileChunk(chunk))).await?;
                    }
                    let ms = started.elapsed().as_millis() as u64;
                    info!(wire_bytes = wire, ms, "scene files sent");
                }
                Outgoing::SceneTree(file, len) => {
                    let (started, mut wire) = (Instant::now(), 0usize);
                    let (mut file, mut offset) = (Some(file), 0u64);
                    while offset < len {
                        let Some(f) = file.take() else { break };
                        let chunk = next_tree_chunk(f, offset, len, compression).await;
                        let (f, chunk) = match chunk {
                            Ok(r) => r,
                            Err(e) => {
                                // A last chunk short of the length: the worker
                                // refuses the tree and asks for the files.
                                warn!("cannot read the built scene to send it: {e}");
                                let end = tree_chunk(SCENE_ID, offset, len, &[], Compression::None, true);
                                timed(timeout, sink.send(MasterMsg::SceneTreeChunk(end))).await?;
                                break;
                            }
                        };
                        offset += chunk.data.len();
                        wire += chunk.data.wire_len();
                        file = Some(f);
                        timed(timeout, sink.send(MasterMsg::SceneTreeChunk(chunk))).await?;
                    }
                    let ms = started.elapsed().as_millis() as u64;
                    info!(wire_bytes = wire, ms, "scene tree sent");
                }
            }
            if last {
                break;
            }
            next = rx.try_recv().ok();
        }
        timed(timeout, sink.flush()).await?;
        if last {
            break;
        }
    }
    Ok(())
}

/// The chunk of the built scene in `file` (of `len` bytes) at `offset`,
/// read and packed on a blocking thread; the file comes back with it.
async fn next_tree_chunk(
    mut file: std::fs::File,
    offset: u64,
    len: u64,
    compression: Compression,
) -> Result<(std::fs::File, rtrt_proto::SceneFileChunk), String> {
    let task = tokio::task::spawn_blocking(move || {
        use std::io::Read;
        let n = (len - offset).min(SCENE_CHUNK_BYTES as u64) as usize;
        let mut buf = vec![0u8; n];
        file.read_exact(&mut buf).map_err(|e| e.to_string())?;
        let chunk = tree_chunk(SCENE_ID, offset, len, &buf, compression, offset + n as u64 == len);
        Ok((file, chunk))
    });
    task.await.map_err(|e| e.to_string())?
}

/// Queues `msg` for the connection's writer. A full queue means the peer
/// has not taken what it was sent for long: the connection ends.
fn queue_msg(tx: &mpsc::Sender<Outgoing>, msg: MasterMsg) -> Result<(), ConnEnd> {
    queue(tx, Outgoing::Msg(msg))
}

/// Queues `out` for the connection's writer, as [`queue_msg`] does a message.
fn queue(tx: &mpsc::Sender<Outgoing>, out: Outgoing) -> Result<(), ConnEnd> {
    tx.try_send(out).map_err(|e| match e {
        mpsc::error::TrySendError::Full(_) => {
            ConnEnd::Failed(format!("{SEND_QUEUE} messages queued for it: it does not read"))
        }
        mpsc::error::TrySendError::Closed(_) => ConnEnd::WriteFailed,
    })
}

/// The message loop of one authenticated connection.
async fn connection_loop(
    shared: &Shared,
    name: &str,
    conn: &mut ConnJobs,
    tx: &mpsc::Sender<Outgoing>,
    source: &mut futures::stream::SplitStream<Framed<TcpStream, FrameCodec<WorkerMsg, MasterMsg>>>,
    writer_gone: &CancellationToken,
) -> ConnEnd {
    let scene = &shared.scene;
    let load =
        MasterMsg::LoadScene { scene_id: SCENE_ID, spec: scene.scene_ref.clone(), bundle: None, hash: scene.hash };
    if let Err(end) = queue_msg(tx, load) {
        return end;
    }
    let (heartbeat, timeout) = {
        let hub = shared.lock();
        (hub.cfg.heartbeat, hub.cfg.worker_timeout)
    };
    let id = conn.id;
    let mut mirror: HashMap<TileRect, Vec<u8>> = HashMap::new();
    let mut ready = false;
    let mut files_sent = false;
    let mut tree_asked = false;
    let mut work = shared.work.subscribe();
    let mut tick = tokio::time::interval(heartbeat);
    let mut seq = 0u64;
    let mut last_heard = Instant::now();
    // The heartbeat awaiting its echo: sequence number and when it was sent.
    let mut ping: Option<(u64, Instant)> = None;
    // A liveness probe sent and not answered (any message answers it): when,
    // and how long it may wait; and whether its time ran out (the queue then
    // copies the worker's jobs).
    let mut probe: Option<(Instant, std::time::Duration)> = None;
    let mut silent = false;
    let mut answers = AnswerClock::default();
    let mut probe_tick = tokio::time::interval(PROBE_TICK);
    probe_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        if ready {
            let room = tx.capacity().saturating_sub(SEND_RESERVE);
            let msgs = shared.lock().fill(conn, room, Instant::now());
            for m in msgs {
                if let Err(end) = queue_msg(tx, m) {
                    return end;
                }
            }
        }
        let msg = tokio::select! {
            // In this order: a message that is already in when a probe's time
            // runs out (the master's own thread was late) answers the probe.
            biased;
            _ = shared.stop.cancelled() => return ConnEnd::Stopped,
            _ = writer_gone.cancelled() => return ConnEnd::WriteFailed,
            m = source.next() => m,
            _ = tick.tick() => {
                if last_heard.elapsed() > timeout {
                    return ConnEnd::Failed(format!("silent for {timeout:?}"));
                }
                seq += 1;
                if let Err(end) = queue_msg(tx, MasterMsg::Heartbeat { seq }) {
                    return end;
                }
                ping = Some((seq, Instant::now()));
                continue;
            }
            _ = probe_tick.tick(), if ready && !silent && !conn.sent.is_empty() => {
                let now = Instant::now();
                match probe {
                    None => {
                        let mut hub = shared.lock();
                        if hub.queue.probe_due(id, now) {
                            let link = link_wait(hub.queue.result_gap(id), conn.window.tile_time());
                            let answer = answers.answer_time(conn.window.round_trip(), link);
                            hub.stats.probe_sent(id, answer);
                            drop(hub);
                            seq += 1;
                            if let Err(end) = queue_msg(tx, MasterMsg::Heartbeat { seq }) {
                                return end;
                            }
                            probe = Some((now, answer));
                            ping = Some((seq, now));
                        }
                    }
                    Some((sent, answer)) => {
                        if now - sent > answer {
                            silent = true;
                            if shared.lock().queue.set_unresponsive(id, true) {
                                debug!(worker = id, name, "no answer to a liveness probe in {:?}: its jobs go to others", now - sent);
                                shared.bump();
                            }
                        }
                    }
                }
                continue;
            }
            r = work.changed() => {
                if r.is_err() {
                    return ConnEnd::Stopped;
                }
                continue;
            }
        };
        let msg = match msg {
            None => return ConnEnd::Gone("connection closed".into()),
            Some(Err(e)) => return ConnEnd::Failed(format!("bad data: {e}")),
            Some(Ok(m)) => m,
        };
        last_heard = Instant::now();
        if let Some((sent, _)) = probe.take() {
            answers.on_answer(last_heard - sent);
            if std::mem::take(&mut silent) {
                shared.lock().queue.set_unresponsive(id, false);
            }
        }
        // What the link carried for a result, for the statistics (cheap: no encoding).
        let message_bytes = match &msg {
            WorkerMsg::TileResult(_) | WorkerMsg::TileResultWithAovs(..) => frame_len(&msg).unwrap_or(0),
            _ => 0,
        };
        match msg {
            WorkerMsg::Heartbeat { seq: echoed, .. } => {
                // Only the first answer to the latest heartbeat is a round trip
                // (the worker's own heartbeats repeat the last sequence number).
                if let Some((s, sent)) = ping {
                    if s == echoed {
                        conn.window.on_round_trip(sent.elapsed());
                        ping = None;
                    }
                }
            }
            WorkerMsg::Goodbye => return ConnEnd::Gone("said goodbye".into()),
            WorkerMsg::NeedSceneFiles { scene_id } => {
                if scene_id != SCENE_ID || files_sent || scene.files.is_empty() {
                    return ConnEnd::Failed("asked for scene files it cannot have".into());
                }
                files_sent = true;
                if let Err(end) = send_files(shared, id, name, tx) {
                    return end;
                }
            }
            WorkerMsg::NeedSceneTree { scene_id, program } => {
                if scene_id != SCENE_ID || files_sent || tree_asked || scene.files.is_empty() {
                    return ConnEnd::Failed("asked for a built scene it cannot have".into());
                }
                tree_asked = true;
                let dir = shared.lock().cfg.tree_cache.clone();
                let found = match (dir, scene.tree_key) {
                    (Some(dir), Some(key)) => {
                        let look = move || rtrt_worker::tree_cache::open_to_ship(&dir, &key, &program);
                        match tokio::task::spawn_blocking(look).await {
                            Ok(Ok(found)) => found,
                            Ok(Err(e)) => {
                                warn!("cannot read the tree cache: {e}");
                                None
                            }
                            Err(_) => None,
                        }
                    }
                    _ => None,
                };
                match found {
                    Some((file, len)) => {
                        shared.lock().stats.tree_uploads += 1;
                        info!(worker = id, name, "sending the built scene ({len} bytes)");
                        if let Err(end) = queue(tx, Outgoing::SceneTree(file, len)) {
                            return end;
                        }
                    }
                    None => {
                        // No tree of its build here: the files, as if it had asked for them.
                        files_sent = true;
                        if let Err(end) = send_files(shared, id, name, tx) {
                            return end;
                        }
                    }
                }
            }
            WorkerMsg::SceneReady { scene_id, stats } => {
                if scene_id != SCENE_ID {
                    return ConnEnd::Failed(format!("ready with unknown scene {scene_id}"));
                }
                info!(worker = id, name, triangles_kept = stats.triangles, build_ms = stats.build_ms, "worker ready");
                ready = true;
                shared.lock().stats.worker_ready(id);
            }
            WorkerMsg::LoadProgress(p) => {
                if p.scene_id != SCENE_ID || !p.is_valid() {
                    return ConnEnd::Failed(format!("load progress out of range: {p:?}"));
                }
                debug!(worker = id, name, stage = p.stage.verb(), permille = ?p.permille, "worker loading");
                shared.lock().stats.worker_loading(id, LoadNote { stage: p.stage, permille: p.permille });
            }
            WorkerMsg::SceneError { message, .. } => {
                return ConnEnd::Failed(format!("could not load the scene: {message}"));
            }
            WorkerMsg::JobError { frame_id, job_id, message } => {
                return ConnEnd::Failed(format!("job {job_id} of frame {frame_id} failed: {message}"));
            }
            WorkerMsg::TileResult(r) => {
                if let Err(end) = take_result(shared, conn, &mut mirror, r, None, message_bytes) {
                    return end;
                }
            }
            WorkerMsg::TileResultWithAovs(r, a) => {
                if let Err(end) = take_result(shared, conn, &mut mirror, r, Some(a), message_bytes) {
                    return end;
                }
            }
            other @ (WorkerMsg::Hello(..) | WorkerMsg::Proof { .. }) => {
                return ConnEnd::Failed(format!("unexpected {} after the handshake", other.kind()));
            }
        }
    }
}

/// Queues the served scene's files for `id`'s writer.
fn send_files(shared: &Shared, id: WorkerId, name: &str, tx: &mpsc::Sender<Outgoing>) -> Result<(), ConnEnd> {
    let scene = &shared.scene;
    shared.lock().stats.scene_uploads += 1;
    let bytes: usize = scene.files.iter().map(|f| f.bytes.len()).sum();
    info!(worker = id, name, "sending scene files ({} files, {bytes} bytes)", scene.files.len());
    queue(tx, Outgoing::SceneFiles)
}

/// Checks, decodes and records one tile result of `conn` (outside the hub's
/// lock but for the bookkeeping). An error ends the connection.
fn take_result(
    shared: &Shared,
    conn: &mut ConnJobs,
    mirror: &mut HashMap<TileRect, Vec<u8>>,
    r: TileResult,
    aovs: Option<TileAovs>,
    message_bytes: u64,
) -> Result<(), ConnEnd> {
    let Some((frame_id, tile, kind)) = conn.sent.remove(&r.job_id) else {
        return Err(ConnEnd::Failed(format!("result for job {} it was never sent", r.job_id)));
    };
    if r.frame_id != frame_id || r.rect != rtrt_worker::wire::rect_to_wire(tile) {
        return Err(ConnEnd::Failed(format!("result for job {} names the wrong frame or rect", r.job_id)));
    }
    if aovs.is_some() != conn.aovs {
        let what = if conn.aovs { "without the AOVs its frame asked for" } else { "with AOVs nobody asked for" };
        return Err(ConnEnd::Failed(format!("result for job {} {what}", r.job_id)));
    }
    let mut rgb = vec![0u8; tile.pixels() * 3];
    if let Err(e) = r.decode_into(&mut rgb, mirror.get(&r.rect).map(Vec::as_slice)) {
        return Err(ConnEnd::Failed(format!("undecodable tile: {e}")));
    }
    let planes = match aovs.as_ref().map(|a| a.decode(tile.pixels())).transpose() {
        Ok(p) => p,
        Err(e) => return Err(ConnEnd::Failed(format!("undecodable AOVs: {e}"))),
    };
    let (wire, unchanged) = match &r.encoding {
        PixelEncoding::Raw(b) | PixelEncoding::Lz4(b) => (b.len() as u64, false),
        PixelEncoding::Unchanged => (0, true),
    };
    let bytes = ResultBytes {
        wire,
        raw: rgb.len() as u64,
        aov_wire: aovs.as_ref().map_or(0, |a| a.wire_len() as u64),
        aov_raw: planes
            .as_ref()
            .map_or(0, |_| (tile.pixels() * (DEPTH_BYTES_PER_PIXEL + NORMAL_BYTES_PER_PIXEL)) as u64),
        message: message_bytes,
    };
    let now = Instant::now();
    {
        let mut hub = shared.lock();
        hub.stats.result_received(conn.id, bytes, u64::from(r.render_us));
        conn.window.on_tile(r.render_us);
        hub.on_result(conn.id, kind, r.job_id, &rgb, planes.as_ref(), r.pixels_hash, unchanged, now);
    }
    if !unchanged {
        mirror.insert(r.rect, rgb);
    }
    // Finished tiles change the tail (duplicates) and may start frames.
    shared.bump();
    Ok(())
}
