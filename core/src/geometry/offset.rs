//! Where a secondary ray starts: its origin moved off the surface it leaves,
//! so that it does not hit that surface again.

use crate::lanes::{Real, V3};
use glam::Vec3;

/// Offsets a secondary ray's origin off the surface (Wächter and Binder, "A
/// Fast and Robust Method for Avoiding Self-Intersection", Ray Tracing Gems,
/// 2019): a few ulps along the normal in integer space for large coordinates,
/// a small fixed step near the origin where ulps are tiny. `n` is the unit
/// geometric normal on the side the ray leaves to. The paper's constants, for
/// scenes of unit size: [`offset_origin_scaled`] with scale 1.
#[inline]
pub fn offset_origin(p: Vec3, n: Vec3) -> Vec3 {
    offset_origin_scaled(p, n, 1.0)
}

/// [`offset_origin`] for a scene of size `scale` (a power of two, see
/// [`crate::scene::offset_scale`]): the near-origin region (`|p| <
/// scale / 32`) and the absolute step there (`scale / 65536` along `n`)
/// scale with the scene; the integer offset (256 ulps along `n`) already
/// scales with the coordinates. Scale 1 gives the paper's constants.
#[inline]
pub fn offset_origin_scaled(p: Vec3, n: Vec3, scale: f32) -> Vec3 {
    offset_lanes::<f32>(&V3::splat(p), &V3::splat(n), scale).lane(0)
}

/// [`offset_origin_scaled`] for every lane, in SIMD: the one definition,
/// so single rays and packets offset bit for bit alike.
#[inline(always)]
pub(crate) fn offset_lanes<F: Real>(p: &V3<F>, n: &V3<F>, scale: f32) -> V3<F> {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let (origin, float_scale) = (F::splat(ORIGIN * scale), F::splat(FLOAT_SCALE * scale));
    // A nested function, not a closure: closures may stay out of line and
    // lose the `#[target_feature]` instruction set.
    #[inline(always)]
    fn axis<F: Real>(p: F, n: F, origin: F, float_scale: F) -> F {
        // 256 n as an integer count of ulps: |n| <= 1, so always in range.
        let of = (F::splat(INT_SCALE) * n).trunc_i32();
        let pi = F::select(p.lt(F::splat(0.0)), p.sub_i32(of), p.add_i32(of));
        F::select(p.abs().lt(origin), p + float_scale * n, pi)
    }
    V3::new(
        axis(p.x, n.x, origin, float_scale),
        axis(p.y, n.y, origin, float_scale),
        axis(p.z, n.z, origin, float_scale),
    )
}
