//! `--backend`: the command line's names for the library's backends, and the fallback notice.

use prsm::batch::Engine;

/// A backend as named on the command line (mapped onto [`prsm::backend::BackendKind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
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

impl From<BackendKind> for prsm::backend::BackendKind {
    fn from(k: BackendKind) -> Self {
        match k {
            BackendKind::Auto => prsm::backend::BackendKind::Auto,
            BackendKind::Gpu => prsm::backend::BackendKind::Gpu,
            BackendKind::Cpu => prsm::backend::BackendKind::Cpu,
            BackendKind::Reference => prsm::backend::BackendKind::Reference,
        }
    }
}

/// Builds the engine for `kind` (see [`prsm::backend::open`]); when `auto` falls back to the
/// CPU, says so on stderr.
pub fn select(kind: BackendKind, adapter: Option<&str>) -> prsm::Result<Box<dyn Engine>> {
    let s = prsm::backend::open(kind.into(), adapter)?;
    if let Some(f) = s.fallback {
        eprintln!("note: {f}");
    }
    Ok(s.engine)
}
