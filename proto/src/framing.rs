//! The one place that turns messages into bytes and back.
//!
//! A frame is a `u32` little-endian payload length followed by that many
//! bytes of bincode (fixed-width integers, little endian, trailing bytes
//! rejected). Every length is checked against [`MAX_FRAME_BYTES`] before a
//! buffer is allocated for it, and bincode runs with the same limit so an
//! inner `Vec` or `String` length cannot claim more than the frame holds.
//!
//! Two front ends share the same rules: [`FrameCodec`] for
//! `tokio_util::codec::Framed`, and [`read_msg`]/[`write_msg`] for plain
//! `AsyncRead`/`AsyncWrite` streams.

use std::marker::PhantomData;

use bincode::Options;
use bytes::{Buf, BufMut, BytesMut};
use serde::{de::DeserializeOwned, Serialize};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio_util::codec::{Decoder, Encoder};

use crate::channel::{Channel, ChannelMode};
use crate::error::{ProtoError, Result};

/// Largest payload a frame may carry (16 MiB), excluding the 4-byte prefix.
/// Checked on both send and receive, before allocating.
pub const MAX_FRAME_BYTES: u32 = 16 * 1024 * 1024;

/// Largest payload a frame may carry before the peer is authenticated
/// (8 KiB): a handshake message is far smaller, so an unauthenticated peer
/// can make the other side hold only this much per connection.
pub const MAX_HANDSHAKE_FRAME_BYTES: u32 = 8 * 1024;

/// Bytes of the length prefix.
pub const FRAME_HEADER_BYTES: usize = 4;

/// The bincode configuration of the protocol. Every encode and decode goes through it.
fn opts() -> impl Options {
    bincode::DefaultOptions::new()
        .with_limit(u64::from(MAX_FRAME_BYTES))
        .with_fixint_encoding()
        .with_little_endian()
        .reject_trailing_bytes()
}

fn map_encode_err(e: bincode::Error) -> ProtoError {
    match *e {
        bincode::ErrorKind::SizeLimit => {
            ProtoError::TooLarge { len: u64::from(MAX_FRAME_BYTES) + 1, max: u64::from(MAX_FRAME_BYTES) }
        }
        _ => ProtoError::Encode(e),
    }
}

/// Serialises one message to a payload (no prefix). Fails with
/// [`ProtoError::TooLarge`] if it would exceed [`MAX_FRAME_BYTES`].
pub fn encode_payload<T: Serialize>(msg: &T) -> Result<Vec<u8>> {
    opts().serialize(msg).map_err(map_encode_err)
}

/// Deserialises one payload (no prefix). Never panics and never allocates
/// beyond [`MAX_FRAME_BYTES`], whatever the bytes.
pub fn decode_payload<T: DeserializeOwned>(payload: &[u8]) -> Result<T> {
    if payload.len() > MAX_FRAME_BYTES as usize {
        return Err(ProtoError::TooLarge { len: payload.len() as u64, max: u64::from(MAX_FRAME_BYTES) });
    }
    opts().deserialize(payload).map_err(ProtoError::Decode)
}

/// Bytes `msg` occupies as a frame on the wire (prefix and payload),
/// computed without encoding it: what a link carries for it, before TCP/IP.
pub fn frame_len<T: Serialize>(msg: &T) -> Result<u64> {
    Ok(opts().serialized_size(msg).map_err(map_encode_err)? + FRAME_HEADER_BYTES as u64)
}

/// Serialises one message as a complete frame (prefix and payload).
pub fn encode_frame<T: Serialize>(msg: &T) -> Result<Vec<u8>> {
    let mut buf = BytesMut::new();
    encode_frame_into(msg, &mut buf)?;
    Ok(buf.to_vec())
}

/// Appends one frame to `dst`; on error `dst` is left as it was.
fn encode_frame_into<T: Serialize>(msg: &T, dst: &mut BytesMut) -> Result<()> {
    let start = dst.len();
    dst.put_u32_le(0);
    let res = opts().serialize_into((&mut *dst).writer(), msg);
    if let Err(e) = res {
        dst.truncate(start);
        return Err(map_encode_err(e));
    }
    let len = dst.len() - start - FRAME_HEADER_BYTES;
    // The bincode limit already guarantees this; keep the check local and explicit.
    let Ok(len32) = u32::try_from(len) else {
        dst.truncate(start);
        return Err(ProtoError::TooLarge { len: len as u64, max: u64::from(MAX_FRAME_BYTES) });
    };
    if len32 > MAX_FRAME_BYTES {
        dst.truncate(start);
        return Err(ProtoError::TooLarge { len: len as u64, max: u64::from(MAX_FRAME_BYTES) });
    }
    dst[start..start + FRAME_HEADER_BYTES].copy_from_slice(&len32.to_le_bytes());
    Ok(())
}

/// Appends one frame to `dst`, sealed by `channel` if there is one: the
/// payload is protected in place and the tag appended, and the prefix
/// counts both.
fn encode_sealed<T: Serialize>(msg: &T, dst: &mut BytesMut, channel: Option<&mut Channel>) -> Result<()> {
    let start = dst.len();
    encode_frame_into(msg, dst)?;
    let Some(channel) = channel else { return Ok(()) };
    let sealed = channel.seal(&mut dst[start + FRAME_HEADER_BYTES..]);
    match sealed {
        Ok(Some(tag)) => {
            dst.extend_from_slice(&tag);
            let len = (dst.len() - start - FRAME_HEADER_BYTES) as u32;
            dst[start..start + FRAME_HEADER_BYTES].copy_from_slice(&len.to_le_bytes());
            Ok(())
        }
        Ok(None) => Ok(()),
        Err(e) => {
            dst.truncate(start);
            Err(e)
        }
    }
}

/// Checks a length prefix against the limit.
fn check_len(len: u32) -> Result<usize> {
    if len > MAX_FRAME_BYTES {
        return Err(ProtoError::TooLarge { len: u64::from(len), max: u64::from(MAX_FRAME_BYTES) });
    }
    Ok(len as usize)
}

/// A `tokio_util` codec that decodes frames into `In` and encodes `Out`.
///
/// The master uses `FrameCodec<WorkerMsg, MasterMsg>`, the worker
/// `FrameCodec<MasterMsg, WorkerMsg>`. At end of stream, leftover bytes of an
/// incomplete frame yield [`ProtoError::Truncated`].
pub struct FrameCodec<In, Out> {
    /// The protected channel, once the handshake set it up (none: plain frames).
    channel: Option<Channel>,
    _marker: PhantomData<fn(Out) -> In>,
}

impl<In, Out> FrameCodec<In, Out> {
    /// A codec of plain frames, holding no state beyond the buffer `Framed` owns.
    pub fn new() -> Self {
        FrameCodec { channel: None, _marker: PhantomData }
    }

    /// A codec whose frames go through `channel` (as agreed in the
    /// handshake): a payload is sealed after encoding and opened before
    /// decoding, and a frame that fails is an error that ends the stream.
    pub fn with_channel(channel: Channel) -> Self {
        let channel = (channel.mode() != ChannelMode::Plain).then_some(channel);
        FrameCodec { channel, _marker: PhantomData }
    }

    fn overhead(&self) -> usize {
        self.channel.as_ref().map_or(0, Channel::overhead)
    }
}

impl<In, Out> Default for FrameCodec<In, Out> {
    fn default() -> Self {
        Self::new()
    }
}

impl<In, Out> Clone for FrameCodec<In, Out> {
    fn clone(&self) -> Self {
        FrameCodec { channel: self.channel.clone(), _marker: PhantomData }
    }
}

impl<In, Out> std::fmt::Debug for FrameCodec<In, Out> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("FrameCodec")
    }
}

impl<In: DeserializeOwned, Out> Decoder for FrameCodec<In, Out> {
    type Item = In;
    type Error = ProtoError;

    fn decode(&mut self, src: &mut BytesMut) -> Result<Option<In>> {
        let Some(prefix) = src.get(..FRAME_HEADER_BYTES) else {
            return Ok(None);
        };
        let mut len_bytes = [0u8; FRAME_HEADER_BYTES];
        len_bytes.copy_from_slice(prefix);
        let claimed = u32::from_le_bytes(len_bytes);
        let overhead = self.overhead();
        let len = check_len(claimed.saturating_sub(overhead as u32))? + overhead.min(claimed as usize);
        let total = FRAME_HEADER_BYTES + len;
        if src.len() < total {
            // Bounded by MAX_FRAME_BYTES thanks to check_len.
            src.reserve(total - src.len());
            return Ok(None);
        }
        src.advance(FRAME_HEADER_BYTES);
        let mut body = src.split_to(len);
        let n = match &mut self.channel {
            Some(c) => c.open(&mut body)?,
            None => body.len(),
        };
        decode_payload(&body[..n]).map(Some)
    }

    fn decode_eof(&mut self, src: &mut BytesMut) -> Result<Option<In>> {
        match self.decode(src)? {
            Some(msg) => Ok(Some(msg)),
            None if src.is_empty() => Ok(None),
            None => {
                let got = src.len() as u64;
                let expected = match src.get(..FRAME_HEADER_BYTES) {
                    Some(p) => {
                        let mut b = [0u8; FRAME_HEADER_BYTES];
                        b.copy_from_slice(p);
                        FRAME_HEADER_BYTES as u64 + u64::from(u32::from_le_bytes(b))
                    }
                    None => FRAME_HEADER_BYTES as u64,
                };
                src.clear();
                Err(ProtoError::Truncated { expected, got })
            }
        }
    }
}

impl<In, Out: Serialize> Encoder<Out> for FrameCodec<In, Out> {
    type Error = ProtoError;

    fn encode(&mut self, item: Out, dst: &mut BytesMut) -> Result<()> {
        encode_sealed(&item, dst, self.channel.as_mut())
    }
}

impl<'a, In, Out: Serialize> Encoder<&'a Out> for FrameCodec<In, Out> {
    type Error = ProtoError;

    fn encode(&mut self, item: &'a Out, dst: &mut BytesMut) -> Result<()> {
        encode_sealed(item, dst, self.channel.as_mut())
    }
}

/// Reads exactly `buf.len()` bytes; returns how many arrived before EOF.
async fn read_full<R: AsyncRead + Unpin>(r: &mut R, buf: &mut [u8]) -> Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        let n = r.read(&mut buf[filled..]).await?;
        if n == 0 {
            break;
        }
        filled += n;
    }
    Ok(filled)
}

/// Reads one frame's payload. EOF before the first byte is
/// [`ProtoError::Closed`]; EOF later is [`ProtoError::Truncated`]; an
/// oversized prefix is [`ProtoError::TooLarge`] before anything is allocated.
///
/// Not cancel-safe: if the future is dropped mid-frame the stream is out of
/// step. Use [`FrameCodec`] where messages are awaited inside `select!`.
pub async fn read_frame<R: AsyncRead + Unpin>(r: &mut R) -> Result<Vec<u8>> {
    read_frame_limited(r, MAX_FRAME_BYTES).await
}

/// [`read_frame`] with a lower limit `max` on the payload (checked before
/// allocating), e.g. [`MAX_HANDSHAKE_FRAME_BYTES`] before authentication.
pub async fn read_frame_limited<R: AsyncRead + Unpin>(r: &mut R, max: u32) -> Result<Vec<u8>> {
    let mut prefix = [0u8; FRAME_HEADER_BYTES];
    let got = read_full(r, &mut prefix).await?;
    if got == 0 {
        return Err(ProtoError::Closed);
    }
    if got < FRAME_HEADER_BYTES {
        return Err(ProtoError::Truncated { expected: FRAME_HEADER_BYTES as u64, got: got as u64 });
    }
    let claimed = u32::from_le_bytes(prefix);
    if claimed > max.min(MAX_FRAME_BYTES) {
        return Err(ProtoError::TooLarge { len: u64::from(claimed), max: u64::from(max.min(MAX_FRAME_BYTES)) });
    }
    let len = claimed as usize;
    let mut payload = vec![0u8; len];
    let got = read_full(r, &mut payload).await?;
    if got < len {
        return Err(ProtoError::Truncated {
            expected: (FRAME_HEADER_BYTES + len) as u64,
            got: (FRAME_HEADER_BYTES + got) as u64,
        });
    }
    Ok(payload)
}

/// Reads and decodes one message. Same errors as [`read_frame`] plus
/// [`ProtoError::Decode`]; not cancel-safe.
pub async fn read_msg<T: DeserializeOwned, R: AsyncRead + Unpin>(r: &mut R) -> Result<T> {
    let payload = read_frame(r).await?;
    decode_payload(&payload)
}

/// Encodes one message as a frame, writes it and flushes.
pub async fn write_msg<T: Serialize, W: AsyncWrite + Unpin>(w: &mut W, msg: &T) -> Result<()> {
    let frame = encode_frame(msg)?;
    w.write_all(&frame).await?;
    w.flush().await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefix_is_little_endian_payload_length() {
        let frame = encode_frame(&(7u32, 9u8)).expect("encodes");
        assert_eq!(frame, vec![5, 0, 0, 0, 7, 0, 0, 0, 9]);
    }

    #[test]
    fn trailing_bytes_rejected() {
        assert!(matches!(decode_payload::<u32>(&[1, 0, 0, 0, 0]), Err(ProtoError::Decode(_))));
    }
}
