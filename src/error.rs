//! Library errors. Every variant carries the offending value so a user can act on the message.

use thiserror::Error;

/// Errors raised by the prsm library.
#[derive(Debug, Error)]
pub enum PrsmError {
    /// A model, scenario or solver parameter breaks a validation rule.
    #[error("{param}{}: {rule}", if value.is_empty() { String::new() } else { format!(" = {value}") })]
    InvalidParameter {
        /// Parameter name as written in the spec file (e.g. `model.clearance`).
        param: String,
        /// The rule that was broken, phrased so the fix is obvious.
        rule: String,
        /// The value that was given, as text (empty where there is none to show: an unknown
        /// key is wrong whatever its value).
        value: String,
    },
    /// The spec file could not be read or parsed.
    #[error("{path}: {message}")]
    Spec {
        /// File the problem is in.
        path: String,
        /// What is wrong, with line and column where known.
        message: String,
    },
    /// A clearance file does not match the model's shape or is malformed.
    #[error("clearances file {path}: {message}")]
    Clearances {
        /// File the problem is in.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The adaptive integrator's step fell below the smallest step it can represent.
    #[error("RKF45 step underflow at t = {t:e} s (step {h:e} s)")]
    StepUnderflow {
        /// Simulated time where it happened, s.
        t: f64,
        /// The rejected step size, s.
        h: f64,
    },
    /// The adaptive integrator used more steps than allowed.
    #[error("RKF45 exceeded {max_steps} steps at t = {t:e} s")]
    StepLimit {
        /// Simulated time reached, s.
        t: f64,
        /// The step budget that ran out.
        max_steps: u64,
    },
    /// The state became NaN or infinite.
    #[error("state became non-finite at t = {t:e} s")]
    NonFinite {
        /// Simulated time where it happened, s.
        t: f64,
    },
    /// The GPU backend failed (no adapter, device lost, a buffer beyond the adapter's limits).
    /// The cause is a `crate::gpu::GpuError`, boxed so that this module, which every layer
    /// uses, depends on none of them (`gpu` converts its errors with `?`).
    #[error("gpu: {0}")]
    Gpu(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// File input/output failed.
    #[error("{path}: {source}")]
    Io {
        /// File involved.
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file could not be parsed or written (a malformed record, invalid UTF-8). Failures
    /// to open, read or write the file itself are [`PrsmError::Io`] (see [`PrsmError::csv`]).
    #[error("{path}: {source}")]
    Csv {
        /// File involved.
        path: String,
        /// Underlying error.
        #[source]
        source: csv::Error,
    },
    /// Serializing a record to JSON failed (the manifest, the validation report).
    #[error("{path}: {source}")]
    Json {
        /// File (or part of a file) being written.
        path: String,
        /// Underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// Drawing a plot failed.
    #[error("{path}: {source}")]
    Plot {
        /// SVG file being drawn.
        path: String,
        /// Underlying error, from the plotting backend.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A data file of a run directory is malformed or foreign: it lacks a column its own
    /// manifest (or the file format) says it has, or (a shard given to `prsm merge`) a row is
    /// cut short, has another field count than the header, or an id that is not the shard's.
    ///
    /// Not a user error (exit code 1, not 2): by the time a file's columns are looked up, the
    /// user's choices (the directory, `--by`, `--metric`, `--x`/`--y`) have been checked against
    /// the directory's manifest, and a directory without a readable manifest was already
    /// rejected as "not a prsm run directory" (a user error). What is left is a directory whose
    /// files disagree with each other (edited, damaged, or mixed from two runs) or a bug in
    /// the program that wrote them: no change to the command line fixes it.
    #[error("{path}: {message}")]
    DataFile {
        /// File the problem is in.
        path: String,
        /// What is wrong (the missing column; the line and what is wrong with it).
        message: String,
    },
    /// Another prsm command holds the run directory's lock (src/output/lock.rs): one writer
    /// at a time. A user error (exit code 2): run the command again once the holder is done.
    #[error("{dir} is in use by {holder}; waited {waited_s} s (set PRSM_LOCK_WAIT to wait longer), run this command again once it has ended")]
    Locked {
        /// The run directory.
        dir: String,
        /// Who holds it: pid, command and start time, as the holder wrote them.
        holder: String,
        /// How long this command waited, s.
        waited_s: f64,
    },
}

/// Result alias used across the library.
pub type Result<T, E = PrsmError> = std::result::Result<T, E>;

impl PrsmError {
    /// Shorthand for [`PrsmError::InvalidParameter`].
    pub fn invalid(
        param: impl Into<String>,
        rule: impl Into<String>,
        value: impl ToString,
    ) -> Self {
        PrsmError::InvalidParameter {
            param: param.into(),
            rule: rule.into(),
            value: value.to_string(),
        }
    }

    /// Shorthand for [`PrsmError::Io`] on `path`.
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        PrsmError::Io {
            path: path.display().to_string(),
            source,
        }
    }

    /// The error of CSV file `path`: [`PrsmError::Io`] when the file itself could not be
    /// opened, read or written, [`PrsmError::Csv`] when its content is at fault.
    pub fn csv(path: &std::path::Path, e: csv::Error) -> Self {
        let path = path.display().to_string();
        if e.is_io_error() {
            match e.into_kind() {
                csv::ErrorKind::Io(source) => PrsmError::Io { path, source },
                _ => unreachable!("is_io_error() promised an Io kind"),
            }
        } else {
            PrsmError::Csv { path, source: e }
        }
    }

    /// True for a failure of the storage itself rather than of the path named: a full disk, a
    /// quota, an I/O error of the device, a read-only filesystem (exit code 74, `EX_IOERR`,
    /// in the CLI). A scheduler may retry such a job elsewhere; a bad path never succeeds on
    /// retry, so a missing file, a refused permission or a directory where a file belongs
    /// stay user errors (exit code 2). See docs/reliability.md.
    pub fn is_io_failure(&self) -> bool {
        match self {
            PrsmError::Io { source, .. } => is_storage_failure(source),
            PrsmError::Csv { source, .. } => match source.kind() {
                csv::ErrorKind::Io(e) => is_storage_failure(e),
                _ => false,
            },
            _ => false,
        }
    }

    /// True for errors caused by user input (exit code 2 in the CLI). File errors count: every
    /// path the library opens was named by the user (a spec, a clearances file, an output dir),
    /// and so does a plot that cannot be drawn into the file named; unless the storage itself
    /// failed ([`PrsmError::is_io_failure`], checked first by the CLI). Not counted: numerical
    /// failures, the GPU, a malformed data file that prsm wrote itself ([`PrsmError::Csv`],
    /// [`PrsmError::DataFile`]: see there) and a record that cannot be serialized (a bug).
    pub fn is_user_error(&self) -> bool {
        match self {
            PrsmError::InvalidParameter { .. }
            | PrsmError::Spec { .. }
            | PrsmError::Clearances { .. }
            | PrsmError::Io { .. }
            | PrsmError::Plot { .. }
            | PrsmError::Locked { .. } => true,
            PrsmError::StepUnderflow { .. }
            | PrsmError::StepLimit { .. }
            | PrsmError::NonFinite { .. }
            | PrsmError::Gpu(_)
            | PrsmError::Csv { .. }
            | PrsmError::Json { .. }
            | PrsmError::DataFile { .. } => false,
        }
    }
}

/// True when `e` is the storage failing (see [`PrsmError::is_io_failure`]) rather than the
/// path being wrong.
pub fn is_storage_failure(e: &std::io::Error) -> bool {
    use std::io::ErrorKind as K;
    match e.kind() {
        K::NotFound
        | K::PermissionDenied
        | K::AlreadyExists
        | K::InvalidInput
        | K::InvalidData
        | K::IsADirectory
        | K::NotADirectory
        | K::DirectoryNotEmpty
        | K::InvalidFilename
        | K::BrokenPipe
        | K::UnexpectedEof
        | K::Unsupported => false,
        // StorageFull, QuotaExceeded, ReadOnlyFilesystem, WriteZero, an EIO (Other/Uncategorized)…
        _ => true,
    }
}
