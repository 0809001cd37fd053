//! Lane vectors as AVX-512 registers (x86-64 with AVX-512F): [`F32x16`], sixteen f32 in one
//! `__m512`, and [`F64x8`], eight f64 in one `__m512d`, each operation one instruction (two
//! for the NaN-aware max and min, as in [`super::avx`]).
//!
//! The comparisons give a mask register (`__mmask16`, `__mmask8`), one bit per lane, and a
//! select is a masked blend. The operations are the IEEE ones of the lanes, as those of
//! [`super::avx`] and [`super::Pack`] are, with `mul_add` fused: a lane's bits are the same in
//! every lane type (tests/simd.rs runs one batch on each instruction set this CPU has).
//!
//! Safety: every operation is an AVX-512F instruction. A value of these types may exist only on
//! a CPU that has AVX-512F, which [`avx512`] reports: the lane engine builds them only behind
//! that check (`super::engine`, which asserts it through [`Lanes::supported`]).

use super::avx::register_common;
use super::lanes::Lanes;
use super::math::{self, Bits};
use crate::model::Value;
use std::arch::x86_64::*;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// Whether this CPU runs the instructions of [`F32x16`] and [`F64x8`] (and, for the rest of
/// the hot loop, AVX2 and FMA).
pub fn avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && super::avx::avx2_fma()
}

macro_rules! avx512_lanes {
    (
        $name:ident, $s:ty, $reg:ty, $mask:ty, $n:expr, $doc:literal,
        set1: $set1:ident, load: $load:ident, store: $store:ident,
        add: $add:ident, sub: $sub:ident, mul: $mul:ident, div: $div:ident,
        sqrt: $sqrt:ident, fmadd: $fmadd:ident, max: $max:ident, min: $min:ident,
        abs: $abs:ident, cmp: $cmp:ident, blend: $blend:ident,
        int: ($bits:ty, $cast_i:ident, $cast_f:ident, $addi:ident, $slli:ident, $set1i:ident,
              $test:ident, $itype:ty),
        mantissa: $mantissa:expr, bias: $bias:expr
    ) => {
        #[doc = $doc]
        #[derive(Clone, Copy)]
        #[repr(transparent)]
        pub struct $name($reg);

        // SAFETY (every `unsafe` block of this impl): the instructions are AVX-512F ones, and a
        // value of this type exists only on a CPU that has them (module docs).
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
            fn cmp<const P: i32>(self, o: Self) -> $mask {
                unsafe { $cmp::<P>(self.0, o.0) }
            }
            /// The bits of every lane xor `bits` (the sign bit for a negation).
            #[inline(always)]
            fn xor_bits(self, bits: $bits) -> Self {
                $name(unsafe {
                    $cast_f(_mm512_xor_si512($cast_i(self.0), $set1i(bits as $itype)))
                })
            }
        }

        register_common!(@traits $name);

        register_common!(@binary $name, Add, add, AddAssign, add_assign, $add);
        register_common!(@binary $name, Sub, sub, SubAssign, sub_assign, $sub);
        register_common!(@binary $name, Mul, mul, MulAssign, mul_assign, $mul);
        register_common!(@binary $name, Div, div, DivAssign, div_assign, $div);

        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                self.xor_bits(1 << (<$bits>::BITS - 1))
            }
        }

        impl Value for $name {
            /// One bit per lane, set where the comparison holds.
            type Mask = $mask;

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
                $name(unsafe { $abs(self.0) })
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
            fn gt(self, o: Self) -> $mask {
                self.cmp::<_CMP_GT_OQ>(o)
            }
            #[inline(always)]
            fn ge(self, o: Self) -> $mask {
                self.cmp::<_CMP_GE_OQ>(o)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mask {
                self.cmp::<_CMP_LT_OQ>(o)
            }
            #[inline(always)]
            fn select(m: $mask, a: Self, b: Self) -> Self {
                // The blend takes its second operand where the mask bit is set.
                $name(unsafe { $blend(m, b.0, a.0) })
            }
            #[inline(always)]
            fn any(m: $mask) -> bool {
                m != 0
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
                const W: u32 = <$bits>::BITS;
                // SAFETY: see the type's impl. Bit 0 of n picks cos; bit 1, moved to the sign
                // bit alone, negates.
                unsafe {
                    let n = $cast_i(shifted.0);
                    let odd = $test(n, $set1i(1));
                    let v = $blend(odd, s.0, c.0);
                    let flip = _mm512_and_si512(
                        $slli::<{ W - 2 }>(n),
                        $set1i((1 as $bits).wrapping_shl(W - 1) as $itype),
                    );
                    $name($cast_f(_mm512_xor_si512($cast_i(v), flip)))
                }
            }
        }

        impl Lanes for $name {
            register_common!(@lanes $s, $n);
            #[inline(always)]
            fn nonfinite_lanes(y: &[Self]) -> u64 {
                // x − x is 0 for a finite x and NaN for ±∞ and NaN.
                let mut bad: $mask = 0;
                for &v in y {
                    let d = v - v;
                    bad |= d.cmp::<_CMP_UNORD_Q>(d);
                }
                u64::from(bad)
            }
            fn supported() -> bool {
                avx512()
            }
        }
    };
}

avx512_lanes!(
    F32x16, f32, __m512, __mmask16, 16, "Sixteen f32 lanes in one AVX-512 register.",
    set1: _mm512_set1_ps, load: _mm512_loadu_ps, store: _mm512_storeu_ps,
    add: _mm512_add_ps, sub: _mm512_sub_ps, mul: _mm512_mul_ps, div: _mm512_div_ps,
    sqrt: _mm512_sqrt_ps, fmadd: _mm512_fmadd_ps, max: _mm512_max_ps, min: _mm512_min_ps,
    abs: _mm512_abs_ps, cmp: _mm512_cmp_ps_mask, blend: _mm512_mask_blend_ps,
    int: (u32, _mm512_castps_si512, _mm512_castsi512_ps, _mm512_add_epi32, _mm512_slli_epi32,
          _mm512_set1_epi32, _mm512_test_epi32_mask, i32),
    mantissa: 23, bias: 127
);

avx512_lanes!(
    F64x8, f64, __m512d, __mmask8, 8, "Eight f64 lanes in one AVX-512 register.",
    set1: _mm512_set1_pd, load: _mm512_loadu_pd, store: _mm512_storeu_pd,
    add: _mm512_add_pd, sub: _mm512_sub_pd, mul: _mm512_mul_pd, div: _mm512_div_pd,
    sqrt: _mm512_sqrt_pd, fmadd: _mm512_fmadd_pd, max: _mm512_max_pd, min: _mm512_min_pd,
    abs: _mm512_abs_pd, cmp: _mm512_cmp_pd_mask, blend: _mm512_mask_blend_pd,
    int: (u64, _mm512_castpd_si512, _mm512_castsi512_pd, _mm512_add_epi64, _mm512_slli_epi64,
          _mm512_set1_epi64, _mm512_test_epi64_mask, i64),
    mantissa: 52, bias: 1023
);
