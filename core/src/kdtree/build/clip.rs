//! Clipping a triangle to a voxel ("perfect splits"): the bounds of the
//! part of a straddling triangle inside each child, for both stages.

use super::super::aabb::Aabb;
use glam::{DVec3, Vec3};

/// A convex polygon of at most 10 corners (a triangle clipped by 6 planes
/// has at most 9, one more split adds one): fixed arrays, no allocation.
#[derive(Clone, Copy)]
struct Poly {
    p: [DVec3; 10],
    n: usize,
}

impl Poly {
    fn of(tri: &[Vec3; 3]) -> Poly {
        let mut p = [DVec3::ZERO; 10];
        for (i, c) in tri.iter().enumerate() {
            p[i] = c.as_dvec3();
        }
        Poly { p, n: 3 }
    }

    /// The part on one side of the plane `x[k] = bound` (Sutherland-Hodgman),
    /// or `None` where the polygon lies wholly on that side.
    fn clip(&self, k: usize, bound: f64, keep_below: bool) -> Option<Poly> {
        let inside = |p: &DVec3| if keep_below { p[k] <= bound } else { p[k] >= bound };
        // Most straddlers cross only the split plane: no copy for the others.
        if self.p[..self.n].iter().all(inside) {
            return None;
        }
        let mut out = Poly { p: [DVec3::ZERO; 10], n: 0 };
        for i in 0..self.n {
            let (a, b) = (self.p[i], self.p[(i + 1) % self.n]);
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.p[out.n] = a;
                out.n += 1;
            }
            if ia != ib {
                let t = (bound - a[k]) / (b[k] - a[k]);
                let mut p = a + (b - a) * t;
                p[k] = bound;
                out.p[out.n] = p;
                out.n += 1;
            }
        }
        Some(out)
    }

    /// The part inside `voxel`.
    fn clip_to(mut self, voxel: &Aabb) -> Poly {
        let (vmin, vmax) = (voxel.min.as_dvec3(), voxel.max.as_dvec3());
        for k in 0..3 {
            for (bound, keep_below) in [(vmin[k], false), (vmax[k], true)] {
                if self.n == 0 {
                    return self;
                }
                if let Some(c) = self.clip(k, bound, keep_below) {
                    self = c;
                }
            }
        }
        self
    }

    /// The bounds of the parts below and above `x[k] = bound`, as
    /// [`Poly::clip`] on either side would make them (the same corners, the
    /// crossings computed once), each as corners' low, high and count.
    fn split_bounds(&self, k: usize, bound: f64) -> [Corners; 2] {
        let mut out = [Corners::EMPTY; 2];
        for i in 0..self.n {
            let (a, b) = (self.p[i], self.p[(i + 1) % self.n]);
            let (ba, bb) = (a[k] <= bound, b[k] <= bound);
            let (aa, ab) = (a[k] >= bound, b[k] >= bound);
            if ba {
                out[0].add(a);
            }
            if aa {
                out[1].add(a);
            }
            if ba != bb || aa != ab {
                let t = (bound - a[k]) / (b[k] - a[k]);
                let mut p = a + (b - a) * t;
                p[k] = bound;
                if ba != bb {
                    out[0].add(p);
                }
                if aa != ab {
                    out[1].add(p);
                }
            }
        }
        out
    }
}

/// The bounds of some corners of a clipped polygon, and how many there are.
#[derive(Clone, Copy)]
struct Corners {
    lo: DVec3,
    hi: DVec3,
    n: usize,
}

impl Corners {
    const EMPTY: Corners = Corners { lo: DVec3::splat(f64::INFINITY), hi: DVec3::splat(f64::NEG_INFINITY), n: 0 };

    fn add(&mut self, p: DVec3) {
        self.lo = self.lo.min(p);
        self.hi = self.hi.max(p);
        self.n += 1;
    }

    /// Their bounds rounded outward to f32 and kept inside `voxel` (the plain
    /// box of `tri` where rounding lost the whole polygon).
    fn bounds_in(&self, tri: &[Vec3; 3], voxel: &Aabb) -> Aabb {
        let b = if self.n == 0 {
            // Rounding lost a sliver: fall back to the plain box, which is conservative.
            Aabb::of_points(tri)
        } else {
            let (lo, hi) = (self.lo, self.hi);
            let down = |x: f64| {
                let f = x as f32;
                if f as f64 > x {
                    f.next_down()
                } else {
                    f
                }
            };
            let up = |x: f64| {
                let f = x as f32;
                if (f as f64) < x {
                    f.next_up()
                } else {
                    f
                }
            };
            Aabb { min: Vec3::new(down(lo.x), down(lo.y), down(lo.z)), max: Vec3::new(up(hi.x), up(hi.y), up(hi.z)) }
        };
        let mut c = b.intersection(*voxel);
        // Keep the box non-empty (a straddler belongs to both children).
        for k in 0..3 {
            if c.min[k] > c.max[k] {
                let m = c.min[k].clamp(voxel.min[k], voxel.max[k]);
                c.min[k] = m;
                c.max[k] = m;
            }
        }
        c
    }
}

/// Bounds of the parts of the triangle inside the two children of `voxel`
/// split at `x[k] = pos` (Sutherland-Hodgman in f64: one clip to the parent,
/// cut in two at the plane), each rounded outward to f32 and kept inside its
/// child, so a triangle is never missing from a cell it touches.
pub(super) fn clipped_pair(tri: &[Vec3; 3], voxel: &Aabb, k: usize, pos: f32) -> (Aabb, Aabb) {
    let (mut lvox, mut rvox) = (*voxel, *voxel);
    lvox.max[k] = pos;
    rvox.min[k] = pos;
    let whole = Poly::of(tri).clip_to(voxel);
    let [l, r] = whole.split_bounds(k, pos as f64);
    (l.bounds_in(tri, &lvox), r.bounds_in(tri, &rvox))
}
