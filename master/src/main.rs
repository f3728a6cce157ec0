//! rtrt-master binary.
fn main() {}
