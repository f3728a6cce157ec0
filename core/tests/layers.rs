//! The core's folders are layers, and a layer never uses one above it:
//! every `crate::<module>` path in a source file names its own layer or a
//! lower one. (Read from the sources, since the compiler allows any order.)

use std::path::Path;

/// Bottom to top.
const LAYERS: [&str; 6] = ["lanes", "geometry", "kdtree", "scene", "shading", "render"];

fn rank(name: &str) -> Option<usize> {
    LAYERS.iter().position(|l| *l == name)
}

fn files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_layer_uses_a_higher_one() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    files(&src, &mut all);
    let mut wrong = Vec::new();
    let mut layered = 0;
    for f in &all {
        let rel = f.strip_prefix(&src).unwrap();
        let Some(own) = rel.iter().next().and_then(|c| rank(c.to_str().unwrap())) else { continue };
        layered += 1;
        let text = std::fs::read_to_string(f).unwrap();
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap();
            for (i, _) in code.match_indices("crate::") {
                let name: String =
                    code[i + 7..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                // A root re-export (`crate::PreparedScene`) hides its layer: name the module instead.
                if !matches!(rank(&name), Some(to) if to <= own) {
                    wrong.push(format!("{}:{}: crate::{name}", rel.display(), n + 1));
                }
            }
        }
    }
    assert!(layered >= 30, "only {layered} layered files found under {}", src.display());
    assert!(wrong.is_empty(), "paths to a higher layer (or to the crate root):\n{}", wrong.join("\n"));
}

/// The kd-tree build's files, bottom to top, each with the files it may use;
/// `mod.rs`, the driver on top, may use them all.
const BUILD_FILES: [(&str, &[&str]); 7] = [
    ("options", &[]),
    ("types", &["options"]),
    ("clip", &[]),
    ("sweep", &["types", "clip"]),
    ("binned", &["types", "clip"]),
    ("small", &["types", "clip"]),
    ("tree", &["types", "options"]),
];

#[test]
fn no_build_file_uses_the_driver_or_a_file_beside_or_above_it() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/kdtree/build");
    let mut found = Vec::new();
    files(&dir, &mut found);
    let mut wrong = Vec::new();
    for f in &found {
        let stem = f.file_stem().unwrap().to_str().unwrap();
        if stem == "mod" {
            continue;
        }
        let Some(&(_, may)) = BUILD_FILES.iter().find(|(name, _)| *name == stem) else {
            wrong.push(format!("{stem}.rs: not in BUILD_FILES"));
            continue;
        };
        let text = std::fs::read_to_string(f).unwrap();
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap();
            // Here `super::` is the driver, through which the files it declares are named;
            // `super::super::` is the kd-tree layer below the build.
            let through_driver = code
                .match_indices("super::")
                .filter(|(i, _)| !code[..*i].ends_with("super::") && !code[*i..].starts_with("super::super::"))
                .map(|(i, _)| i + "super::".len())
                .chain(code.match_indices("kdtree::build::").map(|(i, _)| i + "kdtree::build::".len()));
            for at in through_driver {
                let name: String = code[at..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if !may.contains(&name.as_str()) {
                    wrong.push(format!("{stem}.rs:{}: uses {name}", n + 1));
                }
            }
        }
    }
    assert_eq!(found.len(), BUILD_FILES.len() + 1, "files under {}", dir.display());
    assert!(wrong.is_empty(), "a build file uses the driver or a file it may not:\n{}", wrong.join("\n"));
}
