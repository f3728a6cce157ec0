//! `rtrt-proto`: the wire protocol between the rtrt master (display host)
//! and its render workers.
//!
//! What it is: typed messages ([`WorkerMsg`], [`MasterMsg`]) serialised with
//! bincode, a length-prefixed framing with a hard size limit
//! ([`FrameCodec`], [`read_msg`], [`write_msg`], [`MAX_FRAME_BYTES`]), tile
//! pixel encoding ([`encode_pixels`], [`decode_pixels`], [`pixels_hash`]),
//! tile AOV planes ([`aovs`]), chunked scene-file transfer ([`scene_files`]), content hashes
//! ([`ContentHash`]), and shared-token authentication ([`auth`],
//! [`handshake`]). Every decode of peer data returns a [`ProtoError`]
//! rather than panicking, and no length read from the wire can make it
//! allocate beyond [`MAX_FRAME_BYTES`].
//!
//! What it deliberately is not: it knows nothing of ray tracing — cameras,
//! settings and build statistics are plain data that master and worker
//! interpret — and it has no sockets policy: it never listens, connects,
//! retries or spawns; it works on any `AsyncRead + AsyncWrite` the caller
//! hands it.
//!
//! Where to start reading: [`messages`] (the conversation, in order), then
//! [`handshake`] (how a connection begins), then [`framing`].

pub mod aovs;
pub mod auth;
pub mod channel;
pub mod error;
pub mod framing;
pub mod handshake;
pub mod hash;
pub mod messages;
pub mod pixels;
pub mod scene_files;

pub use aovs::{decode_plane, encode_plane, AovPlanes};
pub use channel::{Channel, ChannelMode, Role};
pub use error::{ProtoError, Result};
pub use framing::{
    decode_payload, encode_frame, encode_payload, frame_len, read_frame, read_frame_limited, read_msg, write_msg,
    FrameCodec, FRAME_HEADER_BYTES, MAX_FRAME_BYTES, MAX_HANDSHAKE_FRAME_BYTES,
};
pub use handshake::{
    client_handshake, client_handshake_with, server_handshake, server_handshake_with, Admitted, Joined,
    DEFAULT_HANDSHAKE_TIMEOUT, PROTECTED_MODES,
};
pub use hash::{content_hash_builtin, content_hash_files, content_hash_scene_files, pixels_hash, ContentHash};
pub use messages::*;
pub use pixels::{decode_pixels, decode_pixels_into, encode_pixels};
pub use scene_files::{
    chunk_scene_files, tree_chunk, validate_rel_path, SceneFileAssembler, TreeAssembler, MAX_SCENE_BYTES,
    MAX_TREE_BYTES, SCENE_CHUNK_BYTES, TREE_REL_PATH,
};
