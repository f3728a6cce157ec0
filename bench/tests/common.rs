//! Shared helpers for the core's integration tests: seeded random scenes and rays.
#![allow(dead_code)]

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rtrt_core::{CameraDesc, Material, PointLight, SceneDesc, TriangleDesc};

/// A seeded RNG.
pub fn rng(seed: u64) -> rand::rngs::StdRng {
    rand::rngs::StdRng::seed_from_u64(seed)
}

/// `n` random triangles in the unit cube, of sizes from tiny to large.
pub fn soup(n: usize, seed: u64) -> SceneDesc {
    let mut r = rng(seed);
    let mut d = SceneDesc { name: "soup".into(), materials: vec![Material::default()], ..Default::default() };
    for i in 0..n {
        let c = Vec3::new(r.gen(), r.gen(), r.gen());
        let size = 0.01 + 0.2 * r.gen::<f32>().powi(3);
        for _ in 0..3 {
            let o = Vec3::new(r.gen::<f32>() - 0.5, r.gen::<f32>() - 0.5, r.gen::<f32>() - 0.5) * size;
            d.positions.push(c + o);
        }
        let b = (3 * i) as u32;
        d.triangles.push(TriangleDesc::new([b, b + 1, b + 2], 0));
    }
    d.lights.push(PointLight { position: Vec3::new(0.5, 2.0, 0.5), intensity: Vec3::splat(4.0) });
    d.camera =
        Some(CameraDesc { eye: Vec3::new(0.5, 0.5, 2.5), look_at: Vec3::splat(0.5), up: Vec3::Y, fov_y_deg: 45.0 });
    d.ambient = Vec3::splat(1.0);
    d
}

/// A random point in the box [-0.5, 1.5]^3 and a random unit direction.
pub fn random_ray(r: &mut impl Rng) -> (Vec3, Vec3) {
    let o = Vec3::new(r.gen(), r.gen(), r.gen()) * 2.0 - Vec3::splat(0.5);
    loop {
        let d = Vec3::new(r.gen(), r.gen(), r.gen()) * 2.0 - Vec3::ONE;
        if d.length_squared() > 1e-4 && d.length_squared() <= 1.0 {
            return (o, d.normalize());
        }
    }
}
