//! The node's options: the command line ([`NodeArgs`]), what [`super::run`]
//! needs ([`NodeConfig`], checked from the arguments), and why it stops
//! with an error ([`NodeError`]).

use std::path::{Path, PathBuf};
use std::time::Duration;

use rtrt_core::TraceMode;

use super::{scene_store, token_file};

/// The default of [`NodeConfig::progress_every`]: a few messages a second
/// at most, enough for a display.
const PROGRESS_EVERY: Duration = Duration::from_millis(250);

/// Command-line options of the network node (`rtrt-worker --master HOST:PORT`).
#[derive(Clone, Debug, clap::Args)]
pub struct NodeArgs {
    /// Master to serve, as HOST:PORT (e.g. 127.0.0.1:7878).
    #[arg(long, value_name = "HOST:PORT")]
    pub master: Option<String>,
    /// Render threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Folder holding a copy of the master's scene files; a scene is used from
    /// here only when its content hash matches the master's.
    #[arg(long, value_name = "DIR")]
    pub scenes_dir: Option<PathBuf>,
    /// Where scene files received from the master are kept, one folder per
    /// content hash, so a restarted node uploads nothing
    /// [default: $XDG_CACHE_HOME/rtrt/scenes or ~/.cache/rtrt/scenes].
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Where built scenes are kept.
    #[command(flatten)]
    pub tree_cache: TreeCacheArgs,
    /// Shared secret proving this node may serve the master (prefer
    /// --token-file, or the RTRT_TOKEN environment variable: arguments are
    /// visible to other users).
    #[arg(long, env = "RTRT_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// File holding the shared secret (one line; a trailing newline is
    /// ignored), e.g. a Docker secret at /run/secrets/NAME: the token then
    /// appears in no command line and no environment listing.
    #[arg(long, value_name = "PATH")]
    pub token_file: Option<PathBuf>,
    /// Trace mode to use regardless of what the master asks (single, auto, ...).
    #[arg(long)]
    pub mode: Option<TraceMode>,
    /// Name shown in the master's statistics [default: HOST-PID].
    #[arg(long)]
    pub name: Option<String>,
    /// Seconds to keep trying to reach the master before giving up.
    #[arg(long, default_value_t = 30.0)]
    pub retry_for: f64,
    /// Seconds without any word from the master (heartbeats included) after
    /// which the connection counts as lost and the node reconnects.
    #[arg(long, default_value_t = 15.0)]
    pub master_timeout: f64,
    /// File rewritten every second while the node is in touch with a master,
    /// for container health checks (`rtrt-worker health PATH`).
    #[arg(long, value_name = "PATH")]
    pub health_file: Option<PathBuf>,
    /// Also accept a master that asks for an unprotected channel (`rtrt-master
    /// --channel plain`, for measuring on a trusted link); by default only an
    /// encrypted or authenticated one is accepted.
    #[arg(long)]
    pub allow_plain_channel: bool,
}

/// Everything [`super::run`] needs; built from [`NodeArgs`] or by tests.
#[derive(Clone, Debug)]
pub struct NodeConfig {
    /// Master address, HOST:PORT.
    pub master: String,
    /// Render threads (at least 1).
    pub threads: usize,
    /// Optional local copy of the master's scene root.
    pub scenes_dir: Option<PathBuf>,
    /// Scene file cache, one folder per content hash.
    pub cache_dir: PathBuf,
    /// Where built scenes are kept ([`crate::tree_cache`]).
    pub tree_cache: TreeCacheDir,
    /// Shared secret for the handshake.
    pub token: String,
    /// Trace mode forced by the node's operator, overriding the master's.
    pub mode: Option<TraceMode>,
    /// Name announced to the master.
    pub name: String,
    /// How long to keep trying to (re)connect before concluding the master is gone.
    pub retry_for: Duration,
    /// Interval of the node's heartbeats.
    pub heartbeat: Duration,
    /// How often a loading node looks at its progress and tells the master
    /// when it changed.
    pub progress_every: Duration,
    /// Silence from the master after which the connection counts as lost.
    pub master_timeout: Duration,
    /// Rewritten at each heartbeat while in touch with a master ([`super::health`]).
    pub health_file: Option<PathBuf>,
    /// Whether a master asking for a plain channel is accepted.
    pub allow_plain_channel: bool,
}

impl NodeConfig {
    /// A configuration with defaults for everything but address and token.
    pub fn new(master: impl Into<String>, token: impl Into<String>) -> Self {
        NodeConfig {
            master: master.into(),
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            scenes_dir: None,
            cache_dir: scene_store::default_cache_dir(),
            tree_cache: TreeCacheDir::InSceneCache,
            token: token.into(),
            mode: None,
            name: default_name(),
            retry_for: Duration::from_secs(30),
            heartbeat: Duration::from_secs(1),
            progress_every: PROGRESS_EVERY,
            master_timeout: Duration::from_secs(15),
            health_file: None,
            allow_plain_channel: false,
        }
    }

    /// Checks and completes `args`.
    pub fn from_args(args: NodeArgs) -> Result<Self, String> {
        let master = args.master.ok_or("--master HOST:PORT is required")?;
        let token = token_file::resolve_token(args.token, args.token_file.as_deref())?
            .ok_or("no token: pass --token-file PATH, set RTRT_TOKEN or pass --token")?;
        let mut c = NodeConfig::new(master, token);
        if let Some(t) = args.threads {
            c.threads = t.max(1);
        }
        c.scenes_dir = args.scenes_dir;
        if let Some(d) = args.cache_dir {
            c.cache_dir = d;
        }
        c.tree_cache = args.tree_cache.choice();
        c.mode = args.mode;
        c.allow_plain_channel = args.allow_plain_channel;
        if let Some(n) = args.name {
            c.name = n;
        }
        if !(args.retry_for.is_finite() && args.retry_for >= 0.0) {
            return Err("--retry-for must be a non-negative number of seconds".into());
        }
        c.retry_for = Duration::from_secs_f64(args.retry_for);
        if !(args.master_timeout.is_finite() && args.master_timeout > 0.0) {
            return Err("--master-timeout must be a positive number of seconds".into());
        }
        c.master_timeout = Duration::from_secs_f64(args.master_timeout);
        c.health_file = args.health_file;
        Ok(c)
    }
}

/// The tree-cache options of the node and of `render`.
#[derive(Clone, Debug, clap::Args)]
pub struct TreeCacheArgs {
    /// Where built scenes (kd-tree, triangle records, shading data) are kept,
    /// one file per scene and build options, so that the next start reads
    /// them instead of building [default: trees/ in the scene cache,
    /// $XDG_CACHE_HOME/rtrt/scenes or ~/.cache/rtrt/scenes].
    #[arg(long, value_name = "DIR", conflicts_with = "no_tree_cache")]
    pub tree_cache: Option<PathBuf>,
    /// Build every scene afresh; keep no built scene on disk.
    #[arg(long)]
    pub no_tree_cache: bool,
}

impl TreeCacheArgs {
    /// What the options ask for.
    pub fn choice(&self) -> TreeCacheDir {
        match (&self.tree_cache, self.no_tree_cache) {
            (_, true) => TreeCacheDir::Off,
            (Some(d), false) => TreeCacheDir::At(d.clone()),
            (None, false) => TreeCacheDir::InSceneCache,
        }
    }
}

/// Where built scenes are kept.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TreeCacheDir {
    /// `trees/` in [`NodeConfig::cache_dir`] (the default).
    InSceneCache,
    /// This folder.
    At(PathBuf),
    /// Nowhere: every scene is built.
    Off,
}

impl TreeCacheDir {
    /// The folder, if there is one, for the scene cache `scene_cache`.
    pub fn resolve(&self, scene_cache: &Path) -> Option<PathBuf> {
        match self {
            TreeCacheDir::InSceneCache => Some(crate::tree_cache::beside(scene_cache)),
            TreeCacheDir::At(d) => Some(d.clone()),
            TreeCacheDir::Off => None,
        }
    }
}

impl NodeConfig {
    /// The tree cache folder, if there is one.
    pub fn tree_dir(&self) -> Option<PathBuf> {
        self.tree_cache.resolve(&self.cache_dir)
    }
}

/// `HOST-PID`, unique per process on a machine and stable across reconnects.
fn default_name() -> String {
    let host = std::fs::read_to_string("/etc/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "worker".into());
    format!("{host}-{}", std::process::id())
}

/// Why [`super::run`] failed.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The master refused this node; retrying would not help.
    #[error("rejected by master: {0}")]
    Rejected(String),
    /// The master could not be reached or joined within the retry time.
    #[error("cannot reach or join the master at {master} (tried for {secs:.0} s): {last}")]
    Unreachable {
        /// The address tried.
        master: String,
        /// Seconds spent trying.
        secs: f64,
        /// The last failure.
        last: String,
    },
    /// This node refused the master: it could not prove the token (a wrong
    /// token here, or not the real master), or asked for a channel this
    /// node does not accept. Retrying would not help.
    #[error("refused the master at {master}: {reason}")]
    RefusedMaster {
        /// The address connected to.
        master: String,
        /// Why.
        reason: String,
    },
    /// Local setup failed (e.g. the render pool could not start).
    #[error("{0}")]
    Setup(String),
}
