//! Loads read only regular files under the scene's root, and only the
//! files they use are listed; textures are decoded within limits.

use std::path::{Path, PathBuf};

use rtrt_scenes::{load_scene, load_scene_in, scene_files, LoadError, Manifest};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, text).unwrap();
    p
}

fn png(path: &Path, w: u32, h: u32) {
    image::RgbImage::from_pixel(w, h, image::Rgb([200, 100, 50])).save(path).unwrap();
}

const TRI: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n";

/// A model in `root/scene/` whose one material uses `map_Kd` with `texture`.
fn textured(root: &Path, texture: &str) -> PathBuf {
    write(root, "scene/m.mtl", &format!("newmtl a\nKd 1 1 1\nmap_Kd {texture}\n"));
    write(root, "scene/m.obj", &format!("mtllib m.mtl\n{TRI}usemtl a\nf 1/1 2/2 3/3\n"))
}

#[test]
fn a_texture_outside_the_root_is_skipped_and_not_listed() {
    let dir = tempfile::tempdir().unwrap();
    // The root is the model's folder, `scene/`; `outside/` is its sibling.
    std::fs::create_dir_all(dir.path().join("outside")).unwrap();
    let secret = dir.path().join("outside/secret.png");
    png(&secret, 4, 4);
    // By absolute path, by `..`, and the system file of the original finding.
    for written in [secret.display().to_string(), "../outside/secret.png".into(), "/etc/passwd".into()] {
        let obj = textured(dir.path(), &written);
        let s = load_scene(obj.to_str().unwrap()).unwrap();
        assert!(s.desc.textures.is_empty(), "{written}: the outside texture was decoded");
        assert_eq!(s.stats.missing_textures, 1, "{written}");
        let want = vec![obj.clone(), obj.with_extension("mtl")];
        assert_eq!(s.files, want, "{written}");
        assert_eq!(scene_files(obj.to_str().unwrap()).unwrap(), want, "{written}");
        assert_eq!(s.root.as_deref(), Some(obj.parent().unwrap()));
    }
}

#[test]
fn a_symlink_out_of_the_root_or_to_a_device_is_not_followed() {
    let outside = tempfile::tempdir().unwrap();
    let secret = outside.path().join("secret.png");
    png(&secret, 4, 4);
    let dir = tempfile::tempdir().unwrap();
    let obj = textured(dir.path(), "link.png");
    let link = dir.path().join("scene/link.png");
    for target in [secret.as_path(), Path::new("/dev/zero")] {
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(target, &link).unwrap();
        let s = load_scene(obj.to_str().unwrap()).unwrap();
        assert!(s.desc.textures.is_empty(), "{}", target.display());
        assert!(!s.files.contains(&link), "{}", target.display());
    }
    // A link that stays inside the root is fine.
    let _ = std::fs::remove_file(&link);
    png(&dir.path().join("scene/real.png"), 4, 4);
    std::os::unix::fs::symlink(dir.path().join("scene/real.png"), &link).unwrap();
    let s = load_scene(obj.to_str().unwrap()).unwrap();
    assert_eq!(s.desc.textures.len(), 1);
    assert!(s.files.contains(&link));
}

#[test]
fn a_pipe_is_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let obj = textured(dir.path(), "fifo.png");
    let fifo = dir.path().join("scene/fifo.png");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("skipping: mkfifo is not available");
        return;
    }
    let s = load_scene(obj.to_str().unwrap()).unwrap();
    assert!(s.desc.textures.is_empty() && s.stats.missing_textures == 1);
    assert!(!s.files.contains(&fifo));
    // The model itself as a pipe is an error naming it.
    let model = dir.path().join("scene/pipe.obj");
    std::process::Command::new("mkfifo").arg(&model).status().unwrap();
    let e = load_scene(model.to_str().unwrap()).err().unwrap();
    assert!(e.to_string().contains("pipe.obj") && e.to_string().contains("regular"), "{e}");
}

#[test]
fn a_model_or_material_library_outside_the_root_is_an_error_naming_it() {
    let outside = tempfile::tempdir().unwrap();
    let far_obj = write(outside.path(), "far.obj", &format!("{TRI}f 1 2 3\n"));
    let far_mtl = write(outside.path(), "far.mtl", "newmtl a\nKd 1 0 0\n");
    let dir = tempfile::tempdir().unwrap();
    for file in [far_obj.display().to_string(), "../far.obj".to_string()] {
        let toml = write(dir.path(), "scenes/scenes.toml", &format!("[[scene]]\nname = \"s\"\nfile = \"{file}\"\n"));
        std::fs::copy(&far_obj, dir.path().join("far.obj")).unwrap();
        let e = load_scene(&format!("{}:s", toml.display())).err().unwrap();
        assert!(matches!(e, LoadError::OutsideRoot { .. }), "{file}: {e}");
        assert!(e.to_string().contains("far.obj") && e.to_string().contains("outside"), "{e}");
        assert!(scene_files(&format!("{}:s", toml.display())).is_err());
    }
    let obj = write(dir.path(), "m/m.obj", &format!("mtllib {}\n{TRI}usemtl a\nf 1 2 3\n", far_mtl.display()));
    let e = load_scene(obj.to_str().unwrap()).err().unwrap();
    assert!(matches!(e, LoadError::OutsideRoot { .. }), "{e}");
    assert!(e.to_string().contains("far.mtl"), "{e}");
    assert!(scene_files(obj.to_str().unwrap()).is_err());
    // Confined to a narrower root, the model itself is outside.
    let inner = write(dir.path(), "m/sub/x.obj", &format!("{TRI}f 1 2 3\n"));
    let e = load_scene_in(inner.to_str().unwrap(), &dir.path().join("other")).err();
    assert!(e.is_some());
    std::fs::create_dir_all(dir.path().join("other")).unwrap();
    let e = load_scene_in(inner.to_str().unwrap(), &dir.path().join("other")).err().unwrap();
    assert!(matches!(e, LoadError::OutsideRoot { .. }), "{e}");
    assert!(load_scene_in(inner.to_str().unwrap(), dir.path()).is_ok());
}

#[test]
fn an_undecodable_texture_is_not_listed() {
    let dir = tempfile::tempdir().unwrap();
    let obj = textured(dir.path(), "junk.png");
    write(dir.path(), "scene/junk.png", "this is not a png");
    let s = load_scene(obj.to_str().unwrap()).unwrap();
    assert_eq!(s.stats.missing_textures, 1);
    let want = vec![obj.clone(), obj.with_extension("mtl")];
    assert_eq!(s.files, want);
    assert_eq!(scene_files(obj.to_str().unwrap()).unwrap(), want);
}

#[test]
fn a_huge_texture_is_refused_from_its_header() {
    let dir = tempfile::tempdir().unwrap();
    let obj = textured(dir.path(), "big.png");
    // 6000 x 6000 grey: a small file, 432 MB as linear texels.
    let big = image::GrayImage::new(6000, 6000);
    big.save(dir.path().join("scene/big.png")).unwrap();
    let before = std::time::Instant::now();
    let s = load_scene(obj.to_str().unwrap()).unwrap();
    assert!(s.desc.textures.is_empty() && s.stats.missing_textures == 1);
    assert!(!s.files.contains(&dir.path().join("scene/big.png")));
    assert!(before.elapsed().as_secs() < 20, "not decoded");
    // Within the limit it loads.
    image::GrayImage::new(64, 32).save(dir.path().join("scene/big.png")).unwrap();
    let s = load_scene(obj.to_str().unwrap()).unwrap();
    assert_eq!((s.desc.textures[0].width, s.desc.textures[0].height), (64, 32));
}

#[test]
fn each_manifest_entry_reports_its_own_error() {
    let text = "[[scene]]\nname = \"a\"\nfile = \"a.obj\"\n\
                camera = { eye = [0.0, 0.0, 1.0], look_at = [0.0, 0.0, 1.0] }\n\
                [[scene]]\nname = \"dark\"\nfile = \"a.obj\"\n\
                lights = [ { position = [0.0, 1.0, 0.0], intensity = [1.0, -2.0, 1.0] } ]\n\
                [[scene]]\nname = \"grey\"\nfile = \"a.obj\"\n\
                lights = [ { position = [0.0, 1.0, 0.0], intensity = -1.0 } ]\n\
                [[scene]]\nname = \"ok\"\nfile = \"a.obj\"\n";
    let m = Manifest::parse(text, "d").unwrap();
    let e = m.get("zzz").err().unwrap();
    assert!(matches!(e, LoadError::SceneNotFound { .. }), "{e}");
    assert!(e.to_string().contains("zzz") && !e.to_string().contains("camera"), "{e}");
    let e = m.get("a").err().unwrap().to_string();
    assert!(e.contains("scene `a`") && e.contains("same point"), "{e}");
    for name in ["dark", "grey"] {
        let e = m.get(name).err().unwrap().to_string();
        assert!(e.contains(&format!("scene `{name}`")) && e.contains("negative intensity"), "{e}");
    }
    assert!(m.get("ok").is_ok());
}
