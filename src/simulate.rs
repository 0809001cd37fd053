//! One instance, end to end, on the CPU: the fixed-step RK4 (f32 or f64, the GPU kernel's twin)
//! and the adaptive RKF45 reference (f64).

use crate::error::{PrsmError, Result};
use crate::model::{energy, rhs, Clearances, Derived, Layout, Params, Plant, Real, Slot};
use crate::observe::{Channel, Metrics, Observer, ProbeSchedule, ProbeSeries, RunEnd, Status};
use crate::scenario::{auto_step, Grid, Initial, Scenario, StepChoice};
use crate::solver::{Rk4, Rkf45, Rkf45Config, Stage};
use serde::Serialize;

mod points;
pub use points::running_residual;
use points::sample;
pub(crate) use points::PointObserver;

/// Default relative tolerance of the reference path.
pub const DEFAULT_RTOL: f64 = 1e-8;
/// Default number of probe samples.
pub const DEFAULT_PROBE_SAMPLES: u32 = 2000;
/// Floor of A in the energy residual's denominator, J (docs/model.md §7); the WGSL's f32
/// `ENERGY_FLOOR` is generated from it.
pub const ENERGY_FLOOR: f64 = 1e-12;

/// Everything one run needs.
#[derive(Debug, Clone, Serialize)]
pub struct Instance {
    /// Model parameters.
    pub params: Params,
    /// Derived quantities of `params`.
    #[serde(skip)]
    pub derived: Derived,
    /// Per-thread effective clearances.
    #[serde(skip)]
    pub clearances: Clearances,
    /// Scenario.
    pub scenario: Scenario,
    /// Fixed-step choice (RK4 paths; the reference uses the same grid for its stops).
    pub step: StepChoice,
    /// Relative tolerance of the reference path.
    pub rtol: f64,
    /// Probe channels to record.
    pub probes: Vec<Channel>,
    /// Probe samples over the run (speed runs always sample the friction for t_r).
    pub probe_samples: u32,
}

/// Assembles an [`Instance`]: every setting is given before [`InstanceBuilder::build`]
/// validates the whole, so no instance exists with fields patched after its checks.
#[derive(Debug, Clone)]
pub struct InstanceBuilder {
    params: Params,
    clearances: Clearances,
    scenario: Scenario,
    step: StepChoice,
    rtol: f64,
    probes: Vec<Channel>,
    probe_samples: u32,
    allow_implausible: bool,
}

impl InstanceBuilder {
    /// Lets inputs outside the plausibility bounds of `crate::scenario::plausible` through
    /// (default: refused).
    pub fn allow_implausible(mut self, allow: bool) -> Self {
        self.allow_implausible = allow;
        self
    }

    /// The fixed-step choice of the RK4 paths (default: the automatic step).
    pub fn step(mut self, step: StepChoice) -> Self {
        self.step = step;
        self
    }

    /// The reference path's relative tolerance (default [`DEFAULT_RTOL`]).
    pub fn rtol(mut self, rtol: f64) -> Self {
        self.rtol = rtol;
        self
    }

    /// Probe channels to record, with `samples` samples over the run (default: none).
    pub fn probes(mut self, channels: Vec<Channel>, samples: u32) -> Self {
        self.probes = channels;
        self.probe_samples = samples;
        self
    }

    /// Validates and assembles the instance.
    pub fn build(self) -> Result<Instance> {
        let InstanceBuilder {
            params,
            clearances,
            scenario,
            step,
            rtol,
            probes,
            probe_samples,
            allow_implausible,
        } = self;
        let derived = Derived::new(&params)?;
        scenario.validate()?;
        if !allow_implausible {
            crate::scenario::plausible::check(&params, &derived, &scenario)?;
        }
        if clearances.rollers != derived.rollers || clearances.threads != derived.threads {
            return Err(PrsmError::Clearances {
                path: "(clearances)".into(),
                message: format!(
                    "shape {} rollers x {} threads does not match the model's {} x {}",
                    clearances.rollers, clearances.threads, derived.rollers, derived.threads
                ),
            });
        }
        if !(rtol.is_finite() && rtol > 0.0 && rtol < 1.0) {
            return Err(PrsmError::invalid(
                "solver.rtol",
                "must lie in (0, 1)",
                rtol,
            ));
        }
        let inst = Instance {
            params,
            derived,
            clearances,
            scenario,
            step,
            rtol,
            probes,
            probe_samples,
        };
        inst.grid()?;
        Ok(inst)
    }
}

impl Instance {
    /// The steps the run is expected to take, for scheduling: its grid's, or for a harmonic run
    /// that settles itself, `SteadyConfig::expected_periods` of them (its grid holds the most
    /// it can take). 0 for an instance without a grid (it fails at once).
    pub fn expected_steps(&self) -> u64 {
        self.grid().map_or(0, |g| {
            crate::observe::steady::expected_steps(&self.scenario, &g)
        })
    }

    /// True when a clearance is negative (interference): the far flank of a thread can then
    /// touch, which the lane engines and the GPU kernel leave out of batches without it.
    pub fn interferes(&self) -> bool {
        self.clearances.values.iter().any(|&c| c < 0.0)
    }

    /// True when the instance's measuring window is placed as it runs (a harmonic run without
    /// `settle_cycles`): a run of it at another step may settle differently.
    pub fn settles_itself(&self) -> bool {
        matches!(&self.scenario, Scenario::Harmonic(h) if h.settle_cycles.is_none())
    }

    /// The instance measured over the window another run of it chose (`m`, its metrics): a fixed
    /// settle of `m`'s settled periods and a window of its measured ones. The error check and
    /// the validation compare runs of one window this way, so that their difference is the
    /// step's (or the integrator's), not the settling's. Unchanged for a speed run, or when `m`
    /// has no window (a failed run).
    pub fn pinned(mut self, m: &Metrics) -> Instance {
        if let (Scenario::Harmonic(h), Some(st)) = (&mut self.scenario, &m.steady) {
            if st.measured > 0 {
                h.settle_cycles = Some(st.settled);
                h.measure_cycles = st.measured;
            }
        }
        self
    }

    /// Validates and assembles an instance with the default output (no probes): the short
    /// form of [`Instance::builder`].
    pub fn new(
        params: Params,
        clearances: Clearances,
        scenario: Scenario,
        step: StepChoice,
        rtol: f64,
    ) -> Result<Self> {
        Instance::builder(params, clearances, scenario)
            .step(step)
            .rtol(rtol)
            .build()
    }

    /// An instance to assemble: the automatic step, [`DEFAULT_RTOL`], no probes until set.
    pub fn builder(params: Params, clearances: Clearances, scenario: Scenario) -> InstanceBuilder {
        InstanceBuilder {
            params,
            clearances,
            scenario,
            step: StepChoice::AUTO,
            rtol: DEFAULT_RTOL,
            probes: vec![],
            probe_samples: DEFAULT_PROBE_SAMPLES,
            allow_implausible: false,
        }
    }

    /// The step grid.
    pub fn grid(&self) -> Result<Grid> {
        self.scenario.grid(&self.derived, self.step)
    }

    /// The plant in precision `T`.
    pub fn plant<T: Real>(&self) -> Result<Plant<T>> {
        Plant::new(&self.params, &self.derived, &self.clearances)
    }

    /// Initial state (docs/model.md §3), f64, full integrated length.
    pub fn initial_state(&self) -> Result<Vec<f64>> {
        let plant = self.plant::<f64>()?;
        match &self.scenario {
            Scenario::Speed(s) if s.initial == Initial::Equilibrium => {
                crate::modes::equilibrium(&plant, s.load)
            }
            _ => Ok(vec![0.0; plant.layout.len()]),
        }
    }

    /// Per-state absolute tolerances of the reference path: `rtol` times a scale per state kind,
    /// built from the design flank deflection ℓ = max δ* and the fastest mode 1/dt_auto
    /// (lengths ℓ, velocities ℓ ω_max, angles ℓ/a, bristles μ_s F / (N k0), energies F ℓ).
    pub fn default_atol(&self) -> Vec<f64> {
        let d = &self.derived;
        let load = self.scenario.load_scale().abs().max(1000.0);
        let auto = auto_step(d, load);
        let ell = auto.delta_star_sr.max(auto.delta_star_rn);
        let vel = ell / auto.dt;
        let l = Layout::new(d.rollers);
        let beta =
            self.params.friction_static * load / (d.rollers as f64 * self.params.bristle_stiffness);
        (0..l.len())
            .map(|k| {
                let scale = match l.slot(k).expect("inside the state") {
                    Slot::Phi => ell / d.a,
                    Slot::Omega => vel / d.a,
                    Slot::Xs | Slot::ZSr(_) | Slot::ZRn(_) | Slot::QVelocity => ell,
                    Slot::Vs | Slot::VR(_) | Slot::VN => vel,
                    Slot::Beta(_) => beta,
                    Slot::Work | Slot::AbsWork | Slot::QFriction | Slot::QTorque => load * ell,
                };
                self.rtol * scale
            })
            .collect()
    }
}

/// Result of one run.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// Metrics.
    pub metrics: Metrics,
    /// Probe series of the requested channels.
    pub probes: ProbeSeries,
}

/// Fixed-step RK4 in precision `T` at the instance's grid: the CPU twin of the GPU kernel.
pub fn run_rk4<T: Real>(inst: &Instance) -> Result<Outcome> {
    let grid = inst.grid()?;
    let plant = inst.plant::<T>()?;
    let l = plant.layout;
    let mut y: Vec<T> = inst.initial_state()?.into_iter().map(T::c).collect();
    let e0 = energy(&plant, &y).f64();
    let mut points = PointObserver::new(inst, grid, e0)?;
    let mut obs = Observer::new(&inst.scenario, &inst.probes);
    let mut rk = Rk4::new(l.len());
    let dt = T::c(grid.dt);
    let mut dy = vec![T::zero(); l.len()];
    let mut status = Status::Ok;
    let mut steps_done = grid.steps;

    let mut ended_early = false;
    for k in 0..grid.steps {
        rk.step(dt, &mut y, |stage, ys, dys| {
            let c = stage.fraction();
            let drive = inst.scenario.drive_at::<T>(&grid, k, c);
            let aux = rhs(&plant, &drive, ys, dys);
            if stage == Stage::Start {
                points.observe(inst, &plant, k, ys, &aux, &mut obs);
            }
        });
        if y.iter().any(|v| !v.is_finite()) {
            status = Status::Nonfinite;
            steps_done = k + 1;
            break;
        }
        // The window closed at point k: this step was the last (its stage 1 observed k).
        if obs.done() {
            steps_done = k + 1;
            ended_early = true;
            break;
        }
    }
    if status == Status::Ok && !ended_early {
        points.observe_end(inst, &plant, &y, &mut dy, &mut obs);
    }
    Ok(finish_rk4(
        inst,
        &grid,
        &plant,
        obs,
        Rk4End {
            y: &y,
            e0,
            status,
            steps: steps_done,
            final_point: status == Status::Ok && !ended_early,
        },
    ))
}

/// Where a fixed-step RK4 run stopped, as the CPU loop or the GPU kernel leaves it.
#[derive(Debug, Clone, Copy)]
pub struct Rk4End<'a, T> {
    /// Final state, instance layout.
    pub y: &'a [T],
    /// E(0), J.
    pub e0: f64,
    /// `Ok` (finished), `Nonfinite`, or `Diverged` (the GPU could not finish the run).
    pub status: Status,
    /// Steps taken.
    pub steps: u64,
    /// The point after the last step was evaluated (the run went to the end of its grid).
    pub final_point: bool,
}

/// The end of every fixed-step RK4 run, CPU ([`run_rk4`]) and GPU alike: the final energy
/// residual (finished runs only), the step check, the window integrals, the metrics and the
/// evaluation count.
pub fn finish_rk4<T: Real>(
    inst: &Instance,
    grid: &Grid,
    plant: &Plant<T>,
    obs: Observer,
    end: Rk4End<'_, T>,
) -> Outcome {
    let Rk4End {
        y,
        e0,
        mut status,
        steps,
        final_point,
    } = end;
    let l = plant.layout;
    let residual = if status == Status::Ok {
        running_residual(plant, y, e0).abs()
    } else {
        f64::NAN
    };
    if status == Status::Ok && obs.step_limited(grid) {
        status = Status::StepLimited;
    }
    let q = [
        y[l.q_velocity()].f64(),
        y[l.q_friction()].f64(),
        y[l.q_torque()].f64(),
    ];
    let end = RunEnd {
        window_integrals: q,
        residual,
        status,
        steps,
    };
    let mut metrics = obs.finish(&inst.scenario, grid, inst.derived.a, end);
    crate::observe::judge(&mut metrics, inst.params.pitch);
    metrics.evaluations = 4 * steps + u64::from(final_point);
    Outcome {
        metrics,
        probes: obs.probes,
    }
}

/// The adaptive RKF45 reference in f64. It lands exactly on every probe time and window edge
/// of the instance's grid, so its metrics compare one to one with the RK4 paths.
pub fn run_reference(inst: &Instance) -> Result<Outcome> {
    let grid = inst.grid()?;
    let plant = inst.plant::<f64>()?;
    let l = plant.layout;
    let mut y = inst.initial_state()?;
    let e0 = energy(&plant, &y);
    let sched = ProbeSchedule::new(inst.probe_samples, grid.steps)?;
    let t_window = grid.time(grid.window_start);
    let t_end = grid.time(grid.steps);

    // Stops: probe times (with multiplicity), and the ends of the segments integrated one after
    // another: the window edge of a speed run, every period boundary of a harmonic one (whose
    // controller may end the run at any of them).
    let mut stops: Vec<(f64, u32)> = Vec::new();
    for k in 0..sched.samples {
        let t = grid.time(sched.step_of(k));
        match stops.last_mut() {
            Some((tl, n)) if *tl == t => *n += 1,
            _ => stops.push((t, 1)),
        }
    }
    let m = grid.period_steps;
    let ends: Vec<(f64, f64)> = match grid.steps.checked_div(m) {
        Some(periods) => (1..=periods).map(|j| (grid.time(j * m), 1.0)).collect(),
        None => vec![(t_window, 0.0), (t_end, 1.0)],
    };
    for &(t, _) in &ends {
        if let Err(pos) = stops.binary_search_by(|s| s.0.total_cmp(&t)) {
            stops.insert(pos, (t, 0));
        }
    }

    let mut cfg = Rkf45Config::uniform(l.len(), inst.rtol, 0.0);
    cfg.atol = inst.default_atol();
    let mut solver = Rkf45::new(cfg);
    let mut obs = Observer::new(&inst.scenario, &inst.probes);
    let mut dy = vec![0.0; l.len()];
    let scenario = &inst.scenario;
    let mut observe =
        |t: f64, y: &[f64], window: f64, probes: u32, boundary: bool, obs: &mut Observer| {
            let aux = rhs(&plant, &scenario.drive(t, window), y, &mut dy);
            let mut s = sample(&plant, y, &aux, scenario.theta_in(t));
            if (probes > 0 && obs.wants_energy()) || (boundary && obs.wants_period_energy()) {
                s.energy_residual = running_residual(&plant, y, e0);
            }
            obs.observe(t, &s, boundary, probes > 0);
            for _ in 1..probes {
                obs.observe(t, &s, false, true);
            }
        };

    let first = stops.iter().take_while(|s| s.0 == 0.0).map(|s| s.1).sum();
    let w0 = ends
        .first()
        .map_or(0.0, |e| if e.0 == 0.0 { 1.0 } else { e.1 });
    observe(
        0.0,
        &y,
        if t_window == 0.0 { 1.0 } else { w0 },
        first,
        false,
        &mut obs,
    );
    let mut status = Status::Ok;
    let mut t_a = 0.0;
    for &(t_b, window) in &ends {
        if t_b <= t_a {
            continue;
        }
        let seg: Vec<(f64, u32)> = stops
            .iter()
            .copied()
            .filter(|s| s.0 > t_a && s.0 <= t_b)
            .collect();
        let times: Vec<f64> = seg.iter().map(|s| s.0).collect();
        let mut sys = |t: f64, y: &[f64], dy: &mut [f64]| {
            rhs(&plant, &scenario.drive(t, window), y, dy);
        };
        let res = solver.integrate(&mut sys, t_a, &mut y, &times, |t, y, stop| {
            let probes = stop.map_or(0, |i| seg[i].1);
            let boundary = m > 0 && stop.is_some() && t == t_b;
            observe(t, y, window, probes, boundary, &mut obs);
        });
        match res {
            Ok(()) => {}
            Err(PrsmError::NonFinite { .. }) => {
                status = Status::Nonfinite;
                break;
            }
            // Step underflow and the step budget carry t to the caller (the batch backends
            // turn them into `diverged`).
            Err(e) => return Err(e),
        }
        t_a = t_b;
        if obs.done() {
            break;
        }
    }
    let residual = if status == Status::Nonfinite {
        f64::NAN
    } else {
        running_residual(&plant, &y, e0).abs()
    };
    let q = [y[l.q_velocity()], y[l.q_friction()], y[l.q_torque()]];
    let end = RunEnd {
        window_integrals: q,
        residual,
        status,
        steps: solver.stats.accepted,
    };
    let mut metrics = obs.finish(scenario, &grid, inst.derived.a, end);
    crate::observe::judge(&mut metrics, inst.params.pitch);
    metrics.evaluations = solver.stats.evaluations;
    metrics.rejected = solver.stats.rejected;
    Ok(Outcome {
        metrics,
        probes: obs.probes,
    })
}
