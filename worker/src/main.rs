//! rtrt-worker binary.
fn main() {}
