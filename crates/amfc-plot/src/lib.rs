//! # amfc-plot
//!
//! amfc's figures as SVG text, drawn with plotters' SVG backend (text as SVG `<text>`, so no
//! fonts or system libraries are needed): the command line writes them, the reproduction
//! report embeds them.
//!
//! | module | what |
//! |---|---|
//! | [`run_figure`] | one scenario's runs like the paper's Fig. 4: velocities, then currents with their limits; [`run_figure::PlotRecorder`] keeps min/max buckets so a chattering current shows as a band |
//! | [`panels`] | stacked panels of labelled series over time (the theta study, the printed P, ...) |
//! | [`heatmap`] | one metric of a sweep over two grid axes, from core's [`amfc_core::sweep::Marginal`] |
//! | [`xy`] | panels of series over a study's own x (linear or log, either direction), with bands and markers |
//! | [`bode`] | `amfc bode --plot`: gain and phase over a log frequency axis |
//! | [`histogram`] | `amfc sweep --plot` of a Monte Carlo sweep: one metric's histogram per controller |
//!
//! Every data line is written with fractional pixel coordinates (`fine`): plotters' backends
//! round to whole pixels, which draws a slowly varying line as a staircase.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod bode;
mod fine;
pub mod heatmap;
pub mod histogram;
pub mod panels;
pub mod run_figure;
pub mod xy;

/// A figure could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("drawing the {what}: {message}")]
pub struct PlotError {
    /// Which figure (`plot`, `figure`, `heat map`).
    pub what: &'static str,
    /// What plotters said.
    pub message: String,
}

/// `Result` with [`PlotError`].
pub type Result<T> = std::result::Result<T, PlotError>;

/// A tick label: 3 significant digits at most, with an exponent outside [1e-3, 1e4).
pub(crate) fn label(x: f64) -> String {
    amfc_core::format::significant(x, 3, -3..4)
}
