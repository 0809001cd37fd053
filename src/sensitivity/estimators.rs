//! Sobol' index estimators on the outputs of a Saltelli design.
//!
//! - First order, Saltelli et al. (2010), Table 2 (b): `S1_i = mean(f(B)·(f(A_B^i) − f(A))) / V`.
//! - Total, Jansen (1999), Saltelli et al. (2010), Table 2 (f):
//!   `ST_i = mean((f(A) − f(A_B^i))²) / (2V)`.
//! - Second order, Saltelli (2002): `S2_ij = mean(f(B_A^i)·f(A_B^j) − f(A)·f(B)) / V − S1_i − S1_j`.
//!
//! `V` is the population variance of the 2N values `f(A) ∪ f(B)`. The outputs are first
//! centred and scaled by the mean and standard deviation of every evaluation used (all blocks),
//! as SALib does: the indices are ratios, so the scale cancels, and centring removes the
//! `f0·mean(f(A_B^i) − f(A))` term the first-order estimator otherwise carries at finite N.
//! These are the estimators SALib's `sobol.analyze` implements, so both give the same numbers
//! on the same outputs.

/// The outputs of one Saltelli design, per block, each of length N (base points).
#[derive(Debug, Clone, PartialEq)]
pub struct SobolOutputs {
    /// f(A).
    pub a: Vec<f64>,
    /// f(B).
    pub b: Vec<f64>,
    /// f(A_B^(i)), per factor i.
    pub ab: Vec<Vec<f64>>,
    /// f(B_A^(i)), per factor i (second-order designs only).
    pub ba: Option<Vec<Vec<f64>>>,
}

/// Point estimates of the indices.
#[derive(Debug, Clone, PartialEq)]
pub struct SobolIndices {
    /// First-order indices S1, per factor.
    pub s1: Vec<f64>,
    /// Total indices ST, per factor.
    pub st: Vec<f64>,
    /// Second-order indices S2[i][j] (i < j; other entries NaN), when the design has B_A.
    pub s2: Option<Vec<Vec<f64>>>,
}

impl SobolOutputs {
    /// Splits `y`, the outputs of whole base points in design row order (`k + 2` or `2k + 2`
    /// values per base point, see [`super::design`]), and normalises them (module docs).
    /// `y.len()` must be a multiple of the block length.
    pub fn from_rows(y: &[f64], k: usize, second_order: bool) -> SobolOutputs {
        let block = if second_order { 2 * k + 2 } else { k + 2 };
        assert!(
            y.len().is_multiple_of(block),
            "outputs are whole base points of {block}"
        );
        let n = y.len() / block;
        let mean = y.iter().sum::<f64>() / y.len() as f64;
        let var = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / y.len() as f64;
        let sd = if var > 0.0 { var.sqrt() } else { 1.0 };
        let z = |r: usize| (y[r] - mean) / sd;
        let col = |off: usize| (0..n).map(|j| z(j * block + off)).collect::<Vec<f64>>();
        SobolOutputs {
            a: col(0),
            b: col(block - 1),
            ab: (0..k).map(|i| col(1 + i)).collect(),
            ba: second_order.then(|| (0..k).map(|i| col(1 + k + i)).collect()),
        }
    }

    /// Number of base points.
    pub fn n(&self) -> usize {
        self.a.len()
    }

    /// Number of factors.
    pub fn k(&self) -> usize {
        self.ab.len()
    }

    /// The indices from the base points `pick` (repeats allowed: the bootstrap), or from all.
    pub fn indices(&self, pick: Option<&[usize]>) -> SobolIndices {
        let all: Vec<usize>;
        let pick = match pick {
            Some(p) => p,
            None => {
                all = (0..self.n()).collect();
                &all
            }
        };
        let m = pick.len() as f64;
        let mean_ab = |f: &dyn Fn(usize) -> f64| pick.iter().map(|&j| f(j)).sum::<f64>() / m;
        let mu = pick.iter().map(|&j| self.a[j] + self.b[j]).sum::<f64>() / (2.0 * m);
        let v = pick
            .iter()
            .map(|&j| (self.a[j] - mu).powi(2) + (self.b[j] - mu).powi(2))
            .sum::<f64>()
            / (2.0 * m);
        let k = self.k();
        if v <= 0.0 || !v.is_finite() {
            // A constant output: no variance to share out.
            return SobolIndices {
                s1: vec![0.0; k],
                st: vec![0.0; k],
                s2: self.ba.as_ref().map(|_| vec![vec![f64::NAN; k]; k]),
            };
        }
        let s1: Vec<f64> = (0..k)
            .map(|i| mean_ab(&|j| self.b[j] * (self.ab[i][j] - self.a[j])) / v)
            .collect();
        let st: Vec<f64> = (0..k)
            .map(|i| 0.5 * mean_ab(&|j| (self.a[j] - self.ab[i][j]).powi(2)) / v)
            .collect();
        let s2 = self.ba.as_ref().map(|ba| {
            let mut s2 = vec![vec![f64::NAN; k]; k];
            for i in 0..k {
                for jj in i + 1..k {
                    let vij = mean_ab(&|j| ba[i][j] * self.ab[jj][j] - self.a[j] * self.b[j]) / v;
                    s2[i][jj] = vij - s1[i] - s1[jj];
                }
            }
            s2
        });
        SobolIndices { s1, st, s2 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensitivity::design::{Design, Method};
    use std::f64::consts::PI;

    /// A factor's share is recovered to this at N = 2^13: the tolerance; the
    /// estimators' standard error there is about 0.005 for Ishigami.
    const SHARE_TOL: f64 = 0.02;

    fn design(k: usize, n: u64, second_order: bool) -> Design {
        let names = (0..k).map(|i| format!("x{i}")).collect();
        Design::new(
            Method::Sobol {
                samples: n,
                second_order,
            },
            names,
            2026,
        )
        .unwrap()
    }

    fn outputs(d: &Design, f: impl Fn(&[f64]) -> f64, so: bool) -> SobolOutputs {
        let y: Vec<f64> = (0..d.rows()).map(|r| f(&d.unit(r))).collect();
        SobolOutputs::from_rows(&y, d.k(), so)
    }

    #[test]
    fn linear_additive_shares() {
        // y = Σ c_i x_i with x_i uniform: S1_i = ST_i = c_i² / Σ c_j².
        let c = [1.0, 2.0, 3.0, 0.0];
        let d = design(4, 1 << 12, false);
        let o = outputs(&d, |u| u.iter().zip(&c).map(|(x, c)| c * x).sum(), false);
        let s = o.indices(None);
        let total: f64 = c.iter().map(|c| c * c).sum();
        for (i, ci) in c.iter().enumerate() {
            let share = ci * ci / total;
            assert!((s.s1[i] - share).abs() < SHARE_TOL, "S1[{i}] = {}", s.s1[i]);
            assert!((s.st[i] - share).abs() < SHARE_TOL, "ST[{i}] = {}", s.st[i]);
        }
        // An inert factor cancels row by row in both estimators.
        assert_eq!(s.s1[3], 0.0);
        assert_eq!(s.st[3], 0.0);
    }

    #[test]
    fn second_order_of_a_product() {
        // y = x0·x1 + x2 on [0,1]³: V = 7/144 + 1/12, V0 = V1 = 1/48, V01 = 1/144, V2 = 1/12.
        let d = design(3, 1 << 12, true);
        let o = outputs(&d, |u| u[0] * u[1] + u[2], true);
        let s = o.indices(None);
        let v = 7.0 / 144.0 + 1.0 / 12.0;
        assert!((s.s1[0] - 1.0 / 48.0 / v).abs() < SHARE_TOL);
        assert!((s.s1[2] - 1.0 / 12.0 / v).abs() < SHARE_TOL);
        let s2 = s.s2.unwrap();
        assert!(
            (s2[0][1] - 1.0 / 144.0 / v).abs() < SHARE_TOL,
            "{}",
            s2[0][1]
        );
        assert!(s2[0][2].abs() < SHARE_TOL);
    }

    #[test]
    fn ishigami_direct() {
        let d = design(3, 1 << 13, false);
        let f = |u: &[f64]| {
            let x: Vec<f64> = u.iter().map(|u| -PI + 2.0 * PI * u).collect();
            x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin()
        };
        let s = outputs(&d, f, false).indices(None);
        for (got, want) in s.s1.iter().zip([0.314, 0.442, 0.0]) {
            assert!((got - want).abs() < SHARE_TOL, "S1 {got} vs {want}");
        }
        for (got, want) in s.st.iter().zip([0.558, 0.442, 0.244]) {
            assert!((got - want).abs() < SHARE_TOL, "ST {got} vs {want}");
        }
    }
}
