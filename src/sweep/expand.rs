//! Expansion of a `[sweep]` into instances, lazily: an instance is rebuilt from its id alone.
//!
//! # Expansion order (stable; instance ids depend on it)
//!
//! Axes are ordered by `sweep.order` when given, else alphabetically by key (TOML tables are
//! unordered, so the file's order carries no meaning). Grid axes span the cells, the last grid
//! axis varying fastest; monte-carlo and lhs add `samples` points per cell (sobol and morris the
//! rows of their design, [`crate::sensitivity::design`]); each point is run for `draws`
//! machining-error draws (always 1 in sobol and morris, whose draw is the design's
//! `error_pattern` factor when it has one, else 0). A monte-carlo or lhs spec that does not
//! give `draws` runs each sample once with its own pattern, draw = sample, so the error pattern
//! is sampled with the random axes instead of one pattern serving every sample:
//!
//! ```text
//! id   = (cell · samples + sample) · draws + draw
//! cell = Σ_k i_k · Π_{j>k} n_j          (i_k: value index on grid axis k, n_j: its length)
//! ```
//!
//! A random axis's value at `sample` depends only on (seed, axis key, sample), so it is the same in
//! every cell (common random numbers across the grid axes too). The draw fixes ξ through
//! [`crate::model::Clearances::drawn`], which depends only on (seed, draw, interface, roller,
//! thread): the same draw is the same error pattern at every other axis value. With a pattern
//! per sample, sample s is draw s in every cell: the grid cells still share their patterns.

use super::axes::{parse_axis, resolve_key, Axis, AxisRules, AxisValues, Settings};
use super::sampling::{axis_key, uniform, Permutation};
use crate::error::{PrsmError, Result};
use crate::model::params::unknown_key;
use crate::model::Clearances;
use crate::scenario::ScenarioKind;
use crate::scenario::{Scenario, StepChoice};
use crate::sensitivity::design::{self, Design, ERROR_PATTERN};
use crate::simulate::Instance;
use crate::spec::Spec;
use serde::Serialize;
use toml::Value;

mod mode;
mod points;
pub use mode::Mode;
pub use points::PlanCheck;

const SWEEP_KEYS: &[&str] = &[
    "mode",
    "draws",
    "samples",
    "axes",
    "order",
    "second_order",
    "trajectories",
    "levels",
    "error_pattern",
    "dummy",
];

/// Where an instance sits in the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Location {
    /// Grid cell.
    pub cell: u64,
    /// Sample within the cell (0 for grids).
    pub sample: u64,
    /// Machining-error draw.
    pub draw: u64,
}

/// An expanded sweep: enough to build any instance from its id.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The spec the sweep varies (its `sweep` table removed).
    pub base: Spec,
    /// Mode.
    pub mode: Mode,
    /// Machining-error draws per point.
    pub draws: u64,
    /// Points per cell: `samples` for monte-carlo and lhs, 1 for grids, the design's rows for
    /// sobol and morris.
    pub samples: u64,
    /// The sensitivity design (sobol and morris).
    pub design: Option<Design>,
    /// Axes in expansion order.
    pub axes: Vec<Axis>,
    /// Number of grid cells.
    pub cells: u64,
    /// Number of instances.
    pub total: u64,
    /// The `[sweep]` table as given (for the manifest).
    pub original_sweep: Option<toml::Table>,
    /// Stream keys of the axes (used by random axes).
    keys: Vec<u64>,
    /// Stratum permutations of the random axes (lhs).
    perms: Vec<Option<Permutation>>,
    /// Design column of each axis (random axes of sobol and morris).
    columns: Vec<Option<usize>>,
    /// Design column of the `error_pattern` factor.
    pattern: Option<usize>,
    /// Monte-carlo or lhs without `draws`: sample s uses machining-error draw s.
    pattern_per_sample: bool,
    /// What a user should know about this spec's choices before it runs.
    notices: Vec<String>,
    /// The measured clearances, read once, when the spec gives `clearances_file`.
    measured: Option<Clearances>,
}

fn positive_integer(key: &str, v: &Value) -> Result<u64> {
    match v {
        Value::Integer(i) if *i >= 1 => Ok(*i as u64),
        Value::Integer(i) => Err(PrsmError::invalid(key, "must be >= 1", i)),
        other => Err(PrsmError::invalid(
            key,
            format!("must be an integer, found {}", other.type_str()),
            other,
        )),
    }
}

/// The value index of each grid axis (`lens[k]` its length; `None` for a random axis, index 0)
/// in grid cell `cell`: the last grid axis varies fastest; with `mode = "points"`, whose lists
/// are zipped, every index is `cell`.
pub fn grid_digits(mode: Mode, cell: u64, lens: &[Option<u64>]) -> Vec<u64> {
    if mode == Mode::Points {
        return vec![cell; lens.len()];
    }
    let mut idx = vec![0u64; lens.len()];
    let mut rest = cell;
    for (k, len) in lens.iter().enumerate().rev() {
        if let Some(n) = len {
            idx[k] = rest % n;
            rest /= n;
        }
    }
    idx
}

/// The number of points of a `mode = "points"` sweep: the common length of its lists (1 with
/// no axes, the base instance).
fn points_len(axes: &[Axis]) -> Result<u64> {
    let Some(first) = axes.first() else {
        return Ok(1);
    };
    match axes.iter().find(|a| a.len() != first.len()) {
        None => Ok(first.len()),
        Some(a) => Err(PrsmError::invalid(
            format!("sweep.axes.{}", a.key.name),
            format!(
                "must have as many values as every other axis with mode = \"points\", which pairs value k of each list into point k ({} has {})",
                first.key.name,
                first.len()
            ),
            format!("{} values", a.len()),
        )),
    }
}

impl Plan {
    /// Expands the spec's `[sweep]` (a spec without one is a single instance, draw 0).
    pub fn new(spec: &Spec) -> Result<Plan> {
        let mut base = spec.clone();
        let original_sweep = base.sweep.take();
        let table = original_sweep.clone().unwrap_or_default();
        for k in table.keys() {
            if !SWEEP_KEYS.contains(&k.as_str()) {
                return Err(unknown_key("sweep", k, SWEEP_KEYS.iter().copied()));
            }
        }
        let mode = match table.get("mode") {
            None => Mode::Grid,
            Some(Value::String(s)) => match Mode::parse(s) {
                Some(m) => m,
                None => {
                    let names = Mode::ALL.map(Mode::name);
                    return Err(unknown_key("sweep.mode", s, names.into_iter())
                        .with_rule(&crate::scenario::keys::choice_rule(&names), s));
                }
            },
            Some(other) => {
                return Err(PrsmError::invalid(
                    "sweep.mode",
                    format!("must be a string, found {}", other.type_str()),
                    other,
                ))
            }
        };
        let draws_given = table.contains_key("draws");
        let draws = table
            .get("draws")
            .map(|v| positive_integer("sweep.draws", v))
            .transpose()?
            .unwrap_or(1);
        let sensitivity = matches!(mode, Mode::Sobol | Mode::Morris);
        if sensitivity && draws > 1 {
            return Err(PrsmError::invalid(
                "sweep.draws",
                format!(
                    "must be 1 with mode = \"{}\": the machining-error pattern is a factor of the design (error_pattern = true)",
                    mode.name()
                ),
                draws,
            ));
        }
        let samples = match (mode, table.get("samples")) {
            (Mode::Grid | Mode::Points, _) => 1,
            // The design's rows, known once the axes are.
            (Mode::Sobol | Mode::Morris, _) => 1,
            (_, Some(v)) => positive_integer("sweep.samples", v)?,
            (_, None) => {
                return Err(PrsmError::invalid(
                    "sweep.samples",
                    format!("is required with mode = \"{}\"", mode.name()),
                    "(missing)",
                ))
            }
        };
        let random_allowed = !matches!(mode, Mode::Grid | Mode::Points);
        let mut axes = Vec::new();
        if let Some(v) = table.get("axes") {
            let t = v.as_table().ok_or_else(|| {
                PrsmError::invalid(
                    "sweep.axes",
                    format!("must be a table, found {}", v.type_str()),
                    v,
                )
            })?;
            for (raw, v) in t {
                let rules = AxisRules {
                    random: random_allowed,
                    repeats: mode == Mode::Points,
                };
                let axis = parse_axis(spec.scenario, raw, v, rules)?;
                if let Some(prev) = axes.iter().find(|a: &&Axis| a.key == axis.key) {
                    return Err(PrsmError::invalid(
                        format!("sweep.axes.{raw}"),
                        format!(
                            "sets the same key as another axis ({})",
                            prev.key.qualified()
                        ),
                        raw,
                    ));
                }
                axes.push(axis);
            }
        }
        axes.sort_by(|a, b| a.key.name.cmp(b.key.name));
        if let Some(v) = table.get("order") {
            let arr = v.as_array().ok_or_else(|| {
                PrsmError::invalid(
                    "sweep.order",
                    format!("must be an array of axis keys, found {}", v.type_str()),
                    v,
                )
            })?;
            let mut ordered = Vec::with_capacity(axes.len());
            for item in arr {
                let raw = item.as_str().ok_or_else(|| {
                    PrsmError::invalid("sweep.order", "must hold axis keys as strings", item)
                })?;
                let key = resolve_key(spec.scenario, raw).map_err(|_| {
                    unknown_key("sweep.order", raw, axes.iter().map(|a| a.key.name))
                })?;
                let pos = axes.iter().position(|a| a.key == key).ok_or_else(|| {
                    PrsmError::invalid(
                        format!("sweep.order.{raw}"),
                        "names no axis of [sweep.axes]",
                        raw,
                    )
                })?;
                ordered.push(axes.remove(pos));
            }
            if let Some(left) = axes.first() {
                return Err(PrsmError::invalid(
                    "sweep.order",
                    format!("must list every axis; `{}` is missing", left.key.name),
                    left.key.name,
                ));
            }
            axes = ordered;
        }
        let random_names: Vec<&str> = axes
            .iter()
            .filter(|a| !a.is_grid())
            .map(|a| a.key.name)
            .collect();
        let design = design::from_sweep(&table, mode.name(), &random_names, base.seed)?;
        let samples = design.as_ref().map_or(samples, Design::rows);
        let mut columns = vec![None; axes.len()];
        let mut pattern = None;
        if let Some(d) = &design {
            for (c, name) in d.factors.iter().enumerate() {
                match axes.iter().position(|a| a.key.name == name) {
                    Some(k) => columns[k] = Some(c),
                    None if name == ERROR_PATTERN => pattern = Some(c),
                    None => {}
                }
            }
            if pattern.is_some() {
                if base.clearances_file.is_some() {
                    return Err(PrsmError::invalid(
                        "sweep.error_pattern",
                        "has no effect with model.clearances_file (the measured clearances replace the drawn ones)",
                        true,
                    ));
                }
                if base.model.error_sd == 0.0 && !axes.iter().any(|a| a.key.name == "error_sd") {
                    return Err(PrsmError::invalid(
                        "sweep.error_pattern",
                        "has no effect with model.error_sd = 0 (every pattern is the nominal clearance); set error_sd or give it an axis",
                        true,
                    ));
                }
            }
        }
        if random_allowed && !sensitivity && samples > 1 && !axes.iter().any(|a| !a.is_grid()) {
            return Err(PrsmError::invalid(
                "sweep.axes",
                format!(
                    "mode = \"{}\" needs at least one uniform, normal or lognormal axis",
                    mode.name()
                ),
                "(none)",
            ));
        }
        let cells = if mode == Mode::Points {
            Some(points_len(&axes)?)
        } else {
            axes.iter()
                .try_fold(1u64, |acc, a| acc.checked_mul(a.len()))
        };
        let total = cells
            .and_then(|c| c.checked_mul(samples))
            .and_then(|p| p.checked_mul(draws));
        let (cells, total) = match (cells, total) {
            (Some(c), Some(t)) => (c, t),
            _ => {
                return Err(PrsmError::invalid(
                    "sweep",
                    "is too large: the instance count overflows 64 bits",
                    axes.iter()
                        .map(|a| a.len().to_string())
                        .collect::<Vec<_>>()
                        .join(" x "),
                ))
            }
        };
        let measured = match &base.clearances_file {
            Some(_) => {
                if let Some(a) = axes.iter().find(|a| {
                    matches!(a.key.name, "clearance" | "error_sd" | "rollers" | "threads")
                }) {
                    return Err(PrsmError::invalid(
                        format!("sweep.axes.{}", a.key.name),
                        "has no effect with model.clearances_file (the measured clearances replace the drawn ones)",
                        a.key.name,
                    ));
                }
                if draws > 1 {
                    return Err(PrsmError::invalid(
                        "sweep.draws",
                        "must be 1 with model.clearances_file (every draw would repeat the measured clearances)",
                        draws,
                    ));
                }
                Some(base.clearances(&base.model, 0)?)
            }
            None => None,
        };
        let random = matches!(mode, Mode::MonteCarlo | Mode::Lhs);
        let pattern_per_sample = random && !draws_given && measured.is_none();
        let errors_drawn = measured.is_none()
            && (base.model.error_sd > 0.0 || axes.iter().any(|a| a.key.name == "error_sd"));
        let mut notices = Vec::new();
        if random && draws_given && draws == 1 && errors_drawn && samples > 1 {
            notices.push(format!(
                "sweep.draws = 1: every one of the {samples} samples of this {} run uses the same machining-error pattern (draw 0), so error_sd only scales that one pattern and yields and tolerances come out as for one mechanism, not a population; leave `draws` out for a pattern per sample",
                mode.name()
            ));
        }
        if errors_drawn {
            notices.extend(design::pattern_notice(&table, mode.name()));
        }
        let keys = axes
            .iter()
            .map(|a| axis_key(base.seed, a.key.name))
            .collect::<Vec<_>>();
        let perms = axes
            .iter()
            .zip(&keys)
            .map(|(a, k)| {
                (mode == Mode::Lhs && !a.is_grid()).then(|| Permutation::new(samples, *k))
            })
            .collect();
        Ok(Plan {
            base,
            mode,
            draws,
            samples,
            axes,
            cells,
            total,
            original_sweep,
            keys,
            perms,
            columns,
            pattern,
            pattern_per_sample,
            notices,
            design,
            measured,
        })
    }

    /// Notices about the spec's choices that change what its answers mean (one pattern for
    /// every sample, a sensitivity design silent about the error pattern), for the terminal.
    pub fn notices(&self) -> &[String] {
        &self.notices
    }

    /// Whether each monte-carlo or lhs sample has its own machining-error pattern (draw =
    /// sample; `draws` not given).
    pub fn pattern_per_sample(&self) -> bool {
        self.pattern_per_sample
    }

    /// Where instance `id` sits.
    pub fn locate(&self, id: u64) -> Location {
        let point = id / self.draws;
        let sample = point % self.samples;
        let draw = match (&self.design, self.pattern) {
            (Some(d), Some(c)) => Design::pattern_draw(d.unit(sample)[c]),
            _ if self.pattern_per_sample => sample,
            _ => id % self.draws,
        };
        Location {
            cell: point / self.samples,
            sample,
            draw,
        }
    }

    /// The id of draw 0 of instance `id`'s point: two ids with the same key differ in their
    /// draw only. It is `id − draw` for grid, and for monte-carlo and lhs with `draws`; `id`
    /// itself for monte-carlo and lhs with a pattern per sample (one instance per point), and for
    /// sobol and morris, whose draw is a design factor rather than the id's last digit (so keying the
    /// draw-free copies of [`super::batch`] on it stays right in every mode).
    pub fn point_key(&self, id: u64) -> u64 {
        id - id % self.draws
    }

    /// The probability in (0, 1) that random axis `axis` maps to its value at `sample`:
    /// a plain uniform for monte-carlo; `(stratum + uniform) / samples` for lhs.
    pub fn unit(&self, axis: usize, sample: u64) -> f64 {
        let u = uniform(self.keys[axis], sample);
        match &self.perms[axis] {
            Some(p) => (p.apply(sample) as f64 + u) / self.samples as f64,
            None => u,
        }
    }

    /// Axis values of the point (cell, sample), in axis order.
    pub fn point_values(&self, cell: u64, sample: u64) -> Vec<f64> {
        let lens: Vec<Option<u64>> = self
            .axes
            .iter()
            .map(|a| a.is_grid().then(|| a.len()))
            .collect();
        let idx = grid_digits(self.mode, cell, &lens);
        let row = self.design.as_ref().map(|d| (d, d.unit(sample)));
        self.axes
            .iter()
            .enumerate()
            .map(|(k, a)| match (&a.values, &row) {
                (AxisValues::Grid(v), _) => v[idx[k] as usize],
                (AxisValues::Random(dist), Some((d, u))) => {
                    let u = u[self.columns[k].expect("a random axis is a design factor")];
                    dist.quantile(if dist.is_bounded() {
                        u
                    } else {
                        d.open_probability(u)
                    })
                }
                (AxisValues::Random(d), None) => d.quantile(self.unit(k, sample)),
            })
            .collect()
    }

    /// Axis values of instance `id`, in axis order.
    pub fn values(&self, id: u64) -> Vec<f64> {
        let l = self.locate(id);
        self.point_values(l.cell, l.sample)
    }

    /// The settings of a point with these axis values.
    fn settings(&self, values: &[f64]) -> Result<Settings> {
        let mut s = Settings {
            model: self.base.model.clone(),
            speed: self.base.speed.clone(),
            harmonic: self.base.harmonic.clone(),
        };
        for (a, v) in self.axes.iter().zip(values) {
            a.key.apply(&mut s, *v)?;
        }
        Ok(s)
    }

    fn scenario(&self, s: &Settings) -> Scenario {
        match self.base.scenario {
            ScenarioKind::Speed => Scenario::Speed(s.speed.clone()),
            ScenarioKind::Harmonic => Scenario::Harmonic(s.harmonic.clone()),
        }
    }

    /// Instance `id`, with the spec's step choice.
    pub fn instance(&self, id: u64) -> Result<Instance> {
        self.instance_with_step(id, self.base.dt)
    }

    /// Instance `id` with the step choice `step` (the step check's dt/2 re-run uses this).
    pub fn instance_with_step(&self, id: u64, step: StepChoice) -> Result<Instance> {
        let loc = self.locate(id);
        let s = self.settings(&self.point_values(loc.cell, loc.sample))?;
        let clearances = match &self.measured {
            Some(c) => c.clone(),
            None => Clearances::drawn(&s.model, self.base.seed, loc.draw),
        };
        let scenario = self.scenario(&s);
        Instance::builder(s.model, clearances, scenario)
            .step(step)
            .rtol(self.base.rtol)
            .probes(self.base.probes.clone(), self.base.probe_samples)
            .allow_implausible(self.base.allow_implausible)
            .build()
    }

    /// Axis keys (CSV column names), in axis order.
    pub fn axis_names(&self) -> Vec<&'static str> {
        self.axes.iter().map(|a| a.key.name).collect()
    }
}

trait WithRule {
    fn with_rule(self, rule: &str, value: &str) -> PrsmError;
}

impl WithRule for PrsmError {
    /// Keeps the suggestion of an unknown-key error and states the rule.
    fn with_rule(self, rule: &str, value: &str) -> PrsmError {
        match self {
            PrsmError::InvalidParameter { rule: hint, .. } => PrsmError::invalid(
                "sweep.mode",
                format!("{rule}{}", hint.strip_prefix("unknown key").unwrap_or("")),
                value,
            ),
            other => other,
        }
    }
}
