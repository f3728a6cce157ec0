//! Hashes that must come out identical on every machine: the scene content
//! hash (SHA-256) and the tile pixel hash (FNV-1a 64).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// SHA-256 identity of a scene's files (or of a builtin scene's name).
///
/// Workers key their scene cache by it and announce what they hold in
/// [`crate::WorkerHello::cached_scenes`]; equal hashes mean equal contents.
/// Displays (and parses) as 64 lowercase hex digits.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct ContentHash(pub [u8; 32]);

/// Domain separation so a file-set hash can never equal a builtin-name hash.
const FILES_DOMAIN: &[u8] = b"rtrt scene files v1\0";
const BUILTIN_DOMAIN: &[u8] = b"rtrt builtin scene v1\0";

impl ContentHash {
    /// The raw 32 bytes.
    pub fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }

    /// 64 lowercase hex digits (same as `Display`), e.g. for a cache directory name.
    pub fn to_hex(&self) -> String {
        to_hex(&self.0)
    }
}

impl fmt::Display for ContentHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_hex())
    }
}

impl fmt::Debug for ContentHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ContentHash({})", self.to_hex())
    }
}

/// Why a string is not a [`ContentHash`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("not a content hash: expected 64 hex digits")]
pub struct ParseContentHashError;

impl FromStr for ContentHash {
    type Err = ParseContentHashError;

    /// Parses 64 hex digits (either case).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.as_bytes();
        if s.len() != 64 {
            return Err(ParseContentHashError);
        }
        let mut out = [0u8; 32];
        for (i, pair) in s.chunks_exact(2).enumerate() {
            let hi = hex_val(pair[0]).ok_or(ParseContentHashError)?;
            let lo = hex_val(pair[1]).ok_or(ParseContentHashError)?;
            out[i] = (hi << 4) | lo;
        }
        Ok(ContentHash(out))
    }
}

fn hex_val(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// Lowercase hex of arbitrary bytes.
pub(crate) fn to_hex(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(bytes.len() * 2);
    for &b in bytes {
        s.push(DIGITS[usize::from(b >> 4)] as char);
        s.push(DIGITS[usize::from(b & 0x0f)] as char);
    }
    s
}

/// SHA-256 of a set of scene files, independent of the order they are given in.
///
/// The files are sorted by relative path; each contributes its path length
/// (u64 LE), path bytes, content length (u64 LE) and content, so no two
/// different file sets hash alike by shifting bytes between path and content.
/// Use forward slashes in `rel_path` on every platform, or hashes will differ.
pub fn content_hash_files<P: AsRef<str>, B: AsRef<[u8]>>(files: &[(P, B)]) -> ContentHash {
    let mut sorted: Vec<(&str, &[u8])> = files.iter().map(|(p, b)| (p.as_ref(), b.as_ref())).collect();
    sorted.sort_unstable_by(|a, b| a.0.cmp(b.0));
    let mut h = Sha256::new();
    h.update(FILES_DOMAIN);
    h.update((sorted.len() as u64).to_le_bytes());
    for (path, bytes) in sorted {
        h.update((path.len() as u64).to_le_bytes());
        h.update(path.as_bytes());
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    }
    ContentHash(h.finalize().into())
}

/// [`content_hash_files`] of assembled [`crate::SceneFile`]s: the worker's
/// check that a received transfer matches [`crate::MasterMsg::LoadScene`]'s hash.
pub fn content_hash_scene_files(files: &[crate::SceneFile]) -> ContentHash {
    let pairs: Vec<(&str, &[u8])> = files.iter().map(|f| (f.rel_path.as_str(), f.bytes.as_slice())).collect();
    content_hash_files(&pairs)
}

/// The content hash of a builtin (procedurally generated) scene: SHA-256 of
/// its name, domain-separated from [`content_hash_files`]. Bump the name (or
/// [`crate::PROTOCOL_VERSION`]) when a builtin's geometry changes.
pub fn content_hash_builtin(name: &str) -> ContentHash {
    let mut h = Sha256::new();
    h.update(BUILTIN_DOMAIN);
    h.update(name.as_bytes());
    ContentHash(h.finalize().into())
}

/// Stable 64-bit hash of tile pixels: FNV-1a 64.
///
/// Chosen because it is defined byte by byte (no endianness, word size or
/// SIMD path can change the result), is a dozen lines with published test
/// vectors, and is fast enough for tiles (about a byte per cycle). It detects
/// accidental differences; it is not a defence against a malicious peer
/// (authentication is what keeps those out).
pub fn pixels_hash(bytes: &[u8]) -> u64 {
    pixels_hash_continue(FNV_OFFSET, bytes)
}

/// The FNV-1a 64 offset basis: the state [`pixels_hash`] starts from.
pub(crate) const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// [`pixels_hash`] continued from state `h` over more bytes, so that
/// hashing `a` then `b` equals `pixels_hash` of their concatenation.
pub(crate) fn pixels_hash_continue(mut h: u64, bytes: &[u8]) -> u64 {
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(PRIME);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_published_vectors() {
        assert_eq!(pixels_hash(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(pixels_hash(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(pixels_hash(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn content_hash_order_independent_and_unambiguous() {
        let a = content_hash_files(&[("a.obj", b"xy".as_slice()), ("b.mtl", b"z")]);
        let b = content_hash_files(&[("b.mtl", b"z".as_slice()), ("a.obj", b"xy")]);
        assert_eq!(a, b);
        let c = content_hash_files(&[("a.obj", b"x".as_slice()), ("b.mtl", b"yz")]);
        assert_ne!(a, c);
        assert_ne!(content_hash_builtin("cornell"), content_hash_builtin("sponza"));
        let files = [
            crate::SceneFile { rel_path: "b.mtl".into(), bytes: b"z".to_vec() },
            crate::SceneFile { rel_path: "a.obj".into(), bytes: b"xy".to_vec() },
        ];
        assert_eq!(content_hash_scene_files(&files), a);
    }

    #[test]
    fn content_hash_known_value_and_hex_round_trip() {
        let h = content_hash_files::<&str, &[u8]>(&[]);
        let s = h.to_string();
        assert_eq!(s.len(), 64);
        assert_eq!(s.parse::<ContentHash>(), Ok(h));
        assert_eq!(s.to_uppercase().parse::<ContentHash>(), Ok(h));
        assert!("zz".parse::<ContentHash>().is_err());
        assert!(s[..63].parse::<ContentHash>().is_err());
        let mut bad = s.clone();
        bad.replace_range(0..1, "g");
        assert!(bad.parse::<ContentHash>().is_err());
    }
}
