//! What the reproduction keeps of one run ([`RunRecord`]: the metrics of docs/model.md §9 and a
//! few numbers the paper's claims need, [`RunExtras`]) and of one AMFC design ([`DesignRecord`]).
//! All of them serialise (serde) with the metric names of [`Metrics::NAMES`]; a metric that does
//! not exist is `None` (JSON null).

use serde::Serialize;

use amfc_core::design::AmfcDesign;
use amfc_core::metrics::Metrics;
use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::Result;

/// Numbers of a run beyond the metrics, which the paper's claims are about. Windows are by
/// sample index, as in docs/model.md §9 (the last 50 ms are k >= N - round(0.050/dt)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunExtras {
    /// Smallest v over the last 50 ms (m/s).
    pub v_min_last_50ms_m_per_s: f64,
    /// Largest v over the last 50 ms (m/s).
    pub v_max_last_50ms_m_per_s: f64,
    /// Mean v over the last 20 ms (m/s), the steady state of the ss error.
    pub v_mean_last_20ms_m_per_s: f64,
    /// Largest |v_m - v| over the run (m/s): how far the run lags the model.
    pub max_model_error_m_per_s: f64,
    /// Largest |i| over the run (mA); None for the model's own run.
    pub peak_current_ma: Option<f64>,
    /// Time of the first sample at the current limit (ms); None if the current never saturates.
    pub saturation_first_ms: Option<f64>,
    /// Time of the last sample at the current limit (ms).
    pub saturation_last_ms: Option<f64>,
    /// Samples at the current limit times dt (ms).
    pub saturated_time_ms: Option<f64>,
    /// Share of consecutive sample pairs over the last 50 ms whose currents have opposite signs:
    /// about 1 for a period-2 chatter, about 0 for a smooth current.
    pub current_sign_change_fraction_last_50ms: Option<f64>,
    /// The period (in samples, 2 to 16) with which the current repeats exactly over the last
    /// 50 ms while changing sign: a chatter between the limits. None for any other current.
    pub chatter_period_samples: Option<usize>,
    /// Frequency of the steady oscillation of v over the last 100 ms (Hz), from its upward
    /// crossings of the window's mean; None when v varies by less than 0.01 % of r there.
    pub oscillation_hz: Option<f64>,
    /// Largest |F_l| over the run (N).
    pub peak_load_force_n: f64,
}

impl RunExtras {
    /// The extras of a recorded run: samples k = 0..=N at spacing `dt_s`, reference `r_m_per_s`,
    /// current limit `current_limit_ma` (None for the model's run). None for an empty series.
    pub fn from_samples(
        samples: &[Sample],
        dt_s: f64,
        r_m_per_s: f64,
        current_limit_ma: Option<f64>,
    ) -> Option<Self> {
        let n = samples.len().checked_sub(1)?;
        let start = |seconds: f64| n.saturating_sub((seconds / dt_s).round() as usize);
        let last_50 = &samples[start(0.050)..];
        let last_20 = &samples[start(0.020)..];
        let last_100 = &samples[start(0.100)..];
        let (v_min, v_max) = last_50
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, s| {
                (a.0.min(s.v_m_per_s), a.1.max(s.v_m_per_s))
            });
        let v_mean = last_20.iter().map(|s| s.v_m_per_s).sum::<f64>() / last_20.len() as f64;
        let max_model_error = samples
            .iter()
            .map(|s| (s.v_model_m_per_s - s.v_m_per_s).abs())
            .fold(0.0, f64::max);
        let peak_load = samples.iter().map(|s| s.f_load_n.abs()).fold(0.0, f64::max);
        let (peak_current, sat_first, sat_last, sat_time, flips, period) = match current_limit_ma {
            None => (None, None, None, None, None, None),
            Some(limit) => {
                let at_limit = |s: &Sample| s.i_ma.abs() >= limit - 1e-9;
                let peak = samples.iter().map(|s| s.i_ma.abs()).fold(0.0, f64::max);
                let first = samples.iter().find(|s| at_limit(s)).map(|s| s.t_s * 1e3);
                let last = samples
                    .iter()
                    .rev()
                    .find(|s| at_limit(s))
                    .map(|s| s.t_s * 1e3);
                let count = samples.iter().filter(|s| at_limit(s)).count();
                let pairs = last_50.len().saturating_sub(1).max(1);
                let changes = last_50
                    .windows(2)
                    .filter(|w| w[0].i_ma * w[1].i_ma < 0.0)
                    .count();
                (
                    Some(peak),
                    first,
                    last,
                    Some(count as f64 * dt_s * 1e3),
                    Some(changes as f64 / pairs as f64),
                    chatter_period(last_50, limit),
                )
            }
        };
        Some(RunExtras {
            v_min_last_50ms_m_per_s: v_min,
            v_max_last_50ms_m_per_s: v_max,
            v_mean_last_20ms_m_per_s: v_mean,
            max_model_error_m_per_s: max_model_error,
            peak_current_ma: peak_current,
            saturation_first_ms: sat_first,
            saturation_last_ms: sat_last,
            saturated_time_ms: sat_time,
            current_sign_change_fraction_last_50ms: flips,
            chatter_period_samples: period,
            oscillation_hz: oscillation_hz(last_100, r_m_per_s),
            peak_load_force_n: peak_load,
        })
    }
}

/// The smallest period p in 2..=16 samples with i_k = i_{k+p} (to 1e-9 of the limit) over the
/// whole window, when the current also changes sign there.
fn chatter_period(window: &[Sample], limit: f64) -> Option<usize> {
    if !window.windows(2).any(|w| w[0].i_ma * w[1].i_ma < 0.0) {
        return None;
    }
    (2..=16).find(|&p| {
        window.len() > 2 * p
            && window
                .iter()
                .zip(&window[p..])
                .all(|(a, b)| (a.i_ma - b.i_ma).abs() <= 1e-9 * limit)
    })
}

/// Frequency (Hz) of the oscillation of v in `window`, from the times of its upward crossings of
/// the window's mean (linearly interpolated between samples): (crossings - 1) / (last - first).
/// None with fewer than 2 crossings, or when v varies by less than 1e-4 |r| over the window.
pub fn oscillation_hz(window: &[Sample], r_m_per_s: f64) -> Option<f64> {
    if window.len() < 3 {
        return None;
    }
    let (lo, hi) = window
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, s| {
            (a.0.min(s.v_m_per_s), a.1.max(s.v_m_per_s))
        });
    if !(hi - lo > 1e-4 * r_m_per_s.abs()) {
        return None;
    }
    let mean = window.iter().map(|s| s.v_m_per_s).sum::<f64>() / window.len() as f64;
    let crossings: Vec<f64> = window
        .windows(2)
        .filter(|w| w[0].v_m_per_s < mean && w[1].v_m_per_s >= mean)
        .map(|w| {
            let f = (mean - w[0].v_m_per_s) / (w[1].v_m_per_s - w[0].v_m_per_s);
            w[0].t_s + f * (w[1].t_s - w[0].t_s)
        })
        .collect();
    match (crossings.first(), crossings.last()) {
        (Some(first), Some(last)) if crossings.len() >= 2 && last > first => {
            Some((crossings.len() - 1) as f64 / (last - first))
        }
        _ => None,
    }
}

/// One run of the reproduction: which controller, its metrics and its extras.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRecord {
    /// The controller's name (`model`, `amfc`, `hgmfc`, `pid`).
    pub controller: String,
    /// The metrics of docs/model.md §9.
    pub metrics: Metrics,
    /// The numbers the claims need.
    pub extras: RunExtras,
}

/// Runs `kind` on `scenario`, keeping every sample, and returns the record with the samples.
pub fn record_run_with_samples(
    scenario: &Scenario,
    kind: ControllerKind,
) -> Result<(RunRecord, Vec<Sample>)> {
    let mut recorder = MemoryRecorder::new();
    let run = scenario.simulate(kind, &mut recorder)?;
    let limit = (kind != ControllerKind::Model).then_some(scenario.servo().params.current_limit_ma);
    let extras = RunExtras::from_samples(
        &recorder.samples,
        scenario.timing().dt_s,
        scenario.reference().nominal_m_per_s(),
        limit,
    )
    .ok_or_else(|| crate::Error::Observer("the run recorded no sample".into()))?;
    Ok((
        RunRecord {
            controller: kind.name().to_string(),
            metrics: run.metrics,
            extras,
        },
        recorder.samples,
    ))
}

/// Runs `kind` on `scenario` and returns its record.
pub fn record_run(scenario: &Scenario, kind: ControllerKind) -> Result<RunRecord> {
    record_run_with_samples(scenario, kind).map(|(r, _)| r)
}

/// Largest |a_k - b_k| of two series of the same length (None when the lengths differ).
pub fn max_abs_difference(a: &[f64], b: &[f64]) -> Option<f64> {
    (a.len() == b.len()).then(|| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    })
}

/// Qtilde at one Z2: its entries and eigenvalues (ascending).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QtildeRecord {
    /// Z2 = z_p / z_m.
    pub z2: f64,
    /// Qtilde = Q - (P dA + dA^T P), row by row.
    pub qtilde: [[f64; 2]; 2],
    /// Its eigenvalues, ascending.
    pub eigenvalues: [f64; 2],
    /// Both eigenvalues > 0.
    pub positive_definite: bool,
}

/// A design report in its one schema ([`AmfcDesign`]'s serialisation, flattened) and three
/// derived numbers the report uses.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignRecord {
    /// The design.
    #[serde(flatten)]
    pub design: AmfcDesign,
    /// The smallest xi_b eqn 26 can give for any flow gain or unit of u (1/s^2):
    /// w_m^2 (rho - 1) / (rho + 1), rho = K_q,max / K_q,min.
    pub xi_b_floor: f64,
    /// The p11 that q12 = 0 forces with this P's p12 and p22: K_b p12 + K_a p22.
    pub p11_for_q12_zero: f64,
    /// docs/model.md §4.3's invariant G (e1/v) = w_p^2 dt p22 / p12.
    pub invariant_g_times_error: f64,
}

impl DesignRecord {
    /// theta, or None for the relay (theta = inf).
    pub fn theta(&self) -> Option<f64> {
        finite(self.design.theta)
    }

    /// k = theta (w_m^2 - xi_b) (mA per unit f_e), or None for the relay.
    pub fn effective_gain(&self) -> Option<f64> {
        finite(self.design.effective_gain)
    }

    /// G = b k p22 dt, or None for the relay.
    pub fn fast_loop_gain(&self) -> Option<f64> {
        finite(self.design.fast_loop_gain)
    }
}

/// A 2x2 matrix as rows, `[[a11, a12], [a21, a22]]`.
pub fn matrix_rows(m: &nalgebra::Matrix2<f64>) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl From<&AmfcDesign> for DesignRecord {
    fn from(d: &AmfcDesign) -> Self {
        let k_a = d.w_m_rad_per_s * d.w_m_rad_per_s;
        let k_b = 2.0 * d.z_m * d.w_m_rad_per_s;
        let ratio = d.k_q_max / d.k_q_min;
        let (p12, p22) = (d.p[(0, 1)], d.p[(1, 1)]);
        DesignRecord {
            design: d.clone(),
            xi_b_floor: k_a * (ratio - 1.0) / (ratio + 1.0),
            p11_for_q12_zero: k_b * p12 + k_a * p22,
            invariant_g_times_error: d.w_p_rad_per_s.powi(2) * d.controller_period_s * p22 / p12,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn series(n: usize, dt: f64, v: impl Fn(f64) -> f64, i: impl Fn(usize) -> f64) -> Vec<Sample> {
        (0..=n)
            .map(|k| {
                let t = k as f64 * dt;
                Sample {
                    t_s: t,
                    r_m_per_s: 1.0,
                    v_m_per_s: v(t),
                    v_model_m_per_s: 1.0,
                    i_ma: i(k),
                    f_load_n: -2.0 * v(t),
                    ..Sample::default()
                }
            })
            .collect()
    }

    #[test]
    fn a_sine_gives_its_frequency_and_a_constant_none() {
        let s = series(
            4000,
            5e-5,
            |t| 1.0 + 0.02 * (2.0 * std::f64::consts::PI * 20.0 * t).sin(),
            |_| 1.0,
        );
        let f = oscillation_hz(&s[1000..], 1.0).unwrap();
        assert_relative_eq!(f, 20.0, max_relative = 1e-3);
        let flat = series(4000, 5e-5, |_| 1.0, |_| 1.0);
        assert_eq!(oscillation_hz(&flat[2000..], 1.0), None);
    }

    #[test]
    fn extras_find_saturation_chatter_and_extremes() {
        // Saturated from sample 100 to 300, then a period-2 chatter at +-0.5 mA.
        let s = series(
            4000,
            5e-5,
            |t| t,
            |k| {
                if (100..=300).contains(&k) {
                    15.0
                } else if k % 2 == 0 {
                    0.5
                } else {
                    -0.5
                }
            },
        );
        let e = RunExtras::from_samples(&s, 5e-5, 1.0, Some(15.0)).unwrap();
        assert_relative_eq!(e.saturation_first_ms.unwrap(), 5.0, epsilon = 1e-9);
        assert_relative_eq!(e.saturation_last_ms.unwrap(), 15.0, epsilon = 1e-9);
        assert_relative_eq!(e.saturated_time_ms.unwrap(), 201.0 * 0.05, epsilon = 1e-9);
        assert_relative_eq!(
            e.current_sign_change_fraction_last_50ms.unwrap(),
            1.0,
            epsilon = 1e-12
        );
        assert_eq!(e.chatter_period_samples, Some(2));
        assert_relative_eq!(e.peak_current_ma.unwrap(), 15.0);
        assert_relative_eq!(e.v_max_last_50ms_m_per_s, 0.2, epsilon = 1e-12);
        assert_relative_eq!(e.v_min_last_50ms_m_per_s, 0.15, epsilon = 1e-12);
        assert_relative_eq!(e.peak_load_force_n, 0.4, epsilon = 1e-12);
        assert_relative_eq!(e.max_model_error_m_per_s, 1.0, epsilon = 1e-12);
        let model = RunExtras::from_samples(&s, 5e-5, 1.0, None).unwrap();
        assert_eq!(model.peak_current_ma, None);
        assert_eq!(model.current_sign_change_fraction_last_50ms, None);
    }

    #[test]
    fn differences_need_equal_lengths() {
        assert_eq!(max_abs_difference(&[1.0, 2.0], &[1.5, 1.0]), Some(1.0));
        assert_eq!(max_abs_difference(&[1.0], &[1.0, 2.0]), None);
    }
}
