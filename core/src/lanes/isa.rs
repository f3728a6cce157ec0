//! Run-time choice of the instruction set: what the CPU has, checked once
//! before any SIMD kernel runs.

/// An instruction set the packet paths can use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// No SIMD packets: the scalar path only.
    Scalar,
    /// SSE4.1: 4-lane (2x2) packets.
    Sse41,
    /// AVX2: 8-lane (4x2) packets.
    Avx2,
    /// AVX-512F: 16-lane (4x4) packets.
    Avx512,
}

impl Isa {
    /// The best instruction set of this CPU.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
            if std::arch::is_x86_feature_detected!("sse4.1") {
                return Isa::Sse41;
            }
        }
        Isa::Scalar
    }

    /// Whether this CPU can run code for `self`.
    pub fn available(self) -> bool {
        self <= Isa::detect()
    }

    /// Name as reports print it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Sse41 => "sse4.1",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}
