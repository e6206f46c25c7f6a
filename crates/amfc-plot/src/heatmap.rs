//! The `amfc sweep --plot` figure: a heat map of one metric of one controller over two grid axes
//! of a sweep, with a colour bar named after the metric.
//!
//! The cells come from core's [`Marginal`]: when the sweep has more axes or Monte Carlo draws,
//! a cell is the mean over the cases at its two grid values. A cell with a failed case is grey, a
//! cell whose metric does not exist (no rise, never settles) light grey, and a cell no case of
//! which ran (an interrupted sweep) white. [`render`] draws it with plotters' SVG backend, like
//! [`crate::run_figure`]. Each axis is drawn the way it was written: a `linspace` on a linear scale, a
//! `logspace` on a log scale (decade labels), a `values` list as categories in its order.

use amfc_core::scenario::Value;
use amfc_core::sweep::{AxisScale, Marginal, MarginalAxis, MarginalCell as Cell};

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Width and height of the figure (px).
const SIZE: (u32, u32) = (1000, 760);
/// Width of the colour bar's column (px).
const BAR_WIDTH: u32 = 190;

/// A failed case.
const FAILED_COLOR: RGBColor = RGBColor(140, 140, 140);
/// A metric that does not exist.
const NO_VALUE_COLOR: RGBColor = RGBColor(215, 215, 215);

/// Viridis, sampled at nine points (matplotlib's colour map: perceptually uniform, readable in
/// grey and by colour-blind readers, and holding no grey itself).
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

/// The colour of `f` in [0, 1] (clamped), interpolated linearly between the samples.
fn viridis(f: f64) -> RGBColor {
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = f * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let w = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (f64::from(p) + w * (f64::from(q) - f64::from(p))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A short label: 3 significant digits at most, with an exponent outside [1e-3, 1e4).
fn short(x: f64) -> String {
    amfc_core::format::significant(x, 3, -3..4)
}

/// A tick label of a log axis at log10 value `t`: `1e6` at a decade, `2e6` between.
fn log_label(t: f64) -> String {
    if (t - t.round()).abs() < 1e-9 {
        format!("1e{}", t.round() as i64)
    } else {
        let s = short(10f64.powf(t));
        if s.contains('e') {
            s
        } else {
            // Below 1e4, `short` writes no exponent: write one, as on the rest of the axis.
            let x = 10f64.powf(t);
            let e = x.log10().floor();
            format!("{}e{}", short(x / 10f64.powf(e)), e as i64)
        }
    }
}

/// A value of a `values` axis as a label.
fn value_label(v: &Value) -> String {
    match v {
        Value::Float(x) => short(*x),
        Value::Integer(i) => i.to_string(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// About 8 round ticks (1, 2 or 5 times a power of ten) in [lo, hi].
fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return vec![lo];
    }
    let raw = span / 8.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let t = k as f64 * step;
            if t.abs() < step * 1e-9 {
                0.0
            } else {
                t
            }
        })
        .collect()
}

/// How one axis maps to the drawing: cell edges and ticks in a linear coordinate t (the value,
/// its log10, or its index), and the label of a tick.
struct Layout {
    /// `(t_lo, t_hi)` of each value's cell.
    edges: Vec<(f64, f64)>,
    /// The drawn range of t.
    range: (f64, f64),
    /// Tick positions.
    ticks: Vec<f64>,
    /// A tick's label.
    label: Box<dyn Fn(f64) -> String>,
    /// The axis description.
    desc: String,
}

impl Layout {
    fn new(axis: &MarginalAxis) -> Self {
        let n = axis.values.len();
        let numeric = |v: &Value| {
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .unwrap_or(f64::NAN)
        };
        match axis.scale {
            AxisScale::Values => {
                let labels: Vec<String> = axis.values.iter().map(value_label).collect();
                let step = n.div_ceil(12).max(1);
                Layout {
                    edges: (0..n).map(|i| (i as f64 - 0.5, i as f64 + 0.5)).collect(),
                    range: (-0.5, n as f64 - 0.5),
                    ticks: (0..n).step_by(step).map(|i| i as f64).collect(),
                    label: Box::new(move |t| {
                        let i = t.round();
                        if i >= 0.0 && (i as usize) < labels.len() {
                            labels[i as usize].clone()
                        } else {
                            String::new()
                        }
                    }),
                    desc: axis.key.clone(),
                }
            }
            AxisScale::Linear | AxisScale::Log => {
                let log = axis.scale == AxisScale::Log;
                let t: Vec<f64> = axis
                    .values
                    .iter()
                    .map(|v| {
                        let x = numeric(v);
                        if log {
                            x.log10()
                        } else {
                            x
                        }
                    })
                    .collect();
                let edges = cell_edges(&t);
                let lo = edges.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
                let hi = edges.iter().map(|e| e.1).fold(f64::NEG_INFINITY, f64::max);
                let ticks = if log {
                    log_ticks(lo, hi, &t)
                } else {
                    nice_ticks(lo, hi)
                };
                Layout {
                    edges,
                    range: (lo, hi),
                    ticks,
                    label: if log {
                        Box::new(log_label)
                    } else {
                        Box::new(short)
                    },
                    desc: if log {
                        format!("{} (log scale)", axis.key)
                    } else {
                        axis.key.clone()
                    },
                }
            }
        }
    }
}

/// Cell edges halfway between neighbouring centres `t` (in either order); the end cells as
/// wide as their neighbours, a lone cell 1 wide (or 10 % of its value).
fn cell_edges(t: &[f64]) -> Vec<(f64, f64)> {
    let n = t.len();
    if n == 1 {
        let h = if t[0] == 0.0 { 0.5 } else { 0.05 * t[0].abs() };
        return vec![(t[0] - h, t[0] + h)];
    }
    (0..n)
        .map(|i| {
            let left = if i == 0 {
                t[0] - (t[1] - t[0]) / 2.0
            } else {
                (t[i - 1] + t[i]) / 2.0
            };
            let right = if i + 1 == n {
                t[n - 1] + (t[n - 1] - t[n - 2]) / 2.0
            } else {
                (t[i] + t[i + 1]) / 2.0
            };
            (left.min(right), left.max(right))
        })
        .collect()
}

/// Ticks of a log axis in log10 units: the decades in [lo, hi]; with fewer than two, also
/// 2 and 5 times each decade; with fewer still, the cell centres.
fn log_ticks(lo: f64, hi: f64, centres: &[f64]) -> Vec<f64> {
    let decades: Vec<f64> = ((lo.ceil() as i64)..=(hi.floor() as i64))
        .map(|k| k as f64)
        .collect();
    if decades.len() >= 2 {
        return decades;
    }
    let mut ticks: Vec<f64> = ((lo.floor() as i64)..=(hi.ceil() as i64))
        .flat_map(|k| [1.0f64, 2.0, 5.0].map(|m| k as f64 + m.log10()))
        .filter(|t| (lo..=hi).contains(t))
        .collect();
    if ticks.len() < 2 {
        ticks = centres.to_vec();
    }
    ticks
}

/// A linear f64 coordinate whose ticks are given (plotters' `WithKeyPoints` over f64 has no
/// label formatter).
struct Ticked {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
}

impl Ticked {
    fn new(range: (f64, f64), ticks: &[f64]) -> Self {
        Ticked {
            inner: (range.0..range.1).into(),
            ticks: ticks.to_vec(),
        }
    }
}

impl Ranged for Ticked {
    type ValueType = f64;
    type FormatOption = DefaultFormatting;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

fn plot_error(e: impl std::fmt::Display) -> crate::PlotError {
    crate::PlotError {
        what: "heat map",
        message: e.to_string(),
    }
}

/// Draws the heat map and returns the SVG text.
pub fn render(title: &str, map: &Marginal) -> crate::Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let (main, side) = root.split_horizontally(SIZE.0 - BAR_WIDTH);
        let range = map.value_range();
        let (vmin, vmax) = match range {
            Some((lo, hi)) if hi > lo => (lo, hi),
            Some((v, _)) => {
                let pad = if v == 0.0 { 1.0 } else { 0.05 * v.abs() };
                (v - pad, v + pad)
            }
            None => (0.0, 1.0),
        };
        draw_cells(&main, title, map, vmin, vmax)?;
        draw_colour_bar(&side, map, vmin, vmax, range.is_some())?;
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

fn draw_cells(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    title: &str,
    map: &Marginal,
    vmin: f64,
    vmax: f64,
) -> crate::Result<()> {
    let (lx, ly) = (Layout::new(&map.x), Layout::new(&map.y));
    let caption = if map.cases_per_cell > 1 {
        format!("{title} (mean of {} cases per cell)", map.cases_per_cell)
    } else {
        title.to_string()
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(
            Ticked::new(lx.range, &lx.ticks),
            Ticked::new(ly.range, &ly.ticks),
        )
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .x_desc(lx.desc.as_str())
        .y_desc(ly.desc.as_str())
        .x_label_formatter(&|t| (lx.label)(*t))
        .y_label_formatter(&|t| (ly.label)(*t))
        .draw()
        .map_err(plot_error)?;
    let nx = lx.edges.len();
    let span = vmax - vmin;
    let cells = map.cells();
    let rects = cells.iter().enumerate().map(|(k, cell)| {
        let (x0, x1) = lx.edges[k % nx];
        let (y0, y1) = ly.edges[k / nx];
        let style = match cell {
            Cell::NotRun => WHITE.filled(),
            Cell::Failed => FAILED_COLOR.filled(),
            Cell::NoValue => NO_VALUE_COLOR.filled(),
            Cell::Value(v) => viridis((v - vmin) / span).filled(),
        };
        Rectangle::new([(x0, y0), (x1, y1)], style)
    });
    chart.draw_series(rects).map_err(plot_error)?;
    Ok(())
}

fn draw_colour_bar(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    map: &Marginal,
    vmin: f64,
    vmax: f64,
    has_values: bool,
) -> crate::Result<()> {
    let (bar, legend) = area.split_vertically(SIZE.1 * 3 / 4);
    let mut chart = ChartBuilder::on(&bar)
        .margin_top(50)
        .margin_bottom(16)
        .margin_right(70)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..1.0, vmin..vmax)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .y_desc(map.metric.as_str())
        .y_label_formatter(&|v| short(*v))
        .draw()
        .map_err(plot_error)?;
    const STEPS: usize = 128;
    let h = (vmax - vmin) / STEPS as f64;
    chart
        .draw_series((0..STEPS).map(|k| {
            let lo = vmin + k as f64 * h;
            let color = if has_values {
                viridis((k as f64 + 0.5) / STEPS as f64)
            } else {
                NO_VALUE_COLOR
            };
            Rectangle::new([(0.0, lo), (1.0, lo + h)], color.filled())
        }))
        .map_err(plot_error)?;
    let cells = map.cells();
    let present = |want: Cell| {
        cells
            .iter()
            .any(|c| std::mem::discriminant(c) == std::mem::discriminant(&want))
    };
    let entries = [
        (Cell::Failed, FAILED_COLOR, "failed"),
        (Cell::NoValue, NO_VALUE_COLOR, "no value"),
        (Cell::NotRun, WHITE, "not run"),
    ];
    let mut y = 10;
    for (cell, color, text) in entries {
        if !present(cell) {
            continue;
        }
        legend
            .draw(&Rectangle::new([(20, y), (36, y + 16)], color.filled()))
            .map_err(plot_error)?;
        legend
            .draw(&Rectangle::new(
                [(20, y), (36, y + 16)],
                BLACK.stroke_width(1),
            ))
            .map_err(plot_error)?;
        legend
            .draw(&Text::new(text, (44, y), ("sans-serif", 18)))
            .map_err(plot_error)?;
        y += 26;
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // ticks and edges are round numbers, compared exactly
mod tests {
    use super::*;

    #[test]
    fn short_labels() {
        assert_eq!(short(0.0), "0");
        assert_eq!(short(1.2e7), "1.2e7");
        assert_eq!(short(4e6), "4e6");
        assert_eq!(short(100.0), "100");
        assert_eq!(short(0.015), "0.015");
        assert_eq!(short(2.5), "2.5");
        assert_eq!(short(-3.333_33), "-3.33");
        assert_eq!(short(1.62e-9), "1.62e-9");
        assert_eq!(short(10f64.powf(6.0)), "1e6");
        assert_eq!(log_label(3.0), "1e3");
        assert_eq!(log_label(6.0 + 2f64.log10()), "2e6");
        assert_eq!(log_label(2.0 + 5f64.log10()), "5e2");
    }

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(
            nice_ticks(-0.5e6, 12.5e6),
            [0.0, 2e6, 4e6, 6e6, 8e6, 10e6, 12e6]
        );
        let t = nice_ticks(0.1, 0.9);
        assert!(
            t.iter().all(|x| (0.1..=0.9).contains(x)) && t.len() >= 4,
            "{t:?}"
        );
        assert_eq!(log_ticks(0.8, 4.2, &[]), [1.0, 2.0, 3.0, 4.0]);
        let t = log_ticks(5.9, 6.6, &[6.0, 6.5]);
        assert_eq!(t.len(), 2);
        assert!((t[1] - 2f64.log10() - 6.0).abs() < 1e-12);
    }

    #[test]
    fn cells_meet_halfway_in_either_order() {
        assert_eq!(
            cell_edges(&[0.0, 1.0, 3.0]),
            [(-0.5, 0.5), (0.5, 2.0), (2.0, 4.0)]
        );
        assert_eq!(cell_edges(&[2.0, 1.0]), [(1.5, 2.5), (0.5, 1.5)]);
        assert_eq!(cell_edges(&[10.0]), [(9.5, 10.5)]);
    }

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
    }
}
