//! "Did you mean …?": the nearest of the allowed names to a name a person typed, for messages
//! that say what is wrong and how to fix it.

use crate::error::PrsmError;

/// The allowed name nearest to `given`: one that `given` starts (or that starts `given`,
/// `freq` → `frequency`), else the one within a small edit distance (a typo), else none.
pub fn nearest<'a>(given: &str, valid: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let valid: Vec<&str> = valid.into_iter().collect();
    let g = given.to_ascii_lowercase();
    // A prefix is what people type for a long name; require 3 letters so `f` matches nothing.
    if g.len() >= 3 {
        if let Some(v) = valid
            .iter()
            .find(|v| v.to_ascii_lowercase().starts_with(&g) || g.starts_with(*v))
        {
            return Some(v);
        }
    }
    valid
        .iter()
        .map(|k| (strsim::damerau_levenshtein(&g, &k.to_ascii_lowercase()), *k))
        .min_by_key(|(d, _)| *d)
        // About a third of the letters wrong is still a typo; more is another word.
        .filter(|(d, _)| *d <= given.len().max(3) / 2 + 1)
        .map(|(_, k)| k)
}

/// `"; did you mean `x`?"` for the nearest allowed name, or nothing.
pub fn did_you_mean<'a>(given: &str, valid: impl IntoIterator<Item = &'a str>) -> String {
    nearest(given, valid).map_or(String::new(), |k| format!("; did you mean `{k}`?"))
}

/// The error for `option = given` when `given` is not one of `valid` (each a `what`, e.g.
/// "axis" or "column"): names the option, suggests the nearest name, lists them all.
pub fn unknown_name<'a>(
    option: &str,
    what: &str,
    given: &str,
    valid: impl IntoIterator<Item = &'a str>,
) -> PrsmError {
    let valid: Vec<&str> = valid.into_iter().collect();
    let list = if valid.is_empty() {
        "there is none".to_string()
    } else {
        format!("one of: {}", valid.join(", "))
    };
    PrsmError::invalid(
        option,
        format!(
            "no {what} `{given}`{} ({list})",
            did_you_mean(given, valid.iter().copied())
        ),
        given,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefix_and_typo() {
        assert_eq!(
            nearest("freq", ["clearance", "frequency"]),
            Some("frequency")
        );
        assert_eq!(nearest("harmonc", ["speed", "harmonic"]), Some("harmonic"));
        assert_eq!(nearest("zzzzzz", ["speed", "harmonic"]), None);
    }
}
