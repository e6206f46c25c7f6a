//! The one run-time choice of the lane engine: the instruction set ([`Isa`]), taken once per
//! batch of 4000-step runs, never per step. Each instruction set runs at one width, two
//! registers of lanes (two registers in flight hide the square root's latency; the widths
//! measured against each other are in docs/performance.md, "Lanes"): 4 runs per batch on the
//! SSE2 baseline, 8 on AVX2. Compiling only those two keeps the batch loop to one copy per
//! instruction set and law, a sixth of what every width on both sets cost a first build.
//!
//! The lane arithmetic ([`amfc_control::F64Lanes`]) is plain Rust over `[f64; N]`; what decides
//! its instructions is the function it is inlined into. A batch's step loop (every function of
//! it `#[inline(always)]`) runs either directly ([`Baseline`], compiled for the x86-64
//! baseline: SSE2, two f64 to a register), or through `pulp`'s AVX2 token ([`Avx2`]), whose
//! `vectorize` runs it in a function compiled with AVX2 enabled (four f64 to a register), after
//! `pulp` has checked at run time that the CPU has AVX2 (and FMA, which is never used: Rust
//! fuses no multiply-add on its own). The binary and the wheel stay portable; no unsafe code
//! here.

/// The instruction set a batch runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// The build's baseline: SSE2 on x86-64 (two f64 per register), whatever the target has
    /// elsewhere; 4 runs per batch.
    Baseline,
    /// AVX2 (four f64 per register), on an x86-64 CPU that has it (pulp's `V3`: AVX2, FMA,
    /// BMI1/2, LZCNT, ...); 8 runs per batch.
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

    /// Runs per batch on it: two registers of f64 lanes.
    pub fn lanes(&self) -> usize {
        match self {
            Isa::Baseline => BASELINE_LANES,
            Isa::Avx2 => AVX2_LANES,
        }
    }
}

/// Runs per batch on the baseline: two SSE2 registers.
pub(super) const BASELINE_LANES: usize = 4;
/// Runs per batch on AVX2: two AVX2 registers.
pub(super) const AVX2_LANES: usize = 8;

/// How the lane engine runs its batches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneEngine {
    isa: Isa,
}

impl LaneEngine {
    /// The fastest for this CPU: AVX2 where it has it, else the SSE2 baseline.
    pub fn detect() -> Self {
        LaneEngine::new(Isa::detect())
    }

    /// Batches on `isa`; AVX2 on a CPU without it is the baseline (the same numbers).
    pub fn new(isa: Isa) -> Self {
        let isa = if isa == Isa::Avx2 && !avx2_available() {
            Isa::Baseline
        } else {
            isa
        };
        LaneEngine { isa }
    }

    /// The instruction set.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// The runs per batch.
    pub fn lanes(&self) -> usize {
        self.isa.lanes()
    }
}

/// Runs a batch's step loop compiled for one instruction set.
pub(super) trait Exec: Copy {
    /// Runs `op` compiled for this instruction set.
    fn run<Op: pulp::NullaryFnOnce>(self, op: Op) -> Op::Output;
}

/// The build's baseline: the loop runs as it was compiled.
#[derive(Debug, Clone, Copy)]
pub(super) struct Baseline;

impl Exec for Baseline {
    #[inline(always)]
    fn run<Op: pulp::NullaryFnOnce>(self, op: Op) -> Op::Output {
        op.call()
    }
}

/// AVX2, through pulp's token (only made where the CPU has it).
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub(super) struct Avx2(pub pulp::x86::V3);

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// The token, where the CPU has AVX2.
    pub fn try_new() -> Option<Self> {
        pulp::x86::V3::try_new().map(Avx2)
    }
}

#[cfg(target_arch = "x86_64")]
impl Exec for Avx2 {
    #[inline(always)]
    fn run<Op: pulp::NullaryFnOnce>(self, op: Op) -> Op::Output {
        self.0.vectorize(op)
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
