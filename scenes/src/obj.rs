//! Wavefront OBJ (+ MTL, + textures) into a [`SceneDesc`] without a camera.
//!
//! `tobj` does the parsing with `triangulate: true, single_index: false`: its
//! fan rule (v0, vi, vi+1) and file-order output are exactly what the tracer
//! requires, so triangle k means the same triangle everywhere. Each `tobj`
//! model has its own compacted attribute arrays; they are appended one after
//! another, so the scene's arrays are shared by all its triangles.

use std::cell::RefCell;
use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{Vec2, Vec3};
use rtrt_core::{Material, SceneDesc, TriangleDesc, NO_INDEX};

use crate::error::LoadError;
use crate::mtl::{self, ParsedMaterial};
use crate::objscan::{Fix, HAS_NORMALS, HAS_TEXCOORDS};
use crate::progress::Progress;
use crate::source::{mtl_paths, texture_path, FileSource, ReadError};
use crate::texture::TextureCache;
use crate::LoadStats;

/// A loaded OBJ: geometry and materials, the files it read, counts.
pub(crate) struct ObjScene {
    pub desc: SceneDesc,
    pub files: Vec<PathBuf>,
    pub stats: LoadStats,
}

/// Files smaller than this load too fast for a spinner to be more than flicker.
const SPINNER_MIN_BYTES: usize = 4 << 20;

/// Loads `path` (and its MTL files and textures) from `src`.
pub(crate) fn load(path: &Path, src: &dyn FileSource) -> Result<ObjScene, LoadError> {
    let start = Instant::now();
    let bytes = src.read(path).map_err(|e| LoadError::read(path, e))?;
    let progress = Progress::spinner(
        bytes.len() > SPINNER_MIN_BYTES,
        format!("reading {} ({} MB)", path.display(), bytes.len() >> 20),
    );
    // Stray Latin-1 in comments should not reject a model; tobj needs UTF-8.
    let mut text = String::from_utf8_lossy(&bytes);
    let scan = crate::objscan::scan(path, &text)?;
    if scan.faces == 0 {
        return Err(LoadError::Empty { path: path.to_path_buf() });
    }
    if !scan.fixes.is_empty() || scan.mixed_colours {
        text = sanitize(&text, &scan.fixes, scan.mixed_colours).into();
    }

    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut files: Vec<PathBuf> = src.recorded(path).into_iter().collect();
    let parsed: RefCell<Vec<ParsedMaterial>> = RefCell::new(Vec::new());
    let mtl_files: RefCell<Vec<PathBuf>> = RefCell::new(Vec::new());
    let mtl_error: RefCell<Option<LoadError>> = RefCell::new(None);
    let material_loader = |p: &Path| -> tobj::MTLLoadResult {
        let mut mats = Vec::new();
        for mtl_path in mtl_paths(&dir, &p.to_string_lossy(), src) {
            let text = match src.read(&mtl_path) {
                Ok(b) => b,
                Err(e @ ReadError::Outside { .. }) => {
                    mtl_error.borrow_mut().get_or_insert(LoadError::read(&mtl_path, e));
                    return Err(tobj::LoadError::OpenFileFailed);
                }
                Err(e) => {
                    tracing::warn!(
                        "{}: material library {} unreadable ({e}); using the default material",
                        path.display(),
                        mtl_path.display()
                    );
                    continue;
                }
            };
            match mtl::parse(&mtl_path, &String::from_utf8_lossy(&text)) {
                Ok(m) => {
                    mtl_files.borrow_mut().extend(src.recorded(&mtl_path));
                    mats.extend(m)
                }
                Err(e) => {
                    mtl_error.borrow_mut().get_or_insert(e);
                    return Err(tobj::LoadError::MaterialParseError);
                }
            }
        }
        // Hand tobj placeholders in the same order, so its material ids
        // index our own list too.
        let map = mats.iter().enumerate().map(|(i, m)| (m.name.clone(), i)).collect();
        let tobj_mats = mats.iter().map(|m| tobj::Material { name: m.name.clone(), ..Default::default() }).collect();
        parsed.borrow_mut().extend(mats);
        Ok((tobj_mats, map))
    };
    // Other fields exist only with some tobj features, which another crate
    // in the build may switch on; the update keeps this compiling either way.
    #[allow(clippy::needless_update)]
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    // The scan should leave tobj nothing to trip on; a panic would still be a
    // bug here, but a caller's process must not die of a bad file.
    let result = catch_unwind(AssertUnwindSafe(|| {
        tobj::load_obj_buf(&mut Cursor::new(text.as_bytes()), &opts, material_loader)
    }))
    .map_err(|_| LoadError::malformed(path, None, "OBJ parser failed on this file"))?;
    if let Some(e) = mtl_error.into_inner() {
        return Err(e);
    }
    let (models, _) = result.map_err(|e| LoadError::malformed(path, None, e.to_string()))?;
    // The text is parsed: free it (and the file's bytes) before the scene's
    // arrays are made, so the file and both forms of the geometry never
    // exist at once.
    drop(text);
    drop(bytes);
    files.extend(mtl_files.into_inner());
    let parsed = parsed.into_inner();

    let mut desc = SceneDesc {
        name: path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
        // Exporters often write Ka = 1 (or Ka = Kd); a tenth keeps those from
        // washing out while emitter-style Ka (the Cornell light's 20) still glows.
        ambient: Vec3::splat(0.1),
        background: Vec3::splat(0.05),
        ..Default::default()
    };
    let mut default_material: Option<u32> = None;
    let n_tris: usize = models.iter().map(|m| m.mesh.indices.len() / 3).sum();
    desc.triangles.reserve(n_tris);
    // Each model by value, its mesh freed once converted.
    for model in models {
        let mesh = model.mesh;
        let (bp, bn, bt) = (desc.positions.len() as u32, desc.normals.len() as u32, desc.texcoords.len() as u32);
        desc.positions.extend(mesh.positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        desc.normals.extend(mesh.normals.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        desc.texcoords.extend(mesh.texcoords.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])));
        let has_n = !mesh.normals.is_empty() && mesh.normal_indices.len() == mesh.indices.len();
        let has_t = !mesh.texcoords.is_empty() && mesh.texcoord_indices.len() == mesh.indices.len();
        let material = match mesh.material_id {
            Some(id) if id < parsed.len() => id as u32,
            // Placed after the MTL materials; its index is fixed up below.
            _ => *default_material.get_or_insert(u32::MAX),
        };
        for (k, tri) in mesh.indices.chunks_exact(3).enumerate() {
            let attrs = scan.tri_attrs.get(desc.triangles.len()).copied().unwrap_or(0);
            let has_n = has_n && attrs & HAS_NORMALS != 0;
            let has_t = has_t && attrs & HAS_TEXCOORDS != 0;
            let at = |v: &[u32], base: u32| [base + v[3 * k], base + v[3 * k + 1], base + v[3 * k + 2]];
            desc.triangles.push(TriangleDesc {
                positions: [bp + tri[0], bp + tri[1], bp + tri[2]],
                normals: if has_n { at(&mesh.normal_indices, bn) } else { [NO_INDEX; 3] },
                texcoords: if has_t { at(&mesh.texcoord_indices, bt) } else { [NO_INDEX; 3] },
                material,
            });
        }
    }
    if desc.triangles.len() != scan.tri_attrs.len() {
        // Our face count and tobj's disagree: the per-face attribute flags
        // cannot be trusted, and neither can the file.
        return Err(LoadError::malformed(
            path,
            None,
            format!("{} triangles read, {} expected from the faces", desc.triangles.len(), scan.tri_attrs.len()),
        ));
    }
    if desc.triangles.is_empty() {
        return Err(LoadError::Empty { path: path.to_path_buf() });
    }

    if parsed.iter().any(|pm| pm.map_kd.is_some()) {
        progress.set_message(format!("loading textures for {}", path.display()));
    }
    let mut cache = TextureCache::default();
    for pm in &parsed {
        let mut m = pm.to_material();
        if let Some(file) = &pm.map_kd {
            m.diffuse_texture = cache.get(&texture_path(&pm.dir, file, src), src, true);
        }
        desc.materials.push(m);
    }
    if default_material.is_some() {
        let idx = desc.materials.len() as u32;
        desc.materials.push(Material::default());
        for t in desc.triangles.iter_mut().filter(|t| t.material == u32::MAX) {
            t.material = idx;
        }
    }
    desc.textures = cache.textures;
    files.extend(cache.files);

    let stats = LoadStats {
        vertices: desc.positions.len(),
        triangles: desc.triangles.len(),
        polygons_triangulated: scan.polygons,
        materials: desc.materials.len(),
        textures: desc.textures.len(),
        missing_textures: cache.missing,
        load_ms: start.elapsed().as_secs_f64() * 1e3,
    };
    Ok(ObjScene { desc, files, stats })
}

/// `text` with the scan's fixes applied and, if `strip_colours`, the RGB
/// colours removed from `v` lines.
fn sanitize(text: &str, fixes: &[(usize, Fix)], strip_colours: bool) -> String {
    let mut out = String::with_capacity(text.len() + fixes.len());
    let mut next = fixes.iter().peekable();
    for (i, line) in text.split_inclusive('\n').enumerate() {
        if let Some(&&(_, fix)) = next.peek().filter(|(ln, _)| *ln == i + 1) {
            next.next();
            match fix {
                Fix::CommentOut => {
                    out.push('#');
                    out.push_str(line);
                }
                Fix::Normalise => {
                    let t = line.trim();
                    out.push_str(&t[..6]);
                    out.push(' ');
                    out.push_str(t[6..].trim());
                    out.push('\n');
                }
            }
            continue;
        }
        if strip_colours {
            let words: Vec<&str> = line.split_whitespace().collect();
            if words.len() == 7 && words[0] == "v" {
                out.push_str(&words[..4].join(" "));
                out.push('\n');
                continue;
            }
        }
        out.push_str(line);
    }
    out
}
