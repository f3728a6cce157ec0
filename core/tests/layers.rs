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
