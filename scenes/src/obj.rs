//! Wavefront OBJ (+ MTL, + textures) into a [`SceneDesc`] without a camera.
//!
//! The OBJ is read as a stream, twice: once to count its statements, once
//! to parse them into arrays allocated at their final size
//! ([`crate::objparse`]). The file is never held whole, and the arrays are
//! the scene's: nothing is copied from one form into another.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::Vec3;
use rtrt_core::{Material, SceneDesc};

use crate::error::LoadError;
use crate::mtl::{self, ParsedMaterial};
use crate::objparse::{self, Materials, DEFAULT_MATERIAL};
use crate::progress::Progress;
use crate::source::{mtl_paths, texture_path, FileSource, ReadError, MAX_FILE_BYTES};
use crate::texture::TextureCache;
use crate::LoadStats;

/// A loaded OBJ: geometry and materials, the files it read, counts.
pub(crate) struct ObjScene {
    pub desc: SceneDesc,
    pub files: Vec<PathBuf>,
    pub stats: LoadStats,
}

/// Files smaller than this load too fast for a spinner to be more than flicker.
const SPINNER_MIN_BYTES: u64 = 4 << 20;

/// The material libraries an OBJ names, read as its `mtllib` statements come.
struct Libraries<'a> {
    /// The OBJ, for warnings.
    path: &'a Path,
    /// Its folder, which library names are relative to.
    dir: PathBuf,
    src: &'a dyn FileSource,
    /// Every material read, in reading order: a material's number is its place here.
    parsed: Vec<ParsedMaterial>,
    /// Material numbers by name; a later material of the same name wins.
    names: HashMap<String, u32>,
    /// The libraries read, in reading order.
    files: Vec<PathBuf>,
    /// The first library that could not be used for a reason that fails
    /// the load (outside the root, malformed): reported once the OBJ
    /// itself is known to be sound, so that its own errors come first.
    error: Option<LoadError>,
}

impl Materials for Libraries<'_> {
    fn library(&mut self, arg: &str) {
        if self.error.is_some() {
            return;
        }
        for mtl_path in mtl_paths(&self.dir, arg, self.src) {
            let text = match self.src.read(&mtl_path) {
                Ok(b) => b,
                Err(e @ ReadError::Outside { .. }) => {
                    self.error = Some(LoadError::read(&mtl_path, e));
                    return;
                }
                Err(e) => {
                    tracing::warn!(
                        "{}: material library {} unreadable ({e}); using the default material",
                        self.path.display(),
                        mtl_path.display()
                    );
                    continue;
                }
            };
            match mtl::parse(&mtl_path, &String::from_utf8_lossy(&text)) {
                Ok(mats) => {
                    self.files.extend(self.src.recorded(&mtl_path));
                    for m in mats {
                        self.names.insert(m.name.clone(), self.parsed.len() as u32);
                        self.parsed.push(m);
                    }
                }
                Err(e) => {
                    self.error = Some(e);
                    return;
                }
            }
        }
    }

    fn find(&self, name: &str) -> Option<u32> {
        self.names.get(name).copied()
    }
}

/// Loads `path` (and its MTL files and textures) from `src`.
pub(crate) fn load(path: &Path, src: &dyn FileSource) -> Result<ObjScene, LoadError> {
    let start = Instant::now();
    let (mut stream, len) = src.open(path).map_err(|e| LoadError::read(path, e))?;
    let progress = Progress::spinner(len > SPINNER_MIN_BYTES, format!("reading {} ({} MB)", path.display(), len >> 20));
    let counts = objparse::count(path, &mut *stream, MAX_FILE_BYTES)?;
    stream.rewind().map_err(|e| LoadError::io(path, e))?;
    let mut libs = Libraries {
        path,
        dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
        src,
        parsed: Vec::new(),
        names: HashMap::new(),
        files: Vec::new(),
        error: None,
    };
    let geometry = objparse::parse(path, &mut *stream, MAX_FILE_BYTES, counts, &mut libs)?;
    // Parsed: let the file (or the bytes a kept source held) go now.
    drop(stream);
    if geometry.triangles.is_empty() {
        return Err(LoadError::Empty { path: path.to_path_buf() });
    }
    if let Some(e) = libs.error {
        return Err(e);
    }
    let mut files: Vec<PathBuf> = src.recorded(path).into_iter().collect();
    files.extend(libs.files);
    let parsed = libs.parsed;

    let mut desc = SceneDesc {
        name: path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
        positions: geometry.positions,
        normals: geometry.normals,
        texcoords: geometry.texcoords,
        triangles: geometry.triangles,
        // Exporters often write Ka = 1 (or Ka = Kd); a tenth keeps those from
        // washing out while emitter-style Ka (the Cornell light's 20) still glows.
        ambient: Vec3::splat(0.1),
        background: Vec3::splat(0.05),
        ..Default::default()
    };

    if parsed.iter().any(|pm| pm.map_kd.is_some()) {
        progress.set_message(format!("loading textures for {}", path.display()));
    }
    let mut cache = TextureCache::default();
    for pm in &parsed {
        let mut m = pm.to_material();
        if let Some(file) = &pm.map_kd {
            m.diffuse_texture = cache.get(&texture_path(&pm.dir, file, src), src, true);
        }
        desc.materials.push(m);
    }
    // The default material, where a triangle has no other, comes after the
    // MTL materials.
    if desc.triangles.iter().any(|t| t.material == DEFAULT_MATERIAL) {
        let idx = desc.materials.len() as u32;
        desc.materials.push(Material::default());
        for t in desc.triangles.iter_mut().filter(|t| t.material == DEFAULT_MATERIAL) {
            t.material = idx;
        }
    }
    desc.textures = cache.textures;
    files.extend(cache.files);

    let stats = LoadStats {
        vertices: desc.positions.len(),
        triangles: desc.triangles.len(),
        polygons_triangulated: geometry.polygons,
        materials: desc.materials.len(),
        textures: desc.textures.len(),
        missing_textures: cache.missing,
        load_ms: start.elapsed().as_secs_f64() * 1e3,
    };
    Ok(ObjScene { desc, files, stats })
}
