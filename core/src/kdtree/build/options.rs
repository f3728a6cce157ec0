//! The build's cost model and limits: what a caller may choose. Nothing
//! here builds; every stage of the build reads these through its context.

/// Cost-model constants and limits of the build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildOptions {
    /// Cost of one traversal step (Wald and Havran's K_T).
    pub traversal_cost: f32,
    /// Cost of one triangle test (K_I).
    pub intersect_cost: f32,
    /// Factor (< 1) on the cost of a split that cuts off empty space.
    pub empty_bonus: f32,
    /// Depth limit; `None` = `8 + 1.3 log2 N` (a guard, not the rule).
    pub max_depth: Option<u32>,
    /// Nodes with at least this many triangle references choose their plane
    /// among binned candidates (the bin boundaries and the planes that cut
    /// off empty space); smaller ones by the exact event sweep, which also
    /// decides every leaf. `usize::MAX`: the exact sweep everywhere.
    pub binned_min_tris: usize,
    /// Build subtrees on all rayon threads.
    pub parallel: bool,
    /// Number the triangles in the order the leaves reference them
    /// ([`KdTree::renumber_by_leaves`](crate::KdTree::renumber_by_leaves), applied by
    /// [`crate::PreparedScene::build_with`]).
    pub leaf_order: bool,
    /// Keep each triangle's index in the source
    /// ([`crate::scene::ShadingData::source_index`], 4 bytes per triangle), for
    /// comparing hits with other tracers; nothing that renders reads it.
    pub source_index: bool,
}

impl Default for BuildOptions {
    /// K_T = 45, K_I = 20: three times Wald and Havran's traversal cost (15,
    /// tuned for single rays), because a 16-lane packet's traversal step is
    /// dearer against its 16-lane triangle test, and a shaded frame's shadow
    /// rays, which start inside the model and walk out of it, pay for every
    /// level of a deep tree (BENCHMARKS.md, "SAH cost constants").
    fn default() -> Self {
        BuildOptions {
            traversal_cost: 45.0,
            intersect_cost: 20.0,
            empty_bonus: 0.8,
            max_depth: None,
            binned_min_tris: 4096,
            parallel: true,
            leaf_order: true,
            source_index: false,
        }
    }
}
