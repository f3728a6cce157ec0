//! `rtrt-master`: parse the command line, start local workers and the
//! window, and call [`rtrt_master::run`].

use std::process::ExitCode;
use std::sync::{Arc, Mutex};

use clap::Parser;
use rtrt_master::display::{Display, DisplayOptions};
use rtrt_master::local_workers::{spawn_in_process, worker_binary, LocalSpec, LocalWorkers};
use rtrt_master::{Args, Config};
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

fn main() -> ExitCode {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .init();
    match real_main(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rtrt-master: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Frames a headless master on local workers renders when `--frames` is not given.
const HEADLESS_DEFAULT_FRAMES: u64 = 300;

fn real_main(args: Args) -> anyhow::Result<()> {
    rtrt_worker::image_size::check(args.width, args.height, args.max_pixels).map_err(anyhow::Error::msg)?;
    let local = args.local_workers.unwrap_or(if args.listen.is_some() { 0 } else { 2 });
    let given = rtrt_worker::node::token_file::resolve_token(args.token.clone(), args.token_file.as_deref())
        .map_err(anyhow::Error::msg)?;
    let token = match given {
        Some(t) => t,
        None => {
            let t = rtrt_proto::auth::random_token();
            if args.listen.is_some() {
                // Remote workers need it; local ones get it through their environment.
                eprintln!("rtrt-master: worker token (give it to the workers with --token-file or RTRT_TOKEN): {t}");
            }
            t
        }
    };
    let listen = args.listen.unwrap_or_else(|| "127.0.0.1:0".parse().expect("a valid address"));
    if !listen.ip().is_loopback() {
        if let Some(why) = rtrt_proto::auth::weak_token(&token) {
            if !args.allow_weak_token {
                anyhow::bail!(
                    "the token is too weak for --listen {listen}, which other machines can reach: {why}; \
                     leave RTRT_TOKEN unset to have a strong one generated, or pass --allow-weak-token"
                );
            }
            warn!("the token is weak ({why}), and --listen {listen} is reachable from other machines");
        }
    }
    let std_listener =
        std::net::TcpListener::bind(listen).map_err(|e| anyhow::anyhow!("cannot listen on {listen}: {e}"))?;
    std_listener.set_nonblocking(true)?;
    let addr = std_listener.local_addr()?;
    info!(%addr, "listening for workers");

    // The window, when there is a display and it was not declined.
    let scene_info = rtrt_master::SharedSceneInfo::default();
    let mut display = if args.headless {
        None
    } else {
        let opts = DisplayOptions {
            max_spp: 1,
            settings: format!(
                "scene {}\nsize {}x{}\nmax depth {}\ntriangle test {}\nmode {}",
                args.scene, args.width, args.height, args.max_depth, args.triangle_test, args.mode
            ),
            record_path: args.record_path.clone(),
            screenshot_dir: args.screenshot_dir.clone(),
            scene_info: scene_info.clone(),
        };
        match Display::open(args.width, args.height, opts) {
            Ok(d) => Some(d),
            Err(e) => {
                info!("running headless: {e}");
                None
            }
        }
    };
    let shared_camera = display.as_ref().map(|_| Arc::new(Mutex::new(None)));
    let mut config = Config::from_args(&args, token.clone(), shared_camera.clone()).map_err(anyhow::Error::msg)?;
    if let Some(d) = display.as_mut() {
        d.set_max_spp(config.max_spp);
        config.scene_info = Some(scene_info);
    }
    // Headless on local workers only (the main job on a machine without a
    // display): a walkthrough of HEADLESS_DEFAULT_FRAMES frames, then exit.
    if display.is_none() && config.frames.is_none() && args.listen.is_none() {
        info!(frames = HEADLESS_DEFAULT_FRAMES, "headless without --frames: rendering a fixed walkthrough");
        config.frames = Some(HEADLESS_DEFAULT_FRAMES);
    }
    let (frame_rx, rates_rx) = if display.is_some() {
        let (ftx, frx) = std::sync::mpsc::channel();
        let (rtx, rrx) = std::sync::mpsc::channel();
        config.frame_sink = Some(ftx);
        config.rates_sink = Some(rtx);
        (Some(frx), Some(rrx))
    } else {
        (None, None)
    };

    // Local workers, spawned from the main thread (see local_workers).
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let scenes_dir = rtrt_scenes::Spec::parse(&args.scene).ok().and_then(|s| match s {
        rtrt_scenes::Spec::Manifest { path, .. } | rtrt_scenes::Spec::Obj(path) => {
            path.canonicalize().ok()?.parent().map(|p| p.to_path_buf())
        }
        rtrt_scenes::Spec::Builtin(_) => None,
    });
    let spec = LocalSpec {
        count: local,
        threads: args.worker_threads.unwrap_or((cores / local.max(1)).max(1)),
        modes: args.local_worker_modes.clone(),
        master: addr,
        token: token.clone(),
        scenes_dir,
        plain_channel: args.channel == rtrt_proto::ChannelMode::Plain,
    };
    let mut in_process = false;
    let _workers = if local > 0 {
        match worker_binary() {
            Ok(bin) => Some(std::sync::Arc::new(std::sync::Mutex::new(
                LocalWorkers::spawn(&bin, &spec).map_err(anyhow::Error::msg)?,
            ))),
            Err(e) => {
                info!("{e}; running the {local} local workers in this process instead");
                in_process = true;
                None
            }
        }
    } else {
        None
    };

    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().thread_name("rtrt-master").build()?;
    let shutdown = CancellationToken::new();
    let on_signal = shutdown.clone();
    runtime.spawn(async move {
        let which = stop_signal().await;
        info!("{which}: stopping");
        on_signal.cancel();
    });
    let workers_stop = CancellationToken::new();
    let in_process_workers = if in_process {
        let _guard = runtime.enter();
        spawn_in_process(&spec, &workers_stop)
    } else {
        Vec::new()
    };
    let headless = display.is_none();
    let run_shutdown = shutdown.clone();
    let handle = runtime.spawn(async move {
        let listener = tokio::net::TcpListener::from_std(std_listener)?;
        rtrt_master::run(config, listener, run_shutdown).await
    });
    if let (Some(display), Some(frx), Some(rrx)) = (display, frame_rx, rates_rx) {
        if display.run(frx, rrx, shared_camera) {
            shutdown.cancel();
        }
    }
    // Local worker processes that all die (a broken or stale binary, a crash)
    // would leave a master without workers waiting forever: stop with an error.
    let all_local_died = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    if let (Some(w), None) = (&_workers, &args.listen) {
        // A weak handle: the main thread's drop must still kill and reap the workers.
        let (w, stop, flag) = (std::sync::Arc::downgrade(w), shutdown.clone(), all_local_died.clone());
        std::thread::spawn(move || {
            while !stop.is_cancelled() {
                std::thread::sleep(std::time::Duration::from_millis(200));
                let Some(w) = w.upgrade() else { return };
                let mut w = w.lock().unwrap_or_else(|e| e.into_inner());
                let exited = w.exited();
                // After a stop (window closed, signal, frames done) the workers
                // are dismissed and exit: that is no failure. A run whose frames
                // are all done is told apart by its summary below.
                if exited.len() == w.len() && !stop.is_cancelled() {
                    for (pid, status) in exited {
                        tracing::error!(pid, %status, "local worker exited");
                    }
                    flag.store(true, std::sync::atomic::Ordering::SeqCst);
                    stop.cancel();
                }
            }
        });
    }
    let summary = runtime.block_on(handle);
    workers_stop.cancel();
    let frames_done = matches!(&summary, Ok(Ok(s)) if s.all_frames_done);
    if all_local_died.load(std::sync::atomic::Ordering::SeqCst) && !frames_done {
        anyhow::bail!("all {local} local workers exited; see the log above (is the rtrt-worker binary current?)");
    }
    for w in in_process_workers {
        let _ = runtime.block_on(w);
    }
    let summary = summary??;
    info!(frames = summary.frames, "done");
    if headless {
        print!("{}", rtrt_master::stats::summary_text(&summary.stats));
    }
    if summary.stats["verify_mismatches"].as_u64().unwrap_or(0) > 0 {
        warn!("verification found mismatching tiles");
    }
    Ok(())
}

/// Waits for Ctrl-C (SIGINT) or SIGTERM, the signal `docker stop` and
/// service managers send, and names the one that came. A master that is PID 1
/// in a container gets no default action for SIGTERM, so it must handle it to
/// write its statistics and stop its workers.
async fn stop_signal() -> &'static str {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => tokio::select! {
                _ = tokio::signal::ctrl_c() => "Ctrl-C",
                _ = term.recv() => "SIGTERM",
            },
            Err(_) => tokio::signal::ctrl_c().await.map_or("signal error", |_| "Ctrl-C"),
        }
    }
    #[cfg(not(unix))]
    {
        tokio::signal::ctrl_c().await.map_or("signal error", |_| "Ctrl-C")
    }
}
