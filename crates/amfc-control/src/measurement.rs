//! What a sensor set gives a controller at one sample instant: [`Measurement`].

use crate::real::{Float, Real};

/// The time, the command and what the sensors read: nothing of the controller's own state and
/// nothing of the plant's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<T: Real = f64> {
    /// Time t (s) of the sample, in the lanes' scalar type. Information only: a discrete
    /// controller advances by its own fixed period, not by differences of `t_s`.
    pub t_s: T::Scalar,
    /// Velocity command r (m/s).
    pub r_m_per_s: T,
    /// Measured piston velocity v (m/s).
    pub v_m_per_s: T,
    /// Measured (or estimated) piston acceleration dv/dt (m/s^2).
    pub a_m_per_s2: T,
}

impl<T: Real> Measurement<T> {
    /// A measurement at `t_s` of command `r`, velocity `v` and acceleration `a`.
    #[inline(always)]
    pub fn new(t_s: T::Scalar, r_m_per_s: T, v_m_per_s: T, a_m_per_s2: T) -> Self {
        Measurement {
            t_s,
            r_m_per_s,
            v_m_per_s,
            a_m_per_s2,
        }
    }

    /// True where r, v and a are all finite.
    #[inline(always)]
    pub fn is_finite(&self) -> T::Mask {
        self.r_m_per_s.is_finite() & self.v_m_per_s.is_finite() & self.a_m_per_s2.is_finite()
    }
}

impl<F: Float> Default for Measurement<F> {
    fn default() -> Self {
        let zero = F::lit(0.0);
        Measurement::new(zero, zero, zero, zero)
    }
}
