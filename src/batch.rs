//! Backends behind one interface: run a batch of instances, get one outcome per instance.
//!
//! `cpu` is the fixed-step RK4 twin of the GPU kernel across all cores (rayon), `reference` the
//! adaptive RKF45, `gpu` the WGSL kernel (see `gpu`). A failing instance never stops a batch:
//! it comes back with its status and NaN metrics.

use crate::error::{PrsmError, Result};
use crate::observe::{Metrics, ProbeSeries, Status};
use crate::simulate::{run_reference, run_rk4, Instance, Outcome};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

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
        format!("CPU RKF45 (f64, adaptive), {} threads", rayon::current_num_threads())
    }
    fn run_batch(&self, batch: &[Instance], progress: Progress<'_>) -> Result<Vec<Outcome>> {
        let done = AtomicU64::new(0);
        let out = batch
            .par_iter()
            .map(|inst| {
                let out = run_reference(inst).unwrap_or_else(|e| failed(inst, &e));
                done.fetch_add(1, Ordering::Relaxed);
                progress(1);
                out
            })
            .collect();
        Ok(out)
    }
}

/// The outcome of an instance whose run failed: NaN metrics and a status saying why.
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
        harmonic: None,
        speed: None,
        evaluations: 0,
        rejected: 0,
    };
    Outcome { metrics, probes: ProbeSeries::default() }
}
