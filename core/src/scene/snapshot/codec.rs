//! The byte layer of a snapshot: fixed-size elements as little-endian
//! words, a writer that hands them to a sink in pieces, and a reader that
//! pulls pieces from a source within a byte budget. What it is not: the
//! scene's layout or its checks (`mod.rs`).

use crate::geometry::WatertightTri;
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

/// A fixed-size element of an array, stored as its own memory: little-endian
/// words of 4 bytes (or 2, or bytes), so an array is read and written in bulk.
///
/// # Safety
///
/// An implementing type is `BYTES` bytes with no padding, made only of
/// fields of `WORD` bytes (`u32` and `f32`, `u16`, or `u8`; aligned to
/// `WORD`), and every bit pattern is a valid value of it: a read fills it
/// with whatever the bytes are.
pub(super) unsafe trait Plain: Copy {
    const BYTES: usize;
    /// The size of the words it is made of (each swapped on a big-endian
    /// machine; bytes are not).
    const WORD: usize = 4;
}

// SAFETY (all): sizes are asserted below; each type is `repr(C)` words or bytes.
unsafe impl Plain for u32 {
    const BYTES: usize = 4;
}
unsafe impl Plain for u16 {
    const BYTES: usize = 2;
    const WORD: usize = 2;
}
unsafe impl Plain for u8 {
    const BYTES: usize = 1;
    const WORD: usize = 1;
}
unsafe impl Plain for [u32; 3] {
    const BYTES: usize = 12;
}
unsafe impl Plain for [f32; 3] {
    const BYTES: usize = 12;
}
unsafe impl Plain for Vec3 {
    const BYTES: usize = 12;
}
unsafe impl Plain for Vec2 {
    const BYTES: usize = 8;
}
unsafe impl Plain for WatertightTri {
    const BYTES: usize = 36;
}
unsafe impl Plain for KdNode {
    const BYTES: usize = 8;
}

const fn exact<T: Plain>() -> bool {
    std::mem::size_of::<T>() == T::BYTES && std::mem::align_of::<T>() >= T::WORD
}
const _: () = assert!(
    exact::<u32>()
        && exact::<u16>()
        && exact::<u8>()
        && exact::<[u32; 3]>()
        && exact::<[f32; 3]>()
        && exact::<Vec3>()
        && exact::<Vec2>()
        && exact::<WatertightTri>()
        && exact::<KdNode>()
);

fn as_bytes<T: Plain>(v: &[T]) -> &[u8] {
    // SAFETY: `T` has no padding (`Plain`), so every byte of the slice is initialised.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast(), std::mem::size_of_val(v)) }
}

fn as_bytes_mut<T: Plain>(v: &mut [T]) -> &mut [u8] {
    // SAFETY: as `as_bytes`, and any bytes written make a valid `T` (`Plain`).
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast(), std::mem::size_of_val(v)) }
}

/// `n` zeroed elements, from zeroed memory (fresh pages, not written twice).
fn zeroed<T: Plain>(n: usize) -> Vec<T> {
    let layout = std::alloc::Layout::array::<T>(n).expect("the count was checked against the budget");
    if layout.size() == 0 {
        return Vec::new();
    }
    // SAFETY: the layout is `n` elements of `T` and not empty; all-zero
    // bytes are a valid `T` (`Plain`); the vector owns the allocation,
    // made by the global allocator with `T`'s layout.
    unsafe {
        let p = std::alloc::alloc_zeroed(layout).cast::<T>();
        if p.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Vec::from_raw_parts(p, n, n)
    }
}

/// Writes a byte of every page of `b`, so that the page faults of new
/// memory are taken here rather than by whoever fills it.
fn touch_pages(b: &mut [u8]) {
    for i in (0..b.len()).step_by(4096) {
        // SAFETY: `i` is inside `b`; a volatile write of the zero already
        // there is not elided.
        unsafe { std::ptr::write_volatile(b.as_mut_ptr().add(i), 0) };
    }
}

/// Turns little-endian words into this machine's order and back (nothing
/// to do on a little-endian machine).
fn swap_words<T: Plain>(_b: &mut [u8]) {
    #[cfg(target_endian = "big")]
    if T::WORD > 1 {
        for w in _b.chunks_exact_mut(T::WORD) {
            w.reverse();
        }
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
        self.flush()?;
        for piece in as_bytes(v).chunks(PIECE) {
            if cfg!(target_endian = "big") {
                self.buf.extend_from_slice(piece);
                swap_words::<T>(&mut self.buf);
                self.flush()?;
            } else {
                (self.sink)(piece)?;
            }
        }
        Ok(())
    }
}

/// Pulls pieces from the source within the budget, and shows every byte
/// to the digest, in order.
pub(super) struct Reader<'a> {
    pub(super) buf: Vec<u8>,
    pub(super) budget: u64,
    pub(super) source: &'a mut dyn FnMut(&mut [u8]) -> Result<(), String>,
    pub(super) digest: &'a mut (dyn FnMut(&[u8]) + Send),
}

impl Reader<'_> {
    /// Takes `n` bytes of the budget.
    fn spend(&mut self, n: usize) -> Result<(), SnapshotError> {
        if n as u64 > self.budget {
            return bad("the snapshot ends early");
        }
        self.budget -= n as u64;
        Ok(())
    }

    /// The next `n` bytes (at most [`PIECE`]), in `self.buf`.
    pub(super) fn take(&mut self, n: usize) -> Result<&[u8], SnapshotError> {
        debug_assert!(n <= PIECE);
        self.spend(n)?;
        self.buf.resize(n, 0);
        (self.source)(&mut self.buf).map_err(SnapshotError)?;
        (self.digest)(&self.buf);
        Ok(&self.buf)
    }

    pub(super) fn u32(&mut self) -> Result<u32, SnapshotError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes(b[..4].try_into().expect("four bytes")))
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

    /// An array read straight into its memory, piece by piece; a piece
    /// is shown to the digest on a second thread while the next is read.
    pub(super) fn array<T: Plain>(&mut self) -> Result<Vec<T>, SnapshotError> {
        let n = self.count(T::BYTES)?;
        self.spend(n * T::BYTES)?;
        let mut v = zeroed::<T>(n);
        let bytes = as_bytes_mut(&mut v);
        let (source, digest) = (&mut *self.source, &mut *self.digest);
        if bytes.len() <= PIECE {
            source(bytes).map_err(SnapshotError)?;
            digest(bytes);
            swap_words::<T>(bytes);
            return Ok(v);
        }
        // Three stages, a piece at a time: the pages of the next piece are
        // made (the page faults of new memory, on a second thread), the
        // piece is read into them, and the piece read before is digested.
        std::thread::scope(|s| {
            let (to_read, pieces) = std::sync::mpsc::sync_channel::<&mut [u8]>(2);
            let (to_sum, read_pieces) = std::sync::mpsc::sync_channel::<&[u8]>(4);
            s.spawn(move || {
                for piece in bytes.chunks_mut(PIECE) {
                    touch_pages(piece);
                    if to_read.send(piece).is_err() {
                        break;
                    }
                }
            });
            let summing = s.spawn(move || read_pieces.into_iter().for_each(digest));
            let mut read = Ok(());
            for piece in pieces.iter() {
                read = source(piece).map_err(SnapshotError);
                // The digest sees the bytes as stored; only then are they swapped.
                if read.is_err() || to_sum.send(&*piece).is_err() {
                    break;
                }
            }
            drop((pieces, to_sum));
            let summed = summing.join();
            read?;
            summed.or_else(|_| bad("the digest failed"))
        })?;
        swap_words::<T>(as_bytes_mut(&mut v));
        Ok(v)
    }
}
