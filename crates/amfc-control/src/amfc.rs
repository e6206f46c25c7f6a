//! The adaptive model-following law (eqn 28) and the HGMFC relay (eqn 27): [`AmfcGains`] (the
//! law), [`Amfc`] (its continuous form, with the reference model as its state) and
//! [`AmfcController`] (the discrete controller that owns x_m).
//!
//! ```text
//! e = x_m - x_p,  x_p = [v, dv/dt],  f_e = p12 e1 + p22 e2
//! AMFC:  s = sgn(f_e) max(|f_e| (w_m^2 - xi_b), 0),  u = sat_{+-u_max}(theta s)
//! HGMFC: u = u_max sgn(f_e) if xi_b < w_m^2, else 0
//! ```
//! The law is odd in f_e: a dead zone, a slope theta, then saturation; theta = inf is the relay.
//! (docs/model.md §1.)

use crate::controller::{ContinuousController, Controller};
use crate::error::{finite, non_negative, positive, ParamError};
use crate::measurement::Measurement;
use crate::model::ReferenceModel;
use crate::period::Period;
use crate::real::{Float, Real};

/// Which of the two min-max laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AmfcLaw {
    /// Eqn 28: the relay with a linear portion of slope theta.
    Linear,
    /// Eqn 27: the pure relay (high-gain model-following control).
    Relay,
}

/// The gains of the law: P's second column, the margin w_m^2 - xi_b, theta and u_max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmfcGains<T = f64> {
    /// p12 of the Lyapunov matrix P: f_e's weight on the velocity error e1 (m/s).
    pub p12: T,
    /// p22 of P: f_e's weight on the acceleration error e2 (m/s^2).
    pub p22: T,
    /// w_m^2 - xi_b (1/s^2); the law is a pure dead zone where it is <= 0.
    pub margin: T,
    /// Slope theta of the linear portion (mA per unit of s), > 0; infinity gives the relay.
    pub theta: T,
    /// Current limit u_max (mA).
    pub u_max_ma: T,
}

impl<F: Float> AmfcGains<F> {
    /// The gains from P's `p12` and `p22`, `w_m2` = w_m^2 (1/s^2), `xi_b` (1/s^2, >= 0), `theta`
    /// (> 0, inf for the relay) and `u_max_ma` (mA, > 0).
    pub fn new(
        p12: F,
        p22: F,
        w_m2: F,
        xi_b: F,
        theta: F,
        u_max_ma: F,
    ) -> Result<Self, ParamError> {
        finite("amfc.p12", p12)?;
        finite("amfc.p22", p22)?;
        finite("model.w_m^2", w_m2)?;
        non_negative("amfc.xi_b", xi_b)?;
        if !(theta > F::lit(0.0)) {
            return Err(ParamError {
                field: "amfc.theta",
                bound: "> 0 (inf for the relay)",
                value: theta.to_f64(),
            });
        }
        positive("plant.current_limit_ma", u_max_ma)?;
        Ok(AmfcGains {
            p12,
            p22,
            margin: w_m2 - xi_b,
            theta,
            u_max_ma,
        })
    }

    /// The gains with the margin w_m^2 - xi_b given, unchecked: for constants known to be valid
    /// (a firmware's gains, from `amfc design --json`).
    pub const fn from_parts(p12: F, p22: F, margin: F, theta: F, u_max_ma: F) -> Self {
        AmfcGains {
            p12,
            p22,
            margin,
            theta,
            u_max_ma,
        }
    }

    /// The same gains in every lane of `T`.
    pub fn splat<T: Real<Scalar = F>>(&self) -> AmfcGains<T> {
        AmfcGains {
            p12: T::splat(self.p12),
            p22: T::splat(self.p22),
            margin: T::splat(self.margin),
            theta: T::splat(self.theta),
            u_max_ma: T::splat(self.u_max_ma),
        }
    }
}

impl AmfcGains<f64> {
    /// The same gains in the float type `G` (each rounded to it).
    pub fn cast<G: Float>(&self) -> AmfcGains<G> {
        AmfcGains {
            p12: G::from_f64(self.p12),
            p22: G::from_f64(self.p22),
            margin: G::from_f64(self.margin),
            theta: G::from_f64(self.theta),
            u_max_ma: G::from_f64(self.u_max_ma),
        }
    }
}

impl<T: Real> AmfcGains<T> {
    /// One lane type from one set of gains per lane: lane `i` is `lane(i)`'s.
    pub fn gather(lane: impl Fn(usize) -> AmfcGains<T::Scalar>) -> Self {
        AmfcGains {
            p12: T::from_fn(|i| lane(i).p12),
            p22: T::from_fn(|i| lane(i).p22),
            margin: T::from_fn(|i| lane(i).margin),
            theta: T::from_fn(|i| lane(i).theta),
            u_max_ma: T::from_fn(|i| lane(i).u_max_ma),
        }
    }

    /// f_e = p12 e1 + p22 e2 with e = x_m - [v, dv/dt].
    #[inline(always)]
    pub fn f_e(&self, x_m: &[T; 2], v_m_per_s: T, a_m_per_s2: T) -> T {
        let e1 = x_m[0] - v_m_per_s;
        let e2 = x_m[1] - a_m_per_s2;
        self.p12 * e1 + self.p22 * e2
    }

    /// The current (mA) of `law` for the switching function `f_e`, limited to +-u_max.
    #[inline(always)]
    pub fn current_ma(&self, law: AmfcLaw, f_e: T) -> T {
        let zero = T::lit(0.0);
        match law {
            AmfcLaw::Relay => T::select(self.margin.gt(zero), self.u_max_ma * f_e.sign(), zero),
            AmfcLaw::Linear => {
                let s = f_e.sign() * (f_e.abs() * self.margin).max(zero);
                // The closures inlined always: a lane type's instructions may need the
                // target features of the function the law is inlined into.
                T::choose(
                    self.theta.is_infinite(),
                    #[inline(always)]
                    || self.u_max_ma * s.sign(),
                    #[inline(always)]
                    || (self.theta * s).clamp(-self.u_max_ma, self.u_max_ma),
                )
            }
        }
    }
}

/// The AMFC (or HGMFC) in continuous form: the law with the reference model as its state, which
/// a simulator integrates with the plant (the paper's loop, docs/model.md §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Amfc<T = f64> {
    /// The law's gains.
    pub gains: AmfcGains<T>,
    /// Which law.
    pub law: AmfcLaw,
    /// The reference model whose state x_m the law follows.
    pub model: ReferenceModel<T>,
}

impl Amfc<f64> {
    /// The same controller in the float type `G` (gains and model rounded to it).
    pub fn cast<G: Float>(&self) -> Amfc<G> {
        Amfc {
            gains: self.gains.cast(),
            law: self.law,
            model: self.model.cast(),
        }
    }
}

impl<T: Real> Amfc<T> {
    /// The law, its gains and its reference model.
    pub const fn new(gains: AmfcGains<T>, law: AmfcLaw, model: ReferenceModel<T>) -> Self {
        Amfc { gains, law, model }
    }

    /// One lane type from one controller per lane: lane `i`'s gains and model are `lane(i)`'s;
    /// the law is lane 0's (a batch of lanes runs one law).
    pub fn gather(lane: impl Fn(usize) -> Amfc<T::Scalar>) -> Self {
        Amfc {
            gains: AmfcGains::gather(|i| lane(i).gains),
            law: lane(0).law,
            model: ReferenceModel::gather(|i| lane(i).model),
        }
    }

    /// The current (mA) at model state `x_m` for measured `v` and `a`.
    #[inline(always)]
    pub fn current_ma(&self, x_m: &[T; 2], v_m_per_s: T, a_m_per_s2: T) -> T {
        self.gains
            .current_ma(self.law, self.gains.f_e(x_m, v_m_per_s, a_m_per_s2))
    }
}

impl<T: Real> ContinuousController<T> for Amfc<T> {
    type State = [T; 2];

    #[inline(always)]
    fn initial_state(&self) -> [T; 2] {
        [T::lit(0.0); 2]
    }

    #[inline(always)]
    fn output(&self, x_m: &[T; 2], m: &Measurement<T>) -> T {
        self.current_ma(x_m, m.v_m_per_s, m.a_m_per_s2)
    }

    #[inline(always)]
    fn derivative(&self, x_m: &[T; 2], m: &Measurement<T>, _u_ma: T) -> [T; 2] {
        self.model.derivative(x_m, m.r_m_per_s)
    }

    #[inline(always)]
    fn reference_model_state(&self, x_m: &[T; 2]) -> Option<[T; 2]> {
        Some(*x_m)
    }
}

/// The discrete AMFC (or HGMFC): it owns the reference model's state x_m and advances it over
/// each period by RK4 with the command held at its sampled value.
///
/// A measurement with a non-finite value is dropped: `output` holds the last output (0 before
/// the first) and `advance` leaves x_m as it was.
///
/// In the float type `F`: f64 in the simulator, f32 on a single-precision FPU (every update in
/// f32, nothing through f64).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmfcController<F = f64> {
    amfc: Amfc<F>,
    period: Period<F>,
    x_m: [F; 2],
    last_u_ma: F,
}

impl<F: Float> AmfcController<F> {
    /// The controller `amfc` at `period`, from x_m = 0.
    pub fn new(amfc: Amfc<F>, period: Period<F>) -> Self {
        AmfcController {
            amfc,
            period,
            x_m: [F::lit(0.0); 2],
            last_u_ma: F::lit(0.0),
        }
    }

    /// The reference model's state x_m = [v_m (m/s), dv_m/dt (m/s^2)] at this instant.
    pub fn model_state(&self) -> [F; 2] {
        self.x_m
    }

    /// The law, gains and model.
    pub fn amfc(&self) -> &Amfc<F> {
        &self.amfc
    }

    /// The period.
    pub fn period(&self) -> Period<F> {
        self.period
    }
}

impl<F: Float> Controller<F> for AmfcController<F> {
    #[inline]
    fn output(&self, m: &Measurement<F>) -> F {
        if !m.is_finite() {
            return self.last_u_ma;
        }
        self.amfc.current_ma(&self.x_m, m.v_m_per_s, m.a_m_per_s2)
    }

    #[inline]
    fn advance(&mut self, m: &Measurement<F>, u_ma: F) {
        if u_ma.is_finite() {
            self.last_u_ma = u_ma;
        }
        if !m.is_finite() {
            return;
        }
        self.x_m = self.amfc.model.advance_held(
            &self.x_m,
            m.r_m_per_s,
            self.period.step_s(),
            self.period.substeps(),
        );
    }

    fn reset(&mut self) {
        self.x_m = [F::lit(0.0); 2];
        self.last_u_ma = F::lit(0.0);
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;

    fn paper_gains() -> AmfcGains {
        AmfcGains::new(0.005, 2.4e-5, 27370.0, 1946.1, 100.0, 15.0).unwrap()
    }

    fn current(g: &AmfcGains, law: AmfcLaw, e1: f64, e2: f64) -> f64 {
        g.current_ma(law, g.f_e(&[0.01 + e1, 1.0 + e2], 0.01, 1.0))
    }

    #[test]
    fn law_is_odd_in_f_e_with_a_slope_and_saturation() {
        let g = paper_gains();
        let k = 100.0 * (27370.0 - 1946.1);
        for &e1 in &[1e-6, 1e-5, -1e-5, 3e-4, -3e-4] {
            let u_pos = current(&g, AmfcLaw::Linear, e1, 0.0);
            let u_neg = current(&g, AmfcLaw::Linear, -e1, 0.0);
            assert!((u_pos + u_neg).abs() < 1e-12, "not odd at e1 = {e1}");
            let expect = (k * 0.005 * e1).clamp(-15.0, 15.0);
            assert!((u_pos - expect).abs() < 1e-9 * expect.abs().max(1.0));
        }
        assert_eq!(current(&g, AmfcLaw::Linear, 0.0, 0.0), 0.0);
    }

    #[test]
    fn dead_zone_when_xi_b_exceeds_w_m_squared() {
        let g = AmfcGains::new(0.005, 2.4e-5, 27370.0, 30000.0, 100.0, 15.0).unwrap();
        assert_eq!(current(&g, AmfcLaw::Linear, 1e-3, 0.0), 0.0);
        assert_eq!(current(&g, AmfcLaw::Relay, 1e-3, 0.0), 0.0);
    }

    #[test]
    fn infinite_theta_is_the_relay() {
        let inf = AmfcGains::new(0.005, 2.4e-5, 27370.0, 1946.1, f64::INFINITY, 15.0).unwrap();
        let g = paper_gains();
        for &e1 in &[1e-9, -1e-9, 1e-3, -2e-3] {
            assert_eq!(
                current(&inf, AmfcLaw::Linear, e1, 0.0),
                current(&g, AmfcLaw::Relay, e1, 0.0)
            );
        }
        assert_eq!(current(&inf, AmfcLaw::Linear, 0.0, 0.0), 0.0);
    }

    #[test]
    fn rejects_bad_gains() {
        let err = AmfcGains::new(0.005, 2.4e-5, 27370.0, 1946.1, -1.0, 15.0).unwrap_err();
        assert_eq!(err.field, "amfc.theta");
        assert_eq!(err.bound, "> 0 (inf for the relay)");
        assert!(AmfcGains::new(f64::NAN, 2.4e-5, 27370.0, 1946.1, 1.0, 15.0).is_err());
        assert!(AmfcGains::new(0.005, 2.4e-5, 27370.0, 1946.1, f64::NAN, 15.0).is_err());
    }

    #[test]
    fn a_dropped_measurement_holds_the_output_and_the_model() {
        let model = ReferenceModel::second_order(165.44, 0.72).unwrap();
        let amfc = Amfc::new(paper_gains(), AmfcLaw::Linear, model);
        let mut c = AmfcController::new(amfc, Period::paper());
        let good = Measurement::new(0.0, 0.015, 0.0, 0.0);
        let u0 = c.update(&good);
        let x_m = c.model_state();
        for bad in [
            Measurement::new(5e-5, f64::NAN, 0.0, 0.0),
            Measurement::new(5e-5, 0.015, f64::INFINITY, 0.0),
            Measurement::new(5e-5, 0.015, 0.0, f64::NEG_INFINITY),
        ] {
            assert_eq!(c.output(&bad), u0);
            assert_eq!(c.update(&bad), u0);
            assert_eq!(c.model_state(), x_m);
        }
        c.reset();
        assert_eq!(c.model_state(), [0.0; 2]);
        assert_eq!(c.output(&Measurement::new(0.0, 0.015, f64::NAN, 0.0)), 0.0);
    }
}
