//! MTL material libraries, parsed here rather than by `tobj` so that errors
//! carry a line number and odd-but-legal lines (`Kd 0.5`, `map_Kd -s 1 1 1 x.png`)
//! do not fail.

use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::error::LoadError;

/// One `newmtl` block, before textures are resolved.
#[derive(Clone, Debug, Default)]
pub(crate) struct ParsedMaterial {
    pub name: String,
    pub ka: Option<Vec3>,
    pub kd: Option<Vec3>,
    pub ks: Option<Vec3>,
    pub ns: Option<f32>,
    pub illum: Option<u32>,
    /// `map_Kd` file name as written (options stripped).
    pub map_kd: Option<String>,
    /// Folder of the MTL file: texture paths are relative to it.
    pub dir: PathBuf,
}

/// Mirror reflectivity derived from MTL fields.
///
/// The rule: illumination models 3, 5 and 7 (the MTL models with ray-traced
/// reflection) give `reflectivity = max(Ks.r, Ks.g, Ks.b)` clamped to [0, 1],
/// or 0.5 when Ks is zero (a file that asks for reflection but gives no
/// colour still gets a visible mirror). Every other illum value, or none,
/// gives 0.
pub fn reflectivity_from_mtl(illum: Option<u32>, ks: Vec3) -> f32 {
    match illum {
        Some(3 | 5 | 7) => {
            let m = ks.max_element();
            if m > 0.0 {
                m.clamp(0.0, 1.0)
            } else {
                0.5
            }
        }
        _ => 0.0,
    }
}

impl ParsedMaterial {
    /// The core material, without its texture (the caller resolves that).
    pub fn to_material(&self) -> rtrt_core::Material {
        let d = rtrt_core::Material::default();
        let ks = self.ks.unwrap_or(Vec3::ZERO);
        rtrt_core::Material {
            name: self.name.clone(),
            ambient: self.ka.unwrap_or(d.ambient),
            diffuse: self.kd.unwrap_or(d.diffuse),
            specular: ks,
            shininess: self.ns.unwrap_or(d.shininess).max(0.0),
            reflectivity: reflectivity_from_mtl(self.illum, ks),
            diffuse_texture: None,
        }
    }
}

/// Parses a whole MTL file. Unknown statements are ignored; numbers that do
/// not parse or are not finite are errors naming the line.
pub(crate) fn parse(path: &Path, text: &str) -> Result<Vec<ParsedMaterial>, LoadError> {
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut out: Vec<ParsedMaterial> = Vec::new();
    for (i, raw) in text.split('\n').enumerate() {
        let ln = i + 1;
        let line = raw.trim();
        let Some((key, rest)) = split_key(line) else {
            continue;
        };
        if key == "newmtl" {
            out.push(ParsedMaterial { name: rest.to_string(), dir: dir.clone(), ..Default::default() });
            continue;
        }
        // Statements before the first newmtl have nothing to apply to.
        let Some(m) = out.last_mut() else { continue };
        let num = |s: &str| -> Result<f32, LoadError> {
            let v: f32 =
                s.parse().map_err(|_| LoadError::malformed(path, Some(ln), format!("bad number `{s}` in `{line}`")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(LoadError::NonFinite { path: path.to_path_buf(), line: Some(ln), what: "material value" })
            }
        };
        match key {
            "Ka" | "Kd" | "Ks" => {
                let words: Vec<&str> = rest.split_whitespace().collect();
                // `Kd spectral ...` and `Kd xyz ...` are legal but rare; not worth modelling.
                if words.first().is_some_and(|w| *w == "spectral" || *w == "xyz") {
                    tracing::warn!("{}:{ln}: `{key} {}` not supported, ignored", path.display(), words[0]);
                    continue;
                }
                let c = match words.len() {
                    1 => Vec3::splat(num(words[0])?),
                    n if n >= 3 => Vec3::new(num(words[0])?, num(words[1])?, num(words[2])?),
                    _ => {
                        return Err(LoadError::malformed(
                            path,
                            Some(ln),
                            format!("`{key}` needs one or three numbers: `{line}`"),
                        ))
                    }
                };
                match key {
                    "Ka" => m.ka = Some(c),
                    "Kd" => m.kd = Some(c),
                    _ => m.ks = Some(c),
                }
            }
            "Ns" => m.ns = Some(num(first_word(rest, path, ln, key)?)?),
            "illum" => {
                let w = first_word(rest, path, ln, key)?;
                m.illum =
                    Some(w.parse().map_err(|_| LoadError::malformed(path, Some(ln), format!("bad illum `{w}`")))?);
            }
            "map_Kd" | "map_kd" | "map_KD" => match texture_file(rest) {
                Some(f) => m.map_kd = Some(f),
                None => return Err(LoadError::malformed(path, Some(ln), "map_Kd without a file name")),
            },
            _ => {}
        }
    }
    Ok(out)
}

fn split_key(line: &str) -> Option<(&str, &str)> {
    if line.is_empty() || line.starts_with('#') {
        return None;
    }
    match line.split_once(char::is_whitespace) {
        Some((k, r)) => Some((k, r.trim())),
        None => Some((line, "")),
    }
}

fn first_word<'a>(rest: &'a str, path: &Path, ln: usize, key: &str) -> Result<&'a str, LoadError> {
    rest.split_whitespace()
        .next()
        .ok_or_else(|| LoadError::malformed(path, Some(ln), format!("`{key}` without a value")))
}

/// The file name of a texture statement, with its `-option args` removed.
/// File names may contain spaces, so what is left after the options is kept whole.
pub(crate) fn texture_file(rest: &str) -> Option<String> {
    let words: Vec<&str> = rest.split_whitespace().collect();
    let mut i = 0;
    while i < words.len() && words[i].starts_with('-') && words[i].len() > 1 {
        let opt = words[i];
        let (max_args, accepts): (usize, fn(&str) -> bool) = match opt {
            "-o" | "-s" | "-t" => (3, is_number),
            "-mm" => (2, is_number),
            "-blendu" | "-blendv" | "-cc" | "-clamp" => (1, |w| matches!(w, "on" | "off")),
            "-imfchan" => (1, |w| matches!(w, "r" | "g" | "b" | "m" | "l" | "z")),
            "-type" => (1, |_| true),
            _ => (1, is_number),
        };
        i += 1;
        let mut taken = 0;
        // The last word is always the file name, whatever it looks like.
        while taken < max_args && i + 1 < words.len() && accepts(words[i]) {
            i += 1;
            taken += 1;
        }
    }
    let name = words.get(i..)?.join(" ");
    (!name.is_empty()).then_some(name)
}

fn is_number(w: &str) -> bool {
    w.parse::<f32>().is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_options_are_stripped_and_spaces_kept() {
        assert_eq!(texture_file("a.png").as_deref(), Some("a.png"));
        assert_eq!(texture_file("-s 1 2 3 -o 0.5 a b.png").as_deref(), Some("a b.png"));
        assert_eq!(texture_file("-clamp on -bm 0.3 -imfchan r tex\\x.tga").as_deref(), Some("tex\\x.tga"));
        // A file named like a number is still the file when nothing follows.
        assert_eq!(texture_file("-bm 2").as_deref(), Some("2"));
        assert_eq!(texture_file(""), None);
    }

    #[test]
    fn reflectivity_rule() {
        assert_eq!(reflectivity_from_mtl(None, Vec3::ONE), 0.0);
        assert_eq!(reflectivity_from_mtl(Some(2), Vec3::ONE), 0.0);
        assert_eq!(reflectivity_from_mtl(Some(3), Vec3::new(0.2, 0.7, 0.1)), 0.7);
        assert_eq!(reflectivity_from_mtl(Some(5), Vec3::ZERO), 0.5);
        assert_eq!(reflectivity_from_mtl(Some(7), Vec3::splat(4.0)), 1.0);
    }
}
