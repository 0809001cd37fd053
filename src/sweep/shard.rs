//! Shards: `--shard K/N` runs the instances whose id ≡ K (mod N), K from 0.

use crate::error::{PrsmError, Result};
use crate::output::manifest::ShardRecord;
use serde::{Deserialize, Serialize};

/// One shard of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K, from 0.
    pub index: u64,
    /// N ≥ 1.
    pub count: u64,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { index: 0, count: 1 }
    }
}

impl Shard {
    /// A shard, checked.
    pub fn new(index: u64, count: u64) -> Result<Shard> {
        if count == 0 {
            return Err(PrsmError::invalid("--shard", "needs N >= 1 in K/N", count));
        }
        if index >= count {
            return Err(PrsmError::invalid(
                "--shard",
                format!("needs 0 <= K < N (K counts from 0), N = {count}"),
                index,
            ));
        }
        Ok(Shard { index, count })
    }

    /// Parses `K/N`.
    pub fn parse(s: &str) -> Result<Shard> {
        let bad = || PrsmError::invalid("--shard", "must be K/N (e.g. 0/4), or auto", s);
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: u64 = k.trim().parse().map_err(|_| bad())?;
        let n: u64 = n.trim().parse().map_err(|_| bad())?;
        Shard::new(k, n)
    }

    /// The shard a cluster job is: Slurm's `SLURM_ARRAY_TASK_ID` (minus `SLURM_ARRAY_TASK_MIN`
    /// when set) and `SLURM_ARRAY_TASK_COUNT`, or Kubernetes' `JOB_COMPLETION_INDEX` with
    /// `count` (`--shard-count`), which also overrides the Slurm count when given.
    pub fn from_env(get: impl Fn(&str) -> Option<String>, count: Option<u64>) -> Result<Shard> {
        let num = |name: &str| -> Result<Option<u64>> {
            match get(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| PrsmError::invalid(name, "must be a non-negative integer", v)),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let n = match count.or(num("SLURM_ARRAY_TASK_COUNT")?) {
                Some(n) => n,
                None => return Err(PrsmError::invalid(
                    "--shard auto",
                    "found SLURM_ARRAY_TASK_ID but no SLURM_ARRAY_TASK_COUNT; give --shard-count",
                    id,
                )),
            };
            let k = id.checked_sub(min).ok_or_else(|| {
                PrsmError::invalid(
                    "SLURM_ARRAY_TASK_ID",
                    format!("is below SLURM_ARRAY_TASK_MIN = {min}"),
                    id,
                )
            })?;
            return Shard::new(k, n);
        }
        if let Some(k) = num("JOB_COMPLETION_INDEX")? {
            let n = count.ok_or_else(|| {
                PrsmError::invalid(
                    "--shard-count",
                    "is required with JOB_COMPLETION_INDEX (set it to the Job's completions)",
                    "(missing)",
                )
            })?;
            return Shard::new(k, n);
        }
        Err(PrsmError::invalid(
            "--shard auto",
            "needs SLURM_ARRAY_TASK_ID (Slurm array job) or JOB_COMPLETION_INDEX (Kubernetes Indexed Job)",
            "(neither set)",
        ))
    }

    /// Instances of a sweep of `total` this shard runs.
    pub fn len(&self, total: u64) -> u64 {
        if total <= self.index {
            0
        } else {
            (total - self.index).div_ceil(self.count)
        }
    }

    /// True when the shard has no instance of a sweep of `total`.
    pub fn is_empty(&self, total: u64) -> bool {
        self.len(total) == 0
    }

    /// Id of this shard's `j`-th instance.
    pub fn id(&self, j: u64) -> u64 {
        self.index + j * self.count
    }

    /// True when `id` belongs to this shard.
    pub fn contains(&self, id: u64) -> bool {
        id % self.count == self.index
    }

    /// `K/N`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.index, self.count)
    }
}

impl From<Shard> for ShardRecord {
    fn from(s: Shard) -> Self {
        ShardRecord {
            index: s.index,
            count: s.count,
        }
    }
}

impl From<ShardRecord> for Shard {
    /// The shard a manifest records (unchecked: merge checks what it reads).
    fn from(r: ShardRecord) -> Self {
        Shard {
            index: r.index,
            count: r.count,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_count() {
        let s = Shard::parse("1/3").unwrap();
        assert_eq!(s.len(10), 3); // 1, 4, 7
        assert_eq!(s.id(2), 7);
        assert!(Shard::parse("3/3").is_err());
        assert!(Shard::parse("x").is_err());
    }

    #[test]
    fn from_env_slurm_and_k8s() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| pairs.iter().find(|p| p.0 == k).map(|p| p.1.to_string())
        };
        let s = Shard::from_env(
            env(&[
                ("SLURM_ARRAY_TASK_ID", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]),
            None,
        )
        .unwrap();
        assert_eq!(s, Shard { index: 2, count: 4 });
        let s = Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "0")]), Some(3)).unwrap();
        assert_eq!(s, Shard { index: 0, count: 3 });
        assert!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "0")]), None).is_err());
        assert!(Shard::from_env(env(&[]), Some(3)).is_err());
    }
}
