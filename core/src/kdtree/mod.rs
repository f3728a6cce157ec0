//! The kd-tree: 8-byte nodes, SAH build, single-ray traversal.

mod aabb;
mod build;
pub mod large;
mod node;
mod order;
pub mod packet;
pub mod traverse;

pub use aabb::Aabb;
pub use build::{build, BuildError, BuildOptions, KdTree, TreeStats};
pub use large::Frustum;
pub use node::{KdNode, MAX_NODES};
pub use order::permute;
pub use packet::{OctantGroups, PacketHit, PacketMailbox};
pub use traverse::{Mailbox, MAX_STACK};
