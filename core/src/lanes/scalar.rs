//! `f32` as a one-lane [`Real`]: the reference every SIMD width must match.

use super::{Mask, Real};

impl Mask for bool {
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        self & o
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        self | o
    }
    #[inline(always)]
    fn and_not(self, o: Self) -> Self {
        self & !o
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn bits(self) -> u32 {
        self as u32
    }
    #[inline(always)]
    fn from_bits(bits: u32) -> Self {
        bits & 1 != 0
    }
}

impl Real for f32 {
    type M = bool;
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn load(v: &[f32]) -> Self {
        v[0]
    }
    #[inline(always)]
    fn store(self, out: &mut [f32]) {
        out[0] = self;
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f32 {
        self
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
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
    fn eq(self, o: Self) -> bool {
        self == o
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
    fn sign_bit(self) -> bool {
        self.is_sign_negative()
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        f32::floor(self)
    }
    #[inline(always)]
    fn trunc_i32(self) -> Self {
        // `as` saturates where cvttps2dq gives the "integer indefinite" value.
        let inside = (-2147483648.0..2147483648.0).contains(&self);
        f32::from_bits(if inside { self as i32 } else { i32::MIN } as u32)
    }
    #[inline(always)]
    fn add_i32(self, o: Self) -> Self {
        f32::from_bits((self.to_bits() as i32).wrapping_add(o.to_bits() as i32) as u32)
    }
    #[inline(always)]
    fn sub_i32(self, o: Self) -> Self {
        f32::from_bits((self.to_bits() as i32).wrapping_sub(o.to_bits() as i32) as u32)
    }
    #[inline(always)]
    fn splat_bits(v: u32) -> Self {
        f32::from_bits(v)
    }
    #[inline(always)]
    fn lane_bits(self, _i: usize) -> u32 {
        self.to_bits()
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
        f(0)
    }
    #[inline(always)]
    fn map(self, mut f: impl FnMut(f32) -> f32) -> Self {
        f(self)
    }
}
