//! Open loop: a constant valve current.

use super::{saturate, ControlInput, Controller};
use crate::error::{check_finite, check_positive, Result};

/// A constant current, limited to +-u_max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoop {
    current_ma: f64,
    u_max_ma: f64,
}

impl OpenLoop {
    /// Constant `current_ma` (finite; limited to +-`u_max_ma`).
    pub fn new(current_ma: f64, u_max_ma: f64) -> Result<Self> {
        check_finite("open_loop.current_ma", current_ma)?;
        check_positive("plant.current_limit_ma", u_max_ma)?;
        Ok(OpenLoop {
            current_ma,
            u_max_ma,
        })
    }
}

impl Controller for OpenLoop {
    #[inline(always)]
    fn current_ma(&self, _input: &ControlInput) -> f64 {
        saturate(self.current_ma, self.u_max_ma)
    }

    fn current_limit_ma(&self) -> f64 {
        self.u_max_ma
    }
}
