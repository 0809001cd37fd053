//! Figure 9 of the seed: the friction response after a speed step at three screw speeds
//! (b = 0.02 mm, 1600 N).

use super::speed::{self, SpeedCase};
use crate::error::Result;
use crate::reproduce::analysis::{Analysis, Claim, StatedChange};
use crate::reproduce::case::PaperCase;
use crate::reproduce::preset::set;
use crate::spec::Spec;
use std::path::Path;
use toml::{Table, Value};

/// Figure 9: friction response at three screw speeds.
#[derive(Debug, Clone, Copy, Default)]
pub struct Fig9;

/// The seed's statements on figure 9.
const SEED: SpeedCase = SpeedCase {
    axis: "omega",
    symbol: "ω",
    unit: " rad/s",
    falls: [
        StatedChange {
            from: 12.5,
            to: 37.68,
            percent: 64.0,
        },
        StatedChange {
            from: 37.68,
            to: 62.8,
            percent: 40.0,
        },
    ],
    steady: "steady friction forces converge to similar values",
    oscillation: "higher screw speeds: increased initial oscillations",
    title: "Friction force after a speed step",
};

impl PaperCase for Fig9 {
    fn name(&self) -> &'static str {
        "fig9"
    }

    fn title(&self) -> &'static str {
        "Figure 9: friction response against screw speed"
    }

    fn preset(&self) -> &'static str {
        include_str!("../../../sweeps/fig9.toml")
    }

    fn quick_reduce(&self, root: &mut Table) {
        set(root, "speed", "duration", Value::Float(0.3));
        set(root, "output", "probe_samples", Value::Integer(1501));
    }

    fn validation_sample(&self) -> u64 {
        3
    }

    fn claims(&self) -> Vec<Claim> {
        SEED.claims()
    }

    fn analyse(&self, dir: &Path, spec: &Spec) -> Result<Analysis> {
        speed::analyse(dir, spec, &SEED)
    }
}
