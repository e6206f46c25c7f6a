//! The one run-time choice of the lane engine: the instruction set ([`Isa`]), taken once per
//! batch of 4000-step runs, never per step, and the variable that forces it
//! ([`SIMD_VARIABLE`], read once: [`LaneEngine::from_env`]).
//!
//! Each instruction set runs at one width, two registers of lanes (two registers in flight
//! hide the square root's latency; the widths measured against each other are in
//! docs/performance.md, "Lanes"), with a lane type whose every operation is an explicit vector
//! instruction (`super::simd`): 4 runs per batch on the SSE2 baseline (two `__m128d`), 8 on
//! AVX2 (two `__m256d`). A batch's step loop (every function of it `#[inline(always)]`) runs
//! either directly ([`Baseline`], compiled for the x86-64 baseline), or through `pulp`'s AVX2
//! token ([`Avx2`]), whose `vectorize` runs it in a function compiled with AVX2 enabled, after
//! `pulp` has checked at run time that the CPU has AVX2 (and FMA, which is never used: Rust
//! fuses no multiply-add on its own). The binary and the wheel stay portable. Off x86-64 the
//! baseline is the portable [`amfc_control::F64Lanes`] at 4 lanes.
//!
//! AVX-512 is not built: no CPU this was developed on has it, so its lanes could not be
//! tested; `AMFC_SIMD=avx512` is refused (docs/performance.md, "Lanes").

use std::sync::OnceLock;

use amfc_control::{Real, Real64};

use crate::error::{Error, Result};

/// The environment variable that forces the lane engine's instruction set:
/// `AMFC_SIMD=sse2|avx2|avx512` (unset or empty: the best the CPU has). Read once per process
/// ([`LaneEngine::from_env`]).
pub const SIMD_VARIABLE: &str = "AMFC_SIMD";

/// The names `AMFC_SIMD` takes.
pub const SIMD_NAMES: [&str; 3] = ["sse2", "avx2", "avx512"];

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
pub(super) const BASELINE_LANES: usize = <Baseline as Exec>::Lanes::LANES;
/// Runs per batch on AVX2: two AVX registers.
pub(super) const AVX2_LANES: usize = 8;
#[cfg(target_arch = "x86_64")]
const _: () = assert!(AVX2_LANES == <Avx2 as Exec>::Lanes::LANES);
/// The most lanes of any instruction set.
pub(super) const MAX_LANES: usize = AVX2_LANES;

/// How the lane engine runs its batches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneEngine {
    isa: Isa,
}

impl LaneEngine {
    /// The fastest for this CPU: AVX2 where it has it, else the SSE2 baseline (whatever
    /// `AMFC_SIMD` says; [`LaneEngine::from_env`] reads it).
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

    /// The engine `AMFC_SIMD` asks for ([`LaneEngine::from_setting`] of its value on this
    /// CPU), read once per process: every later call gives the first call's answer.
    pub fn from_env() -> Result<Self> {
        static CHOICE: OnceLock<Result<LaneEngine>> = OnceLock::new();
        CHOICE
            .get_or_init(|| {
                let value = std::env::var_os(SIMD_VARIABLE);
                let value = value.as_ref().map(|v| v.to_string_lossy());
                LaneEngine::from_setting(value.as_deref(), &CpuFeatures::detect())
            })
            .clone()
    }

    /// The engine for `AMFC_SIMD = setting` on a CPU with `cpu`'s features: unset or empty,
    /// the best the CPU has; `sse2` or `avx2` (in any case), that instruction set, refused
    /// (naming the CPU's features) when the CPU lacks it; `avx512` refused, as this build has
    /// no AVX-512 lanes; anything else refused with the three names.
    pub fn from_setting(setting: Option<&str>, cpu: &CpuFeatures) -> Result<Self> {
        let Some(value) = setting.filter(|v| !v.is_empty()) else {
            let best = if cpu.has_all(AVX2_NEEDS) {
                Isa::Avx2
            } else {
                Isa::Baseline
            };
            return Ok(LaneEngine::new(best));
        };
        let refuse = |message: String| Error::Environment {
            variable: SIMD_VARIABLE.into(),
            value: value.into(),
            message,
        };
        let lacking = |needs: &[&str]| {
            let missing: Vec<&str> = needs.iter().copied().filter(|f| !cpu.has(f)).collect();
            refuse(format!(
                "this CPU lacks {}; its SIMD features are {}",
                missing.join(", "),
                cpu.describe()
            ))
        };
        match value.to_ascii_lowercase().as_str() {
            "sse2" if cpu.has("sse2") => Ok(LaneEngine::new(Isa::Baseline)),
            "sse2" => Err(lacking(&["sse2"])),
            "avx2" if cpu.has_all(AVX2_NEEDS) => Ok(LaneEngine::new(Isa::Avx2)),
            "avx2" => Err(lacking(AVX2_NEEDS)),
            "avx512" if cpu.has_all(AVX512_NEEDS) => Err(refuse(format!(
                "this build has no AVX-512 lanes (only sse2 and avx2: docs/performance.md, \
                 \"Lanes\"); the CPU's SIMD features are {}",
                cpu.describe()
            ))),
            "avx512" => Err(lacking(AVX512_NEEDS)),
            _ => Err(refuse(format!(
                "unknown instruction set; expected {} (or unset, for the best the CPU has)",
                SIMD_NAMES.join(", ")
            ))),
        }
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

/// The features the AVX2 lanes need beyond x86-64's baseline (pulp's `V3`).
const AVX2_NEEDS: &[&str] = &[
    "sse3", "ssse3", "sse4.1", "sse4.2", "popcnt", "avx", "avx2", "bmi1", "bmi2", "fma", "lzcnt",
];

/// The features AVX-512 lanes would need (pulp's `V4`, in part).
const AVX512_NEEDS: &[&str] = &["avx512f", "avx512vl"];

/// Defines [`KNOWN`], the SIMD features [`CpuFeatures`] knows, and [`detect_known`], this CPU's
/// answer for each, from one list (so the two cannot disagree).
macro_rules! known_features {
    ($($f:tt),* $(,)?) => {
        /// The SIMD features [`CpuFeatures`] knows, as `is_x86_feature_detected!` spells them,
        /// in the order its messages list them.
        const KNOWN: [&str; [$($f),*].len()] = [$($f),*];

        /// Whether this CPU has each of [`KNOWN`] (none off x86-64).
        fn detect_known() -> [bool; KNOWN.len()] {
            #[cfg(target_arch = "x86_64")]
            {
                [$(std::is_x86_feature_detected!($f)),*]
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                [false; KNOWN.len()]
            }
        }
    };
}

known_features!(
    "sse2", "sse3", "ssse3", "sse4.1", "sse4.2", "popcnt", "avx", "avx2", "bmi1", "bmi2", "fma",
    "lzcnt", "avx512f", "avx512vl",
);

/// The SIMD features of a CPU that the lane engine's choice depends on, for `AMFC_SIMD`'s
/// checks and messages: one flag per feature it knows, so detecting them allocates nothing
/// (the lanes allocate per batch, never otherwise).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CpuFeatures {
    has: [bool; KNOWN.len()],
}

impl CpuFeatures {
    /// This CPU's (none off x86-64).
    pub fn detect() -> Self {
        CpuFeatures {
            has: detect_known(),
        }
    }

    /// A CPU with exactly the features `names` (for tests; a name amfc does not check is
    /// left out).
    pub fn from_names(names: &[&str]) -> Self {
        CpuFeatures {
            has: KNOWN.map(|known| names.contains(&known)),
        }
    }

    /// True when it has `feature` (a name as `is_x86_feature_detected!` spells it).
    pub fn has(&self, feature: &str) -> bool {
        KNOWN
            .iter()
            .zip(self.has)
            .any(|(known, has)| has && *known == feature)
    }

    fn has_all(&self, features: &[&str]) -> bool {
        features.iter().all(|f| self.has(f))
    }

    /// Its features, comma-separated (`none` for none).
    pub fn describe(&self) -> String {
        let names: Vec<&str> = KNOWN
            .iter()
            .zip(self.has)
            .filter_map(|(known, has)| has.then_some(*known))
            .collect();
        if names.is_empty() {
            "none (not an x86-64 CPU)".into()
        } else {
            names.join(", ")
        }
    }
}

/// Runs a batch's step loop compiled for one instruction set, on its lane type.
pub(super) trait Exec: Copy {
    /// The lanes of a batch: one run per lane, every operation this instruction set's.
    type Lanes: Real64;
    /// Runs `op` compiled for this instruction set.
    fn run<Op: pulp::NullaryFnOnce>(self, op: Op) -> Op::Output;
}

/// The build's baseline: the loop runs as it was compiled.
#[derive(Debug, Clone, Copy)]
pub(super) struct Baseline;

impl Exec for Baseline {
    #[cfg(target_arch = "x86_64")]
    type Lanes = super::simd::Sse2x4;
    #[cfg(not(target_arch = "x86_64"))]
    type Lanes = amfc_control::F64Lanes<4>;
    #[inline(always)]
    fn run<Op: pulp::NullaryFnOnce>(self, op: Op) -> Op::Output {
        op.call()
    }
}

/// AVX2, through pulp's token: only made by [`Avx2::try_new`], where the CPU has it, and the
/// only way to a batch of [`super::simd::Avx2x8`] (whose soundness rests on that).
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub(super) struct Avx2(pulp::x86::V3);

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// The token, where the CPU has AVX2.
    pub fn try_new() -> Option<Self> {
        pulp::x86::V3::try_new().map(Avx2)
    }
}

#[cfg(target_arch = "x86_64")]
impl Exec for Avx2 {
    type Lanes = super::simd::Avx2x8;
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

#[cfg(test)]
mod tests {
    use super::*;

    const ZEN: &[&str] = &[
        "sse2", "sse3", "ssse3", "sse4.1", "sse4.2", "popcnt", "avx", "avx2", "bmi1", "bmi2",
        "fma", "lzcnt",
    ];

    fn message(setting: &str, cpu: &[&'static str]) -> String {
        LaneEngine::from_setting(Some(setting), &CpuFeatures::from_names(cpu))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn amfc_simd_forces_an_instruction_set_the_cpu_has() {
        let zen = CpuFeatures::from_names(ZEN);
        let sse2 = LaneEngine::from_setting(Some("sse2"), &zen).unwrap();
        assert_eq!((sse2.isa(), sse2.lanes()), (Isa::Baseline, 4));
        // Upper case and unset or empty (the best the CPU has) are accepted too.
        assert_eq!(LaneEngine::from_setting(Some("SSE2"), &zen).unwrap(), sse2);
        let old = CpuFeatures::from_names(&["sse2", "sse3"]);
        for unset in [None, Some("")] {
            assert_eq!(
                LaneEngine::from_setting(unset, &old).unwrap().isa(),
                Isa::Baseline
            );
            assert_eq!(
                LaneEngine::from_setting(unset, &zen).unwrap(),
                LaneEngine::detect()
            );
        }
        if avx2_available() {
            let avx2 = LaneEngine::from_setting(Some("avx2"), &zen).unwrap();
            assert_eq!((avx2.isa(), avx2.lanes()), (Isa::Avx2, 8));
        }
    }

    #[test]
    fn amfc_simd_refuses_what_the_cpu_lacks_naming_its_features() {
        assert_eq!(
            message(
                "avx2",
                &["sse2", "sse3", "ssse3", "sse4.1", "sse4.2", "popcnt", "avx"]
            ),
            "AMFC_SIMD=\"avx2\": this CPU lacks avx2, bmi1, bmi2, fma, lzcnt; its SIMD \
             features are sse2, sse3, ssse3, sse4.1, sse4.2, popcnt, avx"
        );
        assert_eq!(
            message("avx512", ZEN),
            "AMFC_SIMD=\"avx512\": this CPU lacks avx512f, avx512vl; its SIMD features are \
             sse2, sse3, ssse3, sse4.1, sse4.2, popcnt, avx, avx2, bmi1, bmi2, fma, lzcnt"
        );
        assert_eq!(
            message("sse2", &[]),
            "AMFC_SIMD=\"sse2\": this CPU lacks sse2; its SIMD features are none (not an \
             x86-64 CPU)"
        );
        let with_512 = [ZEN, &["avx512f", "avx512vl"]].concat();
        assert_eq!(
            message("avx512", &with_512),
            "AMFC_SIMD=\"avx512\": this build has no AVX-512 lanes (only sse2 and avx2: \
             docs/performance.md, \"Lanes\"); the CPU's SIMD features are sse2, sse3, ssse3, \
             sse4.1, sse4.2, popcnt, avx, avx2, bmi1, bmi2, fma, lzcnt, avx512f, avx512vl"
        );
    }

    #[test]
    fn amfc_simd_refuses_an_unknown_value_naming_the_three() {
        for bad in ["neon", "avx", " avx2", "sse4.2"] {
            let e = LaneEngine::from_setting(Some(bad), &CpuFeatures::from_names(ZEN)).unwrap_err();
            assert!(e.is_input_error());
            assert_eq!(
                e.to_string(),
                format!(
                    "AMFC_SIMD={bad:?}: unknown instruction set; expected sse2, avx2, avx512 \
                     (or unset, for the best the CPU has)"
                )
            );
        }
    }

    #[test]
    fn this_cpu_is_described_by_what_it_detects() {
        let cpu = CpuFeatures::detect();
        #[cfg(target_arch = "x86_64")]
        {
            assert!(cpu.has("sse2"));
            assert_eq!(cpu.has_all(AVX2_NEEDS), avx2_available());
        }
        assert!(!cpu.describe().is_empty());
    }

    #[test]
    fn every_feature_an_instruction_set_needs_is_one_the_check_knows() {
        for f in AVX2_NEEDS.iter().chain(AVX512_NEEDS).chain(&["sse2"]) {
            assert!(KNOWN.contains(f), "{f}");
            assert!(CpuFeatures::from_names(&[f]).has(f), "{f}");
        }
        // A name it does not check is left out; the order is KNOWN's, not the caller's.
        let cpu = CpuFeatures::from_names(&["avx2", "neon", "sse2"]);
        assert!(!cpu.has("neon") && cpu.has("avx2"));
        assert_eq!(cpu.describe(), "sse2, avx2");
    }
}
