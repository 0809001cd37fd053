//! Sweeps: axes and sampling, lazy expansion into instances, shards, the batch runner, the
//! merge of shards and the validation against the reference.
//!
//! Layers, each using only those below it (bottom first): [`sampling`] and [`shard`]; [`axes`];
//! [`expand`] (the [`Plan`]); [`budget`] (batch sizes), [`record`] (the manifest's part the
//! plan fixes) and [`rundir`] (which files of a run directory are prsm's); [`schedule`] (the
//! stream of batches through an engine: first runs, each cell's error check
//! [`schedule::check`], the refinements, and the [`Finished`] instances it hands out);
//! [`batch`] (a list of ids through the stream); [`validate`](mod@validate);
//! [`prepare`](mod@prepare) and [`workload`]; [`runner`]; [`verify`] (a run's rows against its
//! manifest); [`stats`](mod@stats) (`prsm stats` on a finished run); [`merge`](mod@merge) joins finished runs. The sweep writes through [`crate::output`], which knows nothing of sweeps.
//!
//! # The `[sweep]` section
//!
//! ```toml
//! [sweep]
//! mode = "grid"            # "grid" (default) | "monte-carlo" | "lhs" | "points" (sobol and morris: crate::sensitivity)
//! draws = 16               # machining-error draws per point (docs/model.md §10), default 1
//! samples = 1000           # points per grid cell, required for monte-carlo and lhs
//! order = ["frequency", "clearance"]   # optional: axis order (default: alphabetical)
//! [sweep.axes]             # any numeric [model] key, or a key of the scenario's section
//! clearance = [1e-5, 2e-5, 3e-5]                    # a list
//! frequency = { log = [50.0, 5000.0], n = 24 }      # n log-spaced values, both ends included
//! load_amplitude = { linear = [1000.0, 16000.0], n = 8 }
//! error_sd = { uniform = [0.0, 1.1e-6] }            # monte-carlo / lhs only
//! roller_length = { normal = [0.045, 0.0005] }      # [mean, sd]
//! damping_sr = { lognormal = [10.0, 0.5] }          # [median, sigma of ln x]
//! ```
//!
//! `mode = "points"` zips the lists instead of crossing them: every axis a list of the same
//! length n, point k taking value k of each, n cells each exactly the grid cell of its values.
//!
//! Keys may be bare (`frequency`) or qualified (`harmonic.frequency`). Lists, `log` and `linear`
//! make grid axes, whose Cartesian product is the set of cells; distributions make random axes,
//! sampled `samples` times per cell (the same samples in every cell). Integer keys (`rollers`,
//! `threads`, `settle_cycles`, …) take lists of integers only. Every point is checked before
//! anything runs; a value outside a key's valid range is an error naming the key and the point.
//! The expansion order and instance ids are documented in [`expand`]; statistics in
//! [`crate::output::tables`] and [`crate::stats`].

pub mod axes;
pub mod batch;
pub mod budget;
pub mod expand;
pub mod merge;
pub mod prepare;
pub mod record;
pub mod rundir;
pub mod runner;
pub mod sampling;
pub mod schedule;
pub mod shard;
mod staging;
pub mod stats;
pub mod validate;
pub mod verify;
pub mod workload;

pub use axes::{sweepable_keys, Axis, AxisKey, AxisValues, Distribution, Section};
pub use batch::run_ids;
pub use budget::{default_batch_size, memory_estimate};
pub use expand::{Location, Mode, Plan, PlanCheck};
pub use merge::merge;
pub use prepare::{prepare, Prepared, RunOptions};
pub use record::manifest_for;
pub use rundir::{is_run_file, remove_run_files, OUTPUT_FILES};
pub use runner::{execute, RunReport};
pub use schedule::Finished;
pub use shard::Shard;
pub use validate::{spread_ids, validate, ValidationReport, DEFAULT_TOLERANCE};
