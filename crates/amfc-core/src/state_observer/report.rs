//! The design report's observer section ([`ObserverDesign`]): b0, the window for w_o, the
//! chosen w_o with the bound that set it, the predicted acceleration noise, and the observer
//! the scenario runs. One serialisation (`amfc design --json`'s `observer`, Python's
//! `amfc.design(s)["observer"]`) and its text ([`ObserverDesign::report_text`]).

use serde::Serialize;

use super::rule::{
    acceleration_noise_std_exact_m_per_s2, acceleration_noise_std_m_per_s2, bandwidth_window,
    BandwidthWindow,
};
use super::{input_gain, velocity_noise_std_m_per_s, ObserverSpec, INACCURATE_BANDWIDTH_PERIOD};
use crate::format::significant;
use crate::model::ModelMatrices;
use crate::scenario::Scenario;
use crate::sensor::AccelerationSensor;

/// The observer section of the design report (docs/model.md §13), for any scenario: the rule's
/// choice for its sensor, and what its loop runs when `sensor.acceleration = "observer"`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObserverDesign {
    /// The operating point of b0: the command's nominal value v* (m/s).
    pub operating_velocity_m_per_s: f64,
    /// b0 = B_p\[1\] at v* (m/s^3 per mA); None when the linearisation fails there.
    pub input_gain: Option<f64>,
    /// The model's w_m (rad/s).
    pub model_natural_frequency_rad_per_s: f64,
    /// T (s).
    pub controller_period_s: f64,
    /// D (periods).
    pub delay_periods: usize,
    /// sigma = sqrt(std^2 + res^2 / 12) of the velocity sensor (m/s).
    pub velocity_noise_std_m_per_s: f64,
    /// The window and the chosen w_o.
    pub window: BandwidthWindow,
    /// The linear ESO's acceleration noise at the chosen w_o, sigma sqrt(1.75 T w_o^3)
    /// (m/s^2).
    pub acceleration_noise_std_m_per_s2: f64,
    /// Its exact discrete value (m/s^2).
    pub acceleration_noise_std_exact_m_per_s2: f64,
    /// The observer the scenario's loop runs, every value resolved; None unless
    /// `sensor.acceleration = "observer"`.
    pub in_use: Option<ObserverSpec>,
    /// What the reader should know (an empty window, no b0, w_o T above 0.2).
    pub warnings: Vec<String>,
}

/// 6 significant digits, plain for 1e-4 <= |x| < 1e6.
fn g6(x: f64) -> String {
    significant(x, 6, -4..6)
}

impl ObserverDesign {
    /// The section for `scenario`.
    pub fn of(scenario: &Scenario) -> Self {
        let sensor = scenario.sensor();
        let period = scenario.timing().controller_period_s();
        let v_star = scenario.reference().nominal_m_per_s();
        let sigma = velocity_noise_std_m_per_s(
            sensor.velocity_noise_std_m_per_s,
            sensor.velocity_resolution_m_per_s,
        );
        let w_m = scenario.model().natural_frequency_rad_per_s();
        let window = bandwidth_window(w_m, period, sensor.delay_periods, sigma, v_star);
        let b0 = input_gain(scenario.servo(), v_star);
        let in_use = match sensor.acceleration {
            AccelerationSensor::Observer(spec) => Some(spec),
            _ => None,
        };
        let mut warnings: Vec<String> = window.warning().into_iter().collect();
        if let Err(e) = &b0 {
            warnings.push(format!(
                "no input gain b0: the linearisation at v* fails: {e}"
            ));
        }
        if let Some(w) = in_use.and_then(|s| s.bandwidth_rad_per_s()) {
            if w * period > INACCURATE_BANDWIDTH_PERIOD {
                warnings.push(inaccurate_bandwidth(w, period));
            }
        }
        let w_o = window.bandwidth_rad_per_s;
        ObserverDesign {
            operating_velocity_m_per_s: v_star,
            input_gain: b0.ok(),
            model_natural_frequency_rad_per_s: w_m,
            controller_period_s: period,
            delay_periods: sensor.delay_periods,
            velocity_noise_std_m_per_s: sigma,
            window,
            acceleration_noise_std_m_per_s2: acceleration_noise_std_m_per_s2(sigma, period, w_o),
            acceleration_noise_std_exact_m_per_s2: acceleration_noise_std_exact_m_per_s2(
                sigma, period, w_o,
            ),
            in_use,
            warnings,
        }
    }

    /// The section as `amfc design` prints it below the AMFC's: one line per quantity, then
    /// each warning as `warning: ...`.
    pub fn report_text(&self) -> String {
        let d = self;
        let w = &d.window;
        let mut lines: Vec<(String, String)> = Vec::new();
        let mut row = |label: &str, value: String| lines.push((label.to_string(), value));
        row(
            "input gain b0",
            match d.input_gain {
                Some(b0) => format!(
                    "{} m/s^3 per mA (B_p[1] at v* = {} m/s)",
                    g6(b0),
                    g6(d.operating_velocity_m_per_s)
                ),
                None => "none (see the warning)".into(),
            },
        );
        row(
            "velocity noise sigma",
            format!(
                "{} m/s (sqrt(std^2 + res^2 / 12)); T = {} s, D = {}",
                g6(d.velocity_noise_std_m_per_s),
                g6(d.controller_period_s),
                d.delay_periods
            ),
        );
        let optional = |x: Option<f64>, none: &str| x.map_or_else(|| none.to_string(), g6);
        row(
            "window for w_o (rad/s)",
            format!(
                "[{}, {}]: lower 3 w_m; upper the smallest of sampling 0.1 / T = {}, delay 0.1 / (D T) = {}, noise ((rho w_m r / sigma)^2 / (1.75 T))^(1/3) = {}{}",
                g6(w.lower_rad_per_s),
                g6(w.upper_rad_per_s),
                g6(w.sampling_rad_per_s),
                optional(w.delay_rad_per_s, "none (D = 0)"),
                optional(w.noise_rad_per_s, "none (sigma = 0)"),
                if w.empty { "; EMPTY" } else { "" }
            ),
        );
        row(
            "chosen w_o",
            format!(
                "{} rad/s ({} {} bound; w_o T = {})",
                g6(w.bandwidth_rad_per_s),
                if w.empty {
                    "the lower end: the window is empty, closed by the"
                } else {
                    "the upper end, set by the"
                },
                w.upper_bound.name(),
                g6(w.bandwidth_rad_per_s * d.controller_period_s)
            ),
        );
        row(
            "acceleration noise",
            format!(
                "sigma sqrt(1.75 T w_o^3) = {} m/s^2 (exact discrete {} m/s^2)",
                g6(d.acceleration_noise_std_m_per_s2),
                g6(d.acceleration_noise_std_exact_m_per_s2)
            ),
        );
        row(
            "in use",
            match &d.in_use {
                None => "none (sensor.acceleration is not \"observer\")".into(),
                Some(ObserverSpec::Eso {
                    bandwidth_rad_per_s,
                    bandwidth_source,
                    input_gain,
                    input_gain_source,
                }) => format!(
                    "eso, w_o = {} rad/s ({}), b0 = {} m/s^3 per mA ({})",
                    g6(*bandwidth_rad_per_s),
                    bandwidth_source.name(),
                    g6(*input_gain),
                    input_gain_source.name()
                ),
                Some(ObserverSpec::ModelEso {
                    bandwidth_rad_per_s,
                    bandwidth_source,
                    ..
                }) => format!(
                    "model_eso, w_o = {} rad/s ({}), on the servo's nominal model",
                    g6(*bandwidth_rad_per_s),
                    bandwidth_source.name()
                ),
                Some(ObserverSpec::Kalman {
                    input_gain,
                    input_gain_source,
                    design,
                    measurement_noise_source,
                }) => format!(
                    "kalman, q = {} (m/s^3)^2, sigma = {} m/s ({}), b0 = {} m/s^3 per mA ({}), K = [{}, {} 1/s, {} 1/s^2]",
                    g6(design.process_noise),
                    g6(design.measurement_noise_std_m_per_s),
                    measurement_noise_source.name(),
                    g6(*input_gain),
                    input_gain_source.name(),
                    g6(design.gain[0]),
                    g6(design.gain[1]),
                    g6(design.gain[2])
                ),
            },
        );
        let width = lines
            .iter()
            .map(|(l, _)| l.chars().count())
            .max()
            .unwrap_or(0);
        let mut text = "Observer design (docs/model.md §13)\n\n".to_string();
        for (label, value) in &lines {
            text.push_str(&format!("  {label:<width$}  {value}\n"));
        }
        if !d.warnings.is_empty() {
            text.push('\n');
            for w in &d.warnings {
                text.push_str(&format!("warning: {w}\n"));
            }
        }
        text
    }
}

/// The warning of a w_o T above [`INACCURATE_BANDWIDTH_PERIOD`].
pub(crate) fn inaccurate_bandwidth(w_o: f64, period_s: f64) -> String {
    format!(
        "observer.bandwidth_rad_per_s = {} rad/s has w_o T = {} > 0.2: forward Euler is inaccurate there (the design rule keeps w_o T <= 0.1)",
        crate::format::Num(w_o),
        g6(w_o * period_s)
    )
}
