//! Lane vectors as AVX registers (x86-64 with AVX2 and FMA): [`F32x8`], eight f32 in one
//! `__m256`, and [`F64x4`], four f64 in one `__m256d`, each operation one instruction.
//!
//! The portable [`super::Pack`] leaves the choice of instructions to the compiler's
//! vectoriser, which reversed the lanes of the flank sums' accumulators in some of the inlined
//! copies of the loop (two cross-lane shuffles per thread, docs/performance.md). These types
//! leave it nothing to choose. The operations are the IEEE ones of the lanes, as `Pack`'s are,
//! with `mul_add` fused: a lane's bits are the same in either type.
//!
//! Safety: every operation is an AVX, AVX2 or FMA instruction. A value of these types may exist
//! only on a CPU with all three, which [`avx2_fma`] reports: the lane engine builds them only
//! behind that check (`super::engine`, which asserts it through [`Lanes::supported`]).

use super::lanes::Lanes;
use super::math::{self, Bits};
use crate::model::Value;
use std::arch::x86_64::*;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Whether this CPU runs the instructions of [`F32x8`] and [`F64x4`].
pub fn avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// What the register lane types of this module and of [`super::avx512`] share, written once:
/// each has `splat`, `to_array` and `from_array` of its own, and these are built on them.
macro_rules! register_common {
    // Debug and PartialEq through the lanes' array.
    (@traits $name:ident) => {
        impl std::fmt::Debug for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.debug_tuple(stringify!($name))
                    .field(&self.to_array())
                    .finish()
            }
        }

        impl PartialEq for $name {
            fn eq(&self, o: &Self) -> bool {
                self.to_array() == o.to_array()
            }
        }
    };
    // The lane accessors and sin of `Lanes`, inside its impl.
    (@lanes $s:ty, $n:expr) => {
        type Scalar = $s;
        const LANES: usize = $n;
        #[inline(always)]
        fn from_fn(f: impl FnMut(usize) -> $s) -> Self {
            Self::from_array(std::array::from_fn(f))
        }
        #[inline(always)]
        fn lane(&self, i: usize) -> $s {
            self.to_array()[i]
        }
        #[inline(always)]
        fn set_lane(&mut self, i: usize, v: $s) {
            let mut a = self.to_array();
            a[i] = v;
            *self = Self::from_array(a);
        }
        #[inline(always)]
        fn write_lanes(self, out: &mut [$s]) {
            out.copy_from_slice(&self.to_array());
        }
        #[inline(always)]
        fn sin(self) -> Self {
            math::sin(self)
        }
    };
    // One arithmetic operator and its assigning form, one instruction.
    (@binary $name:ident, $tr:ident, $f:ident, $atr:ident, $af:ident, $op:ident) => {
        impl $tr for $name {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                // SAFETY: see the type's impl.
                $name(unsafe { $op(self.0, o.0) })
            }
        }
        impl $atr for $name {
            #[inline(always)]
            fn $af(&mut self, o: Self) {
                *self = $tr::$f(*self, o);
            }
        }
    };
}
pub(super) use register_common;

macro_rules! avx_lanes {
    (
        $name:ident, $s:ty, $reg:ty, $n:expr, $doc:literal,
        set1: $set1:ident, load: $load:ident, store: $store:ident,
        add: $add:ident, sub: $sub:ident, mul: $mul:ident, div: $div:ident,
        sqrt: $sqrt:ident, fmadd: $fmadd:ident, max: $max:ident, min: $min:ident,
        cmp: $cmp:ident, blendv: $blendv:ident, or: $or:ident, and: $and:ident, andnot: $andnot:ident,
        xor: $xor:ident, movemask: $movemask:ident,
        int: ($bits:ty, $cast_i:ident, $cast_f:ident, $addi:ident, $slli:ident, $set1i:ident, $itype:ty),
        mantissa: $mantissa:expr, bias: $bias:expr
    ) => {
        #[doc = $doc]
        #[derive(Clone, Copy)]
        #[repr(transparent)]
        pub struct $name($reg);

        // SAFETY (every `unsafe` block of this impl): the instructions are AVX/AVX2/FMA ones,
        // and a value of this type exists only on a CPU that has them (module docs).
        impl $name {
            #[inline(always)]
            fn splat(v: $s) -> Self {
                $name(unsafe { $set1(v) })
            }
            #[inline(always)]
            fn to_array(self) -> [$s; $n] {
                let mut a = [0.0 as $s; $n];
                unsafe { $store(a.as_mut_ptr(), self.0) };
                a
            }
            #[inline(always)]
            fn from_array(a: [$s; $n]) -> Self {
                $name(unsafe { $load(a.as_ptr()) })
            }
            #[inline(always)]
            fn cmp<const P: i32>(self, o: Self) -> Self {
                $name(unsafe { $cmp::<P>(self.0, o.0) })
            }
        }

        register_common!(@traits $name);

        register_common!(@binary $name, Add, add, AddAssign, add_assign, $add);
        register_common!(@binary $name, Sub, sub, SubAssign, sub_assign, $sub);
        register_common!(@binary $name, Mul, mul, MulAssign, mul_assign, $mul);

        impl Div for $name {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                $name(unsafe { $div(self.0, o.0) })
            }
        }

        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                $name(unsafe { $xor(self.0, $set1(-0.0)) })
            }
        }

        impl Value for $name {
            /// All ones in the lanes where the comparison holds.
            type Mask = $name;

            #[inline(always)]
            fn c(v: f64) -> Self {
                Self::splat(v as $s)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $name(unsafe { $sqrt(self.0) })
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
            fn abs(self) -> Self {
                $name(unsafe { $andnot($set1(-0.0), self.0) })
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                // The instruction gives `o` where either is NaN; `f64::max` gives the other one.
                let m = $name(unsafe { $max(self.0, o.0) });
                Self::select(o.cmp::<_CMP_UNORD_Q>(o), self, m)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                let m = $name(unsafe { $min(self.0, o.0) });
                Self::select(o.cmp::<_CMP_UNORD_Q>(o), self, m)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> Self {
                self.cmp::<_CMP_GT_OQ>(o)
            }
            #[inline(always)]
            fn ge(self, o: Self) -> Self {
                self.cmp::<_CMP_GE_OQ>(o)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> Self {
                self.cmp::<_CMP_LT_OQ>(o)
            }
            #[inline(always)]
            fn select(m: Self, a: Self, b: Self) -> Self {
                $name(unsafe { $blendv(b.0, a.0, m.0) })
            }
            #[inline(always)]
            fn any(m: Self) -> bool {
                unsafe { $movemask(m.0) != 0 }
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                $name(unsafe { $fmadd(self.0, a.0, b.0) })
            }
            #[inline(always)]
            fn positive(self) -> Self {
                // max gives its second operand, +0, where x is NaN, as the select would.
                $name(unsafe { $max(self.0, $set1(0.0)) })
            }
        }

        impl Bits for $name {
            const MANTISSA: u32 = $mantissa;
            #[inline(always)]
            fn scale_pow2(self, shifted: Self) -> Self {
                let magic = (1.5 * (1u64 << $mantissa) as f64) as $s;
                let add = ($bias as $bits).wrapping_sub(magic.to_bits()) as $itype;
                // SAFETY: see the type's impl.
                let scale = unsafe {
                    $cast_f($slli::<$mantissa>($addi($cast_i(shifted.0), $set1i(add))))
                };
                self * $name(scale)
            }
            #[inline(always)]
            fn quadrant(shifted: Self, s: Self, c: Self) -> Self {
                const W: i32 = <$bits>::BITS as i32;
                // SAFETY: see the type's impl. Bit 0 of n moved to the sign bit picks cos (the
                // blend reads sign bits); bit 1 moved there, alone, negates.
                unsafe {
                    let n = $cast_i(shifted.0);
                    let v = $blendv(s.0, c.0, $cast_f($slli::<{ W - 1 }>(n)));
                    let flip = $and($cast_f($slli::<{ W - 2 }>(n)), $set1(-0.0));
                    $name($xor(v, flip))
                }
            }
        }

        impl Lanes for $name {
            register_common!(@lanes $s, $n);
            #[inline(always)]
            fn nonfinite_lanes(y: &[Self]) -> u64 {
                // x − x is 0 for a finite x and NaN for ±∞ and NaN.
                let mut bad = Self::splat(0.0);
                for &v in y {
                    let d = v - v;
                    bad = $name(unsafe { $or(bad.0, d.cmp::<_CMP_UNORD_Q>(d).0) });
                }
                unsafe { $movemask(bad.0) as u64 }
            }
            fn supported() -> bool {
                avx2_fma()
            }
        }
    };
}

avx_lanes!(
    F32x8, f32, __m256, 8, "Eight f32 lanes in one AVX register.",
    set1: _mm256_set1_ps, load: _mm256_loadu_ps, store: _mm256_storeu_ps,
    add: _mm256_add_ps, sub: _mm256_sub_ps, mul: _mm256_mul_ps, div: _mm256_div_ps,
    sqrt: _mm256_sqrt_ps, fmadd: _mm256_fmadd_ps, max: _mm256_max_ps, min: _mm256_min_ps,
    cmp: _mm256_cmp_ps, blendv: _mm256_blendv_ps, or: _mm256_or_ps, and: _mm256_and_ps, andnot: _mm256_andnot_ps,
    xor: _mm256_xor_ps, movemask: _mm256_movemask_ps,
    int: (u32, _mm256_castps_si256, _mm256_castsi256_ps, _mm256_add_epi32, _mm256_slli_epi32,
          _mm256_set1_epi32, i32),
    mantissa: 23, bias: 127
);

avx_lanes!(
    F64x4, f64, __m256d, 4, "Four f64 lanes in one AVX register.",
    set1: _mm256_set1_pd, load: _mm256_loadu_pd, store: _mm256_storeu_pd,
    add: _mm256_add_pd, sub: _mm256_sub_pd, mul: _mm256_mul_pd, div: _mm256_div_pd,
    sqrt: _mm256_sqrt_pd, fmadd: _mm256_fmadd_pd, max: _mm256_max_pd, min: _mm256_min_pd,
    cmp: _mm256_cmp_pd, blendv: _mm256_blendv_pd, or: _mm256_or_pd, and: _mm256_and_pd, andnot: _mm256_andnot_pd,
    xor: _mm256_xor_pd, movemask: _mm256_movemask_pd,
    int: (u64, _mm256_castpd_si256, _mm256_castsi256_pd, _mm256_add_epi64, _mm256_slli_epi64,
          _mm256_set1_epi64x, i64),
    mantissa: 52, bias: 1023
);
