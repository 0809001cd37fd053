//! `--backend`: the library's backends as a clap value, and the fallback notice on stderr.

use clap::builder::PossibleValue;
pub use prsm::backend::BackendKind;
use prsm::batch::Engine;

/// [`BackendKind`] as the value of a batch command's `--backend` (run, validate, reproduce,
/// bench): names and help come from the library's [`BackendKind::name`] and
/// [`BackendKind::summary`], so the list is written once. `cpu-f32`, which runs one instance
/// only, is left out of the help; given anyway, [`select`] refuses it with the library's
/// message (exit code 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BackendArg(pub BackendKind);

impl From<BackendArg> for BackendKind {
    fn from(a: BackendArg) -> Self {
        a.0
    }
}

/// Every backend, wrapped: clap's `value_variants` hands out a slice of the value type.
const VARIANTS: [BackendArg; BackendKind::ALL.len()] = {
    let mut v = [BackendArg(BackendKind::Auto); BackendKind::ALL.len()];
    let mut i = 0;
    while i < v.len() {
        v[i] = BackendArg(BackendKind::ALL[i]);
        i += 1;
    }
    v
};

impl clap::ValueEnum for BackendArg {
    fn value_variants<'a>() -> &'a [Self] {
        &VARIANTS
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(
            PossibleValue::new(self.0.name())
                .help(self.0.summary())
                .hide(!self.0.runs_batches()),
        )
    }
}

/// [`BackendKind`] as the value of `prsm simulate --backend`: the library's
/// [`BackendKind::ONE_INSTANCE`] list, the integrators that run one instance with its probes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OneInstanceArg(pub BackendKind);

/// [`BackendKind::ONE_INSTANCE`], wrapped for clap.
const ONE_INSTANCE: [OneInstanceArg; BackendKind::ONE_INSTANCE.len()] = {
    let mut v = [OneInstanceArg(BackendKind::Reference); BackendKind::ONE_INSTANCE.len()];
    let mut i = 0;
    while i < v.len() {
        v[i] = OneInstanceArg(BackendKind::ONE_INSTANCE[i]);
        i += 1;
    }
    v
};

impl clap::ValueEnum for OneInstanceArg {
    fn value_variants<'a>() -> &'a [Self] {
        &ONE_INSTANCE
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.0.name()).help(self.0.summary()))
    }
}

/// Builds the engine for `kind` (see [`prsm::backend::open`]); when `auto` falls back to the
/// CPU, says so on stderr.
pub fn select(
    kind: impl Into<BackendKind>,
    adapter: Option<&str>,
) -> prsm::Result<Box<dyn Engine>> {
    let s = prsm::backend::open(kind.into(), adapter)?;
    if let Some(f) = s.fallback {
        eprintln!("note: {f}");
    }
    Ok(s.engine)
}
