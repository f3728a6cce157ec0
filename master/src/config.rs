//! The command line and the run configuration it becomes.
//!
//! [`Args`] is what a user types (clap derive; `--help` explains every flag);
//! [`Config`] is what [`crate::run`] needs, with files read and defaults
//! resolved. Tests build a [`Config`] directly with [`Config::new`].

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use clap::Parser;
use rtrt_core::{CameraDesc, TraceMode, TriangleTestKind};
use rtrt_proto::{ChannelMode, Compression};

use crate::assembler::Frame;
use crate::camera_path::{parse_keyframes, Keyframe, DEFAULT_ORBIT_DEG, DEFAULT_PATH_FPS};
use crate::queue::{QueuePolicy, TileOrder};
use crate::stats::Rates;

/// rtrt master: serves a scene to render workers, assembles and shows the frames.
///
/// With no flags it starts two local workers on the bundled default scene and
/// opens a window (or runs headless where no display is available).
///
/// Window controls: W/S or Up/Down move, A/D strafe, Q/E down/up (Shift:
/// faster; +/- or the wheel: speed), Left/Right turn, drag with the left
/// mouse button to look, R resets the view, H the heads-up display, F1 help,
/// P a screenshot, C prints the camera, K records it in --record-path, Esc quits.
#[derive(Parser, Debug, Clone)]
#[command(version)]
pub struct Args {
    /// Address to accept workers on. Loopback unless you give another
    /// address (use 0.0.0.0:PORT to accept workers from other machines).
    /// Without --listen the master picks a free loopback port for its local workers.
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<SocketAddr>,
    /// Scene to render: PATH/scenes.toml:NAME, PATH.obj, builtin:default,
    /// builtin:cornell or builtin:terrain:N.
    #[arg(long, default_value = "builtin:default")]
    pub scene: String,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    pub height: u32,
    /// Largest image accepted, in pixels (width x height), checked before
    /// anything is loaded or opened.
    #[arg(long, default_value_t = rtrt_worker::image_size::DEFAULT_MAX_PIXELS)]
    pub max_pixels: u64,
    /// Tile edge in pixels (one job per tile). Smaller tiles share a frame
    /// out more finely but cost more messages and wakeups per frame.
    #[arg(long, default_value_t = DEFAULT_TILE_SIZE)]
    pub tile_size: u32,
    /// Reflection bounces after the primary hit.
    #[arg(long, default_value_t = 3)]
    pub max_depth: u32,
    /// Shared secret workers must prove (prefer --token-file, or the
    /// RTRT_TOKEN environment variable). Generated, and printed when --listen
    /// is given, if neither this nor --token-file is set.
    #[arg(long, env = "RTRT_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// File holding the shared secret (one line; a trailing newline is
    /// ignored), e.g. a Docker secret at /run/secrets/NAME: the token then
    /// appears in no command line and no environment listing.
    #[arg(long, value_name = "PATH")]
    pub token_file: Option<PathBuf>,
    /// Accept a short or repetitive token (see SECURITY.md) although
    /// --listen is reachable from other machines.
    #[arg(long)]
    pub allow_weak_token: bool,
    /// How frames are protected after the handshake: encrypted (the
    /// default), authenticated (readable on the way, but not forgeable), or
    /// plain (neither; workers must be started with --allow-plain-channel).
    #[arg(long, default_value = "encrypted", value_name = "MODE")]
    pub channel: ChannelMode,
    /// rtrt-worker processes to start on this machine and stop on exit (found
    /// beside this executable or at RTRT_WORKER_BIN; without one they run
    /// inside the master) [default: 2 without --listen, 0 with it].
    #[arg(long, value_name = "N")]
    pub local_workers: Option<usize>,
    /// Render threads per local worker [default: cores / local workers].
    #[arg(long, value_name = "T")]
    pub worker_threads: Option<usize>,
    /// Comma-separated trace mode per local worker (e.g. single,packet16),
    /// overriding --mode for that worker; for testing mixed clusters.
    #[arg(long, value_name = "M,M,...", value_delimiter = ',')]
    pub local_worker_modes: Vec<TraceMode>,
    /// Trace mode requested from workers: single, packet4, packet8, packet16,
    /// large or auto (the fastest the worker's CPU runs; a mode it lacks falls back).
    /// The pixels are the same in every mode.
    #[arg(long, default_value = "auto")]
    pub mode: TraceMode,
    /// Ray/triangle test workers run: watertight (Woop et al. 2013, no
    /// cracks) or bary (the paper's, 0-7 % faster in packets). Every worker runs the same one.
    #[arg(long, default_value = "watertight")]
    pub triangle_test: TriangleTestKind,
    /// Never open a window.
    #[arg(long)]
    pub headless: bool,
    /// Stop after this many frames [default: run until closed or Ctrl-C; headless
    /// without --listen: 300].
    #[arg(long, value_name = "N")]
    pub frames: Option<u64>,
    /// Camera path file: one keyframe per line, `time ex ey ez lx ly lz ux uy
    /// uz fov_deg` (seconds; eye, look-at, up, vertical fov); `#` comments;
    /// interpolated with Catmull-Rom.
    #[arg(long, value_name = "FILE")]
    pub camera_path: Option<PathBuf>,
    /// Frames per second of camera path time.
    #[arg(long, default_value_t = DEFAULT_PATH_FPS)]
    pub path_fps: f32,
    /// Keep the scene's own view for every frame (unchanged tiles then cost no pixel bytes).
    #[arg(long, conflicts_with = "camera_path")]
    pub static_camera: bool,
    /// Samples per pixel a resting camera gathers: while the window's camera
    /// (or, with --static-camera, the scene's) stays put, each frame adds one
    /// sample per pixel, spread over the pixel, and the mean is shown; after
    /// N samples no more frames are rendered until the camera moves. With
    /// --static-camera and --frames, the run ends once converged; the last
    /// frame (--out) is then what `rtrt-worker render --spp N` writes
    /// [default: 64 with a window, 1 (every frame the pixel centres) otherwise].
    #[arg(long, value_name = "N")]
    pub max_spp: Option<u32>,
    /// Turn speed of the default headless camera, degrees per frame about the
    /// scene camera's up axis: through its look-at point (an orbit) when the
    /// eye is outside the scene's bounds, through the eye (a look-around)
    /// when it is inside, so indoor scenes stay indoors.
    #[arg(long, default_value_t = DEFAULT_ORBIT_DEG)]
    pub orbit_deg: f32,
    /// Write the last frame to this file at exit; the extension picks the
    /// format: PNG (.png), JPEG (.jpg, .jpeg), PPM (.ppm), BMP (.bmp) or
    /// OpenEXR (.exr: linear 32-bit float, or 16-bit half float with
    /// --exr-half, with the AOVs as 32-bit channels Z, N.X, N.Y, N.Z when
    /// --aov-dir is given too). Checked before anything starts.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write an OpenEXR --out's colour as 16-bit half floats (half the
    /// size; the AOVs stay 32-bit).
    #[arg(long)]
    pub exr_half: bool,
    /// Write the last frame's AOVs at exit: DIR/depth.pfm (primary-hit
    /// distance, +inf on a miss) and DIR/normal.pfm (shading normal), as
    /// `rtrt-worker render --aov-dir` writes them. Workers then send the AOVs
    /// of every tile (16 more bytes per pixel before compression).
    #[arg(long, value_name = "DIR")]
    pub aov_dir: Option<PathBuf>,
    /// The camera-path file the window's K key appends the current camera
    /// to, as a keyframe (`--camera-path` replays it).
    #[arg(long, value_name = "FILE", default_value = "rtrt-camera-path.txt")]
    pub record_path: PathBuf,
    /// Folder the window's P key writes screenshots to
    /// (rtrt-frame-NUMBER.png, the settings in a PNG text chunk).
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub screenshot_dir: PathBuf,
    /// Write run statistics as JSON to this file at exit.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
    /// File rewritten every second while the master runs, for container
    /// health checks (`rtrt-worker health FILE`).
    #[arg(long, value_name = "FILE")]
    pub health_file: Option<PathBuf>,
    /// Re-render a sample of tiles on a second worker and compare pixel
    /// hashes; mismatches are logged and counted.
    #[arg(long)]
    pub verify: bool,
    /// With --verify: check one accepted tile in this many.
    #[arg(long, default_value_t = 20, value_name = "N")]
    pub verify_every: u64,
    /// Frames in flight at once: 2 or more keep workers busy across frame
    /// boundaries (more helps big clusters); 1 gives the lowest latency.
    #[arg(long, default_value_t = 2)]
    pub pipeline: usize,
    /// Jobs in flight per worker thread before the link is measured; the
    /// window then grows by the round trip over the tile time (at most 64).
    #[arg(long, default_value_t = DEFAULT_JOBS_PER_THREAD)]
    pub jobs_per_thread: usize,
    /// Milliseconds a worker may go without delivering any result before its jobs are given to others.
    #[arg(long, default_value_t = 10_000)]
    pub lease_ms: u64,
    /// Compression of tile pixels (by the workers) and of scene files sent to
    /// workers: lz4 or none.
    #[arg(long, default_value = "lz4", value_parser = parse_compression)]
    pub compression: Compression,
    /// Always send a tile's pixels, even when they equal what the worker sent
    /// for that tile last (for measuring the bytes that "unchanged" saves).
    #[arg(long)]
    pub no_unchanged_tiles: bool,
    /// Milliseconds of silence (no message at all, heartbeats included) after
    /// which a worker's connection is dropped; it may connect again.
    #[arg(long, default_value_t = 15_000)]
    pub worker_timeout_ms: u64,
    /// A worker's tree cache to take built scenes from: a worker that has
    /// neither the scene's files nor its tree gets the tree found here for
    /// the scene, if an rtrt-worker of its very build wrote it, instead of
    /// the files to build it from [default: the folder rtrt-worker uses by
    /// default on this machine, $XDG_CACHE_HOME/rtrt/scenes/trees or
    /// ~/.cache/rtrt/scenes/trees, where local workers and `rtrt-worker
    /// render` keep what they built].
    #[arg(long, value_name = "DIR", conflicts_with = "no_tree_cache")]
    pub tree_cache: Option<PathBuf>,
    /// Never send a built scene: fresh workers get the files and build.
    #[arg(long)]
    pub no_tree_cache: bool,
}

/// Default tile edge of the cluster's jobs, in pixels. Every result costs
/// wakeups in the master and the worker, so fewer, larger tiles give more
/// frames a second (BENCHMARKS.md, "Tile size").
pub const DEFAULT_TILE_SIZE: u32 = 128;
/// Default samples per pixel a resting window camera gathers.
pub const DEFAULT_WINDOW_SPP: u32 = 64;
/// Default jobs in flight per worker thread (before the round trip is known):
/// enough that a render thread still has work when the master's process is
/// descheduled for a few milliseconds on a busy host.
pub const DEFAULT_JOBS_PER_THREAD: usize = 8;

/// `--compression`: `lz4`, or `none` (also `raw`).
fn parse_compression(s: &str) -> Result<Compression, String> {
    match s {
        "lz4" => Ok(Compression::Lz4),
        "none" | "raw" => Ok(Compression::None),
        _ => Err(format!("unknown compression '{s}' (expected lz4 or none)")),
    }
}

/// Where frame cameras come from.
#[derive(Clone, Debug)]
pub enum CameraChoice {
    /// The scene's own view.
    Static,
    /// Orbit the scene camera's look-at point, or turn about its eye when
    /// the eye is inside the scene's bounds; degrees per frame.
    Orbit(f32),
    /// Keyframes from a file.
    Path {
        /// The keyframes.
        keys: Vec<Keyframe>,
        /// Frames per second of path time.
        fps: f32,
    },
    /// Steered from the window: the display writes, the master reads at each frame.
    Interactive(SharedCamera),
}

/// A camera shared between the display (writer) and the frame producer
/// (reader). `None` until the master has loaded the scene and set its view.
pub type SharedCamera = Arc<Mutex<Option<CameraDesc>>>;

/// What the window needs to know of the scene: its own view (where "reset
/// the view" goes) and its bounds (what movement speed is scaled to).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneInfo {
    /// The scene's camera.
    pub camera: CameraDesc,
    /// The corners of the scene's bounding box.
    pub bounds: (glam::Vec3, glam::Vec3),
}

/// Set once by [`crate::run`] when the scene is loaded, read by the window.
pub type SharedSceneInfo = Arc<std::sync::OnceLock<SceneInfo>>;

/// A frame as shown, with the camera it was rendered with.
#[derive(Clone, Debug)]
pub struct ShownFrame {
    /// The pixels.
    pub frame: Frame,
    /// The camera its pixels were rendered with.
    pub camera: CameraDesc,
    /// Samples per pixel its pixels are the mean of (1 unless the camera rests).
    pub samples: u32,
}

/// Everything [`crate::run`] needs.
#[derive(Clone, Debug)]
pub struct Config {
    /// The scene spec.
    pub scene: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Tile edge in pixels (the last row and column of tiles may be smaller).
    pub tile_size: u32,
    /// Mirror bounces traced per primary ray at most (0: none).
    pub max_depth: u32,
    /// Mode requested from workers.
    pub mode: TraceMode,
    /// Ray/triangle test every worker runs.
    pub triangle_test: TriangleTestKind,
    /// Shared secret.
    pub token: String,
    /// How frames are protected after the handshake.
    pub channel: ChannelMode,
    /// Stop after this many frames.
    pub frames: Option<u64>,
    /// Camera source.
    pub camera: CameraChoice,
    /// Samples per pixel a resting window (or static) camera gathers; 1:
    /// every frame samples the pixel centres.
    pub max_spp: u32,
    /// Frames in flight at once.
    pub pipeline: usize,
    /// Jobs in flight per worker thread.
    pub jobs_per_thread: usize,
    /// Lease and duplicate policy.
    pub policy: QueuePolicy,
    /// Tile order within a frame.
    pub tile_order: TileOrder,
    /// Pixel compression (and of scene files and trees sent).
    pub compression: Compression,
    /// Where built scenes to send to fresh workers are found (a worker's
    /// tree cache), if anywhere.
    pub tree_cache: Option<PathBuf>,
    /// Whether workers may send "unchanged" instead of a tile's pixels.
    pub allow_unchanged: bool,
    /// Verify one accepted tile in this many.
    pub verify_every: Option<u64>,
    /// Interval of master heartbeats.
    pub heartbeat: Duration,
    /// Silence after which a worker counts as gone.
    pub worker_timeout: Duration,
    /// How long one write to a worker may block (its socket full because it
    /// does not read) before its connection is dropped.
    pub write_timeout: Duration,
    /// Interval of the statistics log line.
    pub stats_interval: Duration,
    /// Where to write the statistics JSON at exit.
    pub stats_json: Option<PathBuf>,
    /// Rewritten every second while the master's loop runs (container health checks).
    pub health_file: Option<PathBuf>,
    /// Where to write the last frame at exit.
    pub out: Option<PathBuf>,
    /// Whether an OpenEXR `out` holds half floats.
    pub exr_half: bool,
    /// Where to write the last frame's AOVs at exit; frames then ask workers for them.
    pub aov_dir: Option<PathBuf>,
    /// Receives every frame as it is shown (the display, tests).
    pub frame_sink: Option<Sender<ShownFrame>>,
    /// Receives the rates once per statistics interval (the window title).
    pub rates_sink: Option<Sender<Rates>>,
    /// Where to tell the window about the scene once it is loaded.
    pub scene_info: Option<SharedSceneInfo>,
}

impl Config {
    /// Defaults for `scene` and `token`: 512x512, orbit camera, forever.
    pub fn new(scene: impl Into<String>, token: impl Into<String>) -> Self {
        Config {
            scene: scene.into(),
            width: 512,
            height: 512,
            tile_size: DEFAULT_TILE_SIZE,
            max_depth: 3,
            mode: TraceMode::Auto,
            triangle_test: TriangleTestKind::default(),
            token: token.into(),
            channel: ChannelMode::Encrypted,
            frames: None,
            camera: CameraChoice::Orbit(DEFAULT_ORBIT_DEG),
            max_spp: 1,
            pipeline: 2,
            jobs_per_thread: DEFAULT_JOBS_PER_THREAD,
            policy: QueuePolicy::default(),
            tile_order: TileOrder::Morton,
            compression: Compression::Lz4,
            tree_cache: None,
            allow_unchanged: true,
            verify_every: None,
            heartbeat: Duration::from_secs(1),
            worker_timeout: Duration::from_secs(15),
            write_timeout: Duration::from_secs(10),
            stats_interval: Duration::from_secs(1),
            stats_json: None,
            health_file: None,
            out: None,
            exr_half: false,
            aov_dir: None,
            frame_sink: None,
            rates_sink: None,
            scene_info: None,
        }
    }

    /// The configuration `args` describe (reads the camera path file).
    /// `token` is the resolved secret; `interactive` the window's camera, if any.
    pub fn from_args(args: &Args, token: String, interactive: Option<SharedCamera>) -> Result<Self, String> {
        rtrt_worker::image_size::check(args.width, args.height, args.max_pixels)?;
        if args.tile_size == 0 {
            return Err("--tile-size must be positive".into());
        }
        if u64::from(args.tile_size) * u64::from(args.tile_size) > rtrt_proto::MAX_TILE_PIXELS {
            return Err("--tile-size is too large".into());
        }
        if args.aov_dir.is_some()
            && u64::from(args.tile_size) * u64::from(args.tile_size) > rtrt_proto::MAX_AOV_TILE_PIXELS
        {
            return Err("--tile-size is too large for --aov-dir".into());
        }
        match &args.out {
            Some(out) => {
                rtrt_worker::image_out::OutputFormat::for_path(out)?.half_float(args.exr_half)?;
            }
            None if args.exr_half => return Err("--exr-half needs --out FILE.exr".into()),
            None => {}
        }
        if let Some(dir) = args.stats_json.as_deref().and_then(|p| p.parent()).filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                return Err(format!("--stats-json: the folder {} does not exist", dir.display()));
            }
        }
        let camera = if let Some(path) = &args.camera_path {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            let keys = parse_keyframes(&text).map_err(|e| format!("{}: {e}", path.display()))?;
            if !(args.path_fps.is_finite() && args.path_fps > 0.0) {
                return Err("--path-fps must be positive".into());
            }
            CameraChoice::Path { keys, fps: args.path_fps }
        } else if args.static_camera {
            CameraChoice::Static
        } else if let Some(shared) = interactive {
            CameraChoice::Interactive(shared)
        } else {
            if !args.orbit_deg.is_finite() {
                return Err("--orbit-deg must be a number".into());
            }
            CameraChoice::Orbit(args.orbit_deg)
        };
        if args.max_spp == Some(0) {
            return Err("--max-spp must be at least 1".into());
        }
        let max_spp =
            args.max_spp.unwrap_or(if matches!(camera, CameraChoice::Interactive(_)) { DEFAULT_WINDOW_SPP } else { 1 });
        let mut c = Config::new(args.scene.clone(), token);
        c.max_spp = max_spp;
        c.width = args.width;
        c.height = args.height;
        c.tile_size = args.tile_size;
        c.max_depth = args.max_depth;
        c.mode = args.mode;
        c.channel = args.channel;
        c.triangle_test = args.triangle_test;
        c.frames = args.frames;
        c.camera = camera;
        c.pipeline = args.pipeline.max(1);
        c.jobs_per_thread = args.jobs_per_thread.max(1);
        c.policy.lease_timeout = Duration::from_millis(args.lease_ms.max(1));
        c.compression = args.compression;
        c.tree_cache = match (&args.tree_cache, args.no_tree_cache) {
            (_, true) => None,
            (Some(d), false) => Some(d.clone()),
            (None, false) => {
                Some(rtrt_worker::tree_cache::beside(&rtrt_worker::node::scene_store::default_cache_dir()))
            }
        };
        c.allow_unchanged = !args.no_unchanged_tiles;
        c.worker_timeout = Duration::from_millis(args.worker_timeout_ms.max(1));
        c.verify_every = args.verify.then_some(args.verify_every.max(1));
        c.stats_json = args.stats_json.clone();
        c.health_file = args.health_file.clone();
        c.out = args.out.clone();
        c.exr_half = args.exr_half;
        c.aov_dir = args.aov_dir.clone();
        Ok(c)
    }
}
