//! What the controller is fed and what it says: the per-period record every path writes, the
//! response class, and the two distances between periods it compares.

use super::{SteadyConfig, MAX_PERIOD};
use crate::metric::HarmonicMetrics;
use crate::observe::FirstHarmonic;
use serde::Serialize;

/// What a path measures over one load period: from its first step point to its last, both
/// included (the point between two periods belongs to both).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PeriodRecord {
    /// x_N at the period's first point (the Poincaré sample), m.
    pub x_start: f64,
    /// v_N there, m/s.
    pub v_start: f64,
    /// Trapezoid integral of x_N cos(ωt) over the period, m·s.
    pub cos: f64,
    /// Trapezoid integral of x_N sin(ωt) over the period, m·s.
    pub sin: f64,
    /// Smallest x_N, m.
    pub x_min: f64,
    /// Largest x_N, m.
    pub x_max: f64,
    /// Largest SR penetration, m.
    pub pen_sr: f64,
    /// Largest RN penetration, m.
    pub pen_rn: f64,
    /// The signed running energy residual at the period's last point (docs/model.md §7): the
    /// run's residual is taken where its window ends, so that it does not depend on how far a
    /// path integrated past it.
    pub residual: f64,
}

/// The class of a harmonic response.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Response {
    /// Repeats every k load periods (1 ≤ k ≤ [`MAX_PERIOD`]).
    Period(u32),
    /// Repeats within no [`MAX_PERIOD`] periods.
    NonPeriodic,
}

impl Response {
    /// Name as in CSV: `period-1` … `period-8`, `non-periodic`.
    pub fn name(self) -> String {
        match self {
            Response::Period(k) => format!("period-{k}"),
            Response::NonPeriodic => "non-periodic".into(),
        }
    }

    /// Every name, in the order tables list them.
    pub fn names() -> Vec<String> {
        (1..=MAX_PERIOD)
            .map(Response::Period)
            .chain([Response::NonPeriodic])
            .map(Response::name)
            .collect()
    }
}

/// What the orbit mismatch compares between two periods.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Measure {
    /// The Poincaré sample (x_N, v_N/ω) at the periods' starts, relative to the amplitude A: the
    /// response class.
    State,
    /// What the metrics are made of: the first harmonic (C, S), relative to its magnitude; the
    /// peak-to-peak x_N, relative; the penetrations, relative to the larger of the two or
    /// 1e-3 A. Settling and the window follow these: a state that drifts (the nut wandering
    /// within the backlash) while every metric repeats is steady for the metrics.
    Metrics,
}

impl Measure {
    pub(super) fn distance(self, a: &PeriodRecord, b: &PeriodRecord, amp: f64, omega: f64) -> f64 {
        match self {
            Measure::State => (a.x_start - b.x_start).hypot((a.v_start - b.v_start) / omega) / amp,
            Measure::Metrics => {
                let h = (a.cos - b.cos).hypot(a.sin - b.sin)
                    / a.cos.hypot(a.sin).max(f64::MIN_POSITIVE);
                let p2p = ((a.x_max - a.x_min) - (b.x_max - b.x_min)).abs() / (2.0 * amp);
                let pen = |x: f64, y: f64| (x - y).abs() / x.abs().max(y.abs()).max(1e-3 * amp);
                h.max(p2p)
                    .max(pen(a.pen_sr, b.pen_sr))
                    .max(pen(a.pen_rn, b.pen_rn))
            }
        }
    }
}

/// Sums and extrema over a run of whole periods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Span {
    pub(super) periods: u32,
    cos: f64,
    sin: f64,
    x_min: f64,
    x_max: f64,
    pen_sr: f64,
    pen_rn: f64,
}

impl Span {
    pub(super) const EMPTY: Span = Span {
        periods: 0,
        cos: 0.0,
        sin: 0.0,
        x_min: f64::INFINITY,
        x_max: f64::NEG_INFINITY,
        pen_sr: f64::NEG_INFINITY,
        pen_rn: f64::NEG_INFINITY,
    };

    pub(super) fn add(&mut self, r: &PeriodRecord) {
        self.periods += 1;
        self.cos += r.cos;
        self.sin += r.sin;
        self.x_min = self.x_min.min(r.x_min);
        self.x_max = self.x_max.max(r.x_max);
        self.pen_sr = self.pen_sr.max(r.pen_sr);
        self.pen_rn = self.pen_rn.max(r.pen_rn);
    }

    /// The harmonic metrics of this span as a window (docs/model.md §9).
    pub(super) fn metrics(&self, cfg: &SteadyConfig) -> HarmonicMetrics {
        let h1 = FirstHarmonic {
            cos_integral: self.cos,
            sin_integral: self.sin,
            window: self.periods as f64 * cfg.period,
            load_amplitude: cfg.load_amplitude,
        };
        let x_amp = 0.5 * (self.x_max - self.x_min);
        HarmonicMetrics {
            x_amp,
            dyn_stiffness: cfg.load_amplitude.abs() / x_amp,
            delta_max_sr: self.pen_sr,
            delta_max_rn: self.pen_rn,
            delta_max: self.pen_sr.max(self.pen_rn),
            x_amp_h1: h1.amplitude(),
            dyn_stiffness_h1: h1.stiffness(),
            phase_h1: h1.phase_degrees(),
        }
    }
}
