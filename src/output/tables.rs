//! Statistics tables computed from a run's `instances.csv` (docs/model.md §9): `summary.csv`,
//! `turning_points.csv`, `error_ratio.csv`.
//!
//! Values enter the statistics when the instance's status is `ok` or `step_limited` (the latter
//! after its refinement: a warning, not a failure) and the value is finite; the others are
//! counted in `n_excluded`. Each summary row also carries the cell's numerical error for the
//! metric (docs/accuracy.md): the largest `<metric>_error` of the cell's instances the error
//! check compared, and `sensitive` when one of them did not converge within the target. A cell is a combination of the grouping axes (by default every grid
//! axis, i.e. every axis but the draw for grids; monte-carlo and lhs also pool their random axes).
//! Memory: 8 bytes per instance per metric, plus one key per cell.

use super::csv::num;
use crate::error::{PrsmError, Result};
use crate::stats::{counts_in_statistics, summarize, turning_point, Summary};
use std::collections::HashMap;
use std::path::Path;

/// Metric whose turning point is sought.
pub const TURNING_METRIC: &str = "dyn_stiffness";
/// Metric of the paired error ratio.
pub const RATIO_METRIC: &str = "delta_max";
/// Axis of the turning point.
pub const FREQUENCY_AXIS: &str = "frequency";
/// Axis of the error ratio.
pub const ERROR_AXIS: &str = "error_sd";

/// One group's summary of one metric.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    /// Values of the grouping axes, as written in instances.csv.
    pub key: Vec<String>,
    /// Metric.
    pub metric: String,
    /// Instances left out (failed status or non-finite value).
    pub excluded: u64,
    /// The statistics.
    pub summary: Summary,
    /// The numerical error: the largest relative change of the metric between step and half
    /// step over the cell's compared instances (NaN when none was compared).
    pub numerical_error: f64,
    /// Instances of the cell the error check compared.
    pub checked: u64,
    /// Some compared instance of the cell did not converge within
    /// [`crate::accuracy::ACCURACY_TARGET`] for this metric.
    pub sensitive: bool,
    /// Harmonic runs: the largest window error of the cell's instances (relative; degrees for
    /// an angle; NaN when none has one).
    pub window_error: f64,
    /// Some instance's window error exceeds its target (`window_tol`): the window, not the
    /// step, limits this metric.
    pub window_limited: bool,
}

/// One cell's response classes (`responses.csv`, harmonic runs).
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseRow {
    /// Values of the grouping axes.
    pub key: Vec<String>,
    /// Instances per class, in the order of `Response::names`.
    pub counts: Vec<u64>,
    /// Periods settled, over the cell's instances.
    pub settled: Vec<f64>,
    /// Periods measured.
    pub measured: Vec<f64>,
}

/// A turning point of one curve.
#[derive(Debug, Clone, PartialEq)]
pub struct TurningRow {
    /// Values of the curve's axes (the grouping axes but frequency).
    pub key: Vec<String>,
    /// Frequencies on the curve.
    pub points: usize,
    /// The turning point, if the curve has an interior extremum.
    pub point: Option<crate::stats::TurningPoint>,
    /// The curve's shape, which says why there is no turning point.
    pub shape: crate::stats::CurveShape,
}

/// Every table of a run directory.
#[derive(Debug, Clone, Default)]
pub struct Tables {
    /// Grouping axes.
    pub by: Vec<String>,
    /// summary.csv rows.
    pub summary: Vec<SummaryRow>,
    /// Curve axes of turning_points.csv (empty vec and no rows when frequency is not grouped).
    pub turning_axes: Vec<String>,
    /// turning_points.csv rows; `None` when frequency is not a grouping axis.
    pub turning: Option<Vec<TurningRow>>,
    /// error_ratio.csv rows; `None` when error_sd is not a grouping axis including 0.
    pub error_ratio: Option<Vec<SummaryRow>>,
    /// responses.csv rows; `None` when the instances have no response class (speed runs).
    pub responses: Option<Vec<ResponseRow>>,
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> PrsmError + '_ {
    move |e| PrsmError::csv(path, e)
}

struct Group {
    key: Vec<String>,
    values: Vec<Vec<f64>>,
    excluded: Vec<u64>,
    /// Per metric: the largest numerical error seen, compared instances, any unconverged.
    errors: Vec<(f64, u64, bool)>,
    /// Per metric: the largest window error seen, any above its target.
    window: Vec<(f64, bool)>,
    /// The response classes (counts per name), periods settled and measured.
    responses: Option<ResponseRow>,
}

/// Computes the tables from `instances` grouped by `by` (axis columns), for `metrics`.
/// `axes` are every axis column of the file (to pair error draws on all other axes).
pub fn compute(
    instances: &Path,
    axes: &[String],
    by: &[String],
    metrics: &[String],
) -> Result<Tables> {
    let mut r = csv::Reader::from_path(instances).map_err(csv_err(instances))?;
    let header = r.headers().map_err(csv_err(instances))?.clone();
    let col = |name: &str| -> Result<usize> {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| PrsmError::DataFile {
                path: instances.display().to_string(),
                message: format!("has no column `{name}`"),
            })
    };
    for b in by {
        if !axes.contains(b) {
            return Err(crate::suggest::unknown_name(
                "--by",
                "axis",
                b,
                axes.iter().map(String::as_str),
            ));
        }
    }
    let by_cols = by.iter().map(|b| col(b)).collect::<Result<Vec<_>>>()?;
    let metric_cols = metrics.iter().map(|m| col(m)).collect::<Result<Vec<_>>>()?;
    let status_col = col("status")?;
    // Older run directories have no error columns: their rows carry no numerical error.
    let error_cols: Vec<Option<usize>> = metrics
        .iter()
        .map(|m| {
            let name = super::csv::error_column(m);
            header.iter().position(|h| h == name)
        })
        .collect();
    let window_cols: Vec<Option<usize>> = metrics
        .iter()
        .map(|m| {
            let name = super::csv::window_error_column(m);
            header.iter().position(|h| h == name)
        })
        .collect();
    let angle: Vec<bool> = metrics
        .iter()
        .map(|m| crate::metric::find(m).is_some_and(|d| d.compare == crate::metric::Compare::Angle))
        .collect();
    let find = |name: &str| header.iter().position(|h| h == name);
    let steady_cols = match (
        find("response"),
        find("settled"),
        find("measured"),
        find("window_tol"),
    ) {
        (Some(a), Some(b), Some(c), Some(d)) => Some((a, b, c, d)),
        _ => None,
    };
    let classes = crate::observe::steady::Response::names();
    let draw_col = col("draw")?;
    let axis_cols = axes.iter().map(|a| col(a)).collect::<Result<Vec<_>>>()?;

    let ratio = by.iter().any(|b| b == ERROR_AXIS) && metrics.iter().any(|m| m == RATIO_METRIC);
    let ratio_col = if ratio {
        Some(col(RATIO_METRIC)?)
    } else {
        None
    };
    let err_col = if ratio { Some(col(ERROR_AXIS)?) } else { None };
    // Pairing key: every axis but error_sd, and the draw.
    let pair_key = |rec: &csv::StringRecord| -> String {
        let mut k = String::new();
        for &c in &axis_cols {
            if Some(c) != err_col {
                k.push_str(&rec[c]);
                k.push(',');
            }
        }
        k.push_str(&rec[draw_col]);
        k
    };
    let mut baseline: HashMap<String, f64> = HashMap::new();
    let mut any_zero = false;

    let mut index: HashMap<Vec<String>, usize> = HashMap::new();
    let mut groups: Vec<Group> = Vec::new();
    let mut rec = csv::StringRecord::new();
    while r.read_record(&mut rec).map_err(csv_err(instances))? {
        let key: Vec<String> = by_cols.iter().map(|&c| rec[c].to_string()).collect();
        let gi = match index.get(&key) {
            Some(&i) => i,
            None => {
                groups.push(Group {
                    key: key.clone(),
                    values: vec![Vec::new(); metrics.len()],
                    excluded: vec![0; metrics.len()],
                    errors: vec![(f64::NAN, 0, false); metrics.len()],
                    window: vec![(f64::NAN, false); metrics.len()],
                    responses: None,
                });
                index.insert(key, groups.len() - 1);
                groups.len() - 1
            }
        };
        let ok = counts_in_statistics(&rec[status_col]);
        let g = &mut groups[gi];
        for (m, c) in error_cols.iter().enumerate() {
            let Some(e) = c
                .and_then(|c| rec[c].parse::<f64>().ok())
                .filter(|e| !e.is_nan())
            else {
                continue;
            };
            let slot = &mut g.errors[m];
            slot.0 = if slot.0.is_nan() { e } else { slot.0.max(e) };
            slot.1 += 1;
            slot.2 |= e > crate::accuracy::ACCURACY_TARGET;
        }
        if let Some((rc, sc, mc, tc)) = steady_cols {
            if let Some(i) = classes.iter().position(|c| c == &rec[rc]) {
                let row = g.responses.get_or_insert_with(|| ResponseRow {
                    key: g.key.clone(),
                    counts: vec![0; classes.len()],
                    settled: vec![],
                    measured: vec![],
                });
                row.counts[i] += 1;
                row.settled.push(rec[sc].parse().unwrap_or(f64::NAN));
                row.measured.push(rec[mc].parse().unwrap_or(f64::NAN));
                let tol: f64 = rec[tc].parse().unwrap_or(f64::NAN);
                for (m, c) in window_cols.iter().enumerate() {
                    let Some(e) = c
                        .and_then(|c| rec[c].parse::<f64>().ok())
                        .filter(|e| !e.is_nan())
                    else {
                        continue;
                    };
                    let target = if angle[m] { tol.to_degrees() } else { tol };
                    let slot = &mut g.window[m];
                    slot.0 = if slot.0.is_nan() { e } else { slot.0.max(e) };
                    slot.1 |= e > target;
                }
            }
        }
        for (m, &c) in metric_cols.iter().enumerate() {
            let v: f64 = rec[c].parse().unwrap_or(f64::NAN);
            if ok && v.is_finite() {
                g.values[m].push(v);
            } else {
                g.excluded[m] += 1;
            }
        }
        if let (Some(ec), Some(rc)) = (err_col, ratio_col) {
            if rec[ec].parse::<f64>().is_ok_and(|e| e == 0.0) {
                any_zero = true;
                let v: f64 = rec[rc].parse().unwrap_or(f64::NAN);
                if ok && v.is_finite() && v > 0.0 {
                    baseline.insert(pair_key(&rec), v);
                }
            }
        }
    }
    let mut tables = Tables {
        by: by.to_vec(),
        ..Default::default()
    };
    for g in &mut groups {
        for (m, name) in metrics.iter().enumerate() {
            let (numerical_error, checked, sensitive) = g.errors[m];
            let (window_error, window_limited) = g.window[m];
            tables.summary.push(SummaryRow {
                key: g.key.clone(),
                metric: name.clone(),
                excluded: g.excluded[m],
                summary: summarize(&mut g.values[m]),
                numerical_error,
                checked,
                sensitive,
                window_error,
                window_limited,
            });
        }
    }
    if groups.iter().any(|g| g.responses.is_some()) {
        tables.responses = Some(
            groups
                .iter_mut()
                .filter_map(|g| g.responses.take())
                .collect(),
        );
    }
    drop(groups);

    // Turning points: the mean curve over frequency, per combination of the other grouping axes.
    if let Some(fpos) = by.iter().position(|b| b == FREQUENCY_AXIS) {
        if metrics.iter().any(|m| m == TURNING_METRIC) {
            tables.turning_axes = by
                .iter()
                .filter(|b| *b != FREQUENCY_AXIS)
                .cloned()
                .collect();
            let mut curves: Vec<(Vec<String>, Vec<f64>, Vec<f64>)> = Vec::new();
            let mut cidx: HashMap<Vec<String>, usize> = HashMap::new();
            for row in tables.summary.iter().filter(|r| r.metric == TURNING_METRIC) {
                let mut ck = row.key.clone();
                let f: f64 = ck.remove(fpos).parse().unwrap_or(f64::NAN);
                let i = *cidx.entry(ck.clone()).or_insert_with(|| {
                    curves.push((ck, Vec::new(), Vec::new()));
                    curves.len() - 1
                });
                curves[i].1.push(f);
                curves[i].2.push(row.summary.mean);
            }
            tables.turning = Some(
                curves
                    .into_iter()
                    .map(|(key, f, y)| TurningRow {
                        key,
                        points: f.len(),
                        point: turning_point(&f, &y),
                        shape: crate::stats::curve_shape(&f, &y),
                    })
                    .collect(),
            );
        }
    }

    // Error ratio δ_e,max / δ_max, paired by draw with the error-free run at the same other axes.
    if ratio && any_zero {
        let mut r = csv::Reader::from_path(instances).map_err(csv_err(instances))?;
        let (ec, rc) = (err_col.unwrap_or(0), ratio_col.unwrap_or(0));
        let mut index: HashMap<Vec<String>, usize> = HashMap::new();
        let mut groups: Vec<(Vec<String>, Vec<f64>, u64)> = Vec::new();
        while r.read_record(&mut rec).map_err(csv_err(instances))? {
            if rec[ec].parse::<f64>().is_ok_and(|e| e == 0.0) {
                continue;
            }
            let key: Vec<String> = by_cols.iter().map(|&c| rec[c].to_string()).collect();
            let gi = *index.entry(key.clone()).or_insert_with(|| {
                groups.push((key, Vec::new(), 0));
                groups.len() - 1
            });
            let v: f64 = rec[rc].parse().unwrap_or(f64::NAN);
            let base = baseline.get(&pair_key(&rec)).copied();
            match base {
                Some(b) if counts_in_statistics(&rec[status_col]) && v.is_finite() => {
                    groups[gi].1.push(v / b)
                }
                _ => groups[gi].2 += 1,
            }
        }
        tables.error_ratio = Some(
            groups
                .into_iter()
                .map(|(key, mut v, excluded)| SummaryRow {
                    key,
                    metric: format!("{RATIO_METRIC}_ratio"),
                    excluded,
                    summary: summarize(&mut v),
                    numerical_error: f64::NAN,
                    checked: 0,
                    sensitive: false,
                    window_error: f64::NAN,
                    window_limited: false,
                })
                .collect(),
        );
    }
    Ok(tables)
}

fn summary_header(by: &[String]) -> Vec<String> {
    let mut h: Vec<String> = by.to_vec();
    h.extend(["metric", "n", "n_excluded"].map(String::from));
    h.extend(Summary::FIELDS.map(String::from));
    h
}

fn summary_fields(r: &SummaryRow) -> Vec<String> {
    let mut f = r.key.clone();
    f.push(r.metric.clone());
    f.push(r.summary.n.to_string());
    f.push(r.excluded.to_string());
    f.extend(r.summary.values().iter().map(|v| num(*v)));
    f
}

/// Writes a table whole or not at all (a kill mid-write must not leave a table cut at a row
/// boundary that plot and report would read as complete).
fn write_csv(
    path: &Path,
    header: Vec<String>,
    rows: impl Iterator<Item = Vec<String>>,
) -> Result<()> {
    super::atomic::write_csv(path, |w| {
        w.write_record(&header)?;
        for r in rows {
            w.write_record(&r)?;
        }
        Ok(())
    })
}

/// Columns summary.csv adds after the statistics: the error check's verdict per cell, then
/// the window's (harmonic runs; NaN and false for speed runs).
pub const ERROR_COLUMNS: [&str; 5] = [
    "numerical_error",
    "checked",
    "sensitive",
    "window_error",
    "window_limited",
];

/// The file of per-cell response classes.
pub const RESPONSES_FILE: &str = "responses.csv";

impl Tables {
    /// Writes the summary to `path`.
    pub fn write_summary(&self, path: &Path) -> Result<()> {
        let mut header = summary_header(&self.by);
        header.extend(ERROR_COLUMNS.map(String::from));
        write_csv(
            path,
            header,
            self.summary.iter().map(|r| {
                let mut f = summary_fields(r);
                f.push(num(r.numerical_error));
                f.push(r.checked.to_string());
                f.push(r.sensitive.to_string());
                f.push(num(r.window_error));
                f.push(r.window_limited.to_string());
                f
            }),
        )
    }

    /// Writes the response classes to `path` (harmonic runs); returns whether it wrote. Per
    /// cell: the instances of each class, and the median and largest periods settled and
    /// measured.
    pub fn write_responses(&self, path: &Path) -> Result<bool> {
        let Some(rows) = &self.responses else {
            return Ok(false);
        };
        let mut h = self.by.clone();
        h.push("n".into());
        h.extend(
            crate::observe::steady::Response::names()
                .iter()
                .map(|c| c.replace('-', "_")),
        );
        h.extend(
            [
                "settled_median",
                "settled_max",
                "measured_median",
                "measured_max",
            ]
            .map(String::from),
        );
        write_csv(
            path,
            h,
            rows.iter().map(|r| {
                let mut f = r.key.clone();
                f.push(r.counts.iter().sum::<u64>().to_string());
                f.extend(r.counts.iter().map(u64::to_string));
                for v in [&r.settled, &r.measured] {
                    let mut v = v.clone();
                    let s = summarize(&mut v);
                    f.push(num(s.p50));
                    f.push(num(s.max));
                }
                f
            }),
        )?;
        Ok(true)
    }

    /// The summary rows the error check marked sensitive.
    pub fn sensitive(&self) -> impl Iterator<Item = &SummaryRow> {
        self.summary.iter().filter(|r| r.sensitive)
    }

    /// Writes the turning points to `path` (when computed); returns whether it wrote.
    pub fn write_turning(&self, path: &Path) -> Result<bool> {
        let Some(rows) = &self.turning else {
            return Ok(false);
        };
        let mut h = self.turning_axes.clone();
        h.extend(["points", "kind", "index", "frequency", TURNING_METRIC].map(String::from));
        write_csv(
            path,
            h,
            rows.iter().map(|r| {
                let mut f = r.key.clone();
                f.push(r.points.to_string());
                match &r.point {
                    Some(p) => f.extend([
                        p.kind.name().to_string(),
                        p.index.to_string(),
                        num(p.frequency),
                        num(p.value),
                    ]),
                    None => f.extend([
                        "none".to_string(),
                        String::new(),
                        num(f64::NAN),
                        num(f64::NAN),
                    ]),
                }
                f
            }),
        )?;
        Ok(true)
    }

    /// Writes the error ratio to `path` (when computed); returns whether it wrote.
    pub fn write_error_ratio(&self, path: &Path) -> Result<bool> {
        let Some(rows) = &self.error_ratio else {
            return Ok(false);
        };
        write_csv(
            path,
            summary_header(&self.by),
            rows.iter().map(summary_fields),
        )?;
        Ok(true)
    }

    /// Writes summary.csv, turning_points.csv and error_ratio.csv (the latter two when they
    /// apply) into `dir`; returns the file names written.
    pub fn write_all(&self, dir: &Path) -> Result<Vec<String>> {
        let mut out = vec!["summary.csv".to_string()];
        self.write_summary(&dir.join("summary.csv"))?;
        if self.write_turning(&dir.join("turning_points.csv"))? {
            out.push("turning_points.csv".into());
        }
        if self.write_error_ratio(&dir.join("error_ratio.csv"))? {
            out.push("error_ratio.csv".into());
        }
        if self.write_responses(&dir.join(RESPONSES_FILE))? {
            out.push(RESPONSES_FILE.into());
        }
        Ok(out)
    }
}
