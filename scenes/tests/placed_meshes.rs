//! Manifest entries made of several placed meshes: each copy is its own
//! geometry, transformed and with its own materials, and a bad placement is
//! an error for that entry alone.

use std::path::Path;

use glam::Vec3;
use rtrt_scenes::{load_scene, scene_files, LoadError};

fn write(dir: &Path, name: &str, text: &str) {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

/// A unit quad in the z = 0 plane (two triangles) with vertex normals +z and
/// a red material, and a one-triangle model with no MTL.
fn models(dir: &Path) {
    write(dir, "m/quad.mtl", "newmtl red\nKd 0.8 0.1 0.1\n");
    write(
        dir,
        "m/quad.obj",
        "mtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nusemtl red\nf 1//1 2//1 3//1 4//1\n",
    );
    write(dir, "tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
}

const CAMERA: &str = "camera = { eye = [0.5, 0.5, 5.0], look_at = [0.5, 0.5, 0.0] }";

/// A folder with the models and a manifest of `entries`; the manifest's path.
fn with_manifest(entries: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    models(dir.path());
    write(dir.path(), "scenes.toml", entries);
    let path = dir.path().join("scenes.toml").display().to_string();
    (dir, path)
}

#[test]
fn each_placed_copy_is_transformed_and_keeps_its_own_materials() {
    let (_dir, m) = with_manifest(&format!(
        r#"
[[scene]]
name = "composed"
{CAMERA}
meshes = [
  {{ file = "m/quad.obj" }},
  {{ file = "m/quad.obj", translate = [10.0, 0.0, 0.0], rotate = [0.0, 90.0, 0.0], scale = 2.0, material = {{ diffuse = [0.0, 0.0, 1.0], reflectivity = 0.5 }} }},
  {{ file = "tri.obj", scale = [1.0, 3.0, 1.0] }},
]
"#
    ));
    let s = load_scene(&format!("{m}:composed")).unwrap();
    let d = &s.desc;
    assert_eq!(d.triangles.len(), 2 + 2 + 1);
    assert_eq!(s.stats.triangles, 5);

    // The second quad: scaled by 2, turned about y (+x goes to -z), moved by +10 in x.
    let corners: Vec<Vec3> =
        d.triangles[2..4].iter().flat_map(|t| t.positions.map(|i| d.positions[i as usize])).collect();
    let (lo, hi) = corners.iter().fold((Vec3::MAX, Vec3::MIN), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    assert!((lo - Vec3::new(10.0, 0.0, -2.0)).abs().max_element() < 1e-5, "{lo}");
    assert!((hi - Vec3::new(10.0, 2.0, 0.0)).abs().max_element() < 1e-5, "{hi}");
    // Its normal turned with it, from +z to +x.
    let n = d.normals[d.triangles[2].normals[0] as usize].normalize();
    assert!((n - Vec3::X).length() < 1e-5, "{n}");
    // The third mesh is stretched along y.
    let top = d.triangles[4].positions.map(|i| d.positions[i as usize].y).into_iter().fold(0.0f32, f32::max);
    assert_eq!(top, 3.0);

    // The first copy keeps the file's red; the second is blue and a mirror.
    let mat = |t: usize| &d.materials[d.triangles[t].material as usize];
    assert_eq!(mat(0).diffuse, Vec3::new(0.8, 0.1, 0.1));
    assert_eq!(mat(0).reflectivity, 0.0);
    assert_eq!(mat(2).diffuse, Vec3::new(0.0, 0.0, 1.0));
    assert_eq!(mat(2).reflectivity, 0.5);

    // Each file is listed once, and the listing is what the load read.
    let names: Vec<String> = s.files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["scenes.toml", "quad.obj", "quad.mtl", "tri.obj"]);
    assert_eq!(scene_files(&format!("{m}:composed")).unwrap(), s.files);
}

#[test]
fn one_untransformed_mesh_is_the_same_scene_as_file() {
    let (_dir, m) = with_manifest(&format!(
        "[[scene]]\nname = \"a\"\nfile = \"m/quad.obj\"\n{CAMERA}\n\n\
             [[scene]]\nname = \"b\"\nmeshes = [ {{ file = \"m/quad.obj\" }} ]\n{CAMERA}\n"
    ));
    let (a, b) = (load_scene(&format!("{m}:a")).unwrap(), load_scene(&format!("{m}:b")).unwrap());
    assert_eq!(a.desc.positions, b.desc.positions);
    assert_eq!(a.desc.normals, b.desc.normals);
    assert_eq!(a.desc.triangles, b.desc.triangles);
    assert_eq!(a.desc.materials, b.desc.materials);
    assert_eq!(a.files, b.files);
}

#[test]
fn a_bad_placement_is_an_error_for_its_entry_only() {
    let cases = [
        ("flat", "meshes = [ { file = \"tri.obj\", scale = [1.0, 0.0, 1.0] } ]", "zero"),
        ("both", "file = \"tri.obj\"\nmeshes = [ { file = \"tri.obj\" } ]", "both"),
        ("none", "", "neither"),
        ("empty", "meshes = []", "empty"),
        ("mirror", "meshes = [ { file = \"tri.obj\", material = { reflectivity = 2.0 } } ]", "reflectivity"),
        ("missing", "meshes = [ { file = \"tri.obj\" }, { file = \"gone.obj\" } ]", "gone.obj"),
        ("ply", "meshes = [ { file = \"tri.ply\" } ]", "unsupported"),
    ];
    let mut text = format!(
        "[[scene]]\nname = \"good\"\nmeshes = [ {{ file = \"tri.obj\", translate = [1.0, 2.0, 3.0] }} ]\n{CAMERA}\n"
    );
    for (name, body, _) in cases {
        text.push_str(&format!("\n[[scene]]\nname = \"{name}\"\n{body}\n{CAMERA}\n"));
    }
    let (_dir, m) = with_manifest(&text);
    assert_eq!(load_scene(&format!("{m}:good")).unwrap().desc.triangles.len(), 1);
    for (name, _, why) in cases {
        let e = load_scene(&format!("{m}:{name}")).err().unwrap_or_else(|| panic!("{name} loaded"));
        let msg = e.to_string();
        assert!(msg.contains(why), "{name}: {msg}");
        assert!(!matches!(e, LoadError::SceneNotFound { .. }), "{name}: {msg}");
    }
}
