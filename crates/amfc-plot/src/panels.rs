//! Figures of several labelled series over time, stacked in panels (the theta study, the printed
//! P, the PID family, Fig. 4(d)): [`render`] draws [`Panel`]s of [`Series`] with plotters' SVG
//! backend, the same way as the `--plot` figure of [`crate::run_figure`] (text as SVG `<text>`, no
//! fonts or system libraries needed). The series are recorded with [`crate::run_figure::PlotRecorder`],
//! whose min/max buckets keep a chattering current visible as a band.

use crate::fine::{FineLines, LineStyle};
use crate::run_figure::{draw_current_limits, range};

use plotters::coord::Shift;
use plotters::prelude::*;

/// Width of a figure (px).
const WIDTH: u32 = 1000;
/// Height of a full panel (px); [`Panel::short`] ones are half of it.
pub const PANEL_HEIGHT: u32 = 400;

/// Colors for series, in order (the first is for the reference model).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

const GRID_COLOR: RGBColor = RGBColor(242, 242, 242);

/// One line of a panel: (t in ms, value) points.
#[derive(Debug, Clone)]
pub struct Series {
    /// The legend's text.
    pub label: String,
    /// Line color.
    pub color: RGBColor,
    /// Line width (px).
    pub width: u32,
    /// Drawn dashed (the command r(t)).
    pub dashed: bool,
    /// The points, in time order.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series of width 1.
    pub fn new(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            color,
            width: 1,
            dashed: false,
            points,
        }
    }

    /// The command r(t) of a run, as a dashed grey line labelled `command r`.
    pub fn command(points: Vec<(f64, f64)>) -> Self {
        Series {
            dashed: true,
            ..Series::new("command r", crate::run_figure::COMMAND_COLOR, points)
        }
    }

    /// The same series with line width `width`.
    pub fn with_width(mut self, width: u32) -> Self {
        self.width = width;
        self
    }
}

/// One chart: a caption, a y axis label, series, and optional dashed +-limit lines.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Caption above the chart.
    pub caption: String,
    /// y axis label with unit (`v (m/s)`).
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Draw dashed lines at +-this value (the current limit, mA).
    pub limit: Option<f64>,
    /// Where the legend goes.
    pub legend: SeriesLabelPosition,
    /// Height (px).
    pub height: u32,
}

impl Panel {
    /// The same panel at half the height (for a stack of currents, one per run).
    pub fn short(mut self) -> Self {
        self.height = PANEL_HEIGHT / 2 + 40;
        self
    }
}

fn plot_error(e: impl std::fmt::Display) -> crate::PlotError {
    crate::PlotError {
        what: "figure",
        message: e.to_string(),
    }
}

/// Draws `panels` one above the other over t in [0, `t_end_ms`] and returns the SVG text.
pub fn render(panels: &[Panel], t_end_ms: f64) -> crate::Result<String> {
    let mut svg = String::new();
    let mut lines = FineLines::new();
    {
        let height: u32 = panels.iter().map(|p| p.height).sum::<u32>().max(1);
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let mut rest = root.clone();
        for panel in panels {
            let (area, below) = rest.split_vertically(panel.height);
            draw(&area, panel, t_end_ms, &mut lines)?;
            rest = below;
        }
        root.present().map_err(plot_error)?;
    }
    lines.finish(svg)
}

fn draw(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    panel: &Panel,
    t_end_ms: f64,
    lines: &mut FineLines,
) -> crate::Result<()> {
    let extra: Vec<f64> = panel.limit.map_or_else(Vec::new, |l| vec![-l, l]);
    let (lo, hi) = range(
        panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1)),
        &extra,
    );
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t_end_ms, lo..hi)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .light_line_style(GRID_COLOR)
        .x_desc("t (ms)")
        .y_desc(panel.y_label.as_str())
        .draw()
        .map_err(plot_error)?;
    if let Some(limit) = panel.limit {
        draw_current_limits(&mut chart, limit, t_end_ms)?;
    }
    for s in &panel.series {
        let style = if s.dashed {
            LineStyle::dashed(s.color, s.width)
        } else {
            LineStyle::solid(s.color, s.width)
        };
        lines.line(&mut chart, &s.points, style, Some(s.label.as_str()))?;
    }
    chart
        .configure_series_labels()
        .position(panel.legend.clone())
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_panels_give_one_svg_with_every_label() {
        let line = |k: f64| (0..=10).map(|i| (i as f64, k * i as f64)).collect();
        let panels = [
            Panel {
                caption: "velocity".into(),
                y_label: "v (m/s)".into(),
                series: vec![
                    Series::new("model", PALETTE[0], line(1.0)),
                    Series::new("theta = 100", PALETTE[1], line(2.0)).with_width(2),
                ],
                limit: None,
                legend: SeriesLabelPosition::LowerRight,
                height: PANEL_HEIGHT,
            },
            Panel {
                caption: "current".into(),
                y_label: "i (mA)".into(),
                series: vec![Series::new("amfc", PALETTE[1], line(-1.0))],
                limit: Some(15.0),
                legend: SeriesLabelPosition::UpperRight,
                height: PANEL_HEIGHT,
            }
            .short(),
        ];
        let svg = render(&panels, 10.0).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        roxmltree::Document::parse(&svg).unwrap();
        assert!(crate::fine::tests::fractional_points(&svg) > 10);
        for text in [
            "velocity",
            "theta = 100",
            "current",
            "+-15 mA limit",
            "i (mA)",
        ] {
            assert!(svg.contains(text), "{text}");
        }
    }
}
