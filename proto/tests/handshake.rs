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
    let id = client_handshake(&mut w, &hello(PROTOCOL_VERSION), "tok", T).await.expect("accepted");
    assert_eq!(id, 17);
    let (res, mut m) = server.await.expect("server task");
    let (h, id) = res.expect("server accepts");
    assert_eq!((h, id), (hello(PROTOCOL_VERSION), 17));
    // The stream is in step afterwards: normal traffic follows.
    write_msg(&mut m, &MasterMsg::Heartbeat { seq: 1 }).await.expect("write");
    assert_eq!(read_msg::<MasterMsg, _>(&mut w).await.expect("read"), MasterMsg::Heartbeat { seq: 1 });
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
