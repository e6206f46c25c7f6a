//! `amfc tune SCENARIO [--set KEY=VALUE]... [--method rosenbrock|nelder-mead] [--json]`: tunes
//! the scenario's PID for least ISE of r - v over its horizon ([`amfc_core::tune`],
//! docs/model.md §5) and prints the gains, the ISE, the evaluations and stages, why the search
//! stopped, and the `[pid]` block to paste into a scenario file; with `--json`, the same as JSON.

use std::io::Write;
use std::path::PathBuf;

use amfc_core::tune::{tune_pid, tune_pid_nelder_mead, PidTuning, TuneSettings};
use clap::{Args, ValueEnum};
use serde::Serialize;

use super::{load, Failure};

/// The search of `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Rosenbrock's rotating coordinates, as the paper (steps 0.1 decade, expansion 2,
    /// contraction -0.5).
    Rosenbrock,
    /// The Nelder-Mead simplex with SciPy's defaults (a cross-check).
    NelderMead,
}

/// Arguments of `amfc tune`.
#[derive(Debug, Args)]
#[command(
    after_help = "Both searches work on log10(Kp, KI, Kd) from (1e3, 1e4, 1), running the scenario's \
PID (its plant, load, reference, time grid, sampling and anti-windup) for every trial; a trial that \
diverges costs +inf. The ISE surface is flat (docs/model.md §5): different searches reach the same \
ISE at different gains."
)]
pub struct TuneArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md).
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set load.coefficient=0` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// The search.
    #[arg(long, value_enum, default_value = "rosenbrock")]
    pub method: Method,
    /// Print the result as JSON (gains, ISE, evaluations, stages, stop reason, the `[pid]` block).
    #[arg(long)]
    pub json: bool,
}

/// Runs `amfc tune`.
pub fn tune(args: &TuneArgs, out: &mut impl Write) -> Result<(), Failure> {
    let loaded = load(&args.scenario, &args.sets)?;
    let s = &loaded.scenario;
    let settings = TuneSettings::paper();
    let t = match args.method {
        Method::Rosenbrock => tune_pid(s, &settings),
        Method::NelderMead => tune_pid_nelder_mead(s, &settings),
    }
    .map_err(|e| Failure::core(&loaded.origin, &e))?;
    let text = if args.json {
        serde_json::to_string_pretty(&tuning_json(&t, s.timing().duration_s))
            .map_err(|e| Failure::Run(e.into()))?
            + "\n"
    } else {
        report(&t, s.timing().duration_s)
    };
    out.write_all(text.as_bytes()).map_err(Failure::stdout)
}

/// The `--json` document, keys in this order.
#[derive(Serialize)]
struct TuneJson<'a> {
    scenario: &'a str,
    method: &'a str,
    duration_s: f64,
    gains: Gains,
    ise: f64,
    evaluations: usize,
    /// Rosenbrock stages, or Nelder-Mead iterations.
    stages: usize,
    stop: &'a str,
    converged: bool,
    anti_windup: bool,
    toml: String,
}

#[derive(Serialize)]
struct Gains {
    kp: f64,
    ki: f64,
    kd: f64,
}

fn tuning_json(t: &PidTuning, duration_s: f64) -> TuneJson<'_> {
    TuneJson {
        scenario: &t.scenario,
        method: t.method.name(),
        duration_s,
        gains: Gains {
            kp: t.gains.kp,
            ki: t.gains.ki,
            kd: t.gains.kd,
        },
        ise: t.ise,
        evaluations: t.evaluations,
        stages: t.stages,
        stop: t.stop.name(),
        converged: t.stop.converged(),
        anti_windup: t.anti_windup,
        toml: t.to_toml(),
    }
}

fn report(t: &PidTuning, duration_s: f64) -> String {
    let stop = if t.stop.converged() {
        format!("{} (converged)", t.stop)
    } else {
        format!("{} (did not converge)", t.stop)
    };
    let stages = match t.method {
        amfc_core::tune::TuneMethod::NelderMead => "iterations",
        _ => "stages",
    };
    let rows = [
        ("kp", format!("{:.6e} mA/(m/s)", t.gains.kp)),
        ("ki", format!("{:.6e} mA/m", t.gains.ki)),
        ("kd", format!("{:.6e} mA s^2/m", t.gains.kd)),
        ("ISE", format!("{:.6e} (m/s)^2 s", t.ise)),
        ("evaluations", t.evaluations.to_string()),
        (stages, t.stages.to_string()),
        ("stop", stop),
    ];
    let mut text = format!(
        "PID tuning of {} by {}: least ISE of r - v over {} s{}\n\n",
        t.scenario,
        t.method.name(),
        amfc_core::Num(duration_s),
        if t.anti_windup {
            ", with anti-windup"
        } else {
            ""
        }
    );
    for (label, value) in rows {
        text.push_str(&format!("  {label:<12} {value}\n"));
    }
    text.push_str("\nTo use these gains, paste into the scenario file:\n\n");
    text.push_str(&t.to_toml());
    text
}
