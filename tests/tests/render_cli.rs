//! `rtrt-worker render` and `bench` through the real binary.

use rtrt_tests::{bin, shared_manifest, temp_dir};
use std::process::Command;

fn render(args: &[&str]) -> std::process::Output {
    let out = Command::new(bin("rtrt-worker")).arg("render").args(args).output().expect("rtrt-worker runs");
    assert!(out.status.success(), "render failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn load_rgb(p: &std::path::Path) -> image::RgbImage {
    image::open(p).expect("a PNG was written").to_rgb8()
}

#[test]
fn default_scene_renders_a_nontrivial_image_with_aovs() {
    let dir = temp_dir("default");
    let png = dir.join("frame.png");
    let out = render(&[
        "--width",
        "96",
        "--height",
        "64",
        "--out",
        png.to_str().unwrap(),
        "--aov-dir",
        dir.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("kd-tree") && text.contains("Mrays/s"), "statistics printed: {text}");
    let img = load_rgb(&png);
    assert_eq!(img.dimensions(), (96, 64));
    let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 50, "a shaded scene has many colours, got {}", colours.len());
    let (w, h, c, depth) = rtrt_worker_pfm(&dir.join("depth.pfm"));
    assert_eq!((w, h, c), (96, 64, 1));
    assert!(depth.iter().any(|d| d.is_finite() && *d > 0.0), "some rays hit");
    let (_, _, c, normals) = rtrt_worker_pfm(&dir.join("normal.pfm"));
    assert_eq!(c, 3);
    assert!(normals.chunks(3).any(|n| (n[0] * n[0] + n[1] * n[1] + n[2] * n[2] - 1.0).abs() < 1e-3));
}

/// Minimal PFM reader (the format is three text lines and floats, bottom row first).
fn rtrt_worker_pfm(p: &std::path::Path) -> (u32, u32, usize, Vec<f32>) {
    let b = std::fs::read(p).expect("PFM written");
    let mut nl = b.iter().enumerate().filter(|(_, c)| **c == b'\n').map(|(i, _)| i);
    let (_, _, e3) = (nl.next().unwrap(), nl.next().unwrap(), nl.next().unwrap());
    let head = std::str::from_utf8(&b[..e3]).unwrap();
    let mut it = head.split_whitespace();
    let c = if it.next() == Some("PF") { 3 } else { 1 };
    let w: u32 = it.next().unwrap().parse().unwrap();
    let h: u32 = it.next().unwrap().parse().unwrap();
    assert_eq!(it.next(), Some("-1.0"), "little-endian scale");
    let vals: Vec<f32> = b[e3 + 1..].chunks(4).map(|q| f32::from_le_bytes([q[0], q[1], q[2], q[3]])).collect();
    assert_eq!(vals.len(), (w * h) as usize * c);
    (w, h, c, vals)
}

#[test]
fn thread_count_does_not_change_the_pixels() {
    let dir = temp_dir("threads");
    let (a, b) = (dir.join("a.png"), dir.join("b.png"));
    render(&[
        "--scene",
        "builtin:cornell",
        "--width",
        "80",
        "--height",
        "80",
        "--threads",
        "1",
        "--tile-size",
        "7",
        "--out",
        a.to_str().unwrap(),
    ]);
    render(&[
        "--scene",
        "builtin:cornell",
        "--width",
        "80",
        "--height",
        "80",
        "--threads",
        "2",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert_eq!(load_rgb(&a), load_rgb(&b));
}

#[test]
fn a_missing_scene_is_a_clear_error_not_a_panic() {
    let dir = temp_dir("missing");
    let png = dir.join("frame.png");
    let out = Command::new(bin("rtrt-worker"))
        .args(["render", "--scene", "no/such/file.obj", "--out"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no/such/file.obj"), "names the file: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!png.exists(), "no image for a scene that failed to load");
}

#[test]
fn bench_json_has_the_documented_fields() {
    let out = Command::new(bin("rtrt-worker"))
        .args([
            "bench",
            "--scene",
            "builtin:cornell",
            "--width",
            "64",
            "--height",
            "64",
            "--runs",
            "1",
            "--min-time",
            "0",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for k in ["scene", "triangles", "width", "height", "build_ms", "tree", "modes"] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    let m = &v["modes"][0];
    for k in ["mode", "threads", "primary_mrays_per_s", "us_per_primary_ray_shaded"] {
        assert!(m.get(k).is_some(), "missing modes[].{k}");
    }
    assert!(m["primary_mrays_per_s"].as_f64().unwrap() > 0.0);
}

/// FNV-1a 64 over `bytes`: the pixel hash the bench reports.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

#[test]
fn bench_spp_times_accumulated_images_with_the_pixels_of_render_spp() {
    let dir = temp_dir("bench-spp");
    let png = dir.join("spp4.png");
    let size = ["--scene", "builtin:cornell", "--width", "48", "--height", "40"];
    render(&[&size[..], &["--spp", "4", "--out", png.to_str().unwrap()]].concat());
    let rendered = format!("{:016x}", fnv1a64(load_rgb(&png).as_raw()));
    render(&[&size[..], &["--out", dir.join("spp1.png").to_str().unwrap()]].concat());
    let single = format!("{:016x}", fnv1a64(load_rgb(&dir.join("spp1.png")).as_raw()));
    assert_ne!(rendered, single, "four samples differ from one on the box's edges");

    let out = Command::new(bin("rtrt-worker"))
        .arg("bench")
        .args(size)
        .args(["--threads", "1,2", "--runs", "1", "--min-time", "0", "--no-1024", "--no-specialisations"])
        .args(["--spp", "4", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["spp"], 4);
    assert_eq!(v["spp_pixels_hash"].as_str(), Some(rendered.as_str()), "the bench's image is render's");
    let modes = v["modes"].as_array().unwrap();
    assert!(modes.len() >= 2, "every mode at two thread counts");
    for m in modes {
        let (image, sample) = (m["ms_per_spp_image"].as_f64().unwrap(), m["ms_per_sample"].as_f64().unwrap());
        assert!(image > 0.0 && (sample * 4.0 - image).abs() < 1e-9 * image.max(1.0), "{m}");
        assert!(m["spp_runs"].as_u64().unwrap() >= 1);
    }

    let table = Command::new(bin("rtrt-worker"))
        .arg("bench")
        .args(size)
        .args(["--threads", "1", "--modes", "single", "--runs", "1", "--min-time", "0", "--no-1024"])
        .args(["--no-specialisations", "--spp", "2"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(table.status.success() && text.contains("accumulated samples (2 spp"), "{text}");
    let zero = Command::new(bin("rtrt-worker")).args(["bench", "--spp", "0"]).args(size).output().unwrap();
    assert!(!zero.status.success());
    assert!(String::from_utf8_lossy(&zero.stderr).contains("--spp must be at least 1"));
}

#[test]
fn a_shared_manifest_scene_renders() {
    let Some(manifest) = shared_manifest() else {
        eprintln!("skipped: ../shared/scenes is absent");
        return;
    };
    let dir = temp_dir("conference");
    let png = dir.join("c.png");
    let spec = format!("{}:cornell", manifest.display());
    render(&["--scene", &spec, "--width", "64", "--height", "64", "--out", png.to_str().unwrap()]);
    let img = load_rgb(&png);
    assert!(img.pixels().filter(|p| p.0 != [0, 0, 0]).count() > 1000, "the Cornell box fills the view");
}

/// A big scene's build shows a bar on a terminal (run under `script`, which
/// gives the command a pseudo-terminal) and nothing when stderr is a pipe.
#[test]
fn the_build_shows_a_bar_on_a_terminal_only() {
    let have_script = Command::new("script").arg("--version").output().is_ok_and(|o| o.status.success());
    if !have_script {
        eprintln!("SKIPPED: no `script` command to give render a terminal");
        return;
    }
    let dir = temp_dir("build_bar");
    let (png, typescript) = (dir.join("t.png"), dir.join("typescript"));
    let cmd = format!(
        "{} render --scene builtin:terrain:400000 --no-tree-cache --width 16 --height 16 --out {}",
        bin("rtrt-worker").display(),
        png.display()
    );
    let out = Command::new("script").args(["-q", "-e", "-c", &cmd]).arg(&typescript).output().expect("script runs");
    assert!(out.status.success(), "render under a terminal failed: {}", String::from_utf8_lossy(&out.stderr));
    let shown = String::from_utf8_lossy(&std::fs::read(&typescript).unwrap()).into_owned();
    assert!(shown.contains("building the kd-tree"), "no bar on the terminal: {shown}");

    let piped = render(&[
        "--scene",
        "builtin:terrain:400000",
        "--width",
        "16",
        "--height",
        "16",
        "--out",
        png.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&piped.stderr);
    assert!(!stderr.contains("building the kd-tree"), "a bar in a pipe: {stderr}");
}
