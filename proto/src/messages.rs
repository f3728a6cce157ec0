//! The typed messages: [`WorkerMsg`] (worker → master) and [`MasterMsg`]
//! (master → worker), plus the plain-data structs they carry.
//!
//! Conversation, in order:
//!
//! 1. worker [`WorkerMsg::Hello`] (with its nonce) → master
//!    [`MasterMsg::Challenge`] (its nonce) → worker [`WorkerMsg::Proof`]
//!    → master [`MasterMsg::Accept`] (with its own proof) or
//!    [`MasterMsg::Reject`] (see [`crate::handshake`]); every later frame
//!    goes through the protected channel ([`crate::channel`]).
//! 2. master [`MasterMsg::LoadScene`]; a worker without the scene cached
//!    answers [`WorkerMsg::NeedSceneFiles`] and receives a run of
//!    [`MasterMsg::SceneFileChunk`]s (see [`crate::scene_files`]); then
//!    [`WorkerMsg::SceneReady`] or [`WorkerMsg::SceneError`]. A worker that
//!    keeps built scenes asks [`WorkerMsg::NeedSceneTree`] instead; the
//!    master then sends the built scene as [`MasterMsg::SceneTreeChunk`]s
//!    if it holds one written by the same program, else the files. A
//!    worker that cannot use the tree it got asks
//!    [`WorkerMsg::NeedSceneFiles`] after it. Until it is ready the
//!    worker says how far it has got with [`WorkerMsg::LoadProgress`].
//! 3. per frame: [`MasterMsg::FrameStart`], then any number of
//!    [`MasterMsg::TileJob`]s, each answered by a [`WorkerMsg::TileResult`]
//!    (or [`WorkerMsg::JobError`]); in a frame whose [`FrameStart::aovs`] is
//!    set, by a [`WorkerMsg::TileResultWithAovs`] instead.
//! 4. [`MasterMsg::Heartbeat`]/[`WorkerMsg::Heartbeat`] at any time;
//!    [`MasterMsg::Shutdown`] / [`WorkerMsg::Goodbye`] to leave.
//!
//! Compatibility rule: [`WorkerMsg::Hello`] stays variant 0 and
//! [`WorkerHello::version`] stays its first field in every protocol version,
//! so a master can always read the version of a worker it cannot otherwise
//! understand and reject it with a reason.

use serde::{Deserialize, Serialize};

use crate::hash::ContentHash;

/// The protocol version spoken by this crate. Peers must match exactly.
///
/// History: 2 added [`FrameStart::aovs`] and [`WorkerMsg::TileResultWithAovs`];
/// 4 added [`FrameStart::sample`]; 5 added [`WorkerMsg::LoadProgress`];
/// 6 added [`ChunkData`], scene files packed with lz4; 7 added
/// [`WorkerMsg::NeedSceneTree`] and [`MasterMsg::SceneTreeChunk`].
pub const PROTOCOL_VERSION: u32 = 7;

/// Most pixels a [`MasterMsg::TileJob`] rect may cover (4 Mi pixels, 12 MiB
/// of RGB8), so that even a `Raw` [`TileResult`] always fits in a frame of
/// [`crate::MAX_FRAME_BYTES`]. Masters must not send larger jobs; workers
/// should answer larger ones with [`WorkerMsg::JobError`].
pub const MAX_TILE_PIXELS: u64 = 4 * 1024 * 1024;

/// Most pixels a job of a frame with [`FrameStart::aovs`] may cover (512 Ki
/// pixels): a raw tile then carries 19 bytes per pixel (RGB8, an `f32` depth
/// and three `f32` normal components), 9.5 MiB, still inside a frame of
/// [`crate::MAX_FRAME_BYTES`]. Masters must not send larger AOV jobs; workers
/// should answer larger ones with [`WorkerMsg::JobError`].
pub const MAX_AOV_TILE_PIXELS: u64 = 512 * 1024;

/// Messages a worker sends to the master.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WorkerMsg {
    /// First message on a connection. Must stay variant 0 (see module docs).
    Hello(WorkerHello, Challenge),
    /// Answer to [`MasterMsg::Challenge`].
    Proof {
        /// The worker's answer to the master's nonce, see [`crate::auth::prove`].
        mac: [u8; 32],
    },
    /// The worker lacks the files of a scene it was told to load.
    NeedSceneFiles {
        /// The [`MasterMsg::LoadScene::scene_id`] being loaded.
        scene_id: u32,
    },
    /// A scene is loaded and its acceleration structure built.
    SceneReady {
        /// The [`MasterMsg::LoadScene::scene_id`] now ready.
        scene_id: u32,
        /// What was built, for the master's display and logs.
        stats: BuildStatsMsg,
    },
    /// A scene could not be loaded or built.
    SceneError {
        /// The [`MasterMsg::LoadScene::scene_id`] that failed.
        scene_id: u32,
        /// Human-readable cause.
        message: String,
    },
    /// The pixels of one finished [`MasterMsg::TileJob`].
    TileResult(TileResult),
    /// A tile job could not be rendered (e.g. unknown frame or scene).
    JobError {
        /// The job's frame.
        frame_id: u64,
        /// The job that failed.
        job_id: u64,
        /// Human-readable cause.
        message: String,
    },
    /// Liveness signal; also answers a [`MasterMsg::Heartbeat`].
    Heartbeat {
        /// Echo of the master's last heartbeat `seq` (0 if none yet), for round-trip timing.
        seq: u64,
        /// Tile jobs received but not yet answered, for the master's load balancing.
        jobs_in_flight: u32,
    },
    /// The worker is leaving on purpose; the connection closes next.
    Goodbye,
    /// The answer to a [`MasterMsg::TileJob`] of a frame whose
    /// [`FrameStart::aovs`] is set: the pixels and the tile's AOVs. (A
    /// separate variant, so that results without AOVs carry no extra byte.)
    TileResultWithAovs(TileResult, TileAovs),
    /// How far the loading of a scene has got, sent between
    /// [`MasterMsg::LoadScene`] and [`WorkerMsg::SceneReady`] when it changes,
    /// at most a few times a second. Only for display: nothing waits for it.
    LoadProgress(LoadProgress),
    /// The worker lacks the files of a scene it was told to load and would
    /// rather take the scene built, as its tree cache keeps it: the master
    /// answers with [`MasterMsg::SceneTreeChunk`]s when it holds such a
    /// file written by the program `program` names, else with the files
    /// ([`MasterMsg::SceneFileChunk`]s), as for
    /// [`WorkerMsg::NeedSceneFiles`].
    NeedSceneTree {
        /// The [`MasterMsg::LoadScene::scene_id`] being loaded.
        scene_id: u32,
        /// Which program the worker is (the digest its tree-cache files
        /// carry): only a tree it wrote itself can be used.
        program: [u8; 32],
    },
}

/// What a loading worker is doing, and how much of it is done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoadProgress {
    /// The [`MasterMsg::LoadScene::scene_id`] being loaded.
    pub scene_id: u32,
    /// The step it is at.
    pub stage: LoadStage,
    /// Thousandths of the step done, where known (at most
    /// [`LoadProgress::PERMILLE_MAX`]; a master refuses more).
    pub permille: Option<u16>,
}

impl LoadProgress {
    /// The whole of a step, in [`LoadProgress::permille`].
    pub const PERMILLE_MAX: u16 = 1000;

    /// Whether the fields are in range.
    pub fn is_valid(&self) -> bool {
        self.permille.is_none_or(|p| p <= Self::PERMILLE_MAX)
    }
}

/// The steps of loading a scene, in the order they happen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum LoadStage {
    /// Reading and parsing the scene's files (models, materials, textures).
    Reading,
    /// Receiving the scene's files from the master.
    Receiving,
    /// Building the triangle records and the kd-tree.
    Building,
}

impl LoadStage {
    /// The step in a few words, for logs and displays ("building").
    pub fn verb(self) -> &'static str {
        match self {
            LoadStage::Reading => "reading",
            LoadStage::Receiving => "receiving",
            LoadStage::Building => "building",
        }
    }
}

/// A fresh nonce one side sends for the other to answer.
pub type Challenge = [u8; 32];

/// What a worker says about itself when it connects.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorkerHello {
    /// The worker's [`PROTOCOL_VERSION`]. Must stay the first field.
    pub version: u32,
    /// Human-readable worker name (host name by default); part of the auth proof.
    pub name: String,
    /// Render threads the worker will use, so the master can size its job queue.
    pub threads: u32,
    /// Widest SIMD level the worker runs, e.g. `"avx512"`, `"avx2"`, `"neon"`, for display.
    pub simd: String,
    /// Scenes already in the worker's cache, so the master can skip sending
    /// files; at most [`MAX_HELLO_CACHED_SCENES`], so the hello fits in
    /// [`crate::MAX_HANDSHAKE_FRAME_BYTES`].
    #[serde(deserialize_with = "cached_scenes")]
    pub cached_scenes: Vec<ContentHash>,
}

/// Reads a hello's cached scenes, reserving room for at most
/// [`MAX_HELLO_CACHED_SCENES`] before they arrive: serde would reserve up
/// to 1 MiB for a count claimed by a peer that has proved nothing yet.
fn cached_scenes<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<ContentHash>, D::Error> {
    struct Hashes;
    impl<'de> serde::de::Visitor<'de> for Hashes {
        type Value = Vec<ContentHash>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a sequence of content hashes")
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(MAX_HELLO_CACHED_SCENES));
            while let Some(h) = seq.next_element()? {
                out.push(h);
            }
            Ok(out)
        }
    }
    d.deserialize_seq(Hashes)
}

/// Most cached scenes a [`WorkerHello`] lists.
pub const MAX_HELLO_CACHED_SCENES: usize = 128;

/// Messages the master sends to a worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MasterMsg {
    /// The master's challenge, answered by [`WorkerMsg::Proof`].
    Challenge {
        /// Fresh random bytes, never reused, see [`crate::auth::new_nonce`].
        nonce: [u8; 32],
        /// How frames are protected after the handshake.
        channel: crate::channel::ChannelMode,
    },
    /// The worker proved the token; the master proves it in turn.
    Accept {
        /// The id the master will use for this worker in logs and displays.
        worker_id: u32,
        /// The master's answer to the worker's nonce, see [`crate::auth::prove`].
        mac: [u8; 32],
    },
    /// Handshake failed; the master closes the connection next. Do not retry.
    Reject {
        /// Why, for a human (e.g. version mismatch, authentication failed).
        reason: String,
    },
    /// Load (or find in cache) a scene and build it; answered by
    /// [`WorkerMsg::SceneReady`], [`WorkerMsg::SceneError`] or
    /// [`WorkerMsg::NeedSceneFiles`].
    LoadScene {
        /// Master-chosen handle used by later messages to name this scene.
        scene_id: u32,
        /// What to load.
        spec: SceneRef,
        /// Name of the file bundle (a directory of the master's scene root)
        /// that `spec`'s relative paths live in; `None` for builtins or when
        /// paths are relative to the scene root itself.
        bundle: Option<String>,
        /// Content hash of the scene's files (or builtin name), the worker's cache key.
        hash: ContentHash,
    },
    /// One piece of a scene's files, sent after [`WorkerMsg::NeedSceneFiles`].
    /// Reassemble with [`crate::scene_files::SceneFileAssembler`].
    SceneFileChunk(SceneFileChunk),
    /// Start of a frame: fixes camera and settings for the tile jobs that follow.
    FrameStart(FrameStart),
    /// Render one rectangle of the current frame.
    TileJob {
        /// The [`FrameStart::frame_id`] this job belongs to.
        frame_id: u64,
        /// Unique (per connection) job id, echoed in the result.
        job_id: u64,
        /// Pixels to render.
        rect: TileRect,
    },
    /// Jobs of this frame (and older ones) still queued are no longer wanted.
    CancelFrame {
        /// Frames up to and including this id may be dropped.
        frame_id: u64,
    },
    /// Liveness signal; the worker answers with its own heartbeat.
    Heartbeat {
        /// Increasing sequence number, echoed by the worker.
        seq: u64,
    },
    /// The master is going away or dismissing this worker; close after reading.
    Shutdown {
        /// Why, for the worker's log.
        reason: String,
    },
    /// One piece of the built scene (a tree-cache file, as one file named
    /// [`crate::scene_files::TREE_REL_PATH`]), sent after
    /// [`WorkerMsg::NeedSceneTree`], by the rules of the scene files'
    /// chunks. Reassemble with [`crate::scene_files::TreeAssembler`].
    SceneTreeChunk(SceneFileChunk),
}

/// How a scene is named. The worker resolves relative paths against its copy
/// of the master's scene files (cache), never against arbitrary local paths.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SceneRef {
    /// A procedurally generated scene known to both sides by name.
    Builtin(String),
    /// One scene of a manifest file.
    Manifest {
        /// Path of the manifest, relative and with forward slashes.
        manifest_rel: String,
        /// The scene's name within the manifest.
        name: String,
    },
    /// A single Wavefront OBJ file (materials and textures beside it).
    Obj {
        /// Path of the `.obj`, relative and with forward slashes.
        rel: String,
    },
}

/// One scene file as a whole: what [`crate::scene_files`] splits and reassembles.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneFile {
    /// Path relative to the bundle root, forward slashes, no `..`.
    pub rel_path: String,
    /// The file's contents.
    pub bytes: Vec<u8>,
}

/// A piece of one scene file. Chunks of a file arrive in order, files one
/// after another; each chunk fits comfortably in a frame.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneFileChunk {
    /// The scene being transferred.
    pub scene_id: u32,
    /// The file this piece belongs to.
    pub rel_path: String,
    /// Byte offset of `data` within the file; must equal the bytes received so far.
    pub offset: u64,
    /// The file's full length, so the receiver can check and pre-size.
    pub total_len: u64,
    /// The file's bytes at `offset..`, raw or packed.
    pub data: ChunkData,
    /// True on the final chunk of the final file: the transfer is complete.
    pub last: bool,
}

/// How a [`SceneFileChunk`]'s bytes travel.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChunkData {
    /// The bytes themselves.
    Raw(Vec<u8>),
    /// An lz4_flex block (no size prefix) that unpacks to exactly `len`
    /// bytes; `len` is a claim the receiver checks against the file's rest
    /// and the chunk size before it sizes anything by it.
    Lz4 {
        /// The unpacked length.
        len: u32,
        /// The packed block.
        packed: Vec<u8>,
    },
}

impl ChunkData {
    /// The length of the file bytes it stands for (the claim, when packed).
    pub fn len(&self) -> u64 {
        match self {
            ChunkData::Raw(b) => b.len() as u64,
            ChunkData::Lz4 { len, .. } => u64::from(*len),
        }
    }

    /// Whether it stands for no bytes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes on the wire.
    pub fn wire_len(&self) -> usize {
        match self {
            ChunkData::Raw(b) => b.len(),
            ChunkData::Lz4 { packed, .. } => packed.len(),
        }
    }
}

/// Facts about a built scene, reported by [`WorkerMsg::SceneReady`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BuildStatsMsg {
    /// Triangles in the scene.
    pub triangles: u64,
    /// Nodes of the acceleration structure (inner and leaf).
    pub nodes: u64,
    /// Leaf nodes of the acceleration structure.
    pub leaves: u64,
    /// Depth of the acceleration structure, a quality hint.
    pub max_depth: u32,
    /// Milliseconds spent parsing and loading files (0 for a cache hit of a built scene).
    pub load_ms: f64,
    /// Milliseconds spent building the acceleration structure.
    pub build_ms: f64,
    /// Bytes of memory held by the built scene.
    pub memory_bytes: u64,
}

/// Everything fixed for the duration of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameStart {
    /// Increasing frame number; tile jobs and results name it.
    pub frame_id: u64,
    /// The loaded scene to render ([`MasterMsg::LoadScene::scene_id`]).
    pub scene_id: u32,
    /// Where we look from.
    pub camera: CameraMsg,
    /// How we render.
    pub settings: RenderSettingsMsg,
    /// How the worker should compress tile pixels (`None` for loopback).
    pub compression: Compression,
    /// Whether [`crate::PixelEncoding::Unchanged`] may be used this frame.
    /// The master clears it when it no longer holds the previous frame.
    pub allow_unchanged: bool,
    /// Whether the master wants the depth and normal AOVs of this frame: the
    /// jobs are then answered with [`WorkerMsg::TileResultWithAovs`].
    pub aovs: bool,
    /// Which sample of each pixel the frame's rays go through: 0 is the
    /// pixel centre, later ones are spread over the pixel (the core's
    /// `scene::sample`), so a master can average frames of a still camera.
    pub sample: u32,
}

/// A pinhole camera as plain data (right-handed, world units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraMsg {
    /// Eye position.
    pub eye: [f32; 3],
    /// Point the camera looks at.
    pub look_at: [f32; 3],
    /// Up direction (need not be orthogonal to the view direction).
    pub up: [f32; 3],
    /// Vertical field of view in degrees.
    pub fov_y_deg: f32,
}

/// Render settings as plain data; the worker interprets the strings.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RenderSettingsMsg {
    /// Image width in pixels (tile rects lie inside it).
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Maximum ray bounce depth.
    pub max_depth: u32,
    /// Nominal tile edge in pixels, for the worker's scheduling hints.
    pub tile_size: u32,
    /// Requested packet/traversal mode by name; `""` means the worker's fastest.
    pub mode: String,
    /// Requested ray-triangle test by name; `""` means the worker's default.
    pub triangle_test: String,
}

/// A rectangle of the image, in pixels, origin top-left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TileRect {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width in pixels.
    pub w: u32,
    /// Height in pixels.
    pub h: u32,
}

impl TileRect {
    /// Bytes of RGB8 pixels this rect holds (`w * h * 3`), or `None` if that
    /// overflows `usize` — compute expected lengths with this, never from the wire.
    pub fn rgb_len(&self) -> Option<usize> {
        usize::try_from(self.w).ok()?.checked_mul(usize::try_from(self.h).ok()?)?.checked_mul(3)
    }

    /// Pixels covered (`w * h`), exact in `u64`.
    pub fn pixels(&self) -> u64 {
        u64::from(self.w) * u64::from(self.h)
    }

    /// Whether a job of this rect is allowed: non-empty, at most
    /// [`MAX_TILE_PIXELS`], and inside a `width` × `height` image.
    pub fn is_valid_job(&self, width: u32, height: u32) -> bool {
        self.w > 0 && self.h > 0 && self.pixels() <= MAX_TILE_PIXELS && self.fits_in(width, height)
    }

    /// Whether a job of this rect is allowed in a frame that asks for AOVs:
    /// [`TileRect::is_valid_job`] and at most [`MAX_AOV_TILE_PIXELS`].
    pub fn is_valid_aov_job(&self, width: u32, height: u32) -> bool {
        self.is_valid_job(width, height) && self.pixels() <= MAX_AOV_TILE_PIXELS
    }

    /// Whether the rect lies entirely inside a `width` × `height` image.
    pub fn fits_in(&self, width: u32, height: u32) -> bool {
        u64::from(self.x) + u64::from(self.w) <= u64::from(width)
            && u64::from(self.y) + u64::from(self.h) <= u64::from(height)
    }
}

/// The rendered pixels of one tile job.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TileResult {
    /// Echo of [`MasterMsg::TileJob::frame_id`].
    pub frame_id: u64,
    /// Echo of [`MasterMsg::TileJob::job_id`].
    pub job_id: u64,
    /// Echo of the job's rect; fixes the pixel length (`rect.rgb_len()`).
    /// It comes from the peer: the master should check it equals the rect of
    /// the job it sent before sizing any buffer from it.
    pub rect: TileRect,
    /// The pixels, row-major RGB8, possibly compressed or elided.
    pub encoding: PixelEncoding,
    /// [`crate::pixels_hash`] of the decoded pixels, set for every encoding.
    pub pixels_hash: u64,
    /// Microseconds the worker spent rendering, for load balancing and display.
    pub render_us: u32,
}

/// Which compression the sender may try.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Compression {
    /// Always send raw bytes (fastest on loopback or fast LANs).
    None,
    /// Try lz4_flex block compression; fall back to raw when it does not pay.
    #[default]
    Lz4,
}

/// How a tile's RGB8 pixels travel. See [`crate::encode_pixels`] / [`crate::decode_pixels`].
#[derive(Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum PixelEncoding {
    /// Uncompressed row-major RGB8, exactly `rect.rgb_len()` bytes.
    Raw(Vec<u8>),
    /// lz4_flex block format (no size prefix) of the raw bytes; the raw length
    /// is known from the rect.
    Lz4(Vec<u8>),
    /// Same pixels as this rect in the previous frame this worker rendered for
    /// the same scene and settings; `pixels_hash` still identifies them.
    Unchanged,
}

/// The arbitrary output variables (AOVs) of one tile: what the primary ray
/// of each pixel hit, as raw `f32` bits, so they arrive bit for bit.
/// See [`TileAovs::encode`] / [`TileAovs::decode`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TileAovs {
    /// Distance to the primary hit per pixel (`+inf` on a miss), row-major,
    /// each an `f32` little-endian: `rect.pixels() * 4` bytes decoded.
    pub depth: PlaneEncoding,
    /// Shading normal at the primary hit per pixel (zero on a miss),
    /// row-major, x, y, z as `f32` little-endian: `rect.pixels() * 12` bytes decoded.
    pub normal: PlaneEncoding,
    /// [`crate::pixels_hash`] of the decoded depth bytes followed by the decoded normal bytes.
    pub hash: u64,
}

/// How one AOV plane travels: like [`PixelEncoding`], without "unchanged".
#[derive(Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlaneEncoding {
    /// The plane's bytes as they are.
    Raw(Vec<u8>),
    /// lz4_flex block format (no size prefix) of the bytes; the length is known from the rect.
    Lz4(Vec<u8>),
}

impl PlaneEncoding {
    /// Bytes this plane occupies in the message (its payload).
    pub fn wire_len(&self) -> usize {
        match self {
            PlaneEncoding::Raw(b) | PlaneEncoding::Lz4(b) => b.len(),
        }
    }
}

impl std::fmt::Debug for PlaneEncoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlaneEncoding::Raw(b) => write!(f, "Raw({} bytes)", b.len()),
            PlaneEncoding::Lz4(b) => write!(f, "Lz4({} bytes)", b.len()),
        }
    }
}

impl std::fmt::Debug for PixelEncoding {
    // Summarise: a tile's bytes in a log line help nobody.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PixelEncoding::Raw(b) => write!(f, "Raw({} bytes)", b.len()),
            PixelEncoding::Lz4(b) => write!(f, "Lz4({} bytes)", b.len()),
            PixelEncoding::Unchanged => f.write_str("Unchanged"),
        }
    }
}

impl WorkerMsg {
    /// The variants' names in declaration order: bincode names a variant by
    /// this index, so a message can be named before its fields are read.
    pub const KINDS: [&'static str; 12] = [
        "Hello",
        "Proof",
        "NeedSceneFiles",
        "SceneReady",
        "SceneError",
        "TileResult",
        "JobError",
        "Heartbeat",
        "Goodbye",
        "TileResultWithAovs",
        "LoadProgress",
        "NeedSceneTree",
    ];

    /// The variant's name, for logs and [`crate::ProtoError::Unexpected`].
    pub fn kind(&self) -> &'static str {
        match self {
            WorkerMsg::Hello(..) => "Hello",
            WorkerMsg::Proof { .. } => "Proof",
            WorkerMsg::NeedSceneFiles { .. } => "NeedSceneFiles",
            WorkerMsg::SceneReady { .. } => "SceneReady",
            WorkerMsg::SceneError { .. } => "SceneError",
            WorkerMsg::TileResult(_) => "TileResult",
            WorkerMsg::JobError { .. } => "JobError",
            WorkerMsg::Heartbeat { .. } => "Heartbeat",
            WorkerMsg::Goodbye => "Goodbye",
            WorkerMsg::TileResultWithAovs(..) => "TileResultWithAovs",
            WorkerMsg::LoadProgress(_) => "LoadProgress",
            WorkerMsg::NeedSceneTree { .. } => "NeedSceneTree",
        }
    }
}

impl MasterMsg {
    /// The variants' names in declaration order, as [`WorkerMsg::KINDS`].
    pub const KINDS: [&'static str; 11] = [
        "Challenge",
        "Accept",
        "Reject",
        "LoadScene",
        "SceneFileChunk",
        "FrameStart",
        "TileJob",
        "CancelFrame",
        "Heartbeat",
        "Shutdown",
        "SceneTreeChunk",
    ];

    /// The variant's name, for logs and [`crate::ProtoError::Unexpected`].
    pub fn kind(&self) -> &'static str {
        match self {
            MasterMsg::Challenge { .. } => "Challenge",
            MasterMsg::Accept { .. } => "Accept",
            MasterMsg::Reject { .. } => "Reject",
            MasterMsg::LoadScene { .. } => "LoadScene",
            MasterMsg::SceneFileChunk(_) => "SceneFileChunk",
            MasterMsg::FrameStart(_) => "FrameStart",
            MasterMsg::TileJob { .. } => "TileJob",
            MasterMsg::CancelFrame { .. } => "CancelFrame",
            MasterMsg::Heartbeat { .. } => "Heartbeat",
            MasterMsg::Shutdown { .. } => "Shutdown",
            MasterMsg::SceneTreeChunk(_) => "SceneTreeChunk",
        }
    }
}
