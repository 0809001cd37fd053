//! Lane vectors: `N` instances side by side, one per lane, with the model's arithmetic
//! ([`Value`]) lane by lane.
//!
//! A [`Pack`] is a plain array and every operation a loop over its lanes, written so that the
//! compiler turns it into vector instructions of whatever width the calling function is built
//! for (`super::engine` builds its hot loop once for the baseline, once for AVX2 with FMA and
//! once for AVX-512F).
//! Each lane computes one IEEE operation per operation, the same on every instruction set:
//! `mul_add` is fused everywhere (one instruction with FMA, a correctly rounded library call
//! without), and exp and tanh are the polynomials of [`super::math`], not libm's calls.

use super::math::{self, Bits};
use crate::model::{Real, Value};
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// `N` values of the float `S`, one per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub struct Pack<S, const N: usize>(pub [S; N]);

/// A lane vector: a [`Value`] made of `LANES` scalars.
pub trait Lanes: Value {
    /// The float of one lane.
    type Scalar: Real;
    /// Number of lanes.
    const LANES: usize;
    /// The vector whose lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> Self::Scalar) -> Self;
    /// Lane `i`.
    fn lane(&self, i: usize) -> Self::Scalar;
    /// Sets lane `i` to `v`.
    fn set_lane(&mut self, i: usize, v: Self::Scalar);
    /// Bit `l` set where lane `l` of some value of `y` is infinite or NaN.
    fn nonfinite_lanes(y: &[Self]) -> u64;
    /// sin of every lane ([`math::sin`]).
    fn sin(self) -> Self;
    /// Writes lane `i` to `out[i]` (`out.len() == LANES`).
    fn write_lanes(self, out: &mut [Self::Scalar]);
    /// Whether this CPU runs the type's instructions (the engine asserts it before building
    /// one; a portable type runs everywhere).
    fn supported() -> bool {
        true
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl<S: Real, const N: usize> $tr for Pack<S, N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Pack(std::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
        impl<S: Real, const N: usize> $atr for Pack<S, N> {
            #[inline(always)]
            fn $af(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    };
}

binary!(Add, add, AddAssign, add_assign, +);
binary!(Sub, sub, SubAssign, sub_assign, -);
binary!(Mul, mul, MulAssign, mul_assign, *);

impl<S: Real, const N: usize> Div for Pack<S, N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Pack(std::array::from_fn(|i| self.0[i] / o.0[i]))
    }
}

impl<S: Real, const N: usize> Neg for Pack<S, N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Pack(self.0.map(|v| -v))
    }
}

impl<S: Real, const N: usize> Pack<S, N> {
    #[inline(always)]
    fn map(self, f: impl Fn(S) -> S) -> Self {
        Pack(self.0.map(f))
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(S, S) -> S) -> Self {
        Pack(std::array::from_fn(|i| f(self.0[i], o.0[i])))
    }
}

/// The [`Value`] of lanes of one float type. The mask is one integer of the float's width per
/// lane (all ones or zero), as vector compares produce it, so that the compiler keeps masks,
/// compares and selects at the full vector width.
macro_rules! lanes_of {
    ($s:ty, $bits:ty) => {
        impl<const N: usize> Value for Pack<$s, N> {
            type Mask = [$bits; N];

            #[inline(always)]
            fn c(v: f64) -> Self {
                Pack([v as $s; N])
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                self.map(<$s>::sqrt)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                math::exp(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                math::tanh(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                Pack(std::array::from_fn(|i| self.0[i].mul_add(a.0[i], b.0[i])))
            }
            #[inline(always)]
            fn positive(self) -> Self {
                // The compare-and-select form the compiler turns into one max instruction.
                self.map(|x| if x > 0.0 { x } else { 0.0 })
            }
            #[inline(always)]
            fn abs(self) -> Self {
                self.map(<$s>::abs)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                self.zip(o, <$s>::max)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                self.zip(o, <$s>::min)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> [$bits; N] {
                std::array::from_fn(|i| <$bits>::from(self.0[i] > o.0[i]).wrapping_neg())
            }
            #[inline(always)]
            fn ge(self, o: Self) -> [$bits; N] {
                std::array::from_fn(|i| <$bits>::from(self.0[i] >= o.0[i]).wrapping_neg())
            }
            #[inline(always)]
            fn lt(self, o: Self) -> [$bits; N] {
                std::array::from_fn(|i| <$bits>::from(self.0[i] < o.0[i]).wrapping_neg())
            }
            #[inline(always)]
            fn select(m: [$bits; N], a: Self, b: Self) -> Self {
                Pack(std::array::from_fn(|i| {
                    <$s>::from_bits((a.0[i].to_bits() & m[i]) | (b.0[i].to_bits() & !m[i]))
                }))
            }
            #[inline(always)]
            fn any(m: [$bits; N]) -> bool {
                m.iter().fold(0, |acc, &b| acc | b) != 0
            }
        }
    };
}

lanes_of!(f64, u64);
lanes_of!(f32, u32);

impl<S: Real + Bits, const N: usize> Bits for Pack<S, N>
where
    Pack<S, N>: Value,
{
    const MANTISSA: u32 = S::MANTISSA;
    #[inline(always)]
    fn scale_pow2(self, shifted: Self) -> Self {
        Pack(std::array::from_fn(|i| self.0[i].scale_pow2(shifted.0[i])))
    }
    #[inline(always)]
    fn quadrant(shifted: Self, s: Self, c: Self) -> Self {
        Pack(std::array::from_fn(|i| {
            S::quadrant(shifted.0[i], s.0[i], c.0[i])
        }))
    }
}

impl<S: Real + Bits, const N: usize> Lanes for Pack<S, N>
where
    Pack<S, N>: Value,
{
    type Scalar = S;
    const LANES: usize = N;
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> S) -> Self {
        Pack(std::array::from_fn(f))
    }
    #[inline(always)]
    fn lane(&self, i: usize) -> S {
        self.0[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, v: S) {
        self.0[i] = v;
    }
    #[inline(always)]
    fn nonfinite_lanes(y: &[Self]) -> u64 {
        let mut bad = [false; N];
        for v in y {
            for (b, x) in bad.iter_mut().zip(v.0) {
                *b |= !x.is_finite();
            }
        }
        bad.iter()
            .enumerate()
            .fold(0, |m, (l, &b)| m | (u64::from(b) << l))
    }
    #[inline(always)]
    fn sin(self) -> Self {
        math::sin(self)
    }
    #[inline(always)]
    fn write_lanes(self, out: &mut [S]) {
        out.copy_from_slice(&self.0);
    }
}

/// f64 lanes of the `cpu-simd` backend without AVX2 (the portable build): eight (on this
/// project's 2-core AVX-512 machine 8 ran faster than 4 in the runs made, within their noise:
/// two independent chains hide the latency of the square roots).
pub type F64s = Pack<f64, 8>;
/// f32 lanes of the `cpu-simd-f32` backend without AVX2 (the portable build): eight.
pub type F32s = Pack<f32, 8>;

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lane computes what the scalar computes, bit for bit, NaN and zeros included; exp,
    /// tanh and sin are the lane polynomials, lane by lane, and mul_add is fused.
    #[test]
    fn lanes_are_the_scalar_operations() {
        type F64s = Pack<f64, 4>;
        type Op = (&'static str, fn(f64, f64) -> f64, fn(F64s, F64s) -> F64s);
        let a = Pack([1.5f64, -0.0, f64::NAN, 3e-310]);
        let b = Pack([2.0f64, 0.0, 1.0, -7.0]);
        let ops: [Op; 9] = [
            ("max", |x, y| Value::max(x, y), |x, y| x.max(y)),
            ("min", |x, y| Value::min(x, y), |x, y| x.min(y)),
            ("div", |x, y| x / y, |x, y| x / y),
            ("sqrt", |x, _| Value::sqrt(x), |x, _| x.sqrt()),
            ("exp", |x, _| math::exp(x), |x, _| x.exp()),
            ("tanh", |x, _| math::tanh(x), |x, _| x.tanh()),
            ("sin", |x, _| math::sin(x), |x, _| Lanes::sin(x)),
            (
                "mul_add",
                |x, y| x.mul_add(y, 0.25),
                |x, y| Value::mul_add(x, y, F64s::c(0.25)),
            ),
            (
                "positive",
                |x, _| if x > 0.0 { x } else { 0.0 },
                |x, _| Value::positive(x),
            ),
        ];
        for (name, s, v) in ops {
            let r = v(a, b);
            for i in 0..4 {
                assert_eq!(r.0[i].to_bits(), s(a.0[i], b.0[i]).to_bits(), "{name} {i}");
            }
        }
        let m = a.gt(b);
        assert_eq!(m, [0, 0, 0, u64::MAX]);
        assert!(<F64s as Value>::any(m));
        assert!(!<F64s as Value>::any(a.lt(F64s::c(-1.0))));
        assert_eq!(<F64s as Value>::select(m, a, b).0[3], 3e-310);
    }
}
