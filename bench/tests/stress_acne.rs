//! Self-intersection: with `offset_origin`, a lit plane, a sphere and the
//! inside of a closed box (nothing can shadow anything in any of them) show
//! no shadow acne at any scale. Acne = a pixel darker than the reference's
//! unshadowed Phong value by more than 2 sRGB8 codes.

mod stress_common;

use glam::Vec3;
use rtrt_bench::reference::{image as refimage, ReferenceScene};
use rtrt_core::{render_image, Camera, PreparedScene, RenderSettings};
use stress_common::{closed_box, icosphere, scene_desc, Mesh};

fn acne_pixels(mesh: &Mesh, light: Vec3, eye: Vec3, look_at: Vec3, size: u32) -> (usize, usize) {
    let scene = PreparedScene::build(scene_desc(mesh, light, eye, look_at)).expect("a valid scene");
    let camera = Camera::new(&scene.camera_desc(), size, size).expect("a valid camera");
    let s = RenderSettings { width: size, height: size, ..Default::default() };
    let ours = render_image(&scene, &camera, &s, 1);
    let rs = ReferenceScene::new(&scene);
    let reference = refimage::render(&rs, &scene, &camera, s.max_depth);
    let rp = reference.to_srgb8();
    let lit = reference.primary.iter().filter(|h| h.is_some()).count();
    let acne = ours.iter().zip(&rp).filter(|(o, r)| (0..3).any(|c| (o[c] as i32) < r[c] as i32 - 2)).count();
    (acne, lit)
}

#[test]
fn no_shadow_acne_on_a_plane_a_sphere_and_inside_a_box_at_any_scale() {
    let plane = {
        let mut m = closed_box(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0), 8);
        m.tris.retain(|t| t.iter().all(|&i| m.positions[i as usize].y == 0.0));
        m
    };
    for scale in [1e-4f32, 1e-2, 1.0, 1e2, 1e4] {
        for offset in [0.0f32, 10.0 * scale] {
            let f = |p: Vec3| p * scale + Vec3::splat(offset);
            let cases = [
                (
                    "plane",
                    plane.clone().map(f),
                    f(Vec3::new(0.3, 1.5, 0.2)),
                    f(Vec3::new(0.0, 1.2, 2.5)),
                    f(Vec3::ZERO),
                ),
                (
                    "sphere",
                    icosphere(3).map(f),
                    f(Vec3::new(3.0, 4.0, 2.0)),
                    f(Vec3::new(0.5, 1.0, 4.0)),
                    f(Vec3::ZERO),
                ),
                (
                    "box inside",
                    closed_box(Vec3::splat(-1.0), Vec3::ONE, 3).map(f),
                    f(Vec3::new(0.2, 0.5, -0.1)),
                    f(Vec3::new(-0.3, -0.2, 0.8)),
                    f(Vec3::new(0.4, 0.1, -1.0)),
                ),
            ];
            for (name, mesh, light, eye, at) in cases {
                let (acne, lit) = acne_pixels(&mesh, light, eye, at, 96);
                eprintln!("{name:<10} scale {scale:e} offset {offset:e}: {acne} acne pixels of {lit} hit");
                assert!(lit > 1000, "{name}: the camera should see the object");
                assert_eq!(acne, 0, "{name} at scale {scale} offset {offset}: shadow acne");
            }
        }
    }
}

/// A copy of `desc` scaled by `s` (positions, camera, lights; light
/// intensity by `s^2`, which keeps the irradiance).
fn scaled(desc: &rtrt_core::SceneDesc, s: f32) -> rtrt_core::SceneDesc {
    let mut d = desc.clone();
    for p in &mut d.positions {
        *p *= s;
    }
    for l in &mut d.lights {
        l.position *= s;
        l.intensity *= s * s;
    }
    if let Some(c) = d.camera.as_mut() {
        c.eye *= s;
        c.look_at *= s;
    }
    d
}

#[test]
fn offsets_scale_with_scenes_smaller_than_one_unit() {
    let cornell = rtrt_scenes::load_scene("builtin:cornell").unwrap().desc;
    let size = 64;
    // Scaled by powers of two below unit size, every rounding scales exactly,
    // the offsets included: the very same pixels, in every trace mode.
    let render = |s: f32, mode: rtrt_core::TraceMode| {
        let scene = PreparedScene::build(scaled(&cornell, s)).unwrap();
        let camera = Camera::new(&scene.camera_desc(), size, size).unwrap();
        let settings = RenderSettings { width: size, height: size, mode, ..Default::default() };
        (scene.offset_scale, render_image(&scene, &camera, &settings, 1))
    };
    let (s8, base) = render(1.0 / 256.0, rtrt_core::TraceMode::Single);
    for mode in rtrt_core::TraceMode::available_modes() {
        for k in [8, 12, 20, 40] {
            let (sk, px) = render(f32::powi(2.0, -k), mode);
            assert_eq!(sk, s8 * f32::powi(2.0, 8 - k), "offset scale at 2^-{k}");
            assert!(px == base, "{mode}: cornell scaled by 2^-{k} renders other pixels than at 2^-8");
        }
    }
    // At scale 1e-4 (not a power of two) the image stays as close to the
    // reference as at scale 1: no acne, no light leaking past the offset.
    let quality = |s: f32| {
        let scene = PreparedScene::build(scaled(&cornell, s)).unwrap();
        let camera = Camera::new(&scene.camera_desc(), 96, 96).unwrap();
        let settings = RenderSettings { width: 96, height: 96, ..Default::default() };
        let ours = render_image(&scene, &camera, &settings, 1);
        let rs = ReferenceScene::new(&scene);
        let rp = refimage::render(&rs, &scene, &camera, settings.max_depth).to_srgb8();
        let off = |o: &[u8; 3], r: &[u8; 3]| (0..3).any(|c| (o[c] as i32 - r[c] as i32).abs() > 2);
        ours.iter().zip(&rp).filter(|(o, r)| off(o, r)).count()
    };
    let (at1, at_small) = (quality(1.0), quality(1e-4));
    eprintln!("cornell 96x96: pixels off the reference by more than 2 codes: {at1} at scale 1, {at_small} at 1e-4");
    assert!(at_small <= at1 + 2, "scale 1e-4: {at_small} pixels off the reference, {at1} at scale 1");
}
