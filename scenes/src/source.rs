//! Where file bytes come from: the file system under a scene root, or the
//! assets embedded in the binary. The OBJ/MTL/texture loaders only see this
//! trait, which is what lets `builtin:default` share their code path while
//! reading no files at all, and what confines a load to its root.

use std::borrow::Cow;
use std::fmt;
use std::io::{self, BufRead, Cursor, Read, Seek};
use std::path::{Component, Path, PathBuf};

/// Cap on the size of any one scene file read from disk (2 GiB): a model
/// larger than this is refused rather than read into memory.
pub const MAX_FILE_BYTES: u64 = 2 << 30;

/// Why a file could not be read.
#[derive(Debug)]
pub(crate) enum ReadError {
    /// The path lies outside the scene root (as written, or once symbolic
    /// links are followed); it was not opened.
    Outside {
        /// The root the load is confined to.
        root: PathBuf,
    },
    /// The operating system's error, or the file is not a regular file or
    /// is too large.
    Io(io::Error),
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReadError::Outside { root } => write!(f, "outside the scene root {}", root.display()),
            ReadError::Io(e) => write!(f, "{e}"),
        }
    }
}

/// A file open for reading a piece at a time, which can start again from
/// its beginning (a second pass over a model costs no copy of it).
pub(crate) trait Stream: BufRead + Seek {}

impl<T: BufRead + Seek> Stream for T {}

/// A read-only file system.
pub(crate) trait FileSource {
    /// The whole file.
    fn read(&self, path: &Path) -> Result<Cow<'static, [u8]>, ReadError>;
    /// The file as a stream, with its length in bytes: for a model, whose
    /// loader never needs the whole file at once.
    fn open(&self, path: &Path) -> Result<(Box<dyn Stream + '_>, u64), ReadError>;
    /// The path to record in `LoadedScene::files` for a file that was used
    /// (none for embedded files).
    fn recorded(&self, path: &Path) -> Option<PathBuf>;
    /// Whether `path` can be read.
    fn exists(&self, path: &Path) -> bool;
}

/// `path` made absolute against the current folder, with `.` and `..`
/// resolved by name (symbolic links are not followed; [`Disk`] checks
/// them separately).
pub fn lexical_absolute(path: &Path) -> io::Result<PathBuf> {
    let abs = std::path::absolute(path)?;
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other.as_os_str()),
        }
    }
    Ok(out)
}

/// `file` relative to `root` with forward slashes, as both sides of the
/// wire name scene files, or `None` when it is not under `root`. Both are
/// taken by name ([`lexical_absolute`]), so the same scene gives the same
/// relative paths on every machine.
pub fn relative_path(root: &Path, file: &Path) -> Option<String> {
    let (root, file) = (lexical_absolute(root).ok()?, lexical_absolute(file).ok()?);
    let rel = file.strip_prefix(&root).ok()?;
    let parts: Option<Vec<&str>> = rel.components().map(|c| c.as_os_str().to_str()).collect();
    let joined = parts?.join("/");
    (!joined.is_empty()).then_some(joined)
}

/// Reads a whole file that must be a regular file (a symbolic link to
/// one is fine) of at most `max_bytes`. Devices, pipes and sockets are
/// refused before they are opened, so nothing is read from them and
/// nothing blocks; a file that grows past `max_bytes` while being read is
/// refused too.
pub fn read_regular_file(path: &Path, max_bytes: u64) -> io::Result<Vec<u8>> {
    let (file, len) = open_regular_file(path, max_bytes)?;
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    file.take(max_bytes.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_big(max_bytes));
    }
    Ok(bytes)
}

fn too_big(max_bytes: u64) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, format!("larger than the limit of {max_bytes} bytes"))
}

/// Opens a file that must be a regular file (a symbolic link to one is
/// fine) of at most `max_bytes` when opened, with its length; as
/// [`read_regular_file`], nothing is opened that is not a regular file.
/// A reader must still stop at `max_bytes`: the file may grow.
fn open_regular_file(path: &Path, max_bytes: u64) -> io::Result<(std::fs::File, u64)> {
    let not_regular = || io::Error::new(io::ErrorKind::InvalidInput, "not a regular file");
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(not_regular());
    }
    if meta.len() > max_bytes {
        return Err(too_big(max_bytes));
    }
    let file = std::fs::File::open(path)?;
    // The path may have been replaced between the check and the open.
    if !file.metadata()?.is_file() {
        return Err(not_regular());
    }
    Ok((file, meta.len()))
}

/// The real file system, confined to a scene root: a path outside it, by
/// name or through a symbolic link, is never opened.
pub(crate) struct Disk {
    /// The root by name ([`lexical_absolute`]).
    root: PathBuf,
    /// The root with symbolic links resolved.
    canonical: PathBuf,
}

impl Disk {
    /// A file system confined to `root`, which must exist.
    pub fn new(root: &Path) -> io::Result<Disk> {
        let shown = if root.as_os_str().is_empty() { Path::new(".") } else { root };
        Ok(Disk { root: lexical_absolute(shown)?, canonical: shown.canonicalize()? })
    }

    /// The root, by name.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Checks that `path` lies under the root both by name and once links
    /// are resolved.
    fn confine(&self, path: &Path) -> Result<(), ReadError> {
        let outside = || ReadError::Outside { root: self.root.clone() };
        let by_name = lexical_absolute(path).map_err(ReadError::Io)?;
        if !by_name.starts_with(&self.root) {
            return Err(outside());
        }
        let real = path.canonicalize().map_err(ReadError::Io)?;
        if !real.starts_with(&self.canonical) {
            return Err(outside());
        }
        Ok(())
    }
}

impl FileSource for Disk {
    fn read(&self, path: &Path) -> Result<Cow<'static, [u8]>, ReadError> {
        self.confine(path)?;
        read_regular_file(path, MAX_FILE_BYTES).map(Cow::Owned).map_err(ReadError::Io)
    }
    fn open(&self, path: &Path) -> Result<(Box<dyn Stream + '_>, u64), ReadError> {
        self.confine(path)?;
        let (file, len) = open_regular_file(path, MAX_FILE_BYTES).map_err(ReadError::Io)?;
        Ok((Box::new(io::BufReader::with_capacity(1 << 16, file)), len))
    }
    fn recorded(&self, path: &Path) -> Option<PathBuf> {
        Some(path.to_path_buf())
    }
    fn exists(&self, path: &Path) -> bool {
        self.confine(path).is_ok() && path.is_file()
    }
}

/// A fixed set of files embedded in the binary, found by file name only (the
/// embedded scene is flat, so folders carry no information).
pub(crate) struct Embedded(pub &'static [(&'static str, &'static [u8])]);

impl FileSource for Embedded {
    fn read(&self, path: &Path) -> Result<Cow<'static, [u8]>, ReadError> {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        self.0
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, b)| Cow::Borrowed(*b))
            .ok_or_else(|| ReadError::Io(io::Error::new(io::ErrorKind::NotFound, "not among the embedded files")))
    }
    fn open(&self, path: &Path) -> Result<(Box<dyn Stream + '_>, u64), ReadError> {
        let bytes = self.read(path)?;
        let len = bytes.len() as u64;
        Ok((Box::new(Cursor::new(bytes)), len))
    }
    fn recorded(&self, _path: &Path) -> Option<PathBuf> {
        None
    }
    fn exists(&self, path: &Path) -> bool {
        self.read(path).is_ok()
    }
}

/// Files held in memory by path, e.g. for feeding the loaders arbitrary
/// bytes: a path is found only as given (compared by component), and
/// nothing else exists.
pub(crate) struct Memory<'a>(pub &'a [(&'a str, &'a [u8])]);

impl Memory<'_> {
    fn find(&self, path: &Path) -> Option<&[u8]> {
        self.0.iter().find(|(p, _)| Path::new(p) == path).map(|(_, b)| *b)
    }
}

impl FileSource for Memory<'_> {
    fn read(&self, path: &Path) -> Result<Cow<'static, [u8]>, ReadError> {
        self.find(path)
            .map(|b| Cow::Owned(b.to_vec()))
            .ok_or_else(|| ReadError::Io(io::Error::new(io::ErrorKind::NotFound, "not among the files in memory")))
    }
    fn open(&self, path: &Path) -> Result<(Box<dyn Stream + '_>, u64), ReadError> {
        let bytes = self
            .find(path)
            .ok_or_else(|| ReadError::Io(io::Error::new(io::ErrorKind::NotFound, "not among the files in memory")))?;
        Ok((Box::new(Cursor::new(bytes)), bytes.len() as u64))
    }
    fn recorded(&self, path: &Path) -> Option<PathBuf> {
        Some(path.to_path_buf())
    }
    fn exists(&self, path: &Path) -> bool {
        self.find(path).is_some()
    }
}

/// Joins a path written inside a model file onto `dir`: backslashes (from
/// Windows exporters) become separators, absolute paths stay as they are
/// (and are then refused by [`Disk`] unless they lie under the root).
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

/// The disk, with some files already read: a kept file is handed over (and
/// forgotten) at its first read, any other is read from the disk.
pub(crate) struct Kept<'a> {
    disk: &'a Disk,
    files: std::cell::RefCell<Vec<(PathBuf, Vec<u8>)>>,
}

impl<'a> Kept<'a> {
    pub fn new(disk: &'a Disk, files: Vec<(PathBuf, Vec<u8>)>) -> Kept<'a> {
        Kept { disk, files: std::cell::RefCell::new(files) }
    }
}

impl FileSource for Kept<'_> {
    fn read(&self, path: &Path) -> Result<Cow<'static, [u8]>, ReadError> {
        let mut files = self.files.borrow_mut();
        match files.iter().position(|(p, _)| p == path) {
            Some(i) => Ok(Cow::Owned(files.swap_remove(i).1)),
            None => self.disk.read(path),
        }
    }
    fn open(&self, path: &Path) -> Result<(Box<dyn Stream + '_>, u64), ReadError> {
        let kept = {
            let mut files = self.files.borrow_mut();
            files.iter().position(|(p, _)| p == path).map(|i| files.swap_remove(i).1)
        };
        match kept {
            // The stream owns the bytes: they are freed when it is dropped.
            Some(bytes) => {
                let len = bytes.len() as u64;
                Ok((Box::new(Cursor::new(bytes)), len))
            }
            None => self.disk.open(path),
        }
    }
    fn recorded(&self, path: &Path) -> Option<PathBuf> {
        self.disk.recorded(path)
    }
    fn exists(&self, path: &Path) -> bool {
        self.files.borrow().iter().any(|(p, _)| p == path) || self.disk.exists(path)
    }
}
