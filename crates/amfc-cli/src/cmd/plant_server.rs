//! `amfc plant-server SCENARIO --bind IP:PORT [--peer IP:PORT] [--mode lockstep|clock]
//! [--duration-s S] [--watchdog-periods N] [--timeout-ms MS] [--wait-s S] [--raw] [--no-rt]
//! [--json] [--out-dir DIR] [--set KEY=VALUE]...` (docs/hil.md): the scenario's plant (its
//! valve, and the sensing end of its sensors: noise, quantisation, delay) served over UDP to a
//! controller elsewhere ([`crate::hil::server::serve`]).
//!
//! The first line printed is the address bound (`listening on 127.0.0.1:40123`; with `--json`
//! the object `{"address": ...}`), so a port 0 chosen by the OS can be read by whoever starts
//! the controller. Without `--peer` the server waits (`--wait-s`, default 60 s) for a first
//! valid datagram, a hello or a command, and its sender is the peer. The run is
//! `round(S / T)` controller periods (`--duration-s`, default `simulation.duration_s`), each
//! stepped on its command (`--mode lockstep`, the default: deterministic) or on the wall clock
//! (`--mode clock`); the watchdog holds the valve at 0 mA after `--watchdog-periods` periods
//! without a valid command. With `--out-dir`, `<name>-plant-server.csv` has `amfc run`'s
//! columns but the reference model's, and `watchdog` (0 or 1), written to a temporary file and
//! renamed into place only when the run finished. The figures (timing, what crossed the wire,
//! the watchdog) go to stdout as a table or, with `--json`, one JSON line.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use amfc_core::observe::{Every, RunMeta};
use amfc_core::plant::{ServoFamily, WithPlant};
use amfc_core::scenario::Scenario;
use amfc_core::sim::Sampling;
use anyhow::anyhow;
use serde::Serialize;

use super::realtime::check_duration;
use super::run::{print_written, Written};
use super::{interrupt, load, Failure};
use crate::hil::link::{bind, parse_addr, Endpoint, Traffic};
use crate::hil::server::{self, Ended, Mode, ServerOutcome, ServerPlan};
use crate::hil::watchdog::WatchdogReport;
use crate::hil::wire::Framing;
use crate::hil::{plant_columns, WATCHDOG_COLUMN};
use crate::realtime::os::{self, Settings};
use crate::realtime::stats::{ns_cells, print_rows, us_cells, Percentiles};
use crate::write::budget::{self, Estimate, MaxOutputArg};
use crate::write::csv::CsvWriter;
use crate::write::{persist_all, Opt, OutDir};

/// The longest `--wait-s` (s): a day.
pub const MAX_WAIT_S: f64 = 86_400.0;

/// Arguments of `amfc plant-server`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The first line on stdout is the address bound; the figures follow when the run \
ends (with --json, one JSON line each). The wire format and both ends: docs/hil.md."
)]
pub struct PlantServerArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md).
    pub scenario: PathBuf,
    /// The address to serve on, IP:PORT (port 0: the OS chooses; the first line says which).
    #[arg(long, value_name = "IP:PORT")]
    pub bind: String,
    /// The controller's address [default: the sender of the first valid datagram].
    #[arg(long, value_name = "IP:PORT")]
    pub peer: Option<String>,
    /// Step the plant one period per command (lockstep, deterministic) or one per controller
    /// period of wall time (clock), holding the last command.
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    pub mode: Mode,
    /// Simulated time to serve (s): round(S / controller period) periods; finite, > 0, <= 3600
    /// [default: the scenario's simulation.duration_s].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration_s: Option<f64>,
    /// Periods in a row without a valid command after which the valve current is 0 (>= 1).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 10,
        value_parser = clap::value_parser!(u64).range(1..=1_000_000_000)
    )]
    pub watchdog_periods: u64,
    /// Lockstep: how long to wait for a command before the period runs without one (ms).
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 1000,
        value_parser = clap::value_parser!(u64).range(1..=3_600_000)
    )]
    pub timeout_ms: u64,
    /// Without --peer: how long to wait for the first datagram before giving up (s; finite,
    /// > 0, <= 86400).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 60.0,
        allow_negative_numbers = true
    )]
    pub wait_s: f64,
    /// Datagrams without the 24-byte header: the bare doubles (no sequence numbers).
    #[arg(long)]
    pub raw: bool,
    /// Clock mode: skip locking memory, pinning to a CPU and real-time priority.
    #[arg(long)]
    pub no_rt: bool,
    /// Print the address and the figures as JSON, one line each.
    #[arg(long)]
    pub json: bool,
    /// Do not print warnings (the real-time policy's) on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Write the plant's trajectory CSV into this directory (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Override a scenario key, e.g. `--set plant.mass_kg=60` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default (repeatable; applied before
    /// every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
    /// The bound on the output file's estimated size.
    #[command(flatten)]
    pub budget: MaxOutputArg,
}

/// The CSV's name.
fn csv_name(s: &Scenario) -> String {
    format!("{}-plant-server.csv", s.name())
}

/// What the server prints at the end (`--json`: one line).
#[derive(Debug, Serialize)]
struct ServerReport {
    /// The address bound.
    address: String,
    /// The controller's address, once known.
    peer: Option<String>,
    /// lockstep or clock.
    mode: Mode,
    /// Datagrams without the header.
    raw: bool,
    /// The controller period (s).
    period_s: f64,
    /// Periods planned.
    periods: u64,
    /// Periods run.
    periods_run: u64,
    /// Clock mode: periods whose work ended after the next deadline.
    missed_deadlines: u64,
    /// Clock mode: wake-up lateness (us).
    lateness_us: Option<Percentiles<f64>>,
    /// Lockstep: measurement sent to its command received (us).
    response_us: Option<Percentiles<f64>>,
    /// The plant's period: its RK4 steps and their recording (ns).
    step_ns: Option<Percentiles<u64>>,
    /// The period's work, to the next measurement sent (ns).
    work_ns: Option<Percentiles<u64>>,
    /// What the OS granted the loop (clock mode asks; lockstep does not).
    settings: Settings,
    /// What crossed.
    traffic: Traffic,
    /// What the watchdog did.
    watchdog: WatchdogReport,
}

impl ServerReport {
    fn print(&self, out: &mut dyn Write, name: &str, json: bool) -> Result<(), Failure> {
        if json {
            let text = amfc_core::json::to_string(self).map_err(|e| Failure::Run(e.into()))?;
            return writeln!(out, "{text}").map_err(Failure::stdout);
        }
        let mut write = || -> std::io::Result<()> {
            writeln!(
                out,
                "{name}: the plant served on {} to {}, {}, {}",
                self.address,
                self.peer.as_deref().unwrap_or("no controller"),
                match self.mode {
                    Mode::Lockstep => "lockstep",
                    Mode::Clock => "on the wall clock",
                },
                if self.raw {
                    "raw doubles"
                } else {
                    "with headers"
                }
            )?;
            writeln!(
                out,
                "period {} us, {} of {} periods",
                amfc_core::Num((self.period_s * 1e9).round() / 1e3),
                self.periods_run,
                self.periods
            )?;
            if self.mode == Mode::Clock {
                writeln!(out, "settings: {}", self.settings.describe())?;
                writeln!(
                    out,
                    "missed deadlines: {} of {}",
                    self.missed_deadlines, self.periods_run
                )?;
            }
            writeln!(out)?;
            let first = match self.mode {
                Mode::Clock => ("wake-up lateness (us)", us_cells(self.lateness_us)),
                Mode::Lockstep => ("command's response (us)", us_cells(self.response_us)),
            };
            print_rows(
                out,
                &[
                    first,
                    ("plant's period (ns)", ns_cells(self.step_ns)),
                    ("period's work (ns)", ns_cells(self.work_ns)),
                ],
            )?;
            writeln!(out)?;
            self.traffic.print(out)?;
            writeln!(out, "{}", self.watchdog.describe())
        };
        write().map_err(Failure::stdout)
    }
}

/// The server's run on the plant of the scenario's valve ([`Scenario::on_valve_plant`]).
struct Serve<'a> {
    scenario: &'a Scenario,
    plan: ServerPlan,
    link: &'a mut Endpoint,
    observer: &'a mut Every<Opt<CsvWriter>>,
    stop: &'a AtomicBool,
}

impl WithPlant for Serve<'_> {
    type Output = amfc_core::Result<ServerOutcome>;

    fn with<P: ServoFamily>(self, plant: P) -> Self::Output {
        let mut end = self.scenario.plant_end(plant)?;
        server::serve(&mut end, self.plan, self.link, self.observer, self.stop)
    }
}

/// Runs `amfc plant-server`.
pub fn plant_server(
    args: &PlantServerArgs,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> Result<(), Failure> {
    // Before any temporary file exists, so Ctrl-C always finds the handler that removes them.
    let interrupted = interrupt::flag();
    let local = parse_addr("--bind", &args.bind).map_err(Failure::Input)?;
    let peer = match &args.peer {
        Some(p) => Some(parse_addr("--peer", p).map_err(Failure::Input)?),
        None => None,
    };
    if !(args.wait_s.is_finite() && args.wait_s > 0.0 && args.wait_s <= MAX_WAIT_S) {
        return Err(Failure::Input(anyhow!(
            "--wait-s must be finite, > 0 and <= {MAX_WAIT_S} s (got {})",
            amfc_core::Num(args.wait_s)
        )));
    }
    if let Some(d) = args.duration_s {
        check_duration(d)?;
    }
    let loaded = load(&args.scenario, &args.sets, &args.unsets)?;
    let s = &loaded.scenario;
    let origin = &loaded.origin;
    let timing = s.timing();
    let duration_s = check_duration(args.duration_s.unwrap_or(timing.duration_s))?;
    if timing.sampling == Sampling::PerStage {
        return Err(Failure::Input(anyhow!(
            "{origin}: simulation.sampling = \"per_stage\" needs a controller in continuous form; \
the plant server holds each command over its period (use \"held\")"
        )));
    }
    let period_s = timing.controller_period_s();
    let periods = (duration_s / period_s).round();
    if periods < 1.0 {
        return Err(Failure::Input(anyhow!(
            "--duration-s {} is less than half the controller period of {origin} ({} s): no \
period to serve",
            amfc_core::Num(duration_s),
            amfc_core::Num(period_s)
        )));
    }
    let periods = periods as u64;
    let n_steps = periods.saturating_mul(timing.controller_substeps as u64);
    let real_loop = !s.is_ideal_loop();
    let columns = plant_columns(real_loop);

    let dir = match &args.out_dir {
        Some(d) => Some(OutDir::prepare(d).map_err(Failure::Input)?),
        None => None,
    };
    let csv = match (&dir, &args.out_dir) {
        (Some(d), Some(path)) => {
            let name = csv_name(s);
            d.check_target(&name).map_err(Failure::Input)?;
            let mut estimate = Estimate::new();
            let names: Vec<&str> = columns
                .iter()
                .map(|c| c.name())
                .chain([WATCHDOG_COLUMN])
                .collect();
            estimate.csv(
                budget::decimated_rows(n_steps, s.record_every() as u64),
                &names,
            );
            estimate
                .check_run_files(path, args.budget.max_output_bytes)
                .map_err(Failure::Input)?;
            Some(
                CsvWriter::with_columns(d, &name, columns, WATCHDOG_COLUMN)
                    .map_err(Failure::Input)?,
            )
        }
        _ => None,
    };

    let socket = bind("--bind", local).map_err(Failure::Input)?;
    let framing = if args.raw {
        Framing::Raw
    } else {
        Framing::Header
    };
    let mut link = Endpoint::new(socket, framing, peer);
    let address = link
        .local_addr()
        .map_err(|e| Failure::Run(anyhow!("reading the socket's address: {e}")))?;
    if args.json {
        let line = serde_json::json!({ "address": address.to_string() });
        writeln!(out, "{line}").map_err(Failure::stdout)?;
    } else {
        writeln!(out, "listening on {address}").map_err(Failure::stdout)?;
    }
    out.flush().map_err(Failure::stdout)?;

    if link.peer().is_none() {
        let wait = Duration::from_secs_f64(args.wait_s);
        let came = server::wait_for_peer(&mut link, wait, interrupted)
            .map_err(|e| Failure::Run(anyhow!("the plant's UDP socket: {e}")))?;
        if !came {
            if interrupted.load(std::sync::atomic::Ordering::Relaxed) {
                return Err(Failure::Interrupted(anyhow!(
                    "interrupted before a controller said hello; no file was written"
                )));
            }
            return Err(Failure::Run(anyhow!(
                "no valid datagram from a controller on {address} within {} s (--wait-s); no \
file was written",
                amfc_core::Num(args.wait_s)
            )));
        }
    }

    let n = usize::try_from(n_steps).unwrap_or(usize::MAX);
    let plan = ServerPlan {
        mode: args.mode,
        periods,
        period_s,
        watchdog_periods: args.watchdog_periods,
        timeout: Duration::from_millis(args.timeout_ms),
        // Set once the loop's thread knows its policy.
        spin_margin_ns: 0,
        meta: RunMeta {
            n_steps: n,
            dt_s: timing.dt_s,
            reference_m_per_s: s.reference().nominal_m_per_s(),
            reference_kind: s.reference().kind(),
            current_limit_ma: Some(s.servo().params.current_limit_ma),
            samples_expected: n.saturating_add(1),
        },
    };
    let mut observer = Every::new(s.record_every(), Opt(csv));
    // Only the clock needs the OS's help.
    let rt = args.mode == Mode::Clock && !args.no_rt;
    let (result, settings) = os::on_loop_thread(
        "amfc-plant",
        "the plant server's loop",
        rt,
        args.quiet,
        err,
        |spin_margin_ns| {
            s.on_valve_plant(Serve {
                scenario: s,
                plan: ServerPlan {
                    spin_margin_ns,
                    ..plan
                },
                link: &mut link,
                observer: &mut observer,
                stop: interrupted,
            })
        },
    )
    .map_err(Failure::Run)?;
    let outcome = result.map_err(|e| match Failure::core(origin, &e) {
        Failure::Run(e) => Failure::Run(e.context("the plant server's run failed")),
        other => other,
    })?;
    let t = &outcome.timings;
    let report = ServerReport {
        address: address.to_string(),
        peer: link.peer().map(|p| p.to_string()),
        mode: args.mode,
        raw: args.raw,
        period_s,
        periods,
        periods_run: outcome.periods,
        missed_deadlines: outcome.missed_deadlines,
        lateness_us: t.lateness.percentiles().map(Percentiles::to_us),
        response_us: t.response.percentiles().map(Percentiles::to_us),
        step_ns: t.step.percentiles(),
        work_ns: t.work.percentiles(),
        settings,
        traffic: outcome.traffic,
        watchdog: outcome.watchdog,
    };
    if outcome.ended == Ended::Interrupted {
        report.print(out, s.name(), args.json)?;
        return Err(Failure::Interrupted(anyhow!(
            "interrupted after {} of {periods} periods; no file was written",
            outcome.periods
        )));
    }
    let mut staged = Vec::new();
    let Opt(csv) = observer.into_inner();
    if let Some(csv) = csv {
        let (file, rows) = csv.finish().map_err(|e| Failure::core(origin, &e))?;
        staged.push((file, format!("CSV, {rows} rows")));
    }
    let written: Vec<Written> = persist_all(staged)
        .map_err(Failure::Run)?
        .into_iter()
        .map(|(path, what)| Written { path, what })
        .collect();
    report.print(out, s.name(), args.json)?;
    if args.json {
        print_written(err, &written).ok();
    } else {
        print_written(out, &written).map_err(Failure::stdout)?;
    }
    Ok(())
}
