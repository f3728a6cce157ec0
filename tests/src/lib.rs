//! Shared code of the integration tests in `tests/tests/`, which run the real
//! `rtrt-worker` and `rtrt-master` binaries, as a user would.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The path of a workspace binary built in the same profile as this test,
/// building the workspace's executables and test targets first.
pub fn bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    let exe = std::env::current_exe().expect("the test knows its own path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe.parent().and_then(Path::parent).expect("test binary lives in target/<profile>/deps");
    let path = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    BUILT.get_or_init(|| {
        let release = dir.file_name().is_some_and(|n| n == "release");
        // Every package with its test targets, as the usual test run builds
        // them, so the same feature set: a narrower build (`-p`, or no
        // tests) resolves other features and compiles a second copy of the
        // dependency tree for nothing. `--bins` because `cargo test` builds a
        // package's executables only for that package's own integration
        // tests, and the worker has none.
        let mut c = Command::new(env!("CARGO"));
        c.args(["build", "--workspace", "--bins", "--tests", "--quiet"]);
        if release {
            c.arg("--release");
        }
        let status = c.status().expect("cargo can be run");
        assert!(status.success(), "building the binaries failed");
    });
    path
}

/// A fresh temporary directory under the target folder, removed by the caller if wanted.
pub fn temp_dir(tag: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its own path");
    let base = exe.parent().expect("deps dir").join("rtrt-test-tmp");
    let dir = base.join(format!("{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir can be made");
    dir
}

/// The shared real scenes (`../shared/scenes/scenes.toml` beside the repository),
/// or `None` (tests then skip, saying so).
pub fn shared_manifest() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("RTRT_SHARED_SCENES") {
        let p = PathBuf::from(p).join("scenes.toml");
        return p.exists().then_some(p);
    }
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/scenes/scenes.toml");
    p.exists().then_some(p)
}
