//! `amfc sweep SWEEP.toml [--set KEY=VALUE]... [--jobs N] [--out FILE.csv] [--plot [FILE.svg]]
//! [--x KEY --y KEY --metric NAME --controller NAME] [--max-output-bytes N]`
//!
//! Expands a sweep file ([`amfc_core::sweep`]: a base scenario, a grid and/or Monte Carlo draws)
//! into cases as they are needed, runs them on `--jobs` threads (on core's lane engine unless
//! `--engine scalar`), and streams one CSV row per case and controller as cases finish:
//! `case,controller,<swept keys...>,<metrics...>,error`. A metric that does not exist, and every
//! metric of a failed case, is an empty cell; a failed case's message is in `error`, and the sweep
//! goes on. Rows come in case order and the draws are fixed by the seed, so the CSV is the same
//! byte for byte whatever `--jobs` and `--engine` are. Memory stays flat in the number of cases:
//! no row is kept.
//!
//! Everything that can be checked before the run is (the sweep file, its base scenario, `--set`,
//! the `--plot` axes, the output directories, the output files' estimated size against
//! `--max-output-bytes`): bad input exits 2 before any case runs. The CSV (to `--out`, else
//! stdout) and the heat map ([`amfc_plot::heatmap`], aggregated online into core's
//! [`Marginal`], one accumulator per cell) go to temporary files renamed into place once
//! written.
//!
//! A progress bar with rate and ETA is drawn on stderr only when stderr is a terminal. Ctrl-C
//! (or SIGTERM, SIGHUP: [`super::interrupt`]) stops starting new blocks of cases: the ones
//! already running finish, their rows are written as above, and the command exits 128 + the
//! signal's number (130 for Ctrl-C) saying how many cases finished. A second signal exits at
//! once (the rows streamed to stdout so far stay written; a file is not renamed into place).

use std::io::{IsTerminal, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use amfc_core::metrics::Metrics;
use amfc_core::scenario::{describe_error, ControllerKind};
use amfc_core::sweep::{check_jobs, read_base, Cell, Engine, Marginal, Row, Sweep};
use anyhow::anyhow;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use serde::Serialize;

use super::{edits, interrupt, Failure};
use crate::write::budget::{Estimate, MaxOutputArg, SWEEP_HINT};
use crate::write::{persist_all, Staged, Target};
use amfc_plot::{heatmap, histogram};

/// Arguments of `amfc sweep`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The sweep file format is described in docs/sweep.md. Without --out the CSV \
goes to stdout; the summary and the progress bar (on a terminal only) go to stderr. \
Ctrl-C keeps the rows of the cases finished so far, writes them and exits 130."
)]
pub struct SweepArgs {
    /// Sweep file (TOML): `base` (a scenario, relative to this file), `controllers`, `metrics`,
    /// `seed`, `[grid]` and `[monte_carlo]`.
    pub sweep: PathBuf,
    /// Override a key of the base scenario, e.g. `--set load.exponent=1.5` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
    /// Worker threads: 1 to 1024, or 0 for one per core [default: 0].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub jobs: Option<i64>,
    /// Write the CSV to this file instead of stdout (its directory is created if needed).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Also draw an SVG heat map of one metric over two grid axes, or, for a Monte Carlo sweep
    /// with fewer, its histogram per controller [default file: the --out file with .svg, else
    /// <sweep file stem>.svg].
    // The help text's `<...>` reads as an HTML tag to rustdoc; it is meant as written.
    #[allow(rustdoc::invalid_html_tags)]
    #[arg(long, value_name = "FILE.svg", num_args = 0..=1)]
    pub plot: Option<Option<PathBuf>>,
    /// The heat map's x axis: a grid key [default: the first].
    #[arg(long, value_name = "KEY", requires = "plot")]
    pub x: Option<String>,
    /// The heat map's y axis: a grid key [default: the second].
    #[arg(long, value_name = "KEY", requires = "plot")]
    pub y: Option<String>,
    /// The metric the heat map colours [default: ss_error_pct].
    #[arg(long, value_name = "NAME", requires = "plot")]
    pub metric: Option<String>,
    /// The controller whose rows the heat map shows [default: the sweep's first]; a histogram
    /// shows every controller unless this names one.
    #[arg(long, value_name = "NAME", requires = "plot")]
    pub controller: Option<String>,
    /// How the runs are computed: `lanes`, several runs per step in SIMD lanes where a case's
    /// shape allows (one by one otherwise), or `scalar`, one run at a time. The rows are the
    /// same, bit for bit.
    #[arg(long, value_name = "ENGINE", value_enum, default_value_t = EngineArg::Lanes)]
    pub engine: EngineArg,
    /// Do not print the base scenario's plausibility warnings on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// The bound on the output files' estimated size (the CSV with --out, the heat map).
    #[command(flatten)]
    pub budget: MaxOutputArg,
}

/// `--engine`: core's [`Engine`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
// Plain comments on the variants: doc comments would make clap print every option's help in
// its long form.
pub enum EngineArg {
    // The lane engine (SIMD, several runs per step), the scalar engine for what it does not
    // cover.
    #[allow(missing_docs)]
    Lanes,
    // One run at a time.
    #[allow(missing_docs)]
    Scalar,
}

impl From<EngineArg> for Engine {
    fn from(e: EngineArg) -> Self {
        match e {
            EngineArg::Lanes => Engine::Lanes,
            EngineArg::Scalar => Engine::Scalar,
        }
    }
}

/// Runs `amfc sweep`.
pub fn sweep(args: &SweepArgs, out: &mut impl Write, err: &mut impl Write) -> Result<(), Failure> {
    // Set by the first Ctrl-C; the core's runner then starts no new case.
    let cancel = interrupt::flag();
    let origin = args.sweep.display().to_string();
    let sweep = load_sweep(&args.sweep, &args.sets, &args.unsets)?;
    if !args.quiet {
        print_base_warnings(err, &origin, &sweep);
    }
    let plot = match &args.plot {
        None => None,
        Some(file) => Some(PlotSpec::new(&sweep, args, file.as_deref(), &origin)?),
    };
    let csv_target = args
        .out
        .as_deref()
        .map(|p| Target::prepare(p, "--out"))
        .transpose()?;
    let plot_target = plot
        .as_ref()
        .map(|p| Target::prepare(&p.file, "--plot"))
        .transpose()?;
    if let (Some(c), Some(p)) = (&csv_target, &plot_target) {
        if c.target == p.target {
            return Err(Failure::Input(anyhow!(
                "--plot and --out name the same file {}",
                c.target.display()
            )));
        }
    }
    check_budget(
        &sweep,
        csv_target.as_ref(),
        plot.as_ref().zip(plot_target.as_ref()),
        args.budget.max_output_bytes,
    )?;
    let jobs = match check_jobs(args.jobs.unwrap_or(0)).map_err(|e| Failure::Input(e.into()))? {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };

    let mut sweep = sweep;
    sweep.engine = args.engine.into();
    let total = sweep.case_count();
    // The figure aggregates online (one accumulator per heat-map cell, one value per row for
    // a histogram): no row is kept.
    let mut figure = match &plot {
        Some(spec) => Some(Figure::new(&sweep, spec)?),
        None => None,
    };
    let started = Instant::now();
    let mut tally = Tally::default();
    let mut staged: Vec<(Staged, String)> = Vec::new();
    // The rows stream to the CSV as cases finish, in case order.
    match &csv_target {
        Some(t) => {
            let (file, st) = t.dir.temp_file(&t.file_name).map_err(Failure::Run)?;
            let target = st.target().to_path_buf();
            let writing =
                |e: anyhow::Error| Failure::Run(anyhow!("writing {}: {e:#}", target.display()));
            let mut w = csv_writer(std::io::BufWriter::with_capacity(1 << 16, file));
            stream_rows(
                &sweep,
                jobs,
                cancel,
                &mut w,
                figure.as_mut(),
                &mut tally,
                &writing,
            )?;
            let file = w
                .into_inner()
                .map_err(|e| writing(anyhow!("{}", e.error())))?
                .into_inner()
                .map_err(|e| writing(anyhow!("{}", e.error())))?;
            crate::write::sync(&file, &target).map_err(|e| Failure::Run(e.into()))?;
            staged.push((st, format!("CSV, {} rows", tally.rows)));
        }
        None => {
            let mut w = csv_writer(&mut *out);
            let to_stdout = |e: anyhow::Error| match e.downcast::<std::io::Error>() {
                Ok(io) => Failure::stdout(io),
                Err(e) => Failure::Run(e.context("writing to stdout")),
            };
            stream_rows(
                &sweep,
                jobs,
                cancel,
                &mut w,
                figure.as_mut(),
                &mut tally,
                &to_stdout,
            )?;
            w.flush().map_err(Failure::stdout)?;
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let finished = tally.cases;
    let interrupted = finished < total;
    let failed = tally.failed;
    if let (Some(spec), Some(t), Some(figure)) = (&plot, &plot_target, figure) {
        let (svg, what) = match (spec.kind, figure) {
            (PlotKind::HeatMap { x, y }, Figure::HeatMap(map)) => {
                let title = format!(
                    "{}: {} of {}",
                    sweep.base.name(),
                    spec.metric,
                    spec.controller
                );
                (
                    heatmap::render(&title, &map).map_err(|e| Failure::Run(e.into()))?,
                    format!(
                        "heat map of {} for {} over {} x {}",
                        spec.metric, spec.controller, sweep.axes[x].path, sweep.axes[y].path
                    ),
                )
            }
            (_, Figure::Histogram { series, .. }) => {
                let title = format!(
                    "{}: {} over {} cases",
                    sweep.base.name(),
                    spec.metric,
                    finished
                );
                let names: Vec<&str> = series.iter().map(|s| s.label.as_str()).collect();
                let what = format!("histogram of {} for {}", spec.metric, names.join(", "));
                (
                    histogram::render(&title, spec.metric, &series)
                        .map_err(|e| Failure::Run(e.into()))?,
                    what,
                )
            }
            (PlotKind::Histogram, Figure::HeatMap(_)) => {
                return Err(Failure::Run(anyhow!(
                    "--plot: a histogram without its values"
                )))
            }
        };
        staged.push((t.stage(svg.as_bytes()).map_err(Failure::Run)?, what));
    }
    let written = persist_all(staged).map_err(Failure::Run)?;

    let controllers = sweep.controllers.len();
    // The threads that ran, not the ones asked for (never more than the cases need).
    let jobs = amfc_core::sweep::worker_threads(jobs, total);
    let done = if interrupted {
        format!("{finished} of {total} cases")
    } else {
        format!("{total} cases")
    };
    writeln!(
        err,
        "{origin}: {done} x {controllers} controller{} = {} rows, {failed} failed; {wall_s:.2} s on {jobs} job{}{}",
        plural(controllers),
        tally.rows,
        plural(jobs),
        rate_text(finished, wall_s),
    )
    .ok();
    for (path, what) in &written {
        writeln!(err, "wrote {} ({what})", path.display()).ok();
    }
    if interrupted {
        let whereto = csv_target
            .as_ref()
            .map_or_else(|| "stdout".to_string(), |t| t.path.display().to_string());
        return Err(Failure::Interrupted(anyhow!(
            "interrupted: {finished} of {total} cases finished; their {} rows were written to {whereto}",
            tally.rows
        )));
    }
    Ok(())
}

/// Reads the sweep file at `path` (its base relative to it) with the `--set`/`--unset` edits of
/// the base, validated: what `amfc sweep` runs and `amfc check` of a sweep file checks.
pub fn load_sweep(path: &Path, sets: &[String], unsets: &[String]) -> Result<Sweep, Failure> {
    let origin = path.display().to_string();
    let edits = edits(sets, unsets)?;
    let text = amfc_core::files::read_text(path, "sweep file")
        .map_err(|e| Failure::Input(anyhow!(describe_error(&origin, &e))))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Sweep::parse_edited(&text, |base| read_base(&dir, base), &edits)
        .map_err(|e| Failure::Input(anyhow!(describe_error(&origin, &e))))
}

/// The base scenario's plausibility warnings, one `warning:` line each.
pub fn print_base_warnings(err: &mut dyn Write, origin: &str, sweep: &Sweep) {
    for w in sweep.base.warnings() {
        let line = amfc_core::plausibility::describe_base_warning(origin, sweep.base.name(), &w);
        writeln!(err, "warning: {line}").ok();
    }
}

/// ` (N cases/s)` for the summary: whole numbers from 10 cases/s, two significant digits
/// below (`0.25 cases/s`, never `0 cases/s`); nothing when no case finished or the clock saw no
/// time pass.
fn rate_text(finished: usize, wall_s: f64) -> String {
    if finished == 0 || wall_s.is_nan() || wall_s <= 0.0 {
        return String::new();
    }
    let rate = finished as f64 / wall_s;
    if rate >= 10.0 {
        format!(" ({rate:.0} cases/s)")
    } else {
        format!(
            " ({} cases/s)",
            amfc_core::format::significant(rate, 2, -9..2)
        )
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

/// What has been written so far.
#[derive(Debug, Default)]
struct Tally {
    /// Cases whose rows were written.
    cases: usize,
    /// Rows written.
    rows: usize,
    /// Of them, failed cases' rows.
    failed: usize,
}

fn csv_writer<W: Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new().has_headers(false).from_writer(w)
}

/// Runs every case on core's stream ([`Sweep::stream`]: cases made as they are needed) while
/// this thread, which holds stderr's lock, draws the progress bar (only on a terminal), polls
/// Ctrl-C (`cancel`) and writes the rows as they come (core's sweep table:
/// `case,controller,<swept keys>,<metrics>,error`), adding each to `figure`. A write error
/// stops the run and is returned through `failure`.
fn stream_rows<W: Write>(
    sweep: &Sweep,
    jobs: usize,
    cancel: &AtomicBool,
    w: &mut csv::Writer<W>,
    mut figure: Option<&mut Figure>,
    tally: &mut Tally,
    failure: &dyn Fn(anyhow::Error) -> Failure,
) -> Result<(), Failure> {
    let csv_error = |e: csv::Error| match e.into_kind() {
        csv::ErrorKind::Io(io) => anyhow::Error::new(io),
        other => anyhow!("{other:?}"),
    };
    w.write_record(sweep.columns())
        .map_err(|e| failure(csv_error(e)))?;
    let total = sweep.case_count();
    let bar = if std::io::stderr().is_terminal() {
        let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
        if let Ok(style) =
            ProgressStyle::with_template("{bar:40} {pos}/{len} cases  {rate}  ETA {eta}  {msg}")
        {
            bar.set_style(style.with_key(
                "rate",
                |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                    write!(w, "{:.0} cases/s", state.per_sec()).ok();
                },
            ));
        }
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut write_error = None;
    let result = sweep.stream(
        jobs,
        Duration::from_millis(100),
        |done| {
            bar.set_position(done as u64);
            let stop = cancel.load(Ordering::Relaxed);
            if stop {
                bar.set_message("interrupted: finishing the running cases");
            }
            stop
        },
        |case, rows| {
            for row in rows {
                let fields: Vec<Field> = sweep.cells(case, row).into_iter().map(Field).collect();
                if let Err(e) = w.serialize(&fields) {
                    write_error = Some(csv_error(e));
                    return ControlFlow::Break(());
                }
                if let Some(figure) = figure.as_deref_mut() {
                    figure.add(row);
                }
                tally.rows += 1;
                tally.failed += usize::from(row.outcome.is_err());
            }
            tally.cases += 1;
            ControlFlow::Continue(())
        },
    );
    bar.finish_and_clear();
    if let Some(e) = write_error {
        return Err(failure(e));
    }
    result.map(|_| ()).map_err(|e| Failure::Run(anyhow!("{e}")))
}

/// The figure of `--plot`, aggregated as the rows stream by: the heat map's marginal (one
/// accumulator per cell, core's [`Marginal`]), or the histogram's values of the metric.
enum Figure {
    HeatMap(Marginal),
    Histogram {
        metric: &'static str,
        series: Vec<histogram::HistogramSeries>,
        kinds: Vec<ControllerKind>,
    },
}

impl Figure {
    fn new(sweep: &Sweep, spec: &PlotSpec) -> Result<Self, Failure> {
        Ok(match spec.kind {
            PlotKind::HeatMap { x, y } => Figure::HeatMap(
                Marginal::new(sweep, x, y, spec.metric, spec.controller)
                    .map_err(|e| Failure::Input(anyhow!("--plot: {e}")))?,
            ),
            PlotKind::Histogram => {
                let kinds: Vec<ControllerKind> = if spec.controller_given {
                    vec![spec.controller]
                } else {
                    sweep.controllers.clone()
                };
                Figure::Histogram {
                    metric: spec.metric,
                    series: kinds
                        .iter()
                        .map(|kind| histogram::HistogramSeries {
                            label: kind.name().to_string(),
                            values: Vec::new(),
                            missing: 0,
                            failed: 0,
                        })
                        .collect(),
                    kinds,
                }
            }
        })
    }

    fn add(&mut self, row: &Row) {
        match self {
            Figure::HeatMap(map) => map.add(row),
            Figure::Histogram {
                metric,
                series,
                kinds,
            } => {
                let Some(s) = kinds
                    .iter()
                    .position(|k| *k == row.controller)
                    .and_then(|i| series.get_mut(i))
                else {
                    return;
                };
                match &row.outcome {
                    Ok(m) => match m.get(metric).flatten().filter(|v| v.is_finite()) {
                        Some(v) => s.values.push(v),
                        None => s.missing += 1,
                    },
                    Err(_) => s.failed += 1,
                }
            }
        }
    }
}

/// Refuses, before any case runs, output files (the CSV to `--out`, the heat map) whose
/// estimated size ([`crate::write::budget`]) is past `max_bytes`. The CSV to stdout is not
/// bounded.
fn check_budget(
    sweep: &Sweep,
    csv: Option<&Target>,
    plot: Option<(&PlotSpec, &Target)>,
    max_bytes: u64,
) -> Result<(), Failure> {
    let mut estimate = Estimate::new();
    let mut what = Vec::new();
    if let Some(t) = csv {
        let cases = sweep.case_count() as u64;
        let controllers = sweep.controllers.len() as u64;
        let name = sweep
            .controllers
            .iter()
            .map(|k| k.name().len() as u64)
            .max()
            .unwrap_or(0);
        // The case number and the controller with their commas, and the (empty) error's newline.
        let text = cases.max(1).to_string().len() as u64 + 1 + name + 1 + 1;
        let numbers = sweep.swept_keys().len() + sweep.metrics.len();
        estimate.table(
            &sweep.columns(),
            cases.saturating_mul(controllers),
            text,
            numbers,
        );
        what.push(format!("the CSV {}", t.path.display()));
    }
    if let Some((spec, t)) = plot {
        match spec.kind {
            PlotKind::HeatMap { x, y } => {
                let cells = sweep.axes[x].values.len() * sweep.axes[y].values.len();
                estimate.heat_map(cells as u64);
                what.push(format!("the heat map {}", t.path.display()));
            }
            // A histogram's size is bounded by its bins, whatever the number of cases.
            PlotKind::Histogram => {
                estimate.heat_map(HISTOGRAM_CELLS_BOUND);
                what.push(format!("the histogram {}", t.path.display()));
            }
        }
    }
    if what.is_empty() {
        return Ok(());
    }
    estimate
        .check(&what.join(" and "), SWEEP_HINT, max_bytes)
        .map_err(Failure::Input)
}

/// An upper bound of a histogram's elements (bins per panel times panels), for its size estimate.
const HISTOGRAM_CELLS_BOUND: u64 = 1000;

/// What `--plot`, `--x`, `--y`, `--metric` and `--controller` ask for, checked against the sweep.
struct PlotSpec {
    /// A heat map over two grid axes, or a histogram per controller.
    kind: PlotKind,
    metric: &'static str,
    /// The heat map's controller; the histogram's only one when `--controller` names it.
    controller: ControllerKind,
    /// `--controller` was given.
    controller_given: bool,
    file: PathBuf,
}

/// The figure `--plot` draws.
#[derive(Debug, Clone, Copy)]
enum PlotKind {
    /// A heat map over the grid axes of index `x` and `y` in [`Sweep::axes`].
    HeatMap { x: usize, y: usize },
    /// A Monte Carlo sweep with fewer than two grid axes: the metric's histogram per controller.
    Histogram,
}

impl PlotSpec {
    fn new(
        sweep: &Sweep,
        args: &SweepArgs,
        file: Option<&Path>,
        origin: &str,
    ) -> Result<Self, Failure> {
        let input = |m: String| Failure::Input(anyhow!(m));
        let axes: Vec<&str> = sweep.axes.iter().map(|a| a.path.as_str()).collect();
        let listed = if axes.is_empty() {
            "none".to_string()
        } else {
            axes.join(", ")
        };
        let monte_carlo = !sweep.vary.is_empty() || sweep.draw_seed.is_some() || sweep.draws > 1;
        let kind = if axes.len() < 2 && monte_carlo {
            if let Some((option, key)) = [("--x", &args.x), ("--y", &args.y)]
                .into_iter()
                .find_map(|(o, k)| k.as_ref().map(|k| (o, k)))
            {
                return Err(input(format!(
                    "{option} {key}: {origin} has fewer than two [grid] axes ({listed}), so --plot draws a histogram per controller, which has no {option}"
                )));
            }
            PlotKind::Histogram
        } else {
            if axes.len() < 2 {
                return Err(input(format!(
                    "--plot: the heat map needs a sweep with at least two [grid] axes (or Monte Carlo draws, for a histogram); {origin} has {} ({listed})",
                    axes.len()
                )));
            }
            let axis = |option: &str, given: Option<&String>, default: usize| match given {
                None => Ok(default),
                Some(key) => axes.iter().position(|a| a == key).ok_or_else(|| {
                    input(format!(
                        "{option} {key}: not a [grid] axis of {origin}; its axes are {listed}"
                    ))
                }),
            };
            let x = axis("--x", args.x.as_ref(), 0)?;
            let y = axis("--y", args.y.as_ref(), if x == 1 { 0 } else { 1 })?;
            if x == y {
                return Err(input(format!(
                    "--x and --y are both {}; the heat map needs two different axes",
                    axes[x]
                )));
            }
            PlotKind::HeatMap { x, y }
        };
        let metric = args.metric.as_deref().unwrap_or("ss_error_pct");
        let metric = match sweep.metrics.iter().find(|m| **m == metric) {
            Some(m) => *m,
            None if Metrics::NAMES.contains(&metric) => {
                return Err(input(format!(
                    "--metric {metric}: not kept by {origin} (its metrics are {})",
                    sweep.metrics.join(", ")
                )))
            }
            None => {
                return Err(input(format!(
                    "--metric {metric}: unknown metric; expected one of {}",
                    sweep.metrics.join(", ")
                )))
            }
        };
        let names: Vec<&str> = sweep.controllers.iter().map(|k| k.name()).collect();
        let controller = match &args.controller {
            None => sweep.controllers[0],
            Some(name) => sweep
                .controllers
                .iter()
                .copied()
                .find(|k| k.name() == name)
                .ok_or_else(|| {
                    input(format!(
                        "--controller {name}: not swept by {origin} (its controllers are {})",
                        names.join(", ")
                    ))
                })?,
        };
        let file = match file {
            Some(f) => f.to_path_buf(),
            None => match &args.out {
                Some(csv) => csv.with_extension("svg"),
                None => {
                    let stem = args
                        .sweep
                        .file_stem()
                        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy());
                    PathBuf::from(format!("{stem}.svg"))
                }
            },
        };
        Ok(PlotSpec {
            kind,
            metric,
            controller,
            controller_given: args.controller.is_some(),
            file,
        })
    }
}

/// One CSV cell, from core's [`Cell`].
struct Field<'a>(Cell<'a>);

impl Serialize for Field<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0 {
            // The csv crate writes f64 with ryu: the shortest text that parses back to the value.
            Cell::Float(x) => s.serialize_f64(x),
            Cell::Int(i) => s.serialize_i64(i),
            Cell::Text(t) => s.serialize_str(t),
            Cell::Value(v) => s.serialize_str(&v.to_string()),
            Cell::Empty => s.serialize_none(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::rate_text;

    /// Issue 27, item 6: a slow sweep's summary gives its rate, not "0 cases/s".
    #[test]
    fn the_rate_is_never_zero_cases_per_second() {
        assert_eq!(rate_text(1447, 1.0), " (1447 cases/s)");
        assert_eq!(rate_text(1, 4.0), " (0.25 cases/s)");
        assert_eq!(rate_text(3, 1000.0), " (0.003 cases/s)");
        assert_eq!(rate_text(0, 2.0), "");
        assert_eq!(rate_text(5, 0.0), "");
    }
}
