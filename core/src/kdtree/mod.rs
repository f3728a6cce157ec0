//! The kd-tree: the acceleration layer, above geometry.
//!
//! What it is: 8-byte nodes (`node.rs`), the SAH build (`build/`, with the
//! leaf-order triangle numbering of `order.rs` and the progress counter of
//! `progress.rs`), and the walks that find a
//! ray's nearest hit or any blocker: single rays (`traverse.rs`), packets of
//! one direction octant (`packet.rs`) and large packets under one frustum
//! (`large.rs`), each generic over the lane type and the triangle test. What
//! it is not: shading, cameras or scenes; the walks see a tree and the
//! triangle records, nothing else.

mod aabb;
mod build;
pub mod large;
mod node;
mod order;
pub mod packet;
mod progress;
pub mod traverse;

pub use aabb::Aabb;
pub use build::{build, build_with_progress, BuildError, BuildOptions, KdTree, TreeStats};
pub use large::Frustum;
pub use node::{KdNode, MAX_NODES};
pub use order::{Cycles, LeafPrims};
pub use packet::{OctantGroups, PacketHit, PacketMailbox};
pub use progress::BuildProgress;
pub use traverse::{Mailbox, MAX_STACK};
