//! The simulation: classical RK4 at a fixed step over the integrated state
//! `[v, P_l, x_m1, x_m2, ∫e]` (RECONSTRUCTION §1), driving an [`Observer`].
//!
//! Controller sampling ([`Sampling`]): `Held` computes u once at the start of each controller
//! period from the state there (a digital controller) and holds it through the RK4 stages;
//! `PerStage` recomputes u inside every stage (a continuous-time controller). The controller
//! period is an integer number of RK4 steps ([`Timing::controller_substeps`]).
//!
//! The step loop allocates nothing and does no I/O; a non-finite or runaway state ends the run
//! with an error that gives the time and a time step that keeps RK4 stable on the plant.

use nalgebra::{SVector, Vector2};

use crate::control::{ControlInput, Controller};
use crate::error::{check_positive, Error, Result};
use crate::model::ReferenceModel;
use crate::observe::{Observer, RunMeta, Sample};
use crate::plant::{HeldValve, PlantCoefficients, PlantState, Servo};
use crate::reference::Reference;
use crate::rk4::{rk4_step, Rhs};

/// The integrated state [v (m/s), P_l (Pa), x_m1 (m/s), x_m2 (m/s^2), ∫e (m)].
pub type SimState = SVector<f64, 5>;

/// Names of the entries of [`SimState`], for error messages.
const STATE_NAMES: [&str; 5] = [
    "piston velocity v",
    "load pressure P_l",
    "model velocity x_m1",
    "model acceleration x_m2",
    "integral of error",
];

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
}

/// Where a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinalState {
    /// Time (s).
    pub t_s: f64,
    /// The integrated state there.
    pub x: SimState,
}

/// A servo, its load, a reference model, a reference and a controller on a time grid.
#[derive(Debug, Clone, Copy)]
pub struct Simulation<'a, C> {
    /// The plant.
    pub servo: &'a Servo,
    /// The reference model.
    pub model: &'a ReferenceModel,
    /// r(t).
    pub reference: &'a Reference,
    /// The control law.
    pub controller: C,
    /// The time grid.
    pub timing: Timing,
}

impl<'a, C: Controller> Simulation<'a, C> {
    /// What the controller measures at (t, x): r(t), v, dv/dt from eqn 3, x_m and ∫e.
    #[inline(always)]
    pub fn input(&self, t_s: f64, x: &SimState) -> ControlInput {
        let k = self.servo.coefficients();
        let plant = plant_state(x);
        self.input_with(
            &k,
            t_s,
            x,
            k.acceleration_m_per_s2(plant, k.load_force_n(t_s, x[0])),
        )
    }

    #[inline(always)]
    fn input_with(
        &self,
        _k: &PlantCoefficients,
        t_s: f64,
        x: &SimState,
        a_m_per_s2: f64,
    ) -> ControlInput {
        ControlInput {
            t_s,
            r_m_per_s: self.reference.at(t_s),
            v_m_per_s: x[0],
            a_m_per_s2,
            x_m: Vector2::new(x[2], x[3]),
            integral_error_m: x[4],
        }
    }

    /// dX/dt at (t, x) with current `u_ma` (valve terms `valve`), piston acceleration `a` and
    /// reference `r` = r(t).
    #[inline(always)]
    fn derivative(
        &self,
        k: &PlantCoefficients,
        x: &SimState,
        r: f64,
        a: f64,
        u_ma: f64,
        valve: &HeldValve,
    ) -> SimState {
        let dp = k.pressure_rate_held_pa_per_s(plant_state(x), valve);
        let dxm = self.model.derivative(Vector2::new(x[2], x[3]), r);
        SimState::new(
            a,
            dp,
            dxm[0],
            dxm[1],
            self.controller.integral_rate(r - x[0], u_ma),
        )
    }

    /// dX/dt with the current held at `u_ma` (held sampling), its valve terms in `valve`.
    #[inline(always)]
    fn derivative_held(
        &self,
        k: &PlantCoefficients,
        t_s: f64,
        x: &SimState,
        u_ma: f64,
        valve: &HeldValve,
    ) -> SimState {
        let a = k.acceleration_m_per_s2(plant_state(x), k.load_force_n(t_s, x[0]));
        self.derivative(k, x, self.reference.at(t_s), a, u_ma, valve)
    }

    /// dX/dt with the controller evaluated at this stage (per-stage sampling).
    #[inline(always)]
    fn derivative_per_stage(&self, k: &PlantCoefficients, t_s: f64, x: &SimState) -> SimState {
        let a = k.acceleration_m_per_s2(plant_state(x), k.load_force_n(t_s, x[0]));
        let input = self.input_with(k, t_s, x, a);
        let u = self.controller.current_ma(&input);
        self.derivative(k, x, input.r_m_per_s, a, u, &k.held_valve(u))
    }

    /// One RK4 step of dt from (t, x). With held sampling the current `u_ma` (computed by the
    /// controller at the start of the controller period) is applied in all four stages; with
    /// per-stage sampling the controller is evaluated in each stage and `u_ma` is ignored.
    #[inline(always)]
    pub fn step(&self, t_s: f64, x: &SimState, u_ma: f64) -> SimState {
        self.step_with(&self.servo.coefficients(), t_s, x, u_ma)
    }

    #[inline(always)]
    fn step_with(&self, k: &PlantCoefficients, t_s: f64, x: &SimState, u_ma: f64) -> SimState {
        let dt = self.timing.dt_s;
        match self.timing.sampling {
            Sampling::Held => {
                let valve = k.held_valve(u_ma);
                rk4_step(
                    &mut Held {
                        sim: self,
                        k,
                        u_ma,
                        valve,
                    },
                    t_s,
                    x,
                    dt,
                )
            }
            Sampling::PerStage => rk4_step(&mut PerStage { sim: self, k }, t_s, x, dt),
        }
    }

    /// Runs from the zero state (v = P_l = 0, x_m = 0, ∫e = 0) over the grid, giving `observer`
    /// samples k = 0..=N.
    pub fn run<O: Observer>(&self, observer: &mut O) -> Result<FinalState> {
        self.timing.validate()?;
        let dt = self.timing.dt_s;
        let n = self.timing.n_steps();
        let substeps = self.timing.controller_substeps;
        let per_stage = self.timing.sampling == Sampling::PerStage;
        observer.on_start(&RunMeta {
            n_steps: n,
            dt_s: dt,
            reference_m_per_s: self.reference.nominal_m_per_s(),
            current_limit_ma: Some(self.controller.current_limit_ma()),
            samples_expected: n + 1,
        })?;
        let coefficients = self.servo.coefficients();
        let k = &coefficients;
        let limits = RunawayLimits::new(self.servo);
        let mut x = SimState::zeros();
        let mut u = 0.0;
        // Steps left until the controller's next update (a counter, not k % substeps: the
        // divider is shared with the square roots).
        let mut until_update = 0usize;
        for step in 0..=n {
            let t = step as f64 * dt;
            let f_load = k.load_force_n(t, x[0]);
            let a = k.acceleration_m_per_s2(plant_state(&x), f_load);
            let input = self.input_with(k, t, &x, a);
            if until_update == 0 || per_stage {
                u = self.controller.current_ma(&input);
                until_update = substeps;
            }
            until_update -= 1;
            observer.on_sample(step, &sample(&input, x[1], u, f_load))?;
            if step == n {
                break;
            }
            x = self.step_with(k, t, &x, u);
            limits.check(t + dt, &x, self.servo, dt)?;
        }
        observer.on_finish()?;
        Ok(FinalState {
            t_s: n as f64 * dt,
            x,
        })
    }
}

/// The closed-loop right-hand side with the current held.
struct Held<'s, 'a, C> {
    sim: &'s Simulation<'a, C>,
    k: &'s PlantCoefficients,
    u_ma: f64,
    valve: HeldValve,
}

impl<C: Controller> Rhs<5> for Held<'_, '_, C> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &SimState) -> SimState {
        self.sim
            .derivative_held(self.k, t_s, x, self.u_ma, &self.valve)
    }
}

/// The closed-loop right-hand side with the controller evaluated in every stage.
struct PerStage<'s, 'a, C> {
    sim: &'s Simulation<'a, C>,
    k: &'s PlantCoefficients,
}

impl<C: Controller> Rhs<5> for PerStage<'_, '_, C> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &SimState) -> SimState {
        self.sim.derivative_per_stage(self.k, t_s, x)
    }
}

#[inline(always)]
fn plant_state(x: &SimState) -> PlantState {
    PlantState {
        v_m_per_s: x[0],
        p_l_pa: x[1],
    }
}

#[inline(always)]
fn sample(input: &ControlInput, p_l_pa: f64, u: f64, f_load_n: f64) -> Sample {
    Sample {
        t_s: input.t_s,
        r_m_per_s: input.r_m_per_s,
        v_model_m_per_s: input.x_m[0],
        v_m_per_s: input.v_m_per_s,
        a_m_per_s2: input.a_m_per_s2,
        p_l_pa,
        i_ma: u,
        f_load_n,
        a_model_m_per_s2: input.x_m[1],
    }
}

/// Runs the reference model alone on the grid (the "model" of the paper's figures): its samples
/// carry the model's velocity and acceleration as v and a, with zero pressure, current and load.
pub fn simulate_model<O: Observer>(
    model: &ReferenceModel,
    reference: &Reference,
    timing: &Timing,
    observer: &mut O,
) -> Result<FinalState> {
    timing.validate()?;
    let dt = timing.dt_s;
    let n = timing.n_steps();
    observer.on_start(&RunMeta {
        n_steps: n,
        dt_s: dt,
        reference_m_per_s: reference.nominal_m_per_s(),
        current_limit_ma: None,
        samples_expected: n + 1,
    })?;
    let mut x = Vector2::zeros();
    let mut f = |t: f64, x: &Vector2<f64>| model.derivative(*x, reference.at(t));
    for k in 0..=n {
        let t = k as f64 * dt;
        let sample = Sample {
            t_s: t,
            r_m_per_s: reference.at(t),
            v_model_m_per_s: x[0],
            v_m_per_s: x[0],
            a_m_per_s2: x[1],
            a_model_m_per_s2: x[1],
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
        x: SimState::new(x[0], 0.0, x[0], x[1], 0.0),
    })
}

/// Bounds beyond which the state is a numerical blow-up, not physics.
#[derive(Debug, Clone, Copy)]
struct RunawayLimits {
    v_m_per_s: f64,
    p_l_pa: f64,
}

impl RunawayLimits {
    fn new(servo: &Servo) -> Self {
        let p = &servo.params;
        // 100x the fastest free piston (full current, no load, drop 2 Ps) and 100x the supply.
        let v_max = p.flow_gain * p.current_limit_ma * (2.0 * p.supply_pressure_pa).sqrt()
            / p.piston_area_m2;
        RunawayLimits {
            v_m_per_s: 100.0 * v_max,
            p_l_pa: 100.0 * p.supply_pressure_pa,
        }
    }

    #[inline(always)]
    fn check(&self, t_s: f64, x: &SimState, servo: &Servo, dt_s: f64) -> Result<()> {
        let finite = x.iter().all(|v| v.is_finite());
        if finite && x[0].abs() <= self.v_m_per_s && x[1].abs() <= self.p_l_pa {
            return Ok(());
        }
        Err(self.diagnose(t_s, x, servo, dt_s))
    }

    #[cold]
    fn diagnose(&self, t_s: f64, x: &SimState, servo: &Servo, dt_s: f64) -> Error {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Error::NonFinite {
                t_s,
                what: STATE_NAMES[i].into(),
            };
        }
        let (what, value, limit) = if x[0].abs() > self.v_m_per_s {
            (STATE_NAMES[0], x[0], self.v_m_per_s)
        } else {
            (STATE_NAMES[1], x[1], self.p_l_pa)
        };
        Error::Diverged {
            t_s,
            what: what.into(),
            value,
            limit,
            suggested_dt_s: stable_dt_s(servo).min(dt_s / 2.0),
        }
    }
}

/// A time step that keeps RK4 stable on the plant linearised at rest and on the load's damping
/// at the free velocity: |lambda| dt <= 1 for the fastest eigenvalue (RK4's stability region
/// reaches about 2.8 along both axes), so it is a conservative suggestion.
pub fn stable_dt_s(servo: &Servo) -> f64 {
    let p = &servo.params;
    let l = &servo.load;
    let stiff = 4.0 * p.bulk_modulus_pa / p.total_volume_m3;
    let k_e = p.leakage_m5_per_n_s
        + p.flow_gain * p.current_limit_ma / (2.0 * p.supply_pressure_pa.sqrt());
    // The fastest the piston can go with the valve fully open and no load (m/s).
    let v_free = p.flow_gain * p.current_limit_ma * p.supply_pressure_pa.sqrt() / p.piston_area_m2;
    let load_damping = l.exponent * (l.coefficient + l.amplitude) * v_free.powf(l.exponent - 1.0);
    let b = p.viscous_damping_n_s_per_m + load_damping;
    let a0 = stiff / p.mass_kg * (p.piston_area_m2.powi(2) + k_e * b);
    let a1 = b / p.mass_kg + stiff * k_e;
    // Roots of s^2 + a1 s + a0; the larger magnitude.
    let disc = a1 * a1 - 4.0 * a0;
    let fastest = if disc >= 0.0 {
        0.5 * (a1 + disc.sqrt())
    } else {
        a0.sqrt()
    };
    1.0 / fastest
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use crate::control::{Pid, PidGains};
    use crate::observe::MemoryRecorder;
    use crate::plant::{LoadLaw, ServoParams};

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
        let model = ReferenceModel::second_order(165.44, 0.72).unwrap();
        let reference = Reference::step(0.015);
        let sim = Simulation {
            servo: &servo,
            model: &model,
            reference: &reference,
            controller: Pid::new(PidGains::paper(), 15.0).unwrap(),
            timing: Timing::new(1e-3, 0.2).unwrap(),
        };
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
