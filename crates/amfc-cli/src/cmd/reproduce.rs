//! `amfc reproduce [--out-dir DIR]`: regenerates the reproduction of Yun & Cho (1988) in
//! `DIR` (default `docs/reproduction`): `REPRODUCTION.md`, `numbers.json` and the SVG figures.
//!
//! The numbers come from [`amfc_paper::reproduce`] on the paper's four scenarios
//! (`scenarios/fig4a.toml`, ..., built into the binary, so the command works from any
//! directory); this driver only records the traces for the figures, formats the report
//! ([`crate::write::report`]) and writes the files. Every file goes to a temporary file first
//! and all are renamed into place together only when all of them are ready
//! ([`crate::write::persist_all`]): a failure while computing or writing leaves the old report
//! as it was, and a failed rename leaves no partial set of files.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_paper::{
    eqn41_variant, printed_p_variant, reproduce as compute, theta_variant, Fig, PaperScenarios,
    ReproduceSettings, Reproduction,
};
use anyhow::anyhow;
use clap::Args;
use plotters::prelude::SeriesLabelPosition;

use super::Failure;
use crate::write::figure::{self, Panel, Series, PALETTE, PANEL_HEIGHT};
use crate::write::report::{self, load_text, sig, ReportInputs};
use crate::write::svg::{self, PlotRecorder, Trace};
use crate::write::{persist_all, OutDir};

/// The paper's scenarios, as built into the binary (file name, text).
const SCENARIOS: [(&str, &str); 4] = [
    (
        "scenarios/fig4a.toml",
        include_str!("../../../../scenarios/fig4a.toml"),
    ),
    (
        "scenarios/fig4b.toml",
        include_str!("../../../../scenarios/fig4b.toml"),
    ),
    (
        "scenarios/fig4c.toml",
        include_str!("../../../../scenarios/fig4c.toml"),
    ),
    (
        "scenarios/fig5.toml",
        include_str!("../../../../scenarios/fig5.toml"),
    ),
];

/// Arguments of `amfc reproduce`.
#[derive(Debug, Args)]
#[command(
    after_help = "Writes REPRODUCTION.md, numbers.json and the SVG figures into the output directory, \
replacing older copies. The paper's scenarios are built into the binary (scenarios/fig4a.toml, fig4b, \
fig4c, fig5 at build time)."
)]
pub struct ReproduceArgs {
    /// Directory for the report, its numbers and its figures (created if needed).
    #[arg(long, value_name = "DIR", default_value = "docs/reproduction")]
    pub out_dir: PathBuf,
}

/// A core error from a run of the reproduction (exit 1) or from its scenarios (exit 2).
fn core(e: &amfc_core::Error) -> Failure {
    Failure::core("amfc reproduce", e)
}

/// Runs `amfc reproduce`.
pub fn reproduce(
    args: &ReproduceArgs,
    out: &mut impl Write,
    err: &mut impl Write,
) -> Result<(), Failure> {
    let start = Instant::now();
    let dir = OutDir::prepare(&args.out_dir).map_err(Failure::Input)?;
    let texts = SCENARIOS.map(|(_, text)| text);
    let scenarios = PaperScenarios::parse(texts).map_err(|e| core(&e))?;
    writeln!(
        err,
        "computing the reproduction (figures, design, tuning, theta, printed P, RK4 accuracy, PID family, choices)"
    )
    .ok();
    let settings = ReproduceSettings::paper();
    let r = compute(&scenarios, &settings).map_err(|e| core(&e))?;

    let mut files: Vec<(String, String)> = Vec::new();
    let mut captions: Vec<(String, String)> = Vec::new();
    for (name, caption, svg) in figures(&scenarios, &settings, &r)? {
        captions.push((name.clone(), caption));
        files.push((name, svg));
    }
    let inputs = ReportInputs {
        design_reports: design_reports(&scenarios, &settings)?,
        figures: captions,
        scenario_files: SCENARIOS.iter().map(|(f, _)| f.to_string()).collect(),
    };
    let json = serde_json::to_string_pretty(&r).map_err(|e| Failure::Run(e.into()))? + "\n";
    files.push(("numbers.json".into(), json));
    files.push(("REPRODUCTION.md".into(), report::markdown(&r, &inputs)));

    for (name, _) in &files {
        dir.check_target(name).map_err(Failure::Input)?;
    }
    let mut staged = Vec::with_capacity(files.len());
    for (name, text) in &files {
        let (mut file, s) = dir.temp_file(name).map_err(Failure::Run)?;
        let target = s.target().to_path_buf();
        file.write_all(text.as_bytes())
            .and_then(|()| crate::write::sync(&file, &target))
            .map_err(|e| Failure::Run(anyhow!("writing {}: {e}", target.display())))?;
        staged.push((s, ()));
    }
    let written = persist_all(staged).map_err(Failure::Run)?;
    let n = &r.summary;
    writeln!(
        out,
        "claims: {} reproduced, {} partly, {} not reproduced (of {})",
        n.reproduced, n.partly, n.not_reproduced, n.claims
    )
    .map_err(Failure::stdout)?;
    writeln!(out, "wrote:").map_err(Failure::stdout)?;
    for (path, ()) in &written {
        writeln!(out, "  {}", path.display()).map_err(Failure::stdout)?;
    }
    writeln!(out, "in {:.1} s", start.elapsed().as_secs_f64()).map_err(Failure::stdout)?;
    Ok(())
}

/// The `amfc design` reports shown in the report: the design in use and the printed P's.
fn design_reports(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<Vec<(String, String)>, Failure> {
    let s = scenarios.get(Fig::Fig4a);
    let used = s.design().map_err(|e| core(&e))?;
    let printed = printed_p_variant(settings)
        .apply(s)
        .and_then(|p| p.design())
        .map_err(|e| core(&e))?;
    Ok(vec![
        (
            "`amfc design scenarios/fig4a.toml` (the design in use)".into(),
            used.report_text(s.name()),
        ),
        (
            format!(
                "The same with the printed P ({})",
                printed_p_variant(settings).describe()
            ),
            printed.report_text(s.name()),
        ),
    ])
}

/// One run's plot trace.
fn trace(s: &Scenario, kind: ControllerKind) -> Result<Trace, Failure> {
    let mut recorder = PlotRecorder::new(kind);
    s.simulate(kind, &mut recorder).map_err(|e| core(&e))?;
    Ok(recorder.into_trace())
}

fn velocity_panel(caption: String, series: Vec<Series>) -> Panel {
    Panel {
        caption,
        y_label: "v (m/s)".into(),
        series,
        limit: None,
        legend: SeriesLabelPosition::LowerRight,
        height: PANEL_HEIGHT,
    }
}

fn current_panel(caption: String, series: Vec<Series>, limit: f64) -> Panel {
    Panel {
        caption,
        y_label: "i (mA)".into(),
        series,
        limit: Some(limit),
        legend: SeriesLabelPosition::UpperRight,
        height: PANEL_HEIGHT,
    }
}

fn t_end_ms(s: &Scenario) -> f64 {
    s.timing().duration_s * 1e3
}

/// Every figure: (file name, caption, SVG text).
fn figures(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
    r: &Reproduction,
) -> Result<Vec<(String, String, String)>, Failure> {
    let mut out = Vec::new();
    for fig in Fig::ALL {
        let s = scenarios.get(fig);
        let traces = [
            ControllerKind::Model,
            ControllerKind::Amfc,
            ControllerKind::Pid,
        ]
        .into_iter()
        .map(|k| trace(s, k))
        .collect::<Result<Vec<_>, _>>()?;
        out.push((
            format!("{}.svg", fig.name()),
            format!(
                "{}, {}: velocity of the model, the AMFC and the PID, and their valve currents",
                fig.title(),
                load_text(r.figure(fig))
            ),
            svg::render(s, &traces).map_err(Failure::Run)?,
        ));
    }

    // Fig. 4(d): the AMFC's current at C = 9.8e6.
    let c = scenarios.get(Fig::Fig4c);
    let limit = c.servo().params.current_limit_ma;
    let amfc = trace(c, ControllerKind::Amfc)?;
    let caption = format!(
        "Fig. 4(d), {}: the AMFC's valve current",
        load_text(r.figure(Fig::Fig4c))
    );
    out.push((
        "fig4d.svg".into(),
        caption.clone(),
        figure::render(
            &[current_panel(
                caption,
                vec![Series::new("amfc", PALETTE[1], amfc.i).with_width(2)],
                limit,
            )],
            t_end_ms(c),
        )
        .map_err(Failure::Run)?,
    ));

    // The theta study.
    for fig in [Fig::Fig4a, Fig::Fig5] {
        let s = scenarios.get(fig);
        let model = trace(s, ControllerKind::Model)?;
        let mut v = vec![Series::new("model", PALETTE[0], model.v)];
        let mut currents = Vec::new();
        for (n, &theta) in settings.thetas.iter().enumerate() {
            let t = trace(
                &theta_variant(theta).apply(s).map_err(|e| core(&e))?,
                ControllerKind::Amfc,
            )?;
            let label = format!("theta = {}", amfc_core::Num(theta));
            let color = PALETTE[1 + n % (PALETTE.len() - 1)];
            v.push(Series::new(label.clone(), color, t.v).with_width(2));
            currents.push((label.clone(), Series::new(label, color, t.i)));
        }
        let load = load_text(r.figure(fig));
        let caption = format!("theta study at {}, {load}", fig.title());
        let mut panels = vec![velocity_panel(format!("{caption}: AMFC velocity"), v)];
        for (label, series) in currents {
            panels
                .push(current_panel(format!("AMFC current, {label}"), vec![series], limit).short());
        }
        out.push((
            format!("theta-{}.svg", fig.name()),
            format!("{caption}: the AMFC's velocity and current for each theta (inf: the relay)"),
            figure::render(&panels, t_end_ms(s)).map_err(Failure::Run)?,
        ));
    }

    // The printed P and the P of eqn 41, at Fig. 4(a).
    let a = scenarios.get(Fig::Fig4a);
    let design = a.design().map_err(|e| core(&e))?;
    let runs = [
        ("P in use", a.clone()),
        (
            "printed P",
            printed_p_variant(settings).apply(a).map_err(|e| core(&e))?,
        ),
        (
            "P of eqn 41",
            eqn41_variant(&design).apply(a).map_err(|e| core(&e))?,
        ),
    ];
    let model = trace(a, ControllerKind::Model)?;
    let mut v = vec![Series::new("model", PALETTE[0], model.v)];
    let mut panels = Vec::new();
    let mut currents = Vec::new();
    for (n, (label, s)) in runs.iter().enumerate() {
        let t = trace(s, ControllerKind::Amfc)?;
        let label = format!("AMFC, {label}");
        v.push(Series::new(label.clone(), PALETTE[1 + n], t.v).with_width(2));
        currents.push(
            current_panel(
                format!("{label}: current"),
                vec![Series::new(label, PALETTE[1 + n], t.i)],
                limit,
            )
            .short(),
        );
    }
    let load = load_text(r.figure(Fig::Fig4a));
    panels.push(velocity_panel(
        format!("{}, {load}: AMFC velocity by P", Fig::Fig4a.title()),
        v,
    ));
    panels.extend(currents);
    out.push((
        "printed-p.svg".into(),
        format!(
            "{}, {load}: the AMFC with the P in use, the printed P and the P of eqn 41",
            Fig::Fig4a.title()
        ),
        figure::render(&panels, t_end_ms(a)).map_err(Failure::Run)?,
    ));

    // PIDs of (nearly) the same ISE at C = 0 and at Fig. 5.
    let t = &r.tuning;
    let mut pids: Vec<(String, amfc_core::control::PidGains)> =
        [&t.rosenbrock, &t.nelder_mead, &t.rosenbrock_alternative]
            .iter()
            .map(|tr| {
                (
                    format!(
                        "PID {} (Kp {}, KI {}, Kd {})",
                        tr.label,
                        sig(tr.kp, 3),
                        sig(tr.ki, 3),
                        sig(tr.kd, 3)
                    ),
                    amfc_core::control::PidGains {
                        kp: tr.kp,
                        ki: tr.ki,
                        kd: tr.kd,
                    },
                )
            })
            .collect();
    if let Some(e) = r.pid_family.example {
        pids.push((
            format!(
                "PID grid member (Kp {}, KI {}, Kd {})",
                sig(e.kp, 3),
                sig(e.ki, 3),
                sig(e.kd, 3)
            ),
            amfc_core::control::PidGains {
                kp: e.kp,
                ki: e.ki,
                kd: e.kd,
            },
        ));
    }
    let mut panels = Vec::new();
    for fig in [Fig::Fig4b, Fig::Fig5] {
        let s = scenarios.get(fig);
        let mut v = vec![
            Series::new("model", PALETTE[0], trace(s, ControllerKind::Model)?.v),
            Series::new("amfc", PALETTE[1], trace(s, ControllerKind::Amfc)?.v).with_width(2),
        ];
        for (n, (label, gains)) in pids.iter().enumerate() {
            let p = s.with_pid_gains(*gains).map_err(|e| core(&e))?;
            v.push(Series::new(
                label.clone(),
                PALETTE[2 + n % (PALETTE.len() - 2)],
                trace(&p, ControllerKind::Pid)?.v,
            ));
        }
        panels.push(velocity_panel(
            format!(
                "{}, {}: PIDs of nearly the same ISE at Fig. 4(a)",
                fig.title(),
                load_text(r.figure(fig))
            ),
            v,
        ));
    }
    out.push((
        "pid-family.svg".into(),
        "PIDs with nearly the same ISE at Fig. 4(a) (the three tunings and the grid member with the largest Fig. 5 ripple), at C = 0 and at Fig. 5".into(),
        figure::render(&panels, t_end_ms(a)).map_err(Failure::Run)?,
    ));
    Ok(out)
}
