//! The trace-time scene: triangle records, kd-tree, and shading data apart.
//!
//! Hot data (the tree, the triangles' corners that the watertight test
//! reads, and the paper's 48-byte [`TriAccel`] records once a trace asks for
//! them) is kept in its own arrays; everything only a shader reads (vertex
//! indices, normals, texture coordinates, materials) lives in
//! [`ShadingData`], touched once per hit.

use super::desc::{CameraDesc, Material, PointLight, SceneDesc, SceneError, TriangleDesc, NO_INDEX};
use super::texels::PackedTexture;
use crate::geometry::{TriAccel, TriangleStore, WatertightTri};
use crate::kdtree::{self, BuildOptions, BuildProgress, KdTree, TreeStats};
use glam::{Vec2, Vec3};
use std::sync::OnceLock;
use std::time::Instant;

/// Triangles made into records per shrink of the loaded list: a small
/// part of a large scene's list, many pages long.
const PREPARE_CHUNK: usize = 1 << 16;

/// Per-triangle data a shader needs, indexed by triangle number (in leaf order).
#[derive(Clone, Debug, Default)]
pub struct ShadingData {
    /// Each triangle's corners, stored with the triangle rather than
    /// indexed: a hit's shading reads one record instead of an index line
    /// and three vertex lines, and the same records are the watertight
    /// test's, so that test costs no memory of its own and its hits find
    /// the corners in cache.
    pub corners: Vec<WatertightTri>,
    /// Vertex normals (unit length).
    pub normals: Vec<Vec3>,
    /// Corner normal indices per triangle (`NO_INDEX` where it has none);
    /// empty when no triangle has vertex normals.
    pub tri_normals: Vec<[u32; 3]>,
    /// Texture coordinates, shared by the triangles that index them; empty
    /// when no textured material is used.
    pub texcoords: Vec<Vec2>,
    /// Corner texcoord indices per triangle (`NO_INDEX` where it has none
    /// or its material has no texture); empty when no textured material is
    /// used. Indexed rather than stored per corner: 12 bytes a triangle
    /// instead of 24, the shared coordinates a few more (a vertex is shared
    /// by about six triangles of a mesh).
    pub tri_texcoords: Vec<[u32; 3]>,
    /// Material per triangle.
    pub tri_material: MaterialIndex,
    /// The triangle's index in the source file (its primID for other
    /// tracers); empty unless the build was asked to keep it
    /// ([`BuildOptions::source_index`]): nothing that renders reads it.
    pub source_index: Vec<u32>,
}

/// Each triangle's material number, in the narrowest unsigned integer that
/// holds every material number of the scene: one byte per triangle for at
/// most 256 materials.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MaterialIndex {
    /// At most 256 materials.
    U8(Vec<u8>),
    /// At most 65,536 materials.
    U16(Vec<u16>),
    /// More.
    U32(Vec<u32>),
}

impl Default for MaterialIndex {
    fn default() -> Self {
        MaterialIndex::U8(Vec::new())
    }
}

impl MaterialIndex {
    /// `materials` in the narrowest form that holds numbers below `count`.
    pub fn new(materials: Vec<u32>, count: usize) -> MaterialIndex {
        if count <= 1 << 8 {
            MaterialIndex::U8(materials.iter().map(|&m| m as u8).collect())
        } else if count <= 1 << 16 {
            MaterialIndex::U16(materials.iter().map(|&m| m as u16).collect())
        } else {
            MaterialIndex::U32(materials)
        }
    }

    /// Triangle `prim`'s material number.
    #[inline(always)]
    pub fn get(&self, prim: usize) -> usize {
        match self {
            MaterialIndex::U8(v) => v[prim] as usize,
            MaterialIndex::U16(v) => v[prim] as usize,
            MaterialIndex::U32(v) => v[prim] as usize,
        }
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        match self {
            MaterialIndex::U8(v) => v.len(),
            MaterialIndex::U16(v) => v.len(),
            MaterialIndex::U32(v) => v.len(),
        }
    }

    /// Whether there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The largest material number, if any triangle has one.
    pub fn max(&self) -> Option<usize> {
        use rayon::prelude::*;
        match self {
            MaterialIndex::U8(v) => v.par_iter().max().map(|&m| m as usize),
            MaterialIndex::U16(v) => v.par_iter().max().map(|&m| m as usize),
            MaterialIndex::U32(v) => v.par_iter().max().map(|&m| m as usize),
        }
    }

    /// Bytes of the array.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of_val;
        match self {
            MaterialIndex::U8(v) => size_of_val(v.as_slice()),
            MaterialIndex::U16(v) => size_of_val(v.as_slice()),
            MaterialIndex::U32(v) => size_of_val(v.as_slice()),
        }
    }

    fn permute(&mut self, cycles: &kdtree::Cycles) {
        match self {
            MaterialIndex::U8(v) => cycles.apply(v),
            MaterialIndex::U16(v) => cycles.apply(v),
            MaterialIndex::U32(v) => cycles.apply(v),
        }
    }
}

impl ShadingData {
    /// Triangle `prim`'s corner texcoords, where it has them (and the scene
    /// keeps texcoords at all).
    #[inline(always)]
    pub fn uv(&self, prim: usize) -> Option<[Vec2; 3]> {
        let k = self.tri_texcoords.get(prim).filter(|k| k[0] != NO_INDEX)?;
        Some(k.map(|k| self.texcoords[k as usize]))
    }

    /// Moves every per-triangle array's entries to their triangles' new
    /// numbers (`new[new_of[i]] = old[i]`), each in place
    /// ([`kdtree::Cycles`]): no array is there twice. The arrays are
    /// independent, so they go two at a time. The vertex arrays stay as they
    /// are.
    fn renumber_triangles(&mut self, new_of: &[u32]) {
        let cycles = kdtree::Cycles::of(new_of);
        let c = &cycles;
        let (corners, normals, texcoords) = (&mut self.corners, &mut self.tri_normals, &mut self.tri_texcoords);
        let (material, source) = (&mut self.tri_material, &mut self.source_index);
        rayon::join(
            || c.apply(corners),
            || {
                rayon::join(|| c.apply(normals), || c.apply(texcoords));
                rayon::join(|| material.permute(c), || c.apply(source));
            },
        );
    }
}

/// What the shading of this scene needs, decided once from the scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneFeatures {
    /// There are lights: trace shadow rays.
    pub lights: bool,
    /// Some material has a texture: interpolate texcoords and fetch texels.
    pub textures: bool,
    /// Some material reflects: trace secondary rays.
    pub reflections: bool,
    /// Some triangle has vertex normals: interpolate them.
    pub vertex_normals: bool,
    /// Some material has a specular colour: evaluate the Phong lobe.
    pub specular: bool,
}

/// Statistics of preparing a scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BuildStats {
    /// Triangles in the source.
    pub input_triangles: usize,
    /// Triangles kept (the others were degenerate).
    pub triangles: usize,
    /// Zero-area (or numerically degenerate) triangles dropped before the build.
    pub degenerate_dropped: usize,
    /// The kd-tree's statistics.
    pub tree: TreeStats,
    /// Wall time of making triangle records and shading data, in ms.
    pub prepare_ms: f64,
    /// Bytes of shading data (corners, vertex normals and their indices,
    /// texcoords, materials, textures).
    pub shading_bytes: usize,
}

impl BuildStats {
    /// Bytes the prepared scene holds to trace with the default
    /// (watertight) test: tree and shading data, whose corners are that
    /// test's records. The paper's 48-byte records come on top where the
    /// `bary` test or large packets trace ([`PreparedScene::accel`]).
    pub fn memory_bytes(&self) -> usize {
        self.tree.memory_bytes + self.shading_bytes
    }

    /// [`BuildStats::memory_bytes`] per kept triangle.
    pub fn bytes_per_triangle(&self) -> f64 {
        self.memory_bytes() as f64 / self.triangles.max(1) as f64
    }
}

/// A scene ready to trace: build once, render any number of tiles.
#[derive(Clone, Debug)]
pub struct PreparedScene {
    /// The paper's intersection records, one per kept triangle, once made
    /// ([`PreparedScene::accel`]).
    pub(crate) accel: OnceLock<Vec<TriAccel>>,
    /// The acceleration structure over the triangles.
    pub tree: KdTree,
    /// Shading-only data.
    pub shading: ShadingData,
    /// Materials, indexed by [`ShadingData::tri_material`].
    pub materials: Vec<Material>,
    /// Textures, in their trace-time form.
    pub textures: Vec<PackedTexture>,
    /// Point lights; each lit hit traces one shadow ray per light.
    pub lights: Vec<PointLight>,
    /// Ambient light colour.
    pub ambient: Vec3,
    /// Background colour (linear).
    pub background: Vec3,
    /// What shading needs.
    pub features: SceneFeatures,
    /// The scene's own camera (or one framing its bounds).
    pub camera: CameraDesc,
    /// Scene name, for reports.
    pub name: String,
    /// The length scale of secondary-ray origin offsets
    /// ([`crate::geometry::offset_origin_scaled`]): the scene's extent rounded
    /// up to a power of two, at most 1 (see [`offset_scale`]).
    pub offset_scale: f32,
    pub(crate) stats: BuildStats,
}

impl PreparedScene {
    /// Validates `desc`, drops degenerate triangles and builds the tree with
    /// the default options.
    pub fn build(desc: SceneDesc) -> Result<PreparedScene, SceneError> {
        Self::build_with(desc, &BuildOptions::default())
    }

    /// As [`PreparedScene::build`] with explicit tree options.
    pub fn build_with(desc: SceneDesc, opts: &BuildOptions) -> Result<PreparedScene, SceneError> {
        Self::build_with_progress(desc, opts, None)
    }

    /// As [`PreparedScene::build_with`], counting the tree build's progress
    /// in `progress` (see [`BuildProgress`]) for a display on another thread.
    pub fn build_with_progress(
        desc: SceneDesc,
        opts: &BuildOptions,
        progress: Option<&BuildProgress>,
    ) -> Result<PreparedScene, SceneError> {
        desc.validate()?;
        let t0 = Instant::now();
        let mut desc = desc;
        if desc.materials.is_empty() {
            desc.materials.push(Material::default());
        }
        // Each texture packed as the loaded one is let go, before the
        // triangles' arrays are made: the loaded texels (12 bytes each) are
        // not kept beside the triangles in two forms.
        let textures: Vec<PackedTexture> =
            std::mem::take(&mut desc.textures).into_iter().map(|t| PackedTexture::new(&t)).collect();
        let mut sh = ShadingData::default();
        let textured_mats: Vec<bool> = desc.materials.iter().map(|m| m.diffuse_texture.is_some()).collect();
        let any_normals = desc.triangles.iter().any(|t| t.has_normals());
        let any_textured = desc.triangles.iter().any(|t| t.has_texcoords() && textured_mats[t.material as usize]);
        let input_triangles = desc.triangles.len();
        let positions = &desc.positions;
        let corners_of = |t: &TriangleDesc| t.positions.map(|k| positions[k as usize]);
        // The paper's record is the degeneracy filter; it is made again
        // from the corners where a trace asks for it.
        let keep: Vec<bool> = {
            use rayon::prelude::*;
            let keeps = |t: &TriangleDesc| {
                let p = corners_of(t);
                TriAccel::new(p[0], p[1], p[2]).is_some()
            };
            // In parallel only where it pays: a small scene starts no threads for it.
            if input_triangles >= PREPARE_CHUNK {
                desc.triangles.par_iter().map(keeps).collect()
            } else {
                desc.triangles.iter().map(keeps).collect()
            }
        };
        let kept = keep.iter().filter(|&&k| k).count();
        let mut corners = Vec::with_capacity(kept);
        let mut tri_material = Vec::with_capacity(kept);
        if any_normals {
            sh.tri_normals.reserve_exact(kept);
        }
        if any_textured {
            sh.tri_texcoords.reserve_exact(kept);
        }
        if opts.source_index {
            sh.source_index.reserve_exact(kept);
        }
        // Made from the last triangle back, the loaded list shrinking a
        // chunk at a time behind: its 40 bytes a triangle and the records
        // made of it are not there whole at once. Reversed after.
        let mut end = input_triangles;
        while end > 0 {
            let start = end.saturating_sub(PREPARE_CHUNK);
            for i in (start..end).rev().filter(|&i| keep[i]) {
                let t = &desc.triangles[i];
                corners.push(corners_of(t));
                tri_material.push(t.material);
                if opts.source_index {
                    sh.source_index.push(i as u32);
                }
                if any_normals {
                    sh.tri_normals.push(if t.has_normals() { t.normals } else { [NO_INDEX; 3] });
                }
                if any_textured {
                    let use_tc = t.has_texcoords() && textured_mats[t.material as usize];
                    sh.tri_texcoords.push(if use_tc { t.texcoords } else { [NO_INDEX; 3] });
                }
            }
            desc.triangles.truncate(start);
            desc.triangles.shrink_to_fit();
            end = start;
        }
        drop(keep);
        corners.reverse();
        tri_material.reverse();
        sh.source_index.reverse();
        sh.tri_normals.reverse();
        sh.tri_texcoords.reverse();
        if corners.is_empty() {
            return Err(SceneError::Empty);
        }
        // Normalised where they lie: the loaded array is the kept one.
        sh.normals = std::mem::take(&mut desc.normals);
        for n in &mut sh.normals {
            *n = n.try_normalize().unwrap_or(Vec3::Z);
        }
        if any_textured {
            // The loaded array itself: no copy.
            sh.texcoords = std::mem::take(&mut desc.texcoords);
        }
        let used: Vec<bool> = {
            let mut u = vec![false; desc.materials.len()];
            for &m in &tri_material {
                u[m as usize] = true;
            }
            u
        };
        sh.tri_material = MaterialIndex::new(tri_material, desc.materials.len());
        let mats_used = || desc.materials.iter().zip(&used).filter(|(_, &u)| u).map(|(m, _)| m);
        let features = SceneFeatures {
            lights: !desc.lights.is_empty(),
            textures: any_textured,
            reflections: mats_used().any(|m| m.reflectivity > 0.0),
            vertex_normals: any_normals,
            specular: mats_used().any(|m| m.specular != Vec3::ZERO) && !desc.lights.is_empty(),
        };
        // The loaded geometry is in the records and shading data now: free
        // it before the tree build, whose scratch is the peak of the whole
        // preparation, rather than after.
        (desc.positions, desc.texcoords, desc.triangles) = (Vec::new(), Vec::new(), Vec::new());
        let prepare_ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut tree = kdtree::build_with_progress(&corners, opts, progress).map_err(SceneError::TooLarge)?;
        // The tree's input becomes the shading corners, not a second copy
        // (the same layout, so the collect can reuse the allocation).
        sh.corners = corners.into_iter().map(WatertightTri::from).collect();
        let triangles = sh.corners.len();
        if opts.leaf_order {
            let new_of = tree.renumber_by_leaves(triangles);
            sh.renumber_triangles(&new_of);
        }
        let camera = desc.camera.unwrap_or_else(|| auto_camera(&tree));
        let offset_scale = offset_scale(&tree);
        let stats = BuildStats {
            input_triangles,
            triangles,
            degenerate_dropped: input_triangles - triangles,
            tree: tree.stats.clone(),
            prepare_ms,
            shading_bytes: shading_bytes(&sh, &textures),
        };
        Ok(PreparedScene {
            accel: OnceLock::new(),
            tree,
            shading: sh,
            materials: desc.materials,
            textures,
            lights: desc.lights,
            ambient: desc.ambient,
            background: desc.background,
            features,
            camera,
            name: desc.name,
            offset_scale,
            stats,
        })
    }

    /// The watertight test's records, indexed by triangle number: the
    /// shading data's corners ([`ShadingData::corners`]).
    pub fn watertight_tris(&self) -> &[WatertightTri] {
        &self.shading.corners
    }

    /// The paper's records, indexed like the corners: made of them on the
    /// first call ([`TriangleStore::accel`]), 48 bytes per triangle from
    /// then on.
    pub fn accel(&self) -> &[TriAccel] {
        self.triangles().accel()
    }

    /// The triangle records every test picks from.
    #[inline(always)]
    pub fn triangles(&self) -> TriangleStore<'_> {
        TriangleStore::new(&self.accel, &self.shading.corners)
    }

    /// Statistics of the preparation and the build.
    pub fn stats(&self) -> &BuildStats {
        &self.stats
    }

    /// The scene's camera.
    pub fn camera_desc(&self) -> CameraDesc {
        self.camera
    }
}

pub(crate) fn shading_bytes(sh: &ShadingData, textures: &[PackedTexture]) -> usize {
    use std::mem::size_of_val;
    size_of_val(sh.corners.as_slice())
        + size_of_val(sh.normals.as_slice())
        + size_of_val(sh.tri_normals.as_slice())
        + size_of_val(sh.texcoords.as_slice())
        + size_of_val(sh.tri_texcoords.as_slice())
        + sh.tri_material.bytes()
        + size_of_val(sh.source_index.as_slice())
        + textures.iter().map(PackedTexture::bytes).sum::<usize>()
}

/// The offset scale of a scene: its largest extent (of the tree's bounds)
/// rounded up to a power of two, clamped to `[2^-60, 1]`. A power of two,
/// so that the offsets of a scene scaled by a power of two scale exactly;
/// at most 1, so that scenes of unit size and larger keep Wächter and
/// Binder's constants (their integer-ulp offset already scales with the
/// coordinates there).
pub fn offset_scale(tree: &KdTree) -> f32 {
    let e = tree.bounds.max - tree.bounds.min;
    let ext = e.max_element();
    if !(ext.is_finite() && ext > 0.0) || ext >= 1.0 {
        return 1.0;
    }
    let mut s = 1.0f32;
    while s * 0.5 >= ext && s > f32::powi(2.0, -60) {
        s *= 0.5;
    }
    s
}

/// A camera that frames the tree's bounds from a diagonal.
pub fn auto_camera(tree: &KdTree) -> CameraDesc {
    let (lo, hi) = (tree.bounds.min, tree.bounds.max);
    let centre = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-6);
    let fov: f32 = 45.0;
    let dist = radius / (fov.to_radians() * 0.5).sin();
    let dir = Vec3::new(0.6, 0.5, 1.0).normalize();
    CameraDesc { eye: centre + dir * dist, look_at: centre, up: Vec3::Y, fov_y_deg: fov }
}
