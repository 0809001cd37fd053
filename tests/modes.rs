//! Static equilibrium and natural modes (`prsm::modes`) against a linear chain derived by hand:
//! one roller, b = 0, S_d = 0, under a constant load.

use nalgebra::{DMatrix, SymmetricEigen};
use prsm::model::{nut_displacement, rhs, Clearances, Derived, Drive, Params, Plant};
use prsm::modes::{equilibrium, modes, Body};

use crate::common::static_compliance;

/// The bound. Both sides solve a 4×4 symmetric eigenproblem in f64 (rounding ~1e-15);
/// the only other difference is the Newton equilibrium, converged to 1e-12 of the load.
const MODES_RTOL: f64 = 1e-6;
/// The equilibrium against the closed-form compliance: Newton stops at a force residual of
/// 1e-12 × load, so the deflections carry ~1e-12 relative error; 1e-9 leaves margin.
const EQUILIBRIUM_RTOL: f64 = 1e-9;

fn plant(rollers: u32) -> (Params, Derived, Plant<f64>) {
    let p = Params {
        rollers,
        clearance: 0.0,
        error_sd: 0.0,
        ..Params::default()
    };
    let d = Derived::new(&p).unwrap();
    let c = Clearances::drawn(&p, 1, 0);
    let plant = Plant::new(&p, &d, &c).unwrap();
    (p, d, plant)
}

/// Linearised stiffness of one interface of one roller carrying `force`: n threads in parallel,
/// each at δ = (F/(n K))^{2/3} with slope dF/dδ = 1.5 K δ^{1/2}, N/m.
fn interface_stiffness(k: f64, threads: usize, force: f64) -> f64 {
    let delta = (force / (threads as f64 * k)).powf(2.0 / 3.0);
    threads as f64 * 1.5 * k * delta.sqrt()
}

/// The hand-derived 4-DOF chain for one roller, q = (θ_S, x_S, x_R, x_N), θ_in held:
///
///   J_eq θ̈_S = −K1 θ_S + a k_SR z_SR          z_SR = x_R − x_S − a θ_S
///   m_S ẍ_S  = −K2 x_S + k_SR z_SR
///   m_R ẍ_R  = −k_SR z_SR + k_RN z_RN          z_RN = x_N − x_R
///   m_N ẍ_N  = −k_RN z_RN
///
/// (in the increments about the loaded equilibrium), so K = K1 e_θ e_θᵀ + K2 e_x e_xᵀ
/// + k_SR b bᵀ + k_RN e eᵀ with b = (−a, −1, 1, 0), e = (0, 0, −1, 1). Returns frequencies, Hz.
fn hand_chain(d: &Derived, load: f64) -> (Vec<f64>, DMatrix<f64>, [f64; 4]) {
    let n = d.threads;
    let k_sr = interface_stiffness(d.k_sr, n, load);
    let k_rn = interface_stiffness(d.k_rn, n, load);
    // J_eq for one roller: the screw plus that roller's spin and revolution, reflected.
    let r_c = (19.5e-3 + 6.5e-3) / 2.0;
    let j_eq = d.j_s + d.j_r * 1.875f64.powi(2) + d.m_r * r_c * r_c * 0.375f64.powi(2);
    let a = d.a;
    #[rustfmt::skip]
    let k = DMatrix::from_row_slice(4, 4, &[
        d.k1 + a * a * k_sr, a * k_sr,      -a * k_sr,      0.0,
        a * k_sr,            d.k2 + k_sr,   -k_sr,          0.0,
        -a * k_sr,           -k_sr,         k_sr + k_rn,    -k_rn,
        0.0,                 0.0,           -k_rn,          k_rn,
    ]);
    let m = [j_eq, d.m_s, d.m_r, d.m_n];
    let a_sym = DMatrix::from_fn(4, 4, |i, j| k[(i, j)] / (m[i] * m[j]).sqrt());
    let mut f: Vec<f64> = SymmetricEigen::new(a_sym)
        .eigenvalues
        .iter()
        .map(|l| l.sqrt() / (2.0 * std::f64::consts::PI))
        .collect();
    f.sort_by(f64::total_cmp);
    (f, k, m)
}

#[test]
fn one_roller_modes_equal_the_hand_derived_chain() {
    let (_, d, plant) = plant(1);
    for load in [1600.0f64, 16000.0, -5000.0] {
        let (want, k, m) = hand_chain(&d, load.abs());
        let (_, got) = modes(&plant, load).unwrap();
        assert_eq!(got.len(), 4, "one roller: 4 degrees of freedom");
        println!(
            "load {load} N: crate {:?} Hz, hand {want:?} Hz",
            got.iter().map(|m| m.frequency).collect::<Vec<_>>()
        );
        for (g, w) in got.iter().zip(&want) {
            let rel = (g.frequency / w - 1.0).abs();
            assert!(
                rel < MODES_RTOL,
                "load {load}: {} Hz vs hand chain {w} Hz ({rel:e})",
                g.frequency
            );
            assert!(g.share > 0.0 && g.share <= 1.0 + 1e-12);
        }
        // The hand chain itself, by two invariants of M⁻¹K: trace and determinant.
        let lam: Vec<f64> = want
            .iter()
            .map(|f| (2.0 * std::f64::consts::PI * f).powi(2))
            .collect();
        let trace: f64 = (0..4).map(|i| k[(i, i)] / m[i]).sum();
        let det = k.determinant() / m.iter().product::<f64>();
        assert!((lam.iter().sum::<f64>() / trace - 1.0).abs() < 1e-12);
        assert!((lam.iter().product::<f64>() / det - 1.0).abs() < 1e-9);
    }
}

#[test]
fn lowest_mode_is_screw_torsion_and_bodies_are_named() {
    let (_, _, plant) = plant(1);
    let (_, ms) = modes(&plant, 16000.0).unwrap();
    // K1/J_eq gives ≈ 2.4 kHz, far below the axial and roller modes (docs/model.md §11).
    assert_eq!(ms[0].body, Body::ScrewTorsion, "{ms:?}");
    assert!(ms.iter().any(|m| m.body == Body::Roller(0)), "{ms:?}");
    for w in ms.windows(2) {
        assert!(w[0].frequency <= w[1].frequency, "ascending");
    }
}

#[test]
fn equilibrium_matches_the_quasi_static_compliance() {
    for rollers in [1, 5] {
        let (_, d, plant) = plant(rollers);
        for load in [1600.0, 16000.0] {
            let y = equilibrium(&plant, load).unwrap();
            let x_n = nut_displacement(&plant, &y, 0.0);
            let want = -static_compliance(&d, load);
            let rel = (x_n / want - 1.0).abs();
            assert!(
                rel < EQUILIBRIUM_RTOL,
                "N = {rollers}, {load} N: x_N {x_n:e} vs {want:e} ({rel:e})"
            );
            // And it is a rest state of the right-hand side: every acceleration vanishes to the
            // Newton tolerance (forces ~1e-12 of the load).
            let l = plant.layout;
            let mut dy = vec![0.0; l.len()];
            rhs(
                &plant,
                &Drive {
                    omega_in: 0.0,
                    load,
                    window: 0.0,
                },
                &y,
                &mut dy,
            );
            let f_tol = 1e-9 * load;
            assert!(
                (dy[1] / plant.inv_j_eq).abs() < f_tol * d.a,
                "torque residual {}",
                dy[1] / plant.inv_j_eq
            );
            assert!((dy[3] * d.m_s).abs() < f_tol, "screw axial residual");
            for i in 0..l.rollers {
                assert!((dy[l.v_r(i)] * d.m_r).abs() < f_tol, "roller {i} residual");
            }
            assert!((dy[l.v_n()] * d.m_n).abs() < f_tol, "nut residual");
        }
    }
}

#[test]
fn equilibrium_with_clearance_and_errors_balances_the_load() {
    // With clearance and machining errors the threads share unevenly, but the balances hold.
    let p = Params {
        clearance: 0.02e-3,
        error_sd: 0.73e-6,
        ..Params::default()
    };
    let d = Derived::new(&p).unwrap();
    let c = Clearances::drawn(&p, 3, 0);
    let plant = Plant::new(&p, &d, &c).unwrap();
    let load = 16000.0;
    let y = equilibrium(&plant, load).unwrap();
    let l = plant.layout;
    let mut dy = vec![0.0; l.len()];
    let aux = rhs(
        &plant,
        &Drive {
            omega_in: 0.0,
            load,
            window: 0.0,
        },
        &y,
        &mut dy,
    );
    assert!(
        (aux.force_rn + load).abs() < 1e-9 * load,
        "nut: Σ f_RN = {} vs −{load}",
        aux.force_rn
    );
    assert!(
        (aux.force_sr + load).abs() < 1e-9 * load,
        "rollers pass the load on: Σ f_SR = {}",
        aux.force_sr
    );
    // The nut moved further than without clearance: by about b on each interface.
    let x_n = nut_displacement(&plant, &y, 0.0);
    assert!(
        x_n < -static_compliance(&d, load) - 1.5 * p.clearance,
        "x_N {x_n:e}"
    );
    // Modes exist and are positive.
    let (_, ms) = modes(&plant, load).unwrap();
    assert_eq!(ms.len(), 5 + 3);
    assert!(ms.iter().all(|m| m.frequency > 0.0));
}
