//! The plant seam: [`Plant`], what the simulation needs of any plant (its state, the state's
//! derivative under a held input, what its sensors read), and the paper's servo
//! ([`servo`]: [`ServoParams`], [`LoadLaw`], [`Servo`]) as its first implementation, with an
//! ideal valve ([`ServoPlant`]) or a valve with spool dynamics ([`valve`]: [`ValveModel`],
//! [`FirstOrderSpool`], [`SecondOrderSpool`]; [`valved`]: [`ValvedServoPlant`]).
//!
//! A user's own plant implements [`Plant`] and runs on the scalar engine ([`crate::sim`]) with
//! any controller; see `examples/custom_controller.rs` and the tests of [`crate::sim`].

pub mod servo;
pub mod valve;
pub mod valved;

pub use servo::{
    sign, signed_sqrt, HeldValve, LoadLaw, PlantCoefficients, PlantState, Servo, ServoParams,
};
pub use valve::{FirstOrderSpool, SecondOrderSpool, Spool, ValveModel};
pub use valved::ValvedServoPlant;

use amfc_control::rk4::OdeState;

use crate::error::{Error, Result};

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
}

/// A plant the simulation integrates by RK4: `dx/dt = f(t, x, u)` with the valve current u held
/// over each step.
pub trait Plant {
    /// The state x (an array of f64, or parts of one).
    type State: OdeState<Scalar = f64>;

    /// The held current in the form the derivative wants it (for the servo, the valve terms of
    /// a clamped current, computed once per step; for a simple plant, the current itself).
    type Input: Copy;

    /// The state at t = 0 unless the caller gives another.
    fn initial_state(&self) -> Self::State;

    /// The held form of the current `u_ma` (mA).
    fn input(&self, u_ma: f64) -> Self::Input;

    /// dx/dt at time `t_s` and state `x` with the held input `u`.
    fn derivative(&self, t_s: f64, x: &Self::State, u: &Self::Input) -> Self::State;

    /// What a velocity and an acceleration sensor read at state `x`, whose derivative is `dxdt`
    /// (v (m/s), dv/dt (m/s^2)): used inside the RK4 stages, where the derivative is at hand.
    fn sensed(&self, x: &Self::State, dxdt: &Self::State) -> (f64, f64);

    /// What the sensors and the recorder read at time `t_s` and state `x`.
    fn outputs(&self, t_s: f64, x: &Self::State) -> PlantOutputs;

    /// The valve spool's current-equivalent position i_s (mA) at state `x` when the plant
    /// models the spool ([`ValvedServoPlant`]); None (the default) when the valve follows the
    /// held current at once, so the recorder takes the current itself.
    #[inline(always)]
    fn valve_spool_ma(&self, _x: &Self::State) -> Option<f64> {
        None
    }

    /// The valve's current limit (mA): a sampled controller's output is limited to it.
    fn current_limit_ma(&self) -> f64;

    /// Checks the state after a step to `t_s` taken with step `dt_s`: an error (with the time)
    /// when it is non-finite or has left every physically meaningful range. The default checks
    /// that every entry is finite.
    fn check(&self, t_s: f64, x: &Self::State, dt_s: f64) -> Result<()> {
        let _ = dt_s;
        if x.is_finite() {
            Ok(())
        } else {
            Err(Error::NonFinite {
                t_s,
                what: "plant state".into(),
            })
        }
    }
}

/// Names of the servo's states, for error messages.
const SERVO_STATE_NAMES: [&str; 2] = ["piston velocity v", "load pressure P_l"];

/// The paper's servo as a [`Plant`], with its constants folded once ([`PlantCoefficients`]) and
/// its runaway limits: beyond 100 times the fastest free piston (full current, no load, a drop
/// of 2 Ps) or 100 times the supply pressure, the state is a numerical blow-up, not physics.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoPlant {
    servo: Servo,
    k: PlantCoefficients,
    v_limit_m_per_s: f64,
    p_limit_pa: f64,
    /// An external force held from outside (N), added to the load's F_ext(t) (an FMU's input
    /// `f_ext_n`); None when nothing is held.
    held_force_n: Option<f64>,
}

impl ServoPlant {
    /// The plant of `servo` (validated by [`Servo::new`]).
    pub fn new(servo: &Servo) -> Self {
        let p = &servo.params;
        let v_max = p.flow_gain * p.current_limit_ma * (2.0 * p.supply_pressure_pa).sqrt()
            / p.piston_area_m2;
        ServoPlant {
            servo: servo.clone(),
            k: servo.coefficients(),
            v_limit_m_per_s: 100.0 * v_max,
            p_limit_pa: 100.0 * p.supply_pressure_pa,
            held_force_n: None,
        }
    }

    /// Holds the external force `f_n` (N, positive against positive motion) on the piston from
    /// now on, on top of the load's F_ext(t) if it has one: an FMU's input `f_ext_n`, set before
    /// each communication step. A held 0 gives the same numbers as none.
    pub fn hold_external_force_n(&mut self, f_n: f64) {
        self.held_force_n = Some(f_n);
    }

    /// The force held by [`ServoPlant::hold_external_force_n`] (N), if any.
    pub fn held_external_force_n(&self) -> Option<f64> {
        self.held_force_n
    }

    /// (F_l, dv/dt) at time `t_s` and state `x` (N, m/s^2): eqn 3 with the load, the load's
    /// external force and the held one.
    #[inline(always)]
    pub fn load_and_acceleration(&self, t_s: f64, x: PlantState) -> (f64, f64) {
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

    /// The servo.
    pub fn servo(&self) -> &Servo {
        &self.servo
    }

    /// Its folded constants.
    pub fn coefficients(&self) -> &PlantCoefficients {
        &self.k
    }

    /// The runaway limits [`Plant::check`] holds the state to: |v| (m/s) and |P_l| (Pa).
    pub fn runaway_limits(&self) -> (f64, f64) {
        (self.v_limit_m_per_s, self.p_limit_pa)
    }
}

impl Plant for ServoPlant {
    /// [v (m/s), P_l (Pa)].
    type State = [f64; 2];
    type Input = HeldValve;

    #[inline(always)]
    fn initial_state(&self) -> [f64; 2] {
        [0.0; 2]
    }

    #[inline(always)]
    fn input(&self, u_ma: f64) -> HeldValve {
        self.k.held_valve(u_ma)
    }

    #[inline(always)]
    fn derivative(&self, t_s: f64, x: &[f64; 2], u: &HeldValve) -> [f64; 2] {
        let state = PlantState {
            v_m_per_s: x[0],
            p_l_pa: x[1],
        };
        let (_, a) = self.load_and_acceleration(t_s, state);
        [a, self.k.pressure_rate_held_pa_per_s(state, u)]
    }

    #[inline(always)]
    fn sensed(&self, x: &[f64; 2], dxdt: &[f64; 2]) -> (f64, f64) {
        (x[0], dxdt[0])
    }

    #[inline(always)]
    fn outputs(&self, t_s: f64, x: &[f64; 2]) -> PlantOutputs {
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
        }
    }

    fn current_limit_ma(&self) -> f64 {
        self.servo.params.current_limit_ma
    }

    /// Non-finite or beyond the runaway limits: an error with the time and a time step that
    /// keeps RK4 stable.
    #[inline(always)]
    fn check(&self, t_s: f64, x: &[f64; 2], dt_s: f64) -> Result<()> {
        if x[0].is_finite()
            && x[1].is_finite()
            && x[0].abs() <= self.v_limit_m_per_s
            && x[1].abs() <= self.p_limit_pa
        {
            return Ok(());
        }
        Err(self.diagnose(t_s, x, dt_s))
    }
}

impl ServoPlant {
    #[cold]
    fn diagnose(&self, t_s: f64, x: &[f64; 2], dt_s: f64) -> Error {
        let (v_max, p_max) = (self.v_limit_m_per_s, self.p_limit_pa);
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Error::NonFinite {
                t_s,
                what: SERVO_STATE_NAMES[i].into(),
            };
        }
        let (what, value, limit) = if x[0].abs() > v_max {
            (SERVO_STATE_NAMES[0], x[0], v_max)
        } else {
            (SERVO_STATE_NAMES[1], x[1], p_max)
        };
        Error::Diverged {
            t_s,
            what: what.into(),
            value,
            limit,
            suggested_dt_s: stable_dt_s(&self.servo).min(dt_s / 2.0),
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
