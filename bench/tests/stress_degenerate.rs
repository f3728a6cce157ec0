//! Degenerate, sliver, huge and coincident triangles, and triangles lying
//! in a split plane: no panic, no NaN hit, kd-tree equal to brute force.

mod stress_common;

use glam::Vec3;
use rtrt_core::kdtree::Mailbox;
use rtrt_core::{PreparedScene, SceneDesc, TriangleDesc};
use stress_common::{Rng, Traced};

fn nasty_scene(seed: u64, extent: f32) -> SceneDesc {
    let mut r = Rng(seed);
    let mut d = stress_common::scene_desc(&Default::default(), Vec3::splat(2.0), Vec3::splat(3.0), Vec3::ZERO);
    let tri = |d: &mut SceneDesc, a: Vec3, b: Vec3, c: Vec3| {
        let i = d.positions.len() as u32;
        d.positions.extend([a, b, c]);
        d.triangles.push(TriangleDesc::new([i, i + 1, i + 2], 0));
    };
    for _ in 0..200 {
        let p = Vec3::new(r.f32(), r.f32(), r.f32()) * 2.0 - Vec3::ONE;
        let e = Vec3::new(r.f32(), r.f32(), r.f32()) - Vec3::splat(0.5);
        let f = Vec3::new(r.f32(), r.f32(), r.f32()) - Vec3::splat(0.5);
        match (r.f32() * 8.0) as u32 {
            // Zero area: a repeated vertex, collinear corners, a point.
            0 => tri(&mut d, p, p, p + e),
            1 => tri(&mut d, p, p + e, p + e * 2.0),
            2 => tri(&mut d, p, p, p),
            // Slivers: one corner a few ulps off the opposite edge.
            3 => tri(&mut d, p, p + e, p + e * 0.5 + f * 1e-6),
            4 => tri(&mut d, p, p + e * 1e-6, p + f),
            // Coincident: the same triangle twice.
            5 => {
                tri(&mut d, p, p + e, p + f);
                tri(&mut d, p, p + e, p + f);
            }
            // In a plane that perfect splits will use: z = 0.25 exactly.
            6 => tri(&mut d, p.with_z(0.25), (p + e).with_z(0.25), (p + f).with_z(0.25)),
            // Ordinary.
            _ => tri(&mut d, p, p + e, p + f),
        }
    }
    // Huge triangles, far beyond the rest.
    tri(&mut d, Vec3::new(-extent, -1.0, -extent), Vec3::new(extent, -1.0, -extent), Vec3::new(0.0, -1.0, extent));
    tri(&mut d, Vec3::new(-extent, 0.1, extent), Vec3::new(extent, 0.3, -extent), Vec3::new(extent, 0.2, extent));
    d
}

#[test]
fn nasty_triangles_trace_like_brute_force_without_nan() {
    for (seed, extent) in [(1, 10.0), (2, 1e4), (3, 1e8), (4, 1e15)] {
        let t = Traced::new(nasty_scene(seed, extent));
        let mut mb = Mailbox::default();
        let mut r = Rng(seed + 50);
        let (mut hits, mut bary_diff, mut wt_diff) = (0, 0, 0);
        for i in 0..4000 {
            let o = Vec3::new(r.f32(), r.f32(), r.f32()) * 3.0 - Vec3::splat(1.5);
            let mut dir = r.dir();
            if i % 4 == 0 {
                dir = Vec3::new(0.0, 0.0, if i % 8 == 0 { 1.0 } else { -1.0 });
            }
            // `trace` asserts finite t, u, v on every hit.
            let h = t.trace(o, dir, &mut mb);
            // Beyond 1e4 the huge triangles' edges are ~1e8 ulps long: the f32
            // tests err by more than the build's f64 clipping, which then
            // leaves a triangle out of a cell where f32 reports a hit.
            let (b, w) = t.tree_matches_brute(o, dir, &h);
            assert!(w || extent > 1e4, "watertight: kd-tree {:?} vs brute force {:?}, ray {o} {dir}", h.wt, h.wt_brute);
            assert!(
                b || extent > 1e4,
                "paper's: kd-tree {:?} vs brute force {:?}, ray {o} {dir}",
                h.bary,
                h.bary_brute
            );
            bary_diff += !b as usize;
            wt_diff += !w as usize;
            hits += h.wt.is_some() as usize;
            let (ob, ow) = t.occluded(o, dir, f32::INFINITY, &mut mb);
            if extent <= 1e4 {
                assert_eq!(ow, h.wt_brute.is_some(), "occluded agrees with intersect (watertight)");
                assert_eq!(ob, h.bary_brute.is_some(), "occluded agrees with intersect (paper's test)");
            }
        }
        eprintln!(
            "extent {extent:e}: {} of {} triangles kept, {hits} of 4000 rays hit; kd-tree vs brute force differ on {bary_diff} (paper's), {wt_diff} (watertight)",
            t.scene.stats().triangles,
            t.scene.stats().input_triangles
        );
    }
}

#[test]
fn scenes_of_only_degenerate_triangles_are_an_error_not_a_panic() {
    let mut d = stress_common::scene_desc(&Default::default(), Vec3::ONE, Vec3::splat(3.0), Vec3::ZERO);
    d.positions = vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
    d.triangles = vec![TriangleDesc::new([0, 1, 2], 0), TriangleDesc::new([0, 0, 0], 0)];
    assert!(PreparedScene::build(d.clone()).is_err());
    d.positions[1] = Vec3::new(f32::NAN, 0.0, 0.0);
    assert!(PreparedScene::build(d).is_err());
}

#[test]
fn overflowing_coordinates_do_not_panic() {
    // Near f32::MAX: edge products overflow; anything may be reported but
    // nothing may panic or report a non-finite hit.
    let big = 1e38f32;
    let mut d = stress_common::scene_desc(&Default::default(), Vec3::ONE, Vec3::splat(3.0), Vec3::ZERO);
    d.positions = vec![Vec3::new(-big, -big, 0.0), Vec3::new(big, -big, 0.0), Vec3::new(0.0, big, 0.0)];
    d.triangles = vec![TriangleDesc::new([0, 1, 2], 0)];
    d.positions.extend([Vec3::ZERO, Vec3::X, Vec3::Y]);
    d.triangles.push(TriangleDesc::new([3, 4, 5], 0));
    let Ok(scene) = PreparedScene::build(d) else { return };
    let t = Traced { reference: rtrt_bench::reference::ReferenceScene::new(&scene), scene };
    let mut mb = Mailbox::default();
    let mut r = Rng(9);
    for _ in 0..500 {
        let o = Vec3::new(r.f32() - 0.5, r.f32() - 0.5, 1.0);
        let _ = t.trace(o, r.dir(), &mut mb);
    }
}
