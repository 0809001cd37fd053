//! Engines built on others for tests.

use prsm::batch::{BatchRun, Engine, Progress};
use prsm::error::Result;
use prsm::simulate::Instance;
use std::sync::atomic::AtomicBool;

/// An engine that runs its batches as given, as the GPU does (`Engine::follows_up` false): the
/// default `run_batch_following` runs each generation of follow-ups as a batch of its own, and
/// the sweep's stream gives rungs to its next batch.
pub struct Lockstep<'a>(pub &'a dyn Engine);

impl Engine for Lockstep<'_> {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn describe(&self) -> String {
        self.0.describe()
    }
    fn run_batch_until(
        &self,
        batch: &[Instance],
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<BatchRun> {
        self.0.run_batch_until(batch, progress, cancel)
    }
}
