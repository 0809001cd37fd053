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

    /// The CSV text of `interface,roller,thread,clearance` rows (roller and thread from 0), for
    /// the caller to write whole (the model sits below the file writers).
    pub fn to_csv(&self) -> String {
        let mut out = String::from("interface,roller,thread,clearance\n");
        for k in Interface::ALL {
            for i in 0..self.rollers {
                for j in 0..self.threads {
                    out += &format!("{},{i},{j},{:e}\n", k.name(), self.get(k, i, j));
                }
            }
        }
        out
    }

    /// Writes [`Clearances::to_csv`] to `path` in place; the binary writes through
    /// `output::atomic` instead, so a file it leaves is whole or absent.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_csv()).map_err(|e| PrsmError::io(path, e))
    }

    /// Reads a file written by [`Clearances::write_csv`]; every (interface, roller, thread) of a
    /// model with `rollers` × `threads` must appear exactly once.
    pub fn read_csv(path: &Path, rollers: usize, threads: usize) -> Result<Self> {
        let bad = |message: String| PrsmError::Clearances {
            path: path.display().to_string(),
            message,
        };
        // Bounded, and never echoing the file's content: a path to a system file must not
        // print its first line.
        let text =
            crate::input::read_text(path, crate::input::CLEARANCES_MAX_BYTES, "clearances file")
                .map_err(|e| match e {
                    PrsmError::Spec { message, .. } => bad(message),
                    other => other,
                })?;
        let mut r = csv::ReaderBuilder::new()
            .flexible(true)
            .from_reader(text.as_bytes());
        let want = ["interface", "roller", "thread", "clearance"];
        let headers = r
            .headers()
            .map_err(|_| bad("line 1: not CSV text".into()))?
            .clone();
        if headers.iter().map(str::trim).ne(want.iter().copied()) {
            return Err(bad(format!(
                "line 1: the header must be `{}`",
                want.join(",")
            )));
        }
        let mut out = Clearances {
            rollers,
            threads,
            values: vec![f64::NAN; 2 * rollers * threads],
        };
        for (k, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| {
                let line = e.position().map_or(k as u64 + 2, |p| p.line());
                bad(format!("line {line}: not CSV text"))
            })?;
            let row = rec.position().map_or(k as u64 + 2, |p| p.line());
            if rec.len() != want.len() {
                return Err(bad(format!(
                    "line {row}: has {} fields, the header {}",
                    rec.len(),
                    want.len()
                )));
            }
            let field = |col: usize, rule: &str| {
                bad(format!(
                    "line {row}, column {} ({}): {rule}",
                    col + 1,
                    want[col]
                ))
            };
            let k = Interface::parse(&rec[0]).ok_or_else(|| field(0, "must be `sr` or `rn`"))?;
            let i: usize = rec[1]
                .trim()
                .parse()
                .map_err(|_| field(1, "roller is not an index"))?;
            let j: usize = rec[2]
                .trim()
                .parse()
                .map_err(|_| field(2, "thread is not an index"))?;
            let c: f64 = rec[3]
                .trim()
                .parse()
                .map_err(|_| field(3, "not a number"))?;
            if i >= rollers {
                return Err(bad(format!(
                    "line {row}: roller {i} out of range: the model has {rollers} rollers (0..={})",
                    rollers - 1
                )));
            }
            if j >= threads {
                return Err(bad(format!(
                    "line {row}: thread {j} out of range: the model has {threads} threads (0..={})",
                    threads - 1
                )));
            }
            if !c.is_finite() {
                return Err(bad(format!(
                    "line {row}: clearance must be finite, got {c}"
                )));
            }
            let idx = out.index(k, i, j);
            if !out.values[idx].is_nan() {
                return Err(bad(format!(
                    "line {row}: ({}, {i}, {j}) appears twice",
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
