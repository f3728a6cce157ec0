//! Pixel encoding choices, exact-length decoding, stable hashes.

use rtrt_proto::*;

/// Deterministic noise (xorshift), incompressible for LZ4.
fn noise(len: usize) -> Vec<u8> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect()
}

fn flat(len: usize) -> Vec<u8> {
    [30u8, 60, 90].iter().copied().cycle().take(len).collect()
}

const TILE: usize = 32 * 32 * 3;

#[test]
fn noise_is_raw_flat_is_lz4_equal_is_unchanged() {
    let n = noise(TILE);
    assert!(matches!(
        encode_pixels(&n, None, true, Compression::Lz4),
        PixelEncoding::Raw(ref b) if b == &n
    ));
    let f = flat(TILE);
    match encode_pixels(&f, None, true, Compression::Lz4) {
        PixelEncoding::Lz4(b) => assert!(b.len() < f.len() / 10, "{} bytes", b.len()),
        other => panic!("expected Lz4, got {other:?}"),
    }
    assert_eq!(encode_pixels(&f, Some(&f), true, Compression::Lz4), PixelEncoding::Unchanged);
    // Unchanged only when allowed and truly equal.
    assert!(matches!(encode_pixels(&f, Some(&f), false, Compression::Lz4), PixelEncoding::Lz4(_)));
    let mut g = f.clone();
    g[TILE - 1] ^= 1;
    assert!(matches!(encode_pixels(&f, Some(&g), true, Compression::Lz4), PixelEncoding::Lz4(_)));
    // No compression asked: raw even when it would pay.
    assert!(matches!(encode_pixels(&f, None, true, Compression::None), PixelEncoding::Raw(_)));
}

#[test]
fn every_encoding_decodes_back() {
    for px in [noise(TILE), flat(TILE), vec![], vec![1, 2, 3]] {
        for c in [Compression::None, Compression::Lz4] {
            let enc = encode_pixels(&px, Some(&px), true, c);
            assert_eq!(decode_pixels(&enc, px.len(), Some(&px)).expect("decodes"), px);
            let enc = encode_pixels(&px, None, true, c);
            assert_eq!(decode_pixels(&enc, px.len(), None).expect("decodes"), px);
            let mut out = vec![0xAA; px.len()];
            decode_pixels_into(&enc, &mut out, None).expect("decodes");
            assert_eq!(out, px);
        }
    }
}

#[test]
fn decode_validates_lengths() {
    let f = flat(TILE);
    // Raw of the wrong length.
    let raw = PixelEncoding::Raw(f.clone());
    assert!(decode_pixels(&raw, TILE - 3, None).is_err());
    assert!(decode_pixels(&raw, TILE + 3, None).is_err());
    // Genuine LZ4 of a different size than the rect needs: too short and too long.
    let lz = encode_pixels(&f, None, false, Compression::Lz4);
    assert!(matches!(lz, PixelEncoding::Lz4(_)));
    assert!(matches!(decode_pixels(&lz, TILE + 3, None), Err(ProtoError::Pixels(_))));
    assert!(matches!(decode_pixels(&lz, TILE - 3, None), Err(ProtoError::Pixels(_))));
    // A forged block that claims a huge match must not write past the buffer.
    let forged = PixelEncoding::Lz4(vec![0x1F, 0xAA, 0x01, 0x00, 0xFF, 0xFF, 0xFF, 0xFF, 0x00]);
    assert!(decode_pixels(&forged, 16, None).is_err());
    // Garbage.
    assert!(decode_pixels(&PixelEncoding::Lz4(vec![0xFF; 7]), 64, None).is_err());
    // Unchanged without (the right) previous pixels.
    assert!(decode_pixels(&PixelEncoding::Unchanged, TILE, None).is_err());
    assert!(decode_pixels(&PixelEncoding::Unchanged, TILE, Some(&f[..TILE - 1])).is_err());
}

#[test]
fn tile_result_decode_checks_rect_and_hash() {
    let rect = TileRect { x: 0, y: 0, w: 32, h: 32 };
    assert_eq!(rect.rgb_len(), Some(TILE));
    assert!(rect.fits_in(32, 32));
    assert!(!rect.fits_in(31, 32));
    assert!(rect.is_valid_job(32, 32));
    assert!(!TileRect { x: 0, y: 0, w: 0, h: 4 }.is_valid_job(32, 32));
    assert!(!TileRect { x: 0, y: 0, w: 4096, h: 2048 }.is_valid_job(8192, 8192));
    assert!(TileRect { x: 0, y: 0, w: 2048, h: 2048 }.is_valid_job(8192, 8192));
    let px = flat(TILE);
    let mut res = TileResult {
        frame_id: 1,
        job_id: 1,
        rect,
        encoding: encode_pixels(&px, None, true, Compression::Lz4),
        pixels_hash: pixels_hash(&px),
        render_us: 10,
    };
    let mut out = vec![0; TILE];
    res.decode_into(&mut out, None).expect("valid");
    assert_eq!(out, px);
    assert!(res.decode_into(&mut [0; 3], None).is_err());
    res.pixels_hash ^= 1;
    assert!(res.decode_into(&mut out, None).is_err());
    let huge = TileRect { x: 0, y: 0, w: u32::MAX, h: u32::MAX };
    // On 64-bit this fits in usize; it must simply never be trusted for allocation.
    if usize::BITS < 64 {
        assert_eq!(huge.rgb_len(), None);
    }
}

#[test]
fn pixels_hash_is_a_fixed_function() {
    // Regression values: FNV-1a 64 is defined byte by byte, so these are the
    // same on every platform, compiler and SIMD level.
    let bytes: Vec<u8> = (0..=255u8).collect();
    assert_eq!(pixels_hash(&bytes), 0x4242dc5249c33625);
    assert_eq!(pixels_hash(&flat(TILE)), 0xc5d9c5234e679325);
}

#[test]
fn aovs_round_trip_bit_for_bit() {
    let n = 32 * 32;
    // Every bit pattern survives: infinities of misses, NaN payloads, signed zeros.
    let mut depth: Vec<f32> = (0..n).map(|i| 1.0 + i as f32 / 7.0).collect();
    depth[0] = f32::INFINITY;
    depth[1] = f32::from_bits(0x7fc0_1234);
    depth[2] = -0.0;
    let normal: Vec<[f32; 3]> = (0..n).map(|i| [0.0, (i as f32).sin(), -(i as f32).cos()]).collect();
    for c in [Compression::None, Compression::Lz4] {
        let a = TileAovs::encode(&depth, &normal, c);
        let back = a.decode(n).expect("decodes");
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.depth), bits(&depth));
        assert_eq!(bits(back.normal.as_flattened()), bits(normal.as_flattened()));
        assert_eq!(a.wire_len(), a.depth.wire_len() + a.normal.wire_len());
    }
    // A flat plane compresses; noise-like values stay raw.
    let flat = TileAovs::encode(&vec![f32::INFINITY; n], &vec![[0.0; 3]; n], Compression::Lz4);
    assert!(matches!(flat.depth, PlaneEncoding::Lz4(_)) && matches!(flat.normal, PlaneEncoding::Lz4(_)));
    assert!(flat.wire_len() < n);
    let raw = TileAovs::encode(&vec![f32::INFINITY; n], &vec![[0.0; 3]; n], Compression::None);
    assert_eq!(raw.wire_len(), n * 16);
}

#[test]
fn aov_decode_checks_lengths_and_hash() {
    let n = 64;
    let a = TileAovs::encode(&vec![2.5; n], &vec![[0.0, 1.0, 0.0]; n], Compression::Lz4);
    assert!(a.decode(n).is_ok());
    assert!(matches!(a.decode(n - 1), Err(ProtoError::Pixels(_))));
    assert!(matches!(a.decode(n + 1), Err(ProtoError::Pixels(_))));
    let mut bad = a.clone();
    bad.hash ^= 1;
    assert!(matches!(bad.decode(n), Err(ProtoError::Pixels(_))));
    let raw = TileAovs { depth: PlaneEncoding::Raw(vec![0; n * 4 - 1]), ..a.clone() };
    assert!(raw.decode(n).is_err());
    let garbage = TileAovs { normal: PlaneEncoding::Lz4(vec![0xFF; 7]), ..a };
    assert!(garbage.decode(n).is_err());
    // The hash is pixels_hash over depth bytes then normal bytes.
    let one = TileAovs::encode(&[1.0], &[[0.0, 0.0, -1.0]], Compression::None);
    let mut cat = 1.0f32.to_le_bytes().to_vec();
    for v in [0.0f32, 0.0, -1.0] {
        cat.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(one.hash, pixels_hash(&cat));
}
