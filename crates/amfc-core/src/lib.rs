//! # amfc-core
//!
//! The engine of amfc: the electrohydraulic velocity servo of Yun & Cho (1988), its
//! linearisation, the Lyapunov-based adaptive model-following controller (AMFC) and an ISE-tuned
//! PID, a fixed-step RK4 simulation, the metrics of a run and the frequency responses of the
//! linearised loops.
//!
//! The road from a scenario to numbers is straight:
//! TOML -> [`scenario::Scenario`] (validated) -> [`plant::ServoPlant`], [`model::ReferenceModel`],
//! [`design::AmfcDesign`], [`control`] -> [`sim::Simulation`] (with [`sensor::Sensors`] in a
//! real loop) -> [`observe::Observer`]s
//! ([`metrics::MetricsObserver`], [`observe::MemoryRecorder`], writers at the edge).
//!
//! The controllers themselves (the reference model, the AMFC, HGMFC and PID laws) live in the
//! `no_std` crate [`amfc_control`], once, in discrete and continuous form; the simulation is
//! generic over a [`plant::Plant`] and a controller, so a user's own of either runs on it.
//!
//! Units are SI throughout, except the valve current, which is in mA as in the paper.
//!
//! | module | what |
//! |---|---|
//! | [`plant`] | the [`plant::Plant`] seam; the servo: ServoParams, LoadLaw, the nonlinear right-hand side (eqns 1-4, 45); the valve's spool dynamics |
//! | [`plausibility`] | typical plant ranges and a scenario's plausibility warnings |
//! | [`sensor`] | the sampled loop's sensors: delay, noise, quantisation, a differentiated acceleration |
//! | [`linearize`] | operating point, K_q, K_c, K_e, D, w_p, z_p, A_p, B_p (eqns 5-7) |
//! | [`frequency`] | frequency responses at an operating point (`amfc bode`): plant, model, the PID's and the AMFC's closed loops, the PID's margins |
//! | [`loop_check`] | the loop check of `amfc design`: margins, closed-loop poles and a verdict for the AMFC's fast loop and the PID's loop with the hold, the valve and the delays |
//! | [`poly`] | polynomials and rational functions of s: products, the Pade approximant of a delay, roots by the companion matrix |
//! | [`model`] | the reference model (eqn 12): matrices for the design, dynamics from amfc-control |
//! | [`reference`](mod@reference) | the command r(t): step, ramp, sine, table |
//! | [`table`] | tables of a value over time (a command, a load coefficient, an external force), inline or CSV |
//! | [`lyap`] | `lyap(A, Q)`: A X + X Aᵀ + Q = 0 |
//! | [`dare`] | `dare(A, B, Q, R)`: the discrete algebraic Riccati equation (SciPy's convention) |
//! | [`state_observer`] | a real loop's state observer as a scenario configures it: the typed spec, the Kalman gain, the design rule for w_o |
//! | [`design`] | the AMFC design report (eqns 26-43, 29), its one serialisation and its text |
//! | [`control`] | AMFC, HGMFC, PID, open loop (re-exported from [`amfc_control`]) |
//! | [`lanes`] | the lane engine: many runs of one shape per step in SIMD lanes, for sweeps and studies |
//! | [`rk4`], [`sim`] | RK4 and the closed-loop simulation, continuous or sampled; [`sampled::PlantStepper`] |
//! | [`observe`], [`metrics`] | recording and scoring |
//! | [`scenario`] | scenario files: the serde mirror, validation, overrides, the closed [`scenario::Scenario`] |
//! | [`sweep`] | grid and Monte Carlo sweeps, their table and heat-map marginal |
//! | [`optimize`], [`tune`] | Rosenbrock and Nelder-Mead; the PID's ISE tuning |
//! | [`files`] | reading input files, capped and regular only |
//! | [`format`](mod@format) | numbers as text: one formatter for messages, reports and tables |
//! | [`echo`] | a user's text as a message repeats it: at most 200 characters, with its length |
//! | [`json`] | JSON output: infinities as `"inf"` and `"-inf"`, null only for what does not exist |
//! | [`testing`] | reference problems with analytic solutions, for tests and benches |
//! | `fuzzing` | the fuzz target's body (hidden), replayed by the test suite |
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]
// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well as the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod control;
pub mod dare;
pub mod design;
pub mod echo;
mod error;
pub mod files;
pub mod format;
pub mod frequency;
#[doc(hidden)]
pub mod fuzzing;
pub mod json;
pub mod lanes;
pub mod linearize;
pub mod loop_check;
pub mod lyap;
pub mod metrics;
pub mod model;
pub mod observe;
pub mod optimize;
pub mod plant;
pub mod plausibility;
pub mod poly;
pub mod reference;
pub mod rk4;
pub mod sampled;
pub mod scenario;
pub mod sensor;
pub mod sim;
pub mod state_observer;
pub mod sweep;
pub mod table;
pub mod testing;
pub mod tune;

pub use error::{Error, Num, Result};
