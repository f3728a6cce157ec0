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
    for word in ["PNG (.png)", "JPEG", "PPM (.ppm)", "OpenEXR (.exr", "--spp <N>"] {
        assert!(render.contains(word), "render --help names {word}:\n{render}");
    }
    let bench = help(&["bench"]);
    assert!(bench.contains("--spp <N>") && bench.contains("accumulated samples"), "{bench}");
}
