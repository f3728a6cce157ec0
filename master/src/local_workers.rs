//! Worker processes on this machine (`--local-workers N`).
//!
//! The `rtrt-worker` binary is looked for next to the running executable
//! (override with `RTRT_WORKER_BIN`). Each child gets the token through its
//! environment (not its arguments, which other users can read). They are
//! stopped three ways: [`LocalWorkers`] kills and reaps them when dropped
//! (normal exit, error, Ctrl-C, panic unwinding); on Linux each child also
//! asks the kernel for `SIGTERM` when the master dies (`PR_SET_PDEATHSIG`),
//! which covers a master killed outright. Spawn them from the main thread: the
//! death signal follows the thread that forked.
//!
//! Where there is no worker binary (e.g. `cargo run -p rtrt-master` on a fresh
//! clone builds only the master), [`spawn_in_process`] runs the same node code
//! as tasks of the master's runtime instead; they render on their own rayon
//! pools and stop with the run.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use rtrt_core::TraceMode;
use rtrt_worker::node::{self, NodeConfig};
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

/// How to start the local workers.
#[derive(Clone, Debug)]
pub struct LocalSpec {
    /// Worker processes to start.
    pub count: usize,
    /// Render threads of each worker process.
    pub threads: usize,
    /// Mode per worker (index i applies to worker i; missing: the master's mode).
    pub modes: Vec<TraceMode>,
    /// Where the workers connect (the master's listening address).
    pub master: SocketAddr,
    /// The shared secret.
    pub token: String,
    /// The scene root, so workers read file scenes in place instead of copying them.
    pub scenes_dir: Option<PathBuf>,
    /// Whether the master asks for a plain channel, which workers must be told to accept.
    pub plain_channel: bool,
}

/// The running children; dropping this stops them.
#[derive(Debug)]
pub struct LocalWorkers {
    /// The child processes.
    children: Vec<Child>,
}

/// The worker binary: `RTRT_WORKER_BIN`, else `rtrt-worker` beside this executable.
pub fn worker_binary() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("RTRT_WORKER_BIN").filter(|p| !p.is_empty()) {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this executable: {e}"))?;
    let dir = exe.parent().ok_or("this executable has no folder")?;
    let name = format!("rtrt-worker{}", std::env::consts::EXE_SUFFIX);
    let candidates = [dir.join(&name), dir.parent().map(|d| d.join(&name)).unwrap_or_default()];
    candidates
        .into_iter()
        .find(|p| p.is_file())
        .ok_or_else(|| format!("no {name} next to {} (build it, or set RTRT_WORKER_BIN)", exe.display()))
}

impl LocalWorkers {
    /// Starts `spec.count` workers of `binary`.
    pub fn spawn(binary: &Path, spec: &LocalSpec) -> Result<Self, String> {
        let mut workers = LocalWorkers { children: Vec::with_capacity(spec.count) };
        for i in 0..spec.count {
            let mut cmd = Command::new(binary);
            cmd.arg("--master")
                .arg(spec.master.to_string())
                .arg("--threads")
                .arg(spec.threads.max(1).to_string())
                .arg("--name")
                .arg(format!("local-{i}"))
                .arg("--retry-for")
                .arg("5")
                .env("RTRT_TOKEN", &spec.token)
                .stdin(Stdio::null());
            if let Some(mode) = spec.modes.get(i) {
                cmd.arg("--mode").arg(mode.to_string());
            }
            if let Some(dir) = &spec.scenes_dir {
                cmd.arg("--scenes-dir").arg(dir);
            }
            if spec.plain_channel {
                cmd.arg("--allow-plain-channel");
            }
            die_with_parent(&mut cmd);
            // On error `workers` drops and stops the ones already started.
            let child = cmd.spawn().map_err(|e| format!("cannot start {}: {e}", binary.display()))?;
            info!(pid = child.id(), "started local worker {i}");
            workers.children.push(child);
        }
        Ok(workers)
    }

    /// How many worker processes were started.
    pub fn len(&self) -> usize {
        self.children.len()
    }

    /// Whether no worker process was started.
    pub fn is_empty(&self) -> bool {
        self.children.is_empty()
    }

    /// Local workers that have exited so far, with their status.
    pub fn exited(&mut self) -> Vec<(u32, std::process::ExitStatus)> {
        self.children.iter_mut().filter_map(|c| Some((c.id(), c.try_wait().ok()??))).collect()
    }
}

impl Drop for LocalWorkers {
    fn drop(&mut self) {
        for child in &mut self.children {
            if let Ok(None) = child.try_wait() {
                if let Err(e) = child.kill() {
                    warn!(pid = child.id(), "cannot stop local worker: {e}");
                }
            }
            let _ = child.wait();
        }
    }
}

/// Runs `spec.count` workers as tasks on the current tokio runtime until
/// `stop` fires or the master dismisses them.
pub fn spawn_in_process(spec: &LocalSpec, stop: &CancellationToken) -> Vec<tokio::task::JoinHandle<()>> {
    (0..spec.count)
        .map(|i| {
            let mut c = NodeConfig::new(spec.master.to_string(), spec.token.clone());
            c.threads = spec.threads.max(1);
            c.name = format!("local-{i}");
            c.mode = spec.modes.get(i).copied();
            c.scenes_dir = spec.scenes_dir.clone();
            c.allow_plain_channel = spec.plain_channel;
            c.retry_for = std::time::Duration::from_secs(5);
            let stop = stop.clone();
            tokio::spawn(async move {
                if let Err(e) = node::run(c, stop).await {
                    warn!("in-process worker {i} failed: {e}");
                }
            })
        })
        .collect()
}

/// Asks the kernel to send the child SIGTERM when this thread's process dies.
#[cfg(target_os = "linux")]
fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the forked child before exec and only makes
    // async-signal-safe system calls (prctl, getppid) and allocates only on
    // the error path, right before the child exits.
    let parent = std::process::id();
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent may have died before prctl took effect.
            if libc::getppid() as u32 != parent {
                return Err(std::io::Error::other("parent already gone"));
            }
            Ok(())
        });
    }
}

/// Elsewhere, dropping [`LocalWorkers`] is the only guard.
#[cfg(not(target_os = "linux"))]
fn die_with_parent(_cmd: &mut Command) {}
