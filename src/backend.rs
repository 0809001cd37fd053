//! Backend selection: `--backend auto|gpu|cpu|reference`.

use crate::batch::{CpuEngine, Engine, Precision, ReferenceEngine};
use crate::error::Result;
use crate::gpu::GpuEngine;

/// A backend as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// `gpu` when an adapter exists, else `cpu` (with a one-line notice naming why).
    Auto,
    /// The WGSL RK4 kernel through wgpu.
    Gpu,
    /// The CPU RK4 (f64) across all cores.
    Cpu,
    /// The adaptive RKF45 reference.
    Reference,
}

/// Builds the engine for `kind`. `adapter` picks a GPU adapter by name (case-insensitive
/// substring; `WGPU_ADAPTER_NAME` when `None`).
pub fn select(kind: BackendKind, adapter: Option<&str>) -> Result<Box<dyn Engine>> {
    match kind {
        BackendKind::Cpu => Ok(Box::new(CpuEngine {
            precision: Precision::F64,
        })),
        BackendKind::Reference => Ok(Box::new(ReferenceEngine)),
        BackendKind::Gpu => Ok(Box::new(GpuEngine::new(adapter)?)),
        BackendKind::Auto => match GpuEngine::new(adapter) {
            Ok(g) => Ok(Box::new(g)),
            Err(e) => {
                eprintln!("note: using the cpu backend: {e}");
                Ok(Box::new(CpuEngine {
                    precision: Precision::F64,
                }))
            }
        },
    }
}
