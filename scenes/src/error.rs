//! The one error type of the crate. Every variant names the file (and the line
//! where one is known), because the person reading it has to go and fix that file.

use std::path::{Path, PathBuf};

use rtrt_core::SceneError;

/// Why a scene could not be loaded. The `Display` text always says which
/// file (or spec) is at fault and, where known, the 1-based line.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// A file could not be opened or read (missing, unreadable).
    // The cause is in the message and deliberately not a `source`: error
    // chains (`{:#}`) would print it twice.
    #[error("{}: cannot read file: {cause}", path.display())]
    Io {
        /// The path handed to the operating system.
        path: PathBuf,
        /// What the operating system said.
        cause: std::io::Error,
    },
    /// A file the scene names lies outside the scene root (by name or
    /// through a symbolic link), so it was neither read nor would be sent
    /// to workers.
    #[error("{}: outside the scene root {}; only files under it are read", path.display(), root.display())]
    OutsideRoot {
        /// The file as the scene names it.
        path: PathBuf,
        /// The folder the load is confined to.
        root: PathBuf,
    },
    /// An OBJ or MTL file does not parse.
    #[error("{}: {message}", loc(path, *line))]
    Malformed {
        /// The OBJ or MTL file at fault.
        path: PathBuf,
        /// 1-based line, when known.
        line: Option<usize>,
        /// What is wrong (the parser's message, with our own detail).
        message: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("{}: {what} has a NaN or infinite coordinate", loc(path, *line))]
    NonFinite {
        /// The OBJ file holding the value.
        path: PathBuf,
        /// 1-based line, when known.
        line: Option<usize>,
        /// Which kind of value ("vertex position", "texture coordinate", ...).
        what: &'static str,
    },
    /// The file parsed but contains no faces.
    #[error("{}: the scene has no faces (nothing to render)", path.display())]
    Empty {
        /// The OBJ file without faces.
        path: PathBuf,
    },
    /// The loaded scene failed [`rtrt_core::SceneDesc::validate`].
    #[error("{}: invalid scene: {cause}", path.display())]
    Invalid {
        /// The file (or builtin spec) the scene came from.
        path: PathBuf,
        /// What `SceneDesc::validate` rejected (in the message, not a `source`, as for `Io`).
        cause: SceneError,
    },
    /// `builtin:NAME` with a NAME this crate does not know, or bad arguments.
    #[error("unknown builtin scene `builtin:{name}` (known: {known})")]
    UnknownBuiltin {
        /// The NAME after `builtin:`, as typed.
        name: String,
        /// The builtins there are, for the message.
        known: String,
    },
    /// A `scenes.toml` manifest does not parse (the message carries line and column).
    #[error("{}: manifest parse error: {message}", path.display())]
    ManifestParse {
        /// The `scenes.toml` that does not parse.
        path: PathBuf,
        /// The TOML parser's message, which includes the line.
        message: String,
    },
    /// `MANIFEST:NAME` where the manifest has no scene called NAME.
    #[error("{}: no scene named `{name}`; available: {}", path.display(), available.join(", "))]
    SceneNotFound {
        /// The manifest that was searched.
        path: PathBuf,
        /// The NAME of `MANIFEST:NAME`, as typed.
        name: String,
        /// The names the manifest does list.
        available: Vec<String>,
    },
    /// A file format this crate does not read (e.g. PLY).
    #[error("{}: unsupported scene format `{format}` (only Wavefront OBJ is read)", path.display())]
    Unsupported {
        /// The file that is not `.obj`.
        path: PathBuf,
        /// The extension, as found.
        format: String,
    },
    /// A spec string that is none of the accepted forms.
    #[error("bad scene spec `{spec}`: {reason}")]
    BadSpec {
        /// The spec as given.
        spec: String,
        /// What was expected.
        reason: String,
    },
}

impl LoadError {
    pub(crate) fn io(path: &Path, cause: std::io::Error) -> Self {
        LoadError::Io { path: path.to_path_buf(), cause }
    }

    /// The error for a failed read of a file the scene needs.
    pub(crate) fn read(path: &Path, e: crate::source::ReadError) -> Self {
        match e {
            crate::source::ReadError::Outside { root } => LoadError::OutsideRoot { path: path.to_path_buf(), root },
            crate::source::ReadError::Io(source) => LoadError::io(path, source),
        }
    }

    pub(crate) fn malformed(path: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        LoadError::Malformed { path: path.to_path_buf(), line, message: message.into() }
    }
}

fn loc(path: &Path, line: Option<usize>) -> String {
    match line {
        Some(l) => format!("{}:{l}", path.display()),
        None => path.display().to_string(),
    }
}
