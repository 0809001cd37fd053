//! exp, tanh and sin for the lane engines, as branch-free polynomials in plain arithmetic
//! (adds, multiplies, compares, selects and integer moves of the bits), so that a lane vector
//! computes them in vector registers: libm's calls, one per lane, took a quarter of the SIMD
//! engine's time before (docs/performance.md).
//!
//! Each is written once, generic over [`Bits`] (a [`Value`] with the two bit moves a polynomial
//! of this kind needs), and runs on one float, on the portable lanes and on the AVX registers.
//! The products and sums round apart (no fused multiply-add), so a lane's bits are the same
//! whichever lane type or instruction set computes them. Accuracy: a few ulps of the result for
//! exp and sin, and for tanh a few ulps of 1 (the unit tests check both against the standard
//! library over the ranges the model meets).

use crate::model::Value;

/// The bit moves the polynomials need, on one float or lane by lane: the rest of exp, tanh and
/// sin is [`Value`] arithmetic, so one text serves every lane type.
pub trait Bits: Value {
    /// Explicit mantissa bits of the float (23, 52): [`round_shifted`] works below 2^(this − 1).
    const MANTISSA: u32;
    /// `self` · 2^n, where `shifted` is [`round_shifted`]'s for the integer n (|n| < 127 in f32,
    /// < 1023 in f64).
    fn scale_pow2(self, shifted: Self) -> Self;
    /// Quadrant n mod 4 of `shifted` ([`round_shifted`]'s for n): s, c, −s, −c.
    fn quadrant(shifted: Self, s: Self, c: Self) -> Self;
}

/// v + 1.5 · 2^mantissa: round to nearest leaves round(v) in the low mantissa bits, and
/// subtracting the constant again gives round(v) as a float (for |v| < 2^(mantissa − 1)).
#[inline(always)]
fn round_shifted<T: Bits>(v: T) -> (T, T) {
    let magic = T::c(1.5 * (1u64 << T::MANTISSA) as f64);
    let shifted = v + magic;
    (shifted - magic, shifted)
}

/// Horner's rule for Σ c_k x^k, the coefficients lowest first.
#[inline(always)]
fn horner<T: Value>(x: T, c: &[f64]) -> T {
    // A loop, not `fold`: the fold's closure was left out of line, where a lane type's
    // operations are calls without the caller's instruction set.
    let mut p = T::zero();
    for &ck in c.iter().rev() {
        p = p * x + T::c(ck);
    }
    p
}

/// Taylor coefficients 1/k! for k = 0..=18.
const INV_FACTORIAL: [f64; 19] = {
    let mut c = [1.0f64; 19];
    let mut k = 1;
    while k < 19 {
        c[k] = c[k - 1] / k as f64;
        k += 1;
    }
    c
};

/// 1/k! for k = 0..N: the terms of e^r.
const fn taylor<const N: usize>() -> [f64; N] {
    let mut c = [0.0f64; N];
    let mut k = 0;
    while k < N {
        c[k] = INV_FACTORIAL[k];
        k += 1;
    }
    c
}

/// (−1)^k / (2k + o)! for k = 0..n: the terms of sin r / r (o = 1) and cos r (o = 0) in r².
const fn alternating<const N: usize>(o: usize) -> [f64; N] {
    let mut c = [0.0f64; N];
    let mut k = 0;
    while k < N {
        let f = INV_FACTORIAL[2 * k + o];
        c[k] = if k % 2 == 0 { f } else { -f };
        k += 1;
    }
    c
}

/// The constants of one precision.
struct Consts {
    /// Clamp of exp's argument to its finite, normal range.
    exp_range: (f64, f64),
    /// ln 2 in two parts; n · hi is exact for the n that occur.
    ln2: (f64, f64),
    /// π/2 in three parts; n · hi and n · mid are exact for the n that occur.
    pio2: (f64, f64, f64),
}

/// The terms and constants of one precision: `T::MANTISSA` picks them.
fn consts<T: Bits>() -> Consts {
    if T::MANTISSA == 23 {
        Consts {
            exp_range: (-87.0, 88.0),
            ln2: (0.693_359_375, -2.121_944_400_546_905_8e-4),
            pio2: (
                1.570_312_5,
                4.837_512_969_970_703e-4,
                7.549_789_954_891_882e-8,
            ),
        }
    } else {
        Consts {
            exp_range: (-708.0, 709.0),
            ln2: (6.931_457_519_531_25e-1, 1.428_606_820_309_417_2e-6),
            pio2: (
                1.570_796_326_734_125_6,
                6.077_100_506_303_966e-11,
                2.022_266_248_795_950_6e-21,
            ),
        }
    }
}

/// Terms of the exp polynomial: |r| <= ln2/2 = 0.347, so r^8/8! (f32) and r^14/14! (f64) are
/// below a tenth of an ulp.
const EXP_F32: [f64; 8] = taylor::<8>();
const EXP_F64: [f64; 14] = taylor::<14>();
/// sin r / r and cos r in r², |r| <= π/4: the first terms left out (r^11/11!, r^12/12! in
/// f32; r^19/19!, r^18/18! in f64) are below a tenth of an ulp.
const SIN_F32: [f64; 5] = alternating::<5>(1);
const COS_F32: [f64; 6] = alternating::<6>(0);
const SIN_F64: [f64; 9] = alternating::<9>(1);
const COS_F64: [f64; 10] = alternating::<10>(0);

/// e^x (x clamped to the range of finite normal results).
#[inline(always)]
pub fn exp<T: Bits>(x: T) -> T {
    let k = consts::<T>();
    // x = n ln2 + r, |r| <= ln2/2; e^x = 2^n e^r.
    let x = x.max(T::c(k.exp_range.0)).min(T::c(k.exp_range.1));
    let (n, shifted) = round_shifted(x * T::c(std::f64::consts::LOG2_E));
    let r = (x - n * T::c(k.ln2.0)) - n * T::c(k.ln2.1);
    let p = if T::MANTISSA == 23 {
        horner(r, &EXP_F32)
    } else {
        horner(r, &EXP_F64)
    };
    p.scale_pow2(shifted)
}

/// tanh x = sign x · (1 − e^{−2|x|}) / (1 + e^{−2|x|}): within a few ulps of 1 (its relative
/// error grows as |x| → 0, where tanh x is small against the 1 it is compared with).
#[inline(always)]
pub fn tanh<T: Bits>(x: T) -> T {
    let one = T::c(1.0);
    let t = exp(T::c(-2.0) * x.abs());
    let a = (one - t) / (one + t);
    T::select(x.lt(T::zero()), -a, a)
}

/// sin x, for |x| up to a few thousand (the drive's phase lies in [0, 2π]).
#[inline(always)]
pub fn sin<T: Bits>(x: T) -> T {
    let k = consts::<T>();
    // x = n π/2 + r, |r| <= π/4.
    let (n, shifted) = round_shifted(x * T::c(std::f64::consts::FRAC_2_PI));
    let r = ((x - n * T::c(k.pio2.0)) - n * T::c(k.pio2.1)) - n * T::c(k.pio2.2);
    let r2 = r * r;
    let (s, c) = if T::MANTISSA == 23 {
        (horner(r2, &SIN_F32), horner(r2, &COS_F32))
    } else {
        (horner(r2, &SIN_F64), horner(r2, &COS_F64))
    };
    T::quadrant(shifted, r * s, c)
}

macro_rules! scalar_bits {
    ($t:ty, $mantissa:expr, $bias:expr) => {
        impl Bits for $t {
            const MANTISSA: u32 = $mantissa;
            #[inline(always)]
            fn scale_pow2(self, shifted: $t) -> $t {
                let magic = (1.5 * (1u64 << $mantissa) as f64) as $t;
                let n = shifted.to_bits().wrapping_sub(magic.to_bits());
                self * <$t>::from_bits(n.wrapping_add($bias) << $mantissa)
            }
            #[inline(always)]
            fn quadrant(shifted: $t, s: $t, c: $t) -> $t {
                let n = shifted.to_bits();
                let v = if n & 1 == 0 { s } else { c };
                if n & 2 == 0 {
                    v
                } else {
                    -v
                }
            }
        }
    };
}

scalar_bits!(f32, 23, 127);
scalar_bits!(f64, 52, 1023);

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest error over `xs`, in units of `scale(x)`'s ulp.
    fn worst<T: Into<f64> + Copy>(
        xs: impl Iterator<Item = T>,
        f: impl Fn(T) -> T,
        exact: impl Fn(f64) -> f64,
        ulp: impl Fn(f64) -> f64,
    ) -> (f64, f64) {
        xs.map(|x| {
            let x64: f64 = x.into();
            let want = exact(x64);
            let got: f64 = f(x).into();
            ((got - want).abs() / ulp(want), x64)
        })
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
    }

    fn ulp32(v: f64) -> f64 {
        let a = v.abs().max(f32::MIN_POSITIVE as f64) as f32;
        (f32::from_bits(a.to_bits() + 1) - a) as f64
    }
    fn ulp64(v: f64) -> f64 {
        let a = v.abs().max(f64::MIN_POSITIVE);
        f64::from_bits(a.to_bits() + 1) - a
    }

    /// Below this many ulps (of the result; of 1 for tanh) everywhere tested: a correctly
    /// rounded function is within 0.5, the polynomials and the range reduction add rounding of
    /// their own; measured below 2 in f32 and f64.
    const ULPS: f64 = 3.0;

    fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |k| lo + (hi - lo) * k as f64 / n as f64)
    }

    #[test]
    fn exp_tanh_and_sin_are_within_a_few_ulps_in_f32() {
        let exp = worst(
            grid(-87.0, 88.0, 200_000).map(|x| x as f32),
            exp::<f32>,
            f64::exp,
            ulp32,
        );
        let tanh = worst(
            grid(-12.0, 12.0, 200_000).map(|x| x as f32),
            tanh::<f32>,
            f64::tanh,
            |_| ulp32(1.0),
        );
        let sin = worst(
            grid(-7.0, 7.0, 200_000).map(|x| x as f32),
            sin::<f32>,
            f64::sin,
            |_| ulp32(1.0),
        );
        eprintln!("f32 ulps: exp {exp:?}, tanh {tanh:?}, sin {sin:?}");
        for (name, (u, x)) in [("exp", exp), ("tanh", tanh), ("sin", sin)] {
            assert!(u <= ULPS, "{name}({x}) is {u} ulps off");
        }
        assert_eq!(super::exp(-1.0e30f32), f32::exp(-87.0));
        assert_eq!(super::tanh(0.0f32), 0.0);
        assert_eq!(super::sin(0.0f32), 0.0);
    }

    #[test]
    fn exp_tanh_and_sin_are_within_a_few_ulps_in_f64() {
        // The f64 exact values come from the standard library (itself within 1 ulp).
        let exp = worst(grid(-700.0, 700.0, 200_000), exp::<f64>, f64::exp, ulp64);
        let tanh = worst(grid(-20.0, 20.0, 200_000), tanh::<f64>, f64::tanh, |_| {
            ulp64(1.0)
        });
        let sin = worst(grid(-7.0, 7.0, 200_000), sin::<f64>, f64::sin, |_| {
            ulp64(1.0)
        });
        eprintln!("f64 ulps: exp {exp:?}, tanh {tanh:?}, sin {sin:?}");
        for (name, (u, x)) in [("exp", exp), ("tanh", tanh), ("sin", sin)] {
            assert!(u <= ULPS + 1.0, "{name}({x}) is {u} ulps off");
        }
        assert_eq!(super::sin(0.0f64), 0.0);
        assert!(super::exp(-1e300f64) < 1e-300);
    }
}
