//! Backends behind one interface: run a batch of instances, get one outcome per instance.
//!
//! `cpu` is the fixed-step RK4 twin of the GPU kernel across all cores (rayon), `reference` the
//! adaptive RKF45, `gpu` the WGSL kernel (see `gpu`). A failing instance never stops a batch:
//! it comes back with its status and NaN metrics.

use crate::error::{PrsmError, Result};
use crate::observe::{HarmonicMetrics, Metrics, ProbeSeries, SpeedMetrics, Status};
use crate::scenario::Scenario;
use crate::simulate::{run_reference, run_rk4, Instance, Outcome};
use rayon::prelude::*;

/// Precision of the CPU RK4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// f64 (default).
    #[default]
    F64,
    /// f32, bit-comparable to the GPU where Rust and WGSL round alike.
    F32,
}

/// Progress callback: called with the number of instances just finished.
pub type Progress<'a> = &'a (dyn Fn(u64) + Sync);

/// A batch integrator.
pub trait Engine: Send + Sync {
    /// Short backend name (`gpu`, `cpu`, `reference`).
    fn name(&self) -> &'static str;
    /// One line describing the hardware (adapter name, cores).
    fn describe(&self) -> String;
    /// Runs every instance; outcome `i` belongs to `batch[i]`.
    fn run_batch(&self, batch: &[Instance], progress: Progress<'_>) -> Result<Vec<Outcome>>;
}

/// The CPU RK4 backend.
#[derive(Debug, Clone, Default)]
pub struct CpuEngine {
    /// Precision of the integration.
    pub precision: Precision,
}

impl Engine for CpuEngine {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn describe(&self) -> String {
        let p = match self.precision {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        };
        format!("CPU RK4 ({p}), {} threads", rayon::current_num_threads())
    }
    fn run_batch(&self, batch: &[Instance], progress: Progress<'_>) -> Result<Vec<Outcome>> {
        Ok(batch
            .par_iter()
            .map(|inst| {
                let out = match self.precision {
                    Precision::F64 => run_rk4::<f64>(inst),
                    Precision::F32 => run_rk4::<f32>(inst),
                };
                progress(1);
                out.unwrap_or_else(|e| failed(inst, &e))
            })
            .collect())
    }
}

/// The RKF45 reference backend.
#[derive(Debug, Clone, Default)]
pub struct ReferenceEngine;

impl Engine for ReferenceEngine {
    fn name(&self) -> &'static str {
        "reference"
    }
    fn describe(&self) -> String {
        format!(
            "CPU RKF45 (f64, adaptive), {} threads",
            rayon::current_num_threads()
        )
    }
    fn run_batch(&self, batch: &[Instance], progress: Progress<'_>) -> Result<Vec<Outcome>> {
        Ok(batch
            .par_iter()
            .map(|inst| {
                let out = run_reference(inst).unwrap_or_else(|e| failed(inst, &e));
                progress(1);
                out
            })
            .collect())
    }
}

/// The outcome of an instance whose run failed: NaN metrics (with the scenario's metric names,
/// so tables keep their columns) and a status saying why.
pub fn failed(inst: &Instance, e: &PrsmError) -> Outcome {
    let status = match e {
        PrsmError::NonFinite { .. } => Status::Nonfinite,
        _ => Status::Diverged,
    };
    let dt = inst.grid().map_or(f64::NAN, |g| g.dt);
    let metrics = Metrics {
        status,
        steps: 0,
        dt,
        energy_residual: f64::NAN,
        delta_obs_sr: f64::NAN,
        delta_obs_rn: f64::NAN,
        harmonic: matches!(inst.scenario, Scenario::Harmonic(_)).then_some(HarmonicMetrics {
            x_amp: f64::NAN,
            dyn_stiffness: f64::NAN,
            delta_max_sr: f64::NAN,
            delta_max_rn: f64::NAN,
            delta_max: f64::NAN,
        }),
        speed: matches!(inst.scenario, Scenario::Speed(_)).then_some(SpeedMetrics {
            nut_velocity_ss: f64::NAN,
            velocity_error: f64::NAN,
            friction_ss: f64::NAN,
            torque_ss: f64::NAN,
            response_time: f64::NAN,
            friction_overshoot: f64::NAN,
        }),
        evaluations: 0,
        rejected: 0,
    };
    Outcome {
        metrics,
        probes: ProbeSeries::default(),
    }
}
