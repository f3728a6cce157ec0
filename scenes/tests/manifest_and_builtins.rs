//! Manifests (including the shared real scenes when present), specs and the
//! builtin scenes.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

use rtrt_scenes::{load_scene, scene_files, spec_is_builtin, Builtin, LoadError, Manifest, Spec};

/// The shared real-scene folder, if this checkout has it.
fn shared_scenes() -> Option<PathBuf> {
    let dir = std::env::var_os("RTRT_SHARED_SCENES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/scenes")));
    if dir.join("scenes.toml").is_file() {
        Some(dir)
    } else {
        eprintln!("skipping: no shared scenes at {} (set RTRT_SHARED_SCENES)", dir.display());
        None
    }
}

#[test]
fn shared_manifest_parses_and_lists_every_scene() {
    let Some(dir) = shared_scenes() else { return };
    let m = Manifest::load(dir.join("scenes.toml")).unwrap();
    let names = m.names();
    for want in ["cornell", "teapot", "bunny", "sponza", "conference", "faerie", "dragon", "hawaii"] {
        assert!(names.iter().any(|n| n == want), "{want} missing from {names:?}");
    }
    let c = m.find("cornell").unwrap();
    assert!(c.meshes[0].file.ends_with("cornell/cornell_box.obj"));
    assert_eq!(c.triangles, Some(36));
    assert!(c.camera.is_some() && !c.lights.is_empty());
    for e in m.entries() {
        assert!(e.meshes[0].file.is_file(), "{} missing", e.meshes[0].file.display());
    }
}

#[test]
fn shared_cornell_loads_through_the_manifest() {
    let Some(dir) = shared_scenes() else { return };
    let toml = dir.join("scenes.toml");
    let spec = format!("{}:cornell", toml.display());
    let s = load_scene(&spec).unwrap();
    assert_eq!(s.desc.triangles.len(), 36);
    assert_eq!(s.stats.polygons_triangulated, 18);
    assert_eq!(s.desc.name, "cornell");
    let m = Manifest::load(&toml).unwrap();
    let e = m.find("cornell").unwrap();
    assert_eq!(s.desc.camera, e.camera);
    assert_eq!(s.desc.lights, e.lights);
    assert!(s.desc.materials.iter().any(|m| m.name == "light"));
    assert!(s.desc.validate().is_ok());
    let (lo, hi) = s.desc.bounds();
    assert_eq!(lo, glam::Vec3::ZERO);
    assert!((hi - glam::Vec3::new(556.0, 548.8, 559.2)).length() < 1e-3);
    assert_eq!(s.files[0], toml);
    assert_eq!(s.files.len(), 3, "{:?}", s.files);
    assert_eq!(scene_files(&spec).unwrap(), s.files);
}

#[test]
fn shared_faerie_loads_with_its_texture() {
    let Some(dir) = shared_scenes() else { return };
    let spec = format!("{}:faerie", dir.join("scenes.toml").display());
    let s = load_scene(&spec).unwrap();
    let d = &s.desc;
    assert_eq!(d.triangles.len(), 654);
    assert_eq!(d.textures.len(), 1);
    assert_eq!((d.textures[0].width, d.textures[0].height), (220, 193));
    assert_eq!(s.stats.missing_textures, 0);
    assert!(d.triangles.iter().all(|t| t.has_texcoords()));
    assert!(d.materials.iter().any(|m| m.diffuse_texture == Some(0)));
    assert!(s.files.iter().any(|f| f.ends_with("faerie.png")));
    assert_eq!(scene_files(&spec).unwrap(), s.files);
}

#[test]
fn shared_teapot_loads_as_plain_obj_with_an_auto_camera() {
    let Some(dir) = shared_scenes() else { return };
    let s = load_scene(dir.join("teapot/teapot.obj").to_str().unwrap()).unwrap();
    assert_eq!(s.desc.triangles.len(), 6320);
    let c = s.desc.camera.unwrap();
    assert_eq!(c.fov_y_deg, 45.0);
    let (lo, hi) = s.desc.bounds();
    let centre = (lo + hi) / 2.0;
    assert!((c.look_at - centre).length() < 1e-4);
    // Irradiance about 1 at the centre from the one automatic light.
    let l = s.desc.lights[0];
    let e = l.intensity.x / (l.position - centre).length_squared();
    assert!((e - 1.0).abs() < 1e-3, "{e}");
    assert!(l.position.y > c.eye.y);
}

const SMALL: &str = r#"
# a comment
[meta]
whatever = 1

[[scene]]
name = "a"
file = "sub/a.obj"
triangles = 2
unknown_field = { deep = [1, 2, 3] }
resolution = [640, 480]
camera = { eye = [0.0, 0.0, 5.0], look_at = [0.0, 0.0, 0.0], up = [0.0, 1.0, 0.0], fov_y_deg = 30.0 }
lights = [ { position = [1.0, 2.0, 3.0], intensity = [4.0, 5.0, 6.0] }, { position = [0.0, 9.0, 0.0], intensity = 7.0 } ]

[[scene]]
name = "b"
file = "b.ply"
width = 320
height = 200
"#;

#[test]
fn manifest_parsing_keeps_known_fields_and_ignores_unknown_ones() {
    let m = Manifest::parse(SMALL, "/base").unwrap();
    assert_eq!(m.names(), vec!["a", "b"]);
    let a = m.find("a").unwrap();
    assert_eq!(a.meshes[0].file, PathBuf::from("/base/sub/a.obj"));
    assert_eq!(a.triangles, Some(2));
    assert_eq!(a.resolution, Some((640, 480)));
    assert_eq!(a.camera.unwrap().fov_y_deg, 30.0);
    assert_eq!(a.lights.len(), 2);
    assert_eq!(a.lights[1].intensity, glam::Vec3::splat(7.0));
    let b = m.find("b").unwrap();
    assert_eq!(b.resolution, Some((320, 200)));
    assert!(b.camera.is_none() && b.lights.is_empty());
    assert!(m.find("c").is_none());
}

#[test]
fn manifest_errors_name_the_file_and_line_or_the_choices() {
    let e = Manifest::parse("[[scene]]\nname = \"a\"\nfile = \n", "d").err().unwrap();
    let msg = e.to_string();
    assert!(matches!(e, LoadError::ManifestParse { .. }));
    assert!(msg.contains("scenes.toml") && msg.contains("line 3"), "{msg}");
    // An entry without a model is an error for that entry, when it is asked for.
    let e = Manifest::parse("[[scene]]\nname = \"a\"\n", "d").unwrap().get("a").err().unwrap();
    assert!(e.to_string().contains("file"), "{e}");

    for (camera, why) in [
        ("eye = [0.0, 0.0, 1.0], look_at = [0.0, 0.0, 1.0]", "same point"),
        ("eye = [0.0, 0.0, 1.0], look_at = [0.0, 0.0, 0.0], fov_y_deg = 180.0", "fov_y_deg"),
        ("eye = [0.0, nan, 1.0], look_at = [0.0, 0.0, 0.0]", "NaN"),
        ("eye = [0.0, 5.0, 0.0], look_at = [0.0, 0.0, 0.0], up = [0.0, 1.0, 0.0]", "parallel"),
    ] {
        let text = format!("[[scene]]\nname = \"s\"\nfile = \"s.obj\"\ncamera = {{ {camera} }}\n");
        let e = Manifest::parse(&text, "d").unwrap().get("s").err().unwrap().to_string();
        assert!(e.contains("scene `s`") && e.contains(why), "{e}");
    }

    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("scenes.toml");
    std::fs::write(&toml, SMALL).unwrap();
    let e = load_scene(&format!("{}:nope", toml.display())).err().unwrap();
    let msg = e.to_string();
    assert!(matches!(e, LoadError::SceneNotFound { .. }));
    assert!(msg.contains("nope") && msg.contains("a, b") && msg.contains("scenes.toml"), "{msg}");
    let e = load_scene(&format!("{}:b", toml.display())).err().unwrap();
    assert!(matches!(e, LoadError::Unsupported { .. }), "{e}");
    assert!(e.to_string().contains("b.ply"), "{e}");
    let e = load_scene(&format!("{}:a", toml.display())).err().unwrap();
    assert!(matches!(e, LoadError::Io { .. }) && e.to_string().contains("a.obj"), "{e}");
    let e = load_scene(&format!("{}:a", dir.path().join("none.toml").display())).err().unwrap();
    assert!(e.to_string().contains("none.toml"), "{e}");
}

#[test]
fn specs_parse_and_bad_ones_are_errors() {
    assert_eq!(Spec::parse("").unwrap(), Spec::Builtin(Builtin::Default));
    assert_eq!(Spec::parse("default").unwrap(), Spec::Builtin(Builtin::Default));
    assert_eq!(Spec::parse("builtin:default").unwrap(), Spec::Builtin(Builtin::Default));
    assert_eq!(Spec::parse("builtin:cornell").unwrap(), Spec::Builtin(Builtin::Cornell));
    assert_eq!(Spec::parse("builtin:terrain:4M").unwrap(), Spec::Builtin(Builtin::Terrain(4_000_000)));
    assert_eq!(Spec::parse("builtin:terrain:1_000").unwrap(), Spec::Builtin(Builtin::Terrain(1000)));
    assert_eq!(
        Spec::parse("x/scenes.toml:cornell").unwrap(),
        Spec::Manifest { path: "x/scenes.toml".into(), name: "cornell".into() }
    );
    assert_eq!(Spec::parse("C:\\m\\a.OBJ").unwrap(), Spec::Obj("C:\\m\\a.OBJ".into()));
    assert!(spec_is_builtin("builtin:terrain:10") && spec_is_builtin("") && !spec_is_builtin("a.obj"));
    for bad in
        ["builtin:nope", "builtin:terrain:", "builtin:terrain:1", "builtin:terrain:x", "builtin:terrain:999999999999"]
    {
        let e = load_scene(bad).err().unwrap();
        assert!(matches!(e, LoadError::UnknownBuiltin { .. } | LoadError::BadSpec { .. }), "{bad}: {e}");
        assert!(e.to_string().contains("builtin:"), "{e}");
    }
    assert!(matches!(load_scene("scenes.toml").err().unwrap(), LoadError::BadSpec { .. }));
    assert!(matches!(load_scene("scenes.toml:").err().unwrap(), LoadError::BadSpec { .. }));
    assert!(matches!(load_scene("model.ply").err().unwrap(), LoadError::Unsupported { .. }));
    assert!(matches!(load_scene("just words").err().unwrap(), LoadError::BadSpec { .. }));
    assert!(scene_files("builtin:cornell").unwrap().is_empty());
}

#[test]
fn terrain_has_the_asked_triangle_count_and_is_deterministic() {
    for n in [2u64, 3, 10, 1000, 12_345, 100_000, 250_001] {
        let s = load_scene(&format!("builtin:terrain:{n}")).unwrap();
        let got = s.desc.triangles.len() as f64;
        assert!((got - n as f64).abs() <= (0.01 * n as f64).max(1.0), "{n}: {got}");
        assert!(s.desc.validate().is_ok());
        assert!(s.files.is_empty());
    }
    let a = load_scene("builtin:terrain:20000").unwrap().desc;
    let b = load_scene("builtin:terrain:20000").unwrap().desc;
    assert_eq!(a.positions, b.positions);
    assert_eq!(a.triangles, b.triangles);
    assert_eq!(a.normals, b.normals);
    // Not flat, and the camera sees it from above.
    let (lo, hi) = a.bounds();
    assert!(hi.y - lo.y > 5.0, "{lo} {hi}");
    assert!(a.camera.unwrap().eye.y > hi.y);
    assert_eq!(a.lights.len(), 1);
}

#[test]
fn terrain_of_four_million_triangles_is_quick() {
    let t = Instant::now();
    let s = load_scene("builtin:terrain:4000000").unwrap();
    let secs = t.elapsed().as_secs_f64();
    assert_eq!(s.desc.triangles.len(), 4_000_000);
    eprintln!("4M-triangle terrain in {secs:.2} s");
    // Loose: the machine may be shared; the target is well under 2 s.
    assert!(secs < 10.0, "{secs} s");
}

#[test]
fn builtin_cornell_is_closed_and_valid() {
    let s = load_scene("builtin:cornell").unwrap();
    let d = &s.desc;
    assert!(d.validate().is_ok());
    let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &d.triangles {
        let p = t.positions;
        for k in 0..3 {
            let (a, b) = (p[k], p[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    assert!(edges.values().all(|&c| c == 2), "open or non-manifold edges");
    // Consistent winding: each directed edge appears once.
    let mut directed = std::collections::HashSet::new();
    for t in &d.triangles {
        for k in 0..3 {
            assert!(directed.insert((t.positions[k], t.positions[(k + 1) % 3])));
        }
    }
    assert_eq!(d.triangles.len(), 36);
    assert_eq!(d.lights.len(), 1);
    let (lo, hi) = d.bounds();
    let c = d.camera.unwrap();
    assert!(c.eye.cmpgt(lo).all() && c.eye.cmplt(hi).all(), "camera inside the room");
    assert!(d.lights[0].position.cmpgt(lo).all() && d.lights[0].position.cmplt(hi).all());
    let colours: std::collections::HashSet<_> =
        d.materials.iter().map(|m| m.diffuse.to_array().map(f32::to_bits)).collect();
    assert!(colours.len() >= 3, "coloured walls");
}

#[test]
fn builtin_default_has_texture_mirror_and_lights_and_matches_the_files() {
    let s = load_scene("builtin:default").unwrap();
    let d = &s.desc;
    assert!(d.validate().is_ok());
    assert!(s.files.is_empty());
    assert!((1000..=5000).contains(&d.triangles.len()));
    assert_eq!(d.textures.len(), 1);
    assert_eq!((d.textures[0].width, d.textures[0].height), (64, 64));
    assert!(d.materials.iter().any(|m| m.diffuse_texture.is_some()));
    assert!(d.materials.iter().any(|m| m.reflectivity > 0.5));
    assert!(d.materials.iter().any(|m| m.specular.max_element() > 0.0 && m.shininess > 10.0 && m.reflectivity == 0.0));
    assert_eq!(d.lights.len(), 2);
    assert!(d.triangles.iter().any(|t| t.has_texcoords()));
    assert!(d.triangles.iter().any(|t| t.has_normals()));
    assert_eq!(s.stats.missing_textures, 0);
    assert_eq!(load_scene("").unwrap().desc.triangles, d.triangles);
    assert_eq!(load_scene("default").unwrap().desc.triangles, d.triangles);

    let toml = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/default/scenes.toml");
    let f = load_scene(&format!("{toml}:default")).unwrap();
    assert_eq!(f.desc.triangles, d.triangles);
    assert_eq!(f.desc.positions, d.positions);
    assert_eq!(f.desc.materials, d.materials);
    assert_eq!(f.desc.textures[0].texels, d.textures[0].texels);
    assert_eq!(f.desc.camera, d.camera);
    assert_eq!(f.desc.lights, d.lights);
    assert_eq!(f.files.len(), 4, "{:?}", f.files);
}

/// Every shared scene loads with the manifest's triangle count. Slow (about a
/// million triangles for the big ones), so run on demand with `--ignored`.
#[test]
#[ignore = "loads all shared scenes, some large"]
fn every_shared_scene_loads_with_the_listed_triangle_count() {
    let Some(dir) = shared_scenes() else { return };
    let toml = dir.join("scenes.toml");
    let m = Manifest::load(&toml).unwrap();
    for e in m.entries() {
        let s = load_scene(&format!("{}:{}", toml.display(), e.name)).unwrap();
        eprintln!("{}: {:?}", e.name, s.stats);
        assert_eq!(Some(s.desc.triangles.len() as u64), e.triangles, "{}", e.name);
        if let Some((lo, hi)) = e.bounds {
            let (blo, bhi) = s.desc.bounds();
            let tol = 1e-4 * (hi - lo).length();
            assert!((blo - lo).abs().max_element() < tol && (bhi - hi).abs().max_element() < tol, "{}", e.name);
        }
        assert_eq!(scene_files(&format!("{}:{}", toml.display(), e.name)).unwrap(), s.files);
    }
}
