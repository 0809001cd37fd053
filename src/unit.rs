//! Units: the one table of the decimal multiples prsm reads and prints (`µm` is 10⁻⁶ m, `kN`
//! 10³ N), with the parser of a spec value written with its unit (`"20 um"`, `"16 kN"`,
//! `"2.3 kHz"`).
//!
//! A value with a unit is converted by shifting its decimal exponent, not by a product: `"20 um"`
//! reads the text `20e-6`, so it is bit for bit the number `20e-6` (`20.0 * 1e-6` is not).

use crate::error::{PrsmError, Result};

/// A unit symbol as a decimal multiple of an SI unit: a value in `symbol` is the SI value times
/// 10^`-exp10`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Multiple {
    /// As written (`um` and `µm` are both accepted for micro).
    pub symbol: &'static str,
    /// The SI unit it is a multiple of, as the registries write it (`m`, `N`, `Hz`, …).
    pub si: &'static str,
    /// 1 `symbol` = 10^exp10 `si`.
    pub exp10: i32,
}

const fn u(symbol: &'static str, si: &'static str, exp10: i32) -> Multiple {
    Multiple { symbol, si, exp10 }
}

/// Every unit a spec value may be written in, and every display unit the formatter prints.
pub const MULTIPLES: &[Multiple] = &[
    u("m", "m", 0),
    u("mm", "m", -3),
    u("um", "m", -6),
    u("µm", "m", -6),
    u("nm", "m", -9),
    u("N", "N", 0),
    u("kN", "N", 3),
    u("MN", "N", 6),
    u("Hz", "Hz", 0),
    u("kHz", "Hz", 3),
    u("s", "s", 0),
    u("ms", "s", -3),
    u("us", "s", -6),
    u("µs", "s", -6),
    u("m/s", "m/s", 0),
    u("mm/s", "m/s", -3),
    u("rad/s", "rad/s", 0),
    u("N/m", "N/m", 0),
    u("N/mm", "N/m", 3),
    u("N/um", "N/m", 6),
    u("N/µm", "N/m", 6),
    u("N·m", "N·m", 0),
    u("N*m", "N·m", 0),
    u("Pa", "Pa", 0),
    u("MPa", "Pa", 6),
    u("GPa", "Pa", 9),
    u("kg", "kg", 0),
    u("g", "kg", -3),
    u("deg", "deg", 0),
    u("°", "deg", 0),
];

/// 10^e for the exponents of [`MULTIPLES`], as the nearest doubles (a `const` table: `powi`
/// is not `const`, and a literal is exactly rounded).
pub const fn pow10(e: i32) -> f64 {
    match e {
        -9 => 1e-9,
        -6 => 1e-6,
        -3 => 1e-3,
        0 => 1.0,
        3 => 1e3,
        6 => 1e6,
        9 => 1e9,
        _ => panic!("no such multiple in unit::MULTIPLES"),
    }
}

/// The multiple written `symbol`, if there is one.
pub fn find(symbol: &str) -> Option<&'static Multiple> {
    MULTIPLES.iter().find(|m| m.symbol == symbol)
}

/// What a SI value is multiplied by to read it in `symbol` (1e6 for `µm`; 1 for an empty
/// symbol, a dimensionless number). A symbol missing from [`MULTIPLES`] fails at compile time
/// where this is evaluated in a `const`.
pub const fn display_factor(symbol: &str) -> f64 {
    if symbol.is_empty() {
        return 1.0;
    }
    let mut i = 0;
    while i < MULTIPLES.len() {
        if eq(MULTIPLES[i].symbol, symbol) {
            return pow10(-MULTIPLES[i].exp10);
        }
        i += 1;
    }
    panic!("display unit not in unit::MULTIPLES")
}

const fn eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// The SI units of one kind of quantity that `si` is written as in the registries (the model's
/// `N*m` is the metric registry's `N·m`).
fn same_si(a: &str, b: &str) -> bool {
    let norm = |s: &str| s.replace('*', "·");
    norm(a) == norm(b)
}

/// Reads `text`, a number followed by a unit (`"20 um"`, `"2.5e-2 mm"`, `"16kN"`), as a value of
/// the key `key`, whose SI unit is `si`: the SI value, exactly the number whose decimal exponent
/// is shifted by the unit's.
pub fn parse_quantity(key: &str, text: &str, si: &str) -> Result<f64> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '+' | '-' | 'e' | 'E')))
        .unwrap_or(t.len());
    let (number, symbol) = t.split_at(split);
    let symbol = symbol.trim();
    let with_unit = |rule: String| PrsmError::invalid(key, rule, format!("{text:?}"));
    if si.is_empty() || si == "-" {
        return Err(with_unit(
            "takes a plain number: it is dimensionless, no unit is known for it".into(),
        ));
    }
    if symbol.is_empty() || number.is_empty() {
        return Err(with_unit(format!(
            "must be a number, or a number followed by a unit of {si} as a string (\"20 um\")"
        )));
    }
    let Some(m) = find(symbol) else {
        let known: Vec<&str> = MULTIPLES
            .iter()
            .filter(|m| same_si(m.si, si))
            .map(|m| m.symbol)
            .collect();
        return Err(with_unit(if known.is_empty() {
            format!("takes a plain number in {si}: no unit is known for it")
        } else {
            format!(
                "has an unknown unit `{symbol}`: use one of {}",
                known.join(", ")
            )
        }));
    };
    if !same_si(m.si, si) {
        return Err(with_unit(format!(
            "is in {} (a multiple of {}), but {key} is in {si}",
            m.symbol, m.si
        )));
    }
    let (mantissa, exp) = match number.find(['e', 'E']) {
        Some(i) => (&number[..i], number[i + 1..].parse::<i32>().ok()),
        None => (number, Some(0)),
    };
    let valid_mantissa = !mantissa.is_empty()
        && mantissa
            .trim_start_matches(['+', '-'])
            .chars()
            .all(|c| c.is_ascii_digit() || c == '.')
        && mantissa.chars().any(|c| c.is_ascii_digit())
        && mantissa.matches('.').count() <= 1;
    let value = match (valid_mantissa, exp) {
        (true, Some(e)) => format!("{mantissa}e{}", e + m.exp10).parse::<f64>().ok(),
        _ => None,
    };
    match value {
        Some(v) if v.is_finite() => Ok(v),
        _ => Err(with_unit(format!(
            "must be a number followed by its unit, such as \"20 {}\"",
            m.symbol
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_unit_shifts_the_exponent_bit_for_bit() {
        assert_eq!(
            parse_quantity("k", "20 um", "m").unwrap().to_bits(),
            20e-6f64.to_bits()
        );
        assert_eq!(
            parse_quantity("k", "20 µm", "m").unwrap().to_bits(),
            20e-6f64.to_bits()
        );
        assert_eq!(
            parse_quantity("k", "0.44um", "m").unwrap().to_bits(),
            0.44e-6f64.to_bits()
        );
        assert_eq!(
            parse_quantity("k", "2.5e-2 mm", "m").unwrap().to_bits(),
            2.5e-5f64.to_bits()
        );
        assert_eq!(parse_quantity("k", "16 kN", "N").unwrap(), 16000.0);
        assert_eq!(
            parse_quantity("k", "2.3 kHz", "Hz").unwrap().to_bits(),
            2300f64.to_bits()
        );
        assert_eq!(
            parse_quantity("k", "-3 mm", "m").unwrap().to_bits(),
            (-3e-3f64).to_bits()
        );
        assert_eq!(
            parse_quantity("k", "2 ms", "s").unwrap().to_bits(),
            2e-3f64.to_bits()
        );
        assert_eq!(parse_quantity("k", "5 N*m", "N·m").unwrap(), 5.0);
        // The product is not the same number: this is why the exponent is shifted.
        assert_ne!((20.0f64 * 1e-6).to_bits(), 20e-6f64.to_bits());
    }

    #[test]
    fn wrong_units_and_numbers_name_the_key() {
        let e = parse_quantity("model.clearance", "16 kN", "m")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("model.clearance") && e.contains("but model.clearance is in m"),
            "{e}"
        );
        let e = parse_quantity("model.clearance", "20 furlongs", "m")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown unit `furlongs`") && e.contains("mm, um"),
            "{e}"
        );
        let e = parse_quantity("model.clearance", "abc mm", "m")
            .unwrap_err()
            .to_string();
        assert!(e.contains("a number followed by a unit of m"), "{e}");
        let e = parse_quantity("model.clearance", "1.2.3 mm", "m")
            .unwrap_err()
            .to_string();
        assert!(e.contains("a number followed by its unit"), "{e}");
        let e = parse_quantity("model.clearance", "20", "m")
            .unwrap_err()
            .to_string();
        assert!(e.contains("must be a number"), "{e}");
        let e = parse_quantity("model.threads", "20 mm", "-")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no unit is known"), "{e}");
    }

    #[test]
    fn display_factors_are_the_inverse_multiples() {
        assert_eq!(display_factor("µm"), 1e6);
        assert_eq!(display_factor("N/µm"), 1e-6);
        assert_eq!(display_factor("kN"), 1e-3);
        assert_eq!(display_factor("mm/s"), 1e3);
        assert_eq!(display_factor("N"), 1.0);
    }
}
