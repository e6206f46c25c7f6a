//! The adaptive model-following law (eqn 28, RECONSTRUCTION §1) and the HGMFC relay (eqn 27).
//!
//! ```text
//! e = x_m - x_p,  x_p = [v, dv/dt],  f_e = p12 e1 + p22 e2
//! AMFC:  s = sgn(f_e) max(|f_e| (w_m^2 - xi_b), 0),  u = sat_{+-u_max}(theta s)
//! HGMFC: u = u_max sgn(f_e) if xi_b < w_m^2, else 0
//! ```
//! The law is odd in f_e: a dead zone, a slope theta, then saturation. theta = inf is the relay.

use super::{saturate, ControlInput, Controller};
use crate::design::AmfcDesign;
use crate::error::{check_non_negative, check_positive, Error, Result};
use crate::plant::sign;

/// Which of the two min-max laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AmfcLaw {
    /// Eqn 28: the relay with a linear portion of slope theta.
    Linear,
    /// Eqn 27: the pure relay (high-gain model-following control).
    Relay,
}

/// The AMFC (or HGMFC) controller: the gains it needs and nothing else.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Amfc {
    p12: f64,
    p22: f64,
    /// w_m^2 - xi_b (1/s^2).
    margin: f64,
    theta: f64,
    u_max_ma: f64,
    law: AmfcLaw,
}

impl Amfc {
    /// From a design report: P's second column, w_m^2 - xi_b, theta and u_max.
    pub fn from_design(design: &AmfcDesign, law: AmfcLaw) -> Self {
        Amfc {
            p12: design.p[(0, 1)],
            p22: design.p[(1, 1)],
            margin: design.w_m_rad_per_s.powi(2) - design.xi_b,
            theta: design.theta,
            u_max_ma: design.u_max_ma,
            law,
        }
    }

    /// Directly from the gains: f_e = `p12` e1 + `p22` e2, w_m^2 (1/s^2), xi_b (1/s^2), theta (> 0,
    /// inf for the relay) and u_max (mA).
    pub fn new(
        p12: f64,
        p22: f64,
        w_m2: f64,
        xi_b: f64,
        theta: f64,
        u_max_ma: f64,
        law: AmfcLaw,
    ) -> Result<Self> {
        for (name, x) in [("amfc.p12", p12), ("amfc.p22", p22), ("model.w_m^2", w_m2)] {
            if !x.is_finite() {
                return Err(Error::out_of_range(name, "finite", x));
            }
        }
        check_non_negative("amfc.xi_b", xi_b)?;
        if !(theta > 0.0) {
            return Err(Error::out_of_range(
                "amfc.theta",
                "> 0 (inf for the relay)",
                theta,
            ));
        }
        check_positive("plant.current_limit_ma", u_max_ma)?;
        Ok(Amfc {
            p12,
            p22,
            margin: w_m2 - xi_b,
            theta,
            u_max_ma,
            law,
        })
    }

    /// f_e = p12 e1 + p22 e2 for the input's tracking error e = x_m - [v, dv/dt].
    #[inline(always)]
    pub fn f_e(&self, input: &ControlInput) -> f64 {
        let e1 = input.x_m[0] - input.v_m_per_s;
        let e2 = input.x_m[1] - input.a_m_per_s2;
        self.p12 * e1 + self.p22 * e2
    }
}

impl Controller for Amfc {
    #[inline(always)]
    fn current_ma(&self, input: &ControlInput) -> f64 {
        let f_e = self.f_e(input);
        match self.law {
            AmfcLaw::Relay => {
                if self.margin > 0.0 {
                    self.u_max_ma * sign(f_e)
                } else {
                    0.0
                }
            }
            AmfcLaw::Linear => {
                let s = sign(f_e) * (f_e.abs() * self.margin).max(0.0);
                if self.theta.is_infinite() {
                    self.u_max_ma * sign(s)
                } else {
                    saturate(self.theta * s, self.u_max_ma)
                }
            }
        }
    }

    fn current_limit_ma(&self) -> f64 {
        self.u_max_ma
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn input(e1: f64, e2: f64) -> ControlInput {
        ControlInput {
            x_m: Vector2::new(0.01 + e1, 1.0 + e2),
            v_m_per_s: 0.01,
            a_m_per_s2: 1.0,
            ..Default::default()
        }
    }

    #[test]
    fn law_is_odd_in_f_e_with_a_slope_and_saturation() {
        let c = Amfc::new(0.005, 2.4e-5, 27370.0, 1946.1, 100.0, 15.0, AmfcLaw::Linear).unwrap();
        let k = 100.0 * (27370.0 - 1946.1);
        for &e1 in &[1e-6, 1e-5, -1e-5, 3e-4, -3e-4] {
            let u_pos = c.current_ma(&input(e1, 0.0));
            let u_neg = c.current_ma(&input(-e1, 0.0));
            assert!((u_pos + u_neg).abs() < 1e-12, "not odd at e1 = {e1}");
            let expect = (k * 0.005 * e1).clamp(-15.0, 15.0);
            assert!(
                (u_pos - expect).abs() < 1e-9 * expect.abs().max(1.0),
                "{u_pos} vs {expect}"
            );
        }
        assert_eq!(c.current_ma(&input(0.0, 0.0)), 0.0);
    }

    #[test]
    fn dead_zone_when_xi_b_exceeds_w_m_squared() {
        let c = Amfc::new(
            0.005,
            2.4e-5,
            27370.0,
            30000.0,
            100.0,
            15.0,
            AmfcLaw::Linear,
        )
        .unwrap();
        assert_eq!(c.current_ma(&input(1e-3, 0.0)), 0.0);
        let relay =
            Amfc::new(0.005, 2.4e-5, 27370.0, 30000.0, 100.0, 15.0, AmfcLaw::Relay).unwrap();
        assert_eq!(relay.current_ma(&input(1e-3, 0.0)), 0.0);
    }

    #[test]
    fn infinite_theta_is_the_relay() {
        let inf = Amfc::new(
            0.005,
            2.4e-5,
            27370.0,
            1946.1,
            f64::INFINITY,
            15.0,
            AmfcLaw::Linear,
        )
        .unwrap();
        let relay = Amfc::new(0.005, 2.4e-5, 27370.0, 1946.1, 100.0, 15.0, AmfcLaw::Relay).unwrap();
        for &e1 in &[1e-9, -1e-9, 1e-3, -2e-3] {
            assert_eq!(
                inf.current_ma(&input(e1, 0.0)),
                relay.current_ma(&input(e1, 0.0))
            );
        }
        assert_eq!(inf.current_ma(&input(0.0, 0.0)), 0.0);
    }

    #[test]
    fn rejects_bad_gains() {
        let err =
            Amfc::new(0.005, 2.4e-5, 27370.0, 1946.1, -1.0, 15.0, AmfcLaw::Linear).unwrap_err();
        assert_eq!(
            err.to_string(),
            "amfc.theta must be > 0 (inf for the relay) (got -1)"
        );
        assert!(Amfc::new(
            f64::NAN,
            2.4e-5,
            27370.0,
            1946.1,
            1.0,
            15.0,
            AmfcLaw::Linear
        )
        .is_err());
    }
}
