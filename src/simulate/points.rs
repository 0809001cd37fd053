//! A fixed-step run's step points as its observer sees them: the observables of a state
//! ([`sample`]), the running energy residual, and the probe schedule and period boundaries of
//! [`PointObserver`], shared by the scalar RK4 loop, the reference and the lane engines.

use super::{Instance, ENERGY_FLOOR};
use crate::error::Result;
use crate::model::{energy, nut_displacement, rhs, Aux, Plant, Real};
use crate::observe::{Observer, ProbeSchedule, Sample};
use crate::scenario::Grid;

/// The observables of state `y` with the right-hand side's `aux` there (no energy residual).
pub(super) fn sample<T: Real>(plant: &Plant<T>, y: &[T], aux: &Aux<T>, theta_in: T) -> Sample {
    Sample {
        x_n: nut_displacement(plant, y, theta_in).f64(),
        v_n: y[plant.layout.v_n()].f64(),
        friction: aux.friction.f64(),
        omega_s: y[1].f64(),
        torque: aux.input_torque.f64(),
        force_sr: aux.force_sr.f64(),
        force_rn: aux.force_rn.f64(),
        pen_sr: aux.penetration_sr.f64(),
        pen_rn: aux.penetration_rn.f64(),
        energy_residual: f64::NAN,
        load_phase: None,
    }
}

/// Signed energy residual (E(y) − E0 − W) / max(A, 1e-12) of state `y` (docs/model.md §7); the
/// run's residual is its magnitude at the end.
pub fn running_residual<T: Real>(plant: &Plant<T>, y: &[T], e0: f64) -> f64 {
    let l = plant.layout;
    let a = y[l.abs_work()].f64().max(ENERGY_FLOOR);
    (energy(plant, y).f64() - e0 - y[l.work()].f64()) / a
}

/// One fixed-step RK4 run's observation of its step points: the probe schedule and E(0), shared
/// by [`run_rk4`] and the lanes of the SIMD engine (`crate::simd`), so both observe alike.
#[derive(Debug, Clone)]
pub(crate) struct PointObserver {
    /// The instance's grid.
    pub grid: Grid,
    /// E(0), J.
    pub e0: f64,
    sched: ProbeSchedule,
    next_probe: u32,
}

impl PointObserver {
    /// Ready for step 0 of `grid` with E(0) = `e0`.
    pub fn new(inst: &Instance, grid: Grid, e0: f64) -> Result<Self> {
        Ok(PointObserver {
            sched: ProbeSchedule::new(inst.probe_samples, grid.steps)?,
            grid,
            e0,
            next_probe: 0,
        })
    }

    /// Observes step point `k` at state `y` with the right-hand side's `aux` there.
    pub fn observe<T: Real>(
        &mut self,
        inst: &Instance,
        plant: &Plant<T>,
        k: u64,
        y: &[T],
        aux: &Aux<T>,
        obs: &mut Observer,
    ) {
        let theta = inst.scenario.theta_at::<T>(&self.grid, k);
        let s = sample(plant, y, aux, theta);
        let e0 = self.e0;
        self.observe_sample(k, s, obs, || running_residual(plant, y, e0));
    }

    /// [`Self::observe`] of the point whose observables are `s` (its `energy_residual`
    /// unset): `residual` gives the running energy residual of the point's state, called only
    /// where a probe or the end of a load period needs it. The lane engines hand over a lane's
    /// observables without moving its whole state out of the vectors.
    pub fn observe_sample(
        &mut self,
        k: u64,
        mut s: Sample,
        obs: &mut Observer,
        residual: impl FnOnce() -> f64,
    ) {
        let grid = &self.grid;
        let mut probes = 0;
        while self.next_probe < self.sched.samples && self.sched.step_of(self.next_probe) == k {
            self.next_probe += 1;
            probes += 1;
        }
        let m = grid.period_steps;
        let boundary = m > 0 && k > 0 && k.is_multiple_of(m);
        if (probes > 0 && obs.wants_energy()) || (boundary && obs.wants_period_energy()) {
            s.energy_residual = residual();
        }
        obs.observe(grid.time(k), &s, boundary, probes > 0);
        for _ in 1..probes {
            obs.observe(grid.time(k), &s, false, true);
        }
    }

    /// Observes the last point of a finished run at `y` (it has no following step whose first
    /// stage would report it); `dy` is scratch.
    pub fn observe_end<T: Real>(
        &mut self,
        inst: &Instance,
        plant: &Plant<T>,
        y: &[T],
        dy: &mut [T],
        obs: &mut Observer,
    ) {
        let k = self.grid.steps;
        let drive = inst
            .scenario
            .drive_at::<T>(&self.grid, k.saturating_sub(1), 1.0);
        let aux = rhs(plant, &drive, y, dy);
        self.observe(inst, plant, k, y, &aux, obs);
    }
}
