//! Physical plausibility of an instance's dimensional inputs, from its own geometry: a value in
//! the wrong unit (`clearance = 20`, meant as µm) is refused before it runs, with the likely
//! mistake named, instead of running as `ok` with a nut that travels 0.3 m.
//!
//! Each bound is far outside any real mechanism of the given geometry, so a deliberate extreme
//! is the only thing it stops; `allow_implausible = true` at the top of a spec lets that through.

use super::{auto_step, Scenario};
use crate::error::{PrsmError, Result};
use crate::model::{Derived, Params};

/// A thread's flanks stay engaged over at most this fraction of the pitch: a clearance, a
/// machining error or a flank deflection beyond it would take the thread out of its groove (for
/// the 90° thread of the defaults the flank depth is about p/2, and half of it is a generous
/// bound for where the contact law still describes a thread).
pub const ENGAGED_FRACTION_OF_PITCH: f64 = 0.25;

/// The machining-error spread S_d may reach at most this fraction of the engaged depth: a spread
/// of a fifth of it already draws errors beyond the depth (≈5 S_d for the extremes of a few
/// thousand flanks).
pub const ERROR_SD_FRACTION: f64 = 0.2;

/// The hint a refusal ends with.
const OVERRIDE: &str =
    "(for a deliberate extreme, set allow_implausible = true at the top of the spec)";

/// Checks the instance's clearance, machining-error spread, load and frequency against bounds
/// derived from its geometry and its modes (module docs).
pub fn check(params: &Params, derived: &Derived, scenario: &Scenario) -> Result<()> {
    let depth = ENGAGED_FRACTION_OF_PITCH * params.pitch;
    let lengths = [
        (
            "model.clearance",
            params.clearance,
            depth,
            "a quarter of the pitch",
        ),
        (
            "model.error_sd",
            params.error_sd,
            ERROR_SD_FRACTION * depth,
            "a twentieth of the pitch",
        ),
    ];
    for (key, v, bound, what) in lengths {
        if v > bound {
            return Err(PrsmError::invalid(
                key,
                format!(
                    "exceeds {what} ({bound:e} m): the threads would not stay engaged{}; {OVERRIDE}",
                    length_hint(v, bound)
                ),
                v,
            ));
        }
    }
    let (load_key, load) = match scenario {
        Scenario::Speed(s) => ("speed.load", s.load),
        Scenario::Harmonic(h) => ("harmonic.load_amplitude", h.load_amplitude),
    };
    let auto = auto_step(derived, load);
    let deflection = auto.delta_star_sr.max(auto.delta_star_rn);
    if deflection > depth {
        return Err(PrsmError::invalid(
            load_key,
            format!(
                "would deflect the most loaded flank by {deflection:e} m, more than a quarter of \
                 the pitch ({depth:e} m): beyond the contact capacity of this geometry; {OVERRIDE}"
            ),
            load,
        ));
    }
    if let Scenario::Harmonic(h) = scenario {
        let f_max = 1.0 / (2.0 * std::f64::consts::PI * auto.dt);
        if h.frequency > f_max {
            return Err(PrsmError::invalid(
                "harmonic.frequency",
                format!(
                    "is above the fastest mode of the model ({f_max:e} Hz at this load): a load \
                     that fast excites nothing the model resolves{}; {OVERRIDE}",
                    frequency_hint(h.frequency, f_max)
                ),
                h.frequency,
            ));
        }
    }
    Ok(())
}

/// "; did you mean 20e-6 (20 µm)?" for a length that is plausible read as mm, or else as µm
/// (the larger unit first: 0.02 is 0.02 mm, 20 is 20 µm), else nothing.
fn length_hint(v: f64, bound: f64) -> String {
    [(-3, "mm"), (-6, "µm")]
        .into_iter()
        .find(|&(e, _)| v * crate::unit::pow10(e) <= bound)
        .map(|(e, unit)| format!("; did you mean {v}e{e} ({v} {unit})?"))
        .unwrap_or_default()
}

/// The unit mistake a too-high frequency may be: an angular frequency (rad/s, 2π too high)
/// given for Hz.
fn frequency_hint(f: f64, f_max: f64) -> String {
    let hz = f / (2.0 * std::f64::consts::PI);
    if hz <= f_max {
        format!("; if {f} is an angular frequency in rad/s, the key takes Hz: {hz:e} Hz")
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::HarmonicCase;

    fn harmonic(f: f64, load: f64) -> Scenario {
        Scenario::Harmonic(HarmonicCase {
            frequency: f,
            load_amplitude: load,
            ..HarmonicCase::default()
        })
    }

    fn refusal(p: &Params, s: &Scenario) -> String {
        let d = Derived::new(p).unwrap();
        check(p, &d, s).unwrap_err().to_string()
    }

    #[test]
    fn a_clearance_in_micrometres_is_refused_with_the_unit_named() {
        let p = Params {
            clearance: 20.0,
            ..Params::default()
        };
        let e = refusal(&p, &harmonic(200.0, 16000.0));
        assert!(e.contains("model.clearance"), "{e}");
        assert!(e.contains("did you mean 20e-6 (20 µm)?"), "{e}");
        assert!(e.contains("allow_implausible"), "{e}");
        let p = Params {
            clearance: 0.02,
            ..Params::default()
        };
        assert!(refusal(&p, &harmonic(200.0, 16000.0)).contains("did you mean 0.02e-3 (0.02 mm)?"));
    }

    #[test]
    fn error_spread_load_and_frequency_have_bounds() {
        let p = Params {
            error_sd: 0.44,
            ..Params::default()
        };
        assert!(refusal(&p, &harmonic(200.0, 16000.0)).contains("did you mean 0.44e-6 (0.44 µm)?"));
        let p = Params::default();
        assert!(refusal(&p, &harmonic(200.0, 16e9)).contains("harmonic.load_amplitude"));
        let e = refusal(&p, &harmonic(2e5, 16000.0));
        assert!(
            e.contains("harmonic.frequency") && e.contains("rad/s"),
            "{e}"
        );
    }

    #[test]
    fn the_presets_extremes_are_plausible() {
        // Clearance 0 with a machining error (montecarlo), 5 kHz at 16 kN (fig11), light loads.
        let d = Derived::new(&Params::default()).unwrap();
        let p = Params {
            clearance: 0.0,
            error_sd: 1.1e-6,
            ..Params::default()
        };
        check(&p, &d, &harmonic(5000.0, 16000.0)).unwrap();
        check(&p, &d, &harmonic(100.0, 2000.0)).unwrap();
        let p = Params {
            clearance: 3e-5,
            ..Params::default()
        };
        check(&p, &d, &harmonic(1000.0, 0.0)).unwrap();
    }
}
