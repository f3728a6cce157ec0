//! `rtrt-master`: the display host of the render cluster.
//!
//! Start reading at [`run`] (in a later commit) and [`queue::TileQueue`].

pub mod assembler;
pub mod camera_path;
pub mod queue;
pub mod stats;
