//! Backend selection: `auto`, `gpu`, `cpu` or `reference`.
//!
//! The library reports and never prints: [`open`] returns the engine with the reason `auto`
//! fell back to the CPU, and the binary prints it.

use crate::batch::{CpuEngine, Engine, Precision, ReferenceEngine};
use crate::error::{PrsmError, Result};
use crate::gpu::{GpuEngine, GpuError};

/// A backend as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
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

impl BackendKind {
    /// Every backend, in the order the command line lists them.
    pub const ALL: [BackendKind; 4] = [
        BackendKind::Auto,
        BackendKind::Gpu,
        BackendKind::Cpu,
        BackendKind::Reference,
    ];

    /// One line saying what the backend is (the command line's help text).
    pub fn summary(self) -> &'static str {
        match self {
            BackendKind::Auto => {
                "`gpu` when an adapter exists, else `cpu` (with a notice naming why)"
            }
            BackendKind::Gpu => "the WGSL RK4 kernel (f32) through wgpu",
            BackendKind::Cpu => "the CPU RK4 (f64) across all cores",
            BackendKind::Reference => "the adaptive RKF45 reference (f64)",
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Auto => "auto",
            BackendKind::Gpu => "gpu",
            BackendKind::Cpu => "cpu",
            BackendKind::Reference => "reference",
        }
    }
}

impl std::fmt::Display for BackendKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BackendKind {
    type Err = PrsmError;

    fn from_str(s: &str) -> Result<Self> {
        BackendKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                PrsmError::invalid("--backend", "must be auto, gpu, cpu or reference", s)
            })
    }
}

/// Why `auto` runs on the CPU: no GPU engine could be built.
#[derive(Debug)]
pub struct Fallback {
    /// Why the GPU engine could not be built.
    pub reason: GpuError,
}

impl std::fmt::Display for Fallback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "using the cpu backend: {}", self.reason)
    }
}

/// The engine a backend name gave.
pub struct Selection {
    /// The engine.
    pub engine: Box<dyn Engine>,
    /// Set when `auto` fell back to the CPU: the caller tells the user.
    pub fallback: Option<Fallback>,
}

fn cpu() -> Box<dyn Engine> {
    Box::new(CpuEngine {
        precision: Precision::F64,
    })
}

/// Builds the engine for `kind`. `adapter` picks a GPU adapter by name (case-insensitive
/// substring; `WGPU_ADAPTER_NAME` when `None`).
pub fn open(kind: BackendKind, adapter: Option<&str>) -> Result<Selection> {
    let engine: Box<dyn Engine> = match kind {
        BackendKind::Cpu => cpu(),
        BackendKind::Reference => Box::new(ReferenceEngine),
        BackendKind::Gpu => Box::new(GpuEngine::new(adapter)?),
        BackendKind::Auto => match GpuEngine::new(adapter) {
            Ok(g) => Box::new(g),
            Err(reason) => {
                return Ok(Selection {
                    engine: cpu(),
                    fallback: Some(Fallback { reason }),
                })
            }
        },
    };
    Ok(Selection {
        engine,
        fallback: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for k in BackendKind::ALL {
            assert_eq!(k.to_string().parse::<BackendKind>().unwrap(), k);
        }
        let e = "vulkan".parse::<BackendKind>().unwrap_err();
        assert!(
            e.is_user_error() && e.to_string().contains("--backend"),
            "{e}"
        );
    }

    #[test]
    fn cpu_and_reference_open_without_a_notice() {
        for (k, name) in [
            (BackendKind::Cpu, "cpu"),
            (BackendKind::Reference, "reference"),
        ] {
            let s = open(k, None).unwrap();
            assert_eq!(s.engine.name(), name);
            assert!(s.fallback.is_none());
        }
    }

    #[test]
    fn the_fallback_notice_reads_as_before() {
        let f = Fallback {
            reason: GpuError::Readback("x".into()),
        };
        assert_eq!(
            f.to_string(),
            "using the cpu backend: GPU readback failed: x"
        );
    }
}
