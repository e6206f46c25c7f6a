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

//!
//! | module | what |
//! |---|---|
//! | this module | the settings, the studies and their records ([`Robustness`]) |
//! | `run.rs` | running the study's points and the verdict: [`robustness`] |
//! | `report.rs` | its section of the report and its figures as data |

mod report;
mod run;

pub use report::{
    robustness_figures, robustness_markdown, RobustnessFigure, RobustnessPanel, RobustnessSeries,
};
pub use run::robustness;

use serde::Serialize;

use amfc_core::scenario::ControllerKind;
use amfc_core::{Error, Result};

use super::{Evidence, Fig, Verdict};

/// What the study varies, with the ranges by default ([`RobustnessSettings::paper`]).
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
    /// The study: Fig. 4(a) and Fig. 5; (a) w_v from 5000 down to 100 rad/s (14 points,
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
    /// The four, in the order.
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

#[cfg(test)]
mod tests;
