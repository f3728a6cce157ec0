//! A spinner for long loads, shown only when stderr is a terminal so logs and
//! pipes stay clean.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

/// Handle to the spinner; does nothing when stderr is not a terminal.
pub(crate) struct Progress(ProgressBar);

impl Progress {
    /// A spinner showing `msg`, if `worth_it` (small loads would only flicker)
    /// and stderr is a terminal.
    pub fn spinner(worth_it: bool, msg: String) -> Self {
        if !worth_it || !std::io::stderr().is_terminal() {
            return Progress(ProgressBar::hidden());
        }
        let pb = ProgressBar::new_spinner();
        if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} [{elapsed}]") {
            pb.set_style(style);
        }
        pb.set_message(msg);
        pb.enable_steady_tick(Duration::from_millis(120));
        Progress(pb)
    }

    pub fn set_message(&self, msg: String) {
        self.0.set_message(msg);
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}
