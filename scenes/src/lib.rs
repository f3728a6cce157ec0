//! `rtrt-scenes`: turns files and names into [`rtrt_core::SceneDesc`]s.
//!
//! What it is: the loaders behind one call, [`load_scene`], which takes a
//! spec string (a manifest entry `scenes.toml:NAME`, an `.obj` file, or a
//! `builtin:` name; see [`Spec`]) and returns a validated scene with a
//! camera, plus the files it read and load statistics. Wavefront OBJ/MTL
//! with PNG/JPEG/TGA/PPM/BMP textures, the `scenes.toml` manifest
//! ([`manifest`]), two procedural scenes and a small bundled default scene.
//!
//! What it is not: no tracing, no acceleration structures, no network. Other
//! model formats (PLY, glTF) are rejected with a clear error. Degenerate
//! triangles are left in; the core removes them.
//!
//! Where to start reading: [`load_scene`] in this file, then `obj.rs` (the
//! OBJ path: the file read as a stream, twice) and `objparse.rs` (the
//! grammar, and how errors get their line numbers).
//!
//! Failure never panics: every problem is a [`LoadError`] naming the file
//! and, where known, the line.
//!
//! ```
//! let scene = rtrt_scenes::load_scene("builtin:cornell")?;
//! assert!(scene.desc.camera.is_some() && scene.desc.validate().is_ok());
//! let terrain = rtrt_scenes::load_scene("builtin:terrain:10000")?;
//! assert_eq!(terrain.desc.triangles.len(), 10000);
//! # Ok::<(), rtrt_scenes::LoadError>(())
//! ```
//!
//! Conventions the tracer can rely on:
//! - triangles are in file order, polygons fanned as (v0, vi, vi+1), so
//!   triangle k is the same on every machine;
//! - reflectivity comes from the MTL illumination model, see
//!   [`reflectivity_from_mtl`];
//! - texels are linear RGB ([`srgb_to_linear`] applied), row 0 at the top;
//! - a missing MTL or texture is a warning (`tracing`), not an error: the
//!   default material or the diffuse colour is used and [`LoadStats`] counts it.

mod bundled;
mod error;
mod framing;
pub mod image_size;
pub mod manifest;
mod mtl;
mod obj;
mod objparse;
mod placement;
mod procedural;
pub use procedural::closed;
mod progress;
mod source;
mod spec;
mod texture;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rtrt_core::SceneDesc;

pub use error::LoadError;
pub use framing::{auto_camera, auto_light, AUTO_FOV_Y_DEG};
pub use manifest::{Manifest, ManifestEntry, MAX_MESHES};
pub use mtl::reflectivity_from_mtl;
pub use placement::{MaterialOverride, PlacedMesh, Placement, MAX_PLACED_TRIANGLES};
pub use spec::{Builtin, Spec};
pub use texture::srgb_to_linear;

pub use source::{lexical_absolute, read_regular_file, relative_path, MAX_FILE_BYTES};
pub use texture::{MAX_SCENE_TEXELS, MAX_TEXTURE_SIDE, MAX_TEXTURE_TEXELS};

use source::{Disk, FileSource};

/// A loaded scene: the hand-over description, where it came from, and counts.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The scene; always has `camera: Some(..)` and passes `validate()`.
    pub desc: SceneDesc,
    /// Every file read (manifest, OBJ, MTL, textures), in reading order;
    /// empty for builtins.
    pub files: Vec<PathBuf>,
    /// The folder every file lies under (by name, absolute): the root
    /// workers receive the files relative to. `None` for builtins.
    pub root: Option<PathBuf>,
    /// What was loaded and how long it took.
    pub stats: LoadStats,
}

/// What one load read and how long it took (the report `render` and
/// `bench` print).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadStats {
    /// Vertex positions in the scene: for an OBJ file its `v` lines, unused
    /// ones included.
    pub vertices: usize,
    /// Triangles in the scene (after fan triangulation, before the core drops degenerate ones).
    pub triangles: usize,
    /// Faces with more than three corners that were fan-triangulated.
    pub polygons_triangulated: usize,
    /// Materials in the scene (including the default one where used).
    pub materials: usize,
    /// Distinct texture files decoded (a file that several materials use
    /// counts once).
    pub textures: usize,
    /// Distinct texture files that could not be read or decoded (their
    /// materials use the diffuse colour instead).
    pub missing_textures: usize,
    /// Wall-clock time of the whole load in milliseconds.
    pub load_ms: f64,
}

/// Loads the scene named by `spec` (see [`Spec`] for the accepted forms),
/// reading only files under the scene's root: the manifest's folder for a
/// manifest entry, the model's folder for a bare `.obj` (see
/// [`load_scene_in`]).
///
/// Manifest entries use the manifest's camera and lights; where the manifest
/// gives none, and for plain `.obj` files, the camera is [`auto_camera`] and
/// the light [`auto_light`]. The result always has a camera and passes
/// [`SceneDesc::validate`]; anything else is an error, never a panic.
pub fn load_scene(spec: &str) -> Result<LoadedScene, LoadError> {
    load_confined(spec, None)
}

/// Like [`load_scene`], with every file confined to `root`: a model, MTL
/// file or manifest outside it (by name or through a symbolic link) is
/// [`LoadError::OutsideRoot`]; a texture outside it is skipped with a
/// warning, like a missing one. Files must be regular files of at most
/// [`MAX_FILE_BYTES`]; textures are held to [`MAX_TEXTURE_SIDE`],
/// [`MAX_TEXTURE_TEXELS`] and [`MAX_SCENE_TEXELS`].
pub fn load_scene_in(spec: &str, root: &Path) -> Result<LoadedScene, LoadError> {
    load_confined(spec, Some(root))
}

/// The root a spec's files are confined to when none is given: the folder
/// of its main file (none for builtins).
pub fn default_root(spec: &Spec) -> Option<PathBuf> {
    match spec {
        Spec::Builtin(_) => None,
        Spec::Manifest { path, .. } | Spec::Obj(path) => Some(path.parent().map(Path::to_path_buf).unwrap_or_default()),
    }
}

/// The confined file system for `spec` (none for builtins).
fn disk_for(spec: &Spec, root: Option<&Path>) -> Result<Option<Disk>, LoadError> {
    let Some(root) = root.map(Path::to_path_buf).or_else(|| default_root(spec)) else { return Ok(None) };
    Disk::new(&root).map(Some).map_err(|e| LoadError::io(&root, e))
}

fn load_confined(spec: &str, root: Option<&Path>) -> Result<LoadedScene, LoadError> {
    let start = Instant::now();
    let parsed = Spec::parse(spec)?;
    let disk = disk_for(&parsed, root)?;
    let mut loaded = load_parsed(parsed, disk.as_ref().map(|d| d as &dyn FileSource))?;
    loaded.root = disk.map(|d| d.root().to_path_buf());
    finish(loaded, spec, start)
}

/// Loads `spec` (a manifest entry or an `.obj`; builtins too) from files
/// held in memory, `(path, bytes)`, through the same loaders as
/// [`load_scene`]: for checking the loaders against arbitrary bytes
/// without a file system. A path the scene names that is not among
/// `files` is missing, as on disk; no file on disk is ever read.
pub fn load_scene_from_memory(spec: &str, files: &[(&str, &[u8])]) -> Result<LoadedScene, LoadError> {
    let start = Instant::now();
    let parsed = Spec::parse(spec)?;
    let loaded = load_parsed(parsed, Some(&source::Memory(files)))?;
    finish(loaded, spec, start)
}

/// The scene `parsed` names, its files read from `src` (none for builtins).
fn load_parsed(parsed: Spec, src: Option<&dyn FileSource>) -> Result<LoadedScene, LoadError> {
    Ok(match (parsed, src) {
        (Spec::Builtin(Builtin::Default), _) => {
            let m = Manifest::parse(bundled::MANIFEST, "")?;
            load_entry(m.get("default")?, &bundled::FILES)?
        }
        (Spec::Builtin(Builtin::Cornell), _) => from_desc(procedural::cornell::build()),
        (Spec::Builtin(Builtin::Terrain(n)), _) => from_desc(procedural::terrain::build(n)),
        (Spec::Obj(path), Some(src)) => {
            let o = obj::load(&path, src)?;
            let mut l = LoadedScene { desc: o.desc, files: o.files, root: None, stats: o.stats };
            frame(&mut l.desc, None, &[]);
            l
        }
        (Spec::Manifest { path, name }, Some(src)) => {
            let m = load_manifest(&path, src)?;
            let mut l = load_entry(m.get(&name)?, src)?;
            l.files.insert(0, path);
            l
        }
        (_, None) => unreachable!("file specs always have a root"),
    })
}

/// Checks the loaded scene and stamps its load time.
fn finish(mut loaded: LoadedScene, spec: &str, start: Instant) -> Result<LoadedScene, LoadError> {
    let origin = PathBuf::from(spec);
    loaded
        .desc
        .validate()
        .map_err(|cause| LoadError::Invalid { path: loaded.files.first().cloned().unwrap_or(origin), cause })?;
    loaded.stats.load_ms = start.elapsed().as_secs_f64() * 1e3;
    Ok(loaded)
}

/// The manifest at `path`, read through the confined file system.
fn load_manifest(path: &Path, src: &dyn FileSource) -> Result<Manifest, LoadError> {
    let bytes = src.read(path).map_err(|e| LoadError::read(path, e))?;
    Manifest::from_bytes(&bytes, path)
}

/// Whether `spec` names a builtin scene (one that needs no files).
pub fn spec_is_builtin(spec: &str) -> bool {
    matches!(Spec::parse(spec), Ok(Spec::Builtin(_)))
}

/// The files loading `spec` would use, without loading the geometry: the
/// manifest, the OBJ, its MTL libraries and the `map_Kd` textures whose
/// headers decode within the limits, under the same root as
/// [`load_scene`]. Files that are referenced but missing, or textures
/// outside the root, are left out (loading warns about them); a missing
/// manifest or OBJ, or one outside the root, is an error. Empty for
/// builtins.
pub fn scene_files(spec: &str) -> Result<Vec<PathBuf>, LoadError> {
    scene_files_confined(spec, None)
}

/// [`scene_files`] confined to `root`, as [`load_scene_in`] reads.
pub fn scene_files_in(spec: &str, root: &Path) -> Result<Vec<PathBuf>, LoadError> {
    scene_files_confined(spec, Some(root))
}

fn scene_files_confined(spec: &str, root: Option<&Path>) -> Result<Vec<PathBuf>, LoadError> {
    Ok(read_files(spec, root, false)?.files.into_iter().map(|(p, _)| p).collect())
}

/// A scene's files as they were read once, with their bytes: what hashing
/// them for the scene's identity needs, and what a load that follows
/// ([`SceneFiles::load`]) takes instead of reading the files again.
#[derive(Debug)]
pub struct SceneFiles {
    spec: String,
    root: Option<PathBuf>,
    files: Vec<(PathBuf, Vec<u8>)>,
}

impl SceneFiles {
    /// The files in [`scene_files`]'s order, with the bytes they held when read.
    pub fn files(&self) -> &[(PathBuf, Vec<u8>)] {
        &self.files
    }

    /// The folder the files are confined to (none for builtins).
    pub fn root(&self) -> Option<&Path> {
        self.root.as_deref()
    }

    /// Loads the scene as [`load_scene`] does, from these bytes: a file
    /// among them is not read again, any other is read from the disk,
    /// confined to the same root. Each file's bytes are freed once the
    /// loader is done with them.
    pub fn load(self) -> Result<LoadedScene, LoadError> {
        let start = Instant::now();
        let parsed = Spec::parse(&self.spec)?;
        let disk = disk_for(&parsed, self.root.as_deref())?;
        let mut loaded = match &disk {
            Some(d) => load_parsed(parsed, Some(&source::Kept::new(d, self.files)))?,
            None => load_parsed(parsed, None)?,
        };
        loaded.root = disk.map(|d| d.root().to_path_buf());
        finish(loaded, &self.spec, start)
    }
}

/// Reads the files of `spec` once, as [`scene_files`] lists them, and keeps
/// their bytes: for hashing, then loading without a second read.
pub fn read_scene_files(spec: &str) -> Result<SceneFiles, LoadError> {
    read_files(spec, None, true)
}

/// The files of `spec` under `root` (or its own), with their bytes when `keep`.
fn read_files(spec: &str, root: Option<&Path>, keep: bool) -> Result<SceneFiles, LoadError> {
    let parsed = Spec::parse(spec)?;
    let disk = disk_for(&parsed, root)?;
    let root = disk.as_ref().map(|d| d.root().to_path_buf());
    let files = match (parsed, &disk) {
        (Spec::Builtin(_), _) => Vec::new(),
        (Spec::Obj(path), Some(disk)) => obj_files(&path, disk, keep)?,
        (Spec::Manifest { path, name }, Some(disk)) => {
            let bytes = disk.read(&path).map_err(|e| LoadError::read(&path, e))?;
            let m = Manifest::from_bytes(&bytes, &path)?;
            let entry = m.get(&name)?;
            let mut files = vec![(path, if keep { bytes.into_owned() } else { Vec::new() })];
            // Each distinct mesh file's files in first-use order, as a load reads them.
            for mesh in placement::distinct_files(&entry.meshes)?.0 {
                for f in obj_files(mesh, disk, keep)? {
                    if !files.iter().any(|(p, _)| *p == f.0) {
                        files.push(f);
                    }
                }
            }
            files
        }
        (_, None) => unreachable!("file specs always have a root"),
    };
    Ok(SceneFiles { spec: spec.to_string(), root, files })
}

/// The `mtllib` arguments of an OBJ, as `str::lines` and `str::trim` find
/// them in its text (made UTF-8 lossily): only the lines holding the word,
/// found by a substring search, are looked at.
fn mtllibs(bytes: &[u8]) -> Vec<String> {
    let text = String::from_utf8_lossy(bytes);
    let mut libs = Vec::new();
    let mut next_line = 0;
    for (at, _) in text.match_indices("mtllib") {
        if at < next_line {
            continue;
        }
        let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
        let end = text[at..].find('\n').map_or(text.len(), |i| at + i);
        next_line = end;
        if let Some(("mtllib", rest)) = text[start..end].trim().split_once(char::is_whitespace) {
            libs.push(rest.trim().to_string());
        }
    }
    libs
}

fn obj_files(path: &Path, disk: &Disk, keep: bool) -> Result<Vec<(PathBuf, Vec<u8>)>, LoadError> {
    let bytes = disk.read(path).map_err(|e| LoadError::read(path, e))?;
    let libs = mtllibs(&bytes);
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut files = vec![(path.to_path_buf(), if keep { bytes.into_owned() } else { Vec::new() })];
    // Same order as a load: every MTL while parsing, then the textures.
    let mut textures = Vec::new();
    for lib in &libs {
        for mtl_path in source::mtl_paths(dir, lib, disk) {
            let mtl_bytes = match disk.read(&mtl_path) {
                Ok(b) => b,
                Err(e @ source::ReadError::Outside { .. }) => return Err(LoadError::read(&mtl_path, e)),
                Err(_) => continue,
            };
            let mats = mtl::parse(&mtl_path, &String::from_utf8_lossy(&mtl_bytes))?;
            files.push((mtl_path, if keep { mtl_bytes.into_owned() } else { Vec::new() }));
            textures.extend(mats.into_iter().filter_map(|m| m.map_kd.map(|t| source::texture_path(&m.dir, &t, disk))));
        }
    }
    let mut cache = texture::TextureCache::default();
    for t in textures {
        cache.get(&t, disk, false);
    }
    for t in cache.files {
        let bytes = if keep { disk.read(&t).map_err(|e| LoadError::read(&t, e))?.into_owned() } else { Vec::new() };
        files.push((t, bytes));
    }
    Ok(files)
}

pub(crate) fn check_format(file: &Path) -> Result<(), LoadError> {
    match file.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()) {
        Some(e) if e == "obj" => Ok(()),
        e => Err(LoadError::Unsupported { path: file.to_path_buf(), format: e.unwrap_or_default() }),
    }
}

fn load_entry(entry: &ManifestEntry, src: &dyn FileSource) -> Result<LoadedScene, LoadError> {
    let o = placement::load(&entry.meshes, src)?;
    let mut l = LoadedScene { desc: o.desc, files: o.files, root: None, stats: o.stats };
    l.desc.name = entry.name.clone();
    frame(&mut l.desc, entry.camera, &entry.lights);
    Ok(l)
}

/// Gives `desc` the camera and lights, falling back to automatic ones.
fn frame(desc: &mut SceneDesc, camera: Option<rtrt_core::CameraDesc>, lights: &[rtrt_core::PointLight]) {
    let (lo, hi) = desc.bounds();
    let cam = camera.unwrap_or_else(|| auto_camera(lo, hi));
    desc.camera = Some(cam);
    desc.lights = if lights.is_empty() { vec![auto_light(&cam, lo, hi)] } else { lights.to_vec() };
}

fn from_desc(desc: SceneDesc) -> LoadedScene {
    let stats = LoadStats {
        vertices: desc.positions.len(),
        triangles: desc.triangles.len(),
        materials: desc.materials.len(),
        textures: desc.textures.len(),
        ..Default::default()
    };
    LoadedScene { desc, files: Vec::new(), root: None, stats }
}
