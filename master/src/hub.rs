//! The hub: the state every connection works on (queue, assembler,
//! statistics, frame records, verification jobs), behind the one lock of
//! `server.rs`. Every method is synchronous and short, so the lock is never
//! held across an await; pixels arrive here already decoded.

use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::time::Instant;

use rtrt_core::{Accumulator, CameraDesc, RenderSettings, TileRect};
use rtrt_proto::{AovPlanes, FrameStart, MasterMsg};
use rtrt_worker::wire;
use tokio_util::sync::CancellationToken;
use tracing::{debug, warn};

use crate::assembler::FrameAssembler;
use crate::camera_path::CameraPath;
use crate::config::{CameraChoice, Config, ShownFrame};
use crate::queue::{tiles_for, Completion, FrameId, JobId, TileQueue, WorkerId};
use crate::scene::ServedScene;
use crate::stats::{HoldingBack, Stats};
use crate::window::JobWindow;

/// The scene handle used on the wire (one scene per run).
pub(crate) const SCENE_ID: u32 = 1;
/// Verification jobs use job ids with this bit set, so they never collide with queue jobs.
const VERIFY_BIT: u64 = 1 << 63;
/// Frame records kept after display, for verification jobs of recent frames.
const KEEP_SHOWN_FRAMES: u64 = 8;
/// Verification jobs waiting at most; older ones are dropped.
const MAX_VERIFY_QUEUE: usize = 64;

/// A tile to re-render on another worker and compare.
#[derive(Clone, Copy, Debug)]
pub(crate) struct VerifyJob {
    /// Frame of the tile.
    frame_id: FrameId,
    /// The rectangle to render again.
    tile: TileRect,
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
    pub(crate) cfg: Config,
    /// Where frame cameras come from.
    path: CameraPath,
    /// The tiles of every frame, in queue order.
    tiles: Vec<TileRect>,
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
pub(crate) enum SentKind {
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
    pub(crate) fn wants_aovs(&self) -> bool {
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
                camera: wire::camera_to_wire(&camera),
                settings: wire::settings_to_wire(&RenderSettings {
                    width: self.cfg.width,
                    height: self.cfg.height,
                    max_depth: self.cfg.max_depth,
                    tile_size: self.cfg.tile_size,
                    mode: self.cfg.mode,
                    triangle_test: self.cfg.triangle_test,
                    ..RenderSettings::default()
                }),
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
    pub(crate) fn fill(&mut self, conn: &mut ConnJobs, room: usize, now: Instant) -> Vec<MasterMsg> {
        self.refill(now);
        let mut out = Vec::new();
        let oldest = self.frames.keys().next().copied().unwrap_or(0);
        conn.announced.retain(|&f| f >= oldest);
        // The window follows what the worker delivers (the queue's measured
        // share), capped by what its link needs; copies go only to a worker
        // that holds nothing (one with jobs in hand would render a copy
        // only after them, and every copy is one more render of a tile).
        let window = self.queue.window(conn.id, conn.window.size(), now);
        // A job may need its frame's start too.
        while conn.sent.len() < window && out.len() + 2 <= room {
            let idle = conn.sent.is_empty();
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
            out.push(MasterMsg::TileJob { frame_id, job_id, rect: wire::rect_to_wire(tile) });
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
    pub(crate) fn on_result(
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
pub(crate) struct ConnJobs {
    /// The worker's id.
    pub(crate) id: WorkerId,
    /// Jobs its link needs in flight (grows with the measured round trip):
    /// the cap of the window the queue gives it by measured speed.
    pub(crate) window: JobWindow,
    /// Whether its results must carry AOVs (every frame asks for them, or none).
    pub(crate) aovs: bool,
    /// Frames it has been told about.
    pub(crate) announced: BTreeSet<FrameId>,
    /// Jobs sent and not answered: frame, tile, and what the result is for.
    pub(crate) sent: HashMap<JobId, (FrameId, TileRect, SentKind)>,
}
