//! The design rule for the observer's bandwidth w_o (docs/model.md §13): [`bandwidth_window`]
//! and the linear ESO's acceleration noise ([`acceleration_noise_std_m_per_s2`], and
//! [`acceleration_noise_std_exact_m_per_s2`], its exact discrete value).
//!
//! ```text
//! lower  3 w_m                                  (the observer well faster than the model)
//! upper  the smallest of
//!        sampling  0.1 / T                      (forward Euler accurate: w_o T <= 0.1)
//!        delay     0.1 / (D T)                  (D > 0: the prediction over the delay)
//!        noise     ((rho w_m |r| / sigma)^2 / (1.75 T))^(1/3),  rho = 0.02
//!                                               (sigma > 0: acceleration noise <= rho w_m |r|)
//! w_o    the upper end when the window is not empty, else the lower end (with a warning
//!        naming the bound that closed it)
//! acceleration noise of the linear ESO  sigma sqrt(1.75 T w_o^3)
//!        exactly  sigma sqrt(T w_o^3 2 (x^2 - 10 x + 28) / (2 - x)^5),  x = w_o T
//! ```
//!
//! sigma is the velocity noise's standard deviation, with the quantisation counted as
//! uniform noise: sqrt(std^2 + res^2 / 12).

use serde::Serialize;

use crate::format::Num;

/// The window's lower end as a multiple of the model's w_m.
pub const LOWER_FACTOR: f64 = 3.0;
/// The sampling bound: w_o T at most this.
pub const SAMPLING_FACTOR: f64 = 0.1;
/// The delay bound: w_o D T at most this.
pub const DELAY_FACTOR: f64 = 0.1;
/// rho: the acceleration noise allowed, as a fraction of w_m |r| (the scale of the model's
/// acceleration after a step of r).
pub const NOISE_FRACTION: f64 = 0.02;
/// The small-w_o T limit of var(a_hat) / (sigma^2 T w_o^3) for the linear ESO on white
/// measurement noise: 7/4 (docs/model.md §13).
pub const NOISE_CONSTANT: f64 = 1.75;

/// One of the window's upper bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum UpperBound {
    /// 0.1 / T.
    Sampling,
    /// 0.1 / (D T).
    Delay,
    /// ((rho w_m |r| / sigma)^2 / (1.75 T))^(1/3).
    Noise,
}

impl UpperBound {
    /// `sampling`, `delay` or `noise`.
    pub fn name(&self) -> &'static str {
        match self {
            UpperBound::Sampling => "sampling",
            UpperBound::Delay => "delay",
            UpperBound::Noise => "noise",
        }
    }
}

/// The window for w_o and the choice the rule makes in it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BandwidthWindow {
    /// 3 w_m (rad/s).
    pub lower_rad_per_s: f64,
    /// 0.1 / T (rad/s).
    pub sampling_rad_per_s: f64,
    /// 0.1 / (D T) (rad/s); None without a delay.
    pub delay_rad_per_s: Option<f64>,
    /// The noise bound (rad/s); None without noise (sigma = 0).
    pub noise_rad_per_s: Option<f64>,
    /// The smallest of the upper bounds (rad/s).
    pub upper_rad_per_s: f64,
    /// Which bound that is.
    pub upper_bound: UpperBound,
    /// True when the upper end is below the lower end.
    pub empty: bool,
    /// The chosen w_o (rad/s): the upper end, or the lower end of an empty window.
    pub bandwidth_rad_per_s: f64,
}

impl BandwidthWindow {
    /// The warning of an empty window, naming the bound that closed it; None otherwise.
    pub fn warning(&self) -> Option<String> {
        self.empty.then(|| {
            format!(
                "the window for the observer bandwidth is empty: its {} bound {} rad/s is below 3 w_m = {} rad/s; w_o = {} rad/s (the lower end) will pass more noise or act later than the rule allows",
                self.upper_bound.name(),
                Num(self.upper_rad_per_s),
                Num(self.lower_rad_per_s),
                Num(self.bandwidth_rad_per_s)
            )
        })
    }
}

/// The design rule's window for a model of natural frequency `w_m_rad_per_s`, a controller
/// period `period_s` (T), a delay of `delay_periods` (D), a velocity noise of standard
/// deviation `sigma_m_per_s` (0: none) and a command of nominal value `r_m_per_s`.
///
/// ```
/// # use amfc_core::state_observer::{bandwidth_window, UpperBound};
/// // Fig. 4(a) at T = 50 us with 0.5 % of r of noise: the noise bound closes the window.
/// let w = bandwidth_window(165.44, 5e-5, 0, 0.005 * 0.015, 0.015);
/// assert!((w.lower_rad_per_s - 496.32).abs() < 1e-9);
/// assert_eq!(w.upper_bound, UpperBound::Noise);
/// assert!((w.bandwidth_rad_per_s - 1710.53).abs() < 0.01);
/// ```
pub fn bandwidth_window(
    w_m_rad_per_s: f64,
    period_s: f64,
    delay_periods: usize,
    sigma_m_per_s: f64,
    r_m_per_s: f64,
) -> BandwidthWindow {
    let lower = LOWER_FACTOR * w_m_rad_per_s;
    let sampling = SAMPLING_FACTOR / period_s;
    let delay = (delay_periods > 0).then(|| DELAY_FACTOR / (delay_periods as f64 * period_s));
    let noise = (sigma_m_per_s > 0.0).then(|| {
        let ratio = NOISE_FRACTION * w_m_rad_per_s * r_m_per_s.abs() / sigma_m_per_s;
        (ratio * ratio / (NOISE_CONSTANT * period_s)).cbrt()
    });
    let mut upper = (sampling, UpperBound::Sampling);
    for (bound, which) in [(delay, UpperBound::Delay), (noise, UpperBound::Noise)] {
        if let Some(b) = bound {
            if b < upper.0 {
                upper = (b, which);
            }
        }
    }
    let empty = upper.0 < lower;
    BandwidthWindow {
        lower_rad_per_s: lower,
        sampling_rad_per_s: sampling,
        delay_rad_per_s: delay,
        noise_rad_per_s: noise,
        upper_rad_per_s: upper.0,
        upper_bound: upper.1,
        empty,
        bandwidth_rad_per_s: if empty { lower } else { upper.0 },
    }
}

/// The linear ESO's acceleration noise sigma sqrt(1.75 T w_o^3) (m/s^2) for white velocity
/// noise of standard deviation `sigma_m_per_s`: the small-w_o T limit of
/// [`acceleration_noise_std_exact_m_per_s2`].
pub fn acceleration_noise_std_m_per_s2(
    sigma_m_per_s: f64,
    period_s: f64,
    bandwidth_rad_per_s: f64,
) -> f64 {
    let w = bandwidth_rad_per_s;
    sigma_m_per_s * (NOISE_CONSTANT * period_s * w * w * w).sqrt()
}

/// The exact standard deviation of the linear ESO's a_hat = z2 (m/s^2) on white velocity noise
/// of standard deviation `sigma_m_per_s`, in steady state: the discrete Lyapunov equation
/// Sigma = Phi Sigma Phiᵀ + T^2 sigma^2 L Lᵀ, Phi = I + T (A - L C), solved in closed form
/// (docs/model.md §13), sigma sqrt(T w_o^3 2 (x^2 - 10 x + 28) / (2 - x)^5) with x = w_o T;
/// NaN for x outside (0, 2), where the error dynamics are not stable.
pub fn acceleration_noise_std_exact_m_per_s2(
    sigma_m_per_s: f64,
    period_s: f64,
    bandwidth_rad_per_s: f64,
) -> f64 {
    let w = bandwidth_rad_per_s;
    let x = w * period_s;
    if !(x > 0.0 && x < 2.0) {
        return f64::NAN;
    }
    let ratio = 2.0 * (x * x - 10.0 * x + 28.0) / (2.0 - x).powi(5);
    sigma_m_per_s * (period_s * w * w * w * ratio).sqrt()
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // the bounds are the same arithmetic, compared exactly
mod tests {
    use super::*;

    #[test]
    fn fig4a_at_50_us_with_half_a_percent_of_noise_by_hand() {
        // w_m = 165.44 rad/s, r = 0.015 m/s, sigma = 0.005 r = 7.5e-5 m/s, T = 5e-5 s, D = 0.
        let w = bandwidth_window(165.44, 5e-5, 0, 7.5e-5, 0.015);
        assert_eq!(w.lower_rad_per_s, 3.0 * 165.44);
        assert_eq!(w.sampling_rad_per_s, 0.1 / 5e-5);
        assert_eq!(w.delay_rad_per_s, None);
        // rho w_m r / sigma = 0.02 * 165.44 * 0.015 / 7.5e-5 = 661.76;
        // 661.76^2 / (1.75 * 5e-5) = 437926.2976 / 8.75e-5 = 5.00487197257e9, whose cube root
        // is 1710.53116344 (1710.53116344^3 = 5.00487197e9).
        let noise = w.noise_rad_per_s.unwrap();
        assert!((noise - 1_710.531_163_443).abs() < 1e-6, "{noise}");
        assert_eq!(w.upper_bound, UpperBound::Noise);
        assert!(!w.empty);
        assert_eq!(w.bandwidth_rad_per_s, noise);
        assert!(w.warning().is_none());
        // The acceleration noise the rule allows is rho w_m r at the noise bound.
        let a = acceleration_noise_std_m_per_s2(7.5e-5, 5e-5, noise);
        assert!((a - 0.02 * 165.44 * 0.015).abs() < 1e-12, "{a}");
    }

    #[test]
    fn the_delay_and_sampling_bounds_and_an_empty_window() {
        // Noise-free: the sampling bound, 2000 rad/s.
        let w = bandwidth_window(165.44, 5e-5, 0, 0.0, 0.015);
        assert_eq!(w.noise_rad_per_s, None);
        assert_eq!(
            (w.upper_bound, w.bandwidth_rad_per_s),
            (UpperBound::Sampling, 2000.0)
        );
        // Five periods of delay: 0.1 / (5 * 5e-5) = 400 rad/s, below 3 w_m = 496.32: empty.
        let w = bandwidth_window(165.44, 5e-5, 5, 7.5e-5, 0.015);
        assert_eq!(w.delay_rad_per_s, Some(0.1 / (5.0 * 5e-5)));
        assert_eq!(w.upper_bound, UpperBound::Delay);
        assert!(w.empty);
        assert_eq!(w.bandwidth_rad_per_s, w.lower_rad_per_s);
        let text = w.warning().unwrap();
        assert!(
            text.starts_with("the window for the observer bandwidth is empty: its delay bound 400 rad/s is below 3 w_m = 496.32 rad/s; w_o = 496.32 rad/s"),
            "{text}"
        );
        // One period: 2000 rad/s, the same as the sampling bound: sampling is kept (ties go
        // to the first).
        let w = bandwidth_window(165.44, 5e-5, 1, 0.0, 0.015);
        assert_eq!(w.upper_bound, UpperBound::Sampling);
        // 2 % of r of noise: (0.02 * 165.44 * 0.015 / 3e-4)^2 / 8.75e-5 = 165.44^2 / 8.75e-5
        // = 3.12804498e8, whose cube root is 678.824742.
        let w = bandwidth_window(165.44, 5e-5, 0, 0.02 * 0.015, 0.015);
        assert!(
            (w.bandwidth_rad_per_s - 678.824_742).abs() < 1e-5,
            "{}",
            w.bandwidth_rad_per_s
        );
        // A negative command is the same as a positive one.
        assert_eq!(
            bandwidth_window(165.44, 5e-5, 0, 1e-4, -0.015),
            bandwidth_window(165.44, 5e-5, 0, 1e-4, 0.015)
        );
    }

    #[test]
    fn the_exact_noise_tends_to_the_formula_at_small_w_o_t() {
        for (x, ratio) in [(0.01, 1.7880117707590504), (0.1, 2.1816575185402525)] {
            let t = 5e-5;
            let w = x / t;
            let exact = acceleration_noise_std_exact_m_per_s2(1.0, t, w);
            let formula = acceleration_noise_std_m_per_s2(1.0, t, w);
            assert!((exact * exact / (t * w * w * w) - ratio).abs() < 1e-12);
            assert!((formula * formula / (t * w * w * w) - 1.75).abs() < 1e-12);
        }
        let tiny = acceleration_noise_std_exact_m_per_s2(1.0, 1e-9, 1e3);
        let formula = acceleration_noise_std_m_per_s2(1.0, 1e-9, 1e3);
        assert!((tiny / formula - 1.0).abs() < 1e-5);
        assert!(acceleration_noise_std_exact_m_per_s2(1.0, 5e-5, 4e4).is_nan());
    }
}
