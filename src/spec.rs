//! The spec file (TOML): one instance now; `[sweep]` extends it to many.
//!
//! Parsing is by hand over a `toml::Table` so every unknown key can be reported with the
//! nearest valid one, and every wrong type or value names its key.

use crate::accuracy::ErrorCheck;
use crate::error::{PrsmError, Result};
use crate::model::params::unknown_key;
use crate::model::{Clearances, Params, PARAMS};
use crate::observe::{Channel, ProbeSchedule};
use crate::scenario::keys::{choice_rule, CaseKey, Field, HARMONIC_KEYS, MAX_CYCLES, SPEED_KEYS};
use crate::scenario::{
    HarmonicCase, Scenario, ScenarioKind, SpeedCase, StepChoice, DEFAULT_STEP_FACTOR,
};
use crate::simulate::{Instance, DEFAULT_PROBE_SAMPLES, DEFAULT_RTOL};
use serde::Serialize;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// A parsed spec file.
#[derive(Debug, Clone, Serialize)]
pub struct Spec {
    /// Study name (default: the file stem); a plain name ([`check_plain_name`]), as `prsm run`
    /// writes to `runs/<name>`.
    pub name: String,
    /// Scenario to run.
    pub scenario: ScenarioKind,
    /// Machining-error stream seed (docs/model.md §10). Default 1.
    pub seed: u64,
    /// Model parameters.
    pub model: Params,
    /// Measured clearances replacing the drawn ones (`[model] clearances_file`).
    pub clearances_file: Option<PathBuf>,
    /// `[speed]` settings.
    pub speed: SpeedCase,
    /// `[harmonic]` settings.
    pub harmonic: HarmonicCase,
    /// Fixed step of the RK4 paths.
    pub dt: StepChoice,
    /// Relative tolerance of the reference path.
    pub rtol: f64,
    /// Which instances a sweep re-runs at half the step to measure its numerical error.
    pub error_check: ErrorCheck,
    /// Probe channels.
    pub probes: Vec<Channel>,
    /// Probe samples over the run.
    pub probe_samples: u32,
    /// Poincaré samples (x_N once per load period, over the measuring window) each harmonic
    /// instance writes to the `poincare` column of instances.csv, for the bifurcation diagram
    /// (`prsm plot --bifurcation`). Default 0; left out of the manifest then.
    #[serde(skip_serializing_if = "is_zero")]
    pub poincare: u32,
    /// Requirements on metrics (`[requirements]`: `dyn_stiffness = ">= 1.2e8"`), judged by the
    /// yield (docs/analysis.md). Left out of the manifest when empty, so a spec without them
    /// keeps its fingerprint.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub requirements: Vec<crate::analysis::Requirement>,
    /// `allow_implausible = true`: inputs outside the plausibility bounds of
    /// `crate::scenario::plausible` run anyway. Default false, and then left out of the
    /// manifest, so a spec without it keeps its fingerprint.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub allow_implausible: bool,
    /// The raw `[sweep]` table, interpreted by the sweep module.
    #[serde(skip)]
    pub sweep: Option<Table>,
    /// Directory relative paths in the spec are resolved against.
    #[serde(skip)]
    pub base_dir: PathBuf,
}

const TOP_KEYS: &[&str] = &[
    "name",
    "scenario",
    "seed",
    "model",
    "speed",
    "harmonic",
    "solver",
    "output",
    "sweep",
    "requirements",
    "allow_implausible",
];
const SOLVER_KEYS: &[&str] = &["dt", "step_factor", "rtol", "error_check"];
const OUTPUT_KEYS: &[&str] = &["probes", "probe_samples", "poincare"];

fn is_zero(n: &u32) -> bool {
    *n == 0
}

fn number(section: &str, key: &str, v: &Value) -> Result<f64> {
    match v {
        Value::Float(f) => Ok(*f),
        Value::Integer(i) => Ok(*i as f64),
        other => Err(PrsmError::invalid(
            format!("{section}.{key}"),
            format!("must be a number, found {}", other.type_str()),
            other,
        )),
    }
}

/// A dimensional value: a number in SI units, or a string with a unit of `si` (`"20 um"`),
/// read by `crate::unit::parse_quantity`.
fn quantity(section: &str, key: &str, v: &Value, si: &str) -> Result<f64> {
    match v {
        Value::String(s) => crate::unit::parse_quantity(&format!("{section}.{key}"), s, si),
        other => number(section, key, other),
    }
}

fn integer(section: &str, key: &str, v: &Value, max: u64) -> Result<u64> {
    match v {
        Value::Integer(i) if *i >= 0 && (*i as u64) <= max => Ok(*i as u64),
        Value::Integer(i) => Err(PrsmError::invalid(
            format!("{section}.{key}"),
            format!("must lie in 0..={max}"),
            i,
        )),
        other => Err(PrsmError::invalid(
            format!("{section}.{key}"),
            format!("must be an integer, found {}", other.type_str()),
            other,
        )),
    }
}

fn string<'a>(section: &str, key: &str, v: &'a Value) -> Result<&'a str> {
    v.as_str().ok_or_else(|| {
        PrsmError::invalid(
            format!("{section}.{key}"),
            format!("must be a string, found {}", v.type_str()),
            v,
        )
    })
}

fn table<'a>(key: &str, v: &'a Value) -> Result<&'a Table> {
    v.as_table().ok_or_else(|| {
        PrsmError::invalid(key, format!("must be a table, found {}", v.type_str()), v)
    })
}

/// The rule a name that becomes a path component must follow (see [`check_plain_name`]).
pub const PLAIN_NAME_RULE: &str =
    "must be a plain name: ASCII letters, digits, `-`, `_` and `.` only (no path separators), \
     not empty, not `.` or `..`";

/// Checks that `value` (the setting `param`) is a plain name, safe to join under a directory
/// prsm chooses (`runs/<name>`): a name with a separator or `..` would let a shared spec
/// write outside that directory. `hint` is appended to the rule (how to fix it where the
/// value came from somewhere else than the key itself).
pub fn check_plain_name(param: &str, value: &str, hint: &str) -> Result<()> {
    let plain = !value.is_empty()
        && value != "."
        && value != ".."
        && value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if plain {
        Ok(())
    } else {
        Err(PrsmError::invalid(
            param,
            format!("{PLAIN_NAME_RULE}{hint}"),
            format!("{value:?}"),
        ))
    }
}

fn check_keys(section: &str, t: &Table, valid: &[&str]) -> Result<()> {
    for k in t.keys() {
        if !valid.contains(&k.as_str()) {
            return Err(unknown_key(section, k, valid.iter().copied()));
        }
    }
    Ok(())
}

/// Reads a `[speed]` or `[harmonic]` table into `case`, key by key, from the keys' one
/// declaration (`crate::scenario::keys`).
fn case_section<C>(section: &str, t: &Table, keys: &[CaseKey<C>], case: &mut C) -> Result<()> {
    // Every key is known before any value is read, so a typo is reported first.
    let names: Vec<&str> = keys.iter().map(|d| d.name).collect();
    check_keys(section, t, &names)?;
    for (k, v) in t {
        let key = keys
            .iter()
            .find(|d| d.name == k)
            .expect("keys checked above");
        match key.field {
            Field::Number(f) => *f(case) = quantity(section, k, v, key.unit)?,
            Field::Count(f) => *f(case) = integer(section, k, v, MAX_CYCLES as u64)? as u32,
            Field::OptionalCount(f) => {
                *f(case) = Some(integer(section, k, v, MAX_CYCLES as u64)? as u32)
            }
            Field::Choice { options, set } => {
                let given = string(section, k, v)?;
                match options.iter().position(|o| *o == given) {
                    Some(i) => set(case, i),
                    None => {
                        return Err(PrsmError::invalid(
                            format!("{section}.{k}"),
                            choice_rule(options),
                            given,
                        ))
                    }
                }
            }
        }
    }
    Ok(())
}

impl Spec {
    /// Reads and parses the spec at `path`.
    pub fn from_file(path: &Path) -> Result<Self> {
        Ok(Self::read(path)?.0)
    }

    /// Reads and parses the spec at `path`; returns it with its text, the name a spec without
    /// `name` takes (the file's stem) and the directory its relative paths start from, with
    /// which [`Spec::parse_of`] parses the text again (Python's `prsm.evaluate` does, with
    /// another `[sweep]`).
    pub fn read(path: &Path) -> Result<(Self, String, String, PathBuf)> {
        let text = crate::input::read_text(path, crate::input::SPEC_MAX_BYTES, "spec file")?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "prsm".into());
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let spec = Self::parse_of(&text, &stem, &base, Some(path))?;
        Ok((spec, text, stem, base))
    }

    /// [`Spec::parse`] of text read from `file`, whose name its syntax errors then carry.
    pub fn parse_of(
        text: &str,
        default_name: &str,
        base_dir: &Path,
        file: Option<&Path>,
    ) -> Result<Self> {
        Self::parse(text, default_name, base_dir).map_err(|e| match (e, file) {
            (PrsmError::Spec { message, .. }, Some(path)) => PrsmError::Spec {
                path: path.display().to_string(),
                message,
            },
            (other, _) => other,
        })
    }

    /// The defaults, as a spec with no keys.
    pub fn default_for(scenario: ScenarioKind) -> Self {
        Spec {
            name: "default".into(),
            scenario,
            seed: 1,
            model: Params::default(),
            clearances_file: None,
            speed: SpeedCase::default(),
            harmonic: HarmonicCase::default(),
            dt: StepChoice::AUTO,
            rtol: DEFAULT_RTOL,
            error_check: ErrorCheck::Cell,
            probes: vec![],
            probe_samples: DEFAULT_PROBE_SAMPLES,
            poincare: 0,
            requirements: vec![],
            allow_implausible: false,
            sweep: None,
            base_dir: PathBuf::new(),
        }
    }

    /// Parses spec text; `default_name` names a spec without `name`.
    pub fn parse(text: &str, default_name: &str, base_dir: &Path) -> Result<Self> {
        let root: Table = text.parse().map_err(|e: toml::de::Error| PrsmError::Spec {
            path: "(spec)".into(),
            message: format_toml_error(text, &e),
        })?;
        check_keys("spec", &root, TOP_KEYS)?;
        let kind = match root.get("scenario") {
            None => {
                return Err(PrsmError::invalid(
                    "scenario",
                    "is required: \"speed\" or \"harmonic\"",
                    "(missing)",
                ));
            }
            Some(v) => {
                let name = string("spec", "scenario", v)?;
                match ScenarioKind::ALL.into_iter().find(|k| k.name() == name) {
                    Some(k) => k,
                    None => {
                        return Err(PrsmError::invalid(
                            "scenario",
                            format!(
                                "{}{}",
                                choice_rule(&ScenarioKind::ALL.map(ScenarioKind::name)),
                                crate::suggest::did_you_mean(
                                    name,
                                    ScenarioKind::ALL.map(ScenarioKind::name)
                                )
                            ),
                            name,
                        ))
                    }
                }
            }
        };
        let mut spec = Spec::default_for(kind);
        spec.name = default_name.to_string();
        spec.base_dir = base_dir.to_path_buf();
        if let Some(v) = root.get("name") {
            spec.name = string("spec", "name", v)?.to_string();
            check_plain_name("name", &spec.name, "")?;
        } else {
            check_plain_name(
                "name",
                &spec.name,
                " (the default name is the spec's file name without .toml; set `name = \"…\"` in the spec)",
            )?;
        }
        if let Some(v) = root.get("allow_implausible") {
            spec.allow_implausible = v.as_bool().ok_or_else(|| {
                PrsmError::invalid(
                    "allow_implausible",
                    format!("must be true or false, found {}", v.type_str()),
                    v,
                )
            })?;
        }
        if let Some(v) = root.get("seed") {
            spec.seed = integer("spec", "seed", v, u64::MAX >> 1)?;
        }
        if let Some(v) = root.get("model") {
            let t = table("model", v)?;
            for (k, v) in t {
                if k == "clearances_file" {
                    spec.clearances_file = Some(base_dir.join(string("model", k, v)?));
                    continue;
                }
                let Some(p) = PARAMS.iter().find(|p| p.key == k) else {
                    return Err(unknown_key(
                        "model",
                        k,
                        PARAMS.iter().map(|p| p.key).chain(["clearances_file"]),
                    ));
                };
                // A string is a quantity with a unit, whose message names the key's unit
                // (dimensionless here); a float is refused as in every integer key.
                let x = if p.integer && !matches!(v, Value::String(_)) {
                    integer("model", k, v, u32::MAX as u64)? as f64
                } else {
                    quantity("model", k, v, p.unit)?
                };
                spec.model.set(k, x)?;
            }
        }
        if let Some(v) = root.get("speed") {
            case_section("speed", table("speed", v)?, SPEED_KEYS, &mut spec.speed)?;
        }
        if let Some(v) = root.get("harmonic") {
            case_section(
                "harmonic",
                table("harmonic", v)?,
                HARMONIC_KEYS,
                &mut spec.harmonic,
            )?;
        }
        if let Some(v) = root.get("solver") {
            let t = table("solver", v)?;
            check_keys("solver", t, SOLVER_KEYS)?;
            let factor = match t.get("step_factor") {
                Some(v) => number("solver", "step_factor", v)?,
                None => DEFAULT_STEP_FACTOR,
            };
            spec.dt = StepChoice::Auto(factor);
            if let Some(v) = t.get("dt") {
                spec.dt = match v {
                    Value::String(s) if s == "auto" => StepChoice::Auto(factor),
                    Value::String(s) => {
                        return Err(PrsmError::invalid(
                            "solver.dt",
                            "must be \"auto\" or a step in seconds",
                            s,
                        ))
                    }
                    _ if t.contains_key("step_factor") => {
                        return Err(PrsmError::invalid(
                            "solver.step_factor",
                            "applies to dt = \"auto\" only; give either a step or a factor",
                            factor,
                        ))
                    }
                    v => StepChoice::Fixed(number("solver", "dt", v)?),
                };
            }
            if let Some(v) = t.get("error_check") {
                spec.error_check = match v.as_str().and_then(ErrorCheck::parse) {
                    Some(e) => e,
                    None => {
                        return Err(PrsmError::invalid(
                            "solver.error_check",
                            "must be \"cell\", \"all\" or \"off\"",
                            v,
                        ))
                    }
                };
            }
            if let Some(v) = t.get("rtol") {
                spec.rtol = number("solver", "rtol", v)?;
            }
        }
        if let Some(v) = root.get("output") {
            let t = table("output", v)?;
            check_keys("output", t, OUTPUT_KEYS)?;
            if let Some(v) = t.get("probes") {
                let arr = v.as_array().ok_or_else(|| {
                    PrsmError::invalid("output.probes", "must be an array of channel names", v)
                })?;
                spec.probes = arr
                    .iter()
                    .map(|c| Channel::parse(string("output", "probes", c)?))
                    .collect::<Result<_>>()?;
            }
            if let Some(v) = t.get("probe_samples") {
                spec.probe_samples = integer("output", "probe_samples", v, u32::MAX as u64)? as u32;
            }
            if let Some(v) = t.get("poincare") {
                let max = crate::observe::steady::POINCARE_MAX as u64;
                spec.poincare = integer("output", "poincare", v, max)? as u32;
            }
        }
        if let Some(v) = root.get("requirements") {
            spec.requirements =
                crate::analysis::requirement::from_table(table("requirements", v)?)?;
            let metrics: Vec<String> = crate::metric::names(kind)
                .iter()
                .map(|m| m.to_string())
                .collect();
            crate::analysis::requirement::check_metrics(
                &spec.requirements,
                "requirements",
                &metrics,
            )?;
        }
        spec.sweep = match root.get("sweep") {
            Some(v) => Some(table("sweep", v)?.clone()),
            None => None,
        };
        // Check the values now, so a bad spec fails before any work.
        spec.model.validate()?;
        spec.scenario().validate()?;
        ProbeSchedule::new(spec.probe_samples, 1)?;
        Ok(spec)
    }

    /// The scenario with its settings.
    pub fn scenario(&self) -> Scenario {
        match self.scenario {
            ScenarioKind::Speed => Scenario::Speed(self.speed.clone()),
            ScenarioKind::Harmonic => Scenario::Harmonic(self.harmonic.clone()),
        }
    }

    /// Clearances for error draw `draw`: the measured file when given, else drawn (docs/model.md §10).
    pub fn clearances(&self, params: &Params, draw: u64) -> Result<Clearances> {
        match &self.clearances_file {
            Some(f) => Clearances::read_csv(f, params.rollers as usize, params.threads as usize),
            None => Ok(Clearances::drawn(params, self.seed, draw)),
        }
    }

    /// The single instance this spec describes, with error draw `draw`.
    pub fn instance(&self, draw: u64) -> Result<Instance> {
        let c = self.clearances(&self.model, draw)?;
        Instance::builder(self.model.clone(), c, self.scenario())
            .step(self.dt)
            .rtol(self.rtol)
            .probes(self.probes.clone(), self.probe_samples)
            .allow_implausible(self.allow_implausible)
            .build()
    }
}

/// A TOML error as "line L, column C: message".
fn format_toml_error(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!(
                "malformed TOML at line {line}, column {col}: {}",
                e.message()
            )
        }
        None => format!("malformed TOML: {}", e.message()),
    }
}
