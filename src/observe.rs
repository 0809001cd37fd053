//! On-the-fly metrics (docs/model.md §9) and probe recording, shared by every CPU path; the WGSL
//! kernel tracks the same quantities at the same step points.

use crate::error::{PrsmError, Result};
use crate::metric;
pub use crate::metric::{HarmonicMetrics, SpeedMetrics};
use crate::scenario::{Grid, Scenario};
use serde::Serialize;

mod harmonic;
mod status;
pub mod steady;
use harmonic::HarmonicIntegral;
pub use harmonic::{FirstHarmonic, LoadPhase};
pub use status::{judge, Status};
use steady::{PeriodRecord, Steady, SteadyConfig, SteadyReport};

/// A probe channel (a time series written at exact step indices).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// x_N, m.
    NutDisplacement,
    /// v_N, m/s.
    NutVelocity,
    /// Σ_i F_L,i, N.
    FrictionForce,
    /// ω_S, rad/s.
    ScrewSpeed,
    /// T_S, N·m.
    InputTorque,
    /// Σ_i f_SR,i, N.
    ContactForceSr,
    /// Σ_i f_RN,i, N.
    ContactForceRn,
    /// (E(t) − E(0) − W(t)) / max(A(t), 1e-12), running energy residual.
    EnergyResidual,
}

impl Channel {
    /// Every channel, in the GPU's channel-index order: bit c of the kernel's `probe_mask` is
    /// `ALL[c]`, and the WGSL `CH_*` constants are generated from this list (src/gpu/shader.rs).
    pub const ALL: [Channel; 8] = [
        Channel::NutDisplacement,
        Channel::NutVelocity,
        Channel::FrictionForce,
        Channel::ScrewSpeed,
        Channel::InputTorque,
        Channel::ContactForceSr,
        Channel::ContactForceRn,
        Channel::EnergyResidual,
    ];

    /// Name as in the spec and in CSV.
    pub fn name(self) -> &'static str {
        match self {
            Channel::NutDisplacement => "nut_displacement",
            Channel::NutVelocity => "nut_velocity",
            Channel::FrictionForce => "friction_force",
            Channel::ScrewSpeed => "screw_speed",
            Channel::InputTorque => "input_torque",
            Channel::ContactForceSr => "contact_force_sr",
            Channel::ContactForceRn => "contact_force_rn",
            Channel::EnergyResidual => "energy_residual",
        }
    }

    /// Parses a channel name, naming the valid ones on failure.
    pub fn parse(s: &str) -> Result<Self> {
        Channel::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| {
                crate::model::params::unknown_key(
                    "output.probes",
                    s,
                    Channel::ALL.iter().map(|c| c.name()),
                )
            })
    }
}

/// Sample indices of the probe series: sample k of S sits at step ⌊k · steps / (S − 1)⌋,
/// computed without overflow as k q + ⌊k r / (S − 1)⌋ with steps = q (S − 1) + r.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProbeSchedule {
    /// Number of samples S (≥ 2).
    pub samples: u32,
    /// Steps of the run.
    pub steps: u64,
}

/// Most probe samples per run (the GPU computes k·r in u32).
pub const MAX_PROBE_SAMPLES: u32 = 65_536;

impl ProbeSchedule {
    /// A schedule of `samples` samples over a run of `steps` steps.
    pub fn new(samples: u32, steps: u64) -> Result<Self> {
        if !(2..=MAX_PROBE_SAMPLES).contains(&samples) {
            return Err(PrsmError::invalid(
                "output.probe_samples",
                format!("must lie in 2..={MAX_PROBE_SAMPLES}"),
                samples,
            ));
        }
        Ok(ProbeSchedule { samples, steps })
    }
    /// Step index of sample `k`.
    pub fn step_of(&self, k: u32) -> u64 {
        let s1 = (self.samples - 1) as u64;
        let q = self.steps / s1;
        let r = self.steps % s1;
        k as u64 * q + (k as u64 * r) / s1
    }
}

/// One step point's observables.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sample {
    /// x_N, m.
    pub x_n: f64,
    /// v_N, m/s.
    pub v_n: f64,
    /// Σ F_L, N.
    pub friction: f64,
    /// ω_S, rad/s.
    pub omega_s: f64,
    /// T_S, N·m.
    pub torque: f64,
    /// Σ f_SR, N.
    pub force_sr: f64,
    /// Σ f_RN, N.
    pub force_rn: f64,
    /// Largest SR penetration, m.
    pub pen_sr: f64,
    /// Largest RN penetration, m.
    pub pen_rn: f64,
    /// Running energy residual (only filled at probe points).
    pub energy_residual: f64,
    /// (sin ωt, cos ωt) of a harmonic load at the point, where the caller has them (the lane
    /// engines' [`LoadPhase`]); `None`: the observer takes them from t.
    pub load_phase: Option<(f64, f64)>,
}

impl Sample {
    /// Value of `c`.
    pub fn channel(&self, c: Channel) -> f64 {
        match c {
            Channel::NutDisplacement => self.x_n,
            Channel::NutVelocity => self.v_n,
            Channel::FrictionForce => self.friction,
            Channel::ScrewSpeed => self.omega_s,
            Channel::InputTorque => self.torque,
            Channel::ContactForceSr => self.force_sr,
            Channel::ContactForceRn => self.force_rn,
            Channel::EnergyResidual => self.energy_residual,
        }
    }
}

/// Recorded probe series.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ProbeSeries {
    /// Channels recorded.
    pub channels: Vec<Channel>,
    /// Sample times, s.
    pub times: Vec<f64>,
    /// `values[c][k]`: channel c at sample k.
    pub values: Vec<Vec<f64>>,
}

/// Energy residual above which an instance is marked diverged (docs/model.md §7).
pub const DIVERGED_RESIDUAL: f64 = 1e-2;
/// The step check: penetrations beyond this multiple of δ* mean the step was too coarse (§11).
pub const STEP_CHECK_FACTOR: f64 = 2.0;
/// Band around F_ss that defines the friction response time (docs/model.md §9).
pub const RESPONSE_BAND: f64 = 0.05;

/// Metrics of one instance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Status.
    pub status: Status,
    /// Steps taken (accepted steps on the reference path).
    pub steps: u64,
    /// Step of the grid, s.
    pub dt: f64,
    /// |E(T) − E(0) − W(T)| / max(A(T), 1e-12).
    pub energy_residual: f64,
    /// Largest SR penetration over the whole run, m.
    pub delta_obs_sr: f64,
    /// Largest RN penetration over the whole run, m.
    pub delta_obs_rn: f64,
    /// Harmonic metrics (harmonic runs).
    pub harmonic: Option<HarmonicMetrics>,
    /// Speed metrics (speed runs).
    pub speed: Option<SpeedMetrics>,
    /// Harmonic runs: the settling, the response class and the window errors.
    pub steady: Option<SteadyReport>,
    /// RHS evaluations.
    pub evaluations: u64,
    /// Rejected steps (reference path).
    pub rejected: u64,
}

impl Metrics {
    /// The scalar metric `name` ([`Metrics::values`]), NaN when the scenario has no such one.
    pub fn value(&self, name: &str) -> f64 {
        self.values()
            .into_iter()
            .find(|(n, _)| *n == name)
            .map_or(f64::NAN, |p| p.1)
    }

    /// (name, value) of every scalar metric, with the names of the spec (for tables, CSV, JSON):
    /// [`metric::ALWAYS`], then the scenario's own, in registry order.
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        let always = [self.energy_residual, self.steps as f64, self.dt];
        let mut v: Vec<_> = metric::ALWAYS.iter().map(|m| m.name).zip(always).collect();
        if let Some(h) = &self.harmonic {
            v.extend(h.values());
        }
        if let Some(s) = &self.speed {
            v.extend(s.values());
        }
        v
    }
}

/// What a path knows at the end of a run, besides the observer's trackers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunEnd {
    /// (∫v_N, ∫F_L, ∫T_S) over the metric window.
    pub window_integrals: [f64; 3],
    /// |E(T) − E(0) − W(T)| / max(A(T), 1e-12) (NaN when the run stopped non-finite).
    pub residual: f64,
    /// Status so far (the residual may still turn `Ok` into `Diverged`).
    pub status: Status,
    /// Steps taken.
    pub steps: u64,
}

/// Declares [`Trackers`] from one list of fields with their starting values, plus the
/// (name, byte offset) table the GPU side flattens into the WGSL `Tracker` (src/gpu/layout.rs).
macro_rules! trackers {
    ($( $(#[doc = $d:literal])* $f:ident = $start:expr ),* $(,)?) => {
        /// The running extrema and window sums of one run (docs/model.md §9), in the precision
        /// of the path that tracks them: f64 in [`Observer`], f32 in the GPU kernel's `Tracker`.
        /// `#[repr(C)]` with every member a `T`, so the f32 one embeds in `GpuTracker` as the
        /// WGSL sees it.
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        pub struct Trackers<T> {
            $( $(#[doc = $d])* pub $f: T, )*
        }

        impl<T: Copy> Trackers<T> {
            /// Every field converted by `f` (the GPU's f32 trackers widen to f64 this way).
            pub fn map<U>(self, f: impl Fn(T) -> U) -> Trackers<U> {
                Trackers { $( $f: f(self.$f), )* }
            }
        }

        impl Trackers<f64> {
            /// Before the first point: minima at +inf, maxima at −inf, sums at 0.
            pub const START: Trackers<f64> = Trackers { $( $f: $start, )* };
        }

        impl Trackers<f32> {
            /// (member name, byte offset) of every field, in declaration order.
            pub const MEMBERS: &'static [(&'static str, usize)] =
                &[ $( (stringify!($f), std::mem::offset_of!(Trackers<f32>, $f)), )* ];
        }
    };
}

trackers! {
    /// Harmonic runs: x_N at the current load period's first point, m.
    x_start = 0.0,
    /// Harmonic runs: v_N there, m/s.
    v_start = 0.0,
    /// Harmonic runs: minimum of x_N over the current load period, m.
    x_min = f64::INFINITY,
    /// Harmonic runs: maximum of x_N over the current load period, m.
    x_max = f64::NEG_INFINITY,
    /// Harmonic runs: largest SR penetration in the current load period, m.
    pen_sr_period = f64::NEG_INFINITY,
    /// Harmonic runs: largest RN penetration in the current load period, m.
    pen_rn_period = f64::NEG_INFINITY,
    /// Largest SR penetration over the run, m.
    pen_sr_all = f64::NEG_INFINITY,
    /// Largest RN penetration over the run, m.
    pen_rn_all = f64::NEG_INFINITY,
    /// Largest Σ F_L over the run, N.
    friction_max = f64::NEG_INFINITY,
    /// Harmonic runs: trapezoid sum of x_N cos(ωt) over the current load period, m·s.
    h1_cos = 0.0,
    /// The compensation of the GPU's f32 Kahan sum of `h1_cos` (the sum is h1_cos − h1_cos_err);
    /// 0 on the CPU, whose f64 sum needs none, m·s.
    h1_cos_err = 0.0,
    /// Harmonic runs: trapezoid sum of x_N sin(ωt) over the current load period, m·s.
    h1_sin = 0.0,
    /// The compensation of the GPU's Kahan sum of `h1_sin`, m·s.
    h1_sin_err = 0.0,
}

/// Tracks the metrics of one run at its step points.
#[derive(Debug, Clone)]
pub struct Observer {
    trackers: Trackers<f64>,
    harmonic: Option<HarmonicIntegral>,
    steady: Option<Steady>,
    friction_series: Vec<(f64, f64)>,
    keep_friction: bool,
    /// Probe series being recorded.
    pub probes: ProbeSeries,
}

impl Observer {
    /// An observer recording `channels`; speed runs also keep the friction series for t_r.
    pub fn new(scenario: &Scenario, channels: &[Channel]) -> Self {
        Observer {
            trackers: Trackers::START,
            harmonic: HarmonicIntegral::of(scenario),
            steady: Steady::of(scenario),
            friction_series: Vec::new(),
            keep_friction: matches!(scenario, Scenario::Speed(_)),
            probes: ProbeSeries {
                channels: channels.to_vec(),
                times: vec![],
                values: vec![vec![]; channels.len()],
            },
        }
    }

    /// Whether the probe at this point needs the running energy residual.
    pub fn wants_energy(&self) -> bool {
        self.probes.channels.contains(&Channel::EnergyResidual)
    }

    /// Whether a point that ends a load period needs it: a harmonic run's residual is taken
    /// where its window ends.
    pub fn wants_period_energy(&self) -> bool {
        self.steady.is_some()
    }

    /// Records the step point at time `t`; `boundary` marks the point that ends a load period
    /// (harmonic runs; once per point), `probe` a probe sample.
    pub fn observe(&mut self, t: f64, s: &Sample, boundary: bool, probe: bool) {
        let tr = &mut self.trackers;
        tr.pen_sr_all = tr.pen_sr_all.max(s.pen_sr);
        tr.pen_rn_all = tr.pen_rn_all.max(s.pen_rn);
        tr.friction_max = tr.friction_max.max(s.friction);
        if let (Some(h), Some(steady)) = (&mut self.harmonic, &mut self.steady) {
            if h.is_first() {
                start_period(tr, s);
            }
            h.add(tr, t, s.x_n, s.load_phase);
            tr.x_min = tr.x_min.min(s.x_n);
            tr.x_max = tr.x_max.max(s.x_n);
            tr.pen_sr_period = tr.pen_sr_period.max(s.pen_sr);
            tr.pen_rn_period = tr.pen_rn_period.max(s.pen_rn);
            if boundary {
                steady.push(PeriodRecord {
                    residual: s.energy_residual,
                    ..period_record(tr)
                });
                start_period(tr, s);
            }
        }
        if probe {
            // Without channels the times would be dead weight in every outcome of a sweep.
            if !self.probes.channels.is_empty() {
                self.probes.times.push(t);
            }
            for (c, vals) in self
                .probes
                .channels
                .iter()
                .zip(self.probes.values.iter_mut())
            {
                vals.push(s.channel(*c));
            }
            if self.keep_friction {
                self.friction_series.push((t, s.friction));
            }
        }
    }

    /// True once a harmonic run's window is complete: the run may stop.
    pub fn done(&self) -> bool {
        self.steady.as_ref().is_some_and(Steady::done)
    }

    /// Turns the tracked values and the end of the run into metrics; `a` is the lead per
    /// radian (m/rad) for the kinematic velocity.
    pub fn finish(&self, scenario: &Scenario, grid: &Grid, a: f64, end: RunEnd) -> Metrics {
        let RunEnd {
            window_integrals,
            residual,
            mut status,
            steps,
        } = end;
        let window = self.steady.as_ref().map(Steady::finish);
        // A harmonic run's residual is the one at its window's end (`PeriodRecord::residual`),
        // whatever the path integrated past it; a run that stopped non-finite has none, and the
        // GPU's records carry none (its residual is its final state's).
        let residual = match &window {
            Some((_, report)) if residual.is_finite() && report.residual.is_finite() => {
                report.residual
            }
            _ => residual,
        };
        if status == Status::Ok && residual > DIVERGED_RESIDUAL {
            status = Status::Diverged;
        }
        let tr = &self.trackers;
        let (harmonic, speed, steady) = match scenario {
            Scenario::Harmonic(_) => {
                let (h, report) = window.expect("a harmonic observer has a controller");
                (Some(h), None, Some(report))
            }
            Scenario::Speed(s) => {
                let tw = grid.window_duration();
                let v_ss = window_integrals[0] / tw;
                let f_ss = window_integrals[1] / tw;
                (
                    None,
                    Some(SpeedMetrics {
                        nut_velocity_ss: v_ss,
                        velocity_error: v_ss / (a * s.omega) - 1.0,
                        friction_ss: f_ss,
                        torque_ss: window_integrals[2] / tw,
                        response_time: response_time(&self.friction_series, f_ss),
                        friction_overshoot: tr.friction_max / f_ss - 1.0,
                    }),
                    None,
                )
            }
        };
        Metrics {
            status,
            steps,
            dt: grid.dt,
            energy_residual: residual,
            delta_obs_sr: self.penetrations().0,
            delta_obs_rn: self.penetrations().1,
            harmonic,
            speed,
            steady,
            evaluations: 0,
            rejected: 0,
        }
    }

    /// True when a penetration exceeded the step check (docs/model.md §11).
    pub fn step_limited(&self, grid: &Grid) -> bool {
        let (sr, rn) = self.penetrations();
        sr > STEP_CHECK_FACTOR * grid.delta_star_sr || rn > STEP_CHECK_FACTOR * grid.delta_star_rn
    }

    /// Largest (SR, RN) penetration of the run, m: for a harmonic run up to the end of its
    /// window (`Steady::penetrations`), so that it does not depend on how far a path
    /// integrated past it; else over every step point.
    fn penetrations(&self) -> (f64, f64) {
        match &self.steady {
            Some(st) if st.periods() > 0 => st.penetrations(),
            _ => (self.trackers.pen_sr_all, self.trackers.pen_rn_all),
        }
    }
}

/// The record of the load period the trackers hold (harmonic runs).
fn period_record(tr: &Trackers<f64>) -> PeriodRecord {
    PeriodRecord {
        x_start: tr.x_start,
        v_start: tr.v_start,
        cos: tr.h1_cos - tr.h1_cos_err,
        sin: tr.h1_sin - tr.h1_sin_err,
        x_min: tr.x_min,
        x_max: tr.x_max,
        pen_sr: tr.pen_sr_period,
        pen_rn: tr.pen_rn_period,
        residual: f64::NAN,
    }
}

/// Starts a load period at the point `s`: its first point, whose panel the next point adds.
fn start_period(tr: &mut Trackers<f64>, s: &Sample) {
    tr.x_start = s.x_n;
    tr.v_start = s.v_n;
    tr.x_min = s.x_n;
    tr.x_max = s.x_n;
    tr.pen_sr_period = s.pen_sr;
    tr.pen_rn_period = s.pen_rn;
    tr.h1_cos = 0.0;
    tr.h1_cos_err = 0.0;
    tr.h1_sin = 0.0;
    tr.h1_sin_err = 0.0;
}

impl Steady {
    /// The controller of a harmonic scenario (none for speed runs).
    pub fn of(scenario: &Scenario) -> Option<Steady> {
        match scenario {
            Scenario::Harmonic(h) => Some(Steady::new(SteadyConfig::of(h))),
            Scenario::Speed(_) => None,
        }
    }
}

/// Earliest time after which `series` stays within ±[`RESPONSE_BAND`] of `f_ss`, with the
/// crossing interpolated linearly between the last sample outside the band and the next one.
pub fn response_time(series: &[(f64, f64)], f_ss: f64) -> f64 {
    let band = RESPONSE_BAND * f_ss.abs();
    let outside = |f: f64| (f - f_ss).abs() > band;
    match series.iter().rposition(|&(_, f)| outside(f)) {
        None => series.first().map_or(0.0, |s| s.0),
        Some(i) if i + 1 == series.len() => series[i].0,
        Some(i) => {
            let (t0, f0) = series[i];
            let (t1, f1) = series[i + 1];
            let edge = if f0 > f_ss { f_ss + band } else { f_ss - band };
            let frac = ((f0 - edge) / (f0 - f1)).clamp(0.0, 1.0);
            t0 + frac * (t1 - t0)
        }
    }
}

impl Observer {
    /// An observer holding trackers computed elsewhere (the GPU kernel), the recorded probe
    /// series and, for speed runs, the (t, Σ F_L) series at the probe points that t_r needs.
    /// `steady` is the controller the kernel's period records were fed to (harmonic runs).
    pub fn from_raw(
        scenario: &Scenario,
        trackers: Trackers<f64>,
        probes: ProbeSeries,
        friction_series: Vec<(f64, f64)>,
        steady: Option<Steady>,
    ) -> Self {
        Observer {
            trackers,
            // The kernel summed the periods itself.
            harmonic: None,
            steady,
            friction_series,
            keep_friction: matches!(scenario, Scenario::Speed(_)),
            probes,
        }
    }
}
