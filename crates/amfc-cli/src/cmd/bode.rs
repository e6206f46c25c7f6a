//! `amfc bode SCENARIO [--set KEY=VALUE]... [--velocity-m-per-s V] [--f-min-hz F] [--f-max-hz F]
//! [--points N] [--csv FILE] [--plot FILE.svg] [--json]`
//!
//! The frequency responses of the scenario's loop linearised at v* (default: the command's
//! nominal value), computed by [`amfc_core::frequency`]: the plant i -> v (with the valve and the
//! sensor delay), the reference model r -> v_m, the PID's and the AMFC's closed loops r -> v,
//! and the PID open loop's margins. Prints a summary (or the JSON with `--json`); `--csv` writes
//! one row per frequency, `--plot` the gain and phase plots. Files are written to a temporary
//! file and renamed into place; a velocity the plant cannot hold is bad input (exit 2), with the
//! current it would need.

use std::io::Write;
use std::path::PathBuf;

use amfc_core::format::significant;
use amfc_core::frequency::{frequency_response, BodeSettings, FrequencyResponse};
use anyhow::anyhow;
use serde::Serialize;

use super::run::{print_written, Written};
use super::{load, Failure};
use crate::write::{persist_all, Staged, Target};

/// Arguments of `amfc bode`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The analysis (continuous-time, the loop linearised at v*) is in docs/model.md \
§12. The CSV's header: f_hz,plant_gain_db,plant_phase_deg,model_gain_db,model_phase_deg,\
pid_loop_gain_db,pid_loop_phase_deg,amfc_loop_gain_db,amfc_loop_phase_deg. With --json, stdout \
holds only the JSON and the list of files goes to stderr."
)]
pub struct BodeArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md); `-` reads standard input.
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set plant.mass_kg=60` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
    /// The operating point v* (m/s) [default: the command's nominal value].
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub velocity_m_per_s: Option<f64>,
    /// The lowest frequency (Hz).
    #[arg(long, value_name = "F", default_value_t = 0.1)]
    pub f_min_hz: f64,
    /// The highest frequency (Hz).
    #[arg(long, value_name = "F", default_value_t = 1000.0)]
    pub f_max_hz: f64,
    /// Frequencies, log-spaced from --f-min-hz to --f-max-hz.
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub points: usize,
    /// Write one CSV row per frequency to this file.
    #[arg(long, value_name = "FILE.csv")]
    pub csv: Option<PathBuf>,
    /// Write the gain and phase plots (SVG) to this file.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Print the responses as JSON: {"scenario", "operating_point", "loop_terms", "f_hz", every
    /// other CSV column as an array, "margins"}.
    #[arg(long)]
    pub json: bool,
}

/// The `--json` document: the scenario's name and core's serialisation.
#[derive(Serialize)]
struct BodeReport<'a> {
    scenario: &'a str,
    #[serde(flatten)]
    response: &'a FrequencyResponse,
}

/// Runs `amfc bode`.
pub fn bode(args: &BodeArgs, out: &mut dyn Write, err: &mut dyn Write) -> Result<(), Failure> {
    let loaded = load(&args.scenario, &args.sets, &args.unsets)?;
    let s = &loaded.scenario;
    let settings = BodeSettings {
        velocity_m_per_s: args.velocity_m_per_s,
        f_min_hz: args.f_min_hz,
        f_max_hz: args.f_max_hz,
        points: args.points,
    };
    settings.validate().map_err(|e| {
        let flag = |name: &str| format!("--{}", name.replace('_', "-"));
        let msg = e.to_string();
        let msg = ["f_min_hz", "f_max_hz", "points", "velocity_m_per_s"]
            .iter()
            .fold(msg, |m, k| m.replace(k, &flag(k)));
        Failure::Input(anyhow!("{msg}"))
    })?;
    let csv_target = args
        .csv
        .as_deref()
        .map(|p| Target::prepare(p, "--csv"))
        .transpose()?;
    let plot_target = args
        .plot
        .as_deref()
        .map(|p| Target::prepare(p, "--plot"))
        .transpose()?;
    if let (Some(c), Some(p)) = (&csv_target, &plot_target) {
        if c.path == p.path {
            return Err(Failure::Input(anyhow!(
                "--plot and --csv name the same file {}",
                c.path.display()
            )));
        }
    }
    let response =
        frequency_response(s, &settings).map_err(|e| Failure::core(&loaded.origin, &e))?;
    if let Some(note) = amfc_core::frequency::acceleration_note(s) {
        writeln!(err, "note: {}: {note}", loaded.origin).ok();
    }
    let mut staged: Vec<(Staged, String)> = Vec::new();
    if let Some(t) = &csv_target {
        let text = csv_text(&response).map_err(Failure::Run)?;
        staged.push((
            t.stage(text.as_bytes()).map_err(Failure::Run)?,
            format!("CSV, {} rows", response.f_hz.len()),
        ));
    }
    if let Some(t) = &plot_target {
        let svg =
            amfc_plot::bode::render(s.name(), &response).map_err(|e| Failure::Run(e.into()))?;
        staged.push((
            t.stage(svg.as_bytes()).map_err(Failure::Run)?,
            "gain and phase plots".into(),
        ));
    }
    let written: Vec<Written> = persist_all(staged)
        .map_err(Failure::Run)?
        .into_iter()
        .map(|(path, what)| Written { path, what })
        .collect();
    if args.json {
        let json = amfc_core::json::to_string_pretty(&BodeReport {
            scenario: s.name(),
            response: &response,
        })
        .map_err(|e| Failure::Run(e.into()))?;
        writeln!(out, "{json}").map_err(Failure::stdout)?;
        print_written(err, &written).ok();
    } else {
        print_summary(out, s.name(), &settings, &response).map_err(Failure::stdout)?;
        print_written(out, &written).map_err(Failure::stdout)?;
    }
    Ok(())
}

/// The CSV text: [`FrequencyResponse::COLUMNS`], then a row per frequency (shortest round-trip
/// floats; an empty cell where a value does not exist).
fn csv_text(r: &FrequencyResponse) -> anyhow::Result<String> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.write_record(FrequencyResponse::COLUMNS)?;
    for row in r.rows() {
        w.serialize(row)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow!("{}", e.error()))?;
    Ok(String::from_utf8(bytes)?)
}

fn number(x: Option<f64>, unit: &str) -> String {
    x.map_or_else(
        || "none".into(),
        |x| format!("{} {unit}", significant(x, 4, -3..6)),
    )
}

/// The summary: the operating point, the grid, the margins, the loops' gains at the ends.
fn print_summary(
    out: &mut dyn Write,
    name: &str,
    settings: &BodeSettings,
    r: &FrequencyResponse,
) -> std::io::Result<()> {
    let p = &r.operating_point;
    writeln!(
        out,
        "{name}: linearised at v* = {} (i* = {}, P_l* = {})",
        number(Some(p.velocity_m_per_s), "m/s"),
        number(Some(p.current_ma), "mA"),
        number(Some(p.p_l_pa), "Pa")
    )?;
    writeln!(
        out,
        "{} frequencies, log-spaced from {} to {}",
        r.f_hz.len(),
        number(Some(settings.f_min_hz), "Hz"),
        number(Some(settings.f_max_hz), "Hz")
    )?;
    let m = &r.margins;
    writeln!(
        out,
        "PID open loop: gain margin {} (phase crossover {}), phase margin {} (gain crossover {})",
        number(m.gain_margin_db, "dB"),
        number(m.phase_crossover_hz, "Hz"),
        number(m.phase_margin_deg, "deg"),
        number(m.gain_crossover_hz, "Hz")
    )?;
    let last = r.f_hz.len() - 1;
    writeln!(out)?;
    let both = |g: &[Option<f64>], ph: &[Option<f64>], i: usize| match (g[i], ph[i]) {
        (Some(g), Some(p)) => format!(
            "{} dB, {} deg",
            significant(g, 4, -3..6),
            significant(p, 4, -3..6)
        ),
        _ => "-".into(),
    };
    let mut rows = vec![[
        "response".to_string(),
        format!("at {}", number(Some(r.f_hz[0]), "Hz")),
        format!("at {}", number(Some(r.f_hz[last]), "Hz")),
    ]];
    for (label, g, ph) in [
        ("plant i -> v", &r.plant_gain_db, &r.plant_phase_deg),
        ("model r -> v_m", &r.model_gain_db, &r.model_phase_deg),
        (
            "PID loop r -> v",
            &r.pid_loop_gain_db,
            &r.pid_loop_phase_deg,
        ),
        (
            "AMFC loop r -> v (linear)",
            &r.amfc_loop_gain_db,
            &r.amfc_loop_phase_deg,
        ),
    ] {
        rows.push([label.to_string(), both(g, ph, 0), both(g, ph, last)]);
    }
    let width = |c: usize| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0);
    let (w0, w1, w2) = (width(0), width(1), width(2));
    for row in &rows {
        writeln!(out, "{:<w0$}  {:>w1$}  {:>w2$}", row[0], row[1], row[2])?;
    }
    writeln!(out)?;
    writeln!(
        out,
        "(every frequency: --csv FILE or --json; plots: --plot FILE.svg)"
    )
}
