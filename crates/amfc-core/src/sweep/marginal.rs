//! The heat map's data: one metric of one controller over two grid axes of a sweep, each cell
//! the mean over the cases at its two grid values (the other axes and the Monte Carlo draws),
//! collected online from rows as they come ([`Marginal::add`]), so a sweep of any size needs
//! only one accumulator per cell. An axis of more than [`MAX_AXIS_CELLS`] values is drawn in
//! that many cells at most, each over consecutive grid values, so the cells (and the SVG) stay
//! bounded whatever the grid. The command line draws it (`amfc sweep --plot`), Python returns
//! it as arrays.

use serde::Serialize;

use super::{AxisScale, Row, Sweep};
use crate::error::{Error, Result};
use crate::scenario::{ControllerKind, Value};

/// Most cells along one axis: a longer axis gets cells of several consecutive grid values.
pub const MAX_AXIS_CELLS: usize = 200;

/// What one cell holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MarginalCell {
    /// No case of the cell ran (the sweep was interrupted).
    NotRun,
    /// At least one case of the cell failed.
    Failed,
    /// Every case ran, and none has the metric.
    NoValue,
    /// The metric, averaged over the cell's cases that have it.
    Value(f64),
}

/// One axis of the marginal: a grid axis of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarginalAxis {
    /// The dotted scenario key.
    pub key: String,
    /// How the axis was written (`values`, `linspace`, `logspace`).
    #[serde(skip)]
    pub scale: AxisScale,
    /// Its values, in grid order: one per cell. A cell over several grid values
    /// ([`MarginalAxis::per_cell`]) has their middle (the mean of its first and last, the
    /// geometric mean on a log axis), or its first value on a `values` axis.
    pub values: Vec<Value>,
    /// Consecutive grid values per cell (1 unless the axis has more than [`MAX_AXIS_CELLS`];
    /// serialised only then).
    #[serde(skip_serializing_if = "is_one")]
    pub per_cell: usize,
    /// The grid's values on this axis.
    #[serde(skip)]
    grid_len: usize,
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

impl MarginalAxis {
    /// The axis of `values` written as `scale`, in at most [`MAX_AXIS_CELLS`] cells.
    fn new(key: &str, scale: AxisScale, values: &[Value]) -> Self {
        let per_cell = values.len().div_ceil(MAX_AXIS_CELLS).max(1);
        let numeric = |v: &Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        let cell_values = values
            .chunks(per_cell)
            .map(|bin| {
                let (first, last) = (&bin[0], &bin[bin.len() - 1]);
                match (scale, numeric(first), numeric(last)) {
                    _ if bin.len() == 1 => first.clone(),
                    (AxisScale::Linear, Some(a), Some(b)) => Value::Float(0.5 * (a + b)),
                    (AxisScale::Log, Some(a), Some(b)) if a > 0.0 && b > 0.0 => {
                        Value::Float((a * b).sqrt())
                    }
                    _ => first.clone(),
                }
            })
            .collect();
        MarginalAxis {
            key: key.to_string(),
            scale,
            values: cell_values,
            per_cell,
            grid_len: values.len(),
        }
    }

    /// The cell of grid value `i`.
    fn cell(&self, i: usize) -> usize {
        (i % self.grid_len.max(1)) / self.per_cell
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Accumulator {
    ran: usize,
    failed: usize,
    sum: f64,
    n: usize,
}

/// The marginal of `metric` of `controller` over two grid axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Marginal {
    /// The metric's name.
    pub metric: String,
    /// The controller.
    pub controller: ControllerKind,
    /// The horizontal axis.
    pub x: MarginalAxis,
    /// The vertical axis.
    pub y: MarginalAxis,
    /// Cases averaged in each cell (1 for a two-axis grid without Monte Carlo).
    pub cases_per_cell: usize,
    draws: usize,
    strides: (usize, usize),
    acc: Vec<Accumulator>,
}

impl Marginal {
    /// An empty marginal of `metric` (one the sweep keeps) of `controller` (one it sweeps) over
    /// its grid axes `x` and `y` (indices into [`Sweep::axes`], different).
    pub fn new(
        sweep: &Sweep,
        x: usize,
        y: usize,
        metric: &str,
        controller: ControllerKind,
    ) -> Result<Self> {
        let n = sweep.axes.len();
        if x >= n || y >= n || x == y {
            return Err(Error::parse(format!(
                "a marginal needs two different grid axes of the sweep's {n} (got {x} and {y})"
            )));
        }
        if !sweep.metrics.contains(&metric) {
            return Err(Error::parse(format!(
                "metric {} is not kept by the sweep (its metrics are {})",
                crate::echo::quoted(metric),
                sweep.metrics.join(", ")
            )));
        }
        if !sweep.controllers.contains(&controller) {
            return Err(Error::parse(format!(
                "controller {controller} is not swept (its controllers are {})",
                sweep
                    .controllers
                    .iter()
                    .map(|k| k.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let lens: Vec<usize> = sweep.axes.iter().map(|a| a.values.len()).collect();
        // Grid point g has index (g / stride(i)) % lens[i] on axis i (row-major, first slowest).
        let stride = |i: usize| lens[i + 1..].iter().product::<usize>();
        let axis = |i: usize| {
            let a = &sweep.axes[i];
            MarginalAxis::new(&a.path, a.scale, &a.values)
        };
        let (ax, ay) = (axis(x), axis(y));
        let cells = ax.values.len() * ay.values.len();
        Ok(Marginal {
            metric: metric.to_string(),
            controller,
            x: ax,
            y: ay,
            cases_per_cell: sweep.case_count() / cells.max(1),
            draws: sweep.draws,
            strides: (stride(x), stride(y)),
            acc: vec![Accumulator::default(); cells],
        })
    }

    /// Counts `row` into its cell (rows of other controllers are ignored).
    pub fn add(&mut self, row: &Row) {
        if row.controller != self.controller {
            return;
        }
        let nx = self.x.values.len();
        let g = row.case / self.draws.max(1);
        let (ix, iy) = (
            self.x.cell(g / self.strides.0),
            self.y.cell(g / self.strides.1),
        );
        let Some(cell) = self.acc.get_mut(iy * nx + ix) else {
            return;
        };
        cell.ran += 1;
        match &row.outcome {
            Err(_) => cell.failed += 1,
            Ok(m) => {
                if let Some(v) = m.get(&self.metric).flatten().filter(|v| v.is_finite()) {
                    cell.sum += v;
                    cell.n += 1;
                }
            }
        }
    }

    /// The cells, `cells()[iy * nx + ix]`.
    pub fn cells(&self) -> Vec<MarginalCell> {
        self.acc
            .iter()
            .map(|a| {
                if a.ran == 0 {
                    MarginalCell::NotRun
                } else if a.failed > 0 {
                    MarginalCell::Failed
                } else if a.n == 0 {
                    MarginalCell::NoValue
                } else {
                    MarginalCell::Value(a.sum / a.n as f64)
                }
            })
            .collect()
    }

    /// The smallest and largest value among the cells, if any has one.
    pub fn value_range(&self) -> Option<(f64, f64)> {
        self.cells()
            .iter()
            .filter_map(|c| match c {
                MarginalCell::Value(v) => Some(*v),
                _ => None,
            })
            .fold(None, |r, v| match r {
                None => Some((v, v)),
                Some((lo, hi)) => Some((f64::min(lo, v), f64::max(hi, v))),
            })
    }
}

/// `{"metric", "controller", "x": {key, values}, "y": {...}, "cases_per_cell", "cells"}`, the
/// cells a list of rows (y) of values (x): a number, or null with `status` saying why.
impl Serialize for Marginal {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let nx = self.x.values.len();
        let cells = self.cells();
        let value: Vec<Vec<Option<f64>>> = cells
            .chunks(nx.max(1))
            .map(|row| {
                row.iter()
                    .map(|c| match c {
                        MarginalCell::Value(v) => Some(*v),
                        _ => None,
                    })
                    .collect()
            })
            .collect();
        let status: Vec<Vec<&str>> = cells
            .chunks(nx.max(1))
            .map(|row| {
                row.iter()
                    .map(|c| match c {
                        MarginalCell::Value(_) => "value",
                        MarginalCell::NoValue => "no_value",
                        MarginalCell::Failed => "failed",
                        MarginalCell::NotRun => "not_run",
                    })
                    .collect()
            })
            .collect();
        let mut map = serializer.serialize_map(Some(7))?;
        map.serialize_entry("metric", &self.metric)?;
        map.serialize_entry("controller", self.controller.name())?;
        map.serialize_entry("x", &self.x)?;
        map.serialize_entry("y", &self.y)?;
        map.serialize_entry("cases_per_cell", &self.cases_per_cell)?;
        map.serialize_entry("cells", &value)?;
        map.serialize_entry("status", &status)?;
        map.end()
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // grid values and their middles are exact here
mod tests {
    use super::*;

    #[test]
    fn a_long_axis_is_drawn_in_bounded_cells_over_consecutive_values() {
        let floats = |n: usize| (0..n).map(|i| Value::Float(i as f64)).collect::<Vec<_>>();
        let short = MarginalAxis::new("a", AxisScale::Linear, &floats(MAX_AXIS_CELLS));
        assert_eq!((short.per_cell, short.values.len()), (1, MAX_AXIS_CELLS));
        assert_eq!(
            short.values,
            floats(MAX_AXIS_CELLS),
            "a short axis is as it was"
        );
        let long = MarginalAxis::new("a", AxisScale::Linear, &floats(10_000));
        assert_eq!((long.per_cell, long.values.len()), (50, MAX_AXIS_CELLS));
        assert_eq!(long.values[0], Value::Float(24.5));
        assert_eq!((long.cell(0), long.cell(49), long.cell(50)), (0, 0, 1));
        assert_eq!(long.cell(9_999), MAX_AXIS_CELLS - 1);
        let odd = MarginalAxis::new("a", AxisScale::Values, &floats(401));
        assert_eq!((odd.per_cell, odd.values.len()), (3, 134));
        assert_eq!(
            odd.values[1],
            Value::Float(3.0),
            "a category cell shows its first value"
        );
        let wide: Vec<Value> = (0..400)
            .map(|i| Value::Float(10f64.powi(2 * (i % 2))))
            .collect();
        let wide = MarginalAxis::new("a", AxisScale::Log, &wide);
        assert_eq!(wide.values[0], Value::Float(10.0), "sqrt(1 * 100)");
    }
}
