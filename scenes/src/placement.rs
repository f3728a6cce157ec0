//! Scenes composed of several placed meshes: each copy is separate geometry
//! (no instancing), transformed and given its own materials as it is
//! appended to one [`SceneDesc`].

use std::path::{Path, PathBuf};

use glam::{Affine3A, Quat, Vec3};
use rtrt_core::{Material, SceneDesc, TriangleDesc, NO_INDEX};

use crate::error::LoadError;
use crate::obj::{self, ObjScene};
use crate::source::FileSource;
use crate::LoadStats;

/// Most triangles the copies of one entry may add up to (134 million): above
/// what a worker's memory holds, so a manifest that asks for more is refused
/// before it is built rather than after the machine runs out.
pub const MAX_PLACED_TRIANGLES: usize = 1 << 27;

/// One mesh of a manifest entry: its file and where and how it is placed.
#[derive(Clone, Debug, PartialEq)]
pub struct PlacedMesh {
    /// The OBJ file, joined onto the manifest's folder.
    pub file: PathBuf,
    /// Its transform and material values.
    pub placement: Placement,
}

/// Scale, then rotation (degrees about x, then y, then z), then
/// translation; and material values for this copy.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// Added after rotating.
    pub translate: Vec3,
    /// Degrees about the x, y and z axes, applied in that order.
    pub rotate_deg: Vec3,
    /// Factor per axis; never zero.
    pub scale: Vec3,
    /// Fields set on every material of the copy.
    pub material: MaterialOverride,
}

impl Default for Placement {
    fn default() -> Self {
        Placement {
            translate: Vec3::ZERO,
            rotate_deg: Vec3::ZERO,
            scale: Vec3::ONE,
            material: MaterialOverride::default(),
        }
    }
}

/// Material values that replace the mesh's own (`None` keeps them).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MaterialOverride {
    /// Ambient colour.
    pub ambient: Option<Vec3>,
    /// Diffuse colour (still multiplied by the mesh's texture, if any).
    pub diffuse: Option<Vec3>,
    /// Specular colour.
    pub specular: Option<Vec3>,
    /// Phong exponent.
    pub shininess: Option<f32>,
    /// Mirror reflectivity in [0, 1].
    pub reflectivity: Option<f32>,
}

impl MaterialOverride {
    fn is_empty(&self) -> bool {
        *self == MaterialOverride::default()
    }

    fn apply(&self, m: &mut Material) {
        m.ambient = self.ambient.unwrap_or(m.ambient);
        m.diffuse = self.diffuse.unwrap_or(m.diffuse);
        m.specular = self.specular.unwrap_or(m.specular);
        m.shininess = self.shininess.unwrap_or(m.shininess);
        m.reflectivity = self.reflectivity.unwrap_or(m.reflectivity);
    }
}

impl Placement {
    /// Why the placement cannot be used, if it cannot: a value that is not
    /// finite, a zero scale (every triangle would be degenerate), colours or
    /// exponents out of range.
    pub fn check(&self) -> Result<(), String> {
        if !(self.translate.is_finite() && self.rotate_deg.is_finite() && self.scale.is_finite()) {
            return Err("a transform value is NaN or infinite".into());
        }
        if self.scale.cmpeq(Vec3::ZERO).any() {
            return Err(format!("scale {:?} has a zero factor", self.scale.to_array()));
        }
        let m = &self.material;
        for (name, c) in [("ambient", m.ambient), ("diffuse", m.diffuse), ("specular", m.specular)] {
            if let Some(c) = c.filter(|c| !c.is_finite() || c.cmplt(Vec3::ZERO).any()) {
                return Err(format!("material {name} {:?} is negative or not finite", c.to_array()));
            }
        }
        if let Some(s) = m.shininess.filter(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(format!("material shininess {s} is negative or not finite"));
        }
        if let Some(r) = m.reflectivity.filter(|r| !(0.0..=1.0).contains(r)) {
            return Err(format!("material reflectivity {r} is not between 0 and 1"));
        }
        Ok(())
    }

    /// Whether the copy is the file's geometry as it is.
    pub fn is_identity(&self) -> bool {
        self.translate == Vec3::ZERO && self.rotate_deg == Vec3::ZERO && self.scale == Vec3::ONE
    }

    /// The transform of positions.
    pub fn transform(&self) -> Affine3A {
        let r = self.rotate_deg.to_array().map(f32::to_radians);
        let rotation = Quat::from_rotation_z(r[2]) * Quat::from_rotation_y(r[1]) * Quat::from_rotation_x(r[0]);
        Affine3A::from_scale_rotation_translation(self.scale, rotation, self.translate)
    }
}

/// Loads every distinct file of `meshes` once and appends one transformed
/// copy per mesh. A single untransformed mesh is the file's scene as loaded,
/// bit for bit.
pub(crate) fn load(meshes: &[PlacedMesh], src: &dyn FileSource) -> Result<ObjScene, LoadError> {
    let (paths, which) = distinct_files(meshes)?;
    let mut loaded = paths.iter().map(|f| obj::load(f, src)).collect::<Result<Vec<_>, _>>()?;
    if let [m] = meshes {
        if m.placement.is_identity() && m.placement.material.is_empty() {
            return Ok(loaded.pop().expect("one mesh loaded"));
        }
    }
    let total: usize = which.iter().map(|&k| loaded[k].desc.triangles.len()).sum();
    if total > MAX_PLACED_TRIANGLES {
        return Err(LoadError::malformed(
            &meshes[0].file,
            None,
            format!("the placed meshes make {total} triangles, more than the limit of {MAX_PLACED_TRIANGLES}"),
        ));
    }

    let first = &loaded[0].desc;
    let mut desc = SceneDesc { ambient: first.ambient, background: first.background, ..Default::default() };
    desc.triangles.reserve(total);
    let mut stats = LoadStats::default();
    // Textures are shared by every copy of the file that brought them.
    let mut texture_base = Vec::with_capacity(loaded.len());
    let mut files: Vec<PathBuf> = Vec::new();
    for o in &mut loaded {
        texture_base.push(desc.textures.len() as u32);
        desc.textures.append(&mut o.desc.textures);
        stats.missing_textures += o.stats.missing_textures;
        for f in &o.files {
            if !files.contains(f) {
                files.push(f.clone());
            }
        }
    }
    for (m, &k) in meshes.iter().zip(&which) {
        let o = &loaded[k];
        append(&mut desc, &o.desc, texture_base[k], &m.placement);
        stats.vertices += o.stats.vertices;
        stats.triangles += o.stats.triangles;
        stats.polygons_triangulated += o.stats.polygons_triangulated;
    }
    stats.materials = desc.materials.len();
    stats.textures = desc.textures.len();
    Ok(ObjScene { desc, files, stats })
}

/// The distinct OBJ files of `meshes` in first-use order, and for each mesh
/// the index of its file among them; a file that is not OBJ is an error.
pub(crate) fn distinct_files(meshes: &[PlacedMesh]) -> Result<(Vec<&Path>, Vec<usize>), LoadError> {
    let mut files: Vec<&Path> = Vec::new();
    let mut which = Vec::with_capacity(meshes.len());
    for m in meshes {
        crate::check_format(&m.file)?;
        let k = files.iter().position(|f| *f == m.file).unwrap_or_else(|| {
            files.push(&m.file);
            files.len() - 1
        });
        which.push(k);
    }
    Ok((files, which))
}

/// Appends `src` to `dst`, positions through the placement's transform and
/// normals through its inverse transpose, its materials given the override.
fn append(dst: &mut SceneDesc, src: &SceneDesc, texture_base: u32, placement: &Placement) {
    let xf = placement.transform();
    let normal_xf = xf.matrix3.inverse().transpose();
    let (bp, bn, bt, bm) =
        (dst.positions.len() as u32, dst.normals.len() as u32, dst.texcoords.len() as u32, dst.materials.len() as u32);
    dst.positions.extend(src.positions.iter().map(|&p| xf.transform_point3(p)));
    dst.normals.extend(src.normals.iter().map(|&n| normal_xf * n));
    dst.texcoords.extend_from_slice(&src.texcoords);
    dst.materials.extend(src.materials.iter().map(|m| {
        let mut m = m.clone();
        placement.material.apply(&mut m);
        m.diffuse_texture = m.diffuse_texture.map(|t| t + texture_base);
        m
    }));
    let shift = |v: [u32; 3], base: u32| if v[0] == NO_INDEX { v } else { v.map(|i| i + base) };
    dst.triangles.extend(src.triangles.iter().map(|t| TriangleDesc {
        positions: t.positions.map(|i| i + bp),
        normals: shift(t.normals, bn),
        texcoords: shift(t.texcoords, bt),
        material: t.material + bm,
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_then_rotate_then_translate() {
        let p = Placement {
            translate: Vec3::new(10.0, 0.0, 0.0),
            rotate_deg: Vec3::new(0.0, 0.0, 90.0),
            scale: Vec3::splat(2.0),
            ..Default::default()
        };
        let q = p.transform().transform_point3(Vec3::X);
        assert!((q - Vec3::new(10.0, 2.0, 0.0)).length() < 1e-5, "{q}");
        // x first, then y: the x turn takes +y to +z, the y turn +z to +x.
        let p = Placement { rotate_deg: Vec3::new(90.0, 90.0, 0.0), ..Default::default() };
        let q = p.transform().transform_point3(Vec3::Y);
        assert!((q - Vec3::X).length() < 1e-5, "{q}");
    }

    #[test]
    fn bad_placements_are_refused_with_why() {
        let zero = Placement { scale: Vec3::new(1.0, 0.0, 1.0), ..Default::default() };
        assert!(zero.check().unwrap_err().contains("zero"));
        let nan = Placement { translate: Vec3::new(f32::NAN, 0.0, 0.0), ..Default::default() };
        assert!(nan.check().unwrap_err().contains("NaN"));
        let mut shiny = Placement::default();
        shiny.material.reflectivity = Some(1.5);
        assert!(shiny.check().unwrap_err().contains("reflectivity"));
        assert!(Placement::default().check().is_ok());
    }
}
