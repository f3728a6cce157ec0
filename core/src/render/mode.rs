//! Trace modes: how rays are grouped (single rays, packets of a width, large
//! packets), their names, and which instruction set each runs at here.

use crate::lanes::Isa;

/// How rays are traced. Every mode gives the same pixels, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum TraceMode {
    /// One ray at a time (the reference path; also the fallback for incoherent rays).
    Single,
    /// 2x2 packets of 4 lanes (SSE4.1).
    Packet4,
    /// 4x2 packets of 8 lanes (AVX2).
    Packet8,
    /// 4x4 packets of 16 lanes (AVX-512).
    Packet16,
    /// 8x8 packets: four 4x4 sub-packets (AVX-512) or eight 4x2 (AVX2)
    /// traced together, with a whole-packet triangle test for primary rays;
    /// secondary rays as packets of the sub-packets' width.
    Large,
    /// The fastest mode this machine supports.
    #[default]
    Auto,
}

impl TraceMode {
    /// Every concrete mode, for benches and tests.
    pub const ALL: [TraceMode; 5] =
        [TraceMode::Single, TraceMode::Packet4, TraceMode::Packet8, TraceMode::Packet16, TraceMode::Large];

    /// The instruction set a mode needs.
    pub fn isa(self) -> Isa {
        match self {
            TraceMode::Single | TraceMode::Auto => Isa::Scalar,
            TraceMode::Packet4 => Isa::Sse41,
            TraceMode::Packet8 => Isa::Avx2,
            TraceMode::Packet16 => Isa::Avx512,
            TraceMode::Large => Isa::Avx2,
        }
    }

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
        let best = match Isa::detect() {
            Isa::Avx512 => TraceMode::Packet16,
            Isa::Avx2 => TraceMode::Packet8,
            Isa::Sse41 => TraceMode::Packet4,
            Isa::Scalar => TraceMode::Single,
        };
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

    /// The mode's name as the CLI and the wire spell it.
    pub fn name(self) -> &'static str {
        match self {
            TraceMode::Single => "single",
            TraceMode::Packet4 => "packet4",
            TraceMode::Packet8 => "packet8",
            TraceMode::Packet16 => "packet16",
            TraceMode::Large => "large",
            TraceMode::Auto => "auto",
        }
    }
}

impl std::fmt::Display for TraceMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TraceMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "single" => Ok(TraceMode::Single),
            "packet4" | "2x2" | "sse" => Ok(TraceMode::Packet4),
            "packet8" | "4x2" | "avx2" => Ok(TraceMode::Packet8),
            "packet16" | "4x4" | "avx512" => Ok(TraceMode::Packet16),
            "large" | "8x8" => Ok(TraceMode::Large),
            "auto" | "" => Ok(TraceMode::Auto),
            other => Err(format!(
                "unknown trace mode '{other}' (expected single, packet4, packet8, packet16, large or auto)"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
