//! Morris elementary-effect statistics.
//!
//! The elementary effect of factor i on trajectory t is `EE = (f(x + Δ_i) − f(x)) / Δ_i`, the
//! output change per unit of the factor's probability scale (each factor spans [0, 1] there, so
//! the effects compare across factors whatever their units). Over the r trajectories:
//! `μ = mean EE`, `μ* = mean |EE|` (Campolongo et al. 2007), `σ = sd EE` (n − 1 in the
//! denominator, as SALib).

use super::design::Design;

/// Elementary effects of one Morris run: `ee[t][i]`, trajectory t, factor i.
#[derive(Debug, Clone, PartialEq)]
pub struct Effects {
    /// Per trajectory, per factor.
    pub ee: Vec<Vec<f64>>,
}

/// μ, μ* and σ of one factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MorrisStats {
    /// Mean elementary effect (signed; effects of opposite sign cancel in it).
    pub mu: f64,
    /// Mean absolute elementary effect: the importance measure.
    pub mu_star: f64,
    /// Standard deviation of the effects: non-linearity or interactions.
    pub sigma: f64,
}

impl Effects {
    /// The effects of the trajectories `trajectories` (indices into the design), whose outputs
    /// `y[t]` are the k + 1 values of trajectory `trajectories[t]` in row order.
    pub fn new(design: &Design, trajectories: &[u64], y: &[Vec<f64>]) -> Effects {
        let ee = trajectories
            .iter()
            .zip(y)
            .map(|(&t, yt)| {
                let tr = design.trajectory(t);
                let mut e = vec![0.0; design.k()];
                for (s, &i) in tr.order.iter().enumerate() {
                    e[i] = (yt[s + 1] - yt[s]) / tr.step[i];
                }
                e
            })
            .collect();
        Effects { ee }
    }

    /// The statistics over the trajectories `pick` (repeats allowed), or over all.
    pub fn stats(&self, pick: Option<&[usize]>) -> Vec<MorrisStats> {
        let all: Vec<usize>;
        let pick = match pick {
            Some(p) => p,
            None => {
                all = (0..self.ee.len()).collect();
                &all
            }
        };
        let k = self.ee.first().map_or(0, Vec::len);
        let m = pick.len() as f64;
        (0..k)
            .map(|i| {
                let mu = pick.iter().map(|&t| self.ee[t][i]).sum::<f64>() / m;
                let mu_star = pick.iter().map(|&t| self.ee[t][i].abs()).sum::<f64>() / m;
                let var = pick
                    .iter()
                    .map(|&t| (self.ee[t][i] - mu).powi(2))
                    .sum::<f64>()
                    / (m - 1.0);
                MorrisStats {
                    mu,
                    mu_star,
                    sigma: var.sqrt(),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensitivity::design::Method;

    #[test]
    fn linear_effects_are_the_slopes() {
        // y = Σ c_i u_i: every elementary effect of factor i is c_i exactly, so μ = μ* = |c_i|
        // (signs aside) and σ = 0; the inert factor's effects are 0.
        let c = [2.0, -1.0, 0.0];
        let d = Design::new(
            Method::Morris {
                trajectories: 10,
                levels: 4,
            },
            vec!["a".into(), "b".into(), "c".into()],
            5,
        )
        .unwrap();
        let ts: Vec<u64> = (0..10).collect();
        let y: Vec<Vec<f64>> = ts
            .iter()
            .map(|t| {
                (0..4)
                    .map(|s| {
                        let u = d.unit(t * 4 + s);
                        u.iter().zip(&c).map(|(u, c)| u * c).sum()
                    })
                    .collect()
            })
            .collect();
        let st = Effects::new(&d, &ts, &y).stats(None);
        // Sums of a few level values: exact to rounding.
        const EXACT: f64 = 1e-12;
        for (s, c) in st.iter().zip(c) {
            assert!((s.mu - c).abs() < EXACT);
            assert!((s.mu_star - c.abs()).abs() < EXACT);
            assert!(s.sigma < EXACT);
        }
    }
}
