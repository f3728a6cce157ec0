//! The OBJ text, line by line, into a scene's arrays, checked as it is read.
//!
//! What it is: [`count`], a cheap first pass that counts the statements so
//! that the arrays are allocated once at their final size (no growth by
//! doubling, no second copy while one grows), and [`parse`], which reads the
//! `v`, `vt`, `vn`, `f`, `usemtl` and `mtllib` statements into positions,
//! texture coordinates, normals and triangles. Both read from a stream a line
//! at a time: the file is never held whole. Every other statement (`o`, `g`,
//! `s`, `l` and `p` polylines and points, comments) is read past, though an
//! `l` line's indices must still be numbers.
//!
//! The result is what `tobj` (with `triangulate`, without `single_index`)
//! gave before it, value for value: coordinates parsed as `f32` and divided
//! by `w`, faces fanned as (v0, vi, vi+1) in file order, a face's texture
//! coordinates or normals kept only when every corner gives one (tobj filled
//! a missing index with the previous corner's), a face's material the last
//! `usemtl` before it among the libraries read so far (a later library's
//! material of the same name wins). Indices stay the file's: no array is
//! compacted per object.
//!
//! Errors carry `file:line`; no input panics, and a stream that changes
//! between the two passes only costs the arrays a reallocation.

use std::io::BufRead;
use std::path::Path;

use glam::{Vec2, Vec3};
use rtrt_core::{TriangleDesc, NO_INDEX};

use crate::error::LoadError;

/// How many of each statement a file holds, from [`count`]: what the
/// arrays are allocated for.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Counts {
    /// `v` lines.
    pub positions: usize,
    /// `vt` lines.
    pub texcoords: usize,
    /// `vn` lines.
    pub normals: usize,
    /// Triangles the `f` lines fan into.
    pub triangles: usize,
}

/// The geometry of an OBJ file. Triangles without an MTL material have
/// [`DEFAULT_MATERIAL`] as theirs.
#[derive(Debug, Default)]
pub(crate) struct Geometry {
    /// Vertex positions (divided by `w`), in file order.
    pub positions: Vec<Vec3>,
    /// Texture coordinates, in file order.
    pub texcoords: Vec<Vec2>,
    /// Normals as written, in file order.
    pub normals: Vec<Vec3>,
    /// Triangles in file order, indices into the arrays above.
    pub triangles: Vec<TriangleDesc>,
    /// Faces with more than three corners (fan-triangulated).
    pub polygons: usize,
}

/// The material of a triangle that no `usemtl` gave a known material.
pub(crate) const DEFAULT_MATERIAL: u32 = u32::MAX;

/// The material libraries of a file, as [`parse`] meets its statements.
pub(crate) trait Materials {
    /// Reads the libraries an `mtllib` statement names (its argument,
    /// trimmed and not empty).
    fn library(&mut self, arg: &str);
    /// The number of the material called `name` among those read so far.
    fn find(&self, name: &str) -> Option<u32>;
}

/// A file's lines as text: a line's bytes made UTF-8 lossily (stray
/// Latin-1 in a comment does not reject a model), without its `\n` or
/// `\r\n`; at most `limit` bytes in all.
struct Lines<'a> {
    reader: &'a mut dyn BufRead,
    path: &'a Path,
    buf: Vec<u8>,
    number: usize,
    read: u64,
    limit: u64,
}

impl<'a> Lines<'a> {
    fn new(reader: &'a mut dyn BufRead, path: &'a Path, limit: u64) -> Self {
        Lines { reader, path, buf: Vec::new(), number: 0, read: 0, limit }
    }

    /// The next line and its 1-based number, `None` at the end.
    fn next(&mut self) -> Result<Option<(usize, std::borrow::Cow<'_, str>)>, LoadError> {
        self.buf.clear();
        let n = self.reader.read_until(b'\n', &mut self.buf).map_err(|e| LoadError::io(self.path, e))?;
        if n == 0 {
            return Ok(None);
        }
        self.read += n as u64;
        if self.read > self.limit {
            let e = std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("larger than the limit of {} bytes", self.limit),
            );
            return Err(LoadError::io(self.path, e));
        }
        self.number += 1;
        let mut line = self.buf.as_slice();
        line = line.strip_suffix(b"\n").unwrap_or(line);
        line = line.strip_suffix(b"\r").unwrap_or(line);
        Ok(Some((self.number, String::from_utf8_lossy(line))))
    }
}

/// Counts the statements of the file `reader` holds (at most `limit`
/// bytes), checking nothing else.
pub(crate) fn count(path: &Path, reader: &mut dyn BufRead, limit: u64) -> Result<Counts, LoadError> {
    let mut c = Counts::default();
    let mut lines = Lines::new(reader, path, limit);
    while let Some((_, line)) = lines.next()? {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => c.positions += 1,
            Some("vt") => c.texcoords += 1,
            Some("vn") => c.normals += 1,
            Some("f") => c.triangles += words.count().saturating_sub(2),
            _ => {}
        }
    }
    Ok(c)
}

#[derive(Clone, Copy)]
enum Kind {
    Position,
    Texcoord,
    Normal,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Position => "vertex",
            Kind::Texcoord => "texture coordinate",
            Kind::Normal => "normal",
        }
    }
}

/// Reads the file `reader` holds (at most `limit` bytes) into arrays
/// allocated for `counts`, handing its `mtllib` and `usemtl` statements to
/// `materials` as they come. The first problem found is returned with its
/// line.
pub(crate) fn parse(
    path: &Path,
    reader: &mut dyn BufRead,
    limit: u64,
    counts: Counts,
    materials: &mut dyn Materials,
) -> Result<Geometry, LoadError> {
    let mut g = Geometry {
        positions: Vec::with_capacity(counts.positions),
        texcoords: Vec::with_capacity(counts.texcoords),
        normals: Vec::with_capacity(counts.normals),
        triangles: Vec::with_capacity(counts.triangles),
        polygons: 0,
    };
    // Absolute indices may point forward (a later `v` line), so those are
    // only judged once the totals are known.
    let mut forward: Vec<(usize, Kind, usize)> = Vec::new();
    let mut material = DEFAULT_MATERIAL;
    // A face's corners as (position, texcoord, normal) indices, reused.
    let mut corners: Vec<[u32; 3]> = Vec::new();
    let bad = |line: usize, msg: String| LoadError::malformed(path, Some(line), msg);
    let mut lines = Lines::new(reader, path, limit);

    while let Some((ln, line)) = lines.next()? {
        let line: &str = &line;
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        match key {
            "v" => {
                let xyz = floats(&mut words, 3)
                    .ok_or_else(|| bad(ln, format!("vertex needs three numbers: `{}`", line.trim())))?;
                let rest: Vec<&str> = words.collect();
                let mut w = 1.0f32;
                match rest.len() {
                    // The colour is not used.
                    0 | 3 => {
                        if let Some(c) = rest.iter().find(|c| c.parse::<f32>().is_err()) {
                            return Err(bad(ln, format!("bad vertex colour `{c}`")));
                        }
                    }
                    1 => {
                        w = rest[0].parse().map_err(|_| bad(ln, format!("bad vertex w `{}`", rest[0])))?;
                        if w == 0.0 {
                            return Err(bad(ln, "vertex w is zero".into()));
                        }
                    }
                    _ => return Err(bad(ln, format!("vertex has {} numbers (expected 3, 4 or 6)", 3 + rest.len()))),
                }
                // Divided only when a w is given, as tobj did.
                let p = if rest.len() == 1 { Vec3::new(xyz[0] / w, xyz[1] / w, xyz[2] / w) } else { Vec3::from(xyz) };
                if !p.is_finite() || !w.is_finite() {
                    return Err(nonfinite(path, ln, "vertex position"));
                }
                g.positions.push(p);
            }
            "vt" => {
                let uv = floats(&mut words, 2)
                    .ok_or_else(|| bad(ln, format!("texture coordinate needs two numbers: `{}`", line.trim())))?;
                let uv = Vec2::new(uv[0], uv[1]);
                if !uv.is_finite() {
                    return Err(nonfinite(path, ln, "texture coordinate"));
                }
                g.texcoords.push(uv);
            }
            "vn" => {
                let n = floats(&mut words, 3)
                    .ok_or_else(|| bad(ln, format!("normal needs three numbers: `{}`", line.trim())))?;
                let n = Vec3::from(n);
                if !n.is_finite() {
                    return Err(nonfinite(path, ln, "normal"));
                }
                g.normals.push(n);
            }
            "f" | "l" => {
                let is_face = key == "f";
                corners.clear();
                let (mut has_t, mut has_n) = (true, true);
                let have = [g.positions.len(), g.texcoords.len(), g.normals.len()];
                for corner in words {
                    let mut parts = [""; 3];
                    for (k, part) in corner.split('/').enumerate() {
                        if k == 3 {
                            return Err(bad(ln, format!("bad face corner `{corner}`")));
                        }
                        parts[k] = part;
                    }
                    if parts[0].is_empty() {
                        return Err(bad(ln, format!("face corner `{corner}` has no vertex index")));
                    }
                    has_t &= !parts[1].is_empty();
                    has_n &= !parts[2].is_empty();
                    let mut index = [NO_INDEX; 3];
                    for (slot, part) in parts.iter().enumerate().filter(|(_, p)| !p.is_empty()) {
                        let kind = [Kind::Position, Kind::Texcoord, Kind::Normal][slot];
                        let x: isize = part
                            .parse()
                            .map_err(|_| bad(ln, format!("bad {} index `{part}` in `{corner}`", kind.name())))?;
                        if !is_face {
                            continue;
                        }
                        let have = have[slot];
                        let idx = match x {
                            0 => return Err(bad(ln, format!("{} index 0 (OBJ indices start at 1)", kind.name()))),
                            x if x < 0 => match have.checked_sub(x.unsigned_abs()) {
                                Some(i) => i,
                                None => return Err(out_of_range(path, ln, kind, x, have)),
                            },
                            x => {
                                let idx = x as usize - 1;
                                if idx >= have {
                                    forward.push((ln, kind, idx));
                                }
                                idx
                            }
                        };
                        // An index past u32 cannot be in range: the arrays
                        // would not fit the triangles' indices.
                        index[slot] = u32::try_from(idx).map_err(|_| out_of_range(path, ln, kind, x, have))?;
                    }
                    corners.push(index);
                }
                if !is_face || corners.len() < 3 {
                    continue;
                }
                if corners.len() > 3 {
                    g.polygons += 1;
                }
                let pick = |keep: bool, slot: usize, k: [usize; 3]| {
                    if keep {
                        k.map(|k| corners[k][slot])
                    } else {
                        [NO_INDEX; 3]
                    }
                };
                for i in 1..corners.len() - 1 {
                    let k = [0, i, i + 1];
                    g.triangles.push(TriangleDesc {
                        positions: pick(true, 0, k),
                        texcoords: pick(has_t, 1, k),
                        normals: pick(has_n, 2, k),
                        material,
                    });
                }
            }
            "usemtl" | "mtllib" => {
                let arg = line.trim_start()[key.len()..].trim();
                if key == "usemtl" {
                    if arg.is_empty() {
                        return Err(bad(ln, "usemtl without a material name".into()));
                    }
                    material = materials.find(arg).unwrap_or(DEFAULT_MATERIAL);
                } else if arg.is_empty() {
                    tracing::warn!("{}:{ln}: mtllib without a file name, ignored", path.display());
                } else {
                    materials.library(arg);
                }
            }
            _ => {}
        }
    }
    let have = [g.positions.len(), g.texcoords.len(), g.normals.len()];
    for (ln, kind, idx) in forward {
        if idx >= have[kind as usize] {
            return Err(out_of_range(path, ln, kind, idx as isize + 1, have[kind as usize]));
        }
    }
    Ok(g)
}

fn out_of_range(path: &Path, line: usize, kind: Kind, x: isize, have: usize) -> LoadError {
    let name = kind.name();
    LoadError::malformed(path, Some(line), format!("{name} index {x} out of range (the file has {have} {name}s)"))
}

fn floats<'a>(words: &mut impl Iterator<Item = &'a str>, n: usize) -> Option<[f32; 3]> {
    let mut out = [0.0f32; 3];
    for slot in out.iter_mut().take(n) {
        *slot = words.next()?.parse().ok()?;
    }
    Some(out)
}

fn nonfinite(path: &Path, line: usize, what: &'static str) -> LoadError {
    LoadError::NonFinite { path: path.to_path_buf(), line: Some(line), what }
}
