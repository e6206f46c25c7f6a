//! Controllers behind one trait, [`Controller`]: the AMFC of eqn 28 and the HGMFC relay of eqn 27
//! ([`amfc::Amfc`]), the PID of eqn 46 ([`pid::Pid`]) and a constant current ([`open_loop::OpenLoop`]).
//!
//! A controller sees only what a real one would: the time, the reference, the measured piston
//! velocity and acceleration, and its own states (the reference model x_m and the integral of the
//! error), which the simulation integrates with the plant in the same RK4 step.

pub mod amfc;
pub mod open_loop;
pub mod pid;

use nalgebra::Vector2;

pub use amfc::{Amfc, AmfcLaw};
pub use open_loop::OpenLoop;
pub use pid::{Pid, PidGains};

/// What a controller measures at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlInput {
    /// Time t (s).
    pub t_s: f64,
    /// Reference velocity r (m/s).
    pub r_m_per_s: f64,
    /// Measured piston velocity v (m/s).
    pub v_m_per_s: f64,
    /// Measured piston acceleration dv/dt (m/s^2), eqn 3 at the current state.
    pub a_m_per_s2: f64,
    /// Reference-model state x_m = [v_m (m/s), dv_m/dt (m/s^2)].
    pub x_m: Vector2<f64>,
    /// Integral of the velocity error, ∫(r - v) dt (m).
    pub integral_error_m: f64,
}

/// A control law: the valve current from a measurement.
pub trait Controller {
    /// The commanded valve current (mA), already limited to the valve's +-u_max.
    fn current_ma(&self, input: &ControlInput) -> f64;

    /// d/dt of the integral-of-error state for velocity error `e_m_per_s` = r - v while the
    /// current `u_ma` is applied. Default: e (a plain integrator).
    #[inline(always)]
    fn integral_rate(&self, e_m_per_s: f64, _u_ma: f64) -> f64 {
        e_m_per_s
    }

    /// The current limit u_max this law saturates at (mA), used by the saturation metric.
    fn current_limit_ma(&self) -> f64;
}

/// Any of the built-in controllers, chosen at run time; dispatch is one predictable `match`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyController {
    /// AMFC or HGMFC.
    Amfc(Amfc),
    /// PID.
    Pid(Pid),
    /// Constant current.
    OpenLoop(OpenLoop),
}

impl Controller for AnyController {
    #[inline(always)]
    fn current_ma(&self, input: &ControlInput) -> f64 {
        match self {
            AnyController::Amfc(c) => c.current_ma(input),
            AnyController::Pid(c) => c.current_ma(input),
            AnyController::OpenLoop(c) => c.current_ma(input),
        }
    }

    #[inline(always)]
    fn integral_rate(&self, e_m_per_s: f64, u_ma: f64) -> f64 {
        match self {
            AnyController::Amfc(c) => c.integral_rate(e_m_per_s, u_ma),
            AnyController::Pid(c) => c.integral_rate(e_m_per_s, u_ma),
            AnyController::OpenLoop(c) => c.integral_rate(e_m_per_s, u_ma),
        }
    }

    fn current_limit_ma(&self) -> f64 {
        match self {
            AnyController::Amfc(c) => c.current_limit_ma(),
            AnyController::Pid(c) => c.current_limit_ma(),
            AnyController::OpenLoop(c) => c.current_limit_ma(),
        }
    }
}

/// `x` limited to +-`limit`.
#[inline]
pub(crate) fn saturate(x: f64, limit: f64) -> f64 {
    x.clamp(-limit, limit)
}
