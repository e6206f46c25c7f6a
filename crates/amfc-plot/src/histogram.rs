//! The `amfc sweep --plot` figure of a Monte Carlo sweep without two grid axes: one metric's
//! histogram per controller, one panel each, on shared bins so the panels compare. Each panel's
//! caption gives the controller, how many cases have the metric, how many do not (the metric
//! does not exist, or the case failed), and the mean and standard deviation.
//!
//! Bins: `ceil(sqrt(n))` equal bins (between 5 and 60, n the largest number of values of one
//! controller) over the range of every controller's values; a single value gets one bin of
//! width 1 % of it (or 1 when it is 0).

use amfc_core::format::significant;
use plotters::prelude::*;

use crate::panels::PALETTE;

/// Width of the figure (px).
const WIDTH: u32 = 1000;
/// Height of one panel (px).
const PANEL_HEIGHT: u32 = 300;
const GRID_COLOR: RGBColor = RGBColor(242, 242, 242);

/// One controller's values of the metric.
#[derive(Debug, Clone, PartialEq)]
pub struct HistogramSeries {
    /// The controller's name (the panel's label).
    pub label: String,
    /// The metric's finite values, one per case that has it.
    pub values: Vec<f64>,
    /// Cases whose metric does not exist (null) or is not finite.
    pub missing: usize,
    /// Cases that failed.
    pub failed: usize,
}

fn plot_error(e: impl std::fmt::Display) -> crate::PlotError {
    crate::PlotError {
        what: "histogram",
        message: e.to_string(),
    }
}

/// The shared bins: (lo, width, count).
fn bins(series: &[HistogramSeries]) -> (f64, f64, usize) {
    let all = series.iter().flat_map(|s| s.values.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0, 1);
    }
    if hi <= lo {
        let w = if lo == 0.0 { 1.0 } else { 0.01 * lo.abs() };
        return (lo - w / 2.0, w, 1);
    }
    let n = series.iter().map(|s| s.values.len()).max().unwrap_or(1);
    let count = ((n as f64).sqrt().ceil() as usize).clamp(5, 60);
    (lo, (hi - lo) / count as f64, count)
}

/// The counts of `values` in the bins.
fn counts(values: &[f64], (lo, width, count): (f64, f64, usize)) -> Vec<usize> {
    let mut c = vec![0; count];
    for v in values {
        let i = (((v - lo) / width).floor().max(0.0) as usize).min(count - 1);
        c[i] += 1;
    }
    c
}

/// Draws one panel per series of `metric` under the caption `title`, as SVG text.
pub fn render(title: &str, metric: &str, series: &[HistogramSeries]) -> crate::Result<String> {
    let mut svg = String::new();
    let bin = bins(series);
    let (lo, width, count) = bin;
    let hi = lo + width * count as f64;
    let tallest = series
        .iter()
        .flat_map(|s| counts(&s.values, bin))
        .max()
        .unwrap_or(0)
        .max(1);
    {
        let height = 40 + PANEL_HEIGHT * series.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let (top, mut rest) = root.split_vertically(40);
        top.titled(title, ("sans-serif", 20)).map_err(plot_error)?;
        for (n, s) in series.iter().enumerate() {
            let (area, below) = rest.split_vertically(PANEL_HEIGHT);
            rest = below;
            let k = s.values.len();
            let mean = s.values.iter().sum::<f64>() / k.max(1) as f64;
            let std = if k > 1 {
                (s.values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (k - 1) as f64).sqrt()
            } else {
                0.0
            };
            let caption = format!(
                "{}: {k} cases with {metric}{}{}; mean {}, std {}",
                s.label,
                if s.missing > 0 {
                    format!(", {} without", s.missing)
                } else {
                    String::new()
                },
                if s.failed > 0 {
                    format!(", {} failed", s.failed)
                } else {
                    String::new()
                },
                significant(mean, 4, -3..5),
                significant(std, 3, -3..5),
            );
            let mut chart = ChartBuilder::on(&area)
                .caption(caption, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(lo..hi, 0.0..(tallest as f64 * 1.08))
                .map_err(plot_error)?;
            chart
                .configure_mesh()
                .light_line_style(GRID_COLOR)
                .x_desc(metric)
                .y_desc("cases")
                .x_label_formatter(&|v: &f64| crate::label(*v))
                .y_label_formatter(&|v: &f64| format!("{v:.0}"))
                .draw()
                .map_err(plot_error)?;
            let color = PALETTE[1 + n % (PALETTE.len() - 1)];
            let bars = counts(&s.values, bin)
                .into_iter()
                .enumerate()
                .map(|(i, c)| {
                    let x0 = lo + width * i as f64;
                    Rectangle::new(
                        [(x0, 0.0), (x0 + width, c as f64)],
                        color.mix(0.75).filled(),
                    )
                });
            chart.draw_series(bars).map_err(plot_error)?;
        }
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_value_lands_in_a_bin_and_each_controller_gets_a_panel() {
        let a = HistogramSeries {
            label: "amfc".into(),
            values: (0..100).map(|i| f64::from(i) * 0.01).collect(),
            missing: 2,
            failed: 1,
        };
        let b = HistogramSeries {
            label: "pid".into(),
            values: vec![0.5; 30],
            missing: 0,
            failed: 0,
        };
        let bin = bins(&[a.clone(), b.clone()]);
        assert_eq!(bin.2, 10);
        assert_eq!(counts(&a.values, bin).iter().sum::<usize>(), 100);
        assert_eq!(counts(&b.values, bin).iter().sum::<usize>(), 30);
        let svg = render("mc: ss_error_pct", "ss_error_pct", &[a, b]).unwrap();
        roxmltree::Document::parse(&svg).unwrap();
        assert!(svg.contains("amfc: 100 cases with ss_error_pct, 2 without, 1 failed"));
        assert!(svg.contains("pid: 30 cases with ss_error_pct; mean 0.5"));
        // One value only: a single bin around it.
        let one = bins(&[HistogramSeries {
            label: "x".into(),
            values: vec![3.0],
            missing: 0,
            failed: 0,
        }]);
        assert_eq!(one.2, 1);
        assert!(one.0 < 3.0 && one.0 + one.1 > 3.0);
    }
}
