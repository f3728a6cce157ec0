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
