//! The frames target: byte streams of length-prefixed frames, some with
//! lying prefixes, through the codec, the limited reader and `read_msg`.

use bytes::BytesMut;
use rtrt_proto::*;
use tokio_util::codec::Decoder;

use super::frame_of;
use super::messages::random_payload;
use crate::fuzz::{mutate, Ctx, Outcome, Rng, Seeds, HUGE};

pub(in crate::fuzz) fn gen_frames(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
    let mut stream = Vec::new();
    let mut starts = Vec::new();
    for _ in 0..1 + rng.below(3) {
        starts.push(stream.len());
        let p = if rng.one_in(3) { random_payload(rng) } else { seeds.pick(rng).to_vec() };
        stream.extend(frame_of(&p));
    }
    match rng.below(3) {
        // A length prefix that lies.
        0 => {
            let at = *rng.pick(&starts);
            let claim = match rng.below(3) {
                0 => *rng.pick(&HUGE) as u32,
                1 => u32::from_le_bytes(stream[at..at + 4].try_into().unwrap_or_default())
                    .wrapping_add(rng.below(9) as u32)
                    .wrapping_sub(4),
                _ => rng.u64() as u32,
            };
            stream[at..at + 4].copy_from_slice(&claim.to_le_bytes());
            stream
        }
        1 => stream,
        _ => {
            let other = seeds.pick(rng).to_vec();
            mutate(rng, &stream, &other)
        }
    }
}

/// Decodes every frame of `input` with a codec, then the end of stream.
fn codec_all<In: serde::de::DeserializeOwned>(codec: &mut FrameCodec<In, ()>, input: &[u8]) -> usize {
    let mut buf = BytesMut::from(input);
    let mut n = 0;
    loop {
        match codec.decode(&mut buf) {
            Ok(Some(_)) => n += 1,
            Ok(None) => break,
            Err(_) => return n,
        }
    }
    while let Ok(Some(_)) = codec.decode_eof(&mut buf) {
        n += 1;
    }
    n
}

pub(in crate::fuzz) fn frames(input: &[u8], ctx: &mut Ctx) -> Outcome {
    let mut n = codec_all(&mut FrameCodec::<WorkerMsg, ()>::new(), input);
    n += codec_all(&mut FrameCodec::<MasterMsg, ()>::new(), input);
    ctx.runtime.block_on(async {
        let mut r = input;
        if let Ok(p) = read_frame_limited(&mut r, MAX_HANDSHAKE_FRAME_BYTES).await {
            n += usize::from(decode_payload::<WorkerMsg>(&p).is_ok());
        }
        let mut r = input;
        while let Ok(m) = read_msg::<MasterMsg, _>(&mut r).await {
            n += 1;
            drop(m);
        }
    });
    Outcome::ok(n > 0)
}
