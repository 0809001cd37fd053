//! The pass over every point of a plan before any work: each value in its key's range and
//! plausible for the geometry, each run within the step budget, and the work it totals.

use super::Plan;
use crate::error::{PrsmError, Result};
use crate::model::Derived;
use crate::scenario::plausible;
use serde::Serialize;

/// What a pass over every point found: the work and the step range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlanCheck {
    /// Σ expected steps over every instance (draws included; `Instance::expected_steps`).
    pub instance_steps: u64,
    /// Smallest and largest step of any point, s.
    pub dt_min: f64,
    /// Largest step, s.
    pub dt_max: f64,
    /// Most steps of any instance.
    pub steps_max: u64,
}

impl Plan {
    /// Checks every point before any work starts (values out of range, too many steps), and
    /// totals the work. The first bad point is reported with its axis values.
    pub fn check(&self) -> Result<PlanCheck> {
        let mut out = PlanCheck {
            instance_steps: 0,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            steps_max: 0,
        };
        for cell in 0..self.cells {
            for sample in 0..self.samples {
                let values = self.point_values(cell, sample);
                let grid = self.settings(&values).and_then(|s| {
                    s.model.validate()?;
                    if self.pattern.is_some() && s.model.error_sd == 0.0 {
                        // Every pattern would be the same instance: the factor could not act.
                        return Err(PrsmError::invalid(
                            "model.error_sd",
                            "must be > 0 at every point of a design with error_pattern = true",
                            0.0,
                        ));
                    }
                    let sc = self.scenario(&s);
                    sc.validate()?;
                    let derived = Derived::new(&s.model)?;
                    if !self.base.allow_implausible {
                        plausible::check(&s.model, &derived, &sc)?;
                    }
                    let grid = sc.grid(&derived, self.base.dt)?;
                    // A harmonic run that settles itself is expected to end long before the
                    // end of its grid.
                    let expected = crate::observe::steady::expected_steps(&sc, &grid);
                    Ok((grid, expected))
                });
                let (grid, expected) =
                    grid.map_err(|e| self.point_error(cell, sample, &values, e))?;
                out.instance_steps = out
                    .instance_steps
                    .saturating_add(expected.saturating_mul(self.draws));
                out.dt_min = out.dt_min.min(grid.dt);
                out.dt_max = out.dt_max.max(grid.dt);
                out.steps_max = out.steps_max.max(grid.steps);
            }
        }
        Ok(out)
    }

    pub(super) fn point_error(
        &self,
        cell: u64,
        sample: u64,
        values: &[f64],
        e: PrsmError,
    ) -> PrsmError {
        let at: Vec<String> = self
            .axes
            .iter()
            .zip(values)
            .map(|(a, v)| format!("{} = {v:e}", a.key.name))
            .collect();
        let random: Vec<&str> = self
            .axes
            .iter()
            .filter(|a| !a.is_grid())
            .map(|a| a.key.name)
            .collect();
        let hint = if random.is_empty() {
            String::new()
        } else {
            format!(
                " (random axes: {}; a distribution must stay inside the key's valid range)",
                random.join(", ")
            )
        };
        match e {
            PrsmError::InvalidParameter { param, rule, value } => PrsmError::InvalidParameter {
                param,
                rule: format!(
                    "{rule}; at sweep point {} ({}){hint}",
                    cell * self.samples + sample,
                    at.join(", ")
                ),
                value,
            },
            other => other,
        }
    }
}
