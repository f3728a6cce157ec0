//! 4-lane f32 vectors on SSE4.1 (`__m128`), the [`Real`] of the 2x2 packets.
//!
//! Every method is `#[inline(always)]` and must only run inside a function
//! compiled with `sse4.1` (see [`crate::lanes`]): the packet kernels are
//! generic and inlined into one `#[target_feature]` entry point per
//! instruction set, chosen at run time.

use crate::lanes::{Mask, Real};
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// 4 f32 lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F32x4(pub __m128);

/// A 4-lane mask.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M4(pub __m128);

impl Mask for M4 {
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        // SAFETY: SSE2 is part of x86-64.
        unsafe { M4(_mm_and_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        // SAFETY: as above.
        unsafe { M4(_mm_or_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn and_not(self, o: Self) -> Self {
        // SAFETY: as above.
        unsafe { M4(_mm_andnot_ps(o.0, self.0)) }
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.bits() != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.bits() == 0xf
    }
    #[inline(always)]
    fn bits(self) -> u32 {
        // SAFETY: as above.
        unsafe { _mm_movemask_ps(self.0) as u32 }
    }
    #[inline(always)]
    fn from_bits(b: u32) -> Self {
        let l = |i: u32| if b >> i & 1 != 0 { -1i32 } else { 0 };
        // SAFETY: as above.
        unsafe { M4(_mm_castsi128_ps(_mm_setr_epi32(l(0), l(1), l(2), l(3)))) }
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F32x4 {
            type Output = F32x4;
            #[inline(always)]
            fn $f(self, o: F32x4) -> F32x4 {
                // SAFETY: only reached from code compiled with the instruction set (module doc).
                unsafe { F32x4($intr(self.0, o.0)) }
            }
        }
    };
}
binop!(Add, add, _mm_add_ps);
binop!(Sub, sub, _mm_sub_ps);
binop!(Mul, mul, _mm_mul_ps);
binop!(Div, div, _mm_div_ps);

impl Neg for F32x4 {
    type Output = F32x4;
    #[inline(always)]
    fn neg(self) -> F32x4 {
        // SAFETY: see the module doc. Flipping the sign bit is what f32's `-` does.
        unsafe { F32x4(_mm_xor_ps(self.0, _mm_set1_ps(-0.0))) }
    }
}

impl Real for F32x4 {
    type M = M4;
    const LANES: usize = 4;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x4(_mm_set1_ps(v)) }
    }
    #[inline(always)]
    fn load(v: &[f32]) -> Self {
        assert!(v.len() >= 4);
        // SAFETY: see the module doc; the length is checked above.
        unsafe { F32x4(_mm_loadu_ps(v.as_ptr())) }
    }
    #[inline(always)]
    fn store(self, out: &mut [f32]) {
        assert!(out.len() >= 4);
        // SAFETY: see the module doc; the length is checked above.
        unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) }
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f32 {
        // A plain reinterpretation, not an intrinsic: it needs no instruction
        // set, so it stays cheap in closures that are not inlined.
        // SAFETY: `__m128` and `[f32; 4]` have the same size and any bits are valid.
        let a: [f32; 4] = unsafe { std::mem::transmute::<__m128, [f32; 4]>(self.0) };
        a[i]
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        // SAFETY: see the module doc. minps returns the second operand when unordered.
        unsafe { F32x4(_mm_min_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x4(_mm_max_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x4(_mm_sqrt_ps(self.0)) }
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M4 {
        // SAFETY: see the module doc.
        unsafe { M4(_mm_cmplt_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn le(self, o: Self) -> M4 {
        // SAFETY: see the module doc.
        unsafe { M4(_mm_cmple_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M4 {
        o.lt(self)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> M4 {
        o.le(self)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> M4 {
        // SAFETY: see the module doc.
        unsafe { M4(_mm_cmpeq_ps(self.0, o.0)) }
    }
    #[inline(always)]
    fn select(m: M4, a: Self, b: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x4(_mm_blendv_ps(b.0, a.0, m.0)) }
    }
    #[inline(always)]
    fn sign_bit(self) -> M4 {
        // SAFETY: see the module doc.
        unsafe { M4(_mm_castsi128_ps(_mm_srai_epi32(_mm_castps_si128(self.0), 31))) }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x4(_mm_andnot_ps(_mm_set1_ps(-0.0), self.0)) }
    }
    #[inline(always)]
    fn floor(self) -> Self {
        // SAFETY: see the module doc (roundps is SSE4.1).
        unsafe { F32x4(_mm_floor_ps(self.0)) }
    }
    #[inline(always)]
    fn trunc_i32(self) -> Self {
        // SAFETY: see the module doc (SSE2).
        unsafe { F32x4(_mm_castsi128_ps(_mm_cvttps_epi32(self.0))) }
    }
    #[inline(always)]
    fn add_i32(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x4(_mm_castsi128_ps(_mm_add_epi32(_mm_castps_si128(self.0), _mm_castps_si128(o.0)))) }
    }
    #[inline(always)]
    fn sub_i32(self, o: Self) -> Self {
        // SAFETY: see the module doc.
        unsafe { F32x4(_mm_castsi128_ps(_mm_sub_epi32(_mm_castps_si128(self.0), _mm_castps_si128(o.0)))) }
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
