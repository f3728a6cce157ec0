//! Mip-mapping as a user sees it: a checkerboard floor receding to the
//! horizon keeps its squares near the camera and turns smoothly grey far
//! away, where a pixel covers many squares, instead of breaking into noise.

use glam::{Vec2, Vec3};
use rtrt_core::{
    render_image, Camera, CameraDesc, Material, PointLight, PreparedScene, RenderSettings, SceneDesc, Texture,
    TriangleDesc,
};

/// A floor 400 units deep, textured with a 64x64 checker of single texels
/// repeated 100 times each way, lit from above.
fn checker_floor() -> SceneDesc {
    let texels = (0..64 * 64).map(|i| [((i % 64 + i / 64) % 2) as f32; 3]).collect();
    let (x, z) = (200.0, 400.0);
    let mut tri = TriangleDesc::new([0, 1, 2], 0);
    tri.texcoords = [0, 1, 2];
    let mut tri2 = TriangleDesc::new([0, 2, 3], 0);
    tri2.texcoords = [0, 2, 3];
    SceneDesc {
        name: "checker floor".into(),
        positions: vec![Vec3::new(-x, 0.0, 0.0), Vec3::new(x, 0.0, 0.0), Vec3::new(x, 0.0, -z), Vec3::new(-x, 0.0, -z)],
        texcoords: vec![Vec2::new(0.0, 0.0), Vec2::new(100.0, 0.0), Vec2::new(100.0, 100.0), Vec2::new(0.0, 100.0)],
        triangles: vec![tri, tri2],
        materials: vec![Material { diffuse_texture: Some(0), diffuse: Vec3::ONE, ..Material::default() }],
        textures: vec![Texture { name: "checker".into(), width: 64, height: 64, texels }],
        lights: vec![PointLight { position: Vec3::new(0.0, 1e4, -100.0), intensity: Vec3::splat(1e8) }],
        camera: Some(CameraDesc {
            eye: Vec3::new(0.0, 2.0, 0.0),
            look_at: Vec3::new(0.0, 1.0, -20.0),
            up: Vec3::Y,
            fov_y_deg: 50.0,
        }),
        ..SceneDesc::default()
    }
}

/// Mean absolute difference between horizontal neighbours in rows `rows`, in 8-bit codes.
fn roughness(px: &[[u8; 3]], w: usize, rows: std::ops::Range<usize>) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    for y in rows {
        for x in 1..w {
            sum += (px[y * w + x][0] as f64 - px[y * w + x - 1][0] as f64).abs();
            n += 1;
        }
    }
    sum / n as f64
}

#[test]
fn a_receding_checker_floor_turns_grey_far_away_instead_of_into_noise() {
    let desc = checker_floor();
    let cam = desc.camera.unwrap();
    let scene = PreparedScene::build(desc).unwrap();
    let (w, h) = (128u32, 128u32);
    let settings = RenderSettings { width: w, height: h, ..Default::default() };
    let camera = Camera::new(&cam, w, h).unwrap();
    let px = render_image(&scene, &camera, &settings, 1);
    // Find the horizon: the first row from the top that shows floor, not background.
    let bg = px[0];
    let horizon = (0..h as usize).find(|&y| px[y * w as usize + w as usize / 2] != bg).unwrap();
    let far = horizon + 2..horizon + 12;
    let near = h as usize - 10..h as usize;
    let (far_rough, near_rough) = (roughness(&px, w as usize, far.clone()), roughness(&px, w as usize, near.clone()));
    // Near the camera a square spans several pixels: edges between them remain.
    assert!(near_rough > 5.0, "near rows lost the checker: {near_rough:.1}");
    // Far away each pixel covers dozens of texels: the mip levels average
    // them to grey, where sampling the full-size texture gives each pixel
    // whichever of black or white its centre lands on.
    assert!(far_rough < 3.0, "far rows are noisy ({far_rough:.1} codes between neighbours, horizon at row {horizon})");
    let far_mean =
        far.flat_map(|y| (0..w as usize).map(move |x| (y, x))).map(|(y, x)| px[y * w as usize + x][0] as f64);
    let far_mean = far_mean.sum::<f64>() / (10.0 * w as f64);
    let near_max =
        near.flat_map(|y| (0..w as usize).map(move |x| (y, x))).map(|(y, x)| px[y * w as usize + x][0]).max();
    assert!(far_mean > 40.0 && (far_mean as u8) < near_max.unwrap(), "far rows are {far_mean:.0}, not grey");
}
