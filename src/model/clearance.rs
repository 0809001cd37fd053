//! Per-thread effective clearances c_ij = b + S_d ξ_ij (docs/model.md §4, §10): drawn from the
//! machining-error stream, or read from an engineer's measured thread data.

use super::layout::ClearanceIndex;
use super::params::Params;
use crate::error::{PrsmError, Result};
use crate::hash::splitmix;
use rand::RngExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::path::Path;

/// The two thread interfaces of a roller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Interface {
    /// Screw–roller.
    Sr = 0,
    /// Roller–nut.
    Rn = 1,
}

impl Interface {
    /// Both interfaces, in storage order.
    pub const ALL: [Interface; 2] = [Interface::Sr, Interface::Rn];

    /// Name used in CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Interface::Sr => "sr",
            Interface::Rn => "rn",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "sr" => Some(Interface::Sr),
            "rn" => Some(Interface::Rn),
            _ => None,
        }
    }
}

/// Standard-normal machining-error variate ξ for one thread (docs/model.md §10).
///
/// It depends only on (seed, draw, interface, roller, thread): each (seed, draw, interface,
/// roller) owns a ChaCha8 stream and thread j takes its j-th normal, so ξ does not change when
/// the number of threads or rollers, the instance order, the batch or the backend changes.
pub fn xi_stream(
    seed: u64,
    draw: u64,
    interface: Interface,
    roller: usize,
) -> impl Iterator<Item = f64> {
    let key =
        splitmix(splitmix(splitmix(seed) ^ draw) ^ ((interface as u64) << 32 | roller as u64));
    let mut rng = ChaCha8Rng::seed_from_u64(key);
    std::iter::from_fn(move || Some(rng.sample::<f64, _>(StandardNormal)))
}

/// Effective clearance of every thread pair, m, in original thread order.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearances {
    /// Rollers N.
    pub rollers: usize,
    /// Threads per roller and interface n.
    pub threads: usize,
    /// Values indexed `[interface][roller][thread]`, m.
    pub values: Vec<f64>,
}

impl Clearances {
    /// Index of (interface, roller, thread) in `values`.
    pub fn index(&self, k: Interface, roller: usize, thread: usize) -> usize {
        ClearanceIndex::new(self.rollers, self.threads).entry(k as usize, roller, thread)
    }

    /// Clearance of one thread pair, m.
    pub fn get(&self, k: Interface, roller: usize, thread: usize) -> f64 {
        self.values[self.index(k, roller, thread)]
    }

    /// The same clearance b on every thread (no machining error).
    pub fn uniform(rollers: usize, threads: usize, b: f64) -> Self {
        Clearances {
            rollers,
            threads,
            values: vec![b; 2 * rollers * threads],
        }
    }

    /// c_ij = b + S_d ξ_ij for draw `draw` of the stream `seed`.
    pub fn drawn(p: &Params, seed: u64, draw: u64) -> Self {
        let (rollers, threads) = (p.rollers as usize, p.threads as usize);
        let mut values = Vec::with_capacity(2 * rollers * threads);
        for k in Interface::ALL {
            for i in 0..rollers {
                values.extend(
                    xi_stream(seed, draw, k, i)
                        .take(threads)
                        .map(|xi| p.clearance + p.error_sd * xi),
                );
            }
        }
        Clearances {
            rollers,
            threads,
            values,
        }
    }

    /// Writes `interface,roller,thread,clearance` rows (roller and thread from 0).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let io = |e: std::io::Error| PrsmError::Io {
            path: path.display().to_string(),
            source: e,
        };
        let mut w = csv::Writer::from_path(path).map_err(|e| io(e.into()))?;
        w.write_record(["interface", "roller", "thread", "clearance"])
            .map_err(|e| io(e.into()))?;
        for k in Interface::ALL {
            for i in 0..self.rollers {
                for j in 0..self.threads {
                    w.write_record([
                        k.name().to_string(),
                        i.to_string(),
                        j.to_string(),
                        format!("{:e}", self.get(k, i, j)),
                    ])
                    .map_err(|e| io(e.into()))?;
                }
            }
        }
        w.flush().map_err(io)
    }

    /// Reads a file written by [`Clearances::write_csv`]; every (interface, roller, thread) of a
    /// model with `rollers` × `threads` must appear exactly once.
    pub fn read_csv(path: &Path, rollers: usize, threads: usize) -> Result<Self> {
        let bad = |message: String| PrsmError::Clearances {
            path: path.display().to_string(),
            message,
        };
        let mut r = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
        let headers = r.headers().map_err(|e| bad(e.to_string()))?.clone();
        let want = ["interface", "roller", "thread", "clearance"];
        if headers.iter().map(str::trim).ne(want.iter().copied()) {
            return Err(bad(format!(
                "header must be `{}`, found `{}`",
                want.join(","),
                headers.iter().collect::<Vec<_>>().join(",")
            )));
        }
        let mut out = Clearances {
            rollers,
            threads,
            values: vec![f64::NAN; 2 * rollers * threads],
        };
        for (line, rec) in r.records().enumerate() {
            let row = line + 2;
            let rec = rec.map_err(|e| bad(format!("row {row}: {e}")))?;
            let k = Interface::parse(&rec[0]).ok_or_else(|| {
                bad(format!(
                    "row {row}: interface `{}` must be `sr` or `rn`",
                    &rec[0]
                ))
            })?;
            let i: usize = rec[1]
                .trim()
                .parse()
                .map_err(|_| bad(format!("row {row}: roller `{}` is not an index", &rec[1])))?;
            let j: usize = rec[2]
                .trim()
                .parse()
                .map_err(|_| bad(format!("row {row}: thread `{}` is not an index", &rec[2])))?;
            let c: f64 = rec[3].trim().parse().map_err(|_| {
                bad(format!(
                    "row {row}: clearance `{}` is not a number",
                    &rec[3]
                ))
            })?;
            if i >= rollers {
                return Err(bad(format!(
                    "row {row}: roller {i} out of range: the model has {rollers} rollers (0..={})",
                    rollers - 1
                )));
            }
            if j >= threads {
                return Err(bad(format!(
                    "row {row}: thread {j} out of range: the model has {threads} threads (0..={})",
                    threads - 1
                )));
            }
            if !c.is_finite() {
                return Err(bad(format!("row {row}: clearance must be finite, got {c}")));
            }
            let idx = out.index(k, i, j);
            if !out.values[idx].is_nan() {
                return Err(bad(format!(
                    "row {row}: ({}, {i}, {j}) appears twice",
                    k.name()
                )));
            }
            out.values[idx] = c;
        }
        let missing = out.values.iter().filter(|v| v.is_nan()).count();
        if missing > 0 {
            return Err(bad(format!(
                "{missing} of {} thread pairs missing: the model has 2 interfaces x {rollers} rollers x {threads} threads",
                out.values.len()
            )));
        }
        Ok(out)
    }
}
