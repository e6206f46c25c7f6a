//! The fixed period of a discrete controller: [`Period`].

use crate::error::{positive, ParamError};

/// A controller period T = `substeps` x `step_s`: the controller samples once per period, and
/// its reference model is advanced over a period by `substeps` RK4 steps of `step_s` (the
/// simulation's dt), so that in the simulator it integrates on the plant's own grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Period {
    step_s: f64,
    substeps: u32,
}

impl Period {
    /// `substeps` (>= 1) RK4 steps of `step_s` (finite, > 0) seconds each.
    pub fn new(step_s: f64, substeps: u32) -> Result<Self, ParamError> {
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
    pub fn single(period_s: f64) -> Result<Self, ParamError> {
        Self::new(period_s, 1)
    }

    /// The paper's 50 us, one RK4 step.
    pub const fn paper() -> Self {
        Period {
            step_s: 50e-6,
            substeps: 1,
        }
    }

    /// The RK4 step inside a period (s).
    #[inline(always)]
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// RK4 steps per period.
    #[inline(always)]
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    /// T = substeps x step (s).
    #[inline(always)]
    pub fn period_s(&self) -> f64 {
        self.step_s * f64::from(self.substeps)
    }
}
