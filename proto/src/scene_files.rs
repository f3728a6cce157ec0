//! Moving scene files that are larger than a frame: split them into
//! [`SceneFileChunk`]s on the master, reassemble and validate on the worker.
//!
//! Rules of a transfer: files are sent one after another, each as one or
//! more chunks in offset order (an empty file is one empty chunk); a path
//! appears once; the final chunk of the final file has `last` set. A scene
//! transfer carries at least one file.

use std::collections::HashSet;

use crate::error::{ProtoError, Result};
use crate::messages::{SceneFile, SceneFileChunk};

/// Data bytes per chunk (1 MiB): far below [`crate::MAX_FRAME_BYTES`], small
/// enough that tile traffic is not stalled behind one chunk for long.
pub const SCENE_CHUNK_BYTES: usize = 1024 * 1024;

/// Default cap on the total size of one scene's files (4 GiB), for
/// [`SceneFileAssembler::new`].
pub const MAX_SCENE_BYTES: u64 = 4 * 1024 * 1024 * 1024;

/// Splits files into chunks of at most [`SCENE_CHUNK_BYTES`] data bytes,
/// lazily (so the master holds the files once, not twice). Yields nothing
/// for an empty slice.
pub fn chunk_scene_files(scene_id: u32, files: &[SceneFile]) -> impl Iterator<Item = SceneFileChunk> + '_ {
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
                data: file.bytes[start..end].to_vec(),
                last: i + 1 == n_files && p + 1 == pieces,
            }
        })
    })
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
        if chunk.offset + chunk.data.len() as u64 > *total {
            return fail(format!("{:?}: data beyond its length {total}", file.rel_path));
        }
        file.bytes.extend_from_slice(&chunk.data);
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

    #[test]
    fn round_trip() {
        let files = files();
        let chunks: Vec<_> = chunk_scene_files(3, &files).collect();
        assert_eq!(chunks.len(), 5);
        assert!(chunks.iter().all(|c| c.data.len() <= SCENE_CHUNK_BYTES));
        assert_eq!(chunks.iter().filter(|c| c.last).count(), 1);
        let mut asm = SceneFileAssembler::new(3, MAX_SCENE_BYTES);
        let mut out = None;
        for c in chunks {
            assert!(out.is_none());
            out = asm.push(c).expect("valid chunk");
        }
        assert_eq!(out, Some(files));
    }

    #[test]
    fn violations_rejected() {
        let files = files();
        let chunks: Vec<_> = chunk_scene_files(3, &files).collect();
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
