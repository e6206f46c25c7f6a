//! `amfc design SCENARIO [--set KEY=VALUE]... [--json]`: the design report of
//! [`amfc_core::design::DesignReport`]: the AMFC's design (docs/model.md §3, §8), the observer
//! section of a real loop (§13: b0, the window for w_o, the choice) and the loop check of
//! [`amfc_core::loop_check::LoopCheck`] (§14), readable, with their warnings marked
//! `warning:`; or, with `--json`, every number of them (matrices as nested arrays).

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
    let report = s
        .design_report()
        .map_err(|e| Failure::core(&loaded.origin, &e))?;
    let text = if args.json {
        // Core's one schema, which Python's amfc.design() returns too.
        let named = amfc_core::design::NamedDesign {
            scenario: s.name(),
            report: &report,
        };
        amfc_core::json::to_string_pretty(&named).map_err(|e| Failure::Run(e.into()))? + "\n"
    } else {
        report.report_text(s.name())
    };
    out.write_all(text.as_bytes()).map_err(Failure::stdout)
}
