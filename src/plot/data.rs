//! The data side of plots: CSV tables of a run directory turned into series (cell means with
//! bands from the statistics, instances, probe time series).

use super::{legend_entry, Series};
use crate::error::{PrsmError, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// A CSV table read whole: header and rows of strings.
#[derive(Debug, Clone)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let bad = |e: csv::Error| PrsmError::csv(path, e);
        let mut r = csv::Reader::from_path(path).map_err(bad)?;
        let header = r
            .headers()
            .map_err(bad)?
            .iter()
            .map(str::to_string)
            .collect();
        let rows = r
            .records()
            .map(|rec| rec.map(|r| r.iter().map(str::to_string).collect()))
            .collect::<std::result::Result<_, _>>()
            .map_err(bad)?;
        Ok(Table { header, rows })
    }
    /// Index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The rows whose column `name` equals `value` (all rows when there is no such column).
    pub fn filter(&self, name: &str, value: &str) -> Table {
        match self.column(name) {
            Some(c) => Table {
                header: self.header.clone(),
                rows: self
                    .rows
                    .iter()
                    .filter(|r| r[c] == value)
                    .cloned()
                    .collect(),
            },
            None => self.clone(),
        }
    }
}

/// Series of `y` against `x` from a wide table, one per distinct value of `group`, with an
/// optional band from columns `band.0` and `band.1`. Rows with non-numeric x or y are skipped.
pub fn series_from_table(
    t: &Table,
    x: &str,
    y: &str,
    group: Option<&str>,
    band: Option<(&str, &str)>,
) -> Result<Vec<Series>> {
    let cols = || t.header.iter().map(String::as_str);
    let col = |option: &str, c: &str| {
        t.column(c)
            .ok_or_else(|| crate::suggest::unknown_name(option, "column", c, cols()))
    };
    let xi = col("--x", x)?;
    let yi = col("--y", y)?;
    let gi = group.map(|g| col("--group", g)).transpose()?;
    let bi = band
        .map(|(lo, hi)| Ok::<_, PrsmError>((col("--band", lo)?, col("--band", hi)?)))
        .transpose()?;
    let mut groups: BTreeMap<String, Series> = BTreeMap::new();
    let mut order: Vec<String> = Vec::new();
    for row in &t.rows {
        let (Ok(xv), Ok(yv)) = (row[xi].parse::<f64>(), row[yi].parse::<f64>()) else {
            continue;
        };
        let key = gi.map_or_else(
            || y.to_string(),
            |g| format!("{} = {}", group.unwrap_or(""), row[g]),
        );
        let s = groups.entry(key.clone()).or_insert_with(|| {
            order.push(key.clone());
            Series::line(key.clone(), vec![])
        });
        s.points.push((xv, yv));
        if let Some((lo, hi)) = bi {
            if let (Ok(l), Ok(h)) = (row[lo].parse::<f64>(), row[hi].parse::<f64>()) {
                s.band.push((xv, l, h));
            }
        }
    }
    let mut out: Vec<Series> = order
        .into_iter()
        .filter_map(|k| groups.remove(&k))
        .collect();
    for s in &mut out {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        s.band.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Ok(out)
}

/// Time series of `channel` from a long-format probes table (instance, t, channel, value),
/// one series per instance.
pub fn series_from_probes(t: &Table, channel: &str) -> Result<Vec<Series>> {
    let col = |c: &str| {
        t.column(c).ok_or_else(|| PrsmError::DataFile {
            path: "probes.csv".into(),
            message: format!("missing column `{c}`"),
        })
    };
    let (ii, ti, ci, vi) = (col("instance")?, col("t")?, col("channel")?, col("value")?);
    let mut by: BTreeMap<u64, Series> = BTreeMap::new();
    for row in t.rows.iter().filter(|r| r[ci] == channel) {
        let (Ok(inst), Ok(tv), Ok(v)) = (
            row[ii].parse::<u64>(),
            row[ti].parse::<f64>(),
            row[vi].parse::<f64>(),
        ) else {
            continue;
        };
        by.entry(inst)
            .or_insert_with(|| Series::line(format!("instance {inst}"), vec![]))
            .points
            .push((tv, v));
    }
    if by.is_empty() {
        let mut channels: Vec<&str> = t.rows.iter().map(|r| r[ci].as_str()).collect();
        channels.sort_unstable();
        channels.dedup();
        return Err(crate::suggest::unknown_name(
            "--y",
            "probe channel in probes.csv",
            channel,
            channels,
        ));
    }
    Ok(by.into_values().collect())
}

/// Relabels time series named `instance K` (from [`series_from_probes`]) by the value of the
/// axis column `group` of that instance in `instances` (`group = value`), in the order of that
/// value; an error names the missing column.
pub fn group_by_axis(series: Vec<Series>, instances: &Table, group: &str) -> Result<Vec<Series>> {
    let Some(ii) = instances.column("instance") else {
        return Err(PrsmError::DataFile {
            path: "instances.csv".into(),
            message: "has no column `instance`".into(),
        });
    };
    let gi = instances.column(group).ok_or_else(|| {
        crate::suggest::unknown_name(
            "--group",
            "column of instances.csv",
            group,
            instances.header.iter().map(String::as_str),
        )
    })?;
    let mut keyed: Vec<(f64, Series)> = series
        .into_iter()
        .map(|mut s| {
            let id = s.label.trim_start_matches("instance ").to_string();
            let mut key = f64::INFINITY;
            if let Some(row) = instances.rows.iter().find(|r| r[ii] == id) {
                s.label = legend_entry(group, &row[gi]);
                key = row[gi].parse().unwrap_or(f64::INFINITY);
            }
            (key, s)
        })
        .collect();
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(keyed.into_iter().map(|(_, s)| s).collect())
}

/// The statistics table of a run directory that holds metric `y`: `summary.csv`, or
/// `error_ratio.csv` for `delta_max_ratio`, filtered to the rows of that metric. `None` when
/// neither file has it.
pub fn statistics_of(dir: &Path, y: &str) -> Result<Option<Table>> {
    for f in ["summary.csv", "error_ratio.csv"] {
        let path = dir.join(f);
        if !path.exists() {
            continue;
        }
        let t = Table::read(&path)?.filter("metric", y);
        if t.column("metric").is_some() && !t.rows.is_empty() && t.column("mean").is_some() {
            return Ok(Some(t));
        }
    }
    Ok(None)
}

/// Series of metric `y` against axis `x` from a run directory: the mean of each cell from the
/// statistics (with the band `band` = (lo, hi) statistics, e.g. ("p05", "p95")), one series per
/// value of `group`; without statistics of `y`, the instances themselves. `x = "t"` gives the
/// probe time series of channel `y`, labelled by `group` when given.
pub fn series_from_dir(
    dir: &Path,
    x: &str,
    y: &str,
    group: Option<&str>,
    band: Option<(&str, &str)>,
) -> Result<Vec<Series>> {
    if x == "t" {
        let path = dir.join("probes.csv");
        if !path.exists() {
            return Err(PrsmError::invalid(
                "--x t",
                "needs probes.csv: request probes in the spec's [output] to plot time series",
                path.display(),
            ));
        }
        let s = series_from_probes(&Table::read(&path)?, y)?;
        return match group {
            Some(g) => group_by_axis(s, &Table::read(&dir.join("instances.csv"))?, g),
            None => Ok(s),
        };
    }
    // Statistics lack the per-instance columns (draw, status, …): those come from instances.csv.
    let stats = statistics_of(dir, y)?
        .filter(|t| t.column(x).is_some() && group.is_none_or(|g| t.column(g).is_some()));
    match stats {
        Some(t) => {
            let mut s = series_from_table(&t, x, "mean", group, band)?;
            for ser in &mut s {
                ser.label = match group {
                    Some(g) => {
                        let v = ser.label.trim_start_matches(&format!("{g} = ")).to_string();
                        legend_entry(g, &v)
                    }
                    None => format!("{y} (mean)"),
                };
            }
            Ok(s)
        }
        None => {
            if band.is_some() {
                return Err(PrsmError::invalid(
                    "--band",
                    format!("needs statistics of `{y}` in summary.csv or error_ratio.csv"),
                    y,
                ));
            }
            let t = Table::read(&dir.join("instances.csv"))?;
            series_from_table(&t, x, y, group, None)
        }
    }
}

/// An axis of the sweep that a plot of `y` against `x` (grouped by `group`) pools: it is not on
/// the plot, yet it takes several values, so each point mixes them.
#[derive(Debug, Clone, PartialEq)]
pub struct Pooled {
    /// The axis key (a column of the table).
    pub axis: String,
    /// Its distinct values as the table writes them, in order of first appearance.
    pub values: Vec<String>,
}

/// The axes among `axes` that the statistics of `y` in `dir` hold with more than one value and
/// that are neither `x` nor `group` (see [`Pooled`]). Empty for time series and for plots of
/// instances (those plot every instance, nothing is pooled).
pub fn pooled_axes(
    dir: &Path,
    axes: &[String],
    x: &str,
    y: &str,
    group: Option<&str>,
) -> Result<Vec<Pooled>> {
    if x == "t" {
        return Ok(vec![]);
    }
    let Some(t) = statistics_of(dir, y)? else {
        return Ok(vec![]);
    };
    Ok(axes
        .iter()
        .filter(|a| a.as_str() != x && Some(a.as_str()) != group)
        .filter_map(|a| {
            let c = t.column(a)?;
            let mut values: Vec<String> = vec![];
            for row in &t.rows {
                if !values.contains(&row[c]) {
                    values.push(row[c].clone());
                }
            }
            (values.len() > 1).then(|| Pooled {
                axis: a.clone(),
                values,
            })
        })
        .collect())
}
