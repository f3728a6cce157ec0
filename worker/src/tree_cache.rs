//! Built scenes kept on disk: the kd-tree, the triangle records in leaf
//! order and the rest of a [`PreparedScene`], so that the next start of the
//! same scene reads them in one pass instead of loading and building.
//!
//! A file is named by its [`TreeKey`]: the scene's content hash, which
//! scene of those files it is, and the build options. Inside, a header
//! repeats the key and says which layout ([`FILE_VERSION`],
//! [`rtrt_core::SNAPSHOT_VERSION`]) and which program wrote it
//! ([`program_identity`], a digest of its executable: another build of the
//! program may build another tree, and every worker of a cluster must
//! trace the same one, so a file is shared only between copies of one
//! build, on any machine);
//! then the snapshot ([`PreparedScene::write_snapshot`]) and its CRC-32
//! (corruption is what it must catch: the key is in the header, and the
//! snapshot's checks keep even a crafted file from making an unsound
//! scene). A file whose header differs, that is shorter or longer than its
//! header says, whose checksum does not match, or whose scene does not pass
//! the snapshot's checks is never used: [`load`] says why and the caller
//! builds the scene again (and overwrites the file).
//!
//! A master ships such a file to a fresh worker of the same build
//! ([`open_to_ship`]); the worker checks what it received as it checks its
//! own files before it keeps it ([`adopt`]).
//!
//! Writes go to a temporary file in the same folder, renamed into place
//! when complete, so a reader never sees half a file; nodes sharing the
//! folder may write the same entry at once. A folder that cannot be
//! written costs the caller a log line, never the scene.

use std::io::{BufRead, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use rtrt_core::{BuildOptions, PreparedScene};
use rtrt_proto::{ContentHash, SceneRef};
use sha2::{Digest, Sha256};

/// The layout of the file around the snapshot; bump it when that changes.
pub const FILE_VERSION: u32 = 2;

const MAGIC: &[u8; 16] = b"rtrt tree cache\0";
/// Magic, two versions, key, program, body length.
const HEADER: usize = 16 + 4 + 4 + 32 + 32 + 8;
/// The CRC-32 of the snapshot.
const TRAILER: usize = 4;

/// What names one cached scene: a digest of the content hash, the scene
/// among those files and the build options.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TreeKey([u8; 32]);

impl TreeKey {
    /// The key of `scene` (of the files hashing to `hash`) built with `opts`.
    pub fn new(hash: &ContentHash, scene: &SceneRef, opts: &BuildOptions) -> TreeKey {
        let mut h = Sha256::new();
        h.update(b"rtrt tree cache key v1\0");
        h.update(hash.as_bytes());
        let text = |h: &mut Sha256, s: &str| {
            h.update((s.len() as u64).to_le_bytes());
            h.update(s.as_bytes());
        };
        match scene {
            SceneRef::Builtin(name) => {
                text(&mut h, "builtin");
                text(&mut h, name);
            }
            SceneRef::Manifest { manifest_rel, name } => {
                text(&mut h, "manifest");
                text(&mut h, manifest_rel);
                text(&mut h, name);
            }
            SceneRef::Obj { rel } => {
                text(&mut h, "obj");
                text(&mut h, rel);
            }
        }
        // Every option that can change the tree; `parallel` cannot.
        let BuildOptions {
            traversal_cost,
            intersect_cost,
            empty_bonus,
            max_depth,
            binned_min_tris,
            parallel: _,
            leaf_order,
            source_index,
        } = *opts;
        for f in [traversal_cost, intersect_cost, empty_bonus] {
            h.update(f.to_bits().to_le_bytes());
        }
        h.update(max_depth.map_or(u64::MAX, u64::from).to_le_bytes());
        h.update((binned_min_tris as u64).to_le_bytes());
        h.update([leaf_order as u8, source_index as u8]);
        TreeKey(h.finalize().into())
    }

    /// The file this key's scene is kept in under `dir`.
    pub fn path_in(&self, dir: &Path) -> PathBuf {
        let hex: String = self.0.iter().map(|b| format!("{b:02x}")).collect();
        dir.join(format!("{hex}.tree"))
    }
}

/// Which program this is, as far as the tree it builds goes: the SHA-256
/// of its version and its executable's bytes, the same for copies of one
/// build on every machine (a rebuild of the same source may differ, and
/// then shares nothing). Where the executable cannot be read, a digest
/// of fresh random bytes: that process then shares no file with any other.
/// Computed once, on first use (about 0.1 s for a 63 MB release executable
/// with its line tables; [`start_program_identity`] hides it).
pub fn program_identity() -> [u8; 32] {
    static ID: OnceLock<[u8; 32]> = OnceLock::new();
    *ID.get_or_init(|| {
        let mut h = Sha256::new();
        h.update(b"rtrt program v2\0");
        h.update(env!("CARGO_PKG_VERSION").as_bytes());
        let hashed = std::env::current_exe().and_then(std::fs::File::open).and_then(|mut f| {
            let mut buf = vec![0u8; 1 << 20];
            loop {
                match f.read(&mut buf)? {
                    0 => return Ok(()),
                    n => h.update(&buf[..n]),
                }
            }
        });
        if let Err(e) = hashed {
            tracing::warn!("cannot read this program's executable ({e}): its tree cache files are its own");
            use std::hash::BuildHasher;
            let state = std::collections::hash_map::RandomState::new();
            h.update(state.hash_one(unique_suffix()).to_le_bytes());
            h.update(std::collections::hash_map::RandomState::new().hash_one(0u8).to_le_bytes());
        }
        h.finalize().into()
    })
}

/// Starts computing [`program_identity`] on a thread of its own, so that
/// it is ready (or nearly) when the tree cache is first used: reading the
/// executable takes as long as reading a mid-sized scene's files.
pub fn start_program_identity() {
    let _ = std::thread::Builder::new().name("rtrt-identity".into()).spawn(program_identity);
}

fn header(key: &TreeKey, body_len: u64) -> [u8; HEADER] {
    header_of(key, &program_identity(), body_len)
}

fn header_of(key: &TreeKey, program: &[u8; 32], body_len: u64) -> [u8; HEADER] {
    let mut b = [0u8; HEADER];
    b[..16].copy_from_slice(MAGIC);
    b[16..20].copy_from_slice(&FILE_VERSION.to_le_bytes());
    b[20..24].copy_from_slice(&rtrt_core::SNAPSHOT_VERSION.to_le_bytes());
    b[24..56].copy_from_slice(&key.0);
    b[56..88].copy_from_slice(program);
    b[88..96].copy_from_slice(&body_len.to_le_bytes());
    b
}

/// A scene read from the cache, and how long reading it took.
pub struct Cached {
    /// The scene, checked.
    pub scene: PreparedScene,
    /// The file it came from.
    pub path: PathBuf,
    /// Wall time of the read, in ms.
    pub read_ms: f64,
    /// Bytes read.
    pub bytes: u64,
}

/// The scene kept for `key` in `dir`: `Ok(None)` when there is no such
/// file, `Err` (why) when there is one that cannot be used.
pub fn load(dir: &Path, key: &TreeKey) -> Result<Option<Cached>, String> {
    let path = key.path_in(dir);
    let file = match std::fs::File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    load_from(file, path, key).map(Some)
}

/// The scene in `file` (at `path`), checked as [`load`] checks it.
fn load_from(file: std::fs::File, path: PathBuf, key: &TreeKey) -> Result<Cached, String> {
    let t0 = Instant::now();
    let fail = |why: &str| format!("{}: {why}", path.display());
    let meta = file.metadata().map_err(|e| fail(&e.to_string()))?;
    if !meta.is_file() {
        return Err(fail("not a regular file"));
    }
    let mut r = std::io::BufReader::with_capacity(64 << 10, file);
    let mut head = [0u8; HEADER];
    r.read_exact(&mut head).map_err(|_| fail("shorter than its header"))?;
    let body_len = u64::from_le_bytes(head[88..96].try_into().expect("eight bytes"));
    if head[..HEADER - 8] != header(key, 0)[..HEADER - 8] {
        return Err(fail("written for another scene, build or program"));
    }
    if body_len.checked_add((HEADER + TRAILER) as u64) != Some(meta.len()) {
        return Err(fail("truncated or of the wrong length"));
    }
    // The arrays are read straight into place; the checksum of a piece
    // runs on a second thread while the next piece is read.
    let mut crc = crc32fast::Hasher::new();
    // Small fields come from the buffer; an array's piece is read from the
    // file into place (after what the buffer still holds), copied once.
    let mut source = |buf: &mut [u8]| -> Result<(), String> {
        let held = r.buffer().len();
        if buf.len() <= held || buf.len() < r.capacity() {
            return r.read_exact(buf).map_err(|e| e.to_string());
        }
        buf[..held].copy_from_slice(r.buffer());
        r.consume(held);
        r.get_mut().read_exact(&mut buf[held..]).map_err(|e| e.to_string())
    };
    let scene = PreparedScene::read_snapshot(&mut source, &mut |b: &[u8]| crc.update(b), body_len);
    let scene = scene.map_err(|e| fail(&e.to_string()))?;
    let mut sum = [0u8; TRAILER];
    r.read_exact(&mut sum).map_err(|_| fail("truncated"))?;
    if sum != crc.finalize().to_le_bytes() {
        return Err(fail("checksum mismatch"));
    }
    Ok(Cached { scene, path, read_ms: t0.elapsed().as_secs_f64() * 1e3, bytes: meta.len() })
}

/// The entry for `key` in `dir`, opened to be sent to a worker whose
/// [`program_identity`] is `program`, with its length: `Ok(None)` when
/// there is none, or the one there names another scene, build options,
/// layout or program, or is not as long as its header says (the worker
/// checks the rest). The open file stays the one checked even if the entry
/// is replaced meanwhile.
pub fn open_to_ship(dir: &Path, key: &TreeKey, program: &[u8; 32]) -> Result<Option<(std::fs::File, u64)>, String> {
    let path = key.path_in(dir);
    let mut file = match std::fs::File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let meta = file.metadata().map_err(|e| format!("{}: {e}", path.display()))?;
    let mut head = [0u8; HEADER];
    if !meta.is_file() || file.read_exact(&mut head).is_err() {
        return Ok(None);
    }
    let body_len = u64::from_le_bytes(head[88..96].try_into().expect("eight bytes"));
    let fits = head[..HEADER - 8] == header_of(key, program, 0)[..HEADER - 8]
        && body_len.checked_add((HEADER + TRAILER) as u64) == Some(meta.len());
    if !fits {
        return Ok(None);
    }
    file.seek(SeekFrom::Start(0)).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(Some((file, meta.len())))
}

/// Checks the file `received` (in `dir`, e.g. a tree a master sent) as
/// [`load`] checks an entry and, when it passes, makes it the entry for
/// `key`; a file that fails is removed. Returns the scene.
pub fn adopt(dir: &Path, received: &Path, key: &TreeKey) -> Result<Cached, String> {
    let checked = std::fs::File::open(received)
        .map_err(|e| format!("{}: {e}", received.display()))
        .and_then(|f| load_from(f, received.to_path_buf(), key));
    let mut cached = match checked {
        Ok(c) => c,
        Err(e) => {
            let _ = std::fs::remove_file(received);
            return Err(e);
        }
    };
    let path = key.path_in(dir);
    if let Err(e) = std::fs::rename(received, &path) {
        // The scene is sound; only keeping it failed.
        let _ = std::fs::remove_file(received);
        tracing::warn!("cannot keep the received tree at {}: {e}", path.display());
    }
    cached.path = path;
    Ok(cached)
}

/// A temporary file in `dir` (made if missing) to receive a tree into,
/// for [`adopt`].
pub fn receiving_file(dir: &Path) -> std::io::Result<(std::fs::File, PathBuf)> {
    std::fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(".tmp-{}", unique_suffix()));
    Ok((std::fs::File::create(&tmp)?, tmp))
}

/// Writes `scene` as the entry for `key` in `dir` (made if missing),
/// atomically; returns the file and its size.
pub fn save(dir: &Path, key: &TreeKey, scene: &PreparedScene) -> Result<(PathBuf, u64), String> {
    let path = key.path_in(dir);
    let tmp = dir.join(format!(".tmp-{}", unique_suffix()));
    let write = || -> std::io::Result<u64> {
        std::fs::create_dir_all(dir)?;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&header(key, 0))?;
        let mut crc = crc32fast::Hasher::new();
        let mut len = 0u64;
        scene.write_snapshot(&mut |piece: &[u8]| {
            crc.update(piece);
            len += piece.len() as u64;
            f.write_all(piece)
        })?;
        f.write_all(&crc.finalize().to_le_bytes())?;
        f.seek(SeekFrom::Start(0))?;
        f.write_all(&header(key, len))?;
        drop(f);
        std::fs::rename(&tmp, &path)?;
        Ok(len + (HEADER + TRAILER) as u64)
    };
    write().map(|n| (path.clone(), n)).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot write the tree cache at {}: {e}", path.display())
    })
}

/// A temporary-file suffix no other process writing the same folder uses
/// at the same time (containers sharing a volume may all be pid 1).
fn unique_suffix() -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    format!("{}-{nanos}-{}", std::process::id(), NEXT.fetch_add(1, Ordering::Relaxed))
}

/// Where the tree cache is when the scene cache is `scene_cache`: its
/// `trees` folder.
pub fn beside(scene_cache: &Path) -> PathBuf {
    scene_cache.join("trees")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> PreparedScene {
        let d = rtrt_scenes::load_scene("builtin:cornell").unwrap().desc;
        PreparedScene::build(d).unwrap()
    }

    fn key(name: &str) -> TreeKey {
        TreeKey::new(&rtrt_proto::content_hash_builtin(name), &SceneRef::Builtin(name.into()), &BuildOptions::default())
    }

    #[test]
    fn saved_scenes_load_and_bad_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let (s, k) = (scene(), key("cornell"));
        assert!(load(dir.path(), &k).unwrap().is_none());
        let (path, n) = save(dir.path(), &k, &s).unwrap();
        assert_eq!(std::fs::metadata(&path).unwrap().len(), n);
        let got = load(dir.path(), &k).unwrap().unwrap().scene;
        assert_eq!(
            (got.shading.corners, got.tree.nodes, got.tree.items),
            (s.shading.corners.clone(), s.tree.nodes.clone(), s.tree.items.clone())
        );
        // Other options or another scene: another file.
        let mut opts = BuildOptions::default();
        opts.traversal_cost += 1.0;
        let other =
            TreeKey::new(&rtrt_proto::content_hash_builtin("cornell"), &SceneRef::Builtin("cornell".into()), &opts);
        assert_ne!(other.path_in(dir.path()), path);
        assert!(load(dir.path(), &other).unwrap().is_none());
        assert_ne!(key("default"), k);
        // A foreign file under this key's name, truncations, a flipped byte.
        let bytes = std::fs::read(&path).unwrap();
        std::fs::copy(&path, other.path_in(dir.path())).unwrap();
        let err = load(dir.path(), &other).err().unwrap();
        assert!(err.contains("another"), "{err}");
        for cut in [0, 10, HEADER, HEADER + 100, bytes.len() - 1] {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            assert!(load(dir.path(), &k).is_err(), "cut at {cut}");
        }
        let mut flipped = bytes.clone();
        flipped[HEADER + 200] ^= 1;
        std::fs::write(&path, &flipped).unwrap();
        let err = load(dir.path(), &k).err().unwrap();
        assert!(err.contains("checksum") || err.contains("snapshot") || err.contains("range"), "{err}");
        // Saving again replaces the bad file; nothing temporary is left.
        save(dir.path(), &k, &s).unwrap();
        assert!(load(dir.path(), &k).unwrap().is_some());
        let names: Vec<String> =
            std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
        assert!(names.iter().all(|n| n.ends_with(".tree")), "{names:?}");
    }

    #[test]
    fn only_an_entry_of_the_askers_program_is_shipped_and_only_a_sound_one_adopted() {
        let (from, to) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (s, k) = (scene(), key("cornell"));
        assert!(open_to_ship(from.path(), &k, &program_identity()).unwrap().is_none(), "no entry");
        let (path, n) = save(from.path(), &k, &s).unwrap();
        let mut other = program_identity();
        other[0] ^= 1;
        assert!(open_to_ship(from.path(), &k, &other).unwrap().is_none(), "another program's");
        assert!(open_to_ship(from.path(), &key("default"), &program_identity()).unwrap().is_none(), "another key's");
        let (mut f, len) = open_to_ship(from.path(), &k, &program_identity()).unwrap().expect("shipped");
        assert_eq!(len, n);
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).unwrap();
        assert_eq!(bytes, std::fs::read(&path).unwrap(), "from its first byte");
        // A file shorter or longer than its header says is not shipped.
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        assert!(open_to_ship(from.path(), &k, &program_identity()).unwrap().is_none());
        // Received: a flipped byte is refused and removed, a sound file becomes the entry.
        let (mut rx, tmp) = receiving_file(to.path()).unwrap();
        let mut flipped = bytes.clone();
        flipped[HEADER + 64] ^= 0x10;
        rx.write_all(&flipped).unwrap();
        drop(rx);
        assert!(adopt(to.path(), &tmp, &k).is_err());
        assert!(!tmp.exists() && load(to.path(), &k).unwrap().is_none());
        let (mut rx, tmp) = receiving_file(to.path()).unwrap();
        rx.write_all(&bytes).unwrap();
        drop(rx);
        let got = adopt(to.path(), &tmp, &k).unwrap();
        assert_eq!((got.path.clone(), got.scene.tree.nodes), (k.path_in(to.path()), s.tree.nodes.clone()));
        assert!(!tmp.exists() && load(to.path(), &k).unwrap().is_some());
    }

    #[test]
    fn a_folder_that_cannot_be_written_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("file");
        std::fs::write(&blocker, b"x").unwrap();
        let err = save(&blocker.join("trees"), &key("cornell"), &scene()).unwrap_err();
        assert!(err.contains("cannot write the tree cache"), "{err}");
        assert!(
            load(&blocker.join("trees"), &key("cornell")).is_err()
                || load(&blocker.join("trees"), &key("cornell")).unwrap().is_none()
        );
    }
}
