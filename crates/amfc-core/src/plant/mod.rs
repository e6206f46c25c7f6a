//! The plant seam: [`Plant`], what the simulation needs of any plant (its state, the state's
//! derivative under a held input, what its sensors read, whether the state still means
//! something), over f64 for one run and f64 lanes for many; and the paper's servo ([`servo`]:
//! [`ServoParams`], [`LoadLaw`], [`Servo`]) as its first implementation, with an ideal valve
//! ([`ServoPlant`]) or a valve with spool dynamics ([`valve`]: [`ValveModel`],
//! [`FirstOrderSpool`], [`SecondOrderSpool`]; [`valved`]: [`ValvedServoPlant`]).
//!
//! A user's own plant implements [`Plant`] and runs with any controller: the continuous loop
//! ([`crate::sim::Simulation`]) and the sampled one ([`crate::sampled::SampledRun`]) take it as
//! they take the servo; see `crates/amfc-core/examples/custom_plant.rs`.

pub mod servo;
pub mod valve;
pub mod valved;

pub use servo::{
    sign, CoefficientShape, ExponentShape, LoadLaw, LoadShape, PlantCoefficients, PlantState,
    Servo, ServoParams,
};
pub use valve::{FirstOrderSpool, SecondOrderSpool, Spool, ValveModel};
pub use valved::ValvedServoPlant;

use amfc_control::rk4::OdeState;
use amfc_control::Real64;

use crate::error::{Error, Result};
use crate::plausibility::{farthest_outside, plant_values, PLANT_RANGES};

/// What the sensors and the recorder read from a plant at an instant. The acceleration is the
/// state's own (eqn 3 for the servo), never a function of the input, so reading it needs no
/// current. One value per lane for SIMD lanes (the lane engine, [`crate::lanes`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantOutputs<T = f64> {
    /// Piston velocity v (m/s).
    pub v_m_per_s: T,
    /// Piston acceleration dv/dt (m/s^2).
    pub a_m_per_s2: T,
    /// Load pressure P_l (Pa); 0 for a plant that has none.
    pub p_l_pa: T,
    /// Load force F_l (N) of eqn 45 (the external force F_ext not included); 0 for a plant that
    /// has none.
    pub f_load_n: T,
    /// The valve spool's current-equivalent position i_s (mA) when the plant models the spool
    /// ([`ValvedServoPlant`]); None when the input acts at once (the recorder then takes the
    /// input itself).
    pub i_spool_ma: Option<T>,
}

/// A plant the simulation integrates by RK4: `dx/dt = f(t, x, u)` with the input u (the valve
/// current, mA, for the servo) held over each step, in f64 or in f64 lanes (`T`, one run per
/// lane).
///
/// What a plant must say is its state, its derivative and its outputs; the rest has defaults:
/// `sensed` reads the outputs, `is_valid` asks for a finite state.
pub trait Plant<T: Real64 = f64> {
    /// The state x (an array of `T`, or parts of one).
    type State: OdeState<Scalar = T>;

    /// The state at t = 0 unless the caller gives another.
    fn initial_state(&self) -> Self::State;

    /// dx/dt at time `t_s` and state `x` with the input `u_ma` held.
    fn derivative(&self, t_s: f64, x: &Self::State, u_ma: T) -> Self::State;

    /// What the sensors and the recorder read at time `t_s` and state `x`.
    fn outputs(&self, t_s: f64, x: &Self::State) -> PlantOutputs<T>;

    /// What a velocity and an acceleration sensor read at time `t_s` and state `x`, whose
    /// derivative `dxdt` is at hand (inside the RK4 stages): (v (m/s), dv/dt (m/s^2)). The
    /// default reads [`Plant::outputs`]; a plant whose dv/dt is an entry of `dxdt` says so.
    #[inline(always)]
    fn sensed(&self, t_s: f64, x: &Self::State, dxdt: &Self::State) -> (T, T) {
        let _ = dxdt;
        let out = self.outputs(t_s, x);
        (out.v_m_per_s, out.a_m_per_s2)
    }

    /// True, per lane, where the state `x` after a step is still a physical state; the default
    /// asks for every entry to be finite. Where it is false the run ends with
    /// [`Plant::failure`].
    #[inline(always)]
    fn is_valid(&self, x: &Self::State) -> T::Mask {
        x.is_finite()
    }

    /// The error for lane `lane` (0 for one run) of `x`, a state that failed
    /// [`Plant::is_valid`] after a step to `t_s` taken with step `dt_s`: the time, what went
    /// wrong, and where it can, a step that would do.
    #[cold]
    fn failure(&self, t_s: f64, x: &Self::State, lane: usize, dt_s: f64) -> Error {
        let _ = (x, lane, dt_s);
        Error::NonFinite {
            t_s,
            what: "plant state".into(),
        }
    }
}

/// The paper's servo on any of its valves as a [`Plant`] a driver can hold and send across
/// threads ([`ServoPlant`], [`ValvedServoPlant`]), with the one input from outside a servo takes
/// besides the current: an external force (an FMU's `f_ext_n`).
pub trait ServoFamily: Plant<State: Send> + Clone + std::fmt::Debug + Send + 'static {
    /// Holds the external force `f_n` (N) on the piston from now on.
    fn hold_external_force_n(&mut self, f_n: f64);
}

impl ServoFamily for ServoPlant {
    fn hold_external_force_n(&mut self, f_n: f64) {
        ServoPlant::hold_external_force_n(self, f_n);
    }
}

impl<S: Spool<State: Send> + std::fmt::Debug + Send + 'static> ServoFamily for ValvedServoPlant<S> {
    fn hold_external_force_n(&mut self, f_n: f64) {
        ValvedServoPlant::hold_external_force_n(self, f_n);
    }
}

/// Something built or run on the plant of a scenario's valve, whichever it is
/// ([`crate::scenario::Scenario::on_valve_plant`] matches the valve once and hands it here).
pub trait WithPlant {
    /// What it gives.
    type Output;
    /// It, on `plant`.
    fn with<P: ServoFamily>(self, plant: P) -> Self::Output;
}

/// The check of one run's state `x` after a step to `t_s` of `dt_s`: Ok where
/// [`Plant::is_valid`] holds, else its [`Plant::failure`].
#[inline(always)]
pub fn check<P: Plant>(plant: &P, t_s: f64, x: &P::State, dt_s: f64) -> Result<()> {
    if plant.is_valid(x) {
        Ok(())
    } else {
        Err(plant.failure(t_s, x, 0, dt_s))
    }
}

/// Names of the servo's states, for error messages.
const SERVO_STATE_NAMES: [&str; 2] = ["piston velocity v", "load pressure P_l"];

/// The paper's servo as a [`Plant`] over f64 (one run) or f64 lanes (one run per lane), with
/// its constants folded once ([`PlantCoefficients`]) and its runaway limits: beyond 100 times
/// the fastest free piston (full current, no load, a drop of 2 Ps) or 100 times the supply
/// pressure, the state is a numerical blow-up, not physics.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoPlant<T = f64> {
    k: PlantCoefficients<T>,
    v_limit_m_per_s: T,
    p_limit_pa: T,
    /// A step that keeps RK4 stable on this servo ([`stable_dt_s`]), for the message of a run
    /// that blows up (s).
    stable_dt_s: T,
    /// An external force held from outside (N), added to the load's F_ext(t) (an FMU's input
    /// `f_ext_n`); None when nothing is held.
    held_force_n: Option<T>,
    /// What a failure's message blames, per lane (read only when a run fails).
    blame: Blame<T>,
}

/// The facts behind a failure's message, one per lane (lane types hold numbers, so the culprit's
/// key is its index in [`PLANT_RANGES`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Blame<T> {
    /// A Ps, the most force the actuator can push with (N).
    capacity_n: T,
    /// The largest |F_ext| of the load's external force table (N), 0 without one.
    table_force_n: T,
    /// The index in [`PLANT_RANGES`] of the value farthest outside its typical range; NaN
    /// when every value is typical.
    culprit_key: T,
    /// That value.
    culprit_value: T,
}

impl Blame<f64> {
    fn of(servo: &Servo) -> Self {
        let p = &servo.params;
        let named: Vec<(&str, f64)> = PLANT_RANGES
            .iter()
            .map(|r| r.key)
            .zip(plant_values(p))
            .collect();
        let culprit = farthest_outside(&named).and_then(|(key, value, _)| {
            Some((PLANT_RANGES.iter().position(|r| r.key == key)?, value))
        });
        Blame {
            capacity_n: p.piston_area_m2 * p.supply_pressure_pa,
            table_force_n: servo
                .load
                .external_force_table()
                .map_or(0.0, |t| t.max_abs_value()),
            culprit_key: culprit.map_or(f64::NAN, |(i, _)| i as f64),
            culprit_value: culprit.map_or(f64::NAN, |(_, v)| v),
        }
    }
}

impl ServoPlant<f64> {
    /// The plant of `servo` (validated by [`Servo::new`]).
    pub fn new(servo: &Servo) -> Self {
        let p = &servo.params;
        let v_max = p.flow_gain * p.current_limit_ma * (2.0 * p.supply_pressure_pa).sqrt()
            / p.piston_area_m2;
        ServoPlant {
            k: servo.coefficients(),
            v_limit_m_per_s: 100.0 * v_max,
            p_limit_pa: 100.0 * p.supply_pressure_pa,
            stable_dt_s: stable_dt_s(servo),
            held_force_n: None,
            blame: Blame::of(servo),
        }
    }

    /// Holds the external force `f_n` (N, positive against positive motion) on the piston from
    /// now on, on top of the load's F_ext(t) if it has one: an FMU's input `f_ext_n`, set before
    /// each communication step. A held 0 gives the same numbers as none.
    pub fn hold_external_force_n(&mut self, f_n: f64) {
        self.held_force_n = Some(f_n);
    }
}

impl<T: Real64> ServoPlant<T> {
    /// One lane type from one plant per lane: lane `i` is `lane(i)`'s (a force held from
    /// outside is not carried: the lanes run scenarios, not FMUs).
    pub fn gather(lane: impl Fn(usize) -> ServoPlant<f64>) -> Self {
        let field = |f: &dyn Fn(&ServoPlant<f64>) -> f64| T::from_fn(|i| f(&lane(i)));
        ServoPlant {
            k: PlantCoefficients::gather(|i| lane(i).k),
            v_limit_m_per_s: field(&|p| p.v_limit_m_per_s),
            p_limit_pa: field(&|p| p.p_limit_pa),
            stable_dt_s: field(&|p| p.stable_dt_s),
            held_force_n: None,
            blame: Blame {
                capacity_n: field(&|p| p.blame.capacity_n),
                table_force_n: field(&|p| p.blame.table_force_n),
                culprit_key: field(&|p| p.blame.culprit_key),
                culprit_value: field(&|p| p.blame.culprit_value),
            },
        }
    }

    /// (F_l, dv/dt) at time `t_s` and state `x` (N, m/s^2): eqn 3 with the load, the load's
    /// external force and the held one.
    #[inline(always)]
    pub fn load_and_acceleration(&self, t_s: f64, x: PlantState<T>) -> (T, T) {
        let k = &self.k;
        let f_load_n = k.load_force_n(t_s, x.v_m_per_s);
        let a = match self.held_force_n {
            None => k.acceleration_at_m_per_s2(t_s, x, f_load_n),
            Some(held) => {
                let net = k.net_force_n(x, f_load_n);
                let net = match k.load.external_force_n(t_s) {
                    None => net,
                    Some(f_ext) => net - f_ext,
                };
                (net - held) * k.inv_mass_per_kg
            }
        };
        (f_load_n, a)
    }

    /// The folded constants.
    pub fn coefficients(&self) -> &PlantCoefficients<T> {
        &self.k
    }

    /// The runaway limits [`Plant::is_valid`] holds the state to: |v| (m/s) and |P_l| (Pa).
    pub fn runaway_limits(&self) -> (T, T) {
        (self.v_limit_m_per_s, self.p_limit_pa)
    }

    /// The plant value farthest outside its typical range in `lane` (the likely cause of a plant
    /// no time step can integrate), if any.
    pub(crate) fn culprit(&self, lane: usize) -> Option<(String, f64)> {
        let key = self.blame.culprit_key.lane(lane);
        key.is_finite().then(|| {
            (
                PLANT_RANGES[key as usize].key.to_string(),
                self.blame.culprit_value.lane(lane),
            )
        })
    }
}

impl<T: Real64> Plant<T> for ServoPlant<T> {
    /// [v (m/s), P_l (Pa)].
    type State = [T; 2];

    #[inline(always)]
    fn initial_state(&self) -> [T; 2] {
        [T::lit(0.0); 2]
    }

    /// Eqn 3's acceleration and the pressure rate of eqns 1-2 with the valve terms of the
    /// current `u_ma` ([`PlantCoefficients::held_valve`]: the same in every stage of a step, so
    /// the optimiser computes them once).
    #[inline(always)]
    fn derivative(&self, t_s: f64, x: &[T; 2], u_ma: T) -> [T; 2] {
        let state = PlantState {
            v_m_per_s: x[0],
            p_l_pa: x[1],
        };
        let (_, a) = self.load_and_acceleration(t_s, state);
        let valve = self.k.held_valve(u_ma);
        [a, self.k.pressure_rate_held_pa_per_s(state, &valve)]
    }

    #[inline(always)]
    fn sensed(&self, _t_s: f64, x: &[T; 2], dxdt: &[T; 2]) -> (T, T) {
        (x[0], dxdt[0])
    }

    #[inline(always)]
    fn outputs(&self, t_s: f64, x: &[T; 2]) -> PlantOutputs<T> {
        let state = PlantState {
            v_m_per_s: x[0],
            p_l_pa: x[1],
        };
        let (f_load_n, a_m_per_s2) = self.load_and_acceleration(t_s, state);
        PlantOutputs {
            v_m_per_s: x[0],
            a_m_per_s2,
            p_l_pa: x[1],
            f_load_n,
            i_spool_ma: None,
        }
    }

    /// Finite and within the runaway limits.
    #[inline(always)]
    fn is_valid(&self, x: &[T; 2]) -> T::Mask {
        let [v, p] = *x;
        v.is_finite()
            & p.is_finite()
            & v.abs().le(self.v_limit_m_per_s)
            & p.abs().le(self.p_limit_pa)
    }

    /// Non-finite or beyond the runaway limits: the time, the state, and a time step that keeps
    /// RK4 stable.
    #[cold]
    fn failure(&self, t_s: f64, x: &[T; 2], lane: usize, dt_s: f64) -> Error {
        let x = [x[0].lane(lane), x[1].lane(lane)];
        let (v_max, p_max) = (self.v_limit_m_per_s.lane(lane), self.p_limit_pa.lane(lane));
        let (what, value, limit) = match x.iter().position(|v| !v.is_finite()) {
            Some(i) => (SERVO_STATE_NAMES[i], x[i], [v_max, p_max][i]),
            None if x[0].abs() > v_max => (SERVO_STATE_NAMES[0], x[0], v_max),
            None => (SERVO_STATE_NAMES[1], x[1], p_max),
        };
        // A force beyond what the actuator can push with drives the piston back whatever the
        // current: that is the cause, not the step.
        let capacity_n = self.blame.capacity_n.lane(lane);
        let force_n = self.blame.table_force_n.lane(lane)
            + self.held_force_n.map_or(0.0, |f| f.lane(lane).abs());
        if force_n > capacity_n {
            return Error::Overpowered {
                t_s,
                what: what.into(),
                value,
                limit,
                force_n,
                capacity_n,
            };
        }
        if !value.is_finite() {
            return Error::NonFinite {
                t_s,
                what: what.into(),
            };
        }
        Error::Diverged {
            t_s,
            what: what.into(),
            value,
            limit,
            suggested_dt_s: self.stable_dt_s.lane(lane).min(dt_s / 2.0),
            dt_s,
            culprit: self.culprit(lane),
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
    let load_damping = l.exponent * l.max_coefficient() * v_free.powf(l.exponent - 1.0);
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
mod tests {
    use super::*;
    use crate::observe::MemoryRecorder;
    use crate::scenario::{ControllerKind, Override, Scenario};

    const FIG4A: &str = include_str!("../../../../scenarios/fig4a.toml");

    /// The PID run of fig4a with `sets`: its error.
    fn pid_failure(sets: &[&str]) -> Error {
        let mut o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
        o.push(Override::parse(r#"controllers=["pid"]"#).unwrap());
        Scenario::parse(FIG4A, "fig4a", &o)
            .unwrap()
            .simulate(ControllerKind::Pid, &mut MemoryRecorder::new())
            .unwrap_err()
    }

    /// Issue 27, item 4: an external force beyond A Ps drives the piston back whatever the
    /// current; the message names it (and the actuator's A Ps), not an ever smaller dt (it
    /// said "try simulation.dt_s <= dt / 2" at every dt).
    #[test]
    fn a_force_beyond_what_the_actuator_can_push_is_named_not_the_step() {
        let force = "load.external_force={times_s=[0, 1], values_n=[1e9, 1e9]}";
        for dt in ["5e-5", "5e-7"] {
            let e = pid_failure(&[
                force,
                &format!("simulation.dt_s={dt}"),
                "simulation.duration_s=0.01",
            ]);
            assert!(matches!(e, Error::Overpowered { .. }), "{e}");
            let m = e.to_string();
            assert!(
                m.contains(
                    "the external force reaches 1e9 N (load.external_force), beyond A Ps = 10427 N"
                ) && m.contains("no time step helps")
                    && !m.contains("try simulation.dt_s"),
                "{m}"
            );
            assert!(!e.is_input_error());
        }
    }

    /// Issue 27, item 4: a step no run can take (beyond 1e9 steps, or 0) is not suggested; the
    /// message blames the plant value farthest outside its typical range instead.
    #[test]
    fn a_step_that_cannot_be_met_is_not_suggested_and_the_plant_value_is_blamed() {
        let e = pid_failure(&["plant.viscous_damping_n_s_per_m=1e80"]);
        let m = e.to_string();
        assert!(matches!(e, Error::Diverged { .. }), "{m}");
        assert!(
            m.contains("RK4 would need simulation.dt_s <= 5.34e-79 s, more than 1e9 times finer than the run's 5e-5 s, and a run takes at most 1e9 steps: the plant is too stiff for any step, so change it instead: plant.viscous_damping_n_s_per_m = 1e80 is 1e74 times the largest typical value, 1e6 N s/m (a unit typo?)"),
            "{m}"
        );
        assert!(!m.contains("try simulation.dt_s"), "{m}");
        // A suggestion of 0 (the plant's fastest rate overflowed) says so, with the fallback
        // advice when every plant value is typical.
        let zero = Error::Diverged {
            t_s: 5e-5,
            what: "piston velocity v".into(),
            value: 1e30,
            limit: 5.9,
            suggested_dt_s: 0.0,
            dt_s: 5e-5,
            culprit: None,
        };
        assert_eq!(
            zero.to_string(),
            "simulation diverged at t = 5e-5 s: piston velocity v = 1e30 exceeds 5.9; no time step keeps RK4 stable on this plant (its fastest rate is beyond f64): the plant is too stiff for any step, so change it instead: check the [plant] and [load] values (docs/scenario.md lists their typical ranges)"
        );
        // A step that can be met is still suggested.
        let e = pid_failure(&["plant.total_volume_m3=1e-9", "simulation.dt_s=1e-3"]);
        assert!(e.to_string().contains("(try simulation.dt_s <= "), "{e}");
    }
}
