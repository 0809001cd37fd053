//! Runge–Kutta–Fehlberg 4(5), f64, adaptive, with per-state absolute tolerances.
//!
//! The fifth-order solution is propagated (local extrapolation) and the difference to the
//! embedded fourth-order one is the error estimate, measured in the max norm
//! |e_i| / (atol_i + rtol max(|y_i|, |y_new_i|)). Steps are clipped so they land exactly on each
//! requested stop (probe times, window edges, the end) and never step over one.

use crate::error::{PrsmError, Result};

/// A system dy/dt = f(t, y) in f64.
pub trait System {
    /// Evaluates the derivative at time `t`, s.
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]);
}

impl<F: FnMut(f64, &[f64], &mut [f64])> System for F {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self(t, y, dy)
    }
}

/// Fehlberg's nodes c_i.
const C: [f64; 6] = [0.0, 1.0 / 4.0, 3.0 / 8.0, 12.0 / 13.0, 1.0, 1.0 / 2.0];
/// Fehlberg's coupling coefficients a_ij (row i, lower triangle).
const A: [[f64; 5]; 6] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 4.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 32.0, 9.0 / 32.0, 0.0, 0.0, 0.0],
    [1932.0 / 2197.0, -7200.0 / 2197.0, 7296.0 / 2197.0, 0.0, 0.0],
    [439.0 / 216.0, -8.0, 3680.0 / 513.0, -845.0 / 4104.0, 0.0],
    [
        -8.0 / 27.0,
        2.0,
        -3544.0 / 2565.0,
        1859.0 / 4104.0,
        -11.0 / 40.0,
    ],
];
/// Fifth-order weights.
const B5: [f64; 6] = [
    16.0 / 135.0,
    0.0,
    6656.0 / 12825.0,
    28561.0 / 56430.0,
    -9.0 / 50.0,
    2.0 / 55.0,
];
/// Fourth-order weights.
const B4: [f64; 6] = [
    25.0 / 216.0,
    0.0,
    1408.0 / 2565.0,
    2197.0 / 4104.0,
    -1.0 / 5.0,
    0.0,
];

/// Safety factor on the optimal step.
const SAFETY: f64 = 0.9;
/// Largest step growth per accepted step.
const MAX_GROWTH: f64 = 5.0;
/// Largest step shrink per rejected step.
const MIN_SHRINK: f64 = 0.2;

/// Solver settings.
#[derive(Debug, Clone)]
pub struct Rkf45Config {
    /// Relative tolerance. Default 1e-8.
    pub rtol: f64,
    /// Absolute tolerance of each state, in the state's unit.
    pub atol: Vec<f64>,
    /// First step to try, s. Default: chosen from the first derivative.
    pub h_init: Option<f64>,
    /// Largest step, s. Default: unbounded.
    pub h_max: f64,
    /// Step budget before [`PrsmError::StepLimit`]. Default 2e8.
    pub max_steps: u64,
}

impl Rkf45Config {
    /// `rtol` with the same absolute tolerance `atol` for all `dim` states.
    pub fn uniform(dim: usize, rtol: f64, atol: f64) -> Self {
        Rkf45Config {
            rtol,
            atol: vec![atol; dim],
            h_init: None,
            h_max: f64::INFINITY,
            max_steps: 200_000_000,
        }
    }
}

/// Step statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Right-hand-side evaluations.
    pub evaluations: u64,
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
}

/// The RKF45 integrator with its work buffers; the step size carries over between calls so a
/// run split into segments does not restart from a tiny step.
#[derive(Debug, Clone)]
pub struct Rkf45 {
    cfg: Rkf45Config,
    k: [Vec<f64>; 6],
    tmp: Vec<f64>,
    y5: Vec<f64>,
    h: Option<f64>,
    /// Accumulated statistics.
    pub stats: Stats,
}

impl Rkf45 {
    /// A solver for states of length `cfg.atol.len()`.
    pub fn new(cfg: Rkf45Config) -> Self {
        let n = cfg.atol.len();
        let z = vec![0.0; n];
        Rkf45 {
            h: cfg.h_init,
            cfg,
            k: [
                z.clone(),
                z.clone(),
                z.clone(),
                z.clone(),
                z.clone(),
                z.clone(),
            ],
            tmp: z.clone(),
            y5: z,
            stats: Stats::default(),
        }
    }

    /// Integrates `y` from `t0` through each of `stops` (ascending, all > t0), landing exactly on
    /// each. `on_step(t, y, stop)` is called after every accepted step, with `Some(index)` when
    /// the step landed on `stops[index]`.
    pub fn integrate<S: System>(
        &mut self,
        sys: &mut S,
        t0: f64,
        y: &mut [f64],
        stops: &[f64],
        mut on_step: impl FnMut(f64, &[f64], Option<usize>),
    ) -> Result<()> {
        let n = y.len();
        assert_eq!(
            n,
            self.cfg.atol.len(),
            "state length must match the tolerance vector"
        );
        let mut t = t0;
        for (si, &stop) in stops.iter().enumerate() {
            if stop <= t {
                if stop == t {
                    on_step(t, y, Some(si));
                }
                continue;
            }
            loop {
                if self.stats.accepted + self.stats.rejected >= self.cfg.max_steps {
                    return Err(PrsmError::StepLimit {
                        t,
                        max_steps: self.cfg.max_steps,
                    });
                }
                let mut h = match self.h {
                    Some(h) => h,
                    None => self.initial_step(sys, t, y, stop - t),
                }
                .min(self.cfg.h_max);
                let remaining = stop - t;
                let lands = h >= remaining * (1.0 - 1e-12);
                if lands {
                    h = remaining;
                }
                if h <= f64::EPSILON * 16.0 * t.abs().max(1e-300) || !h.is_finite() {
                    return Err(PrsmError::StepUnderflow { t, h });
                }
                let err = self.attempt(sys, t, y, h);
                if err <= 1.0 {
                    self.stats.accepted += 1;
                    y.copy_from_slice(&self.y5);
                    t = if lands { stop } else { t + h };
                    let factor = if err == 0.0 {
                        MAX_GROWTH
                    } else {
                        (SAFETY * err.powf(-0.2)).clamp(MIN_SHRINK, MAX_GROWTH)
                    };
                    // A step shortened to land on a stop says nothing about the natural step
                    // size: keep the earlier proposal unless this step asks to shrink.
                    if !lands || factor < 1.0 || self.h.is_none() {
                        self.h = Some(h * factor);
                    }
                    if y.iter().any(|v| !v.is_finite()) {
                        return Err(PrsmError::NonFinite { t });
                    }
                    on_step(t, y, if lands { Some(si) } else { None });
                    if lands {
                        break;
                    }
                } else {
                    self.stats.rejected += 1;
                    let shrink = if err.is_finite() {
                        (SAFETY * err.powf(-0.25)).max(MIN_SHRINK)
                    } else {
                        MIN_SHRINK
                    };
                    self.h = Some(h * shrink);
                }
            }
        }
        Ok(())
    }

    /// One trial step of size `h`; leaves the fifth-order result in `self.y5` and returns the
    /// scaled error norm (≤ 1 accepts).
    // Index loops: each state i combines entries of several stage vectors.
    #[allow(clippy::needless_range_loop)]
    fn attempt<S: System>(&mut self, sys: &mut S, t: f64, y: &[f64], h: f64) -> f64 {
        let n = y.len();
        for s in 0..6 {
            for i in 0..n {
                let mut acc = y[i];
                for (j, &a) in A[s][..s].iter().enumerate() {
                    acc += h * a * self.k[j][i];
                }
                self.tmp[i] = acc;
            }
            sys.rhs(t + C[s] * h, &self.tmp, &mut self.k[s]);
        }
        self.stats.evaluations += 6;
        let mut err: f64 = 0.0;
        for i in 0..n {
            let mut d5 = 0.0;
            let mut d4 = 0.0;
            for s in 0..6 {
                d5 += B5[s] * self.k[s][i];
                d4 += B4[s] * self.k[s][i];
            }
            let y5 = y[i] + h * d5;
            self.y5[i] = y5;
            let scale = self.cfg.atol[i] + self.cfg.rtol * y[i].abs().max(y5.abs());
            let e = (h * (d5 - d4)).abs() / scale;
            if e.is_nan() {
                return f64::INFINITY;
            }
            err = err.max(e);
        }
        err
    }

    /// A first step from the size of the derivative (Hairer–Wanner's heuristic, simplified).
    #[allow(clippy::needless_range_loop)]
    fn initial_step<S: System>(&mut self, sys: &mut S, t: f64, y: &[f64], span: f64) -> f64 {
        sys.rhs(t, y, &mut self.tmp);
        self.stats.evaluations += 1;
        let mut d0: f64 = 0.0;
        let mut d1: f64 = 0.0;
        for i in 0..y.len() {
            let sc = self.cfg.atol[i] + self.cfg.rtol * y[i].abs();
            d0 = d0.max(y[i].abs() / sc);
            d1 = d1.max(self.tmp[i].abs() / sc);
        }
        let h = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6 * span.max(1e-12)
        } else {
            0.01 * d0 / d1
        };
        h.min(span).max(1e-14 * span.max(1e-12))
    }
}
