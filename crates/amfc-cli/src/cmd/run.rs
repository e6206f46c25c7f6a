//! `amfc run SCENARIO [--set KEY=VALUE]... [--out-dir DIR] [--format csv,mcap,svg] [--plot] [--json]
//! [--max-output-bytes N]`
//!
//! Simulates each controller of the scenario on the same plant, load and reference, prints its
//! metrics (a table, or JSON with `--json`), and with `--out-dir` writes
//! `<dir>/<scenario>-<controller>.csv`, `<dir>/<scenario>.mcap` and, with `--plot`,
//! `<dir>/<scenario>.svg`. Without `--format`, `--out-dir` writes CSV and MCAP.
//!
//! Outputs are streamed into temporary files in the output directory and renamed into place only
//! after every controller has run, so a failed run leaves no file behind (see [`crate::write`]).
//! Their size is estimated before anything runs and refused past `--max-output-bytes`
//! ([`crate::write::budget`]).

use std::io::Write;
use std::path::{Path, PathBuf};

use amfc_core::format::fixed;
use amfc_core::metrics::Metrics;
use amfc_core::observe::{Every, Sample};
use amfc_core::scenario::{RunResult, Scenario};
use anyhow::anyhow;
use serde::Serialize;

use super::interrupt::{self, StopOnInterrupt};
use super::{load, print_warnings, warn_design, Failure};
use crate::write::budget::{self, Estimate, MaxOutputArg};
use crate::write::csv::CsvWriter;
use crate::write::mcap::McapWriter;
use crate::write::{persist_all, Opt, OutDir, Staged};
use amfc_plot::run_figure::{self as svg, PlotRecorder};

/// An output format of `--format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// One CSV per controller: `<scenario>-<controller>.csv`.
    Csv,
    /// One MCAP file, a topic per controller: `<scenario>.mcap`.
    Mcap,
    /// The plot: `<scenario>.svg` (the same as `--plot`).
    Svg,
}

/// [`Format`]'s value parser: clap's own, except that an empty entry of the list (`csv,`,
/// `csv,,mcap`) is said to be one, where clap would say "a value is required".
#[derive(Debug, Clone, Copy)]
pub struct FormatParser;

impl clap::builder::TypedValueParser for FormatParser {
    type Value = Format;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<Format, clap::Error> {
        if value.is_empty() {
            let formats: Vec<String> = self
                .possible_values()
                .into_iter()
                .flatten()
                .map(|v| v.get_name().to_string())
                .collect();
            let message = format!(
                "--format: an empty entry is not a format (is there a trailing or doubled comma?); the formats are {}, comma separated\n",
                formats.join(", ")
            );
            return Err(
                clap::Error::raw(clap::error::ErrorKind::InvalidValue, message).with_cmd(cmd),
            );
        }
        clap::builder::EnumValueParser::<Format>::new().parse_ref(cmd, arg, value)
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        use clap::ValueEnum;
        Some(Box::new(
            Format::value_variants()
                .iter()
                .filter_map(ValueEnum::to_possible_value),
        ))
    }
}

/// Arguments of `amfc run`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Without --format, --out-dir writes csv and mcap (and svg with --plot). \
The metrics table goes to stdout, followed by the list of files written; with --json, stdout \
holds only the JSON and the list of files goes to stderr."
)]
pub struct RunArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md); `-` reads standard input.
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set plant.mass_kg=60` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
    /// Write output files into this directory (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Output formats, comma separated [default with --out-dir: csv,mcap].
    #[arg(long, value_parser = FormatParser, value_delimiter = ',', requires = "out_dir")]
    pub format: Vec<Format>,
    /// Also write an SVG plot of velocity and current over time, like the paper's Fig. 4.
    #[arg(long, requires = "out_dir")]
    pub plot: bool,
    /// Print the metrics as JSON: {"scenario": NAME, "runs": [{"controller", "metrics"}, ...]}.
    #[arg(long)]
    pub json: bool,
    /// Do not print warnings (the scenario's plausibility warnings, the AMFC design's) on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// The bound on the output files' estimated size.
    #[command(flatten)]
    pub budget: MaxOutputArg,
}

/// What `--out-dir`, `--format` and `--plot` ask for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Outputs {
    csv: bool,
    mcap: bool,
    svg: bool,
}

impl Outputs {
    fn from_args(args: &RunArgs) -> Self {
        if args.out_dir.is_none() {
            return Outputs::default();
        }
        let mut o = if args.format.is_empty() {
            Outputs {
                csv: true,
                mcap: true,
                svg: false,
            }
        } else {
            Outputs {
                csv: args.format.contains(&Format::Csv),
                mcap: args.format.contains(&Format::Mcap),
                svg: args.format.contains(&Format::Svg),
            }
        };
        o.svg |= args.plot;
        o
    }
}

/// A file written, for the closing list.
pub(crate) struct Written {
    /// Where it is.
    pub path: PathBuf,
    /// What it holds, in a few words.
    pub what: String,
}

/// Runs `amfc run`.
pub fn run(args: &RunArgs, out: &mut dyn Write, err: &mut dyn Write) -> Result<(), Failure> {
    // Before any temporary file exists, so Ctrl-C always finds the handler that removes them.
    let interrupted = interrupt::flag();
    let loaded = load(&args.scenario, &args.sets, &args.unsets)?;
    let s = &loaded.scenario;
    if !args.quiet {
        print_warnings(err, &loaded);
    }
    let outputs = Outputs::from_args(args);
    let dir = match &args.out_dir {
        Some(d) => Some(OutDir::prepare(d).map_err(Failure::Input)?),
        None => None,
    };
    if let (Some(d), Some(path)) = (&dir, &args.out_dir) {
        d.check_targets(&output_names(s, outputs))
            .map_err(Failure::Input)?;
        output_estimate(s, outputs)
            .check_run_files(path, args.budget.max_output_bytes)
            .map_err(Failure::Input)?;
    }
    warn_design(
        &loaded,
        &args.sets,
        &args.unsets,
        s.controllers(),
        args.quiet,
        err,
    )?;

    let mut mcap = match (&dir, outputs.mcap) {
        (Some(d), true) => {
            Some(McapWriter::create(d, &format!("{}.mcap", s.name()), s).map_err(Failure::Input)?)
        }
        _ => None,
    };
    let mut staged: Vec<(Staged, String)> = Vec::new();
    let mut results: Vec<RunResult> = Vec::with_capacity(s.controllers().len());
    let mut traces = Vec::new();
    for &kind in s.controllers() {
        let csv = match (&dir, outputs.csv) {
            (Some(d), true) => Some(
                CsvWriter::create(
                    d,
                    &format!("{}-{}.csv", s.name(), kind.name()),
                    !s.is_ideal_loop(),
                )
                .map_err(Failure::Input)?,
            ),
            _ => None,
        };
        let plot = outputs.svg.then(|| PlotRecorder::new(kind));
        let channel = mcap.as_mut().map(|m| m.channel(kind));
        let mut observer = (
            (
                Every::new(s.record_every(), (Opt(csv), Opt(channel))),
                Opt(plot),
            ),
            StopOnInterrupt(interrupted),
        );
        let result = s.simulate(kind, &mut observer).map_err(|e| {
            let f = Failure::core(&loaded.origin, &e);
            match f {
                Failure::Run(e) => Failure::Run(e.context(format!("{kind} run failed"))),
                input => input,
            }
        })?;
        let ((recorded, Opt(plot)), _) = observer;
        let (Opt(csv), _) = recorded.into_inner();
        if let Some(csv) = csv {
            let (file, rows) = csv
                .finish()
                .map_err(|e| Failure::core(&loaded.origin, &e))?;
            staged.push((file, format!("CSV, {rows} rows")));
        }
        if let Some(plot) = plot {
            traces.push(plot.into_trace());
        }
        results.push(result);
    }
    if let Some(m) = mcap {
        let (file, messages) = m.finish().map_err(|e| Failure::core(&loaded.origin, &e))?;
        let topics: Vec<String> = s
            .controllers()
            .iter()
            .map(|k| format!("/{}", k.name()))
            .collect();
        staged.push((
            file,
            format!("MCAP, topics {}, {messages} messages", topics.join(" ")),
        ));
    }
    if let (Some(d), true) = (&dir, outputs.svg) {
        staged.push((
            write_plot(d, s, &traces).map_err(Failure::Run)?,
            "plot of velocity and current".into(),
        ));
    }
    let written: Vec<Written> = persist_all(staged)
        .map_err(Failure::Run)?
        .into_iter()
        .map(|(path, what)| Written { path, what })
        .collect();

    if args.json {
        let json = amfc_core::json::to_string_pretty(&RunReport {
            scenario: s.name(),
            runs: results
                .iter()
                .map(|r| RunJson {
                    controller: r.controller.name(),
                    metrics: &r.metrics,
                })
                .collect(),
        })
        .map_err(|e| Failure::Run(e.into()))?;
        writeln!(out, "{json}").map_err(Failure::stdout)?;
        print_written(err, &written).ok();
    } else {
        print_table(out, s, &results).map_err(Failure::stdout)?;
        print_written(out, &written).map_err(Failure::stdout)?;
    }
    Ok(())
}

/// The file names `amfc run` will write into the output directory.
fn output_names(s: &Scenario, outputs: Outputs) -> Vec<String> {
    let mut names = Vec::new();
    if outputs.csv {
        names.extend(
            s.controllers()
                .iter()
                .map(|k| format!("{}-{}.csv", s.name(), k.name())),
        );
    }
    if outputs.mcap {
        names.push(format!("{}.mcap", s.name()));
    }
    if outputs.svg {
        names.push(format!("{}.svg", s.name()));
    }
    names
}

/// The estimated size of the files `amfc run` will write.
fn output_estimate(s: &Scenario, outputs: Outputs) -> Estimate {
    let n_steps = s.timing().n_steps() as u64;
    let rows = budget::decimated_rows(n_steps, s.record_every() as u64);
    let columns = Sample::columns(!s.is_ideal_loop());
    let controllers = s.controllers().len();
    let mut e = Estimate::new();
    if outputs.csv {
        for _ in 0..controllers {
            e.csv(rows, columns);
        }
    }
    if outputs.mcap {
        e.mcap(rows.saturating_mul(controllers as u64), columns.len());
    }
    if outputs.svg {
        // The plot sees every sample, not only the recorded ones.
        e.run_plot(controllers, n_steps + 1);
    }
    e
}

fn write_plot(dir: &OutDir, s: &Scenario, traces: &[svg::Trace]) -> anyhow::Result<Staged> {
    let text = svg::render(s, traces)?;
    let (mut file, staged) = dir.temp_file(&format!("{}.svg", s.name()))?;
    let target = staged.target().to_path_buf();
    file.write_all(text.as_bytes())
        .and_then(|()| crate::write::sync(&file, &target))
        .map_err(|e| anyhow!("writing {}: {e}", target.display()))?;
    Ok(staged)
}

/// The `--json` document.
#[derive(Serialize)]
struct RunReport<'a> {
    scenario: &'a str,
    runs: Vec<RunJson<'a>>,
}

#[derive(Serialize)]
struct RunJson<'a> {
    controller: &'a str,
    /// Core's one serialisation of the metrics (a metric that does not exist is `null`).
    metrics: &'a Metrics,
}

/// How the table shows a metric: its label with the unit, and its number format.
fn metric_row(name: &str) -> (&str, fn(f64) -> String) {
    fn fixed2(x: f64) -> String {
        fixed(x, 2)
    }
    fn fixed4(x: f64) -> String {
        fixed(x, 4)
    }
    fn fixed5(x: f64) -> String {
        fixed(x, 5)
    }
    fn fixed7(x: f64) -> String {
        fixed(x, 7)
    }
    fn sci4(x: f64) -> String {
        format!("{x:.4e}")
    }
    fn plain(x: f64) -> String {
        amfc_core::Num(x).to_string()
    }
    match name {
        "final_velocity_m_per_s" => ("final velocity (m/s)", fixed7),
        "ss_error_pct" => ("steady-state error (%)", fixed4),
        "rise_time_ms" => ("rise time 10-90 % (ms)", fixed2),
        "overshoot_pct" => ("overshoot (%)", fixed4),
        "settling_time_ms" => ("settling time 2 % (ms)", fixed2),
        "ise" => ("ISE r - v ((m/s)^2 s)", sci4),
        "ise_model" => ("ISE v_m - v ((m/s)^2 s)", sci4),
        "iae" => ("IAE r - v (m)", sci4),
        "saturated_fraction" => ("saturated fraction", fixed5),
        "ripple_pct" => ("ripple, last 50 ms (%)", fixed4),
        "rms_error_m_per_s" => ("rms error (m/s)", sci4),
        "max_abs_error_m_per_s" => ("max abs error (m/s)", sci4),
        "gain_db" => ("gain at sine f (dB)", fixed4),
        "phase_deg" => ("phase at sine f (deg)", fixed2),
        other => (other, plain),
    }
}

/// The metrics table: one row per metric that applies to the command (no gain at a sine's
/// frequency for a step, no rise time for a sine: [`Metrics::applies`]), one column per
/// controller, `-` where a metric does not exist.
fn print_table(out: &mut dyn Write, s: &Scenario, results: &[RunResult]) -> std::io::Result<()> {
    match &s.description() {
        Some(d) => writeln!(out, "{}: {d}", s.name())?,
        None => writeln!(out, "{}", s.name())?,
    }
    writeln!(
        out,
        "RK4 dt = {} s over {} s ({} samples)",
        amfc_core::Num(s.timing().dt_s),
        amfc_core::Num(s.timing().duration_s),
        s.timing().n_steps() + 1
    )?;
    writeln!(out)?;
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut header = vec!["metric".to_string()];
    header.extend(results.iter().map(|r| r.controller.name().to_string()));
    rows.push(header);
    let kind = s.reference().kind();
    for (i, name) in Metrics::NAMES.iter().enumerate() {
        if !Metrics::applies(name, kind) {
            continue;
        }
        let (label, fmt) = metric_row(name);
        let mut row = vec![label.to_string()];
        row.extend(results.iter().map(|r| {
            r.metrics.values()[i]
                .filter(|v| v.is_finite())
                .map_or_else(|| "-".to_string(), |v| without_negative_zero(fmt(v)))
        }));
        rows.push(row);
    }
    let widths: Vec<usize> = (0..rows[0].len())
        .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    for row in &rows {
        let mut line = format!("{:<w$}", row[0], w = widths[0]);
        for (cell, w) in row.iter().zip(&widths).skip(1) {
            line.push_str(&format!("  {cell:>w$}"));
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// `-0.0000` (a tiny negative value rounded) reads as `0.0000`.
fn without_negative_zero(s: String) -> String {
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| matches!(c, '0' | '.')) => rest.to_string(),
        _ => s,
    }
}

/// The closing list of files written (nothing when there is none).
pub(crate) fn print_written(out: &mut dyn Write, written: &[Written]) -> std::io::Result<()> {
    if written.is_empty() {
        return Ok(());
    }
    writeln!(out)?;
    writeln!(out, "wrote:")?;
    let width = written
        .iter()
        .map(|w| display(&w.path).chars().count())
        .max()
        .unwrap_or(0);
    for w in written {
        writeln!(out, "  {:<width$}  ({})", display(&w.path), w.what)?;
    }
    Ok(())
}

fn display(p: &Path) -> String {
    p.display().to_string()
}
