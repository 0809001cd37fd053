//! Backend selection: `auto`, `gpu`, `cpu`, `cpu-f32`, `cpu-simd`, `cpu-simd-f32` or
//! `reference`, and which GPU adapter(s).
//!
//! `auto`'s rule, deterministic (no timing): the `gpu` backend when a GPU engine can be built on
//! a hardware adapter; `cpu-simd-f32` when the only adapter is a software one (Mesa's lavapipe
//! or llvmpipe: the same f32 precision, and the CPU lanes run faster than a software adapter on
//! the same CPU, docs/performance.md); else `cpu-simd`, the fastest CPU backend in f64. The
//! library reports and never prints: [`open`] returns the engine with the reason `auto` took
//! the CPU, and the binary prints it.

use crate::batch::{CpuEngine, Engine, Precision, ReferenceEngine};
use crate::error::{PrsmError, Result};
use crate::gpu::{GpuConfig, GpuContext, GpuEngine, GpuError, MultiGpuEngine};
use crate::simd::SimdEngine;
use crate::simulate::{run_reference, run_rk4, Instance, Outcome};
use std::sync::Arc;

/// What `--adapter` names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AdapterChoice {
    /// Not given: `WGPU_ADAPTER_NAME`, else wgpu's default choice.
    Default,
    /// `all`: every adapter `prsm info --adapters` lists, one run spread over them.
    All,
    /// Digits: the adapter of that index in `prsm info --adapters`.
    Index(usize),
    /// Anything else: the first adapter whose name contains it (case-insensitive).
    Name(String),
}

impl AdapterChoice {
    /// Reads `--adapter`'s value (`None`: not given).
    pub fn parse(arg: Option<&str>) -> Self {
        match arg.map(str::trim) {
            None | Some("") => AdapterChoice::Default,
            Some(s) if s.eq_ignore_ascii_case("all") => AdapterChoice::All,
            Some(s) => match s.parse::<usize>() {
                Ok(k) => AdapterChoice::Index(k),
                Err(_) => AdapterChoice::Name(s.to_string()),
            },
        }
    }
}

/// The GPU engine for `choice`. An index beyond the adapters found is a user error naming the
/// range; with no adapter at all it is the GPU error `auto` falls back on.
fn gpu(choice: &AdapterChoice) -> Result<std::result::Result<Box<dyn Engine>, GpuError>> {
    Ok(match choice {
        AdapterChoice::Default => GpuEngine::new(None).map(|g| Box::new(g) as Box<dyn Engine>),
        AdapterChoice::Name(n) => GpuEngine::new(Some(n)).map(|g| Box::new(g) as Box<dyn Engine>),
        AdapterChoice::Index(k) => {
            let count = crate::gpu::ordered_adapters().len();
            if count > 0 && *k >= count {
                return Err(PrsmError::invalid(
                    "--adapter",
                    format!(
                        "must be an index 0..={} of `prsm info --adapters`, `all`, or part of an adapter's name",
                        count - 1
                    ),
                    k,
                ));
            }
            GpuEngine::new(Some(&k.to_string())).map(|g| Box::new(g) as Box<dyn Engine>)
        }
        AdapterChoice::All => GpuContext::all().map(|mut all| {
            if all.len() == 1 {
                let one = all.pop().expect("one context");
                Box::new(GpuEngine::with_context(Arc::new(one), GpuConfig::default()))
                    as Box<dyn Engine>
            } else {
                Box::new(MultiGpuEngine::new(
                    all.into_iter().map(Arc::new).collect(),
                    GpuConfig::default(),
                )) as Box<dyn Engine>
            }
        }),
    })
}

/// A backend as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// `gpu` on a hardware adapter, `cpu-simd-f32` on a software one, else `cpu-simd` (with a
    /// one-line notice naming why).
    Auto,
    /// The WGSL RK4 kernel through wgpu.
    Gpu,
    /// The CPU RK4 (f64) across all cores.
    Cpu,
    /// The CPU RK4 in f32, the GPU kernel's CPU twin: one instance (`prsm simulate`) only.
    CpuF32,
    /// The CPU RK4 (f64) on SIMD lanes across all cores, the GPU kernel's structure.
    CpuSimd,
    /// The CPU RK4 in f32 on SIMD lanes across all cores.
    CpuSimdF32,
    /// The adaptive RKF45 reference.
    Reference,
}

impl BackendKind {
    /// Every backend, in the order the command line lists them.
    pub const ALL: [BackendKind; 7] = [
        BackendKind::Auto,
        BackendKind::Gpu,
        BackendKind::Cpu,
        BackendKind::CpuF32,
        BackendKind::CpuSimd,
        BackendKind::CpuSimdF32,
        BackendKind::Reference,
    ];

    /// The backends that run one instance with its probe series (`prsm simulate`): the CPU
    /// integrators, in the order its `--backend` lists them.
    pub const ONE_INSTANCE: [BackendKind; 3] = [
        BackendKind::Reference,
        BackendKind::Cpu,
        BackendKind::CpuF32,
    ];

    /// Whether [`open`] builds a batch engine for it (every backend but `cpu-f32`, whose
    /// batch engine would report itself as `cpu` in manifests and resume commands).
    pub fn runs_batches(self) -> bool {
        self != BackendKind::CpuF32
    }

    /// One line saying what the backend is (the command line's help text).
    pub fn summary(self) -> &'static str {
        match self {
            BackendKind::Auto => {
                "`gpu` on a hardware adapter, `cpu-simd-f32` on a software one, else `cpu-simd` (with a notice naming why)"
            }
            BackendKind::Gpu => "the WGSL RK4 kernel (f32) through wgpu",
            BackendKind::Cpu => "the CPU RK4 (f64) across all cores",
            BackendKind::CpuF32 => "the CPU RK4 (f32), the GPU kernel's CPU twin",
            BackendKind::CpuSimd => {
                "the CPU RK4 (f64) on SIMD lanes across all cores"
            }
            BackendKind::CpuSimdF32 => "the CPU RK4 (f32) on SIMD lanes across all cores",
            BackendKind::Reference => "the adaptive RKF45 reference (f64)",
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Auto => "auto",
            BackendKind::Gpu => "gpu",
            BackendKind::Cpu => "cpu",
            BackendKind::CpuF32 => "cpu-f32",
            BackendKind::CpuSimd => "cpu-simd",
            BackendKind::CpuSimdF32 => "cpu-simd-f32",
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
                let names: Vec<&str> = BackendKind::ALL.iter().map(|k| k.name()).collect();
                PrsmError::invalid(
                    "--backend",
                    format!("must be one of {}", names.join(", ")),
                    s,
                )
            })
    }
}

/// Why `auto` runs on the CPU.
#[derive(Debug)]
pub enum Why {
    /// No GPU engine could be built.
    NoGpu(GpuError),
    /// The only adapters are software ones (their names).
    Software(String),
}

/// Why `auto` runs on the CPU, and on which backend.
#[derive(Debug)]
pub struct Fallback {
    /// The backend `auto` took instead.
    pub backend: BackendKind,
    /// Why.
    pub reason: Why,
}

impl std::fmt::Display for Fallback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.reason {
            Why::NoGpu(e) => write!(
                f,
                "using the {} backend (the fastest CPU one in f64): {e}",
                self.backend
            ),
            Why::Software(names) => write!(
                f,
                "using the {} backend: the only GPU adapter is a software one ({names}); the CPU \
                 lanes integrate in f32 as it does, faster (--backend gpu runs on it anyway)",
                self.backend
            ),
        }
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

fn simd(precision: Precision) -> Box<dyn Engine> {
    Box::new(SimdEngine::new(precision))
}

/// Builds the engine for `kind`. `adapter` is `--adapter` (see [`AdapterChoice`]): an index
/// of `prsm info --adapters`, `all`, or part of a name (case-insensitive); `WGPU_ADAPTER_NAME`
/// when `None`. The cpu and reference backends ignore it. `cpu-f32` is refused (a user error
/// naming `cpu-simd-f32`, the batch backend in f32 on the CPU): see
/// [`BackendKind::runs_batches`].
pub fn open(kind: BackendKind, adapter: Option<&str>) -> Result<Selection> {
    let choice = AdapterChoice::parse(adapter);
    let engine: Box<dyn Engine> = match kind {
        BackendKind::CpuF32 => {
            return Err(PrsmError::invalid(
                "--backend",
                "runs one instance (`prsm simulate --backend cpu-f32`); for a batch in f32 on \
                 the CPU use cpu-simd-f32",
                kind,
            ))
        }
        BackendKind::Cpu => cpu(),
        BackendKind::CpuSimd => simd(Precision::F64),
        BackendKind::CpuSimdF32 => simd(Precision::F32),
        BackendKind::Reference => Box::new(ReferenceEngine),
        BackendKind::Gpu => gpu(&choice)??,
        BackendKind::Auto => match gpu(&choice)? {
            Ok(g) => match g.software_adapter() {
                None => g,
                Some(names) => {
                    return Ok(Selection {
                        engine: simd(Precision::F32),
                        fallback: Some(Fallback {
                            backend: BackendKind::CpuSimdF32,
                            reason: Why::Software(names),
                        }),
                    })
                }
            },
            Err(e) => {
                return Ok(Selection {
                    engine: simd(Precision::F64),
                    fallback: Some(Fallback {
                        backend: BackendKind::CpuSimd,
                        reason: Why::NoGpu(e),
                    }),
                })
            }
        },
    };
    Ok(Selection {
        engine,
        fallback: None,
    })
}

/// Runs one instance with its probe series on `kind`, one of [`BackendKind::ONE_INSTANCE`]
/// (`prsm simulate`, Python's `prsm.simulate`); any other backend is a user error naming them.
pub fn simulate(kind: BackendKind, inst: &Instance) -> Result<Outcome> {
    match kind {
        BackendKind::Reference => run_reference(inst),
        BackendKind::Cpu => run_rk4::<f64>(inst),
        BackendKind::CpuF32 => run_rk4::<f32>(inst),
        other => {
            let names: Vec<&str> = BackendKind::ONE_INSTANCE.iter().map(|k| k.name()).collect();
            Err(PrsmError::invalid(
                "--backend",
                format!("`prsm simulate` runs on {}", names.join(", ")),
                other,
            ))
        }
    }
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
    fn adapter_values_are_an_index_all_or_a_name() {
        assert_eq!(AdapterChoice::parse(None), AdapterChoice::Default);
        assert_eq!(AdapterChoice::parse(Some("ALL")), AdapterChoice::All);
        assert_eq!(AdapterChoice::parse(Some(" 1 ")), AdapterChoice::Index(1));
        assert_eq!(
            AdapterChoice::parse(Some("llvmpipe")),
            AdapterChoice::Name("llvmpipe".into())
        );
        assert_eq!(
            AdapterChoice::parse(Some("-1")),
            AdapterChoice::Name("-1".into())
        );
    }

    #[test]
    fn cpu_and_reference_open_without_a_notice() {
        for (k, name) in [
            (BackendKind::Cpu, "cpu"),
            (BackendKind::CpuSimd, "cpu-simd"),
            (BackendKind::CpuSimdF32, "cpu-simd-f32"),
            (BackendKind::Reference, "reference"),
        ] {
            let s = open(k, None).unwrap();
            assert_eq!(s.engine.name(), name);
            assert!(s.fallback.is_none());
        }
    }

    #[test]
    fn cpu_f32_is_refused_as_a_batch_backend_by_name() {
        let e = open(BackendKind::CpuF32, None)
            .err()
            .expect("cpu-f32 has no batch engine");
        assert!(e.is_user_error(), "{e}");
        assert!(e.to_string().contains("cpu-simd-f32"), "{e}");
    }

    #[test]
    fn the_fallback_notice_names_the_backend_and_why() {
        let f = Fallback {
            backend: BackendKind::CpuSimd,
            reason: Why::NoGpu(GpuError::Readback("x".into())),
        };
        assert_eq!(
            f.to_string(),
            "using the cpu-simd backend (the fastest CPU one in f64): GPU readback failed: x"
        );
        let f = Fallback {
            backend: BackendKind::CpuSimdF32,
            reason: Why::Software("llvmpipe (LLVM 15.0.6, 256 bits)".into()),
        };
        assert_eq!(
            f.to_string(),
            "using the cpu-simd-f32 backend: the only GPU adapter is a software one (llvmpipe \
             (LLVM 15.0.6, 256 bits)); the CPU lanes integrate in f32 as it does, faster \
             (--backend gpu runs on it anyway)"
        );
    }
}
