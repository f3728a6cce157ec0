//! NaN and infinite camera parameters and rays: a clear error or a defined
//! miss, never a hang or a panic.

mod stress_common;

use glam::Vec3;
use rtrt_core::kdtree::Mailbox;
use rtrt_core::{render_image, Camera, CameraDesc, CameraError, RenderSettings};
use stress_common::{closed_box, icosphere, scene_desc, Traced};

#[test]
fn non_finite_cameras_are_errors() {
    let good = CameraDesc { eye: Vec3::new(0.0, 0.0, 5.0), look_at: Vec3::ZERO, up: Vec3::Y, fov_y_deg: 45.0 };
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        for field in 0..10 {
            let mut c = good;
            match field {
                0 => c.eye.x = bad,
                1 => c.eye.y = bad,
                2 => c.eye.z = bad,
                3 => c.look_at.x = bad,
                4 => c.look_at.y = bad,
                5 => c.look_at.z = bad,
                6 => c.up.x = bad,
                7 => c.up.y = bad,
                8 => c.up.z = bad,
                _ => c.fov_y_deg = bad,
            }
            assert_eq!(Camera::new(&c, 16, 16), Err(CameraError::NonFinite), "field {field} = {bad}");
        }
    }
    for fov in [0.0, -1.0, 180.0, 1e30] {
        assert!(matches!(Camera::new(&CameraDesc { fov_y_deg: fov, ..good }, 8, 8), Err(CameraError::BadFov(_))));
    }
    assert_eq!(Camera::new(&CameraDesc { up: Vec3::ZERO, ..good }, 8, 8), Err(CameraError::Degenerate));
    assert_eq!(Camera::new(&CameraDesc { look_at: good.eye, ..good }, 8, 8), Err(CameraError::Degenerate));
    assert_eq!(Camera::new(&good, 0, 8), Err(CameraError::EmptyImage));
}

#[test]
fn non_finite_and_zero_rays_miss() {
    let mut mesh = icosphere(2);
    mesh.append(&closed_box(Vec3::splat(-3.0), Vec3::splat(3.0), 2));
    let t = Traced::new(scene_desc(&mesh, Vec3::splat(2.0), Vec3::splat(2.5), Vec3::ZERO));
    let mut mb = Mailbox::default();
    let (nan, inf) = (f32::NAN, f32::INFINITY);
    let origins = [Vec3::ZERO, Vec3::new(nan, 0.0, 0.0), Vec3::new(0.0, inf, 0.0), Vec3::splat(-inf), Vec3::splat(2.0)];
    let dirs = [
        Vec3::X,
        Vec3::ZERO,
        Vec3::new(nan, 1.0, 0.0),
        Vec3::new(inf, 0.0, 0.0),
        Vec3::new(1.0, -inf, 1.0),
        Vec3::splat(nan),
        Vec3::splat(1e-30),
        Vec3::splat(1e30),
    ];
    for o in origins {
        for d in dirs {
            let finite = o.is_finite() && d.is_finite() && d != Vec3::ZERO;
            // `trace` asserts finite t, u and v on every hit it reports.
            let h = t.trace(o, d, &mut mb);
            let (ob, ow) = t.occluded(o, d, inf, &mut mb);
            if !finite {
                assert_eq!((h.bary, h.wt, h.reference), (None, None, None), "ray {o} {d} must miss");
                assert!(!ob && !ow, "ray {o} {d} must not be occluded");
            }
        }
    }
}

#[test]
fn extreme_but_finite_cameras_render_without_panic() {
    let mesh = icosphere(1);
    for eye in [Vec3::new(0.0, 0.0, 1e30), Vec3::new(3e38, 0.0, 1.0), Vec3::new(0.0, 1e-30, 2.0)] {
        let mut desc = scene_desc(&mesh, Vec3::splat(2.0), eye, Vec3::ZERO);
        desc.lights[0].position = Vec3::new(1e30, 1e30, 0.0);
        let Ok(scene) = rtrt_core::PreparedScene::build(desc) else { continue };
        if let Ok(cam) = Camera::new(&scene.camera_desc(), 16, 16) {
            let px = render_image(&scene, &cam, &RenderSettings { width: 16, height: 16, ..Default::default() }, 1);
            assert_eq!(px.len(), 256);
        }
    }
}
