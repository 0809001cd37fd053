//! Bootstrap confidence intervals: resample the independent units (Sobol' base points, Morris
//! trajectories) with replacement, recompute the statistic, read the spread.
//!
//! Each interval is reported two ways: the percentile interval (the 2.5 % and 97.5 % quantiles
//! of the resampled statistic) and SALib's half-width `z_{0.975} · sd` of the resamples (`conf`),
//! so a prsm table reads like a SALib one. The resamples come from a ChaCha8 generator seeded by
//! (run seed, cell, metric): the same run always gives the same intervals.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Resamples per interval unless asked otherwise (SALib's default is 100 for Sobol' and 1000
/// for Morris; 1000 puts the 2.5 % quantile between the 25th and 26th order statistic).
pub const DEFAULT_RESAMPLES: usize = 1000;
/// Confidence level of the intervals.
pub const CONFIDENCE: f64 = 0.95;
/// z_{0.975}: the normal quantile of the two-sided 95 % level.
const Z95: f64 = 1.959_963_984_540_054;

/// A bootstrap interval of one statistic.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// 2.5 % quantile of the resampled statistic.
    pub lo: f64,
    /// 97.5 % quantile.
    pub hi: f64,
    /// `z_{0.975}` times the standard deviation of the resamples (SALib's `*_conf`).
    pub conf: f64,
}

impl Interval {
    /// No interval (fewer than two units, or no resamples asked for).
    pub const NONE: Interval = Interval {
        lo: f64::NAN,
        hi: f64::NAN,
        conf: f64::NAN,
    };
}

/// Intervals of the `m` statistics `stat` computes from a pick of the `n` units, over
/// `resamples` resamples drawn from `seed`. Non-finite resampled values are left out.
pub fn intervals(
    n: usize,
    m: usize,
    resamples: usize,
    seed: u64,
    stat: impl Fn(&[usize]) -> Vec<f64>,
) -> Vec<Interval> {
    if n < 2 || resamples < 2 {
        return vec![Interval::NONE; m];
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut values: Vec<Vec<f64>> = vec![Vec::with_capacity(resamples); m];
    let mut pick = vec![0usize; n];
    for _ in 0..resamples {
        for p in pick.iter_mut() {
            *p = rng.random_range(0..n);
        }
        for (v, x) in values.iter_mut().zip(stat(&pick)) {
            if x.is_finite() {
                v.push(x);
            }
        }
    }
    values.into_iter().map(summarize).collect()
}

fn summarize(mut v: Vec<f64>) -> Interval {
    if v.len() < 2 {
        return Interval::NONE;
    }
    v.sort_by(f64::total_cmp);
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    Interval {
        lo: quantile(&v, (1.0 - CONFIDENCE) / 2.0),
        hi: quantile(&v, 1.0 - (1.0 - CONFIDENCE) / 2.0),
        conf: Z95 * var.sqrt(),
    }
}

/// Linear-interpolation quantile of sorted values (NumPy's default).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos.fract());
    if i + 1 < sorted.len() {
        sorted[i] + f * (sorted[i + 1] - sorted[i])
    } else {
        sorted[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_interval_covers_and_is_reproducible() {
        // The mean of 0..100: the bootstrap sd is about sd/√n = 2.9, so conf ≈ 5.7.
        let x: Vec<f64> = (0..100).map(f64::from).collect();
        let mean = |p: &[usize]| vec![p.iter().map(|&i| x[i]).sum::<f64>() / p.len() as f64];
        let a = intervals(100, 1, 500, 9, mean);
        let b = intervals(100, 1, 500, 9, mean);
        assert_eq!(a, b);
        assert!(a[0].lo < 49.5 && a[0].hi > 49.5);
        // Within 20 %: 500 resamples estimate an sd to about 3 %.
        const CONF_TOL: f64 = 0.2;
        let want = Z95 * (833.25f64 / 100.0).sqrt();
        assert!((a[0].conf / want - 1.0).abs() < CONF_TOL, "{}", a[0].conf);
    }
}
