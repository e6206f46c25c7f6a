//! The AMFC design of eqns 26-43 and the ultimate bound of eqn 29: [`AmfcDesign::compute`].
//!
//! Everything in the report is computed from the parameters, never typed in (docs/model.md §3, §8).
//! A design whose Qtilde is not positive definite is reported as such, with its eigenvalues; it is
//! not an error (the paper's own design is in that state), but it is never hidden: see
//! [`AmfcDesign::warnings`].
//!
//! ```text
//! K_q,min = K_i sqrt(Ps (1 - C_p)),  K_q,max = K_i sqrt(Ps (1 + C_p))                    (32, 33)
//! xi_b = max_Kq |w_m^2 (1 - Z1^2 K_q / A)|                                                (26, 31)
//! z_p,min = (C_t/A) sqrt(beta M/V_t) + (B/(4A)) sqrt(V_t/(beta M)),  Z2min = z_p,min / z_m (42, 43)
//! q22 > (q11/K_a)(1 - Z1 Z2min)/(Z1 Z2min)                                                (41)
//! A_m^T P + P A_m = -Q,  Qtilde = Q - (P dA + dA^T P),  dA = A_p(Z1, Z2) - A_m            (18, 21)
//! k = theta (w_m^2 - xi_b),  G = b k p22 dt,  b = w_p^2 K_i sqrt(Ps) / A                  (4.2)
//! ```

mod diagnose;
mod report;
pub mod warning;

pub use report::NamedDesign;
pub use warning::{DesignWarning, DESIGN_WARNING_IDS};

pub use report::DesignReport;

use nalgebra::{DMatrix, Matrix2, Vector2};

use crate::control::AmfcGains;
use crate::error::{check_finite, check_non_negative, check_positive, Error, Result};
use crate::format::Num;
use crate::lyap::lyap;
use crate::model::{ModelMatrices, ReferenceModel};
use crate::plant::Servo;
use crate::reference::Reference;
use crate::rk4::rk4_step;

/// The paper's q22 (docs/model.md §8): gives p22 = 2.4e-5 to 12 digits with q11 = 274.
pub const PAPER_Q22: f64 = 0.001_424_395_856_54;

/// How the Lyapunov matrix P is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LyapunovWeight {
    /// Solve `A_m^T P + P A_m = -Q` for a symmetric positive definite Q (the paper: diag(274, q22)).
    Q(Matrix2<f64>),
    /// Use P as given (symmetric positive definite); Q is then -(A_m^T P + P A_m).
    P(Matrix2<f64>),
}

/// The AMFC design settings of docs/model.md §8.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmfcSettings {
    /// Slope theta of the law's linear portion (mA per unit of s); `> 0`, infinity gives the relay.
    pub theta: f64,
    /// xi_b in use (1/s^2): `Some(value)` (the paper's printed 1946.1), or `None` for eqn 26.
    pub xi_b: Option<f64>,
    /// Q or P.
    pub weight: LyapunovWeight,
    /// Z1 used by the design: `Some(value)` (the paper's printed 1.1) or `None` for w_p / w_m.
    pub z1: Option<f64>,
    /// Upper end Z2max of the Z2 range of the design check (default 5).
    pub z2_max: f64,
    /// Pressure ratio bound C_p of eqn 32: |P_l| / Ps <= C_p, in (0, 1); the paper's 0.66666.
    pub pressure_ratio_bound: f64,
}

impl AmfcSettings {
    /// The paper's design (docs/model.md §2, §8).
    pub fn paper() -> Self {
        AmfcSettings {
            theta: 100.0,
            xi_b: Some(1946.1),
            weight: LyapunovWeight::Q(Matrix2::new(274.0, 0.0, 0.0, PAPER_Q22)),
            z1: Some(1.1),
            z2_max: 5.0,
            pressure_ratio_bound: 0.66666,
        }
    }

    /// Validates the settings on their own (the checks that need the plant are in [`AmfcDesign::compute`]).
    pub fn validate(&self) -> Result<()> {
        if !(self.theta > 0.0) {
            return Err(Error::out_of_range(
                "amfc.theta",
                "> 0 (inf for the relay)",
                self.theta,
            ));
        }
        if let Some(xi_b) = self.xi_b {
            check_non_negative("amfc.xi_b", xi_b)?;
        }
        if let Some(z1) = self.z1 {
            check_positive("amfc.z1", z1)?;
        }
        check_positive("amfc.z2_max", self.z2_max)?;
        let c_p = self.pressure_ratio_bound;
        if !(c_p > 0.0 && c_p < 1.0) {
            return Err(Error::out_of_range(
                "amfc.pressure_ratio_bound",
                "in (0, 1)",
                c_p,
            ));
        }
        check_positive_definite(&self.weight)
    }
}

/// Q (from `amfc.q11`, `amfc.q12`, `amfc.q22`) or P (`amfc.p`) finite, symmetric and positive
/// definite. A Q that is not names the entry that makes it so: q11 or q22 when not > 0, else
/// q12 (q12^2 >= q11 q22).
fn check_positive_definite(weight: &LyapunovWeight) -> Result<()> {
    let (name, m) = match weight {
        LyapunovWeight::Q(q) => ("amfc.q", q),
        LyapunovWeight::P(p) => ("amfc.p", p),
    };
    for x in m.iter() {
        check_finite(name, *x)?;
    }
    let asym = (m[(0, 1)] - m[(1, 0)]).abs();
    if asym > 1e-12 * m.norm() {
        return Err(Error::Inconsistent {
            field: name.into(),
            message: format!(
                "must be symmetric (got off-diagonal entries {} and {})",
                m[(0, 1)],
                m[(1, 0)]
            ),
        });
    }
    let min_eig = m.symmetric_eigenvalues().min();
    if min_eig > 0.0 {
        return Ok(());
    }
    let n = crate::Num;
    let shown = format!(
        "[[{}, {}], [{}, {}]]",
        n(m[(0, 0)]),
        n(m[(0, 1)]),
        n(m[(1, 0)]),
        n(m[(1, 1)])
    );
    Err(match weight {
        LyapunovWeight::Q(q) => {
            let (field, value) = if !(q[(0, 0)] > 0.0) {
                ("amfc.q11", q[(0, 0)])
            } else if !(q[(1, 1)] > 0.0) {
                ("amfc.q22", q[(1, 1)])
            } else {
                ("amfc.q12", q[(0, 1)])
            };
            Error::Culprit {
                field: field.into(),
                value,
                message: format!(
                    "makes Q = [[q11, q12], [q12, q22]] = {shown} not positive definite (smallest eigenvalue {}); Q needs q11 > 0, q22 > 0 and q12^2 < q11 q22",
                    n(min_eig)
                ),
            }
        }
        LyapunovWeight::P(_) => Error::Inconsistent {
            field: name.into(),
            message: format!(
                "P = {shown} is not positive definite (smallest eigenvalue {}); P = [[p11, p12], [p12, p22]] needs p11 > 0, p22 > 0 and p12^2 < p11 p22",
                n(min_eig)
            ),
        },
    })
}

/// Qtilde at one value of Z2, with its eigenvalues.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QtildeAt {
    /// Z2 = z_p / z_m.
    pub z2: f64,
    /// Qtilde = Q - (P dA + dA^T P).
    pub qtilde: Matrix2<f64>,
    /// Its eigenvalues, ascending.
    pub eigenvalues: [f64; 2],
}

impl QtildeAt {
    /// True when both eigenvalues are > 0.
    pub fn is_positive_definite(&self) -> bool {
        self.eigenvalues[0] > 0.0
    }
}

/// The ultimate bound of eqn 29 (docs/model.md §1), when it exists.
#[derive(Debug, Clone, PartialEq)]
pub enum UltimateBound {
    /// Qtilde is not positive definite over the Z2 range, so the Lyapunov argument gives no bound.
    None {
        /// Why, with the eigenvalue that fails.
        reason: String,
    },
    /// The bound, from the constants below.
    Exists {
        /// max |r| (m/s).
        xi_r: f64,
        /// max ||x_m|| along the model's response (mixes m/s and m/s^2, as the paper does).
        xi_x: f64,
        /// max over the uncertainty box of the norm of dA's second row.
        xi_a: f64,
        /// c = w_m^2 xi_r + xi_a xi_x.
        c: f64,
        /// b_min = w_p^2 K_q,min / A.
        b_min: f64,
        /// Smallest eigenvalue of Qtilde over the Z2 range.
        lambda_min_qtilde: f64,
        /// Radius of the error ball, rho = c / sqrt(2 b_min k lambda_min(Qtilde)).
        rho: f64,
        /// The level set e^T P e <= lambda_max(P) rho^2 that the error ultimately enters.
        v_level: f64,
        /// True when the ball reaches outside the law's unsaturated region |f_e| < u_max / k,
        /// where the derivation does not hold.
        vacuous: bool,
    },
}

/// The whole AMFC design report, and the gains the controller uses.
#[derive(Debug, Clone, PartialEq)]
pub struct AmfcDesign {
    /// Plant natural frequency w_p = sqrt(4 beta A^2 / (V_t M)) (rad/s).
    pub w_p_rad_per_s: f64,
    /// Model natural frequency w_m (rad/s).
    pub w_m_rad_per_s: f64,
    /// Model damping ratio z_m.
    pub z_m: f64,
    /// w_p / w_m computed from the plant.
    pub z1_computed: f64,
    /// Z1 used by the design (printed or computed).
    pub z1: f64,
    /// K_q range of eqn 33 (m^3/(s mA)).
    pub k_q_min: f64,
    /// Upper end of the K_q range (m^3/(s mA)).
    pub k_q_max: f64,
    /// Eqn 31's condition Z1 < sqrt(A / K_q,max): its right-hand side.
    pub z1_limit: f64,
    /// xi_b from eqn 26 over the K_q range (1/s^2).
    pub xi_b_eqn26: f64,
    /// xi_b in use (1/s^2).
    pub xi_b: f64,
    /// z_p,min of eqn 43 (K_e = C_t, D = 0).
    pub z_p_min: f64,
    /// Z2min = z_p,min / z_m.
    pub z2_min: f64,
    /// Z2max of the design check.
    pub z2_max: f64,
    /// Eqn 41's lower bound on q22 (with the Q's q11).
    pub q22_bound: f64,
    /// Q (given, or implied by a given P).
    pub q: Matrix2<f64>,
    /// P, the solution of A_m^T P + P A_m = -Q (or as given).
    pub p: Matrix2<f64>,
    /// Qtilde at Z2min, at Z2 = 1 and at Z2max.
    pub qtilde: [QtildeAt; 3],
    /// theta.
    pub theta: f64,
    /// Effective gain k = theta (w_m^2 - xi_b) (mA per unit f_e); infinity for the relay.
    pub effective_gain: f64,
    /// b = w_p^2 K_i sqrt(Ps) / A, the plant's input gain at P_l = 0 (m/(s^3 mA)).
    pub b_nominal: f64,
    /// Controller period used for G (s).
    pub controller_period_s: f64,
    /// Sampled fast-loop gain G = b k p22 dt (stable held for G < 2).
    pub fast_loop_gain: f64,
    /// The ultimate bound of eqn 29.
    pub ultimate_bound: UltimateBound,
    /// Current limit u_max (mA).
    pub u_max_ma: f64,
}

/// A plant other than the servo as the AMFC's design reads it (docs/model.md §3, a user's own,
/// linearised by its user): for x_p = [v, dv/dt] near the operating region,
///
/// ```text
/// d²v/dt² = -w_p² v - 2 z_p w_p dv/dt + b u,   z_p >= z_p,min,   b in [b_min, b_max]
/// ```
///
/// The design treats it as the servo with A = 1 and K_q = b / w_p² (eqns 26, 31, 33): so its
/// report's `k_q_min` and `k_q_max` are b_min / w_p² and b_max / w_p².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearPlant {
    /// Natural frequency w_p (rad/s), > 0.
    pub natural_frequency_rad_per_s: f64,
    /// The least damping ratio z_p,min over the operating region, >= 0.
    pub damping_ratio_min: f64,
    /// The input gain's least value b_min (m/s^3 per unit of input, mA for a valve), > 0.
    pub input_gain_min: f64,
    /// Its largest value b_max, >= b_min.
    pub input_gain_max: f64,
    /// Its value where the fast-loop gain G is given, b (the operating point's).
    pub input_gain_nominal: f64,
    /// The input's limit u_max (in the input's unit: mA for a valve, V for a motor), > 0.
    pub input_limit: f64,
}

impl LinearPlant {
    /// Checks every value: finite, positive where the design divides by it, b_min <= b_max.
    pub fn validate(&self) -> Result<()> {
        check_positive("w_p", self.natural_frequency_rad_per_s)?;
        check_non_negative("z_p,min", self.damping_ratio_min)?;
        check_positive("b_min", self.input_gain_min)?;
        check_positive("b_max", self.input_gain_max)?;
        check_positive("b", self.input_gain_nominal)?;
        check_positive("u_max", self.input_limit)?;
        if self.input_gain_max < self.input_gain_min {
            return Err(Error::out_of_range(
                "b_max",
                format!(">= b_min = {}", Num(self.input_gain_min)),
                self.input_gain_max,
            ));
        }
        Ok(())
    }
}

/// What the design needs of the plant, in the servo's terms (eqns 26-43): for a
/// [`LinearPlant`], A = 1 and K_q = b / w_p².
struct PlantTerms<'a> {
    w_p: f64,
    area: f64,
    k_q_min: f64,
    k_q_max: f64,
    z_p_min: f64,
    b_nominal: f64,
    u_max: f64,
    /// The servo, for messages that name its keys; None for a linear plant.
    servo: Option<(&'a crate::plant::ServoParams, f64, f64)>,
}

impl AmfcDesign {
    /// Computes the design report for the servo, model and settings.
    ///
    /// `reference`, `dt_s` and `duration_s` give xi_r and xi_x of the ultimate bound (the model's
    /// response over the horizon, sampled at dt); `controller_period_s` gives G.
    pub fn compute(
        servo: &Servo,
        model: &ReferenceModel,
        settings: &AmfcSettings,
        reference: &Reference,
        dt_s: f64,
        duration_s: f64,
        controller_period_s: f64,
    ) -> Result<Self> {
        settings.validate()?;
        let sp = &servo.params;
        let area = sp.piston_area_m2;
        let w_p = sp.hydraulic_natural_frequency_rad_per_s();
        if !(w_p.is_finite() && w_p > 0.0) {
            return Err(diagnose::w_p_not_finite(sp, w_p));
        }
        let c_p = settings.pressure_ratio_bound;
        let k_q_min = sp.flow_gain * (sp.supply_pressure_pa * (1.0 - c_p)).sqrt();
        let k_q_max = sp.flow_gain * (sp.supply_pressure_pa * (1.0 + c_p)).sqrt();
        let beta = sp.bulk_modulus_pa;
        let (m, v_t) = (sp.mass_kg, sp.total_volume_m3);
        let leakage_term = (sp.leakage_m5_per_n_s / area) * (beta * m / v_t).sqrt();
        let viscous_term =
            (sp.viscous_damping_n_s_per_m / (4.0 * area)) * (v_t / (beta * m)).sqrt();
        let terms = PlantTerms {
            w_p,
            area,
            k_q_min,
            k_q_max,
            z_p_min: leakage_term + viscous_term,
            b_nominal: w_p * w_p * sp.flow_gain * sp.supply_pressure_pa.sqrt() / area,
            u_max: sp.current_limit_ma,
            servo: Some((sp, leakage_term, viscous_term)),
        };
        Self::from_terms(
            &terms,
            model,
            settings,
            reference,
            dt_s,
            duration_s,
            controller_period_s,
        )
    }

    /// The design for a user's own plant, linearised by its user ([`LinearPlant`]), with the
    /// same model, settings and horizon as [`AmfcDesign::compute`] (the settings' C_p is the
    /// servo's and plays no part here; Z1 defaults to w_p / w_m).
    pub fn for_linear_plant(
        plant: &LinearPlant,
        model: &ReferenceModel,
        settings: &AmfcSettings,
        reference: &Reference,
        dt_s: f64,
        duration_s: f64,
        controller_period_s: f64,
    ) -> Result<Self> {
        settings.validate()?;
        plant.validate()?;
        let w_p = plant.natural_frequency_rad_per_s;
        let w_p2 = w_p * w_p;
        let terms = PlantTerms {
            w_p,
            area: 1.0,
            k_q_min: plant.input_gain_min / w_p2,
            k_q_max: plant.input_gain_max / w_p2,
            z_p_min: plant.damping_ratio_min,
            b_nominal: plant.input_gain_nominal,
            u_max: plant.input_limit,
            servo: None,
        };
        Self::from_terms(
            &terms,
            model,
            settings,
            reference,
            dt_s,
            duration_s,
            controller_period_s,
        )
    }

    /// Eqns 26-43 and 29 from the plant's terms.
    fn from_terms(
        plant: &PlantTerms<'_>,
        model: &ReferenceModel,
        settings: &AmfcSettings,
        reference: &Reference,
        dt_s: f64,
        duration_s: f64,
        controller_period_s: f64,
    ) -> Result<Self> {
        let (w_p, area, k_q_min, k_q_max) = (plant.w_p, plant.area, plant.k_q_min, plant.k_q_max);
        let k_a = model.k_a();
        let k_b = model.k_b();
        let w_m = model.natural_frequency_rad_per_s();
        let z_m = model.damping_ratio();
        let z1_computed = w_p / w_m;
        let z1 = settings.z1.unwrap_or(z1_computed);
        let x_min = z1 * z1 * k_q_min / area;
        let x_max = z1 * z1 * k_q_max / area;
        let xi_b_eqn26 = k_a * (1.0 - x_min).abs().max((1.0 - x_max).abs());
        let xi_b = settings.xi_b.unwrap_or(xi_b_eqn26);
        if !xi_b.is_finite() {
            return Err(match plant.servo {
                Some((sp, _, _)) => diagnose::xi_b_not_finite(sp, z1, k_q_max, xi_b),
                None => Error::out_of_range("amfc.xi_b", "finite (eqn 26)", xi_b),
            });
        }
        let z_p_min = plant.z_p_min;
        let z2_min = z_p_min / z_m;
        // Not `<`: a NaN Z2min (0 x inf in a term) is no design either.
        if !(z2_min <= settings.z2_max) {
            return Err(match plant.servo {
                Some((sp, leakage_term, viscous_term)) => {
                    diagnose::z2_min_too_large(sp, z_m, leakage_term, viscous_term, settings.z2_max)
                }
                None => Error::Inconsistent {
                    field: "amfc.z2_max".into(),
                    message: format!(
                        "Z2min = z_p,min / z_m = {} / {} = {} exceeds amfc.z2_max = {}",
                        Num(z_p_min),
                        Num(z_m),
                        Num(z2_min),
                        Num(settings.z2_max)
                    ),
                },
            });
        }
        let a_m = model.a_m();
        let (q, p) = match settings.weight {
            LyapunovWeight::Q(q) => {
                let a = DMatrix::from_column_slice(2, 2, a_m.transpose().as_slice());
                let qd = DMatrix::from_column_slice(2, 2, q.as_slice());
                let p = lyap(&a, &qd).map_err(|e| Error::Inconsistent {
                    field: "amfc.q".into(),
                    message: format!(
                        "cannot solve A_m^T P + P A_m = -Q for P: {e} (A_m from model.natural_frequency_rad_per_s = {} and model.damping_ratio = {})",
                        crate::Num(w_m),
                        crate::Num(z_m)
                    ),
                })?;
                let p = Matrix2::from_column_slice(p.as_slice());
                // Symmetrise away rounding so f_e uses one p12.
                (q, (p + p.transpose()) * 0.5)
            }
            LyapunovWeight::P(p) => (-(a_m.transpose() * p + p * a_m), p),
        };
        let q22_bound = (q[(0, 0)] / k_a) * (1.0 - z1 * z2_min) / (z1 * z2_min);
        let qtilde_at = |z2: f64| {
            let a_p = Matrix2::new(0.0, 1.0, -z1 * z1 * k_a, -z1 * z2 * k_b);
            let da = a_p - a_m;
            let qt = q - (p * da + da.transpose() * p);
            let qt = (qt + qt.transpose()) * 0.5;
            let e = qt.symmetric_eigenvalues();
            let (lo, hi) = if e[0] <= e[1] {
                (e[0], e[1])
            } else {
                (e[1], e[0])
            };
            QtildeAt {
                z2,
                qtilde: qt,
                eigenvalues: [lo, hi],
            }
        };
        let qtilde = [
            qtilde_at(z2_min),
            qtilde_at(1.0),
            qtilde_at(settings.z2_max),
        ];
        let theta = settings.theta;
        let margin = k_a - xi_b;
        let effective_gain = if margin <= 0.0 {
            0.0
        } else if theta.is_infinite() {
            f64::INFINITY
        } else {
            theta * margin
        };
        let b_nominal = plant.b_nominal;
        let fast_loop_gain = b_nominal * effective_gain * p[(1, 1)] * controller_period_s;
        let u_max = plant.u_max;

        // Ultimate bound (eqns 29-30 as re-derived in docs/model.md §1). Qtilde is affine in Z2,
        // so its ends decide definiteness over the range.
        let ends = [qtilde[0], qtilde[2]];
        let worst = if ends[0].eigenvalues[0] <= ends[1].eigenvalues[0] {
            ends[0]
        } else {
            ends[1]
        };
        let ultimate_bound = if !worst.is_positive_definite() {
            UltimateBound::None {
                reason: format!(
                    "Qtilde is not positive definite over Z2 in [{z2_min:.6}, {}]: eigenvalues {:.6e}, {:.6e} at Z2 = {:.6}",
                    settings.z2_max, worst.eigenvalues[0], worst.eigenvalues[1], worst.z2
                ),
            }
        } else if !(effective_gain > 0.0) || effective_gain.is_infinite() {
            UltimateBound::None {
                reason: if effective_gain.is_infinite() {
                    "the relay (theta = inf) has no unsaturated region, where the bound is derived"
                        .into()
                } else {
                    format!("xi_b = {xi_b} >= w_m^2 = {k_a}: the law gives u = 0")
                },
            }
        } else {
            let (xi_r, xi_x) = model_extent(model, reference, dt_s, duration_s);
            let row = |z2: f64| Vector2::new((z1 * z1 - 1.0) * k_a, (z1 * z2 - 1.0) * k_b).norm();
            let xi_a = row(z2_min).max(row(settings.z2_max));
            let c = k_a * xi_r + xi_a * xi_x;
            let b_min = w_p * w_p * k_q_min / area;
            let lambda_min = worst.eigenvalues[0];
            let rho = c / (2.0 * b_min * effective_gain * lambda_min).sqrt();
            let lambda_max_p = p.symmetric_eigenvalues().max();
            let f_e_reach = rho * Vector2::new(p[(0, 1)], p[(1, 1)]).norm();
            UltimateBound::Exists {
                xi_r,
                xi_x,
                xi_a,
                c,
                b_min,
                lambda_min_qtilde: lambda_min,
                rho,
                v_level: lambda_max_p * rho * rho,
                vacuous: f_e_reach >= u_max / effective_gain,
            }
        };

        Ok(AmfcDesign {
            w_p_rad_per_s: w_p,
            w_m_rad_per_s: w_m,
            z_m,
            z1_computed,
            z1,
            k_q_min,
            k_q_max,
            z1_limit: (area / k_q_max).sqrt(),
            xi_b_eqn26,
            xi_b,
            z_p_min,
            z2_min,
            z2_max: settings.z2_max,
            q22_bound,
            q,
            p,
            qtilde,
            theta,
            effective_gain,
            b_nominal,
            controller_period_s,
            fast_loop_gain,
            ultimate_bound,
            u_max_ma: u_max,
        })
    }

    /// Whether Qtilde is positive definite over the whole Z2 range (the Lyapunov sufficient condition).
    pub fn qtilde_positive_definite(&self) -> bool {
        self.qtilde[0].is_positive_definite() && self.qtilde[2].is_positive_definite()
    }

    /// The gains of the law (eqn 28) this design gives: P's second column (p12, p22), the margin
    /// w_m^2 - xi_b, theta and u_max.
    pub fn gains(&self) -> Result<AmfcGains> {
        Ok(AmfcGains::new(
            self.p[(0, 1)],
            self.p[(1, 1)],
            self.w_m_rad_per_s.powi(2),
            self.xi_b,
            self.theta,
            self.u_max_ma,
        )?)
    }

    /// Everything a user must not miss: a Qtilde that is not positive definite, G >= 2 (the
    /// sampled fast loop chatters), xi_b >= w_m^2 (no control), Z1 beyond eqn 31's limit. One
    /// message each, with its numbers, as `amfc design` prints them, and its stable id
    /// ([`DESIGN_WARNING_IDS`]; one id may have several messages, Qtilde at each end of the Z2
    /// range).
    pub fn warnings(&self) -> Vec<DesignWarning> {
        let mut w = Vec::new();
        for issue in self.issues() {
            let id = issue.id();
            let mut push = |message: String| w.push(DesignWarning { id, message });
            match issue {
                Issue::QtildeIndefinite(at) => {
                    for at in at {
                        push(format!(
                            "Qtilde is not positive definite at Z2 = {:.6} (eigenvalues {:.6e}, {:.6e}): the Lyapunov sufficient condition is not met",
                            at.z2, at.eigenvalues[0], at.eigenvalues[1]
                        ));
                    }
                }
                Issue::FastLoopChatters => push(format!(
                    "fast-loop gain G = b k p22 dt = {:.4} >= 2: the sampled acceleration loop is unstable and the current will chatter; lower theta or p22, or shorten the controller period",
                    self.fast_loop_gain
                )),
                Issue::NoControl => push(format!(
                    "xi_b = {} >= w_m^2 = {}: the min-max law gives u = 0 (eqn 27)",
                    Num(self.xi_b),
                    Num(self.w_m_rad_per_s.powi(2))
                )),
                Issue::Z1BeyondEqn31 => push(format!(
                    "Z1 = {} violates eqn 31: Z1 < sqrt(A / K_q,max) = {}",
                    Num(self.z1),
                    Num(self.z1_limit)
                )),
                Issue::VacuousBound => push(
                    "the ultimate bound is vacuous: its ball reaches outside the law's unsaturated region".into(),
                ),
            }
        }
        w
    }

    /// The ids of the design's warnings, each once, in the report's order.
    pub fn warning_ids(&self) -> Vec<&'static str> {
        self.issues().iter().map(Issue::id).collect()
    }

    /// The [`AmfcDesign::warnings`] whose ids are not in `expected` (a scenario's
    /// `amfc.expect_warnings`) in one line, the facts without the detail, for a run to print
    /// once (`amfc run` adds where to find the detail: `amfc design`); `None` when there is
    /// nothing to warn about.
    ///
    /// For Fig. 4(a) without expectations: `Qtilde is not positive definite at Z2 = 0.006953
    /// and 5 (the Lyapunov sufficient condition is not met)`.
    pub fn warning_summary(&self, expected: &[&str]) -> Option<String> {
        self.summary(|id| !expected.contains(&id))
    }

    /// The [`AmfcDesign::warnings`] whose ids are in `expected` in one line, as
    /// [`AmfcDesign::warning_summary`] gives the others: what `amfc run` says as a note.
    pub fn expected_summary(&self, expected: &[&str]) -> Option<String> {
        self.summary(|id| expected.contains(&id))
    }

    /// The warnings whose ids `keep` takes, in one line.
    fn summary(&self, keep: impl Fn(&'static str) -> bool) -> Option<String> {
        let facts: Vec<String> = self
            .issues()
            .into_iter()
            .filter(|issue| keep(issue.id()))
            .map(|issue| match issue {
                Issue::QtildeIndefinite(at) => {
                    let z2: Vec<String> = at
                        .iter()
                        .map(|at| crate::format::significant(at.z2, 4, -4..6))
                        .collect();
                    format!(
                        "Qtilde is not positive definite at Z2 = {} (the Lyapunov sufficient condition is not met)",
                        z2.join(" and ")
                    )
                }
                Issue::FastLoopChatters => format!(
                    "the fast-loop gain G = {} >= 2 (the current will chatter)",
                    crate::format::significant(self.fast_loop_gain, 4, -4..6)
                ),
                Issue::NoControl => "xi_b >= w_m^2 (the min-max law gives u = 0)".into(),
                Issue::Z1BeyondEqn31 => "Z1 violates eqn 31".into(),
                Issue::VacuousBound => "the ultimate bound is vacuous".into(),
            })
            .collect();
        (!facts.is_empty()).then(|| facts.join("; "))
    }

    fn issues(&self) -> Vec<Issue<'_>> {
        let mut issues = Vec::new();
        // Z2 = 1 is reported for reference, but only the checked range [Z2min, Z2max] counts.
        let indefinite: Vec<&QtildeAt> = self
            .qtilde
            .iter()
            .filter(|at| at.z2 >= self.z2_min && at.z2 <= self.z2_max && !at.is_positive_definite())
            .collect();
        if !indefinite.is_empty() {
            issues.push(Issue::QtildeIndefinite(indefinite));
        }
        if self.fast_loop_gain >= 2.0 {
            issues.push(Issue::FastLoopChatters);
        }
        if self.xi_b >= self.w_m_rad_per_s.powi(2) {
            issues.push(Issue::NoControl);
        }
        if self.z1 >= self.z1_limit {
            issues.push(Issue::Z1BeyondEqn31);
        }
        if let UltimateBound::Exists { vacuous: true, .. } = self.ultimate_bound {
            issues.push(Issue::VacuousBound);
        }
        issues
    }
}

impl Issue<'_> {
    /// Its warning's id.
    fn id(&self) -> &'static str {
        match self {
            Issue::QtildeIndefinite(_) => warning::QTILDE_NOT_POSITIVE_DEFINITE,
            Issue::FastLoopChatters => warning::FAST_LOOP_GAIN_AT_LEAST_2,
            Issue::NoControl => warning::XI_B_AT_LEAST_W_M_SQUARED,
            Issue::Z1BeyondEqn31 => warning::Z1_BEYOND_EQN_31,
            Issue::VacuousBound => warning::ULTIMATE_BOUND_VACUOUS,
        }
    }
}

/// What [`AmfcDesign::warnings`] and [`AmfcDesign::warning_summary`] report, once.
enum Issue<'a> {
    /// Qtilde is not positive definite at these ends of the Z2 range.
    QtildeIndefinite(Vec<&'a QtildeAt>),
    /// G = b k p22 dt >= 2.
    FastLoopChatters,
    /// xi_b >= w_m^2.
    NoControl,
    /// Z1 >= sqrt(A / K_q,max).
    Z1BeyondEqn31,
    /// The ultimate bound's ball leaves the unsaturated region.
    VacuousBound,
}

/// (max |r|, max ||x_m||) over the model's RK4 response to `reference` for `duration_s`, sampled every `dt_s`.
fn model_extent(
    model: &ReferenceModel,
    reference: &Reference,
    dt_s: f64,
    duration_s: f64,
) -> (f64, f64) {
    let steps = (duration_s / dt_s).round() as usize;
    let dynamics = *model;
    let mut x = [0.0; 2];
    let mut f = |t: f64, x: &[f64; 2]| dynamics.derivative(x, reference.at(t));
    let mut xi_r = reference.at(0.0).abs();
    let mut xi_x = 0.0f64;
    for k in 0..steps {
        let t = k as f64 * dt_s;
        x = rk4_step(&mut f, t, &x, dt_s);
        xi_r = xi_r.max(reference.at(t + dt_s).abs());
        xi_x = xi_x.max(Vector2::new(x[0], x[1]).norm());
    }
    (xi_r, xi_x)
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use crate::plant::{LoadLaw, ServoParams};
    use approx::assert_relative_eq;

    fn paper_design(settings: &AmfcSettings) -> AmfcDesign {
        let servo = Servo::new(ServoParams::paper(), LoadLaw::quadratic(4.9e6)).unwrap();
        let model = ReferenceModel::second_order(165.44, 0.72).unwrap();
        AmfcDesign::compute(
            &servo,
            &model,
            settings,
            &Reference::step(0.015),
            50e-6,
            0.2,
            50e-6,
        )
        .unwrap()
    }

    #[test]
    fn paper_design_reproduces_reconstruction_section_3() {
        let d = paper_design(&AmfcSettings::paper());
        assert_relative_eq!(d.w_p_rad_per_s, 182.11, max_relative = 5e-5);
        assert_relative_eq!(d.z1_computed, 1.1007, max_relative = 5e-5);
        assert_relative_eq!(d.z1, 1.1);
        assert_relative_eq!(d.k_q_min, 2.450e-6, max_relative = 5e-4);
        assert_relative_eq!(d.k_q_max, 5.478e-6, max_relative = 5e-4);
        assert_relative_eq!(d.z1_limit, 16.7, max_relative = 5e-3);
        assert_relative_eq!(d.xi_b_eqn26, 27317.0, max_relative = 1e-4);
        assert_relative_eq!(d.xi_b, 1946.1);
        assert_relative_eq!(d.z_p_min, 0.00501, max_relative = 2e-3);
        assert_relative_eq!(d.z2_min, 0.00695, max_relative = 2e-3);
        assert_relative_eq!(d.q22_bound, 1.2988, max_relative = 1e-4);
        assert_relative_eq!(d.p[(1, 1)], 2.4e-5, max_relative = 1e-10);
        assert_relative_eq!(d.p[(0, 1)], 0.005005, max_relative = 1e-3);
        assert_relative_eq!(d.p[(0, 0)], 1.849, max_relative = 1e-3);
        // Qtilde eigenvalues: (-0.0132, 331.54) at Z2min, (0.00237, 331.54) at 1, (-0.0385, 331.63) at 5.
        let e = |i: usize| d.qtilde[i].eigenvalues;
        assert_relative_eq!(e(0)[0], -0.0132, max_relative = 5e-3);
        assert_relative_eq!(e(0)[1], 331.54, max_relative = 1e-4);
        assert_relative_eq!(e(1)[0], 0.00237, max_relative = 5e-3);
        assert_relative_eq!(e(2)[0], -0.0385, max_relative = 5e-3);
        assert_relative_eq!(e(2)[1], 331.63, max_relative = 1e-4);
        assert!(!d.qtilde_positive_definite());
        assert_relative_eq!(d.effective_gain, 2.5424e6, max_relative = 1e-4);
        assert_relative_eq!(d.fast_loop_gain, 0.282, max_relative = 2e-3);
        assert!(matches!(d.ultimate_bound, UltimateBound::None { .. }));
        let warnings = d.warnings();
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert!(warnings
            .iter()
            .all(|w| w.message.contains("not positive definite")));
        assert!(warnings
            .iter()
            .all(|w| w.id == "qtilde_not_positive_definite"));
        assert_eq!(d.warning_ids(), ["qtilde_not_positive_definite"]);
    }

    #[test]
    fn qtilde_matches_the_closed_form_of_eqns_38_and_39() {
        let d = paper_design(&AmfcSettings::paper());
        let (z1, z2) = (d.z1, d.z2_min);
        let w_m2 = d.w_m_rad_per_s.powi(2);
        let k_b = 2.0 * d.z_m * d.w_m_rad_per_s;
        let (q11, q22) = (d.q[(0, 0)], d.q[(1, 1)]);
        let (p12, p22) = (d.p[(0, 1)], d.p[(1, 1)]);
        let qt = d.qtilde[0].qtilde;
        assert_relative_eq!(qt[(0, 0)], q11 * z1 * z1, max_relative = 1e-10);
        let q12 = p12 * k_b * (z1 * z2 - 1.0) + p22 * w_m2 * (z1 * z1 - 1.0);
        assert_relative_eq!(qt[(0, 1)], q12, max_relative = 1e-9);
        let q22t = q22 - (q11 + q22 * w_m2) * (1.0 - z1 * z2) / w_m2;
        assert_relative_eq!(qt[(1, 1)], q22t, max_relative = 1e-9, epsilon = 1e-12);
    }

    #[test]
    fn eqn_41_p_and_printed_p_are_reported_not_rejected() {
        // The q22 of eqn 41's bound: P = [[76.38, 0.00501], [0.00501, 0.00275]], still indefinite
        // (eigenvalues about -0.64 and 332), and G ~ 0.28 * 0.00275 / 2.4e-5 >> 2.
        let mut s = AmfcSettings::paper();
        s.weight = LyapunovWeight::Q(Matrix2::new(274.0, 0.0, 0.0, 1.2988));
        let d = paper_design(&s);
        assert_relative_eq!(d.p[(0, 0)], 76.38, max_relative = 1e-3);
        assert_relative_eq!(d.p[(1, 1)], 0.00275, max_relative = 2e-3);
        assert_relative_eq!(d.qtilde[0].eigenvalues[0], -0.64, max_relative = 0.02);
        assert!(d.fast_loop_gain > 2.0);
        assert!(d
            .warnings()
            .iter()
            .any(|w| w.message.contains("G = b k p22 dt") && w.id == "fast_loop_gain_at_least_2"));
        // One line for a run to print: both facts, without the eigenvalues.
        let summary = d.warning_summary(&[]).unwrap();
        assert!(
            summary.starts_with("Qtilde is not positive definite at Z2 = ")
                && summary.contains(
                    "(the Lyapunov sufficient condition is not met); the fast-loop gain G = "
                )
                && summary.ends_with(" >= 2 (the current will chatter)")
                && !summary.contains('\n'),
            "{summary}"
        );
        let mut s = AmfcSettings::paper();
        s.weight = LyapunovWeight::P(Matrix2::new(76.62, 0.005, 0.005, 0.0024));
        let d = paper_design(&s);
        assert_relative_eq!(d.fast_loop_gain, 0.282 * 100.0, max_relative = 3e-3);
    }

    #[test]
    fn the_paper_designs_two_warnings_summarise_in_one_line() {
        let d = paper_design(&AmfcSettings::paper());
        assert_eq!(d.warnings().len(), 2);
        assert_eq!(
            d.warning_summary(&[]).unwrap(),
            "Qtilde is not positive definite at Z2 = 0.006953 and 5 (the Lyapunov sufficient condition is not met)"
        );
        // Issue 27, item 7: what a scenario expects is left out of the summary, the rest kept.
        assert_eq!(d.warning_summary(&["qtilde_not_positive_definite"]), None);
        assert_eq!(
            d.expected_summary(&["qtilde_not_positive_definite"]),
            d.warning_summary(&[])
        );
        assert!(d.warning_summary(&["z1_beyond_eqn_31"]).is_some());
        assert_eq!(d.expected_summary(&["z1_beyond_eqn_31"]), None);
    }

    #[test]
    fn a_well_damped_servo_has_a_bound() {
        // More damping opens the window of eqn 40 (docs/model.md §3: B ~ 950+ with C_t = 2.24e-13).
        let params = ServoParams {
            viscous_damping_n_s_per_m: 5000.0,
            ..ServoParams::paper()
        };
        let servo = Servo::new(params, LoadLaw::quadratic(0.0)).unwrap();
        let model = ReferenceModel::second_order(165.44, 0.72).unwrap();
        let mut s = AmfcSettings::paper();
        s.z1 = None;
        s.z2_max = 1.0;
        // Q with q22 at 1.5x eqn 41's bound.
        let probe = AmfcDesign::compute(
            &servo,
            &model,
            &s,
            &Reference::step(0.015),
            50e-6,
            0.2,
            50e-6,
        )
        .unwrap();
        s.weight = LyapunovWeight::Q(Matrix2::new(274.0, 0.0, 0.0, 1.5 * probe.q22_bound));
        let d = AmfcDesign::compute(
            &servo,
            &model,
            &s,
            &Reference::step(0.015),
            50e-6,
            0.2,
            50e-6,
        )
        .unwrap();
        assert!(d.qtilde_positive_definite(), "{:?}", d.qtilde);
        match d.ultimate_bound {
            UltimateBound::Exists {
                rho,
                xi_r,
                xi_x,
                xi_a,
                c,
                b_min,
                lambda_min_qtilde,
                v_level,
                ..
            } => {
                assert_relative_eq!(xi_r, 0.015);
                // xi_x against the closed-form step response of the model: x1 = r (1 - e^{-zwt}
                // (cos w_d t + z/sqrt(1-z^2) sin w_d t)), x2 = r w / sqrt(1-z^2) e^{-zwt} sin w_d t,
                // maximised on a grid 50x finer than the simulation's.
                let (w, z, r) = (165.44f64, 0.72f64, 0.015f64);
                let wd = w * (1.0 - z * z).sqrt();
                let exact = (0..200_000)
                    .map(|i| {
                        let t = i as f64 * 1e-6;
                        let e = (-z * w * t).exp();
                        let x1 = r
                            * (1.0
                                - e * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin()));
                        let x2 = r * w / (1.0 - z * z).sqrt() * e * (wd * t).sin();
                        (x1 * x1 + x2 * x2).sqrt()
                    })
                    .fold(0.0, f64::max);
                assert_relative_eq!(xi_x, exact, max_relative = 1e-4);
                // xi_a: the larger norm of dA's second row at the ends of the Z2 range.
                let (k_a, k_b, z1) = (w * w, 2.0 * z * w, d.z1);
                let row = |z2: f64| ((z1 * z1 - 1.0) * k_a).hypot((z1 * z2 - 1.0) * k_b);
                assert_relative_eq!(xi_a, row(d.z2_min).max(row(1.0)), max_relative = 1e-12);
                assert_relative_eq!(c, k_a * r + xi_a * xi_x, max_relative = 1e-12);
                let w_p2 = 4.0 * params.bulk_modulus_pa * params.piston_area_m2.powi(2)
                    / (params.total_volume_m3 * params.mass_kg);
                let k_q_min =
                    params.flow_gain * (params.supply_pressure_pa * (1.0 - 0.66666)).sqrt();
                assert_relative_eq!(
                    b_min,
                    w_p2 * k_q_min / params.piston_area_m2,
                    max_relative = 1e-12
                );
                let lambda = d.qtilde[0].eigenvalues[0].min(d.qtilde[2].eigenvalues[0]);
                assert_relative_eq!(lambda_min_qtilde, lambda, max_relative = 1e-12);
                let k = 100.0 * (k_a - 1946.1);
                assert_relative_eq!(
                    rho,
                    c / (2.0 * b_min * k * lambda).sqrt(),
                    max_relative = 1e-12
                );
                let p_max = d.p.symmetric_eigenvalues().max();
                assert_relative_eq!(v_level, p_max * rho * rho, max_relative = 1e-12);
            }
            other => panic!("expected a bound, got {other:?}"),
        }
        // Qtilde is positive definite: the one warning left is the bound's size.
        assert_eq!(d.warnings().len(), 1);
        assert_eq!(
            d.warning_summary(&[]).as_deref(),
            Some("the ultimate bound is vacuous")
        );
    }

    #[test]
    fn settings_are_validated_with_their_field_names() {
        let mut s = AmfcSettings::paper();
        s.theta = 0.0;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "amfc.theta must be > 0 (inf for the relay) (got 0)"
        );
        let mut s = AmfcSettings::paper();
        s.pressure_ratio_bound = 1.0;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "amfc.pressure_ratio_bound must be in (0, 1) (got 1)"
        );
        let mut s = AmfcSettings::paper();
        s.weight = LyapunovWeight::Q(Matrix2::new(274.0, 0.0, 0.0, -1.0));
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "amfc.q22 = -1 makes Q = [[q11, q12], [q12, q22]] = [[274, 0], [0, -1]] not positive definite (smallest eigenvalue -1); Q needs q11 > 0, q22 > 0 and q12^2 < q11 q22"
        );
        s.weight = LyapunovWeight::Q(Matrix2::new(0.0, 0.0, 0.0, 1.0));
        assert!(s
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("amfc.q11 = 0 makes Q = "));
        s.weight = LyapunovWeight::Q(Matrix2::new(274.0, 20.0, 20.0, 1.0));
        assert!(s
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("amfc.q12 = 20 makes Q = [[q11, q12], [q12, q22]] = [[274, 20], [20, 1]] not positive definite"));
        s.weight = LyapunovWeight::P(Matrix2::new(1.0, 0.0, 0.0, -2.0));
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "amfc.p: P = [[1, 0], [0, -2]] is not positive definite (smallest eigenvalue -2); P = [[p11, p12], [p12, p22]] needs p11 > 0, p22 > 0 and p12^2 < p11 p22"
        );
    }
}
