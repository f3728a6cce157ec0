//! The network render node: connect to a master, authenticate, load the
//! scene it names, render the tile jobs it sends, stream the results back.
//!
//! Threads: the connection runs on tokio; scene loading and kd-tree builds run
//! under `spawn_blocking`; tiles render on the node's rayon pool
//! ([`tiles`]), never on the reactor. The master keeps several jobs in flight
//! per node (a window of a few per thread), so the pool's queue never runs dry
//! while a result travels.
//!
//! Lifetime: [`run`] connects with exponential backoff, and after a lost
//! connection tries again for [`NodeConfig::retry_for`]. It returns `Ok` when
//! the master says `Shutdown`, when a master that served it stays unreachable
//! (it went away), or when the caller's `shutdown` token fires; it returns
//! [`NodeError::Unreachable`] when no master was reached and joined for
//! that long, and [`NodeError::Rejected`] without retrying when the master
//! refuses it (wrong token, wrong version), so a misconfigured node exits
//! non-zero.

mod config;
pub mod health;
pub mod scene_store;
pub mod tiles;
pub mod token_file;

use std::collections::BTreeMap;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::{SinkExt, StreamExt};
use rtrt_core::{Camera, TraceMode};
use rtrt_proto::{
    client_handshake_with, ChannelMode, ContentHash, FrameCodec, FrameStart, LoadProgress, LoadStage, MasterMsg,
    ProtoError, SceneFileAssembler, SceneRef, TreeAssembler, WorkerHello, WorkerMsg, DEFAULT_HANDSHAKE_TIMEOUT,
    MAX_SCENE_BYTES, MAX_TREE_BYTES, PROTECTED_MODES, PROTOCOL_VERSION,
};
use tokio::net::TcpStream;
use tokio::sync::mpsc;
use tokio_util::codec::Framed;
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};

pub use config::{NodeArgs, NodeConfig, NodeError, TreeCacheArgs, TreeCacheDir};
use scene_store::{BuiltScene, LoadWatch, LocalLoad};
use tiles::{ConnOut, FrameCtx};

/// The `rtrt-worker --master HOST:PORT` command: runs the node on its own
/// runtime until dismissed or Ctrl-C. Errors (a refusal included) carry the
/// reason for the user; the binary turns them into a non-zero exit.
pub fn run_cli(args: NodeArgs) -> anyhow::Result<()> {
    let config = NodeConfig::from_args(args).map_err(anyhow::Error::msg)?;
    let rt = tokio::runtime::Runtime::new()?;
    let shutdown = CancellationToken::new();
    let on_signal = shutdown.clone();
    rt.spawn(async move {
        stop_signal().await;
        on_signal.cancel();
    });
    let result = rt.block_on(run(config, shutdown));
    debug!("node stopped: {result:?}");
    // A scene build may still be running on a blocking thread: do not wait for it.
    rt.shutdown_timeout(std::time::Duration::from_millis(500));
    result?;
    Ok(())
}

/// Returns on Ctrl-C (SIGINT) or SIGTERM. A node that is PID 1 in a container
/// gets no default action for SIGTERM (`docker stop`), so it handles it and
/// says goodbye to the master instead of being killed after the grace period.
async fn stop_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        if let Ok(mut term) = signal(SignalKind::terminate()) {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
            return;
        }
    }
    let _ = tokio::signal::ctrl_c().await;
}

/// How one connection ended.
#[derive(Debug)]
enum ConnEnd {
    /// The master said `Shutdown`.
    Dismissed(String),
    /// Our caller asked us to stop.
    Stopped,
    /// The connection broke; worth reconnecting.
    Lost(Lost),
}

impl ConnEnd {
    /// A connection lost after the handshake.
    fn lost(reason: impl Into<String>) -> Self {
        ConnEnd::Lost(Lost { reason: reason.into(), served: true })
    }
}

/// Serves the master at `config.master` until dismissed, stopped, or the
/// master is gone; see the module docs.
pub async fn run(config: NodeConfig, shutdown: CancellationToken) -> Result<(), NodeError> {
    if config.tree_dir().is_some() {
        // Ready by the time the scene is looked up, or asked for built.
        crate::tree_cache::start_program_identity();
    }
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads.max(1))
            .thread_name(|i| format!("rtrt-render-{i}"))
            .build()
            .map_err(|e| NodeError::Setup(format!("cannot start render threads: {e}")))?,
    );
    let mut built: Option<BuiltScene> = None;
    let mut backoff = Duration::from_millis(50);
    let mut trying_since = Instant::now();
    // A master that served us and then went away for good ended the run; one
    // never reached or joined is a misconfiguration.
    let mut served_once = false;
    // Failed attempts are said at the default level, but not each one: the
    // first, then one line every few seconds, so a worker started before its
    // master shows why it waits without filling the log.
    let mut failed_attempts = 0u32;
    let mut last_said: Option<Instant> = None;
    loop {
        let stream = tokio::select! {
            _ = shutdown.cancelled() => return Ok(()),
            r = TcpStream::connect(&config.master) => r,
        };
        let failure = match stream {
            Err(e) => format!("connect failed ({e})"),
            Ok(stream) => {
                let _ = stream.set_nodelay(true);
                match connection(&config, &pool, &mut built, stream, &shutdown).await? {
                    ConnEnd::Dismissed(reason) => {
                        info!("master dismissed us: {reason}");
                        return Ok(());
                    }
                    ConnEnd::Stopped => return Ok(()),
                    ConnEnd::Lost(why) => {
                        // A connection that got past the handshake restarts the clock and
                        // the backoff; one that did not counts as a failed attempt.
                        if why.served {
                            served_once = true;
                            warn!("connection to the master lost: {}; reconnecting", why.reason);
                            trying_since = Instant::now();
                            backoff = Duration::from_millis(50);
                            failed_attempts = 0;
                            last_said = None;
                            continue;
                        }
                        why.reason
                    }
                }
            }
        };
        if trying_since.elapsed() >= config.retry_for {
            if served_once {
                warn!(master = %config.master, "the master is gone ({failure}); stopping");
                return Ok(());
            }
            return Err(NodeError::Unreachable {
                master: config.master.clone(),
                secs: trying_since.elapsed().as_secs_f64(),
                last: failure,
            });
        }
        failed_attempts += 1;
        if last_said.is_none_or(|t| t.elapsed() >= RETRY_REPORT_EVERY) {
            let left = config.retry_for.saturating_sub(trying_since.elapsed());
            warn!(
                master = %config.master,
                "master not reached yet: {failure}; attempt {failed_attempts}, retrying for up to {:.0} s more",
                left.as_secs_f64()
            );
            last_said = Some(Instant::now());
        } else {
            debug!(master = %config.master, "{failure}; retrying in {backoff:?}");
        }
        tokio::select! {
            _ = shutdown.cancelled() => return Ok(()),
            _ = tokio::time::sleep(backoff) => {}
        }
        backoff = (backoff * 2).min(Duration::from_secs(2));
    }
}

/// How often a worker that cannot reach its master says so.
const RETRY_REPORT_EVERY: Duration = Duration::from_secs(10);

/// Why a connection was lost.
#[derive(Debug)]
struct Lost {
    /// What happened, for the log.
    reason: String,
    /// Whether the handshake had succeeded (the master was really there).
    served: bool,
}

/// What a blocking scene task reports back to the connection loop.
enum SceneOutcome {
    /// Built (from a local copy or received files).
    Built(u32, BuiltScene),
    /// No local copy: the master must send the files, or the built scene
    /// when this node keeps built scenes (the program identity is then
    /// given).
    NeedFiles(u32, Option<[u8; 32]>),
    /// The built scene the master sent cannot be used (why): ask for the files.
    TreeRefused(u32, String),
    /// Could not load or build.
    Failed(u32, String),
}

/// A built scene being received from the master, after `NeedSceneTree`.
enum TreeRx {
    /// Its chunks go to a temporary file in the tree cache (made at the
    /// first chunk).
    Receiving(TreeAssembler, Option<TreeFile>),
    /// It was given up (a bad chunk, a file that cannot be written): the
    /// rest of its chunks are dropped, the files have been asked for.
    Dropping,
}

/// A temporary file receiving a built scene, removed unless it was handed on.
struct TreeFile {
    file: std::fs::File,
    path: Option<std::path::PathBuf>,
}

impl TreeFile {
    /// The file's path, no longer removed on drop.
    fn keep(mut self) -> std::path::PathBuf {
        self.path.take().expect("a path until kept")
    }
}

impl Drop for TreeFile {
    fn drop(&mut self) {
        if let Some(p) = &self.path {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// The scene a connection is working with.
struct ConnScene {
    /// The master's handle for it.
    scene_id: u32,
    /// What to load.
    spec: SceneRef,
    /// Its content hash.
    hash: ContentHash,
    /// The transfer in progress, after `NeedSceneFiles` (or `NeedSceneTree`,
    /// which the master may answer with the files).
    transfer: Option<SceneFileAssembler>,
    /// The built scene in transfer, after `NeedSceneTree`.
    tree: Option<TreeRx>,
    /// Built and ready, once it is.
    ready: Option<BuiltScene>,
    /// How far the load has got, while it runs.
    watch: Option<Arc<LoadWatch>>,
    /// The progress last told to the master.
    said: Option<(LoadStage, Option<u16>)>,
}

impl ConnScene {
    /// Gives up the built scene and asks the master for the files.
    fn ask_for_files(&mut self, tx: &mpsc::UnboundedSender<WorkerMsg>, why: &str) {
        warn!("the built scene the master sent is not used ({why}); asking for the scene files");
        let watch = LoadWatch::new();
        watch.set_stage(LoadStage::Receiving);
        self.watch = Some(Arc::new(watch));
        self.said = None;
        let _ = tx.send(WorkerMsg::NeedSceneFiles { scene_id: self.scene_id });
    }

    /// The load's progress, if it runs and has moved since it was last told.
    fn progress_news(&mut self) -> Option<LoadProgress> {
        let p = self.watch.as_ref()?.progress();
        if self.said == Some(p) {
            return None;
        }
        self.said = Some(p);
        Some(LoadProgress { scene_id: self.scene_id, stage: p.0, permille: p.1 })
    }
}

/// One connection, from handshake to end.
async fn connection(
    config: &NodeConfig,
    pool: &Arc<rayon::ThreadPool>,
    built: &mut Option<BuiltScene>,
    mut stream: TcpStream,
    shutdown: &CancellationToken,
) -> Result<ConnEnd, NodeError> {
    let hello = WorkerHello {
        version: PROTOCOL_VERSION,
        name: config.name.clone(),
        threads: config.threads as u32,
        simd: simd_name().into(),
        cached_scenes: scene_store::cached_hashes(&config.cache_dir)
            .into_iter()
            .take(rtrt_proto::MAX_HELLO_CACHED_SCENES)
            .collect(),
    };
    let modes: &[ChannelMode] = if config.allow_plain_channel {
        &[ChannelMode::Encrypted, ChannelMode::Authenticated, ChannelMode::Plain]
    } else {
        PROTECTED_MODES
    };
    let handshake = client_handshake_with(&mut stream, &hello, &config.token, modes, DEFAULT_HANDSHAKE_TIMEOUT).await;
    let (worker_id, channel) = match handshake {
        Ok(j) => (j.worker_id, j.channel),
        Err(ProtoError::Rejected { reason }) => return Err(NodeError::Rejected(reason)),
        Err(ProtoError::MasterNotAuthentic(reason)) => {
            return Err(NodeError::RefusedMaster { master: config.master.clone(), reason })
        }
        Err(e) => return Ok(ConnEnd::Lost(Lost { reason: format!("handshake failed: {e}"), served: false })),
    };
    info!(worker_id, master = %config.master, channel = %channel.mode(), "connected");
    let (mut sink, mut source) = Framed::new(stream, FrameCodec::<MasterMsg, WorkerMsg>::with_channel(channel)).split();
    let (tx, mut rx) = mpsc::unbounded_channel::<WorkerMsg>();
    let writer = tokio::spawn(async move {
        while let Some(msg) = rx.recv().await {
            // Batch what is queued into one flush; stop after the goodbye.
            let mut bye = matches!(msg, WorkerMsg::Goodbye);
            sink.feed(msg).await?;
            while !bye {
                let Ok(more) = rx.try_recv() else { break };
                bye = matches!(more, WorkerMsg::Goodbye);
                sink.feed(more).await?;
            }
            sink.flush().await?;
            if bye {
                break;
            }
        }
        Ok::<_, ProtoError>(())
    });
    let out = ConnOut::new(tx.clone());
    let (scene_tx, mut scene_rx) = mpsc::unbounded_channel::<SceneOutcome>();
    let mut scene: Option<ConnScene> = None;
    let mut frames: BTreeMap<u64, Result<Arc<FrameCtx>, String>> = BTreeMap::new();
    let mut cancelled_upto: Option<u64> = None;
    let mut heartbeat = tokio::time::interval(config.heartbeat);
    let mut progress_tick = tokio::time::interval(config.progress_every.max(Duration::from_millis(1)));
    progress_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut last_seq = 0u64;
    let mut last_heard = Instant::now();

    let end = loop {
        tokio::select! {
            _ = shutdown.cancelled() => {
                let _ = tx.send(WorkerMsg::Goodbye);
                break ConnEnd::Stopped;
            }
            _ = heartbeat.tick() => {
                if last_heard.elapsed() > config.master_timeout {
                    break ConnEnd::lost(format!("no word from the master for {:?}", config.master_timeout));
                }
                let jobs_in_flight = out.in_flight.load(Ordering::Relaxed);
                let _ = tx.send(WorkerMsg::Heartbeat { seq: last_seq, jobs_in_flight });
                if let Some(path) = &config.health_file {
                    health::touch(path);
                }
            }
            _ = progress_tick.tick() => {
                if let Some(p) = scene.as_mut().and_then(ConnScene::progress_news) {
                    debug!(stage = p.stage.verb(), permille = ?p.permille, "loading");
                    let _ = tx.send(WorkerMsg::LoadProgress(p));
                }
            }
            Some(outcome) = scene_rx.recv() => {
                let Some(s) = scene.as_mut() else { continue };
                match outcome {
                    SceneOutcome::Built(id, b) if id == s.scene_id => {
                        s.watch = None;
                        info!(triangles_kept = b.stats.triangles, build_ms = b.stats.build_ms, "scene ready");
                        let _ = tx.send(WorkerMsg::SceneReady { scene_id: id, stats: b.stats });
                        *built = Some(b.clone());
                        s.ready = Some(b);
                    }
                    SceneOutcome::NeedFiles(id, program) if id == s.scene_id => {
                        s.transfer = Some(SceneFileAssembler::new(id, MAX_SCENE_BYTES));
                        let watch = LoadWatch::new();
                        watch.set_stage(LoadStage::Receiving);
                        s.watch = Some(Arc::new(watch));
                        match program {
                            Some(program) => {
                                info!("scene not available locally; asking the master for it built, or its files");
                                s.tree = Some(TreeRx::Receiving(TreeAssembler::new(id, MAX_TREE_BYTES), None));
                                let _ = tx.send(WorkerMsg::NeedSceneTree { scene_id: id, program });
                            }
                            None => {
                                info!("scene not available locally; asking the master for its files");
                                let _ = tx.send(WorkerMsg::NeedSceneFiles { scene_id: id });
                            }
                        }
                    }
                    SceneOutcome::TreeRefused(id, why) if id == s.scene_id => s.ask_for_files(&tx, &why),
                    SceneOutcome::Failed(id, message) if id == s.scene_id => {
                        warn!("scene failed: {message}");
                        s.watch = None;
                        let _ = tx.send(WorkerMsg::SceneError { scene_id: id, message });
                    }
                    _ => {}
                }
            }
            msg = source.next() => {
                let msg = match msg {
                    None => break ConnEnd::lost("the master closed the connection"),
                    Some(Err(e)) => break ConnEnd::lost(e.to_string()),
                    Some(Ok(m)) => m,
                };
                last_heard = Instant::now();
                match msg {
                    MasterMsg::Heartbeat { seq } => {
                        last_seq = seq;
                        let jobs_in_flight = out.in_flight.load(Ordering::Relaxed);
                        let _ = tx.send(WorkerMsg::Heartbeat { seq, jobs_in_flight });
                    }
                    MasterMsg::Shutdown { reason } => {
                        let _ = tx.send(WorkerMsg::Goodbye);
                        break ConnEnd::Dismissed(reason);
                    }
                    MasterMsg::LoadScene { scene_id, spec, bundle, hash } => {
                        frames.clear();
                        let mut s = ConnScene {
                            scene_id,
                            spec: spec.clone(),
                            hash,
                            transfer: None,
                            tree: None,
                            ready: None,
                            watch: None,
                            said: None,
                        };
                        if let Some(b) = built.as_ref().filter(|b| b.hash == hash) {
                            let _ = tx.send(WorkerMsg::SceneReady { scene_id, stats: b.stats });
                            s.ready = Some(b.clone());
                        } else {
                            let (cache, dir, stx) = (config.cache_dir.clone(), config.scenes_dir.clone(), scene_tx.clone());
                            let trees = config.tree_dir();
                            let watch = Arc::new(LoadWatch::new());
                            s.watch = Some(watch.clone());
                            tokio::task::spawn_blocking(move || {
                                let r = scene_store::load_local(
                                    &cache,
                                    trees.as_deref(),
                                    dir.as_deref(),
                                    &spec,
                                    bundle.as_deref(),
                                    hash,
                                    &watch,
                                );
                                match r {
                                    Ok(LocalLoad::Built(b)) => {
                                        // Ready first; the tree is saved while the node renders.
                                        let _ = stx.send(SceneOutcome::Built(scene_id, b.clone()));
                                        if let Some(t) = trees {
                                            scene_store::save_tree(&t, &b);
                                        }
                                    }
                                    Ok(LocalLoad::Missing) => {
                                        let program = trees.as_ref().map(|_| crate::tree_cache::program_identity());
                                        let _ = stx.send(SceneOutcome::NeedFiles(scene_id, program));
                                    }
                                    Err(e) => {
                                        let _ = stx.send(SceneOutcome::Failed(scene_id, e));
                                    }
                                }
                            });
                        }
                        scene = Some(s);
                    }
                    MasterMsg::SceneFileChunk(chunk) => {
                        let Some(s) = scene.as_mut() else {
                            break ConnEnd::lost("scene file chunk without a scene");
                        };
                        let Some(transfer) = s.transfer.as_mut() else {
                            break ConnEnd::lost("scene file chunk that was not asked for");
                        };
                        // The master sends the files instead of, or after, a built scene.
                        s.tree = None;
                        match transfer.push(chunk) {
                            Ok(None) => {}
                            Ok(Some(files)) => {
                                s.transfer = None;
                                let (cache, spec, hash, id, stx) =
                                    (config.cache_dir.clone(), s.spec.clone(), s.hash, s.scene_id, scene_tx.clone());
                                let watch = s.watch.clone().unwrap_or_default();
                                let trees = config.tree_dir();
                                tokio::task::spawn_blocking(move || {
                                    match scene_store::receive_into_cache(&cache, &spec, hash, files, &watch) {
                                        Ok(b) => {
                                            let _ = stx.send(SceneOutcome::Built(id, b.clone()));
                                            if let Some(t) = trees {
                                                scene_store::save_tree(&t, &b);
                                            }
                                        }
                                        Err(e) => {
                                            let _ = stx.send(SceneOutcome::Failed(id, e));
                                        }
                                    }
                                });
                            }
                            Err(e) => {
                                let message = format!("scene transfer failed: {e}");
                                let _ = tx.send(WorkerMsg::SceneError { scene_id: s.scene_id, message });
                                s.transfer = None;
                                s.watch = None;
                            }
                        }
                    }
                    MasterMsg::SceneTreeChunk(chunk) => {
                        let Some(s) = scene.as_mut() else {
                            break ConnEnd::lost("scene tree chunk without a scene");
                        };
                        let (last, dir) = (chunk.last, config.tree_dir());
                        match (s.tree.as_mut(), dir) {
                            (Some(TreeRx::Receiving(asm, file)), Some(dir)) => {
                                if file.is_none() {
                                    match crate::tree_cache::receiving_file(&dir) {
                                        Ok((f, path)) => *file = Some(TreeFile { file: f, path: Some(path) }),
                                        Err(e) => {
                                            s.tree = (!last).then_some(TreeRx::Dropping);
                                            s.ask_for_files(&tx, &format!("cannot write into {}: {e}", dir.display()));
                                            continue;
                                        }
                                    }
                                }
                                let Some(f) = file.as_mut() else { continue };
                                // Written here, on the connection's thread: a chunk at a
                                // time, and nothing renders before the scene is ready.
                                let mut sink = |b: &[u8]| std::io::Write::write_all(&mut f.file, b);
                                match asm.push(chunk, &mut sink) {
                                    Ok(false) => {}
                                    Ok(true) => {
                                        let Some(TreeRx::Receiving(_, Some(f))) = s.tree.take() else { continue };
                                        let path = f.keep();
                                        let (spec, hash, id, stx) = (s.spec.clone(), s.hash, s.scene_id, scene_tx.clone());
                                        let watch = s.watch.clone().unwrap_or_default();
                                        watch.set_stage(LoadStage::Reading);
                                        tokio::task::spawn_blocking(move || {
                                            let outcome = match scene_store::adopt_tree(&dir, &path, &spec, hash) {
                                                Ok(b) => SceneOutcome::Built(id, b),
                                                Err(e) => SceneOutcome::TreeRefused(id, e),
                                            };
                                            let _ = stx.send(outcome);
                                        });
                                    }
                                    Err(e) => {
                                        s.tree = (!last).then_some(TreeRx::Dropping);
                                        s.ask_for_files(&tx, &e.to_string());
                                    }
                                }
                            }
                            (Some(TreeRx::Dropping), _) => {
                                if last {
                                    s.tree = None;
                                }
                            }
                            _ => break ConnEnd::lost("scene tree chunk that was not asked for"),
                        }
                    }
                    MasterMsg::FrameStart(fs) => {
                        let id = fs.frame_id;
                        frames.insert(id, frame_ctx(&fs, config.mode));
                        // Keep a bounded history: jobs only ever name recent frames.
                        while frames.len() > 64 {
                            frames.pop_first();
                        }
                    }
                    MasterMsg::TileJob { frame_id, job_id, rect } => {
                        if cancelled_upto.is_some_and(|c| frame_id <= c) {
                            continue;
                        }
                        let fail = |message: String| WorkerMsg::JobError { frame_id, job_id, message };
                        let Some(ready) = scene.as_ref().and_then(|s| s.ready.as_ref()) else {
                            let _ = tx.send(fail("no scene is ready".into()));
                            continue;
                        };
                        let ctx = match frames.get(&frame_id) {
                            None => Err(format!("unknown frame {frame_id}")),
                            Some(Err(e)) => Err(e.clone()),
                            Some(Ok(ctx)) if !rect.is_valid_job(ctx.settings.width, ctx.settings.height) => {
                                Err(format!("job rect {rect:?} is not valid for this frame"))
                            }
                            Some(Ok(ctx)) if ctx.aovs && !rect.is_valid_aov_job(ctx.settings.width, ctx.settings.height) => {
                                Err(format!("job rect {rect:?} is too large for a frame with AOVs"))
                            }
                            Some(Ok(ctx)) => Ok(ctx.clone()),
                        };
                        match ctx {
                            Ok(ctx) => tiles::spawn_job(pool, ready.scene.clone(), ctx, out.clone(), frame_id, job_id, rect),
                            Err(e) => { let _ = tx.send(fail(e)); }
                        }
                    }
                    MasterMsg::CancelFrame { frame_id } => {
                        cancelled_upto = Some(cancelled_upto.map_or(frame_id, |c| c.max(frame_id)));
                    }
                    other @ (MasterMsg::Challenge { .. } | MasterMsg::Accept { .. } | MasterMsg::Reject { .. }) => {
                        break ConnEnd::lost(format!("unexpected {} after the handshake", other.kind()));
                    }
                }
            }
        }
    };
    debug!("connection ended: {end:?}");
    drop(tx);
    drop(out);
    // Let the writer flush a final Goodbye, but never hang on a dead peer.
    match end {
        ConnEnd::Lost(_) => writer.abort(),
        _ => {
            let _ = tokio::time::timeout(Duration::from_secs(2), writer).await;
        }
    }
    Ok(end)
}

/// Turns a `FrameStart` into what render jobs need, applying the node's mode override.
fn frame_ctx(fs: &FrameStart, forced: Option<TraceMode>) -> Result<Arc<FrameCtx>, String> {
    // A test this node does not know fails the frame's jobs rather than
    // render something else; an unknown mode becomes auto.
    let settings = crate::wire::settings_from_wire(&fs.settings, forced)?;
    let desc = crate::wire::camera_from_wire(&fs.camera);
    let camera = Camera::new(&desc, settings.width, settings.height)
        .map_err(|e| format!("bad camera for frame {}: {e}", fs.frame_id))?
        .with_sample(fs.sample);
    Ok(Arc::new(FrameCtx {
        camera,
        settings,
        compression: fs.compression,
        allow_unchanged: fs.allow_unchanged,
        aovs: fs.aovs,
    }))
}

/// The widest SIMD instruction set this CPU runs packets with, for the master's display.
fn simd_name() -> &'static str {
    rtrt_core::lanes::Isa::detect().name()
}
