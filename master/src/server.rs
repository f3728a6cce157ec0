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

use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use futures::{SinkExt, StreamExt};
use rtrt_core::{Accumulator, CameraDesc};
use rtrt_proto::aovs::{DEPTH_BYTES_PER_PIXEL, NORMAL_BYTES_PER_PIXEL};
use rtrt_proto::{
    chunk_scene_files, frame_len, server_handshake_with, AovPlanes, CameraMsg, ChannelMode, FrameCodec, FrameStart,
    MasterMsg, PixelEncoding, ProtoError, RenderSettingsMsg, TileAovs, TileRect, TileResult, WorkerMsg,
    DEFAULT_HANDSHAKE_TIMEOUT,
};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, watch};
use tokio_util::codec::Framed;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{debug, info, warn};

use crate::assembler::FrameAssembler;
use crate::camera_path::CameraPath;
use crate::config::{CameraChoice, Config, ShownFrame};
use crate::gate::{accept_error_pause, Gate, Pass};
use crate::queue::{tiles_for, Completion, FrameId, JobId, Tile, TileQueue, WorkerId};
use crate::scene::ServedScene;
use crate::stats::{HoldingBack, LoadNote, ResultBytes, Stats};
use crate::window::JobWindow;

/// The scene handle used on the wire (one scene per run).
const SCENE_ID: u32 = 1;
/// Verification jobs use job ids with this bit set, so they never collide with queue jobs.
const VERIFY_BIT: u64 = 1 << 63;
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
/// Frame records kept after display, for verification jobs of recent frames.
const KEEP_SHOWN_FRAMES: u64 = 8;
/// How often a connection holding jobs checks whether its worker is due a
/// liveness probe, or has left one unanswered.
const PROBE_TICK: std::time::Duration = std::time::Duration::from_millis(4);
/// A probe unanswered for this long (or four round trips, if longer) marks
/// the worker silent: more than a busy host's scheduler delays a running
/// process's network thread, far less than any lease.
const PROBE_ANSWER: std::time::Duration = std::time::Duration::from_millis(12);
/// Verification jobs waiting at most; older ones are dropped.
const MAX_VERIFY_QUEUE: usize = 64;

/// Converts the master's tile to the wire's rect.
fn to_rect(t: Tile) -> TileRect {
    TileRect { x: t.x, y: t.y, w: t.w, h: t.h }
}

/// A tile to re-render on another worker and compare.
#[derive(Clone, Copy, Debug)]
struct VerifyJob {
    /// Frame of the tile.
    frame_id: FrameId,
    /// The tile.
    tile: Tile,
    /// Hash of the accepted pixels.
    hash: u64,
    /// Worker whose result was accepted (the check must come from another).
    by: WorkerId,
}

/// A frame the hub knows: how to tell workers about it.
#[derive(Clone, Debug)]
struct FrameRecord {
    /// The message that starts it on a worker.
    start: FrameStart,
    /// Its camera, for the frame sink.
    camera: CameraDesc,
    /// When its first job went out (latency is measured from here).
    first_out: Option<Instant>,
}

impl FrameRecord {
    /// The sample of each pixel the frame renders.
    fn sample(&self) -> u32 {
        self.start.sample
    }
}

/// State shared by all connections; see the module docs.
pub(crate) struct Hub {
    /// The run's configuration.
    cfg: Config,
    /// Where frame cameras come from.
    path: CameraPath,
    /// The tiles of every frame, in queue order.
    tiles: Vec<Tile>,
    /// Jobs and leases.
    pub(crate) queue: TileQueue,
    /// Frames being filled.
    assembler: FrameAssembler,
    /// Counters.
    pub(crate) stats: Stats,
    /// Frames begun and not long shown.
    frames: BTreeMap<FrameId, FrameRecord>,
    /// The next frame to create.
    next_frame: FrameId,
    /// Frames shown so far.
    shown: u64,
    /// The last frame shown.
    pub(crate) last_frame: Option<ShownFrame>,
    /// Tiles waiting for a second opinion.
    verify: VecDeque<VerifyJob>,
    /// Next verification job number.
    next_verify: u64,
    /// Fires when the frame limit is reached.
    finished: CancellationToken,
    /// The camera and sample of the last frame started.
    last_started: Option<(CameraDesc, u32)>,
    /// The running mean of the shown frames of a resting camera.
    accumulator: Accumulator,
}

/// What the hub should do with a result (chosen when the job was sent).
#[derive(Clone, Copy, Debug)]
enum SentKind {
    /// A queue job.
    Queue,
    /// A verification render.
    Verify(VerifyJob),
}

impl Hub {
    /// A hub serving `scene` under `cfg`.
    pub(crate) fn new(cfg: Config, scene: &ServedScene, finished: CancellationToken) -> Self {
        let path = match &cfg.camera {
            CameraChoice::Static | CameraChoice::Interactive(_) => CameraPath::Static(scene.camera),
            CameraChoice::Orbit(deg) => CameraPath::default_for(scene.camera, scene.bounds, *deg),
            CameraChoice::Path { keys, fps } => CameraPath::Keyframes { keys: keys.clone(), fps: *fps },
        };
        if let CameraChoice::Interactive(shared) = &cfg.camera {
            let mut c = shared.lock().unwrap_or_else(|e| e.into_inner());
            c.get_or_insert(scene.camera);
        }
        let now = Instant::now();
        Hub {
            tiles: tiles_for(cfg.width, cfg.height, cfg.tile_size, cfg.tile_order),
            queue: TileQueue::new(cfg.policy),
            assembler: FrameAssembler::new(cfg.width, cfg.height, 0),
            stats: Stats::new(now),
            frames: BTreeMap::new(),
            next_frame: 0,
            shown: 0,
            last_frame: None,
            verify: VecDeque::new(),
            next_verify: 0,
            finished,
            last_started: None,
            accumulator: Accumulator::new(if progressive_camera(&cfg) {
                cfg.width as usize * cfg.height as usize
            } else {
                0
            }),
            path,
            cfg,
        }
    }

    /// The camera for the next frame.
    fn camera_for(&self, frame: FrameId) -> CameraDesc {
        match &self.cfg.camera {
            CameraChoice::Interactive(shared) => {
                shared.lock().unwrap_or_else(|e| e.into_inner()).unwrap_or_else(|| self.path.at(frame))
            }
            _ => self.path.at(frame),
        }
    }

    /// Whether frames ask workers for their AOVs (only when they are to be written).
    fn wants_aovs(&self) -> bool {
        self.cfg.aov_dir.is_some()
    }

    /// The sample a frame of `camera` started next would render, or `None`
    /// when it would add nothing: the camera rests (it is the last frame's)
    /// and its pixels have `max_spp` samples already. A camera that moved
    /// starts again at sample 0; only the window's camera and a static one
    /// take further samples while they rest, the others always sample 0.
    fn next_sample(&self, camera: &CameraDesc) -> Option<u32> {
        let rests = self.last_started.filter(|(c, _)| c == camera).map(|(_, s)| s);
        match (&self.cfg.camera, rests) {
            (_, None) => Some(0),
            (CameraChoice::Interactive(_), Some(s)) => (s + 1 < self.cfg.max_spp).then_some(s + 1),
            (CameraChoice::Static, Some(s)) if progressive_camera(&self.cfg) => {
                (s + 1 < self.cfg.max_spp).then_some(s + 1)
            }
            _ => Some(0),
        }
    }

    /// Whether the window's camera has a frame to start while none is being
    /// made (it moved, or rests with samples to add): the connections must
    /// be woken to start it.
    pub(crate) fn window_camera_moved(&self) -> bool {
        matches!(self.cfg.camera, CameraChoice::Interactive(_))
            && self.assembler.in_progress() == 0
            && self.next_sample(&self.camera_for(self.next_frame)).is_some()
    }

    /// Starts frames until the pipeline is full or the frame limit is reached.
    fn refill(&mut self, now: Instant) {
        while self.assembler.in_progress() < self.cfg.pipeline
            && !matches!(self.cfg.frames, Some(limit) if self.next_frame >= limit)
            && !self.finished.is_cancelled()
        {
            let id = self.next_frame;
            let camera = self.camera_for(id);
            let Some(sample) = self.next_sample(&camera) else { break };
            self.last_started = Some((camera, sample));
            self.next_frame += 1;
            let start = FrameStart {
                frame_id: id,
                scene_id: SCENE_ID,
                camera: CameraMsg {
                    eye: camera.eye.into(),
                    look_at: camera.look_at.into(),
                    up: camera.up.into(),
                    fov_y_deg: camera.fov_y_deg,
                },
                settings: RenderSettingsMsg {
                    width: self.cfg.width,
                    height: self.cfg.height,
                    max_depth: self.cfg.max_depth,
                    tile_size: self.cfg.tile_size,
                    mode: self.cfg.mode.to_string(),
                    triangle_test: self.cfg.triangle_test.name().to_string(),
                },
                compression: self.cfg.compression,
                allow_unchanged: self.cfg.allow_unchanged,
                aovs: self.wants_aovs(),
                sample,
            };
            self.frames.insert(id, FrameRecord { start, camera, first_out: None });
            self.queue.push_frame(id, &self.tiles);
            self.assembler.begin(id, self.tiles.len(), self.wants_aovs(), now);
        }
    }

    /// Hands `conn` jobs until its window is full or `room` messages are
    /// made; returns the messages to send.
    fn fill(&mut self, conn: &mut ConnJobs, room: usize, now: Instant) -> Vec<MasterMsg> {
        self.refill(now);
        let mut out = Vec::new();
        let oldest = self.frames.keys().next().copied().unwrap_or(0);
        conn.announced.retain(|&f| f >= oldest);
        // The window follows what the worker delivers (the queue's measured
        // share), capped by what its link needs; copies go only to a worker
        // with less than half its window in hand.
        let window = self.queue.window(conn.id, conn.window.size(), now);
        // A job may need its frame's start too.
        while conn.sent.len() < window && out.len() + 2 <= room {
            let idle = conn.sent.len() < window.div_ceil(2);
            let (frame_id, job_id, tile, kind) = if let Some(v) = self.take_verify(conn.id) {
                let id = VERIFY_BIT | self.next_verify;
                self.next_verify += 1;
                (v.frame_id, id, v.tile, SentKind::Verify(v))
            } else if let Some(lease) = self.queue.next_job(conn.id, now, idle) {
                self.stats.duplicates_sent += lease.duplicate as u64;
                (lease.frame_id, lease.job_id, lease.tile, SentKind::Queue)
            } else {
                break;
            };
            // Queue jobs always belong to unshown frames, whose records are kept;
            // verification jobs were filtered on the record in take_verify.
            let Some(record) = self.frames.get_mut(&frame_id) else {
                debug_assert!(false, "job {job_id} of frame {frame_id} without a frame record");
                continue;
            };
            record.first_out.get_or_insert(now);
            if conn.announced.insert(frame_id) {
                out.push(MasterMsg::FrameStart(record.start.clone()));
            }
            conn.sent.insert(job_id, (frame_id, tile, kind));
            out.push(MasterMsg::TileJob { frame_id, job_id, rect: to_rect(tile) });
        }
        out
    }

    /// A verification job `worker` may take (not its own, frame still known).
    fn take_verify(&mut self, worker: WorkerId) -> Option<VerifyJob> {
        self.verify.retain(|v| self.frames.contains_key(&v.frame_id));
        let i = self.verify.iter().position(|v| v.by != worker)?;
        self.verify.remove(i)
    }

    /// Records one decoded result. Returns whether other connections may
    /// have new work (a frame finished or the tail changed).
    #[allow(clippy::too_many_arguments)]
    fn on_result(
        &mut self,
        worker: WorkerId,
        kind: SentKind,
        job_id: JobId,
        rgb: &[u8],
        aovs: Option<&AovPlanes>,
        hash: u64,
        unchanged: bool,
        now: Instant,
    ) {
        match kind {
            SentKind::Verify(v) => {
                self.stats.verify_checked += 1;
                if v.hash != hash {
                    self.stats.verify_mismatches += 1;
                    warn!(
                        frame = v.frame_id,
                        tile = ?v.tile,
                        "verification mismatch: worker {worker} rendered {hash:016x}, worker {} {:016x}",
                        v.by,
                        v.hash
                    );
                }
            }
            SentKind::Queue => match self.queue.complete(worker, job_id, now) {
                Completion::Dropped => self.stats.results_dropped += 1,
                Completion::Accepted { frame_id, tile, frame_done } => {
                    if let Err(e) = self.assembler.insert(frame_id, tile, rgb, aovs) {
                        warn!("tile from worker {worker} not assembled: {e}");
                    }
                    self.stats.tile_accepted(worker, unchanged);
                    if let Some(every) = self.cfg.verify_every {
                        if self.stats.tiles.is_multiple_of(every) {
                            if self.verify.len() >= MAX_VERIFY_QUEUE {
                                self.verify.pop_front();
                            }
                            self.verify.push_back(VerifyJob { frame_id, tile, hash, by: worker });
                        }
                    }
                    if frame_done {
                        self.release_frames(now);
                    }
                }
            },
        }
    }

    /// Shows every complete frame that is next in order.
    fn release_frames(&mut self, now: Instant) {
        while let Some((mut frame, _begun)) = self.assembler.pop_ready() {
            let record = self.frames.get(&frame.id);
            let camera = record.map_or(self.path.at(frame.id), |r| r.camera);
            let sample = record.map_or(0, FrameRecord::sample);
            let latency = record.and_then(|r| r.first_out).map_or(Default::default(), |t| now - t);
            let samples = self.accumulate(&mut frame, sample);
            self.stats.frame_shown(now, latency);
            self.shown += 1;
            // One line per frame at debug level: how a log shows every frame arrived, in order.
            debug!(frame = frame.id, latency_ms = latency.as_millis() as u64, "frame shown");
            let shown = ShownFrame { frame, camera, samples };
            if let Some(sink) = &self.cfg.frame_sink {
                let _ = sink.send(shown.clone());
            }
            self.last_frame = Some(shown);
            let keep_from = self.shown.saturating_sub(KEEP_SHOWN_FRAMES);
            self.frames.retain(|&id, _| id >= keep_from);
            if self.cfg.frames.is_some_and(|limit| self.shown >= limit) {
                self.finished.cancel();
            }
            // A fixed-length run whose still camera has converged has nothing more to show.
            if self.cfg.frames.is_some()
                && matches!(self.cfg.camera, CameraChoice::Static)
                && progressive_camera(&self.cfg)
                && samples >= self.cfg.max_spp
            {
                self.finished.cancel();
            }
        }
    }

    /// Adds `frame`, sample `sample` of its camera, to the running mean and
    /// makes its pixels that mean; returns the samples per pixel it now
    /// shows. Frames arrive in order, so sample 0 starts a new mean and
    /// each later one continues the mean of the samples before it.
    fn accumulate(&mut self, frame: &mut crate::assembler::Frame, sample: u32) -> u32 {
        if !progressive_camera(&self.cfg) {
            return 1;
        }
        let acc = &mut self.accumulator;
        if sample == 0 || acc.samples() != sample {
            if sample != 0 {
                warn!(frame = frame.id, sample, held = acc.samples(), "a sample is missing; the mean starts again");
            }
            acc.clear();
        }
        acc.add(&frame.pixels);
        if acc.samples() > 1 {
            acc.mean_into(&mut frame.pixels);
        }
        acc.samples()
    }

    /// Copies the queue's pace and fault counters of `worker` into the statistics.
    pub(crate) fn sync_pace(&mut self, worker: WorkerId, now: Instant) {
        if let Some(r) = self.queue.pace_report(worker, now) {
            self.stats.set_pace(worker, r);
        }
    }

    /// [`Hub::sync_pace`] for every connected worker.
    pub(crate) fn sync_paces(&mut self, now: Instant) {
        for id in self.stats.connected_ids() {
            self.sync_pace(id, now);
        }
    }

    /// The worker holding the oldest frame back, if one is.
    pub(crate) fn holding_back(&self, now: Instant) -> Option<HoldingBack> {
        let (worker, age) = self.queue.holding_back(now)?;
        let name = self.stats.worker_name(worker).unwrap_or("?").to_string();
        Some(HoldingBack { worker, name, held_ms: age.as_millis() as u64 })
    }

    /// Per-tick housekeeping: takes back expired leases.
    pub(crate) fn expire(&mut self, now: Instant) -> usize {
        let expired = self.queue.expire(now);
        if !expired.is_empty() {
            debug!("{} leases expired", expired.len());
        }
        self.stats.lost_jobs += expired.len() as u64;
        expired.len()
    }
}

/// Whether frames of a resting camera are averaged: the window's camera
/// always, a static one when more than one sample per pixel is asked for.
fn progressive_camera(cfg: &Config) -> bool {
    match cfg.camera {
        CameraChoice::Interactive(_) => cfg.max_spp > 1,
        CameraChoice::Static => cfg.max_spp > 1,
        _ => false,
    }
}

/// What one connection has been sent and not yet answered.
struct ConnJobs {
    /// The worker's id.
    id: WorkerId,
    /// Jobs its link needs in flight (grows with the measured round trip):
    /// the cap of the window the queue gives it by measured speed.
    window: JobWindow,
    /// Whether its results must carry AOVs (every frame asks for them, or none).
    aovs: bool,
    /// Frames it has been told about.
    announced: BTreeSet<FrameId>,
    /// Jobs sent and not answered: frame, tile, and what the result is for.
    sent: HashMap<JobId, (FrameId, Tile, SentKind)>,
}

/// Everything the connection tasks share.
pub(crate) struct Shared {
    /// The hub.
    pub(crate) hub: Mutex<Hub>,
    /// Bumped whenever there may be new work.
    work: watch::Sender<u64>,
    /// The scene served.
    scene: ServedScene,
    /// The shared secret.
    token: String,
    /// How frames are protected after the handshake.
    channel: ChannelMode,
    /// Next worker id.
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
    let write_timeout = shared.lock().cfg.write_timeout;
    let files = shared.scene.files.clone();
    let writer_gone = CancellationToken::new();
    let gone = writer_gone.clone();
    let writer = tokio::spawn(async move {
        let r = write_loop(&mut sink, &mut rx, &files, write_timeout).await;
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
                    for chunk in chunk_scene_files(SCENE_ID, files) {
                        timed(timeout, sink.send(MasterMsg::SceneFileChunk(chunk))).await?;
                    }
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

/// Queues `msg` for the connection's writer. A full queue means the peer
/// has not taken what it was sent for long: the connection ends.
fn queue_msg(tx: &mpsc::Sender<Outgoing>, msg: MasterMsg) -> Result<(), ConnEnd> {
    tx.try_send(Outgoing::Msg(msg)).map_err(|e| match e {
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
    let mut work = shared.work.subscribe();
    let mut tick = tokio::time::interval(heartbeat);
    let mut seq = 0u64;
    let mut last_heard = Instant::now();
    // The heartbeat awaiting its echo: sequence number and when it was sent.
    let mut ping: Option<(u64, Instant)> = None;
    // A liveness probe sent and not answered (any message answers it), and
    // whether its time ran out (the queue then copies the worker's jobs).
    let mut probe: Option<Instant> = None;
    let mut silent = false;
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
            _ = shared.stop.cancelled() => return ConnEnd::Stopped,
            _ = writer_gone.cancelled() => return ConnEnd::WriteFailed,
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
                        if shared.lock().queue.probe_due(id, now) {
                            seq += 1;
                            if let Err(end) = queue_msg(tx, MasterMsg::Heartbeat { seq }) {
                                return end;
                            }
                            probe = Some(now);
                            ping = Some((seq, now));
                        }
                    }
                    Some(sent) => {
                        let answer = conn.window.round_trip().map_or(PROBE_ANSWER, |r| (4 * r).max(PROBE_ANSWER));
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
            m = source.next() => m,
        };
        let msg = match msg {
            None => return ConnEnd::Gone("connection closed".into()),
            Some(Err(e)) => return ConnEnd::Failed(format!("bad data: {e}")),
            Some(Ok(m)) => m,
        };
        last_heard = Instant::now();
        if probe.take().is_some() && std::mem::take(&mut silent) {
            shared.lock().queue.set_unresponsive(id, false);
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
                shared.lock().stats.scene_uploads += 1;
                let bytes: usize = scene.files.iter().map(|f| f.bytes.len()).sum();
                info!(worker = id, name, "sending scene files ({} files, {bytes} bytes)", scene.files.len());
                if tx.try_send(Outgoing::SceneFiles).is_err() {
                    return ConnEnd::Failed(format!("{SEND_QUEUE} messages queued for it: it does not read"));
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
    if r.frame_id != frame_id || r.rect != to_rect(tile) {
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
