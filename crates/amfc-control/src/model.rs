//! The reference model of eqn 12, `dx_m/dt = A_m x_m + B_m r`, in companion form:
//! [`ReferenceModel`], its continuous form ([`ReferenceModel::derivative`]) and its
//! discretisation ([`ReferenceModel::advance_held`]).
//!
//! ```text
//! x_m = [v_m, dv_m/dt]  (m/s, m/s^2)
//! A_m = [[0, 1], [a21, a22]],  B_m = [0, b2]
//! second order:  a21 = -w_m^2,  a22 = -2 z_m w_m,  b2 = w_m^2   (unit DC gain)
//! ```
//!
//! The discrete form advances x_m over one controller period T by RK4 steps of dt with the
//! command r held at its value at the period's start (a zero-order hold). For a command that is
//! constant over each period (a step at a period boundary) and one RK4 step per period, it is
//! the continuous form's RK4 trajectory exactly. Otherwise the hold delays the command by at
//! most one period, and the difference from the continuous model is bounded by
//! `||h||_1 T max|dr/dt|` (h the model's impulse response; `||h||_1` is about 1.08 for the
//! paper's z_m = 0.72), plus RK4's own error.

use crate::error::{finite, positive, ParamError};
use crate::real::{Float, Real};
use crate::rk4::rk4_step;

/// A Hurwitz second-order reference model in companion form (first row of A_m is [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceModel<T = f64> {
    /// `A_m[1][0]` (1/s^2), -w_m^2 for the second-order model.
    pub a21: T,
    /// `A_m[1][1]` (1/s), -2 z_m w_m for the second-order model.
    pub a22: T,
    /// `B_m[1]` (1/s^2), w_m^2 for unit DC gain.
    pub b2: T,
}

impl<F: Float> ReferenceModel<F> {
    /// `s^2 + 2 z_m w_m s + w_m^2` with unit DC gain: natural frequency `w_m_rad_per_s` (rad/s,
    /// finite, > 0; paper 165.44) and damping ratio `z_m` (finite, > 0; paper 0.72).
    pub fn second_order(w_m_rad_per_s: F, z_m: F) -> Result<Self, ParamError> {
        positive("model.natural_frequency_rad_per_s", w_m_rad_per_s)?;
        positive("model.damping_ratio", z_m)?;
        let k_a = w_m_rad_per_s * w_m_rad_per_s;
        let k_b = F::lit(2.0) * z_m * w_m_rad_per_s;
        if !(k_a.is_finite() && k_a >= F::MIN_POSITIVE && k_b.is_finite()) {
            return Err(ParamError {
                field: "model.natural_frequency_rad_per_s",
                bound: F::NORMAL_SQUARES,
                value: w_m_rad_per_s.to_f64(),
            });
        }
        Self::companion(-k_a, -k_b, k_a)
    }

    /// The companion-form model with second rows `a21`, `a22` and `b2`, each finite; Hurwitz
    /// (both eigenvalues in the left half plane) exactly when `a21 < 0` and `a22 < 0`.
    pub fn companion(a21: F, a22: F, b2: F) -> Result<Self, ParamError> {
        finite("model A_m[1][0]", a21)?;
        finite("model A_m[1][1]", a22)?;
        finite("model B_m[1]", b2)?;
        if !(a21 < F::lit(0.0)) {
            return Err(ParamError {
                field: "model A_m[1][0]",
                bound: "< 0 (Hurwitz)",
                value: a21.to_f64(),
            });
        }
        if !(a22 < F::lit(0.0)) {
            return Err(ParamError {
                field: "model A_m[1][1]",
                bound: "< 0 (Hurwitz)",
                value: a22.to_f64(),
            });
        }
        Ok(ReferenceModel { a21, a22, b2 })
    }

    /// The same model in every lane of `T`.
    pub fn splat<T: Real<Scalar = F>>(&self) -> ReferenceModel<T> {
        ReferenceModel {
            a21: T::splat(self.a21),
            a22: T::splat(self.a22),
            b2: T::splat(self.b2),
        }
    }
}

impl ReferenceModel<f64> {
    /// The same model in the float type `G` (each coefficient rounded to it).
    pub fn cast<G: Float>(&self) -> ReferenceModel<G> {
        ReferenceModel {
            a21: G::from_f64(self.a21),
            a22: G::from_f64(self.a22),
            b2: G::from_f64(self.b2),
        }
    }
}

impl<T: Real> ReferenceModel<T> {
    /// One lane type from one model per lane: lane `i` is `lane(i)`'s.
    pub fn gather(lane: impl Fn(usize) -> ReferenceModel<T::Scalar>) -> Self {
        ReferenceModel {
            a21: T::from_fn(|i| lane(i).a21),
            a22: T::from_fn(|i| lane(i).a22),
            b2: T::from_fn(|i| lane(i).b2),
        }
    }

    /// dx_m/dt = A_m x_m + B_m r for the command `r_m_per_s` (m/s).
    #[inline(always)]
    pub fn derivative(&self, x_m: &[T; 2], r_m_per_s: T) -> [T; 2] {
        [
            x_m[1],
            self.a21 * x_m[0] + self.a22 * x_m[1] + self.b2 * r_m_per_s,
        ]
    }

    /// x_m one period later: `substeps` RK4 steps of `step_s` from `x_m`, with the command held
    /// at `r_m_per_s` (the value sampled at the period's start).
    #[inline(always)]
    pub fn advance_held(
        &self,
        x_m: &[T; 2],
        r_m_per_s: T,
        step_s: T::Scalar,
        substeps: u32,
    ) -> [T; 2] {
        let mut x = *x_m;
        let mut f = |_t: T::Scalar, x: &[T; 2]| self.derivative(x, r_m_per_s);
        let zero = <T::Scalar as Float>::from_f32(0.0);
        for _ in 0..substeps {
            x = rk4_step(&mut f, zero, &x, step_s);
        }
        x
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results are compared exactly
mod tests {
    use super::*;

    /// The closed-form unit-step response of s^2 + 2 z w s + w^2 (z < 1): v_m(t) and dv_m/dt.
    fn step_response(w: f64, z: f64, t: f64) -> (f64, f64) {
        let wd = w * libm::sqrt(1.0 - z * z);
        let e = libm::exp(-z * w * t);
        let (s, c) = (libm::sin(wd * t), libm::cos(wd * t));
        let v = 1.0 - e * (c + z * w / wd * s);
        let a = e * (w * w / wd) * s;
        (v, a)
    }

    #[test]
    fn the_discrete_model_follows_the_closed_form_step_response() {
        let (w, z) = (165.44, 0.72);
        let m = ReferenceModel::second_order(w, z).unwrap();
        let r = 0.015;
        for (step_s, substeps) in [(50e-6, 1u32), (50e-6, 4), (10e-6, 10)] {
            let period = step_s * f64::from(substeps);
            let mut x = [0.0, 0.0];
            let mut worst: f64 = 0.0;
            let periods = (0.1 / period) as usize;
            for k in 1..=periods {
                x = m.advance_held(&x, r, step_s, substeps);
                let (v, a) = step_response(w, z, k as f64 * period);
                worst = worst
                    .max((x[0] - r * v).abs() / r)
                    .max((x[1] - r * a).abs() / (r * w));
            }
            // RK4's global error at w dt = 0.008 is of order (w dt)^4 ~ 4e-9.
            assert!(worst < 1e-8, "dt {step_s}, {substeps} substeps: {worst:e}");
        }
    }

    #[test]
    fn unit_dc_gain_and_validation() {
        let m = ReferenceModel::second_order(165.44, 0.72).unwrap();
        let d = m.derivative(&[0.015, 0.0], 0.015);
        assert!(d[0] == 0.0 && d[1].abs() < 1e-12);
        let e = ReferenceModel::second_order(-1.0, 0.7).unwrap_err();
        assert_eq!(e.field, "model.natural_frequency_rad_per_s");
        assert!(ReferenceModel::second_order(100.0, 0.0).is_err());
        assert!(ReferenceModel::second_order(1e160, 0.7).is_err());
        assert!(ReferenceModel::companion(-4.0, 1.0, 4.0).is_err());
    }
}
