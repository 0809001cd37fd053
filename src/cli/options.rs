//! Option groups that several commands take, declared once and flattened into each
//! (`#[command(flatten)]`), so a flag is spelt, documented and read the same everywhere.
//!
//! `--out` is not among them: it is a run directory with a derived default (`run`), a required
//! directory (`merge`), a directory with a fixed default (`reproduce`) or a file (`stats`,
//! `plot`), and one declaration would lose either clap's required check or the defaults.

use super::backend::{select, BackendArg};
use prsm::batch::Engine;

/// `--adapter`: the GPU adapter(s) the gpu backend runs on.
#[derive(Debug, Clone, clap::Args)]
pub struct AdapterOpt {
    /// GPU adapter: its number in `prsm info --adapters`, part of its name, or `all` (spread the
    /// run over every adapter) [default: WGPU_ADAPTER_NAME, else wgpu's choice].
    #[arg(long)]
    pub adapter: Option<String>,
}

impl AdapterOpt {
    /// The value given, as [`prsm::backend::open`] takes it.
    pub fn get(&self) -> Option<&str> {
        self.adapter.as_deref()
    }
}

/// `--backend` and `--adapter`: the engine a batch command runs on.
#[derive(Debug, Clone, clap::Args)]
pub struct EngineOpts {
    /// Backend to run on (auto: gpu on a hardware adapter, cpu-simd-f32 on a software one, else
    /// cpu-simd, with a notice).
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: BackendArg,
    #[command(flatten)]
    pub adapter: AdapterOpt,
}

impl EngineOpts {
    /// Builds the engine (see [`select`]).
    pub fn select(&self) -> prsm::Result<Box<dyn Engine>> {
        select(self.backend, self.adapter.get())
    }
}

/// `--quiet`: what a long command prints while and after it runs.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct QuietOpt {
    /// No progress bar and no closing summary (errors and warnings still print).
    #[arg(long)]
    pub quiet: bool,
}

/// `--unverified`: how a command that reads a run's rows trusts them.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct VerifyOpt {
    /// Use instances.csv as it is, without checking it against manifest.json and its seal (for
    /// a file edited on purpose; docs/reliability.md).
    #[arg(long)]
    pub unverified: bool,
}

impl VerifyOpt {
    /// The trust this option asks for.
    pub fn trust(&self) -> prsm::sweep::verify::Trust {
        prsm::sweep::verify::Trust::unverified(self.unverified)
    }

    /// Checks `dir`'s `instances.csv` against `m` before anything is computed from it, and
    /// prints what the check says the user should know.
    pub fn check(&self, dir: &std::path::Path, m: &prsm::output::Manifest) -> prsm::Result<()> {
        let v = prsm::sweep::verify::instances(dir, m, self.trust())?;
        for n in v.notes {
            eprintln!("note: {n}");
        }
        Ok(())
    }
}
