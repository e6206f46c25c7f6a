//! `amfc realtime`'s machinery: a discrete controller on the wall clock, closing the loop around
//! the simulated servo, with its timing measured.
//!
//! One concept a module:
//! - [`clock`]: [`clock::PacedClock`], absolute deadlines on `CLOCK_MONOTONIC`, sleep then spin;
//! - [`os`]: what the OS is asked for (locked memory, a pinned CPU, `SCHED_FIFO`) and what it
//!   granted ([`os::Settings`]);
//! - [`cycle`]: the loop, period by period ([`cycle::run`]);
//! - [`stats`]: the histograms and the report ([`stats::Report`]).
//!
//! The command itself (arguments, files, output) is [`crate::cmd::realtime`]; the design and
//! the figures measured are in docs/realtime.md.

pub mod clock;
pub mod cycle;
pub mod os;
pub mod stats;
