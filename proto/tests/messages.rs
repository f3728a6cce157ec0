//! Every message variant survives encode → frame → decode unchanged.

use rtrt_proto::*;

fn hash(b: u8) -> ContentHash {
    ContentHash([b; 32])
}

fn rect() -> TileRect {
    TileRect { x: 64, y: 128, w: 32, h: 16 }
}

fn worker_msgs() -> Vec<WorkerMsg> {
    vec![
        WorkerMsg::Hello(
            WorkerHello {
                version: PROTOCOL_VERSION,
                name: "render-01".into(),
                threads: 32,
                simd: "avx512".into(),
                cached_scenes: vec![hash(1), hash(2)],
            },
            [7; 32],
        ),
        WorkerMsg::Proof { mac: [9; 32] },
        WorkerMsg::NeedSceneFiles { scene_id: 7 },
        WorkerMsg::NeedSceneTree { scene_id: 7, program: [5; 32] },
        WorkerMsg::SceneReady {
            scene_id: 7,
            stats: BuildStatsMsg {
                triangles: 262_267,
                nodes: 100_001,
                leaves: 50_001,
                max_depth: 31,
                load_ms: 120.5,
                build_ms: 88.25,
                memory_bytes: 123_456_789,
            },
        },
        WorkerMsg::SceneError { scene_id: 7, message: "no such file: a.obj".into() },
        WorkerMsg::TileResult(TileResult {
            frame_id: 1,
            job_id: 2,
            rect: rect(),
            encoding: PixelEncoding::Raw(vec![1, 2, 3]),
            pixels_hash: 42,
            render_us: 1234,
        }),
        WorkerMsg::TileResult(TileResult {
            frame_id: 1,
            job_id: 3,
            rect: rect(),
            encoding: PixelEncoding::Lz4(vec![0x10, 0, 0]),
            pixels_hash: 43,
            render_us: 5,
        }),
        WorkerMsg::TileResult(TileResult {
            frame_id: u64::MAX,
            job_id: 4,
            rect: rect(),
            encoding: PixelEncoding::Unchanged,
            pixels_hash: u64::MAX,
            render_us: u32::MAX,
        }),
        WorkerMsg::JobError { frame_id: 1, job_id: 5, message: "unknown frame".into() },
        WorkerMsg::TileResultWithAovs(
            TileResult {
                frame_id: 2,
                job_id: 6,
                rect: rect(),
                encoding: PixelEncoding::Unchanged,
                pixels_hash: 44,
                render_us: 77,
            },
            TileAovs { depth: PlaneEncoding::Lz4(vec![0x10, 0, 0]), normal: PlaneEncoding::Raw(vec![0; 12]), hash: 45 },
        ),
        WorkerMsg::Heartbeat { seq: 99, jobs_in_flight: 3 },
        WorkerMsg::Goodbye,
        WorkerMsg::LoadProgress(LoadProgress { scene_id: 1, stage: LoadStage::Building, permille: Some(400) }),
        WorkerMsg::LoadProgress(LoadProgress { scene_id: 1, stage: LoadStage::Receiving, permille: None }),
    ]
}

fn master_msgs() -> Vec<MasterMsg> {
    vec![
        MasterMsg::Challenge { nonce: [3; 32], channel: ChannelMode::Encrypted },
        MasterMsg::Accept { worker_id: 12, mac: [4; 32] },
        MasterMsg::Reject { reason: "authentication failed".into() },
        MasterMsg::LoadScene {
            scene_id: 1,
            spec: SceneRef::Builtin("cornell".into()),
            bundle: None,
            hash: content_hash_builtin("cornell"),
        },
        MasterMsg::LoadScene {
            scene_id: 2,
            spec: SceneRef::Manifest { manifest_rel: "scenes.toml".into(), name: "sponza".into() },
            bundle: Some("sponza".into()),
            hash: hash(5),
        },
        MasterMsg::LoadScene {
            scene_id: 3,
            spec: SceneRef::Obj { rel: "bunny/bunny.obj".into() },
            bundle: Some("bunny".into()),
            hash: hash(6),
        },
        MasterMsg::SceneFileChunk(SceneFileChunk {
            scene_id: 3,
            rel_path: "bunny/bunny.obj".into(),
            offset: 1 << 20,
            total_len: 3 << 20,
            data: ChunkData::Raw(vec![b'v'; 100]),
            last: false,
        }),
        MasterMsg::SceneTreeChunk(tree_chunk(3, 0, 3 << 20, &[1; 1000], Compression::Lz4, false)),
        MasterMsg::FrameStart(FrameStart {
            frame_id: 10,
            scene_id: 3,
            camera: CameraMsg { eye: [0.0, 1.0, 5.0], look_at: [0.0, 0.5, 0.0], up: [0.0, 1.0, 0.0], fov_y_deg: 45.0 },
            settings: RenderSettingsMsg {
                width: 1920,
                height: 1080,
                max_depth: 4,
                tile_size: 32,
                mode: "".into(),
                triangle_test: "moller".into(),
            },
            compression: Compression::Lz4,
            allow_unchanged: true,
            aovs: false,
            sample: 0,
        }),
        MasterMsg::FrameStart(FrameStart {
            frame_id: 11,
            scene_id: 3,
            camera: CameraMsg { eye: [0.0, 1.0, 5.0], look_at: [0.0, 0.5, 0.0], up: [0.0, 1.0, 0.0], fov_y_deg: 45.0 },
            settings: RenderSettingsMsg {
                width: 96,
                height: 64,
                max_depth: 0,
                tile_size: 16,
                mode: "single".into(),
                triangle_test: "".into(),
            },
            compression: Compression::None,
            allow_unchanged: false,
            aovs: true,
            sample: 63,
        }),
        MasterMsg::TileJob { frame_id: 10, job_id: 77, rect: rect() },
        MasterMsg::CancelFrame { frame_id: 9 },
        MasterMsg::Heartbeat { seq: 100 },
        MasterMsg::Shutdown { reason: "master exiting".into() },
    ]
}

#[test]
fn every_worker_variant_round_trips() {
    let msgs = worker_msgs();
    // Keep this list complete: one sample per variant.
    let mut kinds: Vec<_> = msgs.iter().map(WorkerMsg::kind).collect();
    kinds.sort();
    kinds.dedup();
    assert_eq!(kinds.len(), WorkerMsg::KINDS.len());
    for msg in msgs {
        let payload = encode_payload(&msg).expect("encodes");
        let back: WorkerMsg = decode_payload(&payload).expect("decodes");
        assert_eq!(back, msg);
        // The name a frame gets from its variant index alone is its kind.
        let index = u32::from_le_bytes(payload[..4].try_into().unwrap()) as usize;
        assert_eq!(WorkerMsg::KINDS[index], msg.kind());
        let frame = encode_frame(&msg).expect("frames");
        assert_eq!(frame.len(), payload.len() + FRAME_HEADER_BYTES);
        assert_eq!(&frame[FRAME_HEADER_BYTES..], &payload[..]);
    }
}

#[test]
fn every_master_variant_round_trips() {
    let msgs = master_msgs();
    let mut kinds: Vec<_> = msgs.iter().map(MasterMsg::kind).collect();
    kinds.sort();
    kinds.dedup();
    assert_eq!(kinds.len(), MasterMsg::KINDS.len());
    for msg in msgs {
        let payload = encode_payload(&msg).expect("encodes");
        let back: MasterMsg = decode_payload(&payload).expect("decodes");
        assert_eq!(back, msg);
        let index = u32::from_le_bytes(payload[..4].try_into().unwrap()) as usize;
        assert_eq!(MasterMsg::KINDS[index], msg.kind());
    }
}

#[test]
fn load_progress_is_valid_only_up_to_the_whole_step() {
    let p = |permille| LoadProgress { scene_id: 1, stage: LoadStage::Building, permille };
    assert!(p(None).is_valid() && p(Some(0)).is_valid() && p(Some(LoadProgress::PERMILLE_MAX)).is_valid());
    assert!(!p(Some(LoadProgress::PERMILLE_MAX + 1)).is_valid() && !p(Some(u16::MAX)).is_valid());
    assert!(LoadStage::Reading < LoadStage::Receiving && LoadStage::Receiving < LoadStage::Building);
}

#[tokio::test]
async fn read_write_msg_round_trip_over_duplex() {
    let (mut a, mut b) = tokio::io::duplex(64);
    let msgs = master_msgs();
    let sent = msgs.clone();
    let writer = tokio::spawn(async move {
        for m in &sent {
            write_msg(&mut a, m).await.expect("write");
        }
    });
    for m in msgs {
        let got: MasterMsg = read_msg(&mut b).await.expect("read");
        assert_eq!(got, m);
    }
    writer.await.expect("writer task");
    // Writer dropped its end: a clean close between frames.
    assert!(matches!(read_msg::<MasterMsg, _>(&mut b).await, Err(ProtoError::Closed)));
}

#[test]
fn hello_layout_keeps_version_first() {
    // The compatibility rule the master relies on to reject old/new workers.
    let payload = encode_payload(&WorkerMsg::Hello(
        WorkerHello { version: 0xABCD, name: String::new(), threads: 0, simd: String::new(), cached_scenes: vec![] },
        [7; 32],
    ))
    .expect("encodes");
    assert_eq!(&payload[0..4], &0u32.to_le_bytes());
    assert_eq!(&payload[4..8], &0xABCDu32.to_le_bytes());
}

#[test]
fn largest_allowed_raw_tile_fits_a_frame() {
    let side = 2048u32; // 2048 * 2048 = MAX_TILE_PIXELS
    let rect = TileRect { x: 0, y: 0, w: side, h: side };
    assert_eq!(rect.pixels(), MAX_TILE_PIXELS);
    let len = rect.rgb_len().expect("fits usize");
    let msg = WorkerMsg::TileResult(TileResult {
        frame_id: u64::MAX,
        job_id: u64::MAX,
        rect,
        encoding: PixelEncoding::Raw(vec![0xFF; len]),
        pixels_hash: 0,
        render_us: 0,
    });
    let frame = encode_frame(&msg).expect("a maximal raw tile fits");
    assert!(frame.len() <= MAX_FRAME_BYTES as usize + FRAME_HEADER_BYTES);
}

#[test]
fn oversized_message_refused_on_send() {
    let msg = WorkerMsg::TileResult(TileResult {
        frame_id: 0,
        job_id: 0,
        rect: rect(),
        encoding: PixelEncoding::Raw(vec![0; MAX_FRAME_BYTES as usize + 1]),
        pixels_hash: 0,
        render_us: 0,
    });
    assert!(matches!(encode_frame(&msg), Err(ProtoError::TooLarge { .. })));
}

#[test]
fn frame_len_is_the_encoded_frame_length() {
    for msg in worker_msgs() {
        assert_eq!(frame_len(&msg).expect("sizes"), encode_frame(&msg).expect("frames").len() as u64, "{msg:?}");
    }
}

#[test]
fn results_without_aovs_cost_no_extra_byte() {
    // The AOVs ride in their own variant: a plain result is as long as in protocol 1.
    let r = TileResult {
        frame_id: 1,
        job_id: 2,
        rect: rect(),
        encoding: PixelEncoding::Unchanged,
        pixels_hash: 3,
        render_us: 4,
    };
    // variant index, frame, job, rect, encoding index, hash, render time
    assert_eq!(encode_payload(&WorkerMsg::TileResult(r)).unwrap().len(), 4 + 8 + 8 + 16 + 4 + 8 + 4);
}

#[test]
fn largest_allowed_raw_aov_tile_fits_a_frame() {
    let side = 724u32; // 724 * 724 <= MAX_AOV_TILE_PIXELS
    let rect = TileRect { x: 0, y: 0, w: side, h: side };
    assert!(rect.is_valid_aov_job(side, side) && !TileRect { w: side + 1, ..rect }.is_valid_aov_job(side + 1, side));
    let n = rect.pixels() as usize;
    let aovs = TileAovs::encode(&vec![f32::NAN; n], &vec![[1.0, -0.0, f32::INFINITY]; n], Compression::None);
    let msg = WorkerMsg::TileResultWithAovs(
        TileResult {
            frame_id: u64::MAX,
            job_id: u64::MAX,
            rect,
            encoding: PixelEncoding::Raw(vec![0xFF; rect.rgb_len().unwrap()]),
            pixels_hash: 0,
            render_us: 0,
        },
        aovs,
    );
    let frame = encode_frame(&msg).expect("a maximal raw AOV tile fits");
    assert!(frame.len() <= MAX_FRAME_BYTES as usize + FRAME_HEADER_BYTES);
}
