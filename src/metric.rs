//! The metric registry: one declaration per metric (docs/model.md §9).
//!
//! Each metric is declared once, in the `metrics!` invocations below, with its name, its unit
//! (SI, as docs/model.md and the CSV files hold it), the unit a person reads it in, and the line
//! that describes it. From that one list come:
//! - the [`HarmonicMetrics`] and [`SpeedMetrics`] structs (one `f64` field per metric),
//!   their [`values`](HarmonicMetrics::values) in CSV order and their all-NaN outcome
//!   ([`HarmonicMetrics::NAN`], what a failed instance reports);
//! - the metric columns of `instances.csv` ([`names`]);
//! - the units `format` prints and `plot` draws and labels ([`find`]);
//! - the metric tables of docs/model.md §9, which `tests/metric_registry.rs` checks row by row.
//!
//! A new metric is its registry line here, its observation on each path (the CPU `Observer`
//! and the WGSL `observe_point`, where it needs a tracker they do not have yet) and its value in
//! `Observer::finish`.

use crate::scenario::ScenarioKind;
use serde::Serialize;

/// How a metric is shown to a person: its SI value times `factor`, followed by `unit` (empty for
/// a dimensionless number).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisplayUnit {
    /// Unit as printed (`µm`, `N/µm`, `°`, or empty).
    pub unit: &'static str,
    /// What the SI value is multiplied by.
    pub factor: f64,
}

/// How two values of a metric are compared by the error check, the convergence study and the
/// validation (`crate::accuracy::compare`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compare {
    /// |a − b| / |b|: a quantity measured on its own scale.
    Relative,
    /// |a − b| / |1 + b|: a deviation ratio − 1, compared through the ratio it comes from (a
    /// settled run has it near 1e-13, where a relative difference would measure rounding).
    Deviation,
    /// |a − b| / 180°: an angle in degrees, against a half turn (a phase near zero cannot be
    /// held to a relative accuracy).
    Angle,
}

/// How a harmonic metric depends on its measuring window, which says how its window error is
/// measured (`crate::observe::steady`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Window {
    /// A mean over the window: its error is the standard error of the block means.
    Mean,
    /// An extremum over the window: its error is the spread of the block extrema.
    Extremum,
    /// Not a window quantity (speed runs, and the metrics every run reports).
    None,
}

/// One metric's declaration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metric {
    /// Name, as in CSV headers, `--metric` and `[requirements]`.
    pub name: &'static str,
    /// The scenario that reports it; `None` for the metrics every run reports.
    pub scenario: Option<ScenarioKind>,
    /// SI unit as docs/model.md §9 and the CSV files hold it (`-` for a ratio).
    pub unit: &'static str,
    /// The unit a person reads it in (terminal, tables, plots, reports).
    pub display: DisplayUnit,
    /// How two values of it are compared.
    pub compare: Compare,
    /// How it depends on the measuring window of a harmonic run.
    pub window: Window,
    /// What it is, as docs/model.md §9's table describes it (Markdown).
    pub doc: &'static str,
}

/// A display unit from the one unit table (`crate::unit`): its factor is the table's.
const fn shown(unit: &'static str) -> DisplayUnit {
    DisplayUnit {
        unit,
        factor: crate::unit::display_factor(unit),
    }
}

/// Declares one scenario's metrics struct and its registry slice from one list.
macro_rules! metrics {
    (
        $(#[doc = $sdoc:literal])*
        struct $S:ident, $DECL:ident, $NAMES:ident, $scenario:expr;
        $( $(#[doc = $fdoc:literal])* $f:ident: $unit:literal, $shown:expr, $cmp:ident, $win:ident, $doc:literal; )*
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, Copy, PartialEq, Serialize)]
        pub struct $S {
            $( $(#[doc = $fdoc])* pub $f: f64, )*
        }

        impl $S {
            /// Every metric NaN: the outcome of an instance that could not be run.
            pub const NAN: $S = $S { $( $f: f64::NAN, )* };

            /// (name, value) of every metric, in registry (CSV) order.
            pub fn values(&self) -> Vec<(&'static str, f64)> {
                vec![ $( (stringify!($f), self.$f), )* ]
            }
        }

        /// The declarations of this scenario's metrics, in CSV order.
        pub const $DECL: &[Metric] = &[
            $( Metric {
                name: stringify!($f),
                scenario: $scenario,
                unit: $unit,
                display: $shown,
                compare: Compare::$cmp,
                window: Window::$win,
                doc: $doc,
            }, )*
        ];

        /// The names of this scenario's metrics, in CSV order.
        pub const $NAMES: &[&str] = &[ $( stringify!($f), )* ];
    };
}

metrics! {
    /// Harmonic metrics, over the measuring window.
    struct HarmonicMetrics, HARMONIC, HARMONIC_NAMES, Some(ScenarioKind::Harmonic);
    /// Nut displacement amplitude (max − min)/2 over the window, m.
    x_amp: "m", shown("µm"), Relative, Extremum,
        "x_amp = (max − min)/2 of x_N, tracked at every step point (peak-based, the seed's)";
    /// F_0 / x_amp, N/m.
    dyn_stiffness: "N/m", shown("N/µm"), Relative, Extremum,
        "dynamic stiffness K_d = \\|F_0\\| / x_amp (peak-based, the seed's)";
    /// Largest SR flank penetration in the window, m.
    delta_max_sr: "m", shown("µm"), Relative, Extremum,
        "δ_max,SR, largest screw–roller flank penetration max_i (\\|z_SR,i\\| − min_j c_ij) (§4)";
    /// Largest RN flank penetration in the window, m.
    delta_max_rn: "m", shown("µm"), Relative, Extremum,
        "δ_max,RN, largest roller–nut flank penetration";
    /// The larger of the two, m.
    delta_max: "m", shown("µm"), Relative, Extremum,
        "δ_max = the larger of the two";
    /// First-harmonic amplitude |X1| of x_N over the window ([`crate::observe::FirstHarmonic`]), m.
    x_amp_h1: "m", shown("µm"), Relative, Mean,
        "\\|X1\\|, the first harmonic of x_N: X1 = (2/T_w) ∫ x_N(t) e^{−iωt} dt over the window (T_w its duration, whole periods, ω = 2πf)";
    /// First-harmonic dynamic stiffness |F_0| / |X1|, N/m.
    dyn_stiffness_h1: "N/m", shown("N/µm"), Relative, Mean,
        "first-harmonic dynamic stiffness \\|K\\| = \\|F_0\\| / \\|X1\\|";
    /// Lag of the displacement behind the load, arg K of the complex dynamic stiffness, in
    /// (−180, 180], degrees.
    phase_h1: "deg", shown("°"), Angle, Mean,
        "arg K in (−180, 180]: the lag of the displacement behind the load";
}

metrics! {
    /// Speed metrics, over the last 20 % of the run (the metric window).
    struct SpeedMetrics, SPEED, SPEED_NAMES, Some(ScenarioKind::Speed);
    /// Mean nut velocity over the last 20 % of the run, m/s.
    nut_velocity_ss: "m/s", shown("mm/s"), Relative, None,
        "v_ss, mean nut velocity (∫v_N dt / window length)";
    /// v_ss / v_kin − 1.
    velocity_error: "-", shown(""), Deviation, None,
        "v_ss / v_kin − 1, with v_kin = a ω_0";
    /// Mean friction Σ F_L over the window, N.
    friction_ss: "N", shown("N"), Relative, None,
        "F_ss, mean friction F_L = Σ_i F_L,i";
    /// Mean input torque over the window, N·m.
    torque_ss: "N·m", shown("N·m"), Relative, None,
        "mean input torque T_S";
    /// Earliest time after which the friction stays within ±5 % of F_ss, s.
    response_time: "s", shown("s"), Relative, None,
        "t_r, the earliest time after which F_L stays within ±5 % of F_ss (from the probe series)";
    /// max F_L / F_ss − 1.
    friction_overshoot: "-", shown(""), Deviation, None,
        "max F_L / F_ss − 1 (maximum over the whole run)";
}

/// The metrics every run reports, whatever its scenario (in `instances.csv` they are status
/// columns, before the scenario's metrics).
pub const ALWAYS: &[Metric] = &[
    Metric {
        name: "energy_residual",
        scenario: None,
        unit: "-",
        display: shown(""),
        compare: Compare::Relative,
        window: Window::None,
        doc: "\\|E(T) − E(0) − W(T)\\| / max(A(T), 1e-12), the energy balance's closure (§7)",
    },
    Metric {
        name: "steps",
        scenario: None,
        unit: "-",
        display: shown(""),
        compare: Compare::Relative,
        window: Window::None,
        doc: "steps taken (accepted steps on the reference path)",
    },
    Metric {
        name: "dt",
        scenario: None,
        unit: "s",
        display: shown("µs"),
        compare: Compare::Relative,
        window: Window::None,
        doc: "the grid step",
    },
];

/// The declarations of `scenario`'s own metrics, in CSV order.
pub fn of(scenario: ScenarioKind) -> &'static [Metric] {
    match scenario {
        ScenarioKind::Harmonic => HARMONIC,
        ScenarioKind::Speed => SPEED,
    }
}

/// The names of `scenario`'s own metrics: the metric columns of `instances.csv`, in order.
pub fn names(scenario: ScenarioKind) -> &'static [&'static str] {
    match scenario {
        ScenarioKind::Harmonic => HARMONIC_NAMES,
        ScenarioKind::Speed => SPEED_NAMES,
    }
}

/// Every declared metric: [`ALWAYS`], then the harmonic, then the speed ones.
pub fn all() -> impl Iterator<Item = &'static Metric> {
    ALWAYS.iter().chain(HARMONIC).chain(SPEED)
}

/// The declaration of the metric `name`, if there is one.
pub fn find(name: &str) -> Option<&'static Metric> {
    all().find(|m| m.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_follow_the_declarations() {
        let mut seen = std::collections::HashSet::new();
        for m in all() {
            assert!(seen.insert(m.name), "{} declared twice", m.name);
        }
        for s in [ScenarioKind::Harmonic, ScenarioKind::Speed] {
            let from_decl: Vec<_> = of(s).iter().map(|m| m.name).collect();
            assert_eq!(from_decl, names(s));
            assert!(of(s).iter().all(|m| m.scenario == Some(s)));
        }
    }

    #[test]
    fn values_follow_the_registry_order() {
        let h = HarmonicMetrics::NAN;
        let names: Vec<_> = h.values().into_iter().map(|(n, _)| n).collect();
        assert_eq!(names, HARMONIC_NAMES);
        assert!(h.values().iter().all(|(_, v)| v.is_nan()));
        let s = SpeedMetrics::NAN;
        let names: Vec<_> = s.values().into_iter().map(|(n, _)| n).collect();
        assert_eq!(names, SPEED_NAMES);
    }
}
