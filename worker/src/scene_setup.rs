//! Loading and preparing a scene, with the report both commands print.

use crate::tree_cache::{self, TreeKey};
use anyhow::{Context, Result};
use rtrt_core::{BuildOptions, PreparedScene};
use rtrt_proto::{content_hash_builtin, content_hash_files, ContentHash, SceneRef};
use rtrt_scenes::{load_scene, read_scene_files, relative_path, Builtin, LoadStats, SceneFiles, Spec};
use std::fmt::Write;
use std::path::Path;

/// A prepared scene with what loading it reported.
pub struct SetUp {
    /// The trace-ready scene.
    pub scene: PreparedScene,
    /// What the loader counted (nothing when the scene came from the tree cache).
    pub load: LoadStats,
    /// What the tree cache did: read the scene, saved it, or why it did neither.
    pub tree_cache: Option<String>,
    /// Wall time from the start until the scene was ready to trace (hashing
    /// its files for the cache, loading and building, or reading the
    /// cache; not saving), in ms.
    pub ready_ms: f64,
}

/// Loads `spec` and builds its kd-tree; with a tree cache folder `trees`,
/// reads the scene from there when it was built before (the same files,
/// scene and options, this program), and saves it there when it was not.
pub fn load_and_prepare(spec: &str, trees: Option<&Path>) -> Result<SetUp> {
    let t0 = std::time::Instant::now();
    if trees.is_some() {
        // Digesting the executable runs while the scene's files are hashed.
        tree_cache::start_program_identity();
    }
    // The cache key of the scene's files, and the files as read for it.
    let identify = || -> Result<(Option<TreeKey>, Option<SceneFiles>)> {
        let (scene, hash, files) =
            scene_identity(spec).with_context(|| format!("hashing the files of scene '{spec}'"))?;
        Ok((Some(TreeKey::new(&hash, &scene, &BuildOptions::default())), files))
    };
    // The files are read once: hashed for the key, then loaded from the
    // same bytes if the cache does not have the scene.
    let (mut key, mut files) = if trees.is_some() { identify()? } else { (None, None) };
    let mut note = None;
    if let (Some(dir), Some(key)) = (trees, &key) {
        // With a file for the key, the kept bytes are let go before the
        // read (its peak): they are read again only if the file is bad.
        if key.path_in(dir).is_file() {
            files = None;
        }
        match tree_cache::load(dir, key) {
            Ok(Some(c)) => {
                let note = format!("read {} ({:.1} MB) in {:.1} ms", c.path.display(), c.bytes as f64 / 1e6, c.read_ms);
                let ready_ms = t0.elapsed().as_secs_f64() * 1e3;
                return Ok(SetUp { scene: c.scene, load: LoadStats::default(), tree_cache: Some(note), ready_ms });
            }
            Ok(None) => {}
            Err(e) => note = Some(format!("not used ({e}); rebuilt")),
        }
    }
    if files.is_none() && key.is_some() {
        // The kept bytes were let go for a cache file that proved bad: read
        // and hash the files again, so what is saved is keyed by what is
        // loaded even if a file changed in between.
        (key, files) = identify()?;
    }
    let loaded = match files {
        Some(files) => files.load(),
        None => load_scene(spec),
    }
    .with_context(|| format!("loading scene '{spec}'"))?;
    let load = loaded.stats.clone();
    let scene = crate::build_bar::build(loaded.desc, &BuildOptions::default())
        .with_context(|| format!("preparing scene '{spec}'"))?;
    let ready_ms = t0.elapsed().as_secs_f64() * 1e3;
    if let (Some(dir), Some(key)) = (trees, &key) {
        let t0 = std::time::Instant::now();
        let saved = match tree_cache::save(dir, key, &scene) {
            Ok((path, bytes)) => format!(
                "saved {} ({:.1} MB) in {:.1} ms",
                path.display(),
                bytes as f64 / 1e6,
                t0.elapsed().as_secs_f64() * 1e3
            ),
            Err(e) => e,
        };
        note = Some(note.map_or(saved.clone(), |n| format!("{n}, {saved}")));
    }
    Ok(SetUp { scene, load, tree_cache: note, ready_ms })
}

/// The scene `spec` names as a master names it to its workers, with the
/// content hash of its files: the identity a tree cache keys it by, shared
/// by `render` and the node. The files, read once for the hash, come back
/// too (none for builtins), for a load that may follow.
pub fn scene_identity(spec: &str) -> Result<(SceneRef, ContentHash, Option<SceneFiles>)> {
    let parsed = Spec::parse(spec)?;
    let main = match &parsed {
        Spec::Builtin(b) => {
            let name = match b {
                Builtin::Default => "default".to_string(),
                Builtin::Cornell => "cornell".to_string(),
                Builtin::Terrain(n) => format!("terrain:{n}"),
            };
            let hash = content_hash_builtin(&name);
            return Ok((SceneRef::Builtin(name), hash, None));
        }
        Spec::Manifest { path, .. } | Spec::Obj(path) => path.clone(),
    };
    let read = read_scene_files(spec)?;
    let root = read.root().map(Path::to_path_buf).unwrap_or_default();
    let rel =
        |p: &Path| relative_path(&root, p).with_context(|| format!("{} is not under {}", p.display(), root.display()));
    let mut files: Vec<(String, &[u8])> = Vec::new();
    for (f, bytes) in read.files() {
        let r = rel(f)?;
        if !files.iter().any(|(x, _)| *x == r) {
            files.push((r, bytes));
        }
    }
    let hash = content_hash_files(&files);
    let scene = match parsed {
        Spec::Manifest { name, .. } => SceneRef::Manifest { manifest_rel: rel(&main)?, name },
        _ => SceneRef::Obj { rel: rel(&main)? },
    };
    Ok((scene, hash, Some(read)))
}

/// A human-readable report of the load and the build.
pub fn report(s: &SetUp) -> String {
    let b = s.scene.stats();
    let t = &b.tree;
    let mut o = String::new();
    let _ = writeln!(o, "scene        {}", s.scene.name);
    // A scene from the tree cache was not loaded: no load line.
    if s.load != LoadStats::default() {
        let _ = writeln!(
            o,
            "load         {:.1} ms: {} vertices, {} triangles ({} polygons split), {} materials, {} textures ({} missing)",
        s.load.load_ms,
        s.load.vertices,
        s.load.triangles,
        s.load.polygons_triangulated,
        s.load.materials,
        s.load.textures,
        s.load.missing_textures
        );
    }
    let _ = writeln!(o, "triangles    {} kept, {} degenerate dropped", b.triangles, b.degenerate_dropped);
    let _ = writeln!(
        o,
        "kd-tree      {:.1} ms: {} nodes, {} leaves ({} empty), depth max {} avg {:.1}, {:.2} tris/leaf, SAH cost {:.1}, {:.1} MB",
        t.build_ms,
        t.nodes,
        t.leaves,
        t.empty_leaves,
        t.max_depth,
        t.avg_depth,
        t.avg_leaf_tris,
        t.sah_cost,
        t.memory_bytes as f64 / 1e6
    );
    let _ = writeln!(o, "memory       {:.1} bytes/triangle (tree + corners + shading data)", b.bytes_per_triangle());
    if let Some(note) = &s.tree_cache {
        let _ = writeln!(o, "tree cache   {note}");
    }
    let _ = writeln!(o, "ready        {:.1} ms after the start", s.ready_ms);
    o
}
