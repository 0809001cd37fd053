//! Integrators: fixed-step RK4 (generic precision, integer time) and adaptive RKF45 (f64).

pub mod rk4;
pub mod rkf45;

pub use rk4::{Rk4, Stage};
pub use rkf45::{Rkf45, Rkf45Config, Stats, System};
