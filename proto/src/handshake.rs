//! The connection handshake, both sides: each proves the token by
//! answering the other's fresh nonce, then both switch to the protected
//! channel ([`crate::channel`]) keyed by the token and both nonces.
//!
//! 1. worker: `Hello(hello, worker nonce)`;
//! 2. master: `Challenge { master nonce, channel mode }`;
//! 3. worker: refuses its own nonce sent back or a mode it does not
//!    accept, else `Proof { worker's proof }`;
//! 4. master: checks it, `Accept { worker_id, master's proof }` or
//!    `Reject { reason }`; the worker refuses a master whose proof is wrong.
//!
//! The worker proves first, so a peer posing as a worker learns nothing
//! it could test token guesses against offline; a peer posing as a master
//! does get one proof, which is why tokens must be strong (SECURITY.md).
//!
//! Every handshake frame is at most [`MAX_HANDSHAKE_FRAME_BYTES`]. Both
//! helpers read and write whole frames directly on the stream and never
//! read ahead, so afterwards the caller wraps the same stream in
//! `Framed::new(stream, FrameCodec::with_channel(channel))` without losing
//! bytes.

use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite};

use crate::auth::{new_nonce, prove, verify, Prover, Transcript};
use crate::channel::{Channel, ChannelMode, Role};
use crate::error::{ProtoError, Result};
use crate::framing::{decode_payload, read_frame_limited, write_msg, MAX_HANDSHAKE_FRAME_BYTES};
use crate::messages::{MasterMsg, WorkerHello, WorkerMsg, PROTOCOL_VERSION};

/// A sensible deadline for a whole handshake (10 s).
pub const DEFAULT_HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// The channel modes a worker accepts by default: any that authenticates.
pub const PROTECTED_MODES: &[ChannelMode] = &[ChannelMode::Encrypted, ChannelMode::Authenticated];

/// What a worker's successful handshake gives it.
#[derive(Debug)]
pub struct Joined {
    /// The id the master assigned.
    pub worker_id: u32,
    /// The protected channel for every later frame.
    pub channel: Channel,
}

/// What a master's successful handshake gives it.
#[derive(Debug)]
pub struct Admitted {
    /// What the worker said about itself.
    pub hello: WorkerHello,
    /// The id given to it.
    pub worker_id: u32,
    /// The protected channel for every later frame.
    pub channel: Channel,
}

/// Worker side, accepting the [`PROTECTED_MODES`]. Sends `hello` with a
/// fresh nonce, checks the master's proof, answers its challenge with a
/// proof of `token`, and returns the `worker_id` the master assigned and
/// the channel.
///
/// Errors: [`ProtoError::Rejected`] when the master explicitly refused
/// (wrong token, version mismatch, policy) and
/// [`ProtoError::MasterNotAuthentic`] when the worker refuses the master
/// (it could not prove the token, reflected the worker's nonce, or chose a
/// channel mode the worker does not accept) — do not retry, exit non-zero;
/// [`ProtoError::Timeout`] if the whole exchange exceeds `timeout`;
/// otherwise transport or decode errors.
pub async fn client_handshake<S: AsyncRead + AsyncWrite + Unpin>(
    stream: &mut S,
    hello: &WorkerHello,
    token: &str,
    timeout: Duration,
) -> Result<Joined> {
    client_handshake_with(stream, hello, token, PROTECTED_MODES, timeout).await
}

/// [`client_handshake`], accepting the channel modes in `accepted`.
pub async fn client_handshake_with<S: AsyncRead + AsyncWrite + Unpin>(
    stream: &mut S,
    hello: &WorkerHello,
    token: &str,
    accepted: &[ChannelMode],
    timeout: Duration,
) -> Result<Joined> {
    let exchange = async {
        let ours = new_nonce();
        write_msg(stream, &WorkerMsg::Hello(hello.clone(), ours)).await?;
        let (theirs, mode) = match read_small::<MasterMsg, _>(stream).await? {
            Ok(MasterMsg::Challenge { nonce, channel }) => (nonce, channel),
            Ok(MasterMsg::Reject { reason }) => return Err(ProtoError::Rejected { reason }),
            other => {
                let got = other.map_or_else(|kind| kind, |m| m.kind());
                return Err(ProtoError::Unexpected { expected: "Challenge", got: got.into() });
            }
        };
        if theirs == ours {
            return Err(ProtoError::MasterNotAuthentic("it sent this worker's own challenge back".into()));
        }
        if !accepted.contains(&mode) {
            return Err(ProtoError::MasterNotAuthentic(format!(
                "it asks for the {mode} channel, which this worker does not accept (see --allow-plain-channel)"
            )));
        }
        let worker_t = Transcript { theirs: &theirs, ours: &ours, mode, name: &hello.name };
        write_msg(stream, &WorkerMsg::Proof { mac: prove(token, Prover::Worker, &worker_t) }).await?;
        match read_small::<MasterMsg, _>(stream).await? {
            Ok(MasterMsg::Accept { worker_id, mac }) => {
                // The master answered our nonce with its own as `ours`.
                let master_t = Transcript { theirs: &ours, ours: &theirs, mode, name: &hello.name };
                if !verify(token, Prover::Master, &master_t, &mac) {
                    return Err(ProtoError::MasterNotAuthentic(
                        "it could not prove it knows the token (not the real master, or another token)".into(),
                    ));
                }
                Ok(Joined { worker_id, channel: Channel::derive(token, &ours, &theirs, Role::Worker, mode) })
            }
            Ok(MasterMsg::Reject { reason }) => Err(ProtoError::Rejected { reason }),
            other => {
                let got = other.map_or_else(|kind| kind, |m| m.kind());
                Err(ProtoError::Unexpected { expected: "Accept or Reject", got: got.into() })
            }
        }
    };
    tokio::time::timeout(timeout, exchange).await.map_err(|_| ProtoError::Timeout("handshake"))?
}

/// Master side with the encrypted channel; see [`server_handshake_with`].
pub async fn server_handshake<S, F>(stream: &mut S, token: &str, timeout: Duration, accept: F) -> Result<Admitted>
where
    S: AsyncRead + AsyncWrite + Unpin,
    F: FnOnce(&WorkerHello) -> Result<u32, String>,
{
    server_handshake_with(stream, token, ChannelMode::Encrypted, timeout, accept, || {}).await
}

/// Master side. Reads the worker's hello, checks its version, answers its
/// nonce and challenges it, verifies its proof against `token`, then asks
/// `accept` for a `worker_id` (or a rejection reason, e.g. a duplicate
/// name). `on_failed_proof` runs before the refusal is sent, so a caller
/// can count the failure before the peer can try again.
///
/// Every refusal is told to the worker as [`MasterMsg::Reject`] with a
/// reason before the error is returned: [`ProtoError::VersionMismatch`],
/// [`ProtoError::AuthFailed`], [`ProtoError::Rejected`] (from `accept`),
/// [`ProtoError::Unexpected`]. Garbage yields [`ProtoError::Decode`] (or
/// another framing error); [`ProtoError::Timeout`] if the whole exchange
/// exceeds `timeout`.
pub async fn server_handshake_with<S, F, G>(
    stream: &mut S,
    token: &str,
    mode: ChannelMode,
    timeout: Duration,
    accept: F,
    on_failed_proof: G,
) -> Result<Admitted>
where
    S: AsyncRead + AsyncWrite + Unpin,
    F: FnOnce(&WorkerHello) -> Result<u32, String>,
    G: FnOnce(),
{
    let exchange = async {
        let payload = read_frame_limited(stream, MAX_HANDSHAKE_FRAME_BYTES).await?;
        let (hello, theirs) = match decode_early::<WorkerMsg>(&payload) {
            Ok(Ok(WorkerMsg::Hello(hello, nonce))) => (hello, nonce),
            Ok(other) => {
                let got = other.map_or_else(|kind| kind, |m| m.kind());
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
        let mut ours = new_nonce();
        while ours == theirs {
            ours = new_nonce();
        }
        write_msg(stream, &MasterMsg::Challenge { nonce: ours, channel: mode }).await?;
        let mac = match read_small::<WorkerMsg, _>(stream).await? {
            Ok(WorkerMsg::Proof { mac }) => mac,
            other => {
                let got = other.map_or_else(|kind| kind, |m| m.kind());
                reject(stream, format!("expected Proof, got {got}")).await;
                return Err(ProtoError::Unexpected { expected: "Proof", got: got.into() });
            }
        };
        // The worker answered our nonce with its own as `ours`; a master's
        // proof reflected from elsewhere carries the master's label and fails here.
        let worker_t = Transcript { theirs: &ours, ours: &theirs, mode, name: &hello.name };
        if !verify(token, Prover::Worker, &worker_t, &mac) {
            on_failed_proof();
            reject(stream, "authentication failed: wrong token".into()).await;
            return Err(ProtoError::AuthFailed);
        }
        match accept(&hello) {
            Ok(worker_id) => {
                let master_t = Transcript { theirs: &theirs, ours: &ours, mode, name: &hello.name };
                let mac = prove(token, Prover::Master, &master_t);
                write_msg(stream, &MasterMsg::Accept { worker_id, mac }).await?;
                let channel = Channel::derive(token, &theirs, &ours, Role::Master, mode);
                Ok(Admitted { hello, worker_id, channel })
            }
            Err(reason) => {
                reject(stream, reason.clone()).await;
                Err(ProtoError::Rejected { reason })
            }
        }
    };
    tokio::time::timeout(timeout, exchange).await.map_err(|_| ProtoError::Timeout("handshake"))?
}

/// One handshake message, at most [`MAX_HANDSHAKE_FRAME_BYTES`] long
/// (see [`decode_early`]).
async fn read_small<T: Early, R: AsyncRead + Unpin>(r: &mut R) -> Result<Result<T, &'static str>> {
    decode_early(&read_frame_limited(r, MAX_HANDSHAKE_FRAME_BYTES).await?)
}

/// A message type whose first variants are the handshake's.
trait Early: serde::de::DeserializeOwned {
    /// Variants `0..HANDSHAKE` are sent during the handshake.
    const HANDSHAKE: u32;
    /// Every variant's name, by index.
    const NAMES: &'static [&'static str];
}

impl Early for WorkerMsg {
    const HANDSHAKE: u32 = 2;
    const NAMES: &'static [&'static str] = &WorkerMsg::KINDS;
}

impl Early for MasterMsg {
    const HANDSHAKE: u32 = 3;
    const NAMES: &'static [&'static str] = &MasterMsg::KINDS;
}

/// Decodes a frame from a peer that has proved nothing yet: a handshake
/// variant in full, any later one only by name (`Err(name)`), so that its
/// fields' length claims never reach serde, which reserves up to 1 MiB
/// for a claimed `Vec` before reading it.
fn decode_early<T: Early>(payload: &[u8]) -> Result<Result<T, &'static str>> {
    let index = payload.get(..4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    match index.and_then(|i| if i >= T::HANDSHAKE { T::NAMES.get(i as usize) } else { None }) {
        Some(name) => Ok(Err(name)),
        // A handshake variant, or an index bincode refuses before any field.
        None => decode_payload(payload).map(Ok),
    }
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
