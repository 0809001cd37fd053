//! prsm: batch dynamics of planetary roller screw mechanisms.
//!
//! One model (`docs/model.md`, the project's complete specification), three integrators:
//! a WGSL fixed-step RK4 on the GPU, the same RK4 on the CPU (generic over f32/f64), and an
//! adaptive f64 RKF45 reference that validates both.

#![warn(missing_docs)]

pub mod accuracy;
pub mod analysis;
pub mod backend;
pub mod batch;
pub mod convergence;
pub mod error;
pub mod format;
pub mod gpu;
pub mod hash;
pub mod input;
pub mod metric;
pub mod model;
pub mod modes;
pub mod observe;
pub mod output;
pub mod peak;
pub mod plot;
pub mod progress;
pub mod report;
pub mod reproduce;
pub mod scenario;
pub mod sensitivity;
pub mod simd;
pub mod simulate;
pub mod solver;
pub mod spec;
pub mod stats;
pub mod suggest;
pub mod sweep;
pub mod unit;

pub use error::{PrsmError, Result};
