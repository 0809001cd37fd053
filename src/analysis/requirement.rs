//! Requirements on a metric: `dyn_stiffness >= 1.2e8`, `delta_max <= 2.0e-5` (also `>` and `<`),
//! from a spec's `[requirements]` table or `prsm stats --require`.

use crate::error::{PrsmError, Result};
use serde::Serialize;

/// How a value is compared with the threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Comparison {
    /// `>=`
    AtLeast,
    /// `>`
    Above,
    /// `<=`
    AtMost,
    /// `<`
    Below,
}

impl Comparison {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            Comparison::AtLeast => ">=",
            Comparison::Above => ">",
            Comparison::AtMost => "<=",
            Comparison::Below => "<",
        }
    }

    /// True for `>=` and `>`: larger values are better.
    pub fn wants_large(self) -> bool {
        matches!(self, Comparison::AtLeast | Comparison::Above)
    }
}

/// One requirement: `metric op threshold`, the threshold in SI units (the metric's CSV unit).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Requirement {
    /// Metric column of instances.csv.
    pub metric: String,
    /// Comparison.
    pub op: Comparison,
    /// Threshold, in the metric's SI unit (N/m for dyn_stiffness, m for delta_max).
    pub threshold: f64,
}

/// The accepted forms, for error messages.
pub const FORMS: &str = "an operator (>=, >, <=, <) and a finite number, e.g. \">= 1.2e8\"";

impl Requirement {
    /// Parses the condition `text` (`">= 1.2e8"`) on `metric`; `param` names the setting in errors.
    pub fn parse_condition(param: &str, metric: &str, text: &str) -> Result<Self> {
        let t = text.trim();
        // Two-character operators first, so `>=` is not read as `>` and `=1.2e8`.
        let (op, rest) = [
            (">=", Comparison::AtLeast),
            ("<=", Comparison::AtMost),
            (">", Comparison::Above),
            ("<", Comparison::Below),
        ]
        .iter()
        .find_map(|(s, op)| t.strip_prefix(s).map(|r| (*op, r)))
        .ok_or_else(|| PrsmError::invalid(param, format!("must be {FORMS}"), text))?;
        let threshold: f64 = rest
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| PrsmError::invalid(param, format!("must be {FORMS}"), text))?;
        if metric.is_empty() {
            return Err(PrsmError::invalid(param, "needs a metric name", text));
        }
        Ok(Requirement {
            metric: metric.to_string(),
            op,
            threshold,
        })
    }

    /// Parses `metric>=1.2e8` (`--require`; spaces allowed around the operator).
    pub fn parse_expr(text: &str) -> Result<Self> {
        let i = text.find(['<', '>']).ok_or_else(|| {
            PrsmError::invalid(
                "--require",
                format!("must be METRIC followed by {FORMS}, e.g. \"dyn_stiffness>=1.2e8\""),
                text,
            )
        })?;
        Self::parse_condition("--require", text[..i].trim(), &text[i..])
    }

    /// Whether `v` meets the requirement; NaN never does.
    pub fn passes(&self, v: f64) -> bool {
        match self.op {
            Comparison::AtLeast => v >= self.threshold,
            Comparison::Above => v > self.threshold,
            Comparison::AtMost => v <= self.threshold,
            Comparison::Below => v < self.threshold,
        }
    }

    /// Signed margin of `v` relative to the threshold: positive inside the requirement,
    /// negative outside (divided by |threshold|, or 1 for a zero threshold, so requirements on
    /// different metrics compare); NaN for NaN.
    pub fn margin(&self, v: f64) -> f64 {
        let scale = if self.threshold == 0.0 {
            1.0
        } else {
            self.threshold.abs()
        };
        if self.op.wants_large() {
            (v - self.threshold) / scale
        } else {
            (self.threshold - v) / scale
        }
    }

    /// For the eye: `dyn_stiffness ≥ 80 N/µm`, the threshold in the metric's display unit.
    pub fn display(&self) -> String {
        let op = match self.op {
            Comparison::AtLeast => "≥",
            Comparison::Above => ">",
            Comparison::AtMost => "≤",
            Comparison::Below => "<",
        };
        format!(
            "{} {op} {}",
            self.metric,
            crate::format::quantity(&self.metric, self.threshold)
        )
    }

    /// A requirement as yield.csv writes it (`metric>=threshold`), for the eye
    /// ([`Requirement::display`]); anything else (`all`) as it is.
    pub fn shown(text: &str) -> String {
        Requirement::parse_expr(text).map_or_else(|_| text.to_string(), |r| r.display())
    }

    /// `metric>=threshold` as in yield.csv (the threshold in Rust's shortest round-trip form).
    pub fn text(&self) -> String {
        format!("{}{}{:e}", self.metric, self.op.symbol(), self.threshold)
    }
}

/// Checks every requirement names a metric of `valid` (the metric columns of the run); the
/// error names the valid ones.
pub fn check_metrics(reqs: &[Requirement], param: &str, valid: &[String]) -> Result<()> {
    for r in reqs {
        if !valid.contains(&r.metric) {
            return Err(crate::suggest::unknown_name(
                param,
                "metric",
                &r.metric,
                valid.iter().map(String::as_str),
            ));
        }
    }
    Ok(())
}

/// The requirements of a `[requirements]` table (`metric = ">= 1.2e8"`), in key order.
pub fn from_table(t: &toml::Table) -> Result<Vec<Requirement>> {
    t.iter()
        .map(|(k, v)| {
            let param = format!("requirements.{k}");
            let s = v.as_str().ok_or_else(|| {
                PrsmError::invalid(
                    &param,
                    format!("must be a string: {FORMS}, found {}", v.type_str()),
                    v,
                )
            })?;
            Requirement::parse_condition(&param, k, s)
        })
        .collect()
}

/// The requirements recorded in a run's manifest (`spec.requirements`, as [`from_table`]
/// serialises them); empty when the spec had none.
pub fn from_manifest_spec(spec: &serde_json::Value) -> Vec<Requirement> {
    spec.get("requirements")
        .and_then(|r| serde_json::from_value::<Vec<RequirementRecord>>(r.clone()).ok())
        .map(|v| {
            v.into_iter()
                .filter_map(RequirementRecord::into_requirement)
                .collect()
        })
        .unwrap_or_default()
}

/// A requirement as the manifest holds it.
#[derive(Debug, serde::Deserialize)]
struct RequirementRecord {
    metric: String,
    op: String,
    threshold: f64,
}

impl RequirementRecord {
    fn into_requirement(self) -> Option<Requirement> {
        let op = match self.op.as_str() {
            "AtLeast" => Comparison::AtLeast,
            "Above" => Comparison::Above,
            "AtMost" => Comparison::AtMost,
            "Below" => Comparison::Below,
            _ => return None,
        };
        Some(Requirement {
            metric: self.metric,
            op,
            threshold: self.threshold,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_operator() {
        let r = Requirement::parse_expr("dyn_stiffness>=1.2e8").unwrap();
        assert_eq!((r.op, r.threshold), (Comparison::AtLeast, 1.2e8));
        let r = Requirement::parse_expr("delta_max <= 2.0e-5").unwrap();
        assert_eq!((r.op, r.threshold), (Comparison::AtMost, 2e-5));
        assert_eq!(
            Requirement::parse_expr("x>1").unwrap().op,
            Comparison::Above
        );
        assert_eq!(
            Requirement::parse_expr("x<1").unwrap().op,
            Comparison::Below
        );
        assert!(Requirement::parse_expr("x=1").is_err());
        assert!(Requirement::parse_expr("x>=abc").is_err());
        assert!(Requirement::parse_expr(">=1").is_err());
        assert!(Requirement::parse_expr("x>=inf").is_err());
    }

    #[test]
    fn displays_in_the_metrics_unit() {
        let r = Requirement::parse_expr("dyn_stiffness>=8e7").unwrap();
        assert_eq!(r.display(), "dyn_stiffness ≥ 80 N/µm");
        let r = Requirement::parse_expr("delta_max<1.35e-5").unwrap();
        assert_eq!(r.display(), "delta_max < 13.5 µm");
    }

    #[test]
    fn strict_and_loose_bounds_differ_at_the_threshold() {
        let ge = Requirement::parse_expr("m>=1").unwrap();
        let gt = Requirement::parse_expr("m>1").unwrap();
        assert!(ge.passes(1.0) && !gt.passes(1.0));
        assert!(!ge.passes(f64::NAN));
        assert!(ge.margin(0.5) < 0.0 && ge.margin(2.0) > 0.0);
    }
}
