//! Figure 10 of the seed: the friction response at five slide-roll ratios (62.8 rad/s,
//! b = 0.02 mm, 1600 N).

use super::speed::{self, SpeedCase};
use crate::error::Result;
use crate::reproduce::analysis::{Analysis, Claim, StatedChange};
use crate::reproduce::case::PaperCase;
use crate::reproduce::preset::{floats, set, set_axis};
use crate::spec::Spec;
use std::path::Path;
use toml::{Table, Value};

/// Figure 10: friction response at five slide-roll ratios.
#[derive(Debug, Clone, Copy, Default)]
pub struct Fig10;

/// The seed's statements on figure 10.
const SEED: SpeedCase = SpeedCase {
    axis: "slide_roll_ratio",
    symbol: "s",
    unit: "",
    falls: [
        StatedChange {
            from: 0.1,
            to: 0.3,
            percent: 60.0,
        },
        StatedChange {
            from: 0.3,
            to: 0.5,
            percent: 25.0,
        },
    ],
    steady: "steady-state friction remains unchanged",
    oscillation: "higher slide-roll ratios amplify the initial oscillations",
    title: "Friction force against slide-roll ratio",
};

impl PaperCase for Fig10 {
    fn name(&self) -> &'static str {
        "fig10"
    }

    fn title(&self) -> &'static str {
        "Figure 10: friction response against slide-roll ratio"
    }

    fn preset(&self) -> &'static str {
        include_str!("../../../sweeps/fig10.toml")
    }

    fn quick_reduce(&self, root: &mut Table) {
        set(root, "speed", "duration", Value::Float(0.15));
        set(root, "output", "probe_samples", Value::Integer(1501));
        set_axis(root, "slide_roll_ratio", floats(&[0.1, 0.3, 0.5]));
    }

    fn validation_sample(&self) -> u64 {
        5
    }

    fn claims(&self) -> Vec<Claim> {
        SEED.claims()
    }

    fn analyse(&self, dir: &Path, spec: &Spec) -> Result<Analysis> {
        speed::analyse(dir, spec, &SEED)
    }
}
