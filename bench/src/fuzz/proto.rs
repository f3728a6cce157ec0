//! The wire's targets: frames, messages, the handshake, the protected channel.

use std::pin::Pin;
use std::task::{Context, Poll};

use bytes::BytesMut;
use rtrt_proto::auth::{prove, verify, Prover, Transcript};
use rtrt_proto::*;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio_util::codec::{Decoder, Encoder};

use super::{mutate, Ctx, Outcome, Rng, Seeds, HUGE};

const TOKEN: &str = "fuzz-token-0123456789abcdef";

fn hash(rng: &mut Rng) -> ContentHash {
    let mut h = [0u8; 32];
    h.iter_mut().for_each(|b| *b = rng.u64() as u8);
    ContentHash(h)
}

fn small_string(rng: &mut Rng) -> String {
    let n = rng.below(12);
    (0..n).map(|_| *rng.pick(&['a', 'b', '/', '.', 'é', '\\', ':', '0', ' ', 'z'])).collect()
}

fn rect(rng: &mut Rng) -> TileRect {
    if rng.one_in(4) {
        return TileRect {
            x: *rng.pick(&HUGE) as u32,
            y: *rng.pick(&HUGE) as u32,
            w: *rng.pick(&HUGE) as u32,
            h: *rng.pick(&HUGE) as u32,
        };
    }
    TileRect { x: rng.below(64) as u32, y: rng.below(64) as u32, w: rng.below(20) as u32, h: rng.below(20) as u32 }
}

/// A tile result whose pixels are right for its rect more often than not.
fn tile_result(rng: &mut Rng) -> TileResult {
    let rect = rect(rng);
    let len = rect.rgb_len().filter(|&n| n <= 4096).unwrap_or(rng.below(64));
    let rgb: Vec<u8> = if rng.one_in(2) { vec![rng.u64() as u8; len] } else { rng.bytes(len) };
    let mut encoding = encode_pixels(&rgb, None, false, *rng.pick(&[Compression::Lz4, Compression::None]));
    if rng.one_in(8) {
        encoding = PixelEncoding::Unchanged;
    }
    let pixels_hash = if rng.one_in(8) { rng.u64() } else { pixels_hash(&rgb) };
    TileResult { frame_id: rng.below(4) as u64, job_id: rng.u64(), rect, encoding, pixels_hash, render_us: 7 }
}

fn aovs(rng: &mut Rng, pixels: usize) -> TileAovs {
    let n = if rng.one_in(4) { rng.below(40) } else { pixels.min(1024) };
    let depth: Vec<f32> = (0..n).map(|i| i as f32 * 0.5).collect();
    let normal: Vec<[f32; 3]> = (0..n).map(|i| [0.0, 1.0, i as f32]).collect();
    let mut a = TileAovs::encode(&depth, &normal, *rng.pick(&[Compression::Lz4, Compression::None]));
    if rng.one_in(8) {
        a.hash ^= 1;
    }
    a
}

/// A worker message of any variant, with values from small to absurd.
pub(super) fn worker_msg(rng: &mut Rng) -> WorkerMsg {
    match rng.below(11) {
        0 => WorkerMsg::Hello(
            WorkerHello {
                version: if rng.one_in(4) { rng.u64() as u32 } else { PROTOCOL_VERSION },
                name: small_string(rng),
                threads: rng.u64() as u32,
                simd: small_string(rng),
                cached_scenes: (0..rng.below(6)).map(|_| hash(rng)).collect(),
            },
            [rng.u64() as u8; 32],
        ),
        1 => WorkerMsg::Proof { mac: [rng.u64() as u8; 32] },
        2 => WorkerMsg::NeedSceneFiles { scene_id: rng.u64() as u32 },
        3 => WorkerMsg::SceneReady {
            scene_id: 1,
            stats: BuildStatsMsg { triangles: rng.u64(), load_ms: f64::from_bits(rng.u64()), ..Default::default() },
        },
        4 => WorkerMsg::SceneError { scene_id: 1, message: small_string(rng) },
        5 | 6 => WorkerMsg::TileResult(tile_result(rng)),
        7 => WorkerMsg::JobError { frame_id: rng.u64(), job_id: 2, message: small_string(rng) },
        8 => WorkerMsg::Heartbeat { seq: rng.u64(), jobs_in_flight: rng.u64() as u32 },
        9 => WorkerMsg::LoadProgress(LoadProgress {
            scene_id: if rng.one_in(4) { rng.u64() as u32 } else { 1 },
            stage: *rng.pick(&[LoadStage::Reading, LoadStage::Receiving, LoadStage::Building]),
            permille: if rng.one_in(3) { None } else { Some(rng.u64() as u16 % 1200) },
        }),
        _ => {
            let t = tile_result(rng);
            let px = usize::try_from(t.rect.pixels()).unwrap_or(0);
            if rng.one_in(6) {
                WorkerMsg::Goodbye
            } else {
                WorkerMsg::TileResultWithAovs(t, aovs(rng, px))
            }
        }
    }
}

fn scene_ref(rng: &mut Rng) -> SceneRef {
    match rng.below(3) {
        0 => SceneRef::Builtin(small_string(rng)),
        1 => SceneRef::Manifest { manifest_rel: small_string(rng), name: small_string(rng) },
        _ => SceneRef::Obj { rel: small_string(rng) },
    }
}

/// A master message of any variant, with values from small to absurd.
pub(super) fn master_msg(rng: &mut Rng) -> MasterMsg {
    match rng.below(10) {
        0 => MasterMsg::Challenge {
            nonce: [rng.u64() as u8; 32],
            channel: *rng.pick(&[ChannelMode::Encrypted, ChannelMode::Authenticated, ChannelMode::Plain]),
        },
        1 => MasterMsg::Accept { worker_id: rng.u64() as u32, mac: [3; 32] },
        2 => MasterMsg::Reject { reason: small_string(rng) },
        3 => MasterMsg::LoadScene {
            scene_id: rng.u64() as u32,
            spec: scene_ref(rng),
            bundle: rng.one_in(2).then(|| small_string(rng)),
            hash: hash(rng),
        },
        4 | 5 => {
            let n = rng.below(300);
            let total = if rng.one_in(3) { rng.u64() % 1000 } else { n as u64 };
            MasterMsg::SceneFileChunk(SceneFileChunk {
                scene_id: rng.below(3) as u32,
                rel_path: small_string(rng),
                offset: if rng.one_in(4) { *rng.pick(&HUGE) } else { 0 },
                total_len: total,
                data: rng.bytes(n),
                last: rng.one_in(2),
            })
        }
        6 => MasterMsg::FrameStart(FrameStart {
            frame_id: rng.u64(),
            sample: rng.u64() as u32,
            scene_id: 1,
            camera: CameraMsg {
                eye: [f32::from_bits(rng.u64() as u32), 0.0, 1.0],
                look_at: [0.0; 3],
                up: [0.0, 1.0, 0.0],
                fov_y_deg: 45.0,
            },
            settings: RenderSettingsMsg {
                width: rng.u64() as u32,
                height: 64,
                max_depth: rng.u64() as u32,
                tile_size: 64,
                mode: small_string(rng),
                triangle_test: small_string(rng),
            },
            compression: Compression::Lz4,
            allow_unchanged: rng.one_in(2),
            aovs: rng.one_in(2),
        }),
        7 => MasterMsg::TileJob { frame_id: rng.u64(), job_id: rng.u64(), rect: rect(rng) },
        8 => MasterMsg::CancelFrame { frame_id: rng.u64() },
        _ => {
            if rng.one_in(2) {
                MasterMsg::Heartbeat { seq: rng.u64() }
            } else {
                MasterMsg::Shutdown { reason: small_string(rng) }
            }
        }
    }
}

/// Payloads of messages of every variant, both directions.
pub(super) fn message_seeds() -> Seeds {
    let mut rng = Rng::new(0x5eed);
    let mut out = Vec::new();
    for _ in 0..200 {
        out.push(encode_payload(&worker_msg(&mut rng)).expect("a sample message encodes"));
        out.push(encode_payload(&master_msg(&mut rng)).expect("a sample message encodes"));
    }
    Seeds(out)
}

fn random_payload(rng: &mut Rng) -> Vec<u8> {
    if rng.one_in(2) { encode_payload(&worker_msg(rng)) } else { encode_payload(&master_msg(rng)) }.unwrap_or_default()
}

pub(super) fn gen_messages(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
    match rng.below(4) {
        0 => random_payload(rng),
        _ => {
            let (a, b) = (seeds.pick(rng).to_vec(), seeds.pick(rng).to_vec());
            mutate(rng, &a, &b)
        }
    }
}

fn frame_of(payload: &[u8]) -> Vec<u8> {
    let mut f = (payload.len() as u32).to_le_bytes().to_vec();
    f.extend_from_slice(payload);
    f
}

pub(super) fn gen_frames(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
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

pub(super) fn frames(input: &[u8], ctx: &mut Ctx) -> Outcome {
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

/// What a master does with a worker's message before trusting it.
fn receive_worker_msg(m: &WorkerMsg) -> Result<()> {
    let check = |r: &TileResult, aov: bool| -> Result<()> {
        let valid = if aov { r.rect.is_valid_aov_job(4096, 4096) } else { r.rect.is_valid_job(4096, 4096) };
        if !valid {
            return Err(ProtoError::Pixels("not a job".into()));
        }
        let len = r.rect.rgb_len().ok_or_else(|| ProtoError::Pixels("too large".into()))?;
        let mut out = vec![0u8; len];
        let previous = vec![9u8; len];
        r.decode_into(&mut out, (r.frame_id & 1 == 0).then_some(&previous[..]))
    };
    match m {
        WorkerMsg::TileResult(r) => check(r, false),
        WorkerMsg::TileResultWithAovs(r, a) => {
            check(r, true)?;
            a.decode(usize::try_from(r.rect.pixels()).unwrap_or(usize::MAX)).map(drop)
        }
        WorkerMsg::LoadProgress(p) if !p.is_valid() => {
            Err(ProtoError::Unexpected { expected: "load progress in range", got: format!("{p:?}") })
        }
        _ => Ok(()),
    }
}

/// What a worker does with a master's message before trusting it.
fn receive_master_msg(m: MasterMsg) -> Result<()> {
    match m {
        MasterMsg::SceneFileChunk(c) => {
            let mut asm = SceneFileAssembler::new(c.scene_id, 1 << 20);
            let scene = c.scene_id;
            let mut next = c.clone();
            asm.push(c)?;
            // The same file continued, as a transfer would.
            next.offset = next.offset.wrapping_add(next.data.len() as u64);
            next.scene_id = scene;
            asm.push(next).map(drop)
        }
        MasterMsg::LoadScene { spec, bundle, .. } => {
            if let Some(b) = bundle {
                validate_rel_path(&b)?;
            }
            match spec {
                SceneRef::Manifest { manifest_rel, .. } => validate_rel_path(&manifest_rel),
                SceneRef::Obj { rel } => validate_rel_path(&rel),
                SceneRef::Builtin(_) => Ok(()),
            }
        }
        _ => Ok(()),
    }
}

pub(super) fn messages(input: &[u8]) -> Outcome {
    let mut accepted = false;
    if let Ok(m) = decode_payload::<WorkerMsg>(input) {
        accepted = true;
        if encode_payload(&m).ok().as_deref() != Some(input) {
            return Outcome::broken(format!("a {} re-encodes to other bytes", m.kind()));
        }
        let _ = receive_worker_msg(&m);
    }
    if let Ok(m) = decode_payload::<MasterMsg>(input) {
        accepted = true;
        if encode_payload(&m).ok().as_deref() != Some(input) {
            return Outcome::broken(format!("a {} re-encodes to other bytes", m.kind()));
        }
        let _ = receive_master_msg(m);
    }
    Outcome::ok(accepted)
}

/// What a scripted peer may send at one step of the handshake.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Move {
    /// The right message.
    Valid,
    /// A well-formed message that is wrong at this point (a wrong proof,
    /// version, nonce, mode or message kind).
    Wrong,
    /// The right message's frame, bytes mutated.
    Mutated,
    /// Random bytes as a frame.
    Garbage,
    /// The connection closes.
    Close,
}

/// The decisions of a scripted peer, read from the input: one byte per
/// decision, then valid moves when the input runs out.
struct Script<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Script<'_> {
    fn byte(&mut self) -> u8 {
        let b = self.bytes.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    fn next_move(&mut self) -> Move {
        match self.byte() % 16 {
            0..=8 => Move::Valid,
            9..=11 => Move::Wrong,
            12 | 13 => Move::Mutated,
            14 => Move::Garbage,
            _ => Move::Close,
        }
    }
    fn rng(&mut self) -> Rng {
        let mut s = 0u64;
        for _ in 0..4 {
            s = (s << 8) | u64::from(self.byte());
        }
        Rng::new(s)
    }
}

/// The side of the handshake being fuzzed talks to this stream; the
/// scripted peer answers each read from what the side has written.
struct Peer<'a> {
    script: Script<'a>,
    /// Bytes the side under test has written.
    written: Vec<u8>,
    /// Bytes for the side under test to read.
    to_read: Vec<u8>,
    read_pos: usize,
    closed: bool,
    /// Answers the side's next message (given its frames so far).
    step: usize,
    /// Every move made, in order, and the frame it sent (empty for a close).
    moves: Vec<Move>,
    sent: Vec<Vec<u8>>,
    /// Protocol state the peer keeps.
    state: PeerState,
}

#[derive(Default)]
struct PeerState {
    /// The peer plays the worker (the master side is under test).
    plays_worker: bool,
    worker_nonce: [u8; 32],
    master_nonce: [u8; 32],
    name: String,
    mode: Option<ChannelMode>,
    /// The right proof of the peer's second message.
    proof: [u8; 32],
}

impl Peer<'_> {
    /// Whether the peer's second message, as sent, carried the right proof
    /// (a mutation may have changed only what the proof does not cover).
    fn sent_the_proof(&self) -> bool {
        // The first frame of what was sent: a mutation may have added bytes after it.
        let Some(frame) = self.sent.get(1) else { return false };
        let Some(len) = frame.get(..4).map(|p| u32::from_le_bytes([p[0], p[1], p[2], p[3]]) as usize) else {
            return false;
        };
        let Some(payload) = frame.get(4..4 + len) else { return false };
        let mac = if self.state.plays_worker {
            match decode_payload::<WorkerMsg>(payload) {
                Ok(WorkerMsg::Proof { mac }) => mac,
                _ => return false,
            }
        } else {
            match decode_payload::<MasterMsg>(payload) {
                Ok(MasterMsg::Accept { mac, .. }) => mac,
                _ => return false,
            }
        };
        matches!(self.moves.get(1), Some(Move::Valid | Move::Mutated)) && mac == self.state.proof
    }
}

impl Peer<'_> {
    /// Every frame the side under test has written so far.
    fn frames_written(&self) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        let mut at = 0;
        while let Some(p) = self.written.get(at..at + 4) {
            let len = u32::from_le_bytes(p.try_into().unwrap_or_default()) as usize;
            let Some(body) = self.written.get(at + 4..at + 4 + len) else { break };
            out.push(body.to_vec());
            at += 4 + len;
        }
        out
    }

    /// Adds the frame of `valid` (or what the move makes of it) to what the side reads.
    fn send(&mut self, mv: Move, valid: Vec<u8>, wrong: Vec<u8>) {
        self.moves.push(mv);
        let frame = match mv {
            Move::Valid => frame_of(&valid),
            Move::Wrong => frame_of(&wrong),
            Move::Mutated => {
                let mut r = self.script.rng();
                mutate(&mut r, &frame_of(&valid), &wrong)
            }
            Move::Garbage => {
                let mut r = self.script.rng();
                let n = r.below(64);
                let mut f = (n as u32).to_le_bytes().to_vec();
                f.extend(r.bytes(n));
                f
            }
            Move::Close => {
                self.closed = true;
                self.sent.push(Vec::new());
                return;
            }
        };
        self.sent.push(frame.clone());
        self.to_read.extend(frame);
    }

    /// The peer's next message, when the side under test wants to read.
    fn answer(&mut self) {
        let frames = self.frames_written();
        let step = self.step;
        self.step += 1;
        if self.state.plays_worker {
            self.answer_as_worker(step, &frames);
        } else {
            self.answer_as_master(step, &frames);
        }
    }

    fn answer_as_worker(&mut self, step: usize, frames: &[Vec<u8>]) {
        match step {
            0 => {
                let mv = self.script.next_move();
                let mut r = self.script.rng();
                self.state.worker_nonce = [r.u64() as u8; 32];
                self.state.worker_nonce[..8].copy_from_slice(&r.u64().to_le_bytes());
                self.state.name = if r.one_in(8) { String::new() } else { format!("w{}", r.below(100)) };
                let hello = WorkerHello {
                    version: PROTOCOL_VERSION,
                    name: self.state.name.clone(),
                    threads: 2,
                    simd: "avx2".into(),
                    cached_scenes: (0..r.below(4)).map(|_| hash(&mut r)).collect(),
                };
                let mut wrong_hello = hello.clone();
                let wrong = match r.below(3) {
                    0 => {
                        wrong_hello.version = r.u64() as u32;
                        encode_payload(&WorkerMsg::Hello(wrong_hello, self.state.worker_nonce))
                    }
                    1 => {
                        wrong_hello.cached_scenes =
                            (0..MAX_HELLO_CACHED_SCENES + 1 + r.below(200)).map(|_| hash(&mut r)).collect();
                        encode_payload(&WorkerMsg::Hello(wrong_hello, self.state.worker_nonce))
                    }
                    _ => encode_payload(&WorkerMsg::Proof { mac: [1; 32] }),
                };
                let valid = encode_payload(&WorkerMsg::Hello(hello, self.state.worker_nonce));
                self.send(mv, valid.unwrap_or_default(), wrong.unwrap_or_default());
            }
            1 => {
                let Some(Ok(MasterMsg::Challenge { nonce, channel })) = frames.last().map(|f| decode_payload(f)) else {
                    return self.send(Move::Close, Vec::new(), Vec::new());
                };
                self.state.master_nonce = nonce;
                self.state.mode = Some(channel);
                let mv = self.script.next_move();
                let t = Transcript {
                    theirs: &nonce,
                    ours: &self.state.worker_nonce,
                    mode: channel,
                    name: &self.state.name,
                };
                self.state.proof = prove(TOKEN, Prover::Worker, &t);
                let valid = encode_payload(&WorkerMsg::Proof { mac: self.state.proof });
                let wrong = match self.script.byte() % 4 {
                    0 => WorkerMsg::Proof { mac: prove("another-token-0123456789", Prover::Worker, &t) },
                    // A master's proof of the same transcript, reflected.
                    1 => WorkerMsg::Proof { mac: prove(TOKEN, Prover::Master, &t) },
                    2 => WorkerMsg::Proof {
                        mac: prove(
                            TOKEN,
                            Prover::Worker,
                            &Transcript { theirs: &self.state.worker_nonce, ours: &nonce, ..t },
                        ),
                    },
                    _ => WorkerMsg::Goodbye,
                };
                self.send(mv, valid.unwrap_or_default(), encode_payload(&wrong).unwrap_or_default());
            }
            _ => self.send(Move::Close, Vec::new(), Vec::new()),
        }
    }

    fn answer_as_master(&mut self, step: usize, frames: &[Vec<u8>]) {
        match step {
            0 => {
                let Some(Ok(WorkerMsg::Hello(hello, nonce))) = frames.last().map(|f| decode_payload(f)) else {
                    return self.send(Move::Close, Vec::new(), Vec::new());
                };
                self.state.worker_nonce = nonce;
                self.state.name = hello.name;
                let mv = self.script.next_move();
                let mut r = self.script.rng();
                let mode = *r.pick(&[ChannelMode::Encrypted, ChannelMode::Authenticated, ChannelMode::Plain]);
                self.state.mode = Some(mode);
                self.state.master_nonce = [r.u64() as u8; 32];
                self.state.master_nonce[..8].copy_from_slice(&r.u64().to_le_bytes());
                let valid = MasterMsg::Challenge { nonce: self.state.master_nonce, channel: mode };
                let wrong = match r.below(3) {
                    // The worker's own nonce, reflected.
                    0 => MasterMsg::Challenge { nonce, channel: mode },
                    1 => MasterMsg::Reject { reason: "no".into() },
                    _ => MasterMsg::Accept { worker_id: 1, mac: [0; 32] },
                };
                self.send(mv, encode_payload(&valid).unwrap_or_default(), encode_payload(&wrong).unwrap_or_default());
            }
            1 => {
                let Some(mode) = self.state.mode else { return self.send(Move::Close, Vec::new(), Vec::new()) };
                let mv = self.script.next_move();
                let (w, m) = (self.state.worker_nonce, self.state.master_nonce);
                let t = Transcript { theirs: &w, ours: &m, mode, name: &self.state.name };
                let mac = prove(TOKEN, Prover::Master, &t);
                self.state.proof = mac;
                let wrong = match self.script.byte() % 4 {
                    0 => MasterMsg::Accept { worker_id: 1, mac: prove("another-token-0123456789", Prover::Master, &t) },
                    // The worker's own proof, reflected.
                    1 => MasterMsg::Accept {
                        worker_id: 1,
                        mac: prove(TOKEN, Prover::Worker, &Transcript { theirs: &m, ours: &w, ..t }),
                    },
                    2 => MasterMsg::Reject { reason: "wrong token".into() },
                    _ => MasterMsg::Heartbeat { seq: 1 },
                };
                let valid = MasterMsg::Accept { worker_id: 7, mac };
                self.send(mv, encode_payload(&valid).unwrap_or_default(), encode_payload(&wrong).unwrap_or_default());
            }
            _ => self.send(Move::Close, Vec::new(), Vec::new()),
        }
    }
}

impl AsyncRead for Peer<'_> {
    fn poll_read(mut self: Pin<&mut Self>, _cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<std::io::Result<()>> {
        let this = &mut *self;
        if this.read_pos == this.to_read.len() && !this.closed {
            this.answer();
        }
        let left = &this.to_read[this.read_pos..];
        let n = left.len().min(buf.remaining());
        buf.put_slice(&left[..n]);
        this.read_pos += n;
        Poll::Ready(Ok(()))
    }
}

impl AsyncWrite for Peer<'_> {
    fn poll_write(mut self: Pin<&mut Self>, _cx: &mut Context<'_>, data: &[u8]) -> Poll<std::io::Result<usize>> {
        self.written.extend_from_slice(data);
        Poll::Ready(Ok(data.len()))
    }
    fn poll_flush(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Poll::Ready(Ok(()))
    }
    fn poll_shutdown(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Poll::Ready(Ok(()))
    }
}

pub(super) fn gen_handshake(rng: &mut Rng) -> Vec<u8> {
    let n = 1 + rng.below(24);
    let mut s = rng.bytes(n);
    // Mostly valid moves, so the later steps are reached.
    for b in s.iter_mut().skip(1) {
        if rng.one_in(2) {
            *b &= 0x07;
        }
    }
    s
}

/// Whether a frame sealed by `from` opens under `to`.
fn channels_agree(mut from: Channel, mut to: Channel) -> bool {
    let mut body = b"scene bytes".to_vec();
    match from.seal(&mut body) {
        Ok(Some(tag)) => body.extend_from_slice(&tag),
        Ok(None) => {}
        Err(_) => return false,
    }
    matches!(to.open(&mut body), Ok(n) if &body[..n] == b"scene bytes")
}

pub(super) fn handshake(input: &[u8], ctx: &mut Ctx) -> Outcome {
    let plays_worker = input.first().is_some_and(|b| b % 2 == 0);
    let accepted_modes: &[ChannelMode] = if input.first().is_some_and(|b| b & 2 != 0) {
        &[ChannelMode::Encrypted, ChannelMode::Authenticated, ChannelMode::Plain]
    } else {
        PROTECTED_MODES
    };
    let mut peer = Peer {
        script: Script { bytes: input.get(1..).unwrap_or_default(), pos: 0 },
        written: Vec::new(),
        to_read: Vec::new(),
        read_pos: 0,
        closed: false,
        step: 0,
        moves: Vec::new(),
        sent: Vec::new(),
        state: PeerState { plays_worker, ..Default::default() },
    };
    let timeout = DEFAULT_HANDSHAKE_TIMEOUT;
    if plays_worker {
        let admitted = ctx.runtime.block_on(server_handshake_with(
            &mut peer,
            TOKEN,
            ChannelMode::Encrypted,
            timeout,
            |_| Ok(7),
            || {},
        ));
        let Ok(a) = admitted else { return Outcome::ok(false) };
        if !peer.sent_the_proof() {
            return Outcome::broken(format!("the master admitted a worker after the moves {:?}", peer.moves));
        }
        let s = &peer.state;
        let theirs = Channel::derive(TOKEN, &s.worker_nonce, &s.master_nonce, Role::Worker, ChannelMode::Encrypted);
        if !channels_agree(a.channel, theirs) {
            return Outcome::broken("the master's channel does not match the worker's".into());
        }
        Outcome::ok(true)
    } else {
        let hello = WorkerHello {
            version: PROTOCOL_VERSION,
            name: "fuzz".into(),
            threads: 1,
            simd: "scalar".into(),
            cached_scenes: Vec::new(),
        };
        let joined = ctx.runtime.block_on(client_handshake_with(&mut peer, &hello, TOKEN, accepted_modes, timeout));
        let Ok(j) = joined else { return Outcome::ok(false) };
        let s = &peer.state;
        // The acceptance's worker id is not covered by the master's proof,
        // so a mutation of it alone is let through; the proof itself is not.
        if !peer.sent_the_proof() {
            return Outcome::broken(format!("the worker joined after the moves {:?}", peer.moves));
        }
        let Some(mode) = s.mode else { return Outcome::broken("joined without a challenge".into()) };
        if !accepted_modes.contains(&mode) {
            return Outcome::broken(format!("the worker joined a {mode} channel it does not accept"));
        }
        // The worker's proof of this transcript must have been right.
        let t = Transcript { theirs: &s.master_nonce, ours: &s.worker_nonce, mode, name: &s.name };
        let proof_ok = peer
            .frames_written()
            .last()
            .and_then(|f| decode_payload::<WorkerMsg>(f).ok())
            .is_some_and(|m| matches!(m, WorkerMsg::Proof { mac } if verify(TOKEN, Prover::Worker, &t, &mac)));
        if !proof_ok {
            return Outcome::broken("the worker's proof does not verify".into());
        }
        let theirs = Channel::derive(TOKEN, &s.worker_nonce, &s.master_nonce, Role::Master, mode);
        if !channels_agree(j.channel, theirs) {
            return Outcome::broken("the worker's channel does not match the master's".into());
        }
        Outcome::ok(true)
    }
}

pub(super) fn gen_channel(rng: &mut Rng) -> Vec<u8> {
    // Session seed (8), mode (1), then operations of 4 bytes.
    let mut s = rng.bytes(9);
    for _ in 0..rng.below(5) {
        s.extend(rng.bytes(4));
    }
    s
}

/// A sealed stream of a few messages, altered by the input's operations,
/// into the receiving codec: whatever it yields must be the messages that
/// were sealed, in order, from the first.
pub(super) fn channel(input: &[u8]) -> Outcome {
    let seed = u64::from_le_bytes(input.get(..8).and_then(|s| s.try_into().ok()).unwrap_or_default());
    let mode = match input.get(8).copied().unwrap_or(0) % 2 {
        0 => ChannelMode::Encrypted,
        _ => ChannelMode::Authenticated,
    };
    let ops = input.get(9..).unwrap_or_default();
    let mut rng = Rng::new(seed);
    let (w, m) = ([rng.u64() as u8; 32], [rng.u64() as u8; 32]);
    let mut sender = FrameCodec::<(), MasterMsg>::with_channel(Channel::derive(TOKEN, &w, &m, Role::Master, mode));
    let msgs: Vec<MasterMsg> = (0..1 + rng.below(4)).map(|_| master_msg(&mut rng)).collect();
    let mut frames: Vec<Vec<u8>> = Vec::new();
    for msg in &msgs {
        let mut buf = BytesMut::new();
        if sender.encode(msg, &mut buf).is_err() {
            return Outcome::broken(format!("a {} does not seal", msg.kind()));
        }
        frames.push(buf.to_vec());
    }
    // A frame the worker itself sealed, and one of another session.
    let mut own = BytesMut::new();
    let mut worker_side = FrameCodec::<(), MasterMsg>::with_channel(Channel::derive(TOKEN, &w, &m, Role::Worker, mode));
    let _ = worker_side.encode(&msgs[0], &mut own);
    let mut other = BytesMut::new();
    let mut stranger = FrameCodec::<(), MasterMsg>::with_channel(Channel::derive(TOKEN, &m, &w, Role::Master, mode));
    let _ = stranger.encode(&msgs[0], &mut other);
    for op in ops.chunks(4) {
        let [kind, a, b, c] = [0, 1, 2, 3].map(|i| op.get(i).copied().unwrap_or(0));
        let k = a as usize % frames.len().max(1);
        match kind % 8 {
            0 | 1 => {
                if let Some(f) = frames.get_mut(k).filter(|f| !f.is_empty()) {
                    let i = (usize::from(b) << 8 | usize::from(c)) % f.len();
                    f[i] ^= 1 << (c % 8);
                }
            }
            2 => {
                if let Some(f) = frames.get_mut(k) {
                    let n = f.len().saturating_sub(1 + usize::from(b) % 20);
                    f.truncate(n);
                }
            }
            3 => {
                let f = frames[k].clone();
                frames.insert((b as usize) % (frames.len() + 1), f);
            }
            4 if frames.len() > 1 => {
                let j = b as usize % frames.len();
                frames.swap(k, j);
            }
            5 if frames.len() > 1 => {
                frames.remove(k);
            }
            6 => frames.insert(k, if b % 2 == 0 { own.to_vec() } else { other.to_vec() }),
            _ => {
                if let Some(f) = frames.get_mut(k).filter(|f| f.len() >= 4) {
                    let len = u32::from_le_bytes(f[..4].try_into().unwrap_or_default());
                    let claim = if b % 2 == 0 {
                        len.wrapping_add(u32::from(c % 33)).wrapping_sub(16)
                    } else {
                        *HUGE.get(usize::from(c) % HUGE.len()).unwrap_or(&0) as u32
                    };
                    f[..4].copy_from_slice(&claim.to_le_bytes());
                }
            }
        }
    }
    let altered = !ops.is_empty();
    let mut receiver = FrameCodec::<MasterMsg, ()>::with_channel(Channel::derive(TOKEN, &w, &m, Role::Worker, mode));
    let mut stream = BytesMut::from(&frames.concat()[..]);
    let mut got = 0;
    loop {
        match receiver.decode(&mut stream) {
            Ok(Some(msg)) => {
                // Compared as bytes: a NaN in a camera is not equal to itself.
                let same = msgs.get(got).is_some_and(|m| encode_payload(m).ok() == encode_payload(&msg).ok());
                if !same {
                    return Outcome::broken(format!(
                        "the channel yielded a {} that was not sealed as message {got}",
                        msg.kind()
                    ));
                }
                got += 1;
            }
            Ok(None) => break,
            Err(_) => break,
        }
    }
    if !altered && got != msgs.len() {
        return Outcome::broken(format!("an unaltered stream gave {got} of {} messages", msgs.len()));
    }
    Outcome::ok(got > 0)
}
