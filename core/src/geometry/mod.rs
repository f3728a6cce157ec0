//! Geometry: rays against single triangles. The layer above the lanes.
//!
//! What it is: the per-triangle intersection records and the two tests that
//! read them (the paper's projected barycentric test on [`TriAccel`], the
//! watertight test on [`WatertightTri`]), both behind [`TriangleTest`], over
//! a [`TriangleStore`]; and where a secondary ray starts off a surface
//! ([`offset_origin`]). What it is not: any idea of a tree, a scene or a
//! material. A test sees only its records, so the kd-tree, brute force and
//! the renderer share it.

mod offset;
mod triangle;
mod watertight;

pub(crate) use offset::offset_lanes;
pub use offset::{offset_origin, offset_origin_scaled};
pub use triangle::{
    intersect, BaryRay, Barycentric, TriAccel, TriHit, TriangleStore, TriangleTest, TriangleTestKind, WatertightTri,
    MOD3,
};
pub use watertight::{brute_force_intersect, Watertight, WatertightRay};
