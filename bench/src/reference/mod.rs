//! A slow, double-precision reference tracer: what the fast paths are
//! measured against.
//!
//! Vertices are the scene's f32 positions widened to f64 (exactly), rays are
//! widened the same way, and every hit is found by the watertight test of
//! Woop, Benthin and Wald (2013) evaluated in f64 over a plain median-split
//! BVH with a conservative box test. So the reference answers the question
//! "what does this f32 ray hit on these f32 triangles" with f64 rounding only
//! (about 1e-16 relative), nine orders of magnitude below the f32 paths.
//!
//! Used by tests and by the worker's `accuracy` command; never on the
//! rendering path. [`image`] shades with the model of [`rtrt_core::shading::shade`] in f64.

pub mod image;

use glam::DVec3;
use rtrt_core::scene::PreparedScene;

/// The nearest hit of a reference ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefHit {
    /// Distance along the ray direction (in its units).
    pub t: f64,
    /// Triangle index (the prepared scene's compact numbering).
    pub prim: u32,
    /// Barycentric weight of vertex B.
    pub u: f64,
    /// Barycentric weight of vertex C.
    pub v: f64,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first index into `order`; interior: index of the left child (right = left + 1).
    start: u32,
    /// Leaf: number of triangles (> 0); interior: 0.
    count: u32,
}

/// Triangles in f64 with a BVH over them.
#[derive(Clone, Debug)]
pub struct ReferenceScene {
    tris: Vec<[DVec3; 3]>,
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const LEAF_SIZE: usize = 4;

/// `(1 + 2 gamma(3))`, PBRT's factor that makes an f64 slab test conservative.
const SLAB_GROW: f64 = 1.0 + 2.0 * (3.0 * f64::EPSILON * 0.5) / (1.0 - 3.0 * f64::EPSILON * 0.5);

impl ReferenceScene {
    /// The reference for `scene`'s kept triangles (`shading.corners`),
    /// numbered like `scene.tris`.
    pub fn new(scene: &PreparedScene) -> ReferenceScene {
        let sh = &scene.shading;
        let tris = sh.corners.iter().map(|t| [t.a, t.b, t.c].map(|p| p.as_dvec3())).collect::<Vec<_>>();
        Self::from_triangles(tris)
    }

    /// The reference for arbitrary f64 triangles, numbered by position in `tris`.
    /// Degenerate triangles are kept (they never report a hit).
    pub fn from_triangles(tris: Vec<[DVec3; 3]>) -> ReferenceScene {
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let cent: Vec<DVec3> = tris.iter().map(|t| (t[0] + t[1] + t[2]) / 3.0).collect();
        let mut nodes = vec![Node { lo: DVec3::ZERO, hi: DVec3::ZERO, start: 0, count: 0 }];
        // Explicit work list: deep, unbalanced inputs must not overflow the call stack.
        let mut work = vec![(0usize, 0usize, tris.len())];
        while let Some((ni, s, e)) = work.pop() {
            let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            let (mut clo, mut chi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            for &p in &order[s..e] {
                for v in &tris[p as usize] {
                    lo = lo.min(*v);
                    hi = hi.max(*v);
                }
                clo = clo.min(cent[p as usize]);
                chi = chi.max(cent[p as usize]);
            }
            let ext = chi - clo;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            if e - s <= LEAF_SIZE || !(ext[axis] > 0.0) {
                nodes[ni] = Node { lo, hi, start: s as u32, count: (e - s).max(1) as u32 };
                if e == s {
                    // Empty scene: a leaf that can not be hit.
                    nodes[ni] = Node { lo: DVec3::INFINITY, hi: DVec3::NEG_INFINITY, start: 0, count: 0 };
                }
                continue;
            }
            let mid = (s + e) / 2;
            order[s..e].select_nth_unstable_by(mid - s, |&a, &b| {
                cent[a as usize][axis].total_cmp(&cent[b as usize][axis]).then(a.cmp(&b))
            });
            let left = nodes.len();
            nodes.push(Node { lo: DVec3::ZERO, hi: DVec3::ZERO, start: 0, count: 0 });
            nodes.push(Node { lo: DVec3::ZERO, hi: DVec3::ZERO, start: 0, count: 0 });
            nodes[ni] = Node { lo, hi, start: left as u32, count: 0 };
            work.push((left, s, mid));
            work.push((left + 1, mid, e));
        }
        ReferenceScene { tris, nodes, order }
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Whether there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Triangle `prim`'s vertices.
    pub fn triangle(&self, prim: u32) -> [DVec3; 3] {
        self.tris[prim as usize]
    }

    /// The nearest hit with `t` in `(t_min, t_max)`; among exactly equal `t`
    /// the lower triangle index wins. Non-finite rays miss.
    pub fn intersect(&self, org: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> Option<RefHit> {
        let mut best: Option<RefHit> = None;
        let mut t_far = t_max;
        self.walk(org, dir, t_min, &mut t_far, |prim, tri| {
            if let Some((t, u, v)) = watertight_f64(tri, org, dir, t_min, t_max) {
                let better = match best {
                    None => true,
                    Some(b) => t < b.t || (t == b.t && prim < b.prim),
                };
                if better {
                    best = Some(RefHit { t, prim, u, v });
                }
            }
            // Keep equal-t candidates reachable for the tie rule.
            best.map_or(t_max, |b| b.t)
        });
        best
    }

    /// Whether any triangle is hit with `t` in `(t_min, t_max)`.
    pub fn occluded(&self, org: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> bool {
        let mut found = false;
        let mut t_far = t_max;
        self.walk(org, dir, t_min, &mut t_far, |_, tri| {
            if watertight_f64(tri, org, dir, t_min, t_max).is_some() {
                found = true;
                f64::NEG_INFINITY
            } else {
                t_max
            }
        });
        found
    }

    /// Visits leaves whose box the ray meets within `(t_min, *t_far]`; `f`
    /// tests one triangle and returns the new far limit.
    fn walk(&self, org: DVec3, dir: DVec3, t_min: f64, t_far: &mut f64, mut f: impl FnMut(u32, &[DVec3; 3]) -> f64) {
        if !(org.is_finite() && dir.is_finite()) || self.tris.is_empty() || dir == DVec3::ZERO {
            return;
        }
        let inv = dir.recip();
        let mut stack = Vec::with_capacity(64);
        stack.push(0u32);
        while let Some(ni) = stack.pop() {
            let n = self.nodes[ni as usize];
            if !box_hit(n.lo, n.hi, org, dir, inv, t_min, *t_far) {
                continue;
            }
            if n.count > 0 {
                for &p in &self.order[n.start as usize..(n.start + n.count) as usize] {
                    *t_far = f(p, &self.tris[p as usize]);
                    if *t_far == f64::NEG_INFINITY {
                        return;
                    }
                }
            } else {
                // Nearer child last, so it is popped first.
                let (l, r) = (n.start, n.start + 1);
                let axis = dir.abs().max_element();
                let k = if dir.x.abs() == axis {
                    0
                } else if dir.y.abs() == axis {
                    1
                } else {
                    2
                };
                let lc = self.nodes[l as usize].lo[k] + self.nodes[l as usize].hi[k];
                let rc = self.nodes[r as usize].lo[k] + self.nodes[r as usize].hi[k];
                if (lc <= rc) == (dir[k] >= 0.0) {
                    stack.push(r);
                    stack.push(l);
                } else {
                    stack.push(l);
                    stack.push(r);
                }
            }
        }
    }
}

/// Conservative slab test: never misses a box the exact ray meets in `[t_min, t_max]`.
#[inline]
fn box_hit(lo: DVec3, hi: DVec3, org: DVec3, dir: DVec3, inv: DVec3, t_min: f64, t_max: f64) -> bool {
    let (mut t0, mut t1) = (t_min, t_max);
    for k in 0..3 {
        if dir[k] == 0.0 {
            // Parallel to the slab: inside it or not, no NaN from 0 * inf.
            if org[k] < lo[k] || org[k] > hi[k] {
                return false;
            }
            continue;
        }
        let a = (lo[k] - org[k]) * inv[k];
        let b = (hi[k] - org[k]) * inv[k];
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        t0 = t0.max(near);
        t1 = t1.min(far * SLAB_GROW);
        if !(t0 <= t1) {
            return false;
        }
    }
    true
}

/// The watertight test in f64 (two-sided, edges inclusive): `(t, u, v)` for
/// `t` in `(t_min, t_max)`, `u`, `v` the weights of vertices B and C.
///
/// Woop et al.'s algorithm at double precision; an edge function that is
/// exactly 0 in f64 counts as on the edge (there is no wider fallback).
pub fn watertight_f64(tri: &[DVec3; 3], org: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> Option<(f64, f64, f64)> {
    let ad = dir.abs();
    let kz = if ad.x >= ad.y && ad.x >= ad.z {
        0
    } else if ad.y >= ad.z {
        1
    } else {
        2
    };
    let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
    if dir[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    let sx = dir[kx] / dir[kz];
    let sy = dir[ky] / dir[kz];
    let sz = 1.0 / dir[kz];
    let a = tri[0] - org;
    let b = tri[1] - org;
    let c = tri[2] - org;
    let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
    let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
    let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    let front = u >= 0.0 && v >= 0.0 && w >= 0.0;
    let back = u <= 0.0 && v <= 0.0 && w <= 0.0;
    let det = u + v + w;
    if !(front || back) || det == 0.0 {
        return None;
    }
    let t = (u * sz * a[kz] + v * sz * b[kz] + w * sz * c[kz]) / det;
    (t > t_min && t < t_max).then_some((t, v / det, w / det))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(s: &ReferenceScene, o: DVec3, d: DVec3) -> Option<RefHit> {
        let mut best: Option<RefHit> = None;
        for (i, t) in s.tris.iter().enumerate() {
            if let Some((t, u, v)) = watertight_f64(t, o, d, 0.0, f64::INFINITY) {
                if best.is_none_or(|b| t < b.t) {
                    best = Some(RefHit { t, prim: i as u32, u, v });
                }
            }
        }
        best
    }

    #[test]
    fn bvh_matches_brute_force() {
        // A deterministic cloud of small triangles (an LCG keeps the test dependency-free).
        let mut x = 12345u64;
        let mut rnd = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut tris = Vec::new();
        for _ in 0..500 {
            let c = DVec3::new(rnd(), rnd(), rnd());
            let mut v = || c + DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.1;
            tris.push([v(), v(), v()]);
        }
        let s = ReferenceScene::from_triangles(tris);
        for _ in 0..2000 {
            let o = DVec3::new(rnd(), rnd(), rnd()) * 2.0 - 0.5;
            let d = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
            assert_eq!(s.intersect(o, d, 0.0, f64::INFINITY), brute(&s, o, d));
            assert_eq!(s.occluded(o, d, 0.0, f64::INFINITY), brute(&s, o, d).is_some());
        }
        // Axis-parallel rays (zero direction components).
        for i in 0..200 {
            let o = DVec3::new(rnd(), rnd(), -1.0);
            let d = if i % 2 == 0 { DVec3::Z } else { DVec3::new(-0.0, 0.0, 1.0) };
            assert_eq!(s.intersect(o, d, 0.0, f64::INFINITY), brute(&s, o, d));
        }
    }

    #[test]
    fn bad_rays_miss() {
        let s = ReferenceScene::from_triangles(vec![[DVec3::ZERO, DVec3::X, DVec3::Y]]);
        assert!(s.intersect(DVec3::new(0.2, 0.2, 1.0), DVec3::ZERO, 0.0, f64::INFINITY).is_none());
        assert!(s.intersect(DVec3::new(0.2, 0.2, f64::NAN), -DVec3::Z, 0.0, f64::INFINITY).is_none());
        assert!(s.intersect(DVec3::new(0.2, 0.2, 1.0), -DVec3::Z, 0.0, f64::INFINITY).is_some());
        assert!(ReferenceScene::from_triangles(Vec::new()).intersect(DVec3::ZERO, DVec3::X, 0.0, 1.0).is_none());
    }
}
