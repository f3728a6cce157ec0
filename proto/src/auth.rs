//! Shared-token mutual authentication.
//!
//! Each side sends a fresh random 32-byte nonce and proves the token by
//! answering the other's: `HMAC-SHA256(key = token, msg = label ||
//! theirs || ours || channel mode || worker name)`, where the label says
//! which side made the proof. The token never crosses the wire; binding
//! both nonces makes every proof good for one connection only; binding the
//! name stops a proof from serving under another worker's name; the
//! channel mode cannot be downgraded on the way; and since a master's
//! proof and a worker's carry different labels, neither can be reflected
//! back as the other's.

use hmac::{Hmac, Mac};
use rand::{rngs::OsRng, RngCore};
use sha2::Sha256;

use crate::channel::ChannelMode;

type HmacSha256 = Hmac<Sha256>;

/// Which side made a proof; part of what the MAC covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prover {
    /// The master, answering the worker's nonce.
    Master,
    /// The worker, answering the master's nonce.
    Worker,
}

impl Prover {
    fn label(self) -> &'static [u8] {
        match self {
            Prover::Master => b"rtrt-proto master proof v2\0",
            Prover::Worker => b"rtrt-proto worker proof v2\0",
        }
    }
}

/// A fresh challenge nonce: 32 bytes from the operating system's CSPRNG.
pub fn new_nonce() -> [u8; 32] {
    let mut nonce = [0u8; 32];
    OsRng.fill_bytes(&mut nonce);
    nonce
}

/// A new shared token: 32 bytes of OS randomness as 64 lowercase hex digits.
pub fn random_token() -> String {
    let mut bytes = [0u8; 32];
    OsRng.fill_bytes(&mut bytes);
    crate::hash::to_hex(&bytes)
}

/// Fewest characters a token given for a master reachable from other
/// machines must have.
pub const MIN_TOKEN_CHARS: usize = 24;

/// Fewest distinct characters such a token must have.
pub const MIN_TOKEN_DISTINCT: usize = 10;

/// Why `token` is too weak to guard a master reachable from other machines,
/// or `None` when it is long and varied enough. A peer posing as a master
/// gets one proof it can test guesses against offline, so a token must
/// resist guessing at any speed: [`random_token`] gives 256 random bits.
pub fn weak_token(token: &str) -> Option<String> {
    let chars = token.chars().count();
    let mut distinct: Vec<char> = token.chars().collect();
    distinct.sort_unstable();
    distinct.dedup();
    if chars < MIN_TOKEN_CHARS {
        return Some(format!("it has {chars} characters, fewer than {MIN_TOKEN_CHARS}"));
    }
    if distinct.len() < MIN_TOKEN_DISTINCT {
        return Some(format!("it has {} distinct characters, fewer than {MIN_TOKEN_DISTINCT}", distinct.len()));
    }
    None
}

/// What one proof covers.
#[derive(Clone, Copy, Debug)]
pub struct Transcript<'a> {
    /// The nonce being answered (the other side's).
    pub theirs: &'a [u8; 32],
    /// The prover's own nonce.
    pub ours: &'a [u8; 32],
    /// The channel mode the master chose.
    pub mode: ChannelMode,
    /// The worker's name.
    pub name: &'a str,
}

fn mac_for(token: &str, who: Prover, t: &Transcript<'_>) -> HmacSha256 {
    // HMAC is defined for keys of every length, so this cannot fail.
    let mut mac = <HmacSha256 as Mac>::new_from_slice(token.as_bytes())
        .unwrap_or_else(|_| unreachable!("HMAC accepts keys of any length"));
    mac.update(who.label());
    mac.update(t.theirs);
    mac.update(t.ours);
    mac.update(&[t.mode.code()]);
    mac.update(t.name.as_bytes());
    mac
}

/// `who`'s answer to the other side's nonce, as described in the module docs.
pub fn prove(token: &str, who: Prover, t: &Transcript<'_>) -> [u8; 32] {
    mac_for(token, who, t).finalize().into_bytes().into()
}

/// Whether `mac` is `who`'s right proof for this transcript (as `who`
/// made it: `theirs` is the nonce `who` answered). Compares in constant time.
pub fn verify(token: &str, who: Prover, t: &Transcript<'_>, mac: &[u8; 32]) -> bool {
    mac_for(token, who, t).verify_slice(mac).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_token_verifies_and_anything_else_does_not() {
        let (w, m) = (new_nonce(), new_nonce());
        let t = Transcript { theirs: &w, ours: &m, mode: ChannelMode::Encrypted, name: "w1" };
        let mac = prove("secret", Prover::Master, &t);
        assert!(verify("secret", Prover::Master, &t, &mac));
        assert!(!verify("secret2", Prover::Master, &t, &mac));
        assert!(!verify("secret", Prover::Worker, &t, &mac), "a master's proof is no worker's");
        assert!(!verify("secret", Prover::Master, &Transcript { name: "w2", ..t }, &mac));
        assert!(!verify("secret", Prover::Master, &Transcript { mode: ChannelMode::Plain, ..t }, &mac));
        assert!(!verify("secret", Prover::Master, &Transcript { theirs: &m, ours: &w, ..t }, &mac));
        let other = new_nonce();
        assert_ne!(w, other);
        assert!(!verify("secret", Prover::Master, &Transcript { theirs: &other, ..t }, &mac));
    }

    #[test]
    fn short_or_repetitive_tokens_are_weak_and_generated_ones_are_not() {
        assert!(weak_token("a").is_some());
        assert!(weak_token("correct-horse").is_some());
        assert!(weak_token(&"ab".repeat(20)).is_some());
        assert!(weak_token("test-token-0123456789abcd").is_none());
        for _ in 0..100 {
            assert_eq!(weak_token(&random_token()), None);
        }
    }

    #[test]
    fn tokens_are_fresh_hex() {
        let a = random_token();
        assert_eq!(a.len(), 64);
        assert!(a.bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, random_token());
    }
}
