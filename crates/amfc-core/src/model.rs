//! The reference model of eqn 12, `dx_m/dt = A_m x_m + B_m r`: [`ReferenceModel`], amfc-control's
//! (its one implementation, in companion form, that the controllers, the simulation and the
//! lanes integrate), and its matrices and parameters as the design reads them
//! ([`ModelMatrices`]).
//!
//! x_m = [v_m, dv_m/dt] (m/s, m/s^2) follows the plant's state x_p = [v, dv/dt], so A_m has the
//! companion form `[[0, 1], [-K_a, -K_b]]`; the second-order constructor gives K_a = w_m^2,
//! K_b = 2 z_m w_m and B_m = [0, w_m^2] (unit DC gain).

use nalgebra::{Matrix2, Vector2};

pub use amfc_control::ReferenceModel;

/// The model's matrices and parameters for the design (eqns 12-43).
pub trait ModelMatrices {
    /// A_m (1/s and 1/s^2 in its second row).
    fn a_m(&self) -> Matrix2<f64>;
    /// B_m (1/s^2 in its second entry).
    fn b_m(&self) -> Vector2<f64>;
    /// K_a = -A_m\[1,0\] = w_m^2 (1/s^2).
    fn k_a(&self) -> f64;
    /// K_b = -A_m\[1,1\] = 2 z_m w_m (1/s).
    fn k_b(&self) -> f64;
    /// Natural frequency w_m = sqrt(K_a) (rad/s).
    fn natural_frequency_rad_per_s(&self) -> f64;
    /// Damping ratio z_m = K_b / (2 w_m).
    fn damping_ratio(&self) -> f64;
}

impl ModelMatrices for ReferenceModel {
    fn a_m(&self) -> Matrix2<f64> {
        Matrix2::new(0.0, 1.0, self.a21, self.a22)
    }

    fn b_m(&self) -> Vector2<f64> {
        Vector2::new(0.0, self.b2)
    }

    fn k_a(&self) -> f64 {
        -self.a21
    }

    fn k_b(&self) -> f64 {
        -self.a22
    }

    fn natural_frequency_rad_per_s(&self) -> f64 {
        self.k_a().sqrt()
    }

    fn damping_ratio(&self) -> f64 {
        self.k_b() / (2.0 * self.natural_frequency_rad_per_s())
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use crate::error::Error;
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
        assert!((m.a_m() * x + m.b_m() * 0.015).norm() < 1e-12);
        assert_eq!(m.derivative(&[0.015, 0.0], 0.015)[0], 0.0);
    }

    #[test]
    fn rejects_bad_parameters_and_non_hurwitz_matrices() {
        let message = |e: amfc_control::ParamError| Error::from(e).to_string();
        assert_eq!(
            message(ReferenceModel::second_order(-1.0, 0.7).unwrap_err()),
            "model.natural_frequency_rad_per_s must be finite and > 0 (got -1)"
        );
        assert_eq!(
            message(ReferenceModel::second_order(100.0, 0.0).unwrap_err()),
            "model.damping_ratio must be finite and > 0 (got 0)"
        );
        let err = message(ReferenceModel::companion(-4.0, 1.0, 4.0).unwrap_err());
        assert_eq!(err, "model A_m[1][1] must be < 0 (Hurwitz) (got 1)");
        let err = message(ReferenceModel::second_order(1e160, 0.7).unwrap_err());
        assert!(
            err.starts_with("model.natural_frequency_rad_per_s must be such that"),
            "{err}"
        );
    }
}
