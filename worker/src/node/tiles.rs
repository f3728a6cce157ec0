//! Rendering tile jobs on the node's own threads, off the async reactor.
//!
//! Jobs wait in one heap per connection and the pool's threads take the
//! oldest (lowest job id) first, not the first to arrive: job ids grow with
//! frame and tile order, so a copy of a late job of an older frame, which the
//! master sends when another worker stalls, is rendered before the newer
//! frames' jobs already waiting here instead of behind them.
//!
//! Each job runs on a rayon pool whose threads each keep a
//! [`TileScratch`] and the tile's pixel and AOV buffers across jobs. The
//! finished pixels are encoded (unchanged / lz4 / raw), the AOV planes too
//! when the frame asks for them (lz4 / raw, never "unchanged"), and the
//! result is queued for the connection's writer from the render thread
//! itself. What a job still allocates is what it sends (the encoded pixel
//! and AOV bytes, which the writer task owns until it has framed them) and
//! rayon's boxed job itself.
//!
//! "Unchanged" is decided against the last pixels *this connection* sent for
//! the same rect. The master mirrors exactly that per connection, so the
//! comparison, the cache update and the enqueueing of the result happen under
//! one short lock: two jobs for the same rect (two frames in flight) then
//! reach the wire in the order their cache updates happened.

use std::cell::RefCell;
use std::collections::hash_map::Entry;
use std::collections::{BinaryHeap, HashMap};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rtrt_core::{Aov, Camera, PreparedScene, RenderSettings, TileScratch};
use rtrt_proto::{
    encode_pixels, pixels_hash, AovPlanes, Compression, PixelEncoding, TileAovs, TileRect, TileResult, WorkerMsg,
};
use tokio::sync::mpsc::UnboundedSender;

/// The single place that calls into the tracer, so a change of its tile
/// entry point touches only this function. `aovs`, when given, receives the
/// depth and normal planes of the tile.
fn render_tile(
    scene: &PreparedScene,
    frame: &FrameCtx,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [[u8; 3]],
    aovs: Option<&mut AovPlanes>,
) {
    let rect = crate::wire::rect_from_wire(rect);
    let aov = aovs.map(|a| Aov { depth: &mut a.depth, normal: &mut a.normal });
    rtrt_core::render_tile_aov(scene, &frame.camera, &frame.settings, rect, scratch, out, aov);
}

/// `m`'s contents, even if a panicking render thread poisoned it.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// What each render thread keeps across tiles and frames, so a job's
/// rendering allocates nothing: only the message it hands to the
/// connection's writer is new.
struct ThreadBuffers {
    scratch: TileScratch,
    px: Vec<[u8; 3]>,
    planes: AovPlanes,
}

thread_local! {
    static BUFFERS: RefCell<ThreadBuffers> = RefCell::new(ThreadBuffers {
        scratch: TileScratch::new(),
        px: Vec::new(),
        planes: AovPlanes { depth: Vec::new(), normal: Vec::new() },
    });
}

/// What is fixed for one frame, shared by its jobs.
#[derive(Debug)]
pub struct FrameCtx {
    /// The frame's camera, ready for ray generation.
    pub camera: Camera,
    /// Image size, depth and trace mode.
    pub settings: RenderSettings,
    /// How to compress pixels.
    pub compression: Compression,
    /// Whether "unchanged" may be sent.
    pub allow_unchanged: bool,
    /// Whether results carry the depth and normal AOVs.
    pub aovs: bool,
}

/// State of one master connection shared with its render jobs.
#[derive(Debug)]
pub struct ConnOut {
    /// Messages to the connection's writer.
    pub tx: UnboundedSender<WorkerMsg>,
    /// Last pixels sent per rect on this connection (the "unchanged" reference).
    pub previous: Mutex<HashMap<TileRect, Vec<u8>>>,
    /// Jobs received and not yet answered, reported in heartbeats.
    pub in_flight: AtomicU32,
    /// Jobs received and not yet started, oldest on top.
    waiting: Mutex<BinaryHeap<WaitingJob>>,
}

impl ConnOut {
    /// A fresh sink of one connection writing to `tx`.
    pub fn new(tx: UnboundedSender<WorkerMsg>) -> Arc<Self> {
        Arc::new(ConnOut {
            tx,
            previous: Mutex::new(HashMap::new()),
            in_flight: AtomicU32::new(0),
            waiting: Mutex::new(BinaryHeap::new()),
        })
    }
}

/// A job received and not yet started.
struct WaitingJob {
    job_id: u64,
    frame_id: u64,
    rect: TileRect,
    scene: Arc<PreparedScene>,
    frame: Arc<FrameCtx>,
}

impl std::fmt::Debug for WaitingJob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "job {} of frame {}", self.job_id, self.frame_id)
    }
}

// Ordered so that the lowest job id is the heap's top.
impl Ord for WaitingJob {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.job_id.cmp(&self.job_id)
    }
}
impl PartialOrd for WaitingJob {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl PartialEq for WaitingJob {
    fn eq(&self, other: &Self) -> bool {
        self.job_id == other.job_id
    }
}
impl Eq for WaitingJob {}

/// Queues `rect` of `frame_id` for `pool`, which renders the connection's
/// waiting jobs oldest first, and sends each result on `out`.
pub fn spawn_job(
    pool: &rayon::ThreadPool,
    scene: Arc<PreparedScene>,
    frame: Arc<FrameCtx>,
    out: Arc<ConnOut>,
    frame_id: u64,
    job_id: u64,
    rect: TileRect,
) {
    out.in_flight.fetch_add(1, Ordering::Relaxed);
    lock(&out.waiting).push(WaitingJob { job_id, frame_id, rect, scene, frame });
    // One pool task per job; each takes whichever waiting job is oldest then.
    pool.spawn_fifo(move || {
        let Some(WaitingJob { job_id, frame_id, rect, scene, frame }) = lock(&out.waiting).pop() else {
            return;
        };
        if out.tx.is_closed() {
            // The connection is gone; nobody wants these pixels.
            out.in_flight.fetch_sub(1, Ordering::Relaxed);
            return;
        }
        let start = Instant::now();
        BUFFERS.with(|b| {
            let b = &mut *b.borrow_mut();
            let n = rect.w as usize * rect.h as usize;
            b.px.resize(n, [0; 3]);
            let aovs = frame.aovs.then(|| {
                b.planes.depth.resize(n, 0.0);
                b.planes.normal.resize(n, [0.0; 3]);
                &mut b.planes
            });
            render_tile(&scene, &frame, rect, &mut b.scratch, &mut b.px[..n], aovs);
            let render_us = start.elapsed().as_micros().min(u32::MAX as u128) as u32;
            let aovs =
                frame.aovs.then(|| TileAovs::encode(&b.planes.depth[..n], &b.planes.normal[..n], frame.compression));
            send_result(&b.px[..n], aovs, &frame, &out, frame_id, job_id, rect, render_us);
        });
        out.in_flight.fetch_sub(1, Ordering::Relaxed);
    });
}

/// Queues a finished tile as this connection's next result: "unchanged"
/// when the frame allows it and the connection last sent the same pixels for
/// `rect`, else compressed. The reference is updated (in place) and the
/// result queued under one lock, so results for one rect reach the wire in
/// the order of their updates.
#[allow(clippy::too_many_arguments)]
fn send_result(
    px: &[[u8; 3]],
    aovs: Option<TileAovs>,
    frame: &FrameCtx,
    out: &ConnOut,
    frame_id: u64,
    job_id: u64,
    rect: TileRect,
    render_us: u32,
) {
    let rgb = px.as_flattened();
    let hash = pixels_hash(rgb);
    let cache = || lock(&out.previous);
    // Compress outside the lock unless the tile is probably unchanged.
    let probably_unchanged = frame.allow_unchanged && cache().get(&rect).is_some_and(|p| p.as_slice() == rgb);
    let packed = (!probably_unchanged).then(|| encode_pixels(rgb, None, false, frame.compression));
    let encode = || packed.unwrap_or_else(|| encode_pixels(rgb, None, false, frame.compression));
    let mut previous = cache();
    let encoding = match previous.entry(rect) {
        Entry::Occupied(e) if frame.allow_unchanged && e.get().as_slice() == rgb => PixelEncoding::Unchanged,
        Entry::Occupied(mut e) => {
            let reference = e.get_mut();
            reference.clear();
            reference.extend_from_slice(rgb);
            encode()
        }
        Entry::Vacant(e) => {
            e.insert(rgb.to_vec());
            encode()
        }
    };
    let result = TileResult { frame_id, job_id, rect, encoding, pixels_hash: hash, render_us };
    let msg = match aovs {
        Some(a) => WorkerMsg::TileResultWithAovs(result, a),
        None => WorkerMsg::TileResult(result),
    };
    // A closed channel means the connection ended; the result is moot.
    let _ = out.tx.send(msg);
    drop(previous);
}
