//! # amfc-control
//!
//! The controllers of amfc, with no allocation, no I/O and no standard library (`#![no_std]`;
//! the `std` feature only takes the float functions from std instead of libm): the reference
//! model of eqn 12, the AMFC law of eqn 28 and the HGMFC relay of eqn 27, the PID of eqn 46 and
//! a constant current; and the state observers that estimate v and dv/dt from a noisy, late
//! velocity and the commanded current ([`observer`]). The same code runs in the simulator (amfc-core), on a target board, in a
//! user's own loop, in an FMU and on a wall clock.
//!
//! Each controller has two faces ([`controller`]):
//! - discrete, [`Controller`]: `output(&measurement)` then `advance(&measurement, u)` once per
//!   fixed period, the controller owning its states ([`AmfcController`], [`PidController`],
//!   [`ConstantCurrent`]);
//! - continuous, [`ContinuousController`]: the output and the state's derivative that the
//!   simulator integrates with the plant, which keeps the paper's numbers ([`Amfc`], [`Pid`]).
//!
//! The laws and the model are written once over [`Real`] (f64 first; SIMD lanes instantiate
//! the same code). The equations are in the repository's `docs/model.md`.
//!
//! ```
//! use amfc_control::{Amfc, AmfcController, AmfcGains, AmfcLaw, Controller, Measurement, Period,
//!                    ReferenceModel};
//! let model = ReferenceModel::second_order(165.44, 0.72)?;
//! let gains = AmfcGains::new(0.005005, 2.4e-5, 165.44 * 165.44, 1946.1, 100.0, 15.0)?;
//! let mut amfc = AmfcController::new(Amfc::new(gains, AmfcLaw::Linear, model), Period::paper());
//! // At rest, with the model at rest, the first output is 0; the model then starts moving.
//! let u = amfc.update(&Measurement::new(0.0, 0.015, 0.0, 0.0));
//! assert_eq!(u, 0.0);
//! assert!(amfc.model_state()[1] > 0.0);
//! # Ok::<(), amfc_control::ParamError>(())
//! ```
//!
//! | module | what |
//! |---|---|
//! | [`real`] | [`Real`]: the float (or lane) type, branches as selects |
//! | [`lanes`] | [`F64Lanes`]: N runs side by side, the portable [`Real`] for SIMD lanes |
//! | [`rk4`] | RK4 over any state of [`Real`]s |
//! | [`measurement`] | [`Measurement`]: t, r, v, a |
//! | [`period`] | [`Period`]: the controller period and its RK4 substeps |
//! | [`controller`] | the [`Controller`] and [`ContinuousController`] traits, [`AnyController`] |
//! | [`model`] | [`ReferenceModel`] (eqn 12), continuous and discrete |
//! | [`amfc`] | [`AmfcGains`], [`Amfc`], [`AmfcController`] (eqns 27, 28) |
//! | [`pid`] | [`Pid`], [`PidController`] (eqn 46) |
//! | [`constant`] | [`ConstantCurrent`] |
//! | [`observer`] | [`StateObserver`]: [`Eso`], [`ModelEso`], [`Kalman`], [`Differentiate2`], [`AnyObserver`]; [`CommandDelay`] |
//! | [`error`] | [`ParamError`] |
//! | [`testing`] | the edge-value check every f64 [`Real`] implementation passes |
#![no_std]
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]
// `!(x > 0.0)` is deliberate: it rejects NaN as well as the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[cfg(feature = "std")]
extern crate std;

pub mod amfc;
pub mod constant;
pub mod controller;
pub mod error;
pub mod lanes;
pub mod measurement;
pub mod model;
pub mod observer;
pub mod period;
pub mod pid;
pub mod real;
pub mod rk4;
pub mod testing;

pub use amfc::{Amfc, AmfcController, AmfcGains, AmfcLaw};
pub use constant::ConstantCurrent;
pub use controller::{AnyController, ContinuousController, Controller};
pub use error::ParamError;
pub use lanes::{F64Lanes, LaneMask};
pub use measurement::Measurement;
pub use model::ReferenceModel;
pub use observer::{
    AnyObserver, CommandDelay, Differentiate2, Eso, Kalman, ModelEso, ObserverPeriod, ServoModel,
    StateObserver,
};
pub use period::Period;
pub use pid::{Pid, PidController, PidGains};
pub use real::{Float, Mask, Real, Real64};
