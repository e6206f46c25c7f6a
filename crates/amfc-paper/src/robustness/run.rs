//! Running the robustness study: each point's runs (parallel, each on its own, so the numbers do
//! not depend on the threads), their spread and acceptability, and the verdict on the paper's
//! conclusion.

use rayon::prelude::*;

use amfc_core::metrics::Metrics;
use amfc_core::observe::{Observer, RunMeta, Sample};
use amfc_core::scenario::{ControllerKind, Override, Scenario, Value};
use std::fmt::Write as _;

use amfc_core::{Num, Result};

use super::*;
use crate::{EvidenceKey, PaperScenarios, Verdict};

/// Watches the last 50 ms of a run for a current at both limits.
#[derive(Debug, Default)]
struct LimitCycle {
    from: usize,
    limit: f64,
    upper: bool,
    lower: bool,
}

impl Observer for LimitCycle {
    fn on_start(&mut self, meta: &RunMeta) -> Result<()> {
        self.from = meta
            .n_steps
            .saturating_sub((0.050 / meta.dt_s).round() as usize);
        self.limit = meta.current_limit_ma.unwrap_or(f64::INFINITY);
        Ok(())
    }
    fn on_sample(&mut self, k: usize, s: &Sample) -> Result<()> {
        if k >= self.from {
            self.upper |= s.i_ma >= self.limit - 1e-9;
            self.lower |= s.i_ma <= -self.limit + 1e-9;
        }
        Ok(())
    }
}

/// One run: its metrics and whether its current cycles between the limits, or its error.
type Outcome = std::result::Result<(Metrics, bool), String>;

fn run(s: &Scenario, kind: ControllerKind, overrides: &[Override]) -> Outcome {
    let s = s.with_overrides(overrides).map_err(|e| e.to_string())?;
    let mut watch = LimitCycle::default();
    let r = s.simulate(kind, &mut watch).map_err(|e| e.to_string())?;
    Ok((r.metrics, watch.upper && watch.lower))
}

fn set(path: &str, value: Value) -> Override {
    Override {
        path: path.into(),
        value,
    }
}

fn float(path: &str, x: f64) -> Override {
    set(path, Value::Float(x))
}

fn text(path: &str, x: &str) -> Override {
    set(path, Value::String(x.into()))
}

/// The overrides of every point of `study`, the description of what they fix and vary, and
/// whether the points are noisy (run over the seeds).
fn study_plan(
    study: Study,
    s: &Scenario,
    settings: &RobustnessSettings,
) -> (Vec<f64>, Vec<String>, String, bool) {
    match study {
        Study::ValveBandwidth => (
            settings.valve_frequencies_rad_per_s.clone(),
            vec![
                "valve.model=\"second_order\"".into(),
                format!("valve.damping_ratio={}", Num(settings.valve_damping_ratio)),
            ],
            "valve.natural_frequency_rad_per_s = x".into(),
            false,
        ),
        Study::VelocityNoise => (
            settings.noise_pct_of_r.clone(),
            vec![format!("sensor.seed=1..{}", settings.seeds)],
            format!(
                "sensor.velocity_noise_std_m_per_s = x / 100 * r (r = {} m/s)",
                Num(s.reference().nominal_m_per_s())
            ),
            true,
        ),
        Study::DifferentiatedAcceleration => (
            settings.differentiator_time_constants_ms.clone(),
            vec![
                "sensor.acceleration=\"differentiate\"".into(),
                format!(
                    "sensor.velocity_noise_std_m_per_s={} ({} % of r)",
                    Num(differentiator_noise_m_per_s(s, settings)),
                    Num(settings.differentiator_noise_pct_of_r)
                ),
                format!("sensor.seed=1..{}", settings.seeds),
            ],
            "sensor.differentiator_time_constant_s = x / 1000".into(),
            true,
        ),
        Study::Delay => (
            settings.delay_periods.iter().map(|&d| d as f64).collect(),
            Vec::new(),
            format!(
                "sensor.delay_s = x T (T = simulation.controller_period_s = {} s)",
                Num(s.timing().controller_period_s())
            ),
            false,
        ),
    }
}

/// The velocity noise of (c) at scenario `s` (m/s).
fn differentiator_noise_m_per_s(s: &Scenario, settings: &RobustnessSettings) -> f64 {
    settings.differentiator_noise_pct_of_r / 100.0 * s.reference().nominal_m_per_s().abs()
}

/// The overrides of point `x` of `study` with `seed`.
fn point_overrides(
    study: Study,
    s: &Scenario,
    settings: &RobustnessSettings,
    x: f64,
    seed: u64,
) -> Vec<Override> {
    let r = s.reference().nominal_m_per_s().abs();
    let seed = Value::Integer(i64::try_from(seed).unwrap_or(i64::MAX));
    match study {
        Study::ValveBandwidth => vec![
            text("valve.model", "second_order"),
            float("valve.natural_frequency_rad_per_s", x),
            float("valve.damping_ratio", settings.valve_damping_ratio),
        ],
        Study::VelocityNoise => vec![
            float("sensor.velocity_noise_std_m_per_s", x / 100.0 * r),
            set("sensor.seed", seed),
        ],
        Study::DifferentiatedAcceleration => vec![
            text("sensor.acceleration", "differentiate"),
            float("sensor.differentiator_time_constant_s", x / 1000.0),
            float(
                "sensor.velocity_noise_std_m_per_s",
                differentiator_noise_m_per_s(s, settings),
            ),
            set("sensor.seed", seed),
        ],
        Study::Delay => vec![float(
            "sensor.delay_s",
            x * s.timing().controller_period_s(),
        )],
    }
}

/// Computes the study on the paper's scenarios.
pub fn robustness(scenarios: &PaperScenarios, settings: &RobustnessSettings) -> Result<Robustness> {
    settings.validate()?;
    let controllers = [ControllerKind::Amfc, ControllerKind::Pid];
    // Every run of the study, in a fixed order, then run in parallel.
    struct Job {
        record: usize,
        controller: usize,
        point: usize,
        overrides: Vec<Override>,
    }
    let mut jobs = Vec::new();
    let mut plans = Vec::new();
    for study in Study::ALL {
        for &fig in &settings.figures {
            let s = scenarios.get(fig);
            let plan = study_plan(study, s, settings);
            let (xs, _, _, noisy) = &plan;
            for (c, _) in controllers.iter().enumerate() {
                for (p, &x) in xs.iter().enumerate() {
                    let quiet = match study {
                        Study::VelocityNoise => !(x > 0.0),
                        Study::DifferentiatedAcceleration => {
                            !(settings.differentiator_noise_pct_of_r > 0.0)
                        }
                        _ => true,
                    };
                    let seeds = if *noisy && !quiet { settings.seeds } else { 1 };
                    for seed in 1..=seeds {
                        jobs.push(Job {
                            record: plans.len(),
                            controller: c,
                            point: p,
                            overrides: point_overrides(study, s, settings, x, seed),
                        });
                    }
                }
            }
            plans.push((study, fig, plan));
        }
    }
    let outcomes: Vec<Outcome> = jobs
        .par_iter()
        .map(|j| {
            let fig = plans[j.record].1;
            run(scenarios.get(fig), controllers[j.controller], &j.overrides)
        })
        .collect();
    // The ideal loop of each figure and controller, for the criteria.
    let mut ideal = Vec::new();
    for &fig in &settings.figures {
        for kind in controllers {
            let m = scenarios
                .get(fig)
                .simulate(kind, &mut amfc_core::observe::NoObserver)?
                .metrics;
            ideal.push(((fig, kind), m));
        }
    }
    let ideal_of = |fig: Fig, kind: ControllerKind| {
        ideal
            .iter()
            .find(|(k, _)| *k == (fig, kind))
            .map(|(_, m)| *m)
    };
    let mut studies = Vec::new();
    for (r, (study, fig, (xs, fixed, varied, _))) in plans.iter().enumerate() {
        let mut curves = Vec::new();
        for (c, &kind) in controllers.iter().enumerate() {
            let base = ideal_of(*fig, kind);
            let ideal_ss = base.and_then(|m| m.ss_error_pct);
            let bound = (settings.ss_error_factor * ideal_ss.unwrap_or(0.0).abs())
                .max(settings.ss_error_floor_pct);
            let mut points = Vec::new();
            for (p, &x) in xs.iter().enumerate() {
                let runs: Vec<&Outcome> = jobs
                    .iter()
                    .zip(&outcomes)
                    .filter(|(j, _)| j.record == r && j.controller == c && j.point == p)
                    .map(|(_, o)| o)
                    .collect();
                points.push(point(x, &runs, bound, settings));
            }
            let first_bad = points.iter().position(|p| !p.acceptable);
            curves.push(ControllerCurve {
                controller: kind,
                ideal_ss_error_pct: ideal_ss,
                ideal_ripple_pct: base.and_then(|m| m.ripple_pct),
                ss_error_bound_pct: bound,
                breaks_at: first_bad.map(|i| points[i].x),
                breaks_because: first_bad.map_or_else(Vec::new, |i| points[i].failing.clone()),
                last_acceptable: match first_bad {
                    None => points.last().map(|p| p.x),
                    Some(0) => None,
                    Some(i) => Some(points[i - 1].x),
                },
                acceptable_x: points
                    .iter()
                    .filter(|p| p.acceptable)
                    .map(|p| p.x)
                    .collect(),
                points,
            });
        }
        let s = scenarios.get(*fig);
        studies.push(StudyRecord {
            study: *study,
            fig: *fig,
            x_label: study.x_label().into(),
            fixed: fixed.clone(),
            varied: varied.clone(),
            reference_m_per_s: s.reference().nominal_m_per_s(),
            controller_period_s: s.timing().controller_period_s(),
            noise_std_m_per_s: (*study == Study::DifferentiatedAcceleration)
                .then(|| differentiator_noise_m_per_s(s, settings)),
            curves,
        });
    }
    Ok(verdict(settings.clone(), studies))
}

fn point(x: f64, runs: &[&Outcome], bound: f64, settings: &RobustnessSettings) -> StudyPoint {
    let ok: Vec<&(Metrics, bool)> = runs.iter().filter_map(|o| o.as_ref().ok()).collect();
    let failed_runs = runs.len() - ok.len();
    let limit_cycle_runs = ok.iter().filter(|(_, cycle)| *cycle).count();
    let metric = |f: fn(&Metrics) -> Option<f64>| Spread::of(ok.iter().filter_map(|(m, _)| f(m)));
    let ss = metric(|m| m.ss_error_pct);
    let abs_ss = Spread::of(ok.iter().filter_map(|(m, _)| m.ss_error_pct.map(f64::abs))).mean;
    let ripple = metric(|m| m.ripple_pct);
    let mut failing = Vec::new();
    if !abs_ss.is_some_and(|e| e <= bound) {
        failing.push(Failing::SsError);
    }
    if !ripple.mean.is_some_and(|r| r < settings.ripple_limit_pct) {
        failing.push(Failing::Ripple);
    }
    if limit_cycle_runs > 0 {
        failing.push(Failing::LimitCycle);
    }
    if failed_runs > 0 {
        failing.push(Failing::Failed);
    }
    StudyPoint {
        x,
        runs: runs.len(),
        failed_runs,
        limit_cycle_runs,
        ss_error_pct: ss,
        mean_abs_ss_error_pct: abs_ss,
        ripple_pct: ripple,
        ise: metric(|m| Some(m.ise)),
        saturated_fraction: metric(|m| m.saturated_fraction),
        acceptable: failing.is_empty(),
        failing,
        error: runs
            .iter()
            .find_map(|o| o.as_ref().err())
            .map(|e| e.to_string()),
    }
}

/// The verdict on the paper's conclusion, from the curves: it holds when the AMFC is
/// acceptable at every point of every study, fails when some study leaves it acceptable at no
/// point, and holds in part otherwise; with the comparison against the PID.
fn verdict(settings: RobustnessSettings, studies: Vec<StudyRecord>) -> Robustness {
    let count = |r: &StudyRecord, c: ControllerKind| r.curve(c).map_or(0, |c| c.acceptable_x.len());
    let (mut more, mut fewer, mut same) = (0, 0, 0);
    for r in &studies {
        match count(r, ControllerKind::Amfc).cmp(&count(r, ControllerKind::Pid)) {
            std::cmp::Ordering::Greater => more += 1,
            std::cmp::Ordering::Less => fewer += 1,
            std::cmp::Ordering::Equal => same += 1,
        }
    }
    let amfc_everywhere = studies.iter().all(|r| {
        r.curve(ControllerKind::Amfc)
            .is_some_and(|c| c.breaks_at.is_none())
    });
    let amfc_nowhere: Vec<&StudyRecord> = studies
        .iter()
        .filter(|r| {
            r.curve(ControllerKind::Amfc)
                .is_some_and(|c| c.acceptable_x.is_empty())
        })
        .collect();
    let verdict = if amfc_everywhere {
        Verdict::Reproduced
    } else if !amfc_nowhere.is_empty() {
        Verdict::NotReproduced
    } else {
        Verdict::Partly
    };
    let mut evidence = Vec::new();
    let mut holds = Vec::new();
    let mut breaks = Vec::new();
    for r in &studies {
        let Some(c) = r.curve(ControllerKind::Amfc) else {
            continue;
        };
        evidence.push(Evidence::new(
            EvidenceKey::AcceptablePoints {
                controller: ControllerKind::Amfc,
                study: r.study,
                fig: r.fig,
            },
            &format!(
                "AMFC acceptable points, ({}) {}, {}",
                r.study.letter(),
                r.study.title(),
                r.fig.title()
            ),
            Some(c.acceptable_x.len() as f64),
            "",
        ));
        evidence.push(Evidence::new(
            EvidenceKey::AcceptablePoints {
                controller: ControllerKind::Pid,
                study: r.study,
                fig: r.fig,
            },
            &format!(
                "PID acceptable points, ({}) {}, {}",
                r.study.letter(),
                r.study.title(),
                r.fig.title()
            ),
            Some(count(r, ControllerKind::Pid) as f64),
            "",
        ));
        let place = format!(
            "({}) {} at {}",
            r.study.letter(),
            r.study.title(),
            r.fig.title()
        );
        match c.breaks_at {
            None => holds.push(place),
            Some(x) => breaks.push(format!(
                "{place} from {} = {} ({})",
                r.study.x_label(),
                Num(x),
                c.breaks_because
                    .iter()
                    .map(|f| f.label())
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        }
    }
    let mut reason = String::new();
    if holds.is_empty() {
        reason.push_str("The AMFC is acceptable over the whole range of no study. ");
    } else {
        write!(
            reason,
            "The AMFC stays acceptable over the whole range of {}. ",
            holds.join("; ")
        )
        .ok();
    }
    if !breaks.is_empty() {
        write!(
            reason,
            "It stops being acceptable in {}. ",
            breaks.join("; ")
        )
        .ok();
    }
    if !amfc_nowhere.is_empty() {
        let places: Vec<String> = amfc_nowhere
            .iter()
            .map(|r| {
                format!(
                    "({}) {} at {}",
                    r.study.letter(),
                    r.study.title(),
                    r.fig.title()
                )
            })
            .collect();
        write!(
            reason,
            "It is acceptable at no point of {}, so the conclusion does not survive there. ",
            places.join("; ")
        )
        .ok();
    }
    write!(
        reason,
        "Against the PID: the AMFC is acceptable at more points in {more}, at fewer in {fewer} and at as many in {same} of the {} study-figure pairs.",
        studies.len()
    )
    .ok();
    Robustness {
        settings,
        studies,
        amfc_more_tolerant: more,
        pid_more_tolerant: fewer,
        as_tolerant: same,
        verdict,
        reason,
        evidence,
    }
}
