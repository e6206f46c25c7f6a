//! The output-size bound (`--max-output-bytes`, [`MaxOutputArg`]) of `amfc run`, `amfc sweep`
//! and `amfc realtime`: an estimate of the size of every file a command will write, added up
//! file by file in an [`Estimate`] and checked before anything runs ([`Estimate::check`]), so a
//! command that would fill the disk is refused as bad input (exit 2) instead of failing midway.
//!
//! The estimate is meant to be honest, not a worst case: within a factor of about 1.5 of what a
//! run writes (a test compares it with the files of real runs).
//! - **CSV**: every number at [`CSV_CELL_BYTES`], a full-precision value in shortest round-trip
//!   form and its separator; a file of many zeros is smaller, and one of only the widest numbers
//!   (`-2.2250738585072014e-308`, 24 characters) at most 25/20 of the estimate.
//! - **MCAP**: the JSON messages compress (zstd) to about [`MCAP_NUMBER_BYTES`] per number (the
//!   digits of a full-precision value are what is left) and [`MCAP_MESSAGE_BYTES`] per message,
//!   with [`MCAP_FILE_BYTES`] for the schema, the metadata and the summary.
//! - **SVG**: `amfc run --plot` draws at most `2 MAX_BUCKETS + 2` points per line
//!   ([`amfc_plot::run_figure::MAX_BUCKETS`]), two lines per controller; the heat map a
//!   rectangle per cell; the lateness plot of `amfc realtime` is bounded by its buckets.

use anyhow::anyhow;

/// The default bound of `--max-output-bytes`: 2 GiB.
pub const DEFAULT_MAX_OUTPUT_BYTES: u64 = 2 << 30;

/// Bytes per number in a CSV: a typical full-precision f64 in shortest round-trip form
/// (`0.014564872744123456`, `5.111603506366244e-7`: 19 to 20 characters) with its separator.
pub const CSV_CELL_BYTES: u64 = 20;

/// Compressed bytes per number of an MCAP message (a full-precision value's digits).
pub const MCAP_NUMBER_BYTES: u64 = 7;

/// Compressed bytes per MCAP message besides its numbers (record header, times, sequence).
pub const MCAP_MESSAGE_BYTES: u64 = 8;

/// An MCAP file's own bytes: header, schema, channels, the metadata (the scenario's TOML),
/// summary and footer.
pub const MCAP_FILE_BYTES: u64 = 16 << 10;

/// The run plot's own bytes (axes, labels, legend) and bytes per point of a line.
pub const RUN_PLOT_BYTES: u64 = 64 << 10;
/// Bytes per point of a line of the run plot (`x,y ` of a polyline).
pub const RUN_PLOT_POINT_BYTES: u64 = 8;

/// The heat map's own bytes (axes, colour bar, legend) and bytes per cell (a `<rect>`).
pub const HEAT_MAP_BYTES: u64 = 20 << 10;
/// Bytes per cell of the heat map.
pub const HEAT_MAP_CELL_BYTES: u64 = 100;

/// The lateness plot of `amfc realtime`: about a thousand buckets whatever the run's length.
pub const LATENESS_PLOT_BYTES: u64 = 40 << 10;

/// `--max-output-bytes`, shared by the commands that take it.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct MaxOutputArg {
    /// Refuse to start when the output files are estimated to take more than this many bytes.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_OUTPUT_BYTES)]
    pub max_output_bytes: u64,
}

/// How many rows a run of `n_steps` RK4 steps records (samples k = 0..=n_steps) when every
/// `every`-th sample and the last one are kept ([`amfc_core::observe::Every`]).
pub fn decimated_rows(n_steps: u64, every: u64) -> u64 {
    let every = every.max(1);
    let kept = n_steps / every + 1;
    if n_steps.is_multiple_of(every) {
        kept
    } else {
        kept + 1
    }
}

/// The estimated size of a command's output files, added up file by file. Saturates rather
/// than overflows.
#[derive(Debug, Clone, Default)]
pub struct Estimate {
    files: usize,
    bytes: u64,
}

impl Estimate {
    /// Nothing yet.
    pub fn new() -> Self {
        Estimate::default()
    }

    fn add(&mut self, bytes: u64) {
        self.files += 1;
        self.bytes = self.bytes.saturating_add(bytes);
    }

    /// A CSV of `rows` rows of numbers under the header `columns` (a run's trajectory).
    pub fn csv(&mut self, rows: u64, columns: &[&str]) {
        self.table(columns, rows, 0, columns.len());
    }

    /// A CSV with the header `columns` and `rows` rows, each `text_bytes` of text (its
    /// separators and newline included) and `numbers` numbers.
    pub fn table(&mut self, columns: &[&str], rows: u64, text_bytes: u64, numbers: usize) {
        let header: u64 = columns.iter().map(|c| c.len() as u64 + 1).sum();
        let per_row = text_bytes.saturating_add(CSV_CELL_BYTES.saturating_mul(numbers as u64));
        self.add(header.saturating_add(rows.saturating_mul(per_row)));
    }

    /// An MCAP file of `messages` messages of `columns` numbers each.
    pub fn mcap(&mut self, messages: u64, columns: usize) {
        let per_message = MCAP_MESSAGE_BYTES + MCAP_NUMBER_BYTES * columns as u64;
        self.add(MCAP_FILE_BYTES.saturating_add(messages.saturating_mul(per_message)));
    }

    /// The run plot of `controllers` runs of `samples` samples each.
    pub fn run_plot(&mut self, controllers: usize, samples: u64) {
        let points = samples.min(2 * amfc_plot::run_figure::MAX_BUCKETS as u64 + 2);
        let lines = 2 * controllers as u64;
        self.add(RUN_PLOT_BYTES.saturating_add(lines * points * RUN_PLOT_POINT_BYTES));
    }

    /// The heat map of `cells` cells.
    pub fn heat_map(&mut self, cells: u64) {
        self.add(HEAT_MAP_BYTES.saturating_add(cells.saturating_mul(HEAT_MAP_CELL_BYTES)));
    }

    /// The lateness plot of `amfc realtime`.
    pub fn lateness_plot(&mut self) {
        self.add(LATENESS_PLOT_BYTES);
    }

    /// [`Estimate::check`] of `amfc run`'s files in `dir`: `the output file in DIR` or `the
    /// N output files in DIR`, with [`RUN_HINT`].
    pub fn check_run_files(&self, dir: &std::path::Path, max_bytes: u64) -> anyhow::Result<()> {
        self.check_files_in(dir, RUN_HINT, max_bytes)
    }

    /// [`Estimate::check`] of the files in `dir`, with `hint` (`amfc realtime`'s
    /// [`REALTIME_HINT`]: its run lasts `--duration-s`, not `simulation.duration_s`).
    pub fn check_files_in(
        &self,
        dir: &std::path::Path,
        hint: &str,
        max_bytes: u64,
    ) -> anyhow::Result<()> {
        let what = match self.files {
            1 => format!("the output file in {}", dir.display()),
            n => format!("the {n} output files in {}", dir.display()),
        };
        self.check(&what, hint, max_bytes)
    }

    /// Refuses outputs estimated past `max_bytes`, naming them (`what`), the estimate, the
    /// bound, what would make them smaller (`hint`) and the flag that moves the bound.
    pub fn check(&self, what: &str, hint: &str, max_bytes: u64) -> anyhow::Result<()> {
        if self.bytes <= max_bytes {
            return Ok(());
        }
        Err(anyhow!(
            "{what} would take about {} bytes ({}), past the bound of {max_bytes} bytes ({}); \
{hint}, or raise --max-output-bytes",
            self.bytes,
            human(self.bytes),
            human(max_bytes)
        ))
    }
}

/// What makes a run's files smaller, for [`Estimate::check`].
pub const RUN_HINT: &str = "record fewer samples (simulation.record_every = N keeps every N-th) \
or shorten the run (simulation.duration_s)";

/// What makes `amfc realtime`'s files smaller, for [`Estimate::check`]: its run lasts
/// `--duration-s`.
pub const REALTIME_HINT: &str = "record fewer samples (simulation.record_every = N keeps every \
N-th) or shorten the run (--duration-s)";

/// What makes a sweep's files smaller, for [`Estimate::check`].
pub const SWEEP_HINT: &str =
    "run fewer cases (a coarser [grid], fewer monte_carlo.draws) or fewer controllers";

/// `2.0 GiB`, `9.4 MiB`, `512 B`.
fn human(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn rows_follow_the_decimation_and_keep_the_last_sample() {
        assert_eq!(decimated_rows(4000, 1), 4001);
        assert_eq!(decimated_rows(4000, 10), 401);
        // k = 0, 3, 6, 9 and the last, 10.
        assert_eq!(decimated_rows(10, 3), 5);
        assert_eq!(decimated_rows(0, 5), 1);
        assert_eq!(decimated_rows(7, 0), 8);
    }

    #[test]
    fn the_estimate_adds_up_each_file() {
        let columns = ["t_s", "v_m_per_s"];
        let mut e = Estimate::new();
        // "t_s,v_m_per_s\n" is 14 bytes; each row 2 x 20.
        e.csv(0, &columns);
        assert_eq!(e.bytes, 14);
        e.csv(10, &columns);
        assert_eq!(e.bytes, 14 + 14 + 10 * 40);
        let mut m = Estimate::new();
        m.mcap(100, 9);
        assert_eq!(m.bytes, MCAP_FILE_BYTES + 100 * (8 + 63));
        let mut p = Estimate::new();
        p.run_plot(3, 10);
        p.heat_map(117);
        p.lateness_plot();
        assert_eq!(
            p.bytes,
            RUN_PLOT_BYTES + 6 * 10 * 8 + HEAT_MAP_BYTES + 11_700 + LATENESS_PLOT_BYTES
        );
        // A plot's points are bounded whatever the run's length.
        let mut long = Estimate::new();
        long.run_plot(1, u64::MAX);
        assert_eq!(long.bytes, RUN_PLOT_BYTES + 2 * 2002 * 8);
        let mut huge = Estimate::new();
        huge.csv(u64::MAX, &columns);
        huge.mcap(u64::MAX, 12);
        assert_eq!(huge.bytes, u64::MAX);
    }

    #[test]
    fn the_widest_row_is_at_most_a_quarter_past_the_estimate() {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize([-f64::MIN_POSITIVE, -f64::MAX]).unwrap();
        w.serialize([-1.2345678901234567e-300, -5e-324]).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        for line in text.lines() {
            // The line and its newline, against 2 x 20 x 1.25.
            assert!(line.len() < 50, "{line}");
        }
    }

    #[test]
    fn past_the_bound_is_refused_with_both_numbers_the_hint_and_the_flag() {
        let mut e = Estimate::new();
        e.csv(1, &["t_s"]);
        assert!(e.check("x.csv", RUN_HINT, 100).is_ok());
        let msg = e
            .check_run_files(Path::new("out"), 10)
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("the output file in out would take about 24 bytes (24 B)"),
            "{msg}"
        );
        let mut big = Estimate::new();
        big.table(&[], 1 << 27, 0, 1);
        big.lateness_plot();
        let msg = big
            .check_run_files(Path::new("out"), DEFAULT_MAX_OUTPUT_BYTES)
            .unwrap_err()
            .to_string();
        assert_eq!(
            msg,
            "the 2 output files in out would take about 2684395520 bytes (2.5 GiB), past the \
bound of 2147483648 bytes (2.0 GiB); record fewer samples (simulation.record_every = N keeps \
every N-th) or shorten the run (simulation.duration_s), or raise --max-output-bytes"
        );
        let mut one = Estimate::new();
        one.heat_map(1 << 30);
        let msg = one
            .check("the heat map m.svg", "run fewer cases", 10)
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("the heat map m.svg would take about 107374202880 bytes (100.0 GiB)"),
            "{msg}"
        );
        assert_eq!(human(512), "512 B");
        assert_eq!(human(9 << 20), "9.0 MiB");
    }
}
