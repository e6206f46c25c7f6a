//! `amfc realtime SCENARIO --controller K --plant udp:IP:PORT [--bind IP:PORT] [--lockstep]
//! [--raw] [--watchdog-periods N] [--timeout-ms MS] [--retry-ms MS]` (docs/hil.md): the
//! scenario's discrete controller, with the controller's end of its sensors, driving a plant at
//! the other end of UDP (an `amfc plant-server`, a rig's I/O bridge) instead of the simulated
//! servo ([`crate::hil::client::drive`]).
//!
//! It checks and loads what `amfc realtime` does ([`super::realtime::Setup`]), binds its
//! socket (`--bind`, default any address and a port the OS chooses), sends a hello and runs
//! until the measurement of the last period (`--duration-s`, default the scenario's
//! `simulation.duration_s`), in lockstep (`--lockstep`) or on the wall clock. It reports
//! `amfc realtime`'s timing figures and what crossed the wire; its CSV (`--out-dir`) has what
//! the controller's end knows ([`crate::hil::CONTROLLER_COLUMNS`] and the plant's `watchdog`).
//! No measurement within the watchdog's periods (clock) or the timeout (lockstep): 0 mA is sent,
//! the figures printed, and the run fails (exit 1) without files.

use std::io::Write;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use amfc_core::observe::{Every, RunMeta};
use anyhow::anyhow;
use serde::Serialize;

use super::realtime::{write_files, RealtimeArgs, Setup};
use super::run::print_written;
use super::Failure;
use crate::hil::client::{self, ClientOutcome, ClientPlan, Ended};
use crate::hil::link::{any_port_for, bind, parse_addr, parse_plant, Endpoint, Traffic};
use crate::hil::watchdog::WatchdogReport;
use crate::hil::wire::Framing;
use crate::hil::{CONTROLLER_COLUMNS, WATCHDOG_COLUMN};
use crate::realtime::os;
use crate::realtime::stats::{print_rows, us_cells, Percentiles, Report};
use crate::write::Opt;

/// The flags of `amfc realtime` that put the plant at the other end of UDP.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "A plant over UDP (docs/hil.md)")]
pub struct UdpPlantArgs {
    /// Drive the plant at udp:IP:PORT (an `amfc plant-server`, a rig's I/O bridge) instead of
    /// the simulated servo.
    #[arg(long, value_name = "udp:IP:PORT")]
    pub plant: Option<String>,
    /// Send from and receive on this address [default: any address, a port the OS chooses].
    #[arg(long, value_name = "IP:PORT", requires = "plant")]
    pub bind: Option<String>,
    /// One period per measurement, waited for (the plant server's lockstep mode), instead of
    /// one per controller period of wall time.
    #[arg(long, requires = "plant")]
    pub lockstep: bool,
    /// Datagrams without the 24-byte header: the bare doubles (no sequence numbers).
    #[arg(long, requires = "plant")]
    pub raw: bool,
    /// Periods in a row without a valid measurement that trip the watchdog (clock mode).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 10,
        requires = "plant",
        value_parser = clap::value_parser!(u64).range(1..=1_000_000_000)
    )]
    pub watchdog_periods: u64,
    /// How long to wait for a measurement before the watchdog trips (lockstep; ms).
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 1000,
        requires = "plant",
        value_parser = clap::value_parser!(u64).range(1..=3_600_000)
    )]
    pub timeout_ms: u64,
    /// How long to wait for a measurement before sending the last datagram again (lockstep;
    /// ms).
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 5,
        requires = "plant",
        value_parser = clap::value_parser!(u64).range(1..=3_600_000)
    )]
    pub retry_ms: u64,
}

/// What `--json` prints: `amfc realtime`'s figures, then the link's.
#[derive(Debug, Serialize)]
struct UdpReport<'a> {
    #[serde(flatten)]
    timing: &'a Report,
    /// The plant's address.
    plant: String,
    /// The address this end was bound to.
    local: String,
    /// Lockstep or the wall clock.
    lockstep: bool,
    /// Datagrams without the header.
    raw: bool,
    /// Lockstep: the datagram sent to the next measurement received (us).
    round_trip_us: Option<Percentiles<f64>>,
    /// What crossed.
    traffic: Traffic,
    /// What the watchdog did.
    watchdog: WatchdogReport,
}

impl UdpReport<'_> {
    fn print(&self, out: &mut dyn Write, title: &str, json: bool) -> Result<(), Failure> {
        if json {
            let text =
                amfc_core::json::to_string_pretty(self).map_err(|e| Failure::Run(e.into()))?;
            return writeln!(out, "{text}").map_err(Failure::stdout);
        }
        let mut write = || -> std::io::Result<()> {
            writeln!(out, "{title}")?;
            self.timing.print_table(out)?;
            writeln!(out)?;
            writeln!(
                out,
                "plant udp:{} from {}, {}, {}",
                self.plant,
                self.local,
                if self.lockstep {
                    "lockstep"
                } else {
                    "on the wall clock"
                },
                if self.raw {
                    "raw doubles"
                } else {
                    "with headers"
                }
            )?;
            if self.lockstep {
                print_rows(out, &[("round trip (us)", us_cells(self.round_trip_us))])?;
            }
            self.traffic.print(out)?;
            writeln!(out, "{}", self.watchdog.describe())
        };
        write().map_err(Failure::stdout)
    }
}

/// Runs `amfc realtime --plant udp:...`.
pub fn realtime_udp(
    args: &RealtimeArgs,
    interrupted: &'static AtomicBool,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> Result<(), Failure> {
    let link_args = &args.link;
    let plant =
        parse_plant(link_args.plant.as_deref().unwrap_or_default()).map_err(Failure::Input)?;
    let local = match &link_args.bind {
        Some(b) => parse_addr("--bind", b).map_err(Failure::Input)?,
        None => any_port_for(plant),
    };
    let setup = Setup::new(args, None, err)?;
    let csv = setup.open_csv(args, Some((&CONTROLLER_COLUMNS, WATCHDOG_COLUMN)))?;
    let socket = bind("--bind", local).map_err(Failure::Input)?;
    let framing = if link_args.raw {
        Framing::Raw
    } else {
        Framing::Header
    };
    let mut link = Endpoint::new(socket, framing, Some(plant));
    let local = link
        .local_addr()
        .map_err(|e| Failure::Run(anyhow!("reading the socket's address: {e}")))?;
    let Setup {
        loaded,
        kind,
        plan,
        mut control,
        dir,
        ..
    } = setup;
    let s = &loaded.scenario;
    let origin = &loaded.origin;
    let n = usize::try_from(plan.n_steps()).unwrap_or(usize::MAX);
    let client_plan = ClientPlan {
        lockstep: link_args.lockstep,
        periods: plan.periods,
        substeps: plan.substeps,
        dt_s: s.timing().dt_s,
        period_s: plan.period_s,
        watchdog_periods: link_args.watchdog_periods,
        timeout: Duration::from_millis(link_args.timeout_ms),
        retry: Duration::from_millis(link_args.retry_ms),
        // Set once the loop's thread knows its policy.
        spin_margin_ns: 0,
        meta: RunMeta {
            n_steps: n,
            dt_s: s.timing().dt_s,
            reference_m_per_s: plan.reference_m_per_s,
            reference_kind: plan.reference_kind,
            current_limit_ma: Some(plan.current_limit_ma),
            samples_expected: n.saturating_add(1),
        },
    };
    let mut observer = Every::new(s.record_every(), Opt(csv));
    let (result, settings) = os::on_loop_thread(
        "amfc-realtime",
        "the realtime loop",
        !args.no_rt,
        args.quiet,
        err,
        |spin_margin_ns| {
            let plan = ClientPlan {
                spin_margin_ns,
                ..client_plan
            };
            client::drive(
                &mut control,
                s.reference(),
                plan,
                &mut link,
                &mut observer,
                interrupted,
            )
        },
    )
    .map_err(Failure::Run)?;
    let outcome: ClientOutcome = result.map_err(|e| match Failure::core(origin, &e) {
        Failure::Run(e) => Failure::Run(e.context(format!("realtime {kind} run failed"))),
        other => other,
    })?;
    let report = outcome.timings.report(
        plan.period_s,
        outcome.periods,
        outcome.missed_deadlines,
        settings,
    );
    let udp = UdpReport {
        timing: &report,
        plant: plant.to_string(),
        local: local.to_string(),
        lockstep: link_args.lockstep,
        raw: link_args.raw,
        round_trip_us: outcome.round_trip.percentiles().map(Percentiles::to_us),
        traffic: outcome.traffic,
        watchdog: outcome.watchdog,
    };
    let title = format!("{}: {kind} driving the plant at udp:{plant}", s.name());
    let done = format!("{} of {} periods", outcome.periods, plan.periods);
    match outcome.ended {
        Ended::Interrupted => {
            udp.print(out, &title, args.json)?;
            Err(Failure::Interrupted(anyhow!(
                "interrupted after {done}; no file was written"
            )))
        }
        Ended::Watchdog => {
            udp.print(out, &title, args.json)?;
            let quiet = if link_args.lockstep {
                format!("within {} ms", link_args.timeout_ms)
            } else {
                format!("for {} periods", link_args.watchdog_periods)
            };
            Err(Failure::Run(anyhow!(
                "no measurement from the plant at udp:{plant} {quiet}: the watchdog sent 0 mA \
and stopped the run after {done}; no file was written"
            )))
        }
        Ended::Finished => {
            let written = write_files(&loaded, kind, dir.as_ref(), observer, None, &report, plan)?;
            udp.print(out, &title, args.json)?;
            if args.json {
                print_written(err, &written).ok();
            } else {
                print_written(out, &written).map_err(Failure::stdout)?;
            }
            Ok(())
        }
    }
}
