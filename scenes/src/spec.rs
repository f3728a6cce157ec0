//! Scene spec strings: what `load_scene` accepts, parsed into a [`Spec`].

use std::path::PathBuf;

use crate::error::LoadError;

/// The builtin scenes (no files needed).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Builtin {
    /// `builtin:default`, `default` or the empty spec: the bundled default scene.
    Default,
    /// `builtin:cornell`: a closed procedural Cornell-like room.
    Cornell,
    /// `builtin:terrain:N`: a fractal height field of about N triangles.
    Terrain(u64),
}

/// What a spec string names; parsing it touches no file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Spec {
    /// `PATH/scenes.toml:NAME`: one entry of a manifest.
    Manifest {
        /// The manifest as given; its entries resolve against its folder.
        path: PathBuf,
        /// The scene's name in it.
        name: String,
    },
    /// `PATH.obj`: a Wavefront OBJ with an automatic camera.
    Obj(PathBuf),
    /// `builtin:NAME`: a scene made in code, or bundled in the binary.
    Builtin(Builtin),
}

/// The names accepted after `builtin:`, for messages.
pub(crate) const BUILTINS: &str = "default, cornell, terrain:N";

const FORMS: &str = "expected PATH/scenes.toml:NAME, PATH.obj, builtin:default, \
                     builtin:cornell or builtin:terrain:N";

impl Spec {
    /// Parses a spec. Only the form is checked here; files are not touched.
    pub fn parse(spec: &str) -> Result<Spec, LoadError> {
        let s = spec.trim();
        if s.is_empty() || s == "default" {
            return Ok(Spec::Builtin(Builtin::Default));
        }
        if let Some(name) = s.strip_prefix("builtin:") {
            return parse_builtin(name).map(Spec::Builtin);
        }
        // Split at the last colon so drive letters and colons in folders survive.
        if let Some((path, name)) = s.rsplit_once(':') {
            if has_ext(path, "toml") {
                if name.is_empty() {
                    return Err(bad(spec, "the manifest needs a scene name after the colon"));
                }
                return Ok(Spec::Manifest { path: PathBuf::from(path), name: name.to_string() });
            }
        }
        if has_ext(s, "toml") {
            return Err(bad(spec, "a manifest spec needs :NAME (e.g. scenes.toml:cornell)"));
        }
        if has_ext(s, "obj") {
            return Ok(Spec::Obj(PathBuf::from(s)));
        }
        let ext = std::path::Path::new(s).extension();
        if let Some(ext) = ext {
            return Err(LoadError::Unsupported { path: PathBuf::from(s), format: ext.to_string_lossy().into_owned() });
        }
        Err(bad(spec, FORMS))
    }
}

fn parse_builtin(name: &str) -> Result<Builtin, LoadError> {
    let unknown = || LoadError::UnknownBuiltin { name: name.to_string(), known: BUILTINS.into() };
    match name {
        "default" => Ok(Builtin::Default),
        "cornell" => Ok(Builtin::Cornell),
        _ => {
            let n = name.strip_prefix("terrain:").ok_or_else(unknown)?;
            let count = parse_count(n).ok_or_else(|| LoadError::BadSpec {
                spec: format!("builtin:{name}"),
                reason: format!(
                    "terrain needs a triangle count from 2 to {} (e.g. terrain:100000, terrain:4M)",
                    crate::procedural::terrain::MAX_TRIANGLES
                ),
            })?;
            Ok(Builtin::Terrain(count))
        }
    }
}

/// `123`, `1_000_000`, `500k`, `4M`.
fn parse_count(s: &str) -> Option<u64> {
    let s = s.replace('_', "");
    let (digits, mult) = match s.chars().last()? {
        'k' | 'K' => (&s[..s.len() - 1], 1_000),
        'm' | 'M' => (&s[..s.len() - 1], 1_000_000),
        _ => (&s[..], 1),
    };
    let n = digits.parse::<u64>().ok()?.checked_mul(mult)?;
    (2..=crate::procedural::terrain::MAX_TRIANGLES).contains(&n).then_some(n)
}

fn has_ext(path: &str, ext: &str) -> bool {
    std::path::Path::new(path).extension().is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

fn bad(spec: &str, reason: &str) -> LoadError {
    LoadError::BadSpec { spec: spec.to_string(), reason: reason.to_string() }
}
