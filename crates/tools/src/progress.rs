//! Progress bars for the long commands (`bbr sim` with the MPC, `bbr
//! analyze thesis`), on standard error and only when it is a terminal:
//! piped or redirected, nothing is drawn.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Whether standard error is a terminal, where bars are drawn.
pub fn on_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// A bar of `len` steps named `message` on standard error when it is a
/// terminal (`template` in indicatif's syntax, `{msg}`, `{bar}`, `{pos}`,
/// `{len}`, `{eta}`), else a hidden one.
pub fn bar(len: u64, message: &str, template: &str) -> ProgressBar {
    if !on_terminal() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(template) {
        b.set_style(style.progress_chars("=> "));
    }
    b.set_message(message.to_string());
    b
}

/// A bar over simulated time: one step per millisecond of `duration_s`.
#[derive(Debug)]
pub struct SimulatedTime {
    bar: ProgressBar,
}

impl SimulatedTime {
    /// A bar for a run of `duration_s` seconds named `message`.
    pub fn new(duration_s: f64, message: &str) -> Self {
        let ms = (duration_s.max(0.0) * 1e3).round() as u64;
        Self {
            bar: bar(
                ms,
                message,
                "{msg} [{bar:40}] {pos}/{len} ms simulated, {eta} left",
            ),
        }
    }

    /// The run has reached `t_s` seconds.
    pub fn at(&self, t_s: f64) {
        if !self.bar.is_hidden() {
            self.bar.set_position((t_s.max(0.0) * 1e3) as u64);
        }
    }

    /// The run is over: the bar goes.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
