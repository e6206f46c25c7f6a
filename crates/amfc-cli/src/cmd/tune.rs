//! `amfc tune SCENARIO [--set KEY=VALUE]... [--method rosenbrock|nelder-mead]
//! [--bounds GAIN=LO:HI,...] [--seeds N] [--json]`: tunes the scenario's PID for least ISE of r - v (the mean over N noise seeds) over its
//! horizon ([`amfc_core::tune`], docs/model.md §5) and prints the gains, the ISE, the evaluations
//! and stages, why the search stopped, which bounds the gains ended at, and the `[pid]` block to
//! paste into a scenario file; with `--json`, the same as JSON. A search in which no trial ran to
//! the end is a failed run (exit 1).

use std::io::Write;
use std::path::PathBuf;

use amfc_core::echo::quoted;
use amfc_core::tune::{
    tune_pid, tune_pid_nelder_mead, ActiveBound, Gain, GainBound, PidTuning, TuneSettings,
};
use anyhow::anyhow;
use clap::{Args, ValueEnum};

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
diverges costs +inf, and so does one outside the bounds (by default 0 to 10^4 times each start gain; \
set them with --bounds kp=LO:HI,ki=LO:HI,kd=LO:HI, HI may be inf). The ISE surface is flat \
(docs/model.md §5): different searches reach the same ISE at different gains, and a gain that ends \
at its bound is reported."
)]
pub struct TuneArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md).
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set load.coefficient=0` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
    /// The search.
    #[arg(long, value_enum, default_value = "rosenbrock")]
    pub method: Method,
    /// Bounds of the gains, e.g. `--bounds kp=0:1e6,ki=0:1e7` (comma-separated or repeated;
    /// each gain's default is 0 to 10^4 times its start; HI may be `inf`).
    #[arg(long = "bounds", value_name = "GAIN=LO:HI,...")]
    pub bounds: Vec<String>,
    /// Noise seeds per trial: the cost is the mean ISE of the true velocity over seeds
    /// sensor.seed, ..., sensor.seed + N - 1, each a full run (N > 1 needs sensor noise).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seeds: usize,
    /// Print the result as JSON (gains, ISE, evaluations, stages, stop reason, bounds, the
    /// `[pid]` block).
    #[arg(long)]
    pub json: bool,
}

/// `TuneSettings::paper()` with the `--bounds` entries, each `GAIN=LO:HI`.
fn settings(bounds: &[String]) -> Result<TuneSettings, Failure> {
    let mut given = Vec::new();
    let bad =
        |entry: &str, why: String| Failure::Input(anyhow!("--bounds {}: {why}", quoted(entry)));
    for entry in bounds.iter().flat_map(|b| b.split(',')) {
        let entry = entry.trim();
        if entry.is_empty() {
            return Err(Failure::Input(anyhow!(
                "--bounds has an empty entry (a stray comma?): expected GAIN=LO:HI,... e.g. kp=0:1e6,ki=0:1e7"
            )));
        }
        let (name, range) = entry.split_once('=').ok_or_else(|| {
            bad(
                entry,
                "expected GAIN=LO:HI, e.g. kp=0:1e6 (GAIN is kp, ki or kd)".into(),
            )
        })?;
        let gain = Gain::from_name(name.trim()).map_err(|e| bad(entry, e.to_string()))?;
        let (lo, hi) = range
            .split_once(':')
            .ok_or_else(|| bad(entry, "expected LO:HI after the =, e.g. kp=0:1e6".into()))?;
        let number = |side: &str, text: &str| {
            text.trim().parse::<f64>().map_err(|_| {
                bad(
                    entry,
                    format!("the {side} bound {} is not a number", quoted(text.trim())),
                )
            })
        };
        let bound = GainBound::new(gain, number("lower", lo)?, number("upper", hi)?)
            .map_err(|e| Failure::Input(anyhow!("--bounds {}: {e}", quoted(entry))))?;
        given.push((gain, bound));
    }
    TuneSettings::paper()
        .with_bounds(&given)
        .map_err(|e| Failure::Input(anyhow!("--bounds: {e}")))
}

/// Runs `amfc tune`.
pub fn tune(args: &TuneArgs, out: &mut impl Write) -> Result<(), Failure> {
    let loaded = load(&args.scenario, &args.sets, &args.unsets)?;
    let s = &loaded.scenario;
    let settings = settings(&args.bounds)?
        .with_seeds(args.seeds)
        .map_err(|e| Failure::Input(anyhow!("--seeds: {e}")))?;
    let t = match args.method {
        Method::Rosenbrock => tune_pid(s, &settings),
        Method::NelderMead => tune_pid_nelder_mead(s, &settings),
    }
    .map_err(|e| Failure::core(&loaded.origin, &e))?;
    let text = if args.json {
        amfc_core::json::to_string_pretty(&t.report(s.timing().duration_s))
            .map_err(|e| Failure::Run(e.into()))?
            + "\n"
    } else {
        report(&t, s.timing().duration_s)
    };
    out.write_all(text.as_bytes()).map_err(Failure::stdout)
}

/// `none active`, or each gain at its bound: `kp at its upper bound 5e3 mA/(m/s)`.
fn active_text(active: &[ActiveBound]) -> String {
    if active.is_empty() {
        return "none active".into();
    }
    let each: Vec<String> = active
        .iter()
        .map(|a| {
            format!(
                "{} at its {} bound {} {}",
                a.gain.name(),
                a.side.name(),
                amfc_core::Num(a.value),
                a.gain.unit()
            )
        })
        .collect();
    each.join(", ")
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
        (
            if t.seeds > 1 { "mean ISE" } else { "ISE" },
            format!("{:.6e} (m/s)^2 s", t.ise),
        ),
        ("evaluations", t.evaluations.to_string()),
        (stages, t.stages.to_string()),
        ("stop", stop),
        ("bounds", active_text(&t.active_bounds())),
    ];
    let mut text = format!(
        "PID tuning of {} by {}: least {}ISE of r - v over {} s{}{}\n\n",
        t.scenario,
        t.method.name(),
        if t.seeds > 1 { "mean " } else { "" },
        amfc_core::Num(duration_s),
        if t.seeds > 1 {
            format!(", {} noise seeds per trial", t.seeds)
        } else {
            String::new()
        },
        if t.anti_windup {
            ", with anti-windup"
        } else {
            ""
        }
    );
    for (label, value) in rows {
        text.push_str(&format!("  {label:<12} {value}\n"));
    }
    if !t.active_bounds().is_empty() {
        text.push_str(
            "\nA gain at its bound: the least ISE may lie beyond it (widen it with --bounds).\n",
        );
    }
    text.push_str("\nTo use these gains, paste into the scenario file:\n\n");
    text.push_str(&t.to_toml());
    text
}
