//! Loading and preparing a scene, with the report both commands print.

use anyhow::{Context, Result};
use rtrt_core::PreparedScene;
use rtrt_scenes::{load_scene, LoadStats};
use std::fmt::Write;

/// A prepared scene with what loading it reported.
pub struct SetUp {
    /// The trace-ready scene.
    pub scene: PreparedScene,
    /// What the loader counted.
    pub load: LoadStats,
}

/// Loads `spec` and builds its kd-tree.
pub fn load_and_prepare(spec: &str) -> Result<SetUp> {
    let loaded = load_scene(spec).with_context(|| format!("loading scene '{spec}'"))?;
    let load = loaded.stats.clone();
    let scene = PreparedScene::build(loaded.desc).with_context(|| format!("preparing scene '{spec}'"))?;
    Ok(SetUp { scene, load })
}

/// A human-readable report of the load and the build.
pub fn report(s: &SetUp) -> String {
    let b = s.scene.stats();
    let t = &b.tree;
    let mut o = String::new();
    let _ = writeln!(o, "scene        {}", s.scene.name);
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
    let _ = writeln!(o, "memory       {:.1} bytes/triangle (records + tree + shading data)", b.bytes_per_triangle());
    o
}
