//! Finding, receiving and caching the scenes a master names.
//!
//! A master names a scene by [`SceneRef`] (paths relative to its scene root)
//! and a [`ContentHash`] of the scene's files. The node looks, in order, in
//! its cache (`CACHE/<hash>/`, written only by complete, verified transfers)
//! and in its `--scenes-dir`, and uses a copy only if the hash of the files it
//! would read matches. Otherwise it asks the master for the files
//! ([`receive_into_cache`]); a restarted node finds them in the cache and
//! uploads nothing.
//!
//! Before either, the node looks in its tree cache ([`crate::tree_cache`],
//! `--tree-cache`): a scene built before under the same content hash,
//! scene and build options is read from there instead of being loaded and
//! built; a scene built afresh is saved there ([`save_tree`]) once it is
//! ready. A node without the files asks the master for the scene built
//! first: a tree it receives is checked as its own files are
//! ([`adopt_tree`]) and kept there.
//!
//! Everything here blocks (file I/O, parsing, kd-tree builds): call it from
//! `spawn_blocking`, never on the reactor.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;
use std::time::Instant;

use rtrt_core::{BuildOptions, BuildProgress, PreparedScene};
use rtrt_proto::{
    content_hash_files, content_hash_scene_files, validate_rel_path, BuildStatsMsg, ContentHash, LoadStage, SceneFile,
    SceneRef,
};
use rtrt_scenes::{read_regular_file, relative_path, MAX_FILE_BYTES};

use crate::tree_cache::{self, TreeKey};
use crate::wire::build_stats_to_wire;

/// Marker file written last into a cache entry: the entry is complete.
const COMPLETE_MARKER: &str = ".complete";

/// A scene built and ready to render.
#[derive(Clone, Debug)]
pub struct BuiltScene {
    /// The content hash it was loaded under.
    pub hash: ContentHash,
    /// The acceleration structure and shading data.
    pub scene: Arc<PreparedScene>,
    /// What to report in `SceneReady`.
    pub stats: BuildStatsMsg,
    /// Its key in the tree cache.
    pub key: TreeKey,
    /// Whether it was read from the tree cache rather than built.
    pub from_tree_cache: bool,
}

/// How far one load has got: written by the blocking load (its step, and
/// the kd-tree build's own counter), read by the connection's loop, which
/// tells the master ([`rtrt_proto::WorkerMsg::LoadProgress`]). Atomics only,
/// so the build never waits for a reader.
#[derive(Debug, Default)]
pub struct LoadWatch {
    stage: AtomicU8,
    build: BuildProgress,
}

impl LoadWatch {
    /// A load at its first step ([`LoadStage::Reading`]).
    pub fn new() -> LoadWatch {
        LoadWatch::default()
    }

    /// The load is now at `stage`.
    pub fn set_stage(&self, stage: LoadStage) {
        self.stage.store(stage as u8, Ordering::Relaxed);
    }

    /// The step, and thousandths of it done where known (the build's).
    pub fn progress(&self) -> (LoadStage, Option<u16>) {
        match self.stage.load(Ordering::Relaxed) {
            s if s == LoadStage::Building as u8 => (LoadStage::Building, Some(self.build.permille())),
            s if s == LoadStage::Receiving as u8 => (LoadStage::Receiving, None),
            _ => (LoadStage::Reading, None),
        }
    }
}

/// What came of trying to load a scene from local copies.
#[derive(Debug)]
pub enum LocalLoad {
    /// Found and built.
    Built(BuiltScene),
    /// No local copy with the right hash: ask the master for the files.
    Missing,
}

/// The default cache directory: `$XDG_CACHE_HOME/rtrt/scenes`, else
/// `$HOME/.cache/rtrt/scenes`, else `<temp>/rtrt-cache/scenes`.
pub fn default_cache_dir() -> PathBuf {
    if let Some(x) = std::env::var_os("XDG_CACHE_HOME").filter(|v| !v.is_empty()) {
        return PathBuf::from(x).join("rtrt").join("scenes");
    }
    if let Some(h) = std::env::var_os("HOME").filter(|v| !v.is_empty()) {
        return PathBuf::from(h).join(".cache").join("rtrt").join("scenes");
    }
    std::env::temp_dir().join("rtrt-cache").join("scenes")
}

/// Hashes of the complete entries in `cache_dir`, for the hello message.
pub fn cached_hashes(cache_dir: &Path) -> Vec<ContentHash> {
    let Ok(rd) = std::fs::read_dir(cache_dir) else { return Vec::new() };
    rd.filter_map(|e| e.ok())
        .filter(|e| e.path().join(COMPLETE_MARKER).is_file())
        .filter_map(|e| e.file_name().to_str()?.parse::<ContentHash>().ok())
        .collect()
}

/// The `rtrt_scenes` spec string for `spec` under `root`. A path from the
/// master must be a safe relative path (no `..`, not absolute), so it
/// names a file under `root`; the loader then keeps every file the scene
/// names inside `root` too.
fn spec_under(root: &Path, spec: &SceneRef) -> Result<String, String> {
    let checked =
        |rel: &str| validate_rel_path(rel).map(|()| root.join(rel)).map_err(|e| format!("the master's scene: {e}"));
    Ok(match spec {
        SceneRef::Builtin(name) => format!("builtin:{name}"),
        SceneRef::Manifest { manifest_rel, name } => format!("{}:{name}", checked(manifest_rel)?.display()),
        SceneRef::Obj { rel } => checked(rel)?.display().to_string(),
    })
}

/// The path of `spec`'s main file under `root` (none for builtins).
fn main_file(root: &Path, spec: &SceneRef) -> Option<PathBuf> {
    let rel = match spec {
        SceneRef::Builtin(_) => return None,
        SceneRef::Manifest { manifest_rel, .. } => manifest_rel,
        SceneRef::Obj { rel } => rel,
    };
    validate_rel_path(rel).ok().map(|()| root.join(rel))
}

/// The content hash of the files loading `spec` under `root` would read, or
/// `None` if they cannot be listed, read, or do not all lie under `root`.
fn local_hash(root: &Path, spec: &SceneRef) -> Option<ContentHash> {
    let files = rtrt_scenes::scene_files_in(&spec_under(root, spec).ok()?, root).ok()?;
    let mut pairs: Vec<(String, Vec<u8>)> = Vec::with_capacity(files.len());
    for f in files {
        let rel = relative_path(root, &f)?;
        if !pairs.iter().any(|(r, _)| *r == rel) {
            pairs.push((rel, read_regular_file(&f, MAX_FILE_BYTES).ok()?));
        }
    }
    Some(content_hash_files(&pairs))
}

/// Loads and builds `spec` under `root`, saying how far it is in `watch`.
fn load_and_build(root: &Path, spec: &SceneRef, hash: ContentHash, watch: &LoadWatch) -> Result<BuiltScene, String> {
    let t0 = Instant::now();
    watch.set_stage(LoadStage::Reading);
    let loaded = rtrt_scenes::load_scene_in(&spec_under(root, spec)?, root).map_err(|e| e.to_string())?;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t1 = Instant::now();
    watch.set_stage(LoadStage::Building);
    let scene = PreparedScene::build_with_progress(loaded.desc, &BuildOptions::default(), Some(&watch.build))
        .map_err(|e| e.to_string())?;
    let build_ms = t1.elapsed().as_secs_f64() * 1e3;
    let stats = build_stats_to_wire(scene.stats(), load_ms, build_ms);
    let key = TreeKey::new(&hash, spec, &BuildOptions::default());
    Ok(BuiltScene { hash, scene: Arc::new(scene), stats, key, from_tree_cache: false })
}

/// The scene kept in the tree cache `trees` for `spec` and `hash`, if a
/// sound one is there; a file that cannot be used is logged and left for
/// [`save_tree`] to replace.
fn from_tree_cache(trees: &Path, spec: &SceneRef, hash: ContentHash, watch: &LoadWatch) -> Option<BuiltScene> {
    watch.set_stage(LoadStage::Reading);
    let key = TreeKey::new(&hash, spec, &BuildOptions::default());
    match tree_cache::load(trees, &key) {
        Ok(Some(c)) => {
            tracing::info!(file = %c.path.display(), read_ms = c.read_ms, bytes = c.bytes, "scene read from the tree cache");
            let stats = build_stats_to_wire(c.scene.stats(), c.read_ms, 0.0);
            Some(BuiltScene { hash, scene: Arc::new(c.scene), stats, key, from_tree_cache: true })
        }
        Ok(None) => None,
        Err(e) => {
            tracing::warn!("tree cache entry not used, building the scene: {e}");
            None
        }
    }
}

/// Checks the built scene `received` (a file in the tree cache `trees`, as
/// a master sent it) for `spec` and `hash` as an entry of the tree cache is
/// checked, and keeps it there as the entry; a file that fails is removed
/// and the error says why.
pub fn adopt_tree(trees: &Path, received: &Path, spec: &SceneRef, hash: ContentHash) -> Result<BuiltScene, String> {
    let key = TreeKey::new(&hash, spec, &BuildOptions::default());
    let c = tree_cache::adopt(trees, received, &key)?;
    tracing::info!(file = %c.path.display(), read_ms = c.read_ms, bytes = c.bytes, "scene read from the tree the master sent");
    let stats = build_stats_to_wire(c.scene.stats(), c.read_ms, 0.0);
    Ok(BuiltScene { hash, scene: Arc::new(c.scene), stats, key, from_tree_cache: true })
}

/// Saves a freshly built scene into the tree cache `trees` (nothing for
/// one read from there); a cache that cannot be written is a log line.
pub fn save_tree(trees: &Path, built: &BuiltScene) {
    if built.from_tree_cache {
        return;
    }
    let t0 = Instant::now();
    match tree_cache::save(trees, &built.key, &built.scene) {
        Ok((file, bytes)) => {
            let write_ms = t0.elapsed().as_secs_f64() * 1e3;
            tracing::info!(file = %file.display(), bytes, write_ms, "built scene saved to the tree cache");
        }
        Err(e) => tracing::warn!("{e}"),
    }
}

/// Tries the tree cache `trees` (if any), then the scene cache, then the
/// scenes directory; builds the first copy whose hash matches. Builtins are
/// always local. Progress goes to `watch`.
pub fn load_local(
    cache_dir: &Path,
    trees: Option<&Path>,
    scenes_dir: Option<&Path>,
    spec: &SceneRef,
    bundle: Option<&str>,
    hash: ContentHash,
    watch: &LoadWatch,
) -> Result<LocalLoad, String> {
    if let Some(b) = trees.and_then(|t| from_tree_cache(t, spec, hash, watch)) {
        return Ok(LocalLoad::Built(b));
    }
    if let SceneRef::Builtin(_) = spec {
        return load_and_build(Path::new("."), spec, hash, watch).map(LocalLoad::Built);
    }
    let mut roots = vec![cache_dir.join(hash.to_hex())];
    if let Some(dir) = scenes_dir {
        if let Some(b) = bundle {
            if rtrt_proto::validate_rel_path(b).is_ok() {
                roots.push(dir.join(b));
            }
        }
        roots.push(dir.to_path_buf());
    }
    for root in roots {
        if !main_file(&root, spec).is_some_and(|f| f.is_file()) {
            continue;
        }
        match local_hash(&root, spec) {
            Some(h) if h == hash => return load_and_build(&root, spec, hash, watch).map(LocalLoad::Built),
            Some(_) => tracing::info!(root = %root.display(), "local copy of the scene differs from the master's"),
            None => tracing::info!(root = %root.display(), "local copy of the scene is incomplete"),
        }
    }
    Ok(LocalLoad::Missing)
}

/// Verifies received files against `hash`, stores them as the cache entry
/// for `hash` (atomically: a temporary folder renamed into place) and builds
/// the scene from there, saying how far it is in `watch`.
pub fn receive_into_cache(
    cache_dir: &Path,
    spec: &SceneRef,
    hash: ContentHash,
    files: Vec<SceneFile>,
    watch: &LoadWatch,
) -> Result<BuiltScene, String> {
    let got = content_hash_scene_files(&files);
    if got != hash {
        return Err(format!("received scene files hash to {got}, the master announced {hash}"));
    }
    let entry = cache_dir.join(hash.to_hex());
    {
        let tmp = cache_dir.join(format!(".tmp-{}-{}", hash.to_hex(), unique_suffix()));
        let write = || -> std::io::Result<()> {
            let _ = std::fs::remove_dir_all(&tmp);
            for f in &files {
                rtrt_proto::validate_rel_path(&f.rel_path)
                    .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()))?;
                let path = tmp.join(&f.rel_path);
                if let Some(parent) = path.parent() {
                    std::fs::create_dir_all(parent)?;
                }
                std::fs::write(&path, &f.bytes)?;
            }
            std::fs::write(tmp.join(COMPLETE_MARKER), hash.to_hex())?;
            if std::fs::rename(&tmp, &entry).is_ok() {
                return Ok(());
            }
            // The entry exists. Nodes sharing the cache (replicas on one host
            // share its volume) may just have put the same files in place:
            // keep theirs, which one of them may be reading. Otherwise it is
            // a stale entry that did not match (or it would have been used).
            if entry.join(COMPLETE_MARKER).is_file() && local_hash(&entry, spec) == Some(hash) {
                let _ = std::fs::remove_dir_all(&tmp);
                return Ok(());
            }
            std::fs::remove_dir_all(&entry)?;
            std::fs::rename(&tmp, &entry)
        };
        if let Err(e) = write() {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(format!("cannot write the scene cache at {}: {e}", entry.display()));
        }
    }
    load_and_build(&entry, spec, hash, watch)
}

/// A temporary-folder suffix no other node writing the same cache uses at
/// the same time: the process id alone repeats across containers sharing a
/// volume (each is pid 1 in its own), so the clock and a counter are added.
fn unique_suffix() -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    format!("{}-{nanos}-{}", std::process::id(), NEXT.fetch_add(1, Ordering::Relaxed))
}

#[cfg(test)]
mod tests {
    use super::*;

    const OBJ: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";

    fn files() -> Vec<SceneFile> {
        vec![SceneFile { rel_path: "m/tri.obj".into(), bytes: OBJ.as_bytes().to_vec() }]
    }

    fn obj_ref() -> SceneRef {
        SceneRef::Obj { rel: "m/tri.obj".into() }
    }

    #[test]
    fn received_files_are_verified_cached_and_found_again() {
        let cache = std::env::temp_dir().join(format!("rtrt-store-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&cache);
        let hash = content_hash_scene_files(&files());
        assert!(matches!(
            load_local(&cache, None, None, &obj_ref(), None, hash, &LoadWatch::new()),
            Ok(LocalLoad::Missing)
        ));
        let wrong = rtrt_proto::content_hash_builtin("not these files");
        let err = receive_into_cache(&cache, &obj_ref(), wrong, files(), &LoadWatch::new()).unwrap_err();
        assert!(err.contains("hash"), "{err}");
        assert!(cached_hashes(&cache).is_empty(), "nothing is cached from a bad transfer");
        let watch = LoadWatch::new();
        assert_eq!(watch.progress(), (LoadStage::Reading, None));
        watch.set_stage(LoadStage::Receiving);
        assert_eq!(watch.progress(), (LoadStage::Receiving, None));
        let built = receive_into_cache(&cache, &obj_ref(), hash, files(), &watch).unwrap();
        assert_eq!(built.stats.triangles, 1);
        assert_eq!(watch.progress(), (LoadStage::Building, Some(1000)), "a finished build is at 100 %");
        assert_eq!(cached_hashes(&cache), vec![hash]);
        // A second node sharing the cache receives the same files: the entry
        // stays, and no temporary folder is left behind.
        receive_into_cache(&cache, &obj_ref(), hash, files(), &LoadWatch::new()).unwrap();
        let names: Vec<_> = std::fs::read_dir(&cache).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec![std::ffi::OsString::from(hash.to_hex())]);
        assert!(matches!(
            load_local(&cache, None, None, &obj_ref(), None, hash, &LoadWatch::new()),
            Ok(LocalLoad::Built(_))
        ));
        // A scenes folder with different content is not used.
        let other = cache.join("elsewhere");
        std::fs::create_dir_all(other.join("m")).unwrap();
        std::fs::write(other.join("m/tri.obj"), "v 0 0 0\nv 2 0 0\nv 0 2 0\nf 1 2 3\n").unwrap();
        let empty = cache.join("empty-cache");
        assert!(matches!(
            load_local(&empty, None, Some(&other), &obj_ref(), None, hash, &LoadWatch::new()),
            Ok(LocalLoad::Missing)
        ));
        let _ = std::fs::remove_dir_all(&cache);
    }

    #[test]
    fn a_restarted_node_reads_its_tree_cache_and_rebuilds_a_bad_entry() {
        let base = tempfile::tempdir().unwrap();
        let (cache, trees) = (base.path().join("scenes"), base.path().join("scenes/trees"));
        let hash = content_hash_scene_files(&files());
        let fresh = receive_into_cache(&cache, &obj_ref(), hash, files(), &LoadWatch::new()).unwrap();
        assert!(!fresh.from_tree_cache);
        save_tree(&trees, &fresh);
        let load = || match load_local(&cache, Some(&trees), None, &obj_ref(), None, hash, &LoadWatch::new()) {
            Ok(LocalLoad::Built(b)) => b,
            other => panic!("{other:?}"),
        };
        let again = load();
        assert!(again.from_tree_cache, "the second start reads the tree cache");
        assert_eq!(again.stats.build_ms, 0.0);
        assert_eq!(
            (&again.scene.shading.corners, &again.scene.tree.nodes),
            (&fresh.scene.shading.corners, &fresh.scene.tree.nodes)
        );
        // Another hash (other files) is not this entry.
        let other = rtrt_proto::content_hash_builtin("other");
        assert!(matches!(
            load_local(&cache, Some(&trees), None, &obj_ref(), None, other, &LoadWatch::new()),
            Ok(LocalLoad::Missing)
        ));
        // A truncated entry is rebuilt from the scene files, then saved again.
        let file = fresh.key.path_in(&trees);
        let len = std::fs::metadata(&file).unwrap().len();
        std::fs::OpenOptions::new().write(true).open(&file).unwrap().set_len(len - 3).unwrap();
        let rebuilt = load();
        assert!(!rebuilt.from_tree_cache);
        assert_eq!(rebuilt.scene.shading.corners, fresh.scene.shading.corners);
        save_tree(&trees, &rebuilt);
        assert!(load().from_tree_cache);
        // A tree cache that cannot be written: the scene is still built.
        let blocked = base.path().join("blocked");
        std::fs::write(&blocked, b"x").unwrap();
        save_tree(&blocked, &rebuilt);
        assert!(matches!(
            load_local(&cache, Some(&blocked), None, &obj_ref(), None, hash, &LoadWatch::new()),
            Ok(LocalLoad::Built(b)) if !b.from_tree_cache
        ));
    }

    #[test]
    fn unsafe_paths_are_refused() {
        let cache = std::env::temp_dir().join(format!("rtrt-store-test-bad-{}", std::process::id()));
        let bad = vec![SceneFile { rel_path: "../escape.obj".into(), bytes: OBJ.as_bytes().to_vec() }];
        let hash = content_hash_scene_files(&bad);
        let spec = SceneRef::Obj { rel: "../escape.obj".into() };
        assert!(receive_into_cache(&cache, &spec, hash, bad, &LoadWatch::new()).is_err());
        assert!(!cache.parent().unwrap().join("escape.obj").exists());
        let _ = std::fs::remove_dir_all(&cache);
    }

    #[test]
    fn received_files_cannot_reach_outside_the_cache() {
        let base = std::env::temp_dir().join(format!("rtrt-store-test-outside-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let (outside, cache) = (base.join("outside"), base.join("cache"));
        std::fs::create_dir_all(&outside).unwrap();
        let far_obj = outside.join("far.obj");
        std::fs::write(&far_obj, OBJ).unwrap();
        let far_png = outside.join("far.png");
        image::RgbImage::from_pixel(2, 2, image::Rgb([255, 0, 0])).save(&far_png).unwrap();
        let file = |rel: &str, text: String| SceneFile { rel_path: rel.into(), bytes: text.into_bytes() };

        // A manifest whose entry names a model outside the cache entry.
        let files = vec![file("scenes.toml", format!("[[scene]]\nname = \"s\"\nfile = \"{}\"\n", far_obj.display()))];
        let spec = SceneRef::Manifest { manifest_rel: "scenes.toml".into(), name: "s".into() };
        let err =
            receive_into_cache(&cache, &spec, content_hash_scene_files(&files), files, &LoadWatch::new()).unwrap_err();
        assert!(err.contains("far.obj") && err.contains("outside"), "{err}");

        // A material naming a texture outside: the scene loads without it.
        let files = vec![
            file("m.obj", format!("mtllib m.mtl\n{OBJ}vt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n")),
            file("m.mtl", format!("newmtl a\nmap_Kd {}\n", far_png.display())),
        ];
        let spec = SceneRef::Obj { rel: "m.obj".into() };
        let built =
            receive_into_cache(&cache, &spec, content_hash_scene_files(&files), files, &LoadWatch::new()).unwrap();
        assert!(built.scene.textures.is_empty(), "the outside texture was read");

        // A scene reference that is itself a path out of the cache.
        for rel in [far_obj.display().to_string(), "../outside/far.obj".into()] {
            let spec = SceneRef::Obj { rel };
            let files = vec![file("x.obj", OBJ.into())];
            assert!(
                receive_into_cache(&cache, &spec, content_hash_scene_files(&files), files, &LoadWatch::new()).is_err()
            );
            let hash = content_hash_scene_files(&[]);
            assert!(!matches!(
                load_local(&cache, None, Some(&outside), &spec, None, hash, &LoadWatch::new()),
                Ok(LocalLoad::Built(_))
            ));
        }
        let _ = std::fs::remove_dir_all(&base);
    }
}
