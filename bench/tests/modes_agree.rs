//! Every trace mode (single ray, 2x2, 4x2, 4x4 and 8x8 packets) gives the same
//! hits and the same pixels, bit for bit, for each triangle test (the paper's
//! and the watertight test): the cluster relies on it.

mod common;

use glam::{Vec2, Vec3};
use proptest::prelude::*;
use rand::Rng;
use rtrt_core::{
    render_image_in, thread_pool, trace_primary_image, Camera, ForceWork, Material, PreparedScene, RenderSettings,
    SceneDesc, Texture, TraceMode, TriangleTestKind,
};

/// A random soup with every shading feature: lights, a mirror, a texture, vertex normals.
fn rich_scene(n: usize, seed: u64) -> SceneDesc {
    let mut d = common::soup(n, seed);
    let mut r = common::rng(seed ^ 0x5eed);
    d.materials = vec![
        Material::default(),
        Material { reflectivity: 0.6, specular: Vec3::splat(0.5), shininess: 40.0, ..Material::default() },
        Material { diffuse_texture: Some(0), diffuse: Vec3::ONE, ..Material::default() },
    ];
    d.textures.push(Texture {
        name: "noise".into(),
        width: 4,
        height: 3,
        texels: (0..12).map(|_| [r.gen(), r.gen(), r.gen()]).collect(),
    });
    d.lights.push(rtrt_core::PointLight { position: Vec3::new(-1.0, 0.5, 1.5), intensity: Vec3::splat(2.0) });
    for i in 0..d.positions.len() {
        d.normals.push(Vec3::new(r.gen::<f32>() - 0.5, r.gen::<f32>() - 0.5, r.gen::<f32>() - 0.5));
        d.texcoords.push(Vec2::new(r.gen::<f32>() * 3.0, r.gen::<f32>() * 3.0));
        let _ = i;
    }
    for (i, t) in d.triangles.iter_mut().enumerate() {
        t.material = (i % 3) as u32;
        if i % 2 == 0 {
            t.normals = t.positions;
        }
        t.texcoords = t.positions;
    }
    // A large back wall so reflections and shadows have something to find.
    let b = d.positions.len() as u32;
    d.positions.extend([
        Vec3::new(-2.0, -2.0, -0.5),
        Vec3::new(3.0, -2.0, -0.5),
        Vec3::new(3.0, 3.0, -0.5),
        Vec3::new(-2.0, 3.0, -0.5),
    ]);
    d.triangles.push(rtrt_core::TriangleDesc::new([b, b + 1, b + 2], 1));
    d.triangles.push(rtrt_core::TriangleDesc::new([b, b + 2, b + 3], 0));
    d
}

fn check_modes_agree(scene: &PreparedScene, w: u32, h: u32, tile: u32) {
    for test in TriangleTestKind::ALL {
        check_modes_agree_with(scene, w, h, tile, test, 0);
    }
}

/// Every mode against the single-ray path, for one triangle test and one
/// sample of each pixel (0: the centres; others jittered over the pixel).
fn check_modes_agree_with(
    scene: &PreparedScene,
    w: u32,
    h: u32,
    tile: u32,
    triangle_test: TriangleTestKind,
    sample: u32,
) {
    let pool = thread_pool(2);
    let camera = Camera::new(&scene.camera_desc(), w, h).unwrap().with_sample(sample);
    let base = RenderSettings {
        width: w,
        height: h,
        tile_size: tile,
        mode: TraceMode::Single,
        triangle_test,
        ..Default::default()
    };
    let ref_img = render_image_in(&pool, scene, &camera, &base, true);
    let ref_hits = trace_primary_image(&pool, scene, &camera, &base);
    let mut ran = 0;
    for mode in TraceMode::available_modes() {
        let s = RenderSettings { mode, ..base };
        let img = render_image_in(&pool, scene, &camera, &s, true);
        assert!(img.pixels == ref_img.pixels, "{mode} {triangle_test}: pixels differ from the single-ray path");
        let same_bits = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(
            same_bits(img.depth.as_ref().unwrap(), ref_img.depth.as_ref().unwrap()),
            "{mode} {triangle_test}: depth differs"
        );
        let hits = trace_primary_image(&pool, scene, &camera, &s);
        assert!(
            hits.iter().zip(&ref_hits).all(|(a, b)| a.prim == b.prim && a.t.to_bits() == b.t.to_bits()),
            "{mode} {triangle_test}: hits differ"
        );
        assert_eq!(img.counters, ref_img.counters, "{mode} {triangle_test}: the same rays are traced");
        // Turning every specialisation off (the general code path) changes nothing either.
        let forced = render_image_in(&pool, scene, &camera, &RenderSettings { force: ForceWork::ALL, ..s }, false);
        assert!(
            forced.pixels == ref_img.pixels,
            "{mode} {triangle_test}: the specialised paths differ from the general one"
        );
        ran += 1;
    }
    assert!(ran >= 1);
}

/// Random rays in batches (incoherent: most packets hold lanes whose
/// dominant direction axes differ, so the watertight test's per-lane axis
/// selects run) give the same hits and occlusion in every mode as single rays.
fn check_batches_agree(scene: &PreparedScene, rays: usize, seed: u64) {
    use rtrt_bench::batch::{trace_nearest, trace_occlusion, BatchScratch, RayBatch};
    let mut r = common::rng(seed);
    let mut b = RayBatch::default();
    for _ in 0..rays {
        let (o, d) = common::random_ray(&mut r);
        b.push(o, d, r.gen::<f32>() * 2.0);
    }
    for test in TriangleTestKind::ALL {
        let mut s = BatchScratch::default();
        let none = rtrt_core::PrimaryHit { prim: u32::MAX, t: 0.0 };
        let (mut ref_hits, mut ref_occ) = (vec![none; rays], vec![false; rays]);
        trace_nearest(scene, TraceMode::Single, test, &b, &mut s, &mut ref_hits);
        trace_occlusion(scene, TraceMode::Single, test, &b, &mut s, &mut ref_occ);
        for mode in TraceMode::available_modes() {
            let (mut hits, mut occ) = (vec![none; rays], vec![false; rays]);
            trace_nearest(scene, mode, test, &b, &mut s, &mut hits);
            trace_occlusion(scene, mode, test, &b, &mut s, &mut occ);
            for i in 0..rays {
                assert!(
                    hits[i].prim == ref_hits[i].prim && hits[i].t.to_bits() == ref_hits[i].t.to_bits(),
                    "{mode} {test}: ray {i} hits {:?}, single ray {:?}",
                    hits[i],
                    ref_hits[i]
                );
            }
            assert_eq!(occ, ref_occ, "{mode} {test}: occlusion differs");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]
    #[test]
    fn random_scenes_render_identically_in_every_mode(seed in 0u64..1_000_000, n in 1usize..400, tile in 5u32..40) {
        let scene = PreparedScene::build(rich_scene(n, seed)).unwrap();
        check_modes_agree(&scene, 37, 29, tile);
        check_batches_agree(&scene, 600, seed);
    }
}

#[test]
fn the_bundled_scene_renders_identically_in_every_mode() {
    let desc = rtrt_scenes::load_scene("builtin:default").unwrap().desc;
    let scene = PreparedScene::build(desc).unwrap();
    check_modes_agree(&scene, 96, 80, 32);
}

#[test]
fn the_cornell_box_renders_identically_in_every_mode() {
    let desc = rtrt_scenes::load_scene("builtin:cornell").unwrap().desc;
    let scene = PreparedScene::build(desc).unwrap();
    check_modes_agree(&scene, 64, 64, 16);
}

/// Jittered samples (the progressive frames of a resting camera) trace the
/// same rays in every mode too: the large packets' frustum and the empty-tile
/// test must hold rays anywhere in their pixels, not only at the centres.
#[test]
fn jittered_samples_render_identically_in_every_mode() {
    for (spec, w, h, tile) in [("builtin:default", 96, 80, 32), ("builtin:cornell", 64, 64, 16)] {
        let scene = PreparedScene::build(rtrt_scenes::load_scene(spec).unwrap().desc).unwrap();
        for sample in [1, 2, 37] {
            check_modes_agree_with(&scene, w, h, tile, TriangleTestKind::Watertight, sample);
        }
        let camera = Camera::new(&scene.camera_desc(), w, h).unwrap();
        let s = RenderSettings { width: w, height: h, mode: TraceMode::Single, ..Default::default() };
        let pool = thread_pool(2);
        let (a, b) = (
            render_image_in(&pool, &scene, &camera, &s, false).pixels,
            render_image_in(&pool, &scene, &camera.with_sample(1), &s, false).pixels,
        );
        assert!(a != b, "{spec}: sample 1 is not the centre sample");
    }
    // Culling on a far view, where most tiles are empty, with jittered rays.
    let scene = far_view();
    for sample in [1, 5] {
        check_modes_agree_with(&scene, 128, 96, 8, TriangleTestKind::Watertight, sample);
    }
}

/// A rich scene seen from far away, so most tiles see only background.
fn far_view() -> PreparedScene {
    let mut d = rich_scene(50, 77);
    d.camera = Some(rtrt_core::CameraDesc {
        eye: Vec3::new(0.5, 0.5, 20.0),
        look_at: Vec3::splat(0.5),
        up: Vec3::Y,
        fov_y_deg: 60.0,
    });
    PreparedScene::build(d).unwrap()
}

#[test]
fn tiles_that_miss_the_scene_are_culled_and_only_those() {
    use rtrt_core::{tile_misses_scene, TileRect};
    let scene = far_view();
    let (w, h) = (128, 96);
    let camera = Camera::new(&scene.camera_desc(), w, h).unwrap();
    let pool = thread_pool(1);
    let s = RenderSettings { width: w, height: h, tile_size: 8, mode: TraceMode::Single, ..Default::default() };
    let hits = trace_primary_image(&pool, &scene, &camera, &s);
    let mut culled = 0;
    for rect in TileRect::grid(w, h, 8) {
        if tile_misses_scene(&scene, &camera, rect) {
            culled += 1;
            for y in rect.y..rect.y + rect.h {
                for x in rect.x..rect.x + rect.w {
                    assert_eq!(hits[(y * w + x) as usize].prim, u32::MAX, "a culled tile had a hit at {x},{y}");
                }
            }
        }
    }
    assert!(culled > 100, "most tiles are empty and culled ({culled})");
    check_modes_agree(&scene, w, h, 8);
}
