//! `amfc`: the command line of amfc. TOML scenarios in; metrics, CSV, MCAP and SVG out.
//!
//! A thin driver over [`amfc_core`]: it reads files, converts values and writes files, and all
//! physics, validation and metrics come from the core, so the CLI and the Python module agree.
//!
//! | command | what |
//! |---|---|
//! | `amfc run` | `cmd/run.rs`: simulate every controller of a scenario, print metrics, write files |
//! | `amfc design` | `cmd/design.rs`: the AMFC design report (eqns 26-43, 29) |
//! | `amfc check` | `cmd/check.rs`: validate a scenario only (`--json` for machines) |
//! | `amfc bode` | `cmd/bode.rs`: frequency responses of the loop linearised at an operating point, the PID's margins |
//! | `amfc tune` | `cmd/tune.rs`: ISE-tune the PID by Rosenbrock's method |
//! | `amfc reproduce` | `cmd/reproduce.rs`: regenerate the paper reproduction report |
//! | `amfc sweep` | `cmd/sweep.rs`: grid and Monte Carlo sweeps in parallel |
//! | `amfc realtime` | `cmd/realtime.rs`: a discrete controller on the wall clock, its timing measured (`--plant udp:`: driving a plant over UDP, `cmd/realtime_udp.rs`) |
//! | `amfc plant-server` | `cmd/plant_server.rs`: the scenario's plant served over UDP to a controller elsewhere (`hil/`) |
//! | `amfc fmu` | `cmd/fmu.rs`: an FMI 2.0 co-simulation FMU of the plant, a controller or the loop |
//!
//! Exit codes: 0 success; 2 bad input (a missing, unreadable or invalid scenario, a bad `--set`,
//! an output directory that cannot be created or written, outputs estimated past
//! `--max-output-bytes`); 1 a run that fails while running; 128 + the signal's number when a
//! signal stopped it (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP; `cmd/interrupt.rs`), its temporary
//! files removed. An error is printed once, as `error: <message>`, on stderr. A broken stdout
//! pipe exits 0.

mod cmd;
mod hil;
mod realtime;
mod write;

use std::io::{self, Write};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::cmd::Failure;

/// Simulate and design adaptive model-following control (AMFC) of electrohydraulic velocity
/// servos (Yun & Cho 1988).
#[derive(Debug, Parser)]
#[command(name = "amfc", version, propagate_version = true)]
#[command(
    after_help = "Scenario keys: docs/scenario.md. Exit codes: 0 ok, 1 failed run, 2 bad input, \
128 + N stopped by signal N (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate every controller of a scenario; print its metrics and write CSV, MCAP and SVG.
    Run(cmd::run::RunArgs),
    /// Print the AMFC design report of a scenario (w_p, Z1, xi_b, P, Qtilde, G, ultimate bound).
    Design(cmd::design::DesignArgs),
    /// Validate a scenario without running it.
    Check(cmd::check::CheckArgs),
    /// Frequency responses of the linearised loop: plant, model, PID and AMFC loops, PID margins.
    Bode(cmd::bode::BodeArgs),
    /// Tune the PID gains by minimising ISE with Rosenbrock's rotating-coordinates search.
    Tune(cmd::tune::TuneArgs),
    /// Run the paper's scenarios and regenerate the reproduction report, figures and tables.
    Reproduce(cmd::reproduce::ReproduceArgs),
    /// Run a grid and/or Monte Carlo sweep of a scenario in parallel; one CSV row per case.
    Sweep(cmd::sweep::SweepArgs),
    /// Run a discrete controller on the wall clock against the simulated servo (or a plant over
    /// UDP); report its timing.
    Realtime(cmd::realtime::RealtimeArgs),
    /// Serve the scenario's plant over UDP to a controller elsewhere (hardware in the loop).
    PlantServer(cmd::plant_server::PlantServerArgs),
    /// Write an FMI 2.0 co-simulation FMU of the scenario's plant, a controller or the closed loop.
    Fmu(cmd::fmu::FmuArgs),
}

fn main() -> ExitCode {
    // Before any other thread exists, so that every thread has the signals blocked.
    cmd::interrupt::install();
    let cli = Cli::parse();
    let stdout = io::stdout();
    let stderr = io::stderr();
    let mut out = stdout.lock();
    let mut err = stderr.lock();
    let result = match cli.command {
        Command::Run(args) => cmd::run::run(&args, &mut out, &mut err),
        Command::Design(args) => cmd::design::design(&args, &mut out),
        Command::Check(args) => cmd::check::check(&args, &mut out, &mut err),
        Command::Bode(args) => cmd::bode::bode(&args, &mut out, &mut err),
        Command::Tune(args) => cmd::tune::tune(&args, &mut out),
        Command::Reproduce(args) => cmd::reproduce::reproduce(&args, &mut out, &mut err),
        Command::Sweep(args) => cmd::sweep::sweep(&args, &mut out, &mut err),
        Command::Realtime(args) => cmd::realtime::realtime(&args, &mut out, &mut err),
        Command::PlantServer(args) => cmd::plant_server::plant_server(&args, &mut out, &mut err),
        Command::Fmu(args) => cmd::fmu::fmu(&args, &mut out),
    };
    let result = result.and_then(|()| out.flush().map_err(Failure::stdout));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) if failure.is_broken_pipe() => ExitCode::SUCCESS,
        Err(failure) => {
            // Nothing sensible is left to do if stderr itself is gone.
            writeln!(err, "error: {:#}", failure.error()).ok();
            ExitCode::from(failure.exit_code())
        }
    }
}
