//! `rtrt-worker render --tree-cache`: the second render reads the built
//! scene, bad files are rebuilt, and every way gives the same pixels.

use rtrt_tests::{bin, shared_manifest, temp_dir};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Renders `scene` into `out` with `cache` args; returns the "tree cache" line.
fn render(scene: &str, out: &Path, cache: &[&str]) -> String {
    let o = Command::new(bin("rtrt-worker"))
        .args(["render", "--scene", scene, "--width", "72", "--height", "56", "--spp", "2"])
        .arg("--out")
        .arg(out)
        .args(cache)
        .output()
        .expect("rtrt-worker runs");
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "render failed: {}{stdout}", String::from_utf8_lossy(&o.stderr));
    stdout.lines().find(|l| l.starts_with("tree cache")).unwrap_or("").to_string()
}

fn pixels(p: &Path) -> Vec<u8> {
    image::open(p).expect("an image was written").to_rgb8().into_raw()
}

fn tree_files(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    rd.map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "tree")).collect()
}

fn check_scene(tag: &str, scene: &str) {
    let dir = temp_dir(tag);
    let trees = dir.join("trees");
    let cache = ["--tree-cache", trees.to_str().unwrap()];
    let fresh = dir.join("fresh.png");
    assert_eq!(render(scene, &fresh, &["--no-tree-cache"]), "", "no cache, no cache line");
    assert!(tree_files(&trees).is_empty());
    let want = pixels(&fresh);

    let first = dir.join("first.png");
    let note = render(scene, &first, &cache);
    assert!(note.contains("saved"), "{note}");
    assert_eq!(pixels(&first), want, "a build that is saved renders as a fresh one");
    let files = tree_files(&trees);
    assert_eq!(files.len(), 1, "one file per scene: {files:?}");

    let second = dir.join("second.png");
    let note = render(scene, &second, &cache);
    assert!(note.contains("read") && !note.contains("saved"), "the second start uses the cache: {note}");
    assert_eq!(pixels(&second), want, "a scene from the cache renders bit for bit as a fresh build");

    // A flipped byte, a truncation, garbage: rebuilt (and saved again), same pixels.
    let bytes = std::fs::read(&files[0]).unwrap();
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x10;
    for (what, bad) in
        [("flipped", flipped), ("truncated", bytes[..bytes.len() * 2 / 3].to_vec()), ("garbage", vec![7; 999])]
    {
        std::fs::write(&files[0], &bad).unwrap();
        let out = dir.join(format!("{what}.png"));
        let note = render(scene, &out, &cache);
        assert!(note.contains("not used") && note.contains("saved"), "{what}: {note}");
        assert_eq!(pixels(&out), want, "{what}: the rebuilt scene renders as a fresh one");
        assert!(render(scene, &out, &cache).contains("read"), "{what}: the rewritten file is used again");
    }
}

#[test]
fn a_cached_builtin_renders_as_a_fresh_build_and_bad_files_are_rebuilt() {
    check_scene("tree-default", "builtin:default");
}

#[test]
fn a_cached_textured_manifest_scene_renders_as_a_fresh_build() {
    let Some(manifest) = shared_manifest() else {
        eprintln!("skipped: ../shared/scenes is absent");
        return;
    };
    check_scene("tree-faerie", &format!("{}:faerie", manifest.display()));
}

#[test]
fn a_tree_cache_that_cannot_be_written_costs_only_a_line() {
    let dir = temp_dir("tree-blocked");
    let blocker = dir.join("not-a-folder");
    std::fs::write(&blocker, b"x").unwrap();
    let (a, b) = (dir.join("a.png"), dir.join("b.png"));
    let note = render("builtin:cornell", &a, &["--tree-cache", blocker.join("trees").to_str().unwrap()]);
    assert!(note.contains("cannot write the tree cache"), "{note}");
    render("builtin:cornell", &b, &["--no-tree-cache"]);
    assert_eq!(pixels(&a), pixels(&b));
}
