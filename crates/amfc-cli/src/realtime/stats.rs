//! The timing figures: one [`Histogram`] per measured quantity (wake-up lateness, the
//! controller's compute time, the period's work), their [`Percentiles`] (p50, p99, p99.9, max),
//! and the [`Report`] that `amfc realtime` prints as a table or as JSON.
//!
//! The histograms are `hdrhistogram`'s, allocated once before the loop (recording never
//! allocates), at nanosecond resolution with 3 significant digits: values below 2048 ns are
//! exact, larger ones are stored to within 1/1024 of their value (0.1 %, three significant
//! digits), and a percentile is the upper edge of its bucket. Values past [`MAX_TRACKED_NS`] are recorded as that value.

use std::io::{self, Write};

use anyhow::anyhow;
use serde::Serialize;

use super::os::Settings;

/// The largest value a histogram tells apart (ns): one hour, the longest allowed run.
pub const MAX_TRACKED_NS: u64 = 3_600_000_000_000;

/// Significant decimal digits kept by the histograms.
const SIGNIFICANT_DIGITS: u8 = 3;

/// A histogram of durations in nanoseconds.
#[derive(Debug, Clone)]
pub struct Histogram(hdrhistogram::Histogram<u64>);

impl Histogram {
    /// An empty histogram for 0..=[`MAX_TRACKED_NS`] ns.
    pub fn new() -> anyhow::Result<Self> {
        hdrhistogram::Histogram::new_with_bounds(1, MAX_TRACKED_NS, SIGNIFICANT_DIGITS)
            .map(Histogram)
            .map_err(|e| anyhow!("creating a histogram: {e:?}"))
    }

    /// Records one duration (ns).
    #[inline(always)]
    pub fn record_ns(&mut self, ns: u64) {
        self.0.saturating_record(ns);
    }

    /// How many values were recorded.
    #[cfg(test)]
    pub fn count(&self) -> u64 {
        self.0.len()
    }

    /// p50, p99, p99.9 and max (ns); None when nothing was recorded.
    pub fn percentiles(&self) -> Option<Percentiles<u64>> {
        if self.0.is_empty() {
            return None;
        }
        Some(Percentiles {
            p50: self.0.value_at_quantile(0.5),
            p99: self.0.value_at_quantile(0.99),
            p999: self.0.value_at_quantile(0.999),
            max: self.0.max(),
        })
    }
}

/// The median, the 99th and 99.9th percentiles and the maximum of a measured quantity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles<T> {
    /// Median.
    pub p50: T,
    /// 99th percentile.
    pub p99: T,
    /// 99.9th percentile.
    pub p999: T,
    /// Maximum.
    pub max: T,
}

impl Percentiles<u64> {
    /// The same figures in microseconds.
    pub fn to_us(self) -> Percentiles<f64> {
        let us = |ns: u64| ns as f64 / 1e3;
        Percentiles {
            p50: us(self.p50),
            p99: us(self.p99),
            p999: us(self.p999),
            max: us(self.max),
        }
    }
}

/// What a realtime run measured (the `--json` document; its keys are the issue's).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The controller period (s).
    pub period_s: f64,
    /// Periods run.
    pub periods: u64,
    /// Periods whose work ended after the next period's deadline.
    pub missed_deadlines: u64,
    /// Wake-up lateness: the instant the loop woke minus the deadline (us); null if no period ran.
    pub lateness_us: Option<Percentiles<f64>>,
    /// The controller's compute time, its output and its state's advance (ns).
    pub compute_ns: Option<Percentiles<u64>>,
    /// The whole period's work: measure, compute, plant step, record (ns).
    pub work_ns: Option<Percentiles<u64>>,
    /// What the OS granted the loop.
    pub settings: Settings,
}

/// The three histograms of a run.
#[derive(Debug, Clone)]
pub struct Timings {
    /// Wake-up lateness (ns).
    pub lateness: Histogram,
    /// Controller compute time (ns).
    pub compute: Histogram,
    /// Work per period (ns).
    pub work: Histogram,
}

impl Timings {
    /// Three empty histograms.
    pub fn new() -> anyhow::Result<Self> {
        Ok(Timings {
            lateness: Histogram::new()?,
            compute: Histogram::new()?,
            work: Histogram::new()?,
        })
    }

    /// The report of `periods` periods at `period_s`, `missed` of them late.
    pub fn report(&self, period_s: f64, periods: u64, missed: u64, settings: Settings) -> Report {
        Report {
            period_s,
            periods,
            missed_deadlines: missed,
            lateness_us: self.lateness.percentiles().map(Percentiles::to_us),
            compute_ns: self.compute.percentiles(),
            work_ns: self.work.percentiles(),
            settings,
        }
    }
}

impl Report {
    /// The table on stdout: the periods, the settings, the missed deadlines, then one row per
    /// quantity with its percentiles.
    pub fn print_table(&self, out: &mut dyn Write) -> io::Result<()> {
        // To the nanosecond and the millihertz: 5e-5 * 1e6 is 50.00000000000001.
        let round = |x: f64, unit: f64| (x * unit).round() / unit;
        writeln!(
            out,
            "period {} us ({} Hz), {} periods",
            amfc_core::Num(round(self.period_s * 1e6, 1e3)),
            amfc_core::Num(round(1.0 / self.period_s, 1e3)),
            self.periods
        )?;
        writeln!(out, "settings: {}", self.settings.describe())?;
        writeln!(
            out,
            "missed deadlines: {} of {}",
            self.missed_deadlines, self.periods
        )?;
        writeln!(out)?;
        print_rows(
            out,
            &[
                ("wake-up lateness (us)", us_cells(self.lateness_us)),
                ("controller compute (ns)", ns_cells(self.compute_ns)),
                ("period's work (ns)", ns_cells(self.work_ns)),
            ],
        )
    }
}

/// A row's cells of microseconds, to the nanosecond (None: no values).
pub fn us_cells(p: Option<Percentiles<f64>>) -> Option<[String; 4]> {
    p.map(|p| [p.p50, p.p99, p.p999, p.max].map(|x| format!("{x:.3}")))
}

/// A row's cells of nanoseconds (None: no values).
pub fn ns_cells(p: Option<Percentiles<u64>>) -> Option<[String; 4]> {
    p.map(|p| [p.p50, p.p99, p.p999, p.max].map(|x| x.to_string()))
}

/// A table of percentiles: a header (p50, p99, p99.9, max), then one row per quantity, its
/// label left-aligned, its cells right-aligned (`-` where it has none).
pub fn print_rows(out: &mut dyn Write, rows: &[(&str, Option<[String; 4]>)]) -> io::Result<()> {
    let label_width = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
    let cells: Vec<[String; 4]> = rows
        .iter()
        .map(|(_, c)| {
            c.clone()
                .unwrap_or_else(|| ["-".into(), "-".into(), "-".into(), "-".into()])
        })
        .collect();
    let header = ["p50", "p99", "p99.9", "max"];
    let widths: Vec<usize> = (0..4)
        .map(|i| {
            cells
                .iter()
                .map(|c| c[i].len())
                .chain([header[i].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut line = format!("{:<label_width$}", "");
    for (h, w) in header.iter().zip(&widths) {
        line.push_str(&format!("  {h:>w$}"));
    }
    writeln!(out, "{line}")?;
    for ((label, _), c) in rows.iter().zip(&cells) {
        let mut line = format!("{label:<label_width$}");
        for (cell, w) in c.iter().zip(&widths) {
            line.push_str(&format!("  {cell:>w$}"));
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> Settings {
        Settings {
            memory_locked: false,
            cpu: None,
            policy: None,
            priority: None,
        }
    }

    #[test]
    fn percentiles_of_1_to_1000_ns_are_exact() {
        let mut h = Histogram::new().unwrap();
        // In a scrambled order: a histogram does not care.
        for i in 0..1000u64 {
            h.record_ns((i * 617) % 1000 + 1);
        }
        assert_eq!(h.count(), 1000);
        assert_eq!(
            h.percentiles(),
            Some(Percentiles {
                p50: 500,
                p99: 990,
                p999: 999,
                max: 1000
            })
        );
    }

    #[test]
    fn one_outlier_shows_in_the_max_and_not_in_the_median() {
        let mut h = Histogram::new().unwrap();
        for _ in 0..9_999 {
            h.record_ns(100);
        }
        h.record_ns(1_000_000);
        let p = h.percentiles().unwrap();
        assert_eq!((p.p50, p.p99, p.p999), (100, 100, 100));
        // Above 2048 ns a value is kept to 3 significant digits: the max is the upper edge of
        // its bucket, within 0.1 % of it.
        assert!(p.max >= 1_000_000 && p.max <= 1_001_000, "{}", p.max);
    }

    #[test]
    fn large_values_keep_three_significant_digits_and_huge_ones_saturate() {
        let mut h = Histogram::new().unwrap();
        h.record_ns(123_456);
        let p = h.percentiles().unwrap();
        assert!(
            p.max >= 123_456 && (p.max as f64 / 123_456.0 - 1.0) < 1e-3,
            "{}",
            p.max
        );
        assert!(p.p50 <= p.p99 && p.p99 <= p.p999 && p.p999 <= p.max);
        h.record_ns(u64::MAX);
        let top = h.percentiles().unwrap().max;
        assert!(top >= MAX_TRACKED_NS && (top as f64) < MAX_TRACKED_NS as f64 * 1.001);
    }

    #[test]
    fn an_empty_histogram_has_no_percentiles_and_reports_null() {
        let t = Timings::new().unwrap();
        let r = t.report(5e-5, 0, 0, settings());
        let json = serde_json::to_value(&r).unwrap();
        assert!(json["lateness_us"].is_null() && json["work_ns"].is_null());
        let mut table = Vec::new();
        r.print_table(&mut table).unwrap();
        let table = String::from_utf8(table).unwrap();
        assert!(table.contains("wake-up lateness (us)      -"), "{table}");
    }

    #[test]
    fn lateness_is_reported_in_microseconds() {
        let mut t = Timings::new().unwrap();
        for ns in [1_000, 2_000] {
            t.lateness.record_ns(ns);
            t.compute.record_ns(ns);
            t.work.record_ns(ns);
        }
        let r = t.report(5e-5, 2, 0, settings());
        assert_eq!(r.lateness_us.unwrap().max, 2.0);
        assert_eq!(r.compute_ns.unwrap().p50, 1_000);
        let json = serde_json::to_string(&r).unwrap();
        assert!(json.starts_with(r#"{"period_s":0.00005,"periods":2,"missed_deadlines":0,"lateness_us":{"p50":1.0,"p99":2.0,"p999":2.0,"max":2.0},"compute_ns":{"p50":1000,"#), "{json}");
        let mut table = Vec::new();
        r.print_table(&mut table).unwrap();
        let table = String::from_utf8(table).unwrap();
        assert!(
            table.starts_with("period 50 us (20000 Hz), 2 periods\n"),
            "{table}"
        );
    }
}
