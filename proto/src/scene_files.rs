//! Moving scene files that are larger than a frame: split them into
//! [`SceneFileChunk`]s on the master, reassemble and validate on the worker.
//!
//! Rules of a transfer: files are sent one after another, each as one or
//! more chunks in offset order (an empty file is one empty chunk); a path
//! appears once; the final chunk of the final file has `last` set. A scene
//! transfer carries at least one file.
//!
//! A built scene (a worker's tree-cache file) travels by the same rules as
//! one file named [`TREE_REL_PATH`] ([`tree_chunk`], [`TreeAssembler`]),
//! but is not held whole: each chunk's bytes go on to the receiver's file
//! as they arrive.

use std::collections::HashSet;

use crate::error::{ProtoError, Result};
use crate::messages::{ChunkData, Compression, SceneFile, SceneFileChunk};

/// Data bytes per chunk (1 MiB): far below [`crate::MAX_FRAME_BYTES`], small
/// enough that tile traffic is not stalled behind one chunk for long.
pub const SCENE_CHUNK_BYTES: usize = 1024 * 1024;

/// Default cap on the total size of one scene's files (4 GiB), for
/// [`SceneFileAssembler::new`].
pub const MAX_SCENE_BYTES: u64 = 4 * 1024 * 1024 * 1024;

/// The path a built scene's chunks name.
pub const TREE_REL_PATH: &str = "scene.tree";

/// Default cap on the size of one built scene (16 GiB, for
/// [`TreeAssembler::new`]): a tree-cache file holds about 55 bytes per
/// triangle, more than its files.
pub const MAX_TREE_BYTES: u64 = 4 * MAX_SCENE_BYTES;

/// Splits files into chunks of at most [`SCENE_CHUNK_BYTES`] file bytes,
/// lazily (so the master holds the files once, not twice). With
/// [`Compression::Lz4`] each chunk is packed where that makes it smaller:
/// OBJ text packs to about half, which halves a fresh worker's wait on a
/// slow link; PNG and JPEG textures stay raw. Yields nothing for an empty
/// slice.
pub fn chunk_scene_files(
    scene_id: u32,
    files: &[SceneFile],
    compression: Compression,
) -> impl Iterator<Item = SceneFileChunk> + '_ {
    let n_files = files.len();
    files.iter().enumerate().flat_map(move |(i, file)| {
        let len = file.bytes.len();
        let pieces = len.div_ceil(SCENE_CHUNK_BYTES).max(1);
        (0..pieces).map(move |p| {
            let start = p * SCENE_CHUNK_BYTES;
            let end = (start + SCENE_CHUNK_BYTES).min(len);
            SceneFileChunk {
                scene_id,
                rel_path: file.rel_path.clone(),
                offset: start as u64,
                total_len: len as u64,
                data: pack(&file.bytes[start..end], compression),
                last: i + 1 == n_files && p + 1 == pieces,
            }
        })
    })
}

/// The chunk of a built scene of `total_len` bytes holding `bytes` at
/// `offset` (at most [`SCENE_CHUNK_BYTES`] of them), packed as
/// [`chunk_scene_files`] packs files; `last` on the final one.
pub fn tree_chunk(
    scene_id: u32,
    offset: u64,
    total_len: u64,
    bytes: &[u8],
    compression: Compression,
    last: bool,
) -> SceneFileChunk {
    SceneFileChunk { scene_id, rel_path: TREE_REL_PATH.into(), offset, total_len, data: pack(bytes, compression), last }
}

/// Appends a packed chunk's bytes to `out`, its claimed length (at most a
/// chunk) checked before anything is sized by it and against what it
/// unpacks to; the error says why.
fn unpack_onto(len: u32, packed: &[u8], out: &mut Vec<u8>) -> std::result::Result<(), String> {
    let len = len as usize;
    if len > SCENE_CHUNK_BYTES {
        return Err(format!("a packed chunk of {len} bytes, more than a chunk"));
    }
    let at = out.len();
    out.resize(at + len, 0);
    match lz4_flex::block::decompress_into(packed, &mut out[at..]) {
        Ok(n) if n == len => Ok(()),
        Ok(n) => Err(format!("a packed chunk unpacked to {n} of {len} bytes")),
        Err(e) => Err(format!("a packed chunk does not unpack: {e}")),
    }
}

/// One chunk's bytes, packed if asked and strictly smaller.
fn pack(bytes: &[u8], compression: Compression) -> ChunkData {
    if compression == Compression::Lz4 && !bytes.is_empty() {
        let packed = lz4_flex::block::compress(bytes);
        if packed.len() < bytes.len() {
            return ChunkData::Lz4 { len: bytes.len() as u32, packed };
        }
    }
    ChunkData::Raw(bytes.to_vec())
}

/// Checks that a path from the wire is a safe relative path: non-empty,
/// forward slashes only, no leading `/`, no drive letters, no empty, `.`
/// or `..` components, no NUL. A worker can join it under its cache
/// directory without escaping it.
pub fn validate_rel_path(path: &str) -> Result<()> {
    let bad = |why: &str| Err(ProtoError::SceneTransfer(format!("bad path {path:?}: {why}")));
    if path.is_empty() {
        return bad("empty");
    }
    if path.contains('\\') || path.contains(':') || path.contains('\0') {
        return bad("contains a backslash, colon or NUL");
    }
    if path.starts_with('/') {
        return bad("absolute");
    }
    if path.split('/').any(|c| c.is_empty() || c == "." || c == "..") {
        return bad("empty, '.' or '..' component");
    }
    Ok(())
}

/// Reassembles one scene's chunks, enforcing the transfer rules and a cap
/// on the total size. Feed every [`SceneFileChunk`] to [`push`](Self::push).
#[derive(Debug)]
pub struct SceneFileAssembler {
    /// The scene whose chunks are accepted.
    scene_id: u32,
    /// Cap on the sum of all files' `total_len`.
    max_total: u64,
    /// Sum of the `total_len` of files started so far.
    claimed: u64,
    /// Files already complete.
    done_files: Vec<SceneFile>,
    /// The file being received and its announced length.
    current: Option<(SceneFile, u64)>,
    /// Paths seen, to reject duplicates.
    seen: HashSet<String>,
    /// Set once the `last` chunk has been accepted.
    finished: bool,
}

impl SceneFileAssembler {
    /// An assembler for `scene_id` that refuses transfers whose files add up
    /// to more than `max_total_bytes` (use [`MAX_SCENE_BYTES`] by default).
    pub fn new(scene_id: u32, max_total_bytes: u64) -> Self {
        SceneFileAssembler {
            scene_id,
            max_total: max_total_bytes,
            claimed: 0,
            done_files: Vec::new(),
            current: None,
            seen: HashSet::new(),
            finished: false,
        }
    }

    /// Accepts the next chunk. Returns `Some(files)` when the transfer is
    /// complete (the chunk had `last` set), `None` while more is expected,
    /// and [`ProtoError::SceneTransfer`] on any rule violation (after which
    /// the assembler should be dropped).
    pub fn push(&mut self, chunk: SceneFileChunk) -> Result<Option<Vec<SceneFile>>> {
        let fail = |why: String| Err(ProtoError::SceneTransfer(why));
        if chunk.scene_id != self.scene_id {
            return fail(format!("chunk for scene {} while receiving scene {}", chunk.scene_id, self.scene_id));
        }
        if self.finished {
            return fail("chunk after the last one".into());
        }
        let continues = matches!(&self.current, Some((f, _)) if f.rel_path == chunk.rel_path);
        if !continues {
            if let Some((file, total)) = self.current.take() {
                if file.bytes.len() as u64 != total {
                    return fail(format!("{:?} ended after {} of {total} bytes", file.rel_path, file.bytes.len()));
                }
                self.done_files.push(file);
            }
            validate_rel_path(&chunk.rel_path)?;
            if !self.seen.insert(chunk.rel_path.clone()) {
                return fail(format!("{:?} sent twice", chunk.rel_path));
            }
            if chunk.offset != 0 {
                return fail(format!("{:?} starts at offset {}", chunk.rel_path, chunk.offset));
            }
            self.claimed = self.claimed.saturating_add(chunk.total_len);
            if self.claimed > self.max_total {
                return fail(format!("scene files exceed the limit of {} bytes", self.max_total));
            }
            // Pre-size modestly: total_len is bounded by max_total but is still a claim.
            let cap = usize::try_from(chunk.total_len.min(SCENE_CHUNK_BYTES as u64 * 16)).unwrap_or(0);
            let file = SceneFile { rel_path: chunk.rel_path.clone(), bytes: Vec::with_capacity(cap) };
            self.current = Some((file, chunk.total_len));
        }
        let Some((file, total)) = self.current.as_mut() else {
            return fail("internal: no current file".into());
        };
        if chunk.total_len != *total {
            return fail(format!("{:?} changed its length mid-transfer", file.rel_path));
        }
        if chunk.offset != file.bytes.len() as u64 {
            return fail(format!(
                "{:?}: chunk at offset {}, expected {}",
                file.rel_path,
                chunk.offset,
                file.bytes.len()
            ));
        }
        if chunk.offset + chunk.data.len() > *total {
            return fail(format!("{:?}: data beyond its length {total}", file.rel_path));
        }
        match &chunk.data {
            ChunkData::Raw(bytes) => file.bytes.extend_from_slice(bytes),
            ChunkData::Lz4 { len, packed } => {
                if let Err(why) = unpack_onto(*len, packed, &mut file.bytes) {
                    return fail(format!("{:?}: {why}", file.rel_path));
                }
            }
        }
        if !chunk.last {
            return Ok(None);
        }
        if file.bytes.len() as u64 != *total {
            return fail(format!("{:?}: last chunk but only {} of {total} bytes", file.rel_path, file.bytes.len()));
        }
        self.finished = true;
        if let Some((file, _)) = self.current.take() {
            self.done_files.push(file);
        }
        Ok(Some(std::mem::take(&mut self.done_files)))
    }
}

/// Checks the chunks of one built scene and hands each one's bytes on, in
/// order, so the receiver holds one chunk at a time (plus one unpacking
/// buffer), never the whole file.
#[derive(Debug)]
pub struct TreeAssembler {
    scene_id: u32,
    max_total: u64,
    /// The length the first chunk announced.
    total: Option<u64>,
    received: u64,
    finished: bool,
    unpacked: Vec<u8>,
}

impl TreeAssembler {
    /// An assembler for `scene_id` that refuses a tree of more than
    /// `max_total_bytes` (use [`MAX_TREE_BYTES`] by default).
    pub fn new(scene_id: u32, max_total_bytes: u64) -> Self {
        TreeAssembler {
            scene_id,
            max_total: max_total_bytes,
            total: None,
            received: 0,
            finished: false,
            unpacked: Vec::new(),
        }
    }

    /// Accepts the next chunk and passes its bytes to `sink`. Returns
    /// `true` once the tree is complete (the chunk had `last` set and every
    /// byte announced has come), `false` while more is expected, and
    /// [`ProtoError::SceneTransfer`] on any rule violation or when `sink`
    /// fails (after which the assembler and what `sink` kept should be
    /// dropped).
    pub fn push(&mut self, chunk: SceneFileChunk, sink: &mut dyn FnMut(&[u8]) -> std::io::Result<()>) -> Result<bool> {
        let fail = |why: String| Err(ProtoError::SceneTransfer(format!("built scene: {why}")));
        if chunk.scene_id != self.scene_id {
            return fail(format!("chunk for scene {} while receiving scene {}", chunk.scene_id, self.scene_id));
        }
        if self.finished {
            return fail("chunk after the last one".into());
        }
        if chunk.rel_path != TREE_REL_PATH {
            return fail(format!("a chunk of {:?}", chunk.rel_path));
        }
        let total = *self.total.get_or_insert(chunk.total_len);
        if total != chunk.total_len {
            return fail("changed its length mid-transfer".into());
        }
        if total == 0 || total > self.max_total {
            return fail(format!("{total} bytes, not within 1..={}", self.max_total));
        }
        if chunk.offset != self.received {
            return fail(format!("chunk at offset {}, expected {}", chunk.offset, self.received));
        }
        let len = chunk.data.len();
        if len > SCENE_CHUNK_BYTES as u64 {
            return fail(format!("a chunk of {len} bytes, more than a chunk"));
        }
        if self.received + len > total {
            return fail(format!("data beyond its length {total}"));
        }
        let io = |e: std::io::Error| ProtoError::SceneTransfer(format!("built scene: cannot keep it: {e}"));
        match &chunk.data {
            ChunkData::Raw(bytes) => sink(bytes).map_err(io)?,
            ChunkData::Lz4 { len, packed } => {
                self.unpacked.clear();
                if let Err(why) = unpack_onto(*len, packed, &mut self.unpacked) {
                    return fail(why);
                }
                sink(&self.unpacked).map_err(io)?;
            }
        }
        self.received += len;
        if !chunk.last {
            return Ok(false);
        }
        if self.received != total {
            return fail(format!("last chunk but only {} of {total} bytes", self.received));
        }
        self.finished = true;
        self.unpacked = Vec::new();
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files() -> Vec<SceneFile> {
        vec![
            SceneFile {
                rel_path: "a/mesh.obj".into(),
                bytes: (0..(SCENE_CHUNK_BYTES * 2 + 17)).map(|i| i as u8).collect(),
            },
            SceneFile { rel_path: "a/empty.mtl".into(), bytes: vec![] },
            SceneFile { rel_path: "a/tex.png".into(), bytes: vec![7; 10] },
        ]
    }

    fn reassemble(chunks: Vec<SceneFileChunk>) -> Option<Vec<SceneFile>> {
        let mut asm = SceneFileAssembler::new(3, MAX_SCENE_BYTES);
        let mut out = None;
        for c in chunks {
            assert!(out.is_none());
            out = asm.push(c).expect("valid chunk");
        }
        out
    }

    #[test]
    fn round_trip() {
        let files = files();
        for compression in [Compression::None, Compression::Lz4] {
            let chunks: Vec<_> = chunk_scene_files(3, &files, compression).collect();
            assert_eq!(chunks.len(), 5);
            assert!(chunks.iter().all(|c| c.data.len() <= SCENE_CHUNK_BYTES as u64));
            assert_eq!(chunks.iter().filter(|c| c.last).count(), 1);
            assert_eq!(reassemble(chunks), Some(files.clone()), "{compression:?}");
        }
    }

    #[test]
    fn text_is_packed_and_noise_is_not() {
        let obj: Vec<u8> = (0..SCENE_CHUNK_BYTES + 5000).map(|i| b"v 0.125 1.5 -2\n"[i % 15]).collect();
        let mut noise = vec![0u8; 4096];
        let mut x = 0x9e37_79b9_u32;
        for b in &mut noise {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            *b = x as u8;
        }
        let files = vec![
            SceneFile { rel_path: "m.obj".into(), bytes: obj },
            SceneFile { rel_path: "t.png".into(), bytes: noise },
        ];
        let chunks: Vec<_> = chunk_scene_files(3, &files, Compression::Lz4).collect();
        let wire: usize = chunks.iter().map(|c| c.data.wire_len()).sum();
        assert!(matches!(chunks[0].data, ChunkData::Lz4 { .. }));
        assert!(matches!(chunks[2].data, ChunkData::Raw(_)), "incompressible bytes stay raw");
        assert!(wire < files[0].bytes.len() / 4, "{wire} bytes on the wire");
        assert_eq!(reassemble(chunks), Some(files));
    }

    #[test]
    fn bad_packed_chunks_rejected() {
        let files = vec![SceneFile { rel_path: "m.obj".into(), bytes: vec![b'v'; 3000] }];
        let good = chunk_scene_files(3, &files, Compression::Lz4).next().expect("one chunk");
        let ChunkData::Lz4 { packed, .. } = good.data.clone() else { panic!("packed") };
        let with = |data| SceneFileChunk { data, ..good.clone() };
        for (bad, why) in [
            (ChunkData::Lz4 { len: 2999, packed: packed.clone() }, "claims less than it unpacks to"),
            (ChunkData::Lz4 { len: 3000, packed: packed[..packed.len() / 2].to_vec() }, "truncated"),
            (ChunkData::Lz4 { len: u32::MAX, packed: packed.clone() }, "claims more than the file"),
            (ChunkData::Lz4 { len: 3000, packed: vec![0xff; 40] }, "garbage"),
        ] {
            let mut asm = SceneFileAssembler::new(3, MAX_SCENE_BYTES);
            assert!(asm.push(with(bad)).is_err(), "{why}");
        }
        // A claim over the chunk size, inside a file that is long enough.
        let big = vec![SceneFile { rel_path: "m.obj".into(), bytes: vec![b'v'; SCENE_CHUNK_BYTES * 3] }];
        let first = chunk_scene_files(3, &big, Compression::Lz4).next().expect("chunk");
        let ChunkData::Lz4 { packed, .. } = first.data.clone() else { panic!("packed") };
        let over = SceneFileChunk { data: ChunkData::Lz4 { len: SCENE_CHUNK_BYTES as u32 * 2, packed }, ..first };
        let mut asm = SceneFileAssembler::new(3, MAX_SCENE_BYTES);
        assert!(asm.push(over).is_err());
    }

    #[test]
    fn violations_rejected() {
        let files = files();
        let chunks: Vec<_> = chunk_scene_files(3, &files, Compression::None).collect();
        // Wrong scene.
        let mut asm = SceneFileAssembler::new(4, MAX_SCENE_BYTES);
        assert!(asm.push(chunks[0].clone()).is_err());
        // Skipped chunk.
        let mut asm = SceneFileAssembler::new(3, MAX_SCENE_BYTES);
        asm.push(chunks[0].clone()).expect("first");
        assert!(asm.push(chunks[2].clone()).is_err());
        // File cut short by the next file.
        let mut asm = SceneFileAssembler::new(3, MAX_SCENE_BYTES);
        asm.push(chunks[0].clone()).expect("first");
        assert!(asm.push(chunks[3].clone()).is_err());
        // Over the size cap.
        let mut asm = SceneFileAssembler::new(3, 1000);
        assert!(asm.push(chunks[0].clone()).is_err());
        // Duplicate path.
        let mut asm = SceneFileAssembler::new(3, MAX_SCENE_BYTES);
        asm.push(chunks[3].clone()).expect("empty file");
        let mut tex = chunks[4].clone();
        tex.last = false;
        asm.push(tex).expect("second file");
        assert!(asm.push(chunks[3].clone()).is_err());
        // Path escaping the cache.
        let mut evil = chunks[4].clone();
        evil.rel_path = "../../etc/passwd".into();
        let mut asm = SceneFileAssembler::new(3, MAX_SCENE_BYTES);
        assert!(asm.push(evil).is_err());
    }

    fn tree_chunks(bytes: &[u8], compression: Compression) -> Vec<SceneFileChunk> {
        let n = bytes.len().div_ceil(SCENE_CHUNK_BYTES);
        (0..n)
            .map(|i| {
                let (a, b) = (i * SCENE_CHUNK_BYTES, ((i + 1) * SCENE_CHUNK_BYTES).min(bytes.len()));
                tree_chunk(3, a as u64, bytes.len() as u64, &bytes[a..b], compression, i + 1 == n)
            })
            .collect()
    }

    fn take_tree(chunks: Vec<SceneFileChunk>, max: u64) -> Result<Vec<u8>> {
        let (mut asm, mut got, mut done) = (TreeAssembler::new(3, max), Vec::new(), false);
        for c in chunks {
            assert!(!done, "nothing after the last chunk");
            done = asm.push(c, &mut |b: &[u8]| {
                got.extend_from_slice(b);
                Ok(())
            })?;
        }
        assert!(done, "complete");
        Ok(got)
    }

    #[test]
    fn trees_round_trip_and_bad_tree_chunks_are_refused() {
        let tree: Vec<u8> = (0..SCENE_CHUNK_BYTES * 2 + 99).map(|i| (i / 7) as u8).collect();
        for compression in [Compression::None, Compression::Lz4] {
            let chunks = tree_chunks(&tree, compression);
            assert_eq!(chunks.len(), 3);
            assert_eq!(take_tree(chunks, MAX_TREE_BYTES).unwrap(), tree, "{compression:?}");
        }
        let good = tree_chunks(&tree, Compression::Lz4);
        let bad: Vec<(&str, Vec<SceneFileChunk>)> = vec![
            ("a chunk skipped", vec![good[0].clone(), good[2].clone()]),
            (
                "cut short",
                good[..2].iter().cloned().chain([SceneFileChunk { last: true, ..good[1].clone() }]).collect(),
            ),
            ("another length", vec![good[0].clone(), SceneFileChunk { total_len: 5 << 20, ..good[1].clone() }]),
            ("another path", vec![SceneFileChunk { rel_path: "x.obj".into(), ..good[0].clone() }]),
            ("another scene", vec![SceneFileChunk { scene_id: 4, ..good[0].clone() }]),
            (
                "garbage packed",
                vec![SceneFileChunk { data: ChunkData::Lz4 { len: 4096, packed: vec![0xff; 9] }, ..good[0].clone() }],
            ),
            ("after the last", good.iter().cloned().chain([good[2].clone()]).collect()),
        ];
        for (why, chunks) in bad {
            let mut asm = TreeAssembler::new(3, MAX_TREE_BYTES);
            let r = chunks.into_iter().try_for_each(|c| asm.push(c, &mut |_| Ok(())).map(|_| ()));
            let done_ok = r.is_ok() && asm.finished;
            assert!(!done_ok, "{why}: accepted");
        }
        assert!(take_tree(good.clone(), 1000).is_err(), "over the cap");
        let mut asm = TreeAssembler::new(3, MAX_TREE_BYTES);
        let err = asm.push(good[0].clone(), &mut |_| Err(std::io::Error::other("disk full"))).unwrap_err();
        assert!(err.to_string().contains("disk full"), "{err}");
    }

    #[test]
    fn rel_paths() {
        for ok in ["a.obj", "dir/sub/a.png", "x..y/z"] {
            assert!(validate_rel_path(ok).is_ok(), "{ok}");
        }
        for bad in ["", "/abs", "a//b", "./a", "a/../b", "..", "c:/x", "a\\b", "a/"] {
            assert!(validate_rel_path(bad).is_err(), "{bad}");
        }
    }
}
