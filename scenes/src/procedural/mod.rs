//! Scenes generated from code: no files, deterministic, any size.

pub mod closed;
pub(crate) mod cornell;
pub(crate) mod terrain;

use glam::Vec3;
use rtrt_core::Material;

/// A plain Phong material with ambient = diffuse (the scene's ambient light
/// sets how much of it shows).
pub(crate) fn matte(name: &str, kd: Vec3) -> Material {
    Material { name: name.into(), ambient: kd, diffuse: kd, ..Material::default() }
}
