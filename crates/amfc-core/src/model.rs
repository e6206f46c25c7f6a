//! The reference model of eqn 12, `dx_m/dt = A_m x_m + B_m r`: [`ReferenceModel`].
//!
//! x_m = [v_m, dv_m/dt] (m/s, m/s^2) follows the plant's state x_p = [v, dv/dt], so A_m has the
//! companion form `[[0, 1], [-K_a, -K_b]]`; the second-order constructor gives K_a = w_m^2,
//! K_b = 2 z_m w_m and B_m = [0, w_m^2] (unit DC gain).

use nalgebra::{DMatrix, Matrix2, Vector2};

use crate::error::{check_finite, Error, Result};
use crate::lyap::max_real_eigenvalue;

/// A Hurwitz second-order reference model in companion form: the matrices for the design, and
/// the dynamics ([`amfc_control::ReferenceModel`], the one implementation of eqn 12) for the
/// controllers and the simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceModel {
    a_m: Matrix2<f64>,
    b_m: Vector2<f64>,
    dynamics: amfc_control::ReferenceModel,
}

impl ReferenceModel {
    /// The model `s^2 + 2 z_m w_m s + w_m^2` with unit DC gain: natural frequency `w_m_rad_per_s`
    /// (rad/s, > 0; paper 165.44) and damping ratio `z_m` (> 0; paper 0.72).
    pub fn second_order(w_m_rad_per_s: f64, z_m: f64) -> Result<Self> {
        let d = amfc_control::ReferenceModel::second_order(w_m_rad_per_s, z_m)?;
        Self::new(
            Matrix2::new(0.0, 1.0, d.a21, d.a22),
            Vector2::new(0.0, d.b2),
        )
    }

    /// A general model (A_m, B_m). A_m must be in companion form (first row [0, 1], since x_m = [v_m, a_m])
    /// and Hurwitz; B_m must be [0, b] with b finite.
    pub fn new(a_m: Matrix2<f64>, b_m: Vector2<f64>) -> Result<Self> {
        for (i, x) in a_m.iter().chain(b_m.iter()).enumerate() {
            check_finite(&format!("model matrix entry {i}"), *x)?;
        }
        if a_m[(0, 0)].abs() > 0.0 || (a_m[(0, 1)] - 1.0).abs() > 0.0 || b_m[0].abs() > 0.0 {
            return Err(Error::Inconsistent {
                field: "model".into(),
                message: format!(
                    "A_m must have first row [0, 1] and B_m first entry 0, because x_m = [v_m, dv_m/dt] (got A_m row [{}, {}], B_m[0] = {})",
                    a_m[(0, 0)],
                    a_m[(0, 1)],
                    b_m[0]
                ),
            });
        }
        let max_re = max_real_eigenvalue(&DMatrix::from_column_slice(2, 2, a_m.as_slice()));
        if !(max_re < 0.0) {
            return Err(Error::NotHurwitz {
                what: "A_m".into(),
                max_re,
            });
        }
        let dynamics = amfc_control::ReferenceModel::companion(a_m[(1, 0)], a_m[(1, 1)], b_m[1])?;
        Ok(ReferenceModel { a_m, b_m, dynamics })
    }

    /// A_m (1/s and 1/s^2 in its second row).
    pub fn a_m(&self) -> Matrix2<f64> {
        self.a_m
    }

    /// B_m (1/s^2 in its second entry).
    pub fn b_m(&self) -> Vector2<f64> {
        self.b_m
    }

    /// K_a = -A_m\[1,0\] = w_m^2 (1/s^2).
    pub fn k_a(&self) -> f64 {
        -self.a_m[(1, 0)]
    }

    /// K_b = -A_m\[1,1\] = 2 z_m w_m (1/s).
    pub fn k_b(&self) -> f64 {
        -self.a_m[(1, 1)]
    }

    /// Natural frequency w_m = sqrt(K_a) (rad/s).
    pub fn natural_frequency_rad_per_s(&self) -> f64 {
        self.k_a().sqrt()
    }

    /// Damping ratio z_m = K_b / (2 w_m).
    pub fn damping_ratio(&self) -> f64 {
        self.k_b() / (2.0 * self.natural_frequency_rad_per_s())
    }

    /// The model's dynamics (eqn 12), as the controllers and the simulation integrate them.
    #[inline(always)]
    pub fn dynamics(&self) -> amfc_control::ReferenceModel {
        self.dynamics
    }

    /// dx_m/dt = A_m x_m + B_m r for reference `r_m_per_s`.
    #[inline]
    pub fn derivative(&self, x_m: Vector2<f64>, r_m_per_s: f64) -> Vector2<f64> {
        let d = self.dynamics.derivative(&[x_m[0], x_m[1]], r_m_per_s);
        Vector2::new(d[0], d[1])
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn second_order_has_the_requested_frequency_and_damping() {
        let m = ReferenceModel::second_order(165.44, 0.72).unwrap();
        assert_relative_eq!(
            m.natural_frequency_rad_per_s(),
            165.44,
            max_relative = 1e-15
        );
        assert_relative_eq!(m.damping_ratio(), 0.72, max_relative = 1e-15);
        // Unit DC gain: the steady state of dx/dt = 0 is x = [r, 0].
        let x = Vector2::new(0.015, 0.0);
        assert!(m.derivative(x, 0.015).norm() < 1e-12);
    }

    #[test]
    fn rejects_bad_parameters_and_non_hurwitz_matrices() {
        assert_eq!(
            ReferenceModel::second_order(-1.0, 0.7)
                .unwrap_err()
                .to_string(),
            "model.natural_frequency_rad_per_s must be finite and > 0 (got -1)"
        );
        assert_eq!(
            ReferenceModel::second_order(100.0, 0.0)
                .unwrap_err()
                .to_string(),
            "model.damping_ratio must be finite and > 0 (got 0)"
        );
        let err = ReferenceModel::new(Matrix2::new(0.0, 1.0, -4.0, 1.0), Vector2::new(0.0, 4.0))
            .unwrap_err();
        assert!(
            matches!(err, Error::NotHurwitz { max_re, .. } if (max_re - 0.5).abs() < 1e-12),
            "{err}"
        );
        assert!(err.to_string().starts_with("A_m is not Hurwitz"));
        let err = ReferenceModel::second_order(1e160, 0.7)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("model.natural_frequency_rad_per_s must be such that"),
            "{err}"
        );
        let err = ReferenceModel::new(Matrix2::new(1.0, 1.0, -4.0, -1.0), Vector2::new(0.0, 4.0))
            .unwrap_err();
        assert!(matches!(err, Error::Inconsistent { .. }));
    }
}
