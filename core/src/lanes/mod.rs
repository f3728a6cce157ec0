//! Lane types: the SIMD width written once. The lowest layer of the core.
//!
//! What it is: the [`Real`] and [`Mask`] traits, the 3-vector of lanes
//! [`V3`], their scalar `f32` case (`scalar.rs`) and one type per
//! instruction set (`x86.rs`: 4, 8 and 16 lanes, each made from a table of
//! its intrinsics, with `std::arch` on stable Rust, since the `wide` crate
//! fixes the instruction set at compile time and would rule out one binary
//! for every x86-64), [`Isa`], the
//! run-time choice among them, and [`dispatch`], the one place that turns an
//! [`Isa`] into a lane type (`isa.rs`). What it is not: any knowledge of
//! rays, triangles or scenes; and no SIMD code here runs outside the
//! `#[target_feature]` function [`dispatch`] calls a [`LaneKernel`] in, into
//! which the `#[inline(always)]` methods are inlined.
//!
//! Every kernel that must give bit-identical results in the single-ray and the
//! packet paths (the triangle test, ray generation, shading) is written once,
//! generic over [`Real`], and instantiated with `f32` (one ray) and with the
//! SIMD types. Only IEEE-exact operations are offered (add,
//! sub, mul, div, sqrt, compare, select): no fused multiply-add and no
//! approximate reciprocal, so every lane computes exactly what `f32` computes.
//!
//! `min` and `max` follow the x86 `minps`/`maxps` rule, which the scalar
//! implementation copies: `min(a, b) = if a < b { a } else { b }`, so a NaN in
//! the first operand yields the second. Kernels rely on that to ignore NaNs
//! (put the candidate first and the accumulator second).

mod isa;
mod scalar;
#[cfg(target_arch = "x86_64")]
pub mod x86;

pub(crate) use isa::instruction_set_table;
pub use isa::{dispatch, Isa, LaneKernel, MAX_LANES};

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A lane mask: one bool per lane of a [`Real`].
pub trait Mask: Copy + Sized {
    /// Lane-wise and.
    fn and(self, o: Self) -> Self;
    /// Lane-wise or.
    fn or(self, o: Self) -> Self;
    /// Lane-wise `self & !o`.
    fn and_not(self, o: Self) -> Self;
    /// Whether any lane is set.
    fn any(self) -> bool;
    /// Whether every lane is set.
    fn all(self) -> bool;
    /// Lane `i` of the mask as bit `i`.
    fn bits(self) -> u32;
    /// A mask from bit `i` = lane `i`.
    fn from_bits(bits: u32) -> Self;
}

/// A vector of `LANES` f32 values with IEEE-exact arithmetic.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> + Sized
{
    /// The matching mask type.
    type M: Mask;
    /// Rays per vector: 1 (`f32`), 4, 8 or 16.
    const LANES: usize;
    /// All lanes `v`.
    fn splat(v: f32) -> Self;
    /// Lanes from a slice of at least `LANES` values.
    fn load(v: &[f32]) -> Self;
    /// Writes the lanes into the first `LANES` slots of `out`.
    fn store(self, out: &mut [f32]);
    /// Lane `i`.
    fn lane(self, i: usize) -> f32;
    /// `if a < b { a } else { b }` per lane (NaN in `a` yields `b`).
    fn min(self, o: Self) -> Self;
    /// `if a > b { a } else { b }` per lane (NaN in `a` yields `b`).
    fn max(self, o: Self) -> Self;
    /// Correctly rounded square root.
    fn sqrt(self) -> Self;
    /// `self < o`.
    fn lt(self, o: Self) -> Self::M;
    /// `self <= o`.
    fn le(self, o: Self) -> Self::M;
    /// `self > o`.
    fn gt(self, o: Self) -> Self::M;
    /// `self >= o`.
    fn ge(self, o: Self) -> Self::M;
    /// `self == o` (false for NaN).
    fn eq(self, o: Self) -> Self::M;
    /// Lanes of `a` where `m`, else of `b`.
    fn select(m: Self::M, a: Self, b: Self) -> Self;
    /// Whether the sign bit is set, per lane (true for -0.0).
    fn sign_bit(self) -> Self::M;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Largest integer not above each lane (as `f32::floor`, exactly).
    fn floor(self) -> Self;
    /// Each lane truncated toward zero to an `i32`, held as its bit pattern
    /// (x86's `cvttps2dq`): NaN and values outside the `i32` range give
    /// `i32::MIN`, on every width.
    fn trunc_i32(self) -> Self;
    /// Wrapping `i32` sum of the lanes' bit patterns.
    fn add_i32(self, o: Self) -> Self;
    /// Wrapping `i32` difference of the lanes' bit patterns.
    fn sub_i32(self, o: Self) -> Self;
    /// All lanes holding the bit pattern `v` (for integer payloads such as triangle ids).
    fn splat_bits(v: u32) -> Self;
    /// The bit pattern of lane `i`.
    fn lane_bits(self, i: usize) -> u32;
    /// Lanes built by a per-lane scalar function (for gathers and `powf`).
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f32) -> Self {
        let mut buf = [0.0f32; 16];
        let mut f = f;
        for (i, b) in buf.iter_mut().enumerate().take(Self::LANES) {
            *b = f(i);
        }
        Self::load(&buf)
    }
    /// Applies a scalar function to every lane (for `powf`, which has no exact SIMD form).
    #[inline(always)]
    fn map(self, mut f: impl FnMut(f32) -> f32) -> Self {
        Self::from_fn(|i| f(self.lane(i)))
    }
}

/// Three lanes-wide coordinates: a structure of arrays of 3-vectors.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct V3<F> {
    /// x per lane.
    pub x: F,
    /// y per lane.
    pub y: F,
    /// z per lane.
    pub z: F,
}

// Inherent methods, not operator traits: kernels read as explicit, ordered arithmetic.
#[allow(clippy::should_implement_trait)]
impl<F: Real> V3<F> {
    /// A vector from its components.
    #[inline(always)]
    pub fn new(x: F, y: F, z: F) -> Self {
        V3 { x, y, z }
    }
    /// The same scalar vector in every lane.
    #[inline(always)]
    pub fn splat(v: glam::Vec3) -> Self {
        V3 { x: F::splat(v.x), y: F::splat(v.y), z: F::splat(v.z) }
    }
    /// Component `k` (0 = x, 1 = y, 2 = z).
    #[inline(always)]
    pub fn axis(&self, k: usize) -> F {
        // Indexed rather than matched: the traversal's hot loop picks an axis per node.
        self.as_array()[k]
    }
    /// The components as an array (x, y, z).
    #[inline(always)]
    pub fn as_array(&self) -> &[F; 3] {
        // SAFETY: `V3` is `repr(C)` with three fields of type `F`, laid out like `[F; 3]`.
        unsafe { &*(self as *const V3<F> as *const [F; 3]) }
    }
    /// `(x*x + y*y) + z*z` order, as everywhere.
    #[inline(always)]
    pub fn dot(self, o: Self) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product, each component `a * b - c * d` as written.
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V3::new(self.y * o.z - self.z * o.y, self.z * o.x - self.x * o.z, self.x * o.y - self.y * o.x)
    }
    /// Component-wise sum.
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
    /// Component-wise difference.
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
    /// Component-wise product.
    #[inline(always)]
    pub fn mul(self, o: Self) -> Self {
        V3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }
    /// Scaled by `s`.
    #[inline(always)]
    pub fn scale(self, s: F) -> Self {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
    /// Negated.
    #[inline(always)]
    pub fn neg(self) -> Self {
        V3::new(-self.x, -self.y, -self.z)
    }
    /// Unit length: `self * (1 / sqrt(dot))`.
    #[inline(always)]
    pub fn normalize(self) -> Self {
        let inv = F::splat(1.0) / self.dot(self).sqrt();
        self.scale(inv)
    }
    /// Lane-wise select.
    #[inline(always)]
    pub fn select(m: F::M, a: Self, b: Self) -> Self {
        V3::new(F::select(m, a.x, b.x), F::select(m, a.y, b.y), F::select(m, a.z, b.z))
    }
    /// Lane `i` as a glam vector.
    #[inline(always)]
    pub fn lane(&self, i: usize) -> glam::Vec3 {
        glam::Vec3::new(self.x.lane(i), self.y.lane(i), self.z.lane(i))
    }
}
