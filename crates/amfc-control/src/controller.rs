//! The two faces of a controller: [`Controller`], the discrete one that owns its states and runs
//! at its fixed period (on a target, in a user's loop, in an FMU, on a wall clock), and
//! [`ContinuousController`], the state's derivative that a simulator integrates with the plant
//! (the paper's loop); and [`AnyController`], the built-in discrete controllers chosen at run
//! time.
//!
//! The discrete interface comes in two halves because an FMU reads the output at one call and
//! advances at another: [`Controller::output`] is a function of the measurement and the state,
//! [`Controller::advance`] moves the state over one period with the current that was applied.

use crate::amfc::AmfcController;
use crate::constant::ConstantCurrent;
use crate::measurement::Measurement;
use crate::pid::PidController;
use crate::real::{Float, Real};
use crate::rk4::OdeState;

/// A discrete-time controller with its own states, sampled once per fixed period T (given at
/// its construction; the measurement's `t_s` is information, not the step), computing in the
/// float type `F` (f64, or f32 on a single-precision target).
pub trait Controller<F: Float = f64> {
    /// The valve current (mA, already limited) for measurement `m` at this sample, from the
    /// state here; the state does not change.
    fn output(&self, m: &Measurement<F>) -> F;

    /// Advances the states over one period from this sample, `u_ma` being the current applied
    /// over it.
    fn advance(&mut self, m: &Measurement<F>, u_ma: F);

    /// [`Controller::output`], then [`Controller::advance`] with that output; returns it.
    #[inline]
    fn update(&mut self, m: &Measurement<F>) -> F {
        let u = self.output(m);
        self.advance(m, u);
        u
    }

    /// Back to the initial state.
    fn reset(&mut self);
}

impl<F: Float, C: Controller<F> + ?Sized> Controller<F> for &mut C {
    #[inline]
    fn output(&self, m: &Measurement<F>) -> F {
        (**self).output(m)
    }
    #[inline]
    fn advance(&mut self, m: &Measurement<F>, u_ma: F) {
        (**self).advance(m, u_ma)
    }
    #[inline]
    fn update(&mut self, m: &Measurement<F>) -> F {
        (**self).update(m)
    }
    fn reset(&mut self) {
        (**self).reset()
    }
}

/// A controller in continuous form: the output from its state and the measurement, and the
/// state's time derivative, which a simulator integrates with the plant in the same RK4 step.
pub trait ContinuousController<T: Real = f64> {
    /// The controller's states (an array of [`Real`]s).
    type State: OdeState<Scalar = T>;

    /// The state at t = 0.
    fn initial_state(&self) -> Self::State;

    /// The current (mA, limited) at state `x` for measurement `m`.
    fn output(&self, x: &Self::State, m: &Measurement<T>) -> T;

    /// dx/dt at state `x`, measurement `m` (at a stage time: r(t), v and dv/dt there), while
    /// the current `u_ma` is applied.
    fn derivative(&self, x: &Self::State, m: &Measurement<T>, u_ma: T) -> Self::State;

    /// The reference model's state [v_m, dv_m/dt] when the controller carries one (the AMFC),
    /// so that a simulator records it instead of integrating a second copy.
    #[inline(always)]
    fn reference_model_state(&self, _x: &Self::State) -> Option<[T; 2]> {
        None
    }
}

/// One of the built-in discrete controllers, chosen at run time (dispatch is one `match`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyController<F = f64> {
    /// The AMFC or HGMFC.
    Amfc(AmfcController<F>),
    /// The PID.
    Pid(PidController<F>),
    /// A constant current.
    Constant(ConstantCurrent<F>),
}

impl<F: Float> Controller<F> for AnyController<F> {
    #[inline]
    fn output(&self, m: &Measurement<F>) -> F {
        match self {
            AnyController::Amfc(c) => c.output(m),
            AnyController::Pid(c) => c.output(m),
            AnyController::Constant(c) => Controller::output(c, m),
        }
    }

    #[inline]
    fn advance(&mut self, m: &Measurement<F>, u_ma: F) {
        match self {
            AnyController::Amfc(c) => c.advance(m, u_ma),
            AnyController::Pid(c) => c.advance(m, u_ma),
            AnyController::Constant(c) => c.advance(m, u_ma),
        }
    }

    fn reset(&mut self) {
        match self {
            AnyController::Amfc(c) => c.reset(),
            AnyController::Pid(c) => c.reset(),
            AnyController::Constant(c) => Controller::reset(c),
        }
    }
}
