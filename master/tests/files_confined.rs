//! The master serves only the files a scene uses, all under its root, and a
//! worker keeps nothing else: a real master and a real worker node over
//! loopback, with a scene that names files outside its folder.

use std::path::Path;
use std::time::Duration;

use rtrt_master::{CameraChoice, Config};
use rtrt_worker::node::{self, NodeConfig};
use tokio_util::sync::CancellationToken;

const TOKEN: &str = "test-token-0123456789";

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn files_outside_the_scene_root_are_never_uploaded() {
    let dir = tempfile::tempdir().unwrap();
    // A decodable image outside the scene's folder: it would be used, and
    // sent, if the loader followed the path.
    let secret = dir.path().join("private/secret.png");
    std::fs::create_dir_all(secret.parent().unwrap()).unwrap();
    image::RgbImage::from_pixel(3, 3, image::Rgb([1, 2, 3])).save(&secret).unwrap();
    let scene = dir.path().join("scene");
    std::fs::create_dir_all(&scene).unwrap();
    std::fs::write(
        scene.join("m.mtl"),
        format!(
            "newmtl a\nKd 0.8 0.2 0.2\nmap_Kd {}\nnewmtl b\nKd 0.2 0.8 0.2\nmap_Kd ../private/secret.png\n\
             newmtl c\nKd 0.5 0.5 0.5\nmap_Kd /etc/passwd\n",
            secret.display()
        ),
    )
    .unwrap();
    let obj = scene.join("m.obj");
    std::fs::write(
        &obj,
        "mtllib m.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n\
         usemtl a\nf 1/1 2/2 3/3\nusemtl b\nf 1/1 3/2 4/3\nusemtl c\nf 1 2 5\n",
    )
    .unwrap();

    let served = rtrt_master::scene::prepare(obj.to_str().unwrap()).unwrap();
    let sent: Vec<&str> = served.files.iter().map(|f| f.rel_path.as_str()).collect();
    assert_eq!(sent, ["m.obj", "m.mtl"], "only the files the scene uses, under its root");

    let mut cfg = Config::new(obj.to_str().unwrap(), TOKEN);
    (cfg.width, cfg.height, cfg.frames, cfg.camera) = (64, 64, Some(2), CameraChoice::Static);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let master = tokio::spawn(rtrt_master::run(cfg, listener, CancellationToken::new()));
    let cache = tempfile::tempdir().unwrap();
    let mut wc = NodeConfig::new(&addr, TOKEN);
    (wc.threads, wc.cache_dir, wc.retry_for) = (1, cache.path().to_path_buf(), Duration::from_secs(2));
    let worker = tokio::spawn(node::run(wc, CancellationToken::new()));
    let summary = tokio::time::timeout(Duration::from_secs(60), master).await.unwrap().unwrap().unwrap();
    assert_eq!(summary.frames, 2);
    assert_eq!(summary.stats["scene_uploads"], 1);
    tokio::time::timeout(Duration::from_secs(10), worker).await.unwrap().unwrap().unwrap();

    let secret_bytes = std::fs::read(&secret).unwrap();
    let passwd = std::fs::read("/etc/passwd").ok();
    let cached = files_under(cache.path());
    assert!(cached.iter().any(|p| p.ends_with("m.obj")), "{cached:?}");
    for p in cached {
        let bytes = std::fs::read(&p).unwrap();
        assert!(bytes != secret_bytes && Some(&bytes) != passwd.as_ref(), "{} holds an outside file", p.display());
    }
}
