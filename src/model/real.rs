//! The floating-point type the right-hand side is generic over: f64 on the reference and CPU
//! paths, f32 to mirror the GPU kernel bit for bit where Rust and WGSL round alike.

use num_traits::Float;
use std::fmt::{Debug, Display};
use std::ops::{AddAssign, MulAssign, SubAssign};

/// A float the model can be evaluated in.
pub trait Real:
    Float + AddAssign + SubAssign + MulAssign + Debug + Display + Default + Send + Sync + 'static
{
    /// Converts an f64 constant (rounding to nearest for f32).
    fn c(v: f64) -> Self;
    /// Widens to f64.
    fn f64(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn c(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline(always)]
    fn c(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self as f64
    }
}
