//! The `[speed]` and `[harmonic]` keys: one declaration each, which drives the spec parser
//! (`crate::spec`), the sweep axes (`crate::sweep::axes`) and [`Scenario::validate`].
//!
//! A new scenario key is its field in [`SpeedCase`] or [`HarmonicCase`] and its line here.

use super::{HarmonicCase, Initial, Profile, Scenario, ScenarioKind, SpeedCase};
use crate::error::{PrsmError, Result};

/// Largest value of a count of load periods (`settle_cycles`, `measure_cycles`): far beyond any
/// run that finishes (10^6 periods of the fastest mode are ~10^9 steps).
pub const MAX_CYCLES: u32 = 1_000_000;

/// What a key holds, and where in its case it is written.
#[derive(Debug)]
pub enum Field<C: 'static> {
    /// A real number (SI units): sweepable.
    Number(fn(&mut C) -> &mut f64),
    /// A whole count in 0..=[`MAX_CYCLES`]: sweepable with integral values.
    Count(fn(&mut C) -> &mut u32),
    /// A count that may be left out (`None`: chosen by the engine); otherwise as `Count`.
    OptionalCount(fn(&mut C) -> &mut Option<u32>),
    /// One of `options`, given as a string; `set` receives the option's index. Not sweepable.
    Choice {
        /// The allowed strings, in the order messages list them.
        options: &'static [&'static str],
        /// Writes option `index`.
        set: fn(&mut C, usize),
    },
}

// By hand: a derive would ask `C: Copy`, but only fn pointers are copied.
impl<C> Clone for Field<C> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<C> Copy for Field<C> {}

/// What a valid value of a key is (checked by [`Scenario::validate`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Any value the field can hold.
    Any,
    /// A finite number.
    Finite,
    /// A finite number > 0.
    Positive,
    /// A count of at least 1.
    AtLeastOne,
}

/// One key of a scenario section.
#[derive(Debug)]
pub struct CaseKey<C: 'static> {
    /// Bare key, as in the spec section and in CSV headers.
    pub name: &'static str,
    /// Unit of a number (SI), empty otherwise.
    pub unit: &'static str,
    /// Its type and where it goes.
    pub field: Field<C>,
    /// Its valid values.
    pub rule: Rule,
    /// The rule applies only when this holds for the case (`None`: always).
    pub when: Option<fn(&C) -> bool>,
}

impl<C> CaseKey<C> {
    /// True for keys an axis may set (numbers and counts).
    pub fn sweepable(&self) -> bool {
        !matches!(self.field, Field::Choice { .. })
    }

    /// True for counts (integral values only).
    pub fn integer(&self) -> bool {
        matches!(self.field, Field::Count(_) | Field::OptionalCount(_))
    }

    /// Writes the number `value` into `case`; a count takes it as an integer (the caller has
    /// checked it is one). `None` for a choice, which takes no number.
    pub fn set_number(&self, case: &mut C, value: f64) -> Option<()> {
        match self.field {
            Field::Number(f) => *f(case) = value,
            Field::Count(f) => *f(case) = value as u32,
            Field::OptionalCount(f) => *f(case) = Some(value as u32),
            Field::Choice { .. } => return None,
        }
        Some(())
    }

    /// Checks the key's value in `case` against its rule; `section` qualifies the message.
    pub fn check(&self, section: &str, case: &mut C) -> Result<()> {
        if self.when.is_some_and(|w| !w(case)) {
            return Ok(());
        }
        let key = || format!("{section}.{}", self.name);
        match (self.field, self.rule) {
            (_, Rule::Any) => Ok(()),
            (Field::Number(f), Rule::Finite) if !f(case).is_finite() => {
                Err(PrsmError::invalid(key(), "must be finite", *f(case)))
            }
            (Field::Number(f), Rule::Positive) if !(f(case).is_finite() && *f(case) > 0.0) => Err(
                PrsmError::invalid(key(), "must be finite and > 0", *f(case)),
            ),
            (Field::Count(f), Rule::AtLeastOne) if *f(case) < 1 => {
                Err(PrsmError::invalid(key(), "must be >= 1", *f(case)))
            }
            _ => Ok(()),
        }
    }
}

/// The rule of a choice, as messages state it: `must be "step" or "ramp"`.
pub fn choice_rule(options: &[&str]) -> String {
    let quoted: Vec<String> = options.iter().map(|o| format!("\"{o}\"")).collect();
    match quoted.split_last() {
        Some((last, rest)) if !rest.is_empty() => {
            format!("must be {} or {last}", rest.join(", "))
        }
        _ => format!("must be {}", quoted.join("")),
    }
}

/// The `[speed]` keys, in the order messages list them.
pub const SPEED_KEYS: &[CaseKey<SpeedCase>] = &[
    CaseKey {
        name: "omega",
        unit: "rad/s",
        field: Field::Number(|c| &mut c.omega),
        rule: Rule::Finite,
        when: None,
    },
    CaseKey {
        name: "profile",
        unit: "",
        field: Field::Choice {
            options: &["step", "ramp"],
            set: |c, i| c.profile = [Profile::Step, Profile::Ramp][i],
        },
        rule: Rule::Any,
        when: None,
    },
    CaseKey {
        name: "ramp_time",
        unit: "s",
        field: Field::Number(|c| &mut c.ramp_time),
        rule: Rule::Positive,
        when: Some(|c| c.profile == Profile::Ramp),
    },
    CaseKey {
        name: "load",
        unit: "N",
        field: Field::Number(|c| &mut c.load),
        rule: Rule::Finite,
        when: None,
    },
    CaseKey {
        name: "duration",
        unit: "s",
        field: Field::Number(|c| &mut c.duration),
        rule: Rule::Positive,
        when: None,
    },
    CaseKey {
        name: "initial",
        unit: "",
        field: Field::Choice {
            options: &["rest", "equilibrium"],
            set: |c, i| c.initial = [Initial::Rest, Initial::Equilibrium][i],
        },
        rule: Rule::Any,
        when: None,
    },
];

/// The `[harmonic]` keys, in the order messages list them.
pub const HARMONIC_KEYS: &[CaseKey<HarmonicCase>] = &[
    CaseKey {
        name: "load_amplitude",
        unit: "N",
        field: Field::Number(|c| &mut c.load_amplitude),
        rule: Rule::Finite,
        when: None,
    },
    CaseKey {
        name: "frequency",
        unit: "Hz",
        field: Field::Number(|c| &mut c.frequency),
        rule: Rule::Positive,
        when: None,
    },
    CaseKey {
        name: "settle_cycles",
        unit: "",
        field: Field::OptionalCount(|c| &mut c.settle_cycles),
        rule: Rule::Any,
        when: None,
    },
    CaseKey {
        name: "measure_cycles",
        unit: "",
        field: Field::Count(|c| &mut c.measure_cycles),
        rule: Rule::AtLeastOne,
        when: None,
    },
    CaseKey {
        name: "settle_min",
        unit: "",
        field: Field::Count(|c| &mut c.settle_min),
        rule: Rule::Any,
        when: None,
    },
    CaseKey {
        name: "settle_max",
        unit: "",
        field: Field::Count(|c| &mut c.settle_max),
        rule: Rule::AtLeastOne,
        when: None,
    },
    CaseKey {
        name: "measure_max",
        unit: "",
        field: Field::Count(|c| &mut c.measure_max),
        rule: Rule::AtLeastOne,
        when: None,
    },
    CaseKey {
        name: "steady_tol",
        unit: "",
        field: Field::Number(|c| &mut c.steady_tol),
        rule: Rule::Positive,
        when: None,
    },
];

/// The bare names of `scenario`'s keys, in declaration order; `sweepable` keeps only the keys
/// an axis may set.
pub fn names(scenario: ScenarioKind, sweepable: bool) -> Vec<&'static str> {
    fn pick<C>(keys: &[CaseKey<C>], sweepable: bool) -> Vec<&'static str> {
        keys.iter()
            .filter(|k| !sweepable || k.sweepable())
            .map(|k| k.name)
            .collect()
    }
    match scenario {
        ScenarioKind::Speed => pick(SPEED_KEYS, sweepable),
        ScenarioKind::Harmonic => pick(HARMONIC_KEYS, sweepable),
    }
}

/// The SI unit of the number or count `name` of either section (`None` for a choice or an
/// unknown name; empty for a count).
pub fn unit(name: &str) -> Option<&'static str> {
    let speed = SPEED_KEYS
        .iter()
        .filter(|k| k.sweepable())
        .map(|k| (k.name, k.unit));
    let harmonic = HARMONIC_KEYS
        .iter()
        .filter(|k| k.sweepable())
        .map(|k| (k.name, k.unit));
    speed.chain(harmonic).find(|k| k.0 == name).map(|k| k.1)
}

impl Scenario {
    /// Checks every key against its rule (the same message whether the value came from the
    /// spec or from a sweep axis).
    pub fn validate(&self) -> Result<()> {
        // Rules read through the setters' `&mut` accessors; a copy keeps `self` shared.
        match self.clone() {
            Scenario::Speed(mut s) => SPEED_KEYS.iter().try_for_each(|k| k.check("speed", &mut s)),
            Scenario::Harmonic(mut h) => HARMONIC_KEYS
                .iter()
                .try_for_each(|k| k.check("harmonic", &mut h)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_is_declared_once() {
        // The Serialize form of each case names its fields: each must be a declared key.
        let speed = serde_json::to_value(SpeedCase::default()).unwrap();
        let fields: Vec<&str> = speed
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let mut declared = names(ScenarioKind::Speed, false);
        declared.sort_unstable();
        let mut fields = fields;
        fields.sort_unstable();
        assert_eq!(fields, declared);
        let harmonic = serde_json::to_value(HarmonicCase::default()).unwrap();
        let mut fields: Vec<&str> = harmonic
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        fields.sort_unstable();
        let mut declared = names(ScenarioKind::Harmonic, false);
        declared.sort_unstable();
        assert_eq!(fields, declared);
    }

    #[test]
    fn setters_write_their_own_field() {
        let mut h = HarmonicCase::default();
        for k in HARMONIC_KEYS {
            k.set_number(&mut h, 7.0).unwrap();
        }
        assert_eq!(
            h,
            HarmonicCase {
                load_amplitude: 7.0,
                frequency: 7.0,
                settle_cycles: Some(7),
                measure_cycles: 7,
                settle_min: 7,
                settle_max: 7,
                measure_max: 7,
                steady_tol: 7.0,
            }
        );
        let mut s = SpeedCase::default();
        for k in SPEED_KEYS.iter().filter(|k| k.sweepable()) {
            k.set_number(&mut s, 3.0).unwrap();
        }
        assert_eq!(
            (s.omega, s.ramp_time, s.load, s.duration),
            (3.0, 3.0, 3.0, 3.0)
        );
    }

    #[test]
    fn choice_rules_read_as_before() {
        assert_eq!(
            choice_rule(&["step", "ramp"]),
            "must be \"step\" or \"ramp\""
        );
        assert_eq!(
            choice_rule(&["cell", "all", "off"]),
            "must be \"cell\", \"all\" or \"off\""
        );
    }
}
