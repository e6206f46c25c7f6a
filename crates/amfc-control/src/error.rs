//! The one error of this crate, [`ParamError`]: a parameter out of its range, named as in a
//! scenario file, so that amfc-core passes it on with the same words.

use core::fmt;

use crate::real::Float;

/// A parameter outside the range the law allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamError {
    /// The parameter, as a scenario key (`amfc.theta`, `pid.kp`, `plant.current_limit_ma`).
    pub field: &'static str,
    /// The bound it violates, as a comparison (`finite and > 0`).
    pub bound: &'static str,
    /// The value given (widened to f64 for a single-precision parameter).
    pub value: f64,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} must be {} (got {})",
            self.field, self.bound, self.value
        )
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ParamError {}

/// `value` if it is finite and `> 0`.
pub(crate) fn positive<F: Float>(field: &'static str, value: F) -> Result<F, ParamError> {
    if value.is_finite() && value > F::lit(0.0) {
        Ok(value)
    } else {
        Err(ParamError {
            field,
            bound: "finite and > 0",
            value: value.to_f64(),
        })
    }
}

/// `value` if it is finite and `>= 0`.
pub(crate) fn non_negative<F: Float>(field: &'static str, value: F) -> Result<F, ParamError> {
    if value.is_finite() && value >= F::lit(0.0) {
        Ok(value)
    } else {
        Err(ParamError {
            field,
            bound: "finite and >= 0",
            value: value.to_f64(),
        })
    }
}

/// `value` if it is finite.
pub(crate) fn finite<F: Float>(field: &'static str, value: F) -> Result<F, ParamError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ParamError {
            field,
            bound: "finite",
            value: value.to_f64(),
        })
    }
}
