//! Watertightness: rays from inside closed meshes must hit, and rays aimed
//! exactly at shared edges and vertices must not slip through.

mod stress_common;

use glam::Vec3;
use rtrt_core::kdtree::Mailbox;
use std::collections::HashSet;
use stress_common::{closed_box, icosphere, scene_desc, Mesh, Rng, Traced};

fn closed_meshes() -> Vec<(&'static str, Mesh, Vec3)> {
    // A Cornell-like room: a closed box with two closed blocks inside it.
    let mut room = closed_box(Vec3::ZERO, Vec3::splat(5.56), 3);
    room.append(&closed_box(Vec3::new(1.3, 0.0, 0.65), Vec3::new(2.9, 1.65, 2.25), 1));
    room.append(&closed_box(Vec3::new(2.65, 0.0, 2.95), Vec3::new(4.25, 3.3, 4.55), 1));
    vec![
        ("icosphere-0", icosphere(0), Vec3::ZERO),
        ("icosphere-3", icosphere(3).map(|p| p * 1.7 + Vec3::new(0.3, -0.2, 0.1)), Vec3::new(0.3, -0.2, 0.1)),
        ("icosphere-4", icosphere(4), Vec3::ZERO),
        ("box-8", closed_box(Vec3::splat(-1.0), Vec3::new(2.0, 1.0, 3.0), 8), Vec3::splat(0.5)),
        ("room", room, Vec3::new(0.7, 4.5, 0.4)),
    ]
}

/// Rays from random points around `centre` (inside the mesh) in random directions.
fn escapes(t: &Traced, centre: Vec3, radius: f32, rays: usize, seed: u64) -> (usize, usize) {
    let mut r = Rng(seed);
    let mut mb = Mailbox::default();
    let (mut bary, mut wt) = (0, 0);
    for _ in 0..rays {
        let o = centre + Vec3::new(r.f32() - 0.5, r.f32() - 0.5, r.f32() - 0.5) * radius;
        let d = r.dir();
        let h = t.trace(o, d, &mut mb);
        t.assert_tree_matches_brute(o, d, &h, true, "random ray");
        assert!(h.reference.is_some(), "the reference must see a closed mesh from inside");
        bary += h.bary.is_none() as usize;
        wt += h.wt.is_none() as usize;
    }
    (bary, wt)
}

#[test]
fn rays_from_inside_closed_meshes_never_escape_the_watertight_test() {
    for (name, mesh, centre) in closed_meshes() {
        let t = Traced::new(scene_desc(&mesh, Vec3::splat(10.0), Vec3::splat(5.0), Vec3::ZERO));
        let (bary, wt) = escapes(&t, centre, 0.5, 10_000, 7);
        eprintln!(
            "{name}: {} triangles, escapes of 10000 rays: paper's test {bary}, watertight {wt}",
            t.scene.stats().triangles
        );
        assert_eq!(wt, 0, "{name}: watertight test let rays escape");
    }
}

fn edges(mesh: &Mesh) -> Vec<(u32, u32)> {
    let mut s = HashSet::new();
    for t in &mesh.tris {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            s.insert((a.min(b), a.max(b)));
        }
    }
    let mut v: Vec<_> = s.into_iter().collect();
    v.sort();
    v
}

#[test]
fn rays_aimed_at_shared_edges_and_vertices_hit() {
    for (name, mesh) in [
        ("icosphere-3", icosphere(3)),
        ("box-4", closed_box(Vec3::splat(-1.0), Vec3::ONE, 4)),
        ("icosphere-2-far", icosphere(2).map(|p| p * 3.0 + Vec3::new(100.0, -50.0, 25.0))),
    ] {
        let lo = mesh.positions.iter().fold(Vec3::INFINITY, |a, &b| a.min(b));
        let hi = mesh.positions.iter().fold(Vec3::NEG_INFINITY, |a, &b| a.max(b));
        let centre = (lo + hi) * 0.5;
        let t = Traced::new(scene_desc(&mesh, hi * 3.0, hi * 4.0, centre));
        let mut mb = Mailbox::default();
        let (mut n, mut bary_miss, mut wt_miss, mut bary_tree_diff) = (0, 0, 0, 0);
        let mut targets: Vec<Vec3> = mesh.positions.clone();
        for (a, b) in edges(&mesh) {
            let (pa, pb) = (mesh.positions[a as usize], mesh.positions[b as usize]);
            for f in [0.5f32, 0.25, 0.125, 1.0 / 3.0, 0.9] {
                targets.push(pa + (pb - pa) * f);
            }
        }
        for &p in &targets {
            // From inside through the point, and from outside straight at it.
            for (o, dir) in [(centre, p - centre), (centre + (p - centre) * 3.0, centre - p)] {
                let h = t.trace(o, dir, &mut mb);
                bary_tree_diff += !t.assert_tree_matches_brute(o, dir, &h, false, name) as usize;
                n += 1;
                bary_miss += h.bary.is_none() as usize;
                wt_miss += h.wt.is_none() as usize;
            }
        }
        eprintln!(
            "{name}: {n} rays at edges/vertices: misses paper's test {bary_miss}, watertight {wt_miss}; \
             paper's test kd-tree differs from brute force on {bary_tree_diff}"
        );
        assert_eq!(wt_miss, 0, "{name}");
    }
}

#[test]
fn shadow_rays_inside_a_closed_box_are_blocked_by_the_walls() {
    // Occlusion toward points far outside the box: every ray must be blocked.
    let mesh = closed_box(Vec3::splat(-1.0), Vec3::ONE, 5);
    let t = Traced::new(scene_desc(&mesh, Vec3::splat(0.5), Vec3::splat(0.3), Vec3::ZERO));
    let mut r = Rng(11);
    let mut mb = Mailbox::default();
    let mut bary_leaks = 0;
    for _ in 0..20_000 {
        let o = Vec3::new(r.f32() - 0.5, r.f32() - 0.5, r.f32() - 0.5);
        let (b, w) = t.occluded(o, r.dir(), 10.0, &mut mb);
        assert!(w, "watertight occlusion leaked from {o}");
        bary_leaks += !b as usize;
    }
    eprintln!("box-5 occlusion: paper's test leaks {bary_leaks} of 20000");
}
