//! `rtrt-core`: the tracer itself.
//!
//! A packet ray tracer after Wald, Slusallek, Benthin and Wagner, "Interactive
//! Rendering with Coherent Ray Tracing" (2001): triangles only, an SAH kd-tree
//! with 8-byte nodes, the projected barycentric triangle test, Phong shading
//! with point-light shadows, reflections and textures, rendered tile by tile.
//!
//! It deliberately does no I/O and knows nothing of files, sockets, async or
//! serialisation: scenes arrive as a [`SceneDesc`] and pixels leave as bytes.
//! Start reading at [`PreparedScene::build`] and [`render_tile`].

pub mod scene;

pub use scene::{CameraDesc, Material, PointLight, SceneDesc, SceneError, Texture, TriangleDesc, NO_INDEX};
