//! Fuzzing of every decoder that reads bytes from a peer or a scene file,
//! on the stable toolchain: seeded mutation of valid inputs (bit flips,
//! truncations, splices, corrupted length prefixes, huge numbers) and
//! structured generation of near-valid frames, handshakes, OBJ, MTL,
//! manifests and images, fed to the real decoding functions.
//!
//! Each input runs under `catch_unwind` with a panic hook that counts
//! every panic, also those a loader catches itself (`image`
//! runs under `catch_unwind` in `rtrt-scenes`), and saves the input for
//! [`replay`]. Targets also check what a decoder promises beyond not
//! panicking (a forged record is never accepted, a handshake never
//! succeeds without the token's proof, a decoded message re-encodes to
//! the same bytes). With [`CountingAlloc`] installed as the global
//! allocator, the peak of live heap bytes each input adds is measured and
//! held to the target's documented limit ([`Target::alloc_limit`]).
//!
//! Runs are deterministic: the same target, seed and count give the same
//! inputs, so a failure can be found again by its index.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, RefCell};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

mod proto;
mod scenes;

/// A global allocator that forwards to the system allocator and keeps, per
/// thread, the live byte count and its peak, so the fuzzer can bound each
/// input's allocation while other threads (other tests) allocate too.
/// Install it with `#[global_allocator]`; without it, peaks are reported
/// as not measured.
pub struct CountingAlloc;

thread_local! {
    // Plain cells without destructors: usable from inside the allocator.
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn grew(by: usize) {
    let _ = LIVE.try_with(|l| {
        let now = l.get() + by as isize;
        l.set(now);
        let _ = PEAK.try_with(|p| p.set(p.get().max(now)));
    });
}

fn shrank(by: usize) {
    let _ = LIVE.try_with(|l| l.set(l.get() - by as isize));
}

fn live() -> isize {
    LIVE.with(Cell::get)
}

// SAFETY: every call is forwarded unchanged to `System`; only counters are added.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract is the system allocator's.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        shrank(layout.size());
        // SAFETY: as for `alloc`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            // Counted as held twice for the moment of the copy, as it may be.
            grew(new_size);
            shrank(layout.size());
        }
        p
    }
}

static INSTALLED: AtomicBool = AtomicBool::new(false);

/// Whether [`CountingAlloc`] is the global allocator (an allocation moves its count).
fn counting() -> bool {
    if INSTALLED.load(Ordering::Relaxed) {
        return true;
    }
    let before = live();
    let probe = std::hint::black_box(vec![0u8; 4096]);
    let moved = live() != before;
    drop(probe);
    INSTALLED.store(moved, Ordering::Relaxed);
    moved
}

/// The decoders that face untrusted input, one fuzz target each.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// Byte streams through the frame codec and the frame readers, both directions.
    Frames,
    /// Frame payloads decoded as either side's message, then what a receiver
    /// does with one: pixels, AOV planes, scene-file chunks and paths.
    Messages,
    /// Both sides of the handshake against a scripted peer that answers
    /// with valid, wrong, mutated or garbage messages.
    Handshake,
    /// Sealed record streams, altered on the way, into the protected channel.
    Channel,
    /// OBJ text through the scene loader.
    Obj,
    /// MTL text through the scene loader, with a model that uses it.
    Mtl,
    /// `scenes.toml` manifests through the scene loader.
    Manifest,
    /// Image files through the texture loader (PNG, JPEG, BMP, TGA, PNM).
    Texture,
}

impl Target {
    /// Every target, in the order `all` runs them.
    pub const ALL: [Target; 8] = [
        Target::Frames,
        Target::Messages,
        Target::Handshake,
        Target::Channel,
        Target::Obj,
        Target::Mtl,
        Target::Manifest,
        Target::Texture,
    ];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Target::Frames => "frames",
            Target::Messages => "messages",
            Target::Handshake => "handshake",
            Target::Channel => "channel",
            Target::Obj => "obj",
            Target::Mtl => "mtl",
            Target::Manifest => "manifest",
            Target::Texture => "texture",
        }
    }

    /// Most heap bytes one input of `input_len` bytes may add at its peak,
    /// from the documented limits: on the wire, one frame's payload limit
    /// (with its prefix and tag) plus [`HARNESS_ALLOC`] and four copies of
    /// the input; before authentication, [`HANDSHAKE_ALLOC_LIMIT`]; for
    /// textures, the image decoder's limit and the largest texture's
    /// texels; for text files, [`TEXT_ALLOC_BASE`] plus
    /// [`TEXT_ALLOC_PER_BYTE`] per input byte (what its geometry needs).
    pub fn alloc_limit(self, input_len: usize) -> usize {
        // The frame being read, plus the input and what the harness keeps of it.
        let frame = rtrt_proto::MAX_FRAME_BYTES as usize + rtrt_proto::FRAME_HEADER_BYTES + 16;
        let harness = HARNESS_ALLOC + 4 * input_len;
        match self {
            Target::Frames | Target::Messages | Target::Channel => frame + harness,
            Target::Handshake => HANDSHAKE_ALLOC_LIMIT,
            Target::Obj | Target::Mtl | Target::Manifest => TEXT_ALLOC_BASE + TEXT_ALLOC_PER_BYTE * input_len,
            Target::Texture => scenes::TEXTURE_ALLOC_LIMIT,
        }
    }

    fn run_one(self, input: &[u8], ctx: &mut Ctx) -> Outcome {
        match self {
            Target::Frames => proto::frames(input, ctx),
            Target::Messages => proto::messages(input),
            Target::Handshake => proto::handshake(input, ctx),
            Target::Channel => proto::channel(input),
            Target::Obj => scenes::obj(input),
            Target::Mtl => scenes::mtl(input),
            Target::Manifest => scenes::manifest(input),
            Target::Texture => scenes::texture(input),
        }
    }

    fn generate(self, rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
        match self {
            Target::Frames => proto::gen_frames(rng, seeds),
            Target::Messages => proto::gen_messages(rng, seeds),
            Target::Handshake => proto::gen_handshake(rng),
            Target::Channel => proto::gen_channel(rng),
            Target::Obj => scenes::gen_obj(rng, seeds),
            Target::Mtl => scenes::gen_mtl(rng, seeds),
            Target::Manifest => scenes::gen_manifest(rng, seeds),
            Target::Texture => scenes::gen_texture(rng, seeds),
        }
    }

    fn seeds(self) -> Seeds {
        match self {
            Target::Frames | Target::Messages => proto::message_seeds(),
            Target::Handshake | Target::Channel => Seeds::default(),
            Target::Obj => scenes::obj_seeds(),
            Target::Mtl => scenes::mtl_seeds(),
            Target::Manifest => scenes::manifest_seeds(),
            Target::Texture => scenes::texture_seeds(),
        }
    }
}

/// Peak heap bytes a handshake input may add: its frames are at most
/// [`rtrt_proto::MAX_HANDSHAKE_FRAME_BYTES`] each, and the exchange holds a
/// few of them, the keys and the runtime's timer; 64 KiB is far above that
/// and far below what a length claim would cost.
pub const HANDSHAKE_ALLOC_LIMIT: usize = 64 << 10;
/// What a wire target's harness may hold besides the decoder (the
/// messages it sealed, copies of the input).
pub const HARNESS_ALLOC: usize = 64 << 10;
/// The constant part of the bound on a text file's peak allocation.
pub const TEXT_ALLOC_BASE: usize = 1 << 20;
/// The per-input-byte part of the bound on a text file's peak allocation.
pub const TEXT_ALLOC_PER_BYTE: usize = 256;

/// What one input did, beyond not panicking.
#[derive(Debug, Default)]
pub(crate) struct Outcome {
    /// The decoder accepted the input (some targets accept most seeds).
    pub accepted: bool,
    /// A promise the decoder broke (forged record accepted, handshake
    /// without proof, ...): a bug as serious as a panic.
    pub violation: Option<String>,
}

impl Outcome {
    pub(crate) fn ok(accepted: bool) -> Outcome {
        Outcome { accepted, violation: None }
    }
    pub(crate) fn broken(why: String) -> Outcome {
        Outcome { accepted: true, violation: Some(why) }
    }
}

/// State kept across the inputs of one run (a runtime, reused buffers).
pub(crate) struct Ctx {
    pub runtime: tokio::runtime::Runtime,
}

/// Valid inputs that mutations start from.
#[derive(Default)]
pub(crate) struct Seeds(pub Vec<Vec<u8>>);

impl Seeds {
    pub(crate) fn pick<'a>(&'a self, rng: &mut Rng) -> &'a [u8] {
        &self.0[rng.below(self.0.len())]
    }
}

/// What a run found.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Report {
    /// The target's name.
    pub target: String,
    /// Inputs fed.
    pub inputs: u64,
    /// Of those, inputs the decoder accepted.
    pub accepted: u64,
    /// Seconds the run took.
    pub seconds: f64,
    /// Inputs that panicked, in the decoder or a library under it (caught or not).
    pub panics: u64,
    /// Inputs that broke a promise of the decoder other than not panicking.
    pub violations: u64,
    /// Inputs whose peak allocation passed the target's limit.
    pub over_limit: u64,
    /// The largest peak of heap bytes one input added (`None`: not measured,
    /// [`CountingAlloc`] is not the global allocator).
    pub peak_alloc: Option<usize>,
    /// The limit at the size of the input that reached the largest peak.
    pub limit_at_peak: Option<usize>,
    /// Largest input fed, in bytes.
    pub max_input: usize,
    /// Where failing inputs were saved, with a one-line reason each (at most 20).
    pub failures: Vec<(PathBuf, String)>,
}

impl Report {
    /// Whether the run found nothing: no panic, no broken promise, no input over its allocation limit.
    pub fn clean(&self) -> bool {
        self.panics == 0 && self.violations == 0 && self.over_limit == 0
    }

    /// Inputs per second.
    pub fn rate(&self) -> f64 {
        self.inputs as f64 / self.seconds.max(1e-9)
    }
}

thread_local! {
    static QUIET: Cell<bool> = const { Cell::new(false) };
    static PANICS: Cell<u64> = const { Cell::new(0) };
    static LAST_PANIC: RefCell<String> = const { RefCell::new(String::new()) };
}

/// While the guard lives, panics on this thread are counted and their
/// last message kept instead of printed. The hook is installed once and
/// hands every other panic to the hook it replaced.
fn quiet_panics() -> impl Drop {
    static INSTALL: std::sync::Once = std::sync::Once::new();
    INSTALL.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                return previous(info);
            }
            PANICS.with(|p| p.set(p.get() + 1));
            let at = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
            let msg = info
                .payload()
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| info.payload().downcast_ref::<String>().cloned())
                .unwrap_or_default();
            LAST_PANIC.with(|l| *l.borrow_mut() = format!("panic{at}: {msg}"));
        }));
    });
    struct Loud;
    impl Drop for Loud {
        fn drop(&mut self) {
            QUIET.with(|q| q.set(false));
        }
    }
    QUIET.with(|q| q.set(true));
    Loud
}

/// Feeds `target` `inputs` generated inputs from `seed`, saving each failing
/// input under `save_dir` (when given) as `TARGET-SEED-INDEX.bin`.
pub fn run(target: Target, inputs: u64, seed: u64, save_dir: Option<&Path>) -> Report {
    let seeds = target.seeds();
    let mut ctx = Ctx { runtime: runtime() };
    let measuring = counting();
    let _hook = quiet_panics();
    let mut report = Report {
        target: target.name().into(),
        inputs,
        accepted: 0,
        seconds: 0.0,
        panics: 0,
        violations: 0,
        over_limit: 0,
        peak_alloc: measuring.then_some(0),
        limit_at_peak: None,
        max_input: 0,
        failures: Vec::new(),
    };
    let start = Instant::now();
    for i in 0..inputs {
        let mut rng = Rng::new(seed ^ (i.wrapping_mul(0x9e37_79b9_7f4a_7c15)) ^ target as u64);
        let input = target.generate(&mut rng, &seeds);
        report.max_input = report.max_input.max(input.len());
        let (outcome, peak, panicked) = feed(target, &input, &mut ctx);
        let mut failure = None;
        if panicked {
            report.panics += 1;
            failure = Some(LAST_PANIC.with(|l| l.borrow().clone()));
        }
        match outcome {
            Some(o) => {
                report.accepted += u64::from(o.accepted);
                if let Some(v) = o.violation {
                    report.violations += 1;
                    failure.get_or_insert(v);
                }
            }
            None => {
                // The runtime may be poisoned by a panic inside it.
                ctx.runtime = runtime();
            }
        }
        if let (Some(peak), Some(max)) = (peak, report.peak_alloc.as_mut()) {
            let limit = target.alloc_limit(input.len());
            if peak > *max {
                *max = peak;
                report.limit_at_peak = Some(limit);
            }
            if peak > limit {
                report.over_limit += 1;
                failure.get_or_insert(format!("allocated {peak} bytes, limit {limit}"));
            }
        }
        if let Some(why) = failure {
            if report.failures.len() < 20 {
                let path = save_dir.map(|d| d.join(format!("{}-{seed}-{i}.bin", target.name())));
                if let Some(p) = &path {
                    let _ = std::fs::create_dir_all(save_dir.unwrap_or(Path::new(".")));
                    let _ = std::fs::write(p, &input);
                }
                report.failures.push((path.unwrap_or_else(|| PathBuf::from(format!("input {i}"))), why));
            }
        }
    }
    report.seconds = start.elapsed().as_secs_f64();
    report
}

/// Runs one input: its outcome (`None` if a panic escaped), its peak
/// allocation (when measured) and whether any panic happened.
fn feed(target: Target, input: &[u8], ctx: &mut Ctx) -> (Option<Outcome>, Option<usize>, bool) {
    feed_with(|| target.run_one(input, ctx))
}

/// [`feed`] for any decoder call.
fn feed_with(f: impl FnOnce() -> Outcome) -> (Option<Outcome>, Option<usize>, bool) {
    let panics_before = PANICS.with(Cell::get);
    let base = live();
    PEAK.with(|p| p.set(base));
    let outcome = catch_unwind(AssertUnwindSafe(f)).ok();
    let peak = (PEAK.with(Cell::get) - base).max(0) as usize;
    let panicked = PANICS.with(Cell::get) != panics_before;
    (outcome, counting().then_some(peak), panicked)
}

/// Feeds one saved input to `target` again, panics printed: what it did.
pub fn replay(target: Target, input: &[u8]) -> String {
    let mut ctx = Ctx { runtime: runtime() };
    let (outcome, peak, panicked) = {
        let _hook = quiet_panics();
        feed(target, input, &mut ctx)
    };
    let panic = if panicked { LAST_PANIC.with(|l| l.borrow().clone()) } else { "no panic".into() };
    let peak = peak.map_or("not measured".into(), |p| format!("{p} bytes (limit {})", target.alloc_limit(input.len())));
    match outcome {
        Some(o) => format!(
            "{}: {panic}; accepted: {}; violation: {}; peak allocation {peak}",
            target.name(),
            o.accepted,
            o.violation.as_deref().unwrap_or("none")
        ),
        None => format!("{}: {panic} (escaped); peak allocation {peak}", target.name()),
    }
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread().enable_time().build().expect("a current-thread runtime starts")
}

/// A small seeded generator (SplitMix64): the same seed gives the same
/// inputs on every machine and with every version of the dependencies.
pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Rng {
        let mut r = Rng(seed);
        r.u64();
        r
    }
    pub(crate) fn u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n` > 0).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        (self.u64() % n.max(1) as u64) as usize
    }
    /// True with probability `1 / n`.
    pub(crate) fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }
    pub(crate) fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
    pub(crate) fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.u64() as u8).collect()
    }
}

/// Numbers that break length and size arithmetic.
pub(crate) const HUGE: [u64; 14] = [
    0,
    1,
    0x7f,
    0xff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x1_0000_0000,
    16 << 20,
    (16 << 20) + 1,
    8 << 10,
    u64::MAX,
    i64::MAX as u64,
];

/// One to four byte-level mutations of `data`: bit flips, interesting
/// bytes, overwritten 4- and 8-byte numbers, truncation, deletion,
/// duplication, insertion and a splice with `other`.
pub(crate) fn mutate(rng: &mut Rng, data: &[u8], other: &[u8]) -> Vec<u8> {
    let mut d = data.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = d.len();
        match rng.below(10) {
            0 | 1 if len > 0 => {
                let i = rng.below(len);
                d[i] ^= 1 << rng.below(8);
            }
            2 if len > 0 => {
                let i = rng.below(len);
                d[i] = *rng.pick(&[0u8, 0xff, 0x7f, 0x80, b'\n', b' ', b'-', b'9', 0x01]);
            }
            3 if len >= 4 => {
                let i = rng.below(len - 3);
                let v = *rng.pick(&HUGE) as u32;
                d[i..i + 4].copy_from_slice(&v.to_le_bytes());
            }
            4 if len >= 8 => {
                let i = rng.below(len - 7);
                let v = *rng.pick(&HUGE);
                d[i..i + 8].copy_from_slice(&v.to_le_bytes());
            }
            5 => d.truncate(rng.below(len + 1)),
            6 if len > 0 => {
                let a = rng.below(len);
                let b = (a + 1 + rng.below(16)).min(len);
                d.drain(a..b);
            }
            7 if len > 0 => {
                let a = rng.below(len);
                let b = (a + 1 + rng.below(64)).min(len);
                let chunk = d[a..b].to_vec();
                let at = rng.below(len + 1);
                d.splice(at..at, chunk);
            }
            8 => {
                let at = rng.below(len + 1);
                let n = 1 + rng.below(8);
                let ins = rng.bytes(n);
                d.splice(at..at, ins);
            }
            _ => {
                let cut = rng.below(len + 1);
                let from = rng.below(other.len() + 1);
                d.truncate(cut);
                d.extend_from_slice(&other[from..]);
            }
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panics_are_counted_also_when_a_loader_catches_them() {
        let _quiet = quiet_panics();
        let (outcome, _, panicked) = feed_with(|| panic!("escapes"));
        assert!(outcome.is_none() && panicked);
        assert!(LAST_PANIC.with(|l| l.borrow().contains("escapes")));
        // As `rtrt-scenes` does around `image`.
        let (outcome, _, panicked) = feed_with(|| {
            let caught = catch_unwind(|| panic!("caught inside"));
            Outcome::ok(caught.is_err())
        });
        assert!(outcome.is_some_and(|o| o.accepted) && panicked);
        let (_, _, panicked) = feed_with(|| Outcome::ok(true));
        assert!(!panicked);
    }

    #[test]
    fn mutations_are_deterministic_and_change_the_input() {
        let seed = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        let run = |s: u64| mutate(&mut Rng::new(s), seed, b"other");
        assert_eq!(run(7), run(7));
        assert!((0..100).filter(|&s| run(s) != seed).count() > 90);
    }
}
