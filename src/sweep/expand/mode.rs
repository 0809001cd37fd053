//! The sweep modes, named once: the spec's `sweep.mode`, the manifest's `mode`, the messages.

use serde::Serialize;

/// How a sweep spans its space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The Cartesian product of the grid axes.
    Grid,
    /// `samples` independent points, each random axis sampled from its distribution.
    MonteCarlo,
    /// `samples` Latin-hypercube points: each axis's range split in `samples` equal-probability
    /// strata, each stratum hit exactly once.
    Lhs,
    /// Saltelli's design for Sobol' indices: `samples` base points, `k + 2` rows each
    /// ([`crate::sensitivity::design`]).
    Sobol,
    /// Morris screening: `trajectories` trajectories of `k + 1` rows each.
    Morris,
    /// Listed points: every axis a list of the same length `n`, zipped rather than crossed,
    /// so cell `k` holds value `k` of each list: `n` cells, each exactly the grid cell with
    /// those values (the same instances, draws and step check). The design of an optimiser
    /// or of another tool's sample (`prsm.evaluate` in Python).
    Points,
}

impl Mode {
    /// Every mode, in the order messages list them.
    pub const ALL: [Mode; 6] = [
        Mode::Grid,
        Mode::MonteCarlo,
        Mode::Lhs,
        Mode::Sobol,
        Mode::Morris,
        Mode::Points,
    ];

    /// The mode named `name` as in the spec (and a run's manifest).
    pub fn parse(name: &str) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Name as in the spec.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Grid => "grid",
            Mode::MonteCarlo => "monte-carlo",
            Mode::Lhs => "lhs",
            Mode::Sobol => "sobol",
            Mode::Morris => "morris",
            Mode::Points => crate::output::manifest::POINTS_MODE,
        }
    }
}
