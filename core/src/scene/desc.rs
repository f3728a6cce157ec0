//! The scene as loaded: plain geometry, materials, textures, lights and a camera.
//!
//! This is the hand-over format between the loaders (`rtrt-scenes`) and the
//! tracer. It is deliberately simple and owned (`Vec`s, no references), so a
//! loader can fill it without knowing anything of the acceleration structures.
//! [`crate::PreparedScene::build`] turns it into the trace-time arrays.

use glam::{Vec2, Vec3};

/// Index meaning "no such attribute" in [`TriangleDesc`] index triples.
pub const NO_INDEX: u32 = u32::MAX;

/// One triangle of a [`SceneDesc`]: indices into the scene's attribute arrays.
///
/// `normals` and `texcoords` are [`NO_INDEX`] in all three slots when the
/// triangle has no such attribute (mixing per corner is not supported).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleDesc {
    /// Indices into [`SceneDesc::positions`].
    pub positions: [u32; 3],
    /// Indices into [`SceneDesc::normals`], or `[NO_INDEX; 3]`.
    pub normals: [u32; 3],
    /// Indices into [`SceneDesc::texcoords`], or `[NO_INDEX; 3]`.
    pub texcoords: [u32; 3],
    /// Index into [`SceneDesc::materials`].
    pub material: u32,
}

impl TriangleDesc {
    /// A triangle with positions only, using `material`.
    pub fn new(positions: [u32; 3], material: u32) -> Self {
        TriangleDesc { positions, normals: [NO_INDEX; 3], texcoords: [NO_INDEX; 3], material }
    }

    /// Whether the triangle carries vertex normals.
    pub fn has_normals(&self) -> bool {
        self.normals[0] != NO_INDEX
    }

    /// Whether the triangle carries texture coordinates.
    pub fn has_texcoords(&self) -> bool {
        self.texcoords[0] != NO_INDEX
    }
}

/// A Phong material, in linear RGB.
///
/// Reflectivity is the fraction of light taken from the mirror direction; the
/// loaders document how they derive it from MTL fields (illum 3/5/7, Ks).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name, for diagnostics only.
    pub name: String,
    /// Ambient colour (MTL `Ka`), lit by [`SceneDesc::ambient`].
    pub ambient: Vec3,
    /// Diffuse colour (MTL `Kd`); multiplied by the texture where one is set.
    pub diffuse: Vec3,
    /// Specular colour (MTL `Ks`).
    pub specular: Vec3,
    /// Phong exponent (MTL `Ns`).
    pub shininess: f32,
    /// Mirror reflectivity in [0, 1] (0: no reflection rays).
    pub reflectivity: f32,
    /// Diffuse texture (MTL `map_Kd`), an index into [`SceneDesc::textures`].
    pub diffuse_texture: Option<u32>,
}

impl Default for Material {
    /// A mid-grey diffuse surface with a little ambient, used when a model has no MTL.
    fn default() -> Self {
        Material {
            name: "default".into(),
            ambient: Vec3::splat(0.05),
            diffuse: Vec3::splat(0.7),
            specular: Vec3::ZERO,
            shininess: 1.0,
            reflectivity: 0.0,
            diffuse_texture: None,
        }
    }
}

/// An RGB texture in linear colour, row 0 at the top (v = 1 is the top row, as
/// in OBJ texture coordinates).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Name (usually the file), for diagnostics only.
    pub name: String,
    /// Width in texels (at least 1).
    pub width: u32,
    /// Height in texels (at least 1).
    pub height: u32,
    /// `width * height` linear RGB texels, row-major from the top row.
    pub texels: Vec<[f32; 3]>,
}

/// A point light. `intensity` is radiant intensity: irradiance at distance d is
/// `intensity / d^2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    /// Position in world space.
    pub position: Vec3,
    /// Radiant intensity per colour channel.
    pub intensity: Vec3,
}

/// A pinhole camera as a manifest gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraDesc {
    /// Eye position.
    pub eye: Vec3,
    /// Point the camera looks at (the image centre).
    pub look_at: Vec3,
    /// Up hint; the true up is made orthogonal to the view direction.
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fov_y_deg: f32,
}

/// A whole scene as loaded, before any acceleration structure is built.
#[derive(Clone, Debug, Default)]
pub struct SceneDesc {
    /// Scene name, for reports.
    pub name: String,
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Vertex normals (need not be normalised), may be empty.
    pub normals: Vec<Vec3>,
    /// Texture coordinates, may be empty.
    pub texcoords: Vec<Vec2>,
    /// Triangles in file order (polygons fan-triangulated as (v0, vi, vi+1)).
    pub triangles: Vec<TriangleDesc>,
    /// Materials; every triangle's `material` indexes here.
    pub materials: Vec<Material>,
    /// Textures referenced by materials.
    pub textures: Vec<Texture>,
    /// Point lights (may be empty: then no shadow rays are traced).
    pub lights: Vec<PointLight>,
    /// The scene's own camera, when the source gives one.
    pub camera: Option<CameraDesc>,
    /// Ambient light colour that multiplies each material's ambient colour.
    pub ambient: Vec3,
    /// Colour of rays that hit nothing (linear RGB).
    pub background: Vec3,
}

/// Why a [`SceneDesc`] cannot be rendered.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneError {
    /// No triangles at all (or none left after dropping degenerate ones).
    Empty,
    /// A coordinate is NaN or infinite.
    NonFinite {
        /// Which array ("position", "normal", "texcoord", "light", "camera").
        what: &'static str,
        /// Index in that array.
        index: usize,
    },
    /// An index points outside its array.
    BadIndex {
        /// Triangle number (file order).
        triangle: usize,
        /// Which array the index is for.
        what: &'static str,
    },
    /// Too large for the kd-tree's indices.
    TooLarge(crate::kdtree::BuildError),
    /// A texture's texel count is neither 0 (a black texture) nor its
    /// width times its height.
    BadTexture {
        /// Index in the scene's textures.
        index: usize,
    },
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SceneError::Empty => write!(f, "the scene has no (non-degenerate) triangles"),
            SceneError::NonFinite { what, index } => {
                write!(f, "{what} {index} has a NaN or infinite coordinate")
            }
            SceneError::BadIndex { triangle, what } => {
                write!(f, "triangle {triangle} has a {what} index out of range")
            }
            SceneError::TooLarge(e) => write!(f, "the scene is too large: {e}"),
            SceneError::BadTexture { index } => {
                write!(f, "texture {index} does not hold width x height texels")
            }
        }
    }
}

impl std::error::Error for SceneError {}

impl SceneDesc {
    /// Checks indices and finiteness; every loader's output should pass this.
    pub fn validate(&self) -> Result<(), SceneError> {
        let finite3 = |v: &Vec3| v.is_finite();
        if let Some(i) = self.positions.iter().position(|p| !finite3(p)) {
            return Err(SceneError::NonFinite { what: "position", index: i });
        }
        if let Some(i) = self.normals.iter().position(|p| !finite3(p)) {
            return Err(SceneError::NonFinite { what: "normal", index: i });
        }
        if let Some(i) = self.texcoords.iter().position(|p| !p.is_finite()) {
            return Err(SceneError::NonFinite { what: "texcoord", index: i });
        }
        if let Some(i) = self.lights.iter().position(|l| !l.position.is_finite() || !l.intensity.is_finite()) {
            return Err(SceneError::NonFinite { what: "light", index: i });
        }
        if let Some(c) = &self.camera {
            if !(c.eye.is_finite() && c.look_at.is_finite() && c.up.is_finite() && c.fov_y_deg.is_finite()) {
                return Err(SceneError::NonFinite { what: "camera", index: 0 });
            }
        }
        if self.triangles.is_empty() {
            return Err(SceneError::Empty);
        }
        let (np, nn, nt, nm) = (self.positions.len(), self.normals.len(), self.texcoords.len(), self.materials.len());
        for (i, t) in self.triangles.iter().enumerate() {
            if t.positions.iter().any(|&p| p as usize >= np) {
                return Err(SceneError::BadIndex { triangle: i, what: "position" });
            }
            if t.has_normals() && t.normals.iter().any(|&p| p as usize >= nn) {
                return Err(SceneError::BadIndex { triangle: i, what: "normal" });
            }
            if t.has_texcoords() && t.texcoords.iter().any(|&p| p as usize >= nt) {
                return Err(SceneError::BadIndex { triangle: i, what: "texcoord" });
            }
            if t.material as usize >= nm {
                return Err(SceneError::BadIndex { triangle: i, what: "material" });
            }
        }
        let whole = |t: &Texture| t.texels.is_empty() || t.texels.len() as u64 == t.width as u64 * t.height as u64;
        if let Some(index) = self.textures.iter().position(|t| !whole(t)) {
            return Err(SceneError::BadTexture { index });
        }
        for m in &self.materials {
            if let Some(t) = m.diffuse_texture {
                if t as usize >= self.textures.len() {
                    return Err(SceneError::BadIndex { triangle: 0, what: "texture" });
                }
            }
        }
        Ok(())
    }

    /// Axis-aligned bounds of the positions that triangles use: (min, max).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for t in &self.triangles {
            for &p in &t.positions {
                let p = self.positions[p as usize];
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_texture_of_the_wrong_size_is_an_error_and_an_empty_one_is_black_not_an_error() {
        let texture = |n: usize| Texture { name: "t".into(), width: 4, height: 4, texels: vec![[1.0; 3]; n] };
        let mut d = SceneDesc {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            triangles: vec![TriangleDesc::new([0, 1, 2], 0)],
            materials: vec![Material { diffuse_texture: Some(0), ..Material::default() }],
            textures: vec![texture(16)],
            ..SceneDesc::default()
        };
        assert_eq!(d.validate(), Ok(()));
        d.textures[0] = texture(0);
        assert_eq!(d.validate(), Ok(()));
        d.textures[0] = texture(15);
        assert_eq!(d.validate(), Err(SceneError::BadTexture { index: 0 }));
        assert!(crate::scene::PreparedScene::build(d).is_err());
    }
}
