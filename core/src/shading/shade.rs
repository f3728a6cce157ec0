//! Phong shading with point-light shadows and mirror reflections, written
//! once for any lane width.
//!
//! [`shade`] is generic over the lane type and over the ray tracer, so the
//! single-ray path and every packet path run the same arithmetic on the same
//! hits: their pixels are bit-identical. What a scene does not need is
//! compiled out through the const flags (no lights: no shadow rays; no
//! textures: no texcoord fetch; no reflective material: no secondary rays; no
//! vertex normals: geometric normals), chosen once per scene by the
//! renderer.

use super::texture::{sample_lanes, NO_TEXTURE};
use crate::geometry::offset_lanes;
use crate::lanes::{Mask, Real, MAX_LANES, V3};
use crate::scene::{PreparedScene, NO_INDEX};
use glam::Vec3;

/// The nearest hits of a vector of rays.
#[derive(Clone, Copy, Debug)]
pub struct HitLanes<F: Real> {
    /// Lanes that hit something.
    pub mask: F::M,
    /// Distance (valid in `mask` lanes).
    pub t: F,
    /// Barycentric weight of vertex B.
    pub u: F,
    /// Barycentric weight of vertex C.
    pub v: F,
    /// Triangle per lane (0 in lanes that missed, so gathers stay in bounds).
    pub prim: [u32; MAX_LANES],
}

/// Something that traces vectors of rays: the single-ray path or a packet path.
pub trait RayTracer<F: Real> {
    /// Nearest hits in `(0, inf)` for the `active` lanes.
    fn intersect(&mut self, org: &V3<F>, dir: &V3<F>, active: F::M) -> HitLanes<F>;
    /// Lanes (of `active`) blocked within `(0, t_max)`.
    fn occluded(&mut self, org: &V3<F>, dir: &V3<F>, t_max: F, active: F::M) -> F::M;
}

/// How far [`shade`] follows a ray and how wide its pixel is.
#[derive(Clone, Copy, Debug)]
pub struct ShadeParams {
    /// Mirror-reflection bounces after the first hit.
    pub max_depth: u32,
    /// The angle (radians) a pixel subtends at the eye
    /// ([`crate::scene::Camera::pixel_spread`]): a ray stands for a cone
    /// this wide, whose width at a hit, over the path's whole length, picks
    /// the texture's mip level (Akenine-Moeller et al., "Texture Level of
    /// Detail Strategies for Real-Time Ray Tracing", Ray Tracing Gems, 2019).
    /// 0 samples level 0 everywhere.
    pub pixel_spread: f32,
}

impl ShadeParams {
    /// The parameters for `camera`'s pixels, `max_depth` bounces.
    pub fn new(camera: &crate::scene::Camera, max_depth: u32) -> ShadeParams {
        ShadeParams { max_depth, pixel_spread: camera.pixel_spread() }
    }
}

/// What shading a vector of rays produced.
#[derive(Clone, Copy, Debug)]
pub struct Shaded<F: Real> {
    /// Linear colour.
    pub color: V3<F>,
    /// Distance to the first hit (+inf where the ray missed).
    pub t: F,
    /// Shading normal at the first hit, facing the ray (0 where it missed).
    pub normal: V3<F>,
}

#[inline(always)]
fn gather_v3<F: Real>(mut f: impl FnMut(usize) -> Vec3) -> V3<F> {
    let mut b = [Vec3::ZERO; MAX_LANES];
    for (i, e) in b.iter_mut().enumerate().take(F::LANES) {
        *e = f(i);
    }
    V3::new(F::from_fn(|i| b[i].x), F::from_fn(|i| b[i].y), F::from_fn(|i| b[i].z))
}

/// Whether every lane holds the same triangle (a packet inside one large
/// triangle, common in scenes of few triangles): then per-triangle data is
/// fetched once and splat, which is exactly what the per-lane gather gives.
#[inline(always)]
fn same_prim<F: Real>(prim: &[u32; MAX_LANES]) -> bool {
    let mut same = true;
    for &p in &prim[1..F::LANES] {
        same &= p == prim[0];
    }
    same
}

/// [`gather_v3`] of per-triangle data (`f(i)` depends only on lane `i`'s
/// triangle), one fetch when `uniform` ([`same_prim`]).
#[inline(always)]
fn gather_tri_v3<F: Real>(uniform: bool, mut f: impl FnMut(usize) -> Vec3) -> V3<F> {
    if uniform {
        V3::splat(f(0))
    } else {
        gather_v3(f)
    }
}

/// [`Real::from_fn`] of per-triangle data, as [`gather_tri_v3`].
#[inline(always)]
fn gather_tri<F: Real>(uniform: bool, mut f: impl FnMut(usize) -> f32) -> F {
    if uniform {
        F::splat(f(0))
    } else {
        F::from_fn(f)
    }
}

/// Shades the `active` rays `org + t dir` (unit `dir`), following mirror
/// reflections for up to `params.max_depth` bounces. `first_hits`, when
/// given, are the rays' nearest hits, already traced (by a large-packet
/// traversal).
///
/// Iterative rather than recursive, so the whole of it inlines into each
/// packet width's `#[target_feature]` entry point: the colour is the sum over
/// bounces of `weight * (1 - r) * local`, where `weight` is the product of the
/// reflectivities `r` before it (the last bounce keeps its whole local colour).
#[inline(always)]
pub fn shade<F: Real, T: RayTracer<F>, const LIGHTS: bool, const TEX: bool, const REFL: bool, const VNORM: bool>(
    scene: &PreparedScene,
    tracer: &mut T,
    org: &V3<F>,
    dir: &V3<F>,
    active: F::M,
    params: ShadeParams,
    first_hits: Option<HitLanes<F>>,
) -> Shaded<F> {
    let zero = F::splat(0.0);
    let one = F::splat(1.0);
    let background = V3::<F>::splat(scene.background);
    let mut out =
        Shaded { color: V3::new(zero, zero, zero), t: F::splat(f32::INFINITY), normal: V3::new(zero, zero, zero) };
    let mut weight = one;
    let (mut org, mut dir, mut active) = (*org, *dir, active);
    // Length of the path so far: the ray cone's width at a hit is its
    // length there times the pixel's spread (flat mirrors keep the spread).
    let mut path = zero;
    let spread = F::splat(params.pixel_spread);
    let mut depth = 0;
    loop {
        let h = match (depth, first_hits) {
            (0, Some(h)) => h,
            _ => tracer.intersect(&org, &dir, active),
        };
        let missed = active.and_not(h.mask);
        out.color = V3::select(missed, out.color.add(background.scale(weight)), out.color);
        if !h.mask.any() {
            return out;
        }
        let uniform = same_prim::<F>(&h.prim);
        let cone = if TEX { (path + h.t) * spread } else { zero };
        let s = surface::<F, TEX, VNORM>(scene, &h, uniform, &dir, cone);
        if depth == 0 {
            out.t = F::select(h.mask, h.t, out.t);
            out.normal = V3::select(h.mask, s.n, out.normal);
        }
        let mat = |i: usize| &scene.materials[scene.shading.tri_material.get(h.prim[i] as usize)];
        let mut local = gather_tri_v3::<F>(uniform, |i| mat(i).ambient).mul(V3::splat(scene.ambient));
        let need_origin = LIGHTS || REFL;
        let origin = if need_origin { offset_lanes(&s.p, &s.ng, scene.offset_scale) } else { s.p };
        if LIGHTS {
            local = add_lights(scene, tracer, &h, uniform, &s, &dir, &origin, local);
        }
        let bounce = REFL && depth < params.max_depth;
        let refl = if bounce { gather_tri::<F>(uniform, |i| mat(i).reflectivity) } else { zero };
        let next = h.mask.and(refl.gt(zero));
        out.color = V3::select(h.mask, out.color.add(local.scale(weight * (one - refl))), out.color);
        if !bounce || !next.any() {
            return out;
        }
        // Mirror direction about the shading normal; the origin is already off the surface.
        dir = dir.sub(s.n.scale(F::splat(2.0) * dir.dot(s.n)));
        org = origin;
        path = path + h.t;
        weight = weight * refl;
        active = next;
        depth += 1;
    }
}

/// The surface at a hit: position, geometric and shading normals (facing the
/// ray), and the diffuse albedo (texture included, at the mip level for a
/// ray cone `cone` wide there).
struct Surface<F: Real> {
    p: V3<F>,
    ng: V3<F>,
    n: V3<F>,
    albedo: V3<F>,
}

#[inline(always)]
fn surface<F: Real, const TEX: bool, const VNORM: bool>(
    scene: &PreparedScene,
    h: &HitLanes<F>,
    uniform: bool,
    dir: &V3<F>,
    cone: F,
) -> Surface<F> {
    let zero = F::splat(0.0);
    let sh = &scene.shading;
    let prim = h.prim;
    let corners = |i: usize| &sh.corners[prim[i] as usize];
    let a = gather_tri_v3::<F>(uniform, |i| corners(i).a);
    let b = gather_tri_v3::<F>(uniform, |i| corners(i).b);
    let c = gather_tri_v3::<F>(uniform, |i| corners(i).c);
    let w0 = F::splat(1.0) - h.u - h.v;
    // From the barycentrics rather than org + t dir: the error does not grow with t.
    let p = a.add(b.sub(a).scale(h.u)).add(c.sub(a).scale(h.v));
    let ng = gather_tri_v3::<F>(uniform, |i| corners(i).normal()).normalize();
    // The ray meets the surface at |cos| = |ng . dir|, whichever way ng faces.
    let cos = ng.dot(*dir);
    let ng = V3::select(cos.gt(zero), ng.neg(), ng);
    let mut n = ng;
    if VNORM {
        // `get`: the flag may be forced on (to measure what it saves) where the scene has none.
        let tn = |i: usize| sh.tri_normals.get(prim[i] as usize).copied().unwrap_or([NO_INDEX; 3]);
        let has = F::M::from_bits((0..F::LANES).fold(0, |m, i| m | (((tn(i)[0] != NO_INDEX) as u32) << i)));
        let vn = |i: usize, c: usize| {
            let k = tn(i)[c];
            if k == NO_INDEX {
                Vec3::Z
            } else {
                sh.normals[k as usize]
            }
        };
        let n0 = gather_tri_v3::<F>(uniform, |i| vn(i, 0));
        let n1 = gather_tri_v3::<F>(uniform, |i| vn(i, 1));
        let n2 = gather_tri_v3::<F>(uniform, |i| vn(i, 2));
        let ni = n0.scale(w0).add(n1.scale(h.u)).add(n2.scale(h.v)).normalize();
        let ni = V3::select(ni.dot(ng).lt(zero), ni.neg(), ni);
        // A zero interpolated normal normalises to NaN: keep the geometric one.
        let ok = has.and(ni.x.eq(ni.x));
        n = V3::select(ok, ni, ng);
    }
    let mat = |i: usize| &scene.materials[sh.tri_material.get(prim[i] as usize)];
    let mut albedo = gather_tri_v3::<F>(uniform, |i| mat(i).diffuse);
    if TEX {
        // Texcoords interpolated per lane, in SIMD, from the corners'
        // (gathered); lanes on untextured triangles get NO_TEXTURE (white).
        let mut tex = [NO_TEXTURE; MAX_LANES];
        let mut st = [[0.0f32; MAX_LANES]; 6];
        for i in 0..F::LANES {
            if let (Some(t), Some(tc)) = (mat(i).diffuse_texture, sh.uv(prim[i] as usize)) {
                tex[i] = t;
                for (c, q) in tc.iter().enumerate() {
                    (st[c * 2][i], st[c * 2 + 1][i]) = (q.x, q.y);
                }
            }
        }
        let s = F::load(&st[0]) * w0 + F::load(&st[2]) * h.u + F::load(&st[4]) * h.v;
        let t = F::load(&st[1]) * w0 + F::load(&st[3]) * h.u + F::load(&st[5]) * h.v;
        let uv_width = footprint_in_uv(&a, &b, &c, &st, cone, cos.abs());
        let tex = sample_lanes::<F>(&scene.textures, &tex, s, t, uv_width);
        albedo = albedo.mul(tex);
    }
    Surface { p, ng, n, albedo }
}

/// The width in texture coordinates of a ray cone `cone` wide that meets the
/// triangle `a b c` (texcoords `st`: s and t of each corner in turn) at the
/// cosine `cos`: the cone's width on the surface, `cone / cos`, scaled by
/// the square root of the triangle's area ratio, texture to world.
/// Degenerate triangles give infinity or NaN, which the sampler maps to its
/// last or first level.
#[inline(always)]
fn footprint_in_uv<F: Real>(a: &V3<F>, b: &V3<F>, c: &V3<F>, st: &[[f32; MAX_LANES]; 6], cone: F, cos: F) -> F {
    let n = b.sub(*a).cross(c.sub(*a));
    let world = n.dot(n).sqrt();
    let (s0, t0) = (F::load(&st[0]), F::load(&st[1]));
    let (ds1, dt1) = (F::load(&st[2]) - s0, F::load(&st[3]) - t0);
    let (ds2, dt2) = (F::load(&st[4]) - s0, F::load(&st[5]) - t0);
    let uv = (ds1 * dt2 - ds2 * dt1).abs();
    cone / cos * (uv / world).sqrt()
}

/// Phong (diffuse + specular) of every point light, each gated by an
/// occlusion ray per lane from `origin` toward the light.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn add_lights<F: Real, T: RayTracer<F>>(
    scene: &PreparedScene,
    tracer: &mut T,
    h: &HitLanes<F>,
    uniform: bool,
    s: &Surface<F>,
    dir: &V3<F>,
    origin: &V3<F>,
    mut color: V3<F>,
) -> V3<F> {
    let zero = F::splat(0.0);
    let view = dir.neg();
    let specular = scene.features.specular;
    let mat = |i: usize| &scene.materials[scene.shading.tri_material.get(h.prim[i] as usize)];
    let (ks, ns) = if specular {
        (gather_tri_v3::<F>(uniform, |i| mat(i).specular), gather_tri::<F>(uniform, |i| mat(i).shininess))
    } else {
        (V3::new(zero, zero, zero), zero)
    };
    for light in &scene.lights {
        let lp = V3::<F>::splat(light.position);
        let l = lp.sub(s.p);
        let dist2 = l.dot(l);
        let ldir = l.scale(F::splat(1.0) / dist2.sqrt());
        let ndotl = s.n.dot(ldir);
        let lit = h.mask.and(ndotl.gt(zero));
        if !lit.any() {
            continue;
        }
        let ls = lp.sub(*origin);
        let ds = ls.dot(ls).sqrt();
        let sdir = ls.scale(F::splat(1.0) / ds);
        let blocked = tracer.occluded(origin, &sdir, ds, lit);
        let visible = lit.and_not(blocked);
        if !visible.any() {
            continue;
        }
        let mut lobe = s.albedo.scale(ndotl);
        if specular {
            let r = s.n.scale(ndotl + ndotl).sub(ldir);
            let rv = r.dot(view).max(zero);
            let p = F::from_fn(|i| rv.lane(i).powf(ns.lane(i)));
            lobe = lobe.add(ks.scale(p));
        }
        let e = V3::<F>::splat(light.intensity).scale(F::splat(1.0) / dist2);
        color = V3::select(visible, color.add(e.mul(lobe)), color);
    }
    color
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::offset_origin;
    use crate::lanes::{dispatch, Isa, LaneKernel};
    use crate::shading::srgb;

    /// The offset as first written, one scalar at a time: the reference the
    /// SIMD form must reproduce bit for bit.
    fn offset_reference(p: f32, n: f32, scale: f32) -> f32 {
        let of = (256.0 * n) as i32;
        let pi = f32::from_bits((p.to_bits() as i32).wrapping_add(if p < 0.0 { -of } else { of }) as u32);
        if p.abs() < scale / 32.0 {
            p + scale / 65536.0 * n
        } else {
            pi
        }
    }

    /// The sRGB8 code as first written, through the same table.
    fn encode_reference(l: f32) -> u8 {
        let c = if l > 0.0 { l.min(1.0) } else { 0.0 };
        srgb::table()[(c * 4096.0 + 0.5) as usize]
    }

    const SCALES: [f32; 3] = [1.0, 1024.0, 1.0 / 64.0];

    fn offset_cases() -> Vec<(Vec3, Vec3)> {
        let ps = [0.0, -0.0, 1e-30, -1e-30, 0.031, 0.03125, -0.03125, 0.5, -2.0, 1e3, -5e4, 7e5, -3e38, f32::MAX];
        let ns = [0.0, 1.0, -1.0, 0.577, -0.3, 1e-3, -0.999];
        let mut out = Vec::new();
        for (i, &a) in ps.iter().enumerate() {
            for (j, &b) in ns.iter().enumerate() {
                let p = Vec3::new(a, ps[(i + 3) % ps.len()], -a);
                out.push((p, Vec3::new(b, ns[(j + 2) % ns.len()], -b)));
            }
        }
        out
    }

    /// Offsets of the cases (a different case in each lane) at every scale, as bits.
    #[inline(always)]
    fn run_offsets<F: Real>(cases: &[(Vec3, Vec3)]) -> Vec<[u32; 3]> {
        let mut out = Vec::new();
        for scale in SCALES {
            for chunk in cases.chunks(F::LANES) {
                let mut b = [[0.0f32; MAX_LANES]; 6];
                for (i, (p, n)) in chunk.iter().enumerate() {
                    for k in 0..3 {
                        (b[k][i], b[3 + k][i]) = (p[k], n[k]);
                    }
                }
                let p = V3::new(F::load(&b[0]), F::load(&b[1]), F::load(&b[2]));
                let n = V3::new(F::load(&b[3]), F::load(&b[4]), F::load(&b[5]));
                let o = offset_lanes::<F>(&p, &n, scale);
                out.extend((0..chunk.len()).map(|i| o.lane(i).to_array().map(f32::to_bits)));
            }
        }
        out
    }

    /// sRGB codes of `values` in chunks of `F`'s width.
    #[inline(always)]
    fn run_encode<F: Real>(values: &[f32]) -> Vec<u8> {
        let mut out = Vec::new();
        for chunk in values.chunks(F::LANES) {
            let mut b = [0.0f32; MAX_LANES];
            b[..chunk.len()].copy_from_slice(chunk);
            out.extend_from_slice(&srgb::encode_lanes(F::load(&b))[..chunk.len()]);
        }
        out
    }

    /// The cases and values of the test, run at one lane width.
    struct Runs<'a>(&'a [(Vec3, Vec3)], &'a [f32]);

    impl LaneKernel for Runs<'_> {
        type Output = (Vec<[u32; 3]>, Vec<u8>);
        #[inline(always)]
        fn run<F: Real, const S: usize>(self) -> Self::Output {
            (run_offsets::<F>(self.0), run_encode::<F>(self.1))
        }
    }

    #[test]
    fn offsets_and_srgb_codes_agree_at_every_lane_width() {
        let cases = offset_cases();
        let mut want = Vec::new();
        for s in SCALES {
            for &(p, n) in &cases {
                let o = [0, 1, 2].map(|k| offset_reference(p[k], n[k], s));
                want.push(o.map(f32::to_bits));
            }
        }
        // The public scalar offset is the same function.
        for (i, &(p, n)) in cases.iter().enumerate() {
            assert_eq!(offset_origin(p, n).to_array().map(f32::to_bits), want[i], "offset_origin({p}, {n})");
        }
        let mut values: Vec<f32> = (0..=5000).map(|i| i as f32 / 4500.0).collect();
        values.extend([-1.0, -0.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e-40, 0.5 / 4096.0, 1.5 / 4096.0]);
        let want_codes: Vec<u8> = values.iter().map(|&l| encode_reference(l)).collect();
        let check = |name: &str, (o, c): (Vec<[u32; 3]>, Vec<u8>)| {
            assert_eq!(o.len(), want.len());
            for (i, (g, w)) in o.iter().zip(&want).enumerate() {
                assert_eq!(g, w, "{name}: offset case {i}: {:?}", cases[i % cases.len()]);
            }
            assert_eq!(c.len(), want_codes.len());
            for (i, (g, w)) in c.iter().zip(&want_codes).enumerate() {
                assert_eq!(g, w, "{name}: sRGB code of {}", values[i]);
            }
        };
        for &isa in Isa::ALL.iter().filter(|i| i.available()) {
            check(isa.name(), dispatch(isa, Runs(&cases, &values)));
        }
    }

    #[test]
    fn offset_moves_off_the_plane_on_the_normal_side() {
        for p in [Vec3::new(0.001, 0.0, 0.0), Vec3::new(1e3, -5e4, 3.0), Vec3::new(-7e5, 2.0, 1e-3)] {
            let n = Vec3::new(0.0, 1.0, 0.0);
            let o = offset_origin(p, n);
            assert!(o.y > p.y, "{p} -> {o}");
            assert_eq!(o.x, p.x);
        }
    }
}
