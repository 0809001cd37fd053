//! Sweeps: axes and sampling, lazy expansion into instances, shards, the batch runner and the
//! validation against the reference.

pub mod axes;
pub mod expand;
pub mod merge;
pub mod runner;
pub mod sampling;
pub mod shard;
pub mod validate;

pub use axes::{sweepable_keys, Axis, AxisKey, AxisValues, Distribution, Section};
pub use expand::{Location, Mode, Plan, PlanCheck};
pub use merge::merge;
pub use runner::{
    execute, prepare, run_ids, Finished, Prepared, RunOptions, RunReport, OUTPUT_FILES,
};
pub use shard::Shard;
pub use validate::{spread_ids, validate, ValidationReport, DEFAULT_TOLERANCE};
