//! Rendering: tiles and images of a prepared scene. The top layer.
//!
//! What it is: the trace modes and settings (`mode.rs`, `settings.rs`), the
//! tracers shading runs on (`tracer.rs`), the packet and large-packet
//! kernels (`packets.rs`, `large.rs`), the running mean of samples
//! (`accumulate.rs`), the public per-tile entry points with
//! the `#[target_feature]` ones and the one dispatch among them
//! (`kernels.rs`), the tile's types and its frustum culling (`tile.rs`), and
//! whole images (`image.rs`). What it is not: threads beyond a rayon pool,
//! files or the network.
//!
//! [`render_tile`] maps (scene, camera, settings, tile rectangle) to sRGB8
//! pixels. A pixel depends only on those inputs, never on the thread, the
//! tile order or the trace mode, so tiles from different workers fit together
//! bit for bit. [`render_image`] renders all tiles on a thread pool.

mod accumulate;
mod image;
mod kernels;
mod large;
mod mode;
mod packets;
mod settings;
mod tile;
mod tracer;

pub use accumulate::{encode_mean, Accumulator};
pub use image::{render_image, render_image_in, render_samples_in, thread_pool, trace_primary_image, Image};
pub use kernels::{render_tile, render_tile_aov, trace_primary_tile};
pub use mode::TraceMode;
pub use settings::{ForceWork, RenderSettings};
pub use tile::{tile_misses_scene, Aov, PrimaryHit, Rgb8, TileRect};
pub use tracer::{PacketTracer, RayCounters, TileScratch};
