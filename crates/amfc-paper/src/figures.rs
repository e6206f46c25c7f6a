//! The report's figures: Fig. 4(a)-(d) and Fig. 5, the theta study, the printed P and the PIDs
//! of nearly the same ISE, each as (file name, caption, SVG text), drawn with amfc-plot (every
//! velocity panel with the command r(t) dashed); and the design reports the report shows.

use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_plot::panels::{self as figure, Panel, Series, PALETTE, PANEL_HEIGHT};
use amfc_plot::run_figure::{self as svg, PlotRecorder, Trace};
use amfc_plot::xy;
use plotters::prelude::SeriesLabelPosition;

use crate::report::{load_text, sig};
use crate::{
    eqn41_variant, printed_p_variant, theta_variant, Fig, PaperScenarios, ReportError,
    ReproduceSettings, Reproduction,
};

/// The `amfc design` reports shown in the report: the design in use and the printed P's.
pub fn design_reports(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<Vec<(String, String)>, ReportError> {
    let s = scenarios.get(Fig::Fig4a);
    let used = s.design()?;
    let printed = printed_p_variant(settings)
        .apply(s)
        .and_then(|p| p.design())?;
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
fn trace(s: &Scenario, kind: ControllerKind) -> Result<Trace, ReportError> {
    let mut recorder = PlotRecorder::new(kind);
    s.simulate(kind, &mut recorder)?;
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
pub fn figures(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
    r: &Reproduction,
) -> Result<Vec<(String, String, String)>, ReportError> {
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
            svg::render(s, &traces)?,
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
        )?,
    ));

    // The theta study.
    for fig in [Fig::Fig4a, Fig::Fig5] {
        let s = scenarios.get(fig);
        let model = trace(s, ControllerKind::Model)?;
        let mut v = vec![
            Series::command(model.r),
            Series::new("model", PALETTE[0], model.v),
        ];
        let mut currents = Vec::new();
        for (n, &theta) in settings.thetas.iter().enumerate() {
            let t = trace(&theta_variant(theta).apply(s)?, ControllerKind::Amfc)?;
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
            figure::render(&panels, t_end_ms(s))?,
        ));
    }

    // The printed P and the P of eqn 41, at Fig. 4(a).
    let a = scenarios.get(Fig::Fig4a);
    let design = a.design()?;
    let runs = [
        ("P in use", a.clone()),
        ("printed P", printed_p_variant(settings).apply(a)?),
        ("P of eqn 41", eqn41_variant(&design).apply(a)?),
    ];
    let model = trace(a, ControllerKind::Model)?;
    let mut v = vec![
        Series::command(model.r),
        Series::new("model", PALETTE[0], model.v),
    ];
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
        figure::render(&panels, t_end_ms(a))?,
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
        let model = trace(s, ControllerKind::Model)?;
        let mut v = vec![
            Series::command(model.r),
            Series::new("model", PALETTE[0], model.v),
            Series::new("amfc", PALETTE[1], trace(s, ControllerKind::Amfc)?.v).with_width(2),
        ];
        for (n, (label, gains)) in pids.iter().enumerate() {
            let p = s.with_pid_gains(*gains)?;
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
        figure::render(&panels, t_end_ms(a))?,
    ));
    // The robustness study: a panel per metric over each study's x.
    for f in crate::robustness_figures(&r.robustness) {
        let axis = xy::XAxis {
            label: f.x_label.clone(),
            log: f.x_log,
            reversed: f.x_reversed,
        };
        let panels: Vec<xy::XyPanel> = f
            .panels
            .iter()
            .map(|p| xy::XyPanel {
                y_label: p.y_label.clone(),
                limit: p
                    .limit
                    .map(|l| (l, format!("limit {} %", amfc_core::Num(l)))),
                series: p
                    .series
                    .iter()
                    .enumerate()
                    .map(|(n, s)| xy::XySeries {
                        label: s.label.clone(),
                        color: xy::color(n),
                        points: s.points.clone(),
                        band: s.band.clone(),
                        markers: s.acceptable_x.clone(),
                    })
                    .collect(),
            })
            .collect();
        out.push((
            f.file_name.clone(),
            f.caption.clone(),
            xy::render(&f.caption, &axis, &panels)?,
        ));
    }
    Ok(out)
}
