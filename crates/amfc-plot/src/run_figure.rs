//! The `--plot` figure, like the paper's Fig. 4: the command r(t) (dashed), the velocity of the
//! model and of each controller over time (ms), and below it each controller's valve current
//! with its +-limit lines.
//!
//! [`PlotRecorder`] keeps, per bucket of consecutive samples, the minimum and the maximum of each
//! plotted signal (about [`MAX_BUCKETS`] buckets per run). That keeps the picture honest where
//! plain decimation would not: a current that chatters between +-15 mA from one step to the next
//! (the AMFC with the printed P, where G >> 2) still shows as a band, not as a single phase. [`render`] draws the traces with plotters' SVG backend (text as SVG
//! `<text>` elements, so no fonts or system libraries are needed).

use amfc_core::observe::{Observer, RunMeta, Sample};
use amfc_core::scenario::{ControllerKind, Scenario};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::fine::{FineLines, LineStyle};

/// At most this many min/max buckets per run (so at most twice as many points per line).
pub const MAX_BUCKETS: usize = 1000;

/// Width and height of the figure (px).
const SIZE: (u32, u32) = (1000, 800);

/// Min and max of one signal over the current bucket, with their times.
#[derive(Debug, Clone, Copy, Default)]
struct MinMax {
    min: Option<(f64, f64)>,
    max: Option<(f64, f64)>,
}

impl MinMax {
    fn add(&mut self, t: f64, y: f64) {
        if self.min.is_none_or(|(_, m)| y < m) {
            self.min = Some((t, y));
        }
        if self.max.is_none_or(|(_, m)| y > m) {
            self.max = Some((t, y));
        }
    }

    /// Appends the bucket's extremes to `out` in time order and starts a new bucket.
    fn flush(&mut self, out: &mut Vec<(f64, f64)>) {
        match (self.min.take(), self.max.take()) {
            (Some(a), Some(b)) if a.0 < b.0 => out.extend([a, b]),
            (Some(a), Some(b)) if a.0 > b.0 => out.extend([b, a]),
            (Some(a), _) | (None, Some(a)) => out.push(a),
            (None, None) => {}
        }
    }
}

/// The plotted signals of one run, as (t in ms, value) points.
#[derive(Debug, Clone)]
pub struct Trace {
    /// Which controller.
    pub controller: ControllerKind,
    /// The command r (m/s).
    pub r: Vec<(f64, f64)>,
    /// Piston velocity (m/s).
    pub v: Vec<(f64, f64)>,
    /// Reference-model velocity (m/s).
    pub v_model: Vec<(f64, f64)>,
    /// Valve current (mA).
    pub i: Vec<(f64, f64)>,
}

/// Records a run for the plot (min/max per bucket of samples).
#[derive(Debug)]
pub struct PlotRecorder {
    trace: Trace,
    bucket: usize,
    in_bucket: usize,
    r: MinMax,
    v: MinMax,
    v_model: MinMax,
    i: MinMax,
}

impl PlotRecorder {
    /// An empty recorder for `controller`'s run.
    pub fn new(controller: ControllerKind) -> Self {
        PlotRecorder {
            trace: Trace {
                controller,
                r: Vec::new(),
                v: Vec::new(),
                v_model: Vec::new(),
                i: Vec::new(),
            },
            bucket: 1,
            in_bucket: 0,
            r: MinMax::default(),
            v: MinMax::default(),
            v_model: MinMax::default(),
            i: MinMax::default(),
        }
    }

    /// The recorded trace.
    pub fn into_trace(self) -> Trace {
        self.trace
    }

    fn flush(&mut self) {
        self.r.flush(&mut self.trace.r);
        self.v.flush(&mut self.trace.v);
        self.v_model.flush(&mut self.trace.v_model);
        self.i.flush(&mut self.trace.i);
        self.in_bucket = 0;
    }
}

impl Observer for PlotRecorder {
    fn on_start(&mut self, meta: &RunMeta) -> amfc_core::Result<()> {
        self.bucket = meta.samples_expected.div_ceil(MAX_BUCKETS).max(1);
        let points = 2 * meta.samples_expected.div_ceil(self.bucket) + 2;
        for series in [
            &mut self.trace.r,
            &mut self.trace.v,
            &mut self.trace.v_model,
            &mut self.trace.i,
        ] {
            series.clear();
            series.reserve(points);
        }
        self.in_bucket = 0;
        Ok(())
    }

    #[inline]
    fn on_sample(&mut self, _k: usize, s: &Sample) -> amfc_core::Result<()> {
        let t_ms = s.t_s * 1e3;
        self.r.add(t_ms, s.r_m_per_s);
        self.v.add(t_ms, s.v_m_per_s);
        self.v_model.add(t_ms, s.v_model_m_per_s);
        self.i.add(t_ms, s.i_ma);
        self.in_bucket += 1;
        if self.in_bucket == self.bucket {
            self.flush();
        }
        Ok(())
    }

    fn on_finish(&mut self) -> amfc_core::Result<()> {
        self.flush();
        Ok(())
    }
}

fn color(kind: ControllerKind) -> RGBColor {
    match kind {
        ControllerKind::Model => RGBColor(0, 0, 0),
        ControllerKind::Amfc => RGBColor(31, 119, 180),
        ControllerKind::Hgmfc => RGBColor(148, 103, 189),
        ControllerKind::Pid => RGBColor(214, 39, 40),
        ControllerKind::OpenLoop => RGBColor(44, 160, 44),
    }
}

const LIMIT_COLOR: RGBColor = RGBColor(127, 127, 127);
const GRID_COLOR: RGBColor = RGBColor(242, 242, 242);

/// Draws the dashed +-`limit_ma` lines over t in [0, `t_end_ms`], with one legend entry.
pub(crate) fn draw_current_limits(
    chart: &mut ChartContext<
        '_,
        SVGBackend<'_>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    limit_ma: f64,
    t_end_ms: f64,
) -> crate::Result<()> {
    for (n, sign) in [1.0, -1.0].into_iter().enumerate() {
        let series = chart
            .draw_series(DashedLineSeries::new(
                [(0.0, sign * limit_ma), (t_end_ms, sign * limit_ma)],
                8,
                6,
                LIMIT_COLOR.stroke_width(1),
            ))
            .map_err(plot_error)?;
        if n == 0 {
            series
                .label(format!("+-{limit_ma} mA limit"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], LIMIT_COLOR));
        }
    }
    Ok(())
}

/// `(lo, hi)` of the values, widened by 5 % (and to a non-empty range), including `extra`.
pub(crate) fn range(points: impl Iterator<Item = f64>, extra: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = points
        .chain(extra.iter().copied())
        .filter(|y| y.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
    if lo > hi {
        // No finite value at all.
        (lo, hi) = (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.05 * hi.abs().max(1e-12)
    };
    (lo - pad, hi + pad)
}

/// The colour of the command r(t), drawn dashed.
pub(crate) const COMMAND_COLOR: RGBColor = RGBColor(110, 110, 110);

/// Draws the figure of a scenario's traces and returns the SVG text.
pub fn render(scenario: &Scenario, traces: &[Trace]) -> crate::Result<String> {
    let mut svg = String::new();
    let mut lines = FineLines::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let (top, bottom) = root.split_vertically(SIZE.1 * 11 / 20);
        draw_velocity(&top, scenario, traces, &mut lines)?;
        draw_current(&bottom, scenario, traces, &mut lines)?;
        root.present().map_err(plot_error)?;
    }
    lines.finish(svg)
}

fn plot_error(e: impl std::fmt::Display) -> crate::PlotError {
    crate::PlotError {
        what: "plot",
        message: e.to_string(),
    }
}

fn t_end_ms(scenario: &Scenario) -> f64 {
    scenario.timing().duration_s * 1e3
}

fn draw_velocity(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    scenario: &Scenario,
    traces: &[Trace],
    lines: &mut FineLines,
) -> crate::Result<()> {
    let (lo, hi) = range(
        traces
            .iter()
            .flat_map(|t| t.v.iter().chain(&t.v_model).chain(&t.r).map(|p| p.1)),
        &[0.0],
    );
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{}: piston velocity", scenario.name()),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t_end_ms(scenario), lo..hi)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .light_line_style(GRID_COLOR)
        .x_desc("t (ms)")
        .y_desc("v (m/s)")
        .draw()
        .map_err(plot_error)?;
    // The command every run follows.
    if let Some(first) = traces.first() {
        lines.line(
            &mut chart,
            &first.r,
            LineStyle::dashed(COMMAND_COLOR, 1),
            Some("command r"),
        )?;
    }
    // The model's own response; without a model run, the v_m that every run carries.
    if !traces.iter().any(|t| t.controller == ControllerKind::Model) {
        if let Some(first) = traces.first() {
            lines.line(
                &mut chart,
                &first.v_model,
                LineStyle::solid(color(ControllerKind::Model), 1),
                Some("model"),
            )?;
        }
    }
    for t in traces {
        lines.line(
            &mut chart,
            &t.v,
            LineStyle::solid(color(t.controller), 2),
            Some(t.controller.name()),
        )?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)?;
    Ok(())
}

fn draw_current(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    scenario: &Scenario,
    traces: &[Trace],
    lines: &mut FineLines,
) -> crate::Result<()> {
    let limit = scenario.servo().params.current_limit_ma;
    let controlled: Vec<&Trace> = traces
        .iter()
        .filter(|t| t.controller != ControllerKind::Model)
        .collect();
    let (lo, hi) = range(
        controlled.iter().flat_map(|t| t.i.iter().map(|p| p.1)),
        &[-limit, limit],
    );
    let t_end = t_end_ms(scenario);
    let mut chart = ChartBuilder::on(area)
        .caption("valve current and its limits", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .light_line_style(GRID_COLOR)
        .x_desc("t (ms)")
        .y_desc("i (mA)")
        .draw()
        .map_err(plot_error)?;
    draw_current_limits(&mut chart, limit, t_end)?;
    for t in controlled {
        lines.line(
            &mut chart,
            &t.i,
            LineStyle::solid(color(t.controller), 1),
            Some(t.controller.name()),
        )?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(kind: ControllerKind, n: usize, f: impl Fn(usize) -> f64) -> Trace {
        let mut r = PlotRecorder::new(kind);
        r.on_start(&RunMeta {
            n_steps: n - 1,
            dt_s: 1e-3,
            reference_m_per_s: 1.0,
            reference_kind: amfc_core::reference::ReferenceKind::Step { start_s: 0.0 },
            current_limit_ma: Some(15.0),
            samples_expected: n,
        })
        .unwrap();
        for k in 0..n {
            let s = Sample {
                t_s: k as f64 * 1e-3,
                v_m_per_s: f(k),
                i_ma: f(k),
                ..Sample::default()
            };
            r.on_sample(k, &s).unwrap();
        }
        r.on_finish().unwrap();
        r.into_trace()
    }

    #[test]
    fn short_runs_keep_every_sample() {
        let t = record(ControllerKind::Amfc, 10, |k| k as f64);
        assert_eq!(t.v.len(), 10);
        assert!(t.v.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn a_period_2_limit_cycle_keeps_its_envelope() {
        let n = 4001;
        let t = record(ControllerKind::Pid, n, |k| {
            if k % 2 == 0 {
                15.0
            } else {
                -15.0
            }
        });
        assert!(t.i.len() <= 2 * MAX_BUCKETS + 2, "{}", t.i.len());
        assert!(t.i.len() > MAX_BUCKETS / 2);
        let last_100: Vec<f64> = t.i[t.i.len() - 100..].iter().map(|p| p.1).collect();
        assert!(last_100.contains(&15.0) && last_100.contains(&-15.0));
        assert!(t.i.windows(2).all(|w| w[0].0 < w[1].0));
        assert!((t.i.last().unwrap().0 - 4000.0).abs() < 1e-9);
    }
}
