//! `rtrt-worker`: the render node, and the single-machine `render` command.
//!
//! The binary (`main.rs`) only parses arguments; each command is a library
//! function here so tests can call it. Start at [`render_cmd::run`]; the
//! network node that serves a master is [`node::run`]. The binary's `bench`
//! and `accuracy` subcommands are fronts to `rtrt-bench`, which holds the
//! measurement tools.

mod build_bar;
pub mod image_out;
pub mod node;
pub mod pfm;
pub mod render_cmd;
pub mod scene_setup;
pub mod tree_cache;
pub mod wire;

pub use rtrt_scenes::image_size;
