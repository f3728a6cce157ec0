//! Do the cameras show the scene? A brute-force ray cast over a coarse grid
//! (like the manifest's own camera check) for the builtins, and the framing
//! promise of the automatic camera.

use glam::Vec3;
use rtrt_core::{CameraDesc, SceneDesc};
use rtrt_scenes::load_scene;

struct Basis {
    eye: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    tan_half: f32,
}

fn basis(c: &CameraDesc) -> Basis {
    let forward = (c.look_at - c.eye).normalize();
    let right = forward.cross(c.up).normalize();
    let up = right.cross(forward);
    Basis { eye: c.eye, forward, right, up, tan_half: (c.fov_y_deg.to_radians() / 2.0).tan() }
}

fn hit(d: &SceneDesc, o: Vec3, dir: Vec3) -> bool {
    d.triangles.iter().any(|t| {
        let [a, b, c] = t.positions.map(|i| d.positions[i as usize]);
        let (e1, e2) = (b - a, c - a);
        let p = dir.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-12 {
            return false;
        }
        let s = o - a;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = dir.dot(q) / det;
        let t = e2.dot(q) / det;
        u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 1e-4
    })
}

/// Fraction of a 24x24 grid of primary rays (square image) that hit.
fn hit_fraction(d: &SceneDesc) -> f32 {
    let b = basis(&d.camera.unwrap());
    let n = 24;
    let mut hits = 0;
    for j in 0..n {
        for i in 0..n {
            let x = (2.0 * (i as f32 + 0.5) / n as f32 - 1.0) * b.tan_half;
            let y = (1.0 - 2.0 * (j as f32 + 0.5) / n as f32) * b.tan_half;
            let dir = (b.forward + b.right * x + b.up * y).normalize();
            hits += usize::from(hit(d, b.eye, dir));
        }
    }
    hits as f32 / (n * n) as f32
}

#[test]
fn builtin_cameras_see_their_scenes() {
    let cornell = load_scene("builtin:cornell").unwrap().desc;
    assert_eq!(hit_fraction(&cornell), 1.0, "a closed room fills the frame");
    let default = load_scene("builtin:default").unwrap().desc;
    let f = hit_fraction(&default);
    assert!(f > 0.6, "default scene covers {f}");
    let terrain = load_scene("builtin:terrain:5000").unwrap().desc;
    let f = hit_fraction(&terrain);
    assert!(f > 0.5, "terrain covers {f}");
}

#[test]
fn the_automatic_camera_frames_every_vertex() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("long.obj");
    std::fs::write(&obj, "v -10 0 0\nv 30 0 0\nv 0 5 -2\nv 3 -4 8\nf 1 2 3\nf 2 3 4\n").unwrap();
    let d = load_scene(obj.to_str().unwrap()).unwrap().desc;
    let c = d.camera.unwrap();
    assert_eq!(c.fov_y_deg, 45.0);
    let b = basis(&c);
    for p in &d.positions {
        let v = *p - b.eye;
        let z = v.dot(b.forward);
        assert!(z > 0.0);
        let (x, y) = (v.dot(b.right) / (z * b.tan_half), v.dot(b.up) / (z * b.tan_half));
        assert!(x.abs() <= 1.0 && y.abs() <= 1.0, "{p} projects to ({x}, {y})");
    }
    assert!(hit_fraction(&d) > 0.0);
    let toward_eye = (c.eye - c.look_at).normalize();
    let want = Vec3::new(0.6, 0.5, 1.0).normalize();
    assert!((toward_eye - want).length() < 1e-5);
}
