//! A short run of every fuzz target (the long runs are in SECURITY.md):
//! no panic, no broken promise, no input allocating past its limit.

use rtrt_bench::fuzz::{run, CountingAlloc, Target};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn short(target: Target, inputs: u64) {
    let r = run(target, inputs, 20_261_217, None);
    assert!(
        r.clean(),
        "{}: {} panics, {} violations, {} over the limit: {:?}",
        r.target,
        r.panics,
        r.violations,
        r.over_limit,
        r.failures
    );
    assert!(r.peak_alloc.is_some(), "the counting allocator is installed");
    // A target whose every input is refused would test nothing past the first check.
    assert!(
        r.accepted > 0 && r.accepted < r.inputs || target == Target::Frames,
        "{}: {} of {} accepted",
        r.target,
        r.accepted,
        r.inputs
    );
}

#[test]
fn frames() {
    short(Target::Frames, 5_000);
}

#[test]
fn messages() {
    short(Target::Messages, 5_000);
}

#[test]
fn handshake() {
    short(Target::Handshake, 3_000);
}

#[test]
fn channel() {
    short(Target::Channel, 3_000);
}

#[test]
fn obj() {
    short(Target::Obj, 3_000);
}

#[test]
fn mtl() {
    short(Target::Mtl, 3_000);
}

#[test]
fn manifest() {
    short(Target::Manifest, 3_000);
}

#[test]
fn texture() {
    short(Target::Texture, 3_000);
}
