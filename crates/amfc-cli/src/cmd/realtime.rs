//! `amfc realtime SCENARIO --controller amfc|hgmfc|pid [--duration-s S] [--no-rt] [--json]
//! [--out-dir DIR] [--set KEY=VALUE]... [--max-output-bytes N]`
//!
//! Runs the scenario's discrete controller ([`Scenario::controller`]) on the wall clock at the
//! scenario's controller period for `--duration-s` seconds (`round(S / T)` periods), closing the
//! loop around the simulated servo stepped in lockstep ([`crate::realtime::cycle`]), and reports
//! the timing it measured: wake-up lateness, the controller's compute time, the period's work
//! (p50, p99, p99.9, max) and the missed deadlines, as a table or, with `--json`, as
//! [`Report`]. Unless `--no-rt`, the loop's thread asks for locked memory, one CPU of its own
//! and `SCHED_FIFO` ([`crate::realtime::os`]); a refusal is a warning, not an error.
//!
//! With `--out-dir`: `<scenario>-realtime-<controller>.csv`, the trajectory with the columns of
//! `amfc run` (equal to the offline run of the same discrete controller), and
//! `<scenario>-realtime-lateness.svg`, both streamed into temporary files and renamed into place
//! only when the loop finished; a failure or a signal leaves neither. Their size is estimated
//! before anything runs and refused past `--max-output-bytes` ([`crate::write::budget`]).
//! Ctrl-C (or SIGTERM, SIGHUP: [`super::interrupt`]) stops the loop, prints what was measured so
//! far and exits 128 + the signal's number (130 for Ctrl-C).
//!
//! With `--plant udp:IP:PORT` the controller drives a plant at the other end of UDP instead of
//! the simulated servo ([`super::realtime_udp`], docs/hil.md); the rest is as here.

use std::io::Write;
use std::path::PathBuf;

use std::sync::atomic::AtomicBool;

use amfc_core::control::AnyController;
use amfc_core::observe::{Column, Every, Observer, Sample};
use amfc_core::plant::{ServoFamily, WithPlant};
use amfc_core::sampled::{SampledLoop, SampledRun};
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sim::Sampling;
use anyhow::anyhow;

use super::realtime_udp::UdpPlantArgs;
use super::run::{print_written, Written};
use super::{interrupt, load, warn_design, Failure, Loaded};
use crate::realtime::cycle::{self, Ended, Plan};
use crate::realtime::os;
use crate::realtime::stats::{Report, Timings};
use crate::write::budget::{self, Estimate, MaxOutputArg};
use crate::write::csv::CsvWriter;
use crate::write::lateness::LatenessRecorder;
use crate::write::{persist_all, Opt, OutDir, Staged};

/// The longest run `--duration-s` allows (s).
pub const MAX_DURATION_S: f64 = 3600.0;

/// A controller `amfc realtime` can run: the discrete ones with a feedback law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RealtimeController {
    /// The AMFC of eqn 28.
    Amfc,
    /// The HGMFC relay of eqn 27.
    Hgmfc,
    /// The PID of eqn 46.
    Pid,
}

impl RealtimeController {
    /// The scenario's controller of this kind.
    pub fn kind(self) -> ControllerKind {
        match self {
            RealtimeController::Amfc => ControllerKind::Amfc,
            RealtimeController::Hgmfc => ControllerKind::Hgmfc,
            RealtimeController::Pid => ControllerKind::Pid,
        }
    }
}

/// Arguments of `amfc realtime`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The table (or, with --json, the JSON) goes to stdout; with --json the list of \
files written goes to stderr. Timing figures and how to run on a PREEMPT_RT machine: \
docs/realtime.md."
)]
pub struct RealtimeArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md).
    pub scenario: PathBuf,
    /// The discrete controller to run on the wall clock.
    #[arg(long, value_enum)]
    pub controller: RealtimeController,
    /// Wall-clock time to run (s): round(S / controller period) periods; finite, > 0, <= 3600
    /// [default: 1; with --plant, the scenario's simulation.duration_s].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration_s: Option<f64>,
    /// Skip locking memory, pinning to a CPU and real-time priority (for shared machines, tests).
    #[arg(long)]
    pub no_rt: bool,
    /// Print the report as JSON: period_s, periods, missed_deadlines, lateness_us, compute_ns,
    /// work_ns (each {p50, p99, p999, max}) and settings.
    #[arg(long)]
    pub json: bool,
    /// Do not print warnings (the AMFC design's, the real-time policy's) on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Write the trajectory CSV and the lateness SVG into this directory (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Override a scenario key, e.g. `--set plant.mass_kg=60` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
    /// The bound on the output files' estimated size.
    #[command(flatten)]
    pub budget: MaxOutputArg,
    /// A plant at the other end of UDP instead of the simulated servo.
    #[command(flatten)]
    pub link: UdpPlantArgs,
}

/// `--duration-s` without a value and without `--plant` (s).
pub const DEFAULT_DURATION_S: f64 = 1.0;

/// Checks `--duration-s`: finite, > 0 and at most [`MAX_DURATION_S`].
pub fn check_duration(duration_s: f64) -> Result<f64, Failure> {
    if duration_s.is_finite() && duration_s > 0.0 && duration_s <= MAX_DURATION_S {
        Ok(duration_s)
    } else {
        Err(Failure::Input(anyhow!(
            "--duration-s must be finite, > 0 and <= {MAX_DURATION_S} s (got {})",
            amfc_core::Num(duration_s)
        )))
    }
}

/// The output file names.
pub(crate) fn csv_name(s: &Scenario, kind: ControllerKind) -> String {
    format!("{}-realtime-{}.csv", s.name(), kind.name())
}

pub(crate) fn svg_name(s: &Scenario) -> String {
    format!("{}-realtime-lateness.svg", s.name())
}

/// What both loops of `amfc realtime` start from: the scenario, the plan of periods, the
/// controller's side of the loop and the output directory, checked before anything runs.
pub(crate) struct Setup {
    /// The scenario.
    pub loaded: Loaded,
    /// The controller run.
    pub kind: ControllerKind,
    /// The periods (the spin margin is set on the loop's thread).
    pub plan: Plan,
    /// The controller's side of the loop.
    pub control: SampledLoop<AnyController>,
    /// A real loop (its CSV has the sensor columns).
    pub real_loop: bool,
    /// The output directory, made and proved writable.
    pub dir: Option<OutDir>,
}

impl Setup {
    /// Loads and checks what `args` ask for; `--duration-s` defaults to `default_duration_s`
    /// (None: the scenario's `simulation.duration_s`).
    pub(crate) fn new(
        args: &RealtimeArgs,
        default_duration_s: Option<f64>,
        err: &mut dyn Write,
    ) -> Result<Self, Failure> {
        if let Some(d) = args.duration_s {
            check_duration(d)?;
        }
        let loaded = load(&args.scenario, &args.sets, &args.unsets)?;
        let s = &loaded.scenario;
        let origin = &loaded.origin;
        let duration_s = check_duration(
            args.duration_s
                .or(default_duration_s)
                .unwrap_or(s.timing().duration_s),
        )?;
        let kind = args.controller.kind();
        let timing = s.timing();
        if timing.sampling == Sampling::PerStage {
            return Err(Failure::Input(anyhow!(
                "{origin}: simulation.sampling = \"per_stage\" needs a controller in continuous form; \
amfc realtime runs the discrete controller, held over its period (use \"held\")"
            )));
        }
        let period_s = timing.controller_period_s();
        let periods = (duration_s / period_s).round();
        if periods < 1.0 {
            return Err(Failure::Input(anyhow!(
                "--duration-s {} is less than half the controller period of {origin} ({} s): no \
period to run",
                amfc_core::Num(duration_s),
                amfc_core::Num(period_s)
            )));
        }
        // Finite and >= 1; past u64::MAX (a period below ~1e-16 s) it saturates, and Ctrl-C ends it.
        let periods = periods as u64;
        let plan = Plan {
            period_s,
            substeps: timing.controller_substeps,
            periods,
            reference_m_per_s: s.reference().nominal_m_per_s(),
            reference_kind: s.reference().kind(),
            current_limit_ma: s.servo().params.current_limit_ma,
            // Set once the loop's thread knows its policy.
            spin_margin_ns: 0,
        };
        let controller = s
            .controller(kind)
            .map_err(|e| Failure::core(origin, &e))?
            .ok_or_else(|| Failure::Input(anyhow!("{kind} has no discrete controller")))?;
        let control = s
            .sampled_loop(controller)
            .map_err(|e| Failure::core(origin, &e))?;
        let real_loop = !s.is_ideal_loop();
        warn_design(&loaded, &args.sets, &args.unsets, &[kind], args.quiet, err)?;

        let dir = match &args.out_dir {
            Some(d) => Some(OutDir::prepare(d).map_err(Failure::Input)?),
            None => None,
        };
        Ok(Setup {
            loaded,
            kind,
            plan,
            control,
            real_loop,
            dir,
        })
    }

    /// The trajectory's CSV in the output directory, if there is one: `amfc run`'s columns (and
    /// the lateness plot beside it), or `chosen` and a flag column (alone); the files' size
    /// checked against the bound first.
    pub(crate) fn open_csv(
        &self,
        args: &RealtimeArgs,
        chosen: Option<(&'static [Column], &'static str)>,
    ) -> Result<Option<CsvWriter>, Failure> {
        let s = &self.loaded.scenario;
        let (Some(d), Some(path)) = (&self.dir, &args.out_dir) else {
            return Ok(None);
        };
        let name = csv_name(s, self.kind);
        let plot = chosen.is_none();
        let mut names = vec![name.clone()];
        if plot {
            names.push(svg_name(s));
        }
        d.check_targets(&names).map_err(Failure::Input)?;
        let mut estimate = Estimate::new();
        let rows = budget::decimated_rows(self.plan.n_steps(), s.record_every() as u64);
        match chosen {
            None => estimate.csv(rows, Sample::columns(self.real_loop)),
            Some((columns, flag)) => {
                let names: Vec<&str> = columns.iter().map(|c| c.name()).chain([flag]).collect();
                estimate.csv(rows, &names);
            }
        }
        if plot {
            estimate.lateness_plot();
        }
        estimate
            .check_files_in(path, budget::REALTIME_HINT, args.budget.max_output_bytes)
            .map_err(Failure::Input)?;
        let csv = match chosen {
            None => CsvWriter::create(d, &name, self.real_loop),
            Some((columns, flag)) => CsvWriter::with_columns(d, &name, columns, flag),
        };
        csv.map(Some).map_err(Failure::Input)
    }
}

/// Runs `amfc realtime`.
pub fn realtime(
    args: &RealtimeArgs,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> Result<(), Failure> {
    // Before any temporary file exists, so Ctrl-C always finds the handler that removes them.
    let interrupted = interrupt::flag();
    if args.link.plant.is_some() {
        return super::realtime_udp::realtime_udp(args, interrupted, out, err);
    }
    let setup = Setup::new(args, Some(DEFAULT_DURATION_S), err)?;
    let csv = setup.open_csv(args, None)?;
    let Setup {
        loaded,
        kind,
        plan,
        control,
        dir,
        ..
    } = setup;
    let s = &loaded.scenario;
    let origin = &loaded.origin;
    let (periods, period_s) = (plan.periods, plan.period_s);

    // Everything the loop touches is allocated here, before memory is locked.
    let timings = Timings::new().map_err(Failure::Run)?;
    let mut lateness = dir
        .as_ref()
        .map(|_| LatenessRecorder::new(periods, period_s));
    let mut observer = Every::new(s.record_every(), Opt(csv));
    let rt = !args.no_rt;

    let (result, settings) = os::on_loop_thread(
        "amfc-realtime",
        "the realtime loop",
        rt,
        args.quiet,
        err,
        |spin_margin_ns| {
            let plan = Plan {
                spin_margin_ns,
                ..plan
            };
            let mut on_period = |t: cycle::PeriodTiming| {
                if let Some(l) = lateness.as_mut() {
                    l.add(t.k, t.lateness_ns);
                }
            };
            // The scenario's plant with its valve, the loop's period through its sensors.
            s.on_valve_plant(Live {
                scenario: s,
                control,
                plan,
                observer: &mut observer,
                timings,
                on_period: &mut on_period,
                stop: interrupted,
            })
        },
    )
    .map_err(Failure::Run)?;
    let outcome = result.map_err(|e| match Failure::core(origin, &e) {
        Failure::Run(e) => Failure::Run(e.context(format!("realtime {kind} run failed"))),
        other => other,
    })?;
    let report = outcome.timings.report(
        period_s,
        outcome.periods,
        outcome.missed_deadlines,
        settings,
    );

    if outcome.ended == Ended::Interrupted {
        // What was measured so far; the temporary files go with `observer` and `lateness`.
        print_report(out, s, kind, &report, args.json)?;
        return Err(Failure::Interrupted(anyhow!(
            "interrupted after {} of {periods} periods; no file was written",
            outcome.periods
        )));
    }

    let written = write_files(
        &loaded,
        kind,
        dir.as_ref(),
        observer,
        lateness,
        &report,
        plan,
    )?;
    print_report(out, s, kind, &report, args.json)?;
    if args.json {
        print_written(err, &written).ok();
    } else {
        print_written(out, &written).map_err(Failure::stdout)?;
    }
    Ok(())
}

/// Finishes the run's files (the CSV in `observer`, the lateness plot) and renames them into
/// place, all or nothing.
pub(crate) fn write_files(
    loaded: &Loaded,
    kind: ControllerKind,
    dir: Option<&OutDir>,
    observer: Every<Opt<CsvWriter>>,
    lateness: Option<LatenessRecorder>,
    report: &Report,
    plan: Plan,
) -> Result<Vec<Written>, Failure> {
    let s = &loaded.scenario;
    let mut staged: Vec<(Staged, String)> = Vec::new();
    let Opt(csv) = observer.into_inner();
    if let Some(csv) = csv {
        let (file, rows) = csv
            .finish()
            .map_err(|e| Failure::core(&loaded.origin, &e))?;
        staged.push((file, format!("CSV, {rows} rows")));
    }
    if let (Some(d), Some(l)) = (dir, lateness) {
        let svg = l
            .render(
                &format!("{} {kind}", s.name()),
                report.lateness_us.map(|p| p.p99),
                plan.periods as f64 * plan.period_s * 1e3,
            )
            .map_err(Failure::Run)?;
        let (mut file, file_staged) = d.temp_file(&svg_name(s)).map_err(Failure::Run)?;
        let target = file_staged.target().to_path_buf();
        file.write_all(svg.as_bytes())
            .and_then(|()| crate::write::sync(&file, &target))
            .map_err(|e| Failure::Run(anyhow!("writing {}: {e}", target.display())))?;
        staged.push((file_staged, "plot of wake-up lateness per period".into()));
    }
    Ok(persist_all(staged)
        .map_err(Failure::Run)?
        .into_iter()
        .map(|(path, what)| Written { path, what })
        .collect())
}

/// The report as a table (with a title line) or as JSON.
pub(crate) fn print_report(
    out: &mut dyn Write,
    s: &Scenario,
    kind: ControllerKind,
    report: &Report,
    json: bool,
) -> Result<(), Failure> {
    if json {
        let text = amfc_core::json::to_string_pretty(report).map_err(|e| Failure::Run(e.into()))?;
        writeln!(out, "{text}").map_err(Failure::stdout)
    } else {
        writeln!(out, "{}: {kind} on the wall clock", s.name()).map_err(Failure::stdout)?;
        report.print_table(out).map_err(Failure::stdout)
    }
}

/// The wall-clock loop on the plant of the scenario's valve ([`Scenario::on_valve_plant`]).
struct Live<'a, O> {
    scenario: &'a Scenario,
    control: SampledLoop<AnyController>,
    plan: Plan,
    observer: &'a mut O,
    timings: Timings,
    on_period: &'a mut dyn FnMut(cycle::PeriodTiming),
    stop: &'a AtomicBool,
}

impl<O: Observer> WithPlant for Live<'_, O> {
    type Output = amfc_core::Result<cycle::Outcome>;

    fn with<P: ServoFamily>(self, plant: P) -> Self::Output {
        let mut run = SampledRun::new(self.scenario.stepper(plant), self.control);
        cycle::run(
            &mut run,
            self.plan,
            self.observer,
            self.timings,
            self.on_period,
            self.stop,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_duration_is_finite_positive_and_bounded() {
        assert!(check_duration(1.0).is_ok());
        assert!(check_duration(3600.0).is_ok());
        for (bad, shown) in [
            (0.0, "0"),
            (-1.0, "-1"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (1e9, "1000000000"),
            (3600.5, "3600.5"),
        ] {
            let msg = check_duration(bad).unwrap_err().error().to_string();
            assert_eq!(
                msg,
                format!("--duration-s must be finite, > 0 and <= 3600 s (got {shown})")
            );
        }
    }
}
