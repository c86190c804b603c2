//! Progress bars on standard error (indicatif): drawn only when standard error is a terminal
//! and `--quiet` is not given, otherwise hidden, so that what a pipe or a file receives never
//! changes. Each line fits 80 columns and shows the rate and the time left (ETA).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use std::io::IsTerminal;

/// One progress bar (hidden when not on a terminal or quiet).
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar of `len` generations (the generation cap; a converged run stops short of it, so the
    /// ETA is an upper bound). The message carries the best objective so far.
    pub fn generations(len: usize, quiet: bool) -> Progress {
        Progress::new(
            len,
            quiet,
            "[{bar:16}] {pos}/{len} gen  {msg}  {rate}  ETA {eta}",
        )
    }

    /// A bar of `len` runs of a study.
    pub fn runs(len: usize, quiet: bool) -> Progress {
        Progress::new(
            len,
            quiet,
            "[{bar:16}] {pos}/{len} runs  {elapsed} elapsed  {rate}  ETA {eta}",
        )
    }

    fn new(len: usize, quiet: bool, template: &str) -> Progress {
        let target = if quiet || !std::io::stderr().is_terminal() {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        };
        let style = ProgressStyle::with_template(template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.1}/s", s.per_sec());
            })
            .progress_chars("#>-");
        let bar = ProgressBar::with_draw_target(Some(len as u64), target).with_style(style);
        Progress { bar }
    }

    /// Moves the bar to `pos` with `msg`.
    pub fn set(&self, pos: usize, msg: String) {
        self.bar.set_message(msg);
        self.bar.set_position(pos as u64);
    }

    /// Prints a line on standard error, the bar (if drawn) cleared first and redrawn after.
    pub fn eprintln(&self, line: &str) {
        self.bar.suspend(|| eprintln!("{line}"));
    }

    /// Leaves the bar where it is (a converged run ends before its cap), on its own line.
    pub fn finish(&self) {
        self.bar.abandon();
    }
}
