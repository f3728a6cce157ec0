//! The connection handshake, both sides: hello, challenge, proof, verdict.
//!
//! Both helpers read and write whole frames directly on the stream and
//! never read ahead, so afterwards the caller may wrap the same stream in
//! `Framed::new(stream, FrameCodec::new())` without losing bytes.

use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite};

use crate::auth::{new_nonce, prove, verify};
use crate::error::{ProtoError, Result};
use crate::framing::{decode_payload, read_frame_limited, write_msg, MAX_HANDSHAKE_FRAME_BYTES};
use crate::messages::{MasterMsg, WorkerHello, WorkerMsg, PROTOCOL_VERSION};

/// A sensible deadline for a whole handshake (10 s).
pub const DEFAULT_HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// Worker side. Sends `hello`, answers the challenge with a proof of
/// `token`, and returns the `worker_id` the master assigned.
///
/// Errors: [`ProtoError::Rejected`] when the master explicitly refused
/// (wrong token, version mismatch, policy) — do not retry, exit non-zero;
/// [`ProtoError::Timeout`] if the whole exchange exceeds `timeout`;
/// otherwise transport or decode errors.
pub async fn client_handshake<S: AsyncRead + AsyncWrite + Unpin>(
    stream: &mut S,
    hello: &WorkerHello,
    token: &str,
    timeout: Duration,
) -> Result<u32> {
    let exchange = async {
        write_msg(stream, &WorkerMsg::Hello(hello.clone())).await?;
        let nonce = match read_small::<MasterMsg, _>(stream).await? {
            MasterMsg::Challenge { nonce } => nonce,
            MasterMsg::Reject { reason } => return Err(ProtoError::Rejected { reason }),
            other => return Err(ProtoError::Unexpected { expected: "Challenge", got: other.kind().into() }),
        };
        let mac = prove(token, &nonce, &hello.name);
        write_msg(stream, &WorkerMsg::Proof { mac }).await?;
        match read_small::<MasterMsg, _>(stream).await? {
            MasterMsg::Accept { worker_id } => Ok(worker_id),
            MasterMsg::Reject { reason } => Err(ProtoError::Rejected { reason }),
            other => Err(ProtoError::Unexpected { expected: "Accept or Reject", got: other.kind().into() }),
        }
    };
    tokio::time::timeout(timeout, exchange).await.map_err(|_| ProtoError::Timeout("handshake"))?
}

/// Master side. Reads the worker's hello, checks its version, challenges
/// it, verifies the proof against `token`, then asks `accept` for a
/// `worker_id` (or a rejection reason, e.g. a duplicate name).
///
/// Every refusal is told to the worker as [`MasterMsg::Reject`] with a
/// reason before the error is returned: [`ProtoError::VersionMismatch`],
/// [`ProtoError::AuthFailed`], [`ProtoError::Rejected`] (from `accept`),
/// [`ProtoError::Unexpected`]. Garbage yields [`ProtoError::Decode`] (or
/// another framing error); [`ProtoError::Timeout`] if the whole exchange
/// exceeds `timeout`.
pub async fn server_handshake<S, F>(
    stream: &mut S,
    token: &str,
    timeout: Duration,
    accept: F,
) -> Result<(WorkerHello, u32)>
where
    S: AsyncRead + AsyncWrite + Unpin,
    F: FnOnce(&WorkerHello) -> Result<u32, String>,
{
    let exchange = async {
        let payload = read_frame_limited(stream, MAX_HANDSHAKE_FRAME_BYTES).await?;
        let hello = match decode_payload::<WorkerMsg>(&payload) {
            Ok(WorkerMsg::Hello(hello)) => hello,
            Ok(other) => {
                let got = other.kind();
                reject(stream, format!("expected Hello, got {got}")).await;
                return Err(ProtoError::Unexpected { expected: "Hello", got: got.into() });
            }
            Err(e) => {
                // A newer or older worker may lay out its hello differently,
                // but variant 0 and the leading version field never move.
                if let Some(theirs) = peek_hello_version(&payload) {
                    if theirs != PROTOCOL_VERSION {
                        reject(stream, version_reason(theirs)).await;
                        return Err(ProtoError::VersionMismatch { ours: PROTOCOL_VERSION, theirs });
                    }
                }
                return Err(e);
            }
        };
        if hello.version != PROTOCOL_VERSION {
            reject(stream, version_reason(hello.version)).await;
            return Err(ProtoError::VersionMismatch { ours: PROTOCOL_VERSION, theirs: hello.version });
        }
        let nonce = new_nonce();
        write_msg(stream, &MasterMsg::Challenge { nonce }).await?;
        let mac = match read_small::<WorkerMsg, _>(stream).await? {
            WorkerMsg::Proof { mac } => mac,
            other => {
                let got = other.kind();
                reject(stream, format!("expected Proof, got {got}")).await;
                return Err(ProtoError::Unexpected { expected: "Proof", got: got.into() });
            }
        };
        if !verify(token, &nonce, &hello.name, &mac) {
            reject(stream, "authentication failed: wrong token".into()).await;
            return Err(ProtoError::AuthFailed);
        }
        match accept(&hello) {
            Ok(worker_id) => {
                write_msg(stream, &MasterMsg::Accept { worker_id }).await?;
                Ok((hello, worker_id))
            }
            Err(reason) => {
                reject(stream, reason.clone()).await;
                Err(ProtoError::Rejected { reason })
            }
        }
    };
    tokio::time::timeout(timeout, exchange).await.map_err(|_| ProtoError::Timeout("handshake"))?
}

/// One handshake message, at most [`MAX_HANDSHAKE_FRAME_BYTES`] long.
async fn read_small<T: serde::de::DeserializeOwned, R: AsyncRead + Unpin>(r: &mut R) -> Result<T> {
    decode_payload(&read_frame_limited(r, MAX_HANDSHAKE_FRAME_BYTES).await?)
}

fn version_reason(theirs: u32) -> String {
    format!("protocol version mismatch: master speaks {PROTOCOL_VERSION}, worker speaks {theirs}")
}

/// Best effort: the connection is being refused anyway, so a failed write
/// changes nothing.
async fn reject<S: AsyncWrite + Unpin>(stream: &mut S, reason: String) {
    let _ = write_msg(stream, &MasterMsg::Reject { reason }).await;
}

/// The version of a hello frame that does not otherwise decode: bincode
/// writes the variant index (u32 LE, 0 = Hello) and then the first field.
fn peek_hello_version(payload: &[u8]) -> Option<u32> {
    let variant = u32::from_le_bytes(payload.get(0..4)?.try_into().ok()?);
    if variant != 0 {
        return None;
    }
    Some(u32::from_le_bytes(payload.get(4..8)?.try_into().ok()?))
}
