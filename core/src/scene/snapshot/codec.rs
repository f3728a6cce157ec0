//! The byte layer of a snapshot: fixed-size elements as little-endian
//! words, a writer that hands them to a sink in pieces, and a reader that
//! pulls pieces from a source within a byte budget. What it is not: the
//! scene's layout or its checks (`mod.rs`).

use crate::geometry::{TriAccel, WatertightTri};
use crate::kdtree::KdNode;
use glam::{Vec2, Vec3};

/// The largest piece handed to a sink or asked of a source, in bytes.
pub const PIECE: usize = 1 << 20;

/// Why bytes are not a snapshot: the source failed or ended early, or what
/// it gave is not a sound scene.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SnapshotError(pub String);

impl std::fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SnapshotError {}

pub(super) fn bad<T>(what: impl Into<String>) -> Result<T, SnapshotError> {
    Err(SnapshotError(what.into()))
}

/// A fixed-size element of an array, written as little-endian words.
pub(super) trait Plain: Sized {
    const BYTES: usize;
    fn put(&self, out: &mut Vec<u8>);
    fn get(b: &[u8]) -> Self;
}

#[inline(always)]
pub(super) fn word(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]])
}

#[inline(always)]
pub(super) fn real(b: &[u8], i: usize) -> f32 {
    f32::from_bits(word(b, i))
}

pub(super) fn put_words(out: &mut Vec<u8>, words: &[u32]) {
    for w in words {
        out.extend_from_slice(&w.to_le_bytes());
    }
}

impl Plain for u32 {
    const BYTES: usize = 4;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn get(b: &[u8]) -> Self {
        word(b, 0)
    }
}

impl Plain for [u8; 4] {
    const BYTES: usize = 4;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(self);
    }
    fn get(b: &[u8]) -> Self {
        [b[0], b[1], b[2], b[3]]
    }
}

impl Plain for [u32; 3] {
    const BYTES: usize = 12;
    fn put(&self, out: &mut Vec<u8>) {
        put_words(out, self);
    }
    fn get(b: &[u8]) -> Self {
        [word(b, 0), word(b, 1), word(b, 2)]
    }
}

impl Plain for [f32; 3] {
    const BYTES: usize = 12;
    fn put(&self, out: &mut Vec<u8>) {
        put_words(out, &self.map(f32::to_bits));
    }
    fn get(b: &[u8]) -> Self {
        [real(b, 0), real(b, 1), real(b, 2)]
    }
}

impl Plain for Vec3 {
    const BYTES: usize = 12;
    fn put(&self, out: &mut Vec<u8>) {
        self.to_array().put(out);
    }
    fn get(b: &[u8]) -> Self {
        Vec3::from(<[f32; 3]>::get(b))
    }
}

impl Plain for [Vec2; 3] {
    const BYTES: usize = 24;
    fn put(&self, out: &mut Vec<u8>) {
        for v in self {
            put_words(out, &[v.x.to_bits(), v.y.to_bits()]);
        }
    }
    fn get(b: &[u8]) -> Self {
        std::array::from_fn(|k| Vec2::new(real(b, 2 * k), real(b, 2 * k + 1)))
    }
}

impl Plain for WatertightTri {
    const BYTES: usize = 36;
    fn put(&self, out: &mut Vec<u8>) {
        for v in [self.a, self.b, self.c] {
            v.put(out);
        }
    }
    fn get(b: &[u8]) -> Self {
        WatertightTri { a: Vec3::get(b), b: Vec3::get(&b[12..]), c: Vec3::get(&b[24..]) }
    }
}

impl Plain for TriAccel {
    const BYTES: usize = 48;
    fn put(&self, out: &mut Vec<u8>) {
        let t = self;
        let f = f32::to_bits;
        put_words(
            out,
            &[
                f(t.n_u),
                f(t.n_v),
                f(t.n_d),
                t.k,
                f(t.b_nu),
                f(t.b_nv),
                f(t.b_d),
                t.pad0,
                f(t.c_nu),
                f(t.c_nv),
                f(t.c_d),
                t.pad1,
            ],
        );
    }
    fn get(b: &[u8]) -> Self {
        TriAccel {
            n_u: real(b, 0),
            n_v: real(b, 1),
            n_d: real(b, 2),
            k: word(b, 3),
            b_nu: real(b, 4),
            b_nv: real(b, 5),
            b_d: real(b, 6),
            pad0: word(b, 7),
            c_nu: real(b, 8),
            c_nv: real(b, 9),
            c_d: real(b, 10),
            pad1: word(b, 11),
        }
    }
}

impl Plain for KdNode {
    const BYTES: usize = 8;
    fn put(&self, out: &mut Vec<u8>) {
        put_words(out, &self.to_raw());
    }
    fn get(b: &[u8]) -> Self {
        KdNode::from_raw([word(b, 0), word(b, 1)])
    }
}

/// Collects small writes and hands them to the sink in pieces.
pub(super) struct Writer<'a, E> {
    pub(super) buf: Vec<u8>,
    pub(super) sink: &'a mut dyn FnMut(&[u8]) -> Result<(), E>,
}

impl<E> Writer<'_, E> {
    pub(super) fn flush_if_full(&mut self) -> Result<(), E> {
        if self.buf.len() >= PIECE - 256 {
            self.flush()?;
        }
        Ok(())
    }

    pub(super) fn flush(&mut self) -> Result<(), E> {
        if !self.buf.is_empty() {
            (self.sink)(&self.buf)?;
            self.buf.clear();
        }
        Ok(())
    }

    pub(super) fn u32(&mut self, v: u32) -> Result<(), E> {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self.flush_if_full()
    }

    pub(super) fn u64(&mut self, v: u64) -> Result<(), E> {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self.flush_if_full()
    }

    pub(super) fn f32s(&mut self, v: &[f32]) -> Result<(), E> {
        for x in v {
            self.u32(x.to_bits())?;
        }
        Ok(())
    }

    pub(super) fn f64(&mut self, v: f64) -> Result<(), E> {
        self.u64(v.to_bits())
    }

    pub(super) fn vec3(&mut self, v: Vec3) -> Result<(), E> {
        self.f32s(&v.to_array())
    }

    pub(super) fn bytes(&mut self, b: &[u8]) -> Result<(), E> {
        self.u64(b.len() as u64)?;
        for c in b.chunks(PIECE / 2) {
            self.buf.extend_from_slice(c);
            self.flush_if_full()?;
        }
        Ok(())
    }

    pub(super) fn array<T: Plain>(&mut self, v: &[T]) -> Result<(), E> {
        self.u64(v.len() as u64)?;
        for x in v {
            x.put(&mut self.buf);
            self.flush_if_full()?;
        }
        Ok(())
    }
}

/// Pulls pieces from the source and keeps count of the budget.
pub(super) struct Reader<'a> {
    pub(super) buf: Vec<u8>,
    pub(super) budget: u64,
    pub(super) source: &'a mut dyn FnMut(&mut [u8]) -> Result<(), String>,
}

impl Reader<'_> {
    /// The next `n` bytes (at most [`PIECE`]), in `self.buf`.
    pub(super) fn take(&mut self, n: usize) -> Result<&[u8], SnapshotError> {
        debug_assert!(n <= PIECE);
        if n as u64 > self.budget {
            return bad("the snapshot ends early");
        }
        self.budget -= n as u64;
        self.buf.resize(n, 0);
        (self.source)(&mut self.buf).map_err(SnapshotError)?;
        Ok(&self.buf)
    }

    pub(super) fn u32(&mut self) -> Result<u32, SnapshotError> {
        self.take(4).map(|b| word(b, 0))
    }

    pub(super) fn u64(&mut self) -> Result<u64, SnapshotError> {
        let b = self.take(8)?;
        Ok(u64::from_le_bytes(b[..8].try_into().expect("eight bytes")))
    }

    pub(super) fn f32(&mut self) -> Result<f32, SnapshotError> {
        self.u32().map(f32::from_bits)
    }

    pub(super) fn f64(&mut self) -> Result<f64, SnapshotError> {
        self.u64().map(f64::from_bits)
    }

    pub(super) fn vec3(&mut self) -> Result<Vec3, SnapshotError> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }

    pub(super) fn usize(&mut self) -> Result<usize, SnapshotError> {
        usize::try_from(self.u64()?).or_else(|_| bad("a count does not fit this machine"))
    }

    /// A count of elements of `size` bytes each, checked against the budget
    /// before anything is allocated for them.
    pub(super) fn count(&mut self, size: usize) -> Result<usize, SnapshotError> {
        let n = self.u64()?;
        if n.checked_mul(size as u64).is_none_or(|b| b > self.budget) {
            return bad("an array is longer than the snapshot");
        }
        Ok(n as usize)
    }

    pub(super) fn string(&mut self) -> Result<String, SnapshotError> {
        let n = self.count(1)?;
        let mut s = Vec::with_capacity(n);
        while s.len() < n {
            let k = (n - s.len()).min(PIECE);
            s.extend_from_slice(self.take(k)?);
        }
        String::from_utf8(s).or_else(|_| bad("a name is not UTF-8"))
    }

    pub(super) fn array<T: Plain>(&mut self) -> Result<Vec<T>, SnapshotError> {
        let n = self.count(T::BYTES)?;
        let mut v = Vec::with_capacity(n);
        let per_piece = PIECE / T::BYTES;
        while v.len() < n {
            let k = (n - v.len()).min(per_piece);
            let b = self.take(k * T::BYTES)?;
            v.extend(b.chunks_exact(T::BYTES).map(T::get));
        }
        Ok(v)
    }
}
