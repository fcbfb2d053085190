//! A spinner on stderr for steps that can take seconds (reading a large
//! rig, a 10⁷-item kernel batch, re-posing every frame of a long clip):
//! shown only on a terminal, cleared when the step ends, so pipes and logs
//! see the command's output alone.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// Runs `work` with a spinner saying `what` and the time elapsed.
pub(crate) fn step<T>(what: &str, work: impl FnOnce() -> T) -> T {
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        bar.set_message(what.to_string());
        bar.enable_steady_tick(Duration::from_millis(120));
        bar
    });
    let out = work();
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    out
}
