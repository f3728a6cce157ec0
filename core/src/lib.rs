//! `rtrt-core`: the tracer itself.
//!
//! A packet ray tracer after Wald, Slusallek, Benthin and Wagner, "Interactive
//! Rendering with Coherent Ray Tracing" (2001): triangles only, an SAH kd-tree
//! with 8-byte nodes, the projected barycentric triangle test, Phong shading
//! with point-light shadows, reflections and textures, rendered tile by tile.
//!
//! It deliberately does no I/O and knows nothing of files, sockets, async or
//! serialisation formats: scenes arrive as a [`SceneDesc`] and pixels leave
//! as bytes (a prepared scene can also go to bytes and come back,
//! [`PreparedScene::write_snapshot`], for a cache that lives elsewhere).
//! Start reading at [`PreparedScene::build`], then [`render_tile`] and the
//! generic [`shading::shade::shade`]; the hot loops are in [`kdtree`] and
//! [`geometry`].

// The layers, bottom to top: lanes, geometry, kdtree, scene, shading,
// render; each module uses only the layers below it.
pub mod geometry;
pub mod kdtree;
pub mod lanes;
pub mod render;
pub mod scene;
pub mod shading;

pub use geometry::TriangleTestKind;
pub use kdtree::{BuildOptions, BuildProgress, KdTree, TreeStats};
pub use render::{
    encode_mean, render_image, render_image_in, render_samples_in, render_tile, render_tile_aov, thread_pool,
    tile_misses_scene, trace_primary_image, trace_primary_tile, Accumulator, Aov, ForceWork, Image, PrimaryHit,
    RayCounters, RenderSettings, Rgb8, TileRect, TileScratch, TraceMode,
};
pub use scene::{
    BuildStats, Camera, CameraDesc, CameraError, Material, PointLight, PreparedScene, SceneDesc, SceneError,
    SceneFeatures, SnapshotError, Texture, TriangleDesc, NO_INDEX, SNAPSHOT_VERSION,
};
