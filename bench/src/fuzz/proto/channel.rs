//! The channel target: a sealed stream of a few messages, altered by the
//! input (bits flipped, frames cut, repeated, swapped, dropped, replayed
//! from the other side or another key), into the receiving codec.

use bytes::BytesMut;
use rtrt_proto::*;
use tokio_util::codec::{Decoder, Encoder};

use super::messages::master_msg;
use super::TOKEN;
use crate::fuzz::{Outcome, Rng, HUGE};

/// Whether a frame sealed by `from` opens under `to`.
pub(super) fn channels_agree(mut from: Channel, mut to: Channel) -> bool {
    let mut body = b"scene bytes".to_vec();
    match from.seal(&mut body) {
        Ok(Some(tag)) => body.extend_from_slice(&tag),
        Ok(None) => {}
        Err(_) => return false,
    }
    matches!(to.open(&mut body), Ok(n) if &body[..n] == b"scene bytes")
}

pub(in crate::fuzz) fn gen_channel(rng: &mut Rng) -> Vec<u8> {
    // Key seed (8), mode (1), then operations of 4 bytes.
    let mut s = rng.bytes(9);
    for _ in 0..rng.below(5) {
        s.extend(rng.bytes(4));
    }
    s
}

/// A sealed stream of a few messages, altered by the input's operations,
/// into the receiving codec: whatever it yields must be the messages that
/// were sealed, in order, from the first.
pub(in crate::fuzz) fn channel(input: &[u8]) -> Outcome {
    let seed = u64::from_le_bytes(input.get(..8).and_then(|s| s.try_into().ok()).unwrap_or_default());
    let mode = match input.get(8).copied().unwrap_or(0) % 2 {
        0 => ChannelMode::Encrypted,
        _ => ChannelMode::Authenticated,
    };
    let ops = input.get(9..).unwrap_or_default();
    let mut rng = Rng::new(seed);
    let (w, m) = ([rng.u64() as u8; 32], [rng.u64() as u8; 32]);
    let mut sender = FrameCodec::<(), MasterMsg>::with_channel(Channel::derive(TOKEN, &w, &m, Role::Master, mode));
    let msgs: Vec<MasterMsg> = (0..1 + rng.below(4)).map(|_| master_msg(&mut rng)).collect();
    let mut frames: Vec<Vec<u8>> = Vec::new();
    for msg in &msgs {
        let mut buf = BytesMut::new();
        if sender.encode(msg, &mut buf).is_err() {
            return Outcome::broken(format!("a {} does not seal", msg.kind()));
        }
        frames.push(buf.to_vec());
    }
    // A frame the worker itself sealed, and one of another key.
    let mut own = BytesMut::new();
    let mut worker_side = FrameCodec::<(), MasterMsg>::with_channel(Channel::derive(TOKEN, &w, &m, Role::Worker, mode));
    let _ = worker_side.encode(&msgs[0], &mut own);
    let mut other = BytesMut::new();
    let mut stranger = FrameCodec::<(), MasterMsg>::with_channel(Channel::derive(TOKEN, &m, &w, Role::Master, mode));
    let _ = stranger.encode(&msgs[0], &mut other);
    for op in ops.chunks(4) {
        let [kind, a, b, c] = [0, 1, 2, 3].map(|i| op.get(i).copied().unwrap_or(0));
        let k = a as usize % frames.len().max(1);
        match kind % 8 {
            0 | 1 => {
                if let Some(f) = frames.get_mut(k).filter(|f| !f.is_empty()) {
                    let i = (usize::from(b) << 8 | usize::from(c)) % f.len();
                    f[i] ^= 1 << (c % 8);
                }
            }
            2 => {
                if let Some(f) = frames.get_mut(k) {
                    let n = f.len().saturating_sub(1 + usize::from(b) % 20);
                    f.truncate(n);
                }
            }
            3 => {
                let f = frames[k].clone();
                frames.insert((b as usize) % (frames.len() + 1), f);
            }
            4 if frames.len() > 1 => {
                let j = b as usize % frames.len();
                frames.swap(k, j);
            }
            5 if frames.len() > 1 => {
                frames.remove(k);
            }
            6 => frames.insert(k, if b % 2 == 0 { own.to_vec() } else { other.to_vec() }),
            _ => {
                if let Some(f) = frames.get_mut(k).filter(|f| f.len() >= 4) {
                    let len = u32::from_le_bytes(f[..4].try_into().unwrap_or_default());
                    let claim = if b % 2 == 0 {
                        len.wrapping_add(u32::from(c % 33)).wrapping_sub(16)
                    } else {
                        *HUGE.get(usize::from(c) % HUGE.len()).unwrap_or(&0) as u32
                    };
                    f[..4].copy_from_slice(&claim.to_le_bytes());
                }
            }
        }
    }
    let altered = !ops.is_empty();
    let mut receiver = FrameCodec::<MasterMsg, ()>::with_channel(Channel::derive(TOKEN, &w, &m, Role::Worker, mode));
    let mut stream = BytesMut::from(&frames.concat()[..]);
    let mut got = 0;
    loop {
        match receiver.decode(&mut stream) {
            Ok(Some(msg)) => {
                // Compared as bytes: a NaN in a camera is not equal to itself.
                let same = msgs.get(got).is_some_and(|m| encode_payload(m).ok() == encode_payload(&msg).ok());
                if !same {
                    return Outcome::broken(format!(
                        "the channel yielded a {} that was not sealed as message {got}",
                        msg.kind()
                    ));
                }
                got += 1;
            }
            Ok(None) => break,
            Err(_) => break,
        }
    }
    if !altered && got != msgs.len() {
        return Outcome::broken(format!("an unaltered stream gave {got} of {} messages", msgs.len()));
    }
    Outcome::ok(got > 0)
}
