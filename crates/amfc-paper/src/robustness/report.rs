//! The robustness study's section of the report (markdown tables and the findings) and its
//! figures as data.

use std::fmt::Write as _;

use serde::Serialize;

use amfc_core::scenario::ControllerKind;
use amfc_core::Num;

use super::*;

/// `x` to `n` significant digits, as the report writes numbers: plain between 1e-3 and 1e5,
/// with an exponent otherwise.
fn sig(x: f64, n: usize) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return Num(x).to_string();
    }
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    let rounded: f64 = format!("{x:.prec$e}", prec = n.saturating_sub(1))
        .parse()
        .unwrap_or(x);
    let exp = rounded.abs().log10().floor() as i32;
    if (-3..(n as i32).min(5)).contains(&exp) {
        let decimals = (n as i32 - 1 - exp).max(0) as usize;
        trim(format!("{rounded:.decimals$}"))
    } else {
        let s = format!("{rounded:.prec$e}", prec = n.saturating_sub(1));
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m.to_string())),
            None => s,
        }
    }
}

/// A spread as "mean ± std" (3 digits), or the mean alone for one run; "-" without one.
fn spread_text(s: &Spread) -> String {
    match (s.mean, s.std) {
        (None, _) => "-".into(),
        (Some(m), None) => sig(m, 3),
        (Some(m), Some(sd)) => format!("{} ± {}", sig(m, 3), sig(sd, 2)),
    }
}

fn controller_title(kind: &ControllerKind) -> &'static str {
    match kind {
        ControllerKind::Amfc => "AMFC",
        ControllerKind::Pid => "PID",
        other => other.name(),
    }
}

/// The report's section on the study: section number `section` (`## {section}. ...`, its
/// parts `### {section}.1` ...), the criteria, a table per study and figure with every
/// metric's mean and spread, the point where each controller stops being acceptable, the
/// figures (`robustness-*.svg`, [`robustness_figures`]) and the verdict. Every number in it is
/// in the [`Robustness`] it is given (so in `numbers.json`).
pub fn robustness_markdown(r: &Robustness, section: usize) -> String {
    let s = &r.settings;
    let mut md = String::new();
    writeln!(
        md,
        "## {section}. The real loop: valve dynamics, sensor noise, a differentiated acceleration and delay\n"
    )
    .ok();
    writeln!(
        md,
        "The paper's loop is ideal: the valve follows the current at once and both controllers read the exact \
velocity and acceleration. Here the AMFC and the PID run as discrete controllers at the scenarios' controller \
period, with the valve and sensors of docs/model.md §11, at {}: (a) a second-order valve (z_v = {}) whose w_v \
falls from {} to {} rad/s; (b) velocity noise from {} to {} % of r, the plant's exact acceleration; (c) the \
acceleration differentiated from the measured velocity, tau_d from {} to {} ms, with noise of {} % of r; (d) a \
sensor delay of {} to {} controller periods. Every noisy point is run with seeds 1 to {} (mean ± standard \
deviation over them); the metrics are of the true velocity.\n",
        s.figures.iter().map(|f| f.title()).collect::<Vec<_>>().join(" and "),
        sig(s.valve_damping_ratio, 3),
        sig(s.valve_frequencies_rad_per_s[0], 4),
        sig(*s.valve_frequencies_rad_per_s.last().unwrap_or(&0.0), 4),
        sig(s.noise_pct_of_r[0], 3),
        sig(*s.noise_pct_of_r.last().unwrap_or(&0.0), 3),
        sig(s.differentiator_time_constants_ms[0], 3),
        sig(*s.differentiator_time_constants_ms.last().unwrap_or(&0.0), 3),
        sig(s.differentiator_noise_pct_of_r, 3),
        s.delay_periods[0],
        s.delay_periods.last().copied().unwrap_or(0),
        s.seeds
    )
    .ok();
    writeln!(
        md,
        "A point is acceptable for a controller when the mean |steady-state error| is within {} times its \
ideal-loop value or {} % of r, whichever is larger (the PID's ideal-loop error is nearly 0), the mean ripple is \
under {} % of r, no run has a limit cycle between the current limits (the current at both +i_max and -i_max in \
the last 50 ms), and no run fails.\n",
        sig(s.ss_error_factor, 3),
        sig(s.ss_error_floor_pct, 3),
        sig(s.ripple_limit_pct, 3)
    )
    .ok();
    let mut part = 0;
    for study in Study::ALL {
        part += 1;
        writeln!(
            md,
            "### {section}.{part}. ({}) {}\n",
            study.letter(),
            study.title()
        )
        .ok();
        for rec in r.studies.iter().filter(|x| x.study == study) {
            let mut fixed = rec.fixed.clone();
            fixed.push(rec.varied.clone());
            writeln!(md, "{}: {}.\n", rec.fig.title(), fixed.join("; ")).ok();
            writeln!(
                md,
                "| {} | ctrl | runs | ss err % | ripple % | ISE (m/s)^2 s | sat | limit cycles | acceptable |",
                rec.x_label
            )
            .ok();
            md.push_str("|---|---|---|---|---|---|---|---|---|\n");
            for c in &rec.curves {
                for p in &c.points {
                    let verdict = if p.acceptable {
                        "yes".to_string()
                    } else {
                        format!(
                            "no: {}",
                            p.failing
                                .iter()
                                .map(|f| f.label())
                                .collect::<Vec<_>>()
                                .join(", ")
                        )
                    };
                    writeln!(
                        md,
                        "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                        sig(p.x, 4),
                        controller_title(&c.controller),
                        p.runs,
                        spread_text(&p.ss_error_pct),
                        spread_text(&p.ripple_pct),
                        spread_text(&p.ise),
                        spread_text(&p.saturated_fraction),
                        p.limit_cycle_runs,
                        verdict
                    )
                    .ok();
                }
            }
            md.push('\n');
            for c in &rec.curves {
                let who = controller_title(&c.controller);
                let bound = format!(
                    "its bound on the mean |ss error| is {} % (ideal loop {} %)",
                    sig(c.ss_error_bound_pct, 3),
                    c.ideal_ss_error_pct.map_or("-".into(), |e| sig(e, 3))
                );
                let line = match (c.breaks_at, c.last_acceptable) {
                    (None, _) => format!("- {who}: acceptable at every point; {bound}."),
                    (Some(x), Some(last)) => format!(
                        "- {who}: stops being acceptable at {} = {} ({}), acceptable up to {}; {bound}.",
                        rec.x_label,
                        sig(x, 4),
                        c.breaks_because
                            .iter()
                            .map(|f| f.label())
                            .collect::<Vec<_>>()
                            .join(", "),
                        sig(last, 4)
                    ),
                    (Some(x), None) => format!(
                        "- {who}: not acceptable from the first point, {} = {} ({}){}; {bound}.",
                        rec.x_label,
                        sig(x, 4),
                        c.breaks_because
                            .iter()
                            .map(|f| f.label())
                            .collect::<Vec<_>>()
                            .join(", "),
                        if c.acceptable_x.is_empty() {
                            ", nor at any other".to_string()
                        } else {
                            format!(
                                "; acceptable at {}",
                                c.acceptable_x
                                    .iter()
                                    .map(|x| sig(*x, 4))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            )
                        }
                    ),
                };
                writeln!(md, "{line}").ok();
            }
            md.push('\n');
        }
        writeln!(
            md,
            "![({}) {}]({})\n",
            study.letter(),
            study.title(),
            study.figure_name()
        )
        .ok();
    }
    part += 1;
    writeln!(
        md,
        "### {section}.{part}. Verdict on the paper's conclusion\n\n\
The paper concludes that the AMFC is satisfactory for unknown disturbances. In the real loop: **{}**. {}\n",
        r.verdict.label(),
        r.reason
    )
    .ok();
    md
}

/// One line of a robustness figure: (x, mean) per point, and the band (x, mean - std,
/// mean + std) where the point has a spread.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustnessSeries {
    /// Legend text: `AMFC, Fig. 4(a)`.
    pub label: String,
    /// `amfc` or `pid`.
    pub controller: ControllerKind,
    /// The figure.
    pub fig: Fig,
    /// (x, mean of the metric) per point that has it.
    pub points: Vec<(f64, f64)>,
    /// (x, mean - std, mean + std) per point with a spread (noisy points).
    pub band: Vec<(f64, f64, f64)>,
    /// The x values where the controller is acceptable (to mark them).
    pub acceptable_x: Vec<f64>,
}

/// One panel: one metric of every controller and figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustnessPanel {
    /// The metric's key (`ss_error_pct`, `ripple_pct`, `ise`, `saturated_fraction`).
    pub metric: String,
    /// The y axis label with its unit.
    pub y_label: String,
    /// A horizontal line to draw (the ripple limit), if any.
    pub limit: Option<f64>,
    /// The lines.
    pub series: Vec<RobustnessSeries>,
}

/// One figure of the study, as data for a renderer: a panel per metric over the study's x.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustnessFigure {
    /// Its file name (`robustness-valve.svg`, ...), as the report links it.
    pub file_name: String,
    /// Its caption.
    pub caption: String,
    /// Which study.
    pub study: Study,
    /// The x axis label with its unit.
    pub x_label: String,
    /// Draw x on a log scale (the valve bandwidth).
    pub x_log: bool,
    /// Draw x decreasing left to right (the valve bandwidth falls as the study goes on).
    pub x_reversed: bool,
    /// Ss error, ripple, ISE, saturated fraction.
    pub panels: Vec<RobustnessPanel>,
}

/// The study's four figures, as data: for each study a panel per metric (ss error, ripple,
/// ISE, saturated fraction) with a line per controller and figure (mean, and mean +- std for
/// the noisy points).
pub fn robustness_figures(r: &Robustness) -> Vec<RobustnessFigure> {
    type Pick = fn(&StudyPoint) -> &Spread;
    let metrics: [(&str, &str, Pick, Option<f64>); 4] = [
        (
            "ss_error_pct",
            "ss error (% of r)",
            |p| &p.ss_error_pct,
            None,
        ),
        (
            "ripple_pct",
            "ripple, last 50 ms (% of r)",
            |p| &p.ripple_pct,
            Some(r.settings.ripple_limit_pct),
        ),
        ("ise", "ISE r - v ((m/s)^2 s)", |p| &p.ise, None),
        (
            "saturated_fraction",
            "saturated fraction",
            |p| &p.saturated_fraction,
            None,
        ),
    ];
    Study::ALL
        .iter()
        .map(|&study| {
            let panels = metrics
                .iter()
                .map(|&(key, y_label, pick, limit)| RobustnessPanel {
                    metric: key.into(),
                    y_label: y_label.into(),
                    limit,
                    series: r
                        .studies
                        .iter()
                        .filter(|s| s.study == study)
                        .flat_map(|s| {
                            s.curves.iter().map(move |c| RobustnessSeries {
                                label: format!(
                                    "{}, {}",
                                    controller_title(&c.controller),
                                    s.fig.title()
                                ),
                                controller: c.controller,
                                fig: s.fig,
                                points: c
                                    .points
                                    .iter()
                                    .filter_map(|p| pick(p).mean.map(|m| (p.x, m)))
                                    .collect(),
                                band: c
                                    .points
                                    .iter()
                                    .filter_map(|p| {
                                        let s = pick(p);
                                        Some((p.x, s.mean? - s.std?, s.mean? + s.std?))
                                    })
                                    .collect(),
                                acceptable_x: c.acceptable_x.clone(),
                            })
                        })
                        .collect(),
                })
                .collect();
            RobustnessFigure {
                file_name: study.figure_name().into(),
                caption: format!(
                    "({}) {}: the AMFC and the PID at {} against {}",
                    study.letter(),
                    study.title(),
                    r.settings
                        .figures
                        .iter()
                        .map(|f| f.title())
                        .collect::<Vec<_>>()
                        .join(" and "),
                    study.x_label()
                ),
                study,
                x_label: study.x_label().into(),
                x_log: study == Study::ValveBandwidth,
                x_reversed: study == Study::ValveBandwidth,
                panels,
            }
        })
        .collect()
}
