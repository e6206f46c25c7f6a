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
    /// The largest command magnitude max |r| (m/s) for which the model's states and their
    /// derivative stay finite in f64 (the bound and its derivation on the implementation).
    fn max_command_m_per_s(&self) -> f64;
    /// The magnitude of A_m's fastest eigenvalue (1/s): w_m when z_m <= 1, w_m (z_m +
    /// sqrt(z_m^2 - 1)) beyond. RK4 at a step dt keeps the model stable while this times dt
    /// stays within its stability region (about 2.7 at the paper's z_m = 0.72, 2.79 on the
    /// real axis).
    fn fastest_rate_per_s(&self) -> f64;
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

    /// The largest command magnitude max |r| (m/s) for which the model's states and their
    /// derivative stay finite in f64 with a margin of 16 (RK4 sums four stages): beyond it the
    /// reference model overflows, and the run it drives has no meaning.
    ///
    /// ```text
    /// h: the model's impulse response (unit DC gain), q = exp(-pi z_m / sqrt(1 - z_m^2)) for
    /// z_m < 1 (the ratio of its successive lobes), q = 0 for z_m >= 1 (no lobe after the first)
    /// |x_m1| <= ||h||_1 R = (1 + q) / (1 - q) R            (the lobes' areas, a geometric series)
    /// |x_m2| <= ||h'||_1 R <= 2 w_m / (1 - q) R            (h's total variation; h(0) = 0)
    /// |dx_m2/dt| <= w_m^2 (|x_m1| + R) + 2 z_m w_m |x_m2| <= w_m^2 (2 + 4 z_m) / (1 - q) R
    /// max |r| <= f64::MAX / (16 max(1, w_m, w_m^2) (2 + 4 z_m) / (1 - q))
    /// ```
    /// For any command with |r(t)| <= R these bound the model's continuous response; its RK4
    /// trajectory is within them while the model's step is stable.
    fn max_command_m_per_s(&self) -> f64 {
        let w = self.natural_frequency_rad_per_s();
        let z = self.damping_ratio();
        let q = if z < 1.0 {
            (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp()
        } else {
            0.0
        };
        let gain = 1f64.max(w).max(w * w) * (2.0 + 4.0 * z) / (1.0 - q);
        f64::MAX / (16.0 * gain)
    }

    fn fastest_rate_per_s(&self) -> f64 {
        // The roots of s^2 + K_b s + K_a.
        let disc = self.k_b() * self.k_b() - 4.0 * self.k_a();
        if disc <= 0.0 {
            self.k_a().sqrt()
        } else {
            0.5 * (self.k_b() + disc.sqrt())
        }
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

    /// The bounds behind [`ReferenceModel::max_command_m_per_s`], against the closed form of
    /// the step response (|x_m1| <= (1 + q) / (1 - q) R and |x_m2| <= 2 w_m / (1 - q) R, the
    /// first lobe alone giving 1 + q and a peak rate below w_m), and the bound's value at the
    /// paper's model.
    #[test]
    fn the_largest_command_keeps_the_models_states_finite() {
        let (w, z) = (165.44f64, 0.72f64);
        let m = ReferenceModel::second_order(w, z).unwrap();
        let wd = w * (1.0 - z * z).sqrt();
        let q = (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
        let (mut peak_v, mut peak_a) = (0.0f64, 0.0f64);
        for k in 0..20_000 {
            let t = k as f64 * 1e-5;
            let e = (-z * w * t).exp();
            let v = 1.0 - e * ((wd * t).cos() + z * w / wd * (wd * t).sin());
            let a = e * (w * w / wd) * (wd * t).sin();
            peak_v = peak_v.max(v.abs());
            peak_a = peak_a.max(a.abs());
        }
        assert_relative_eq!(peak_v, 1.0 + q, max_relative = 1e-6);
        assert!(peak_v <= (1.0 + q) / (1.0 - q));
        assert!(peak_a <= w && peak_a <= 2.0 * w / (1.0 - q));
        let bound = m.max_command_m_per_s();
        let expect = f64::MAX / (16.0 * w * w * (2.0 + 4.0 * z) / (1.0 - q));
        assert_relative_eq!(bound, expect, max_relative = 1e-15);
        assert!(bound > 1e301 && bound < 1e302, "{bound}");
        // At the bound, the model's RK4 response to a step stays finite; the derivative at rest
        // (w_m^2 r) and the states are far from f64's limit.
        let mut x = [0.0, 0.0];
        for _ in 0..4000 {
            x = m.advance_held(&x, bound, 50e-6, 1);
            assert!(x[0].is_finite() && x[1].is_finite());
        }
        assert!(w * w * bound * 16.0 < f64::MAX);
        // Overdamped (q = 0) and a slow model (w_m < 1: the states, not w_m^2, set the bound).
        let slow = ReferenceModel::second_order(0.5, 2.0).unwrap();
        assert_relative_eq!(
            slow.max_command_m_per_s(),
            f64::MAX / (16.0 * 10.0),
            max_relative = 1e-12
        );
    }
}
