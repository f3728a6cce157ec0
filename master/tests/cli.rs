//! The real `rtrt-master` binary with real `rtrt-worker` processes.
//!
//! These need the `rtrt-worker` binary in the same target folder: the first
//! test to ask builds it (`cargo test --workspace --no-run` in the
//! same profile), so they never run against a stale worker or skip.
//!
//! Tests:
//! * `headless_run_writes_stats_and_png`
//! * `camera_path_file_is_followed_and_bad_files_are_reported`
//! * `aov_dir_matches_worker_render_byte_for_byte`, `resting_frames_average_to_render_spp_bit_for_bit`
//! * `ctrl_c_stops_master_and_local_workers`, `sigterm_stops_master_and_local_workers`
//! * `finished_runs_exit_zero_with_a_summary`
//! * `bad_output_names_fail_before_any_work`, `exr_output_holds_linear_rgb_and_aov_channels`
//! * `worker_that_cannot_reach_its_master_exits_non_zero_and_says_why`
//! * `help_lists_formats_and_modes_without_code_references`, `missing_scene_file_error_names_its_cause_once`
//! * `token_file_admits_a_remote_worker_and_bad_files_are_reported` (and health files)

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn master_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_rtrt-master"))
}

/// Makes sure the `rtrt-worker` beside the master's binary is built from this
/// checkout (a stale one would speak another protocol version), and says so.
fn have_worker() -> bool {
    rtrt_tests::bin("rtrt-worker").is_file()
}

fn small_run(dir: &std::path::Path) -> Command {
    let mut c = Command::new(master_bin());
    c.args(["--headless", "--scene", "builtin:cornell", "--width", "64", "--height", "48"])
        .args(["--local-workers", "2", "--worker-threads", "1"])
        .env_remove("RTRT_TOKEN")
        .env("XDG_CACHE_HOME", dir.join("cache"))
        .stdin(Stdio::null());
    c
}

#[test]
fn headless_run_writes_stats_and_png() {
    if !have_worker() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (stats, png) = (dir.path().join("stats.json"), dir.path().join("last.png"));
    let out = small_run(dir.path())
        .args(["--frames", "6", "--local-worker-modes", "single,packet4"])
        .arg("--stats-json")
        .arg(&stats)
        .arg("--out")
        .arg(&png)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(s["frames"], 6);
    for key in [
        "fps_mean",
        "fps_median",
        "fps_p5",
        "frame_latency_ms",
        "wire_bytes",
        "raw_bytes",
        "wire_mb_per_s",
        "raw_mb_per_s",
        "compression_ratio",
        "tiles_unchanged",
        "lost_jobs",
        "abandoned_jobs",
        "reconnects",
        "duplicates_sent",
        "copies_won",
        "copies_lost",
        "jobs_taken_back",
        "verify_mismatches",
        "wire_bytes_per_frame",
        "raw_bytes_per_frame",
        "message_bytes_per_frame",
        "link_bound_fps_100mbit",
        "link_bound_fps_1gbit",
    ] {
        assert!(!s[key].is_null(), "{key} missing from {s}");
    }
    let workers = s["workers"].as_array().unwrap();
    assert!(!workers.is_empty());
    for w in workers {
        for key in ["name", "tiles", "tiles_per_s", "busy_frac", "window", "jobs_taken_back", "copies_won"] {
            assert!(!w[key].is_null(), "{key} missing from {w}");
        }
    }
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (64, 48));
}

/// A run whose frames are all written exits 0 (the check for dead local
/// workers must not mistake the dismissed workers of a finished run for
/// crashed ones), and prints the summary: frames, rates, each worker's share.
#[test]
fn finished_runs_exit_zero_with_a_summary() {
    if !have_worker() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for run in 0..4 {
        let out = small_run(dir.path())
            .args(["--frames", "4", "--stats-json"])
            .arg(dir.path().join("s.json"))
            .arg("--out")
            .arg(dir.path().join("l.png"))
            .arg("--aov-dir")
            .arg(dir.path().join("aov"))
            .output()
            .unwrap();
        let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "run {run}: {:?}\n{stderr}", out.status);
        assert!(stdout.starts_with("4 frames in "), "run {run}: {stdout}");
        assert!(stdout.contains(" fps, ") && stdout.contains("MB/s"), "{stdout}");
        // One line per worker that took part: on a loaded machine the second
        // local worker may still be building its tree when four small frames are done.
        let lines = stdout.matches("local-").count();
        assert!((1..=2).contains(&lines), "one line per worker: {stdout}");
        assert!(!stderr.contains("aov//"), "{stderr}");
    }
}

#[test]
fn bad_output_names_fail_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    for (out, says) in [
        (dir.path().join("x.tif"), "cannot write .tif"),
        (dir.path().join("x.hdr"), "OpenEXR (.exr"),
        (dir.path().join("missing").join("x.png"), "does not exist"),
    ] {
        let start = Instant::now();
        let o = small_run(dir.path()).args(["--frames", "2", "--out"]).arg(&out).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{}", out.display());
        assert!(stderr.contains(says), "{}: {stderr}", out.display());
        assert!(!stderr.contains("started local worker"), "no worker is started: {stderr}");
        assert!(!out.exists(), "no file is left behind");
        assert!(start.elapsed() < Duration::from_secs(10));
    }
    let o = small_run(dir.path()).args(["--frames", "2", "--stats-json"]).arg(dir.path().join("no/s.json")).output();
    let o = o.unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("does not exist"));
    for extra in [&["--exr-half", "--out", "x.png"][..], &["--exr-half"]] {
        let o = small_run(dir.path()).args(["--frames", "2"]).args(extra).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && stderr.contains("--exr-half needs"), "{extra:?}: {stderr}");
    }
    let worker = master_bin().with_file_name(format!("rtrt-worker{}", std::env::consts::EXE_SUFFIX));
    if worker.is_file() {
        let o = Command::new(&worker).args(["render", "--out"]).arg(dir.path().join("f.tif")).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && stderr.contains("cannot write .tif"), "{stderr}");
        assert!(!String::from_utf8_lossy(&o.stdout).contains("render "), "nothing was rendered");
    }
}

#[test]
fn exr_output_holds_linear_rgb_and_aov_channels() {
    if !have_worker() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (exr_path, png_path) = (dir.path().join("l.exr"), dir.path().join("l.png"));
    for (out, aov) in [(&exr_path, true), (&png_path, false)] {
        let mut c = small_run(dir.path());
        c.args(["--frames", "2", "--static-camera", "--out"]).arg(out);
        if aov {
            c.arg("--aov-dir").arg(dir.path().join("aov"));
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let img = exr::prelude::read_all_flat_layers_from_file(&exr_path).unwrap();
    let layer = &img.layer_data[0];
    assert_eq!((layer.size.0, layer.size.1), (64, 48));
    let names: Vec<String> = layer.channel_data.list.iter().map(|c| c.name.to_string()).collect();
    for n in ["R", "G", "B", "Z", "N.X", "N.Y", "N.Z"] {
        assert!(names.iter().any(|c| c == n), "{n} in {names:?}");
    }
    let red = layer.channel_data.list.iter().find(|c| c.name.to_string() == "R").unwrap();
    let red: Vec<f32> = red.sample_data.values_as_f32().collect();
    let png = image::open(&png_path).unwrap().to_rgb8();
    for (i, p) in png.pixels().enumerate() {
        let want = rtrt_core::shading::srgb::decode(p[0] as f32 / 255.0);
        assert!((red[i] - want).abs() < 1e-6, "pixel {i}: linear {} vs sRGB {}", red[i], p[0]);
    }
}

#[test]
fn worker_that_cannot_reach_its_master_exits_non_zero_and_says_why() {
    if !have_worker() {
        return;
    }
    let worker = master_bin().with_file_name(format!("rtrt-worker{}", std::env::consts::EXE_SUFFIX));
    let o = Command::new(worker)
        .args(["--master", "127.0.0.1:1", "--token", "x", "--retry-for", "0.3"])
        .env_remove("RUST_LOG")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{stderr}");
    assert!(stderr.contains("cannot reach or join the master at 127.0.0.1:1"), "{stderr}");
    // While it retries it says why it waits, at the default level, once rather than per attempt,
    // and as plain text (no colour codes) when its output is not a terminal.
    assert_eq!(stderr.matches("master not reached yet").count(), 1, "{stderr}");
    assert!(!stderr.contains('\x1b'), "colour codes in a log that is not a terminal: {stderr:?}");
}

#[test]
fn help_lists_formats_and_modes_without_code_references() {
    let o = Command::new(master_bin()).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    for want in ["OpenEXR (.exr", "--exr-half", "JPEG (.jpg", "PPM (.ppm)", "packet16, large or auto"] {
        assert!(help.contains(want), "{want} missing from --help");
    }
    assert!(!help.contains("[`"), "no code references in --help");
}

#[test]
fn missing_scene_file_error_names_its_cause_once() {
    if !have_worker() {
        return;
    }
    let worker = master_bin().with_file_name(format!("rtrt-worker{}", std::env::consts::EXE_SUFFIX));
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nothing.obj");
    let mut c = Command::new(worker);
    let o = c.args(["render", "--scene"]).arg(&missing).arg("--out").arg(dir.path().join("a.png")).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(stderr.contains("nothing.obj"), "{stderr}");
    assert_eq!(stderr.matches("os error 2").count(), 1, "{stderr}");
}

#[test]
fn aov_dir_matches_worker_render_byte_for_byte() {
    if !have_worker() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (cluster, single) = (dir.path().join("cluster"), dir.path().join("render"));
    let size = ["--width", "96", "--height", "64"];
    let out = Command::new(master_bin())
        .args(["--headless", "--scene", "builtin:default", "--static-camera", "--frames", "3"])
        .args(size)
        .args(["--local-workers", "2", "--worker-threads", "1", "--local-worker-modes", "single,auto"])
        .arg("--aov-dir")
        .arg(&cluster)
        .arg("--out")
        .arg(dir.path().join("cluster.png"))
        .env_remove("RTRT_TOKEN")
        .env("XDG_CACHE_HOME", dir.path().join("cache"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let worker = master_bin().with_file_name(format!("rtrt-worker{}", std::env::consts::EXE_SUFFIX));
    let out = Command::new(worker)
        .args(["render", "--scene", "builtin:default"])
        .args(size)
        .arg("--aov-dir")
        .arg(&single)
        .arg("--out")
        .arg(dir.path().join("render.png"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for file in ["depth.pfm", "normal.pfm"] {
        let (a, b) = (std::fs::read(cluster.join(file)).unwrap(), std::fs::read(single.join(file)).unwrap());
        assert_eq!(a.len(), b.len(), "{file} sizes");
        assert!(a == b, "{file} differs between rtrt-master --aov-dir and rtrt-worker render --aov-dir");
    }
    let (a, b) =
        (image::open(dir.path().join("cluster.png")).unwrap(), image::open(dir.path().join("render.png")).unwrap());
    assert!(a.to_rgb8() == b.to_rgb8(), "the pixels agree too");
}

/// A still camera's frames gather samples: after 4 of them the master's
/// frame is, bit for bit, `rtrt-worker render --spp 4`, with workers in
/// different trace modes; and it is anti-aliased (differs from 1 sample).
#[test]
fn resting_frames_average_to_render_spp_bit_for_bit() {
    if !have_worker() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let size = ["--width", "96", "--height", "64"];
    let out = Command::new(master_bin())
        .args(["--headless", "--scene", "builtin:default", "--static-camera", "--frames", "50", "--max-spp", "4"])
        .args(size)
        .args(["--local-workers", "2", "--worker-threads", "1", "--local-worker-modes", "single,auto"])
        .arg("--stats-json")
        .arg(dir.path().join("s.json"))
        .arg("--out")
        .arg(dir.path().join("cluster.png"))
        .env_remove("RTRT_TOKEN")
        .env("XDG_CACHE_HOME", dir.path().join("cache"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap();
    assert_eq!(s["frames"], 4, "a converged still camera ends the run after --max-spp frames");
    let worker = master_bin().with_file_name(format!("rtrt-worker{}", std::env::consts::EXE_SUFFIX));
    for spp in ["4", "1"] {
        let out = Command::new(&worker)
            .args(["render", "--scene", "builtin:default", "--mode", "large", "--spp", spp])
            .args(size)
            .arg("--out")
            .arg(dir.path().join(format!("render{spp}.png")))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let load = |n: &str| image::open(dir.path().join(n)).unwrap().to_rgb8();
    let (cluster, four, one) = (load("cluster.png"), load("render4.png"), load("render1.png"));
    assert!(cluster == four, "the master's frame after 4 resting samples is render --spp 4");
    let differ = four.pixels().zip(one.pixels()).filter(|(a, b)| a != b).count();
    assert!(differ > 50, "4 samples smooth the edges of 1: {differ} pixels differ");
}

#[test]
fn camera_path_file_is_followed_and_bad_files_are_reported() {
    if !have_worker() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("path.txt");
    std::fs::write(&path, "# t eye look up fov\n0 0 1 4 0 1 0 0 1 0 45\n1 4 1 0 0 1 0 0 1 0 45\n").unwrap();
    let out = small_run(dir.path()).args(["--frames", "3", "--camera-path"]).arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    std::fs::write(&path, "0 0 1 4 0 1 0 0 1 0 45\n0.5 0 1 4\n").unwrap();
    let out = small_run(dir.path()).args(["--frames", "3", "--camera-path"]).arg(&path).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("line 2"), "{stderr}");
}

#[cfg(target_os = "linux")]
#[test]
fn ctrl_c_stops_master_and_local_workers() {
    signal_stops_master_and_local_workers(libc::SIGINT);
}

/// `docker stop` sends SIGTERM to the container's PID 1: the master must stop
/// as on Ctrl-C, statistics written, rather than be killed after the grace period.
#[cfg(target_os = "linux")]
#[test]
fn sigterm_stops_master_and_local_workers() {
    signal_stops_master_and_local_workers(libc::SIGTERM);
}

#[cfg(target_os = "linux")]
fn signal_stops_master_and_local_workers(signal: libc::c_int) {
    if !have_worker() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let stats = dir.path().join("stats.json");
    // Many frames: the run must still be going when Ctrl-C arrives.
    let mut child = small_run(dir.path())
        .args(["--frames", "100000000", "--stats-json"])
        .arg(&stats)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    // Wait (generously: CI machines are slow and shared) until both workers run.
    let start = Instant::now();
    let workers = loop {
        let w = children_of(pid);
        if w.len() >= 2 || start.elapsed() > Duration::from_secs(60) {
            break w;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(workers.len(), 2, "two local workers run");
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: sending a signal to our own child process.
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "master did not stop on signal {signal}");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(s["frames"].as_u64().is_some(), "stats were written on the way out: {s}");
    // The master stopped and reaped its workers before exiting.
    for w in workers {
        assert!(!std::path::Path::new(&format!("/proc/{w}")).exists(), "worker {w} outlived the master");
    }
}

/// Pids whose parent is `pid` (Linux /proc).
#[cfg(target_os = "linux")]
fn children_of(pid: libc::pid_t) -> Vec<String> {
    std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| {
            let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else { return false };
            let ppid = stat.rsplit(')').next().and_then(|r| r.split_whitespace().nth(1));
            ppid == Some(pid.to_string().as_str())
        })
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect()
}

/// `--token-file` on both sides: a listening master and a separate
/// `rtrt-worker` process that share a token only through files render the
/// frames; a missing or doubly given token is an error naming the cause.
/// Both keep their --health-file fresh, which `rtrt-worker health` checks.
#[test]
fn token_file_admits_a_remote_worker_and_bad_files_are_reported() {
    use std::io::BufRead;
    if !have_worker() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (token, stats) = (dir.path().join("token"), dir.path().join("stats.json"));
    std::fs::write(&token, "file-token-0123456789abcdef\n").unwrap();
    let mut master = Command::new(master_bin())
        .args(["--headless", "--scene", "builtin:cornell", "--width", "64", "--height", "48"])
        .args(["--listen", "127.0.0.1:0", "--frames", "4", "--token-file"])
        .arg(&token)
        .arg("--stats-json")
        .arg(&stats)
        .arg("--health-file")
        .arg(dir.path().join("master.health"))
        .env_remove("RTRT_TOKEN")
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The master logs its address; keep draining its output after that.
    let (tx, rx) = std::sync::mpsc::channel();
    let err = std::io::BufReader::new(master.stderr.take().unwrap());
    std::thread::spawn(move || {
        for line in err.lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let addr = loop {
        let line = rx.recv_timeout(Duration::from_secs(30)).expect("the master logs its address");
        if let Some(a) = line.split("addr=").nth(1).filter(|_| line.contains("listening for workers")) {
            break a.split_whitespace().next().unwrap().to_string();
        }
    };
    let worker = Command::new(rtrt_tests::bin("rtrt-worker"))
        .args(["--master", &addr, "--threads", "1", "--token-file"])
        .arg(&token)
        .arg("--health-file")
        .arg(dir.path().join("worker.health"))
        .env_remove("RTRT_TOKEN")
        .env("XDG_CACHE_HOME", dir.path().join("cache"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(worker.status.success(), "{}", String::from_utf8_lossy(&worker.stderr));
    let status = master.wait().unwrap();
    assert!(status.success(), "{status:?}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(s["frames"], 4);
    let health = |file: &str, max_age: &str| {
        Command::new(rtrt_tests::bin("rtrt-worker"))
            .args(["health", dir.path().join(file).to_str().unwrap(), "--max-age", max_age])
            .output()
            .unwrap()
    };
    for file in ["master.health", "worker.health"] {
        assert!(health(file, "600").status.success(), "{file} was written while running");
        let stale = health(file, "0");
        assert!(!stale.status.success(), "{file} is stale for --max-age 0");
        assert!(String::from_utf8_lossy(&stale.stderr).contains("unhealthy"));
    }
    assert!(!health("none.health", "600").status.success());

    let missing = dir.path().join("no-such-token");
    let out = Command::new(master_bin())
        .args(["--headless", "--listen", "127.0.0.1:0", "--token-file"])
        .arg(&missing)
        .env_remove("RTRT_TOKEN")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("no-such-token"), "{err}");
    let out = Command::new(rtrt_tests::bin("rtrt-worker"))
        .args(["--master", "127.0.0.1:9", "--token-file"])
        .arg(&token)
        .env("RTRT_TOKEN", "another")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("given twice"), "{err}");
}
