//! 16-lane f32 vectors on AVX-512F (`__m512`), the [`Real`] of the 4x4 packets.
//!
//! Every method is `#[inline(always)]` and must only run inside a function
//! compiled with `avx512f` (see [`crate::lanes`]): the packet kernels are
//! generic and inlined into one `#[target_feature]` entry point per
//! instruction set, chosen at run time.

use crate::lanes::{Mask, Real};
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// 16 f32 lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F32x16(pub __m512);

/// A 16-lane mask.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M16(pub __mmask16);

impl Mask for M16 {
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        M16(self.0 & o.0)
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        M16(self.0 | o.0)
    }
    #[inline(always)]
    fn and_not(self, o: Self) -> Self {
        M16(self.0 & !o.0)
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0 != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0 == 0xffff
    }
    #[inline(always)]
    fn bits(self) -> u32 {
        self.0 as u32
    }
    #[inline(always)]
    fn from_bits(b: u32) -> Self {
        M16(b as u16)
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F32x16 {
            type Output = F32x16;
            #[inline(always)]
            fn $f(self, o: F32x16) -> F32x16 {
                // SAFETY: only reached from code compiled with the instruction set (module doc).
                unsafe { F32x16($intr(self.0, o.0)) }
            }
        }
    };
}
binop!(Add, add, _mm512_add_ps);
binop!(Sub, sub, _mm512_sub_ps);
binop!(Mul, mul, _mm512_mul_ps);
binop!(Div, div, _mm512_div_ps);

impl Neg for F32x16 {
    type Output = F32x16;
    #[inline(always)]
    fn neg(self) -> F32x16 {
        // SAFETY: see the module doc. Flipping the sign bit is what f32's `-` does.
        unsafe {
            F32x16(_mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(self.0), _mm512_set1_epi32(i32::MIN))))
        }
    }
}

impl Real for F32x16 {
    type M = M16;
    const LANES: usize = 16;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x16(_mm512_set1_ps(v)) }
    }
    #[inline(always)]
    fn load(v: &[f32]) -> Self {
        assert!(v.len() >= 16);
        // SAFETY: see the module doc; the length is checked above.
        unsafe { F32x16(_mm512_loadu_ps(v.as_ptr())) }
    }
    #[inline(always)]
    fn store(self, out: &mut [f32]) {
        assert!(out.len() >= 16);
        // SAFETY: see the module doc; the length is checked above.
        unsafe { _mm512_storeu_ps(out.as_mut_ptr(), self.0) }
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f32 {
        // A plain reinterpretation, not an intrinsic: it needs no instruction
        // set, so it stays cheap in closures that are not inlined.
        // SAFETY: `__m512` and `[f32; 16]` have the same size and any bits are valid.
        let a: [f32; 16] = unsafe { std::mem::transmute::<__m512, [f32; 16]>(self.0) };
        a[i]
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        // SAFETY: see the module doc. minps returns the second operand when unordered.
        unsafe { F32x16(_mm512_min_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x16(_mm512_max_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x16(_mm512_sqrt_ps(self.0)) }
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M16 {
        // SAFETY: see the module doc.
        unsafe { M16(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn le(self, o: Self) -> M16 {
        // SAFETY: see the module doc.
        unsafe { M16(_mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M16 {
        o.lt(self)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> M16 {
        o.le(self)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> M16 {
        // SAFETY: see the module doc.
        unsafe { M16(_mm512_cmp_ps_mask::<_CMP_EQ_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn select(m: M16, a: Self, b: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x16(_mm512_mask_blend_ps(m.0, b.0, a.0)) }
    }
    #[inline(always)]
    fn sign_bit(self) -> M16 {
        // SAFETY: see the module doc.
        unsafe { M16(_mm512_cmplt_epi32_mask(_mm512_castps_si512(self.0), _mm512_setzero_si512())) }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // SAFETY: see the module doc.
        unsafe {
            F32x16(_mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(self.0), _mm512_set1_epi32(i32::MAX))))
        }
    }
    #[inline(always)]
    fn floor(self) -> Self {
        // SAFETY: see the module doc. Round toward -inf (1), exceptions suppressed (8).
        unsafe { F32x16(_mm512_roundscale_ps::<0x09>(self.0)) }
    }
    #[inline(always)]
    fn trunc_i32(self) -> Self {
        // SAFETY: see the module doc (AVX-512F).
        unsafe { F32x16(_mm512_castsi512_ps(_mm512_cvttps_epi32(self.0))) }
    }
    #[inline(always)]
    fn add_i32(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x16(_mm512_castsi512_ps(_mm512_add_epi32(_mm512_castps_si512(self.0), _mm512_castps_si512(o.0)))) }
    }
    #[inline(always)]
    fn sub_i32(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x16(_mm512_castsi512_ps(_mm512_sub_epi32(_mm512_castps_si512(self.0), _mm512_castps_si512(o.0)))) }
    }
    #[inline(always)]
    fn splat_bits(v: u32) -> Self {
        Self::splat(f32::from_bits(v))
    }
    #[inline(always)]
    fn lane_bits(self, i: usize) -> u32 {
        self.lane(i).to_bits()
    }
}
