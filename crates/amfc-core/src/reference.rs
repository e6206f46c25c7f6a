//! The velocity reference r(t) fed to the reference model and to the PID: [`Reference`], and
//! its [`ReferenceKind`], which decides the metrics that apply (docs/model.md §9).

use amfc_control::Real64;

use crate::error::{check_finite, check_non_negative, check_positive, Result};
use crate::table::TimeTable;

/// A velocity command r(t) (m/s).
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// r = `velocity_m_per_s` for t >= `start_s`, 0 before (the paper: 0.015 m/s from t = 0).
    Step {
        /// Step height (m/s).
        velocity_m_per_s: f64,
        /// Step time (s).
        start_s: f64,
    },
    /// r = `rate_m_per_s2` t, until it reaches `velocity_m_per_s` (in magnitude), then constant.
    Ramp {
        /// Slope (m/s^2); its sign is taken from `velocity_m_per_s`.
        rate_m_per_s2: f64,
        /// Final velocity (m/s).
        velocity_m_per_s: f64,
    },
    /// r = `offset_m_per_s` + `amplitude_m_per_s` sin(2 pi f t).
    Sine {
        /// Mean (m/s).
        offset_m_per_s: f64,
        /// Amplitude (m/s).
        amplitude_m_per_s: f64,
        /// Frequency f (Hz).
        frequency_hz: f64,
    },
    /// r(t) from a table of (t (s), r (m/s)) points: linear between them, held outside, a
    /// repeated time a jump ([`TimeTable`]).
    Table(TimeTable),
}

/// What kind of command a run follows, without its numbers: it decides which metrics apply
/// (the step-response metrics only for a step and a ramp; gain and phase only for a sine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReferenceKind {
    /// A step at `start_s`.
    Step {
        /// The step's time (s): the rise, overshoot and settling are measured from it.
        start_s: f64,
    },
    /// A ramp to a final value.
    Ramp,
    /// A sine of frequency `frequency_hz` (Hz).
    Sine {
        /// f (Hz); 0 for a sine of zero amplitude (which has no gain or phase to measure).
        frequency_hz: f64,
    },
    /// A table.
    Table,
}

impl ReferenceKind {
    /// True for the commands that settle at a final value after a transient (step, ramp), whose
    /// runs the step-response metrics (rise, overshoot, settling, steady-state error) describe.
    pub fn has_step_response(&self) -> bool {
        matches!(self, ReferenceKind::Step { .. } | ReferenceKind::Ramp)
    }

    /// The scenario's name of the kind (`step`, `ramp`, `sine`, `table`).
    pub fn name(&self) -> &'static str {
        match self {
            ReferenceKind::Step { .. } => "step",
            ReferenceKind::Ramp => "ramp",
            ReferenceKind::Sine { .. } => "sine",
            ReferenceKind::Table => "table",
        }
    }
}

impl Reference {
    /// A step to `velocity_m_per_s` at t = 0.
    pub const fn step(velocity_m_per_s: f64) -> Self {
        Reference::Step {
            velocity_m_per_s,
            start_s: 0.0,
        }
    }

    /// Validates the reference's numbers (finite, rates > 0, frequencies >= 0).
    pub fn validate(&self) -> Result<()> {
        match *self {
            Reference::Step {
                velocity_m_per_s,
                start_s,
            } => {
                check_finite("reference.velocity_m_per_s", velocity_m_per_s)?;
                check_non_negative("reference.start_s", start_s)?;
            }
            Reference::Ramp {
                rate_m_per_s2,
                velocity_m_per_s,
            } => {
                check_positive("reference.rate_m_per_s2", rate_m_per_s2)?;
                check_finite("reference.velocity_m_per_s", velocity_m_per_s)?;
            }
            Reference::Sine {
                offset_m_per_s,
                amplitude_m_per_s,
                frequency_hz,
            } => {
                check_finite("reference.offset_m_per_s", offset_m_per_s)?;
                check_non_negative("reference.amplitude_m_per_s", amplitude_m_per_s)?;
                check_non_negative("reference.frequency_hz", frequency_hz)?;
            }
            // A table is validated when it is built.
            Reference::Table(_) => {}
        }
        Ok(())
    }

    /// The kind of command, for the metrics.
    pub fn kind(&self) -> ReferenceKind {
        match *self {
            Reference::Step { start_s, .. } => ReferenceKind::Step { start_s },
            Reference::Ramp { .. } => ReferenceKind::Ramp,
            // A sine without amplitude has no phase to measure: no gain and phase window.
            Reference::Sine {
                frequency_hz,
                amplitude_m_per_s,
                ..
            } => ReferenceKind::Sine {
                frequency_hz: if amplitude_m_per_s > 0.0 {
                    frequency_hz
                } else {
                    0.0
                },
            },
            Reference::Table(_) => ReferenceKind::Table,
        }
    }

    /// r(t) (m/s).
    #[inline]
    pub fn at(&self, t_s: f64) -> f64 {
        match self {
            &Reference::Step {
                velocity_m_per_s,
                start_s,
            } => step_at(velocity_m_per_s, start_s, t_s),
            &Reference::Ramp {
                rate_m_per_s2,
                velocity_m_per_s,
            } => (rate_m_per_s2 * t_s).min(velocity_m_per_s.abs()) * velocity_m_per_s.signum(),
            &Reference::Sine {
                offset_m_per_s,
                amplitude_m_per_s,
                frequency_hz,
            } => {
                offset_m_per_s
                    + amplitude_m_per_s * (2.0 * std::f64::consts::PI * frequency_hz * t_s).sin()
            }
            Reference::Table(table) => table.at(t_s),
        }
    }

    /// The value the metrics normalise by (y = v / r), and `amfc bode`'s default operating
    /// point: the final commanded velocity (m/s); a sine's mean; a table's last value.
    pub fn nominal_m_per_s(&self) -> f64 {
        match self {
            &Reference::Step {
                velocity_m_per_s, ..
            }
            | &Reference::Ramp {
                velocity_m_per_s, ..
            } => velocity_m_per_s,
            &Reference::Sine { offset_m_per_s, .. } => offset_m_per_s,
            Reference::Table(table) => table.last_value(),
        }
    }
}

/// The step's r(t) (m/s): `velocity_m_per_s` for t >= `start_s`, 0 before; over [`Real`](amfc_control::Real), so
/// the lane engine ([`crate::lanes`]) evaluates N steps at once with the same comparison.
#[inline(always)]
pub fn step_at<T: Real64>(velocity_m_per_s: T, start_s: T, t_s: f64) -> T {
    T::select(T::splat(t_s).ge(start_s), velocity_m_per_s, T::splat(0.0))
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;

    #[test]
    fn shapes_evaluate_as_documented() {
        let s = Reference::Step {
            velocity_m_per_s: 0.015,
            start_s: 0.01,
        };
        assert_eq!(s.at(0.0), 0.0);
        assert_eq!(s.at(0.01), 0.015);
        let r = Reference::Ramp {
            rate_m_per_s2: 1.0,
            velocity_m_per_s: -0.015,
        };
        assert!((r.at(0.005) + 0.005).abs() < 1e-15);
        assert!((r.at(1.0) + 0.015).abs() < 1e-15);
        let w = Reference::Sine {
            offset_m_per_s: 0.01,
            amplitude_m_per_s: 0.002,
            frequency_hz: 10.0,
        };
        assert!((w.at(0.025) - 0.012).abs() < 1e-12);
        assert!(Reference::Ramp {
            rate_m_per_s2: 0.0,
            velocity_m_per_s: 0.01
        }
        .validate()
        .is_err());
    }
}
