//! Library errors. Every variant carries the offending value so a user can act on the message.

use thiserror::Error;

/// Errors raised by the prsm library.
#[derive(Debug, Error)]
pub enum PrsmError {
    /// A model, scenario or solver parameter breaks a validation rule.
    #[error("{param} = {value}: {rule}")]
    InvalidParameter {
        /// Parameter name as written in the spec file (e.g. `model.clearance`).
        param: String,
        /// The rule that was broken, phrased so the fix is obvious.
        rule: String,
        /// The value that was given, as text.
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
    #[error("gpu: {message}")]
    Gpu {
        /// What went wrong, from wgpu or the runner.
        message: String,
    },
    /// File input/output failed.
    #[error("{path}: {source}")]
    Io {
        /// File involved.
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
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

    /// True for errors caused by user input (exit code 2 in the CLI). File errors count: every
    /// path the library opens was named by the user (a spec, a clearances file, an output dir).
    pub fn is_user_error(&self) -> bool {
        matches!(
            self,
            PrsmError::InvalidParameter { .. }
                | PrsmError::Spec { .. }
                | PrsmError::Clearances { .. }
                | PrsmError::Io { .. }
        )
    }
}
