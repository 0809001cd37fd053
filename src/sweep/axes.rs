//! Sweep axes: which spec key an axis sets, and the values it takes.
//!
//! An axis may name any numeric key of `[model]`, or of the scenario's own section (`[speed]` or
//! `[harmonic]`), bare (`frequency`) or qualified (`harmonic.frequency`). Its values are a list,
//! a log- or linear-spaced range (grids), or a distribution (monte-carlo, lhs, sobol, morris).

use super::sampling::normal_quantile;
use crate::error::{PrsmError, Result};
use crate::model::params::unknown_key;
use crate::model::{Params, PARAMS};
use crate::scenario::keys::{self as case_keys, CaseKey, HARMONIC_KEYS, MAX_CYCLES, SPEED_KEYS};
use crate::scenario::ScenarioKind;
use crate::scenario::{HarmonicCase, SpeedCase};
use serde::Serialize;
use toml::Value;

/// The spec section an axis writes into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Section {
    /// `[model]`.
    Model,
    /// `[speed]`.
    Speed,
    /// `[harmonic]`.
    Harmonic,
}

impl Section {
    /// Section name as in the spec.
    pub fn name(self) -> &'static str {
        match self {
            Section::Model => "model",
            Section::Speed => "speed",
            Section::Harmonic => "harmonic",
        }
    }
}

/// A key an axis can set: its section, its bare name, and whether it takes integers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct AxisKey {
    /// Section the key lives in.
    pub section: Section,
    /// Bare key, as written in the section and in CSV headers.
    pub name: &'static str,
    /// True for integer keys (rollers, threads, starts, cycles).
    pub integer: bool,
}

/// Every key an axis may name for `scenario`, `[model]` first.
pub fn sweepable_keys(scenario: ScenarioKind) -> Vec<AxisKey> {
    let mut keys: Vec<AxisKey> = PARAMS
        .iter()
        .map(|p| AxisKey {
            section: Section::Model,
            name: p.key,
            integer: p.integer,
        })
        .collect();
    let section = match scenario {
        ScenarioKind::Speed => Section::Speed,
        ScenarioKind::Harmonic => Section::Harmonic,
    };
    let own = match scenario {
        ScenarioKind::Speed => sweepable(SPEED_KEYS),
        ScenarioKind::Harmonic => sweepable(HARMONIC_KEYS),
    };
    keys.extend(own.into_iter().map(|(name, integer)| AxisKey {
        section,
        name,
        integer,
    }));
    keys
}

/// (name, integer) of the keys of one scenario section an axis may set.
fn sweepable<C>(keys: &[CaseKey<C>]) -> Vec<(&'static str, bool)> {
    keys.iter()
        .filter(|k| k.sweepable())
        .map(|k| (k.name, k.integer()))
        .collect()
}

/// Resolves an axis name (bare or `section.key`) for `scenario`, or says what is wrong with it:
/// the nearest valid key for a typo, the right scenario for a key of the other one.
pub fn resolve_key(scenario: ScenarioKind, raw: &str) -> Result<AxisKey> {
    let keys = sweepable_keys(scenario);
    let (section, bare) = match raw.split_once('.') {
        Some((s, k)) => (Some(s), k),
        None => (None, raw),
    };
    if let Some(k) = keys
        .iter()
        .find(|k| k.name == bare && section.is_none_or(|s| s == k.section.name()))
    {
        return Ok(*k);
    }
    let other = match scenario {
        ScenarioKind::Speed => ScenarioKind::Harmonic,
        ScenarioKind::Harmonic => ScenarioKind::Speed,
    };
    let other = (other.name(), case_keys::names(other, true));
    if other.1.contains(&bare) && section.is_none_or(|s| s == other.0) {
        return Err(PrsmError::invalid(
            format!("sweep.axes.{raw}"),
            format!(
                "is a [{}] key, which has no effect in a {} scenario",
                other.0,
                scenario.name()
            ),
            raw,
        ));
    }
    let names: Vec<String> = keys.iter().map(|k| k.name.to_string()).collect();
    let mut e = unknown_key("sweep.axes", raw, names.iter().map(String::as_str));
    if let PrsmError::InvalidParameter { rule, .. } = &mut e {
        rule.push_str(" (an axis names a numeric [model] or [");
        rule.push_str(scenario.name());
        rule.push_str("] key)");
    }
    Err(e)
}

/// The settings one axis value is written into.
#[derive(Debug, Clone)]
pub struct Settings {
    /// `[model]`.
    pub model: Params,
    /// `[speed]`.
    pub speed: SpeedCase,
    /// `[harmonic]`.
    pub harmonic: HarmonicCase,
}

impl AxisKey {
    /// Writes `value` into `s`. Integer keys must get integral values.
    pub fn apply(&self, s: &mut Settings, value: f64) -> Result<()> {
        let max = match self.section {
            Section::Model => u32::MAX,
            Section::Speed | Section::Harmonic => MAX_CYCLES,
        };
        if self.integer
            && !(value.is_finite() && value.fract() == 0.0 && value >= 0.0 && value <= max as f64)
        {
            return Err(PrsmError::invalid(
                self.qualified(),
                "must be a non-negative integer",
                value,
            ));
        }
        match self.section {
            Section::Model => s.model.set(self.name, value),
            Section::Speed => {
                set_case(SPEED_KEYS, self.name, &mut s.speed, value);
                Ok(())
            }
            Section::Harmonic => {
                set_case(HARMONIC_KEYS, self.name, &mut s.harmonic, value);
                Ok(())
            }
        }
    }

    /// The key's SI unit (`-` or empty for a dimensionless number or a count).
    pub fn unit(&self) -> &'static str {
        match self.section {
            Section::Model => PARAMS
                .iter()
                .find(|p| p.key == self.name)
                .map_or("-", |p| p.unit),
            Section::Speed | Section::Harmonic => case_keys::unit(self.name).unwrap_or(""),
        }
    }

    /// `section.key`.
    pub fn qualified(&self) -> String {
        format!("{}.{}", self.section.name(), self.name)
    }
}

/// Writes `value` into the sweepable key `name` of a case ([`sweepable_keys`] only resolves
/// those).
fn set_case<C>(keys: &[CaseKey<C>], name: &str, case: &mut C, value: f64) {
    keys.iter()
        .find(|k| k.name == name)
        .and_then(|k| k.set_number(case, value))
        .unwrap_or_else(|| unreachable!("{name} is not a sweepable key"))
}

/// A distribution a monte-carlo or lhs axis samples from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Distribution {
    /// `{ uniform = [lo, hi] }`: uniform on [lo, hi].
    Uniform(f64, f64),
    /// `{ normal = [mean, sd] }`: normal with that mean and standard deviation.
    Normal(f64, f64),
    /// `{ lognormal = [median, sigma] }`: exp of a normal with mean ln(median) and sd sigma.
    Lognormal(f64, f64),
    /// `{ loguniform = [lo, hi] }`: ln x uniform on [ln lo, ln hi] (0 < lo < hi), for a range
    /// that spans decades.
    Loguniform(f64, f64),
}

impl Distribution {
    /// The value at probability `u` in (0, 1) (the inverse CDF).
    pub fn quantile(&self, u: f64) -> f64 {
        match *self {
            Distribution::Uniform(lo, hi) => lo + u * (hi - lo),
            Distribution::Normal(mean, sd) => mean + sd * normal_quantile(u),
            Distribution::Lognormal(median, sigma) => median * (sigma * normal_quantile(u)).exp(),
            Distribution::Loguniform(lo, hi) => lo * (hi / lo).powf(u),
        }
    }

    /// True when the support is a finite interval (the quantiles at 0 and 1 are finite), which
    /// the Morris levels need at their ends.
    pub fn is_bounded(&self) -> bool {
        matches!(
            self,
            Distribution::Uniform(..) | Distribution::Loguniform(..)
        )
    }
}

/// The values of an axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AxisValues {
    /// A grid axis: these values, in this order.
    Grid(Vec<f64>),
    /// A random axis (monte-carlo, lhs): one value per sample from this distribution.
    Random(Distribution),
}

/// One axis of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// The key it sets.
    pub key: AxisKey,
    /// Its values.
    pub values: AxisValues,
}

impl Axis {
    /// True for grid axes.
    pub fn is_grid(&self) -> bool {
        matches!(self.values, AxisValues::Grid(_))
    }
    /// Number of grid values (1 for a random axis).
    pub fn len(&self) -> u64 {
        match &self.values {
            AxisValues::Grid(v) => v.len() as u64,
            AxisValues::Random(_) => 1,
        }
    }
    /// Never true: an empty axis is rejected when parsed.
    pub fn is_empty(&self) -> bool {
        false
    }
}

const RANGE_KEYS: &[&str] = &[
    "log",
    "linear",
    "n",
    "uniform",
    "normal",
    "lognormal",
    "loguniform",
];

/// An axis value: a number in SI units, or a string with a unit of `si` (`"20 um"`).
fn num(key: &str, v: &Value, si: &str) -> Result<f64> {
    let x = match v {
        Value::Float(f) => *f,
        Value::Integer(i) => *i as f64,
        Value::String(s) => crate::unit::parse_quantity(key, s, si)?,
        other => {
            return Err(PrsmError::invalid(
                key,
                format!("must be a number, found {}", other.type_str()),
                other,
            ))
        }
    };
    if !x.is_finite() {
        return Err(PrsmError::invalid(key, "must be finite", x));
    }
    Ok(x)
}

fn pair(key: &str, v: &Value, si: &str) -> Result<(f64, f64)> {
    match v.as_array().map(Vec::as_slice) {
        Some([a, b]) => Ok((num(key, a, si)?, num(key, b, si)?)),
        _ => Err(PrsmError::invalid(
            key,
            "must be a pair [a, b] of numbers",
            v,
        )),
    }
}

/// What a sweep's mode lets an axis hold.
#[derive(Debug, Clone, Copy)]
pub struct AxisRules {
    /// Distributions (random axes): every mode but grid and points.
    pub random: bool,
    /// A value listed twice: only with `mode = "points"`, whose lists are zipped into points
    /// (two points may share a clearance); in a grid a value names a cell, so twice is a slip.
    pub repeats: bool,
}

/// Parses `[sweep.axes] raw = value` under the sweep mode's [`AxisRules`].
pub fn parse_axis(scenario: ScenarioKind, raw: &str, v: &Value, rules: AxisRules) -> Result<Axis> {
    let random_allowed = rules.random;
    let key = resolve_key(scenario, raw)?;
    let si = key.unit();
    let at = format!("sweep.axes.{raw}");
    let values = match v {
        Value::Array(items) => {
            if items.is_empty() {
                return Err(PrsmError::invalid(
                    at,
                    "is empty: give at least one value",
                    "[]",
                ));
            }
            // An integer key takes TOML integers, in a list as in a scalar (`[model] rollers`,
            // `[harmonic] settle_cycles`): `2.0` is refused in both, with the same words.
            if let Some(x) = items
                .iter()
                .find(|x| key.integer && !matches!(x, Value::Integer(_)))
            {
                return Err(PrsmError::invalid(
                    at,
                    format!("must be an integer, found {}", x.type_str()),
                    x,
                ));
            }
            let vals = items
                .iter()
                .map(|x| num(&at, x, si))
                .collect::<Result<Vec<f64>>>()?;
            AxisValues::Grid(vals)
        }
        Value::Table(t) => {
            for k in t.keys() {
                if !RANGE_KEYS.contains(&k.as_str()) {
                    return Err(unknown_key(&at, k, RANGE_KEYS.iter().copied()));
                }
            }
            let forms: Vec<&str> = [
                "log",
                "linear",
                "uniform",
                "normal",
                "lognormal",
                "loguniform",
            ]
            .into_iter()
            .filter(|k| t.contains_key(*k))
            .collect();
            let form =
                match forms.as_slice() {
                    [one] => *one,
                    [] => return Err(PrsmError::invalid(
                        at,
                        "needs one of log, linear (with n), uniform, normal, lognormal, loguniform",
                        v,
                    )),
                    _ => {
                        return Err(PrsmError::invalid(
                            at,
                            format!("gives {} forms; give exactly one", forms.join(" and ")),
                            v,
                        ))
                    }
                };
            let fk = format!("{at}.{form}");
            let (a, b) = pair(&fk, &t[form], si)?;
            match form {
                "log" | "linear" => {
                    let nk = format!("{at}.n");
                    let n = match t.get("n") {
                        Some(Value::Integer(n)) if *n >= 2 => *n as u64,
                        Some(Value::Integer(n)) => {
                            return Err(PrsmError::invalid(
                                nk,
                                "must be >= 2 (use a list for one value)",
                                n,
                            ))
                        }
                        Some(other) => {
                            return Err(PrsmError::invalid(
                                nk,
                                format!("must be an integer, found {}", other.type_str()),
                                other,
                            ))
                        }
                        None => {
                            return Err(PrsmError::invalid(
                                nk,
                                format!("is required with {form}"),
                                "(missing)",
                            ))
                        }
                    };
                    if n > 100_000_000 {
                        return Err(PrsmError::invalid(nk, "must be at most 1e8", n));
                    }
                    if b <= a {
                        return Err(PrsmError::invalid(
                            fk,
                            format!("is empty or reversed: [{a:e}, {b:e}] needs a < b"),
                            format!("[{a:e}, {b:e}]"),
                        ));
                    }
                    if form == "log" && a <= 0.0 {
                        return Err(PrsmError::invalid(
                            fk,
                            "must have both ends > 0 for a log range",
                            a,
                        ));
                    }
                    let vals: Vec<f64> = (0..n)
                        .map(|i| {
                            if i == n - 1 {
                                b
                            } else {
                                let x = i as f64 / (n - 1) as f64;
                                if form == "log" {
                                    a * (b / a).powf(x)
                                } else {
                                    a + (b - a) * x
                                }
                            }
                        })
                        .collect();
                    AxisValues::Grid(vals)
                }
                dist => {
                    if t.contains_key("n") {
                        return Err(PrsmError::invalid(
                            format!("{at}.n"),
                            "applies to log and linear ranges; a distribution gets one value per sample",
                            &t["n"],
                        ));
                    }
                    if !random_allowed {
                        return Err(PrsmError::invalid(
                            at,
                            format!("a {dist} distribution needs sweep.mode = \"monte-carlo\", \"lhs\", \"sobol\" or \"morris\" (grid and points take lists)"),
                            dist,
                        ));
                    }
                    let d = match dist {
                        "uniform" if b > a => Distribution::Uniform(a, b),
                        "uniform" => {
                            return Err(PrsmError::invalid(
                                fk,
                                "is empty or reversed: needs lo < hi",
                                format!("[{a:e}, {b:e}]"),
                            ))
                        }
                        "normal" if b > 0.0 => Distribution::Normal(a, b),
                        "normal" => {
                            return Err(PrsmError::invalid(
                                fk,
                                "needs a standard deviation > 0: [mean, sd]",
                                b,
                            ))
                        }
                        "loguniform" if a > 0.0 && b > a => Distribution::Loguniform(a, b),
                        "loguniform" => {
                            return Err(PrsmError::invalid(
                                fk,
                                "needs [lo, hi] with 0 < lo < hi",
                                format!("[{a:e}, {b:e}]"),
                            ))
                        }
                        _ if a > 0.0 && b > 0.0 => Distribution::Lognormal(a, b),
                        _ => {
                            return Err(PrsmError::invalid(
                                fk,
                                "needs [median, sigma] with median > 0 and sigma > 0",
                                format!("[{a:e}, {b:e}]"),
                            ))
                        }
                    };
                    if key.integer {
                        return Err(PrsmError::invalid(
                            at,
                            "is an integer key: give a list, not a distribution",
                            dist,
                        ));
                    }
                    AxisValues::Random(d)
                }
            }
        }
        other => {
            return Err(PrsmError::invalid(
                at,
                format!(
                "must be a list of values or a table such as {{ log = [a, b], n = N }}, found {}",
                other.type_str()
            ),
                other,
            ))
        }
    };
    if let AxisValues::Grid(vals) = &values {
        let mut sorted = vals.clone();
        sorted.sort_by(f64::total_cmp);
        let repeat = sorted.windows(2).find(|w| w[0] == w[1]);
        if let Some(w) = repeat.filter(|_| !rules.repeats) {
            return Err(PrsmError::invalid(
                at,
                "repeats a value: each value names one grid cell",
                w[0],
            ));
        }
        if key.integer {
            if let Some(x) = vals.iter().find(|x| x.fract() != 0.0 || **x < 0.0) {
                return Err(PrsmError::invalid(
                    at,
                    "is an integer key: every value must be a non-negative integer",
                    x,
                ));
            }
        }
    }
    Ok(Axis { key, values })
}
