//! The `scenes.toml` manifest: a list of `[[scene]]` tables naming a model
//! file (relative to the manifest), a camera and point lights.
//!
//! Only `name` and `file` are required. Instead of `file`, an entry may place
//! several meshes, each a separate copy of the geometry with its own
//! transform and, optionally, its own material values:
//!
//! ```toml
//! [[scene]]
//! name = "two dragons"
//! meshes = [
//!   { file = "dragon/dragon.obj" },
//!   { file = "dragon/dragon.obj", translate = [0.3, 0.0, 0.0], rotate = [0.0, 90.0, 0.0], scale = 0.5,
//!     material = { diffuse = [0.8, 0.2, 0.1], reflectivity = 0.3 } },
//! ]
//! ```
//!
//! A mesh is scaled (one number or one per axis), then rotated (degrees
//! about x, then y, then z), then translated; `material` sets the given
//! fields on every material of that copy. Measured facts (`triangles`,
//! `bounds_min`, ...) and prose (`source`, `license`, `notes`) are kept when
//! present; any other field is ignored, so manifests can grow without
//! breaking older readers.

use std::path::{Path, PathBuf};

use glam::Vec3;
use rtrt_core::{CameraDesc, PointLight};
use serde::Deserialize;

use crate::error::LoadError;
use crate::placement::{MaterialOverride, PlacedMesh, Placement};

/// A `scenes.toml`: its entries and the folder their files are relative to.
#[derive(Clone, Debug)]
pub struct Manifest {
    /// The manifest file, when it was read from one.
    pub path: Option<PathBuf>,
    /// The folder entry files are relative to.
    pub base_dir: PathBuf,
    entries: Vec<ManifestEntry>,
    /// Entries that parsed but cannot be used (a bad camera or light), by
    /// name, with why: reported when that entry is asked for, not when
    /// another one is.
    unusable: Vec<(String, String)>,
}

/// One `[[scene]]` of a manifest.
#[derive(Clone, Debug, PartialEq)]
pub struct ManifestEntry {
    /// Scene name, unique within the manifest (the `:NAME` of a spec).
    pub name: String,
    /// The meshes that make the scene, files joined onto the manifest's
    /// folder: one, untransformed, for an entry with `file`.
    pub meshes: Vec<PlacedMesh>,
    /// The camera the manifest gives, if any.
    pub camera: Option<CameraDesc>,
    /// Point lights as the manifest lists them (possibly none: the loader
    /// then places one automatically, as the peer harness does).
    pub lights: Vec<PointLight>,
    /// Image size the camera was framed for, from `resolution = [w, h]` or
    /// `width`/`height`.
    pub resolution: Option<(u32, u32)>,
    /// Measured triangle count, if listed.
    pub triangles: Option<u64>,
    /// Measured vertex count, if listed.
    pub vertices: Option<u64>,
    /// Measured bounds (min, max), if both are listed.
    pub bounds: Option<(Vec3, Vec3)>,
    /// Where the model came from, if listed.
    pub source: Option<String>,
    /// Licence terms, if listed.
    pub license: Option<String>,
    /// Free-form notes, if listed.
    pub notes: Option<String>,
}

#[derive(Deserialize)]
struct RawManifest {
    #[serde(default)]
    scene: Vec<RawEntry>,
}

#[derive(Deserialize)]
struct RawEntry {
    name: String,
    file: Option<String>,
    meshes: Option<Vec<RawMesh>>,
    camera: Option<RawCamera>,
    #[serde(default)]
    lights: Vec<RawLight>,
    resolution: Option<RawResolution>,
    width: Option<u32>,
    height: Option<u32>,
    triangles: Option<u64>,
    vertices: Option<u64>,
    bounds_min: Option<[f32; 3]>,
    bounds_max: Option<[f32; 3]>,
    source: Option<String>,
    license: Option<String>,
    notes: Option<String>,
}

#[derive(Deserialize)]
struct RawMesh {
    file: String,
    translate: Option<[f32; 3]>,
    rotate: Option<[f32; 3]>,
    scale: Option<RawScale>,
    material: Option<RawMaterial>,
}

/// One factor for all axes, or one per axis.
#[derive(Deserialize)]
#[serde(untagged)]
enum RawScale {
    Uniform(f32),
    PerAxis([f32; 3]),
}

#[derive(Deserialize)]
struct RawMaterial {
    ambient: Option<[f32; 3]>,
    diffuse: Option<[f32; 3]>,
    specular: Option<[f32; 3]>,
    shininess: Option<f32>,
    reflectivity: Option<f32>,
}

/// Most meshes one entry may place: enough for any composed scene, and a
/// bound on what a hostile manifest can make a worker hold.
pub const MAX_MESHES: usize = 1024;

/// An entry's meshes, or why they cannot be used.
fn placed_meshes(r: &RawEntry, base: &Path) -> Result<Vec<PlacedMesh>, String> {
    let raw = match (&r.file, &r.meshes) {
        (Some(file), None) => {
            return Ok(vec![PlacedMesh { file: crate::source::resolve(base, file), placement: Placement::default() }])
        }
        (None, Some(m)) => m,
        (Some(_), Some(_)) => return Err("gives both `file` and `meshes`; use one".into()),
        (None, None) => return Err("gives neither `file` nor `meshes`".into()),
    };
    if raw.is_empty() {
        return Err("`meshes` is empty".into());
    }
    if raw.len() > MAX_MESHES {
        return Err(format!("places {} meshes, more than the limit of {MAX_MESHES}", raw.len()));
    }
    raw.iter()
        .enumerate()
        .map(|(i, m)| {
            let scale = match m.scale {
                None => Vec3::ONE,
                Some(RawScale::Uniform(s)) => Vec3::splat(s),
                Some(RawScale::PerAxis(s)) => Vec3::from(s),
            };
            let material = m.material.as_ref().map_or_else(MaterialOverride::default, |o| MaterialOverride {
                ambient: o.ambient.map(Vec3::from),
                diffuse: o.diffuse.map(Vec3::from),
                specular: o.specular.map(Vec3::from),
                shininess: o.shininess,
                reflectivity: o.reflectivity,
            });
            let placement = Placement {
                translate: m.translate.map_or(Vec3::ZERO, Vec3::from),
                rotate_deg: m.rotate.map_or(Vec3::ZERO, Vec3::from),
                scale,
                material,
            };
            placement.check().map_err(|why| format!("mesh {} ({}): {why}", i + 1, m.file))?;
            Ok(PlacedMesh { file: crate::source::resolve(base, &m.file), placement })
        })
        .collect()
}

#[derive(Deserialize)]
struct RawCamera {
    eye: [f32; 3],
    look_at: [f32; 3],
    #[serde(default = "default_up")]
    up: [f32; 3],
    #[serde(default = "default_fov")]
    fov_y_deg: f32,
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}
fn default_fov() -> f32 {
    45.0
}

#[derive(Deserialize)]
struct RawLight {
    position: [f32; 3],
    intensity: RawIntensity,
}

/// Grey lights may be written as one number.
#[derive(Deserialize)]
#[serde(untagged)]
enum RawIntensity {
    Rgb([f32; 3]),
    Grey(f32),
}

/// `[w, h]`, `"WxH"` or one number for a square image.
#[derive(Deserialize)]
#[serde(untagged)]
enum RawResolution {
    Pair([u32; 2]),
    Square(u32),
    Text(String),
}

impl RawResolution {
    fn get(&self) -> Option<(u32, u32)> {
        match self {
            RawResolution::Pair([w, h]) => Some((*w, *h)),
            RawResolution::Square(s) => Some((*s, *s)),
            RawResolution::Text(t) => {
                let (w, h) = t.split_once(['x', 'X'])?;
                Some((w.trim().parse().ok()?, h.trim().parse().ok()?))
            }
        }
    }
}

/// A camera the tracer could not use is the manifest's fault, so it is
/// reported here with the scene's name rather than as a black image later.
fn check_camera(c: &RawCamera) -> Result<(), String> {
    let (eye, at, up) = (Vec3::from(c.eye), Vec3::from(c.look_at), Vec3::from(c.up));
    if !(eye.is_finite() && at.is_finite() && up.is_finite() && c.fov_y_deg.is_finite()) {
        return Err("has a NaN or infinite value".into());
    }
    if !(c.fov_y_deg > 0.0 && c.fov_y_deg < 180.0) {
        return Err(format!("fov_y_deg {} is not between 0 and 180", c.fov_y_deg));
    }
    let dir = at - eye;
    if dir.length_squared() == 0.0 {
        return Err("eye and look_at are the same point".into());
    }
    if dir.cross(up).length_squared() <= 1e-12 * dir.length_squared() * up.length_squared() {
        return Err("up is zero or parallel to the view direction".into());
    }
    Ok(())
}

/// Largest manifest read (16 MiB): far beyond any list of scenes.
const MAX_MANIFEST_BYTES: u64 = 16 << 20;

/// A light with a negative or non-finite intensity would subtract light or
/// poison every pixel it reaches.
fn check_lights(lights: &[RawLight]) -> Result<(), String> {
    for (i, l) in lights.iter().enumerate() {
        let c = match l.intensity {
            RawIntensity::Rgb(c) => c,
            RawIntensity::Grey(g) => [g; 3],
        };
        if !(Vec3::from(l.position).is_finite() && Vec3::from(c).is_finite()) {
            return Err(format!("light {} has a NaN or infinite value", i + 1));
        }
        if c.iter().any(|&v| v < 0.0) {
            return Err(format!("light {} has a negative intensity {c:?}", i + 1));
        }
    }
    Ok(())
}

impl Manifest {
    /// Reads and parses the manifest at `path`; entry files are relative to its folder.
    pub fn load(path: impl AsRef<Path>) -> Result<Manifest, LoadError> {
        let path = path.as_ref();
        let bytes = crate::source::read_regular_file(path, MAX_MANIFEST_BYTES).map_err(|e| LoadError::io(path, e))?;
        Self::from_bytes(&bytes, path)
    }

    /// Parses the bytes of the manifest read from `path`.
    pub(crate) fn from_bytes(bytes: &[u8], path: &Path) -> Result<Manifest, LoadError> {
        let text = std::str::from_utf8(bytes).map_err(|e| LoadError::ManifestParse {
            path: path.to_path_buf(),
            message: format!("not UTF-8 text: {e}"),
        })?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut m = Self::parse_named(text, &base, path)?;
        m.path = Some(path.to_path_buf());
        Ok(m)
    }

    /// Parses manifest text; entry files are joined onto `base_dir`. Errors
    /// carry the TOML parser's line and column.
    pub fn parse(text: &str, base_dir: impl AsRef<Path>) -> Result<Manifest, LoadError> {
        let base = base_dir.as_ref();
        Self::parse_named(text, base, &base.join("scenes.toml"))
    }

    fn parse_named(text: &str, base: &Path, shown: &Path) -> Result<Manifest, LoadError> {
        let raw: RawManifest = toml::from_str(text).map_err(|e| LoadError::ManifestParse {
            path: shown.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let mut unusable = Vec::new();
        let mut usable = Vec::with_capacity(raw.scene.len());
        for r in raw.scene {
            let checked = placed_meshes(&r, base).and_then(|meshes| {
                match (r.camera.as_ref().and_then(|c| check_camera(c).err()).map(|w| format!("camera {w}")))
                    .or_else(|| check_lights(&r.lights).err())
                {
                    Some(why) => Err(why),
                    None => Ok(meshes),
                }
            });
            match checked {
                Err(why) => unusable.push((r.name, why)),
                Ok(meshes) => usable.push((r, meshes)),
            }
        }
        let entries = usable
            .into_iter()
            .map(|(r, meshes)| ManifestEntry {
                meshes,
                camera: r.camera.map(|c| CameraDesc {
                    eye: Vec3::from(c.eye),
                    look_at: Vec3::from(c.look_at),
                    up: Vec3::from(c.up),
                    fov_y_deg: c.fov_y_deg,
                }),
                lights: r
                    .lights
                    .iter()
                    .map(|l| PointLight {
                        position: Vec3::from(l.position),
                        intensity: match l.intensity {
                            RawIntensity::Rgb(c) => Vec3::from(c),
                            RawIntensity::Grey(g) => Vec3::splat(g),
                        },
                    })
                    .collect(),
                resolution: r.resolution.as_ref().and_then(RawResolution::get).or(r.width.zip(r.height)),
                triangles: r.triangles,
                vertices: r.vertices,
                bounds: r.bounds_min.zip(r.bounds_max).map(|(a, b)| (Vec3::from(a), Vec3::from(b))),
                source: r.source,
                license: r.license,
                notes: r.notes,
                name: r.name,
            })
            .collect();
        Ok(Manifest { path: None, base_dir: base.to_path_buf(), entries, unusable })
    }

    /// All usable entries, in file order (an entry with a bad camera or
    /// light is left out; [`Manifest::get`] says why).
    pub fn entries(&self) -> &[ManifestEntry] {
        &self.entries
    }

    /// The entry called `name` (the first, if a name repeats).
    pub fn find(&self, name: &str) -> Option<&ManifestEntry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The usable scene names, in file order.
    pub fn names(&self) -> Vec<String> {
        self.entries.iter().map(|e| e.name.clone()).collect()
    }

    /// Like [`Manifest::find`], but a missing name is an error listing the names there are.
    /// An entry that cannot be used is an error saying why.
    pub fn get(&self, name: &str) -> Result<&ManifestEntry, LoadError> {
        let shown = || self.path.clone().unwrap_or_else(|| self.base_dir.join("scenes.toml"));
        if let Some(e) = self.find(name) {
            return Ok(e);
        }
        if let Some((_, why)) = self.unusable.iter().find(|(n, _)| n == name) {
            return Err(LoadError::ManifestParse { path: shown(), message: format!("scene `{name}`: {why}") });
        }
        Err(LoadError::SceneNotFound { path: shown(), name: name.to_string(), available: self.names() })
    }
}
