//! Panels of labelled series over a study's own x (not time): a parameter swept from one end to
//! the other, on a linear or log scale, increasing or decreasing left to right; each series a
//! line of means, an optional band (mean - std to mean + std), and markers at chosen x values
//! (where a controller is acceptable, say); an optional horizontal limit line.
//!
//! The x axis is drawn in a plotting coordinate u (log10 x on a log scale, negated when
//! reversed) and labelled with x, so a log and a reversed axis need no special plotters range.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::fine::{FineLines, LineStyle};
use crate::panels::PALETTE;

/// Width of a figure (px).
const WIDTH: u32 = 1000;
/// Height of a panel (px).
const PANEL_HEIGHT: u32 = 330;
const GRID_COLOR: RGBColor = RGBColor(242, 242, 242);

/// One line of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct XySeries {
    /// Legend text.
    pub label: String,
    /// Its colour (one of [`PALETTE`]).
    pub color: RGBColor,
    /// (x, y) per point, in x order.
    pub points: Vec<(f64, f64)>,
    /// (x, low, high) per point with a spread, drawn as a shaded band.
    pub band: Vec<(f64, f64, f64)>,
    /// x values to mark with a filled circle on the line (at the point's y).
    pub markers: Vec<f64>,
}

/// One panel.
#[derive(Debug, Clone, PartialEq)]
pub struct XyPanel {
    /// The y axis label with its unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<XySeries>,
    /// A horizontal line to draw (dashed), if any, with its label.
    pub limit: Option<(f64, String)>,
}

/// The x axis: its label, and how x maps to the page.
#[derive(Debug, Clone, PartialEq)]
pub struct XAxis {
    /// The label with its unit.
    pub label: String,
    /// A log scale (x > 0).
    pub log: bool,
    /// x decreasing left to right.
    pub reversed: bool,
}

impl XAxis {
    fn u_of_x(&self, x: f64) -> f64 {
        let u = if self.log { x.log10() } else { x };
        if self.reversed {
            -u
        } else {
            u
        }
    }

    fn x_of_u(&self, u: f64) -> f64 {
        let u = if self.reversed { -u } else { u };
        if self.log {
            10f64.powf(u)
        } else {
            u
        }
    }
}

/// The i-th colour of [`PALETTE`], cycling past the first (black, kept for references).
pub fn color(i: usize) -> RGBColor {
    PALETTE[1 + i % (PALETTE.len() - 1)]
}

fn plot_error(e: impl std::fmt::Display) -> crate::PlotError {
    crate::PlotError {
        what: "figure",
        message: e.to_string(),
    }
}

/// `lo..hi` covering `values`, padded by 5 % (a flat or empty set gets a unit range).
fn padded(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi > lo {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    } else {
        let pad = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        (lo - pad, hi + pad)
    }
}

/// Draws `panels` one above the other under the caption `title`, over the x axis `x`, and
/// returns the SVG text.
pub fn render(title: &str, x: &XAxis, panels: &[XyPanel]) -> crate::Result<String> {
    render_with_legend(title, x, panels, SeriesLabelPosition::UpperRight)
}

/// [`render`] with every panel's legend at `legend`.
pub fn render_with_legend(
    title: &str,
    x: &XAxis,
    panels: &[XyPanel],
    legend: SeriesLabelPosition,
) -> crate::Result<String> {
    let mut svg = String::new();
    let mut lines = FineLines::new();
    {
        let height = 40 + PANEL_HEIGHT * panels.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let (top, mut rest) = root.split_vertically(40);
        top.titled(title, ("sans-serif", 20)).map_err(plot_error)?;
        let us: Vec<f64> = panels
            .iter()
            .flat_map(|p| p.series.iter())
            .flat_map(|s| s.points.iter().map(|p| x.u_of_x(p.0)))
            .collect();
        let (u_lo, u_hi) = padded(us.into_iter());
        for panel in panels {
            let (area, below) = rest.split_vertically(PANEL_HEIGHT);
            draw(&area, x, panel, (u_lo, u_hi), &legend, &mut lines)?;
            rest = below;
        }
        root.present().map_err(plot_error)?;
    }
    lines.finish(svg)
}

fn draw(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    x: &XAxis,
    panel: &XyPanel,
    (u_lo, u_hi): (f64, f64),
    legend: &SeriesLabelPosition,
    lines: &mut FineLines,
) -> crate::Result<()> {
    let ys = panel
        .series
        .iter()
        .flat_map(|s| {
            s.points
                .iter()
                .map(|p| p.1)
                .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
        })
        .chain(panel.limit.iter().map(|l| l.0));
    let (lo, hi) = padded(ys);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(u_lo..u_hi, lo..hi)
        .map_err(plot_error)?;
    let label = |u: &f64| crate::label(x.x_of_u(*u));
    chart
        .configure_mesh()
        .light_line_style(GRID_COLOR)
        .x_desc(x.label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_label_formatter(&label)
        .y_label_formatter(&|v: &f64| crate::label(*v))
        .draw()
        .map_err(plot_error)?;
    if let Some((limit, text)) = &panel.limit {
        let style = BLACK.mix(0.6).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(u_lo, *limit), (u_hi, *limit)],
                6,
                4,
                style,
            ))
            .map_err(plot_error)?
            .label(text.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    for s in &panel.series {
        if !s.band.is_empty() {
            let mut outline: Vec<(f64, f64)> =
                s.band.iter().map(|b| (x.u_of_x(b.0), b.2)).collect();
            outline.extend(s.band.iter().rev().map(|b| (x.u_of_x(b.0), b.1)));
            chart
                .draw_series(std::iter::once(Polygon::new(outline, s.color.mix(0.15))))
                .map_err(plot_error)?;
        }
        let points: Vec<(f64, f64)> = s.points.iter().map(|p| (x.u_of_x(p.0), p.1)).collect();
        lines.line(
            &mut chart,
            &points,
            LineStyle::solid(s.color, 2),
            Some(s.label.as_str()),
        )?;
        let marked = s.points.iter().filter(|p| {
            s.markers
                .iter()
                .any(|m| (m - p.0).abs() <= 1e-12 * p.0.abs().max(1.0))
        });
        chart
            .draw_series(marked.map(|p| Circle::new((x.u_of_x(p.0), p.1), 4, s.color.filled())))
            .map_err(plot_error)?;
    }
    chart
        .configure_series_labels()
        .position(legend.clone())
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
    fn a_log_reversed_axis_maps_both_ways() {
        let x = XAxis {
            label: "w_v (rad/s)".into(),
            log: true,
            reversed: true,
        };
        for v in [100.0, 1000.0, 5000.0] {
            assert!((x.x_of_u(x.u_of_x(v)) - v).abs() < 1e-9 * v);
        }
        assert!(
            x.u_of_x(5000.0) < x.u_of_x(100.0),
            "reversed: larger x is further left"
        );
    }

    #[test]
    fn renders_panels_with_bands_markers_and_a_limit() {
        let s = XySeries {
            label: "AMFC".into(),
            color: color(0),
            points: vec![(0.0, 1.0), (1.0, 2.0), (2.0, 1.5)],
            band: vec![(0.0, 0.8, 1.2), (1.0, 1.7, 2.3), (2.0, 1.4, 1.6)],
            markers: vec![0.0, 1.0],
        };
        let svg = render(
            "a study",
            &XAxis {
                label: "noise (% of r)".into(),
                log: false,
                reversed: false,
            },
            &[XyPanel {
                y_label: "ripple (%)".into(),
                series: vec![s],
                limit: Some((5.0, "limit 5 %".into())),
            }],
        )
        .unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        assert!(svg.contains("a study") && svg.contains("limit 5 %") && svg.contains("AMFC"));
        assert_eq!(svg.matches("<circle").count(), 2);
    }
}
