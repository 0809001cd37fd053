//! The run directory's CSV files: `instances.csv` and `probes.csv` (streamed, appended and
//! flushed per batch), with the scans `--resume` needs.
//!
//! Numbers are written in Rust's shortest round-trip form (`{:e}`: `1.6e4`, `2e-5`, `NaN`), so
//! a value read back is the value written, and the same numbers always give the same bytes.

use crate::error::{PrsmError, Result};
use crate::observe::ProbeSeries;
use crate::simulate::Outcome;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Columns of `instances.csv` before the axes.
pub const LEAD_COLUMNS: &[&str] = &["instance", "draw"];
/// Columns of `instances.csv` between the axes and the metrics.
pub const STATUS_COLUMNS: &[&str] = &[
    "status",
    "steps",
    "energy_residual",
    "dt",
    "halvings",
    "checked",
    "response",
    "settled",
    "measured",
    "window_tol",
    "poincare",
];
/// The [`STATUS_COLUMNS`] that hold text: the status, the response class, and the Poincaré
/// samples (numbers joined by spaces). Every other column of `instances.csv` is a number (an
/// empty field where a run has none), which is how Python's DataFrames type them.
pub const TEXT_COLUMNS: &[&str] = &["status", "response", "poincare"];
/// Suffix of the per-metric numerical-error columns after the metrics (`x_amp_error`, …): the
/// relative change of the metric between the reported step and half of it, for the instances
/// the error check compared (NaN for the others, `inf` where one of the two runs failed).
pub const ERROR_SUFFIX: &str = "_error";

/// The numerical-error column of `metric`.
pub fn error_column(metric: &str) -> String {
    format!("{metric}{ERROR_SUFFIX}")
}

/// Suffix of the per-metric window-error columns after the numerical-error ones (harmonic
/// runs, `crate::observe::steady`): relative, in degrees for `phase_h1`.
pub const WINDOW_ERROR_SUFFIX: &str = "_window_error";

/// The window-error column of `metric`.
pub fn window_error_column(metric: &str) -> String {
    format!("{metric}{WINDOW_ERROR_SUFFIX}")
}

/// The metrics of `metrics` that have a window error (their registry line says how).
pub fn windowed<'a>(metrics: &'a [&'a str]) -> impl Iterator<Item = &'a str> + 'a {
    metrics
        .iter()
        .copied()
        .filter(|m| crate::metric::find(m).is_some_and(|d| d.window != crate::metric::Window::None))
}

/// A number as written in every CSV file.
pub fn num(x: f64) -> String {
    format!("{x:e}")
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> PrsmError + '_ {
    move |e| PrsmError::io(path, e)
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> PrsmError + '_ {
    move |e| PrsmError::csv(path, e)
}

/// The header of `instances.csv` for these axes and metrics.
pub fn instance_header(axes: &[&str], metrics: &[&str]) -> Vec<String> {
    LEAD_COLUMNS
        .iter()
        .chain(axes)
        .chain(STATUS_COLUMNS)
        .chain(metrics)
        .map(|s| s.to_string())
        .chain(metrics.iter().map(|m| error_column(m)))
        .chain(windowed(metrics).map(window_error_column))
        .collect()
}

/// Appends rows to a CSV file. Rows are held in memory until [`Appender::commit`] writes them
/// in one piece and syncs the file, so a row on disk always belongs to a committed batch (a
/// process killed during the write leaves at most a torn last batch, which `--resume` drops).
pub struct Appender {
    w: csv::Writer<Vec<u8>>,
    file: File,
    path: std::path::PathBuf,
    /// Rows since the last commit.
    batch_rows: u64,
    /// The seal of the file, for the files the manifest seals (`instances.csv`).
    sealer: Option<super::seal::Sealer>,
}

impl Appender {
    /// Opens `path` for appending; writes `header` when the file is new or empty, and commits
    /// it at once, so the file on disk is never left empty by a kill before the first rows.
    pub fn open(path: &Path, header: &[String]) -> Result<Self> {
        Self::open_with(path, header, None)
    }

    /// [`Appender::open`], keeping the file's seal ([`super::seal`]) from batch to batch: a new
    /// file's from its header on; an existing one of `rows` data rows is hashed once, and the
    /// marks of `earlier` (the seal its manifest recorded) within it are kept.
    pub fn open_sealed(
        path: &Path,
        header: &[String],
        rows: u64,
        earlier: Option<&super::seal::Seal>,
    ) -> Result<Self> {
        let existing = std::fs::symlink_metadata(path).is_ok_and(|m| m.len() > 0);
        let sealer = if existing {
            super::seal::Sealer::over_file(path, rows, earlier)?
        } else {
            super::seal::Sealer::default()
        };
        Self::open_with(path, header, Some(sealer))
    }

    fn open_with(
        path: &Path,
        header: &[String],
        sealer: Option<super::seal::Sealer>,
    ) -> Result<Self> {
        // O_NOFOLLOW: a symlink planted at the name must not carry rows out of the directory.
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .custom_flags(libc::O_NOFOLLOW)
            .open(path)
            .map_err(io_err(path))?;
        let empty = file.metadata().map_err(io_err(path))?.len() == 0;
        let mut a = Appender {
            w: Self::buffer(),
            file,
            path: path.to_path_buf(),
            batch_rows: 0,
            sealer,
        };
        if empty {
            a.row(header)?;
            a.batch_rows = 0;
            a.commit()?;
        }
        Ok(a)
    }

    /// The seal of what is committed so far (`None` for an appender opened without one).
    pub fn seal(&self) -> Option<super::seal::Seal> {
        self.sealer.as_ref().map(super::seal::Sealer::seal)
    }

    /// An empty in-memory batch.
    fn buffer() -> csv::Writer<Vec<u8>> {
        csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new())
    }

    /// Writes one row (in memory until the next commit).
    pub fn row<I, S>(&mut self, fields: I) -> Result<()>
    where
        I: IntoIterator<Item = S>,
        S: AsRef<[u8]>,
    {
        self.batch_rows += 1;
        self.w.write_record(fields).map_err(csv_err(&self.path))
    }

    /// Writes every row since the last commit to the file and syncs it to the disk.
    pub fn commit(&mut self) -> Result<()> {
        use std::io::Write;
        let batch = std::mem::replace(&mut self.w, Self::buffer())
            .into_inner()
            .map_err(|e| PrsmError::io(&self.path, e.into_error()))?;
        self.file.write_all(&batch).map_err(io_err(&self.path))?;
        self.file.sync_data().map_err(io_err(&self.path))?;
        if let Some(s) = self.sealer.as_mut() {
            s.feed(&batch, std::mem::take(&mut self.batch_rows));
            s.mark();
        }
        self.batch_rows = 0;
        Ok(())
    }
}

/// How the step of a reported run came about (the `halvings` and `checked` columns and the
/// per-metric errors of `instances.csv`).
#[derive(Debug, Clone, Copy, Default)]
pub struct StepRecord<'a> {
    /// Times the spec's step was halved for this run (cell refinement and the instance's own).
    pub halvings: u32,
    /// The error check's differences to the run at half the step, when it compared one.
    pub error: Option<&'a crate::accuracy::Difference>,
}

/// The fields of one `instances.csv` row; `poincare` is how many of a harmonic run's
/// Poincaré samples its `poincare` column holds (space-separated, `[output] poincare`).
pub fn instance_row(
    id: u64,
    draw: u64,
    axis_values: &[f64],
    out: &Outcome,
    step: StepRecord<'_>,
    metrics: &[&str],
    poincare: usize,
) -> Vec<String> {
    let m = &out.metrics;
    let mut row = Vec::with_capacity(
        LEAD_COLUMNS.len() + axis_values.len() + STATUS_COLUMNS.len() + metrics.len(),
    );
    row.push(id.to_string());
    row.push(draw.to_string());
    row.extend(axis_values.iter().map(|v| num(*v)));
    row.push(m.status.name().to_string());
    row.push(m.steps.to_string());
    row.push(num(m.energy_residual));
    row.push(num(m.dt));
    row.push(step.halvings.to_string());
    row.push(u8::from(step.error.is_some()).to_string());
    match &m.steady {
        Some(s) => {
            row.push(s.response.name());
            row.push(s.settled.to_string());
            row.push(s.measured.to_string());
            row.push(num(s.tol));
            let kept = &s.poincare[..s.poincare.len().min(poincare)];
            row.push(kept.iter().map(|&x| num(x)).collect::<Vec<_>>().join(" "));
        }
        None => row.extend(std::iter::repeat_n(String::new(), 5)),
    }
    for name in metrics {
        row.push(num(m.value(name)));
    }
    for name in metrics {
        row.push(num(step.error.map_or(f64::NAN, |d| d.estimate(name))));
    }
    for name in windowed(metrics) {
        let e = m
            .steady
            .as_ref()
            .and_then(|s| s.errors.iter().find(|(n, _)| *n == name).map(|p| p.1));
        row.push(num(e.unwrap_or(f64::NAN)));
    }
    row
}

/// Header of `probes.csv` (long format).
pub fn probe_header() -> Vec<String> {
    ["instance", "t", "channel", "value"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// Writes instance `id`'s probe series.
pub fn write_probes(w: &mut Appender, id: u64, p: &ProbeSeries) -> Result<()> {
    let ids = id.to_string();
    for (k, t) in p.times.iter().enumerate() {
        let ts = num(*t);
        for (c, vals) in p.channels.iter().zip(&p.values) {
            w.row([ids.as_str(), ts.as_str(), c.name(), num(vals[k]).as_str()])?;
        }
    }
    Ok(())
}

/// What a scan of an existing `instances.csv` found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scan {
    /// Complete rows.
    pub rows: u64,
    /// Id of the last complete row.
    pub last_id: Option<u64>,
    /// Rows per status name.
    pub status_counts: std::collections::BTreeMap<String, u64>,
    /// Rows the error check compared with a run at half their step.
    pub reruns: u64,
    /// Σ steps over the rows.
    pub steps: u64,
}

/// Opens `path` and reads it line by line (O(1) memory), offering each complete line (without
/// its line end) to `keep` until it returns `Ok(false)`; then truncates the file after the last
/// kept line, so a row cut short by a kill, and everything after a rejected line, is dropped.
fn truncate_after_kept(path: &Path, mut keep: impl FnMut(&str) -> Result<bool>) -> Result<File> {
    let mut f = OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(io_err(path))?;
    let mut r = BufReader::new(&mut f);
    let mut line = Vec::new();
    let mut pos: u64 = 0;
    let mut good_end: u64 = 0;
    loop {
        line.clear();
        let n = r.read_until(b'\n', &mut line).map_err(io_err(path))?;
        if n == 0 || line.last() != Some(&b'\n') {
            break;
        }
        pos += n as u64;
        let text = String::from_utf8_lossy(&line[..n - 1]);
        if !keep(text.trim_end_matches('\r'))? {
            break;
        }
        good_end = pos;
    }
    drop(r);
    f.set_len(good_end).map_err(io_err(path))?;
    Ok(f)
}

/// Keeps the header and every complete row of `path` whose field count matches it, in
/// ascending instance order, and truncates the file after the last such row (a row cut short
/// by a kill is dropped and will be run again). `header` must match the file's header; a file
/// without even a header is emptied, and the appender writes it again.
pub fn scan_and_truncate(path: &Path, header: &[String]) -> Result<Scan> {
    let want = header.join(",");
    let col = |name: &str| header.iter().position(|h| h == name);
    let (status_col, steps_col, rerun_col) = (col("status"), col("steps"), col("checked"));
    let mut scan = Scan::default();
    let mut first = true;
    let mut f = truncate_after_kept(path, |text| {
        if first {
            first = false;
            if text != want {
                return Err(PrsmError::invalid(
                    "--resume",
                    format!(
                        "{} has another header than this sweep writes; use --force to start over",
                        path.display()
                    ),
                    text,
                ));
            }
            return Ok(true);
        }
        let fields: Vec<&str> = text.split(',').collect();
        if fields.len() != header.len() {
            return Ok(false);
        }
        let Ok(id) = fields[0].parse::<u64>() else {
            return Ok(false);
        };
        if scan.last_id.is_some_and(|l| id <= l) {
            return Err(PrsmError::invalid(
                "--resume",
                format!(
                    "{} is out of order at instance {id}; use --force to start over",
                    path.display()
                ),
                id,
            ));
        }
        scan.last_id = Some(id);
        scan.rows += 1;
        if let Some(c) = status_col {
            *scan.status_counts.entry(fields[c].to_string()).or_default() += 1;
        }
        if let Some(c) = steps_col {
            scan.steps += fields[c].parse::<u64>().unwrap_or(0);
        }
        if rerun_col.is_some_and(|c| fields[c] == "1") {
            scan.reruns += 1;
        }
        Ok(true)
    })?;
    f.seek(SeekFrom::End(0)).map_err(io_err(path))?;
    Ok(scan)
}

/// Truncates `probes.csv` before the first row of an instance after `last_id` (or a cut row).
pub fn truncate_probes(path: &Path, last_id: Option<u64>) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let mut first = true;
    truncate_after_kept(path, |text| {
        if first {
            first = false;
            return Ok(true);
        }
        let fields: Vec<&str> = text.trim_end().split(',').collect();
        let id = fields.first().and_then(|s| s.parse::<u64>().ok());
        Ok(matches!((id, last_id), (Some(id), Some(last)) if fields.len() == 4 && id <= last))
    })?;
    Ok(())
}

/// The rows of a side file (`pending.csv`, `pending_probes.csv`: rows committed out of id
/// order, see src/sweep/runner.rs) whose id (first field) `want` accepts, as (id, line without
/// its line end), in file order. Only a torn tail can be wrong in an append-only file: the file
/// is truncated after its last complete row with `header`'s field count, so that appends
/// continue on a line of their own. A file whose header is another one is an error (a foreign
/// file is not silently dropped).
pub fn read_pending(
    path: &Path,
    header: &[String],
    mut want: impl FnMut(u64) -> bool,
) -> Result<Vec<(u64, String)>> {
    if !path.exists() {
        return Ok(vec![]);
    }
    let head = header.join(",");
    // The header first, so that a foreign file is refused before anything is truncated.
    let mut top = String::new();
    BufReader::new(File::open(path).map_err(io_err(path))?)
        .read_line(&mut top)
        .map_err(io_err(path))?;
    let top = top.trim_end_matches(['\n', '\r']);
    if !top.is_empty() && top != head {
        return Err(PrsmError::invalid(
            "--resume",
            format!(
                "{} has another header than this sweep writes; use --force to start over",
                path.display()
            ),
            top,
        ));
    }
    let mut first = true;
    let mut rows = Vec::new();
    truncate_after_kept(path, |text| {
        if std::mem::take(&mut first) {
            return Ok(true);
        }
        let fields = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(text.as_bytes())
            .records()
            .next()
            .and_then(|r| r.ok());
        let Some(rec) = fields.filter(|r| r.len() == header.len()) else {
            return Ok(false);
        };
        let Ok(id) = rec[0].parse::<u64>() else {
            return Ok(false);
        };
        if want(id) {
            rows.push((id, text.to_string()));
        }
        Ok(true)
    })?;
    Ok(rows)
}

impl Appender {
    /// Writes one row given as a line of CSV text as this appender writes them (a row read
    /// back from a side file): parsed and written again, so its bytes are those of the
    /// original row.
    pub fn line(&mut self, text: &str) -> Result<()> {
        let rec = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(text.as_bytes())
            .records()
            .next()
            .transpose()
            .map_err(csv_err(&self.path))?
            .unwrap_or_default();
        self.row(&rec)
    }
}
