//! The robustness study of issue 12: the AMFC against the PID at Fig. 4(a) and Fig. 5 in a real
//! loop (docs/model.md §11), as (a) the valve's bandwidth falls, (b) the velocity noise grows,
//! (c) the acceleration is differentiated from a noisy velocity, (d) the sensor delay grows;
//! every noisy point over several seeds (mean and spread). [`robustness`] computes it into a
//! [`Robustness`] (a section of `numbers.json`), [`robustness_markdown`] writes its section of
//! the report and [`robustness_figures`] gives its figures as data.
//!
//! A point is *acceptable* for a controller when, over its runs: the mean |steady-state error|
//! is within [`RobustnessSettings::ss_error_factor`] times the controller's ideal-loop value (or
//! [`RobustnessSettings::ss_error_floor_pct`] of r, whichever is larger), the mean ripple is
//! under [`RobustnessSettings::ripple_limit_pct`] of r, no run has a limit cycle between the
//! current limits (the current at both +i_max and -i_max in the last 50 ms) and no run fails.
//! The runs are parallel (rayon), each on its own, so the numbers do not depend on the threads.

use std::fmt::Write as _;

use rayon::prelude::*;
use serde::Serialize;

use amfc_core::metrics::Metrics;
use amfc_core::observe::{Observer, RunMeta, Sample};
use amfc_core::scenario::{ControllerKind, Override, Scenario, Value};
use amfc_core::{Error, Num, Result};

use super::{Evidence, EvidenceKey, Fig, PaperScenarios, Verdict};

/// What the study varies, with the issue's ranges by default ([`RobustnessSettings::paper`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustnessSettings {
    /// The figures it runs at.
    pub figures: Vec<Fig>,
    /// (a) The second-order valve's natural frequencies w_v (rad/s), from the fastest down.
    pub valve_frequencies_rad_per_s: Vec<f64>,
    /// (a) Its damping ratio z_v.
    pub valve_damping_ratio: f64,
    /// (b) Velocity noise standard deviations (% of r), from 0 up.
    pub noise_pct_of_r: Vec<f64>,
    /// (c) The differentiator's time constants tau_d (ms), from 0 up.
    pub differentiator_time_constants_ms: Vec<f64>,
    /// (c) The velocity noise beside the differentiator (% of r).
    pub differentiator_noise_pct_of_r: f64,
    /// (d) Sensor delays (controller periods), from 0 up.
    pub delay_periods: Vec<usize>,
    /// Seeds of every noisy point: 1, 2, ..., this.
    pub seeds: u64,
    /// Acceptable: mean |ss error| within this times the ideal loop's.
    pub ss_error_factor: f64,
    /// ... or within this (% of r), whichever is larger: an ideal-loop error near 0 (the PID's
    /// 0.0002 % at Fig. 4(a)) would otherwise make any perturbation unacceptable.
    pub ss_error_floor_pct: f64,
    /// Acceptable: mean ripple (last 50 ms) under this (% of r).
    pub ripple_limit_pct: f64,
}

impl RobustnessSettings {
    /// The issue's study: Fig. 4(a) and Fig. 5; (a) w_v from 5000 down to 100 rad/s (14 points,
    /// evenly in log), z_v = 0.7; (b) noise 0 to 2 % of r; (c) tau_d 0 to 2 ms with 0.5 % of r
    /// noise; (d) 0 to 5 periods; 20 seeds; acceptable within 2 times the ideal ss error (or
    /// 0.1 % of r) and under 5 % ripple.
    pub fn paper() -> Self {
        let n = 14;
        let (hi, lo) = (5000f64.log10(), 100f64.log10());
        let valve = (0..n)
            .map(|i| {
                let w = 10f64.powf(hi + (lo - hi) * i as f64 / (n - 1) as f64);
                // Three significant digits, so the report's numbers read as the settings.
                let scale = 10f64.powi(w.log10().floor() as i32 - 2);
                (w / scale).round() * scale
            })
            .collect();
        RobustnessSettings {
            figures: vec![Fig::Fig4a, Fig::Fig5],
            valve_frequencies_rad_per_s: valve,
            valve_damping_ratio: 0.7,
            noise_pct_of_r: vec![0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0],
            differentiator_time_constants_ms: vec![0.0, 0.05, 0.1, 0.2, 0.5, 1.0, 1.5, 2.0],
            differentiator_noise_pct_of_r: 0.5,
            delay_periods: (0..=5).collect(),
            seeds: 20,
            ss_error_factor: 2.0,
            ss_error_floor_pct: 0.1,
            ripple_limit_pct: 5.0,
        }
    }

    /// Checks the settings: every value finite and in range, at least one point a study.
    pub fn validate(&self) -> Result<()> {
        let positive = |field: &str, xs: &[f64]| -> Result<()> {
            if xs.is_empty() {
                return Err(Error::out_of_range(field, "at least one value", 0.0));
            }
            for &x in xs {
                if !(x.is_finite() && x > 0.0) {
                    return Err(Error::out_of_range(field, "finite and > 0", x));
                }
            }
            Ok(())
        };
        let non_negative = |field: &str, xs: &[f64]| -> Result<()> {
            if xs.is_empty() {
                return Err(Error::out_of_range(field, "at least one value", 0.0));
            }
            for &x in xs {
                if !(x.is_finite() && x >= 0.0) {
                    return Err(Error::out_of_range(field, "finite and >= 0", x));
                }
            }
            Ok(())
        };
        positive(
            "reproduce.robustness.valve_frequencies_rad_per_s",
            &self.valve_frequencies_rad_per_s,
        )?;
        positive(
            "reproduce.robustness.valve_damping_ratio",
            &[self.valve_damping_ratio],
        )?;
        non_negative("reproduce.robustness.noise_pct_of_r", &self.noise_pct_of_r)?;
        non_negative(
            "reproduce.robustness.differentiator_time_constants_ms",
            &self.differentiator_time_constants_ms,
        )?;
        non_negative(
            "reproduce.robustness.differentiator_noise_pct_of_r",
            &[self.differentiator_noise_pct_of_r],
        )?;
        positive(
            "reproduce.robustness.ss_error_factor",
            &[self.ss_error_factor],
        )?;
        non_negative(
            "reproduce.robustness.ss_error_floor_pct",
            &[self.ss_error_floor_pct],
        )?;
        positive(
            "reproduce.robustness.ripple_limit_pct",
            &[self.ripple_limit_pct],
        )?;
        if self.delay_periods.is_empty() {
            return Err(Error::out_of_range(
                "reproduce.robustness.delay_periods",
                "at least one value",
                0.0,
            ));
        }
        if self.seeds == 0 {
            return Err(Error::out_of_range(
                "reproduce.robustness.seeds",
                ">= 1",
                0.0,
            ));
        }
        if self.figures.is_empty() {
            return Err(Error::out_of_range(
                "reproduce.robustness.figures",
                "at least one figure",
                0.0,
            ));
        }
        Ok(())
    }
}

impl Default for RobustnessSettings {
    fn default() -> Self {
        Self::paper()
    }
}

/// The four parts of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Study {
    /// (a) A second-order valve of falling bandwidth.
    ValveBandwidth,
    /// (b) Velocity noise, the plant's exact acceleration.
    VelocityNoise,
    /// (c) The acceleration differentiated from a noisy velocity.
    DifferentiatedAcceleration,
    /// (d) A sensor delay of whole controller periods.
    Delay,
}

impl Study {
    /// The four, in the issue's order.
    pub const ALL: [Study; 4] = [
        Study::ValveBandwidth,
        Study::VelocityNoise,
        Study::DifferentiatedAcceleration,
        Study::Delay,
    ];

    /// `a` to `d`.
    pub fn letter(&self) -> &'static str {
        match self {
            Study::ValveBandwidth => "a",
            Study::VelocityNoise => "b",
            Study::DifferentiatedAcceleration => "c",
            Study::Delay => "d",
        }
    }

    /// A heading for the report.
    pub fn title(&self) -> &'static str {
        match self {
            Study::ValveBandwidth => "valve bandwidth",
            Study::VelocityNoise => "velocity noise",
            Study::DifferentiatedAcceleration => "differentiated acceleration",
            Study::Delay => "sensor delay",
        }
    }

    /// The swept quantity with its unit, for tables and axes.
    pub fn x_label(&self) -> &'static str {
        match self {
            Study::ValveBandwidth => "w_v (rad/s)",
            Study::VelocityNoise => "noise std (% of r)",
            Study::DifferentiatedAcceleration => "tau_d (ms)",
            Study::Delay => "delay (controller periods)",
        }
    }

    /// The file name of its figure.
    pub fn figure_name(&self) -> &'static str {
        match self {
            Study::ValveBandwidth => "robustness-valve.svg",
            Study::VelocityNoise => "robustness-noise.svg",
            Study::DifferentiatedAcceleration => "robustness-differentiator.svg",
            Study::Delay => "robustness-delay.svg",
        }
    }
}

/// Mean and spread of one metric over a point's runs (the runs that give it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Runs the metric exists for.
    pub runs: usize,
    /// Their mean; None without any.
    pub mean: Option<f64>,
    /// Their sample standard deviation; None for fewer than two runs.
    pub std: Option<f64>,
    /// Smallest.
    pub min: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

impl Spread {
    /// The spread of `values` (the non-finite ones left out).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let xs: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        let n = xs.len();
        if n == 0 {
            return Spread {
                runs: 0,
                mean: None,
                std: None,
                min: None,
                max: None,
            };
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = (n > 1)
            .then(|| (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
        Spread {
            runs: n,
            mean: Some(mean),
            std,
            min: xs.iter().copied().reduce(f64::min),
            max: xs.iter().copied().reduce(f64::max),
        }
    }
}

/// Why a point is not acceptable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Failing {
    /// Mean |ss error| beyond the bound.
    SsError,
    /// Mean ripple at or above the limit.
    Ripple,
    /// A run's current at both limits in its last 50 ms.
    LimitCycle,
    /// A run failed (diverged, non-finite).
    Failed,
}

impl Failing {
    /// For the report.
    pub fn label(&self) -> &'static str {
        match self {
            Failing::SsError => "steady-state error",
            Failing::Ripple => "ripple",
            Failing::LimitCycle => "limit cycle between the current limits",
            Failing::Failed => "run failed",
        }
    }
}

/// One controller at one point of a study.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyPoint {
    /// The swept value, in the unit of [`Study::x_label`].
    pub x: f64,
    /// Runs (seeds; 1 for a point without noise).
    pub runs: usize,
    /// Runs that failed.
    pub failed_runs: usize,
    /// Runs whose current reached both limits in their last 50 ms.
    pub limit_cycle_runs: usize,
    /// Steady-state error (% of r).
    pub ss_error_pct: Spread,
    /// Mean |steady-state error| (% of r), which the criterion uses.
    pub mean_abs_ss_error_pct: Option<f64>,
    /// Ripple, last 50 ms (% of r).
    pub ripple_pct: Spread,
    /// ISE of r - v ((m/s)^2 s).
    pub ise: Spread,
    /// Share of samples at the current limit.
    pub saturated_fraction: Spread,
    /// Meets every criterion.
    pub acceptable: bool,
    /// The criteria it fails.
    pub failing: Vec<Failing>,
    /// The first run's error message, for a point with failed runs.
    pub error: Option<String>,
}

/// One controller along one study at one figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerCurve {
    /// The AMFC or the PID (serialised as its name).
    pub controller: ControllerKind,
    /// Its steady-state error in the paper's ideal loop (% of r).
    pub ideal_ss_error_pct: Option<f64>,
    /// Its ripple in the ideal loop (% of r).
    pub ideal_ripple_pct: Option<f64>,
    /// The bound on the mean |ss error| (% of r).
    pub ss_error_bound_pct: f64,
    /// The points, in the study's order.
    pub points: Vec<StudyPoint>,
    /// The first x that is not acceptable; None when every point is.
    pub breaks_at: Option<f64>,
    /// What fails there.
    pub breaks_because: Vec<Failing>,
    /// The last x before it that is acceptable; None when the first point is not.
    pub last_acceptable: Option<f64>,
    /// Every acceptable x.
    pub acceptable_x: Vec<f64>,
}

/// One study at one figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyRecord {
    /// Which study.
    pub study: Study,
    /// Which figure.
    pub fig: Fig,
    /// The swept quantity with its unit.
    pub x_label: String,
    /// The overrides every point shares, as a user would set them.
    pub fixed: Vec<String>,
    /// The key varied and how x maps to it.
    pub varied: String,
    /// The figure's nominal reference r (m/s).
    pub reference_m_per_s: f64,
    /// Its controller period T (s).
    pub controller_period_s: f64,
    /// The velocity noise of (c) (m/s); None in the other studies.
    pub noise_std_m_per_s: Option<f64>,
    /// The AMFC's and the PID's curves.
    pub curves: Vec<ControllerCurve>,
}

impl StudyRecord {
    /// The curve of `controller` (`amfc`, `pid`).
    pub fn curve(&self, controller: ControllerKind) -> Option<&ControllerCurve> {
        self.curves.iter().find(|c| c.controller == controller)
    }
}

/// The study and its verdict on the paper's conclusion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Robustness {
    /// The settings it was computed with.
    pub settings: RobustnessSettings,
    /// Every study at every figure, studies slowest.
    pub studies: Vec<StudyRecord>,
    /// Studies x figures where the AMFC is acceptable at more points than the PID.
    pub amfc_more_tolerant: usize,
    /// ... at fewer points.
    pub pid_more_tolerant: usize,
    /// ... at as many.
    pub as_tolerant: usize,
    /// The paper's conclusion ("satisfactory for unknown disturbances") in the real loop.
    pub verdict: Verdict,
    /// Why, in words computed from the numbers.
    pub reason: String,
    /// The numbers that decide it.
    pub evidence: Vec<Evidence>,
}

impl Robustness {
    /// The record of `study` at `fig`.
    pub fn get(&self, study: Study, fig: Fig) -> Option<&StudyRecord> {
        self.studies
            .iter()
            .find(|s| s.study == study && s.fig == fig)
    }
}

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

#[cfg(test)]
#[allow(clippy::float_cmp)] // the settings' values are compared exactly as written
mod tests {
    use super::super::tests::paper;
    use super::*;

    fn small() -> RobustnessSettings {
        RobustnessSettings {
            figures: vec![Fig::Fig4a],
            valve_frequencies_rad_per_s: vec![5000.0, 300.0],
            noise_pct_of_r: vec![0.0, 1.0],
            differentiator_time_constants_ms: vec![0.5],
            delay_periods: vec![0, 2],
            seeds: 2,
            ..RobustnessSettings::paper()
        }
    }

    #[test]
    fn the_paper_settings_span_the_issues_ranges() {
        let s = RobustnessSettings::paper();
        s.validate().unwrap();
        assert_eq!(s.valve_frequencies_rad_per_s[0], 5000.0);
        assert_eq!(*s.valve_frequencies_rad_per_s.last().unwrap(), 100.0);
        assert!(s
            .valve_frequencies_rad_per_s
            .windows(2)
            .all(|w| w[0] > w[1]));
        assert_eq!(*s.noise_pct_of_r.last().unwrap(), 2.0);
        assert_eq!(*s.differentiator_time_constants_ms.last().unwrap(), 2.0);
        assert_eq!(s.delay_periods, [0, 1, 2, 3, 4, 5]);
        let bad = RobustnessSettings {
            seeds: 0,
            ..RobustnessSettings::paper()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn a_small_study_runs_and_its_numbers_are_consistent() {
        let r = robustness(&paper(), &small()).unwrap();
        assert_eq!(r.studies.len(), 4);
        assert_eq!(
            r.amfc_more_tolerant + r.pid_more_tolerant + r.as_tolerant,
            4
        );
        // The noise-free point of (b) and (d) is the ideal loop: its numbers are the paper's.
        for study in [Study::VelocityNoise, Study::Delay] {
            let rec = r.get(study, Fig::Fig4a).unwrap();
            let amfc = rec.curve(ControllerKind::Amfc).unwrap();
            let first = &amfc.points[0];
            assert_eq!(first.runs, 1);
            assert_eq!(first.ss_error_pct.mean, amfc.ideal_ss_error_pct);
            assert!(first.acceptable, "{study:?}");
        }
        // A noisy point has every seed.
        let noisy = &r.get(Study::VelocityNoise, Fig::Fig4a).unwrap().curves[0].points[1];
        assert_eq!(noisy.runs, 2);
        assert!(noisy.ss_error_pct.std.is_some());
        let md = robustness_markdown(&r, 11);
        assert!(md.starts_with("## 11. The real loop"), "{md}");
        assert!(md.contains("### 11.5. Verdict"), "{md}");
        for s in Study::ALL {
            assert!(md.contains(&format!("]({})", s.figure_name())));
        }
        let figures = robustness_figures(&r);
        assert_eq!(figures.len(), 4);
        assert_eq!(figures[0].panels.len(), 4);
        assert_eq!(figures[0].panels[0].series.len(), 2);
        assert_eq!(figures[0].panels[0].series[0].points.len(), 2);
        // The same study again gives the same numbers (parallel, each run on its own).
        assert_eq!(robustness(&paper(), &small()).unwrap(), r);
    }
}
