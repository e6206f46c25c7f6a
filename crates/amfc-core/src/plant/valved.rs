//! The paper's servo behind a valve with spool dynamics, as a [`Plant`]: [`ValvedServoPlant`],
//! state ([v, P_l], spool states) = [v, P_l, i_s] or [v, P_l, i_s, di_s/dt], the command u held
//! over each RK4 step (docs/model.md §11).
//!
//! ```text
//! dv/dt   = (A P_l - B v - F_l - F_ext) / M                                  (3)
//! dP_l/dt = (4 beta / V_t) (K_i i_f ssqrt(Ps - sgn(i_f) P_l) - A v - C_t P_l)    (1, 2)
//! i_f     = clamp(i_s, -i_max, +i_max)
//! spool   = [`Spool::derivative`] under u
//! ```
//!
//! The ideal valve keeps its own plant, [`ServoPlant`], and its own code path: a scenario picks
//! one of the three plants once per run ([`crate::plant::ValveModel`]).

use amfc_control::rk4::OdeState;

use super::servo::{PlantCoefficients, PlantState, Servo};
use super::valve::Spool;
use super::{Plant, PlantOutputs, ServoPlant};
use crate::error::Error;

/// The servo of [`ServoPlant`] with the spool `S` between the command and the orifice.
#[derive(Debug, Clone, PartialEq)]
pub struct ValvedServoPlant<S> {
    servo: ServoPlant,
    spool: S,
    /// Beyond this |i_s| (100 i_max) the spool state is a numerical blow-up (mA).
    spool_limit_ma: f64,
    /// A step that keeps RK4 stable on the servo (s), for the message of a runaway spool.
    servo_stable_dt_s: f64,
}

impl<S: Spool> ValvedServoPlant<S> {
    /// The plant of `servo` (validated by [`Servo::new`]) with the spool `spool`.
    pub fn new(servo: &Servo, spool: S) -> Self {
        ValvedServoPlant {
            servo: ServoPlant::new(servo),
            spool,
            spool_limit_ma: 100.0 * servo.params.current_limit_ma,
            servo_stable_dt_s: super::stable_dt_s(servo),
        }
    }

    /// Holds the external force `f_n` (N) on the piston from now on, as
    /// [`ServoPlant::hold_external_force_n`] does.
    pub fn hold_external_force_n(&mut self, f_n: f64) {
        self.servo.hold_external_force_n(f_n);
    }

    /// The spool.
    pub fn spool(&self) -> &S {
        &self.spool
    }

    #[inline(always)]
    fn k(&self) -> &PlantCoefficients {
        self.servo.coefficients()
    }
}

impl<S: Spool> Plant for ValvedServoPlant<S> {
    /// ([v (m/s), P_l (Pa)], the spool's states: i_s (mA) and, second order, di_s/dt (mA/s)).
    type State = ([f64; 2], S::State);

    #[inline(always)]
    fn initial_state(&self) -> Self::State {
        ([0.0; 2], self.spool.initial_state())
    }

    /// The servo's rates with the orifice at the spool's position, and the spool's under the
    /// command `u_ma`.
    #[inline(always)]
    fn derivative(&self, t_s: f64, x: &Self::State, u_ma: f64) -> Self::State {
        let k = self.k();
        let state = PlantState {
            v_m_per_s: x.0[0],
            p_l_pa: x.0[1],
        };
        let (_, a) = self.servo.load_and_acceleration(t_s, state);
        // pressure_rate_pa_per_s clamps the spool position to the stroke: i_f, and sgn(i_f).
        let dp = k.pressure_rate_pa_per_s(state, self.spool.current_ma(&x.1));
        ([a, dp], self.spool.derivative(&x.1, u_ma))
    }

    #[inline(always)]
    fn sensed(&self, _t_s: f64, x: &Self::State, dxdt: &Self::State) -> (f64, f64) {
        (x.0[0], dxdt.0[0])
    }

    #[inline(always)]
    fn outputs(&self, t_s: f64, x: &Self::State) -> PlantOutputs {
        PlantOutputs {
            i_spool_ma: Some(self.spool.current_ma(&x.1)),
            ..self.servo.outputs(t_s, &x.0)
        }
    }

    /// The servo's checks (non-finite, runaway) and the spool's: finite, |i_s| <= 100 i_max.
    #[inline(always)]
    fn is_valid(&self, x: &Self::State) -> bool {
        self.servo.is_valid(&x.0)
            && x.1.is_finite()
            && self.spool.current_ma(&x.1).abs() <= self.spool_limit_ma
    }

    #[cold]
    fn failure(&self, t_s: f64, x: &Self::State, lane: usize, dt_s: f64) -> Error {
        if !self.servo.is_valid(&x.0) {
            return self.servo.failure(t_s, &x.0, lane, dt_s);
        }
        let i_s = self.spool.current_ma(&x.1);
        if !i_s.is_finite() {
            return Error::NonFinite {
                t_s,
                what: "valve spool i_s".into(),
            };
        }
        let rk4 = super::valve::RK4_STABLE_LAMBDA_DT / self.spool.fastest_rate_per_s();
        Error::Diverged {
            t_s,
            what: "valve spool i_s (mA)".into(),
            value: i_s,
            limit: self.spool_limit_ma,
            suggested_dt_s: self.servo_stable_dt_s.min(rk4).min(dt_s / 2.0),
            dt_s,
            culprit: self.servo.culprit(0),
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results are compared exactly
mod tests {
    use super::*;
    use crate::plant::{check, FirstOrderSpool, LoadLaw, SecondOrderSpool, ServoParams};

    fn servo() -> Servo {
        Servo::new(ServoParams::paper(), LoadLaw::quadratic(4.9e6)).unwrap()
    }

    #[test]
    fn the_orifice_sees_the_spool_clamped_to_its_stroke() {
        let servo = servo();
        let ideal = ServoPlant::new(&servo);
        let plant = ValvedServoPlant::new(&servo, SecondOrderSpool::new(1000.0, 0.7).unwrap());
        let x2 = [0.01, 2e6];
        let k = ideal.coefficients();
        let state = PlantState {
            v_m_per_s: x2[0],
            p_l_pa: x2[1],
        };
        for (i_s, i_f) in [(6.0, 6.0), (20.0, 15.0), (-40.0, -15.0), (0.0, 0.0)] {
            // u = 3 mA is held, but the flow follows the spool: i_f = clamp(i_s), sgn(i_f) too.
            let d = plant.derivative(0.01, &(x2, [i_s, 0.0]), 3.0);
            assert_eq!(d.0[1], k.pressure_rate_pa_per_s(state, i_f), "i_s {i_s}");
            let dv = ideal.derivative(0.01, &x2, i_f)[0];
            assert_eq!(d.0[0], dv);
            // The spool's own rate: w^2 (u - i_s) at rest.
            assert_eq!(d.1, [0.0, 1000.0 * 1000.0 * (3.0 - i_s)]);
        }
        assert_eq!(
            plant.outputs(0.0, &(x2, [20.0, 0.0])).i_spool_ma,
            Some(20.0)
        );
        assert_eq!(ideal.outputs(0.0, &x2).i_spool_ma, None);
    }

    #[test]
    fn a_runaway_spool_is_an_error_with_the_time() {
        let plant = ValvedServoPlant::new(&servo(), FirstOrderSpool::new(1e-3).unwrap());
        assert!(check(&plant, 0.1, &([0.01, 1e6], [10.0]), 5e-5).is_ok());
        let err = check(&plant, 0.1, &([0.01, 1e6], [1e9]), 5e-5).unwrap_err();
        assert!(
            err.to_string().starts_with(
                "simulation diverged at t = 0.1 s: valve spool i_s (mA) = 1000000000 exceeds 1500"
            ),
            "{err}"
        );
        let err = check(&plant, 0.1, &([0.01, 1e6], [f64::NAN]), 5e-5).unwrap_err();
        assert!(err.to_string().contains("valve spool i_s"), "{err}");
        let err = check(&plant, 0.1, &([f64::NAN, 1e6], [0.0]), 5e-5).unwrap_err();
        assert!(err.to_string().contains("piston velocity"), "{err}");
    }
}
