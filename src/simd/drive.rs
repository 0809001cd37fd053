//! The harmonic drive of every lane at once, on the vectors: each lane's index in its load
//! period is a float lane that a step advances and a period's end wraps, so a stage's drive is a
//! handful of vector operations instead of one scalar drive per lane. The arithmetic is
//! [`load_phase`]'s, lane by lane, so the drive has the bits of `Scenario::drive_parts_at`.

use super::lanes::Lanes;
use crate::model::{Drive, Value};
use crate::scenario::{load_phase, Grid, Scenario};

/// Steps per period up to which an f32 lane holds every index exactly (2^24): beyond, the lane
/// takes the scalar drive, which converts the exact integer.
const EXACT_INDEX: u64 = 1 << 24;

/// The vectors' drive of a lane vector's harmonic instances.
pub(super) struct LaneDrive<V> {
    /// F_0 of each lane, N.
    amplitude: V,
    /// Steps per load period m of each lane (1 in a lane that never held an instance).
    period_steps: V,
    /// k mod m of each lane's current step.
    index: V,
    /// Bit l set while lane l holds an instance whose drive the vectors do not hold (a speed
    /// run, a window that does not start at step 0, or m beyond [`EXACT_INDEX`]): the vector
    /// then takes the scalar drive.
    scalar: u64,
}

impl<V: Lanes> LaneDrive<V> {
    pub(super) fn new() -> Self {
        LaneDrive {
            amplitude: V::zero(),
            period_steps: V::c(1.0),
            index: V::zero(),
            scalar: 0,
        }
    }

    /// Lane `l` takes an instance of `scenario` on `grid` at step 0.
    pub(super) fn start(&mut self, l: usize, scenario: &Scenario, grid: &Grid) {
        let m = grid.period_steps;
        match scenario {
            Scenario::Harmonic(h) if m > 0 && m < EXACT_INDEX && grid.window_start == 0 => {
                self.amplitude.set_lane(l, V::Scalar::c(h.load_amplitude));
                self.period_steps.set_lane(l, V::Scalar::c(m as f64));
                self.index.set_lane(l, V::Scalar::zero());
                self.scalar &= !(1 << l);
            }
            _ => self.scalar |= 1 << l,
        }
    }

    /// Lane `l`'s instance has ended.
    pub(super) fn retire(&mut self, l: usize) {
        self.scalar &= !(1 << l);
    }

    /// Whether every instance's drive is on the vectors.
    pub(super) fn on_vectors(&self) -> bool {
        self.scalar == 0
    }

    /// The load's phase at stage fraction `c` of every lane's current step.
    #[inline(always)]
    fn phase(&self, c: f64) -> V {
        load_phase(self.index, V::c(c), self.period_steps)
    }

    /// The drive at stage fraction `c` of every lane's current step.
    #[inline(always)]
    pub(super) fn at(&self, c: f64) -> Drive<V> {
        let zero = V::zero();
        Drive {
            omega_in: zero,
            load: self.amplitude.mul_add(self.phase(c).sin(), zero),
            window: V::c(1.0),
        }
    }

    /// Every lane one step on.
    #[inline(always)]
    pub(super) fn advance(&mut self) {
        let next = self.index + V::c(1.0);
        self.index = V::select(next.ge(self.period_steps), V::zero(), next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::HarmonicCase;
    use crate::simd::F32s;

    /// Lanes started at different steps, over more than two periods of an odd step count, at
    /// each stage: the vectors' phase has the bits of the scalar drive's, including the wrap at
    /// each period's end, and a speed run sends the vector to the scalar drive.
    #[test]
    fn the_lane_phase_has_the_bits_of_the_scalar_drive() {
        let m = 37;
        let case = HarmonicCase::default();
        let grid = Grid::of_periods(case.frequency, m, 3);
        let harmonic = Scenario::Harmonic(case);
        let mut d = LaneDrive::<F32s>::new();
        let lanes = F32s::LANES;
        // Lane l starts at step 5 l; `start` is the step each lane's instance began.
        let start: Vec<u64> = (0..lanes as u64).map(|l| 5 * l).collect();
        for k in 0..2 * m + 11 {
            for (l, &s) in start.iter().enumerate() {
                if k == s {
                    d.start(l, &harmonic, &grid);
                }
            }
            assert!(d.on_vectors());
            for c in [0.0, 0.5, 1.0] {
                let phase = d.phase(c);
                for (l, &s) in start.iter().enumerate().filter(|(_, &s)| s <= k) {
                    let want = harmonic.drive_parts_at::<f32>(&grid, k - s, c).phase;
                    assert_eq!(
                        phase.lane(l).to_bits(),
                        want.to_bits(),
                        "lane {l}, step {} of its run, stage {c}",
                        k - s
                    );
                }
            }
            d.advance();
        }
        d.start(2, &Scenario::Speed(Default::default()), &grid);
        assert!(!d.on_vectors());
        d.retire(2);
        assert!(d.on_vectors());
    }
}
