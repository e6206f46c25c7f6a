//! `amfc check SCENARIO [--set KEY=VALUE]...`: validate a scenario (the same checks as `run`,
//! including the AMFC design's) without simulating it. Prints `ok: <name> (<controllers>)`, and
//! the scenario's plausibility warnings on stderr.

use std::io::Write;
use std::path::PathBuf;

use super::{controller_list, load, print_warnings, Failure};

/// Arguments of `amfc check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md).
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set plant.mass_kg=60` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
}

/// Runs `amfc check`.
pub fn check(args: &CheckArgs, out: &mut dyn Write, err: &mut dyn Write) -> Result<(), Failure> {
    let loaded = load(&args.scenario, &args.sets, &args.unsets)?;
    print_warnings(err, &loaded);
    let s = &loaded.scenario;
    writeln!(out, "ok: {} ({})", s.name(), controller_list(s)).map_err(Failure::stdout)
}
