//! `--backend`: the library's backends as a clap value, and the fallback notice on stderr.

use clap::builder::PossibleValue;
pub use prsm::backend::BackendKind;
use prsm::batch::Engine;

/// [`BackendKind`] as a command-line value: names and help come from the library's
/// [`BackendKind::name`] and [`BackendKind::summary`], so the list is written once.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BackendArg(pub BackendKind);

impl From<BackendArg> for BackendKind {
    fn from(a: BackendArg) -> Self {
        a.0
    }
}

const VARIANTS: [BackendArg; 6] = [
    BackendArg(BackendKind::ALL[0]),
    BackendArg(BackendKind::ALL[1]),
    BackendArg(BackendKind::ALL[2]),
    BackendArg(BackendKind::ALL[3]),
    BackendArg(BackendKind::ALL[4]),
    BackendArg(BackendKind::ALL[5]),
];

impl clap::ValueEnum for BackendArg {
    fn value_variants<'a>() -> &'a [Self] {
        &VARIANTS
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
