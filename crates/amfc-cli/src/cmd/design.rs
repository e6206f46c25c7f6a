//! `amfc design SCENARIO [--set KEY=VALUE]... [--json]`: the AMFC design report of
//! [`amfc_core::design::AmfcDesign`] (docs/model.md §3, §8), readable, with its warnings marked
//! `warning:`; or, with `--json`, every number of it (matrices as nested arrays).

use std::io::Write;
use std::path::PathBuf;

use super::{load, Failure};

/// Arguments of `amfc design`.
#[derive(Debug, clap::Args)]
pub struct DesignArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md).
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set amfc.q22=1.3` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
    /// Print the report as JSON (every number, matrices as nested arrays).
    #[arg(long)]
    pub json: bool,
}

/// Runs `amfc design`.
pub fn design(args: &DesignArgs, out: &mut dyn Write) -> Result<(), Failure> {
    let loaded = load(&args.scenario, &args.sets, &args.unsets)?;
    let s = &loaded.scenario;
    let d = s.design().map_err(|e| Failure::core(&loaded.origin, &e))?;
    let text = if args.json {
        // Core's one schema, which Python's amfc.design() returns too.
        let named = amfc_core::design::NamedDesign {
            scenario: s.name(),
            design: &d,
        };
        amfc_core::json::to_string_pretty(&named).map_err(|e| Failure::Run(e.into()))? + "\n"
    } else {
        d.report_text(s.name())
    };
    out.write_all(text.as_bytes()).map_err(Failure::stdout)
}
