//! `rtrt-bench`: the tools that measure the tracer, apart from the render
//! node.
//!
//! [`measures`] times the paper's measures on one scene (primary, shadow and
//! incoherent rays, shaded frames, what each shading specialisation saves,
//! memory) and, with [`measures::peer`], runs as a tracer of the peer
//! harness. [`accuracy`] measures each triangle test's error against
//! [`reference`], a double-precision tracer of the same scene. [`batch`]
//! traces rays made by the caller (shadow and incoherent rays made before
//! timing). [`fuzz`] feeds the decoders of peer data and scene files
//! generated and mutated inputs. [`cli`] holds the command lines, which the `rtrt-bench` binary
//! and the `rtrt-worker bench` and `accuracy` fronts share.
//!
//! Nothing here is on the render path: the node and the master never call it.

pub mod accuracy;
pub mod batch;
pub mod cli;
pub mod fuzz;
pub mod measures;
pub mod reference;
pub mod rss;
