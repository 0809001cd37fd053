//! The registry of the seed paper's cases, one file each.
//!
//! Adding a figure: a new file here with a type implementing
//! [`PaperCase`](super::case::PaperCase) (its `mod` line below), its preset in `sweeps/`, and
//! one line in [`CASES`].

pub mod adams;
pub mod fig10;
pub mod fig11;
pub mod fig12;
pub mod fig9;
pub mod speed;

pub use speed::initial_oscillation;

use super::case::Case;

/// Every case, in report order.
pub static CASES: &[Case] = &[
    Case(&adams::Adams),
    Case(&fig9::Fig9),
    Case(&fig10::Fig10),
    Case(&fig11::Fig11),
    Case(&fig12::Fig12),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::Plan;
    use std::collections::BTreeSet;

    #[test]
    fn presets_and_quick_reductions_parse() {
        for c in CASES {
            for quick in [false, true] {
                let spec = c
                    .spec(quick)
                    .unwrap_or_else(|e| panic!("{} {quick}: {e}", c.name()));
                let plan = Plan::new(&spec).unwrap();
                assert!(plan.total >= 1);
                assert_eq!(spec.name, c.name());
            }
        }
    }

    #[test]
    fn names_are_unique_and_round_trip() {
        let names: BTreeSet<&str> = CASES.iter().map(|c| c.name()).collect();
        assert_eq!(names.len(), CASES.len());
        assert!(
            !names.contains("all"),
            "`all` is the CLI's every-case choice"
        );
        for c in CASES {
            assert_eq!(Case::from_name(c.name()), Some(*c));
            let json = serde_json::to_string(c).unwrap();
            assert_eq!(json, format!("\"{}\"", c.name()));
            assert_eq!(serde_json::from_str::<Case>(&json).unwrap(), *c);
            assert!(!c.claims().is_empty(), "{}", c.name());
        }
        assert!(serde_json::from_str::<Case>("\"fig99\"").is_err());
    }
}
