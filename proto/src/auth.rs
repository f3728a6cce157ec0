//! Shared-token challenge-response authentication.
//!
//! The master sends a fresh random 32-byte nonce; the worker answers with
//! `HMAC-SHA256(key = token, msg = nonce || AUTH_CONTEXT || worker name)`;
//! the master recomputes and compares in constant time. The token itself
//! never crosses the wire, and binding the name stops a proof from being
//! replayed under another worker's name.

use hmac::{Hmac, Mac};
use rand::{rngs::OsRng, RngCore};
use sha2::Sha256;

type HmacSha256 = Hmac<Sha256>;

/// Fixed context mixed into every proof, so a MAC made for this protocol
/// cannot be mistaken for one made with the same token elsewhere.
pub const AUTH_CONTEXT: &[u8] = b"rtrt-proto worker auth v1";

/// A fresh challenge nonce: 32 bytes from the operating system's CSPRNG.
pub fn new_nonce() -> [u8; 32] {
    let mut nonce = [0u8; 32];
    OsRng.fill_bytes(&mut nonce);
    nonce
}

/// A new shared token: 32 bytes of OS randomness as 64 lowercase hex digits
/// (for the master's local-workers mode, passed to the workers it spawns).
pub fn random_token() -> String {
    let mut bytes = [0u8; 32];
    OsRng.fill_bytes(&mut bytes);
    crate::hash::to_hex(&bytes)
}

fn mac_for(token: &str, nonce: &[u8; 32], name: &str) -> HmacSha256 {
    // HMAC is defined for keys of every length, so this cannot fail.
    let mut mac = <HmacSha256 as Mac>::new_from_slice(token.as_bytes())
        .unwrap_or_else(|_| unreachable!("HMAC accepts keys of any length"));
    mac.update(nonce);
    mac.update(AUTH_CONTEXT);
    mac.update(name.as_bytes());
    mac
}

/// The worker's answer to a challenge: the HMAC described in the module docs.
pub fn prove(token: &str, nonce: &[u8; 32], name: &str) -> [u8; 32] {
    mac_for(token, nonce, name).finalize().into_bytes().into()
}

/// Whether `mac` is the right proof for this token, nonce and name.
/// Compares in constant time.
pub fn verify(token: &str, nonce: &[u8; 32], name: &str, mac: &[u8; 32]) -> bool {
    mac_for(token, nonce, name).verify_slice(mac).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_token_verifies_wrong_does_not() {
        let nonce = new_nonce();
        let mac = prove("secret", &nonce, "w1");
        assert!(verify("secret", &nonce, "w1", &mac));
        assert!(!verify("secret2", &nonce, "w1", &mac));
        assert!(!verify("secret", &nonce, "w2", &mac));
        let other = new_nonce();
        assert_ne!(nonce, other);
        assert!(!verify("secret", &other, "w1", &mac));
    }

    #[test]
    fn tokens_are_fresh_hex() {
        let a = random_token();
        assert_eq!(a.len(), 64);
        assert!(a.bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, random_token());
    }
}
