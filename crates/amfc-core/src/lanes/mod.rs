//! The lane engine: many runs of one shape advanced together, one per SIMD lane, for sweeps,
//! Monte Carlo and tuning studies ([`run_all`]).
//!
//! A sweep's cases share their equations and differ in their parameters, so N of them step
//! together in a structure of arrays: every parameter and state a lane type (on x86-64 two
//! SSE2 or AVX registers whose every operation is one explicit vector instruction, `simd.rs`;
//! elsewhere the portable [`amfc_control::F64Lanes`]), the servo's right-hand side
//! ([`crate::plant::PlantCoefficients`], its load law's branches decided once per batch),
//! the laws ([`amfc_control::Amfc`], [`amfc_control::Pid`], [`amfc_control::ConstantCurrent`])
//! and the scoring ([`crate::metrics::MetricsAccumulator`]) the same generic code the scalar
//! engine runs, instantiated for the lanes. Every branch is a select and no operation is fused
//! or reordered, so each lane's metrics are bitwise those of its scalar run
//! ([`crate::scenario::Scenario::simulate`]); a run that diverges leaves its lane with the
//! scalar engine's error, and the others go on.
//!
//! What must be the same across a batch is its [`Shape`]: the law (AMFC, HGMFC, PID with or
//! without anti-windup, constant current), the time grid and the sampling. What the lanes cover
//! ([`LaneRun::new`]): the paper's ideal loop (an ideal valve and sensors) with a step
//! reference, any load law (`powf` and `sin` per lane with the scalar call; a coefficient table
//! and an external force as a table lookup per lane), held or per-stage
//! sampling, any controller period. Anything else (a real loop, a ramp or sine reference, the
//! model's own run, a user's controller) is not a [`LaneRun`], and its caller runs it on the
//! scalar engine, so every scenario still runs and gives the same row.
//!
//! The instruction set ([`LaneEngine`]) is chosen at run time, once per batch (never per step):
//! AVX2 (8 runs per batch) where the CPU has it, the SSE2 baseline (4) otherwise, or the one
//! `AMFC_SIMD` names ([`LaneEngine::from_env`]).
//!
//! | module | what |
//! |---|---|
//! | `engine.rs` | the lane loop: [`crate::sim::Simulation::run`]'s, over a lane type |
//! | `dispatch.rs` | [`LaneEngine`], [`Isa`], `AMFC_SIMD`: the one run-time choice |
//! | `simd.rs` | the x86-64 lane types, SSE2 x4 and AVX2 x8, explicit vector instructions |
//! | this module | [`LaneRun`], [`Shape`], grouping and batching: [`run_all`] |

mod dispatch;
mod engine;
// The explicit vector lane types. AVX's intrinsics need a token that `Real::splat` has no
// argument to carry, so this module makes it without checking the CPU again: the crate's one
// `unsafe` block, sound because only batches the dispatch let run after its CPU check make
// the AVX lanes (the argument is in the module and at the block).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod simd;

pub use dispatch::{CpuFeatures, Isa, LaneEngine, SIMD_NAMES, SIMD_VARIABLE};

use dispatch::{Baseline, Exec, MAX_LANES};

use amfc_control::{Amfc, AmfcLaw, ConstantCurrent, Pid, Real, Real64};

use crate::error::{Error, Result};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::observe::NoObserver;
use crate::plant::ServoPlant;
use crate::reference::{Reference, ReferenceKind};
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::Simulation;
use crate::sim::Timing;
use engine::{LaneScoring, StepLanes};

/// A law the lanes run, in continuous form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LaneLaw {
    /// The AMFC or the HGMFC (its [`AmfcLaw`]).
    Amfc(Amfc),
    /// The PID.
    Pid(Pid),
    /// A constant current.
    Constant(ConstantCurrent),
}

/// What every lane of a batch has in common: the law's form and the time grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    law: LawShape,
    timing: Timing,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LawShape {
    Amfc(AmfcLaw),
    Pid { anti_windup: bool },
    Constant,
}

/// One run the lanes can take: a scenario's ideal loop with a step reference, and a law.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneRun {
    plant: ServoPlant,
    /// The step's height (m/s) and time (s).
    step: [f64; 2],
    /// The metrics' reference r (m/s).
    nominal_m_per_s: f64,
    /// The command's kind, for the metrics.
    kind: ReferenceKind,
    model: amfc_control::ReferenceModel,
    law: LaneLaw,
    timing: Timing,
}

impl LaneRun {
    /// `law` in `scenario`'s loop, when the lanes cover it (the ideal loop with a step
    /// reference); None otherwise: then the scalar engine runs it
    /// ([`Scenario::simulate_continuous`]).
    pub fn new(scenario: &Scenario, law: LaneLaw) -> Option<Self> {
        Some(LaneRun::with_step(scenario, covered_step(scenario)?, law))
    }

    /// The built-in controller `kind` in `scenario`'s loop, as [`Scenario::simulate`] builds it:
    /// None when the lanes do not cover it (the model's own run, a real loop, a ramp or sine
    /// reference), else the run or the error building its law (the AMFC's design, say), which is
    /// the scalar engine's error too.
    pub fn of(scenario: &Scenario, kind: ControllerKind) -> Option<Result<Self>> {
        let step = covered_step(scenario)?;
        let law = match kind {
            ControllerKind::Model => return None,
            ControllerKind::Amfc => scenario.amfc(AmfcLaw::Linear).map(LaneLaw::Amfc),
            ControllerKind::Hgmfc => scenario.amfc(AmfcLaw::Relay).map(LaneLaw::Amfc),
            ControllerKind::Pid => scenario.pid().map(LaneLaw::Pid),
            ControllerKind::OpenLoop => scenario.constant_current().map(LaneLaw::Constant),
        };
        // The law's error first, then the time grid's, in the scalar engine's order.
        let run = law.and_then(|law| {
            scenario.timing().validate()?;
            Ok(LaneRun::with_step(scenario, step, law))
        });
        Some(run)
    }

    fn with_step(scenario: &Scenario, step: [f64; 2], law: LaneLaw) -> Self {
        LaneRun {
            plant: scenario.plant(),
            step,
            nominal_m_per_s: scenario.reference().nominal_m_per_s(),
            kind: scenario.reference().kind(),
            model: *scenario.model(),
            law,
            timing: scenario.timing(),
        }
    }

    /// What it must share with the other runs of its batch.
    pub fn shape(&self) -> Shape {
        Shape {
            law: match self.law {
                LaneLaw::Amfc(a) => LawShape::Amfc(a.law),
                LaneLaw::Pid(p) => LawShape::Pid {
                    anti_windup: p.anti_windup,
                },
                LaneLaw::Constant(_) => LawShape::Constant,
            },
            timing: self.timing,
        }
    }
}

/// The step [height (m/s), time (s)] of a scenario whose loop the lanes cover: the ideal loop
/// with a step reference.
fn covered_step(scenario: &Scenario) -> Option<[f64; 2]> {
    match scenario.reference() {
        &Reference::Step {
            velocity_m_per_s,
            start_s,
        } if scenario.is_ideal_loop() => Some([velocity_m_per_s, start_s]),
        _ => None,
    }
}

/// Runs every run of `runs` on the lanes ([`LaneEngine::from_env`]: the instruction set
/// `AMFC_SIMD` names, else the best the CPU has): the metrics of each, or its error, in order;
/// each bitwise what [`Scenario::simulate`] (or [`Scenario::simulate_continuous`]) gives for
/// it. Where `AMFC_SIMD` cannot be used, every run's error is why.
pub fn run_all(runs: &[LaneRun]) -> Vec<Result<Metrics>> {
    match LaneEngine::from_env() {
        Ok(engine) => run_all_on(engine, runs),
        Err(e) => runs.iter().map(|_| Err(e.clone())).collect(),
    }
}

/// Each of `laws` in `scenario`'s loop, in order: on the lanes when they cover the scenario,
/// else one by one on the scalar engine; each bitwise
/// [`Scenario::simulate_continuous`]'s metrics (or error) for it. For studies that run many
/// gain sets of one scenario (the reproduction's PID family).
pub fn simulate_laws(scenario: &Scenario, laws: &[LaneLaw]) -> Vec<Result<Metrics>> {
    let runs: Option<Vec<LaneRun>> = laws.iter().map(|&l| LaneRun::new(scenario, l)).collect();
    match runs {
        Some(runs) => run_all(&runs),
        None => laws
            .iter()
            .map(|law| {
                let mut none = NoObserver;
                match *law {
                    LaneLaw::Amfc(a) => scenario.simulate_continuous(a, &mut none),
                    LaneLaw::Pid(p) => scenario.simulate_continuous(p, &mut none),
                    LaneLaw::Constant(c) => scenario.simulate_continuous(c, &mut none),
                }
            })
            .collect(),
    }
}

/// [`run_all`] on `engine`'s instruction set.
pub fn run_all_on(engine: LaneEngine, runs: &[LaneRun]) -> Vec<Result<Metrics>> {
    let mut groups: Vec<(Shape, Vec<usize>)> = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let shape = run.shape();
        match groups.iter_mut().find(|(s, _)| *s == shape) {
            Some((_, members)) => members.push(i),
            None => groups.push((shape, vec![i])),
        }
    }
    let mut out: Vec<Option<Result<Metrics>>> = (0..runs.len()).map(|_| None).collect();
    for (_, members) in &groups {
        for chunk in members.chunks(engine.lanes()) {
            run_chunk(engine, runs, chunk, &mut out);
        }
    }
    out.into_iter()
        .map(|r| r.unwrap_or_else(|| Err(Error::Observer("a lane run was not run".into()))))
        .collect()
}

/// Runs the runs `chunk` on `engine`: at its instruction set's one width, compiled for it.
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn run_chunk(
    engine: LaneEngine,
    runs: &[LaneRun],
    chunk: &[usize],
    out: &mut [Option<Result<Metrics>>],
) {
    #[cfg(target_arch = "x86_64")]
    if engine.isa() == Isa::Avx2 {
        if let Some(avx2) = dispatch::Avx2::try_new() {
            return run_batch(avx2, runs, chunk, out);
        }
    }
    // The baseline (and, were the AVX2 token refused, the same runs in baseline batches).
    for part in chunk.chunks(dispatch::BASELINE_LANES) {
        run_batch(Baseline, runs, part, out);
    }
}

/// One batch's steps: the body that an [`Exec`] compiles for its instruction set (one function
/// per instruction set and law, the whole step loop inlined into it).
struct Steps<'a, 'c, T: Real64, C> {
    sim: Simulation<'c, ServoPlant<T>, C, StepLanes<T>, T>,
    sink: LaneScoring<'a, T>,
}

impl<T: Real64, C: amfc_control::ContinuousController<T> + Clone> pulp::NullaryFnOnce
    for Steps<'_, '_, T, C>
{
    type Output = ();

    #[inline(always)]
    fn call(mut self) {
        // Every failure is a lane's, recorded in the sink; the loop itself fails only on a bad
        // grid, which the runs were checked for when they were made.
        let _ = self.sim.run_loop(&mut self.sink);
    }
}

/// Runs the runs `chunk` (indices into `runs`, at most `E::Lanes::LANES`, of one shape) as one
/// batch on `engine`'s instruction set and lane type; a short chunk's spare lanes repeat its
/// last run, whose copies are dropped.
fn run_batch<E: Exec>(
    engine: E,
    runs: &[LaneRun],
    chunk: &[usize],
    out: &mut [Option<Result<Metrics>>],
) {
    let Some(&last) = chunk.last() else {
        return;
    };
    let run = |i: usize| &runs[chunk.get(i).copied().unwrap_or(last)];
    let lanes = |f: &dyn Fn(&LaneRun) -> f64| E::Lanes::from_fn(|i| f(run(i)));
    let first = run(0);
    let timing = first.timing;
    let plant = ServoPlant::<E::Lanes>::gather(|i| run(i).plant.clone());
    let step = StepLanes {
        height_m_per_s: lanes(&|r| r.step[0]),
        start_s: lanes(&|r| r.step[1]),
    };
    let model = amfc_control::ReferenceModel::gather(|i| run(i).model);
    let mut metrics = MetricsAccumulator::new(
        timing.n_steps(),
        timing.dt_s,
        lanes(&|r| r.nominal_m_per_s),
        first.kind,
        Some(lanes(&|r| r.plant.coefficients().current_limit_ma)),
    );
    let mut failures: [Option<Error>; MAX_LANES] = core::array::from_fn(|_| None);
    let zero = E::Lanes::splat(0.0);
    let sink = LaneScoring {
        metrics: &mut metrics,
        failures: &mut failures[..E::Lanes::LANES],
        failed: zero.gt(zero),
    };
    match first.law {
        LaneLaw::Amfc(a0) => engine.run(Steps {
            sim: Simulation::new(
                &plant,
                model,
                &step,
                Amfc::<E::Lanes>::gather(|i| match run(i).law {
                    LaneLaw::Amfc(a) => a,
                    _ => a0,
                }),
                timing,
            ),
            sink,
        }),
        LaneLaw::Pid(p0) => engine.run(Steps {
            sim: Simulation::new(
                &plant,
                model,
                &step,
                Pid::<E::Lanes>::gather(|i| match run(i).law {
                    LaneLaw::Pid(p) => p,
                    _ => p0,
                }),
                timing,
            ),
            sink,
        }),
        LaneLaw::Constant(c0) => engine.run(Steps {
            sim: Simulation::new(
                &plant,
                model,
                &step,
                ConstantCurrent::<E::Lanes>::gather(|i| match run(i).law {
                    LaneLaw::Constant(c) => c,
                    _ => c0,
                }),
                timing,
            ),
            sink,
        }),
    }
    for (lane, &k) in chunk.iter().enumerate() {
        let r = &runs[k];
        out[k] = Some(match failures[lane].take() {
            Some(error) => Err(error),
            None => metrics
                .lane(lane)
                .metrics(r.nominal_m_per_s, r.kind)
                .ok_or_else(|| Error::Observer("the run recorded no sample".into())),
        });
    }
}

#[cfg(test)]
mod tests;
