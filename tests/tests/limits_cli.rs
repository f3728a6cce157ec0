//! Sizes the machine cannot hold are refused up front by the real binaries,
//! with an error naming the flag, instead of aborting in an allocation.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rtrt_tests::bin;

/// Runs `cmd`, which must fail quickly with exit status 1 and mention
/// `--max-pixels` without panicking or aborting.
fn refused_up_front(mut cmd: Command) {
    let t = Instant::now();
    let out = cmd.stdin(Stdio::null()).env_remove("RTRT_TOKEN").output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "a clean failure, not an abort: {err}");
    assert!(err.contains("--max-pixels") && err.contains("100000x100000"), "{err}");
    assert!(!err.contains("panicked") && !err.contains("memory allocation"), "{err}");
    assert!(t.elapsed() < Duration::from_secs(10), "checked before any work");
}

#[test]
fn a_huge_image_is_refused_before_any_work() {
    let huge = ["--width", "100000", "--height", "100000"];
    let dir = rtrt_tests::temp_dir("limits");
    for sub in ["render", "bench"] {
        let mut c = Command::new(bin("rtrt-worker"));
        c.arg(sub).args(huge);
        if sub == "render" {
            c.arg("--out").arg(dir.join("never.png"));
        }
        refused_up_front(c);
    }
    // The master, with and without a listening socket (before, it failed
    // only once its first worker was ready).
    for listen in [None, Some("127.0.0.1:0")] {
        let mut c = Command::new(bin("rtrt-master"));
        c.args(["--headless", "--local-workers", "0", "--scene", "builtin:cornell"]).args(huge);
        if let Some(l) = listen {
            c.args(["--listen", l]);
        }
        refused_up_front(c);
    }
    // The limit can be raised (here just past a small image, to stay quick).
    let out = Command::new(bin("rtrt-worker"))
        .args(["render", "--scene", "builtin:cornell", "--width", "16", "--height", "16", "--max-pixels", "255"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let out = Command::new(bin("rtrt-worker"))
        .args(["render", "--scene", "builtin:cornell", "--width", "16", "--height", "16", "--max-pixels", "256"])
        .args(["--out", dir.join("small.png").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_weak_token_is_refused_when_other_machines_can_connect() {
    let out = Command::new(bin("rtrt-master"))
        .args(["--headless", "--local-workers", "0", "--listen", "0.0.0.0:0", "--scene", "builtin:cornell"])
        .env("RTRT_TOKEN", "a")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("too weak") && err.contains("--allow-weak-token"), "{err}");
}
