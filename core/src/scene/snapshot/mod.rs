//! A prepared scene as bytes and back: what a tree cache stores, so that a
//! scene built once starts again without loading or building.
//!
//! What it is: [`PreparedScene::write_snapshot`], which hands the scene's
//! arrays (triangle corners in leaf order, the tree, the shading data,
//! materials, packed textures, lights, camera, statistics) to a sink in
//! pieces of at most [`PIECE`] bytes, and [`PreparedScene::read_snapshot`],
//! which reads them back from a source in the same pieces and checks them.
//! All numbers are little-endian; each array is its length (`u64`), then
//! its elements as they lie in memory (32-bit words, or 16-bit words or
//! bytes for material numbers and texel codes), so arrays are read and
//! written in bulk. The paper's records are not stored: they are made of
//! the corners where a trace asks for them. What it is not: files, checksums or keys (the caller's,
//! who knows where the bytes live and whether they are whole).
//!
//! Reading never trusts the bytes: no array is allocated past the byte
//! budget the caller gives (the size of what it holds), and the result is
//! checked as a tree that traversal and shading may index without a panic
//! (children after their parent, leaves' item lists inside the item array,
//! items, materials, normals and textures inside theirs, depth below the
//! traversal stack, per-triangle arrays of one length, texture levels that
//! hold their texels). A source that is short or fails ends the read with
//! an error; nothing is half-made.

mod codec;

use crate::kdtree::{Aabb, KdNode, KdTree, TreeStats, MAX_NODES, MAX_STACK};
use crate::scene::desc::{CameraDesc, Material, PointLight, NO_INDEX};
use crate::scene::prepared::{
    offset_scale, shading_bytes, BuildStats, MaterialIndex, PreparedScene, SceneFeatures, ShadingData,
};
use crate::scene::texels::{Level, PackedTexture, Texels, MAX_LEVELS};
use codec::{bad, Reader, Writer};
pub use codec::{SnapshotError, PIECE};

/// The layout version of a snapshot: a reader refuses any other. Bump it
/// when the layout changes, or when the same scene would build into a
/// different tree or records.
pub const SNAPSHOT_VERSION: u32 = 4;

const MAGIC: &[u8; 8] = b"rtrtsnap";

impl PreparedScene {
    /// Hands the scene to `sink` as bytes, in pieces of at most [`PIECE`]
    /// bytes; [`PreparedScene::read_snapshot`] makes the same scene of them.
    /// The first error of the sink ends the write and is returned.
    pub fn write_snapshot<E>(&self, sink: &mut dyn FnMut(&[u8]) -> Result<(), E>) -> Result<(), E> {
        let mut w = Writer { buf: Vec::with_capacity(PIECE), sink };
        w.buf.extend_from_slice(MAGIC);
        w.u32(SNAPSHOT_VERSION)?;
        w.bytes(self.name.as_bytes())?;
        let c = &self.camera;
        w.vec3(c.eye)?;
        w.vec3(c.look_at)?;
        w.vec3(c.up)?;
        w.f32s(&[c.fov_y_deg])?;
        w.vec3(self.ambient)?;
        w.vec3(self.background)?;
        let f = &self.features;
        w.u32(
            [f.lights, f.textures, f.reflections, f.vertex_normals, f.specular]
                .iter()
                .enumerate()
                .fold(0, |m, (i, &b)| m | (b as u32) << i),
        )?;
        w.u64(self.lights.len() as u64)?;
        for l in &self.lights {
            w.vec3(l.position)?;
            w.vec3(l.intensity)?;
        }
        w.u64(self.materials.len() as u64)?;
        for m in &self.materials {
            w.bytes(m.name.as_bytes())?;
            w.vec3(m.ambient)?;
            w.vec3(m.diffuse)?;
            w.vec3(m.specular)?;
            w.f32s(&[m.shininess, m.reflectivity])?;
            w.u32(m.diffuse_texture.unwrap_or(NO_INDEX))?;
        }
        w.u64(self.textures.len() as u64)?;
        for t in &self.textures {
            w.bytes(t.name.as_bytes())?;
            w.u32(t.width)?;
            w.u32(t.height)?;
            w.u64(t.levels.len() as u64)?;
            for l in &t.levels {
                w.u32(l.width)?;
                w.u32(l.height)?;
                match &l.texels {
                    Texels::Table { values, codes } => {
                        w.u32(0)?;
                        w.f32s(values.as_slice())?;
                        w.array(codes)?;
                    }
                    Texels::Full(texels) => {
                        w.u32(1)?;
                        w.array(texels)?;
                    }
                }
            }
        }
        let sh = &self.shading;
        w.array(&sh.corners)?;
        w.array(&sh.normals)?;
        w.array(&sh.tri_normals)?;
        w.array(&sh.texcoords)?;
        w.array(&sh.tri_texcoords)?;
        match &sh.tri_material {
            MaterialIndex::U8(v) => {
                w.u32(1)?;
                w.array(v)?;
            }
            MaterialIndex::U16(v) => {
                w.u32(2)?;
                w.array(v)?;
            }
            MaterialIndex::U32(v) => {
                w.u32(4)?;
                w.array(v)?;
            }
        }
        w.array(&sh.source_index)?;
        let tree = &self.tree;
        w.array(&tree.nodes)?;
        w.array(&tree.items)?;
        w.vec3(tree.bounds.min)?;
        w.vec3(tree.bounds.max)?;
        let t = &tree.stats;
        for n in [t.nodes, t.leaves, t.empty_leaves, t.item_refs] {
            w.u64(n as u64)?;
        }
        w.u32(t.max_depth)?;
        for x in [t.avg_depth, t.avg_leaf_tris, t.sah_cost, t.build_ms] {
            w.f64(x)?;
        }
        let s = &self.stats;
        for n in [s.input_triangles, s.triangles, s.degenerate_dropped] {
            w.u64(n as u64)?;
        }
        w.f64(s.prepare_ms)?;
        w.buf.extend_from_slice(MAGIC);
        w.flush()
    }

    /// The scene [`PreparedScene::write_snapshot`] wrote, read from
    /// `source`, which fills each slice it is given with the next bytes (at
    /// most [`PIECE`] at a time) or says why it cannot. Arrays are read
    /// straight into their memory. `digest` is shown every byte read, once
    /// and in order (a checksum's place): for a long array on a thread of
    /// its own, a piece while the next is read. `budget` is the number of
    /// bytes the source holds: no array is allocated past it, and a
    /// snapshot that does not end exactly there is refused. The scene is
    /// checked (see the module's text) before it is returned.
    pub fn read_snapshot(
        source: &mut dyn FnMut(&mut [u8]) -> Result<(), String>,
        digest: &mut (dyn FnMut(&[u8]) + Send),
        budget: u64,
    ) -> Result<PreparedScene, SnapshotError> {
        let mut r = Reader { buf: Vec::with_capacity(PIECE), budget, source, digest };
        if r.take(8)? != MAGIC.as_slice() {
            return bad("not a scene snapshot");
        }
        let version = r.u32()?;
        if version != SNAPSHOT_VERSION {
            return bad(format!("snapshot version {version}, this program reads {SNAPSHOT_VERSION}"));
        }
        let name = r.string()?;
        let camera = CameraDesc { eye: r.vec3()?, look_at: r.vec3()?, up: r.vec3()?, fov_y_deg: r.f32()? };
        let (ambient, background) = (r.vec3()?, r.vec3()?);
        let bits = r.u32()?;
        let bit = |i: u32| bits >> i & 1 != 0;
        let features = SceneFeatures {
            lights: bit(0),
            textures: bit(1),
            reflections: bit(2),
            vertex_normals: bit(3),
            specular: bit(4),
        };
        let n = r.count(24)?;
        let mut lights = Vec::with_capacity(n);
        for _ in 0..n {
            lights.push(PointLight { position: r.vec3()?, intensity: r.vec3()? });
        }
        let n = r.count(52)?;
        let mut materials = Vec::with_capacity(n);
        for _ in 0..n {
            let name = r.string()?;
            let (ambient, diffuse, specular) = (r.vec3()?, r.vec3()?, r.vec3()?);
            let (shininess, reflectivity) = (r.f32()?, r.f32()?);
            let t = r.u32()?;
            let diffuse_texture = (t != NO_INDEX).then_some(t);
            materials.push(Material { name, ambient, diffuse, specular, shininess, reflectivity, diffuse_texture });
        }
        let n = r.count(24)?;
        let mut textures = Vec::with_capacity(n);
        for _ in 0..n {
            let name = r.string()?;
            let (width, height) = (r.u32()?, r.u32()?);
            let n_levels = r.usize()?;
            if !(1..=MAX_LEVELS).contains(&n_levels) {
                return bad("a texture has no or too many mip levels");
            }
            let mut levels = Vec::with_capacity(n_levels);
            for _ in 0..n_levels {
                let (width, height) = (r.u32()?, r.u32()?);
                let texels = match r.u32()? {
                    0 => {
                        let mut values = Box::new([0.0f32; 256]);
                        for v in values.iter_mut() {
                            *v = r.f32()?;
                        }
                        Texels::Table { values, codes: r.array()? }
                    }
                    1 => Texels::Full(r.array()?),
                    _ => return bad("a texture level of no known kind"),
                };
                levels.push(Level { width, height, texels });
            }
            textures.push(PackedTexture { name, width, height, levels });
        }
        let (corners, normals, tri_normals) = (r.array()?, r.array()?, r.array()?);
        let (texcoords, tri_texcoords) = (r.array()?, r.array()?);
        let tri_material = match r.u32()? {
            1 => MaterialIndex::U8(r.array()?),
            2 => MaterialIndex::U16(r.array()?),
            4 => MaterialIndex::U32(r.array()?),
            _ => return bad("material numbers of no known width"),
        };
        let shading = ShadingData {
            corners,
            normals,
            tri_normals,
            texcoords,
            tri_texcoords,
            tri_material,
            source_index: r.array()?,
        };
        let nodes: Vec<KdNode> = r.array()?;
        let items: Vec<u32> = r.array()?;
        let bounds = Aabb { min: r.vec3()?, max: r.vec3()? };
        let t = TreeStats {
            nodes: r.usize()?,
            leaves: r.usize()?,
            empty_leaves: r.usize()?,
            item_refs: r.usize()?,
            max_depth: r.u32()?,
            avg_depth: r.f64()?,
            avg_leaf_tris: r.f64()?,
            sah_cost: r.f64()?,
            build_ms: r.f64()?,
            memory_bytes: KdTree::arrays_bytes(&nodes, &items),
        };
        let mut stats = BuildStats {
            input_triangles: r.usize()?,
            triangles: r.usize()?,
            degenerate_dropped: r.usize()?,
            prepare_ms: r.f64()?,
            ..BuildStats::default()
        };
        if r.take(8)? != MAGIC.as_slice() || r.budget != 0 {
            return bad("the snapshot does not end where it should");
        }
        let tree = KdTree { nodes, items, bounds, stats: t };
        check(&shading, &tree, &materials, &textures, &lights, &features)?;
        stats.tree = tree.stats.clone();
        stats.shading_bytes = shading_bytes(&shading, &textures);
        if stats.triangles != shading.corners.len() {
            return bad("the statistics do not match the triangles");
        }
        let offset_scale = offset_scale(&tree);
        Ok(PreparedScene {
            accel: Default::default(),
            tree,
            shading,
            materials,
            textures,
            lights,
            ambient,
            background,
            features,
            camera,
            name,
            offset_scale,
            stats,
        })
    }
}

/// Whether the read scene is one traversal and shading can index without a panic.
fn check(
    sh: &ShadingData,
    tree: &KdTree,
    materials: &[Material],
    textures: &[PackedTexture],
    lights: &[PointLight],
    f: &SceneFeatures,
) -> Result<(), SnapshotError> {
    let n = sh.corners.len();
    if n == 0 {
        return bad("no triangles");
    }
    let per_tri = [sh.tri_material.len()];
    let optional = [
        (sh.tri_normals.len(), f.vertex_normals),
        (sh.tri_texcoords.len(), f.textures),
        (sh.source_index.len(), !sh.source_index.is_empty()),
    ];
    if per_tri.iter().any(|&l| l != n) || optional.iter().any(|&(l, used)| l != if used { n } else { 0 }) {
        return bad("the per-triangle arrays differ in length");
    }
    if f.lights == lights.is_empty() {
        return bad("the features do not match the lights");
    }
    // The per-triangle checks run beside the tree's.
    let (per_triangle, tree_ok) = rayon::join(|| check_triangles(sh, materials.len()), || check_tree(tree, n));
    per_triangle?;
    tree_ok?;
    if materials.iter().any(|m| m.diffuse_texture.is_some_and(|t| t as usize >= textures.len())) {
        return bad("a material's texture is out of range");
    }
    for t in textures {
        let whole =
            |l: &Level| l.width >= 1 && l.height >= 1 && l.texels.len() as u64 == l.width as u64 * l.height as u64;
        let first = &t.levels[0];
        let black = t.levels.len() == 1 && first.texels.len() == 0;
        if (first.width, first.height) != (t.width, t.height) || !(black || t.levels.iter().all(whole)) {
            return bad("a texture level does not hold its texels");
        }
    }
    Ok(())
}

/// Whether every triangle's material and normals are in range. (Corners
/// can be any numbers: a degenerate one gives a record that no ray hits.)
fn check_triangles(sh: &ShadingData, materials: usize) -> Result<(), SnapshotError> {
    use rayon::prelude::*;
    if sh.tri_material.max().is_some_and(|m| m >= materials) {
        return bad("a triangle's material is out of range");
    }
    let normal_ok = |t: &[u32; 3]| *t == [NO_INDEX; 3] || t.iter().all(|&k| (k as usize) < sh.normals.len());
    if !sh.tri_normals.par_iter().all(normal_ok) {
        return bad("a triangle's normal is out of range");
    }
    let texcoord_ok = |t: &[u32; 3]| *t == [NO_INDEX; 3] || t.iter().all(|&k| (k as usize) < sh.texcoords.len());
    if !sh.tri_texcoords.par_iter().all(texcoord_ok) {
        return bad("a triangle's texture coordinate is out of range");
    }
    Ok(())
}

/// Whether the tree over `n` triangles can be walked without a panic.
fn check_tree(tree: &KdTree, n: usize) -> Result<(), SnapshotError> {
    let (nodes, items) = (&tree.nodes, &tree.items);
    if nodes.is_empty() || nodes.len() > MAX_NODES || items.iter().any(|&i| i as usize >= n) {
        return bad("the tree's nodes or items are out of range");
    }
    // Children come after their parent, so one pass in order sees every
    // parent before its children: depths are known when they are needed.
    let mut depth = vec![0u8; nodes.len()];
    for (i, node) in nodes.iter().enumerate() {
        if node.is_leaf() {
            let (o, c) = (node.items_offset(), node.items_count());
            let end = if node.is_run() { n } else { items.len() };
            if o.checked_add(c).is_none_or(|e| e > end) {
                return bad("a leaf's items are out of range");
            }
            continue;
        }
        let first = node.first_child();
        if first <= i || first + 1 >= nodes.len() || depth[i] as usize + 1 >= MAX_STACK {
            return bad("an interior node's children are out of order or too deep");
        }
        for k in 0..2 {
            let child = nodes[first + k];
            if node.child_is_empty(k) && !(child.is_leaf() && child.items_count() == 0) {
                return bad("an interior node flags a child empty that is not");
            }
            depth[first + k] = depth[first + k].max(depth[i] + 1);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
