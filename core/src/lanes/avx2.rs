//! 8-lane f32 vectors on AVX2 (`__m256`), the [`Real`] of the 4x2 packets.
//!
//! Every method is `#[inline(always)]` and must only run inside a function
//! compiled with `avx2` (see [`crate::lanes`]): the packet kernels are
//! generic and inlined into one `#[target_feature]` entry point per
//! instruction set, chosen at run time.

use crate::lanes::{Mask, Real};
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// 8 f32 lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F32x8(pub __m256);

/// A 8-lane mask.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M8(pub __m256);

impl Mask for M8 {
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        // SAFETY: only reached from AVX2 code (module doc).
        unsafe { M8(_mm256_and_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        // SAFETY: as above.
        unsafe { M8(_mm256_or_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn and_not(self, o: Self) -> Self {
        // SAFETY: as above.
        unsafe { M8(_mm256_andnot_ps(o.0, self.0)) }
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.bits() != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.bits() == 0xff
    }
    #[inline(always)]
    fn bits(self) -> u32 {
        // SAFETY: as above.
        unsafe { _mm256_movemask_ps(self.0) as u32 }
    }
    #[inline(always)]
    fn from_bits(b: u32) -> Self {
        let l = |i: u32| if b >> i & 1 != 0 { -1i32 } else { 0 };
        // SAFETY: as above.
        unsafe { M8(_mm256_castsi256_ps(_mm256_setr_epi32(l(0), l(1), l(2), l(3), l(4), l(5), l(6), l(7)))) }
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F32x8 {
            type Output = F32x8;
            #[inline(always)]
            fn $f(self, o: F32x8) -> F32x8 {
                // SAFETY: only reached from code compiled with the instruction set (module doc).
                unsafe { F32x8($intr(self.0, o.0)) }
            }
        }
    };
}
binop!(Add, add, _mm256_add_ps);
binop!(Sub, sub, _mm256_sub_ps);
binop!(Mul, mul, _mm256_mul_ps);
binop!(Div, div, _mm256_div_ps);

impl Neg for F32x8 {
    type Output = F32x8;
    #[inline(always)]
    fn neg(self) -> F32x8 {
        // SAFETY: see the module doc. Flipping the sign bit is what f32's `-` does.
        unsafe { F32x8(_mm256_xor_ps(self.0, _mm256_set1_ps(-0.0))) }
    }
}

impl Real for F32x8 {
    type M = M8;
    const LANES: usize = 8;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x8(_mm256_set1_ps(v)) }
    }
    #[inline(always)]
    fn load(v: &[f32]) -> Self {
        assert!(v.len() >= 8);
        // SAFETY: see the module doc; the length is checked above.
        unsafe { F32x8(_mm256_loadu_ps(v.as_ptr())) }
    }
    #[inline(always)]
    fn store(self, out: &mut [f32]) {
        assert!(out.len() >= 8);
        // SAFETY: see the module doc; the length is checked above.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), self.0) }
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f32 {
        // A plain reinterpretation, not an intrinsic: it needs no instruction
        // set, so it stays cheap in closures that are not inlined.
        // SAFETY: `__m256` and `[f32; 8]` have the same size and any bits are valid.
        let a: [f32; 8] = unsafe { std::mem::transmute::<__m256, [f32; 8]>(self.0) };
        a[i]
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        // SAFETY: see the module doc. minps returns the second operand when unordered.
        unsafe { F32x8(_mm256_min_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x8(_mm256_max_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x8(_mm256_sqrt_ps(self.0)) }
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M8 {
        // SAFETY: see the module doc.
        unsafe { M8(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn le(self, o: Self) -> M8 {
        // SAFETY: see the module doc.
        unsafe { M8(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M8 {
        o.lt(self)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> M8 {
        o.le(self)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> M8 {
        // SAFETY: see the module doc.
        unsafe { M8(_mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn select(m: M8, a: Self, b: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x8(_mm256_blendv_ps(b.0, a.0, m.0)) }
    }
    #[inline(always)]
    fn sign_bit(self) -> M8 {
        // SAFETY: see the module doc.
        unsafe { M8(_mm256_castsi256_ps(_mm256_srai_epi32(_mm256_castps_si256(self.0), 31))) }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x8(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0)) }
    }
    #[inline(always)]
    fn floor(self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x8(_mm256_floor_ps(self.0)) }
    }
    #[inline(always)]
    fn trunc_i32(self) -> Self {
        // SAFETY: see the module doc (AVX and AVX2).
        unsafe { F32x8(_mm256_castsi256_ps(_mm256_cvttps_epi32(self.0))) }
    }
    #[inline(always)]
    fn add_i32(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x8(_mm256_castsi256_ps(_mm256_add_epi32(_mm256_castps_si256(self.0), _mm256_castps_si256(o.0)))) }
    }
    #[inline(always)]
    fn sub_i32(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x8(_mm256_castsi256_ps(_mm256_sub_epi32(_mm256_castps_si256(self.0), _mm256_castps_si256(o.0)))) }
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
