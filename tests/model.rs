//! The model's parameters against docs/model.md: the §2 reference values and one test per §1
//! validation rule. The §4 contact law and the §10 machining errors are in tests/model_flanks.rs.

use prsm::model::{Derived, Params, MAX_ROLLERS, MAX_THREADS};
use prsm::PrsmError;

/// docs/model.md §2 quotes its reference values to 5 significant figures; 1e-4 relative is what the
/// issue asks and still resolves the last quoted digit of every value but the stiffnesses'.
const REFERENCE_RTOL: f64 = 1e-4;

fn assert_rel(name: &str, got: f64, want: f64, rtol: f64) {
    let rel = ((got - want) / want).abs();
    assert!(
        rel <= rtol,
        "{name}: got {got:e}, want {want:e} (relative error {rel:e} > {rtol:e})"
    );
}

// ---------------------------------------------------------------------------------------------
// docs/model.md §2 reference values
// ---------------------------------------------------------------------------------------------

#[test]
fn derived_quantities_match_model_md_reference_values() {
    let d = Derived::new(&Params::default()).expect("defaults are valid");
    let r = REFERENCE_RTOL;
    assert_rel("t", d.t, 3.0, r);
    assert_rel("lead L", d.lead, 0.01, r);
    assert_rel("lambda_S (deg)", d.lambda_s.to_degrees(), 9.2710, r);
    assert_rel("lambda_R (deg)", d.lambda_r.to_degrees(), 5.5938, r);
    assert_rel("w_e/w_S", d.revolution_ratio, 0.375, r);
    assert_rel("w_R/w_S", d.spin_ratio, 1.875, r);
    assert_rel("v_kin(62.8)", d.v_kin(62.8), 0.0999493, r);
    assert_rel("K1", d.k1, 5623.4, r);
    assert_rel("K2", d.k2, 3.0761e8, r);
    assert_rel("K_SR", d.k_sr, 3.854e9, r);
    assert_rel("K_RN", d.k_rn, 4.481e9, r);
    assert_rel("m_S", d.m_s, 0.46888, r);
    assert_rel("J_S", d.j_s, 2.2286e-5, r);
    assert_rel("m_R", d.m_r, 0.011722, r);
    assert_rel("J_R", d.j_r, 6.1906e-8, r);
    assert_rel("m_N", d.m_n, 0.38464, r);
    assert_rel("s", d.slide_roll_ratio, 0.163236, r);
}

/// The quantities docs/model.md §2 defines by formula but gives no number for, recomputed here from
/// the formulas (catches a wrong formula in derived.rs that the reference list cannot see).
#[test]
fn derived_formulas_without_reference_values() {
    /// Same formulas evaluated in a different order: only rounding differs.
    const FORMULA_RTOL: f64 = 1e-12;
    let p = Params::default();
    let d = Derived::new(&p).unwrap();
    let a = d.lead / (2.0 * std::f64::consts::PI);
    assert_rel("a", d.a, a, FORMULA_RTOL);
    let r_c = (p.screw_diameter + p.roller_diameter) / 2.0;
    let n = p.rollers as f64;
    let j_eq = d.j_s + n * d.j_r * 1.875f64.powi(2) + n * d.m_r * r_c * r_c * 0.375f64.powi(2);
    assert_rel("J_eq", d.j_eq, j_eq, FORMULA_RTOL);
    assert_rel("c1", d.c1, 2.0 * 0.02 * (d.k1 * j_eq).sqrt(), FORMULA_RTOL);
    assert_rel("c2", d.c2, 2.0 * 0.02 * (d.k2 * d.m_s).sqrt(), FORMULA_RTOL);
    assert_rel(
        "rho_roll",
        d.rho_roll,
        (p.screw_diameter / 2.0) * 5.0 / 8.0,
        FORMULA_RTOL,
    );
    assert_rel(
        "s = tan lambda_S",
        d.slide_roll_ratio,
        d.lambda_s.tan(),
        FORMULA_RTOL,
    );
    // Explicit overrides win over the geometry.
    let q = Params {
        screw_mass: Some(2.0),
        stiffness_sr: Some(1e9),
        payload_mass: 3.0,
        ..Params::default()
    };
    let dq = Derived::new(&q).unwrap();
    assert_eq!(dq.m_s, 2.0);
    assert_eq!(dq.k_sr, 1e9);
    assert_rel("m_N with payload", dq.m_n, d.m_n + 3.0, FORMULA_RTOL);
}

// ---------------------------------------------------------------------------------------------
// docs/model.md §1 validation: one test per rule, each asserting the error names the parameter
// ---------------------------------------------------------------------------------------------

/// Asserts that `p` fails validation with an `InvalidParameter` naming `model.<key>`, and that
/// the message a user sees names it too.
fn assert_rejects(p: &Params, key: &str) {
    let err = p
        .validate()
        .expect_err(&format!("{key}: expected a validation error"));
    match &err {
        PrsmError::InvalidParameter { param, .. } => {
            assert_eq!(
                param,
                &format!("model.{key}"),
                "error names the wrong parameter: {err}"
            )
        }
        other => panic!("{key}: expected InvalidParameter, got {other:?}"),
    }
    assert!(
        err.to_string().contains(key),
        "message `{err}` does not name `{key}`"
    );
    assert!(err.is_user_error());
    // Derived::new validates too, so no path can compute with bad parameters.
    assert!(Derived::new(p).is_err());
}

fn with(key: &str, v: f64) -> Params {
    let mut p = Params::default();
    p.set(key, v)
        .unwrap_or_else(|e| panic!("setting {key} = {v}: {e}"));
    p
}

#[test]
fn defaults_are_valid() {
    Params::default().validate().unwrap();
}

#[test]
fn lengths_must_be_positive() {
    for key in [
        "screw_diameter",
        "roller_diameter",
        "nut_diameter",
        "pitch",
        "screw_length",
        "roller_length",
    ] {
        for v in [0.0, -1e-3] {
            assert_rejects(&with(key, v), key);
        }
    }
    // The nut's outer diameter and length (nut_outer_diameter must also exceed nut_diameter).
    for key in ["nut_outer_diameter", "nut_length"] {
        for v in [0.0, -1e-3] {
            assert_rejects(&with(key, v), key);
        }
    }
}

#[test]
fn masses_and_inertias_must_be_positive() {
    for key in [
        "screw_mass",
        "screw_inertia",
        "roller_mass",
        "roller_inertia",
        "nut_mass",
        "density",
    ] {
        for v in [0.0, -1.0] {
            assert_rejects(&with(key, v), key);
        }
    }
    // Added masses may be zero but not negative.
    for key in ["payload_mass", "carrier_inertia"] {
        with(key, 0.0).validate().unwrap();
        assert_rejects(&with(key, -1e-6), key);
    }
}

#[test]
fn stiffnesses_must_be_positive() {
    for key in [
        "stiffness_sr",
        "stiffness_rn",
        "youngs_modulus",
        "bristle_stiffness",
    ] {
        for v in [0.0, -1e9] {
            assert_rejects(&with(key, v), key);
        }
    }
}

#[test]
fn nut_diameter_must_equal_screw_plus_two_rollers() {
    let p = Params::default();
    // Off by 1e-8 relative: outside the 1e-9 band.
    assert_rejects(
        &with("nut_diameter", p.nut_diameter * (1.0 + 1e-8)),
        "nut_diameter",
    );
    // Within the band it passes.
    with("nut_diameter", p.nut_diameter * (1.0 + 1e-10))
        .validate()
        .unwrap();
}

#[test]
fn diameter_ratio_must_be_integral_with_one_roller_start() {
    // t = 19.5 / 6.4 is not an integer; keep d_N consistent so only the t rule can fire.
    let mut p = Params {
        roller_diameter: 6.4e-3,
        ..Params::default()
    };
    p.nut_diameter = p.screw_diameter + 2.0 * p.roller_diameter;
    assert_rejects(&p, "roller_diameter");
}

#[test]
fn screw_and_nut_starts_must_equal_t_plus_two() {
    assert_rejects(
        &Params {
            screw_starts: 4,
            ..Params::default()
        },
        "screw_starts",
    );
    assert_rejects(
        &Params {
            nut_starts: 6,
            ..Params::default()
        },
        "nut_starts",
    );
    // t = 4 needs 6 starts on both.
    let mut p = Params {
        screw_diameter: 26e-3,
        ..Params::default()
    };
    p.nut_diameter = p.screw_diameter + 2.0 * p.roller_diameter;
    p.nut_outer_diameter = 0.06;
    assert_rejects(&p, "screw_starts");
    p.screw_starts = 6;
    p.nut_starts = 6;
    p.validate().unwrap();
}

#[test]
fn threads_must_be_at_least_one_and_within_compiled_maximum() {
    assert_rejects(
        &Params {
            threads: 0,
            ..Params::default()
        },
        "threads",
    );
    assert_rejects(
        &Params {
            threads: MAX_THREADS + 1,
            ..Params::default()
        },
        "threads",
    );
    Params {
        threads: MAX_THREADS,
        ..Params::default()
    }
    .validate()
    .unwrap();
    Params {
        threads: 1,
        ..Params::default()
    }
    .validate()
    .unwrap();
}

#[test]
fn rollers_must_be_at_least_one_and_within_compiled_maximum() {
    assert_rejects(
        &Params {
            rollers: 0,
            ..Params::default()
        },
        "rollers",
    );
    assert_rejects(
        &Params {
            rollers: MAX_ROLLERS + 1,
            ..Params::default()
        },
        "rollers",
    );
    Params {
        rollers: MAX_ROLLERS,
        ..Params::default()
    }
    .validate()
    .unwrap();
    Params {
        rollers: 1,
        ..Params::default()
    }
    .validate()
    .unwrap();
}

#[test]
fn clearance_must_be_non_negative() {
    assert_rejects(&with("clearance", -1e-6), "clearance");
    with("clearance", 0.0).validate().unwrap();
}

#[test]
fn error_sd_must_be_non_negative() {
    assert_rejects(&with("error_sd", -1e-7), "error_sd");
    with("error_sd", 0.0).validate().unwrap();
}

#[test]
fn static_friction_must_not_be_below_coulomb() {
    let p = Params {
        friction_static: 0.29,
        ..Params::default()
    };
    assert_rejects(&p, "friction_static");
    Params {
        friction_static: 0.3,
        ..Params::default()
    }
    .validate()
    .unwrap();
}

#[test]
fn coulomb_friction_must_be_positive() {
    for v in [0.0, -0.1] {
        let p = Params {
            friction_coulomb: v,
            ..Params::default()
        };
        assert_rejects(&p, "friction_coulomb");
    }
}

#[test]
fn stribeck_velocity_must_be_positive() {
    for v in [0.0, -1e-3] {
        assert_rejects(&with("stribeck_velocity", v), "stribeck_velocity");
    }
}

#[test]
fn non_finite_values_are_rejected_everywhere() {
    // Every float key, including the optional overrides and the integer keys' setter.
    let float_keys: Vec<&str> = prsm::model::PARAMS
        .iter()
        .filter(|p| !p.integer)
        .map(|p| p.key)
        .collect();
    assert!(
        float_keys.len() > 30,
        "expected every float key of docs/model.md §1"
    );
    for key in float_keys {
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_rejects(&with(key, v), key);
        }
    }
    for key in prsm::model::PARAMS
        .iter()
        .filter(|p| p.integer)
        .map(|p| p.key)
    {
        let mut p = Params::default();
        let err = p.set(key, f64::NAN).expect_err("NaN integer accepted");
        assert!(
            err.to_string().contains(key),
            "`{err}` does not name `{key}`"
        );
    }
}

#[test]
fn unknown_model_key_suggests_the_nearest() {
    let mut p = Params::default();
    let err = p.set("clearence", 1e-5).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("clearence") && msg.contains("`clearance`"),
        "{msg}"
    );
}
