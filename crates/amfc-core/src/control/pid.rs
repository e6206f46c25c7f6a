//! The PID of eqn 46: `u = sat(Kp e + KI ∫e dt - Kd dv/dt)`, e = r - v.
//!
//! The derivative acts on the measured acceleration, so a step in r gives no derivative kick.
//! Optional anti-windup by clamping: the integrator stops while u is saturated and e has the sign
//! that would drive it further.

use super::{saturate, ControlInput, Controller};
use crate::error::{check_non_negative, check_positive, Result};

/// PID gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain Kp (mA/(m/s)); paper scenarios 5.2175e5.
    pub kp: f64,
    /// Integral gain KI (mA/m); paper scenarios 5.4550e4.
    pub ki: f64,
    /// Derivative gain Kd (mA s^2/m), on dv/dt; paper scenarios 0.66736.
    pub kd: f64,
}

impl PidGains {
    /// The ISE-tuned gains of RECONSTRUCTION §5.
    pub const fn paper() -> Self {
        PidGains {
            kp: 5.2175e5,
            ki: 5.4550e4,
            kd: 0.66736,
        }
    }
}

/// The PID controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    gains: PidGains,
    u_max_ma: f64,
    anti_windup: bool,
}

impl Pid {
    /// A PID with `gains` (each finite and >= 0) saturating at `u_max_ma` (> 0), no anti-windup.
    pub fn new(gains: PidGains, u_max_ma: f64) -> Result<Self> {
        check_non_negative("pid.kp", gains.kp)?;
        check_non_negative("pid.ki", gains.ki)?;
        check_non_negative("pid.kd", gains.kd)?;
        check_positive("plant.current_limit_ma", u_max_ma)?;
        Ok(Pid {
            gains,
            u_max_ma,
            anti_windup: false,
        })
    }

    /// Turns anti-windup by integrator clamping on or off.
    pub fn with_anti_windup(mut self, on: bool) -> Self {
        self.anti_windup = on;
        self
    }

    /// The gains.
    pub fn gains(&self) -> PidGains {
        self.gains
    }
}

impl Controller for Pid {
    #[inline(always)]
    fn current_ma(&self, input: &ControlInput) -> f64 {
        let e = input.r_m_per_s - input.v_m_per_s;
        let g = &self.gains;
        let u = g.kp * e + g.ki * input.integral_error_m - g.kd * input.a_m_per_s2;
        saturate(u, self.u_max_ma)
    }

    #[inline(always)]
    fn integral_rate(&self, e_m_per_s: f64, u_ma: f64) -> f64 {
        if self.anti_windup && u_ma.abs() >= self.u_max_ma && e_m_per_s * u_ma > 0.0 {
            0.0
        } else {
            e_m_per_s
        }
    }

    fn current_limit_ma(&self) -> f64 {
        self.u_max_ma
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;

    #[test]
    fn pid_terms_and_saturation() {
        let pid = Pid::new(
            PidGains {
                kp: 100.0,
                ki: 10.0,
                kd: 2.0,
            },
            15.0,
        )
        .unwrap();
        let input = ControlInput {
            r_m_per_s: 0.015,
            v_m_per_s: 0.01,
            a_m_per_s2: 0.5,
            integral_error_m: 0.1,
            ..Default::default()
        };
        let expect = 100.0 * 0.005 + 10.0 * 0.1 - 2.0 * 0.5;
        assert!((pid.current_ma(&input) - expect).abs() < 1e-12);
        let big = ControlInput {
            integral_error_m: 100.0,
            ..input
        };
        assert_eq!(pid.current_ma(&big), 15.0);
    }

    #[test]
    fn clamping_stops_the_integrator_only_when_it_would_wind_further() {
        let pid = Pid::new(PidGains::paper(), 15.0).unwrap();
        assert_eq!(pid.integral_rate(0.01, 15.0), 0.01);
        let clamped = pid.with_anti_windup(true);
        assert_eq!(clamped.integral_rate(0.01, 15.0), 0.0);
        assert_eq!(clamped.integral_rate(-0.01, 15.0), -0.01);
        assert_eq!(clamped.integral_rate(-0.01, -15.0), 0.0);
        assert_eq!(clamped.integral_rate(0.01, 14.0), 0.01);
    }

    #[test]
    fn rejects_negative_or_nan_gains() {
        let err = Pid::new(
            PidGains {
                kp: -1.0,
                ki: 0.0,
                kd: 0.0,
            },
            15.0,
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "pid.kp must be finite and >= 0 (got -1)");
        assert!(Pid::new(
            PidGains {
                kp: 1.0,
                ki: f64::NAN,
                kd: 0.0
            },
            15.0
        )
        .is_err());
    }
}
