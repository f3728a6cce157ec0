//! Lengths claimed on the wire never turn into allocations.
//!
//! This test binary installs a counting global allocator and checks that
//! decoding frames whose inner lengths claim gigabytes errors out without
//! ever asking for a large block.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use bytes::BytesMut;
use rtrt_proto::*;
use tokio_util::codec::Decoder;

struct Counting;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Tests in this binary share LARGEST; run them one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// Runs `f` and returns the largest single allocation it made.
fn largest_alloc_during(f: impl FnOnce()) -> usize {
    LARGEST.store(0, Ordering::SeqCst);
    f();
    LARGEST.load(Ordering::SeqCst)
}

const FOUR_GB: u64 = 4 << 30;
/// Generous bound: far below the claims, far above what a small frame needs.
const SMALL: usize = 4 << 20;

fn tile_with_raw(len_claim: u64) -> Vec<u8> {
    let msg = WorkerMsg::TileResult(TileResult {
        frame_id: 1,
        job_id: 2,
        rect: TileRect { x: 0, y: 0, w: 1, h: 1 },
        encoding: PixelEncoding::Raw(vec![1, 2, 3]),
        pixels_hash: 0,
        render_us: 0,
    });
    let mut payload = encode_payload(&msg).expect("encodes");
    // variant(4) frame_id(8) job_id(8) rect(16) encoding variant(4) => Vec length at 40.
    assert_eq!(&payload[40..48], &3u64.to_le_bytes());
    payload[40..48].copy_from_slice(&len_claim.to_le_bytes());
    payload
}

#[test]
fn inner_byte_vec_claiming_4gb_errors_without_allocating() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let payload = tile_with_raw(FOUR_GB);
    let mut frame = (payload.len() as u32).to_le_bytes().to_vec();
    frame.extend_from_slice(&payload);
    let largest = largest_alloc_during(|| {
        assert!(matches!(decode_payload::<WorkerMsg>(&payload), Err(ProtoError::Decode(_))));
        let mut buf = BytesMut::from(&frame[..]);
        assert!(matches!(FrameCodec::<WorkerMsg, MasterMsg>::new().decode(&mut buf), Err(ProtoError::Decode(_))));
    });
    assert!(largest < SMALL, "allocated {largest} bytes");
}

#[test]
fn inner_seq_and_string_claims_error_without_allocating() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let hello = WorkerMsg::Hello(
        WorkerHello {
            version: PROTOCOL_VERSION,
            name: "n".into(),
            threads: 1,
            simd: "s".into(),
            cached_scenes: vec![ContentHash([0; 32])],
        },
        [7; 32],
    );
    let payload = encode_payload(&hello).expect("encodes");
    // variant(4) version(4) name len(8) 'n'(1) threads(4) simd len(8) 's'(1) => scenes len at 30.
    let mut bad_name = payload.clone();
    bad_name[8..16].copy_from_slice(&FOUR_GB.to_le_bytes());
    let mut bad_seq = payload.clone();
    assert_eq!(&bad_seq[30..38], &1u64.to_le_bytes());
    bad_seq[30..38].copy_from_slice(&FOUR_GB.to_le_bytes());
    let largest = largest_alloc_during(|| {
        assert!(decode_payload::<WorkerMsg>(&bad_name).is_err());
        assert!(decode_payload::<WorkerMsg>(&bad_seq).is_err());
    });
    assert!(largest < SMALL, "allocated {largest} bytes");
}

#[test]
fn detector_sees_a_real_large_allocation() {
    // Positive control: a genuine 8 MiB payload does show up, so the
    // bounds above are measuring something.
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let msg = WorkerMsg::TileResult(TileResult {
        frame_id: 1,
        job_id: 2,
        rect: TileRect { x: 0, y: 0, w: 1, h: 1 },
        encoding: PixelEncoding::Raw(vec![7; 8 << 20]),
        pixels_hash: 0,
        render_us: 0,
    });
    let payload = encode_payload(&msg).expect("encodes");
    let largest = largest_alloc_during(|| {
        assert_eq!(decode_payload::<WorkerMsg>(&payload).expect("decodes"), msg);
    });
    assert!(largest >= 8 << 20, "allocated only {largest} bytes");
}

#[test]
fn read_msg_with_huge_prefix_allocates_nothing_big() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = u32::MAX.to_le_bytes();
    let mut r = &prefix[..];
    let largest = largest_alloc_during(|| {
        let res = futures::executor::block_on(read_msg::<WorkerMsg, _>(&mut r));
        assert!(matches!(res, Err(ProtoError::TooLarge { .. })));
    });
    assert!(largest < SMALL, "allocated {largest} bytes");
}

/// What the handshake reserves for a frame from a peer that has proved
/// nothing, whose claims serde would honour with up to 1 MiB.
fn largest_alloc_in_handshake(first_frame: &[u8]) -> usize {
    let rt = tokio::runtime::Builder::new_current_thread().enable_time().build().expect("runtime");
    let (mut m, mut w) = tokio::io::duplex(64 << 10);
    let frame = first_frame.to_vec();
    largest_alloc_during(|| {
        rt.block_on(async {
            use tokio::io::AsyncWriteExt;
            w.write_all(&frame).await.expect("write");
            drop(w);
            let res = server_handshake(&mut m, "tok", std::time::Duration::from_secs(5), |_| Ok(1)).await;
            assert!(res.is_err(), "{res:?}");
        })
    })
}

#[test]
fn an_unauthenticated_frame_reserves_no_more_than_its_size() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // A hello claiming 2^20 cached scenes in a frame holding two of them.
    let hello = WorkerMsg::Hello(
        WorkerHello {
            version: PROTOCOL_VERSION,
            name: "n".into(),
            threads: 1,
            simd: "s".into(),
            cached_scenes: vec![ContentHash([0; 32]); 2],
        },
        [7; 32],
    );
    let mut payload = encode_payload(&hello).expect("encodes");
    payload[30..38].copy_from_slice(&(1u64 << 20).to_le_bytes());
    let mut hello_frame = (payload.len() as u32).to_le_bytes().to_vec();
    hello_frame.extend_from_slice(&payload);
    // A tile result as the first frame, its pixels claiming 4 GB.
    let tile = tile_with_raw(FOUR_GB);
    let mut tile_frame = (tile.len() as u32).to_le_bytes().to_vec();
    tile_frame.extend_from_slice(&tile);
    for frame in [hello_frame, tile_frame] {
        let largest = largest_alloc_in_handshake(&frame);
        assert!(largest < 64 << 10, "allocated {largest} bytes for a frame of {} bytes", frame.len());
    }
}
