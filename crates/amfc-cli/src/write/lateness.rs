//! The `amfc realtime` figure, `<scenario>-realtime-lateness.svg`: the wake-up lateness of every
//! period over the run's time, drawn with [`amfc_plot::panels::render`].
//!
//! [`LatenessRecorder`] keeps, per bucket of consecutive periods, the smallest and the largest
//! lateness (about [`MAX_BUCKETS`] buckets per run, allocated before the loop starts, so
//! recording never allocates), so a single late period stays visible however long the run.

use amfc_plot::panels::{self as figure, Panel, Series, PALETTE, PANEL_HEIGHT};
use plotters::prelude::SeriesLabelPosition;

/// At most this many buckets of periods per run.
pub const MAX_BUCKETS: u64 = 1000;

/// Min and max lateness per bucket of periods.
#[derive(Debug, Clone)]
pub struct LatenessRecorder {
    period_s: f64,
    bucket: u64,
    /// (t of the bucket's first period in ms, min lateness in us).
    min: Vec<(f64, f64)>,
    /// (t of the bucket's first period in ms, max lateness in us).
    max: Vec<(f64, f64)>,
    current: Option<(u64, u64)>,
    in_bucket: u64,
    first_k: u64,
}

impl LatenessRecorder {
    /// A recorder for a run of `periods` periods of `period_s`.
    pub fn new(periods: u64, period_s: f64) -> Self {
        let bucket = periods.div_ceil(MAX_BUCKETS).max(1);
        let buckets = usize::try_from(periods.div_ceil(bucket)).unwrap_or(0) + 1;
        LatenessRecorder {
            period_s,
            bucket,
            min: Vec::with_capacity(buckets),
            max: Vec::with_capacity(buckets),
            current: None,
            in_bucket: 0,
            first_k: 0,
        }
    }

    /// Records the lateness (ns) of period `k` (periods come in order).
    #[inline]
    pub fn add(&mut self, k: u64, lateness_ns: u64) {
        if self.in_bucket == 0 {
            self.first_k = k;
        }
        self.current = Some(match self.current {
            Some((lo, hi)) => (lo.min(lateness_ns), hi.max(lateness_ns)),
            None => (lateness_ns, lateness_ns),
        });
        self.in_bucket += 1;
        if self.in_bucket == self.bucket {
            self.flush();
        }
    }

    fn flush(&mut self) {
        if let Some((lo, hi)) = self.current.take() {
            let t_ms = self.first_k as f64 * self.period_s * 1e3;
            self.min.push((t_ms, lo as f64 / 1e3));
            self.max.push((t_ms, hi as f64 / 1e3));
        }
        self.in_bucket = 0;
    }

    /// Draws the figure: the max and min lateness per bucket over t (ms) up to `t_end_ms`, and
    /// a flat line at the run's p99 (us). `title` names the run.
    pub fn render(
        mut self,
        title: &str,
        p99_us: Option<f64>,
        t_end_ms: f64,
    ) -> anyhow::Result<String> {
        self.flush();
        let per = if self.bucket == 1 {
            "each period".to_string()
        } else {
            format!("per {} periods", self.bucket)
        };
        let mut series = vec![
            Series::new(format!("max {per}"), PALETTE[2], self.max),
            Series::new(format!("min {per}"), PALETTE[1], self.min),
        ];
        if let Some(p99) = p99_us {
            series.push(Series::new(
                format!("p99 = {p99:.3} us"),
                PALETTE[0],
                vec![(0.0, p99), (t_end_ms, p99)],
            ));
        }
        figure::render(
            &[Panel {
                caption: format!("{title}: wake-up lateness (actual minus deadline)"),
                y_label: "lateness (us)".into(),
                series,
                limit: None,
                legend: SeriesLabelPosition::UpperRight,
                height: PANEL_HEIGHT,
            }],
            t_end_ms,
        )
        .map_err(anyhow::Error::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_keep_the_extremes_and_a_single_spike() {
        let periods = 40_000;
        let mut r = LatenessRecorder::new(periods, 5e-5);
        for k in 0..periods {
            r.add(k, if k == 12_345 { 900_000 } else { 100 + k % 7 });
        }
        r.flush();
        assert_eq!(r.max.len(), 1000);
        assert!(r.max.iter().any(|p| (p.1 - 900.0).abs() < 1e-9));
        assert!(r.min.iter().all(|p| (p.1 - 0.1).abs() < 1e-9));
        // The buckets start at k = 0, 40, 80, ...: t = 0, 2, 4 ms.
        assert!((r.max[1].0 - 2.0).abs() < 1e-9);
    }

    #[test]
    fn the_figure_is_an_svg_with_its_labels() {
        let mut r = LatenessRecorder::new(10, 5e-5);
        for k in 0..7 {
            r.add(k, 1_000 * k);
        }
        let svg = r.render("fig4a amfc", Some(5.0), 0.5).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        for text in [
            "fig4a amfc",
            "max each period",
            "p99 = 5.000 us",
            "lateness (us)",
        ] {
            assert!(svg.contains(text), "{text}");
        }
    }
}
