//! `amfc check SCENARIO [--set KEY=VALUE]... [--unset KEY]... [--json]`: validate a scenario
//! (the same checks as `run`, including the AMFC design's) without simulating it. Prints `ok:
//! <name> (<controllers>)` and the scenario's plausibility warnings on stderr, or with `--json`
//! one object with every warning (the plausibility warnings, then the design's):
//! `{"scenario": NAME or null, "ok": bool, "warnings": [...], "error": MESSAGE or null}`.
//! `-` reads the scenario from standard input. A sweep file (`base = ...`) is checked as
//! `amfc sweep` would check it.

use std::io::Write;
use std::path::PathBuf;

use amfc_core::scenario::{ControllerKind, Scenario};
use serde::Serialize;

use super::{controller_list, load, print_warnings, Failure, Loaded};

/// Arguments of `amfc check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md); `-` reads standard input.
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set plant.mass_kg=60` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
    /// Print the outcome as JSON: {"scenario", "ok", "warnings", "error"} (exit code as without).
    #[arg(long)]
    pub json: bool,
}

/// The `--json` document.
#[derive(Debug, Serialize)]
struct CheckReport<'a> {
    /// The scenario's name; null when it did not validate.
    scenario: Option<&'a str>,
    /// Whether it validated.
    ok: bool,
    /// The plausibility warnings (as printed on stderr without `--json`), then the AMFC
    /// design's (as `amfc design` prints them).
    warnings: Vec<String>,
    /// The message of the error (as printed without `--json`); null when it validated.
    error: Option<String>,
}

/// Every warning of a valid scenario: its plausibility warnings, then the AMFC design's when it
/// compares an AMFC or the HGMFC.
fn all_warnings(loaded: &Loaded) -> Vec<String> {
    let s: &Scenario = &loaded.scenario;
    let mut out: Vec<String> = s
        .warnings()
        .iter()
        .map(|w| amfc_core::plausibility::describe_warning(&loaded.origin, w))
        .collect();
    if s.controllers()
        .iter()
        .any(|k| matches!(k, ControllerKind::Amfc | ControllerKind::Hgmfc))
    {
        if let Ok(d) = s.design() {
            let expected = s.expected_warnings();
            out.extend(d.warnings().into_iter().map(|w| {
                if expected.contains(&w.id) {
                    format!(
                        "amfc design: {} (expected: amfc.expect_warnings)",
                        w.message
                    )
                } else {
                    format!("amfc design: {}", w.message)
                }
            }));
        }
    }
    out
}

/// Runs `amfc check`.
pub fn check(args: &CheckArgs, out: &mut dyn Write, err: &mut dyn Write) -> Result<(), Failure> {
    let loaded = load(&args.scenario, &args.sets, &args.unsets);
    // A sweep file does not load as a scenario ("unknown field `base`"): check it as a sweep.
    if loaded.is_err() && is_sweep(&args.scenario) {
        return check_sweep(args, out, err);
    }
    if !args.json {
        let loaded = loaded?;
        print_warnings(err, &loaded);
        let s = &loaded.scenario;
        return writeln!(out, "ok: {} ({})", s.name(), controller_list(s)).map_err(Failure::stdout);
    }
    let (report, failure) = match &loaded {
        Ok(l) => (
            CheckReport {
                scenario: Some(l.scenario.name()),
                ok: true,
                warnings: all_warnings(l),
                error: None,
            },
            None,
        ),
        Err(f) => (
            CheckReport {
                scenario: None,
                ok: false,
                warnings: Vec::new(),
                error: Some(format!("{:#}", f.error())),
            },
            Some(()),
        ),
    };
    let json = amfc_core::json::to_string_pretty(&report).map_err(|e| Failure::Run(e.into()))?;
    writeln!(out, "{json}").map_err(Failure::stdout)?;
    match (failure, loaded) {
        (Some(()), Err(f)) => Err(f),
        _ => Ok(()),
    }
}

/// True when `path` is a sweep file (`base = ...` at the top), not a scenario.
fn is_sweep(path: &std::path::Path) -> bool {
    path.as_os_str() != super::STDIN_PATH
        && amfc_core::files::read_text(path, "sweep file")
            .is_ok_and(|text| amfc_core::sweep::is_sweep_file(&text))
}

/// `amfc check` of a sweep file: validated as `amfc sweep` validates it (the sweep, its base
/// scenario with the `--set`/`--unset` edits, every axis's key and type), without running a
/// case. Prints `ok: sweep <file> over <base>: N cases x M controllers (...)` and the base's
/// plausibility warnings; with `--json` the same document as for a scenario, `scenario` the
/// base's name.
fn check_sweep(args: &CheckArgs, out: &mut dyn Write, err: &mut dyn Write) -> Result<(), Failure> {
    let origin = args.scenario.display().to_string();
    let sweep = super::sweep::load_sweep(&args.scenario, &args.sets, &args.unsets);
    if !args.json {
        let sweep = sweep?;
        super::sweep::print_base_warnings(err, &origin, &sweep);
        let names: Vec<&str> = sweep.controllers.iter().map(|k| k.name()).collect();
        return writeln!(
            out,
            "ok: sweep {origin} over {}: {} cases x {} controllers ({}); run it with amfc sweep {origin}",
            sweep.base.name(),
            sweep.case_count(),
            names.len(),
            names.join(", ")
        )
        .map_err(Failure::stdout);
    }
    let report = match &sweep {
        Ok(sw) => CheckReport {
            scenario: Some(sw.base.name()),
            ok: true,
            warnings: sw
                .base
                .warnings()
                .iter()
                .map(|w| amfc_core::plausibility::describe_base_warning(&origin, sw.base.name(), w))
                .collect(),
            error: None,
        },
        Err(f) => CheckReport {
            scenario: None,
            ok: false,
            warnings: Vec::new(),
            error: Some(format!("{:#}", f.error())),
        },
    };
    let json = amfc_core::json::to_string_pretty(&report).map_err(|e| Failure::Run(e.into()))?;
    writeln!(out, "{json}").map_err(Failure::stdout)?;
    sweep.map(|_| ())
}
