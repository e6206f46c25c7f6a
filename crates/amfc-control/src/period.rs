//! The fixed period of a discrete controller: [`Period`].

use crate::error::{positive, ParamError};
use crate::real::Float;

/// A controller period T = `substeps` x `step_s`: the controller samples once per period, and
/// its reference model is advanced over a period by `substeps` RK4 steps of `step_s` (the
/// simulation's dt), so that in the simulator it integrates on the plant's own grid. In the
/// controller's float type `F` (f64, or f32 on a single-precision target).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Period<F = f64> {
    step_s: F,
    substeps: u32,
}

impl<F: Float> Period<F> {
    /// `substeps` (>= 1) RK4 steps of `step_s` (finite, > 0) seconds each.
    pub fn new(step_s: F, substeps: u32) -> Result<Self, ParamError> {
        positive("simulation.dt_s", step_s)?;
        if substeps == 0 {
            return Err(ParamError {
                field: "simulation.controller_period_s / simulation.dt_s",
                bound: ">= 1",
                value: 0.0,
            });
        }
        Ok(Period { step_s, substeps })
    }

    /// A period of `period_s` seconds, integrated in one RK4 step.
    pub fn single(period_s: F) -> Result<Self, ParamError> {
        Self::new(period_s, 1)
    }

    /// `substeps` RK4 steps of `step_s`, unchecked: for constants known to be valid (a
    /// firmware's period, `step_s` finite and > 0, `substeps` >= 1).
    pub const fn new_unchecked(step_s: F, substeps: u32) -> Self {
        Period { step_s, substeps }
    }

    /// The RK4 step inside a period (s).
    #[inline(always)]
    pub fn step_s(&self) -> F {
        self.step_s
    }

    /// RK4 steps per period.
    #[inline(always)]
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    /// T = substeps x step (s).
    #[inline(always)]
    pub fn period_s(&self) -> F {
        self.step_s * F::from_f64(f64::from(self.substeps))
    }
}

impl Period<f64> {
    /// The paper's 50 us, one RK4 step.
    pub const fn paper() -> Self {
        Period {
            step_s: 50e-6,
            substeps: 1,
        }
    }

    /// The same period in the float type `G` (rounded to it).
    pub fn cast<G: Float>(&self) -> Period<G> {
        Period {
            step_s: G::from_f64(self.step_s),
            substeps: self.substeps,
        }
    }
}
