//! A prepared scene as bytes and back: what a tree cache stores, so that a
//! scene built once starts again without loading or building.
//!
//! What it is: [`PreparedScene::write_snapshot`], which hands the scene's
//! arrays (triangle records in leaf order, the tree, the shading data,
//! materials, packed textures, lights, camera, statistics) to a sink in
//! pieces of at most [`PIECE`] bytes, and [`PreparedScene::read_snapshot`],
//! which reads them back from a source in the same pieces and checks them.
//! All numbers are little-endian; each array is its length (`u64`), then
//! its elements. What it is not: files, checksums or keys (the caller's,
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

use super::desc::{CameraDesc, Material, PointLight, NO_INDEX};
use super::prepared::{offset_scale, shading_bytes, BuildStats, PreparedScene, SceneFeatures, ShadingData};
use super::texels::{Level, PackedTexture, Texels, MAX_LEVELS};
use crate::geometry::{TriAccel, WatertightTri};
use crate::kdtree::{Aabb, KdNode, KdTree, TreeStats, MAX_NODES, MAX_STACK};
use glam::{Vec2, Vec3};

/// The layout version of a snapshot: a reader refuses any other. Bump it
/// when the layout changes, or when the same scene would build into a
/// different tree or records.
pub const SNAPSHOT_VERSION: u32 = 1;

/// The largest piece handed to a sink or asked of a source, in bytes.
pub const PIECE: usize = 1 << 20;

const MAGIC: &[u8; 8] = b"rtrtsnap";

/// Why bytes are not a snapshot: the source failed or ended early, or what
/// it gave is not a sound scene.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SnapshotError(pub String);

impl std::fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SnapshotError {}

fn bad<T>(what: impl Into<String>) -> Result<T, SnapshotError> {
    Err(SnapshotError(what.into()))
}

/// A fixed-size element of an array, written as little-endian words.
trait Plain: Sized {
    const BYTES: usize;
    fn put(&self, out: &mut Vec<u8>);
    fn get(b: &[u8]) -> Self;
}

#[inline(always)]
fn word(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]])
}

#[inline(always)]
fn real(b: &[u8], i: usize) -> f32 {
    f32::from_bits(word(b, i))
}

fn put_words(out: &mut Vec<u8>, words: &[u32]) {
    for w in words {
        out.extend_from_slice(&w.to_le_bytes());
    }
}

impl Plain for u32 {
    const BYTES: usize = 4;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn get(b: &[u8]) -> Self {
        word(b, 0)
    }
}

impl Plain for [u8; 4] {
    const BYTES: usize = 4;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(self);
    }
    fn get(b: &[u8]) -> Self {
        [b[0], b[1], b[2], b[3]]
    }
}

impl Plain for [u32; 3] {
    const BYTES: usize = 12;
    fn put(&self, out: &mut Vec<u8>) {
        put_words(out, self);
    }
    fn get(b: &[u8]) -> Self {
        [word(b, 0), word(b, 1), word(b, 2)]
    }
}

impl Plain for [f32; 3] {
    const BYTES: usize = 12;
    fn put(&self, out: &mut Vec<u8>) {
        put_words(out, &self.map(f32::to_bits));
    }
    fn get(b: &[u8]) -> Self {
        [real(b, 0), real(b, 1), real(b, 2)]
    }
}

impl Plain for Vec3 {
    const BYTES: usize = 12;
    fn put(&self, out: &mut Vec<u8>) {
        self.to_array().put(out);
    }
    fn get(b: &[u8]) -> Self {
        Vec3::from(<[f32; 3]>::get(b))
    }
}

impl Plain for [Vec2; 3] {
    const BYTES: usize = 24;
    fn put(&self, out: &mut Vec<u8>) {
        for v in self {
            put_words(out, &[v.x.to_bits(), v.y.to_bits()]);
        }
    }
    fn get(b: &[u8]) -> Self {
        std::array::from_fn(|k| Vec2::new(real(b, 2 * k), real(b, 2 * k + 1)))
    }
}

impl Plain for WatertightTri {
    const BYTES: usize = 36;
    fn put(&self, out: &mut Vec<u8>) {
        for v in [self.a, self.b, self.c] {
            v.put(out);
        }
    }
    fn get(b: &[u8]) -> Self {
        WatertightTri { a: Vec3::get(b), b: Vec3::get(&b[12..]), c: Vec3::get(&b[24..]) }
    }
}

impl Plain for TriAccel {
    const BYTES: usize = 48;
    fn put(&self, out: &mut Vec<u8>) {
        let t = self;
        let f = f32::to_bits;
        put_words(
            out,
            &[
                f(t.n_u),
                f(t.n_v),
                f(t.n_d),
                t.k,
                f(t.b_nu),
                f(t.b_nv),
                f(t.b_d),
                t.pad0,
                f(t.c_nu),
                f(t.c_nv),
                f(t.c_d),
                t.pad1,
            ],
        );
    }
    fn get(b: &[u8]) -> Self {
        TriAccel {
            n_u: real(b, 0),
            n_v: real(b, 1),
            n_d: real(b, 2),
            k: word(b, 3),
            b_nu: real(b, 4),
            b_nv: real(b, 5),
            b_d: real(b, 6),
            pad0: word(b, 7),
            c_nu: real(b, 8),
            c_nv: real(b, 9),
            c_d: real(b, 10),
            pad1: word(b, 11),
        }
    }
}

impl Plain for KdNode {
    const BYTES: usize = 8;
    fn put(&self, out: &mut Vec<u8>) {
        put_words(out, &self.to_raw());
    }
    fn get(b: &[u8]) -> Self {
        KdNode::from_raw([word(b, 0), word(b, 1)])
    }
}

/// Collects small writes and hands them to the sink in pieces.
struct Writer<'a, E> {
    buf: Vec<u8>,
    sink: &'a mut dyn FnMut(&[u8]) -> Result<(), E>,
}

impl<E> Writer<'_, E> {
    fn flush_if_full(&mut self) -> Result<(), E> {
        if self.buf.len() >= PIECE - 256 {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), E> {
        if !self.buf.is_empty() {
            (self.sink)(&self.buf)?;
            self.buf.clear();
        }
        Ok(())
    }

    fn u32(&mut self, v: u32) -> Result<(), E> {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self.flush_if_full()
    }

    fn u64(&mut self, v: u64) -> Result<(), E> {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self.flush_if_full()
    }

    fn f32s(&mut self, v: &[f32]) -> Result<(), E> {
        for x in v {
            self.u32(x.to_bits())?;
        }
        Ok(())
    }

    fn f64(&mut self, v: f64) -> Result<(), E> {
        self.u64(v.to_bits())
    }

    fn vec3(&mut self, v: Vec3) -> Result<(), E> {
        self.f32s(&v.to_array())
    }

    fn bytes(&mut self, b: &[u8]) -> Result<(), E> {
        self.u64(b.len() as u64)?;
        for c in b.chunks(PIECE / 2) {
            self.buf.extend_from_slice(c);
            self.flush_if_full()?;
        }
        Ok(())
    }

    fn array<T: Plain>(&mut self, v: &[T]) -> Result<(), E> {
        self.u64(v.len() as u64)?;
        for x in v {
            x.put(&mut self.buf);
            self.flush_if_full()?;
        }
        Ok(())
    }
}

/// Pulls pieces from the source and keeps count of the budget.
struct Reader<'a> {
    buf: Vec<u8>,
    budget: u64,
    source: &'a mut dyn FnMut(&mut [u8]) -> Result<(), String>,
}

impl Reader<'_> {
    /// The next `n` bytes (at most [`PIECE`]), in `self.buf`.
    fn take(&mut self, n: usize) -> Result<&[u8], SnapshotError> {
        debug_assert!(n <= PIECE);
        if n as u64 > self.budget {
            return bad("the snapshot ends early");
        }
        self.budget -= n as u64;
        self.buf.resize(n, 0);
        (self.source)(&mut self.buf).map_err(SnapshotError)?;
        Ok(&self.buf)
    }

    fn u32(&mut self) -> Result<u32, SnapshotError> {
        self.take(4).map(|b| word(b, 0))
    }

    fn u64(&mut self) -> Result<u64, SnapshotError> {
        let b = self.take(8)?;
        Ok(u64::from_le_bytes(b[..8].try_into().expect("eight bytes")))
    }

    fn f32(&mut self) -> Result<f32, SnapshotError> {
        self.u32().map(f32::from_bits)
    }

    fn f64(&mut self) -> Result<f64, SnapshotError> {
        self.u64().map(f64::from_bits)
    }

    fn vec3(&mut self) -> Result<Vec3, SnapshotError> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }

    fn usize(&mut self) -> Result<usize, SnapshotError> {
        usize::try_from(self.u64()?).or_else(|_| bad("a count does not fit this machine"))
    }

    /// A count of elements of `size` bytes each, checked against the budget
    /// before anything is allocated for them.
    fn count(&mut self, size: usize) -> Result<usize, SnapshotError> {
        let n = self.u64()?;
        if n.checked_mul(size as u64).is_none_or(|b| b > self.budget) {
            return bad("an array is longer than the snapshot");
        }
        Ok(n as usize)
    }

    fn string(&mut self) -> Result<String, SnapshotError> {
        let n = self.count(1)?;
        let mut s = Vec::with_capacity(n);
        while s.len() < n {
            let k = (n - s.len()).min(PIECE);
            s.extend_from_slice(self.take(k)?);
        }
        String::from_utf8(s).or_else(|_| bad("a name is not UTF-8"))
    }

    fn array<T: Plain>(&mut self) -> Result<Vec<T>, SnapshotError> {
        let n = self.count(T::BYTES)?;
        let mut v = Vec::with_capacity(n);
        let per_piece = PIECE / T::BYTES;
        while v.len() < n {
            let k = (n - v.len()).min(per_piece);
            let b = self.take(k * T::BYTES)?;
            v.extend(b.chunks_exact(T::BYTES).map(T::get));
        }
        Ok(v)
    }
}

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
        w.array(&self.tris)?;
        w.array(&sh.corners)?;
        w.array(&sh.normals)?;
        w.array(&sh.tri_normals)?;
        w.array(&sh.tri_uv)?;
        w.array(&sh.tri_material)?;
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
    /// most [`PIECE`] at a time) or says why it cannot. `budget` is the
    /// number of bytes the source holds: no array is allocated past it,
    /// and a snapshot that does not end exactly there is refused. The scene
    /// is checked (see the module's text) before it is returned.
    pub fn read_snapshot(
        source: &mut dyn FnMut(&mut [u8]) -> Result<(), String>,
        budget: u64,
    ) -> Result<PreparedScene, SnapshotError> {
        let mut r = Reader { buf: Vec::with_capacity(PIECE), budget, source };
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
        let tris: Vec<TriAccel> = r.array()?;
        let shading = ShadingData {
            corners: r.array()?,
            normals: r.array()?,
            tri_normals: r.array()?,
            tri_uv: r.array()?,
            tri_material: r.array()?,
            source_index: r.array()?,
        };
        let nodes: Vec<KdNode> = r.array()?;
        let items: Vec<u32> = r.array()?;
        let bounds = Aabb { min: r.vec3()?, max: r.vec3()? };
        let mut t = TreeStats {
            nodes: r.usize()?,
            leaves: r.usize()?,
            empty_leaves: r.usize()?,
            item_refs: r.usize()?,
            max_depth: r.u32()?,
            avg_depth: r.f64()?,
            avg_leaf_tris: r.f64()?,
            sah_cost: r.f64()?,
            build_ms: r.f64()?,
            memory_bytes: 0,
        };
        t.memory_bytes = std::mem::size_of_val(nodes.as_slice()) + std::mem::size_of_val(items.as_slice());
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
        check(&tris, &shading, &tree, &materials, &textures, &lights, &features)?;
        stats.tree = tree.stats.clone();
        stats.triaccel_bytes = std::mem::size_of_val(tris.as_slice());
        stats.shading_bytes = shading_bytes(&shading, &textures);
        if stats.triangles != tris.len() {
            return bad("the statistics do not match the triangles");
        }
        let offset_scale = offset_scale(&tree);
        Ok(PreparedScene {
            tris,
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
    tris: &[TriAccel],
    sh: &ShadingData,
    tree: &KdTree,
    materials: &[Material],
    textures: &[PackedTexture],
    lights: &[PointLight],
    f: &SceneFeatures,
) -> Result<(), SnapshotError> {
    let n = tris.len();
    if n == 0 {
        return bad("no triangles");
    }
    let per_tri = [sh.corners.len(), sh.tri_material.len(), sh.source_index.len()];
    let optional = [(sh.tri_normals.len(), f.vertex_normals), (sh.tri_uv.len(), f.textures)];
    if per_tri.iter().any(|&l| l != n) || optional.iter().any(|&(l, used)| l != if used { n } else { 0 }) {
        return bad("the per-triangle arrays differ in length");
    }
    if f.lights == lights.is_empty() {
        return bad("the features do not match the lights");
    }
    if tris.iter().any(|t| t.k > 2) {
        return bad("a triangle record has no projection axis");
    }
    if sh.tri_material.iter().any(|&m| m as usize >= materials.len()) {
        return bad("a triangle's material is out of range");
    }
    let normal_ok = |t: &[u32; 3]| *t == [NO_INDEX; 3] || t.iter().all(|&k| (k as usize) < sh.normals.len());
    if !sh.tri_normals.iter().all(normal_ok) {
        return bad("a triangle's normal is out of range");
    }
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
            if o.checked_add(c).is_none_or(|end| end > items.len()) {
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
mod tests {
    use super::*;
    use crate::scene::{SceneDesc, Texture, TriangleDesc};

    fn scene() -> PreparedScene {
        let mut d = SceneDesc { name: "t".into(), ..Default::default() };
        let mut seed = 7u32;
        let mut rnd = || {
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            (seed >> 8) as f32 / (1 << 24) as f32
        };
        for i in 0..300u32 {
            let c = Vec3::new(rnd(), rnd(), rnd()) * 10.0;
            for _ in 0..3 {
                d.positions.push(c + Vec3::new(rnd(), rnd(), rnd()));
                d.texcoords.push(Vec2::new(rnd(), rnd()));
                d.normals.push(Vec3::new(rnd(), rnd(), 1.0));
            }
            let k = [3 * i, 3 * i + 1, 3 * i + 2];
            d.triangles.push(TriangleDesc { positions: k, normals: k, texcoords: k, material: i % 2 });
        }
        d.materials = vec![
            Material::default(),
            Material { name: "tex".into(), diffuse_texture: Some(0), reflectivity: 0.5, ..Material::default() },
        ];
        let texels = (0..12).map(|i| [i as f32 / 12.0, 0.5, 1.0]).collect();
        d.textures = vec![Texture { name: "checker".into(), width: 4, height: 3, texels }];
        d.lights = vec![PointLight { position: Vec3::splat(20.0), intensity: Vec3::ONE }];
        d.camera = Some(CameraDesc { eye: Vec3::splat(-5.0), look_at: Vec3::ZERO, up: Vec3::Y, fov_y_deg: 50.0 });
        PreparedScene::build(d).unwrap()
    }

    fn bytes(s: &PreparedScene) -> Vec<u8> {
        let mut out = Vec::new();
        s.write_snapshot(&mut |b: &[u8]| -> Result<(), ()> {
            assert!(b.len() <= PIECE);
            out.extend_from_slice(b);
            Ok(())
        })
        .unwrap();
        out
    }

    fn read(b: &[u8]) -> Result<PreparedScene, SnapshotError> {
        let mut at = 0;
        PreparedScene::read_snapshot(
            &mut |out: &mut [u8]| {
                let piece = b.get(at..at + out.len()).ok_or("short")?;
                out.copy_from_slice(piece);
                at += out.len();
                Ok(())
            },
            b.len() as u64,
        )
    }

    #[test]
    fn a_snapshot_reads_back_as_the_same_scene() {
        let s = scene();
        let b = bytes(&s);
        let r = read(&b).unwrap();
        assert_eq!(r.tris, s.tris);
        assert_eq!(r.tree.nodes, s.tree.nodes);
        assert_eq!(r.tree.items, s.tree.items);
        assert_eq!(r.tree.bounds, s.tree.bounds);
        assert_eq!(r.shading.corners, s.shading.corners);
        assert_eq!(r.shading.normals, s.shading.normals);
        assert_eq!(r.shading.tri_normals, s.shading.tri_normals);
        let uv_bits = |s: &PreparedScene| {
            s.shading.tri_uv.iter().flatten().map(|v| [v.x.to_bits(), v.y.to_bits()]).collect::<Vec<_>>()
        };
        assert!(uv_bits(&r) == uv_bits(&s), "texcoords differ");
        assert_eq!(r.shading.tri_material, s.shading.tri_material);
        assert_eq!(r.shading.source_index, s.shading.source_index);
        assert_eq!(r.materials, s.materials);
        assert_eq!((&r.lights, r.ambient, r.background, r.features), (&s.lights, s.ambient, s.background, s.features));
        assert_eq!((r.camera, r.name.as_str(), r.offset_scale), (s.camera, s.name.as_str(), s.offset_scale));
        assert_eq!(r.stats(), s.stats());
        assert_eq!(r.textures.len(), 1);
        assert_eq!(r.textures[0].levels(), s.textures[0].levels());
        assert!((0..12).all(|i| r.textures[0].texel(i) == s.textures[0].texel(i)));
        assert_eq!(bytes(&r), b, "a read snapshot writes the same bytes");
    }

    #[test]
    fn truncated_or_altered_snapshots_are_refused_without_a_panic() {
        let b = bytes(&scene());
        for cut in [0, 1, 8, 12, 100, b.len() / 2, b.len() - 1] {
            assert!(read(&b[..cut]).is_err(), "cut at {cut}");
        }
        let mut longer = b.clone();
        longer.push(0);
        assert!(read(&longer).is_err());
        // Every byte flipped in turn (sampled): refused, or a sound scene.
        let mut seen_ok = 0;
        for i in (0..b.len()).step_by(7) {
            let mut c = b.clone();
            c[i] ^= 0xA5;
            if read(&c).is_ok() {
                seen_ok += 1;
            }
        }
        // Most bytes are floats that any value is sound for; the counts,
        // indices and flags are what must be refused.
        assert!(seen_ok < b.len() / 7, "no altered byte was refused");
        let mut huge = b.clone();
        let at = 8 + 4; // the name's length
        huge[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(read(&huge).is_err());
    }
}
