//! The controllers, from [`amfc_control`] (their one implementation): the AMFC of eqn 28 and the
//! HGMFC relay of eqn 27, the PID of eqn 46 and a constant current, each discrete
//! ([`Controller`]: [`AmfcController`], [`PidController`], [`ConstantCurrent`]) and in continuous
//! form ([`ContinuousController`]: [`Amfc`], [`Pid`], [`ConstantCurrent`]).
//!
//! A controller sees only what a real one would ([`Measurement`]: the time, the reference, the
//! measured piston velocity and acceleration) and owns its states (the reference model x_m, the
//! integral of the error). [`crate::scenario::Scenario`] builds them from a scenario.

pub use amfc_control::{
    Amfc, AmfcController, AmfcGains, AmfcLaw, AnyController, AnyObserver, CommandDelay,
    ConstantCurrent, ContinuousController, Controller, Differentiate2, Eso, Kalman, Measurement,
    ModelEso, ObserverPeriod, ParamError, Period, Pid, PidController, PidGains, Real,
    ReferenceModel, ServoModel, StateObserver,
};
