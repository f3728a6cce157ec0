//! Trace modes: how rays are grouped (single rays, packets of a width, large
//! packets), their names, and which instruction set each runs at here.

use crate::lanes::Isa;

/// `TraceMode` with a packet mode per row of the instruction-set table
/// (`lanes::instruction_set_table`), and what is written per mode: the
/// instruction set, name, packet shape and parsing.
macro_rules! trace_modes {
    ($(
        $(#[$doc:meta])*
        $isa:ident, $feature:tt, $isa_name:literal, $lanes:ty, $entry:ident,
            $mode:ident, $name:literal, $shape:literal, [$($alias:literal),*];
    )*) => {
        /// How rays are traced. Every mode gives the same pixels, bit for bit.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
        pub enum TraceMode {
            /// One ray at a time (the reference path; also the fallback for incoherent rays).
            Single,
            $($(#[$doc])* $mode,)*
            /// 8x8 packets: four 4x4 sub-packets (AVX-512) or eight 4x2 (AVX2)
            /// traced together, with a whole-packet triangle test for primary rays;
            /// secondary rays as packets of the sub-packets' width.
            Large,
            /// The fastest mode this machine supports.
            #[default]
            Auto,
        }

        impl TraceMode {
            /// Every concrete mode, for benches and tests: single rays, a
            /// packet mode per instruction set, large packets.
            pub const ALL: [TraceMode; Isa::ALL.len() + 1] =
                [TraceMode::Single, $(TraceMode::$mode,)* TraceMode::Large];

            /// The instruction set a mode needs.
            pub fn isa(self) -> Isa {
                match self {
                    TraceMode::Single | TraceMode::Auto => Isa::Scalar,
                    $(TraceMode::$mode => Isa::$isa,)*
                    TraceMode::Large => Isa::Avx2,
                }
            }

            /// The mode of the packets of `isa` (single rays for scalar).
            fn of_isa(isa: Isa) -> TraceMode {
                match isa {
                    Isa::Scalar => TraceMode::Single,
                    $(Isa::$isa => TraceMode::$mode,)*
                }
            }

            /// The mode's name as the CLI and the wire spell it.
            pub fn name(self) -> &'static str {
                match self {
                    TraceMode::Single => "single",
                    $(TraceMode::$mode => $name,)*
                    TraceMode::Large => "large",
                    TraceMode::Auto => "auto",
                }
            }

            /// The packet shape in pixels of the mode [`TraceMode::resolve`]
            /// makes of this one here ("1x1" for single rays).
            pub fn shape(self) -> &'static str {
                match self.resolve() {
                    $(TraceMode::$mode => $shape,)*
                    TraceMode::Large => "8x8",
                    _ => "1x1",
                }
            }
        }

        impl std::str::FromStr for TraceMode {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    "single" => Ok(TraceMode::Single),
                    $($name | $shape $(| $alias)* => Ok(TraceMode::$mode),)*
                    "large" | "8x8" => Ok(TraceMode::Large),
                    "auto" | "" => Ok(TraceMode::Auto),
                    other => Err(format!(
                        concat!("unknown trace mode '{}' (expected single, ", $($name, ", ",)* "large or auto)"),
                        other
                    )),
                }
            }
        }
    };
}

crate::lanes::instruction_set_table!(trace_modes);

impl TraceMode {
    /// The packet width, as its instruction set, at which a mode that
    /// [`TraceMode::resolve`] returned runs its kernels on this CPU: the
    /// mode's own, except that large packets are made of the widest
    /// packets the CPU has (4x4 with AVX-512, else 4x2), and their batches
    /// (which have no frustum) run at that width too. Never an instruction
    /// set this CPU lacks.
    pub fn lanes_isa(self) -> Isa {
        match self {
            TraceMode::Large => Isa::detect(),
            m => m.isa(),
        }
    }

    /// Whether this CPU can run the mode (`Auto` always can).
    pub fn available(self) -> bool {
        self.isa().available()
    }

    /// The concrete mode this stands for here: `Auto` becomes the fastest
    /// available one, and a mode the CPU lacks falls back to the next
    /// narrower one (the pixels do not change).
    pub fn resolve(self) -> TraceMode {
        let best = TraceMode::of_isa(Isa::detect());
        match self {
            TraceMode::Auto => best,
            m if m.available() => m,
            _ => best,
        }
    }

    /// The modes this CPU can run.
    pub fn available_modes() -> Vec<TraceMode> {
        TraceMode::ALL.into_iter().filter(|m| m.available()).collect()
    }
}

impl std::fmt::Display for TraceMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{dispatch, LaneKernel, Real};

    #[test]
    fn every_resolved_mode_dispatches_to_an_instruction_set_this_cpu_has() {
        for m in TraceMode::ALL.into_iter().chain([TraceMode::Auto]) {
            let r = m.resolve();
            // A mode runs at the width it names, never a narrower fallback.
            assert!(r.lanes_isa().available(), "{m:?} -> {r:?} runs at {:?}", r.lanes_isa());
            // Large packets are made of the widest packets the CPU has.
            if r == TraceMode::Large {
                assert_eq!(r.lanes_isa(), Isa::detect());
                assert!(r.lanes_isa() >= Isa::Avx2);
            } else {
                assert_eq!(r.lanes_isa(), r.isa());
            }
        }
    }

    #[test]
    fn each_mode_names_the_shape_its_lanes_are_laid_out_in() {
        struct Shape;
        impl LaneKernel for Shape {
            type Output = (u32, u32);
            #[inline(always)]
            fn run<F: Real, const S: usize>(self) -> (u32, u32) {
                super::super::packets::packet_shape(F::LANES)
            }
        }
        for m in TraceMode::available_modes() {
            let (w, h) = if m == TraceMode::Large { (8, 8) } else { dispatch(m.lanes_isa(), Shape) };
            assert_eq!(m.shape(), format!("{w}x{h}"), "{m:?}");
            if m != TraceMode::Single {
                assert_eq!(m.shape().parse::<TraceMode>(), Ok(m), "{m:?}");
            }
        }
    }
}
