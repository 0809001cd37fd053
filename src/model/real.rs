//! The number types the model is generic over.
//!
//! [`Value`] is the arithmetic of the right-hand side, the energy and the RK4 step: one float
//! (f32, f64) or a vector of lanes, each lane an independent instance (`crate::simd`). Branches
//! on a value are written as a comparison to a mask and a [`Value::select`], so one generic code
//! runs on both. [`Real`] adds what only one float has (ordering, `sin`, widening): f64 on the
//! reference and CPU paths, f32 to mirror the GPU kernel bit for bit where Rust and WGSL round
//! alike.

use std::fmt::{Debug, Display};
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// The operations the model's arithmetic uses, on one float or lane by lane on a vector.
///
/// Every operation is the IEEE one of the scalar type, lane by lane, so a lane of a vector
/// computes exactly what the scalar does for its instance.
pub trait Value:
    Copy
    + Debug
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// The result of a comparison: `bool` for one float, one flag per lane for a vector.
    type Mask: Copy;

    /// Converts an f64 constant (rounding to nearest for f32), in every lane.
    fn c(v: f64) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// e^x.
    fn exp(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// The larger of the two; if one is NaN, the other (as `f64::max`).
    fn max(self, o: Self) -> Self;
    /// The smaller of the two; if one is NaN, the other (as `f64::min`).
    fn min(self, o: Self) -> Self;
    /// self > o.
    fn gt(self, o: Self) -> Self::Mask;
    /// self >= o.
    fn ge(self, o: Self) -> Self::Mask;
    /// self < o.
    fn lt(self, o: Self) -> Self::Mask;
    /// `a` where `m` holds, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether `m` holds in any lane.
    fn any(m: Self::Mask) -> bool;

    /// self · a + b. One float rounds the product and the sum apart (the order the scalar
    /// paths have always had, so their bits stay); a vector of lanes fuses them (one rounding:
    /// a multiply-add instruction where the CPU has one).
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        self * a + b
    }
    /// self where self > 0, else +0 (NaN included): max(x, 0) without the NaN-aware max's
    /// extra instructions.
    #[inline(always)]
    fn positive(self) -> Self {
        let zero = Self::zero();
        Self::select(self.gt(zero), self, zero)
    }

    /// 0.
    #[inline(always)]
    fn zero() -> Self {
        Self::c(0.0)
    }
    /// −∞.
    #[inline(always)]
    fn neg_infinity() -> Self {
        Self::c(f64::NEG_INFINITY)
    }
}

/// One float the model can be evaluated in.
pub trait Real: Value<Mask = bool> + PartialOrd + Display + Default {
    /// Widens to f64.
    fn f64(self) -> f64;
    /// 1.
    fn one() -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// Whether the flank sums of a fully engaged interface may come from its series
    /// (src/model/series.rs): true where the series' truncation is below this float's
    /// rounding of the thread loop (f32), false where it is not (f64).
    const ENGAGED_SERIES: bool;
}

macro_rules! scalar {
    ($t:ty, $series:expr) => {
        impl Value for $t {
            type Mask = bool;
            #[inline(always)]
            fn c(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                <$t>::max(self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                <$t>::min(self, o)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> bool {
                self > o
            }
            #[inline(always)]
            fn ge(self, o: Self) -> bool {
                self >= o
            }
            #[inline(always)]
            fn lt(self, o: Self) -> bool {
                self < o
            }
            #[inline(always)]
            fn select(m: bool, a: Self, b: Self) -> Self {
                if m {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn any(m: bool) -> bool {
                m
            }
        }

        impl Real for $t {
            const ENGAGED_SERIES: bool = $series;
            #[inline(always)]
            fn f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn one() -> Self {
                1.0
            }
            #[inline(always)]
            fn sin(self) -> Self {
                <$t>::sin(self)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}

scalar!(f64, false);
scalar!(f32, true);

#[cfg(test)]
mod tests {
    use super::*;

    /// The select of a scalar is the branch it replaces, NaN and signed zeros included.
    #[test]
    fn scalar_select_and_max_are_the_branches() {
        for (a, b) in [(1.0f64, 2.0), (-0.0, 0.0), (f64::NAN, 1.0), (3.0, f64::NAN)] {
            assert_eq!(
                Value::max(a, b).to_bits(),
                num_traits::Float::max(a, b).to_bits()
            );
            assert_eq!(
                Value::min(a, b).to_bits(),
                num_traits::Float::min(a, b).to_bits()
            );
            let s = <f64 as Value>::select(a.gt(b), a, b);
            assert_eq!(s.to_bits(), if a > b { a } else { b }.to_bits());
        }
        assert!(!<f32 as Value>::any(f32::NAN.lt(0.0)));
        assert_eq!(<f32 as Value>::neg_infinity(), f32::NEG_INFINITY);
    }
}
