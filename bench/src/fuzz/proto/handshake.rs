//! The handshake target: either side of the handshake against a scripted
//! peer whose moves (valid, wrong, mutated, garbage, close) the input
//! decides; a side that admits or joins must have seen the right proof.

use std::pin::Pin;
use std::task::{Context, Poll};

use rtrt_proto::auth::{prove, verify, Prover, Transcript};
use rtrt_proto::*;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};

use super::channel::channels_agree;
use super::messages::hash;
use super::{frame_of, TOKEN};
use crate::fuzz::{mutate, Ctx, Outcome, Rng};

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

pub(in crate::fuzz) fn gen_handshake(rng: &mut Rng) -> Vec<u8> {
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

pub(in crate::fuzz) fn handshake(input: &[u8], ctx: &mut Ctx) -> Outcome {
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
