//! The steady-state Kalman gain of the `kalman` observer (docs/model.md §13): x = [v, a, f],
//!
//! ```text
//! x_(k+1) = F x_k + G u* + [0, 0, w_k],  y_k = H x_k + n_k
//! F = [[1, T, 0], [0, 1, T], [0, 0, 1]],  H = [1, 0, 0],  W = diag(0, 0, q),  R = sigma^2
//! P = dare(Fᵀ, Hᵀ, W, R)     (the a-priori covariance, scipy's solve_discrete_are(F.T, H.T, W, R))
//! K = P Hᵀ / (H P Hᵀ + R)
//! ```
//!
//! G does not enter P or K. The equation is solved in scaled coordinates x' = S x with
//! S = diag(1, T, T^2) and R = 1: F' = [[1, 1, 0], [0, 1, 1], [0, 0, 1]], W' = diag(0, 0, lambda),
//! lambda = q T^4 / sigma^2, so that its entries are of one order whatever T, q and sigma; then
//! P = sigma^2 S⁻¹ P' S⁻¹ and K = S⁻¹ K' = [k1', k2' / T, k3' / T^2]. A (q, sigma) for which
//! double precision gives no stabilizing solution (lambda underflows, or the filter's poles
//! round to 1) is an error naming both.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::dare::dare;
use crate::error::{check_positive, Error, Num, Result};

/// The steady-state Kalman filter's design: its noise model, gain and covariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KalmanDesign {
    /// q: the variance per period of f's increment ((m/s^3)^2), > 0.
    pub process_noise: f64,
    /// sigma: the measurement noise's standard deviation (m/s), > 0.
    pub measurement_noise_std_m_per_s: f64,
    /// The period T (s).
    pub period_s: f64,
    /// K = [k1, k2 (1/s), k3 (1/s^2)].
    pub gain: [f64; 3],
    /// The a-priori covariance P (rows; (m/s)^2, (m/s)(m/s^2), ...).
    pub covariance: [[f64; 3]; 3],
    /// The spectral radius of the estimation error's dynamics (I - K H) F, < 1.
    pub spectral_radius: f64,
}

/// The steady-state Kalman design for process noise `process_noise` (q, finite, > 0),
/// measurement noise `measurement_noise_std_m_per_s` (sigma, finite, > 0) at period `period_s`
/// (T, finite, > 0).
///
/// ```
/// # use amfc_core::state_observer::kalman_design;
/// # fn main() -> amfc_core::Result<()> {
/// let k = kalman_design(1e3, 7.5e-5, 5e-5)?;
/// assert!(k.spectral_radius < 1.0);
/// assert!((k.gain[0] - 0.1842).abs() < 1e-4);
/// # Ok(())
/// # }
/// ```
pub fn kalman_design(
    process_noise: f64,
    measurement_noise_std_m_per_s: f64,
    period_s: f64,
) -> Result<KalmanDesign> {
    let q = check_positive("observer.process_noise", process_noise)?;
    let sigma = check_positive(
        "observer.measurement_noise_std_m_per_s",
        measurement_noise_std_m_per_s,
    )?;
    let t = check_positive("simulation.controller_period_s", period_s)?;
    let failed = |why: String| {
        Error::Culprit {
        field: "observer.process_noise".into(),
        value: q,
        message: format!(
            "with observer.measurement_noise_std_m_per_s = {} and T = {} s gives no steady-state Kalman filter: {why}; try a q nearer sigma^2 / T^4 = {} (m/s^3)^2",
            Num(sigma),
            Num(t),
            Num(sigma * sigma / (t * t * t * t))
        ),
    }
    };
    let lambda = q * t * t * t * t / (sigma * sigma);
    if !(lambda.is_finite() && lambda > 0.0) {
        return Err(failed(format!(
            "q T^4 / sigma^2 = {} is out of double precision's range",
            Num(lambda)
        )));
    }
    let f_scaled = DMatrix::from_row_slice(3, 3, &[1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0]);
    let h_t = DMatrix::from_column_slice(3, 1, &[1.0, 0.0, 0.0]);
    let w = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&[0.0, 0.0, lambda]));
    let r = DMatrix::from_element(1, 1, 1.0);
    let p_scaled = dare(&f_scaled.transpose(), &h_t, &w, &r).map_err(|e| failed(e.to_string()))?;
    let innovation = p_scaled[(0, 0)] + 1.0;
    let k_scaled = [
        p_scaled[(0, 0)] / innovation,
        p_scaled[(1, 0)] / innovation,
        p_scaled[(2, 0)] / innovation,
    ];
    let scale = [1.0, t, t * t];
    let gain = [k_scaled[0], k_scaled[1] / t, k_scaled[2] / (t * t)];
    let mut covariance = [[0.0; 3]; 3];
    for (i, row) in covariance.iter_mut().enumerate() {
        for (j, c) in row.iter_mut().enumerate() {
            *c = sigma * sigma * p_scaled[(i, j)] / (scale[i] * scale[j]);
        }
    }
    // The estimation error's dynamics (I - K H) F, in the scaled coordinates (same spectrum).
    let k_col = DMatrix::from_column_slice(3, 1, &k_scaled);
    let error_dynamics = (DMatrix::identity(3, 3) - &k_col * h_t.transpose()) * &f_scaled;
    let radius = error_dynamics
        .complex_eigenvalues()
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max);
    if !(radius < 1.0
        && gain
            .iter()
            .chain(covariance.iter().flatten())
            .all(|x| x.is_finite()))
    {
        return Err(failed(format!(
            "the estimation error's dynamics have spectral radius {} (must be < 1)",
            Num(radius)
        )));
    }
    Ok(KalmanDesign {
        process_noise: q,
        measurement_noise_std_m_per_s: sigma,
        period_s: t,
        gain,
        covariance,
        spectral_radius: radius,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The a-priori covariance recursion of the filter in the unscaled coordinates, run to a
    /// fixed point: P <- F (P - P Hᵀ (H P Hᵀ + R)⁻¹ H P) Fᵀ + W (independent of the doubling
    /// and of the scaling).
    fn recursion_gain(q: f64, sigma: f64, t: f64) -> [f64; 3] {
        let f = [[1.0, t, 0.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]];
        let mut p = [[0.0f64; 3]; 3];
        p[2][2] = q;
        for _ in 0..2_000_000 {
            let s = p[0][0] + sigma * sigma;
            let mut c = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    c[i][j] = p[i][j] - p[i][0] * p[0][j] / s;
                }
            }
            let mut fc = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    fc[i][j] = (0..3).map(|l| f[i][l] * c[l][j]).sum();
                }
            }
            let mut next = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    next[i][j] = (0..3).map(|l| fc[i][l] * f[j][l]).sum();
                }
            }
            next[2][2] += q;
            let change: f64 = (0..9)
                .map(|n| (next[n / 3][n % 3] - p[n / 3][n % 3]).abs())
                .sum();
            let size: f64 = (0..9).map(|n| next[n / 3][n % 3].abs()).sum();
            p = next;
            if change <= 1e-15 * size {
                break;
            }
        }
        let s = p[0][0] + sigma * sigma;
        [p[0][0] / s, p[1][0] / s, p[2][0] / s]
    }

    #[test]
    fn the_gain_is_the_fixed_point_of_the_covariance_recursion() {
        // A fast filter (the recursion converges in a few thousand steps): T = 1 ms.
        for (q, sigma, t) in [(1e6, 1e-4, 1e-3), (1e9, 1e-3, 1e-3), (5e4, 1e-5, 1e-3)] {
            let k = kalman_design(q, sigma, t).unwrap();
            let slow = recursion_gain(q, sigma, t);
            for (i, (got, want)) in k.gain.iter().zip(&slow).enumerate() {
                assert!(
                    (got - want).abs() <= 1e-8 * want.abs(),
                    "q {q}, sigma {sigma}: k{} = {got} vs {want}",
                    i + 1,
                );
            }
            assert!(k.spectral_radius < 1.0);
            // P is the a-priori covariance: K = P Hᵀ / (H P Hᵀ + R).
            let s = k.covariance[0][0] + sigma * sigma;
            assert!((k.gain[1] - k.covariance[1][0] / s).abs() <= 1e-12 * k.gain[1].abs());
        }
    }

    #[test]
    fn a_q_that_gives_no_filter_is_named_with_sigma() {
        let e = kalman_design(1e-300, 7.5e-5, 5e-5).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("observer.process_noise = 1e-300 with observer.measurement_noise_std_m_per_s = 7.5e-5 and T = 5e-5 s gives no steady-state Kalman filter: "),
            "{text}"
        );
        assert!(!text.contains("NaN"), "{text}");
        assert_eq!(
            kalman_design(-1.0, 1e-4, 5e-5).unwrap_err().to_string(),
            "observer.process_noise must be finite and > 0 (got -1)"
        );
        assert_eq!(
            kalman_design(1.0, 0.0, 5e-5).unwrap_err().to_string(),
            "observer.measurement_noise_std_m_per_s must be finite and > 0 (got 0)"
        );
    }
}
