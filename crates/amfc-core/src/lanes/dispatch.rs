//! The one run-time choice of the lane engine: the instruction set ([`Isa`]) and the lanes per
//! batch ([`Width`]), taken once per batch of 4000-step runs, never per step.
//!
//! The lane arithmetic ([`amfc_control::F64Lanes`]) is plain Rust over `[f64; N]`; what decides
//! its instructions is the function it is inlined into. [`LaneEngine::run`] calls a batch's
//! step loop (every function of it `#[inline(always)]`) either directly, compiled for the
//! x86-64 baseline (SSE2: two f64 to a register), or through `pulp`'s AVX2 token, whose
//! `vectorize` runs it in a function compiled with AVX2 enabled (four f64 to a register), after
//! `pulp` has checked at run time that the CPU has AVX2 (and FMA, which is never used: Rust
//! fuses no multiply-add on its own). The binary and the wheel stay portable; no unsafe code
//! here.

/// The instruction set a batch runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// The build's baseline: SSE2 on x86-64 (two f64 per register), whatever the target has
    /// elsewhere.
    Baseline,
    /// AVX2 (four f64 per register), on an x86-64 CPU that has it (pulp's `V3`: AVX2, FMA,
    /// BMI1/2, LZCNT, ...).
    Avx2,
}

impl Isa {
    /// The best the CPU has: [`Isa::Avx2`] where it is there, [`Isa::Baseline`] otherwise.
    pub fn detect() -> Self {
        if avx2_available() {
            Isa::Avx2
        } else {
            Isa::Baseline
        }
    }

    /// Its name: `"sse2"` (the baseline) or `"avx2"`.
    pub fn name(&self) -> &'static str {
        match self {
            Isa::Baseline => "sse2",
            Isa::Avx2 => "avx2",
        }
    }
}

/// Runs per batch: the lane type's N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Width {
    /// 2 runs: one SSE2 register.
    X2,
    /// 4 runs: one AVX2 register, two SSE2 ones.
    X4,
    /// 8 runs: two AVX2 registers, four SSE2 ones.
    X8,
}

impl Width {
    /// N.
    pub fn lanes(&self) -> usize {
        match self {
            Width::X2 => 2,
            Width::X4 => 4,
            Width::X8 => 8,
        }
    }
}

/// How the lane engine runs its batches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneEngine {
    isa: Isa,
    width: Width,
}

impl LaneEngine {
    /// The fastest for this CPU (docs/performance.md, "Lanes"): AVX2 with 8 lanes (two
    /// registers in flight hide the square root's latency), else SSE2 with 4 lanes (two
    /// registers).
    pub fn detect() -> Self {
        match Isa::detect() {
            Isa::Avx2 => LaneEngine::new(Isa::Avx2, Width::X8),
            Isa::Baseline => LaneEngine::new(Isa::Baseline, Width::X4),
        }
    }

    /// `width` lanes on `isa`; AVX2 on a CPU without it is the baseline (the same numbers).
    pub fn new(isa: Isa, width: Width) -> Self {
        let isa = if isa == Isa::Avx2 && !avx2_available() {
            Isa::Baseline
        } else {
            isa
        };
        LaneEngine { isa, width }
    }

    /// The instruction set.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// The runs per batch.
    pub fn width(&self) -> Width {
        self.width
    }

    /// Runs `op` compiled for the engine's instruction set.
    #[inline(always)]
    pub(super) fn run<Op: pulp::NullaryFnOnce>(&self, op: Op) -> Op::Output {
        #[cfg(target_arch = "x86_64")]
        if self.isa == Isa::Avx2 {
            if let Some(simd) = pulp::x86::V3::try_new() {
                return simd.vectorize(op);
            }
        }
        op.call()
    }
}

fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        pulp::x86::V3::is_available()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
