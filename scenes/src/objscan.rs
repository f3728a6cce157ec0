//! A line-by-line check of an OBJ file before `tobj` sees it.
//!
//! `tobj` reports *what* is wrong but not *where*, accepts NaN and infinity as
//! numbers, and (in some index corner cases) can overflow. This scan mirrors
//! its grammar for `v`, `vt`, `vn`, `f`, `l` and `usemtl`, so a bad file is
//! rejected with `file:line`, and whatever passes is safe to hand to `tobj`.

use std::path::Path;

use crate::error::LoadError;

/// What the scan learnt on the way.
#[derive(Debug, Default)]
pub(crate) struct ScanInfo {
    /// `f` lines with at least three corners.
    pub faces: usize,
    /// Of those, faces with more than three corners (fan-triangulated).
    pub polygons: usize,
    /// Per triangle (file order, after fanning): [`HAS_TEXCOORDS`] and
    /// [`HAS_NORMALS`] when every corner of its face gives that index. tobj
    /// fills a missing index with the previous corner's, which would give a
    /// face without normals someone else's normal.
    pub tri_attrs: Vec<u8>,
    /// Lines (1-based, ascending) to rewrite before tobj sees them.
    pub fixes: Vec<(usize, Fix)>,
    /// Some `v` lines carry an RGB colour and others do not. tobj then
    /// misaligns its colour array and fails without a line, so the caller
    /// strips the colours (they are not used).
    pub mixed_colours: bool,
}

/// How a line must be rewritten for tobj to read it as meant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fix {
    /// Make it a comment: an `l` polyline of three or more points, which
    /// tobj would triangulate, or an `mtllib` without a file name.
    CommentOut,
    /// Rewrite as `keyword argument`: tobj takes the argument of `usemtl` and
    /// `mtllib` after the first space of the raw line, so an indented or
    /// tab-separated statement would name the wrong material or file.
    Normalise,
}

/// Bit of [`ScanInfo::tri_attrs`]: the face has texture coordinates.
pub(crate) const HAS_TEXCOORDS: u8 = 1;
/// Bit of [`ScanInfo::tri_attrs`]: the face has normals.
pub(crate) const HAS_NORMALS: u8 = 2;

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

/// Checks every line; the first problem found is returned with its line.
pub(crate) fn scan(path: &Path, text: &str) -> Result<ScanInfo, LoadError> {
    let mut info = ScanInfo::default();
    let mut counts = [0usize; 3];
    // Absolute indices may point forward (tobj resolves them at the end), so
    // those are only judged once the totals are known.
    let mut forward: Vec<(usize, Kind, usize)> = Vec::new();
    let (mut plain_vertices, mut coloured_vertices) = (0usize, 0usize);
    let bad = |line: usize, msg: String| LoadError::malformed(path, Some(line), msg);

    for (i, raw) in text.split('\n').enumerate() {
        let ln = i + 1;
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        match key {
            "v" => {
                let xyz = floats(&mut words, 3)
                    .ok_or_else(|| bad(ln, format!("vertex needs three numbers: `{}`", line.trim())))?;
                let rest: Vec<&str> = words.collect();
                let mut w = 1.0f32;
                match rest.len() {
                    0 => plain_vertices += 1,
                    3 => {
                        if let Some(c) = rest.iter().find(|c| c.parse::<f32>().is_err()) {
                            return Err(bad(ln, format!("bad vertex colour `{c}`")));
                        }
                        coloured_vertices += 1;
                    }
                    1 => {
                        w = rest[0].parse().map_err(|_| bad(ln, format!("bad vertex w `{}`", rest[0])))?;
                        if w == 0.0 {
                            return Err(bad(ln, "vertex w is zero".into()));
                        }
                        plain_vertices += 1;
                    }
                    _ => return Err(bad(ln, format!("vertex has {} numbers (expected 3, 4 or 6)", 3 + rest.len()))),
                }
                if xyz.iter().any(|c| !(c / w).is_finite()) || !w.is_finite() {
                    return Err(nonfinite(path, ln, "vertex position"));
                }
                counts[0] += 1;
            }
            "vt" => {
                let uv = floats(&mut words, 2)
                    .ok_or_else(|| bad(ln, format!("texture coordinate needs two numbers: `{}`", line.trim())))?;
                if uv.iter().any(|c| !c.is_finite()) {
                    return Err(nonfinite(path, ln, "texture coordinate"));
                }
                counts[1] += 1;
            }
            "vn" => {
                let n = floats(&mut words, 3)
                    .ok_or_else(|| bad(ln, format!("normal needs three numbers: `{}`", line.trim())))?;
                if n.iter().any(|c| !c.is_finite()) {
                    return Err(nonfinite(path, ln, "normal"));
                }
                counts[2] += 1;
            }
            "f" | "l" => {
                let is_face = key == "f";
                let mut corners = 0usize;
                let mut attrs = HAS_TEXCOORDS | HAS_NORMALS;
                for corner in words {
                    corners += 1;
                    let parts: Vec<&str> = corner.split('/').collect();
                    if !matches!(parts.get(1), Some(p) if !p.is_empty()) {
                        attrs &= !HAS_TEXCOORDS;
                    }
                    if !matches!(parts.get(2), Some(p) if !p.is_empty()) {
                        attrs &= !HAS_NORMALS;
                    }
                    if parts.len() > 3 {
                        return Err(bad(ln, format!("bad face corner `{corner}`")));
                    }
                    if parts[0].is_empty() {
                        return Err(bad(ln, format!("face corner `{corner}` has no vertex index")));
                    }
                    for (slot, part) in parts.iter().enumerate() {
                        if part.is_empty() {
                            continue;
                        }
                        let kind = [Kind::Position, Kind::Texcoord, Kind::Normal][slot];
                        let x: isize = part
                            .parse()
                            .map_err(|_| bad(ln, format!("bad {} index `{part}` in `{corner}`", kind.name())))?;
                        if !is_face {
                            continue;
                        }
                        let have = counts[slot];
                        let out_of_range = |have: usize| {
                            bad(
                                ln,
                                format!(
                                    "{} index {x} out of range (the file has {have} {}s)",
                                    kind.name(),
                                    kind.name()
                                ),
                            )
                        };
                        match x {
                            0 => return Err(bad(ln, format!("{} index 0 (OBJ indices start at 1)", kind.name()))),
                            x if x < 0 => {
                                if x.unsigned_abs() > have {
                                    return Err(out_of_range(have));
                                }
                            }
                            x => {
                                let idx = x as usize - 1;
                                if idx >= have {
                                    forward.push((ln, kind, idx));
                                }
                            }
                        }
                    }
                }
                if is_face && corners >= 3 {
                    info.faces += 1;
                    if corners > 3 {
                        info.polygons += 1;
                    }
                    info.tri_attrs.resize(info.tri_attrs.len() + corners - 2, attrs);
                } else if !is_face && corners >= 3 {
                    info.fixes.push((ln, Fix::CommentOut));
                }
            }
            "usemtl" | "mtllib" => {
                let arg = line.trim_start()[6..].trim();
                if arg.is_empty() {
                    if key == "usemtl" {
                        return Err(bad(ln, "usemtl without a material name".into()));
                    }
                    tracing::warn!("{}:{ln}: mtllib without a file name, ignored", path.display());
                    info.fixes.push((ln, Fix::CommentOut));
                } else if !line.starts_with(key) || line.as_bytes()[6] != b' ' {
                    info.fixes.push((ln, Fix::Normalise));
                }
            }
            _ => {}
        }
    }
    info.mixed_colours = plain_vertices > 0 && coloured_vertices > 0;
    for (ln, kind, idx) in forward {
        let have = counts[kind as usize];
        if idx >= have {
            return Err(bad(
                ln,
                format!("{} index {} out of range (the file has {have} {}s)", kind.name(), idx + 1, kind.name()),
            ));
        }
    }
    Ok(info)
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
