//! OBJ/MTL/texture loading from small files written to a temporary folder.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use rtrt_core::NO_INDEX;
use rtrt_scenes::{load_scene, scene_files, LoadError};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn load(p: &Path) -> Result<rtrt_scenes::LoadedScene, LoadError> {
    load_scene(p.to_str().unwrap())
}

const SQUARE_AND_PENTAGON: &str = "\
# comment
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
v 3 0 0
v 3.5 1 0
v 2.5 2 0
v 1.5 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
f 1/1/1 2/2/1 3/3/1 4/4/1
f 5 6 7 8 9
f 1 2 3
";

#[test]
fn quads_and_pentagons_are_fanned_in_file_order() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "m.obj", SQUARE_AND_PENTAGON);
    let s = load(&obj).unwrap();
    let d = &s.desc;
    assert_eq!(d.triangles.len(), 2 + 3 + 1);
    assert_eq!(s.stats.triangles, 6);
    assert_eq!(s.stats.polygons_triangulated, 2);
    let pos = |k: usize| d.triangles[k].positions.map(|i| d.positions[i as usize]);
    let v = |x: f32, y: f32| Vec3::new(x, y, 0.0);
    // Fan (v0, vi, vi+1) of the quad, then of the pentagon, then the triangle.
    assert_eq!(pos(0), [v(0., 0.), v(1., 0.), v(1., 1.)]);
    assert_eq!(pos(1), [v(0., 0.), v(1., 1.), v(0., 1.)]);
    assert_eq!(pos(2), [v(2., 0.), v(3., 0.), v(3.5, 1.)]);
    assert_eq!(pos(3), [v(2., 0.), v(3.5, 1.), v(2.5, 2.)]);
    assert_eq!(pos(4), [v(2., 0.), v(2.5, 2.), v(1.5, 1.)]);
    assert_eq!(pos(5), [v(0., 0.), v(1., 0.), v(1., 1.)]);
    // The quad carries texcoords and normals.
    let t0 = d.triangles[1];
    assert!(t0.has_normals() && t0.has_texcoords());
    assert_eq!(d.normals[t0.normals[0] as usize], Vec3::Z);
    assert_eq!(
        t0.texcoords.map(|i| d.texcoords[i as usize]),
        [Vec2::new(0., 0.), Vec2::new(1., 1.), Vec2::new(0., 1.)]
    );
    assert!(d.camera.is_some());
    assert_eq!(d.lights.len(), 1);
    assert!(d.validate().is_ok());
    assert_eq!(s.files, vec![obj]);
    // No MTL: every triangle uses the default material.
    assert_eq!(d.materials.len(), 1);
    assert_eq!(d.materials[0], rtrt_core::Material::default());
}

#[test]
fn negative_indices_are_relative() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(
        dir.path(),
        "neg.obj",
        "v 9 9 9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf -3//-1 -2//-1 -1//-1\nv 5 5 5\nv 6 5 5\nv 5 6 5\nf -3 -2 -1\n",
    );
    let d = load(&obj).unwrap().desc;
    assert_eq!(d.triangles.len(), 2);
    let p0 = d.triangles[0].positions.map(|i| d.positions[i as usize]);
    assert_eq!(p0, [Vec3::ZERO, Vec3::X, Vec3::Y]);
    assert!(d.triangles[0].has_normals());
    let p1 = d.triangles[1].positions.map(|i| d.positions[i as usize]);
    assert_eq!(p1, [Vec3::splat(5.0), Vec3::new(6., 5., 5.), Vec3::new(5., 6., 5.)]);
    assert_eq!(d.triangles[1].normals, [NO_INDEX; 3]);
}

#[test]
fn mtl_materials_and_reflectivity_rule() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "m.mtl",
        "newmtl plain\nKa 0.1 0.2 0.3\nKd 0.5 0.6 0.7\nKs 0.9 0.1 0.1\nNs 42\nillum 2\n\n\
         newmtl mirror\nKs 0.8 0.3 0.3\nillum 3\n\
         newmtl mirror0\nillum 5\n\
         newmtl over\nKs 3 0 0\nillum 7\n\
         newmtl grey\nKd 0.25\n",
    );
    let obj = write(
        dir.path(),
        "m.obj",
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl plain\nf 1 2 3\nusemtl mirror\nf 1 2 3\n\
         usemtl mirror0\nf 1 2 3\nusemtl over\nf 1 2 3\nusemtl grey\nf 1 2 3\nusemtl nosuch\nf 1 2 3\n",
    );
    let s = load(&obj).unwrap();
    let d = &s.desc;
    let m = |k: usize| &d.materials[d.triangles[k].material as usize];
    assert_eq!(m(0).name, "plain");
    assert_eq!(m(0).ambient, Vec3::new(0.1, 0.2, 0.3));
    assert_eq!(m(0).diffuse, Vec3::new(0.5, 0.6, 0.7));
    assert_eq!(m(0).specular, Vec3::new(0.9, 0.1, 0.1));
    assert_eq!(m(0).shininess, 42.0);
    assert_eq!(m(0).reflectivity, 0.0, "illum 2 does not reflect");
    assert_eq!(m(1).reflectivity, 0.8, "illum 3: max of Ks");
    assert_eq!(m(2).reflectivity, 0.5, "illum 5 with zero Ks");
    assert_eq!(m(3).reflectivity, 1.0, "clamped to 1");
    assert_eq!(m(4).diffuse, Vec3::splat(0.25), "one-number colour is grey");
    assert_eq!(*m(5), rtrt_core::Material::default(), "unknown material name");
    assert_eq!(s.files, vec![obj, dir.path().join("m.mtl")]);
}

#[test]
fn missing_mtl_uses_the_default_material() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "m.obj", "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n");
    let s = load(&obj).unwrap();
    assert_eq!(s.desc.materials, vec![rtrt_core::Material::default()]);
    assert_eq!(s.files, vec![obj]);
}

fn png(path: &Path, rgb: [u8; 3]) {
    image::RgbImage::from_pixel(2, 3, image::Rgb(rgb)).save(path).unwrap();
}

#[test]
fn textures_load_linear_cached_and_missing_ones_fall_back() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("tex")).unwrap();
    png(&dir.path().join("tex/a.png"), [255, 128, 0]);
    write(
        dir.path(),
        "m.mtl",
        "newmtl a\nKd 1 1 1\nmap_Kd tex\\a.png\nnewmtl a2\nmap_Kd -s 1 1 1 tex/a.png\n\
         newmtl gone\nKd 0.3 0.4 0.5\nmap_Kd nothere.png\nnewmtl junk\nmap_Kd junk.png\n",
    );
    write(dir.path(), "junk.png", "this is not a png");
    let obj = write(
        dir.path(),
        "m.obj",
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n\
         usemtl a\nf 1/1 2/2 3/3\nusemtl a2\nf 1/1 2/2 3/3\nusemtl gone\nf 1 2 3\nusemtl junk\nf 1 2 3\n",
    );
    let s = load(&obj).unwrap();
    let d = &s.desc;
    assert_eq!(d.textures.len(), 1, "one file, loaded once");
    assert_eq!(s.stats.textures, 1);
    assert_eq!(s.stats.missing_textures, 2);
    assert_eq!(d.materials[0].diffuse_texture, Some(0));
    assert_eq!(d.materials[1].diffuse_texture, Some(0));
    assert_eq!(d.materials[2].diffuse_texture, None);
    assert_eq!(d.materials[2].diffuse, Vec3::new(0.3, 0.4, 0.5));
    assert_eq!(d.materials[3].diffuse_texture, None);
    let t = &d.textures[0];
    assert_eq!((t.width, t.height, t.texels.len()), (2, 3, 6));
    let [r, g, b] = t.texels[0];
    assert_eq!(r, 1.0);
    assert!((g - 0.2158605).abs() < 1e-5, "sRGB 128 is linear 0.2159, got {g}");
    assert_eq!(b, 0.0);
    assert!(d.triangles[0].has_texcoords());
    assert!(s.files.contains(&dir.path().join("tex/a.png")));
    assert!(!s.files.contains(&dir.path().join("junk.png")), "an undecodable texture is not used");
    let listed = scene_files(obj.to_str().unwrap()).unwrap();
    assert_eq!(listed, vec![obj.clone(), dir.path().join("m.mtl"), dir.path().join("tex/a.png")]);
}

#[test]
fn files_read_once_for_hashing_load_without_being_read_again() {
    let dir = tempfile::tempdir().unwrap();
    png(&dir.path().join("a.png"), [255, 128, 0]);
    write(dir.path(), "m.mtl", "newmtl a\nKd 1 1 1\nmap_Kd a.png\n");
    let obj = write(dir.path(), "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl a\nf 1/1 2/1 3/1\n");
    let fresh = load(&obj).unwrap();
    let read = rtrt_scenes::read_scene_files(obj.to_str().unwrap()).unwrap();
    let listed: Vec<PathBuf> = read.files().iter().map(|(p, _)| p.clone()).collect();
    assert_eq!(listed, scene_files(obj.to_str().unwrap()).unwrap());
    assert_eq!(read.files()[0].1, std::fs::read(&obj).unwrap());
    // The files change on disk: the load uses the bytes read before.
    for p in &listed {
        std::fs::write(p, "garbage").unwrap();
    }
    let kept = read.load().unwrap();
    assert_eq!(kept.files, fresh.files);
    assert_eq!(kept.desc.positions, fresh.desc.positions);
    assert_eq!(kept.desc.materials, fresh.desc.materials);
    assert_eq!(kept.desc.textures[0].texels, fresh.desc.textures[0].texels);
}

fn err_of(text: &str) -> (String, LoadError) {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "bad.obj", text);
    let e = load(&obj).expect_err("should fail");
    (e.to_string(), e)
}

#[test]
fn malformed_lines_are_reported_with_file_and_line() {
    let cases = [
        ("v 0 0 0\nv 1.0 abc 2\nv 0 1 0\nf 1 2 3\n", 2),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 99\n", 5),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/7\n", 5),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/-5/ 2 3\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0\nf 1 2 3\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 zz\nf 1 2 3\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0 1 1\nf 1 2 3\n", 3),
        ("v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nusemtl\r\nf 1 2 3\r\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/2/3/4 2 3\n", 4),
    ];
    for (text, line) in cases {
        let (msg, e) = err_of(text);
        assert!(matches!(e, LoadError::Malformed { line: Some(l), .. } if l == line), "{text:?}: {msg}");
        assert!(msg.contains(&format!("bad.obj:{line}:")), "{text:?}: {msg}");
    }
}

#[test]
fn forward_references_are_fine_until_proven_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "fwd.obj", "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
    assert_eq!(load(&obj).unwrap().desc.triangles.len(), 1);
}

#[test]
fn nan_and_infinite_coordinates_are_errors_with_the_line() {
    for (text, line) in [
        ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", 2),
        ("v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n", 3),
        ("v 0 0 0\nv 1 0 0\nv 0 1e39 0\nf 1 2 3\n", 3),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn NaN 0 1\nf 1//1 2//1 3//1\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt -inf 0\nf 1/1 2/1 3/1\n", 4),
    ] {
        let (msg, e) = err_of(text);
        assert!(matches!(e, LoadError::NonFinite { line: Some(l), .. } if l == line), "{text:?}: {msg}");
        assert!(msg.contains(&format!("bad.obj:{line}:")) && msg.contains("NaN or infinite"), "{msg}");
    }
}

#[test]
fn empty_files_and_files_without_faces_are_errors() {
    for text in ["", "# nothing\n", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "v 0 0 0\nv 1 0 0\nl 1 2\nf 1 2\n"] {
        let (msg, e) = err_of(text);
        assert!(matches!(e, LoadError::Empty { .. }), "{text:?}: {msg}");
        assert!(msg.contains("bad.obj") && msg.contains("no faces"), "{msg}");
    }
}

#[test]
fn a_nonexistent_file_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nothere.obj");
    let e = load(&p).err().unwrap();
    assert!(matches!(e, LoadError::Io { .. }));
    assert!(e.to_string().contains("nothere.obj"), "{e}");
    assert!(scene_files(p.to_str().unwrap()).is_err());
}

#[test]
fn malformed_mtl_is_an_error_naming_the_mtl_and_line() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "m.mtl", "newmtl a\nKd 1 1 1\nKs 0.5 0.5\n");
    let obj = write(dir.path(), "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    let e = load(&obj).err().unwrap();
    assert!(e.to_string().contains("m.mtl:3:"), "{e}");
    write(dir.path(), "m.mtl", "newmtl a\nNs abc\n");
    let e = load(&obj).err().unwrap();
    assert!(e.to_string().contains("m.mtl:2:"), "{e}");
}

/// Arbitrary bytes must give a result or an error, never a panic.
#[test]
fn garbage_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let mut seed = 0x1234_5678u32;
    let pieces = [
        "v ",
        "vt ",
        "vn ",
        "f ",
        "l ",
        "1",
        "-1",
        "/",
        "//",
        " ",
        "\n",
        "0.5",
        "nan",
        "-9999999999",
        "9223372036854775807",
        "usemtl ",
        "mtllib ",
        "x.mtl",
        "o a",
        "g",
        "\r\n",
        "é",
        "\u{0}",
    ];
    for case in 0..300 {
        let mut text = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n");
        for _ in 0..40 {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            text.push_str(pieces[seed as usize % pieces.len()]);
        }
        let obj = write(dir.path(), &format!("g{case}.obj"), &text);
        if let Ok(s) = load(&obj) {
            assert!(s.desc.validate().is_ok(), "{text:?}");
            assert!(s.desc.camera.is_some());
        }
    }
    std::fs::write(dir.path().join("bin.obj"), [0xffu8, 0xfe, 0, 1, 2, b'\n', b'f']).unwrap();
    assert!(load(&dir.path().join("bin.obj")).is_err());
}

#[test]
fn degenerate_bounds_still_get_a_camera() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "pt.obj", "v 1 1 1\nf 1 1 1\n");
    let d = load(&obj).unwrap().desc;
    let c = d.camera.unwrap();
    assert!(c.eye.is_finite() && (c.eye - c.look_at).length() > 0.0);
}

#[test]
fn every_supported_texture_format_decodes() {
    let dir = tempfile::tempdir().unwrap();
    let img = image::RgbImage::from_fn(4, 2, |x, y| image::Rgb([(x * 60) as u8, (y * 200) as u8, 255]));
    let mut mtl = String::new();
    let mut obj = String::from("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
    for ext in ["png", "jpg", "tga", "ppm", "bmp"] {
        img.save(dir.path().join(format!("t.{ext}"))).unwrap();
        mtl.push_str(&format!("newmtl {ext}\nmap_Kd t.{ext}\n"));
        obj.push_str(&format!("usemtl {ext}\nf 1 2 3\n"));
    }
    write(dir.path(), "m.mtl", &mtl);
    let s = load(&write(dir.path(), "m.obj", &obj)).unwrap();
    assert_eq!(s.stats.missing_textures, 0);
    assert_eq!(s.desc.textures.len(), 5);
    for t in &s.desc.textures {
        assert_eq!((t.width, t.height), (4, 2), "{}", t.name);
        // Row 0 is the top row of the image (y = 0: no green); JPEG blurs a little.
        assert!(t.texels[0][1] + 0.2 < t.texels[4][1], "{}", t.name);
        assert!((t.texels[0][2] - 1.0).abs() < 0.1, "{}", t.name);
    }
    // Lossless formats are exact: sRGB 60 -> linear 0.045186.
    assert!((s.desc.textures[0].texels[1][0] - 0.045186).abs() < 1e-5);
}

#[test]
fn faces_without_normals_do_not_borrow_a_neighbours_normals() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(
        dir.path(),
        "mix.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nvt 0 0\n\
         f 1//1 2//1 3//1\nf 2 4 3\nf 1/1 2 3\nf 1/1/1 2/1/1 4/1/1 3/1/1\n",
    );
    let d = load(&obj).unwrap().desc;
    let flags: Vec<(bool, bool)> = d.triangles.iter().map(|t| (t.has_normals(), t.has_texcoords())).collect();
    assert_eq!(flags, vec![(true, false), (false, false), (false, false), (true, true), (true, true)]);
}

#[test]
fn polylines_are_not_turned_into_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "l.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nl 1 2 3 4\nf 1 2 3\nl 1 2\n");
    let d = load(&obj).unwrap().desc;
    assert_eq!(d.triangles.len(), 1);
}

#[test]
fn srgb_transfer_is_the_precise_curve() {
    use rtrt_scenes::srgb_to_linear;
    assert_eq!(srgb_to_linear(0.0), 0.0);
    assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
    assert!((srgb_to_linear(0.04045) - 0.04045 / 12.92).abs() < 1e-7);
    assert!((srgb_to_linear(0.5) - 0.214_041_14).abs() < 1e-6);
}

#[test]
fn garbage_mtl_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    let pieces = [
        "newmtl a", "newmtl", "Kd", "Ka", "Ks", "Ns", "illum", "map_Kd", " ", "\n", "1", "0.5", "-s", "-o", "nan",
        "x.png", "spectral", "é", "\r\n", "#", "-9",
    ];
    let mut seed = 0x9876_5432u32;
    for _ in 0..300 {
        let mut text = String::from("newmtl a\n");
        for _ in 0..30 {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            text.push_str(pieces[seed as usize % pieces.len()]);
        }
        write(dir.path(), "m.mtl", &text);
        if let Ok(s) = load(&obj) {
            assert!(s.desc.validate().is_ok(), "{text:?}");
        }
    }
}

#[test]
fn garbage_manifests_never_panic() {
    let pieces =
        ["[[scene]]", "name = \"a\"", "file = \"a.obj\"", "camera = {", "}", "lights = [", "]", "\n", "=", "x", "1.5"];
    let mut seed = 0x1357_9bdfu32;
    for _ in 0..300 {
        let mut text = String::new();
        for _ in 0..12 {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            text.push_str(pieces[seed as usize % pieces.len()]);
            text.push(' ');
        }
        let _ = rtrt_scenes::Manifest::parse(&text, "x");
    }
}

#[test]
fn vertex_colours_are_ignored_even_when_only_some_vertices_have_them() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "c.obj", "v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0 0 0 1\nv 1 1 0\nf 1 2 3\nf 2 4 3\n");
    let d = load(&obj).unwrap().desc;
    assert_eq!(d.triangles.len(), 2);
    assert_eq!(d.positions[d.triangles[1].positions[1] as usize], Vec3::new(1.0, 1.0, 0.0));
    let (msg, _) = err_of("v 0 0 0 1 x 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    assert!(msg.contains("bad.obj:1:"), "{msg}");
}

#[test]
fn load_errors_can_cross_threads() {
    fn assert_send_sync<T: Send + Sync + 'static>() {}
    assert_send_sync::<LoadError>();
    assert_send_sync::<rtrt_scenes::LoadedScene>();
}

#[test]
fn several_mtllibs_on_one_line_and_foreign_absolute_texture_paths() {
    let dir = tempfile::tempdir().unwrap();
    png(&dir.path().join("wood.png"), [10, 20, 30]);
    write(dir.path(), "a.mtl", "newmtl a\nKd 1 0 0\nmap_Kd C:\\Users\\artist\\maps\\wood.png\n");
    write(dir.path(), "b.mtl", "newmtl b\nKd 0 1 0\n");
    let obj = write(
        dir.path(),
        "m.obj",
        "mtllib a.mtl b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl b\nf 1 2 3\nusemtl a\nf 1 2 3\n",
    );
    let s = load(&obj).unwrap();
    let d = &s.desc;
    assert_eq!(d.materials[d.triangles[0].material as usize].name, "b");
    let a = &d.materials[d.triangles[1].material as usize];
    assert_eq!(a.name, "a");
    assert_eq!(a.diffuse_texture, Some(0));
    let want: Vec<PathBuf> = ["m.obj", "a.mtl", "b.mtl", "wood.png"].iter().map(|f| dir.path().join(f)).collect();
    assert_eq!(s.files, want);
    assert_eq!(scene_files(obj.to_str().unwrap()).unwrap(), want);
}

#[test]
fn indented_and_tab_separated_material_statements_work() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "m.mtl", "newmtl red\nKd 1 0 0\nnewmtl green\nKd 0 1 0\n");
    let obj = write(
        dir.path(),
        "m.obj",
        "  mtllib m.mtl\nmtllib\nv 0 0 0\nv 1 0 0\nv 0 1 0\n   usemtl red\nf 1 2 3\nusemtl\tgreen\nf 1 2 3\n",
    );
    let d = load(&obj).unwrap().desc;
    let names: Vec<&str> = d.triangles.iter().map(|t| d.materials[t.material as usize].name.as_str()).collect();
    assert_eq!(names, ["red", "green"]);
}

#[test]
fn files_in_memory_load_as_the_same_files_on_disk() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl t\nf 1/1 2/2 3/3\n";
    let mtl = "newmtl t\nKd 0.5 0.5 0.5\nmap_Kd t.ppm\n";
    let ppm: &[u8] = b"P6\n1 1\n255\n\x10\x20\x30";
    let manifest = "[[scene]]\nname = \"s\"\nfile = \"m.obj\"\n";
    for (name, bytes) in
        [("m.obj", obj.as_bytes()), ("a.mtl", mtl.as_bytes()), ("t.ppm", ppm), ("scenes.toml", manifest.as_bytes())]
    {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    let on_disk = load_scene(&format!("{}:s", dir.path().join("scenes.toml").display())).unwrap();
    let files: [(&str, &[u8]); 4] = [
        ("d/m.obj", obj.as_bytes()),
        ("d/a.mtl", mtl.as_bytes()),
        ("d/t.ppm", ppm),
        ("d/scenes.toml", manifest.as_bytes()),
    ];
    let in_memory = rtrt_scenes::load_scene_from_memory("d/scenes.toml:s", &files).unwrap();
    assert_eq!(in_memory.desc.triangles, on_disk.desc.triangles);
    assert_eq!(in_memory.desc.textures[0].texels, on_disk.desc.textures[0].texels);
    assert_eq!(in_memory.desc.camera, on_disk.desc.camera);
    let names: Vec<_> = in_memory.files.iter().map(|p| p.display().to_string()).collect();
    assert_eq!(names, ["d/scenes.toml", "d/m.obj", "d/a.mtl", "d/t.ppm"]);
    // Nothing outside the given files exists, not even on disk.
    let outside = rtrt_scenes::load_scene_from_memory(on_disk.files[1].to_str().unwrap(), &files);
    assert!(outside.is_err());
}

#[test]
fn arrays_are_allocated_once_at_their_final_size() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "m.obj", SQUARE_AND_PENTAGON);
    let d = load(&obj).unwrap().desc;
    // The first pass counted them: no array grew by doubling past its length.
    assert_eq!(d.triangles.capacity(), d.triangles.len());
    assert_eq!(d.positions.capacity(), d.positions.len());
    assert_eq!(d.texcoords.capacity(), d.texcoords.len());
    assert_eq!(d.normals.capacity(), d.normals.len());
}

#[test]
fn w_divides_and_indices_are_the_files_own() {
    let dir = tempfile::tempdir().unwrap();
    // An unused vertex first and objects in between: nothing is compacted.
    let obj = write(dir.path(), "w.obj", "v 7 7 7\no a\nv 0 0 0\nv 2 0 0 2\nv 0 3 0 0.5\ng b\nf 2 3 4\n");
    let d = load(&obj).unwrap().desc;
    assert_eq!(d.positions.len(), 4);
    assert_eq!(d.triangles[0].positions, [1, 2, 3]);
    assert_eq!(d.positions[2], Vec3::new(1.0, 0.0, 0.0));
    assert_eq!(d.positions[3], Vec3::new(0.0, 6.0, 0.0));
}

#[test]
fn usemtl_sees_only_the_libraries_read_before_it_and_the_last_of_a_name_wins() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "a.mtl", "newmtl red\nKd 1 0 0\n");
    write(dir.path(), "b.mtl", "newmtl red\nKd 0 0 1\n");
    let obj = write(
        dir.path(),
        "m.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\nmtllib a.mtl\nusemtl red\nf 1 2 3\n\
         mtllib b.mtl\nf 1 2 3\nusemtl red\nf 1 2 3\n",
    );
    let d = load(&obj).unwrap().desc;
    let diffuse: Vec<Vec3> = d.triangles.iter().map(|t| d.materials[t.material as usize].diffuse).collect();
    let default = rtrt_core::Material::default().diffuse;
    // Before any library: the default; the third face keeps the material it was given.
    assert_eq!(diffuse, [default, Vec3::X, Vec3::X, Vec3::Z]);
}

#[test]
fn the_obj_files_own_errors_come_before_its_libraries() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "m.mtl", "newmtl a\nKs 0.5 0.5\n");
    let obj = write(dir.path(), "bad.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    let e = load(&obj).unwrap_err().to_string();
    assert!(e.contains("bad.obj:5:"), "{e}");
    // Without faces the file is empty, whatever its library holds.
    let obj = write(dir.path(), "bad.obj", "mtllib m.mtl\nv 0 0 0\n");
    assert!(matches!(load(&obj), Err(LoadError::Empty { .. })));
    let obj = write(dir.path(), "bad.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    let e = load(&obj).unwrap_err().to_string();
    assert!(e.contains("m.mtl:2:"), "{e}");
}

#[test]
fn latin1_bytes_and_crlf_lines_stream_as_text() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("l.obj");
    std::fs::write(&p, b"# caf\xe9\r\nv 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\nv 0 0 x\r\n").unwrap();
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("l.obj:6:"), "{e}");
    std::fs::write(&p, b"# caf\xe9\r\nv 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3").unwrap();
    assert_eq!(load(&p).unwrap().desc.triangles.len(), 1);
}
