//! The servo valve's spool dynamics (docs/model.md §11): the spool as a current-equivalent
//! state i_s (mA) driven by the held command u, [`Spool`] and its two models
//! [`FirstOrderSpool`] and [`SecondOrderSpool`], written once over [`Real`](amfc_control::Real); and
//! [`ValveModel`], the choice a scenario makes (`[valve]`), ideal by default.
//!
//! ```text
//! ideal:         i_s = u                                            (the paper)
//! first order:   di_s/dt = (u - i_s) / tau_v
//! second order:  d²i_s/dt² = w_v² (u - i_s) - 2 z_v w_v di_s/dt
//! orifice (1):   i_f = clamp(i_s, -i_max, +i_max) in place of i, including in sgn(i_f)
//! i_s(0) = di_s/dt(0) = 0
//! ```
//!
//! i_s itself is not clamped: it is the spool's state; only the flow the orifice passes is
//! limited by the stroke. RK4 integrates the spool with the plant, u held over the step;
//! its eigenvalues (-1/tau_v, or -z_v w_v +- i w_v sqrt(1 - z_v²)) must stay inside RK4's
//! stability region, so a scenario keeps |lambda| dt <= 2.5 ([`ValveModel::validate`]).

use amfc_control::rk4::OdeState;
use amfc_control::Real64;

use crate::error::{check_positive, Error, Num, Result};

/// Largest |lambda| dt the valve's fastest eigenvalue may reach: inside RK4's stability region
/// (2.785 on the real axis, 2.828 on the imaginary axis) with a margin.
pub const RK4_STABLE_LAMBDA_DT: f64 = 2.5;

/// The spool's dynamics: its states, the current-equivalent spool position i_s they give, and
/// their time derivative under the held command u.
pub trait Spool<T: Real64 = f64>: Copy {
    /// The spool's states (`[i_s]`, or `[i_s, di_s/dt]`).
    type State: OdeState<Scalar = T>;

    /// The states at t = 0: the spool centred and at rest.
    fn initial_state(&self) -> Self::State;

    /// The spool position i_s (mA, current-equivalent, not clamped) at state `s`.
    fn current_ma(&self, s: &Self::State) -> T;

    /// ds/dt at state `s` with the command `u_ma` (mA) held.
    fn derivative(&self, s: &Self::State, u_ma: T) -> Self::State;

    /// The modulus of the fastest eigenvalue of the spool's dynamics (1/s), for RK4's step.
    fn fastest_rate_per_s(&self) -> f64;
}

/// A first-order spool: di_s/dt = (u - i_s) / tau_v.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderSpool<T = f64> {
    /// Time constant tau_v (s), > 0; a servo valve's is typically 1 to 5 ms.
    pub time_constant_s: T,
}

impl FirstOrderSpool<f64> {
    /// A spool of time constant `time_constant_s` (finite, > 0; `valve.time_constant_s`).
    pub fn new(time_constant_s: f64) -> Result<Self> {
        check_positive("valve.time_constant_s", time_constant_s)?;
        Ok(FirstOrderSpool { time_constant_s })
    }

    /// The same spool in every lane of `T`.
    pub fn splat<T: Real64>(&self) -> FirstOrderSpool<T> {
        FirstOrderSpool {
            time_constant_s: T::splat(self.time_constant_s),
        }
    }
}

impl<T: Real64> Spool<T> for FirstOrderSpool<T> {
    type State = [T; 1];

    #[inline(always)]
    fn initial_state(&self) -> [T; 1] {
        [T::splat(0.0)]
    }

    #[inline(always)]
    fn current_ma(&self, s: &[T; 1]) -> T {
        s[0]
    }

    #[inline(always)]
    fn derivative(&self, s: &[T; 1], u_ma: T) -> [T; 1] {
        [(u_ma - s[0]) / self.time_constant_s]
    }

    fn fastest_rate_per_s(&self) -> f64 {
        1.0 / self.time_constant_s.lane(0)
    }
}

/// A second-order spool: d²i_s/dt² = w_v² (u - i_s) - 2 z_v w_v di_s/dt, states [i_s, di_s/dt].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrderSpool<T = f64> {
    /// Natural frequency w_v (rad/s), > 0; a Moog-class servo valve's 90 degree phase lies near
    /// 100 to 300 Hz (w_v about 600 to 2000 rad/s).
    pub natural_frequency_rad_per_s: T,
    /// Damping ratio z_v, > 0; typically 0.5 to 0.9.
    pub damping_ratio: T,
}

impl SecondOrderSpool<f64> {
    /// A spool of natural frequency `natural_frequency_rad_per_s` (finite, > 0;
    /// `valve.natural_frequency_rad_per_s`) and damping ratio `damping_ratio` (finite, > 0;
    /// `valve.damping_ratio`).
    pub fn new(natural_frequency_rad_per_s: f64, damping_ratio: f64) -> Result<Self> {
        check_positive(
            "valve.natural_frequency_rad_per_s",
            natural_frequency_rad_per_s,
        )?;
        check_positive("valve.damping_ratio", damping_ratio)?;
        Ok(SecondOrderSpool {
            natural_frequency_rad_per_s,
            damping_ratio,
        })
    }

    /// The same spool in every lane of `T`.
    pub fn splat<T: Real64>(&self) -> SecondOrderSpool<T> {
        SecondOrderSpool {
            natural_frequency_rad_per_s: T::splat(self.natural_frequency_rad_per_s),
            damping_ratio: T::splat(self.damping_ratio),
        }
    }
}

impl<T: Real64> Spool<T> for SecondOrderSpool<T> {
    type State = [T; 2];

    #[inline(always)]
    fn initial_state(&self) -> [T; 2] {
        [T::splat(0.0); 2]
    }

    #[inline(always)]
    fn current_ma(&self, s: &[T; 2]) -> T {
        s[0]
    }

    #[inline(always)]
    fn derivative(&self, s: &[T; 2], u_ma: T) -> [T; 2] {
        let w = self.natural_frequency_rad_per_s;
        let two_z_w = T::splat(2.0) * self.damping_ratio * w;
        [s[1], w * w * (u_ma - s[0]) - two_z_w * s[1]]
    }

    /// w_v for z_v <= 1 (complex or double poles of modulus w_v), w_v (z_v + sqrt(z_v² - 1))
    /// for an overdamped spool (its faster real pole).
    fn fastest_rate_per_s(&self) -> f64 {
        let w = self.natural_frequency_rad_per_s.lane(0);
        let z = self.damping_ratio.lane(0);
        if z <= 1.0 {
            w
        } else {
            w * (z + (z * z - 1.0).sqrt())
        }
    }
}

/// The valve model a scenario uses (`[valve]`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ValveModel {
    /// i_s = u: the valve follows the current at once (the paper; `model = "ideal"`).
    #[default]
    Ideal,
    /// `model = "first_order"`.
    FirstOrder(FirstOrderSpool),
    /// `model = "second_order"`.
    SecondOrder(SecondOrderSpool),
}

impl ValveModel {
    /// The name of the model in a scenario file: `ideal`, `first_order`, `second_order`.
    pub fn name(&self) -> &'static str {
        match self {
            ValveModel::Ideal => "ideal",
            ValveModel::FirstOrder(_) => "first_order",
            ValveModel::SecondOrder(_) => "second_order",
        }
    }

    /// True for the paper's ideal valve.
    pub fn is_ideal(&self) -> bool {
        matches!(self, ValveModel::Ideal)
    }

    /// Checks that RK4 at step `dt_s` stays stable on the spool: tau_v >= dt / 2.5, or
    /// |lambda_fast| dt <= 2.5 with |lambda_fast| = w_v for z_v <= 1 (the error names the key,
    /// the bound and a step that would do).
    pub fn validate(&self, dt_s: f64) -> Result<()> {
        match self {
            ValveModel::Ideal => Ok(()),
            ValveModel::FirstOrder(s) => {
                let tau = s.time_constant_s;
                let least = dt_s / RK4_STABLE_LAMBDA_DT;
                if tau >= least {
                    Ok(())
                } else {
                    Err(Error::out_of_range(
                        "valve.time_constant_s",
                        format!(
                            ">= simulation.dt_s / {RK4_STABLE_LAMBDA_DT} = {} for RK4 to stay stable; a smaller simulation.dt_s (<= {}) allows it",
                            Num(least),
                            Num(tau * RK4_STABLE_LAMBDA_DT)
                        ),
                        tau,
                    ))
                }
            }
            ValveModel::SecondOrder(s) => {
                let rate = s.fastest_rate_per_s();
                if rate * dt_s <= RK4_STABLE_LAMBDA_DT {
                    return Ok(());
                }
                let w = s.natural_frequency_rad_per_s;
                // The largest w_v for this dt (rate is proportional to w_v).
                let most = RK4_STABLE_LAMBDA_DT / dt_s * (w / rate);
                let what = if s.damping_ratio <= 1.0 {
                    format!(
                        "<= {RK4_STABLE_LAMBDA_DT} / simulation.dt_s = {}",
                        Num(most)
                    )
                } else {
                    format!(
                        "<= {} so that w_v (z_v + sqrt(z_v^2 - 1)) simulation.dt_s <= {RK4_STABLE_LAMBDA_DT} (overdamped spool)",
                        Num(most)
                    )
                };
                Err(Error::out_of_range(
                    "valve.natural_frequency_rad_per_s",
                    format!(
                        "{what} for RK4 to stay stable; a smaller simulation.dt_s (<= {}) allows it",
                        Num(RK4_STABLE_LAMBDA_DT / rate)
                    ),
                    w,
                ))
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results are compared exactly
mod tests {
    use super::*;
    use amfc_control::rk4::rk4_step;

    /// The largest |i_s - u (1 - exp(-t / tau))| over 10 ms from rest at step `dt`.
    fn first_order_step_error(dt: f64) -> f64 {
        let spool = FirstOrderSpool::new(2e-3).unwrap();
        let u = 5.0;
        let mut s = spool.initial_state();
        let mut worst: f64 = 0.0;
        for k in 1..=(0.01 / dt).round() as usize {
            s = rk4_step(
                &mut |_t: f64, s: &[f64; 1]| spool.derivative(s, u),
                0.0,
                &s,
                dt,
            );
            let exact = u * (1.0 - (-(k as f64) * dt / 2e-3).exp());
            worst = worst.max((spool.current_ma(&s) - exact).abs());
        }
        worst
    }

    #[test]
    fn the_first_order_spool_follows_its_closed_form_step_response() {
        // RK4's global error on a lag is of order u (dt/tau)^4 / 120: 1.6e-8 mA at dt / tau =
        // 0.025, falling 16-fold when dt halves.
        let coarse = first_order_step_error(5e-5);
        let fine = first_order_step_error(2.5e-5);
        assert!(coarse < 2e-8, "{coarse:e}");
        let ratio = coarse / fine;
        assert!((13.0..19.0).contains(&ratio), "error ratio {ratio}");
    }

    #[test]
    fn the_second_order_spool_has_unit_dc_gain_and_its_damping() {
        let spool = SecondOrderSpool::new(1000.0, 0.7).unwrap();
        let mut s = spool.initial_state();
        let mut peak: f64 = 0.0;
        for _ in 0..4000 {
            s = rk4_step(
                &mut |_t: f64, s: &[f64; 2]| spool.derivative(s, 10.0),
                0.0,
                &s,
                1e-5,
            );
            peak = peak.max(s[0]);
        }
        assert!((s[0] - 10.0).abs() < 1e-9, "{}", s[0]);
        // Overshoot of a second-order step: exp(-pi z / sqrt(1 - z^2)) = 4.6 % at z = 0.7.
        let overshoot = (peak - 10.0) / 10.0;
        let expect = (-std::f64::consts::PI * 0.7 / (1.0f64 - 0.49).sqrt()).exp();
        assert!((overshoot - expect).abs() < 1e-4, "{overshoot} vs {expect}");
    }

    #[test]
    fn rk4_bounds_name_the_key_the_bound_and_a_step() {
        let first = ValveModel::FirstOrder(FirstOrderSpool::new(1e-5).unwrap());
        assert_eq!(
            first.validate(5e-5).unwrap_err().to_string(),
            "valve.time_constant_s must be >= simulation.dt_s / 2.5 = 2e-5 for RK4 to stay stable; a smaller simulation.dt_s (<= 2.5e-5) allows it (got 1e-5)"
        );
        assert!(ValveModel::FirstOrder(FirstOrderSpool::new(2e-5).unwrap())
            .validate(5e-5)
            .is_ok());
        let second = ValveModel::SecondOrder(SecondOrderSpool::new(6e4, 0.7).unwrap());
        assert_eq!(
            second.validate(5e-5).unwrap_err().to_string(),
            "valve.natural_frequency_rad_per_s must be <= 2.5 / simulation.dt_s = 50000 for RK4 to stay stable; a smaller simulation.dt_s (<= 4.1666666666666665e-5) allows it (got 60000)"
        );
        assert!(
            ValveModel::SecondOrder(SecondOrderSpool::new(5e4, 0.7).unwrap())
                .validate(5e-5)
                .is_ok()
        );
        // Overdamped: the faster real pole decides.
        let over = ValveModel::SecondOrder(SecondOrderSpool::new(2e4, 2.0).unwrap());
        let msg = over.validate(5e-5).unwrap_err().to_string();
        assert!(msg.contains("overdamped"), "{msg}");
        assert_eq!(
            SecondOrderSpool::new(1000.0, 0.0).unwrap_err().to_string(),
            "valve.damping_ratio must be finite and > 0 (got 0)"
        );
        assert_eq!(
            FirstOrderSpool::new(f64::NAN).unwrap_err().to_string(),
            "valve.time_constant_s must be finite and > 0 (got NaN)"
        );
    }
}
