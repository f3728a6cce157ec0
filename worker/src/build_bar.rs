//! The kd-tree build's progress on a terminal: `render` shows a bar while a
//! big scene builds; logs and pipes see nothing.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use rtrt_core::{BuildOptions, BuildProgress, PreparedScene, SceneDesc, SceneError};

/// Scenes smaller than this build too fast for a bar to be more than flicker.
const BAR_MIN_TRIANGLES: usize = 200_000;

/// How often the bar reads the build's counter.
const REFRESH: Duration = Duration::from_millis(100);

/// [`PreparedScene::build_with`], with a bar on stderr while it runs when
/// stderr is a terminal and the scene is big enough to take a while.
pub fn build(desc: SceneDesc, opts: &BuildOptions) -> Result<PreparedScene, SceneError> {
    if desc.triangles.len() < BAR_MIN_TRIANGLES || !std::io::stderr().is_terminal() {
        return PreparedScene::build_with(desc, opts);
    }
    let progress = BuildProgress::new();
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| show(&progress, &done));
        let built = PreparedScene::build_with_progress(desc, opts, Some(&progress));
        done.store(true, Ordering::Relaxed);
        built
    })
}

fn show(progress: &BuildProgress, done: &AtomicBool) {
    let bar = ProgressBar::new(1000);
    if let Ok(style) = ProgressStyle::with_template("building the kd-tree {bar:25} {percent:>3} % [{elapsed}]") {
        bar.set_style(style);
    }
    while !done.load(Ordering::Relaxed) {
        bar.set_position(u64::from(progress.permille()));
        std::thread::sleep(REFRESH);
    }
    bar.finish_and_clear();
}
