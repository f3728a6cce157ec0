//! The scene files' targets: OBJ, MTL, the manifest and textures, each
//! loaded from memory through `rtrt_scenes::load_scene_from_memory`, the
//! same loaders a file on disk goes through.

use rtrt_scenes::{load_scene_from_memory, LoadedScene, MAX_TEXTURE_TEXELS};

use super::{mutate, Outcome, Rng, Seeds, HUGE};

/// Peak heap bytes a texture input may add: the image decoder's
/// allocation limit (512 MiB) plus the linear-RGB `f32` texels of the
/// largest texture allowed, twice (the converted image and the texels).
pub const TEXTURE_ALLOC_LIMIT: usize = (512 << 20) + 2 * 12 * MAX_TEXTURE_TEXELS as usize;

const OBJ_PATH: &str = "m/model.obj";
const MTL_PATH: &str = "m/a.mtl";

/// A valid MTL for the OBJ target, with a texture that is present.
const MTL_OK: &str =
    "newmtl red\nKd 0.8 0.1 0.1\nillum 2\nnewmtl tex\nKd 1 1 1\nmap_Kd t.ppm\nnewmtl mirror\nKs 0.9 0.9 0.9\nillum 3\n";

/// A 2x2 binary PPM.
const PPM_OK: &[u8] = b"P6\n2 2\n255\n\xff\x00\x00\x00\xff\x00\x00\x00\xff\xff\xff\xff";

/// A model that uses every material of the MTL seeds, with texture coordinates.
const OBJ_USING_MTL: &str = "mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
vn 0 0 1\nusemtl red\nf 1/1/1 2/2/1 3/3/1\nusemtl tex\nf 1/1/1 3/3/1 4/4/1\nusemtl mirror\nf 1 2 4\nusemtl m0\nf 2 3 4\n";

fn loaded(r: Result<LoadedScene, rtrt_scenes::LoadError>) -> Outcome {
    match r {
        Ok(s) if s.desc.camera.is_none() => Outcome::broken("a loaded scene has no camera".into()),
        Ok(s) => match s.desc.validate() {
            Ok(()) => Outcome::ok(true),
            Err(e) => Outcome::broken(format!("a loaded scene does not validate: {e}")),
        },
        Err(e) => {
            // Every error names the file it is about.
            let msg = e.to_string();
            if msg.contains("m/") || msg.contains("builtin") {
                Outcome::ok(false)
            } else {
                Outcome::broken(format!("an error names no file: {msg}"))
            }
        }
    }
}

pub(super) fn obj(input: &[u8]) -> Outcome {
    let files: [(&str, &[u8]); 3] = [(OBJ_PATH, input), (MTL_PATH, MTL_OK.as_bytes()), ("m/t.ppm", PPM_OK)];
    loaded(load_scene_from_memory(OBJ_PATH, &files))
}

pub(super) fn mtl(input: &[u8]) -> Outcome {
    let files: [(&str, &[u8]); 4] =
        [(OBJ_PATH, OBJ_USING_MTL.as_bytes()), (MTL_PATH, input), ("m/t.ppm", PPM_OK), ("m/sub/t b.ppm", PPM_OK)];
    loaded(load_scene_from_memory(OBJ_PATH, &files))
}

pub(super) fn manifest(input: &[u8]) -> Outcome {
    let files: [(&str, &[u8]); 4] = [
        ("m/scenes.toml", input),
        ("m/a.obj", OBJ_USING_MTL.as_bytes()),
        (MTL_PATH, MTL_OK.as_bytes()),
        ("m/t.ppm", PPM_OK),
    ];
    // Mostly the first scene the text names, so that entries get loaded;
    // every fourth input asks for one that may not be there.
    let text = String::from_utf8_lossy(input);
    let named = text.split("name = \"").nth(1).and_then(|r| r.split('"').next()).filter(|n| !n.contains(':'));
    let name = match named {
        Some(n) if input.len() & 3 != 0 => n,
        _ => ["a", "b", "zzz", "cornell"][input.len() / 4 % 4],
    };
    loaded(load_scene_from_memory(&format!("m/scenes.toml:{name}"), &files))
}

pub(super) fn texture(input: &[u8]) -> Outcome {
    // TGA has no signature: the name decides for it, the others are sniffed.
    let mtl = b"newmtl tex\nKd 1 1 1\nmap_Kd t.tga\n";
    let obj = b"mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl tex\nf 1/1 2/2 3/3\n";
    let files: [(&str, &[u8]); 3] = [(OBJ_PATH, obj), (MTL_PATH, mtl), ("m/t.tga", input)];
    let r = load_scene_from_memory(OBJ_PATH, &files);
    let textured = matches!(&r, Ok(s) if s.desc.textures.len() == 1);
    match loaded(r) {
        o if o.violation.is_some() => o,
        _ => Outcome::ok(textured),
    }
}

fn number(rng: &mut Rng) -> String {
    match rng.below(12) {
        0 => rng
            .pick(&[
                "nan",
                "inf",
                "-inf",
                "1e39",
                "-1e400",
                "1e-45",
                "-0",
                "0x10",
                ".5",
                "5.",
                "+3",
                "1e",
                "--1",
                "3.4028236e38",
            ])
            .to_string(),
        1 => format!("{}", *rng.pick(&HUGE) as i64),
        _ => format!("{:.3}", (rng.u64() % 2001) as f32 / 100.0 - 10.0),
    }
}

fn index(rng: &mut Rng, have: usize) -> String {
    let have = have.max(1) as i64;
    match rng.below(10) {
        0 => rng
            .pick(&["0", "-0", "9223372036854775807", "-9223372036854775808", "18446744073709551616", "x", ""])
            .to_string(),
        1 => format!("{}", -(1 + rng.below(have as usize + 1) as i64)),
        2 => format!("{}", have + 1 + rng.below(3) as i64),
        _ => format!("{}", 1 + rng.below(have as usize)),
    }
}

/// A near-valid OBJ: mostly right statements, some wrong.
fn near_valid_obj(rng: &mut Rng) -> String {
    let mut s = String::new();
    let (mut v, mut vt, mut vn) = (0usize, 0usize, 0usize);
    let nl = |rng: &mut Rng| if rng.one_in(10) { "\r\n" } else { "\n" };
    for _ in 0..2 + rng.below(30) {
        let line = match rng.below(14) {
            0..=3 => {
                v += 1;
                let extra = match rng.below(8) {
                    0 => format!(" {}", number(rng)),
                    1 => format!(" {} {} {}", number(rng), number(rng), number(rng)),
                    2 => format!(" {} {}", number(rng), number(rng)),
                    _ => String::new(),
                };
                format!("v {} {} {}{extra}", number(rng), number(rng), number(rng))
            }
            4 => {
                vt += 1;
                format!("vt {} {}", number(rng), number(rng))
            }
            5 => {
                vn += 1;
                format!("vn {} {} {}", number(rng), number(rng), number(rng))
            }
            6..=9 => {
                let key = if rng.one_in(6) { "l" } else { "f" };
                let corners = rng.below(7);
                let form = rng.below(5);
                let mut f = key.to_string();
                for _ in 0..corners {
                    let c = match form {
                        0 => index(rng, v),
                        1 => format!("{}/{}", index(rng, v), index(rng, vt)),
                        2 => format!("{}//{}", index(rng, v), index(rng, vn)),
                        3 => format!("{}/{}/{}", index(rng, v), index(rng, vt), index(rng, vn)),
                        _ => format!("{}/{}/{}/{}", index(rng, v), index(rng, vt), index(rng, vn), index(rng, v)),
                    };
                    f.push(if rng.one_in(8) { '\t' } else { ' ' });
                    f.push_str(&c);
                }
                f
            }
            10 => rng
                .pick(&["usemtl red", "usemtl tex", "usemtl", "\tusemtl  mirror", "usemtl\tnone", "usemtl m0"])
                .to_string(),
            11 => rng
                .pick(&[
                    "mtllib a.mtl",
                    "mtllib",
                    "mtllib a.mtl b.mtl",
                    " mtllib\ta.mtl",
                    "mtllib /etc/passwd",
                    "mtllib ../a.mtl",
                ])
                .to_string(),
            12 => rng
                .pick(&[
                    "o thing",
                    "g a b",
                    "s off",
                    "s 1",
                    "# comment",
                    "p 1",
                    "vp 0.5",
                    "cstype bezier",
                    "",
                    "\u{0}",
                    "é",
                ])
                .to_string(),
            _ => {
                let n = rng.below(12);
                String::from_utf8_lossy(&rng.bytes(n)).into_owned()
            }
        };
        s.push_str(&line);
        s.push_str(nl(rng));
    }
    s
}

/// Line-level changes of a text: lines dropped, doubled, swapped, or
/// taken from another text.
fn mutate_lines(rng: &mut Rng, text: &[u8], other: &[u8]) -> Vec<u8> {
    let mut lines: Vec<&[u8]> = text.split(|&b| b == b'\n').collect();
    let others: Vec<&[u8]> = other.split(|&b| b == b'\n').collect();
    for _ in 0..1 + rng.below(3) {
        let n = lines.len();
        match rng.below(4) {
            0 if n > 0 => {
                lines.remove(rng.below(n));
            }
            1 if n > 0 => {
                let l = lines[rng.below(n)];
                lines.insert(rng.below(n + 1), l);
            }
            2 if n > 1 => lines.swap(rng.below(n), rng.below(n)),
            _ => lines.insert(rng.below(n + 1), others[rng.below(others.len())]),
        }
    }
    lines.join(&b'\n')
}

fn gen_text(rng: &mut Rng, seeds: &Seeds, near_valid: impl Fn(&mut Rng) -> String) -> Vec<u8> {
    match rng.below(5) {
        0 => near_valid(rng).into_bytes(),
        1 => {
            let (a, b) = (seeds.pick(rng).to_vec(), near_valid(rng).into_bytes());
            mutate_lines(rng, &a, &b)
        }
        2 => {
            let (a, b) = (near_valid(rng).into_bytes(), seeds.pick(rng).to_vec());
            mutate(rng, &a, &b)
        }
        _ => {
            let (a, b) = (seeds.pick(rng).to_vec(), seeds.pick(rng).to_vec());
            mutate(rng, &a, &b)
        }
    }
}

pub(super) fn obj_seeds() -> Seeds {
    let texts = [
        OBJ_USING_MTL,
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 3 0 0\nv 3.5 1 0\nv 2.5 2 0\nv 1.5 1 0\nvt 0 0\nvt 1 0\n\
vt 1 1\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf 5 6 7 8 9\nf 1 2 3\n",
        "o a\nv 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf -3 -2 -1\ng b\nv 0 0 1\nf 1 2 4\nl 1 2 3\nl 1 2\n",
        "mtllib a.mtl\n\tusemtl  tex\nv 0 0 0 2\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 1 0\nf 1/1 2/1 3/1\nf 1//1 2//1 3//1\r\n",
        "# only points\nv 1 2 3\np 1\n",
    ];
    Seeds(texts.iter().map(|t| t.as_bytes().to_vec()).collect())
}

pub(super) fn gen_obj(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
    gen_text(rng, seeds, near_valid_obj)
}

fn near_valid_mtl(rng: &mut Rng) -> String {
    let mut s = String::new();
    for _ in 0..1 + rng.below(16) {
        let line = match rng.below(10) {
            0 | 1 => format!("newmtl {}", rng.pick(&["red", "tex", "mirror", "m0", "", "a b", "red"])),
            2 | 3 => {
                let key = rng.pick(&["Ka", "Kd", "Ks"]);
                let n = rng.below(5);
                let mut l = key.to_string();
                if rng.one_in(8) {
                    l.push_str(rng.pick::<&str>(&[" spectral x.rfl", " xyz 1 1 1"]));
                }
                for _ in 0..n {
                    l.push(' ');
                    l.push_str(&number(rng));
                }
                l
            }
            4 => format!("Ns {}", number(rng)),
            5 => format!("illum {}", rng.pick(&["2", "3", "5", "7", "-1", "4294967296", "x", ""])),
            6 | 7 => {
                let mut l = rng.pick(&["map_Kd", "map_kd", "map_KD"]).to_string();
                for _ in 0..rng.below(3) {
                    l.push(' ');
                    l.push_str(rng.pick::<&str>(&[
                        "-s 1 1 1",
                        "-o 0.5",
                        "-bm 2",
                        "-clamp on",
                        "-imfchan r",
                        "-type sphere",
                        "-mm 0 1",
                        "-",
                        "-x",
                    ]));
                }
                l.push(' ');
                l.push_str(rng.pick::<&str>(&[
                    "t.ppm",
                    "sub/t b.ppm",
                    "/etc/passwd",
                    "../t.ppm",
                    "missing.png",
                    "sub\\t b.ppm",
                    "C:\\art\\t.ppm",
                    "",
                    "m/t.ppm",
                ]));
                l
            }
            8 => rng.pick(&["d 0.5", "Tr 1", "Ni 1.5", "# x", "", "bump b.png", "map_Ka t.ppm"]).to_string(),
            _ => {
                let n = rng.below(10);
                String::from_utf8_lossy(&rng.bytes(n)).into_owned()
            }
        };
        s.push_str(&line);
        s.push('\n');
    }
    s
}

pub(super) fn mtl_seeds() -> Seeds {
    let texts = [
        MTL_OK,
        "# lib\nnewmtl red\nKa 1 1 1\nKd 0.5\nKs 0 0 0\nNs 10\nillum 7\nnewmtl tex\nmap_Kd -s 1 1 1 -o 0 0 0 sub/t b.ppm\n",
        "newmtl m0\nKd 1 2 3 4\nmap_Kd -clamp on -bm 0.3 -imfchan r sub\\t b.ppm\nnewmtl mirror\nillum 5\n",
    ];
    Seeds(texts.iter().map(|t| t.as_bytes().to_vec()).collect())
}

pub(super) fn gen_mtl(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
    gen_text(rng, seeds, near_valid_mtl)
}

fn toml_value(rng: &mut Rng) -> String {
    match rng.below(10) {
        0 => number(rng),
        1 => format!("[{}, {}, {}]", number(rng), number(rng), number(rng)),
        2 => format!("[{}, {}]", number(rng), number(rng)),
        3 => rng
            .pick(&[
                "\"64x48\"",
                "\"x\"",
                "\"\"",
                "'a.obj'",
                "\"a.obj\"",
                "\"/etc/passwd\"",
                "\"../a.obj\"",
                "\"a.ply\"",
            ])
            .to_string(),
        4 => format!("{{ eye = [{}, 0, 5], look_at = [0, 0, 0] }}", number(rng)),
        5 => "[".repeat(1 + rng.below(200)) + &"]".repeat(rng.below(201)),
        6 => rng
            .pick(&["true", "1979-05-27T07:32:00Z", "nan", "+inf", "0x1f", "1_000", "\"\\u0000\"", "[[1], [2]]"])
            .to_string(),
        _ => format!("{}", rng.below(3000)),
    }
}

fn near_valid_manifest(rng: &mut Rng) -> String {
    let mut s = String::new();
    for _ in 0..1 + rng.below(4) {
        s.push_str(rng.pick::<&str>(&["[[scene]]\n", "[[scene]]\n", "[scene]\n", "[[scene.lights]]\n", "[[x]]\n", ""]));
        let name = *rng.pick(&["a", "b", "zzz", "cornell", ""]);
        if !rng.one_in(6) {
            s.push_str(&format!("name = \"{name}\"\n"));
        }
        if !rng.one_in(6) {
            s.push_str(rng.pick::<&str>(&[
                "file = \"a.obj\"\n",
                "file = \"a.obj\"\n",
                "file = \"missing.obj\"\n",
                "file = \"../a.obj\"\n",
                "file = \"a.ply\"\n",
                "file = 3\n",
            ]));
        }
        for _ in 0..rng.below(5) {
            let key = rng.pick(&[
                "resolution",
                "width",
                "height",
                "triangles",
                "vertices",
                "bounds_min",
                "bounds_max",
                "source",
                "notes",
                "unknown",
            ]);
            s.push_str(&format!("{key} = {}\n", toml_value(rng)));
        }
        if rng.one_in(2) {
            let fields = [
                format!("eye = [{}, {}, {}]", number(rng), number(rng), number(rng)),
                format!("look_at = [{}, 0, 0]", number(rng)),
                format!("up = [0, {}, 0]", number(rng)),
                format!("fov_y_deg = {}", number(rng)),
            ];
            s.push_str("[scene.camera]\n");
            for f in fields.iter().filter(|_| !rng.one_in(5)) {
                s.push_str(f);
                s.push('\n');
            }
        }
        for _ in 0..rng.below(3) {
            let intensity = if rng.one_in(2) {
                number(rng)
            } else {
                format!("[{}, {}, {}]", number(rng), number(rng), number(rng))
            };
            s.push_str(&format!("[[scene.lights]]\nposition = [{}, 1, 1]\nintensity = {intensity}\n", number(rng)));
        }
    }
    s
}

pub(super) fn manifest_seeds() -> Seeds {
    let texts = [
        "[[scene]]\nname = \"a\"\nfile = \"a.obj\"\nresolution = [64, 48]\n[scene.camera]\neye = [0.5, 0.5, 3]\n\
look_at = [0.5, 0.5, 0]\nfov_y_deg = 40\n[[scene.lights]]\nposition = [0, 2, 2]\nintensity = 1.5\n",
        "[[scene]]\nname = \"b\"\nfile = \"a.obj\"\nresolution = \"64x48\"\ntriangles = 4\nbounds_min = [0, 0, 0]\n\
bounds_max = [1, 1, 0]\nsource = \"x\"\nlicense = \"y\"\nnotes = \"z\"\n[[scene.lights]]\nposition = [0, 2, 2]\n\
intensity = [1, 0.5, 0.25]\n[[scene]]\nname = \"zzz\"\nfile = \"a.obj\"\n[scene.camera]\neye = [0, 0, 0]\nlook_at = [0, 0, 0]\n",
    ];
    Seeds(texts.iter().map(|t| t.as_bytes().to_vec()).collect())
}

pub(super) fn gen_manifest(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
    gen_text(rng, seeds, near_valid_manifest)
}

/// Small valid images of every format the loader reads, several pixel types.
pub(super) fn texture_seeds() -> Seeds {
    use image::{DynamicImage, ImageFormat};
    let mut out = Vec::new();
    let rgb = image::RgbImage::from_fn(5, 3, |x, y| image::Rgb([x as u8 * 40, y as u8 * 80, 128]));
    let images = [
        DynamicImage::ImageRgb8(rgb.clone()),
        DynamicImage::ImageRgba8(DynamicImage::ImageRgb8(rgb.clone()).to_rgba8()),
        DynamicImage::ImageLuma8(DynamicImage::ImageRgb8(rgb.clone()).to_luma8()),
        DynamicImage::ImageRgb16(DynamicImage::ImageRgb8(rgb).to_rgb16()),
    ];
    for img in &images {
        for format in [ImageFormat::Png, ImageFormat::Jpeg, ImageFormat::Bmp, ImageFormat::Tga, ImageFormat::Pnm] {
            let mut buf = std::io::Cursor::new(Vec::new());
            // Not every format takes every pixel type; those that do are seeds.
            let img = if format == ImageFormat::Jpeg { DynamicImage::ImageRgb8(img.to_rgb8()) } else { img.clone() };
            if img.write_to(&mut buf, format).is_ok() {
                out.push(buf.into_inner());
            }
        }
    }
    out.push(PPM_OK.to_vec());
    out.push(b"P3\n2 1\n255\n255 0 0 0 255 0\n".to_vec());
    out.push(b"P2\n2 2\n15\n0 5 10 15\n".to_vec());
    out.push(b"P1\n2 2\n0 1 1 0\n".to_vec());
    Seeds(out)
}

/// CRC-32 as PNG chunks use it.
fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in data {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// Recomputes every PNG chunk's CRC, so a mutated PNG gets past the
/// checksums to the decoder proper.
fn fix_png_crcs(d: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= d.len() {
        let len = u32::from_be_bytes([d[at], d[at + 1], d[at + 2], d[at + 3]]) as usize;
        let Some(end) = (at + 8).checked_add(len).filter(|&e| e + 4 <= d.len()) else { return };
        let crc = crc32(&d[at + 4..end]);
        d[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

/// Sets the dimensions a header claims to numbers from small to absurd.
fn claim_size(rng: &mut Rng, d: &mut Vec<u8>) {
    let sizes = [0u32, 1, 5000, 8193, 16384, 16385, 65535, 0x7fff_ffff, 0xffff_ffff];
    let (w, h) = (*rng.pick(&sizes), *rng.pick(&sizes));
    if d.starts_with(b"\x89PNG") && d.len() >= 24 {
        d[16..20].copy_from_slice(&w.to_be_bytes());
        d[20..24].copy_from_slice(&h.to_be_bytes());
    } else if d.starts_with(b"BM") && d.len() >= 26 {
        d[18..22].copy_from_slice(&w.to_le_bytes());
        d[22..26].copy_from_slice(&(if rng.one_in(2) { h } else { h.wrapping_neg() }).to_le_bytes());
    } else if d.starts_with(b"P") && d.len() > 2 {
        let body_at = d.len().saturating_sub(12);
        let mut out = format!("{}\n{} {}\n255\n", String::from_utf8_lossy(&d[..2]), w, h).into_bytes();
        out.extend_from_slice(&d[body_at..]);
        *d = out;
    } else if d.starts_with(&[0xff, 0xd8]) {
        if let Some(i) = d.windows(2).position(|p| p == [0xff, 0xc0]) {
            if i + 9 <= d.len() {
                d[i + 5..i + 7].copy_from_slice(&(h as u16).to_be_bytes());
                d[i + 7..i + 9].copy_from_slice(&(w as u16).to_be_bytes());
            }
        }
    } else if d.len() >= 18 {
        d[12..14].copy_from_slice(&(w as u16).to_le_bytes());
        d[14..16].copy_from_slice(&(h as u16).to_le_bytes());
    }
}

pub(super) fn gen_texture(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
    let (a, b) = (seeds.pick(rng).to_vec(), seeds.pick(rng).to_vec());
    let mut d = match rng.below(4) {
        0 => {
            let mut d = a;
            claim_size(rng, &mut d);
            d
        }
        1 => a,
        _ => mutate(rng, &a, &b),
    };
    if d.starts_with(b"\x89PNG") && !rng.one_in(4) {
        fix_png_crcs(&mut d);
    }
    d
}
