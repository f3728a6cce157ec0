//! FrameCodec and read_msg on partial, split, doubled, oversized,
//! truncated and random input.

use bytes::BytesMut;
use futures::{SinkExt, StreamExt};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use rtrt_proto::*;
use tokio_util::codec::{Decoder, Encoder, Framed};

type MasterSide = FrameCodec<WorkerMsg, MasterMsg>;
type WorkerSide = FrameCodec<MasterMsg, WorkerMsg>;

fn sample() -> WorkerMsg {
    WorkerMsg::SceneError { scene_id: 4, message: "x".repeat(300) }
}

#[test]
fn byte_by_byte_feed_yields_one_message() {
    let frame = encode_frame(&sample()).expect("frames");
    let mut codec = MasterSide::new();
    let mut buf = BytesMut::new();
    for (i, &b) in frame.iter().enumerate() {
        buf.extend_from_slice(&[b]);
        let out = codec.decode(&mut buf).expect("no error on partial input");
        if i + 1 < frame.len() {
            assert!(out.is_none(), "message before byte {i} of {}", frame.len());
        } else {
            assert_eq!(out, Some(sample()));
        }
    }
    assert!(buf.is_empty());
}

#[test]
fn two_frames_in_one_buffer() {
    let a = WorkerMsg::Goodbye;
    let b = sample();
    let mut buf = BytesMut::new();
    let mut enc = WorkerSide::new();
    enc.encode(a.clone(), &mut buf).expect("encode a");
    enc.encode(&b, &mut buf).expect("encode b");
    let mut dec = MasterSide::new();
    assert_eq!(dec.decode(&mut buf).expect("a"), Some(a));
    assert_eq!(dec.decode(&mut buf).expect("b"), Some(b));
    assert_eq!(dec.decode(&mut buf).expect("none"), None);
    assert_eq!(dec.decode_eof(&mut buf).expect("clean eof"), None);
}

#[test]
fn oversized_prefix_rejected_before_allocating() {
    let mut codec = MasterSide::new();
    let mut buf = BytesMut::from(&(MAX_FRAME_BYTES + 1).to_le_bytes()[..]);
    let cap_before = buf.capacity();
    match codec.decode(&mut buf) {
        Err(ProtoError::TooLarge { len, max }) => {
            assert_eq!(len, u64::from(MAX_FRAME_BYTES) + 1);
            assert_eq!(max, u64::from(MAX_FRAME_BYTES));
        }
        other => panic!("expected TooLarge, got {other:?}"),
    }
    assert_eq!(buf.capacity(), cap_before, "no buffer grown for the claim");
    let mut buf = BytesMut::from(&u32::MAX.to_le_bytes()[..]);
    assert!(matches!(codec.decode(&mut buf), Err(ProtoError::TooLarge { .. })));
}

#[test]
fn truncated_frame_at_eof_is_an_error() {
    let frame = encode_frame(&sample()).expect("frames");
    for cut in [1, 3, 4, 5, frame.len() - 1] {
        let mut buf = BytesMut::from(&frame[..cut]);
        let mut codec = MasterSide::new();
        assert_eq!(codec.decode(&mut buf).expect("partial is fine"), None);
        assert!(matches!(codec.decode_eof(&mut buf), Err(ProtoError::Truncated { .. })), "cut at {cut}");
    }
}

#[tokio::test]
async fn read_msg_truncated_and_oversized() {
    let frame = encode_frame(&sample()).expect("frames");
    for cut in [1, 4, 10, frame.len() - 1] {
        let mut r = &frame[..cut];
        let res = read_msg::<WorkerMsg, _>(&mut r).await;
        assert!(matches!(res, Err(ProtoError::Truncated { .. })), "cut at {cut}: {res:?}");
    }
    let mut empty: &[u8] = &[];
    assert!(matches!(read_msg::<WorkerMsg, _>(&mut empty).await, Err(ProtoError::Closed)));
    let huge = u32::MAX.to_le_bytes();
    let mut r = &huge[..];
    assert!(matches!(read_msg::<WorkerMsg, _>(&mut r).await, Err(ProtoError::TooLarge { .. })));
}

#[test]
fn wrong_message_type_or_garbage_payload_is_decode_error() {
    // A frame with a nonexistent variant index.
    let mut frame = vec![4, 0, 0, 0];
    frame.extend_from_slice(&200u32.to_le_bytes());
    let mut buf = BytesMut::from(&frame[..]);
    assert!(matches!(MasterSide::new().decode(&mut buf), Err(ProtoError::Decode(_))));
    // An empty frame.
    let mut buf = BytesMut::from(&[0u8, 0, 0, 0][..]);
    assert!(matches!(MasterSide::new().decode(&mut buf), Err(ProtoError::Decode(_))));
}

#[tokio::test]
async fn framed_both_directions_over_duplex() {
    let (a, b) = tokio::io::duplex(1024);
    let mut master = Framed::new(a, MasterSide::new());
    let mut worker = Framed::new(b, WorkerSide::new());
    worker.send(sample()).await.expect("worker sends");
    worker.send(WorkerMsg::Goodbye).await.expect("worker sends");
    master.send(MasterMsg::Heartbeat { seq: 1 }).await.expect("master sends");
    assert_eq!(master.next().await.transpose().expect("ok"), Some(sample()));
    assert_eq!(master.next().await.transpose().expect("ok"), Some(WorkerMsg::Goodbye));
    assert_eq!(worker.next().await.transpose().expect("ok"), Some(MasterMsg::Heartbeat { seq: 1 }));
    drop(worker);
    assert!(master.next().await.is_none(), "clean close ends the stream");
}

fn fixed() -> Config {
    Config { cases: 256, rng_seed: RngSeed::Fixed(0x5eed_0f47), failure_persistence: None, ..Config::default() }
}

proptest! {
    #![proptest_config(fixed())]

    /// Arbitrary bytes, whole or split anywhere, never panic the decoder.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048), split in 0usize..2048) {
        let split = split.min(bytes.len());
        let mut codec = MasterSide::new();
        let mut buf = BytesMut::from(&bytes[..split]);
        let mut steps = 0;
        loop {
            steps += 1;
            match codec.decode(&mut buf) {
                Ok(Some(_)) if steps < 10_000 => continue,
                _ => break,
            }
        }
        buf.extend_from_slice(&bytes[split..]);
        let _ = codec.decode(&mut buf);
        let _ = codec.decode_eof(&mut buf);
        let _ = decode_payload::<WorkerMsg>(&bytes);
        let _ = decode_payload::<MasterMsg>(&bytes);
    }

    /// Random bytes behind a valid, consistent length prefix still never panic.
    #[test]
    fn random_payload_with_valid_prefix(payload in proptest::collection::vec(any::<u8>(), 0..512)) {
        let mut frame = (payload.len() as u32).to_le_bytes().to_vec();
        frame.extend_from_slice(&payload);
        let mut buf = BytesMut::from(&frame[..]);
        let _ = FrameCodec::<MasterMsg, WorkerMsg>::new().decode(&mut buf);
        let mut buf = BytesMut::from(&frame[..]);
        let _ = MasterSide::new().decode(&mut buf);
    }

    /// Valid frames fed in arbitrary pieces decode to the same messages.
    #[test]
    fn arbitrary_splits_decode_identically(cuts in proptest::collection::vec(1usize..64, 1..40), n in 1u64..5) {
        let msgs: Vec<WorkerMsg> = (0..n).map(|i| WorkerMsg::Heartbeat { seq: i, jobs_in_flight: 1 }).chain([sample()]).collect();
        let mut wire = Vec::new();
        for m in &msgs {
            wire.extend(encode_frame(m).expect("frames"));
        }
        let mut codec = MasterSide::new();
        let mut buf = BytesMut::new();
        let mut got = Vec::new();
        let mut pos = 0;
        let mut cut_iter = cuts.iter().cycle();
        while pos < wire.len() {
            let step = (*cut_iter.next().unwrap_or(&1)).min(wire.len() - pos);
            buf.extend_from_slice(&wire[pos..pos + step]);
            pos += step;
            while let Some(m) = codec.decode(&mut buf).expect("valid input") {
                got.push(m);
            }
        }
        prop_assert_eq!(got, msgs);
    }
}
