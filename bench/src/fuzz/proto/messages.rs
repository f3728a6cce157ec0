//! The messages target: payloads of either direction, decoded, re-encoded
//! and checked as a master or a worker would before trusting them; and the
//! generators of messages of every variant that the other targets use.

use rtrt_proto::*;

use crate::fuzz::{mutate, Outcome, Rng, Seeds, HUGE};

pub(super) fn hash(rng: &mut Rng) -> ContentHash {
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
        2 if rng.one_in(2) => WorkerMsg::NeedSceneTree { scene_id: rng.u64() as u32, program: [rng.u64() as u8; 32] },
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
            let tree = rng.one_in(3);
            let chunk = SceneFileChunk {
                scene_id: rng.below(3) as u32,
                rel_path: if tree && rng.one_in(2) { TREE_REL_PATH.into() } else { small_string(rng) },
                offset: if rng.one_in(4) { *rng.pick(&HUGE) } else { 0 },
                total_len: total,
                data: if rng.one_in(2) {
                    ChunkData::Raw(rng.bytes(n))
                } else {
                    ChunkData::Lz4 { len: rng.u64() as u32 % 5000, packed: rng.bytes(n) }
                },
                last: rng.one_in(2),
            };
            if tree {
                MasterMsg::SceneTreeChunk(chunk)
            } else {
                MasterMsg::SceneFileChunk(chunk)
            }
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
pub(in crate::fuzz) fn message_seeds() -> Seeds {
    let mut rng = Rng::new(0x5eed);
    let mut out = Vec::new();
    for _ in 0..200 {
        out.push(encode_payload(&worker_msg(&mut rng)).expect("a sample message encodes"));
        out.push(encode_payload(&master_msg(&mut rng)).expect("a sample message encodes"));
    }
    Seeds(out)
}

pub(super) fn random_payload(rng: &mut Rng) -> Vec<u8> {
    if rng.one_in(2) { encode_payload(&worker_msg(rng)) } else { encode_payload(&master_msg(rng)) }.unwrap_or_default()
}

pub(in crate::fuzz) fn gen_messages(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
    match rng.below(4) {
        0 => random_payload(rng),
        _ => {
            let (a, b) = (seeds.pick(rng).to_vec(), seeds.pick(rng).to_vec());
            mutate(rng, &a, &b)
        }
    }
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
            next.offset = next.offset.wrapping_add(next.data.len());
            next.scene_id = scene;
            asm.push(next).map(drop)
        }
        MasterMsg::SceneTreeChunk(c) => {
            let mut asm = TreeAssembler::new(c.scene_id, 1 << 20);
            let scene = c.scene_id;
            let mut next = c.clone();
            asm.push(c, &mut |_| Ok(()))?;
            next.offset = next.offset.wrapping_add(next.data.len());
            next.scene_id = scene;
            asm.push(next, &mut |_| Ok(())).map(drop)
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

pub(in crate::fuzz) fn messages(input: &[u8]) -> Outcome {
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
