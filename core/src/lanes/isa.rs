//! The instruction sets and the one dispatch among them: [`Isa`], what the
//! CPU has (checked once, cached by `std`), and [`dispatch`], which runs a
//! [`LaneKernel`] at an instruction set's lane type inside a
//! `#[target_feature]` function of that instruction set.
//!
//! Both come from the one table of instruction sets in this file, which also
//! names the packet trace mode of each width (`render/mode.rs` makes those
//! modes from it) and gives [`MAX_LANES`], so an instruction set and its
//! packet width are added by one row there and its lane type; every kernel of the renderer, the batch
//! tracer and the tests reaches SIMD code only through [`dispatch`].

use super::Real;

/// A kernel generic over the lane type: what [`dispatch`] runs.
///
/// A trait, not a closure: a closure cannot be generic over the lane type,
/// and one that is not inlined into the `#[target_feature]` function loses
/// its instruction set (every intrinsic becomes a call). The implementing
/// struct carries the kernel's arguments.
pub trait LaneKernel {
    /// What the kernel returns.
    type Output;
    /// Runs the kernel with lanes `F`. `S` is `64 / F::LANES`, how many `F`
    /// packets make an 8x8 block (large packets), passed in because stable
    /// Rust cannot compute a const parameter from `F`. Implementations must
    /// be `#[inline(always)]`, so that they compile inside the entry point's
    /// instruction set.
    fn run<F: Real, const S: usize>(self) -> Self::Output;
}

/// The table of instruction sets, one row each, narrowest first: the
/// [`Isa`] variant, its target feature, its name as reports print it, its
/// lane type and the `#[target_feature]` entry point made for it; then the
/// packet trace mode of that width, the mode's name, its packet shape and
/// the other names the mode is parsed from. Invoked with the name of a
/// macro, it passes that macro the rows: `instruction_sets` here and the
/// trace modes in `render/mode.rs` are made from them.
macro_rules! instruction_set_table {
    ($then:ident) => {
        $then! {
            /// SSE4.1: 4-lane (2x2) packets.
            Sse41, "sse4.1", "sse4.1", $crate::lanes::x86::F32x4, run_sse41,
                Packet4, "packet4", "2x2", ["sse"];
            /// AVX2: 8-lane (4x2) packets.
            Avx2, "avx2", "avx2", $crate::lanes::x86::F32x8, run_avx2,
                Packet8, "packet8", "4x2", ["avx2"];
            /// AVX-512F: 16-lane (4x4) packets.
            Avx512, "avx512f", "avx512", $crate::lanes::x86::F32x16, run_avx512,
                Packet16, "packet16", "4x4", ["avx512"];
        }
    };
}
pub(crate) use instruction_set_table;

/// [`Isa`], its detection and [`dispatch`], from the rows of
/// `instruction_set_table`.
macro_rules! instruction_sets {
    ($(
        $(#[$doc:meta])*
        $isa:ident, $feature:tt, $name:literal, $lanes:ty, $entry:ident,
            $mode:ident, $mode_name:literal, $shape:literal, [$($alias:literal),*];
    )*) => {
        /// An instruction set the packet paths can use, narrowest first.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum Isa {
            /// No SIMD packets: the scalar path only.
            Scalar,
            $($(#[$doc])* $isa,)*
        }

        impl Isa {
            /// Every instruction set, narrowest first.
            pub const ALL: &'static [Isa] = &[Isa::Scalar, $(Isa::$isa),*];

            /// The best instruction set of this CPU.
            pub fn detect() -> Isa {
                #[allow(unused_mut)]
                let mut best = Isa::Scalar;
                #[cfg(target_arch = "x86_64")]
                {
                    // Each set needs the narrower ones, so the widest detected is the best.
                    $(
                        if std::arch::is_x86_feature_detected!($feature) {
                            best = Isa::$isa;
                        }
                    )*
                }
                best
            }

            /// Name as reports print it.
            pub fn name(self) -> &'static str {
                match self {
                    Isa::Scalar => "scalar",
                    $(Isa::$isa => $name,)*
                }
            }
        }

        $(
            /// # Safety
            /// The CPU must have the instruction set.
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = $feature)]
            unsafe fn $entry<K: LaneKernel>(kernel: K) -> K::Output {
                kernel.run::<$lanes, { 64 / <$lanes as Real>::LANES }>()
            }
        )*

        /// Most lanes any [`Real`] has: the widest lane type of the table
        /// (1 where only `f32` is built). The lane buffers of the packet
        /// paths are this long.
        pub const MAX_LANES: usize = {
            #[allow(unused_mut)]
            let mut most = <f32 as Real>::LANES;
            $(
                #[cfg(target_arch = "x86_64")]
                if <$lanes as Real>::LANES > most {
                    most = <$lanes as Real>::LANES;
                }
            )*
            most
        };

        /// Runs `kernel` with the lane type of `isa`, or of the widest
        /// instruction set this CPU has below it, compiled for that
        /// instruction set; [`Isa::Scalar`] runs it with `f32`.
        #[inline]
        pub fn dispatch<K: LaneKernel>(isa: Isa, kernel: K) -> K::Output {
            match isa.min(Isa::detect()) {
                $(
                    // SAFETY: `detect` found the instruction set on this CPU.
                    #[cfg(target_arch = "x86_64")]
                    Isa::$isa => unsafe { $entry(kernel) },
                )*
                _ => kernel.run::<f32, 64>(),
            }
        }
    };
}

instruction_set_table!(instruction_sets);

impl Isa {
    /// Whether this CPU can run code for `self`.
    pub fn available(self) -> bool {
        self <= Isa::detect()
    }
}
