//! Where file bytes come from: the file system, or the assets embedded in the
//! binary. The OBJ/MTL/texture loaders only see this trait, which is what lets
//! `builtin:default` share their code path while reading no files at all.

use std::borrow::Cow;
use std::io;
use std::path::Path;

/// A read-only file system.
pub(crate) trait FileSource {
    /// The whole file.
    fn read(&self, path: &Path) -> io::Result<Cow<'static, [u8]>>;
    /// Whether the paths are real files (and so belong in `LoadedScene::files`).
    fn on_disk(&self) -> bool;
    /// Whether `path` can be read.
    fn exists(&self, path: &Path) -> bool;
}

/// The real file system.
pub(crate) struct Disk;

impl FileSource for Disk {
    fn read(&self, path: &Path) -> io::Result<Cow<'static, [u8]>> {
        std::fs::read(path).map(Cow::Owned)
    }
    fn on_disk(&self) -> bool {
        true
    }
    fn exists(&self, path: &Path) -> bool {
        path.is_file()
    }
}

/// A fixed set of files embedded in the binary, found by file name only (the
/// embedded scene is flat, so folders carry no information).
pub(crate) struct Embedded(pub &'static [(&'static str, &'static [u8])]);

impl FileSource for Embedded {
    fn read(&self, path: &Path) -> io::Result<Cow<'static, [u8]>> {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        self.0
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, b)| Cow::Borrowed(*b))
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, "not among the embedded files"))
    }
    fn on_disk(&self) -> bool {
        false
    }
    fn exists(&self, path: &Path) -> bool {
        self.read(path).is_ok()
    }
}

/// Joins a path written inside a model file onto `dir`: backslashes (from
/// Windows exporters) become separators, absolute paths stay as they are.
pub(crate) fn resolve(dir: &Path, written: &str) -> std::path::PathBuf {
    let cleaned = written.trim().replace('\\', "/");
    let p = Path::new(&cleaned);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        dir.join(p)
    }
}

/// The material libraries an `mtllib` statement names. The statement may
/// list several files, but a single file name may also contain spaces; the
/// whole argument wins when such a file exists.
pub(crate) fn mtl_paths(dir: &Path, written: &str, src: &dyn FileSource) -> Vec<std::path::PathBuf> {
    let whole = resolve(dir, written);
    if src.exists(&whole) || !written.trim().contains(char::is_whitespace) {
        return vec![whole];
    }
    written.split_whitespace().map(|w| resolve(dir, w)).collect()
}

/// Where a texture named in an MTL file may be: as written, relative to the
/// MTL's folder; failing that, its bare file name in that folder (exporters
/// often write absolute paths from the artist's machine).
pub(crate) fn texture_path(dir: &Path, written: &str, src: &dyn FileSource) -> std::path::PathBuf {
    let as_written = resolve(dir, written);
    if src.exists(&as_written) {
        return as_written;
    }
    let cleaned = written.trim().replace('\\', "/");
    match Path::new(&cleaned).file_name() {
        Some(name) if src.exists(&dir.join(name)) => dir.join(name),
        _ => as_written,
    }
}
