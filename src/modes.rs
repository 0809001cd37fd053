//! Static equilibrium under a constant load and the undamped natural modes about it.
//!
//! At rest (all velocities zero, ω_in = 0, bristles relaxed) only the elastic parts of the flank
//! laws act. The unknowns are φ, x_S, the screw–roller approaches y_i = z_SR,i and the common
//! sum w = z_SR,i + z_RN,i (the same for every roller: both approaches of a roller add up to
//! x_N − x_S − a θ_S). Newton's method with nalgebra's LU solves the N + 3 force balances.

use crate::error::{PrsmError, Result};
use crate::model::Plant;
use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// Newton stops when the largest force residual falls below this fraction of the load.
const NEWTON_FTOL: f64 = 1e-12;
/// Newton iterations before giving up.
const NEWTON_MAX_ITER: usize = 100;

/// Elastic interface force Σ_j K((z − c_j)₊^{3/2} − (−z − c_j)₊^{3/2}) and its slope dF/dz.
fn elastic(k: f64, z: f64, clearances: &[f64]) -> (f64, f64) {
    let mut f = 0.0;
    let mut df = 0.0;
    for &c in clearances {
        let dp = z - c;
        if dp > 0.0 {
            f += k * dp * dp.sqrt();
            df += 1.5 * k * dp.sqrt();
        }
        let dm = -z - c;
        if dm > 0.0 {
            f -= k * dm * dm.sqrt();
            df += 1.5 * k * dm.sqrt();
        }
    }
    (f, df)
}

/// Residuals and Jacobian of the static balances at u = (φ, x_S, y_1..y_N, w).
fn balances(p: &Plant<f64>, load: f64, u: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let n = p.layout.rollers;
    let dim = n + 3;
    let (phi, x_s, w) = (u[0], u[1], u[n + 2]);
    let mut r = DVector::zeros(dim);
    let mut j = DMatrix::zeros(dim, dim);
    let mut sum_sr = 0.0;
    let mut sum_rn = 0.0;
    for i in 0..n {
        let y = u[2 + i];
        let (f_sr, k_sr) = elastic(p.k_sr, y, p.clearances_of(0, i));
        let (f_rn, k_rn) = elastic(p.k_rn, w - y, p.clearances_of(1, i));
        sum_sr += f_sr;
        sum_rn += f_rn;
        // torque: K1 φ + a Σ f_SR
        j[(0, 2 + i)] = p.a * k_sr;
        // screw axial: Σ f_SR − K2 x_S
        j[(1, 2 + i)] = k_sr;
        // roller i: −f_SR,i + f_RN,i
        r[2 + i] = -f_sr + f_rn;
        j[(2 + i, 2 + i)] = -k_sr - k_rn;
        j[(2 + i, n + 2)] = k_rn;
        // nut: −Σ f_RN − F_a
        j[(n + 2, 2 + i)] = k_rn;
        j[(n + 2, n + 2)] -= k_rn;
    }
    r[0] = p.k1 * phi + p.a * sum_sr;
    j[(0, 0)] = p.k1;
    r[1] = sum_sr - p.k2 * x_s;
    j[(1, 1)] = -p.k2;
    r[n + 2] = -sum_rn - load;
    (r, j)
}

/// The equilibrium unknowns u = (φ, x_S, y_1..y_N, w) under `load` (N, towards −x).
pub fn equilibrium_unknowns(p: &Plant<f64>, load: f64) -> Result<DVector<f64>> {
    let n = p.layout.rollers;
    let dim = n + 3;
    if load == 0.0 {
        return Ok(DVector::zeros(dim));
    }
    // Start from an even load share: every thread carries |F|/(N n) beyond the mean clearance.
    let sign = load.signum();
    let per_thread = load.abs() / (n * p.threads) as f64;
    let mean = |k: usize, i: usize| p.clearances_of(k, i).iter().sum::<f64>() / p.threads as f64;
    let mut u = DVector::zeros(dim);
    u[0] = p.a * load / p.k1;
    u[1] = -load / p.k2;
    let mut w = 0.0;
    for i in 0..n {
        let y = -sign * (mean(0, i).max(0.0) + (per_thread / p.k_sr).powf(2.0 / 3.0));
        let zr = -sign * (mean(1, i).max(0.0) + (per_thread / p.k_rn).powf(2.0 / 3.0));
        u[2 + i] = y;
        w += (y + zr) / n as f64;
    }
    u[n + 2] = w;
    let scale = load.abs();
    let norm = |r: &DVector<f64>| r.amax();
    let (mut r, mut jac) = balances(p, load, &u);
    for _ in 0..NEWTON_MAX_ITER {
        if norm(&r) <= NEWTON_FTOL * scale {
            return Ok(u);
        }
        let step = jac.clone().lu().solve(&(-&r)).ok_or_else(|| {
            PrsmError::invalid(
                "speed.load",
                "static equilibrium: singular stiffness (an interface carries no thread)",
                load,
            )
        })?;
        // Backtracking keeps Newton from jumping across the clearance into the open region.
        let mut lambda = 1.0;
        loop {
            let trial = &u + lambda * &step;
            let (rt, jt) = balances(p, load, &trial);
            if norm(&rt) < norm(&r) || lambda < 1e-6 {
                u = trial;
                r = rt;
                jac = jt;
                break;
            }
            lambda *= 0.5;
        }
    }
    if norm(&r) <= 1e-9 * scale {
        return Ok(u);
    }
    Err(PrsmError::invalid(
        "speed.load",
        "static equilibrium did not converge",
        load,
    ))
}

/// The equilibrium as a full state vector (velocities, bristles and bookkeeping zero).
pub fn equilibrium(p: &Plant<f64>, load: f64) -> Result<Vec<f64>> {
    let n = p.layout.rollers;
    let u = equilibrium_unknowns(p, load)?;
    let l = p.layout;
    let mut y = vec![0.0; l.len()];
    y[0] = u[0];
    y[2] = u[1];
    for i in 0..n {
        y[l.z_sr(i)] = u[2 + i];
        y[l.z_rn(i)] = u[n + 2] - u[2 + i];
    }
    Ok(y)
}

/// The body a mode's kinetic energy mostly sits in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// Screw rotation (torsion through K1).
    ScrewTorsion,
    /// Screw axial motion (K2).
    ScrewAxial,
    /// Roller i (from 0).
    Roller(usize),
    /// Nut.
    Nut,
}

impl std::fmt::Display for Body {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Body::ScrewTorsion => write!(f, "screw torsion"),
            Body::ScrewAxial => write!(f, "screw axial"),
            Body::Roller(i) => write!(f, "roller {i}"),
            Body::Nut => write!(f, "nut"),
        }
    }
}

/// One undamped mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Natural frequency, Hz.
    pub frequency: f64,
    /// Body holding the largest share of the mode's kinetic energy.
    pub body: Body,
    /// That share, 0–1.
    pub share: f64,
}

/// Mass and stiffness matrices about the equilibrium state `y`, in the coordinates
/// q = (θ_S, x_S, x_R,1..x_R,N, x_N) with θ_in held.
pub fn linearise(p: &Plant<f64>, y: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
    let l = p.layout;
    let n = l.rollers;
    let dim = n + 3;
    let mut m = DVector::zeros(dim);
    m[0] = p.j_eq;
    m[1] = p.m_s;
    for i in 0..n {
        m[2 + i] = p.m_r;
    }
    m[n + 2] = p.m_n;
    let mut k = DMatrix::zeros(dim, dim);
    k[(0, 0)] = p.k1;
    k[(1, 1)] = p.k2;
    for i in 0..n {
        let (_, k_sr) = elastic(p.k_sr, y[l.z_sr(i)], p.clearances_of(0, i));
        let (_, k_rn) = elastic(p.k_rn, y[l.z_rn(i)], p.clearances_of(1, i));
        // z_SR,i = x_R,i − x_S − a θ_S
        let mut b = DVector::zeros(dim);
        b[0] = -p.a;
        b[1] = -1.0;
        b[2 + i] = 1.0;
        k += k_sr * &b * b.transpose();
        // z_RN,i = x_N − x_R,i
        let mut e = DVector::zeros(dim);
        e[2 + i] = -1.0;
        e[n + 2] = 1.0;
        k += k_rn * &e * e.transpose();
    }
    (m, k)
}

/// Undamped natural modes about the static equilibrium under `load`, ascending in frequency:
/// the eigenproblem of M^{-1/2} K M^{-1/2}.
pub fn modes(p: &Plant<f64>, load: f64) -> Result<(Vec<f64>, Vec<Mode>)> {
    let y = equilibrium(p, load)?;
    let (m, k) = linearise(p, &y);
    let n = p.layout.rollers;
    let inv_sqrt = m.map(|v| 1.0 / v.sqrt());
    let a = DMatrix::from_fn(k.nrows(), k.ncols(), |i, j| {
        inv_sqrt[i] * k[(i, j)] * inv_sqrt[j]
    });
    let eig = SymmetricEigen::new(a);
    let mut out: Vec<Mode> = (0..eig.eigenvalues.len())
        .map(|c| {
            let v = eig.eigenvectors.column(c);
            let (idx, share) = v
                .iter()
                .enumerate()
                .map(|(i, x)| (i, x * x))
                .fold((0, -1.0), |b, x| if x.1 > b.1 { x } else { b });
            let body = match idx {
                0 => Body::ScrewTorsion,
                1 => Body::ScrewAxial,
                i if i == n + 2 => Body::Nut,
                i => Body::Roller(i - 2),
            };
            Mode {
                frequency: eig.eigenvalues[c].max(0.0).sqrt() / (2.0 * std::f64::consts::PI),
                body,
                share: share / v.norm_squared(),
            }
        })
        .collect();
    out.sort_by(|a, b| a.frequency.total_cmp(&b.frequency));
    Ok((y, out))
}
