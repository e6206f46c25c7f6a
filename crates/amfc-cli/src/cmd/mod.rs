//! The subcommands, each a thin driver over amfc-core, and what they share: loading a scenario
//! file with its `--set` overrides ([`load`]) and the [`Failure`] that decides the exit code.

pub mod bode;
pub mod check;
pub mod design;
pub mod fmu;
pub mod interrupt;
pub mod plant_server;
pub mod realtime;
pub mod realtime_udp;
pub mod reproduce;
pub mod run;
pub mod sweep;
pub mod tune;

use std::io::{self, Write};
use std::path::Path;

use amfc_core::scenario::{describe_error, ControllerKind, Edit, Override, Scenario};
use anyhow::anyhow;

/// Why a command failed, which decides the exit code (the exit codes `amfc --help` lists).
#[derive(Debug)]
pub enum Failure {
    /// Bad input: a missing, unreadable or invalid scenario, a bad `--set`, an output directory
    /// that cannot be created or written. Exit code 2.
    Input(anyhow::Error),
    /// A run that failed while running (divergence, non-finite state, a write that failed
    /// midway). Exit code 1.
    Run(anyhow::Error),
    /// Stopped by a signal (Ctrl-C, SIGTERM, SIGHUP, ...) after removing its temporary files
    /// (`amfc sweep`: after writing what had finished). Exit code 128 + the signal's number, as a
    /// shell reports a process a signal ended: 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP
    /// ([`interrupt::exit_code`]).
    Interrupted(anyhow::Error),
}

impl Failure {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Input(_) => 2,
            Failure::Run(_) => 1,
            Failure::Interrupted(_) => interrupt::exit_code(),
        }
    }

    /// The error, to print with `{:#}` (the whole context chain on one line).
    pub fn error(&self) -> &anyhow::Error {
        match self {
            Failure::Input(e) | Failure::Run(e) | Failure::Interrupted(e) => e,
        }
    }

    /// An error writing to stdout.
    pub fn stdout(e: io::Error) -> Self {
        Failure::Run(anyhow::Error::new(e).context("writing to stdout"))
    }

    /// True when stdout was closed early (`amfc run ... | head`), which is not an error.
    pub fn is_broken_pipe(&self) -> bool {
        self.error().chain().any(|cause| {
            cause
                .downcast_ref::<io::Error>()
                .is_some_and(|e| e.kind() == io::ErrorKind::BrokenPipe)
        })
    }

    /// A core error about the scenario at `origin`, with the message the Python module also
    /// prints ([`describe_error`]); the exit code follows [`amfc_core::Error::is_input_error`].
    pub fn core(origin: &str, err: &amfc_core::Error) -> Self {
        let e = anyhow!(describe_error(origin, err));
        if matches!(err, amfc_core::Error::Interrupted { .. }) {
            Failure::Interrupted(e)
        } else if err.is_input_error() {
            Failure::Input(e)
        } else {
            Failure::Run(e)
        }
    }
}

/// A scenario loaded from a file, and the file's name as the user gave it.
#[derive(Debug)]
pub struct Loaded {
    /// The validated scenario, overrides applied.
    pub scenario: Scenario,
    /// The path as given on the command line (`<stdin>` for `-`), for messages.
    pub origin: String,
}

/// The `--unset` keys and `--set` assignments as core edits (removals apply first).
pub fn edits(sets: &[String], unsets: &[String]) -> Result<Vec<Edit>, Failure> {
    let unsets = unsets
        .iter()
        .map(|k| Edit::unset(k).map_err(|e| Failure::Input(anyhow!("--unset: {e}"))));
    let sets = sets.iter().map(|s| {
        Override::parse(s)
            .map(Edit::Set)
            .map_err(|e| Failure::Input(anyhow!("--set: {e}")))
    });
    unsets.chain(sets).collect()
}

/// The scenario path that reads standard input.
pub const STDIN_PATH: &str = "-";

/// How messages name a scenario read from standard input.
pub const STDIN_ORIGIN: &str = "<stdin>";

/// Reads the scenario at `path` (`-`: standard input, capped at 10 MiB like a file), removes the
/// `--unset` keys, applies the `--set` assignments in order, and validates it. The scenario's
/// name defaults to the file's stem (`stdin` for standard input); its table files are relative
/// to the file's directory (the current one for standard input).
pub fn load(path: &Path, sets: &[String], unsets: &[String]) -> Result<Loaded, Failure> {
    load_with(path, sets, unsets, &[])
}

/// [`load`] with `extra` edits applied after the user's (`amfc fmu`'s `controllers`: what the
/// part holds).
pub fn load_with(
    path: &Path,
    sets: &[String],
    unsets: &[String],
    extra: &[Edit],
) -> Result<Loaded, Failure> {
    let from_stdin = path.as_os_str() == STDIN_PATH;
    let origin = if from_stdin {
        STDIN_ORIGIN.to_string()
    } else {
        path.display().to_string()
    };
    let text = if from_stdin {
        amfc_core::files::read_capped(io::stdin().lock(), "scenario").map_err(|e| {
            Failure::core(
                &origin,
                &amfc_core::Error::parse(format!("cannot read scenario: {e}")),
            )
        })?
    } else {
        amfc_core::files::read_text(path, "scenario").map_err(|e| Failure::core(&origin, &e))?
    };
    let mut edits = edits(sets, unsets)?;
    edits.extend_from_slice(extra);
    let (stem, base_dir) = if from_stdin {
        ("stdin".into(), None)
    } else {
        (
            path.file_stem()
                .map_or_else(|| "scenario".into(), |s| s.to_string_lossy()),
            path.parent(),
        )
    };
    let scenario = Scenario::parse_edited_in(&text, &stem, &edits, base_dir)
        .map_err(|e| Failure::core(&origin, &e))?;
    Ok(Loaded { scenario, origin })
}

/// When one of `kinds` runs the AMFC design (`amfc`, `hgmfc`), computes it (its failure is the
/// command's) and, unless `quiet`, prints its warnings as one line on `err`: the facts
/// ([`amfc_core::design::AmfcDesign::warning_summary`]) and the `amfc design` command that gives
/// the detail; those the scenario expects (`amfc.expect_warnings`) as one `note:` line instead.
/// Then, unless `quiet`, one line for each loop of `kinds` that the loop check finds unstable
/// ([`amfc_core::scenario::Scenario::loop_warnings`]: the AMFC's fast loop for `amfc`, the PID's
/// loop for `pid`), with the same pointer to `amfc design`, or a note when it is expected.
pub fn warn_design(
    loaded: &Loaded,
    sets: &[String],
    unsets: &[String],
    kinds: &[ControllerKind],
    quiet: bool,
    err: &mut dyn Write,
) -> Result<(), Failure> {
    let edits: String = unsets
        .iter()
        .map(|k| format!(" --unset {k}"))
        .chain(sets.iter().map(|s| format!(" --set {s}")))
        .collect();
    let origin = &loaded.origin;
    let expected = loaded.scenario.expected_warnings();
    if kinds
        .iter()
        .any(|k| matches!(k, ControllerKind::Amfc | ControllerKind::Hgmfc))
    {
        // Computed even when quiet: its failure is the command's.
        let design = loaded
            .scenario
            .design()
            .map_err(|e| Failure::core(origin, &e))?;
        if quiet {
            return Ok(());
        }
        // What the scenario states it expects (amfc.expect_warnings) is a note, not a warning.
        if let Some(summary) = design.expected_summary(expected) {
            writeln!(
                err,
                "note: {origin}: AMFC design: {summary}, as the scenario expects (amfc.expect_warnings)"
            )
            .ok();
        }
        if let Some(summary) = design.warning_summary(expected) {
            writeln!(
                err,
                "warning: {origin}: AMFC design: {summary}; details: amfc design {origin}{edits}"
            )
            .ok();
        }
    }
    if quiet {
        return Ok(());
    }
    for w in loaded.scenario.loop_warnings(kinds) {
        if expected.contains(&w.id) {
            writeln!(
                err,
                "note: {origin}: {}, as the scenario expects (amfc.expect_warnings)",
                w.message
            )
            .ok();
        } else {
            writeln!(
                err,
                "warning: {origin}: {}; details: amfc design {origin}{edits}",
                w.message
            )
            .ok();
        }
    }
    Ok(())
}

/// Prints the scenario's plausibility warnings on `err`, one line each:
/// `warning: <origin>: <message>`.
pub fn print_warnings(err: &mut dyn Write, loaded: &Loaded) {
    for w in loaded.scenario.warnings() {
        writeln!(
            err,
            "warning: {}",
            amfc_core::plausibility::describe_warning(&loaded.origin, &w)
        )
        .ok();
    }
}

/// The scenario's controllers as `model, amfc, pid`.
pub fn controller_list(scenario: &Scenario) -> String {
    scenario
        .controllers()
        .iter()
        .map(|k| k.name())
        .collect::<Vec<_>>()
        .join(", ")
}
