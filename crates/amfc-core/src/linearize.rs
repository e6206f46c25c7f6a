//! Linearisation of the plant at a steady operating point (eqns 5-7): [`linearize`] gives K_q, K_c,
//! K_e, D, w_p, z_p and the state-space pair (A_p, B_p) for x_p = [v, dv/dt], u = i.
//!
//! ```text
//! Q_l ~ K_q i - K_c P_l,  K_q = K_i sqrt(Ps - sgn(i*) P_l*),  K_c = K_i |i*| / (2 sqrt(Ps - sgn(i*) P_l*))
//! F_l ~ D v,  D = dF_l/dv at v* = n C0 |v*|^(n-1),  K_e = K_c + C_t
//! exact:  A_p = [[0, 1], [-(4 beta/(V_t M)) (A^2 + K_e (B + D)), -((B + D)/M + 4 beta K_e / V_t)]]
//! paper:  w_p^2 = 4 beta A^2 / (V_t M),  2 z_p w_p = (B + D)/M + 4 beta K_e / V_t
//!         B_p = [0, w_p^2 K_q / A]
//! ```
//! The operating point for v* is the steady state under the load C0 (C(t) without its sinusoid;
//! a coefficient table's last value) and the external force F_ext* (its table's last value, 0
//! without one): P_l* = (B v* + F_l(v*) + F_ext*) / A, and i* solves Q_l(i*, P_l*) = A v* + C_t P_l*.

use nalgebra::{Matrix2, Vector2};

use crate::error::{check_finite, Error, Result};
use crate::plant::{sign, Servo};

/// A steady state of the plant: velocity, load pressure and the current that holds them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OperatingPoint {
    /// Velocity v* (m/s).
    pub velocity_m_per_s: f64,
    /// Load pressure P_l* (Pa).
    pub p_l_pa: f64,
    /// Current i* (mA).
    pub current_ma: f64,
}

/// The linearised coefficients and state-space model at an operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearization {
    /// The operating point.
    pub point: OperatingPoint,
    /// Flow gain K_q = dQ_l/di (m^3/(s mA)).
    pub k_q: f64,
    /// Flow-pressure coefficient K_c = -dQ_l/dP_l (m^5/(N s)).
    pub k_c: f64,
    /// Total flow-pressure coefficient K_e = K_c + C_t (m^5/(N s)).
    pub k_e: f64,
    /// Load damping D = dF_l/dv at v* (N s/m).
    pub d: f64,
    /// Hydraulic natural frequency in the paper's form, sqrt(4 beta A^2 / (V_t M)) (rad/s).
    pub w_p_rad_per_s: f64,
    /// Natural frequency of the exact A_p, sqrt(-A_p\[1,0\]) (rad/s).
    pub w_p_exact_rad_per_s: f64,
    /// Damping ratio z_p = -A_p\[1,1\] / (2 w_p), with the paper's w_p (dimensionless).
    pub z_p: f64,
    /// Exact A_p for x_p = [v, dv/dt] (rows in 1/s and 1/s^2).
    pub a_p: Matrix2<f64>,
    /// The paper's A_p: [[0, 1], [-w_p^2, -2 z_p w_p]].
    pub a_p_paper: Matrix2<f64>,
    /// B_p = [0, w_p^2 K_q / A] ((m/s^2)/mA per s, i.e. m/(s^3 mA)).
    pub b_p: Vector2<f64>,
}

/// The steady state at velocity `v_m_per_s` under the load's mean coefficient C0 (a table's
/// last value) and the external force's last value.
///
/// Errors with [`Error::UnreachableOperatingPoint`] when it needs |i*| > i_max or |P_l*| >= Ps.
pub fn operating_point(servo: &Servo, v_m_per_s: f64) -> Result<OperatingPoint> {
    check_finite("velocity_m_per_s", v_m_per_s)?;
    let p = &servo.params;
    let f_l = servo
        .load
        .force_with_coefficient_n(servo.load.coefficient, v_m_per_s);
    let f_ext = servo.load.nominal_external_force_n();
    let p_l = if f_ext == 0.0 {
        (p.viscous_damping_n_s_per_m * v_m_per_s + f_l) / p.piston_area_m2
    } else {
        (p.viscous_damping_n_s_per_m * v_m_per_s + f_l + f_ext) / p.piston_area_m2
    };
    let q = p.piston_area_m2 * v_m_per_s + p.leakage_m5_per_n_s * p_l;
    let drop = p.supply_pressure_pa - sign(q) * p_l;
    let unreachable = |current_ma: f64| Error::UnreachableOperatingPoint {
        velocity_m_per_s: v_m_per_s,
        current_ma,
        current_limit_ma: p.current_limit_ma,
        pressure_pa: p_l,
        supply_pressure_pa: p.supply_pressure_pa,
        max_velocity_m_per_s: max_steady_velocity_m_per_s(servo),
    };
    if p_l.abs() >= p.supply_pressure_pa || drop <= 0.0 {
        return Err(unreachable(f64::NAN));
    }
    let i = q / (p.flow_gain * drop.sqrt());
    if i.abs() > p.current_limit_ma {
        return Err(unreachable(i));
    }
    Ok(OperatingPoint {
        velocity_m_per_s: v_m_per_s,
        p_l_pa: p_l,
        current_ma: i,
    })
}

/// The largest steady speed the servo can hold (m/s, the same in both directions): the v > 0
/// whose steady state under the load's mean coefficient C0 needs the whole current limit,
///
/// ```text
/// K_i i_max sqrt(Ps - P_l*) = A v + C_t P_l*,   P_l* = (B v + C0 v^n) / A      (eqns 1-3 at rest)
/// ```
///
/// found by bisection (the flow the valve can pass falls with v, the flow v needs rises). With
/// no load, damping or leakage it is the free piston speed K_i i_max sqrt(Ps) / A, which bounds
/// it in every case. A command beyond it cannot be followed in steady state.
///
/// ```
/// # use amfc_core::linearize::{max_steady_velocity_m_per_s, operating_point};
/// # use amfc_core::plant::{LoadLaw, Servo, ServoParams};
/// let servo = Servo::new(ServoParams::paper(), LoadLaw::quadratic(4.9e6)).unwrap();
/// let v_max = max_steady_velocity_m_per_s(&servo);
/// assert!((v_max - 0.030753).abs() < 1e-6);
/// assert!(operating_point(&servo, 0.999 * v_max).is_ok());
/// assert!(operating_point(&servo, 1.001 * v_max).is_err());
/// ```
pub fn max_steady_velocity_m_per_s(servo: &Servo) -> f64 {
    let p = &servo.params;
    // The flow the valve passes at the current limit minus the flow v needs: falls with v.
    let excess = |v: f64| {
        let f_l = servo
            .load
            .force_with_coefficient_n(servo.load.coefficient, v);
        let p_l = (p.viscous_damping_n_s_per_m * v + f_l) / p.piston_area_m2;
        let drop = p.supply_pressure_pa - p_l;
        if drop > 0.0 {
            p.flow_gain * p.current_limit_ma * drop.sqrt()
                - (p.piston_area_m2 * v + p.leakage_m5_per_n_s * p_l)
        } else {
            -1.0
        }
    };
    let free = p.flow_gain * p.current_limit_ma * p.supply_pressure_pa.sqrt() / p.piston_area_m2;
    let (mut lo, mut hi) = (0.0, if free.is_finite() { free } else { f64::MAX });
    // Halving from f64::MAX down to a relative 1e-12 takes at most about 2100 steps.
    for _ in 0..2200 {
        if hi - lo <= 1e-12 * hi {
            break;
        }
        let mid = lo + 0.5 * (hi - lo);
        if excess(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Linearises the plant at the steady state of velocity `v_m_per_s` (eqns 5-7).
pub fn linearize(servo: &Servo, v_m_per_s: f64) -> Result<Linearization> {
    let point = operating_point(servo, v_m_per_s)?;
    let p = &servo.params;
    let root = (p.supply_pressure_pa - sign(point.current_ma) * point.p_l_pa).sqrt();
    let k_q = p.flow_gain * root;
    let k_c = p.flow_gain * point.current_ma.abs() / (2.0 * root);
    let k_e = k_c + p.leakage_m5_per_n_s;
    let n = servo.load.exponent;
    let c0 = servo.load.coefficient;
    let d = if v_m_per_s == 0.0 {
        // dF/dv at 0: 0 for n > 1, C0 for n = 1, unbounded for n < 1.
        if n > 1.0 {
            0.0
        } else if (n - 1.0).abs() < 1e-15 {
            c0
        } else if c0 == 0.0 {
            0.0
        } else {
            return Err(Error::Inconsistent {
                field: "load.exponent".into(),
                message: format!(
                    "the load F = C |v|^n with n = {n} < 1 has no finite slope at v* = 0, so it cannot be linearised there"
                ),
            });
        }
    } else {
        n * c0 * v_m_per_s.abs().powf(n - 1.0)
    };
    let a = p.piston_area_m2;
    let m = p.mass_kg;
    let stiff = 4.0 * p.bulk_modulus_pa / p.total_volume_m3;
    let b_total = p.viscous_damping_n_s_per_m + d;
    let a21 = -(stiff / m) * (a * a + k_e * b_total);
    let a22 = -(b_total / m + stiff * k_e);
    let w_p = p.hydraulic_natural_frequency_rad_per_s();
    let z_p = -a22 / (2.0 * w_p);
    let a_p = Matrix2::new(0.0, 1.0, a21, a22);
    let a_p_paper = Matrix2::new(0.0, 1.0, -w_p * w_p, a22);
    let b_p = Vector2::new(0.0, w_p * w_p * k_q / a);
    Ok(Linearization {
        point,
        k_q,
        k_c,
        k_e,
        d,
        w_p_rad_per_s: w_p,
        w_p_exact_rad_per_s: (-a21).sqrt(),
        z_p,
        a_p,
        a_p_paper,
        b_p,
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use crate::plant::{LoadLaw, PlantState, ServoParams};
    use approx::assert_relative_eq;

    fn servo(c: f64) -> Servo {
        Servo::new(ServoParams::paper(), LoadLaw::quadratic(c)).unwrap()
    }

    /// The map (v, P_l, i) -> (v, a) = (v, dv/dt): x_p = [v, a] has dx_p/dt = [a, da/dt], and
    /// da/dt = d/dt (A P_l - B v - F_l)/M is linear in (v, P_l, i) near the operating point.
    /// Check A_p, B_p against central differences of the exact nonlinear right-hand side.
    fn check_against_finite_differences(s: &Servo, v_star: f64) {
        let lin = linearize(s, v_star).unwrap();
        let op = lin.point;
        // Steady state: the derivatives vanish.
        let (dv, dp) = s.derivatives(
            0.0,
            PlantState {
                v_m_per_s: op.velocity_m_per_s,
                p_l_pa: op.p_l_pa,
            },
            op.current_ma,
        );
        assert!(dv.abs() < 1e-9, "dv/dt at the operating point = {dv}");
        assert!(dp.abs() < 1e-3, "dP/dt at the operating point = {dp}");
        // Jacobian of the nonlinear plant in (v, P_l) and in i by central differences.
        let f = |v: f64, pl: f64, i: f64| {
            s.derivatives(
                0.0,
                PlantState {
                    v_m_per_s: v,
                    p_l_pa: pl,
                },
                i,
            )
        };
        let hv = 1e-7;
        let hp = 1.0;
        let hi = 1e-6;
        let (dvv_p, dpv_p) = f(op.velocity_m_per_s + hv, op.p_l_pa, op.current_ma);
        let (dvv_m, dpv_m) = f(op.velocity_m_per_s - hv, op.p_l_pa, op.current_ma);
        let (dvp_p, dpp_p) = f(op.velocity_m_per_s, op.p_l_pa + hp, op.current_ma);
        let (dvp_m, dpp_m) = f(op.velocity_m_per_s, op.p_l_pa - hp, op.current_ma);
        let (_, dpi_p) = f(op.velocity_m_per_s, op.p_l_pa, op.current_ma + hi);
        let (_, dpi_m) = f(op.velocity_m_per_s, op.p_l_pa, op.current_ma - hi);
        let j11 = (dvv_p - dvv_m) / (2.0 * hv);
        let j12 = (dvp_p - dvp_m) / (2.0 * hp);
        let j21 = (dpv_p - dpv_m) / (2.0 * hv);
        let j22 = (dpp_p - dpp_m) / (2.0 * hp);
        let j2i = (dpi_p - dpi_m) / (2.0 * hi);
        // In x_p = [v, a] with a = j11 v + j12 P: da/dt = j11 a + j12 (j21 v + j22 P + j2i i)
        // and P = (a - j11 v)/j12, so A_p[1,0] = j12 j21 - j22 j11, A_p[1,1] = j11 + j22, B_p[1] = j12 j2i.
        let a21 = j12 * j21 - j22 * j11;
        let a22 = j11 + j22;
        let b2 = j12 * j2i;
        assert_relative_eq!(lin.a_p[(1, 0)], a21, max_relative = 1e-6);
        assert_relative_eq!(lin.a_p[(1, 1)], a22, max_relative = 1e-5, epsilon = 1e-9);
        assert_relative_eq!(lin.b_p[1], b2, max_relative = 1e-6);
        assert_relative_eq!(lin.a_p[(0, 1)], 1.0);
    }

    #[test]
    fn linearisation_matches_finite_differences_of_the_nonlinear_plant() {
        for &(c, v) in &[
            (4.9e6, 0.015),
            (0.0, 0.015),
            (9.8e6, 0.01),
            (4.9e6, -0.012),
            (0.0, 0.0),
        ] {
            check_against_finite_differences(&servo(c), v);
        }
    }

    #[test]
    fn paper_design_point_gives_reconstruction_section_3() {
        let lin = linearize(&servo(4.9e6), 0.0).unwrap();
        assert_relative_eq!(lin.w_p_rad_per_s, 182.11, max_relative = 5e-5);
        // K_q at P_l = 0: K_i sqrt(Ps).
        assert_relative_eq!(lin.k_q, 1.62e-9 * 6.86e6f64.sqrt(), max_relative = 1e-14);
        assert_relative_eq!(lin.d, 0.0);
        // z_p at D = 0, K_e = C_t (eqn 43's z_p,min).
        assert_relative_eq!(lin.z_p, 0.00501, max_relative = 2e-3);
        // The paper's w_p^2 drops K_e (B + D)/A^2: below 1e-3 at D = 0, 0.13 at fig4a's operating point.
        let rel = |l: &Linearization| l.w_p_exact_rad_per_s.powi(2) / l.w_p_rad_per_s.powi(2) - 1.0;
        assert!(rel(&lin) < 1e-3);
        let at_fig4a = linearize(&servo(4.9e6), 0.015).unwrap();
        assert_relative_eq!(rel(&at_fig4a), 0.13, max_relative = 0.05);
        // B_p exact equals the paper's form.
        let s = servo(4.9e6);
        let p = s.params;
        let exact_b2 = 4.0 * p.bulk_modulus_pa * p.piston_area_m2 * at_fig4a.k_q
            / (p.total_volume_m3 * p.mass_kg);
        assert_relative_eq!(at_fig4a.b_p[1], exact_b2, max_relative = 1e-14);
    }

    #[test]
    fn unreachable_operating_points_say_what_they_would_need() {
        // 0.1 m/s at C = 9.8e6 needs 98 kN, far beyond A Ps = 10.4 kN.
        let err = linearize(&servo(9.8e6), 0.1).unwrap_err();
        assert!(
            matches!(err, Error::UnreachableOperatingPoint { .. }),
            "{err}"
        );
        // At C = 0, 0.05 m/s needs a current above 15 mA.
        let err = operating_point(&servo(0.0), 0.05).unwrap_err();
        match err {
            Error::UnreachableOperatingPoint { current_ma, .. } => assert!(current_ma > 15.0),
            other => panic!("unexpected {other}"),
        }
    }

    #[test]
    fn the_largest_steady_velocity_is_the_edge_of_the_reachable_points() {
        // With no load, damping or leakage it is the free piston speed K_i i_max sqrt(Ps) / A.
        let params = ServoParams {
            viscous_damping_n_s_per_m: 0.0,
            leakage_m5_per_n_s: 0.0,
            ..ServoParams::paper()
        };
        let bare = Servo::new(params, LoadLaw::quadratic(0.0)).unwrap();
        let free = 1.62e-9 * 15.0 * 6.86e6f64.sqrt() / 1.52e-3;
        assert_relative_eq!(
            max_steady_velocity_m_per_s(&bare),
            free,
            max_relative = 1e-10
        );
        assert_relative_eq!(free, 0.041872, max_relative = 1e-4);
        // Under a load, the current at the limit holds exactly that speed, in both directions.
        for c in [0.0, 4.9e6, 9.8e6] {
            let s = servo(c);
            let v = max_steady_velocity_m_per_s(&s);
            assert!(v > 0.0 && v <= free, "{v}");
            let i = operating_point(&s, 0.999_999 * v).unwrap().current_ma;
            assert_relative_eq!(i, 15.0, max_relative = 1e-5);
            assert!(operating_point(&s, -0.999_999 * v).is_ok());
            assert!(operating_point(&s, 1.000_001 * v).is_err());
        }
        // Extreme values give a finite bound, never NaN.
        let huge = ServoParams {
            flow_gain: 1e300,
            supply_pressure_pa: 1e300,
            ..ServoParams::paper()
        };
        let v = max_steady_velocity_m_per_s(&Servo::new(huge, LoadLaw::quadratic(0.0)).unwrap());
        assert!(v.is_finite() && v > 0.0, "{v}");
    }

    #[test]
    fn an_unreachable_point_gives_the_largest_steady_velocity() {
        // amfc.linearize(s, 1e3): far beyond what the supply can hold against the load.
        let msg = linearize(&servo(4.9e6), 1e3).unwrap_err().to_string();
        assert_eq!(
            msg,
            "operating point v* = 1000 m/s is unreachable: it needs a load pressure P_l* = 3.2237e15 Pa, \
             beyond the supply; the largest steady speed \
             the supply (plant.supply_pressure_pa = 6860000 Pa) can drive against the load with the current \
             at plant.current_limit_ma = 15 mA is 0.030753 m/s"
        );
        assert!(!msg.contains("NaN"), "{msg}");
        // Beyond the current limit, with no load: the bound is near the free speed.
        let msg = operating_point(&servo(0.0), 0.05).unwrap_err().to_string();
        assert!(
            msg.starts_with("operating point v* = 0.05 m/s is unreachable: it needs i* = "),
            "{msg}"
        );
        assert!(msg.contains("beyond the current limit"), "{msg}");
        assert_eq!(
            msg,
            "operating point v* = 0.05 m/s is unreachable: it needs i* = 17.916 mA (at P_l* = 2901.3 Pa), beyond the current limit; the largest steady speed the supply (plant.supply_pressure_pa = 6860000 Pa) can drive against the load with the current at plant.current_limit_ma = 15 mA is 0.041864 m/s"
        );
    }

    #[test]
    fn reference_velocity_needs_the_currents_of_reconstruction_section_2() {
        // "v_ref = 0.015 needs 5.4 mA at C = 0 and 6.1 mA at C = 9.8e6".
        assert_relative_eq!(
            operating_point(&servo(0.0), 0.015).unwrap().current_ma,
            5.4,
            max_relative = 0.01
        );
        assert_relative_eq!(
            operating_point(&servo(9.8e6), 0.015).unwrap().current_ma,
            6.1,
            max_relative = 0.01
        );
    }
}
