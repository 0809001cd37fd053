//! One case of the seed paper behind one trait, and [`Case`], the handle that names it in
//! `report.json` and on the command line.
//!
//! A case is a type implementing [`PaperCase`] in its own file under `cases/`, registered once
//! in [`CASES`]; nothing else dispatches on cases.

use super::analysis::{Analysis, Claim};
use super::cases::CASES;
use crate::error::{PrsmError, Result};
use crate::spec::Spec;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::hash::{Hash, Hasher};
use std::path::Path;
use toml::Table;

/// Instances validated against the reference in a `--quick` run, whatever the case: the
/// reductions are for trends in minutes, one instance shows the backend agrees.
pub const QUICK_VALIDATION_SAMPLE: u64 = 1;

/// One case of the seed paper: its preset, its `--quick` reduction, the seed's claims it checks
/// and the analysis that sets our numbers against them.
pub trait PaperCase: Sync {
    /// Name of the case: its directory, its preset's stem, its `case` in `report.json`.
    fn name(&self) -> &'static str;

    /// One-line title.
    fn title(&self) -> &'static str;

    /// The preset: the text of `sweeps/<name>.toml` (embedded with `include_str!`, so
    /// `prsm reproduce` works from any directory).
    fn preset(&self) -> &'static str;

    /// The `--quick` reduction, applied to the parsed preset: few draws, few axis points, short
    /// runs that keep the trends the tests check, not the exact numbers.
    fn quick_reduce(&self, root: &mut Table);

    /// Instances compared against the reference after the full run (spread over the sweep).
    fn validation_sample(&self) -> u64;

    /// The seed's statements this case sets our numbers against, in the order of its findings.
    fn claims(&self) -> Vec<Claim>;

    /// Our numbers from the CSV files of the run directory `dir` (run from `spec`) against
    /// [`claims`](PaperCase::claims); writes the case's plots into `dir`.
    fn analyse(&self, dir: &Path, spec: &Spec) -> Result<Analysis>;
}

/// A registered case. It serialises as its name (`"case": "fig11"` in `report.json`) and
/// compares, hashes and prints by name.
#[derive(Clone, Copy)]
pub struct Case(pub &'static dyn PaperCase);

impl Case {
    /// The case's implementation.
    pub fn paper_case(self) -> &'static dyn PaperCase {
        self.0
    }

    /// Name of the case (its directory and spec file stem).
    pub fn name(self) -> &'static str {
        self.0.name()
    }

    /// The case by name.
    pub fn from_name(name: &str) -> Option<Case> {
        CASES.iter().copied().find(|c| c.name() == name)
    }

    /// One-line title.
    pub fn title(self) -> &'static str {
        self.0.title()
    }

    /// The preset: the text of `sweeps/<case>.toml`.
    pub fn preset(self) -> &'static str {
        self.0.preset()
    }

    /// Instances compared against the reference after the run (spread over the sweep).
    pub fn validation_sample(self, quick: bool) -> u64 {
        if quick {
            QUICK_VALIDATION_SAMPLE
        } else {
            self.0.validation_sample()
        }
    }

    /// The seed's statements the case checks, in the order of its findings.
    pub fn claims(self) -> Vec<Claim> {
        self.0.claims()
    }

    /// The spec text to run: the preset, or its `--quick` reduction.
    pub fn spec_text(self, quick: bool) -> Result<String> {
        if !quick {
            return Ok(self.preset().to_string());
        }
        let mut root: Table =
            self.preset()
                .parse()
                .map_err(|e: toml::de::Error| PrsmError::Spec {
                    path: format!("sweeps/{}.toml", self.name()),
                    message: e.to_string(),
                })?;
        self.0.quick_reduce(&mut root);
        Ok(format!(
            "# {}: `prsm reproduce --quick` reduction of sweeps/{}.toml\n{root}",
            self.name(),
            self.name()
        ))
    }

    /// The parsed spec to run.
    pub fn spec(self, quick: bool) -> Result<Spec> {
        Spec::parse(&self.spec_text(quick)?, self.name(), Path::new("."))
    }

    /// Analyses the run directory `dir` (run from `spec`) and writes its plots there.
    pub fn analyse(self, dir: &Path, spec: &Spec) -> Result<Analysis> {
        self.0.analyse(dir, spec)
    }
}

impl fmt::Debug for Case {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_tuple("Case").field(&self.name()).finish()
    }
}

impl fmt::Display for Case {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl PartialEq for Case {
    fn eq(&self, other: &Case) -> bool {
        self.name() == other.name()
    }
}

impl Eq for Case {}

impl Hash for Case {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.name().hash(state);
    }
}

impl Serialize for Case {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Case {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Case, D::Error> {
        let name = String::deserialize(d)?;
        Case::from_name(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "unknown case `{name}`, expected one of {}",
                CASES
                    .iter()
                    .map(|c| format!("`{}`", c.name()))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
    }
}
