//! Shading: what a hit looks like. The layer above the scene.
//!
//! What it is: Phong shading with point-light shadows and mirror
//! reflections, generic over the lane width and over a [`shade::RayTracer`]
//! (`shade.rs`); texture sampling at lane width with mip levels
//! (`texture.rs`); the sRGB encoding every path stores through (`srgb.rs`);
//! the one mechanism that compiles shading once per combination of the
//! scene's flags (`specialise.rs`). What it is not: how rays are traversed
//! or grouped into packets (the renderer hands shading a tracer), nor which
//! instruction set runs it.

pub mod shade;
mod specialise;
pub mod srgb;
pub mod texture;

pub use specialise::{ShadeFlags, Specialised};
