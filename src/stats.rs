//! Statistics across instances, in f64 on the CPU (docs/model.md §9): per-cell summaries, the
//! turning point of a K_d(f) curve, and paired ratios.
//!
//! Definitions (so the numbers can be checked by hand):
//! - `std` is the sample standard deviation (divisor n − 1); NaN for n < 2.
//! - quantiles interpolate linearly between order statistics: q(p) = x₍⌊h⌋₎ + (h − ⌊h⌋)(x₍⌊h⌋+1₎ − x₍⌊h⌋₎)
//!   with h = (n − 1) p on the sorted sample x₍₀₎ ≤ … ≤ x₍ₙ₋₁₎ (Hyndman–Fan type 7, numpy's default).
//! - the 95 % confidence interval of the mean is mean ± t₀.₉₇₅,ₙ₋₁ · std / √n (Student t); NaN for n < 2.

use serde::Serialize;

/// Statuses whose values enter the statistics: a run's status by its name in instances.csv.
pub fn counts_in_statistics(status: &str) -> bool {
    status == "ok" || status == "step_limited"
}

/// Summary of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Number of finite values used.
    pub n: u64,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// 5 % quantile.
    pub p05: f64,
    /// Median.
    pub p50: f64,
    /// 95 % quantile.
    pub p95: f64,
    /// Lower end of the 95 % confidence interval of the mean.
    pub ci95_lo: f64,
    /// Upper end of the 95 % confidence interval of the mean.
    pub ci95_hi: f64,
}

impl Summary {
    /// Names of the fields after `n`, in CSV order.
    pub const FIELDS: [&'static str; 9] = [
        "mean", "std", "min", "max", "p05", "p50", "p95", "ci95_lo", "ci95_hi",
    ];

    /// The fields after `n`, in [`Summary::FIELDS`] order.
    pub fn values(&self) -> [f64; 9] {
        [
            self.mean,
            self.std,
            self.min,
            self.max,
            self.p05,
            self.p50,
            self.p95,
            self.ci95_lo,
            self.ci95_hi,
        ]
    }
}

/// Summarises the finite values of `values` (non-finite ones are skipped; the slice is sorted
/// in place). An empty sample gives n = 0 and NaN everywhere.
pub fn summarize(values: &mut Vec<f64>) -> Summary {
    values.retain(|v| v.is_finite());
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        let nan = f64::NAN;
        return Summary {
            n: 0,
            mean: nan,
            std: nan,
            min: nan,
            max: nan,
            p05: nan,
            p50: nan,
            p95: nan,
            ci95_lo: nan,
            ci95_hi: nan,
        };
    }
    let mean = (compensated_sum(values.iter().copied()) / n as f64).clamp(values[0], values[n - 1]);
    let (std, half) = if n >= 2 {
        let ss = compensated_sum(values.iter().map(|v| (v - mean) * (v - mean)));
        let std = (ss / (n - 1) as f64).sqrt();
        (std, student_t_975(n as u64 - 1) * std / (n as f64).sqrt())
    } else {
        (f64::NAN, f64::NAN)
    };
    Summary {
        n: n as u64,
        mean,
        std,
        min: values[0],
        max: values[n - 1],
        p05: quantile_sorted(values, 0.05),
        p50: quantile_sorted(values, 0.50),
        p95: quantile_sorted(values, 0.95),
        ci95_lo: mean - half,
        ci95_hi: mean + half,
    }
}

/// Σ values with Neumaier's compensation: the mean of many equal values is that value.
pub fn compensated_sum(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut c) = (0.0f64, 0.0f64);
    for v in values {
        let t = sum + v;
        c += if sum.abs() >= v.abs() {
            (sum - t) + v
        } else {
            (v - t) + sum
        };
        sum = t;
    }
    sum + c
}

/// Quantile `p` of a sorted, non-empty sample (type 7, see the module docs).
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// t₀.₉₇₅ for 1 … 30 degrees of freedom (standard tables, 9 significant digits).
const T975: [f64; 30] = [
    12.706_204_7,
    4.302_652_73,
    3.182_446_31,
    2.776_445_11,
    2.570_581_84,
    2.446_911_85,
    2.364_624_25,
    2.306_004_13,
    2.262_157_16,
    2.228_138_85,
    2.200_985_16,
    2.178_812_83,
    2.160_368_66,
    2.144_786_69,
    2.131_449_55,
    2.119_905_30,
    2.109_815_58,
    2.100_922_04,
    2.093_024_05,
    2.085_963_45,
    2.079_613_84,
    2.073_873_07,
    2.068_657_61,
    2.063_898_56,
    2.059_538_55,
    2.055_529_44,
    2.051_830_52,
    2.048_407_14,
    2.045_229_64,
    2.042_272_46,
];

/// The 97.5 % quantile of Student's t with `df` degrees of freedom: tabulated up to 30, above
/// that the Cornish–Fisher expansion in 1/ν to fourth order (error below 1e-7 for ν > 30).
pub fn student_t_975(df: u64) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T975[df as usize - 1],
        _ => {
            let z: f64 = 1.959_963_984_540_054;
            let v = df as f64;
            let (z3, z5, z7, z9) = (z.powi(3), z.powi(5), z.powi(7), z.powi(9));
            z + (z3 + z) / (4.0 * v)
                + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * v * v)
                + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * v.powi(3))
                + (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z)
                    / (92160.0 * v.powi(4))
        }
    }
}

/// Which extremum a turning point is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Extremum {
    /// A minimum (the resonance dip of K_d).
    Min,
    /// A maximum.
    Max,
}

impl Extremum {
    /// Name as in CSV.
    pub fn name(self) -> &'static str {
        match self {
            Extremum::Min => "min",
            Extremum::Max => "max",
        }
    }
}

/// The turning point of a curve y(f).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TurningPoint {
    /// Minimum or maximum.
    pub kind: Extremum,
    /// Index of the extreme sample in frequency order.
    pub index: usize,
    /// Frequency of the refined extremum (the parabola's vertex in log f), Hz.
    pub frequency: f64,
    /// Curve value at the extreme sample. Only the frequency is refined: through a sharp
    /// resonance dip the parabola's vertex value overshoots the data, even below zero.
    pub value: f64,
}

/// Vertex (x, y) of the parabola through three points with distinct x.
pub fn parabola_vertex(x: [f64; 3], y: [f64; 3]) -> Option<(f64, f64)> {
    let d = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2]);
    if d == 0.0 {
        return None;
    }
    let a = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / d;
    let b =
        (x[2] * x[2] * (y[0] - y[1]) + x[1] * x[1] * (y[2] - y[0]) + x[0] * x[0] * (y[1] - y[2]))
            / d;
    let c = (x[1] * x[2] * (x[1] - x[2]) * y[0]
        + x[2] * x[0] * (x[2] - x[0]) * y[1]
        + x[0] * x[1] * (x[0] - x[1]) * y[2])
        / d;
    if a == 0.0 || !a.is_finite() {
        return None;
    }
    let xv = -b / (2.0 * a);
    Some((xv, c - b * b / (4.0 * a)))
}

/// The finite points of y(f) with f > 0, sorted by f: what [`turning_point`] and
/// [`curve_shape`] look at.
fn curve_points(frequency: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = frequency
        .iter()
        .zip(y)
        .filter(|(f, v)| f.is_finite() && **f > 0.0 && v.is_finite())
        .map(|(f, v)| (*f, *v))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts
}

/// Turning point of y(f) (docs/model.md §9): the interior minimum of the curve when it has one (the
/// resonance dip of the dynamic stiffness), else its interior maximum; refined by the parabola
/// through the extreme sample and its two neighbours in log f. `None` for a monotonic curve
/// (the extremum sits at an end) or fewer than 3 finite points. Points need not be sorted.
pub fn turning_point(frequency: &[f64], y: &[f64]) -> Option<TurningPoint> {
    let pts = curve_points(frequency, y);
    if pts.len() < 3 {
        return None;
    }
    let last = pts.len() - 1;
    let argext = |better: fn(f64, f64) -> bool| {
        let mut best = 0;
        for i in 1..pts.len() {
            if better(pts[i].1, pts[best].1) {
                best = i;
            }
        }
        best
    };
    let candidates = [
        (Extremum::Min, argext(|a, b| a < b)),
        (Extremum::Max, argext(|a, b| a > b)),
    ];
    let (kind, i) = candidates.into_iter().find(|(_, i)| *i > 0 && *i < last)?;
    let x = [pts[i - 1].0.ln(), pts[i].0.ln(), pts[i + 1].0.ln()];
    let yy = [pts[i - 1].1, pts[i].1, pts[i + 1].1];
    let (xv, _) = parabola_vertex(x, yy).unwrap_or((x[1], yy[1]));
    Some(TurningPoint {
        kind,
        index: i,
        frequency: xv.exp(),
        value: yy[1],
    })
}

/// The shape of a curve y(f) that has no turning point, as a person reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurveShape {
    /// Fewer than 3 finite points: no shape to speak of.
    TooFewPoints,
    /// Every step up (or level).
    Rising,
    /// Every step down (or level).
    Falling,
    /// Every point equal.
    Flat,
    /// Up and down, with both its minimum and its maximum at the ends of the range.
    ExtremaAtEnds,
}

impl CurveShape {
    /// As printed in the `stats` table.
    pub fn text(self) -> &'static str {
        match self {
            CurveShape::TooFewPoints => "none (fewer than 3 frequencies)",
            CurveShape::Rising => "none (rising throughout)",
            CurveShape::Falling => "none (falling throughout)",
            CurveShape::Flat => "none (flat)",
            CurveShape::ExtremaAtEnds => {
                "none (not monotonic, but its minimum and maximum are at the ends of the range)"
            }
        }
    }
}

/// The shape of y(f) over the finite points with f > 0 (the points [`turning_point`] uses).
pub fn curve_shape(frequency: &[f64], y: &[f64]) -> CurveShape {
    let pts = curve_points(frequency, y);
    if pts.len() < 3 {
        return CurveShape::TooFewPoints;
    }
    let up = pts.windows(2).all(|w| w[1].1 >= w[0].1);
    let down = pts.windows(2).all(|w| w[1].1 <= w[0].1);
    match (up, down) {
        (true, true) => CurveShape::Flat,
        (true, false) => CurveShape::Rising,
        (false, true) => CurveShape::Falling,
        (false, false) => CurveShape::ExtremaAtEnds,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_table_meets_expansion() {
        // The expansion at ν = 30 must agree with the table to 1e-6 (continuity at the switch).
        let v: f64 = 30.0;
        let z: f64 = 1.959_963_984_540_054;
        let (z3, z5, z7, z9) = (z.powi(3), z.powi(5), z.powi(7), z.powi(9));
        let t = z
            + (z3 + z) / (4.0 * v)
            + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * v * v)
            + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * v.powi(3))
            + (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z)
                / (92160.0 * v.powi(4));
        assert!((t - T975[29]).abs() < 1e-6, "{t}");
        assert!((student_t_975(1000) - 1.962_339_35).abs() < 1e-6);
    }
}
