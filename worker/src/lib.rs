//! `rtrt-worker`: the render node, and the single-machine `render` and
//! `bench` commands.
//!
//! The binary (`main.rs`) only parses arguments; each command is a library
//! function here so tests can call it. Start at [`render_cmd::run`] and
//! [`bench::run`]; the network node that serves a master is [`node::run`].

pub mod accuracy;
pub mod bench;
pub mod image_out;
pub mod image_size;
pub mod node;
pub mod pfm;
pub mod render_cmd;
pub mod rss;
pub mod scene_setup;
