//! The x86-64 lane types, one per instruction set, all made by `lanes!`
//! from a table of their intrinsics: `F32x4` (SSE4.1, `__m128`), `F32x8`
//! (AVX2, `__m256`) and `F32x16` (AVX-512F, `__m512`, with `__mmask16`
//! masks), the [`Real`]s of the 2x2, 4x2 and 4x4 packets.
//!
//! Every method is `#[inline(always)]` and must only run inside a function
//! compiled with its instruction set: the kernels are generic and run
//! through [`super::dispatch`], which calls them inside a
//! `#[target_feature]` function of the instruction set.

use super::{Mask, Real};
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A mask held as a vector of all-ones or all-zero lanes (SSE, AVX).
macro_rules! vector_mask {
    ($mask:ident($vec:ty), $n:literal, and $and:ident, or $or:ident, andnot $andnot:ident, movemask $movemask:ident,
     from_bits |$l:ident| $from:expr) => {
        #[doc = concat!("A ", $n, "-lane mask.")]
        #[derive(Clone, Copy, Debug)]
        #[repr(transparent)]
        pub struct $mask(pub $vec);

        // SAFETY (every `unsafe` below): only reached from code compiled with
        // the instruction set (module doc).
        impl Mask for $mask {
            #[inline(always)]
            fn and(self, o: Self) -> Self {
                unsafe { $mask($and(self.0, o.0)) }
            }
            #[inline(always)]
            fn or(self, o: Self) -> Self {
                unsafe { $mask($or(self.0, o.0)) }
            }
            #[inline(always)]
            fn and_not(self, o: Self) -> Self {
                unsafe { $mask($andnot(o.0, self.0)) }
            }
            #[inline(always)]
            fn any(self) -> bool {
                self.bits() != 0
            }
            #[inline(always)]
            fn all(self) -> bool {
                self.bits() == (1u32 << $n) - 1
            }
            #[inline(always)]
            fn bits(self) -> u32 {
                unsafe { $movemask(self.0) as u32 }
            }
            #[inline(always)]
            fn from_bits(b: u32) -> Self {
                let $l = |i: u32| if b >> i & 1 != 0 { -1i32 } else { 0 };
                unsafe { $mask($from) }
            }
        }
    };
}

/// A mask held as bits (AVX-512's mask registers).
macro_rules! bit_mask {
    ($mask:ident($bits:ty), $n:literal) => {
        #[doc = concat!("A ", $n, "-lane mask.")]
        #[derive(Clone, Copy, Debug)]
        #[repr(transparent)]
        pub struct $mask(pub $bits);

        impl Mask for $mask {
            #[inline(always)]
            fn and(self, o: Self) -> Self {
                $mask(self.0 & o.0)
            }
            #[inline(always)]
            fn or(self, o: Self) -> Self {
                $mask(self.0 | o.0)
            }
            #[inline(always)]
            fn and_not(self, o: Self) -> Self {
                $mask(self.0 & !o.0)
            }
            #[inline(always)]
            fn any(self) -> bool {
                self.0 != 0
            }
            #[inline(always)]
            fn all(self) -> bool {
                self.0 == <$bits>::MAX
            }
            #[inline(always)]
            fn bits(self) -> u32 {
                self.0 as u32
            }
            #[inline(always)]
            fn from_bits(b: u32) -> Self {
                $mask(b as $bits)
            }
        }
    };
}

/// A [`Real`] of `$n` lanes in a `$vec` with the mask `$mask`: each entry
/// of the table names an intrinsic or, as `|a, b| expr`, writes the
/// operation in intrinsics.
macro_rules! lanes {
    (
        $(#[$doc:meta])*
        $name:ident($vec:ty), $n:literal, $mask:ident;
        add $add:ident, sub $sub:ident, mul $mul:ident, div $div:ident,
        splat $splat:ident, load $load:ident, store $store:ident,
        min $min:ident, max $max:ident, sqrt $sqrt:ident,
        neg |$na:ident| $neg:expr,
        lt |$lta:ident, $ltb:ident| $lt:expr,
        le |$lea:ident, $leb:ident| $le:expr,
        eq |$eqa:ident, $eqb:ident| $eq:expr,
        select |$sm:ident, $sa:ident, $sb:ident| $select:expr,
        sign_bit |$sga:ident| $sign_bit:expr,
        abs |$aba:ident| $abs:expr,
        floor |$fla:ident| $floor:expr,
        trunc_i32 |$tra:ident| $trunc:expr,
        add_i32 |$ada:ident, $adb:ident| $add_i32:expr,
        sub_i32 |$sua:ident, $sub_:ident| $sub_i32:expr $(,)?
    ) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug)]
        #[repr(transparent)]
        pub struct $name(pub $vec);

        // SAFETY (every `unsafe` below): only reached from code compiled with
        // the instruction set (module doc); loads and stores check lengths.
        impl Add for $name {
            type Output = $name;
            #[inline(always)]
            fn add(self, o: $name) -> $name {
                unsafe { $name($add(self.0, o.0)) }
            }
        }
        impl Sub for $name {
            type Output = $name;
            #[inline(always)]
            fn sub(self, o: $name) -> $name {
                unsafe { $name($sub(self.0, o.0)) }
            }
        }
        impl Mul for $name {
            type Output = $name;
            #[inline(always)]
            fn mul(self, o: $name) -> $name {
                unsafe { $name($mul(self.0, o.0)) }
            }
        }
        impl Div for $name {
            type Output = $name;
            #[inline(always)]
            fn div(self, o: $name) -> $name {
                unsafe { $name($div(self.0, o.0)) }
            }
        }
        impl Neg for $name {
            type Output = $name;
            /// Flips the sign bit, as f32's `-` does.
            #[inline(always)]
            fn neg(self) -> $name {
                let $na = self.0;
                unsafe { $name($neg) }
            }
        }

        impl Real for $name {
            type M = $mask;
            const LANES: usize = $n;
            #[inline(always)]
            fn splat(v: f32) -> Self {
                unsafe { $name($splat(v)) }
            }
            #[inline(always)]
            fn load(v: &[f32]) -> Self {
                assert!(v.len() >= $n);
                unsafe { $name($load(v.as_ptr())) }
            }
            #[inline(always)]
            fn store(self, out: &mut [f32]) {
                assert!(out.len() >= $n);
                unsafe { $store(out.as_mut_ptr(), self.0) }
            }
            #[inline(always)]
            fn lane(self, i: usize) -> f32 {
                // A plain reinterpretation, not an intrinsic: it needs no
                // instruction set, so it stays cheap in closures that are not
                // inlined. Sound: same size, and any bits are a valid f32.
                let a: [f32; $n] = unsafe { std::mem::transmute::<$vec, [f32; $n]>(self.0) };
                a[i]
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                // The x86 rule: the second operand when unordered.
                unsafe { $name($min(self.0, o.0)) }
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                unsafe { $name($max(self.0, o.0)) }
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                unsafe { $name($sqrt(self.0)) }
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mask {
                let ($lta, $ltb) = (self.0, o.0);
                unsafe { $mask($lt) }
            }
            #[inline(always)]
            fn le(self, o: Self) -> $mask {
                let ($lea, $leb) = (self.0, o.0);
                unsafe { $mask($le) }
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $mask {
                o.lt(self)
            }
            #[inline(always)]
            fn ge(self, o: Self) -> $mask {
                o.le(self)
            }
            #[inline(always)]
            fn eq(self, o: Self) -> $mask {
                let ($eqa, $eqb) = (self.0, o.0);
                unsafe { $mask($eq) }
            }
            #[inline(always)]
            fn select(m: $mask, a: Self, b: Self) -> Self {
                let ($sm, $sa, $sb) = (m.0, a.0, b.0);
                unsafe { $name($select) }
            }
            #[inline(always)]
            fn sign_bit(self) -> $mask {
                let $sga = self.0;
                unsafe { $mask($sign_bit) }
            }
            #[inline(always)]
            fn abs(self) -> Self {
                let $aba = self.0;
                unsafe { $name($abs) }
            }
            #[inline(always)]
            fn floor(self) -> Self {
                let $fla = self.0;
                unsafe { $name($floor) }
            }
            #[inline(always)]
            fn trunc_i32(self) -> Self {
                let $tra = self.0;
                unsafe { $name($trunc) }
            }
            #[inline(always)]
            fn add_i32(self, o: Self) -> Self {
                let ($ada, $adb) = (self.0, o.0);
                unsafe { $name($add_i32) }
            }
            #[inline(always)]
            fn sub_i32(self, o: Self) -> Self {
                let ($sua, $sub_) = (self.0, o.0);
                unsafe { $name($sub_i32) }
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
    };
}

vector_mask!(M4(__m128), 4, and _mm_and_ps, or _mm_or_ps, andnot _mm_andnot_ps, movemask _mm_movemask_ps,
    from_bits |l| _mm_castsi128_ps(_mm_setr_epi32(l(0), l(1), l(2), l(3))));

lanes! {
    /// 4 f32 lanes on SSE4.1 (`__m128`), the [`Real`] of the 2x2 packets.
    F32x4(__m128), 4, M4;
    add _mm_add_ps, sub _mm_sub_ps, mul _mm_mul_ps, div _mm_div_ps,
    splat _mm_set1_ps, load _mm_loadu_ps, store _mm_storeu_ps,
    min _mm_min_ps, max _mm_max_ps, sqrt _mm_sqrt_ps,
    neg |a| _mm_xor_ps(a, _mm_set1_ps(-0.0)),
    lt |a, b| _mm_cmplt_ps(a, b),
    le |a, b| _mm_cmple_ps(a, b),
    eq |a, b| _mm_cmpeq_ps(a, b),
    select |m, a, b| _mm_blendv_ps(b, a, m),
    sign_bit |a| _mm_castsi128_ps(_mm_srai_epi32(_mm_castps_si128(a), 31)),
    abs |a| _mm_andnot_ps(_mm_set1_ps(-0.0), a),
    floor |a| _mm_floor_ps(a),
    trunc_i32 |a| _mm_castsi128_ps(_mm_cvttps_epi32(a)),
    add_i32 |a, b| _mm_castsi128_ps(_mm_add_epi32(_mm_castps_si128(a), _mm_castps_si128(b))),
    sub_i32 |a, b| _mm_castsi128_ps(_mm_sub_epi32(_mm_castps_si128(a), _mm_castps_si128(b))),
}

vector_mask!(M8(__m256), 8, and _mm256_and_ps, or _mm256_or_ps, andnot _mm256_andnot_ps, movemask _mm256_movemask_ps,
    from_bits |l| _mm256_castsi256_ps(_mm256_setr_epi32(l(0), l(1), l(2), l(3), l(4), l(5), l(6), l(7))));

lanes! {
    /// 8 f32 lanes on AVX2 (`__m256`), the [`Real`] of the 4x2 packets.
    F32x8(__m256), 8, M8;
    add _mm256_add_ps, sub _mm256_sub_ps, mul _mm256_mul_ps, div _mm256_div_ps,
    splat _mm256_set1_ps, load _mm256_loadu_ps, store _mm256_storeu_ps,
    min _mm256_min_ps, max _mm256_max_ps, sqrt _mm256_sqrt_ps,
    neg |a| _mm256_xor_ps(a, _mm256_set1_ps(-0.0)),
    lt |a, b| _mm256_cmp_ps::<_CMP_LT_OQ>(a, b),
    le |a, b| _mm256_cmp_ps::<_CMP_LE_OQ>(a, b),
    eq |a, b| _mm256_cmp_ps::<_CMP_EQ_OQ>(a, b),
    select |m, a, b| _mm256_blendv_ps(b, a, m),
    sign_bit |a| _mm256_castsi256_ps(_mm256_srai_epi32(_mm256_castps_si256(a), 31)),
    abs |a| _mm256_andnot_ps(_mm256_set1_ps(-0.0), a),
    floor |a| _mm256_floor_ps(a),
    trunc_i32 |a| _mm256_castsi256_ps(_mm256_cvttps_epi32(a)),
    add_i32 |a, b| _mm256_castsi256_ps(_mm256_add_epi32(_mm256_castps_si256(a), _mm256_castps_si256(b))),
    sub_i32 |a, b| _mm256_castsi256_ps(_mm256_sub_epi32(_mm256_castps_si256(a), _mm256_castps_si256(b))),
}

bit_mask!(M16(__mmask16), 16);

lanes! {
    /// 16 f32 lanes on AVX-512F (`__m512`), the [`Real`] of the 4x4 packets.
    /// AVX-512F has no float `xor`/`and`, so sign operations go through the
    /// integer forms.
    F32x16(__m512), 16, M16;
    add _mm512_add_ps, sub _mm512_sub_ps, mul _mm512_mul_ps, div _mm512_div_ps,
    splat _mm512_set1_ps, load _mm512_loadu_ps, store _mm512_storeu_ps,
    min _mm512_min_ps, max _mm512_max_ps, sqrt _mm512_sqrt_ps,
    neg |a| _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(a), _mm512_set1_epi32(i32::MIN))),
    lt |a, b| _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b),
    le |a, b| _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b),
    eq |a, b| _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(a, b),
    select |m, a, b| _mm512_mask_blend_ps(m, b, a),
    sign_bit |a| _mm512_cmplt_epi32_mask(_mm512_castps_si512(a), _mm512_setzero_si512()),
    abs |a| _mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(a), _mm512_set1_epi32(i32::MAX))),
    // Round toward -inf (1), exceptions suppressed (8).
    floor |a| _mm512_roundscale_ps::<0x09>(a),
    trunc_i32 |a| _mm512_castsi512_ps(_mm512_cvttps_epi32(a)),
    add_i32 |a, b| _mm512_castsi512_ps(_mm512_add_epi32(_mm512_castps_si512(a), _mm512_castps_si512(b))),
    sub_i32 |a, b| _mm512_castsi512_ps(_mm512_sub_epi32(_mm512_castps_si512(a), _mm512_castps_si512(b))),
}
