//! The protected channel that follows the handshake: every frame
//! authenticated and, by default, encrypted, under keys only the two ends
//! of this one connection hold.
//!
//! Why these pieces: the two sides already share a token and have just
//! exchanged fresh nonces in a mutually authenticated handshake, so all
//! that is missing is keys and a record layer. The keys come from
//! HKDF-SHA256 (RFC 5869; salt = worker nonce || master nonce, input =
//! the token, one key per direction), the records from ChaCha20-Poly1305
//! (RFC 8439), both RustCrypto crates: a well-studied AEAD that is fast
//! in software on every CPU the workers run on, with no need for AES
//! instructions. A Noise handshake (`snow`) would add forward secrecy
//! through Diffie-Hellman, which a pre-shared token alone cannot give;
//! the threat model in SECURITY.md says what that means.
//!
//! A record's nonce is its 64-bit sequence number in its direction, which
//! the receiver knows, so it is not sent: a replayed, reordered, dropped or
//! altered frame fails authentication and ends the connection.

use chacha20poly1305::aead::{AeadInPlace, KeyInit};
use chacha20poly1305::{ChaCha20Poly1305, Key, Nonce, Tag};
use hkdf::Hkdf;
use serde::{Deserialize, Serialize};
use sha2::Sha256;

use crate::error::{ProtoError, Result};

/// Bytes the authentication tag adds to each protected frame.
pub const TAG_BYTES: usize = 16;

/// How frames are protected after the handshake. The master chooses; its
/// choice is covered by both proofs, so it cannot be changed on the way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ChannelMode {
    /// Authenticated and encrypted (ChaCha20-Poly1305): the default.
    Encrypted,
    /// Authenticated only (a Poly1305 tag over the plain frame): scenes
    /// and pixels can be read on the way, but not forged or replayed.
    Authenticated,
    /// Neither: for measuring the cost of protection on a trusted link.
    /// A worker accepts it only when told to.
    Plain,
}

impl ChannelMode {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ChannelMode::Encrypted => "encrypted",
            ChannelMode::Authenticated => "authenticated",
            ChannelMode::Plain => "plain",
        }
    }

    /// The byte the proofs cover.
    pub(crate) fn code(self) -> u8 {
        match self {
            ChannelMode::Encrypted => 1,
            ChannelMode::Authenticated => 2,
            ChannelMode::Plain => 3,
        }
    }
}

impl std::str::FromStr for ChannelMode {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "encrypted" => Ok(ChannelMode::Encrypted),
            "authenticated" => Ok(ChannelMode::Authenticated),
            "plain" => Ok(ChannelMode::Plain),
            _ => Err(format!("unknown channel mode `{s}` (encrypted, authenticated or plain)")),
        }
    }
}

impl std::fmt::Display for ChannelMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which end of the connection a channel is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The master: sends with the master-to-worker key.
    Master,
    /// A worker: sends with the worker-to-master key.
    Worker,
}

/// One direction's key and sequence number.
#[derive(Clone)]
struct Direction {
    cipher: ChaCha20Poly1305,
    seq: u64,
}

impl Direction {
    fn nonce(&mut self) -> Result<Nonce> {
        let seq = self.seq;
        // 2^64 frames never happen; refusing is still better than reusing a nonce.
        self.seq = seq.checked_add(1).ok_or(ProtoError::Forged("sequence numbers exhausted"))?;
        let mut n = [0u8; 12];
        n[..8].copy_from_slice(&seq.to_le_bytes());
        Ok(Nonce::from(n))
    }
}

/// The keys and sequence numbers of one connection.
#[derive(Clone)]
pub struct Channel {
    mode: ChannelMode,
    send: Direction,
    recv: Direction,
}

impl std::fmt::Debug for Channel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Channel({}, sent {}, received {})", self.mode, self.send.seq, self.recv.seq)
    }
}

fn key(token: &str, worker_nonce: &[u8; 32], master_nonce: &[u8; 32], info: &[u8]) -> ChaCha20Poly1305 {
    let mut salt = [0u8; 64];
    salt[..32].copy_from_slice(worker_nonce);
    salt[32..].copy_from_slice(master_nonce);
    let hk = Hkdf::<Sha256>::new(Some(&salt), token.as_bytes());
    let mut okm = [0u8; 32];
    // 32 bytes is far below HKDF-SHA256's limit of 8160.
    hk.expand(info, &mut okm).unwrap_or_else(|_| unreachable!("32 bytes are a valid HKDF length"));
    ChaCha20Poly1305::new(Key::from_slice(&okm))
}

impl Channel {
    /// The channel for `role` after a handshake that exchanged these nonces
    /// under `token`; both ends derive the same two keys.
    pub fn derive(
        token: &str,
        worker_nonce: &[u8; 32],
        master_nonce: &[u8; 32],
        role: Role,
        mode: ChannelMode,
    ) -> Self {
        let m2w = key(token, worker_nonce, master_nonce, b"rtrt-proto channel v1 master to worker");
        let w2m = key(token, worker_nonce, master_nonce, b"rtrt-proto channel v1 worker to master");
        let (send, recv) = match role {
            Role::Master => (m2w, w2m),
            Role::Worker => (w2m, m2w),
        };
        Channel { mode, send: Direction { cipher: send, seq: 0 }, recv: Direction { cipher: recv, seq: 0 } }
    }

    /// The mode agreed in the handshake.
    pub fn mode(&self) -> ChannelMode {
        self.mode
    }

    /// Bytes each frame grows by on the wire.
    pub fn overhead(&self) -> usize {
        match self.mode {
            ChannelMode::Plain => 0,
            _ => TAG_BYTES,
        }
    }

    /// Protects the next outgoing payload in place and returns the tag to
    /// append (none in plain mode).
    pub fn seal(&mut self, payload: &mut [u8]) -> Result<Option<[u8; TAG_BYTES]>> {
        let forged = |_| ProtoError::Forged("cannot seal");
        let tag = match self.mode {
            ChannelMode::Plain => return Ok(None),
            ChannelMode::Encrypted => {
                let n = self.send.nonce()?;
                self.send.cipher.encrypt_in_place_detached(&n, b"", payload).map_err(forged)?
            }
            ChannelMode::Authenticated => {
                let n = self.send.nonce()?;
                self.send.cipher.encrypt_in_place_detached(&n, payload, &mut []).map_err(forged)?
            }
        };
        Ok(Some(tag.into()))
    }

    /// Checks (and in encrypted mode decrypts, in place) the next incoming
    /// frame body: payload then tag. Returns the payload's length.
    pub fn open(&mut self, body: &mut [u8]) -> Result<usize> {
        if self.mode == ChannelMode::Plain {
            return Ok(body.len());
        }
        let bad = ProtoError::Forged("a frame failed authentication (forged, replayed, reordered or corrupted)");
        let Some(len) = body.len().checked_sub(TAG_BYTES) else { return Err(bad) };
        let (payload, tag) = body.split_at_mut(len);
        let tag = Tag::clone_from_slice(tag);
        let n = self.recv.nonce()?;
        let ok = match self.mode {
            ChannelMode::Encrypted => self.recv.cipher.decrypt_in_place_detached(&n, b"", payload, &tag),
            _ => self.recv.cipher.decrypt_in_place_detached(&n, payload, &mut [], &tag),
        };
        ok.map_err(|_| bad)?;
        Ok(len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(mode: ChannelMode) -> (Channel, Channel) {
        let (w, m) = ([1u8; 32], [2u8; 32]);
        (Channel::derive("tok", &w, &m, Role::Master, mode), Channel::derive("tok", &w, &m, Role::Worker, mode))
    }

    fn frame(c: &mut Channel, msg: &[u8]) -> Vec<u8> {
        let mut body = msg.to_vec();
        if let Some(tag) = c.seal(&mut body).unwrap() {
            body.extend_from_slice(&tag);
        }
        body
    }

    #[test]
    fn frames_round_trip_and_encryption_hides_them() {
        for mode in [ChannelMode::Encrypted, ChannelMode::Authenticated, ChannelMode::Plain] {
            let (mut master, mut worker) = pair(mode);
            for msg in [&b"scene bytes"[..], b"", b"pixels pixels pixels"] {
                let mut body = frame(&mut master, msg);
                assert_eq!(body.len(), msg.len() + master.overhead());
                if mode == ChannelMode::Encrypted && !msg.is_empty() {
                    assert_ne!(&body[..msg.len()], msg, "encrypted");
                }
                let n = worker.open(&mut body).unwrap();
                assert_eq!(&body[..n], msg, "{mode}");
            }
        }
    }

    #[test]
    fn forged_replayed_reordered_and_reflected_frames_fail() {
        for mode in [ChannelMode::Encrypted, ChannelMode::Authenticated] {
            let (mut master, mut worker) = pair(mode);
            let first = frame(&mut master, b"job 1");
            let second = frame(&mut master, b"job 2");
            // Reordered.
            assert!(worker.clone().open(&mut second.clone()).is_err(), "{mode}");
            // Altered.
            let mut bad = first.clone();
            bad[0] ^= 1;
            assert!(worker.clone().open(&mut bad).is_err(), "{mode}");
            // Reflected: a frame the worker itself sent, fed back to it.
            let mut own = frame(&mut worker.clone(), b"result");
            assert!(worker.clone().open(&mut own).is_err(), "{mode}");
            // In order it works; replayed it does not.
            worker.open(&mut first.clone()).unwrap();
            assert!(worker.clone().open(&mut first.clone()).is_err(), "{mode}");
            worker.open(&mut second.clone()).unwrap();
            // Another token, or other nonces, give other keys.
            let mut other = Channel::derive("tok2", &[1; 32], &[2; 32], Role::Worker, mode);
            assert!(other.open(&mut frame(&mut pair(mode).0, b"x")).is_err());
            let mut other = Channel::derive("tok", &[9; 32], &[2; 32], Role::Worker, mode);
            assert!(other.open(&mut frame(&mut pair(mode).0, b"x")).is_err());
        }
    }
}
