//! The steady state of a harmonic run (docs/model.md §9, "Steady state"): when the measuring
//! window starts, how long it lasts, which kind of response it measures, and how far its
//! metrics can be from those of an endless window.
//!
//! Every path (gpu, cpu, cpu-simd, cpu-simd-f32, reference) reduces its run to one
//! [`PeriodRecord`] per load period and hands the records, in order, to one [`Steady`]: the
//! decisions are this module's alone, so the paths differ only in the numbers they feed it.
//! Because the harmonic metrics are sums and extrema over whole periods, the window can be
//! placed after the periods were run: a path may run past the end the controller asks for (the
//! GPU learns it one dispatch later) without changing any metric.
//!
//! **Settling.** Period i and period i − k are compared on what the metrics are made of (the
//! first harmonic, the peak-to-peak x_N, the penetrations): the orbit mismatch E_k(j) is the
//! largest relative difference over the last k periods. A period-k response (of the metrics)
//! makes it tend to 0; a decaying transient makes it shrink geometrically, by ρ per orbit. Its
//! distance to the limit cycle is then at most E_k/(1 − ρ), which the controller holds to the
//! target: a block-to-block test of the size alone would stop a lightly damped response
//! (ζ = 0.002 needs ~550 periods from rest to 0.1 %) at τ/(2πζB) instead of τ. A response whose
//! smallest mismatch has stopped shrinking over two spans of [`SPAN`] periods, and that does not
//! repeat within [`MAX_PERIOD`] periods, is measured as a stationary one: its transient is over.
//!
//! **The class** is the once-per-period state's, P_j = (x_N, v_N/ω) at the start of period j: the
//! smallest k whose state repeats every k periods within [`CLASS_TOL`] of the amplitude at the
//! end of the window, else `non-periodic`. The state may wander while the metrics repeat (the nut
//! drifting within the backlash at a low frequency): that response is steady for its metrics,
//! and non-periodic.
//!
//! **The window.** A period-k response is measured over whole orbits (`measure_cycles` rounded
//! up to a multiple of k). A non-periodic one is measured in blocks of `measure_cycles` periods,
//! extended block by block until the standard error of the block means meets the target, or
//! `measure_max` periods. The window error of each metric (its registry line says how) is:
//! - for window means (first-harmonic metrics): the standard error of the block means;
//! - for window extrema (x_amp, δ_max, …): the spread of the block extrema, relative;
//! - for periodic metrics, at least the distance to the limit cycle, E_k/(1 − ρ).
//!
//! Each is relative, but in degrees for `phase_h1`.

use crate::metric::{self, HarmonicMetrics, Window};
use crate::scenario::HarmonicCase;
use serde::Serialize;
use std::collections::VecDeque;

mod record;
use record::{Measure, Span};
pub use record::{PeriodRecord, Response};

/// Longest period (in load periods) a response is classified as: `period-1` … `period-8`.
pub const MAX_PERIOD: u32 = crate::scenario::MAX_RESPONSE_PERIOD;
/// Orbit mismatch (relative to the amplitude) under which a response counts as repeating. The
/// measured period-2 case repeats every two periods to 5e-10 and every period to 2e-2: any
/// tolerance between separates them, and this one is well above the f32 rounding of the GPU.
pub const REPEAT_TOL: f64 = 1e-4;
/// State mismatch (relative to the amplitude) under which a response is classified as
/// repeating: its class is the state's, taken at the end of the window, when the metrics have
/// settled (to [`REPEAT_TOL`]) but a period-k orbit of the state may still be closing. The
/// measured period-2 case repeats every period to 2e-2 only, so 1e-3 keeps it period-2.
pub const CLASS_TOL: f64 = 1e-3;
/// Mismatch taken as an exact repeat whatever its trend: the GPU's f32 Poincaré samples carry
/// rounding of ~1e-7 of the amplitude, so a rate measured below this is noise.
pub const REPEAT_FLOOR: f64 = 1e-6;
/// Periods of each of the two spans the stationarity test compares.
pub const SPAN: u32 = 16;
/// The smallest mismatch must shrink by more than this factor over a span, or the response
/// is no longer decaying. At ζ = 0.002 a decaying mismatch shrinks by exp(−2πζ·16) = 0.82 per
/// span, at ζ = 0.001 by 0.90: both are told from a stationary one.
pub const STATIONARY_RATIO: f64 = 0.95;
/// Blocks a non-periodic window holds at least before its standard error is trusted.
pub const MIN_BLOCKS: u32 = 4;
/// Most once-per-period samples of x_N a window keeps for the bifurcation diagram
/// (`[output] poincare`).
pub const POINCARE_MAX: u32 = 1024;
/// Records kept: four orbits of the longest period (the rate needs three orbit mismatches).
const HISTORY: usize = 4 * MAX_PERIOD as usize;

/// The settling and window settings of one harmonic run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyConfig {
    /// A fixed settle (the spec gave `settle_cycles`), or `None`: settle until steady.
    pub fixed_settle: Option<u32>,
    /// Periods before settling is first tested.
    pub settle_min: u32,
    /// Most periods settled.
    pub settle_max: u32,
    /// Periods measured (rounded up to whole orbits), and the block of a non-periodic window.
    pub measure: u32,
    /// Most periods measured.
    pub measure_max: u32,
    /// Target of the settling remainder and of the window errors (relative).
    pub tol: f64,
    /// Load amplitude F_0, N.
    pub load_amplitude: f64,
    /// Load period T, s.
    pub period: f64,
    /// ω = 2π/T, rad/s.
    pub omega: f64,
    /// Most periods the run can take (`HarmonicCase::max_periods`).
    pub max_periods: u64,
}

impl SteadyConfig {
    /// The settings of a harmonic case.
    pub fn of(h: &HarmonicCase) -> Self {
        let period = 1.0 / h.frequency;
        SteadyConfig {
            fixed_settle: h.settle_cycles,
            settle_min: h.settle_min,
            settle_max: h.settle_max.max(h.settle_min),
            measure: h.measure_cycles.max(1),
            measure_max: h.measure_max.max(h.measure_cycles.max(1)),
            tol: h.steady_tol,
            load_amplitude: h.load_amplitude,
            period,
            omega: 2.0 * std::f64::consts::PI / period,
            max_periods: h.max_periods(),
        }
    }

    /// Most periods a run can take (`HarmonicCase::max_periods`).
    pub fn max_periods(&self) -> u64 {
        self.max_periods
    }

    /// The periods a run is expected to take, for scheduling (batch sizes, the longest-first
    /// order): the fixed settle and window; for automatic settling the first test of
    /// stationarity (two spans) and one window, which the measured presets' median settle
    /// lengths (17–66 periods, docs/accuracy.md) straddle.
    pub fn expected_periods(&self) -> u64 {
        match self.fixed_settle {
            Some(_) => self.max_periods(),
            None => {
                (self.settle_min.max(2 * SPAN) as u64 + self.measure as u64).min(self.max_periods())
            }
        }
    }

    /// The target of metric `m`'s window error: relative, or in degrees for an angle.
    pub fn target(&self, m: &metric::Metric) -> f64 {
        match m.compare {
            metric::Compare::Angle => self.tol.to_degrees(),
            _ => self.tol,
        }
    }
}

/// Where the controller stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Before the window.
    Settling,
    /// In the window.
    Measuring,
    /// The window is complete.
    Done,
}

/// How the window was opened.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Plan {
    /// The class known when it opened (`None` for a fixed settle: classified at the end).
    response: Option<Response>,
    /// Periods per block.
    block: u32,
    /// A fixed length, or `None`: extended by blocks.
    length: Option<u32>,
    /// The distance to the limit cycle when it opened (periodic responses).
    remainder: f64,
}

/// The controller of one harmonic run (module docs).
#[derive(Debug, Clone)]
pub struct Steady {
    cfg: SteadyConfig,
    /// Periods seen.
    periods: u32,
    /// The last [`HISTORY`] records.
    history: VecDeque<PeriodRecord>,
    /// The smallest orbit mismatch of each of the last 2 [`SPAN`] periods.
    mismatch: VecDeque<f64>,
    phase: Phase,
    plan: Plan,
    settled: u32,
    window: Span,
    block: Span,
    blocks: Vec<HarmonicMetrics>,
    /// x_N at the start of each window period (at most [`POINCARE_MAX`]), m.
    poincare: Vec<f64>,
    /// The energy residual at the end of the last period taken.
    residual: f64,
    /// Largest (SR, RN) penetration over every period taken, m.
    pen_all: (f64, f64),
}

/// What a harmonic run's window gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SteadyReport {
    /// The response's class (at the end of the window).
    pub response: Response,
    /// Periods settled before the window.
    pub settled: u32,
    /// Periods in the window.
    pub measured: u32,
    /// Window error of each harmonic metric, in registry order (relative; degrees for angles).
    pub errors: Vec<(&'static str, f64)>,
    /// The target the errors are held to (relative).
    pub tol: f64,
    /// The Poincaré samples of the window: x_N at the start of each of its periods (at most
    /// [`POINCARE_MAX`]), m.
    pub poincare: Vec<f64>,
    /// |energy residual| at the window's last point (NaN before any period).
    pub residual: f64,
}

impl Steady {
    /// A controller before the first period.
    pub fn new(cfg: SteadyConfig) -> Self {
        let mut s = Steady {
            cfg,
            periods: 0,
            history: VecDeque::with_capacity(HISTORY + 1),
            mismatch: VecDeque::with_capacity(2 * SPAN as usize + 1),
            phase: Phase::Settling,
            plan: Plan {
                response: None,
                block: 1,
                length: None,
                remainder: 0.0,
            },
            settled: 0,
            window: Span::EMPTY,
            block: Span::EMPTY,
            blocks: vec![],
            poincare: vec![],
            residual: f64::NAN,
            pen_all: (f64::NEG_INFINITY, f64::NEG_INFINITY),
        };
        if cfg.fixed_settle == Some(0) {
            s.start(None, s.window_block_fixed(), Some(cfg.measure), 0.0);
        }
        s
    }

    /// True once the window is complete: the run may stop.
    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// Largest (SR, RN) penetration over the periods taken, up to the end of the window, m:
    /// the run's `delta_obs_*` and its step check, however far a path integrated past it.
    pub fn penetrations(&self) -> (f64, f64) {
        self.pen_all
    }

    /// Periods seen so far.
    pub fn periods(&self) -> u32 {
        self.periods
    }

    /// Takes the record of the next period; true when the window is complete.
    pub fn push(&mut self, r: PeriodRecord) -> bool {
        if self.done() {
            return true;
        }
        self.periods += 1;
        self.residual = r.residual;
        self.pen_all = (self.pen_all.0.max(r.pen_sr), self.pen_all.1.max(r.pen_rn));
        self.history.push_back(r);
        if self.history.len() > HISTORY {
            self.history.pop_front();
        }
        let best = (1..=MAX_PERIOD)
            .filter_map(|k| self.orbit_mismatch(Measure::Metrics, k, 0))
            .fold(f64::INFINITY, f64::min);
        self.mismatch.push_back(best);
        if self.mismatch.len() > 2 * SPAN as usize {
            self.mismatch.pop_front();
        }
        match self.phase {
            Phase::Settling => self.settle(),
            Phase::Measuring => self.measure(r),
            Phase::Done => {}
        }
        self.done()
    }

    /// After a settling period: start the window when the response is steady.
    fn settle(&mut self) {
        let n = self.periods;
        if let Some(s) = self.cfg.fixed_settle {
            if n >= s {
                self.start(None, self.window_block_fixed(), Some(self.cfg.measure), 0.0);
            }
            return;
        }
        if n < self.cfg.settle_min {
            return;
        }
        if let Some((k, remainder)) = self.settled_orbit() {
            let length = k * self.cfg.measure.div_ceil(k);
            self.start(Some(Response::Period(k)), k, Some(length), remainder);
        } else if self.stationary() {
            self.start(Some(Response::NonPeriodic), self.cfg.measure, None, 0.0);
        } else if n >= self.cfg.settle_max {
            // Not steady at the cap: measure what there is, and say how far it may be.
            match self.nearest_orbit(Measure::Metrics) {
                Some((k, remainder)) => {
                    let length = k * self.cfg.measure.div_ceil(k);
                    self.start(Some(Response::Period(k)), k, Some(length), remainder)
                }
                None => self.start(Some(Response::NonPeriodic), self.cfg.measure, None, 0.0),
            }
        }
    }

    /// A fixed window's blocks: [`MIN_BLOCKS`] of them where the window holds that many periods.
    fn window_block_fixed(&self) -> u32 {
        (self.cfg.measure / MIN_BLOCKS).max(1)
    }

    fn start(&mut self, response: Option<Response>, block: u32, length: Option<u32>, rem: f64) {
        self.settled = self.periods;
        self.phase = Phase::Measuring;
        self.plan = Plan {
            response,
            block,
            length,
            remainder: rem,
        };
    }

    /// After a period of the window.
    fn measure(&mut self, r: PeriodRecord) {
        let Plan { block, length, .. } = self.plan;
        self.window.add(&r);
        self.block.add(&r);
        if self.poincare.len() < POINCARE_MAX as usize {
            self.poincare.push(r.x_start);
        }
        if self.block.periods >= block {
            self.blocks.push(self.block.metrics(&self.cfg));
            self.block = Span::EMPTY;
        }
        let w = self.window.periods;
        let complete = match length {
            Some(l) => w >= l,
            None => {
                (self.blocks.len() as u32 >= MIN_BLOCKS
                    && self.block.periods == 0
                    && self.means_known())
                    || w >= self.cfg.measure_max
            }
        };
        if complete {
            self.phase = Phase::Done;
        }
    }

    /// True when every window-mean metric's standard error meets its target.
    fn means_known(&self) -> bool {
        metric::HARMONIC
            .iter()
            .filter(|m| m.window == Window::Mean)
            .all(|m| self.block_error(m) <= self.cfg.target(m))
    }

    /// The orbit mismatch of `what`, `back` orbits ago: the largest distance between period i
    /// and period i − k over the k periods that end `back·k` periods before the last (`None`
    /// while the history is short).
    fn orbit_mismatch(&self, what: Measure, k: u32, back: u32) -> Option<f64> {
        let (k, back) = (k as usize, back as usize);
        let n = self.history.len();
        let end = n.checked_sub(back * k)?;
        if end < 2 * k {
            return None;
        }
        let amp = self
            .history
            .range(n.saturating_sub(MAX_PERIOD as usize + 1)..)
            .map(|r| 0.5 * (r.x_max - r.x_min))
            .fold(0.0, f64::max);
        if amp <= 0.0 || !amp.is_finite() {
            return Some(if amp == 0.0 { 0.0 } else { f64::INFINITY });
        }
        let mut worst: f64 = 0.0;
        for i in end - k..end {
            let d = what.distance(&self.history[i], &self.history[i - k], amp, self.cfg.omega);
            worst = worst.max(if d.is_nan() { f64::INFINITY } else { d });
        }
        Some(worst)
    }

    /// The distance to the limit cycle of a period-k orbit, E_k / (1 − ρ), with ρ the slower of
    /// the last two orbit-to-orbit rates; infinite while the mismatch does not shrink.
    fn remainder(&self, k: u32) -> Option<f64> {
        let m = Measure::Metrics;
        let e0 = self.orbit_mismatch(m, k, 0)?;
        if e0 <= REPEAT_FLOOR {
            return Some(e0);
        }
        let (e1, e2) = (self.orbit_mismatch(m, k, 1)?, self.orbit_mismatch(m, k, 2)?);
        let rho = (e0 / e1).max(e1 / e2);
        Some(if rho < 1.0 {
            e0 / (1.0 - rho)
        } else {
            f64::INFINITY
        })
    }

    /// The shortest period whose metrics are within the target of their limit cycle.
    fn settled_orbit(&self) -> Option<(u32, f64)> {
        (1..=MAX_PERIOD).find_map(|k| {
            let e = self.orbit_mismatch(Measure::Metrics, k, 0)?;
            let r = self.remainder(k)?;
            (e <= REPEAT_TOL && r <= self.cfg.tol).then_some((k, r))
        })
    }

    /// The shortest period over which `what` repeats (within [`REPEAT_TOL`] for the metrics,
    /// [`CLASS_TOL`] for the state), with the metrics' remainder.
    fn nearest_orbit(&self, what: Measure) -> Option<(u32, f64)> {
        let tol = match what {
            Measure::Metrics => REPEAT_TOL,
            Measure::State => CLASS_TOL,
        };
        (1..=MAX_PERIOD).find_map(|k| {
            let e = self.orbit_mismatch(what, k, 0)?;
            (e <= tol).then(|| (k, self.remainder(k).unwrap_or(f64::INFINITY).max(e)))
        })
    }

    /// True when the smallest mismatch stays above [`REPEAT_TOL`] and has stopped shrinking: its
    /// largest value over the last [`SPAN`] periods is at least [`STATIONARY_RATIO`] of the
    /// largest over the span before.
    fn stationary(&self) -> bool {
        let s = SPAN as usize;
        if self.mismatch.len() < 2 * s {
            return false;
        }
        let max = |r: std::ops::Range<usize>| self.mismatch.range(r).copied().fold(0.0, f64::max);
        let min_recent = self
            .mismatch
            .range(s..)
            .copied()
            .fold(f64::INFINITY, f64::min);
        min_recent > REPEAT_TOL && max(s..2 * s) >= STATIONARY_RATIO * max(0..s)
    }

    /// The block statistic of metric `m` (module docs), without the remainder.
    fn block_error(&self, m: &metric::Metric) -> f64 {
        let nb = self.blocks.len();
        if nb < 2 {
            return 0.0;
        }
        let total = self.window.metrics(&self.cfg);
        let centre = value(&total, m.name);
        let vals: Vec<f64> = self.blocks.iter().map(|b| value(b, m.name)).collect();
        let angle = m.compare == metric::Compare::Angle;
        let dev = |v: f64| {
            let d = v - centre;
            if angle {
                (d + 180.0).rem_euclid(360.0) - 180.0
            } else {
                d
            }
        };
        let scale = if angle { 1.0 } else { centre.abs() };
        match m.window {
            Window::Mean => {
                let mean = vals.iter().map(|&v| dev(v)).sum::<f64>() / nb as f64;
                let var =
                    vals.iter().map(|&v| (dev(v) - mean).powi(2)).sum::<f64>() / (nb - 1) as f64;
                (var / nb as f64).sqrt() / scale
            }
            Window::Extremum => {
                let (lo, hi) = vals
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                        (lo.min(dev(v)), hi.max(dev(v)))
                    });
                (hi - lo) / scale
            }
            Window::None => f64::NAN,
        }
    }

    /// The window's metrics and report (NaN metrics before any window period).
    pub fn finish(&self) -> (HarmonicMetrics, SteadyReport) {
        let metrics = if self.window.periods > 0 {
            self.window.metrics(&self.cfg)
        } else {
            HarmonicMetrics::NAN
        };
        // The window's distance to the metrics' limit cycle: as estimated when it opened, or, for
        // a fixed window, at its end.
        let remainder = match self.plan.response {
            Some(Response::Period(_)) => self.plan.remainder,
            Some(Response::NonPeriodic) => 0.0,
            None => self.nearest_orbit(Measure::Metrics).map_or(0.0, |(_, r)| r),
        };
        // The class is the state's: the nut may wander within the backlash (its state never
        // repeats) while every metric does.
        let response = match self.nearest_orbit(Measure::State) {
            Some((k, _)) => Response::Period(k),
            None => Response::NonPeriodic,
        };
        let errors = metric::HARMONIC
            .iter()
            .filter(|m| m.window != Window::None)
            .map(|m| {
                let rem = match m.compare {
                    metric::Compare::Angle => remainder.to_degrees(),
                    _ => remainder,
                };
                (m.name, self.block_error(m).max(rem))
            })
            .collect();
        let report = SteadyReport {
            response,
            settled: self.settled,
            measured: self.window.periods,
            errors,
            tol: self.cfg.tol,
            poincare: self.poincare.clone(),
            residual: self.residual.abs(),
        };
        (metrics, report)
    }
}

fn value(h: &HarmonicMetrics, name: &str) -> f64 {
    h.values()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map_or(f64::NAN, |p| p.1)
}

/// The steps a run of `scenario` on `grid` is expected to take, for scheduling: the grid's, or
/// for a harmonic run [`SteadyConfig::expected_periods`] of its periods (its grid holds the
/// most it can take).
pub fn expected_steps(scenario: &crate::scenario::Scenario, grid: &crate::scenario::Grid) -> u64 {
    match scenario {
        crate::scenario::Scenario::Harmonic(h) => {
            SteadyConfig::of(h).expected_periods() * grid.period_steps
        }
        crate::scenario::Scenario::Speed(_) => grid.steps,
    }
}
