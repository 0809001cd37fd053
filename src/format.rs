//! Numbers as a person reads them: terminal tables, plot ticks and legends, the reproduce
//! README. Machine files (CSV, JSON) keep full precision and never pass through here.
//!
//! - [`number`]: 4 significant digits, no exponent for ordinary magnitudes (1e-3 ≤ |v| < 1e6),
//!   engineering notation (exponent a multiple of 3) beyond; integers as integers.
//! - [`quantity`]: a value of a known quantity (axis key, metric, probe channel) in the unit it
//!   reads best in, from the one table [`display_unit`]: clearance `0.01 mm`, error_sd
//!   `0.44 µm`, frequency `2000 Hz`, load_amplitude `16 kN`, omega `12.5 rad/s`.

use crate::model::params::PARAMS;

/// Significant digits of every number a person reads.
pub const DIGITS: usize = 4;

/// `v` with [`DIGITS`] significant digits (trailing zeros dropped), without exponent for
/// 1e-3 ≤ |v| < 1e6, in engineering notation (`12.3e-6`) beyond; an integral value below 1e15
/// as an integer; `-` for NaN.
pub fn number(v: f64) -> String {
    sig(v, DIGITS)
}

/// [`number`] with `digits` significant digits.
pub fn sig(v: f64, digits: usize) -> String {
    if v.is_nan() {
        return "-".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if v.fract() == 0.0 && a < 1e15 && a < 1e6 {
        return format!("{v:.0}");
    }
    let digits = digits.max(1);
    if (1e-3..1e6).contains(&a) {
        let mag = a.log10().floor() as i32;
        let decimals = (digits as i32 - 1 - mag).max(0) as usize;
        let s = format!("{v:.decimals$}");
        // Rounding can carry into one more digit (999.96 → 1000.0): still the same number.
        return trim(&s);
    }
    let exp3 = (a.log10().floor() as i32).div_euclid(3) * 3;
    let mut mant = v / 10f64.powi(exp3);
    let mut exp = exp3;
    let mag = mant.abs().log10().floor() as i32;
    let decimals = (digits as i32 - 1 - mag).max(0) as usize;
    let mut s = format!("{mant:.decimals$}");
    if s.trim_start_matches('-').starts_with("1000") {
        mant /= 1000.0;
        exp += 3;
        s = format!("{mant:.*}", digits - 1);
    }
    format!("{}e{exp}", trim(&s))
}

fn trim(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

pub use crate::metric::DisplayUnit;

/// A display unit with its factor from the one unit table (`crate::unit`); a unit that is not
/// a multiple there (`rad/s`, `kg/m³`) is shown as its SI value.
fn du(unit: &'static str) -> DisplayUnit {
    DisplayUnit {
        unit,
        factor: crate::unit::find(unit).map_or(1.0, |m| crate::unit::pow10(-m.exp10)),
    }
}

/// The unit of every quantity a person reads, by its name (axis key, metric, probe channel,
/// `t` for time): the one table of this module. `None`: an unknown name (shown bare).
pub fn display_unit(name: &str) -> Option<DisplayUnit> {
    if let Some(m) = crate::metric::find(name) {
        return Some(m.display);
    }
    Some(match name {
        // Small lengths: clearance and its spread in mm and µm, deformations in µm.
        "clearance" => du("mm"),
        "error_sd" | "nut_displacement" => du("µm"),
        "frequency" => du("Hz"),
        "omega" | "screw_speed" => du("rad/s"),
        "load" => du("N"),
        "load_amplitude" => du("kN"),
        "friction_force" | "contact_force_sr" | "contact_force_rn" => du("N"),
        "input_torque" => du("N·m"),
        "nut_velocity" => du("mm/s"),
        "t" | "ramp_time" | "duration" => du("s"),
        "settle_cycles" | "measure_cycles" | "delta_max_ratio" | "slide_roll_ratio"
        | "instance" | "draw" | "halvings" | "checked" => du(""),
        other => return model_unit(other),
    })
}

/// A `[model]` key from its SI unit (docs/model.md §1): lengths in mm, the rest as declared.
fn model_unit(key: &str) -> Option<DisplayUnit> {
    let p = PARAMS.iter().find(|p| p.key == key)?;
    Some(match p.unit {
        "m" => du("mm"),
        "-" => du(""),
        "deg" => du("°"),
        "kg/m^3" => du("kg/m³"),
        u => du(u),
    })
}

/// `v` (SI) of quantity `name` in its display unit: `0.01 mm`; an unknown name bare.
pub fn quantity(name: &str, v: f64) -> String {
    match display_unit(name) {
        Some(d) if !d.unit.is_empty() && v.is_finite() => {
            format!("{} {}", number(v * d.factor), d.unit)
        }
        _ => number(v),
    }
}

/// A metric of one instance for the eye: [`quantity`], except a `response_time` that reached
/// the run's `duration` (s; the speed never settled), which reads `not settled (> T s)`.
pub fn metric(name: &str, v: f64, duration: Option<f64>) -> String {
    match duration {
        Some(d) if name == "response_time" && v >= d => {
            format!("not settled (> {} s)", number(d))
        }
        _ => quantity(name, v),
    }
}

/// A CSV cell of quantity `name` in its display unit ([`quantity`]); a non-number as it is.
pub fn cell(name: &str, text: &str) -> String {
    match text.parse::<f64>() {
        Ok(v) => quantity(name, v),
        Err(_) => text.to_string(),
    }
}

/// A cell of the sweep as a person reads it: the machine form `frequency=7.696136340726077e2,
/// clearance=2e-5` (manifest.json keeps every digit) as `frequency = 769.6 Hz, clearance =
/// 0.02 mm`, each value in its axis's display unit; a part without `=` as it is.
pub fn cell_key(text: &str) -> String {
    text.split(", ")
        .map(|part| match part.split_once('=') {
            Some((k, v)) => format!("{k} = {}", cell(k, v)),
            None => part.to_string(),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Axis label of quantity `name`: `clearance (mm)`; the time `t` reads `t (s)`.
pub fn axis_label(name: &str) -> String {
    match display_unit(name) {
        Some(d) if !d.unit.is_empty() => format!("{name} ({})", d.unit),
        _ => name.to_string(),
    }
}

/// A metric's window error (`crate::observe::steady`) for the eye: a percentage, or degrees for
/// an angle, and `over target` when it exceeds the target `tol` (relative).
pub fn window_error(name: &str, e: f64, tol: f64) -> String {
    let angle =
        crate::metric::find(name).is_some_and(|m| m.compare == crate::metric::Compare::Angle);
    let (text, target) = if angle {
        (format!("{} °", sig(e, 2)), tol.to_degrees())
    } else {
        (percent(e), tol)
    };
    if e > target {
        format!("{text}, over the target")
    } else {
        text
    }
}

/// A relative difference or fraction as a percentage: `0.0123` → `1.23 %`.
pub fn percent(v: f64) -> String {
    format!("{} %", sig(v * 100.0, 3))
}

/// `n` and `noun`, plural unless `n` is 1: `1 instance`, `18 instances` (the text of every
/// count prsm writes, so that none reads `1 instances`).
pub fn count(n: u64, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// The grouping axes' values of a table row (as instances.csv writes them) in each axis's
/// display unit; a value that is no number as it is. The terminal and the report alike.
pub fn key_cells(axes: &[String], key: &[String]) -> Vec<String> {
    axes.iter()
        .zip(key)
        .map(|(a, k)| match k.parse::<f64>() {
            Ok(v) => number(v * display_unit(a).map_or(1.0, |d| d.factor)),
            Err(_) => k.clone(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_magnitudes_have_no_exponent() {
        assert_eq!(number(50.0), "50");
        assert_eq!(number(67.295), "67.3");
        assert_eq!(number(19372.0), "19372");
        assert_eq!(number(2000.0), "2000");
        assert_eq!(number(0.0123456), "0.01235");
        assert_eq!(number(1.25e-5), "12.5e-6");
        assert_eq!(number(3.4e7), "34e6");
        assert_eq!(number(f64::NAN), "-");
    }

    #[test]
    fn quantities_carry_their_unit() {
        assert_eq!(quantity("clearance", 1e-5), "0.01 mm");
        assert_eq!(quantity("error_sd", 4.4e-7), "0.44 µm");
        assert_eq!(quantity("omega", 12.5), "12.5 rad/s");
        assert_eq!(quantity("load_amplitude", 16000.0), "16 kN");
        assert_eq!(quantity("frequency", 2000.0), "2000 Hz");
        assert_eq!(quantity("screw_starts", 5.0), "5");
        assert_eq!(axis_label("clearance"), "clearance (mm)");
    }

    #[test]
    fn cell_keys_read_in_display_units() {
        assert_eq!(
            cell_key("frequency=7.696136340726077e2, clearance=2e-5"),
            "frequency = 769.6 Hz, clearance = 0.02 mm"
        );
        assert_eq!(cell_key("all"), "all");
    }
}
