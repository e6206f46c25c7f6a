//! The simulation: classical RK4 at a fixed step dt over any [`Plant`] and a controller, driving
//! an [`Observer`].
//!
//! Two ways to close the loop:
//! - [`Simulation::run`]: a controller in continuous form ([`ContinuousController`]), whose
//!   states (the AMFC's reference model, the PID's ∫e) are integrated with the plant in the same
//!   RK4 step (docs/model.md §1). This is the paper's loop and keeps its numbers. Controller
//!   sampling ([`Sampling`]): `Held` computes u once at the start of each controller period from
//!   the state there (a digital controller) and holds it through the RK4 stages; `PerStage`
//!   recomputes u inside every stage (a continuous-time controller).
//! - [`Simulation::run_sampled`]: a discrete controller ([`SampledController`]: any
//!   [`amfc_control::Controller`], a user's own, a Python object) sampled once per controller
//!   period with what the sensors read, its output limited to the valve's range and held;
//!   [`Simulation::run_sensed`] puts a sensor layer ([`Sensors`]: delay, noise, quantisation,
//!   a differentiated acceleration) between the plant and the controller, the real loop of
//!   docs/model.md §11.
//!
//! The controller period is an integer number of RK4 steps ([`Timing::controller_substeps`]).
//! The recorded model velocity is the controller's own reference model when it has one, and
//! otherwise the scenario's reference model integrated beside the plant.
//!
//! The step loop allocates nothing and does no I/O; a non-finite or runaway state ends the run
//! with an error that gives the time (and, for the servo, a time step that keeps RK4 stable).

use amfc_control::rk4::{rk4_step, Rhs};
use amfc_control::{ContinuousController, Controller, Measurement};

use crate::error::{check_positive, Error, Result};
use crate::model::ReferenceModel;
use crate::observe::{Observer, RunMeta, Sample};
use crate::plant::{Plant, PlantOutputs};
use crate::reference::Reference;
use crate::sensor::Sensors;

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

/// A plant, a reference, a reference model (recorded as the model velocity) and a controller
/// on a time grid.
#[derive(Debug, Clone, Copy)]
pub struct Simulation<'a, P: Plant, C> {
    /// The plant.
    pub plant: &'a P,
    /// The reference model whose velocity is recorded (when the controller has none of its own).
    pub model: &'a ReferenceModel,
    /// r(t).
    pub reference: &'a Reference,
    /// The controller.
    pub controller: C,
    /// The time grid.
    pub timing: Timing,
    /// The plant's state at t = 0.
    pub initial_state: P::State,
}

impl<'a, P: Plant, C> Simulation<'a, P, C> {
    /// `plant` driven by `controller` to follow `reference` on `timing`, from the plant's own
    /// initial state (zero for the servo).
    pub fn new(
        plant: &'a P,
        model: &'a ReferenceModel,
        reference: &'a Reference,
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
        }
    }

    /// The same simulation from the plant state `x0` at t = 0.
    pub fn with_initial_state(mut self, x0: P::State) -> Self {
        self.initial_state = x0;
        self
    }

    fn meta(&self) -> Result<RunMeta> {
        self.timing.validate()?;
        let n = self.timing.n_steps();
        Ok(RunMeta {
            n_steps: n,
            dt_s: self.timing.dt_s,
            reference_m_per_s: self.reference.nominal_m_per_s(),
            reference_kind: self.reference.kind(),
            current_limit_ma: Some(self.plant.current_limit_ma()),
            samples_expected: n + 1,
        })
    }

    /// The scenario's reference model one step of dt later (RK4 with r(t) at the stage times).
    #[inline(always)]
    fn step_monitor(&self, t_s: f64, x: &[f64; 2]) -> [f64; 2] {
        let mut rhs = ModelRhs {
            model: self.model.dynamics(),
            reference: self.reference,
        };
        rk4_step(&mut rhs, t_s, x, self.timing.dt_s)
    }
}

/// The closed loop's integrated state: the plant's and the controller's.
pub type LoopState<P, C> = (<P as Plant>::State, <C as ContinuousController>::State);

impl<P: Plant, C: ContinuousController> Simulation<'_, P, C> {
    /// What the controller measures at (t, x): r(t), and the plant's v and dv/dt.
    #[inline(always)]
    pub fn measure(&self, t_s: f64, x: &LoopState<P, C>) -> (Measurement, PlantOutputs) {
        let out = self.plant.outputs(t_s, &x.0);
        (
            Measurement::new(t_s, self.reference.at(t_s), out.v_m_per_s, out.a_m_per_s2),
            out,
        )
    }

    /// The closed loop's state at t = 0.
    pub fn initial_loop_state(&self) -> LoopState<P, C> {
        (self.initial_state, self.controller.initial_state())
    }

    /// d/dt of the loop state at a stage, with the plant input `input` of the current `u_ma`.
    #[inline(always)]
    fn derivative(
        &self,
        t_s: f64,
        x: &LoopState<P, C>,
        input: &P::Input,
        u_ma: f64,
    ) -> LoopState<P, C> {
        let dxp = self.plant.derivative(t_s, &x.0, input);
        let (v, a) = self.plant.sensed(&x.0, &dxp);
        let m = Measurement::new(t_s, self.reference.at(t_s), v, a);
        (dxp, self.controller.derivative(&x.1, &m, u_ma))
    }

    /// One RK4 step of dt from (t, x). With held sampling the current `u_ma` (computed by the
    /// controller at the start of the controller period) is applied in all four stages; with
    /// per-stage sampling the controller is evaluated in each stage and `u_ma` is ignored.
    #[inline(always)]
    pub fn step(&self, t_s: f64, x: &LoopState<P, C>, u_ma: f64) -> LoopState<P, C> {
        let dt = self.timing.dt_s;
        match self.timing.sampling {
            Sampling::Held => {
                let mut rhs = HeldRhs {
                    sim: self,
                    input: self.plant.input(u_ma),
                    u_ma,
                };
                rk4_step(&mut rhs, t_s, x, dt)
            }
            Sampling::PerStage => rk4_step(&mut PerStageRhs { sim: self }, t_s, x, dt),
        }
    }

    /// Runs from the initial state over the grid, giving `observer` samples k = 0..=N.
    pub fn run<O: Observer>(&self, observer: &mut O) -> Result<FinalState<P::State>>
    where
        P: Clone,
        C: Clone,
    {
        // Local copies: the observer's calls are opaque, and the optimiser must otherwise assume
        // they change what the references point to, and reload the constants every step.
        let plant = self.plant.clone();
        let local = Simulation {
            plant: &plant,
            model: self.model,
            reference: self.reference,
            controller: self.controller.clone(),
            timing: self.timing,
            initial_state: self.initial_state,
        };
        local.run_local(observer)
    }

    #[inline(always)]
    fn run_local<O: Observer>(&self, observer: &mut O) -> Result<FinalState<P::State>> {
        let meta = self.meta()?;
        observer.on_start(&meta)?;
        let dt = self.timing.dt_s;
        let n = meta.n_steps;
        let substeps = self.timing.controller_substeps;
        let per_stage = self.timing.sampling == Sampling::PerStage;
        let mut x = self.initial_loop_state();
        // The scenario's reference model, integrated only when the controller has none.
        let own_model = self.controller.reference_model_state(&x.1).is_some();
        let mut monitor = [0.0; 2];
        let mut u = 0.0;
        // Steps left until the controller's next update (a counter, not k % substeps: the
        // divider is shared with the square roots).
        let mut until_update = 0usize;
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
            let spool = self.plant.valve_spool_ma(&x.0).unwrap_or(u);
            observer.on_sample(step, &sample(&m, &out, u, x_model, spool))?;
            if step == n {
                break;
            }
            x = self.step(t, &x, u);
            if !own_model {
                monitor = self.step_monitor(t, &monitor);
            }
            // A non-finite controller state shows in the current, and so in the plant's state.
            self.plant.check(t + dt, &x.0, dt)?;
        }
        observer.on_finish()?;
        Ok(FinalState {
            t_s: n as f64 * dt,
            x: x.0,
        })
    }
}

impl<P: Plant, C: SampledController> Simulation<'_, P, C> {
    /// Runs the discrete controller from the initial state over the grid: at each controller
    /// instant it is given the measurement (t, r(t), v, dv/dt), its output is limited to the
    /// valve's +-u_max and held over the period's RK4 steps. Samples k = 0..=N go to `observer`.
    ///
    /// A controller error abandons the run with it; a non-finite output is an error naming the
    /// time. Held sampling only (a discrete controller has no per-stage reading). The plant is
    /// stepped by [`PlantStepper`], as it is on a wall clock and in an FMU. The same as
    /// [`Simulation::run_sensed`] with [`Sensors::ideal`].
    pub fn run_sampled<O: Observer>(&mut self, observer: &mut O) -> Result<FinalState<P::State>> {
        self.run_sensed(&mut Sensors::ideal(), observer)
    }

    /// [`Simulation::run_sampled`] with `sensors` between the plant and the controller: at each
    /// controller instant the true measurement goes through [`Sensors::measure`] (reset to
    /// k = 0 first), and the controller gets what it returns. The samples keep the true v and
    /// dv/dt (the metrics are of the true velocity) and record what the controller read
    /// (`v_meas_m_per_s`, `a_meas_m_per_s2`, held between controller instants) and the valve
    /// spool (`i_spool_ma`).
    pub fn run_sensed<O: Observer>(
        &mut self,
        sensors: &mut Sensors,
        observer: &mut O,
    ) -> Result<FinalState<P::State>> {
        if self.timing.sampling == Sampling::PerStage {
            return Err(Error::Inconsistent {
                field: "simulation.sampling".into(),
                message: "per_stage sampling needs a controller in continuous form; a sampled controller is held over its period".into(),
            });
        }
        let meta = self.meta()?;
        observer.on_start(&meta)?;
        sensors.reset();
        let n = meta.n_steps;
        let substeps = self.timing.controller_substeps;
        let mut stepper = PlantStepper::new(
            self.plant,
            self.model,
            self.reference,
            self.timing.dt_s,
            self.initial_state,
        );
        let mut u = 0.0;
        let mut read = Measurement::default();
        let mut until_update = 0usize;
        for step in 0..=n {
            let truth = stepper.measurement();
            if until_update == 0 {
                read = sensors.measure(&truth);
                u = stepper.limit(truth.t_s, self.controller.sample(&read)?)?;
                until_update = substeps;
            }
            until_update -= 1;
            // This step's t and r, with what the controller read at its last instant.
            let shown =
                Measurement::new(truth.t_s, truth.r_m_per_s, read.v_m_per_s, read.a_m_per_s2);
            observer.on_sample(step, &stepper.sample(&shown, u))?;
            if step == n {
                break;
            }
            stepper.step(u)?;
        }
        observer.on_finish()?;
        Ok(FinalState {
            t_s: stepper.t_s(),
            x: *stepper.state(),
        })
    }
}

/// A plant on the simulation's time grid, stepped one RK4 step of dt at a time with the current
/// held, beside the scenario's reference model (for the recorded model velocity): the loop
/// body of [`Simulation::run_sampled`], for loops that are driven from outside (a wall clock,
/// an FMU's `doStep`). Time is kept as a step count, t_k = k dt, as in every run.
#[derive(Debug, Clone)]
pub struct PlantStepper<'a, P: Plant> {
    plant: &'a P,
    model: amfc_control::ReferenceModel,
    reference: &'a Reference,
    dt_s: f64,
    step: u64,
    x: P::State,
    monitor: [f64; 2],
}

impl<'a, P: Plant> PlantStepper<'a, P> {
    /// `plant` at t = 0 in state `x0`, stepped by `dt_s`, the command `reference` and the model
    /// `model` (at rest) beside it.
    pub fn new(
        plant: &'a P,
        model: &ReferenceModel,
        reference: &'a Reference,
        dt_s: f64,
        x0: P::State,
    ) -> Self {
        PlantStepper {
            plant,
            model: model.dynamics(),
            reference,
            dt_s,
            step: 0,
            x: x0,
            monitor: [0.0; 2],
        }
    }

    /// The time t_k = k dt (s).
    #[inline(always)]
    pub fn t_s(&self) -> f64 {
        self.step as f64 * self.dt_s
    }

    /// Steps taken, k.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The plant's state.
    pub fn state(&self) -> &P::State {
        &self.x
    }

    /// The reference model's state [v_m (m/s), dv_m/dt (m/s^2)].
    pub fn model_state(&self) -> [f64; 2] {
        self.monitor
    }

    /// Back to t = 0 with the plant in state `x0` and the model at rest.
    pub fn reset(&mut self, x0: P::State) {
        self.step = 0;
        self.x = x0;
        self.monitor = [0.0; 2];
    }

    /// Puts back a state saved from this stepper: step count, plant and model state.
    pub fn restore(&mut self, step: u64, x: P::State, model_state: [f64; 2]) {
        self.step = step;
        self.x = x;
        self.monitor = model_state;
    }

    /// What the sensors read now.
    #[inline(always)]
    pub fn outputs(&self) -> PlantOutputs {
        self.plant.outputs(self.t_s(), &self.x)
    }

    /// The ideal sensors' measurement now: t, r(t), v and dv/dt.
    #[inline(always)]
    pub fn measurement(&self) -> Measurement {
        let t = self.t_s();
        let out = self.outputs();
        Measurement::new(t, self.reference.at(t), out.v_m_per_s, out.a_m_per_s2)
    }

    /// A controller's output `raw_ma` at time `t_s` limited to the valve's +-u_max, or the
    /// error of a non-finite one.
    #[inline(always)]
    pub fn limit(&self, t_s: f64, raw_ma: f64) -> Result<f64> {
        if !raw_ma.is_finite() {
            return Err(Error::ControllerOutput { t_s, value: raw_ma });
        }
        let limit = self.plant.current_limit_ma();
        Ok(raw_ma.clamp(-limit, limit))
    }

    /// The sample recorded now, for the measurement `m` the controller read (its t and r are
    /// now's; its v and a are recorded as `v_meas_m_per_s` and `a_meas_m_per_s2`, the plant's
    /// own as `v_m_per_s` and `a_m_per_s2`) and the applied current `u_ma`.
    #[inline(always)]
    pub fn sample(&self, m: &Measurement, u_ma: f64) -> Sample {
        let spool = self.plant.valve_spool_ma(&self.x).unwrap_or(u_ma);
        sample(m, &self.outputs(), u_ma, self.monitor, spool)
    }

    /// One RK4 step of dt with the current `u_ma` held; the model steps beside it. A state that
    /// is non-finite or runs away is an error with the time.
    #[inline(always)]
    pub fn step(&mut self, u_ma: f64) -> Result<()> {
        let t = self.t_s();
        let mut rhs = PlantRhs {
            plant: self.plant,
            input: self.plant.input(u_ma),
        };
        let x = rk4_step(&mut rhs, t, &self.x, self.dt_s);
        let mut model = ModelRhs {
            model: self.model,
            reference: self.reference,
        };
        self.monitor = rk4_step(&mut model, t, &self.monitor, self.dt_s);
        self.step += 1;
        self.plant.check(self.t_s(), &x, self.dt_s)?;
        self.x = x;
        Ok(())
    }
}

// The right-hand sides as small structs whose `eval` is `#[inline(always)]`, so the four stages
// of a step inline into one block (a closure's body is left to the optimiser's judgement, and
// it measurably declined: 78 ns against 54 ns per AMFC step).

/// The closed loop with the current held over the step.
struct HeldRhs<'s, 'a, P: Plant, C> {
    sim: &'s Simulation<'a, P, C>,
    input: P::Input,
    u_ma: f64,
}

impl<P: Plant, C: ContinuousController> Rhs<LoopState<P, C>> for HeldRhs<'_, '_, P, C> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &LoopState<P, C>) -> LoopState<P, C> {
        self.sim.derivative(t_s, x, &self.input, self.u_ma)
    }
}

/// The closed loop with the controller evaluated in every stage.
struct PerStageRhs<'s, 'a, P: Plant, C> {
    sim: &'s Simulation<'a, P, C>,
}

impl<P: Plant, C: ContinuousController> Rhs<LoopState<P, C>> for PerStageRhs<'_, '_, P, C> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &LoopState<P, C>) -> LoopState<P, C> {
        let (m, _) = self.sim.measure(t_s, x);
        let u = self.sim.controller.output(&x.1, &m);
        self.sim.derivative(t_s, x, &self.sim.plant.input(u), u)
    }
}

/// The plant alone with its input held (a sampled controller's loop).
struct PlantRhs<'p, P: Plant> {
    plant: &'p P,
    input: P::Input,
}

impl<P: Plant> Rhs<P::State> for PlantRhs<'_, P> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &P::State) -> P::State {
        self.plant.derivative(t_s, x, &self.input)
    }
}

/// The reference model driven by r(t).
struct ModelRhs<'r> {
    model: amfc_control::ReferenceModel,
    reference: &'r Reference,
}

impl Rhs<[f64; 2]> for ModelRhs<'_> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &[f64; 2]) -> [f64; 2] {
        self.model.derivative(x, self.reference.at(t_s))
    }
}

/// The sample of measurement `m` (t, r and what the controller read), the plant's outputs
/// `out`, the current `u`, the model state `x_model` and the spool position `spool_ma`.
#[inline(always)]
fn sample(m: &Measurement, out: &PlantOutputs, u: f64, x_model: [f64; 2], spool_ma: f64) -> Sample {
    Sample {
        t_s: m.t_s,
        r_m_per_s: m.r_m_per_s,
        v_model_m_per_s: x_model[0],
        v_m_per_s: out.v_m_per_s,
        a_m_per_s2: out.a_m_per_s2,
        p_l_pa: out.p_l_pa,
        i_ma: u,
        f_load_n: out.f_load_n,
        a_model_m_per_s2: x_model[1],
        v_meas_m_per_s: m.v_m_per_s,
        a_meas_m_per_s2: m.a_m_per_s2,
        i_spool_ma: spool_ma,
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
    let dynamics = model.dynamics();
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
            &model,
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
