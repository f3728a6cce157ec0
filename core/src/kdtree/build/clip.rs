//! Clipping a triangle to a voxel ("perfect splits"): the bounds of the
//! part of a straddling triangle inside each child, for both stages.

use super::super::aabb::Aabb;
use glam::{DVec3, Vec3};

/// Bounds of the part of the triangle inside `voxel` (Sutherland-Hodgman in
/// f64), rounded outward to f32 and kept inside the voxel, so a triangle is
/// never missing from a cell it touches.
pub(super) fn clipped_bounds(tri: &[Vec3; 3], voxel: &Aabb) -> Aabb {
    // A triangle clipped by 6 planes has at most 9 corners: fixed arrays, no allocation.
    let mut poly = [DVec3::ZERO; 10];
    let mut n = 3;
    for (i, p) in tri.iter().enumerate() {
        poly[i] = p.as_dvec3();
    }
    let (vmin, vmax) = (voxel.min.as_dvec3(), voxel.max.as_dvec3());
    for k in 0..3 {
        for (bound, keep_below) in [(vmin[k], false), (vmax[k], true)] {
            if n == 0 {
                break;
            }
            let inside = |p: &DVec3| if keep_below { p[k] <= bound } else { p[k] >= bound };
            // A plane the polygon lies wholly inside would copy it unchanged; most
            // straddlers cross only the split plane.
            if poly[..n].iter().all(inside) {
                continue;
            }
            let mut out = [DVec3::ZERO; 10];
            let mut m = 0;
            for i in 0..n {
                let (a, b) = (poly[i], poly[(i + 1) % n]);
                let (ia, ib) = (inside(&a), inside(&b));
                if ia {
                    out[m] = a;
                    m += 1;
                }
                if ia != ib {
                    let t = (bound - a[k]) / (b[k] - a[k]);
                    let mut p = a + (b - a) * t;
                    p[k] = bound;
                    out[m] = p;
                    m += 1;
                }
            }
            poly = out;
            n = m;
        }
    }
    let b = if n == 0 {
        // Rounding lost a sliver: fall back to the plain box, which is conservative.
        Aabb::of_points(tri)
    } else {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &poly[..n] {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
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
