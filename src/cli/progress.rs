//! The terminal side of [`prsm::progress::ProgressSink`]: an indicatif bar on stderr.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use prsm::progress::ProgressSink;

/// A progress bar on stderr (hidden with `quiet`).
pub struct Bar(ProgressBar);

impl Bar {
    /// A bar drawn with `template` (indicatif syntax), hidden when `quiet`.
    pub fn new(quiet: bool, template: &str) -> Self {
        let pb = if quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr())
        };
        pb.set_style(
            ProgressStyle::with_template(template)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        Bar(pb)
    }
}

impl ProgressSink for Bar {
    fn start(&self, total: u64, done: u64) {
        self.0.set_length(total);
        self.0.set_position(done);
    }
    fn advance(&self, n: u64) {
        self.0.inc(n);
    }
    fn message(&self, text: &str) {
        self.0.set_message(text.to_string());
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}
