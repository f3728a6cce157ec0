//! The one error type of the crate.

use thiserror::Error;

/// Everything that can go wrong while speaking the protocol.
///
/// Every failure caused by the peer (bad bytes, wrong version, wrong proof,
/// forged lengths) surfaces as one of these variants — never as a panic.
#[derive(Debug, Error)]
pub enum ProtoError {
    /// A frame's length prefix (or an encoded message) exceeds the limit.
    /// Raised before any buffer of that size is allocated.
    #[error("frame of {len} bytes exceeds the maximum of {max} bytes")]
    TooLarge {
        /// The length that was claimed or needed.
        len: u64,
        /// The limit it broke.
        max: u64,
    },
    /// The payload of a frame is not a valid message (includes inner lengths
    /// that claim more than the frame limit allows).
    #[error("malformed message: {0}")]
    Decode(#[source] bincode::Error),
    /// A message could not be serialised (in practice: it was too large).
    #[error("cannot encode message: {0}")]
    Encode(#[source] bincode::Error),
    /// The underlying transport failed.
    #[error("i/o error: {0}")]
    Io(#[from] std::io::Error),
    /// The peer closed the connection cleanly, between two frames.
    #[error("connection closed by peer")]
    Closed,
    /// The peer closed the connection in the middle of a frame.
    #[error("connection closed mid-frame: expected {expected} bytes, got {got}")]
    Truncated {
        /// Bytes the frame (prefix included) should have had.
        expected: u64,
        /// Bytes that actually arrived.
        got: u64,
    },
    /// The two sides speak different protocol versions.
    #[error("protocol version mismatch: we speak {ours}, peer speaks {theirs}")]
    VersionMismatch {
        /// Our [`crate::PROTOCOL_VERSION`].
        ours: u32,
        /// The version the peer announced.
        theirs: u32,
    },
    /// The peer's proof of the shared token was wrong.
    #[error("authentication failed")]
    AuthFailed,
    /// The master explicitly refused this worker; retrying will not help.
    #[error("rejected by master: {reason}")]
    Rejected {
        /// The master's explanation, meant for a human.
        reason: String,
    },
    /// The peer sent a valid message that makes no sense at this point.
    #[error("unexpected message: expected {expected}, got {got}")]
    Unexpected {
        /// What the protocol state called for.
        expected: &'static str,
        /// A short description of what arrived.
        got: String,
    },
    /// A frame of the protected channel failed authentication.
    #[error("protected channel: {0}")]
    Forged(&'static str),
    /// The master could not prove it knows the token (or reflected the
    /// worker's own challenge): the worker refuses it.
    #[error("refused the master: {0}")]
    MasterNotAuthentic(String),
    /// A deadline passed (e.g. the handshake took too long).
    #[error("timed out during {0}")]
    Timeout(&'static str),
    /// Pixel data is inconsistent with its rectangle or its hash.
    #[error("bad pixel data: {0}")]
    Pixels(String),
    /// A chunked scene-file transfer broke its rules.
    #[error("bad scene file transfer: {0}")]
    SceneTransfer(String),
}

/// Shorthand for results of this crate.
pub type Result<T, E = ProtoError> = std::result::Result<T, E>;
