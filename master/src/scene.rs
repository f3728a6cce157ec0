//! The scene as the master serves it: what workers are told to load, the
//! files they may ask for, and the content hash that names them.
//!
//! File scenes are described relative to a *scene root*: the folder of the
//! manifest (or of the model, for a bare `.obj`), under which every file the
//! scene reads must lie (manifest, OBJ, MTL, textures). Paths on
//! the wire are relative to it with forward slashes, so a worker can find the
//! same scene under its own `--scenes-dir` or in its cache.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rtrt_core::CameraDesc;
use rtrt_proto::{
    content_hash_builtin, content_hash_scene_files, validate_rel_path, ContentHash, SceneFile, SceneRef,
    MAX_SCENE_BYTES,
};
use rtrt_scenes::{read_regular_file, relative_path, Builtin, Spec, MAX_FILE_BYTES};
use rtrt_worker::tree_cache::TreeKey;

/// A scene ready to be served.
#[derive(Clone, Debug)]
pub struct ServedScene {
    /// The spec the user gave.
    pub spec: String,
    /// What workers are told to load.
    pub scene_ref: SceneRef,
    /// Content hash of the files (or of the builtin's name).
    pub hash: ContentHash,
    /// The files, relative to the scene root; empty for builtins.
    pub files: Arc<Vec<SceneFile>>,
    /// The scene root on this machine (none for builtins).
    pub root: Option<PathBuf>,
    /// The scene's own camera.
    pub camera: CameraDesc,
    /// Triangles, for the log.
    pub triangles: usize,
    /// The box holding every vertex, (min, max).
    pub bounds: (glam::Vec3, glam::Vec3),
    /// What names the scene built in a worker's tree cache (none for
    /// builtins, which workers always build).
    pub tree_key: Option<TreeKey>,
}

/// `path` relative to `root`, with forward slashes, checked as a worker will
/// check it.
fn rel(root: &Path, path: &Path) -> Result<String, String> {
    let r = relative_path(root, path).ok_or_else(|| format!("{} is not under {}", path.display(), root.display()))?;
    validate_rel_path(&r).map_err(|e| format!("{}: cannot be sent to workers: {e}", path.display()))?;
    Ok(r)
}

/// Loads `spec`, reads its files and hashes them. Blocks: call it from
/// `spawn_blocking`.
///
/// Only files the load used are served, every one a regular file under the
/// scene root (the folder of the manifest or model) of at most
/// [`MAX_FILE_BYTES`], together at most [`MAX_SCENE_BYTES`]: the loader
/// refuses a model or MTL file outside the root and skips such a texture.
pub fn prepare(spec: &str) -> Result<ServedScene, String> {
    let parsed = Spec::parse(spec).map_err(|e| e.to_string())?;
    let loaded = rtrt_scenes::load_scene(spec).map_err(|e| e.to_string())?;
    let camera = loaded.desc.camera.ok_or("the scene has no camera")?;
    let triangles = loaded.desc.triangles.len();
    let bounds = loaded
        .desc
        .positions
        .iter()
        .fold((glam::Vec3::INFINITY, glam::Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let (scene_ref, hash, files, root) = match parsed {
        Spec::Builtin(b) => {
            let name = match b {
                Builtin::Default => "default".to_string(),
                Builtin::Cornell => "cornell".to_string(),
                Builtin::Terrain(n) => format!("terrain:{n}"),
            };
            (SceneRef::Builtin(name.clone()), content_hash_builtin(&name), Vec::new(), None)
        }
        spec_files => {
            let main = match &spec_files {
                Spec::Manifest { path, .. } | Spec::Obj(path) => path.clone(),
                Spec::Builtin(_) => unreachable!("handled above"),
            };
            let root = loaded.root.clone().ok_or("the scene has no root folder")?;
            let mut files: Vec<SceneFile> = Vec::with_capacity(loaded.files.len() + 1);
            let mut total = 0u64;
            for p in std::iter::once(&main).chain(&loaded.files) {
                let rel_path = rel(&root, p)?;
                if files.iter().any(|f| f.rel_path == rel_path) {
                    continue;
                }
                let bytes = read_regular_file(p, MAX_FILE_BYTES).map_err(|e| format!("{}: {e}", p.display()))?;
                total += bytes.len() as u64;
                if total > MAX_SCENE_BYTES {
                    return Err(format!("the scene's files are larger than the limit of {MAX_SCENE_BYTES} bytes"));
                }
                files.push(SceneFile { rel_path, bytes });
            }
            let scene_ref = match spec_files {
                Spec::Manifest { name, .. } => SceneRef::Manifest { manifest_rel: rel(&root, &main)?, name },
                _ => SceneRef::Obj { rel: rel(&root, &main)? },
            };
            let hash = content_hash_scene_files(&files);
            (scene_ref, hash, files, Some(root))
        }
    };
    // The key a worker's node gives the scene it built from these files.
    let tree_key = root.as_ref().map(|_| TreeKey::new(&hash, &scene_ref, &rtrt_core::BuildOptions::default()));
    Ok(ServedScene {
        spec: spec.to_string(),
        scene_ref,
        hash,
        files: Arc::new(files),
        root,
        camera,
        triangles,
        bounds,
        tree_key,
    })
}
