//! `builtin:terrain:N`: a deterministic fractal height field of N triangles
//! (N rounded up to even).
//!
//! Heights are fBm of hashed value noise (six octaves, fixed seed), so the
//! scene is the same on every machine and needs no RNG crate. The grid has
//! `cols` columns of quads and as many full rows as fit; the quads left over
//! form one partial last row, so the triangle count is exactly N (or N + 1
//! for odd N) rather than the nearest 2k^2.

use glam::Vec3;
use rtrt_core::{CameraDesc, PointLight, SceneDesc, TriangleDesc};

use super::matte;

/// The terrain spans [-EXTENT/2, EXTENT/2] in x and z.
const EXTENT: f32 = 100.0;
/// Height scale (peak-to-valley is about twice this).
const AMPLITUDE: f32 = 12.0;
const SEED: u32 = 0x9e37_79b9;

/// Largest N accepted: beyond this the scene would not fit in memory anyway.
pub(crate) const MAX_TRIANGLES: u64 = 64_000_000;

pub(crate) fn build(n: u64) -> SceneDesc {
    let quads = n.clamp(2, MAX_TRIANGLES).div_ceil(2) as usize;
    let cols = (quads as f64).sqrt().ceil() as usize;
    let full_rows = quads / cols;
    let rem = quads % cols;
    let vrows = full_rows + 1 + usize::from(rem > 0);
    let vcols = cols + 1;
    let cell = EXTENT / cols as f32;

    let mut heights = Vec::with_capacity(vcols * vrows);
    for j in 0..vrows {
        let z = -EXTENT / 2.0 + j as f32 * cell;
        for i in 0..vcols {
            let x = -EXTENT / 2.0 + i as f32 * cell;
            heights.push(height(x, z));
        }
    }
    let h = |i: usize, j: usize| heights[j.min(vrows - 1) * vcols + i.min(vcols - 1)];
    let mut positions = Vec::with_capacity(heights.len());
    let mut normals = Vec::with_capacity(heights.len());
    for j in 0..vrows {
        for i in 0..vcols {
            positions.push(Vec3::new(-EXTENT / 2.0 + i as f32 * cell, h(i, j), -EXTENT / 2.0 + j as f32 * cell));
            // Central differences (one-sided at the border) of the grid itself.
            let (il, ir) = (i.saturating_sub(1), (i + 1).min(vcols - 1));
            let (jl, jr) = (j.saturating_sub(1), (j + 1).min(vrows - 1));
            let dx = (h(ir, j) - h(il, j)) / ((ir - il) as f32 * cell);
            let dz = (h(i, jr) - h(i, jl)) / ((jr - jl) as f32 * cell);
            normals.push(Vec3::new(-dx, 1.0, -dz).normalize());
        }
    }

    let (grass, rock, snow) = (0u32, 1u32, 2u32);
    let mut triangles = Vec::with_capacity(quads * 2);
    for q in 0..quads {
        let (i, j) = (q % cols, q / cols);
        let a = (j * vcols + i) as u32;
        let b = a + 1;
        let d = a + vcols as u32;
        let c = d + 1;
        // Counter-clockwise seen from above: the surface faces +y.
        for tri in [[a, d, c], [a, c, b]] {
            let y = tri.iter().map(|&v| positions[v as usize].y).sum::<f32>() / 3.0;
            let material = if y < 0.25 * AMPLITUDE {
                grass
            } else if y < 0.6 * AMPLITUDE {
                rock
            } else {
                snow
            };
            triangles.push(TriangleDesc {
                positions: tri,
                normals: tri,
                texcoords: [rtrt_core::NO_INDEX; 3],
                material,
            });
        }
    }

    let sun = Vec3::new(400.0, 600.0, 300.0);
    SceneDesc {
        name: format!("builtin:terrain:{}", quads * 2),
        positions,
        normals,
        texcoords: Vec::new(),
        triangles,
        materials: vec![
            matte("grass", Vec3::new(0.22, 0.42, 0.14)),
            matte("rock", Vec3::new(0.42, 0.36, 0.30)),
            matte("snow", Vec3::splat(0.9)),
        ],
        textures: Vec::new(),
        // Irradiance 1 at the terrain's centre: a sun, not a lamp.
        lights: vec![PointLight { position: sun, intensity: Vec3::splat(sun.length_squared()) }],
        camera: Some(CameraDesc {
            eye: Vec3::new(0.0, 0.45 * EXTENT, 0.85 * EXTENT),
            look_at: Vec3::new(0.0, 0.0, -0.05 * EXTENT),
            up: Vec3::Y,
            fov_y_deg: 45.0,
        }),
        ambient: Vec3::splat(0.15),
        background: Vec3::new(0.55, 0.7, 0.9),
    }
}

/// Terrain height at (x, z): six octaves of value noise.
fn height(x: f32, z: f32) -> f32 {
    let mut freq = 1.0 / 30.0;
    let mut amp = 1.0;
    let mut sum = 0.0;
    let mut norm = 0.0;
    for octave in 0..6u32 {
        sum += amp * value_noise(x * freq, z * freq, SEED.wrapping_add(octave.wrapping_mul(0x85eb_ca6b)));
        norm += amp;
        amp *= 0.5;
        freq *= 2.03;
    }
    AMPLITUDE * (2.0 * sum / norm - 1.0)
}

/// Smoothly interpolated lattice noise in [0, 1].
fn value_noise(x: f32, z: f32, seed: u32) -> f32 {
    let (xf, zf) = (x.floor(), z.floor());
    let (ix, iz) = (xf as i32, zf as i32);
    let (tx, tz) = (x - xf, z - zf);
    let (sx, sz) = (tx * tx * (3.0 - 2.0 * tx), tz * tz * (3.0 - 2.0 * tz));
    let v00 = lattice(ix, iz, seed);
    let v10 = lattice(ix + 1, iz, seed);
    let v01 = lattice(ix, iz + 1, seed);
    let v11 = lattice(ix + 1, iz + 1, seed);
    let top = v00 + (v10 - v00) * sx;
    let bottom = v01 + (v11 - v01) * sx;
    top + (bottom - top) * sz
}

/// A well-mixed integer hash of a lattice point, mapped to [0, 1].
fn lattice(ix: i32, iz: i32, seed: u32) -> f32 {
    let mut h = (ix as u32).wrapping_mul(0x27d4_eb2d) ^ (iz as u32).wrapping_mul(0x1656_67b1) ^ seed;
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297a_2d39);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}
