//! Progress of long library work (sweeps, reproduce cases), reported through a trait that the
//! caller implements: the binary draws an indicatif bar, tests and library users pass
//! [`Silent`]. The library itself never touches a terminal.

/// Receives progress of one piece of long work. Every method has a no-op default.
pub trait ProgressSink: Sync {
    /// Work of `total` units starts (or resumes with `done` of them already finished).
    fn start(&self, total: u64, done: u64) {
        let _ = (total, done);
    }
    /// `n` more units finished. Called from worker threads.
    fn advance(&self, n: u64) {
        let _ = n;
    }
    /// A short status text shown next to the count (for example the throughput).
    fn message(&self, text: &str) {
        let _ = text;
    }
    /// The first `done` units are safely stored (a sweep calls it when a batch's rows are
    /// flushed and synced): what a process killed now keeps.
    fn committed(&self, done: u64) {
        let _ = done;
    }
    /// Something the user should know about the work (a line of its own, not a status text).
    fn notice(&self, text: &str) {
        let _ = text;
    }
    /// The work ended (finished or interrupted); a bar clears itself.
    fn finish(&self) {}
}

/// Reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl ProgressSink for Silent {}
