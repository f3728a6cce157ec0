//! The scene as the master serves it: what workers are told to load, the
//! files they may ask for, and the content hash that names them.
//!
//! File scenes are described relative to a *scene root*: the deepest folder
//! holding every file the scene reads (manifest, OBJ, MTL, textures). Paths on
//! the wire are relative to it with forward slashes, so a worker can find the
//! same scene under its own `--scenes-dir` or in its cache.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rtrt_core::CameraDesc;
use rtrt_proto::{content_hash_builtin, content_hash_scene_files, ContentHash, SceneFile, SceneRef};
use rtrt_scenes::{Builtin, Spec};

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
}

/// `path` relative to `root`, with forward slashes.
fn rel(root: &Path, path: &Path) -> Result<String, String> {
    let r = path.strip_prefix(root).map_err(|_| format!("{} is not under {}", path.display(), root.display()))?;
    let parts: Vec<String> = r.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    Ok(parts.join("/"))
}

/// Loads `spec`, reads its files and hashes them. Blocks: call it from
/// `spawn_blocking`.
pub fn prepare(spec: &str) -> Result<ServedScene, String> {
    let parsed = Spec::parse(spec).map_err(|e| e.to_string())?;
    let loaded = rtrt_scenes::load_scene(spec).map_err(|e| e.to_string())?;
    let camera = loaded.desc.camera.ok_or("the scene has no camera")?;
    let triangles = loaded.desc.triangles.len();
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
            let canon = |p: &Path| p.canonicalize().map_err(|e| format!("{}: {e}", p.display()));
            let main = canon(&main)?;
            let mut paths = vec![main.clone()];
            for f in &loaded.files {
                let c = canon(f)?;
                if !paths.contains(&c) {
                    paths.push(c);
                }
            }
            // The deepest common ancestor folder of all files.
            let mut root = main.parent().ok_or("scene file has no folder")?.to_path_buf();
            while !paths.iter().all(|p| p.starts_with(&root)) {
                root = root.parent().ok_or("scene files share no folder")?.to_path_buf();
            }
            let mut files = Vec::with_capacity(paths.len());
            for p in &paths {
                let bytes = std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()))?;
                files.push(SceneFile { rel_path: rel(&root, p)?, bytes });
            }
            let scene_ref = match spec_files {
                Spec::Manifest { name, .. } => SceneRef::Manifest { manifest_rel: rel(&root, &main)?, name },
                _ => SceneRef::Obj { rel: rel(&root, &main)? },
            };
            let hash = content_hash_scene_files(&files);
            (scene_ref, hash, files, Some(root))
        }
    };
    Ok(ServedScene { spec: spec.to_string(), scene_ref, hash, files: Arc::new(files), root, camera, triangles })
}
