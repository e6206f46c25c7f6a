//! The metrics of a run exactly as docs/model.md §9 defines them, computed online by
//! [`MetricsObserver`] (constant memory, so a run of any length can be scored while it streams).
//!
//! Samples are k = 0..=N at t_k = k dt, the step-response metrics on y = v / r (r the nominal
//! reference):
//! - ss error % = (r - mean v over k >= N - round(0.020/dt)) / r * 100
//! - rise (ms) = t(first y >= 0.9) - t(first y >= 0.1); None if y never reaches 0.9
//! - overshoot % = max(max y - 1, 0) * 100
//! - settling (ms, 2 %) = t_k - t_0 for the smallest k with |y_j - 1| <= 0.02 for all j >= k, t_0
//!   the step's time (0 for a ramp); None if the last sample is outside
//! - ISE = sum (r - v)^2 dt over all N + 1 samples (a rectangle sum); ISE model likewise with v_m - v; IAE = sum |r - v| dt
//! - saturated fraction = share of samples with |u_k| >= u_max - 1e-9
//! - ripple % = (max y - min y over k >= N - round(0.050/dt)) * 100
//! - rms and max |r - v| over the samples with t_k >= T/2 (T = N dt)
//! - for a sine of frequency f: gain (dB) and phase (deg) of v relative to r at f, from their
//!   projections on sin(2 pi f t) and cos(2 pi f t) over the last floor(f T / 2) whole periods
//!   (ending at T), by the trapezoidal rule (the window's start interpolated between samples)
//!
//! Metrics that need y are None when r = 0. The four step-response metrics (ss error, rise,
//! overshoot, settling) are None for a sine or a table command ([`ReferenceKind`]); gain and
//! phase exist only for a sine with at least one whole period in the window.

use amfc_control::Real64;

use crate::error::Result;
use crate::observe::{Observer, RunMeta, Sample};
use crate::reference::ReferenceKind;

/// The metrics of one run. `None` is a metric that does not exist (JSON null). Serialises with
/// the field names, which are [`Metrics::NAMES`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// v at the last sample (m/s).
    pub final_velocity_m_per_s: f64,
    /// Steady-state error over the last 20 ms (% of r); None for a sine or a table command.
    pub ss_error_pct: Option<f64>,
    /// 10-90 % rise time (ms); None for a sine or a table command.
    pub rise_time_ms: Option<f64>,
    /// Overshoot (% of r); None for a sine or a table command.
    pub overshoot_pct: Option<f64>,
    /// 2 % settling time (ms); None for a sine or a table command.
    pub settling_time_ms: Option<f64>,
    /// ISE of r - v ((m/s)^2 s).
    pub ise: f64,
    /// ISE of v_m - v ((m/s)^2 s); None for the model's own run.
    pub ise_model: Option<f64>,
    /// IAE of r - v (m).
    pub iae: f64,
    /// Fraction of samples at the current limit; None for the model's own run.
    pub saturated_fraction: Option<f64>,
    /// Peak-to-peak y over the last 50 ms (% of r); None for the model's own run.
    pub ripple_pct: Option<f64>,
    /// Root mean square of r - v over the samples with t >= T/2 (m/s).
    pub rms_error_m_per_s: f64,
    /// Largest |r - v| over the samples with t >= T/2 (m/s).
    pub max_abs_error_m_per_s: f64,
    /// Gain of v relative to r at a sine command's frequency (dB); None for other commands or
    /// when not one whole period fits in the last half of the run.
    pub gain_db: Option<f64>,
    /// Phase of v relative to r at a sine command's frequency (deg, in (-180, 180], negative
    /// for a lag); None where [`Metrics::gain_db`] is.
    pub phase_deg: Option<f64>,
}

impl Metrics {
    /// The metric names, as JSON keys and CSV columns. The first ten are those of the first
    /// releases, in their order; the others follow.
    pub const NAMES: [&'static str; 14] = [
        "final_velocity_m_per_s",
        "ss_error_pct",
        "rise_time_ms",
        "overshoot_pct",
        "settling_time_ms",
        "ise",
        "ise_model",
        "iae",
        "saturated_fraction",
        "ripple_pct",
        "rms_error_m_per_s",
        "max_abs_error_m_per_s",
        "gain_db",
        "phase_deg",
    ];

    /// The metrics a sweep keeps when its file names none: the first ten of
    /// [`Metrics::NAMES`], so a sweep's CSV keeps its columns; the others are kept when named.
    pub const SWEEP_DEFAULT: &'static [&'static str] = Metrics::NAMES.split_at(10).0;

    /// True when the metric `name` can exist for a command of `kind` (docs/scenario.md, "Which
    /// metric applies to which command"): the step-response metrics (steady-state error, rise,
    /// overshoot, settling) for a step or a ramp, gain and phase for a sine of nonzero
    /// amplitude and frequency, the others for every command. What `amfc run`'s table shows.
    pub fn applies(name: &str, kind: ReferenceKind) -> bool {
        match name {
            "ss_error_pct" | "rise_time_ms" | "overshoot_pct" | "settling_time_ms" => {
                kind.has_step_response()
            }
            "gain_db" | "phase_deg" => {
                matches!(kind, ReferenceKind::Sine { frequency_hz } if frequency_hz > 0.0)
            }
            _ => Self::NAMES.contains(&name),
        }
    }

    /// The values in [`Metrics::NAMES`] order.
    pub fn values(&self) -> [Option<f64>; 14] {
        [
            Some(self.final_velocity_m_per_s),
            self.ss_error_pct,
            self.rise_time_ms,
            self.overshoot_pct,
            self.settling_time_ms,
            Some(self.ise),
            self.ise_model,
            Some(self.iae),
            self.saturated_fraction,
            self.ripple_pct,
            Some(self.rms_error_m_per_s),
            Some(self.max_abs_error_m_per_s),
            self.gain_db,
            self.phase_deg,
        ]
    }

    /// One metric by name.
    pub fn get(&self, name: &str) -> Option<Option<f64>> {
        let i = Self::NAMES.iter().position(|n| *n == name)?;
        Some(self.values()[i])
    }

    /// Metrics of a recorded series (the same numbers as streaming it through
    /// [`MetricsObserver`]), for a command of kind `reference_kind`.
    pub fn from_samples(
        samples: &[Sample],
        dt_s: f64,
        reference_m_per_s: f64,
        reference_kind: ReferenceKind,
        current_limit_ma: Option<f64>,
    ) -> Option<Self> {
        let n = samples.len().checked_sub(1)?;
        let mut m = MetricsObserver::new();
        m.on_start(&RunMeta {
            n_steps: n,
            dt_s,
            reference_m_per_s,
            reference_kind,
            current_limit_ma,
            samples_expected: n + 1,
        })
        .ok()?;
        for (k, s) in samples.iter().enumerate() {
            m.on_sample(k, s).ok()?;
        }
        m.metrics()
    }
}

/// The window of a sine's gain and phase: the last `periods` whole periods of frequency f,
/// [t_w, T], summed by the trapezoidal rule on the samples, the piece from t_w to the first
/// sample in the window, k0, by the trapezoid of its ends with x(t_w) interpolated linearly
/// between k0 - 1 and k0 (so the window's start between two samples costs no accuracy).
#[derive(Debug, Clone, Copy, Default)]
struct SineWindow<T> {
    /// 2 pi f (rad/s).
    omega: f64,
    /// The first sample with a weight: k0 - 1 when t_w falls between two samples, else k0.
    k_start: usize,
    /// The weights (s) of samples `k_start` and `k_start + 1`; the samples after them weigh dt,
    /// the last dt / 2.
    start_weights_s: [f64; 2],
    /// Projections of v and r on sin and cos: [v sin, v cos, r sin, r cos].
    sums: [T; 4],
}

impl SineWindow<f64> {
    /// The window of a command of kind `kind` over `n_steps` steps of `dt_s`: None but for a
    /// sine with at least one whole period in the last half.
    fn of(kind: ReferenceKind, n_steps: usize, dt_s: f64) -> Option<Self> {
        let (n, dt) = (n_steps, dt_s);
        match kind {
            ReferenceKind::Sine { frequency_hz } if frequency_hz > 0.0 => {
                let duration = n as f64 * dt;
                let periods = (frequency_hz * duration / 2.0).floor();
                let t_w = duration - periods / frequency_hz;
                // The first sample at or after t_w, and how far after it is.
                let k0 = ((t_w / dt) * (1.0 - 1e-12)).ceil().max(0.0) as usize;
                let delta = (k0 as f64 * dt - t_w).clamp(0.0, dt);
                (periods >= 1.0 && k0 + 1 < n).then(|| {
                    let (k_start, start_weights_s) = if delta > 0.0 && k0 >= 1 {
                        // ∫ from t_w to t_k0 of x, with x(t_w) interpolated from k0 - 1 and k0.
                        let back = delta * delta / (2.0 * dt);
                        (k0 - 1, [back, 0.5 * dt + delta - back])
                    } else {
                        (k0, [0.5 * dt, dt])
                    };
                    SineWindow {
                        omega: 2.0 * std::f64::consts::PI * frequency_hz,
                        k_start,
                        start_weights_s,
                        sums: [0.0; 4],
                    }
                })
            }
            _ => None,
        }
    }
}

/// Scores a run as it streams by: a [`MetricsAccumulator`] of one `f64` run.
#[derive(Debug, Clone, Default)]
pub struct MetricsObserver {
    meta: Option<RunMeta>,
    acc: MetricsAccumulator<f64>,
}

impl MetricsObserver {
    /// A fresh scorer.
    pub fn new() -> Self {
        Self::default()
    }

    /// The metrics, once the run has finished (None before any sample).
    pub fn metrics(&self) -> Option<Metrics> {
        let meta = self.meta?;
        self.acc
            .metrics(meta.reference_m_per_s, meta.reference_kind)
    }
}

impl Observer for MetricsObserver {
    fn on_start(&mut self, meta: &RunMeta) -> Result<()> {
        self.meta = Some(*meta);
        self.acc = MetricsAccumulator::new(
            meta.n_steps,
            meta.dt_s,
            meta.reference_m_per_s,
            meta.reference_kind,
            meta.current_limit_ma,
        );
        Ok(())
    }

    #[inline(always)]
    fn on_sample(&mut self, k: usize, s: &Sample) -> Result<()> {
        if self.meta.is_some() {
            self.acc.add(
                k,
                s.t_s,
                s.r_m_per_s,
                s.v_m_per_s,
                s.v_model_m_per_s,
                s.i_ma,
            );
        }
        Ok(())
    }
}

/// The metrics' running sums, extremes and crossing times over [`Real`](amfc_control::Real): the one
/// implementation of the scoring, which [`MetricsObserver`] runs on one `f64` run and the lane
/// engine ([`crate::lanes`]) on N lanes at once, each lane bitwise what its own run gives. A
/// crossing time not yet seen is NaN (sample times are finite), the saturated samples are
/// counted in a float (exact below 2^53), and the branches of the definitions are selects.
#[derive(Debug, Clone, Copy, Default)]
pub struct MetricsAccumulator<T> {
    /// 1 / r, so y = v / r is a multiply per sample.
    inv_r: T,
    /// The current limit less 1e-9 (mA); None for the model's own run.
    saturation_ma: Option<T>,
    dt_s: f64,
    n_steps: usize,
    window_20ms_start: usize,
    window_50ms_start: usize,
    /// The first sample with t >= T/2.
    half_start: usize,
    count: usize,
    last_v: T,
    sum_v_20ms: T,
    n_20ms: usize,
    y_min_50ms: T,
    y_max_50ms: T,
    y_max: T,
    first_10_t: T,
    first_90_t: T,
    /// Time of the sample after the last one outside the 2 % band (NaN: not inside now).
    settle_t: T,
    ise: T,
    ise_model: T,
    iae: T,
    saturated: T,
    /// Sum of (r - v)^2 and the count over t >= T/2, and the largest |r - v| there.
    sum_e2_half: T,
    n_half: usize,
    max_abs_e_half: T,
    /// A sine command's projection window (None for other commands, or when no period fits).
    sine: Option<SineWindow<T>>,
}

impl<T: Real64> MetricsAccumulator<T> {
    /// An empty scorer of a run of `n_steps` steps of `dt_s` (samples k = 0..=N) of a command
    /// of kind `reference_kind`, normalised by the reference `reference_m_per_s` (m/s),
    /// saturating at `current_limit_ma` (mA; None for the model's own run).
    pub fn new(
        n_steps: usize,
        dt_s: f64,
        reference_m_per_s: T,
        reference_kind: ReferenceKind,
        current_limit_ma: Option<T>,
    ) -> Self {
        let window = |seconds: f64| n_steps.saturating_sub((seconds / dt_s).round() as usize);
        let zero = T::splat(0.0);
        let none = T::splat(f64::NAN);
        MetricsAccumulator {
            inv_r: T::splat(1.0) / reference_m_per_s,
            saturation_ma: current_limit_ma.map(|l| l - T::splat(1e-9)),
            dt_s,
            n_steps,
            window_20ms_start: window(0.020),
            window_50ms_start: window(0.050),
            half_start: n_steps.div_ceil(2),
            count: 0,
            last_v: zero,
            sum_v_20ms: zero,
            n_20ms: 0,
            y_min_50ms: T::splat(f64::INFINITY),
            y_max_50ms: T::splat(f64::NEG_INFINITY),
            y_max: T::splat(f64::NEG_INFINITY),
            first_10_t: none,
            first_90_t: none,
            settle_t: none,
            ise: zero,
            ise_model: zero,
            iae: zero,
            saturated: zero,
            sum_e2_half: zero,
            n_half: 0,
            max_abs_e_half: zero,
            sine: SineWindow::of(reference_kind, n_steps, dt_s).map(|w| SineWindow {
                omega: w.omega,
                k_start: w.k_start,
                start_weights_s: w.start_weights_s,
                sums: [zero; 4],
            }),
        }
    }

    /// Scores sample `k` at time `t_s`: reference `r`, velocity `v`, model velocity `v_model`
    /// (m/s) and current `i_ma` (mA).
    #[inline(always)]
    pub fn add(&mut self, k: usize, t_s: f64, r: T, v: T, v_model: T, i_ma: T) {
        let dt = T::splat(self.dt_s);
        let (zero, one) = (T::splat(0.0), T::splat(1.0));
        let t = T::splat(t_s);
        let y = v * self.inv_r;
        self.count += 1;
        self.last_v = v;
        let e = r - v;
        self.ise = self.ise + e * e * dt;
        self.iae = self.iae + e.abs() * dt;
        let em = v_model - v;
        self.ise_model = self.ise_model + em * em * dt;
        if let Some(limit) = self.saturation_ma {
            self.saturated = self.saturated + T::select(i_ma.abs().ge(limit), one, zero);
        }
        if k >= self.window_20ms_start {
            self.sum_v_20ms = self.sum_v_20ms + v;
            self.n_20ms += 1;
        }
        if k >= self.window_50ms_start {
            self.y_min_50ms = self.y_min_50ms.min(y);
            self.y_max_50ms = self.y_max_50ms.max(y);
        }
        if k >= self.half_start {
            self.sum_e2_half = self.sum_e2_half + e * e;
            self.n_half += 1;
            self.max_abs_e_half = self.max_abs_e_half.max(e.abs());
        }
        if let Some(w) = &mut self.sine {
            if k >= w.k_start {
                let weight = if k == self.n_steps {
                    0.5 * self.dt_s
                } else if k - w.k_start < 2 {
                    w.start_weights_s[k - w.k_start]
                } else {
                    self.dt_s
                };
                let (sin, cos) = (w.omega * t_s).sin_cos();
                let (weight, sin, cos) = (T::splat(weight), T::splat(sin), T::splat(cos));
                w.sums[0] = w.sums[0] + weight * v * sin;
                w.sums[1] = w.sums[1] + weight * v * cos;
                w.sums[2] = w.sums[2] + weight * r * sin;
                w.sums[3] = w.sums[3] + weight * r * cos;
            }
        }
        self.y_max = self.y_max.max(y);
        let unseen = |x: T| !x.eq(x);
        self.first_10_t = T::select(
            unseen(self.first_10_t) & y.ge(T::splat(0.1)),
            t,
            self.first_10_t,
        );
        self.first_90_t = T::select(
            unseen(self.first_90_t) & y.ge(T::splat(0.9)),
            t,
            self.first_90_t,
        );
        let in_band = (y - one).abs().le(T::splat(0.02));
        self.settle_t = T::select(
            in_band,
            T::select(unseen(self.settle_t), t, self.settle_t),
            T::splat(f64::NAN),
        );
    }

    /// Lane `i`'s scorer.
    pub fn lane(&self, i: usize) -> MetricsAccumulator<f64> {
        MetricsAccumulator {
            inv_r: self.inv_r.lane(i),
            saturation_ma: self.saturation_ma.map(|l| l.lane(i)),
            dt_s: self.dt_s,
            n_steps: self.n_steps,
            window_20ms_start: self.window_20ms_start,
            window_50ms_start: self.window_50ms_start,
            half_start: self.half_start,
            count: self.count,
            last_v: self.last_v.lane(i),
            sum_v_20ms: self.sum_v_20ms.lane(i),
            n_20ms: self.n_20ms,
            y_min_50ms: self.y_min_50ms.lane(i),
            y_max_50ms: self.y_max_50ms.lane(i),
            y_max: self.y_max.lane(i),
            first_10_t: self.first_10_t.lane(i),
            first_90_t: self.first_90_t.lane(i),
            settle_t: self.settle_t.lane(i),
            ise: self.ise.lane(i),
            ise_model: self.ise_model.lane(i),
            iae: self.iae.lane(i),
            saturated: self.saturated.lane(i),
            sum_e2_half: self.sum_e2_half.lane(i),
            n_half: self.n_half,
            max_abs_e_half: self.max_abs_e_half.lane(i),
            sine: self.sine.map(|w| SineWindow {
                omega: w.omega,
                k_start: w.k_start,
                start_weights_s: w.start_weights_s,
                sums: w.sums.map(|x| x.lane(i)),
            }),
        }
    }
}

impl MetricsAccumulator<f64> {
    /// The metrics so far (None before any sample) for the nominal reference
    /// `reference_m_per_s` (m/s) of a command of kind `reference_kind`.
    pub fn metrics(
        &self,
        reference_m_per_s: f64,
        reference_kind: ReferenceKind,
    ) -> Option<Metrics> {
        if self.count == 0 {
            return None;
        }
        let r = reference_m_per_s;
        let has_y = r != 0.0 && r.is_finite();
        let step = has_y && reference_kind.has_step_response();
        // A metric that is not a finite number does not exist (JSON null, Python None).
        let y = |x: f64| (has_y && x.is_finite()).then_some(x);
        let step_y = |x: f64| if step { y(x) } else { None };
        let seen = |t: f64| (!t.is_nan()).then_some(t);
        let is_model = self.saturation_ma.is_none();
        let mean_v = self.sum_v_20ms / self.n_20ms.max(1) as f64;
        let (gain_db, phase_deg) = self.gain_phase().unzip();
        Some(Metrics {
            final_velocity_m_per_s: self.last_v,
            ss_error_pct: step_y((r - mean_v) / r * 100.0),
            rise_time_ms: match (seen(self.first_10_t), seen(self.first_90_t)) {
                (Some(t10), Some(t90)) if step => Some((t90 - t10) * 1e3),
                _ => None,
            },
            overshoot_pct: step_y(((self.y_max - 1.0) * 100.0).max(0.0)),
            // From the step, like the rise time: a step at 0.1 s that settles at 0.1358 s
            // settles in 35.8 ms.
            settling_time_ms: if step {
                let start_s = match reference_kind {
                    ReferenceKind::Step { start_s } => start_s,
                    _ => 0.0,
                };
                seen(self.settle_t).map(|t| (t - start_s).max(0.0) * 1e3)
            } else {
                None
            },
            ise: self.ise,
            ise_model: (!is_model).then_some(self.ise_model),
            iae: self.iae,
            saturated_fraction: self
                .saturation_ma
                .map(|_| self.saturated / self.count as f64),
            ripple_pct: if is_model {
                None
            } else {
                y((self.y_max_50ms - self.y_min_50ms) * 100.0)
            },
            rms_error_m_per_s: (self.sum_e2_half / self.n_half.max(1) as f64).sqrt(),
            max_abs_error_m_per_s: self.max_abs_e_half,
            gain_db,
            phase_deg,
        })
    }

    /// (gain (dB), phase (deg)) of v relative to r over the sine window.
    fn gain_phase(&self) -> Option<(f64, f64)> {
        let w = self.sine?;
        let [vs, vc, rs, rc] = w.sums;
        // x = A sin(w t + phi) projects to (A/2) W (cos phi, sin phi) on (sin, cos).
        let r_mag = rs.hypot(rc);
        let v_mag = vs.hypot(vc);
        if !(r_mag > 0.0 && r_mag.is_finite() && v_mag.is_finite()) {
            return None;
        }
        let gain_db = 20.0 * (v_mag / r_mag).log10();
        // arg(V / R) = arg(V conj(R)).
        let re = vs * rs + vc * rc;
        let im = vc * rs - vs * rc;
        let mut phase = im.atan2(re).to_degrees();
        if phase <= -180.0 {
            phase += 360.0;
        }
        (gain_db.is_finite() && phase.is_finite()).then_some((gain_db, phase))
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn series(v: impl Fn(f64) -> f64, n: usize, dt: f64, r: f64) -> Vec<Sample> {
        (0..=n)
            .map(|k| {
                let t = k as f64 * dt;
                Sample {
                    t_s: t,
                    r_m_per_s: r,
                    v_m_per_s: v(t),
                    v_model_m_per_s: r,
                    i_ma: if k % 4 == 0 { 15.0 } else { 3.0 },
                    ..Sample::default()
                }
            })
            .collect()
    }

    #[test]
    fn first_order_response_has_the_textbook_metrics() {
        // v = r (1 - exp(-t/tau)): rise 10-90 % = tau ln 9, settling 2 % = tau ln 50, no overshoot.
        let (dt, n, r, tau) = (1e-5, 20000, 0.015, 0.01);
        let s = series(|t| r * (1.0 - (-t / tau).exp()), n, dt, r);
        let m = Metrics::from_samples(&s, dt, r, ReferenceKind::Step { start_s: 0.0 }, Some(15.0))
            .unwrap();
        assert_relative_eq!(
            m.rise_time_ms.unwrap(),
            tau * 9f64.ln() * 1e3,
            epsilon = 0.011
        );
        assert_relative_eq!(
            m.settling_time_ms.unwrap(),
            tau * 50f64.ln() * 1e3,
            epsilon = 0.011
        );
        assert_eq!(m.overshoot_pct, Some(0.0));
        // The rectangle sums of r e^{-t/tau} over k = 0..N are geometric series: ISE =
        // r^2 dt (1 - q^(N+1)) / (1 - q) with q = e^{-2 dt/tau}, IAE likewise with e^{-dt/tau}.
        // (A trapezoid sum would be smaller by r^2 dt / 2, 1e-3 relative here.)
        let geometric = |q: f64| (1.0 - q.powi(n as i32 + 1)) / (1.0 - q);
        let q2 = (-2.0 * dt / tau).exp();
        let q1 = (-dt / tau).exp();
        assert_relative_eq!(m.ise, r * r * dt * geometric(q2), max_relative = 1e-9);
        assert_relative_eq!(m.iae, r * dt * geometric(q1), max_relative = 1e-9);
        // And both approach the integrals r^2 tau / 2 and r tau.
        assert_relative_eq!(m.ise, r * r * tau / 2.0, max_relative = 2e-3);
        assert_relative_eq!(
            m.saturated_fraction.unwrap(),
            5001.0 / 20001.0,
            max_relative = 1e-12
        );
        // At t = 0.2 s, the last 20 ms window's mean error is ~ e^{-19}, negligible.
        assert!(m.ss_error_pct.unwrap().abs() < 1e-6);
        // exp(-15) over the last 50 ms.
        assert!(m.ripple_pct.unwrap() < 1e-3);
    }

    #[test]
    fn oscillation_gives_ripple_and_overshoot_and_never_settles() {
        let (dt, n, r) = (1e-4, 2000, 0.01);
        let s = series(
            |t| r * (1.0 + 0.1 * (2.0 * std::f64::consts::PI * 50.0 * t).cos()),
            n,
            dt,
            r,
        );
        let m = Metrics::from_samples(&s, dt, r, ReferenceKind::Step { start_s: 0.0 }, Some(15.0))
            .unwrap();
        assert_relative_eq!(m.ripple_pct.unwrap(), 20.0, max_relative = 1e-3);
        assert_relative_eq!(m.overshoot_pct.unwrap(), 10.0, max_relative = 1e-3);
        // The last sample is at y = 1.1, outside the band.
        assert_eq!(m.settling_time_ms, None);
        // y starts at 1.1: it is >= 0.1 and >= 0.9 on the first sample, so the rise time is 0.
        assert_eq!(m.rise_time_ms, Some(0.0));
    }

    #[test]
    fn a_response_that_never_reaches_90_percent_has_no_rise_time() {
        let s = series(|_| 0.005, 100, 1e-3, 0.01);
        let m = Metrics::from_samples(
            &s,
            1e-3,
            0.01,
            ReferenceKind::Step { start_s: 0.0 },
            Some(15.0),
        )
        .unwrap();
        assert_eq!(m.rise_time_ms, None);
        assert_relative_eq!(m.ss_error_pct.unwrap(), 50.0, max_relative = 1e-12);
    }

    /// Issue 27, item 7: the metrics `amfc run`'s table shows for a command are those that can
    /// exist for it: a metric that does not apply is None in every run of that command.
    #[test]
    fn a_metric_that_does_not_apply_never_exists() {
        use crate::observe::NoObserver;
        use crate::scenario::{ControllerKind, Override, Scenario};
        let fig4a = include_str!("../../../scenarios/fig4a.toml");
        for (reference, shown) in [
            ("reference={kind=\"step\", velocity_m_per_s=0.015}", 12),
            ("reference={kind=\"ramp\", rate_m_per_s2=1, velocity_m_per_s=0.015}", 12),
            ("reference={kind=\"sine\", offset_m_per_s=0.01, amplitude_m_per_s=0.002, frequency_hz=50}", 10),
            ("reference={kind=\"table\", times_s=[0, 0.05], values_m_per_s=[0, 0.015]}", 8),
        ] {
            let s = Scenario::parse(fig4a, "fig4a", &[Override::parse(reference).unwrap()]).unwrap();
            let kind = s.reference().kind();
            let names: Vec<&str> = Metrics::NAMES
                .iter()
                .copied()
                .filter(|n| Metrics::applies(n, kind))
                .collect();
            assert_eq!(names.len(), shown, "{reference}: {names:?}");
            for controller in [ControllerKind::Model, ControllerKind::Amfc, ControllerKind::Pid] {
                let m = s.simulate(controller, &mut NoObserver).unwrap().metrics;
                for name in Metrics::NAMES {
                    if !Metrics::applies(name, kind) {
                        assert_eq!(m.get(name), Some(None), "{reference} {controller} {name}");
                    }
                }
            }
        }
        assert!(!Metrics::applies("no_such_metric", ReferenceKind::Ramp));
    }

    #[test]
    fn serialised_names_are_the_metric_names() {
        let s = series(|_| 0.005, 100, 1e-3, 0.01);
        let m = Metrics::from_samples(
            &s,
            1e-3,
            0.01,
            ReferenceKind::Step { start_s: 0.0 },
            Some(15.0),
        )
        .unwrap();
        let table = toml::Table::try_from(m).unwrap();
        let keys: Vec<&str> = table.keys().map(String::as_str).collect();
        // rise_time_ms and settling_time_ms are None here, which TOML leaves out.
        let expect: Vec<&str> = Metrics::NAMES
            .iter()
            .copied()
            .filter(|n| m.get(n).unwrap().is_some())
            .collect();
        assert_eq!(keys, expect);
    }

    #[test]
    fn metrics_are_mirror_symmetric_in_the_reference() {
        let up = series(|t| 0.015 * (1.0 - (-t / 0.01).exp()), 4000, 5e-5, 0.015);
        let down: Vec<Sample> = up
            .iter()
            .map(|s| Sample {
                r_m_per_s: -s.r_m_per_s,
                v_m_per_s: -s.v_m_per_s,
                v_model_m_per_s: -s.v_model_m_per_s,
                i_ma: -s.i_ma,
                ..*s
            })
            .collect();
        let a = Metrics::from_samples(
            &up,
            5e-5,
            0.015,
            ReferenceKind::Step { start_s: 0.0 },
            Some(15.0),
        )
        .unwrap();
        let b = Metrics::from_samples(
            &down,
            5e-5,
            -0.015,
            ReferenceKind::Step { start_s: 0.0 },
            Some(15.0),
        )
        .unwrap();
        assert_eq!(a.rise_time_ms, b.rise_time_ms);
        assert_relative_eq!(
            a.ss_error_pct.unwrap(),
            b.ss_error_pct.unwrap(),
            epsilon = 1e-12
        );
        assert_relative_eq!(a.ise, b.ise, max_relative = 1e-14);
        assert_relative_eq!(a.final_velocity_m_per_s, -b.final_velocity_m_per_s);
    }
}
