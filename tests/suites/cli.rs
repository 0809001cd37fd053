//! The `prsm` binary: every command as a user runs it, its files, messages, exit codes, interrupts and the run directory's guarantees.
//!
//! One test binary per boundary, not one per file: each links the whole library, and 40 of
//! them made the first `cargo test --release` mostly linking (README, "Building"). The files
//! stay in tests/ and are modules here; `cargo test --release --test cli FILE::` runs one.

#[path = "../common/mod.rs"]
mod common;

#[path = "../accuracy.rs"]
mod accuracy;
#[path = "../analysis.rs"]
mod analysis;
#[path = "../bench_cli.rs"]
mod bench_cli;
#[path = "../cli.rs"]
mod cli;
#[path = "../data_safety.rs"]
mod data_safety;
#[path = "../file_safety.rs"]
mod file_safety;
#[path = "../interrupt.rs"]
mod interrupt;
#[path = "../messages.rs"]
mod messages;
#[path = "../plot.rs"]
mod plot;
#[path = "../report.rs"]
mod report;
#[path = "../reproduce.rs"]
mod reproduce;
#[path = "../sensitivity.rs"]
mod sensitivity;
#[path = "../sweep_failures.rs"]
mod sweep_failures;
#[path = "../sweep_points.rs"]
mod sweep_points;
#[path = "../sweep_run.rs"]
mod sweep_run;
#[path = "../sweep_scale.rs"]
mod sweep_scale;
