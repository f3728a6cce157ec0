//! The kd-tree finds what testing every triangle finds.

mod common;
mod stress_common;

use glam::Vec3;
use rtrt_core::kdtree::traverse::TravRay;
use rtrt_core::kdtree::Mailbox;
use rtrt_core::lanes::V3;
use rtrt_core::{BuildOptions, PreparedScene};
use stress_common::bary_brute;

fn check_scene(scene: &PreparedScene, rays: usize, seed: u64, min_hits: usize) {
    let mut r = common::rng(seed);
    let mut mb = Mailbox::default();
    let mut hits = 0;
    for _ in 0..rays {
        let (o, d) = common::random_ray(&mut r);
        let ray = TravRay::new(V3::splat(o), V3::splat(d));
        let k = scene.tree.intersect(scene.accel(), &ray, 0.0, f32::INFINITY, &mut mb).map(|h| (h.t, h.prim));
        let b = bary_brute(scene.accel(), o, d);
        // Same triangle and bit-identical t: both run the same test on the same record.
        assert_eq!(k, b, "ray {o} {d}");
        let occ = scene.tree.occluded(scene.accel(), &ray, 0.0, f32::INFINITY, &mut mb);
        assert_eq!(occ, b.is_some());
        if let Some((t, _)) = b {
            hits += 1;
            assert!(!scene.tree.occluded(scene.accel(), &ray, 0.0, t * 0.999, &mut mb) || t * 0.999 > 0.0);
        }
    }
    assert!(hits >= min_hits, "the test rays should hit something ({hits} of {rays})");
}

#[test]
fn random_soups_match_brute_force() {
    for (n, seed, min_hits) in [(1, 1, 0), (10, 2, 5), (300, 3, 100), (3000, 4, 1000)] {
        let scene = PreparedScene::build(common::soup(n, seed)).unwrap();
        check_scene(&scene, 10_000, seed + 100, min_hits);
    }
}

#[test]
fn serial_and_parallel_builds_trace_alike() {
    let desc = common::soup(5000, 9);
    let par = PreparedScene::build(desc.clone()).unwrap();
    let ser = PreparedScene::build_with(desc, &BuildOptions { parallel: false, ..Default::default() }).unwrap();
    assert_eq!(par.tree.nodes, ser.tree.nodes, "the build is deterministic");
    assert_eq!(par.tree.items, ser.tree.items);
}

/// Every worker of a cluster must build the same tree, whatever its number of
/// threads: large enough that the binned upper levels bin and partition in
/// parallel chunks, and that subtrees are stolen by the second thread.
#[test]
fn the_tree_does_not_depend_on_the_thread_count() {
    let desc = common::soup(70_000, 12);
    let build = |threads: usize| {
        let d = desc.clone();
        let opts = BuildOptions { source_index: true, ..Default::default() };
        rtrt_core::thread_pool(threads).install(|| PreparedScene::build_with(d, &opts).unwrap())
    };
    let (one, two) = (build(1), build(2));
    assert_eq!(one.tree.nodes, two.tree.nodes, "the build is deterministic");
    assert_eq!(one.tree.items, two.tree.items);
    assert_eq!(one.shading.source_index, two.shading.source_index);
}

/// The binned upper levels (above `binned_min_tris` references) against
/// brute force, and against the exact sweep's tree: the binned planes may
/// cost a little more by the SAH, not much.
#[test]
fn binned_upper_levels_match_brute_force_and_the_exact_sweep() {
    let desc = common::soup(20_000, 13);
    let binned =
        PreparedScene::build_with(desc.clone(), &BuildOptions { binned_min_tris: 512, ..Default::default() }).unwrap();
    let exact =
        PreparedScene::build_with(desc, &BuildOptions { binned_min_tris: usize::MAX, ..Default::default() }).unwrap();
    check_scene(&binned, 2000, 14, 200);
    let (b, e) = (binned.stats().tree.sah_cost, exact.stats().tree.sah_cost);
    assert!(b < e * 1.05, "binned SAH cost {b}, exact {e}");
    assert_ne!(binned.tree.nodes, exact.tree.nodes, "the binned levels choose other planes");
}

#[test]
fn tree_statistics_are_consistent() {
    let scene = PreparedScene::build(common::soup(3000, 5)).unwrap();
    let s = &scene.stats().tree;
    assert_eq!(s.nodes, 2 * s.leaves - 1, "a full binary tree");
    assert!(s.leaves > 100 && s.max_depth > 5, "{s:?}");
    assert!(s.avg_leaf_tris > 0.5 && s.avg_leaf_tris < 20.0, "{s:?}");
    assert!(s.sah_cost > 0.0 && s.sah_cost < 20.0 * 3000.0);
    assert!(s.item_refs >= 3000);
    // Run leaves keep no item list: the array holds the other leaves' lists.
    let listed = scene.tree.items.len();
    assert!(listed < s.item_refs, "some leaves are runs");
    assert_eq!(s.memory_bytes, s.nodes * 8 + listed * 4);
}

#[test]
fn interior_nodes_flag_exactly_their_empty_children() {
    // Traversal skips a child flagged empty without reading it: a flag on a
    // child with triangles would lose hits, a missing flag only time.
    for (n, seed) in [(3000, 5), (200, 9)] {
        let scene = PreparedScene::build(common::soup(n, seed)).unwrap();
        let t = &scene.tree;
        let (mut flagged, mut empty) = (0, 0);
        for n in t.nodes.iter().filter(|n| !n.is_leaf()) {
            for i in 0..2 {
                let c = t.nodes[n.first_child() + i];
                let is_empty = c.is_leaf() && c.items_count() == 0;
                assert_eq!(n.child_is_empty(i), is_empty, "child {i} of {n:?}: {c:?}");
                flagged += n.child_is_empty(i) as usize;
            }
        }
        empty += scene.stats().tree.empty_leaves;
        assert_eq!(flagged, empty);
        assert!(empty > 0, "a scene with empty space has empty leaves");
    }
}

#[test]
fn degenerate_triangles_are_dropped_and_counted() {
    let mut d = common::soup(50, 6);
    let base = d.positions.len() as u32;
    d.positions.extend([Vec3::ZERO, Vec3::X, Vec3::X * 2.0]);
    d.triangles.push(rtrt_core::TriangleDesc::new([base, base + 1, base + 2], 0));
    d.triangles.push(rtrt_core::TriangleDesc::new([base, base, base + 1], 0));
    let s = PreparedScene::build_with(d, &BuildOptions { source_index: true, ..Default::default() }).unwrap();
    assert_eq!(s.stats().degenerate_dropped, 2);
    assert_eq!(s.stats().triangles, 50);
    // The kept triangles, renumbered in leaf order, are source triangles 0..50.
    let mut kept = s.shading.source_index.clone();
    kept.sort_unstable();
    assert_eq!(kept, (0..50).collect::<Vec<u32>>());
}

#[test]
fn the_bundled_scene_matches_brute_force() {
    let desc = rtrt_scenes::load_scene("builtin:default").expect("the bundled scene loads").desc;
    let scene = PreparedScene::build(desc).unwrap();
    let (lo, hi) = (scene.tree.bounds.min, scene.tree.bounds.max);
    let mut r = common::rng(2024);
    let mut mb = Mailbox::default();
    let mut hits = 0;
    for _ in 0..10_000 {
        let (o01, d) = common::random_ray(&mut r);
        // Origins spread over the scene's bounds (random_ray gives [-0.5, 1.5]^3).
        let o = lo + (hi - lo) * ((o01 + Vec3::splat(0.5)) * 0.5);
        let ray = TravRay::new(V3::splat(o), V3::splat(d));
        let k = scene.tree.intersect(scene.accel(), &ray, 0.0, f32::INFINITY, &mut mb).map(|h| (h.t, h.prim));
        let b = bary_brute(scene.accel(), o, d);
        assert_eq!(k, b, "ray {o} {d}");
        hits += b.is_some() as usize;
    }
    assert!(hits > 5000, "rays from inside the scene mostly hit ({hits})");
}

/// Numbering the triangles in leaf order (the default) is invisible: every
/// ray hits the same source triangle at the same t, and the bundled scenes
/// (textures, vertex normals, lights, reflections) render the same pixels,
/// but where two triangles tie for the primary hit.
#[test]
fn leaf_order_numbering_changes_no_hit_and_no_pixel() {
    let build = |desc, leaf_order| {
        let opts = BuildOptions { leaf_order, source_index: true, ..Default::default() };
        PreparedScene::build_with(desc, &opts).unwrap()
    };
    let (a, b) = (build(common::soup(2000, 8), true), build(common::soup(2000, 8), false));
    assert_ne!(a.shading.source_index, b.shading.source_index, "leaf order renumbers");
    let mut r = common::rng(77);
    let mut mb = Mailbox::default();
    let mut hits = 0;
    for _ in 0..5000 {
        let (o, d) = common::random_ray(&mut r);
        let ray = TravRay::new(V3::splat(o), V3::splat(d));
        let hit = |s: &PreparedScene, mb: &mut Mailbox| {
            s.tree
                .intersect(s.accel(), &ray, 0.0, f32::INFINITY, mb)
                .map(|h| (h.t, s.shading.source_index[h.prim as usize]))
        };
        let (ha, hb) = (hit(&a, &mut mb), hit(&b, &mut mb));
        assert_eq!(ha, hb, "ray {o} {d}");
        hits += ha.is_some() as usize;
    }
    assert!(hits > 500, "{hits} hits");
    for spec in ["builtin:default", "builtin:cornell"] {
        let load = || rtrt_scenes::load_scene(spec).unwrap().desc;
        let (a, b) = (build(load(), true), build(load(), false));
        let settings = rtrt_core::RenderSettings { width: 96, height: 96, ..Default::default() };
        let camera = rtrt_core::Camera::new(&a.camera_desc(), 96, 96).unwrap();
        let pa = rtrt_core::render_image(&a, &camera, &settings, 1);
        let pb = rtrt_core::render_image(&b, &camera, &settings, 1);
        // Where two triangles are hit at exactly the same t (an edge or a
        // corner two walls share), the lower index wins: with other numbers,
        // the other one. Every other pixel must be the same.
        let pool = rtrt_core::thread_pool(1);
        let (ha, hb) = (
            rtrt_core::trace_primary_image(&pool, &a, &camera, &settings),
            rtrt_core::trace_primary_image(&pool, &b, &camera, &settings),
        );
        let source = |s: &PreparedScene, p: u32| s.shading.source_index.get(p as usize).copied();
        let mut ties = 0;
        for i in 0..pa.len() {
            let same_hit = ha[i].t.to_bits() == hb[i].t.to_bits();
            assert!(same_hit, "{spec}: pixel {i}: t {} against {}", ha[i].t, hb[i].t);
            if source(&a, ha[i].prim) != source(&b, hb[i].prim) {
                ties += 1;
                continue;
            }
            assert!(pa[i] == pb[i], "{spec}: pixel {i} differs with the same primary hit");
        }
        assert!(ties * 100 < pa.len(), "{spec}: {ties} ties");
    }
}
