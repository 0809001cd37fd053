//! The first harmonic of x_N over the measuring window (docs/model.md §9): its arithmetic, shared
//! by every path, and the CPU paths' trapezoid sums of C and S (the GPU's are in
//! shaders/rk4.wgsl `observe_point`).

use super::Trackers;
use crate::scenario::{Grid, Scenario};

/// The first harmonic of x_N over the measuring window (docs/model.md §9), from the two
/// integrals every path accumulates: X1 = (2/T_w) ∫ x_N e^{−iωt} dt = (2/T_w)(C − iS).
///
/// The load F_a = F_0 sin ωt pushes the nut towards −x (§8), so the displacement in the load's
/// direction is u = −x_N. With F1 = −i F_0 and U1 = −X1 the first harmonics of load and
/// displacement, the complex dynamic stiffness is K = F1/U1 = i F_0 / X1 ∝ F_0 (−S + iC), whose
/// argument is the displacement's lag behind the load (0 for a quasi-static spring, 90° at a
/// damped resonance): for m ü + c u̇ + k u = F_a, K = k − mω² + icω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstHarmonic {
    /// C = ∫ x_N cos(ωt) dt over the window, m·s.
    pub cos_integral: f64,
    /// S = ∫ x_N sin(ωt) dt over the window, m·s.
    pub sin_integral: f64,
    /// Window duration T_w (whole periods), s.
    pub window: f64,
    /// Load amplitude F_0 (signed), N.
    pub load_amplitude: f64,
}

impl FirstHarmonic {
    /// |X1| = (2/T_w) √(C² + S²), m.
    pub fn amplitude(&self) -> f64 {
        2.0 / self.window * self.cos_integral.hypot(self.sin_integral)
    }

    /// |K| = |F_0| / |X1|, N/m.
    pub fn stiffness(&self) -> f64 {
        self.load_amplitude.abs() / self.amplitude()
    }

    /// arg K = atan2(F_0 C, −F_0 S), degrees in (−180, 180].
    pub fn phase_degrees(&self) -> f64 {
        let f = self.load_amplitude;
        let deg = (f * self.cos_integral)
            .atan2(-f * self.sin_integral)
            .to_degrees();
        if deg <= -180.0 {
            deg + 360.0
        } else {
            deg
        }
    }
}

/// The CPU's first-harmonic integrand at the previous in-window point, for the panel-by-panel
/// trapezoid rule: it works alike on the uniform RK4 points and the reference's non-uniform
/// ones (a point observed twice at the same t adds a panel of zero width).
#[derive(Debug, Clone, Copy)]
struct HarmonicPoint {
    /// t, s.
    t: f64,
    /// x_N cos(ωt), m.
    cos: f64,
    /// x_N sin(ωt), m.
    sin: f64,
}

/// The CPU paths' accumulation of C and S ([`FirstHarmonic`]) into [`Trackers`].
#[derive(Debug, Clone, Copy)]
pub(super) struct HarmonicIntegral {
    /// ω = 2π f, rad/s.
    omega: f64,
    /// The last in-window point, if any.
    prev: Option<HarmonicPoint>,
}

impl HarmonicIntegral {
    /// True before the first point.
    pub(super) fn is_first(&self) -> bool {
        self.prev.is_none()
    }

    /// Adds the panel from the previous point to the point (t, x_N); `phase` is (sin ωt,
    /// cos ωt) where the caller has it.
    pub(super) fn add(
        &mut self,
        tr: &mut Trackers<f64>,
        t: f64,
        x_n: f64,
        phase: Option<(f64, f64)>,
    ) {
        // The phase from t in f64: within ~1e-9 rad even 10^6 periods into a run.
        let (sin, cos) = phase.unwrap_or_else(|| (self.omega * t).sin_cos());
        let p = HarmonicPoint {
            t,
            cos: x_n * cos,
            sin: x_n * sin,
        };
        if let Some(q) = self.prev {
            let w = 0.5 * (p.t - q.t);
            tr.h1_cos += w * (q.cos + p.cos);
            tr.h1_sin += w * (q.sin + p.sin);
        }
        self.prev = Some(p);
    }

    /// The accumulator of a harmonic run (none for speed runs).
    pub(super) fn of(scenario: &Scenario) -> Option<Self> {
        match scenario {
            Scenario::Harmonic(h) => Some(HarmonicIntegral {
                omega: 2.0 * std::f64::consts::PI * h.frequency,
                prev: None,
            }),
            Scenario::Speed(_) => None,
        }
    }
}

/// (sin ωt, cos ωt) at the successive step points of a harmonic grid, by rotation instead of a
/// sine and a cosine per point: a step advances the phase by 2π/m (the grid has m = `period_steps`
/// steps per load period), and each period starts again at exactly (0, 1), so the rounding of
/// at most m − 1 rotations (~m · 1e-16) is all the error. The lane engines use it; the scalar
/// paths keep `sin_cos` of ωt, so their bits do not change.
#[derive(Debug, Clone, Copy)]
pub struct LoadPhase {
    period_steps: u64,
    /// (sin, cos) of one step's phase advance.
    step: (f64, f64),
    /// (sin, cos) at the next step point.
    next: (f64, f64),
    /// Index of the next step point.
    k: u64,
}

impl LoadPhase {
    /// The phase at step 0 of `grid` for a harmonic scenario (none for speed runs).
    pub fn of(scenario: &Scenario, grid: &Grid) -> Option<Self> {
        match scenario {
            Scenario::Harmonic(_) if grid.period_steps > 0 => Some(LoadPhase {
                period_steps: grid.period_steps,
                step: (std::f64::consts::TAU / grid.period_steps as f64).sin_cos(),
                next: (0.0, 1.0),
                k: 0,
            }),
            _ => None,
        }
    }

    /// (sin ωt, cos ωt) at step point `k`, the one after the last asked for (0 first).
    pub fn at(&mut self, k: u64) -> (f64, f64) {
        debug_assert_eq!(
            k, self.k,
            "the load phase advances one step point at a time"
        );
        let now = if k.is_multiple_of(self.period_steps) {
            (0.0, 1.0)
        } else {
            self.next
        };
        let (s, c) = now;
        let (sd, cd) = self.step;
        self.next = (s * cd + c * sd, c * cd - s * sd);
        self.k = k + 1;
        now
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::HarmonicCase;

    /// The rotation against `sin_cos` of ωt over three periods of an awkward step count: the
    /// rounding of m rotations, ~m · 1e-16, not more; each period starts at exactly (0, 1).
    #[test]
    fn the_rotated_load_phase_is_the_sine_and_cosine_of_omega_t() {
        let case = HarmonicCase::default();
        let m = 977;
        let grid = Grid::of_periods(case.frequency, m, 3);
        let scenario = Scenario::Harmonic(case.clone());
        let mut phase = LoadPhase::of(&scenario, &grid).expect("a harmonic scenario");
        let omega = std::f64::consts::TAU * case.frequency;
        let mut worst: f64 = 0.0;
        for k in 0..grid.steps {
            let (s, c) = phase.at(k);
            if k % m == 0 {
                assert_eq!((s, c), (0.0, 1.0), "step {k} starts a period");
            }
            let (s0, c0) = (omega * grid.time(k)).sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        // ωt itself is rounded to ~1e-16 · 6π in f64; m rotations add ~m · 1e-16.
        assert!(worst < 1e-12, "largest difference {worst:e}");
        assert!(worst > 0.0, "the rotation cannot equal sin_cos everywhere");
        let speed = Scenario::Speed(Default::default());
        assert!(LoadPhase::of(&speed, &grid).is_none());
    }
}
