use super::*;
use crate::scene::{SceneDesc, Texture, TriangleDesc};
use glam::{Vec2, Vec3};

/// Numbers in [0, 1) from a small linear congruential generator: the same
/// scene on every run.
fn uniform(mut seed: u32) -> impl FnMut() -> f32 {
    move || {
        seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
        (seed >> 8) as f32 / (1 << 24) as f32
    }
}

fn scene() -> PreparedScene {
    let mut d = SceneDesc { name: "t".into(), ..Default::default() };
    let mut rnd = uniform(7);
    for i in 0..300u32 {
        let c = Vec3::new(rnd(), rnd(), rnd()) * 10.0;
        for _ in 0..3 {
            d.positions.push(c + Vec3::new(rnd(), rnd(), rnd()));
            d.texcoords.push(Vec2::new(rnd(), rnd()));
            d.normals.push(Vec3::new(rnd(), rnd(), 1.0));
        }
        let k = [3 * i, 3 * i + 1, 3 * i + 2];
        d.triangles.push(TriangleDesc { positions: k, normals: k, texcoords: k, material: i % 2 });
    }
    d.materials = vec![
        Material::default(),
        Material { name: "tex".into(), diffuse_texture: Some(0), reflectivity: 0.5, ..Material::default() },
    ];
    let texels = (0..12).map(|i| [i as f32 / 12.0, 0.5, 1.0]).collect();
    d.textures = vec![Texture { name: "checker".into(), width: 4, height: 3, texels }];
    d.lights = vec![PointLight { position: Vec3::splat(20.0), intensity: Vec3::ONE }];
    d.camera = Some(CameraDesc { eye: Vec3::splat(-5.0), look_at: Vec3::ZERO, up: Vec3::Y, fov_y_deg: 50.0 });
    let opts = crate::kdtree::BuildOptions { source_index: true, ..Default::default() };
    PreparedScene::build_with(d, &opts).unwrap()
}

fn bytes(s: &PreparedScene) -> Vec<u8> {
    let mut out = Vec::new();
    s.write_snapshot(&mut |b: &[u8]| -> Result<(), ()> {
        assert!(b.len() <= PIECE);
        out.extend_from_slice(b);
        Ok(())
    })
    .unwrap();
    out
}

fn read(b: &[u8]) -> Result<PreparedScene, SnapshotError> {
    let mut at = 0;
    PreparedScene::read_snapshot(
        &mut |out: &mut [u8]| {
            let piece = b.get(at..at + out.len()).ok_or("short")?;
            out.copy_from_slice(piece);
            at += out.len();
            Ok(())
        },
        &mut |_: &[u8]| {},
        b.len() as u64,
    )
}

#[test]
fn a_snapshot_reads_back_as_the_same_scene() {
    let s = scene();
    let b = bytes(&s);
    let r = read(&b).unwrap();
    assert!(r.accel.get().is_none(), "the paper's records are made on demand");
    assert_eq!(r.accel(), s.accel());
    assert_eq!(r.tree.nodes, s.tree.nodes);
    assert_eq!(r.tree.items, s.tree.items);
    assert_eq!(r.tree.bounds, s.tree.bounds);
    assert_eq!(r.shading.corners, s.shading.corners);
    assert_eq!(r.shading.normals, s.shading.normals);
    assert_eq!(r.shading.tri_normals, s.shading.tri_normals);
    let uv_bits =
        |s: &PreparedScene| s.shading.texcoords.iter().map(|v| [v.x.to_bits(), v.y.to_bits()]).collect::<Vec<_>>();
    assert!(uv_bits(&r) == uv_bits(&s), "texcoords differ");
    assert_eq!(r.shading.tri_texcoords, s.shading.tri_texcoords);
    assert_eq!(r.shading.tri_material, s.shading.tri_material);
    assert_eq!(r.shading.source_index, s.shading.source_index);
    assert_eq!(r.shading.source_index.len(), 300);
    assert_eq!(r.materials, s.materials);
    assert_eq!((&r.lights, r.ambient, r.background, r.features), (&s.lights, s.ambient, s.background, s.features));
    assert_eq!((r.camera, r.name.as_str(), r.offset_scale), (s.camera, s.name.as_str(), s.offset_scale));
    assert_eq!(r.stats(), s.stats());
    assert_eq!(r.textures.len(), 1);
    assert_eq!(r.textures[0].levels(), s.textures[0].levels());
    assert!((0..12).all(|i| r.textures[0].texel(i) == s.textures[0].texel(i)));
    assert_eq!(bytes(&r), b, "a read snapshot writes the same bytes");
}

#[test]
fn truncated_or_altered_snapshots_are_refused_without_a_panic() {
    let b = bytes(&scene());
    for cut in [0, 1, 8, 12, 100, b.len() / 2, b.len() - 1] {
        assert!(read(&b[..cut]).is_err(), "cut at {cut}");
    }
    let mut longer = b.clone();
    longer.push(0);
    assert!(read(&longer).is_err());
    // Every byte flipped in turn (sampled): refused, or a sound scene.
    let mut seen_ok = 0;
    for i in (0..b.len()).step_by(7) {
        let mut c = b.clone();
        c[i] ^= 0xA5;
        if read(&c).is_ok() {
            seen_ok += 1;
        }
    }
    // Most bytes are floats that any value is sound for; the counts,
    // indices and flags are what must be refused.
    assert!(seen_ok < b.len() / 7, "no altered byte was refused");
    let mut huge = b.clone();
    let at = 8 + 4; // the name's length
    huge[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(read(&huge).is_err());
}

/// A soup of `n` small triangles: arrays of several pieces.
fn soup(n: u32) -> PreparedScene {
    let mut d = SceneDesc { name: "soup".into(), ..Default::default() };
    let mut rnd = uniform(11);
    for i in 0..n {
        let c = Vec3::new(rnd(), rnd(), rnd()) * 100.0;
        for _ in 0..3 {
            d.positions.push(c + Vec3::new(rnd(), rnd(), rnd()));
        }
        let k = [3 * i, 3 * i + 1, 3 * i + 2];
        d.triangles.push(TriangleDesc { positions: k, normals: [NO_INDEX; 3], texcoords: [NO_INDEX; 3], material: 0 });
    }
    d.materials = vec![Material::default()];
    d.lights = vec![PointLight { position: Vec3::splat(200.0), intensity: Vec3::ONE }];
    d.camera = Some(CameraDesc { eye: Vec3::splat(-50.0), look_at: Vec3::ZERO, up: Vec3::Y, fov_y_deg: 50.0 });
    PreparedScene::build(d).unwrap()
}

#[test]
fn the_digest_sees_every_byte_once_in_order_and_long_arrays_read_whole() {
    let s = soup(70_000);
    assert!(std::mem::size_of_val(s.shading.corners.as_slice()) > 2 * PIECE, "the corners span several pieces");
    let b = bytes(&s);
    let mut seen = Vec::new();
    let mut at = 0;
    let r = PreparedScene::read_snapshot(
        &mut |out: &mut [u8]| {
            out.copy_from_slice(&b[at..at + out.len()]);
            at += out.len();
            Ok(())
        },
        &mut |piece: &[u8]| seen.extend_from_slice(piece),
        b.len() as u64,
    )
    .unwrap();
    assert!(seen == b, "the digest saw other bytes than the snapshot's");
    assert_eq!((r.tree.nodes, r.shading.corners), (s.tree.nodes, s.shading.corners));
    // Cut inside the long records, or failing there: refused.
    let cut = b.len() / 3;
    assert!(read(&b[..cut]).is_err());
    let mut at = 0;
    let failing = PreparedScene::read_snapshot(
        &mut |out: &mut [u8]| {
            if at > cut {
                return Err("the disk failed".into());
            }
            out.copy_from_slice(&b[at..at + out.len()]);
            at += out.len();
            Ok(())
        },
        &mut |_: &[u8]| {},
        b.len() as u64,
    );
    assert_eq!(failing.err().map(|e| e.0), Some("the disk failed".to_string()));
}
