//! The sampled loop, written once: a discrete controller sampled once per controller period
//! through the sensors, its output limited to the valve's range and held over the period's RK4
//! steps of the plant (docs/model.md §11). The simulator ([`crate::scenario::Scenario`]'s real
//! loop and [`crate::scenario::Scenario::simulate_with`]), `amfc realtime` (on a wall clock) and
//! the FMUs (one communication step at a time) all drive the same three pieces:
//!
//! - [`PlantStepper`]: the plant on its grid, t_k = k dt, stepped one RK4 step at a time with
//!   the command held, the scenario's reference model beside it (the recorded model velocity);
//! - [`SampledLoop`]: the controller's side of one period ([`SampledLoop::period`]): what the
//!   sensors make of the plant's true measurement, the controller's decision on it, the limit
//!   to +-u_max and the hold ([`SampledLoop::period_on_reading`] when the sensing end's reading
//!   comes from a wire, `amfc realtime --plant udp:`);
//! - [`SampledRun`]: the two together, advanced sample by sample: [`SampledRun::sample`] arrives
//!   at t_k (running the period at a controller instant) and gives sample k,
//!   [`SampledRun::advance`] steps the plant to t_(k+1). A driver only chooses when to call them:
//!   the simulator straight through ([`SampledRun::run`]), the wall clock after each deadline,
//!   an FMU per communication step.
//!
//! Split at a wire (docs/hil.md), the plant's end is a [`PlantEnd`] (the stepper and the
//! sensing end of the sensors, the command from outside) and the controller's end a
//! [`SampledLoop`] driven by [`SampledLoop::period_on_reading`].
//!
//! Each of them owns what it needs (no borrows), so an FMU can keep one between calls and copy
//! it for `fmi2GetFMUstate`. Nothing here allocates after construction.

use amfc_control::{AnyObserver, CommandDelay, Measurement, ReferenceModel, StateObserver};

use crate::error::{Error, Result};
use crate::observe::{Observer, RunMeta, Sample};
use crate::plant::{check, Plant, PlantOutputs};
use crate::reference::Reference;
use crate::sensor::Sensors;
use crate::sim::{model_failure, FinalState, ModelRhs, PlantRhs, SampledController, Timing};
use amfc_control::rk4::rk4_step;

/// A plant on the simulation's time grid, stepped one RK4 step of dt at a time with the command
/// held, beside the scenario's reference model (for the recorded model velocity). Time is kept
/// as a step count, t_k = k dt, as in every run.
#[derive(Debug, Clone)]
pub struct PlantStepper<P: Plant> {
    plant: P,
    model: ReferenceModel,
    reference: Reference,
    dt_s: f64,
    step: u64,
    x: P::State,
    monitor: [f64; 2],
    /// Whether the model steps beside the plant (not for a plant alone: the plant FMU).
    with_model: bool,
}

impl<P: Plant> PlantStepper<P> {
    /// `plant` at t = 0 in state `x0`, stepped by `dt_s`, the command `reference` and the model
    /// `model` (at rest) beside it.
    pub fn new(
        plant: P,
        model: ReferenceModel,
        reference: Reference,
        dt_s: f64,
        x0: P::State,
    ) -> Self {
        PlantStepper {
            plant,
            model,
            reference,
            dt_s,
            step: 0,
            x: x0,
            monitor: [0.0; 2],
            with_model: true,
        }
    }

    /// The same plant without the model beside it (the plant FMU, which reports no model): the
    /// model's state stays at rest, and a model that would overflow is no failure of the plant.
    pub fn without_model(mut self) -> Self {
        self.with_model = false;
        self
    }

    /// The time t_k = k dt (s).
    #[inline(always)]
    pub fn t_s(&self) -> f64 {
        self.step as f64 * self.dt_s
    }

    /// The RK4 step dt (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Steps taken, k.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The plant, to change what it holds from outside (an FMU's external force).
    pub fn plant_mut(&mut self) -> &mut P {
        &mut self.plant
    }

    /// The command r(t).
    pub fn reference(&self) -> &Reference {
        &self.reference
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

    /// What the sensors and the recorder read now.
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

    /// The sample recorded now, for the measurement `read` the controller read (its v and a
    /// are recorded as `v_meas_m_per_s` and `a_meas_m_per_s2`; t and r are now's, the plant's
    /// own v and a are `v_m_per_s` and `a_m_per_s2`) and the applied current `u_ma`.
    #[inline(always)]
    pub fn sample(&self, read: &Measurement, u_ma: f64) -> Sample {
        let t = self.t_s();
        let shown = Measurement::new(t, self.reference.at(t), read.v_m_per_s, read.a_m_per_s2);
        Sample::of(&shown, &self.outputs(), u_ma, self.monitor)
    }

    /// One RK4 step of dt with the current `u_ma` held; the model steps beside it. A model that
    /// became non-finite ([`Error::ModelNonFinite`]), or a state that fails the plant's check,
    /// is an error with the time.
    #[inline(always)]
    pub fn step(&mut self, u_ma: f64) -> Result<()> {
        let t = self.t_s();
        let mut rhs = PlantRhs {
            plant: &self.plant,
            u_ma,
        };
        let x = rk4_step(&mut rhs, t, &self.x, self.dt_s);
        if self.with_model {
            let mut model = ModelRhs {
                model: self.model,
                reference: &self.reference,
            };
            self.monitor = rk4_step(&mut model, t, &self.monitor, self.dt_s);
        }
        self.step += 1;
        // The model first, as in the continuous loop: its overflow is the cause.
        if !(self.monitor[0].is_finite() && self.monitor[1].is_finite()) {
            return Err(model_failure(
                &self.model,
                self.t_s(),
                &self.monitor,
                0,
                self.dt_s,
            ));
        }
        check(&self.plant, self.t_s(), &x, self.dt_s)?;
        self.x = x;
        Ok(())
    }
}

/// The controller instants of a sampled loop: every `substeps`-th RK4 step from k = 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Instants {
    substeps: usize,
    /// Steps left until the next instant (a counter, not k % substeps: the divider is shared
    /// with the square roots).
    until_next: usize,
}

impl Instants {
    /// An instant every `substeps` (>= 1) steps, the first at k = 0.
    pub fn new(substeps: usize) -> Self {
        Instants {
            substeps: substeps.max(1),
            until_next: 0,
        }
    }

    /// Arrives at the next step: true when it is a controller instant. Call once per step, in
    /// order from k = 0.
    #[inline(always)]
    pub fn tick(&mut self) -> bool {
        let instant = self.until_next == 0;
        if instant {
            self.until_next = self.substeps;
        }
        self.until_next -= 1;
        instant
    }

    /// Back to k = 0.
    pub fn reset(&mut self) {
        self.until_next = 0;
    }
}

/// The controller's side of a sampled loop: once per controller period
/// ([`SampledLoop::period`]) the sensors read the plant's true measurement, a state observer
/// (when the loop has one) estimates v and dv/dt from the measured velocity and the delayed
/// command, the controller decides on that, and its output is limited to the valve's range and
/// held until the next period.
#[derive(Debug, Clone)]
pub struct SampledLoop<C> {
    sensors: Sensors,
    estimator: Option<Estimator>,
    controller: C,
    limit_ma: f64,
    instants: Instants,
    /// The command applied from the last instant (mA).
    u_ma: f64,
    /// What the controller read at the last instant: the sensors' v_meas, and the acceleration
    /// the controller used (the observer's a_hat when there is one).
    read: Measurement,
    /// The velocity the controller used at the last instant (m/s): the observer's v_hat, else
    /// v_meas.
    v_used_m_per_s: f64,
}

/// A state observer with the delay line of the commands it needs (docs/model.md §13): at
/// instant k it is given y_k = v_meas,k and u* = u_(k-1-D), the command that belongs to the
/// delayed measurement.
#[derive(Debug, Clone)]
struct Estimator {
    observer: AnyObserver,
    commands: CommandDelay<f64, Vec<f64>>,
}

impl<C: SampledController> SampledLoop<C> {
    /// `controller` through `sensors`, its output limited to +-`limit_ma` (mA), at an instant
    /// every `timing.controller_substeps` RK4 steps.
    pub fn new(sensors: Sensors, controller: C, limit_ma: f64, timing: &Timing) -> Self {
        SampledLoop {
            sensors,
            estimator: None,
            controller,
            limit_ma,
            instants: Instants::new(timing.controller_substeps),
            u_ma: 0.0,
            read: Measurement::default(),
            v_used_m_per_s: 0.0,
        }
    }

    /// The same loop with `observer` (from rest) between the sensors and the controller, fed
    /// u* through a delay line of `delay_periods` + 1 commands (D, the sensor's delay in
    /// controller periods).
    pub fn with_observer(
        mut self,
        mut observer: AnyObserver,
        delay_periods: usize,
    ) -> Result<Self> {
        observer.reset();
        let slots = vec![0.0; delay_periods.saturating_add(1)];
        self.estimator = Some(Estimator {
            observer,
            commands: CommandDelay::new(slots)?,
        });
        Ok(self)
    }

    /// Arrives at the next RK4 step with the plant's true measurement `truth` there: at a
    /// controller instant, one [`SampledLoop::period`]. Call once per step, in order from k = 0.
    #[inline(always)]
    pub fn arrive(&mut self, truth: &Measurement) -> Result<()> {
        if self.instants.tick() {
            self.period(truth)?;
        }
        Ok(())
    }

    /// One controller period from the true measurement `truth`: the sensors' reading
    /// ([`Sensors::measure`]); with an observer, its update on y_k = v_meas and u*, whose
    /// estimates (v_hat, a_hat) the controller reads in place of the sensors' v and a; the
    /// controller's output, limited to +-u_max and held (a non-finite output is an error naming
    /// the time). Returns the command (mA).
    #[inline(always)]
    pub fn period(&mut self, truth: &Measurement) -> Result<f64> {
        let sensed = self.sensors.sense(truth);
        self.period_on_reading(&sensed)
    }

    /// One controller period from the sensing end's reading `sensed` ([`Sensors::sense`], made
    /// here by [`SampledLoop::period`] or at the plant's end of a wire: `amfc realtime --plant
    /// udp:`): the controller's end of the sensors ([`Sensors::estimate`]); with an observer, its
    /// update on y_k = v_meas and u*, whose estimates (v_hat, a_hat) the controller reads in
    /// place of the sensors' v and a; the controller's output, limited to +-u_max and held.
    /// Returns the command (mA).
    #[inline(always)]
    pub fn period_on_reading(&mut self, sensed: &Measurement) -> Result<f64> {
        let measured = self.sensors.estimate(sensed);
        let used = match &mut self.estimator {
            None => measured,
            Some(e) => {
                let (v_hat, a_hat) = e.observer.update(measured.v_m_per_s, e.commands.delayed());
                Measurement::new(measured.t_s, measured.r_m_per_s, v_hat, a_hat)
            }
        };
        self.read = Measurement::new(
            measured.t_s,
            measured.r_m_per_s,
            measured.v_m_per_s,
            used.a_m_per_s2,
        );
        self.v_used_m_per_s = used.v_m_per_s;
        let raw_ma = self.controller.sample(&used)?;
        self.u_ma = limit(sensed.t_s, raw_ma, self.limit_ma)?;
        if let Some(e) = &mut self.estimator {
            e.commands.push(self.u_ma);
        }
        Ok(self.u_ma)
    }

    /// The command held since the last instant (mA).
    #[inline(always)]
    pub fn command_ma(&self) -> f64 {
        self.u_ma
    }

    /// What the controller read at the last instant (v_meas, and the acceleration it used;
    /// held in between).
    #[inline(always)]
    pub fn reading(&self) -> &Measurement {
        &self.read
    }

    /// The velocity the controller used at the last instant (m/s): the observer's v_hat, or
    /// v_meas without an observer.
    #[inline(always)]
    pub fn velocity_used_m_per_s(&self) -> f64 {
        self.v_used_m_per_s
    }

    /// The state observer, when the loop runs one.
    pub fn observer(&self) -> Option<&AnyObserver> {
        self.estimator.as_ref().map(|e| &e.observer)
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// The sensors.
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }
}

/// A controller's output `raw_ma` at time `t_s` limited to +-`limit_ma`, or the error of a
/// non-finite one.
#[inline(always)]
pub fn limit(t_s: f64, raw_ma: f64, limit_ma: f64) -> Result<f64> {
    if !raw_ma.is_finite() {
        return Err(Error::ControllerOutput { t_s, value: raw_ma });
    }
    Ok(raw_ma.clamp(-limit_ma, limit_ma))
}

/// The plant's end of a sampled loop split at a wire (`amfc plant-server`, docs/hil.md): the
/// plant on its grid ([`PlantStepper`]) and the sensing end of the sensors ([`Sensors::sense`]),
/// read at each controller instant; the command of each period comes from outside (the
/// controller at the other end), is limited to the valve's range and held over the period's RK4
/// steps, as [`SampledRun`] holds its own. With the controller's end on the wire's other side
/// ([`SampledLoop::period_on_reading`]) it is the same loop, in the same order, bit for bit.
#[derive(Debug, Clone)]
pub struct PlantEnd<P: Plant> {
    stepper: PlantStepper<P>,
    sensors: Sensors,
    substeps: usize,
    limit_ma: f64,
    /// What the sensing end gave at the last controller instant.
    sensed: Measurement,
}

impl<P: Plant> PlantEnd<P> {
    /// `stepper`'s plant read by `sensors` (their sensing end) at an instant every
    /// `timing.controller_substeps` RK4 steps, the command limited to +-`limit_ma` (mA); the
    /// sensors read at the stepper's t_k now (a controller instant: call it at k = 0).
    pub fn new(
        stepper: PlantStepper<P>,
        mut sensors: Sensors,
        limit_ma: f64,
        timing: &Timing,
    ) -> Self {
        let sensed = sensors.sense(&stepper.measurement());
        PlantEnd {
            stepper,
            sensors,
            substeps: timing.controller_substeps.max(1),
            limit_ma,
            sensed,
        }
    }

    /// What the sensing end gave at the last controller instant (t_k, r, v_meas and a_meas,
    /// NaN when the controller's end makes it).
    #[inline(always)]
    pub fn sensed(&self) -> &Measurement {
        &self.sensed
    }

    /// The plant's side.
    pub fn stepper(&self) -> &PlantStepper<P> {
        &self.stepper
    }

    /// The sample recorded now with the command `u_ma` (limited: what the plant would get).
    #[inline(always)]
    pub fn sample(&self, u_ma: f64) -> Result<Sample> {
        let u = limit(self.stepper.t_s(), u_ma, self.limit_ma)?;
        Ok(self.stepper.sample(&self.sensed, u))
    }

    /// One controller period with the command `u_ma` (limited to +-u_max; a non-finite one is
    /// an error naming the time) held: each RK4 step's sample to `observer` (k = the step's
    /// index), then the step; at the next instant the sensing end reads the plant again.
    #[inline(always)]
    pub fn period<O: Observer>(&mut self, u_ma: f64, observer: &mut O) -> Result<()> {
        let u = limit(self.stepper.t_s(), u_ma, self.limit_ma)?;
        for _ in 0..self.substeps {
            let k = usize::try_from(self.stepper.steps()).unwrap_or(usize::MAX);
            observer.on_sample(k, &self.stepper.sample(&self.sensed, u))?;
            self.stepper.step(u)?;
        }
        self.sensed = self.sensors.sense(&self.stepper.measurement());
        Ok(())
    }
}

/// A sampled run: the plant on its grid ([`PlantStepper`]) and the controller's side
/// ([`SampledLoop`]), advanced one RK4 step at a time. At each t_k the loop arrives first
/// (the period at a controller instant), then sample k is recorded, then the plant steps.
#[derive(Debug, Clone)]
pub struct SampledRun<P: Plant, C> {
    stepper: PlantStepper<P>,
    control: SampledLoop<C>,
    /// Whether the loop has arrived at the stepper's t_k.
    arrived: bool,
}

impl<P: Plant, C: SampledController> SampledRun<P, C> {
    /// The run of `stepper`'s plant under `control`, at the stepper's t_k (not yet arrived).
    pub fn new(stepper: PlantStepper<P>, control: SampledLoop<C>) -> Self {
        SampledRun {
            stepper,
            control,
            arrived: false,
        }
    }

    /// Arrives at t_k if it has not yet: the controller's period at an instant.
    #[inline(always)]
    pub fn arrive(&mut self) -> Result<()> {
        if !self.arrived {
            let truth = self.stepper.measurement();
            self.control.arrive(&truth)?;
            self.arrived = true;
        }
        Ok(())
    }

    /// Sample k at t_k (arriving first).
    #[inline(always)]
    pub fn sample(&mut self) -> Result<Sample> {
        self.arrive()?;
        Ok(self
            .stepper
            .sample(self.control.reading(), self.control.command_ma()))
    }

    /// One RK4 step to t_(k+1) with the held command (arriving at t_k first).
    #[inline(always)]
    pub fn advance(&mut self) -> Result<()> {
        self.arrive()?;
        self.stepper.step(self.control.command_ma())?;
        self.arrived = false;
        Ok(())
    }

    /// The whole run from here to step `n_steps`: samples k..=n_steps to `observer` (whose
    /// `on_start` the caller has called), then its `on_finish`.
    pub fn run_to<O: Observer>(&mut self, n_steps: u64, observer: &mut O) -> Result<()> {
        loop {
            let k = self.stepper.steps();
            observer.on_sample(usize::try_from(k).unwrap_or(usize::MAX), &self.sample()?)?;
            if k >= n_steps {
                break;
            }
            self.advance()?;
        }
        observer.on_finish()
    }

    /// Runs on `timing` from t = 0: samples k = 0..=N to `observer`; the run's metrics count
    /// saturation against the loop's limit. Where it ended.
    pub fn run<O: Observer>(
        &mut self,
        timing: &Timing,
        observer: &mut O,
    ) -> Result<FinalState<P::State>> {
        timing.validate()?;
        let n = timing.n_steps();
        let reference = self.stepper.reference();
        observer.on_start(&RunMeta {
            n_steps: n,
            dt_s: timing.dt_s,
            reference_m_per_s: reference.nominal_m_per_s(),
            reference_kind: reference.kind(),
            current_limit_ma: Some(self.control.limit_ma),
            samples_expected: n + 1,
        })?;
        self.run_to(n as u64, observer)?;
        Ok(FinalState {
            t_s: self.stepper.t_s(),
            x: *self.stepper.state(),
        })
    }

    /// The plant's side.
    pub fn stepper(&self) -> &PlantStepper<P> {
        &self.stepper
    }

    /// The plant's side, to change what its plant holds from outside (an FMU's input).
    pub fn stepper_mut(&mut self) -> &mut PlantStepper<P> {
        &mut self.stepper
    }

    /// The controller's side.
    pub fn control(&self) -> &SampledLoop<C> {
        &self.control
    }
}
