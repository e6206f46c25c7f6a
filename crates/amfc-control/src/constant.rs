//! Open loop: a constant valve current, [`ConstantCurrent`].

use crate::controller::{ContinuousController, Controller};
use crate::error::{finite, positive, ParamError};
use crate::measurement::Measurement;
use crate::real::{Float, Real};

/// A constant current, limited to +-u_max; no state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantCurrent<T = f64> {
    /// The current (mA), before the limit.
    pub current_ma: T,
    /// Current limit u_max (mA).
    pub u_max_ma: T,
}

impl<F: Float> ConstantCurrent<F> {
    /// Constant `current_ma` (finite), limited to +-`u_max_ma` (> 0).
    pub fn new(current_ma: F, u_max_ma: F) -> Result<Self, ParamError> {
        finite("open_loop.current_ma", current_ma)?;
        positive("plant.current_limit_ma", u_max_ma)?;
        Ok(ConstantCurrent {
            current_ma,
            u_max_ma,
        })
    }
}

impl<T: Real> ConstantCurrent<T> {
    /// One lane type from one current per lane: lane `i` is `lane(i)`'s.
    pub fn gather(lane: impl Fn(usize) -> ConstantCurrent<T::Scalar>) -> Self {
        ConstantCurrent {
            current_ma: T::from_fn(|i| lane(i).current_ma),
            u_max_ma: T::from_fn(|i| lane(i).u_max_ma),
        }
    }

    /// The limited current (mA).
    #[inline(always)]
    pub fn limited_ma(&self) -> T {
        self.current_ma.clamp(-self.u_max_ma, self.u_max_ma)
    }
}

impl<T: Real> ContinuousController<T> for ConstantCurrent<T> {
    type State = [T; 0];

    #[inline(always)]
    fn initial_state(&self) -> [T; 0] {
        []
    }

    #[inline(always)]
    fn output(&self, _x: &[T; 0], _m: &Measurement<T>) -> T {
        self.limited_ma()
    }

    #[inline(always)]
    fn derivative(&self, _x: &[T; 0], _m: &Measurement<T>, _u_ma: T) -> [T; 0] {
        []
    }
}

impl<F: Float> Controller<F> for ConstantCurrent<F> {
    #[inline]
    fn output(&self, _m: &Measurement<F>) -> F {
        self.limited_ma()
    }

    #[inline]
    fn advance(&mut self, _m: &Measurement<F>, _u_ma: F) {}

    fn reset(&mut self) {}
}
