//! The `rtrt-worker` binary's `--help` names what its commands take. (Being
//! an integration test of this package, it also makes `cargo test` build
//! the binary that the workspace's command-line tests run.)

use std::process::Command;

fn help(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_rtrt-worker")).args(args).arg("--help").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn render_and_bench_help_name_their_formats_and_sample_counts() {
    let render = help(&["render"]);
    for word in ["PNG (.png)", "JPEG", "PPM (.ppm)", "OpenEXR (.exr", "--exr-half", "--spp <N>"] {
        assert!(render.contains(word), "render --help names {word}:\n{render}");
    }
    let bench = help(&["bench"]);
    assert!(bench.contains("--spp <N>") && bench.contains("accumulated samples"), "{bench}");
}

#[test]
fn half_floats_for_anything_but_exr_are_refused_before_any_work() {
    let dir = std::env::temp_dir().join(format!("rtrt-help-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("a.png");
    let out = Command::new(env!("CARGO_BIN_EXE_rtrt-worker"))
        .args(["render", "--scene", "no/such/scene.obj", "--exr-half", "--out"])
        .arg(&png)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--exr-half needs an OpenEXR output"), "{err}");
    assert!(!err.contains("no/such/scene.obj"), "refused before the scene is read: {err}");
    assert!(!png.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
