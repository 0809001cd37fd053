//! The library: model, solvers, friction, modes, specs, sweeps and the steady-state controller, called directly.
//!
//! One test binary per boundary, not one per file: each links the whole library, and 40 of
//! them made the first `cargo test --release` mostly linking (README, "Building"). The files
//! stay in tests/ and are modules here; `cargo test --release --test engine FILE::` runs one.

#[path = "../common/mod.rs"]
mod common;
#[path = "../gpu_support/mod.rs"]
mod gpu_support;

#[path = "../harmonic.rs"]
mod harmonic;
#[path = "../lugre.rs"]
mod lugre;
#[path = "../mechanism.rs"]
mod mechanism;
#[path = "../model.rs"]
mod model;
#[path = "../model_flanks.rs"]
mod model_flanks;
#[path = "../modes.rs"]
mod modes;
#[path = "../schedule.rs"]
mod schedule;
#[path = "../simd.rs"]
mod simd;
#[path = "../solver.rs"]
mod solver;
#[path = "../spec_units.rs"]
mod spec_units;
#[path = "../steady_state.rs"]
mod steady_state;
#[path = "../sweep_expand.rs"]
mod sweep_expand;
