//! Scenes: as loaded, and as traced. The layer above the kd-tree.
//!
//! What it is: the hand-over format from the loaders ([`SceneDesc`] and its
//! parts, `desc.rs`), the camera and its primary rays (`camera.rs`), where each sample's ray
//! crosses its pixel (`sample.rs`), the
//! texel store with its mip chains (`texels.rs`), and [`PreparedScene`]
//! (`prepared.rs`): the triangle records, the tree and the shading data
//! apart, built once and only read afterwards; a prepared scene as bytes
//! and back, checked (`snapshot/`, for a tree cache: the scene's layout and
//! checks over a byte layer, `codec.rs`). What it is not: how a hit is
//! shaded or a tile traced; and no I/O (the loaders are `rtrt-scenes`).

pub mod camera;
mod desc;
pub mod prepared;
pub mod sample;
pub mod snapshot;
pub mod texels;

pub use camera::{Camera, CameraError};
pub use desc::{CameraDesc, Material, PointLight, SceneDesc, SceneError, Texture, TriangleDesc, NO_INDEX};
pub use prepared::{auto_camera, offset_scale, BuildStats, MaterialIndex, PreparedScene, SceneFeatures, ShadingData};
pub use snapshot::{SnapshotError, SNAPSHOT_VERSION};
pub use texels::PackedTexture;
