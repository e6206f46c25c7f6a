//! The continuous loop: classical RK4 at a fixed step dt over any [`Plant`] and a controller in
//! continuous form ([`ContinuousController`]), written once over [`Real64`]: the scalar engine
//! runs it with f64 and an [`Observer`] ([`Simulation::run`]), the lane engine
//! ([`crate::lanes`]) with f64 lanes and the runs' online scoring ([`Simulation::run_into`]).
//!
//! The controller's states (the AMFC's reference model, the PID's ∫e) are integrated with the
//! plant in the same RK4 step (docs/model.md §1): the paper's loop, which keeps its numbers.
//! Controller sampling ([`Sampling`]): `Held` computes u once at the start of each controller
//! period from the state there (a digital controller) and holds it through the RK4 stages;
//! `PerStage` recomputes u inside every stage (a continuous-time controller). The controller
//! period is an integer number of RK4 steps ([`Timing::controller_substeps`]). The recorded
//! model velocity is the controller's own reference model when it has one, and otherwise the
//! scenario's reference model integrated beside the plant.
//!
//! A discrete controller sampled through sensors, the real loop of docs/model.md §11, runs in
//! [`crate::sampled`] (one period's code for the simulator, the wall clock and the FMUs).
//!
//! The step loop allocates nothing and does no I/O; a state that fails the plant's check
//! ([`Plant::is_valid`]) ends the run with the plant's error (the time and, for the servo, a time
//! step that keeps RK4 stable), or in the lanes, ends that lane's run.

use amfc_control::rk4::{rk4_step, Rhs};
use amfc_control::{ContinuousController, Controller, Mask, Measurement, Real64, ReferenceModel};

use crate::error::{check_positive, Error, Result};
use crate::model::ModelMatrices;
use crate::observe::{Observer, RunMeta, Sample};
use crate::plant::{Plant, PlantOutputs};
use crate::reference::Reference;

pub use crate::plant::stable_dt_s;

/// When the controller computes its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sampling {
    /// Once per controller period, from the state at its start, held over the RK4 stages.
    #[default]
    Held,
    /// In every RK4 stage, from that stage's state.
    PerStage,
}

/// Time grid of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// RK4 step dt (s); paper 50e-6.
    pub dt_s: f64,
    /// Duration T (s); paper 0.2. T / dt must be a whole number.
    pub duration_s: f64,
    /// RK4 steps per controller period (>= 1); the controller period is this times dt.
    pub controller_substeps: usize,
    /// Controller sampling.
    pub sampling: Sampling,
}

impl Timing {
    /// dt = `dt_s`, T = `duration_s`, controller period dt, held sampling.
    pub fn new(dt_s: f64, duration_s: f64) -> Result<Self> {
        let t = Timing {
            dt_s,
            duration_s,
            controller_substeps: 1,
            sampling: Sampling::Held,
        };
        t.validate()?;
        Ok(t)
    }

    /// The paper's grid: 50 us over 0.2 s.
    pub fn paper() -> Self {
        Timing {
            dt_s: 50e-6,
            duration_s: 0.2,
            controller_substeps: 1,
            sampling: Sampling::Held,
        }
    }

    /// Checks dt > 0, T > 0, dt <= T, T / dt a whole number (within 1e-9), at most 1e9 steps.
    pub fn validate(&self) -> Result<()> {
        check_positive("simulation.dt_s", self.dt_s)?;
        check_positive("simulation.duration_s", self.duration_s)?;
        if self.dt_s > self.duration_s {
            return Err(Error::out_of_range(
                "simulation.dt_s",
                format!("<= simulation.duration_s = {}", self.duration_s),
                self.dt_s,
            ));
        }
        let ratio = self.duration_s / self.dt_s;
        if (ratio - ratio.round()).abs() > 1e-9 {
            return Err(Error::Inconsistent {
                field: "simulation.dt_s".into(),
                message: format!(
                    "duration_s / dt_s = {} / {} = {ratio} is not a whole number of steps",
                    self.duration_s, self.dt_s
                ),
            });
        }
        if ratio > 1e9 {
            return Err(Error::out_of_range(
                "simulation.duration_s / simulation.dt_s",
                "<= 1e9 steps",
                ratio,
            ));
        }
        if self.controller_substeps == 0 {
            return Err(Error::out_of_range(
                "simulation.controller_period_s / simulation.dt_s",
                ">= 1",
                0.0,
            ));
        }
        Ok(())
    }

    /// Number of steps N = T / dt.
    pub fn n_steps(&self) -> usize {
        (self.duration_s / self.dt_s).round() as usize
    }

    /// The controller period (s).
    pub fn controller_period_s(&self) -> f64 {
        self.dt_s * self.controller_substeps as f64
    }

    /// The controller period as a discrete controller takes it: its RK4 substeps of dt.
    pub fn period(&self) -> Result<amfc_control::Period> {
        let substeps = u32::try_from(self.controller_substeps).map_err(|_| {
            Error::out_of_range(
                "simulation.controller_period_s / simulation.dt_s",
                "<= 4294967295",
                self.controller_substeps as f64,
            )
        })?;
        amfc_control::Period::new(self.dt_s, substeps).map_err(Error::from)
    }
}

/// Where a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinalState<S> {
    /// Time (s).
    pub t_s: f64,
    /// The plant's state there.
    pub x: S,
}

/// A discrete controller as the simulation samples it: the current (mA) for a measurement,
/// once per controller period, or an error that abandons the run. Every
/// [`amfc_control::Controller`] is one (`update`, which cannot fail); a controller written in
/// Python implements it to carry the exception out.
pub trait SampledController {
    /// The current for measurement `m` (the simulation limits it to the valve's range).
    fn sample(&mut self, m: &Measurement) -> Result<f64>;
}

impl<C: Controller> SampledController for C {
    #[inline(always)]
    fn sample(&mut self, m: &Measurement) -> Result<f64> {
        Ok(self.update(m))
    }
}

/// A discrete controller that computes in f32 (as on a single-precision FPU, e.g. a Cortex-M4F),
/// sampled by the f64 simulation: each measurement is rounded to f32 (t, r, v and a), the law
/// runs in f32 throughout, and its output is widened back to f64 exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinglePrecision<C>(pub C);

impl<C: Controller<f32>> SampledController for SinglePrecision<C> {
    #[inline(always)]
    fn sample(&mut self, m: &Measurement) -> Result<f64> {
        use amfc_control::Float;
        let m32 = Measurement::new(
            f32::from_f64(m.t_s),
            f32::from_f64(m.r_m_per_s),
            f32::from_f64(m.v_m_per_s),
            f32::from_f64(m.a_m_per_s2),
        );
        Ok(f64::from(self.0.update(&m32)))
    }
}

/// A command r(t) (m/s), one value per lane: [`Reference`] for one run, the lanes' steps for
/// many ([`crate::lanes`]).
pub trait Command<T: Real64> {
    /// r at time `t_s` (s).
    fn at(&self, t_s: f64) -> T;
}

impl Command<f64> for Reference {
    #[inline(always)]
    fn at(&self, t_s: f64) -> f64 {
        Reference::at(self, t_s)
    }
}

/// What the continuous loop gives its samples to, and what a failed check does: an
/// [`Observer`] of one run ([`ObserverSink`]: the run ends with the plant's error), or the lane
/// engine's scoring of N runs (a lane that fails is recorded and left, the others go on).
pub trait LoopSink<T: Real64> {
    /// Before the first sample: the run has `n_steps` steps of `dt_s` (samples k = 0..=N).
    fn start(&mut self, n_steps: usize, dt_s: f64) -> Result<()>;
    /// Sample `k`.
    fn sample(&mut self, k: usize, sample: &Sample<T>) -> Result<()>;
    /// A check after a step holds only where `valid` holds (the plant's state, or the model the
    /// controller follows), `failure(lane)` the error of a lane where it does not: an error
    /// ends the run, `Ok(false)` ends it without one (no lane left), `Ok(true)` goes on.
    fn failed(&mut self, valid: T::Mask, failure: &dyn Fn(usize) -> Error) -> Result<bool>;
    /// After the last sample of a run that finished.
    fn finish(&mut self) -> Result<()>;
}

/// The scalar engine's [`LoopSink`]: every sample to an [`Observer`]; a failed check is the
/// plant's error.
#[derive(Debug)]
pub struct ObserverSink<'o, O> {
    observer: &'o mut O,
    meta: RunMeta,
}

impl<'o, O: Observer> ObserverSink<'o, O> {
    /// Gives `observer` the samples of a run of `reference` whose controller saturates at
    /// `current_limit_ma` (mA; None for no limit to score).
    pub fn new(observer: &'o mut O, reference: &Reference, current_limit_ma: Option<f64>) -> Self {
        ObserverSink {
            observer,
            meta: RunMeta {
                n_steps: 0,
                dt_s: 0.0,
                reference_m_per_s: reference.nominal_m_per_s(),
                reference_kind: reference.kind(),
                current_limit_ma,
                samples_expected: 0,
            },
        }
    }
}

impl<O: Observer> LoopSink<f64> for ObserverSink<'_, O> {
    fn start(&mut self, n_steps: usize, dt_s: f64) -> Result<()> {
        self.meta.n_steps = n_steps;
        self.meta.dt_s = dt_s;
        self.meta.samples_expected = n_steps + 1;
        self.observer.on_start(&self.meta)
    }

    #[inline(always)]
    fn sample(&mut self, k: usize, sample: &Sample) -> Result<()> {
        self.observer.on_sample(k, sample)
    }

    #[cold]
    fn failed(&mut self, _valid: bool, failure: &dyn Fn(usize) -> Error) -> Result<bool> {
        Err(failure(0))
    }

    fn finish(&mut self) -> Result<()> {
        self.observer.on_finish()
    }
}

/// A plant, a command, a reference model (recorded as the model velocity when the controller
/// has none of its own) and a controller in continuous form on a time grid, in f64 (`T`, one
/// run) or f64 lanes (one run per lane).
#[derive(Debug, Clone, Copy)]
pub struct Simulation<'a, P: Plant<T>, C, R = Reference, T: Real64 = f64> {
    /// The plant.
    pub plant: &'a P,
    /// The reference model whose velocity is recorded (when the controller has none of its own).
    pub model: ReferenceModel<T>,
    /// r(t).
    pub reference: &'a R,
    /// The controller.
    pub controller: C,
    /// The time grid.
    pub timing: Timing,
    /// The plant's state at t = 0.
    pub initial_state: P::State,
    /// The controller's current limit (mA) the metrics count saturation against; None when
    /// there is none to count.
    pub current_limit_ma: Option<f64>,
}

impl<'a, T: Real64, P: Plant<T>, C, R: Command<T>> Simulation<'a, P, C, R, T> {
    /// `plant` driven by `controller` to follow `reference` on `timing`, from the plant's own
    /// initial state, with `model` the reference model recorded beside a controller that has
    /// none (the PID).
    pub fn new(
        plant: &'a P,
        model: ReferenceModel<T>,
        reference: &'a R,
        controller: C,
        timing: Timing,
    ) -> Self {
        Simulation {
            plant,
            model,
            reference,
            controller,
            timing,
            initial_state: plant.initial_state(),
            current_limit_ma: None,
        }
    }

    /// The same simulation from the plant state `x0` at t = 0.
    pub fn with_initial_state(mut self, x0: P::State) -> Self {
        self.initial_state = x0;
        self
    }

    /// The same simulation, its samples scored for saturation at `limit_ma` (mA).
    pub fn with_current_limit_ma(mut self, limit_ma: f64) -> Self {
        self.current_limit_ma = Some(limit_ma);
        self
    }

    /// The scenario's reference model one step of dt later (RK4 with r(t) at the stage times).
    #[inline(always)]
    fn step_monitor(&self, t_s: f64, x: &[T; 2]) -> [T; 2] {
        let mut rhs = ModelRhs {
            model: self.model,
            reference: self.reference,
        };
        rk4_step(&mut rhs, t_s, x, self.timing.dt_s)
    }
}

/// The closed loop's integrated state: the plant's and the controller's.
pub type LoopState<P, C, T = f64> = (
    <P as Plant<T>>::State,
    <C as ContinuousController<T>>::State,
);

impl<T: Real64, P: Plant<T>, C: ContinuousController<T>, R: Command<T>> Simulation<'_, P, C, R, T> {
    /// What the controller measures at (t, x): r(t), and the plant's v and dv/dt.
    #[inline(always)]
    pub fn measure(&self, t_s: f64, x: &LoopState<P, C, T>) -> (Measurement<T>, PlantOutputs<T>) {
        let out = self.plant.outputs(t_s, &x.0);
        (
            Measurement::new(t_s, self.reference.at(t_s), out.v_m_per_s, out.a_m_per_s2),
            out,
        )
    }

    /// The closed loop's state at t = 0.
    pub fn initial_loop_state(&self) -> LoopState<P, C, T> {
        (self.initial_state, self.controller.initial_state())
    }

    /// d/dt of the loop state at a stage, with the current `u_ma` held.
    #[inline(always)]
    fn derivative(&self, t_s: f64, x: &LoopState<P, C, T>, u_ma: T) -> LoopState<P, C, T> {
        let dxp = self.plant.derivative(t_s, &x.0, u_ma);
        let (v, a) = self.plant.sensed(t_s, &x.0, &dxp);
        let m = Measurement::new(t_s, self.reference.at(t_s), v, a);
        (dxp, self.controller.derivative(&x.1, &m, u_ma))
    }

    /// One RK4 step of dt from (t, x). With held sampling the current `u_ma` (computed by the
    /// controller at the start of the controller period) is applied in all four stages; with
    /// per-stage sampling the controller is evaluated in each stage and `u_ma` is ignored.
    #[inline(always)]
    pub fn step(&self, t_s: f64, x: &LoopState<P, C, T>, u_ma: T) -> LoopState<P, C, T> {
        let dt = self.timing.dt_s;
        match self.timing.sampling {
            Sampling::Held => rk4_step(&mut HeldRhs { sim: self, u_ma }, t_s, x, dt),
            Sampling::PerStage => rk4_step(&mut PerStageRhs { sim: self }, t_s, x, dt),
        }
    }

    /// Runs from the initial state over the grid, giving `sink` samples k = 0..=N; the plant
    /// and the controller are copied into the loop first (the sink's calls are opaque, and the
    /// optimiser must otherwise assume they change what the references point to, and reload
    /// the constants every step).
    pub fn run_into<S: LoopSink<T>>(&self, sink: &mut S) -> Result<FinalState<P::State>>
    where
        P: Clone,
        C: Clone,
    {
        let plant = self.plant.clone();
        let local = Simulation {
            plant: &plant,
            model: self.model,
            reference: self.reference,
            controller: self.controller.clone(),
            timing: self.timing,
            initial_state: self.initial_state,
            current_limit_ma: self.current_limit_ma,
        };
        local.run_loop(sink)
    }

    /// The loop itself (inlined where it is instantiated: the lane engine compiles it for each
    /// instruction set).
    #[cfg_attr(not(debug_assertions), inline(always))]
    pub(crate) fn run_loop<S: LoopSink<T>>(&self, sink: &mut S) -> Result<FinalState<P::State>> {
        self.timing.validate()?;
        let dt = self.timing.dt_s;
        let n = self.timing.n_steps();
        sink.start(n, dt)?;
        let substeps = self.timing.controller_substeps;
        let per_stage = self.timing.sampling == Sampling::PerStage;
        let mut x = self.initial_loop_state();
        // The scenario's reference model, integrated only when the controller has none.
        let own_model = self.controller.reference_model_state(&x.1).is_some();
        let zero = T::lit(0.0);
        let mut monitor = [zero; 2];
        let mut u = zero;
        // Steps left until the controller's next update (a counter, not k % substeps: the
        // divider is shared with the square roots).
        let mut until_update = 0usize;
        let mut t_end = n as f64 * dt;
        for step in 0..=n {
            let t = step as f64 * dt;
            let (m, out) = self.measure(t, &x);
            if until_update == 0 || per_stage {
                u = self.controller.output(&x.1, &m);
                until_update = substeps;
            }
            until_update -= 1;
            let x_model = self
                .controller
                .reference_model_state(&x.1)
                .unwrap_or(monitor);
            sink.sample(step, &Sample::of(&m, &out, u, x_model))?;
            if step == n {
                break;
            }
            x = self.step(t, &x, u);
            if !own_model {
                monitor = self.step_monitor(t, &monitor);
            }
            // The model the controller follows (its own, or the one beside it) first: a
            // non-finite one (its RK4 step unstable at dt) is the cause of what the plant does
            // next, and a controller following it may well hold the plant finite.
            let x_model = self
                .controller
                .reference_model_state(&x.1)
                .unwrap_or(monitor);
            let model_ok = x_model[0].is_finite() & x_model[1].is_finite();
            if !model_ok.all()
                && !sink.failed(model_ok, &|lane| {
                    model_failure(&self.model, t + dt, &x_model, lane, dt)
                })?
            {
                t_end = t + dt;
                break;
            }
            // A non-finite controller state shows in the current, and so in the plant's state.
            let valid = self.plant.is_valid(&x.0);
            if !valid.all()
                && !sink.failed(valid, &|lane| self.plant.failure(t + dt, &x.0, lane, dt))?
            {
                t_end = t + dt;
                break;
            }
        }
        sink.finish()?;
        Ok(FinalState { t_s: t_end, x: x.0 })
    }
}

impl<P: Plant + Clone, C: ContinuousController + Clone> Simulation<'_, P, C> {
    /// Runs from the initial state over the grid, giving `observer` samples k = 0..=N; a state
    /// that fails the plant's check ends the run with the plant's error.
    pub fn run<O: Observer>(&self, observer: &mut O) -> Result<FinalState<P::State>> {
        let mut sink = ObserverSink::new(observer, self.reference, self.current_limit_ma);
        self.run_into(&mut sink)
    }
}

impl<T: Real64> Sample<T> {
    /// The sample of measurement `m` (t, r and what the controller read), the plant's outputs
    /// `out`, the current `u_ma` and the model state `x_model` ([v_m, dv_m/dt]); the spool is
    /// the current itself where the plant has none.
    #[inline(always)]
    pub fn of(m: &Measurement<T>, out: &PlantOutputs<T>, u_ma: T, x_model: [T; 2]) -> Self {
        Sample {
            t_s: m.t_s,
            r_m_per_s: m.r_m_per_s,
            v_model_m_per_s: x_model[0],
            v_m_per_s: out.v_m_per_s,
            a_m_per_s2: out.a_m_per_s2,
            p_l_pa: out.p_l_pa,
            i_ma: u_ma,
            f_load_n: out.f_load_n,
            a_model_m_per_s2: x_model[1],
            v_meas_m_per_s: m.v_m_per_s,
            a_meas_m_per_s2: m.a_m_per_s2,
            i_spool_ma: out.i_spool_ma.unwrap_or(u_ma),
        }
    }
}

/// The error of a run whose reference model (the one the controller follows) reached the
/// non-finite state `x_model` in `lane` after the step to `t_s` (of `dt_s`).
#[cold]
pub fn model_failure<T: Real64>(
    model: &ReferenceModel<T>,
    t_s: f64,
    x_model: &[T; 2],
    lane: usize,
    dt_s: f64,
) -> Error {
    let what = if x_model[0].lane(lane).is_finite() {
        "model acceleration dv_m/dt"
    } else {
        "model velocity v_m"
    };
    let scalar = ReferenceModel {
        a21: model.a21.lane(lane),
        a22: model.a22.lane(lane),
        b2: model.b2.lane(lane),
    };
    Error::ModelNonFinite {
        t_s,
        what: what.into(),
        fastest_rate_per_s: scalar.fastest_rate_per_s(),
        dt_s,
    }
}

// The right-hand sides as small structs whose `eval` is `#[inline(always)]`, so the four stages
// of a step inline into one block (a closure's body is left to the optimiser's judgement, and
// it measurably declined: 78 ns against 54 ns per AMFC step).

/// The closed loop with the current held over the step.
struct HeldRhs<'s, 'a, P: Plant<T>, C, R, T: Real64> {
    sim: &'s Simulation<'a, P, C, R, T>,
    u_ma: T,
}

impl<T: Real64, P: Plant<T>, C: ContinuousController<T>, R: Command<T>> Rhs<LoopState<P, C, T>>
    for HeldRhs<'_, '_, P, C, R, T>
{
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &LoopState<P, C, T>) -> LoopState<P, C, T> {
        self.sim.derivative(t_s, x, self.u_ma)
    }
}

/// The closed loop with the controller evaluated in every stage.
struct PerStageRhs<'s, 'a, P: Plant<T>, C, R, T: Real64> {
    sim: &'s Simulation<'a, P, C, R, T>,
}

impl<T: Real64, P: Plant<T>, C: ContinuousController<T>, R: Command<T>> Rhs<LoopState<P, C, T>>
    for PerStageRhs<'_, '_, P, C, R, T>
{
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &LoopState<P, C, T>) -> LoopState<P, C, T> {
        let (m, _) = self.sim.measure(t_s, x);
        let u = self.sim.controller.output(&x.1, &m);
        self.sim.derivative(t_s, x, u)
    }
}

/// The plant alone with its input held (the sampled loop's).
pub(crate) struct PlantRhs<'p, P> {
    pub(crate) plant: &'p P,
    pub(crate) u_ma: f64,
}

impl<P: Plant> Rhs<P::State> for PlantRhs<'_, P> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &P::State) -> P::State {
        self.plant.derivative(t_s, x, self.u_ma)
    }
}

/// The reference model driven by r(t).
pub(crate) struct ModelRhs<'r, R, T: Real64> {
    pub(crate) model: ReferenceModel<T>,
    pub(crate) reference: &'r R,
}

impl<T: Real64, R: Command<T>> Rhs<[T; 2]> for ModelRhs<'_, R, T> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &[T; 2]) -> [T; 2] {
        self.model.derivative(x, self.reference.at(t_s))
    }
}

/// Runs the reference model alone on the grid (the "model" of the paper's figures): its samples
/// carry the model's velocity and acceleration as v and a, with zero pressure, current and load.
/// Returns the model's final state [v_m, dv_m/dt].
pub fn simulate_model<O: Observer>(
    model: &ReferenceModel,
    reference: &Reference,
    timing: &Timing,
    observer: &mut O,
) -> Result<FinalState<[f64; 2]>> {
    timing.validate()?;
    let dt = timing.dt_s;
    let n = timing.n_steps();
    observer.on_start(&RunMeta {
        n_steps: n,
        dt_s: dt,
        reference_m_per_s: reference.nominal_m_per_s(),
        reference_kind: reference.kind(),
        current_limit_ma: None,
        samples_expected: n + 1,
    })?;
    let dynamics = *model;
    let mut x = [0.0; 2];
    let mut f = |t: f64, x: &[f64; 2]| dynamics.derivative(x, reference.at(t));
    for k in 0..=n {
        let t = k as f64 * dt;
        let sample = Sample {
            t_s: t,
            r_m_per_s: reference.at(t),
            v_model_m_per_s: x[0],
            v_m_per_s: x[0],
            a_m_per_s2: x[1],
            a_model_m_per_s2: x[1],
            v_meas_m_per_s: x[0],
            a_meas_m_per_s2: x[1],
            ..Sample::default()
        };
        observer.on_sample(k, &sample)?;
        if k < n {
            x = rk4_step(&mut f, t, &x, dt);
            if !(x[0].is_finite() && x[1].is_finite()) {
                return Err(model_failure(model, t + dt, &x, 0, dt));
            }
        }
    }
    observer.on_finish()?;
    Ok(FinalState {
        t_s: n as f64 * dt,
        x,
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use crate::observe::MemoryRecorder;
    use crate::plant::{LoadLaw, Servo, ServoParams, ServoPlant};
    use amfc_control::{Pid, PidGains};

    #[test]
    fn timing_is_validated() {
        assert!(Timing::new(50e-6, 0.2).is_ok());
        assert_eq!(
            Timing::new(0.0, 0.2).unwrap_err().to_string(),
            "simulation.dt_s must be finite and > 0 (got 0)"
        );
        assert_eq!(
            Timing::new(0.3, 0.2).unwrap_err().to_string(),
            "simulation.dt_s must be <= simulation.duration_s = 0.2 (got 0.3)"
        );
        let err = Timing::new(3e-5, 0.2).unwrap_err().to_string();
        assert!(err.contains("is not a whole number of steps"), "{err}");
    }

    #[test]
    fn runaway_is_an_error_with_the_time_and_a_suggested_dt() {
        // A very stiff servo (tiny volume) integrated at a coarse step.
        let params = ServoParams {
            total_volume_m3: 1e-8,
            ..ServoParams::paper()
        };
        let servo = Servo::new(params, LoadLaw::quadratic(4.9e6)).unwrap();
        let plant = ServoPlant::new(&servo);
        let model = ReferenceModel::second_order(165.44, 0.72).unwrap();
        let reference = Reference::step(0.015);
        let sim = Simulation::new(
            &plant,
            model,
            &reference,
            Pid::new(PidGains::paper(), 15.0).unwrap(),
            Timing::new(1e-3, 0.2).unwrap(),
        );
        let err = sim.run(&mut MemoryRecorder::new()).unwrap_err();
        match &err {
            Error::Diverged {
                t_s,
                suggested_dt_s,
                ..
            } => {
                assert!(*t_s > 0.0 && *t_s <= 0.2);
                assert!(*suggested_dt_s < 1e-3);
            }
            Error::NonFinite { .. } => {}
            other => panic!("unexpected {other}"),
        }
        assert!(err.to_string().contains("t = "), "{err}");
    }
}
