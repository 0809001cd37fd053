//! The sampling designs of the sensitivity modes: Saltelli (2010) for Sobol' indices and Morris
//! (1991) trajectories for elementary effects.
//!
//! A design lives in the unit hypercube: row `r` of a cell is a probability per factor, which
//! the sweep maps through each axis's distribution (its quantile), or into a machining-error
//! draw for the `error_pattern` factor. Every coordinate is a pure function of (seed, row), so
//! an instance is rebuilt from its id alone and shards and merges work as for every other mode.
//!
//! # Sobol' (Saltelli 2010)
//!
//! Base point `j` (0 ≤ j < N) has the rows `j·B .. (j+1)·B` with `B = k + 2` (or `2k + 2` with
//! `second_order = true`), in the order SALib uses: `A_j`, `A_B^(1)_j … A_B^(k)_j`,
//! [`B_A^(1)_j … B_A^(k)_j`], `B_j`. `A` and `B` are the first and second `k` dimensions of one
//! Owen-scrambled Sobol' sequence of `2k` dimensions ([`sobol_burley`], seeded by the spec's
//! seed); `A_B^(i)` is `A` with column `i` from `B`, `B_A^(i)` is `B` with column `i` from `A`.
//!
//! # Morris
//!
//! Trajectory `t` (0 ≤ t < r) has the rows `t·(k+1) .. (t+1)·(k+1)`: a start on the `p`-level
//! grid `{0, 1/(p−1), …, 1}`, then one factor at a time (in a random order) moved by
//! `Δ = p / (2(p−1))`, up or down. Start, order and directions come from a generator keyed by
//! (seed, t).

use crate::error::{PrsmError, Result};
use crate::hash::{fnv1a, splitmix};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Name of the machining-error pattern factor (docs/model.md §10).
pub const ERROR_PATTERN: &str = "error_pattern";
/// Name of the optional dummy factor, which no instance reads.
pub const DUMMY: &str = "dummy";
/// Most base points of a Sobol' design (the scrambled sequence's length).
pub const MAX_SOBOL_SAMPLES: u64 = 1 << 16;
/// Most factors of a Sobol' design (A and B take 2k of the sequence's 256 dimensions).
pub const MAX_SOBOL_FACTORS: usize = (sobol_burley::NUM_DIMENSIONS / 2) as usize;
/// Distinct machining-error patterns the `error_pattern` factor maps its probability onto: the
/// resolution of the Sobol' coordinates (24 bits), so every coordinate is its own pattern.
pub const PATTERN_DRAWS: u64 = 1 << 24;
/// Most Morris levels (the grid gets no finer use past this).
pub const MAX_MORRIS_LEVELS: u64 = 1000;

const MORRIS_TAG: u64 = 0x7072_736d_6d6f_7272; // "prsmmorr"
const SOBOL_TAG: u64 = 0x7072_736d_736f_626c; // "prsmsobl"

/// The sensitivity method and its sample size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Saltelli's design for Sobol' indices.
    Sobol {
        /// Base points N.
        samples: u64,
        /// Whether the `B_A^(i)` blocks (for second-order indices) are in the design.
        second_order: bool,
    },
    /// Morris trajectories for elementary effects.
    Morris {
        /// Trajectories r.
        trajectories: u64,
        /// Grid levels p (even).
        levels: u64,
    },
}

/// Which matrix of Saltelli's design a Sobol' row belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Block {
    /// `A`.
    A,
    /// `B`.
    B,
    /// `A_B^(i)`: A with column i from B.
    AB(usize),
    /// `B_A^(i)`: B with column i from A.
    BA(usize),
}

/// One Morris trajectory: where it starts and how it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Start probabilities, per factor.
    pub start: Vec<f64>,
    /// Factor moved at step s (row s + 1 of the trajectory).
    pub order: Vec<usize>,
    /// Signed move of each factor, ±Δ.
    pub step: Vec<f64>,
}

/// A design over named factors.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Method and size.
    pub method: Method,
    /// Factor names, in design column order: the random axes, then `error_pattern`, `dummy`.
    pub factors: Vec<String>,
    seed: u64,
    sobol_seed: u32,
}

impl Design {
    /// A design for `factors`, checked: at least one factor, sizes in range.
    pub fn new(method: Method, factors: Vec<String>, seed: u64) -> Result<Design> {
        let k = factors.len();
        if k == 0 {
            return Err(PrsmError::invalid(
                "sweep.axes",
                "a sensitivity mode needs at least one factor: a uniform, normal, lognormal or \
                 loguniform axis, or error_pattern = true",
                "(none)",
            ));
        }
        match method {
            Method::Sobol { samples, .. } => {
                if !(1..=MAX_SOBOL_SAMPLES).contains(&samples) {
                    return Err(PrsmError::invalid(
                        "sweep.samples",
                        format!("must be in 1..={MAX_SOBOL_SAMPLES} for mode = \"sobol\" (a power of two keeps the Sobol' points balanced)"),
                        samples,
                    ));
                }
                if k > MAX_SOBOL_FACTORS {
                    return Err(PrsmError::invalid(
                        "sweep.axes",
                        format!("mode = \"sobol\" takes at most {MAX_SOBOL_FACTORS} factors"),
                        k,
                    ));
                }
            }
            Method::Morris {
                trajectories,
                levels,
            } => {
                if trajectories < 2 {
                    return Err(PrsmError::invalid(
                        "sweep.trajectories",
                        "must be >= 2 (σ needs two elementary effects per factor)",
                        trajectories,
                    ));
                }
                if levels < 2 || levels % 2 != 0 || levels > MAX_MORRIS_LEVELS {
                    return Err(PrsmError::invalid(
                        "sweep.levels",
                        format!("must be an even number in 2..={MAX_MORRIS_LEVELS}"),
                        levels,
                    ));
                }
            }
        }
        let sobol_seed = (splitmix(seed ^ SOBOL_TAG) >> 32) as u32;
        let d = Design {
            method,
            factors,
            seed,
            sobol_seed,
        };
        d.groups()
            .checked_mul(d.block_len())
            .ok_or_else(|| PrsmError::invalid("sweep", "is too large", d.groups()))?;
        Ok(d)
    }

    /// Number of factors k.
    pub fn k(&self) -> usize {
        self.factors.len()
    }

    /// Rows per base point (Sobol') or per trajectory (Morris).
    pub fn block_len(&self) -> u64 {
        let k = self.k() as u64;
        match self.method {
            Method::Sobol {
                second_order: false,
                ..
            } => k + 2,
            Method::Sobol {
                second_order: true, ..
            } => 2 * k + 2,
            Method::Morris { .. } => k + 1,
        }
    }

    /// Base points (Sobol') or trajectories (Morris).
    pub fn groups(&self) -> u64 {
        match self.method {
            Method::Sobol { samples, .. } => samples,
            Method::Morris { trajectories, .. } => trajectories,
        }
    }

    /// Design rows per cell.
    pub fn rows(&self) -> u64 {
        self.groups() * self.block_len()
    }

    /// The block of row-in-group `b` of a Sobol' design (`None` for Morris).
    pub fn block(&self, b: u64) -> Option<Block> {
        let k = self.k() as u64;
        match self.method {
            Method::Sobol { .. } if b == 0 => Some(Block::A),
            Method::Sobol { .. } if b == self.block_len() - 1 => Some(Block::B),
            Method::Sobol { .. } if b <= k => Some(Block::AB(b as usize - 1)),
            Method::Sobol { .. } => Some(Block::BA((b - k - 1) as usize)),
            Method::Morris { .. } => None,
        }
    }

    /// The scrambled Sobol' coordinate of base point `j`, dimension `dim`, in (0, 1): the
    /// sequence's 24-bit value moved half a step off 0.
    fn sobol(&self, j: u64, dim: usize) -> f64 {
        let u = sobol_burley::sample(j as u32, dim as u32, self.sobol_seed);
        f64::from(u) + 0.5 / PATTERN_DRAWS as f64
    }

    /// Morris trajectory `t`.
    pub fn trajectory(&self, t: u64) -> Trajectory {
        let Method::Morris { levels, .. } = self.method else {
            unreachable!("trajectory of a Sobol' design")
        };
        let k = self.k();
        let mut rng = ChaCha8Rng::seed_from_u64(splitmix(splitmix(self.seed ^ MORRIS_TAG) ^ t));
        let grid = (levels - 1) as f64;
        let delta = levels as f64 / (2.0 * grid);
        let mut start = Vec::with_capacity(k);
        let mut step = Vec::with_capacity(k);
        for _ in 0..k {
            let level = rng.random_range(0..levels / 2) as f64 / grid;
            if rng.random_bool(0.5) {
                start.push(level);
                step.push(delta);
            } else {
                start.push(level + delta);
                step.push(-delta);
            }
        }
        let mut order: Vec<usize> = (0..k).collect();
        // Fisher–Yates, so the order depends on the generator alone.
        for i in (1..k).rev() {
            let j = rng.random_range(0..=i);
            order.swap(i, j);
        }
        Trajectory { start, order, step }
    }

    /// The probabilities of design row `row` (0 ≤ row < rows), one per factor. Sobol' rows lie in
    /// (0, 1); Morris rows on the level grid, ends included (see [`Design::open_probability`]).
    pub fn unit(&self, row: u64) -> Vec<f64> {
        let k = self.k();
        let (g, b) = (row / self.block_len(), row % self.block_len());
        match self.block(b) {
            Some(block) => (0..k)
                .map(|i| {
                    let from_b = match block {
                        Block::A => false,
                        Block::B => true,
                        Block::AB(c) => c == i,
                        Block::BA(c) => c != i,
                    };
                    self.sobol(g, if from_b { k + i } else { i })
                })
                .collect(),
            None => {
                let tr = self.trajectory(g);
                let mut x = tr.start.clone();
                for &i in &tr.order[..b as usize] {
                    x[i] += tr.step[i];
                }
                x
            }
        }
    }

    /// A probability for an unbounded distribution (normal, lognormal), whose quantiles at 0
    /// and 1 are infinite: Sobol' coordinates are already inside (0, 1); Morris levels are
    /// pulled in to `1/(2p) + u·(1 − 1/p)`, so the end levels sit at the probabilities 1/(2p)
    /// and 1 − 1/(2p).
    pub fn open_probability(&self, u: f64) -> f64 {
        match self.method {
            Method::Sobol { .. } => u,
            Method::Morris { levels, .. } => {
                let p = levels as f64;
                0.5 / p + u * (1.0 - 1.0 / p)
            }
        }
    }

    /// The machining-error draw the `error_pattern` factor's probability `u` selects.
    pub fn pattern_draw(u: f64) -> u64 {
        ((u * PATTERN_DRAWS as f64) as u64).min(PATTERN_DRAWS - 1)
    }

    /// A reproducible seed for the bootstrap of (cell, metric) in a run of this design.
    pub fn bootstrap_seed(&self, cell: u64, metric: &str) -> u64 {
        splitmix(splitmix(self.seed ^ fnv1a(metric)) ^ cell)
    }
}

/// `[sweep]` keys only the sensitivity modes read.
pub const SENSITIVITY_KEYS: &[&str] = &[
    "second_order",
    "trajectories",
    "levels",
    "error_pattern",
    "dummy",
];
/// Morris levels unless `levels` says otherwise.
pub const DEFAULT_LEVELS: u64 = 4;

fn flag(table: &toml::Table, key: &str) -> Result<bool> {
    match table.get(key) {
        None => Ok(false),
        Some(toml::Value::Boolean(b)) => Ok(*b),
        Some(other) => Err(PrsmError::invalid(
            format!("sweep.{key}"),
            format!("must be true or false, found {}", other.type_str()),
            other,
        )),
    }
}

fn count(table: &toml::Table, key: &str) -> Result<Option<u64>> {
    match table.get(key) {
        None => Ok(None),
        Some(toml::Value::Integer(i)) if *i >= 1 => Ok(Some(*i as u64)),
        Some(other) => Err(PrsmError::invalid(
            format!("sweep.{key}"),
            "must be an integer >= 1",
            other,
        )),
    }
}

/// For a sobol or morris `[sweep]` whose model draws machining errors but that does not say
/// `error_pattern`: a notice naming the two choices. The default (one fixed pattern) stays, so
/// the ids and factor counts of existing runs do not move; other modes get `None`.
pub fn pattern_notice(table: &toml::Table, mode: &str) -> Option<String> {
    (matches!(mode, "sobol" | "morris") && !table.contains_key(ERROR_PATTERN)).then(|| {
        format!(
            "sweep.error_pattern is not set: every row of this {mode} design uses one fixed machining-error pattern (draw 0), so the indices hold for that one mechanism; set error_pattern = true to make the pattern a factor of the design, or error_pattern = false to keep the fixed pattern (and this notice quiet)"
        )
    })
}

/// The design a `[sweep]` table asks for, over the random axes `random_axes` (in axis order):
/// `None` for modes other than `sobol` and `morris`, which may not use the sensitivity keys.
/// The factors are the random axes, then `error_pattern` and `dummy` when switched on.
pub fn from_sweep(
    table: &toml::Table,
    mode: &str,
    random_axes: &[&str],
    seed: u64,
) -> Result<Option<Design>> {
    let method = match mode {
        "sobol" => {
            if let Some(k) = ["trajectories", "levels"]
                .iter()
                .find(|k| table.contains_key(**k))
            {
                return Err(PrsmError::invalid(
                    format!("sweep.{k}"),
                    "applies to mode = \"morris\"; mode = \"sobol\" takes samples",
                    &table[*k],
                ));
            }
            let samples = count(table, "samples")?.ok_or_else(|| {
                PrsmError::invalid(
                    "sweep.samples",
                    "is required with mode = \"sobol\" (base points N; the run has N·(k+2))",
                    "(missing)",
                )
            })?;
            Method::Sobol {
                samples,
                second_order: flag(table, "second_order")?,
            }
        }
        "morris" => {
            if let Some(k) = ["samples", "second_order"]
                .iter()
                .find(|k| table.contains_key(**k))
            {
                return Err(PrsmError::invalid(
                    format!("sweep.{k}"),
                    "applies to mode = \"sobol\"; mode = \"morris\" takes trajectories and levels",
                    &table[*k],
                ));
            }
            let trajectories = count(table, "trajectories")?.ok_or_else(|| {
                PrsmError::invalid(
                    "sweep.trajectories",
                    "is required with mode = \"morris\" (r trajectories; the run has r·(k+1))",
                    "(missing)",
                )
            })?;
            Method::Morris {
                trajectories,
                levels: count(table, "levels")?.unwrap_or(DEFAULT_LEVELS),
            }
        }
        other => {
            if let Some(k) = SENSITIVITY_KEYS.iter().find(|k| table.contains_key(**k)) {
                return Err(PrsmError::invalid(
                    format!("sweep.{k}"),
                    "applies to mode = \"sobol\" or \"morris\" only",
                    other,
                ));
            }
            return Ok(None);
        }
    };
    let mut factors: Vec<String> = random_axes.iter().map(|s| s.to_string()).collect();
    if flag(table, "error_pattern")? {
        factors.push(ERROR_PATTERN.into());
    }
    if flag(table, "dummy")? {
        factors.push(DUMMY.into());
    }
    Design::new(method, factors, seed).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(k: usize) -> Vec<String> {
        (0..k).map(|i| format!("x{i}")).collect()
    }

    #[test]
    fn saltelli_blocks_share_columns_as_defined() {
        let d = Design::new(
            Method::Sobol {
                samples: 8,
                second_order: true,
            },
            names(3),
            7,
        )
        .unwrap();
        assert_eq!(d.block_len(), 8);
        let rows: Vec<Vec<f64>> = (8..16).map(|r| d.unit(r)).collect();
        let (a, b) = (&rows[0], &rows[7]);
        for i in 0..3 {
            let ab = &rows[1 + i];
            let ba = &rows[4 + i];
            for c in 0..3 {
                assert_eq!(ab[c], if c == i { b[c] } else { a[c] });
                assert_eq!(ba[c], if c == i { a[c] } else { b[c] });
            }
        }
        assert!(rows.iter().flatten().all(|u| *u > 0.0 && *u < 1.0));
    }

    #[test]
    fn sobol_columns_are_balanced() {
        // The first 2^m scrambled Sobol' points put exactly one point in each 1/2^m stratum.
        let n = 64u64;
        let d = Design::new(
            Method::Sobol {
                samples: n,
                second_order: false,
            },
            names(2),
            1,
        )
        .unwrap();
        for dim in 0..4 {
            let mut hit = vec![false; n as usize];
            for j in 0..n {
                let s = (d.sobol(j, dim) * n as f64) as usize;
                assert!(!hit[s], "dimension {dim}: stratum {s} twice");
                hit[s] = true;
            }
        }
    }

    #[test]
    fn morris_moves_one_factor_by_delta() {
        let d = Design::new(
            Method::Morris {
                trajectories: 5,
                levels: 4,
            },
            names(4),
            3,
        )
        .unwrap();
        const DELTA: f64 = 4.0 / 6.0;
        for t in 0..5 {
            let rows: Vec<Vec<f64>> = (0..5).map(|s| d.unit(t * 5 + s)).collect();
            for s in 1..5 {
                let moved: Vec<usize> = (0..4).filter(|&i| rows[s][i] != rows[s - 1][i]).collect();
                assert_eq!(moved.len(), 1);
                let dx = rows[s][moved[0]] - rows[s - 1][moved[0]];
                assert!((dx.abs() - DELTA).abs() < 1e-12);
            }
            assert!(rows
                .iter()
                .flatten()
                .all(|u| (-1e-12..=1.0 + 1e-12).contains(u)));
        }
    }

    #[test]
    fn bad_sizes_are_user_errors() {
        let sobol = |n| Method::Sobol {
            samples: n,
            second_order: false,
        };
        assert!(Design::new(sobol(0), names(2), 0).is_err());
        assert!(Design::new(sobol(MAX_SOBOL_SAMPLES + 1), names(2), 0).is_err());
        assert!(Design::new(sobol(8), vec![], 0).is_err());
        let morris = |levels| Method::Morris {
            trajectories: 4,
            levels,
        };
        assert!(Design::new(morris(3), names(2), 0).is_err());
        assert!(Design::new(morris(4), names(2), 0).is_ok());
    }
}
