//! The triangle records both tests read ([`TriAccel`], [`WatertightTri`],
//! held together by a [`TriangleStore`]), the [`TriangleTest`] trait every
//! traversal is generic over, and the paper's projected barycentric test.
//!
//! After Badouel (1990) as optimised by Wald et al. (2001, section 3): the
//! triangle is projected onto the coordinate plane perpendicular to the
//! dominant axis `k` of its normal. The record holds the plane equation
//! divided by the normal's `k` component and the two scaled edge equations in
//! the projected (u, v) plane, so a test costs one division and a handful of
//! multiply-adds. 48 bytes, 16-byte aligned: three 16-byte quarters of a cache
//! line, nothing a shader needs (that lives in the prepared scene's shading data).

use crate::lanes::{Mask, Real, V3};
use glam::{DVec3, Vec3};
use std::sync::OnceLock;

/// One triangle's intersection data (48 bytes, 16-byte aligned).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(16))]
pub struct TriAccel {
    /// Normal's u component over its k component.
    pub n_u: f32,
    /// Normal's v component over its k component.
    pub n_v: f32,
    /// Plane offset `dot(N, A) / N_k`.
    pub n_d: f32,
    /// Projection axis: 0, 1 or 2 (the normal's dominant axis).
    pub k: u32,
    /// First edge equation (barycentric of vertex B), u coefficient.
    pub b_nu: f32,
    /// First edge equation, v coefficient.
    pub b_nv: f32,
    /// First edge equation, constant.
    pub b_d: f32,
    /// Padding that keeps the record at 48 bytes.
    pub pad0: u32,
    /// Second edge equation (barycentric of vertex C), u coefficient.
    pub c_nu: f32,
    /// Second edge equation, v coefficient.
    pub c_nv: f32,
    /// Second edge equation, constant.
    pub c_d: f32,
    /// Padding that keeps the record at 48 bytes.
    pub pad1: u32,
}

const _: () = assert!(std::mem::size_of::<TriAccel>() == 48);
const _: () = assert!(std::mem::align_of::<TriAccel>() == 16);

/// The axes that follow `k`: u = (k+1) mod 3, v = (k+2) mod 3.
pub const MOD3: [usize; 5] = [0, 1, 2, 0, 1];

impl TriAccel {
    /// The record for triangle (a, b, c), or `None` when it is degenerate
    /// (zero area, or so thin that the projected edge equations overflow).
    pub fn new(a: Vec3, b: Vec3, c: Vec3) -> Option<TriAccel> {
        // Computed in f64 so that the record is as accurate as f32 can hold.
        let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
        let (e1, e2, n, k) = plane(a, b, c);
        if n[k] == 0.0 || !n[k].is_finite() {
            return None;
        }
        let (u, v) = (MOD3[k + 1], MOD3[k + 2]);
        let det = e1[u] * e2[v] - e1[v] * e2[u];
        if det == 0.0 {
            return None;
        }
        let [n_u, n_v] = over_k(n, k);
        let r = TriAccel {
            n_u,
            n_v,
            n_d: (n.dot(a) / n[k]) as f32,
            k: k as u32,
            b_nu: (e2[v] / det) as f32,
            b_nv: (-e2[u] / det) as f32,
            b_d: ((a[v] * e2[u] - a[u] * e2[v]) / det) as f32,
            pad0: 0,
            c_nu: (-e1[v] / det) as f32,
            c_nv: (e1[u] / det) as f32,
            c_d: ((a[u] * e1[v] - a[v] * e1[u]) / det) as f32,
            pad1: 0,
        };
        let all = [r.n_u, r.n_v, r.n_d, r.b_nu, r.b_nv, r.b_d, r.c_nu, r.c_nv, r.c_d];
        if all.iter().all(|x| x.is_finite()) {
            Some(r)
        } else {
            None
        }
    }

    /// The geometric normal (unnormalised, not oriented): `N / N_k`.
    #[inline]
    pub fn normal(&self) -> Vec3 {
        let k = self.k as usize;
        let mut n = [0.0f32; 3];
        n[k] = 1.0;
        n[MOD3[k + 1]] = self.n_u;
        n[MOD3[k + 2]] = self.n_v;
        Vec3::from(n)
    }
}

/// The edges `b - a`, `c - a` of triangle (a, b, c), its normal `e1 x e2`
/// and the normal's dominant axis `k` (the projection axis), in f64: the
/// one computation of the plane that [`TriAccel::new`] and
/// [`WatertightTri::normal`] share, so both give the same normal bit for bit.
#[inline(always)]
fn plane(a: DVec3, b: DVec3, c: DVec3) -> (DVec3, DVec3, DVec3, usize) {
    let e1 = b - a;
    let e2 = c - a;
    let n = e1.cross(e2);
    let an = n.abs();
    let k = if an.x >= an.y && an.x >= an.z {
        0
    } else if an.y >= an.z {
        1
    } else {
        2
    };
    (e1, e2, n, k)
}

/// The normal's u and v components over its k component, rounded to f32.
#[inline(always)]
fn over_k(n: DVec3, k: usize) -> [f32; 2] {
    [(n[MOD3[k + 1]] / n[k]) as f32, (n[MOD3[k + 2]] / n[k]) as f32]
}

/// The outcome of testing one triangle against every lane of a ray vector.
#[derive(Clone, Copy, Debug)]
pub struct TriHit<F: Real> {
    /// Lanes whose ray hits the triangle inside `(t_min, t_max)`.
    pub mask: F::M,
    /// Lanes whose ray meets the triangle's plane inside its edges, at any `t`
    /// (for tie-breaking at exactly equal `t`).
    pub inside: F::M,
    /// Distance along the ray (valid in `mask` lanes).
    pub t: F,
    /// Barycentric weight of vertex B.
    pub u: F,
    /// Barycentric weight of vertex C.
    pub v: F,
}

/// Tests `tri` against rays `org + t dir` for `t` in the open interval
/// `(t_min, t_max)`. Two-sided; edges and vertices count as inside.
///
/// Generic over the lane type, so the single-ray and every packet path run
/// exactly these operations in this order.
#[inline(always)]
pub fn intersect<F: Real>(tri: &TriAccel, org: &V3<F>, dir: &V3<F>, t_min: F, t_max: F) -> TriHit<F> {
    let k = tri.k as usize;
    let (ku, kv) = (MOD3[k + 1], MOD3[k + 2]);
    let (ok, ou, ov) = (org.axis(k), org.axis(ku), org.axis(kv));
    let (dk, du, dv) = (dir.axis(k), dir.axis(ku), dir.axis(kv));
    let n_u = F::splat(tri.n_u);
    let n_v = F::splat(tri.n_v);
    let denom = dk + n_u * du + n_v * dv;
    let num = F::splat(tri.n_d) - ok - n_u * ou - n_v * ov;
    let t = num / denom;
    // A ray parallel to the plane gives an infinite or NaN t: both compare false.
    let in_range = t.gt(t_min).and(t.lt(t_max));
    let hu = ou + t * du;
    let hv = ov + t * dv;
    let lambda = hu * F::splat(tri.b_nu) + hv * F::splat(tri.b_nv) + F::splat(tri.b_d);
    let mue = hu * F::splat(tri.c_nu) + hv * F::splat(tri.c_nv) + F::splat(tri.c_d);
    let zero = F::splat(0.0);
    let inside = lambda.ge(zero).and(mue.ge(zero)).and((lambda + mue).le(F::splat(1.0)));
    TriHit { mask: in_range.and(inside), inside, t, u: lambda, v: mue }
}

/// One triangle's vertices, as the watertight test reads them (36 bytes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct WatertightTri {
    /// Vertex A (barycentric weight `1 - u - v`).
    pub a: Vec3,
    /// Vertex B (weight `u`).
    pub b: Vec3,
    /// Vertex C (weight `v`).
    pub c: Vec3,
}

const _: () = assert!(std::mem::size_of::<WatertightTri>() == 36);

impl WatertightTri {
    /// The geometric normal (unnormalised, not oriented), exactly
    /// [`TriAccel::normal`] of the record [`TriAccel::new`] makes of these
    /// corners: computed the same way, in f64, from the corners, so a
    /// scene need not keep the paper's records to shade.
    #[inline]
    pub fn normal(&self) -> Vec3 {
        let (_, _, n, k) = plane(self.a.as_dvec3(), self.b.as_dvec3(), self.c.as_dvec3());
        let [n_u, n_v] = over_k(n, k);
        let mut out = [0.0f32; 3];
        out[k] = 1.0;
        out[MOD3[k + 1]] = n_u;
        out[MOD3[k + 2]] = n_v;
        Vec3::from(out)
    }

    /// The paper's record of these corners ([`TriAccel::new`]), or, for
    /// corners it refuses (which a prepared scene never keeps), a record
    /// that no ray hits.
    pub fn accel(&self) -> TriAccel {
        TriAccel::new(self.a, self.b, self.c).unwrap_or(TriAccel { b_d: -1.0, ..TriAccel::default() })
    }
}

impl From<[Vec3; 3]> for WatertightTri {
    fn from([a, b, c]: [Vec3; 3]) -> Self {
        WatertightTri { a, b, c }
    }
}

/// The triangle records of a scene, one array per test, indexed alike by
/// triangle number (in the kd-tree's leaf order): what a [`TriangleTest`]
/// picks its records from. The corners are always there; the paper's
/// records are made of them the first time something asks for them (the
/// [`Barycentric`] test, or a large packet's whole-packet test), so a scene
/// traced only by the watertight test never holds them.
#[derive(Clone, Copy, Debug)]
pub struct TriangleStore<'a> {
    /// The paper's 48-byte records, once made.
    accel: &'a OnceLock<Vec<TriAccel>>,
    /// The corners, as the watertight test reads them.
    pub corners: &'a [WatertightTri],
}

impl<'a> TriangleStore<'a> {
    /// The store of `corners`, whose paper's records are (or will be) in `accel`.
    pub fn new(accel: &'a OnceLock<Vec<TriAccel>>, corners: &'a [WatertightTri]) -> Self {
        TriangleStore { accel, corners }
    }

    /// The paper's records, indexed like the corners: made of them
    /// ([`WatertightTri::accel`]) on the first call, on the calling thread
    /// (a rayon job of its own could be stolen by a thread that would then
    /// wait on itself), about 30 ns per triangle.
    #[inline]
    pub fn accel(&self) -> &'a [TriAccel] {
        let corners = self.corners;
        self.accel.get_or_init(|| corners.iter().map(WatertightTri::accel).collect())
    }
}

/// A ray/triangle test that traversal can be instantiated with.
///
/// The traversal calls [`TriangleTest::prepare`] once per ray (or packet)
/// and [`TriangleTest::intersect`] per candidate triangle, on the test's own
/// per-triangle records, so tests with different precomputations (the
/// paper's projected plane records, or raw vertices for the watertight test)
/// share one traversal. Both are generic over the lane type, so the
/// single-ray and every packet path run the same operations: `intersect` must
/// be a pure, lane-wise function of its inputs (IEEE-exact [`Real`]
/// operations only), and the kd-tree, brute force and every packet width then
/// agree bit for bit. A test is chosen at compile time (a type parameter of
/// the traversal and the renderer), never per ray.
pub trait TriangleTest {
    /// The per-triangle record, indexed by triangle (prim) number.
    type Tri: Copy + Send + Sync;
    /// What the test precomputes per ray (or per lane of a packet) before traversal.
    type Ray<F: Real>: Copy;
    /// The per-ray precomputation for rays `org + t dir`.
    fn prepare<F: Real>(org: &V3<F>, dir: &V3<F>) -> Self::Ray<F>;
    /// Tests `tri` for `t` in the open interval `(t_min, t_max)`; two-sided,
    /// edges and vertices count as inside.
    fn intersect<F: Real>(tri: &Self::Tri, ray: &Self::Ray<F>, t_min: F, t_max: F) -> TriHit<F>;
    /// This test's records in `store`, indexed by triangle number.
    fn records<'a>(store: &TriangleStore<'a>) -> &'a [Self::Tri];
}

/// The paper's projected barycentric test ([`intersect`] on [`TriAccel`]):
/// the fastest, but rays can slip through shared edges (`--triangle-test bary`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Barycentric;

/// The ray as [`Barycentric`] needs it: origin and direction, nothing precomputed.
#[derive(Clone, Copy, Debug)]
pub struct BaryRay<F: Real> {
    /// Origin.
    pub org: V3<F>,
    /// Direction.
    pub dir: V3<F>,
}

impl TriangleTest for Barycentric {
    type Tri = TriAccel;
    type Ray<F: Real> = BaryRay<F>;
    #[inline(always)]
    fn prepare<F: Real>(org: &V3<F>, dir: &V3<F>) -> BaryRay<F> {
        BaryRay { org: *org, dir: *dir }
    }
    #[inline(always)]
    fn intersect<F: Real>(tri: &TriAccel, ray: &BaryRay<F>, t_min: F, t_max: F) -> TriHit<F> {
        intersect(tri, &ray.org, &ray.dir, t_min, t_max)
    }
    #[inline(always)]
    fn records<'a>(store: &TriangleStore<'a>) -> &'a [TriAccel] {
        store.accel()
    }
}

/// Which ray/triangle test the renderer runs: a render setting, dispatched
/// once per tile to code specialised for the test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum TriangleTestKind {
    /// The paper's projected barycentric test ([`Barycentric`], on `TriAccel`).
    Bary,
    /// Woop, Benthin and Wald's watertight test ([`crate::geometry::Watertight`]):
    /// the default, since no ray escapes a closed mesh through it and it
    /// costs 0-7 % of packet primary-ray throughput (BENCHMARKS.md, "Accuracy").
    #[default]
    Watertight,
}

impl TriangleTestKind {
    /// Both tests.
    pub const ALL: [TriangleTestKind; 2] = [TriangleTestKind::Bary, TriangleTestKind::Watertight];

    /// The name the CLI and the JSON use.
    pub fn name(self) -> &'static str {
        match self {
            TriangleTestKind::Bary => "bary",
            TriangleTestKind::Watertight => "watertight",
        }
    }
}

impl std::fmt::Display for TriangleTestKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TriangleTestKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "bary" => Ok(TriangleTestKind::Bary),
            "watertight" => Ok(TriangleTestKind::Watertight),
            o => Err(format!("unknown triangle test '{o}' (expected one of: bary, watertight)")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit1(tri: &TriAccel, o: Vec3, d: Vec3) -> Option<(f32, f32, f32)> {
        let h = intersect::<f32>(tri, &V3::splat(o), &V3::splat(d), 0.0, f32::INFINITY);
        h.mask.then_some((h.t, h.u, h.v))
    }

    fn unit() -> TriAccel {
        TriAccel::new(Vec3::ZERO, Vec3::X, Vec3::Y).unwrap()
    }

    #[test]
    fn hits_inside_with_barycentrics() {
        let (t, u, v) = hit1(&unit(), Vec3::new(0.25, 0.25, 1.0), -Vec3::Z).unwrap();
        assert_eq!(t, 1.0);
        assert!((u - 0.25).abs() < 1e-6 && (v - 0.25).abs() < 1e-6);
    }

    #[test]
    fn misses_outside() {
        assert!(hit1(&unit(), Vec3::new(0.8, 0.8, 1.0), -Vec3::Z).is_none());
        assert!(hit1(&unit(), Vec3::new(-0.1, 0.5, 1.0), -Vec3::Z).is_none());
    }

    #[test]
    fn edges_and_vertices_count() {
        for p in
            [Vec3::new(0.5, 0.0, 1.0), Vec3::new(0.0, 0.5, 1.0), Vec3::new(0.5, 0.5, 1.0), Vec3::new(1.0, 0.0, 1.0)]
        {
            assert!(hit1(&unit(), p, -Vec3::Z).is_some(), "{p}");
        }
    }

    #[test]
    fn back_faces_hit_too() {
        assert!(hit1(&unit(), Vec3::new(0.2, 0.2, -1.0), Vec3::Z).is_some());
    }

    #[test]
    fn behind_origin_and_beyond_tmax_miss() {
        assert!(hit1(&unit(), Vec3::new(0.2, 0.2, -1.0), -Vec3::Z).is_none());
        let h = intersect::<f32>(&unit(), &V3::splat(Vec3::new(0.2, 0.2, 1.0)), &V3::splat(-Vec3::Z), 0.0, 0.5);
        assert!(!h.mask);
    }

    #[test]
    fn parallel_rays_miss_without_nan_hits() {
        assert!(hit1(&unit(), Vec3::new(0.2, 0.2, 0.0), Vec3::X).is_none());
        assert!(hit1(&unit(), Vec3::new(-1.0, 0.2, 0.5), Vec3::X).is_none());
    }

    #[test]
    fn degenerate_triangles_are_rejected() {
        assert!(TriAccel::new(Vec3::ZERO, Vec3::X, Vec3::X * 2.0).is_none());
        assert!(TriAccel::new(Vec3::ONE, Vec3::ONE, Vec3::ONE).is_none());
    }

    #[test]
    fn every_projection_axis_works() {
        // Triangles facing x, y and z, hit along their normals.
        let cases = [
            (Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.0, 1.0), Vec3::X),
            (Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 0.0), Vec3::Y),
            (Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::Z),
        ];
        for (a, b, c, n) in cases {
            let tri = TriAccel::new(a, b, c).unwrap();
            let centre = (a + b + c) / 3.0;
            let (t, u, v) = hit1(&tri, centre + n * 2.0, -n).unwrap();
            assert!((t - 2.0).abs() < 1e-6);
            assert!((u - 1.0 / 3.0).abs() < 1e-5 && (v - 1.0 / 3.0).abs() < 1e-5);
            assert_eq!(tri.normal().abs().max_element(), 1.0);
            let w = WatertightTri { a, b, c };
            assert_eq!((w.normal(), w.accel()), (tri.normal(), tri));
        }
    }
}
