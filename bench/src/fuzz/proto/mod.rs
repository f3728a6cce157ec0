//! The wire's targets: frames, messages, the handshake, the protected
//! channel, one file each; the message generators of `messages.rs` feed the
//! others.

mod channel;
mod frames;
mod handshake;
mod messages;

pub(super) use channel::{channel, gen_channel};
pub(super) use frames::{frames, gen_frames};
pub(super) use handshake::{gen_handshake, handshake};
pub(super) use messages::{gen_messages, message_seeds, messages};

/// The token both sides of a fuzzed handshake or channel share.
const TOKEN: &str = "fuzz-token-0123456789abcdef";

/// `payload` behind its length prefix, as the codec frames it.
fn frame_of(payload: &[u8]) -> Vec<u8> {
    let mut f = (payload.len() as u32).to_le_bytes().to_vec();
    f.extend_from_slice(payload);
    f
}
