//! `builtin:default`: the small scene under `assets/default/`, embedded in the
//! binary so it loads from any directory and on machines without the assets.
//!
//! It goes through the same manifest and OBJ/MTL/PNG code as a scene on
//! disk, only reading from memory; so `assets/default/scenes.toml:default`
//! loads the identical scene from the files.

use crate::source::Embedded;

/// The embedded manifest text (same as `assets/default/scenes.toml`).
pub(crate) const MANIFEST: &str = include_str!("../assets/default/scenes.toml");

/// The files the manifest entry needs, by file name.
pub(crate) static FILES: Embedded = Embedded(&[
    ("default.obj", include_bytes!("../assets/default/default.obj")),
    ("default.mtl", include_bytes!("../assets/default/default.mtl")),
    ("checker.png", include_bytes!("../assets/default/checker.png")),
]);
