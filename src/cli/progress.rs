//! The terminal side of [`prsm::progress::ProgressSink`]: an indicatif bar on stderr when it is
//! a terminal, a plain line every [`PLAIN_EVERY`] otherwise (under nohup, Slurm or a pipe, where
//! a bar would draw nothing), nothing with `--quiet`.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use prsm::progress::ProgressSink;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Time between two plain progress lines.
const PLAIN_EVERY: Duration = Duration::from_secs(10);

/// Progress on stderr: a bar on a terminal, plain lines elsewhere, nothing when quiet.
pub struct Bar {
    bar: ProgressBar,
    plain: Option<Plain>,
    /// When this process started counting, and from which position (a resumed run starts
    /// past 0): the bar's ETA is the mean rate since then, not indicatif's, which the jumps of
    /// a committed count (several instances at once) throw off.
    since: std::sync::Arc<Mutex<(Instant, u64)>>,
}

/// The count behind the plain lines.
struct Plain {
    total: AtomicU64,
    pos: AtomicU64,
    /// When the work (re)started and how much was done then: the rate counts this run only.
    since: Mutex<(Instant, u64)>,
    /// When the last line was printed.
    last: Mutex<Instant>,
    message: Mutex<String>,
}

impl Plain {
    fn new() -> Self {
        let now = Instant::now();
        Plain {
            total: AtomicU64::new(0),
            pos: AtomicU64::new(0),
            since: Mutex::new((now, 0)),
            last: Mutex::new(now),
            message: Mutex::new(String::new()),
        }
    }

    /// Prints a line when the last one is [`PLAIN_EVERY`] old.
    fn tick(&self) {
        let now = Instant::now();
        {
            let Ok(mut last) = self.last.lock() else {
                return;
            };
            if now.duration_since(*last) < PLAIN_EVERY {
                return;
            }
            *last = now;
        }
        let (pos, total) = (
            self.pos.load(Ordering::Relaxed),
            self.total.load(Ordering::Relaxed),
        );
        let (t0, base) = self.since.lock().map_or((now, 0), |g| *g);
        let secs = now.duration_since(t0).as_secs_f64();
        let rate = pos.saturating_sub(base) as f64 / secs.max(1e-9);
        let eta = if rate > 0.0 {
            format_secs(total.saturating_sub(pos) as f64 / rate)
        } else {
            "?".into()
        };
        let msg = self.message.lock().map(|m| m.clone()).unwrap_or_default();
        let pct = 100.0 * pos as f64 / total.max(1) as f64;
        let mut line = format!(
            "progress: {pos}/{total} instances ({pct:.1} %), {rate:.1} instances/s, ETA {eta}, elapsed {}",
            format_secs(secs)
        );
        if !msg.is_empty() {
            line.push_str(&format!(" · {msg}"));
        }
        eprintln!("{line}");
    }
}

/// `s` seconds as `1h02m03s`, `2m05s` or `7s`.
fn format_secs(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, sec) => format!("{h}h{m:02}m{sec:02}s"),
    }
}

impl Bar {
    /// Progress drawn with `template` (indicatif syntax) on a terminal, plain lines when stderr
    /// is not one, nothing when `quiet`.
    pub fn new(quiet: bool, template: &str) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = if quiet || !tty {
            ProgressBar::hidden()
        } else {
            ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr())
        };
        let since = std::sync::Arc::new(Mutex::new((Instant::now(), 0)));
        let from = since.clone();
        let eta = move |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
            let (t0, base) = from.lock().map_or((Instant::now(), 0), |g| *g);
            let (pos, len) = (state.pos(), state.len().unwrap_or(0));
            let rate = pos.saturating_sub(base) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
            let text = if pos > base && rate > 0.0 {
                format_secs(len.saturating_sub(pos) as f64 / rate)
            } else {
                "?".into()
            };
            let _ = w.write_str(&text);
        };
        bar.set_style(
            ProgressStyle::with_template(template)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .with_key("eta", eta)
                .progress_chars("=> "),
        );
        Bar {
            bar,
            plain: (!quiet && !tty).then(Plain::new),
            since,
        }
    }
}

impl ProgressSink for Bar {
    fn start(&self, total: u64, done: u64) {
        self.bar.set_length(total);
        self.bar.set_position(done);
        if let Ok(mut s) = self.since.lock() {
            *s = (Instant::now(), done);
        }
        if let Some(p) = &self.plain {
            p.total.store(total, Ordering::Relaxed);
            p.pos.store(done, Ordering::Relaxed);
            if let Ok(mut s) = p.since.lock() {
                *s = (Instant::now(), done);
            }
        }
    }
    fn advance(&self, n: u64) {
        self.bar.inc(n);
        if let Some(p) = &self.plain {
            p.pos.fetch_add(n, Ordering::Relaxed);
            p.tick();
        }
    }
    /// A batch's runs were reported as they finished, in any order, speculative ones included:
    /// the committed count is the floor the bar never shows less than.
    fn committed(&self, done: u64) {
        if self.bar.position() < done {
            self.bar.set_position(done);
        }
        if let Some(p) = &self.plain {
            p.pos.fetch_max(done, Ordering::Relaxed);
        }
    }
    fn notice(&self, text: &str) {
        self.bar.suspend(|| eprintln!("note: {text}"));
    }
    fn message(&self, text: &str) {
        self.bar.set_message(text.to_string());
        if let Some(p) = &self.plain {
            if let Ok(mut m) = p.message.lock() {
                *m = text.to_string();
            }
        }
    }
    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_read_as_hours_minutes_seconds() {
        assert_eq!(format_secs(7.4), "7s");
        assert_eq!(format_secs(125.0), "2m05s");
        assert_eq!(format_secs(3723.0), "1h02m03s");
    }
}
