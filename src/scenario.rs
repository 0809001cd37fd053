//! Scenarios (docs/model.md §8): the inputs ω_in(t) and F_a(t), their closed-form θ_in(t), the
//! automatic step (§11) and the step grid with its metric window.

use crate::error::{PrsmError, Result};
use crate::model::{Derived, Drive, Real};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

pub mod keys;
pub mod plausible;

/// Which scenario a spec runs (the `scenario` key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ScenarioKind {
    /// `speed`.
    Speed,
    /// `harmonic`.
    Harmonic,
}

impl ScenarioKind {
    /// Both scenarios, in the order docs and messages list them.
    pub const ALL: [ScenarioKind; 2] = [ScenarioKind::Speed, ScenarioKind::Harmonic];

    /// Name as in the spec (`scenario = "…"`) and in its section header.
    pub fn name(self) -> &'static str {
        match self {
            ScenarioKind::Speed => "speed",
            ScenarioKind::Harmonic => "harmonic",
        }
    }
}

/// Speed input profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// ω_in = ω_0 for t ≥ 0.
    Step,
    /// Adams STEP: ω_0 Δ²(3 − 2Δ), Δ = clamp(t / t_ramp, 0, 1).
    Ramp,
}

/// Initial state of a speed run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Initial {
    /// At rest, every thread centred in its clearance (docs/model.md §3).
    Rest,
    /// Static equilibrium under the load (`prsm info --modes` solves it).
    Equilibrium,
}

/// The `speed` scenario: a screw speed input against a constant load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpeedCase {
    /// Final screw speed ω_0, rad/s. Default 62.8.
    pub omega: f64,
    /// Input profile. Default `ramp`.
    pub profile: Profile,
    /// Ramp duration t_ramp, s (profile `ramp`). Default 0.01.
    pub ramp_time: f64,
    /// Constant load F_a on the nut, towards −x, N. Default 16000.
    pub load: f64,
    /// Simulated time T, s. Default 0.2.
    pub duration: f64,
    /// Initial state. Default `rest`.
    pub initial: Initial,
}

impl Default for SpeedCase {
    fn default() -> Self {
        SpeedCase {
            omega: 62.8,
            profile: Profile::Ramp,
            ramp_time: 0.01,
            load: 16000.0,
            duration: 0.2,
            initial: Initial::Rest,
        }
    }
}

/// The `harmonic` scenario: the screw held (ω_in = 0), F_a = F_0 sin(2π f t).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HarmonicCase {
    /// Load amplitude F_0, N. Default 16000.
    pub load_amplitude: f64,
    /// Load frequency f, Hz. Default 200.
    pub frequency: f64,
    /// Periods simulated before the measuring window, a fixed count; `None` (the default):
    /// settle until the response is steady (`crate::observe::steady`), between `settle_min` and
    /// `settle_max` periods.
    pub settle_cycles: Option<u32>,
    /// Periods in the measuring window, rounded up to whole orbits of a period-k response; the
    /// block of a non-periodic one. Default 4.
    pub measure_cycles: u32,
    /// Automatic settling: periods before steadiness is first tested. Default 4.
    pub settle_min: u32,
    /// Automatic settling: most periods settled; a response not steady by then is measured
    /// and its window error says how far it is. Default 300.
    pub settle_max: u32,
    /// Automatic settling: most periods a non-periodic response's window is extended to.
    /// Default 32.
    pub measure_max: u32,
    /// Target of the settling and of the window errors, relative (degrees: times 180/π).
    /// Default 1e-3.
    pub steady_tol: f64,
}

/// Longest period, in load periods, a harmonic response is classified as (`period-1` …
/// `period-8`, `crate::observe::steady`); a window of whole orbits needs up to this many times
/// `measure_cycles`.
pub const MAX_RESPONSE_PERIOD: u32 = 8;

impl HarmonicCase {
    /// Most load periods the run can take: the fixed settle and window, or both caps of the
    /// automatic settling (`crate::observe::steady`); its step grid holds this many.
    pub fn max_periods(&self) -> u64 {
        let measure = self.measure_cycles.max(1);
        match self.settle_cycles {
            Some(s) => s as u64 + measure as u64,
            None => {
                self.settle_max.max(self.settle_min) as u64
                    + self
                        .measure_max
                        .max(measure)
                        .max(MAX_RESPONSE_PERIOD * measure) as u64
            }
        }
    }
}

impl Default for HarmonicCase {
    fn default() -> Self {
        HarmonicCase {
            load_amplitude: 16000.0,
            frequency: 200.0,
            settle_cycles: None,
            measure_cycles: 4,
            settle_min: 4,
            settle_max: 300,
            measure_max: 32,
            steady_tol: 1e-3,
        }
    }
}

/// One scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Scenario {
    /// See [`SpeedCase`].
    Speed(SpeedCase),
    /// See [`HarmonicCase`].
    Harmonic(HarmonicCase),
}

/// How the fixed step is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum StepChoice {
    /// dt = c / ω_max with the step factor c (docs/model.md §11), shortened to fit the grid.
    Auto(f64),
    /// A step in seconds, shortened so the step grid lands on the run's end and window edges.
    Fixed(f64),
}

/// The default step factor c of dt = c / ω_max, set by the convergence study of
/// docs/accuracy.md: the largest factor of the study at which every well-conditioned instance
/// of the shipped cases meets [`crate::accuracy::ACCURACY_TARGET`] on every metric.
pub const DEFAULT_STEP_FACTOR: f64 = 0.5;

impl StepChoice {
    /// The automatic step at the default factor.
    pub const AUTO: StepChoice = StepChoice::Auto(DEFAULT_STEP_FACTOR);

    /// The same choice at half the step (a factor halved, a fixed step halved).
    pub fn halved(self) -> StepChoice {
        match self {
            StepChoice::Auto(c) => StepChoice::Auto(0.5 * c),
            StepChoice::Fixed(dt) => StepChoice::Fixed(0.5 * dt),
        }
    }

    /// `halvings` times [`StepChoice::halved`].
    pub fn refined(self, halvings: u32) -> StepChoice {
        (0..halvings).fold(self, |s, _| s.halved())
    }

    /// As the manifest and messages write it: `auto` (default factor), `auto*c`, or the step.
    pub fn label(self) -> String {
        match self {
            StepChoice::Auto(c) if c == DEFAULT_STEP_FACTOR => "auto".into(),
            StepChoice::Auto(c) => format!("auto*{c}"),
            StepChoice::Fixed(dt) => format!("{dt:e}"),
        }
    }
}

/// The automatic step and the flank deflections it was sized for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoStep {
    /// 1/ω_max, s.
    pub dt: f64,
    /// Design flank deflection δ* of the screw–roller flank, m.
    pub delta_star_sr: f64,
    /// Design flank deflection δ* of the roller–nut flank, m.
    pub delta_star_rn: f64,
}

/// Thread load the automatic step is sized for: 3 max(|F_a|, 1000 N) / (N n), N (docs/model.md §11).
pub fn design_thread_load(d: &Derived, load: f64) -> f64 {
    3.0 * load.abs().max(1000.0) / (d.rollers * d.threads) as f64
}

/// The automatic step of docs/model.md §11 for a load scale `load` (N).
pub fn auto_step(d: &Derived, load: f64) -> AutoStep {
    let f_star = design_thread_load(d, load);
    let ds_sr = Derived::flank_deflection(d.k_sr, f_star);
    let ds_rn = Derived::flank_deflection(d.k_rn, f_star);
    let k_sr = 1.5 * d.k_sr * ds_sr.sqrt();
    let k_rn = 1.5 * d.k_rn * ds_rn.sqrt();
    let omega_max = (d.threads as f64 * (k_sr + k_rn) / d.m_r).sqrt();
    AutoStep {
        dt: 1.0 / omega_max,
        delta_star_sr: ds_sr,
        delta_star_rn: ds_rn,
    }
}

/// The step grid of one run: every time is an integer step index times `dt`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Grid {
    /// Step, s.
    pub dt: f64,
    /// Steps in the run; the run ends at `steps · dt`.
    pub steps: u64,
    /// First step index of the metric window.
    pub window_start: u64,
    /// Last step index of the metric window (inclusive; equals `steps`).
    pub window_end: u64,
    /// Steps per load period (harmonic), 0 for speed runs.
    pub period_steps: u64,
    /// δ* of the screw–roller flank, m (the step check compares against 2 δ*).
    pub delta_star_sr: f64,
    /// δ* of the roller–nut flank, m.
    pub delta_star_rn: f64,
}

impl Grid {
    /// A harmonic grid of `periods` load periods of `m` steps each at `frequency` Hz, the
    /// window over all of it: the grid of the phase and drive unit tests.
    #[cfg(test)]
    pub(crate) fn of_periods(frequency: f64, m: u64, periods: u64) -> Grid {
        Grid {
            dt: 1.0 / (frequency * m as f64),
            steps: periods * m,
            window_start: 0,
            window_end: periods * m,
            period_steps: m,
            delta_star_sr: 1e-6,
            delta_star_rn: 1e-6,
        }
    }

    /// Time of step `k`, s.
    pub fn time(&self, k: u64) -> f64 {
        k as f64 * self.dt
    }
    /// Duration of the metric window, s.
    pub fn window_duration(&self) -> f64 {
        (self.window_end - self.window_start) as f64 * self.dt
    }
}

/// Largest step factor accepted: RK4's stability limit on the imaginary axis is 2√2 ω dt, and
/// the fastest mode is at ω_max.
pub const MAX_STEP_FACTOR: f64 = 2.8;

/// Most steps one run may take (the GPU counts steps in u32, and no sane run needs more).
pub const MAX_STEPS: u64 = 1 << 31;

impl Scenario {
    /// Load scale used to size the automatic step, N.
    pub fn load_scale(&self) -> f64 {
        match self {
            Scenario::Speed(s) => s.load,
            Scenario::Harmonic(h) => h.load_amplitude,
        }
    }

    /// Which scenario this is.
    pub fn kind(&self) -> ScenarioKind {
        match self {
            Scenario::Speed(_) => ScenarioKind::Speed,
            Scenario::Harmonic(_) => ScenarioKind::Harmonic,
        }
    }

    /// Scenario name as in the spec.
    pub fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// The step grid for `d` with the step choice `choice`.
    pub fn grid(&self, d: &Derived, choice: StepChoice) -> Result<Grid> {
        let auto = auto_step(d, self.load_scale());
        let dt0 = match choice {
            StepChoice::Auto(c) if c.is_finite() && c > 0.0 && c <= MAX_STEP_FACTOR => c * auto.dt,
            StepChoice::Auto(c) => {
                return Err(PrsmError::invalid(
                    "solver.step_factor",
                    format!("must lie in (0, {MAX_STEP_FACTOR}]"),
                    c,
                ))
            }
            StepChoice::Fixed(dt) if dt.is_finite() && dt > 0.0 => dt,
            StepChoice::Fixed(dt) => {
                return Err(PrsmError::invalid(
                    "solver.dt",
                    "must be \"auto\" or a finite step > 0 s",
                    dt,
                ))
            }
        };
        let grid = match self {
            Scenario::Speed(s) => {
                let steps = (s.duration / dt0 - 1e-9).ceil().max(1.0) as u64;
                Grid {
                    dt: s.duration / steps as f64,
                    steps,
                    window_start: steps - steps / 5,
                    window_end: steps,
                    period_steps: 0,
                    delta_star_sr: auto.delta_star_sr,
                    delta_star_rn: auto.delta_star_rn,
                }
            }
            Scenario::Harmonic(h) => {
                let period = 1.0 / h.frequency;
                let per_period = (period / dt0 - 1e-9).ceil().max(4.0);
                // A low frequency is the cause here, not the step: name it (and count in f64,
                // where a period of 1e320 s does not saturate to a plausible-looking integer).
                let needed = h.max_periods() as f64 * per_period;
                if needed.is_nan() || needed > MAX_STEPS as f64 {
                    return Err(PrsmError::invalid(
                        "harmonic.frequency",
                        format!(
                            "a load period lasts {period:e} s: its {} periods at the step \
                             {dt0:e} s take {needed:e} steps, more than the {MAX_STEPS} one run \
                             may take; raise the frequency (it is in Hz)",
                            h.max_periods()
                        ),
                        format!("{:e}", h.frequency),
                    ));
                }
                let m = per_period as u64;
                // The most the run can take: its window is placed by `observe::steady` as it
                // runs, over whole periods, so every period is observed.
                let steps = h.max_periods() * m;
                Grid {
                    dt: period / m as f64,
                    steps,
                    window_start: 0,
                    window_end: steps,
                    period_steps: m,
                    delta_star_sr: auto.delta_star_sr,
                    delta_star_rn: auto.delta_star_rn,
                }
            }
        };
        if grid.steps > MAX_STEPS {
            return Err(PrsmError::invalid(
                "solver.dt",
                format!("gives {} steps, more than the {} one run may take; shorten the run or enlarge dt", grid.steps, MAX_STEPS),
                grid.dt,
            ));
        }
        Ok(grid)
    }

    /// Screw input speed at time `t`, rad/s (f64, continuous time).
    pub fn omega_in(&self, t: f64) -> f64 {
        match self {
            Scenario::Speed(s) => speed_profile(s, t),
            Scenario::Harmonic(_) => 0.0,
        }
    }

    /// Closed-form screw input angle θ_in(t) = ∫ω_in, rad.
    pub fn theta_in(&self, t: f64) -> f64 {
        match self {
            Scenario::Speed(s) => match s.profile {
                Profile::Step => s.omega * t.max(0.0),
                Profile::Ramp => {
                    if t >= s.ramp_time {
                        s.omega * (t - 0.5 * s.ramp_time)
                    } else {
                        let x = (t / s.ramp_time).max(0.0);
                        s.omega * s.ramp_time * (x * x * x - 0.5 * x * x * x * x)
                    }
                }
            },
            Scenario::Harmonic(_) => 0.0,
        }
    }

    /// External load at time `t`, N (f64, continuous time).
    pub fn load(&self, t: f64) -> f64 {
        match self {
            Scenario::Speed(s) => s.load,
            Scenario::Harmonic(h) => h.load_amplitude * (2.0 * PI * h.frequency * t).sin(),
        }
    }

    /// Drive at continuous time `t` with window weight `window` (reference path).
    pub fn drive(&self, t: f64, window: f64) -> Drive<f64> {
        Drive {
            omega_in: self.omega_in(t),
            load: self.load(t),
            window,
        }
    }

    /// θ_in at step k in precision `T`, computed as the GPU kernel's `theta_in` does (the
    /// harmonic screw is held: 0).
    pub fn theta_at<T: Real>(&self, g: &Grid, k: u64) -> T {
        let Scenario::Speed(s) = self else {
            return T::zero();
        };
        let t = T::c(k as f64) * T::c(g.dt);
        let omega = T::c(s.omega);
        match s.profile {
            Profile::Step => omega * t.max(T::zero()),
            Profile::Ramp => {
                let tr = T::c(s.ramp_time);
                if t >= tr {
                    omega * (t - T::c(0.5) * tr)
                } else {
                    let x = (t / tr).max(T::zero());
                    omega * tr * (x * x * x - T::c(0.5) * x * x * x * x)
                }
            }
        }
    }

    /// Drive at time (k + c)·dt computed as the GPU kernel does, in precision `T`: time from the
    /// integer step index, the sine phase from k mod (steps per period) (docs/model.md §11).
    pub fn drive_at<T: Real>(&self, g: &Grid, k: u64, c: f64) -> Drive<T> {
        let p = self.drive_parts_at::<T>(g, k, c);
        Drive {
            omega_in: p.omega_in,
            load: match self {
                Scenario::Speed(_) => p.load_mean,
                Scenario::Harmonic(_) => p.load_amplitude * p.phase.sin(),
            },
            window: p.window,
        }
    }

    /// [`Scenario::drive_at`] before its sine: a lane engine takes the sines of all its lanes
    /// at once (load = mean + amplitude · sin phase).
    pub fn drive_parts_at<T: Real>(&self, g: &Grid, k: u64, c: f64) -> DriveParts<T> {
        let window = if k >= g.window_start {
            T::one()
        } else {
            T::zero()
        };
        match self {
            Scenario::Speed(s) => {
                let t = (T::c(k as f64) + T::c(c)) * T::c(g.dt);
                let omega = match s.profile {
                    Profile::Step => T::c(s.omega),
                    Profile::Ramp => {
                        let x = (t / T::c(s.ramp_time)).min(T::one()).max(T::zero());
                        T::c(s.omega) * x * x * (T::c(3.0) - T::c(2.0) * x)
                    }
                };
                DriveParts {
                    omega_in: omega,
                    load_mean: T::c(s.load),
                    load_amplitude: T::zero(),
                    phase: T::zero(),
                    window,
                }
            }
            Scenario::Harmonic(h) => {
                let m = g.period_steps;
                let phase = load_phase(T::c((k % m) as f64), T::c(c), T::c(m as f64));
                DriveParts {
                    omega_in: T::zero(),
                    load_mean: T::zero(),
                    load_amplitude: T::c(h.load_amplitude),
                    phase,
                    window,
                }
            }
        }
    }
}

/// The harmonic load's phase 2π (i + c) / m at stage fraction `c` of the step whose index in
/// its load period is `i`, with `m` steps per period: the one formula of the scalar drive
/// ([`Scenario::drive_parts_at`]) and of the lane engines' (`crate::simd::drive`).
#[inline(always)]
pub fn load_phase<T: crate::model::Value>(i: T, c: T, m: T) -> T {
    T::c(2.0 * PI) * (i + c) / m
}

/// The drive at one instant before its sine ([`Scenario::drive_parts_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParts<T> {
    /// Screw input speed ω_in, rad/s.
    pub omega_in: T,
    /// Constant part of the load, N.
    pub load_mean: T,
    /// Amplitude of the sinusoidal load, N.
    pub load_amplitude: T,
    /// Phase of the sinusoidal load, rad.
    pub phase: T,
    /// 1 inside the metric window, 0 outside.
    pub window: T,
}

fn speed_profile(s: &SpeedCase, t: f64) -> f64 {
    match s.profile {
        Profile::Step => s.omega,
        Profile::Ramp => {
            let x = (t / s.ramp_time).clamp(0.0, 1.0);
            s.omega * x * x * (3.0 - 2.0 * x)
        }
    }
}
