//! Axis-parallel rays (direction components +0 and -0, infinite
//! reciprocals) through split planes and leaf boundaries, rays starting on a
//! split plane, and rays inside a flat cell: kd-tree equal to brute force,
//! no NaN hit.

mod stress_common;

use glam::Vec3;
use rtrt_core::kdtree::Mailbox;
use stress_common::{closed_box, Mesh, Rng, Traced};

/// A voxel-like scene: unit cubes on an integer grid, so split planes lie
/// in the cube faces, plus a flat patch of triangles in the plane z = 0.5.
fn blocks() -> Mesh {
    let mut m = Mesh::default();
    let mut r = Rng(3);
    for x in 0..5 {
        for y in 0..5 {
            for z in 0..3 {
                if r.f32() < 0.4 {
                    let lo = Vec3::new(x as f32, y as f32, z as f32 * 2.0);
                    m.append(&closed_box(lo, lo + Vec3::ONE, 1));
                }
            }
        }
    }
    let mut flat = closed_box(Vec3::new(0.25, 0.25, 0.5), Vec3::new(4.75, 4.75, 0.5), 6);
    flat.tris.retain(|t| t.iter().all(|&i| flat.positions[i as usize].z == 0.5));
    m.append(&flat);
    m
}

fn split_planes(t: &Traced) -> Vec<(usize, f32)> {
    let mut v: Vec<(usize, f32)> =
        t.scene.tree.nodes.iter().filter(|n| !n.is_leaf()).map(|n| (n.axis(), n.split())).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    v.dedup();
    v
}

fn axis_dirs() -> Vec<Vec3> {
    let mut v = Vec::new();
    for k in 0..3 {
        for s in [1.0f32, -1.0] {
            // Every sign of zero in the other two components.
            for (z1, z2) in [(0.0f32, 0.0f32), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0)] {
                let mut d = [z1, z2, z2];
                d[k] = s;
                d[(k + 1) % 3] = z1;
                d[(k + 2) % 3] = z2;
                v.push(Vec3::from(d));
            }
        }
    }
    v
}

#[test]
fn axis_parallel_rays_through_and_on_split_planes_match_brute_force() {
    let t = Traced::new(stress_common::scene_desc(&blocks(), Vec3::splat(9.0), Vec3::splat(-3.0), Vec3::ONE));
    let planes = split_planes(&t);
    assert!(planes.len() > 10, "the scene should have split planes");
    let mut mb = Mailbox::default();
    let mut r = Rng(5);
    let (mut n, mut hits, mut bary_diff) = (0, 0, 0);
    let dirs = axis_dirs();
    for &(k, s) in &planes {
        for _ in 0..6 {
            // Origins exactly on the plane, on grid lines (cube edges), or in between.
            let mut o = Vec3::new(r.f32() * 7.0 - 1.0, r.f32() * 7.0 - 1.0, r.f32() * 7.0 - 1.0);
            if r.f32() < 0.5 {
                o = o.round();
            }
            o[k] = s;
            for &dir in &dirs {
                let h = t.trace(o, dir, &mut mb);
                bary_diff += !t.assert_tree_matches_brute(o, dir, &h, false, "on a split plane") as usize;
                // Rays crossing the plane from outside the scene.
                let o2 = o - dir * 20.0;
                let h2 = t.trace(o2, dir, &mut mb);
                bary_diff += !t.assert_tree_matches_brute(o2, dir, &h2, false, "through a split plane") as usize;
                n += 2;
                hits += h.wt.is_some() as usize + h2.wt.is_some() as usize;
            }
        }
    }
    eprintln!("{n} axis-parallel rays, {hits} hit; paper's test kd-tree differs from brute force on {bary_diff}");
    assert!(hits > n / 10, "the rays should hit something");
    assert_eq!(bary_diff, 0, "the paper's test near the origin: kd-tree equal to brute force");
}

#[test]
fn rays_inside_and_along_a_flat_cell() {
    // Only the flat patch: the tree's cells around it are flat (zero thickness in z).
    let mut flat = closed_box(Vec3::new(0.0, 0.0, 0.5), Vec3::new(4.0, 4.0, 0.5), 8);
    flat.tris.retain(|t| t.iter().all(|&i| flat.positions[i as usize].z == 0.5));
    let t = Traced::new(stress_common::scene_desc(&flat, Vec3::splat(9.0), Vec3::splat(-3.0), Vec3::ONE));
    let mut mb = Mailbox::default();
    let mut r = Rng(8);
    for _ in 0..3000 {
        let o = Vec3::new(r.f32() * 5.0 - 0.5, r.f32() * 5.0 - 0.5, 0.5);
        // In the plane (parallel: the test's denominator is 0), and across it.
        let mut d = r.dir();
        d.z = if r.f32() < 0.5 { 0.0 } else { -0.0 };
        for dir in [d, Vec3::new(0.0, 0.0, 1.0), Vec3::new(-0.0, 0.0, -1.0), d + Vec3::Z * 0.3] {
            let h = t.trace(o, dir, &mut mb);
            t.assert_tree_matches_brute(o, dir, &h, true, "flat cell");
            let from_above = t.trace(o + Vec3::Z, -Vec3::Z, &mut mb);
            t.assert_tree_matches_brute(o + Vec3::Z, -Vec3::Z, &from_above, true, "onto the flat cell");
            let inside = o.x >= 0.0 && o.x <= 4.0 && o.y >= 0.0 && o.y <= 4.0;
            if inside {
                assert!(from_above.wt.is_some(), "a ray straight down onto the patch at {o} must hit");
            }
        }
    }
}
