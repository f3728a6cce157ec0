//! The watertight ray/triangle test of Woop, Benthin and Wald, "Watertight
//! Ray/Triangle Intersection" (JCGT 2013), in f32 and generic over lanes.
//!
//! Per ray, the axis `kz` of the direction's largest magnitude becomes the
//! ray's z axis, `kx` and `ky` follow it cyclically (swapped when `dir[kz]`
//! is negative, which keeps the winding), and a shear `(Sx, Sy, Sz)` maps the
//! direction to +z. Per triangle the vertices are moved to the ray origin,
//! sheared, and the three 2D edge functions `U, V, W` decide the hit. An edge
//! function depends only on the edge's two vertices and the ray, so two
//! triangles sharing an edge compute the same value with opposite sign: a ray
//! can not slip between them (no cracks), which the projected barycentric
//! test of [`super::triangle`] does not promise. An edge function that rounds to
//! exactly 0 is recomputed in f64, as in the paper, so that its sign is right.
//!
//! Hits nearer than a conservative bound on the rounding error of `t` (PBRT
//! 3's `deltaT`) are rejected, so rays leaving a surface do not re-hit it.
//!
//! In a packet the lanes can have different `kz`: [`WatertightRay`] keeps the
//! axis choice per lane as masks and picks components with selects; when all
//! lanes agree (always for one ray, usually for coherent packets) it records
//! the common axes and picks components directly. Either way each lane gets
//! the very values of its single ray (a select is exact), and the f64
//! recomputation of zero edge functions runs per lane on stored lanes, so the
//! single-ray path and every packet width (the renderer's `--triangle-test
//! watertight`) give the same hits bit for bit.
//!
//! The test works on raw vertices ([`WatertightTri`], 36 bytes), kept apart
//! from shading data and indexed like the paper's records (a
//! [`TriangleStore`] holds both), so hit `prim` numbers are the same as the
//! paper's test.

use super::triangle::{TriHit, TriangleStore, TriangleTest, WatertightTri};
use crate::lanes::{Mask, Real, V3};
use glam::Vec3;

/// The watertight test, for [`crate::KdTree::intersect_with`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Watertight;

/// Which axis a per-lane choice stands for: masks for axis 0 and axis 1
/// (neither set means axis 2).
#[derive(Clone, Copy, Debug)]
struct AxisLanes<M> {
    is0: M,
    is1: M,
}

/// The per-ray precomputation of the watertight test.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay<F: Real> {
    /// Ray origin.
    pub org: V3<F>,
    kx: AxisLanes<F::M>,
    ky: AxisLanes<F::M>,
    kz: AxisLanes<F::M>,
    /// `(kx, ky, kz)` when every lane chose the same axes.
    uniform: Option<[u8; 3]>,
    /// The origin's `(kx, ky, kz)` components (when `uniform`).
    org_k: V3<F>,
    /// Shear `dir[kx] / dir[kz]`.
    pub sx: F,
    /// Shear `dir[ky] / dir[kz]`.
    pub sy: F,
    /// Scale `1 / dir[kz]`.
    pub sz: F,
}

impl<F: Real> WatertightRay<F> {
    #[inline(always)]
    fn pick(v: &V3<F>, k: &AxisLanes<F::M>) -> F {
        F::select(k.is0, v.x, F::select(k.is1, v.y, v.z))
    }

    /// Components `(kx, ky, kz)` of `v`.
    #[inline(always)]
    fn permute(&self, v: &V3<F>) -> (F, F, F) {
        match self.uniform {
            Some([x, y, z]) => (v.axis(x as usize), v.axis(y as usize), v.axis(z as usize)),
            None => (Self::pick(v, &self.kx), Self::pick(v, &self.ky), Self::pick(v, &self.kz)),
        }
    }

    /// Components `(kx, ky, kz)` of `p - org` for the triangle's three
    /// vertices, deciding the axis case once per triangle. With uniform axes
    /// each scalar vertex is permuted before it is broadcast (scalar loads
    /// instead of selecting among vectors); the lanes get the same values
    /// either way, since subtraction is per component. No closures here: this
    /// runs inside the packet paths' `#[target_feature]` kernels.
    #[inline(always)]
    fn relative(&self, tri: &WatertightTri) -> [(F, F, F); 3] {
        match self.uniform {
            Some(k) => {
                [self.relative_uniform(tri.a, k), self.relative_uniform(tri.b, k), self.relative_uniform(tri.c, k)]
            }
            None => [
                self.permute(&V3::<F>::splat(tri.a).sub(self.org)),
                self.permute(&V3::<F>::splat(tri.b).sub(self.org)),
                self.permute(&V3::<F>::splat(tri.c).sub(self.org)),
            ],
        }
    }

    /// `p - org` in the axes `k`, permuting the scalar `p` before the broadcast.
    #[inline(always)]
    fn relative_uniform(&self, p: Vec3, [x, y, z]: [u8; 3]) -> (F, F, F) {
        let p = p.to_array();
        (
            F::splat(p[x as usize]) - self.org_k.x,
            F::splat(p[y as usize]) - self.org_k.y,
            F::splat(p[z as usize]) - self.org_k.z,
        )
    }
}

/// `x` in f32 with its sign kept: a nonzero value that underflows becomes
/// the smallest subnormal, so the edge test still sees which side it is on.
#[inline]
fn f32_keep_sign(x: f64) -> f32 {
    let f = x as f32;
    if f == 0.0 && x != 0.0 {
        if x > 0.0 {
            f32::from_bits(1)
        } else {
            -f32::from_bits(1)
        }
    } else {
        f
    }
}

/// `p * q - r * s` with the products exact (f32 products fit f64 exactly).
#[inline]
fn diff_of_products_f64(p: f32, q: f32, r: f32, s: f32) -> f32 {
    f32_keep_sign(p as f64 * q as f64 - r as f64 * s as f64)
}

/// The axis every lane of `k` stands for, or `None` when the lanes differ.
#[inline(always)]
fn common_axis<M: Mask>(k: &AxisLanes<M>, all: u32) -> Option<u8> {
    match (k.is0.bits() & all, k.is1.bits() & all) {
        (b, 0) if b == all => Some(0),
        (0, b) if b == all => Some(1),
        (0, 0) => Some(2),
        _ => None,
    }
}

#[inline(always)]
fn max3<F: Real>(a: F, b: F, c: F) -> F {
    a.abs().max(b.abs()).max(c.abs())
}

/// The edge functions `(p * q - r * s)` of the lanes in `redo`, recomputed
/// with exact products (their f32 value rounded to zero, which loses the
/// sign); the other lanes keep `e`. Plain loops over stored lanes, no
/// closures: this runs inside the packet paths' `#[target_feature]` kernels.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // five lane arrays indexed alike
fn redo_lanes<F: Real>(redo: u32, e: F, p: F, q: F, r: F, s: F) -> F {
    let mut b = [[0.0f32; 16]; 5];
    e.store(&mut b[0]);
    p.store(&mut b[1]);
    q.store(&mut b[2]);
    r.store(&mut b[3]);
    s.store(&mut b[4]);
    for i in 0..F::LANES {
        if redo >> i & 1 != 0 {
            b[0][i] = diff_of_products_f64(b[1][i], b[2][i], b[3][i], b[4][i]);
        }
    }
    F::load(&b[0])
}

impl TriangleTest for Watertight {
    type Tri = WatertightTri;
    type Ray<F: Real> = WatertightRay<F>;

    #[inline(always)]
    fn prepare<F: Real>(org: &V3<F>, dir: &V3<F>) -> WatertightRay<F> {
        let (ax, ay, az) = (dir.x.abs(), dir.y.abs(), dir.z.abs());
        // The paper's max_dim: x on ties with y or z, then y on ties with z.
        let kz0 = ax.ge(ay).and(ax.ge(az));
        let kz1 = ay.ge(az).and_not(kz0);
        let kz2 = F::M::from_bits(!(kz0.bits() | kz1.bits()) & lane_bits::<F>());
        let dz = F::select(kz0, dir.x, F::select(kz1, dir.y, dir.z));
        let swap = dz.lt(F::splat(0.0));
        // (kz, swap) -> (kx, ky): (0,-) (1,2), (0,s) (2,1), (1,-) (2,0),
        // (1,s) (0,2), (2,-) (0,1), (2,s) (1,0).
        let kx = AxisLanes { is0: kz1.and(swap).or(kz2.and_not(swap)), is1: kz0.and_not(swap).or(kz2.and(swap)) };
        let ky = AxisLanes { is0: kz1.and_not(swap).or(kz2.and(swap)), is1: kz0.and(swap).or(kz2.and_not(swap)) };
        let kz = AxisLanes { is0: kz0, is1: kz1 };
        let all = lane_bits::<F>();
        let uniform = match (common_axis(&kx, all), common_axis(&ky, all), common_axis(&kz, all)) {
            (Some(x), Some(y), Some(z)) => Some([x, y, z]),
            _ => None,
        };
        let mut r = WatertightRay { org: *org, kx, ky, kz, uniform, org_k: *org, sx: dz, sy: dz, sz: dz };
        let (ox, oy, oz) = r.permute(org);
        r.org_k = V3 { x: ox, y: oy, z: oz };
        let (dx, dy, dz) = r.permute(dir);
        r.sx = dx / dz;
        r.sy = dy / dz;
        r.sz = F::splat(1.0) / dz;
        r
    }

    #[inline(always)]
    fn intersect<F: Real>(tri: &WatertightTri, ray: &WatertightRay<F>, t_min: F, t_max: F) -> TriHit<F> {
        let zero = F::splat(0.0);
        let [(a_x, a_y, a_z), (b_x, b_y, b_z), (c_x, c_y, c_z)] = ray.relative(tri);
        let ax = a_x - ray.sx * a_z;
        let ay = a_y - ray.sy * a_z;
        let bx = b_x - ray.sx * b_z;
        let by = b_y - ray.sy * b_z;
        let cx = c_x - ray.sx * c_z;
        let cy = c_y - ray.sy * c_z;
        let mut eu = cx * by - cy * bx;
        let mut ev = ax * cy - ay * cx;
        let mut ew = bx * ay - by * ax;
        let on_edge = eu.eq(zero).or(ev.eq(zero)).or(ew.eq(zero));
        if on_edge.any() {
            // Rounded to exactly zero: the sign is unknown in f32, exact in f64.
            let m = on_edge.bits();
            eu = redo_lanes(m, eu, cx, by, cy, bx);
            ev = redo_lanes(m, ev, ax, cy, ay, cx);
            ew = redo_lanes(m, ew, bx, ay, by, ax);
        }
        // Two-sided: all edge functions of one sign. NaN compares false: a miss.
        let front = eu.ge(zero).and(ev.ge(zero)).and(ew.ge(zero));
        let back = eu.le(zero).and(ev.le(zero)).and(ew.le(zero));
        let det = eu + ev + ew;
        let inside = front.or(back).and_not(det.eq(zero));
        if !inside.any() {
            return TriHit { mask: inside, inside, t: zero, u: zero, v: zero };
        }
        let az = ray.sz * a_z;
        let bz = ray.sz * b_z;
        let cz = ray.sz * c_z;
        let tn = eu * az + ev * bz + ew * cz;
        // One division per triangle: t, u and v all scale by 1 / det. The hit
        // t still depends only on the ray and the triangle, never on the
        // t_max it was tested against (the paper's deferred sign test would
        // make the kd-tree and brute force disagree by test order).
        let inv = F::splat(1.0) / det;
        let t = tn * inv;
        let in_range = inside.and(t.gt(t_min)).and(t.lt(t_max));
        let (u, v) = (ev * inv, ew * inv);
        if !in_range.any() {
            // u and v still count: the traversal breaks ties at t == t_max with them.
            return TriHit { mask: in_range, inside, t, u, v };
        }
        // A hit closer than the rounding error of t itself is the ray's own
        // surface (a shadow or reflection ray leaving it): rejected, with the
        // conservative bound of Pharr, Jakob and Humphreys (PBRT 3, 3.9.2).
        // Without it a ray leaving a large triangle at a grazing angle
        // re-hits it: the shear of vertices ~1000 units away rounds by more
        // than offset_origin's 256 ulps of the hit point.
        let max_zt = max3(az, bz, cz);
        let max_xt = max3(ax, bx, cx);
        let max_yt = max3(ay, by, cy);
        let max_e = max3(eu, ev, ew);
        let g2 = F::splat(gamma(2));
        let g3 = F::splat(gamma(3));
        let g5 = F::splat(gamma(5));
        let delta_z = g3 * max_zt;
        let delta_x = g5 * (max_xt + max_zt);
        let delta_y = g5 * (max_yt + max_zt);
        let delta_e = F::splat(2.0) * (g2 * max_xt * max_yt + delta_y * max_xt + delta_x * max_yt);
        // The bound scales by |1 / det| like t; computing t as tn * (1 / det)
        // rather than tn / det adds at most one rounding, far inside the factor 3.
        let delta_t = F::splat(3.0) * (g3 * max_e * max_zt + delta_e * max_zt + delta_z * max_e) * inv.abs();
        let mask = in_range.and(t.gt(delta_t));
        TriHit { mask, inside, t, u, v }
    }

    #[inline(always)]
    fn records<'a>(store: &TriangleStore<'a>) -> &'a [WatertightTri] {
        store.corners
    }
}

/// PBRT's `gamma(n) = n u / (1 - n u)`, `u` the f32 unit roundoff: the
/// relative error bound of `n` chained roundings.
const fn gamma(n: u32) -> f32 {
    let u = f32::EPSILON * 0.5;
    (n as f32 * u) / (1.0 - n as f32 * u)
}

#[inline(always)]
fn lane_bits<F: Real>() -> u32 {
    if F::LANES >= 32 {
        u32::MAX
    } else {
        (1u32 << F::LANES) - 1
    }
}

/// Nearest hit by testing every triangle (lower index on equal `t`): the
/// oracle the kd-tree is compared with.
pub fn brute_force_intersect(
    tris: &[WatertightTri],
    org: Vec3,
    dir: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<(f32, u32, f32, f32)> {
    let ray = Watertight::prepare::<f32>(&V3::splat(org), &V3::splat(dir));
    let mut best: Option<(f32, u32, f32, f32)> = None;
    for (i, tri) in tris.iter().enumerate() {
        let h = Watertight::intersect::<f32>(tri, &ray, t_min, best.map_or(t_max, |b| b.0));
        if h.mask {
            best = Some((h.t, i as u32, h.u, h.v));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit(tri: &WatertightTri, o: Vec3, d: Vec3) -> Option<(f32, f32, f32)> {
        let ray = Watertight::prepare::<f32>(&V3::splat(o), &V3::splat(d));
        let h = Watertight::intersect::<f32>(tri, &ray, 0.0, f32::INFINITY);
        h.mask.then_some((h.t, h.u, h.v))
    }

    fn unit() -> WatertightTri {
        WatertightTri { a: Vec3::ZERO, b: Vec3::X, c: Vec3::Y }
    }

    #[test]
    fn hits_inside_with_barycentrics_both_sides() {
        for (o, d) in [(Vec3::new(0.25, 0.5, 1.0), -Vec3::Z), (Vec3::new(0.25, 0.5, -2.0), Vec3::Z)] {
            let (t, u, v) = hit(&unit(), o, d).unwrap();
            assert_eq!(t, o.z.abs());
            assert!((u - 0.25).abs() < 1e-6 && (v - 0.5).abs() < 1e-6, "{u} {v}");
        }
    }

    #[test]
    fn misses_outside_behind_and_parallel() {
        assert!(hit(&unit(), Vec3::new(0.8, 0.8, 1.0), -Vec3::Z).is_none());
        assert!(hit(&unit(), Vec3::new(0.2, 0.2, -1.0), -Vec3::Z).is_none());
        assert!(hit(&unit(), Vec3::new(-1.0, 0.2, 0.0), Vec3::X).is_none());
        assert!(hit(&unit(), Vec3::new(0.2, 0.2, 1.0), Vec3::ZERO).is_none());
        assert!(hit(&unit(), Vec3::new(0.2, 0.2, 1.0), Vec3::new(f32::NAN, 0.0, -1.0)).is_none());
    }

    #[test]
    fn edges_and_vertices_count_and_every_axis_works() {
        for p in
            [Vec3::new(0.5, 0.0, 1.0), Vec3::new(0.0, 0.5, 1.0), Vec3::new(0.5, 0.5, 1.0), Vec3::new(1.0, 0.0, 1.0)]
        {
            assert!(hit(&unit(), p, -Vec3::Z).is_some(), "{p}");
        }
        for d in [Vec3::new(0.3, 0.2, -1.0), Vec3::new(0.9, 0.1, -0.5), Vec3::new(-0.1, -0.9, -0.5)] {
            let target = Vec3::new(0.2, 0.3, 0.0);
            let (t, _, _) = hit(&unit(), target - d * 3.0, d).unwrap();
            assert!((t - 3.0).abs() < 1e-5);
        }
    }

    #[test]
    fn rays_leaving_a_large_triangle_do_not_rehit_it() {
        // A 2600-unit floor (as in the conference scene) and shadow rays from
        // offset hit points at grazing angles: the shear rounds by more than the offset.
        let floor = WatertightTri {
            a: Vec3::new(-946.888, -1.57216, -1016.1),
            b: Vec3::new(-946.888, -1.57216, 668.489),
            c: Vec3::new(1653.25, -1.57216, -1016.1),
        };
        let mut rehits = 0;
        for i in 0..2000 {
            let f = i as f32 / 2000.0;
            let p = Vec3::new(-800.0 + 1500.0 * f, -1.57216, -1000.0 + 900.0 * (1.0 - f));
            let o = crate::geometry::offset_origin(p, Vec3::Y);
            let d = Vec3::new(1.0 - f, 0.02 + 0.1 * f, f - 0.5).normalize();
            rehits += hit(&floor, o, d).is_some() as usize;
        }
        assert_eq!(rehits, 0);
        // Rays arriving from above still hit it.
        assert!(hit(&floor, Vec3::new(0.0, 10.0, 0.0), Vec3::new(0.3, -1.0, 0.1)).is_some());
    }

    #[test]
    fn shared_edge_is_never_missed() {
        // Two triangles sharing the diagonal of a unit square; rays through points on it.
        let t0 = WatertightTri { a: Vec3::ZERO, b: Vec3::X, c: Vec3::ONE.with_z(0.0) };
        let t1 = WatertightTri { a: Vec3::ZERO, b: Vec3::ONE.with_z(0.0), c: Vec3::Y };
        for i in 0..=1000 {
            let s = i as f32 / 1000.0;
            let o = Vec3::new(s + 0.37, s - 0.21, 1.0);
            let d = Vec3::new(s, s, 0.0) - o;
            assert!(hit(&t0, o, d).is_some() || hit(&t1, o, d).is_some(), "{s}");
        }
    }
}
