//! `builtin:cornell`: a small closed Cornell-like room.
//!
//! Six sides (so every ray hits something and the mesh is watertight), red
//! left wall, green right wall, two white blocks (one turned), a point light
//! just under the ceiling and a camera inside near the front wall looking at
//! the back wall. Each box shares its eight corner vertices, so every edge
//! belongs to exactly two triangles.

use glam::{Quat, Vec3};
use rtrt_core::{CameraDesc, Material, PointLight, SceneDesc, TriangleDesc};

use super::matte;

/// Room size: [0, W] x [0, H] x [0, D]. Deeper than wide, so a camera
/// inside, at the front wall, sees the side walls and the blocks at a
/// comfortable distance.
const W: f32 = 10.0;
const H: f32 = 10.0;
const D: f32 = 14.0;

pub(crate) fn build() -> SceneDesc {
    let white = 0;
    let red = 1;
    let green = 2;
    let block = 3;
    let mut desc = SceneDesc {
        name: "builtin:cornell".into(),
        materials: vec![
            matte("white", Vec3::splat(0.75)),
            matte("red", Vec3::new(0.65, 0.06, 0.05)),
            matte("green", Vec3::new(0.12, 0.45, 0.15)),
            Material { specular: Vec3::splat(0.2), shininess: 30.0, ..matte("block", Vec3::splat(0.72)) },
        ],
        ambient: Vec3::splat(0.08),
        background: Vec3::ZERO,
        ..Default::default()
    };
    // Face order of `add_box`: -x, +x, -y, +y, -z, +z.
    add_box(
        &mut desc,
        Vec3::new(W, H, D) / 2.0,
        Vec3::new(W, H, D),
        0.0,
        [red, green, white, white, white, white],
        true,
    );
    // Classic layout: tall block back left, short block front right, both
    // well in front of the camera so neither fills the frame.
    add_box(&mut desc, Vec3::new(3.4, 3.0, 3.2), Vec3::new(2.8, 6.0, 2.8), 0.3, [block; 6], false);
    add_box(&mut desc, Vec3::new(6.6, 1.4, 5.6), Vec3::splat(2.8), -0.3, [block; 6], false);
    desc.lights
        .push(PointLight { position: Vec3::new(W / 2.0, H - 0.4, 0.45 * D), intensity: Vec3::new(36.0, 34.0, 30.0) });
    desc.camera = Some(CameraDesc {
        eye: Vec3::new(W / 2.0, H / 2.0, D - 0.3),
        look_at: Vec3::new(W / 2.0, H / 2.0, 0.0),
        up: Vec3::Y,
        fov_y_deg: 50.0,
    });
    desc
}

/// Appends a box of `size` centred at `centre`, turned by `yaw` radians about
/// the vertical, with one material per face (-x, +x, -y, +y, -z, +z). Faces
/// wind counter-clockwise seen from outside, or from inside when `inward`.
fn add_box(desc: &mut SceneDesc, centre: Vec3, size: Vec3, yaw: f32, mats: [u32; 6], inward: bool) {
    let rot = Quat::from_rotation_y(yaw);
    let base = desc.positions.len() as u32;
    // Corner i has x, y, z from bits 0, 1, 2.
    let corners: Vec<Vec3> = (0..8)
        .map(|i| {
            let unit = Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32);
            centre + rot * ((unit - Vec3::splat(0.5)) * size)
        })
        .collect();
    desc.positions.extend_from_slice(&corners);
    const QUADS: [[usize; 4]; 6] = [[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6], [0, 1, 3, 2], [4, 5, 7, 6]];
    for (quad, &mat) in QUADS.iter().zip(&mats) {
        let p = quad.map(|i| corners[i]);
        let face_centre = (p[0] + p[1] + p[2] + p[3]) / 4.0;
        let mut want = face_centre - centre;
        if inward {
            want = -want;
        }
        let normal = (p[1] - p[0]).cross(p[2] - p[0]);
        let q = if normal.dot(want) >= 0.0 { *quad } else { [quad[0], quad[3], quad[2], quad[1]] };
        let idx = q.map(|i| base + i as u32);
        desc.triangles.push(TriangleDesc::new([idx[0], idx[1], idx[2]], mat));
        desc.triangles.push(TriangleDesc::new([idx[0], idx[2], idx[3]], mat));
    }
}
