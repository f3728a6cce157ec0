//! The handshake over an in-memory duplex: success and every refusal.

use std::time::Duration;

use rtrt_proto::*;
use tokio::io::{duplex, AsyncWriteExt};

const T: Duration = Duration::from_secs(5);

fn hello(version: u32) -> WorkerHello {
    WorkerHello {
        version,
        name: "w-1".into(),
        threads: 8,
        simd: "avx2".into(),
        cached_scenes: vec![content_hash_builtin("cornell")],
    }
}

#[tokio::test]
async fn correct_token_is_accepted() {
    let (mut m, mut w) = duplex(4096);
    let server = tokio::spawn(async move {
        let res = server_handshake(&mut m, "tok", T, |h| {
            assert_eq!(h.name, "w-1");
            Ok(17)
        })
        .await;
        (res, m)
    });
    let joined = client_handshake(&mut w, &hello(PROTOCOL_VERSION), "tok", T).await.expect("accepted");
    assert_eq!(joined.worker_id, 17);
    assert_eq!(joined.channel.mode(), ChannelMode::Encrypted);
    let (res, m) = server.await.expect("server task");
    let a = res.expect("server accepts");
    assert_eq!((a.hello, a.worker_id), (hello(PROTOCOL_VERSION), 17));
    // The stream is in step afterwards: protected traffic follows, both ways.
    use futures::{SinkExt, StreamExt};
    let mut mf = tokio_util::codec::Framed::new(m, FrameCodec::<WorkerMsg, MasterMsg>::with_channel(a.channel));
    let mut wf = tokio_util::codec::Framed::new(w, FrameCodec::<MasterMsg, WorkerMsg>::with_channel(joined.channel));
    mf.send(MasterMsg::Heartbeat { seq: 1 }).await.expect("write");
    assert_eq!(wf.next().await.expect("a frame").expect("read"), MasterMsg::Heartbeat { seq: 1 });
    wf.send(WorkerMsg::Goodbye).await.expect("write");
    assert_eq!(mf.next().await.expect("a frame").expect("read"), WorkerMsg::Goodbye);
}

#[tokio::test]
async fn wrong_token_is_rejected_with_reason() {
    let (mut m, mut w) = duplex(4096);
    let server = tokio::spawn(async move { server_handshake(&mut m, "right", T, |_| Ok(1)).await });
    let err = client_handshake(&mut w, &hello(PROTOCOL_VERSION), "wrong", T).await.expect_err("must fail");
    match err {
        ProtoError::Rejected { reason } => assert!(reason.contains("authentication"), "{reason}"),
        other => panic!("expected Rejected, got {other:?}"),
    }
    assert!(matches!(server.await.expect("server task"), Err(ProtoError::AuthFailed)));
}

#[tokio::test]
async fn version_mismatch_is_rejected_with_reason() {
    let (mut m, mut w) = duplex(4096);
    let server = tokio::spawn(async move { server_handshake(&mut m, "tok", T, |_| Ok(1)).await });
    let err = client_handshake(&mut w, &hello(PROTOCOL_VERSION + 1), "tok", T).await.expect_err("must fail");
    match err {
        ProtoError::Rejected { reason } => assert!(reason.contains("version"), "{reason}"),
        other => panic!("expected Rejected, got {other:?}"),
    }
    match server.await.expect("server task") {
        Err(ProtoError::VersionMismatch { ours, theirs }) => {
            assert_eq!((ours, theirs), (PROTOCOL_VERSION, PROTOCOL_VERSION + 1));
        }
        other => panic!("expected VersionMismatch, got {other:?}"),
    }
}

#[tokio::test]
async fn future_hello_layout_still_gets_a_version_reject() {
    // A hypothetical v2 worker whose hello no longer decodes as ours:
    // variant 0, version 2, then fields we do not understand.
    let (mut m, mut w) = duplex(4096);
    let server = tokio::spawn(async move { server_handshake(&mut m, "tok", T, |_| Ok(1)).await });
    let mut payload = 0u32.to_le_bytes().to_vec();
    payload.extend_from_slice(&(PROTOCOL_VERSION + 1).to_le_bytes());
    payload.extend_from_slice(&[0xEE; 3]);
    let mut frame = (payload.len() as u32).to_le_bytes().to_vec();
    frame.extend_from_slice(&payload);
    w.write_all(&frame).await.expect("write");
    match read_msg::<MasterMsg, _>(&mut w).await.expect("a reply") {
        MasterMsg::Reject { reason } => assert!(reason.contains("version"), "{reason}"),
        other => panic!("expected Reject, got {other:?}"),
    }
    assert!(matches!(server.await.expect("server task"), Err(ProtoError::VersionMismatch { .. })));
}

#[tokio::test]
async fn policy_rejection_reaches_the_worker() {
    let (mut m, mut w) = duplex(4096);
    let server =
        tokio::spawn(
            async move { server_handshake(&mut m, "tok", T, |h| Err(format!("duplicate name {}", h.name))).await },
        );
    let err = client_handshake(&mut w, &hello(PROTOCOL_VERSION), "tok", T).await.expect_err("must fail");
    assert!(matches!(err, ProtoError::Rejected { ref reason } if reason.contains("duplicate")));
    assert!(matches!(server.await.expect("server task"), Err(ProtoError::Rejected { .. })));
}

#[tokio::test]
async fn garbage_from_the_peer_is_an_error() {
    let (mut m, mut w) = duplex(4096);
    let server = tokio::spawn(async move { server_handshake(&mut m, "tok", T, |_| Ok(1)).await });
    w.write_all(&[3, 0, 0, 0, 0xde, 0xad, 0xbe]).await.expect("write");
    let res = server.await.expect("server task");
    assert!(matches!(res, Err(ProtoError::Decode(_))), "{res:?}");

    // An oversized prefix is refused before reading further.
    let (mut m, mut w) = duplex(4096);
    let server = tokio::spawn(async move { server_handshake(&mut m, "tok", T, |_| Ok(1)).await });
    w.write_all(&u32::MAX.to_le_bytes()).await.expect("write");
    assert!(matches!(server.await.expect("server task"), Err(ProtoError::TooLarge { .. })));

    // A master that answers the hello with nonsense.
    let (mut m, mut w) = duplex(4096);
    let client = tokio::spawn(async move { client_handshake(&mut w, &hello(PROTOCOL_VERSION), "tok", T).await });
    let _: WorkerMsg = read_msg(&mut m).await.expect("hello");
    write_msg(&mut m, &MasterMsg::Heartbeat { seq: 0 }).await.expect("write");
    assert!(matches!(client.await.expect("client task"), Err(ProtoError::Unexpected { .. })));
}

#[tokio::test]
async fn wrong_first_message_and_silence() {
    // A worker that skips the hello.
    let (mut m, mut w) = duplex(4096);
    let server = tokio::spawn(async move { server_handshake(&mut m, "tok", T, |_| Ok(1)).await });
    write_msg(&mut w, &WorkerMsg::Proof { mac: [0; 32] }).await.expect("write");
    assert!(matches!(read_msg::<MasterMsg, _>(&mut w).await, Ok(MasterMsg::Reject { .. })));
    assert!(matches!(server.await.expect("server task"), Err(ProtoError::Unexpected { .. })));

    // A peer that says nothing times out.
    let (mut m, _w) = duplex(4096);
    let res = server_handshake(&mut m, "tok", Duration::from_millis(50), |_| Ok(1)).await;
    assert!(matches!(res, Err(ProtoError::Timeout(_))));

    // A peer that hangs up.
    let (mut m, w) = duplex(4096);
    drop(w);
    let res = server_handshake(&mut m, "tok", T, |_| Ok(1)).await;
    assert!(matches!(res, Err(ProtoError::Closed)));
}

/// A fake master that reads the hello, then answers as `reply` says.
async fn fake_master(
    mut m: tokio::io::DuplexStream,
    challenge: impl FnOnce([u8; 32]) -> MasterMsg,
    accept: Option<MasterMsg>,
) {
    let WorkerMsg::Hello(_, nonce) = read_msg::<WorkerMsg, _>(&mut m).await.expect("hello") else { panic!("no hello") };
    write_msg(&mut m, &challenge(nonce)).await.expect("challenge");
    if let Some(a) = accept {
        let _: WorkerMsg = read_msg(&mut m).await.expect("proof");
        write_msg(&mut m, &a).await.expect("accept");
    }
}

#[tokio::test]
async fn a_master_that_cannot_prove_the_token_is_refused_with_a_reason() {
    let (m, mut w) = duplex(4096);
    let master = tokio::spawn(fake_master(
        m,
        |_| MasterMsg::Challenge { nonce: [5; 32], channel: ChannelMode::Encrypted },
        Some(MasterMsg::Accept { worker_id: 1, mac: [0; 32] }),
    ));
    let err = client_handshake(&mut w, &hello(PROTOCOL_VERSION), "tok", T).await.expect_err("must refuse");
    assert!(matches!(&err, ProtoError::MasterNotAuthentic(r) if r.contains("prove")), "{err}");
    master.await.unwrap();
}

#[tokio::test]
async fn a_master_reflecting_the_workers_nonce_is_refused() {
    let (m, mut w) = duplex(4096);
    let master =
        tokio::spawn(fake_master(m, |n| MasterMsg::Challenge { nonce: n, channel: ChannelMode::Encrypted }, None));
    let err = client_handshake(&mut w, &hello(PROTOCOL_VERSION), "tok", T).await.expect_err("must refuse");
    assert!(matches!(&err, ProtoError::MasterNotAuthentic(r) if r.contains("own challenge")), "{err}");
    master.await.unwrap();
}

#[tokio::test]
async fn a_reflected_master_proof_is_no_worker_proof() {
    use rtrt_proto::auth::{prove, Prover, Transcript};
    let (mut m, mut w) = duplex(4096);
    let server = tokio::spawn(async move { server_handshake(&mut m, "tok", T, |_| Ok(1)).await });
    let ours = [8u8; 32];
    write_msg(&mut w, &WorkerMsg::Hello(hello(PROTOCOL_VERSION), ours)).await.unwrap();
    let MasterMsg::Challenge { nonce, channel } = read_msg::<MasterMsg, _>(&mut w).await.unwrap() else { panic!() };
    // Even knowing the token, a proof made with the master's label fails.
    let t = Transcript { theirs: &nonce, ours: &ours, mode: channel, name: "w-1" };
    write_msg(&mut w, &WorkerMsg::Proof { mac: prove("tok", Prover::Master, &t) }).await.unwrap();
    assert!(matches!(read_msg::<MasterMsg, _>(&mut w).await, Ok(MasterMsg::Reject { .. })));
    assert!(matches!(server.await.unwrap(), Err(ProtoError::AuthFailed)));
}

#[tokio::test]
async fn a_plain_channel_needs_the_workers_consent() {
    let (mut m, mut w) = duplex(4096);
    let server =
        tokio::spawn(
            async move { server_handshake_with(&mut m, "tok", ChannelMode::Plain, T, |_| Ok(1), || {}).await },
        );
    let err = client_handshake(&mut w, &hello(PROTOCOL_VERSION), "tok", T).await.expect_err("must refuse");
    assert!(matches!(&err, ProtoError::MasterNotAuthentic(r) if r.contains("plain")), "{err}");
    drop(w);
    assert!(server.await.unwrap().is_err());

    let (mut m, mut w) = duplex(4096);
    let server =
        tokio::spawn(
            async move { server_handshake_with(&mut m, "tok", ChannelMode::Plain, T, |_| Ok(1), || {}).await },
        );
    let all = [ChannelMode::Encrypted, ChannelMode::Authenticated, ChannelMode::Plain];
    let joined = client_handshake_with(&mut w, &hello(PROTOCOL_VERSION), "tok", &all, T).await.expect("accepted");
    assert_eq!(joined.channel.mode(), ChannelMode::Plain);
    assert_eq!(server.await.unwrap().unwrap().channel.mode(), ChannelMode::Plain);
}

#[tokio::test]
async fn a_forged_or_replayed_frame_ends_the_protected_stream() {
    use futures::{SinkExt, StreamExt};
    use tokio::io::AsyncReadExt;
    let (mut m, mut w) = duplex(1 << 16);
    let server = tokio::spawn(async move { (server_handshake(&mut m, "tok", T, |_| Ok(1)).await, m) });
    let joined = client_handshake(&mut w, &hello(PROTOCOL_VERSION), "tok", T).await.unwrap();
    let (res, mut m) = server.await.unwrap();
    let a = res.unwrap();
    // Capture one protected frame from the master's side.
    let (mut tap_in, tap_out) = duplex(1 << 16);
    let mut mf = tokio_util::codec::Framed::new(tap_out, FrameCodec::<WorkerMsg, MasterMsg>::with_channel(a.channel));
    mf.send(MasterMsg::Heartbeat { seq: 7 }).await.unwrap();
    let mut frame = vec![0u8; 4];
    tap_in.read_exact(&mut frame).await.unwrap();
    let len = u32::from_le_bytes(frame[..4].try_into().unwrap()) as usize;
    frame.resize(4 + len, 0);
    tap_in.read_exact(&mut frame[4..]).await.unwrap();
    assert!(!frame.windows(8).any(|x| x == 7u64.to_le_bytes()), "the payload is encrypted");
    // Delivered twice: the first is read, the replay is refused.
    m.write_all(&frame).await.unwrap();
    m.write_all(&frame).await.unwrap();
    let mut wf = tokio_util::codec::Framed::new(w, FrameCodec::<MasterMsg, WorkerMsg>::with_channel(joined.channel));
    assert_eq!(wf.next().await.unwrap().unwrap(), MasterMsg::Heartbeat { seq: 7 });
    assert!(matches!(wf.next().await, Some(Err(ProtoError::Forged(_)))));
}
