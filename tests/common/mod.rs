//! Helpers shared by integration tests (each test crate includes what it uses).

// Every test crate compiles all of `common` but uses only part of it.
#![allow(dead_code)]

pub mod engines;
pub mod process;
pub mod svg;
pub mod sweep;

use prsm::model::Derived;

/// Static compliance of the error-free mechanism without clearance under a load F, written out
/// by hand: δ_SR + δ_RN + F/K2 + a² F/K1 with the flank deflections at the thread load F/(N n),
/// m (the nut moves by this much towards −x).
pub fn static_compliance(d: &Derived, f: f64) -> f64 {
    let per_thread = f / (d.rollers * d.threads) as f64;
    Derived::flank_deflection(d.k_sr, per_thread)
        + Derived::flank_deflection(d.k_rn, per_thread)
        + f / d.k2
        + d.a * d.a * f / d.k1
}
