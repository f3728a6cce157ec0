//! `rtrt-worker` as a library: the render node that serves a master over TCP.
//!
//! Start reading at [`node::run`].

pub mod node;
