//! `rtrt-scenes`: turns files and names into [`rtrt_core::SceneDesc`]s.
