//! Times the kd-tree build on a synthetic height field: `cargo run --release -p rtrt-core --example terrain_build -- 1000000`.
use glam::Vec3;
use rtrt_core::{Material, PreparedScene, SceneDesc, TriangleDesc};

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let k = ((n as f64 / 2.0).sqrt()).ceil() as u32;
    let mut d = SceneDesc { materials: vec![Material::default()], ..Default::default() };
    for j in 0..=k {
        for i in 0..=k {
            let (x, z) = (i as f32 / k as f32, j as f32 / k as f32);
            let h = 0.1 * ((x * 17.0).sin() * (z * 13.0).cos() + 0.3 * (x * 71.0 + z * 53.0).sin());
            d.positions.push(Vec3::new(x, h, z));
        }
    }
    for j in 0..k {
        for i in 0..k {
            let a = j * (k + 1) + i;
            d.triangles.push(TriangleDesc::new([a, a + 1, a + k + 1], 0));
            d.triangles.push(TriangleDesc::new([a + 1, a + k + 2, a + k + 1], 0));
        }
    }
    let t = std::time::Instant::now();
    let s = PreparedScene::build(d).unwrap();
    println!(
        "{} tris: total {:.0} ms, tree {:?}",
        s.stats().triangles,
        t.elapsed().as_secs_f64() * 1e3,
        s.stats().tree
    );
}
