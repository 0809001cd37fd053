//! Global sensitivity analysis of a sweep: Sobol' indices on a Saltelli design and Morris
//! elementary effects (docs/sensitivity.md).
//!
//! Layers: [`design`] (the sample, which the sweep expands into instances) under
//! [`estimators`], [`morris`] and [`bootstrap`] (statistics of a plain vector of outputs) under
//! [`analysis`] (one cell's outputs in, indices with intervals out, and the reading of a run
//! directory) under [`table`] and [`chart`] (the CSV, the terminal table, the SVG).

pub mod analysis;
pub mod bootstrap;
pub mod chart;
pub mod design;
pub mod estimators;
pub mod morris;
pub mod table;

pub use analysis::{analyze_outputs, analyze_run, CellResult, FactorResult, MetricResult, Options};
pub use design::{Design, Method};
