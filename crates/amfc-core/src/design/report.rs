//! The design report's two faces: its one serialisation ([`AmfcDesign`] implements
//! `Serialize`: the reproduction's `numbers.json` derives from it) and its readable text
//! ([`AmfcDesign::report_text`]); and [`DesignReport`], the design with the observer section
//! of the real loop ([`crate::state_observer::ObserverDesign`]) and the loop check of
//! [`crate::loop_check`], which is what `amfc design` (text and `--json`) and Python's
//! `amfc.design()` give.

use serde::ser::{Serialize, SerializeMap, Serializer};

use super::{AmfcDesign, QtildeAt, UltimateBound};
use crate::format::significant;
use crate::loop_check::LoopCheck;
use crate::state_observer::ObserverDesign;

/// What `amfc design` reports: the AMFC design, the observer section (the design rule's window
/// and choice, b0, the observer the loop runs) and the loop check of the scenario's loops. One
/// serialisation: the design's keys, then `observer` and `loop_check` (`amfc design --json`
/// adds `scenario` in front; Python's `amfc.design()` is this dict).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DesignReport {
    /// The design (eqns 26-43, 29).
    #[serde(flatten)]
    pub design: AmfcDesign,
    /// The observer section (docs/model.md §13).
    pub observer: ObserverDesign,
    /// The loop check (docs/model.md §14).
    pub loop_check: LoopCheck,
}

impl DesignReport {
    /// The readable report: the design's, then the observer's section, then the loop check's.
    pub fn report_text(&self, name: &str) -> String {
        format!(
            "{}\n{}\n{}",
            self.design.report_text(name),
            self.observer.report_text(),
            self.loop_check.report_text()
        )
    }
}

/// 6 significant digits, plain for 1e-4 <= |x| < 1e6.
fn g6(x: f64) -> String {
    significant(x, 6, -4..6)
}

/// A 2x2 matrix (nalgebra's `Matrix2`, indexed by `(row, column)`).
trait Mat2: std::ops::Index<(usize, usize), Output = f64> {}
impl<T: std::ops::Index<(usize, usize), Output = f64>> Mat2 for T {}

fn matrix(m: &impl Mat2) -> String {
    format!(
        "[[{}, {}], [{}, {}]]",
        g6(m[(0, 0)]),
        g6(m[(0, 1)]),
        g6(m[(1, 0)]),
        g6(m[(1, 1)])
    )
}

/// A 2x2 matrix as rows.
fn rows(m: &impl Mat2) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

impl Serialize for QtildeAt {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(4))?;
        map.serialize_entry("z2", &self.z2)?;
        map.serialize_entry("qtilde", &rows(&self.qtilde))?;
        map.serialize_entry("eigenvalues", &self.eigenvalues)?;
        map.serialize_entry("positive_definite", &self.is_positive_definite())?;
        map.end()
    }
}

impl Serialize for UltimateBound {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            UltimateBound::None { reason } => {
                let mut map = serializer.serialize_map(Some(2))?;
                map.serialize_entry("exists", &false)?;
                map.serialize_entry("reason", reason)?;
                map.end()
            }
            UltimateBound::Exists {
                xi_r,
                xi_x,
                xi_a,
                c,
                b_min,
                lambda_min_qtilde,
                rho,
                v_level,
                vacuous,
            } => {
                let mut map = serializer.serialize_map(Some(10))?;
                map.serialize_entry("exists", &true)?;
                map.serialize_entry("xi_r", xi_r)?;
                map.serialize_entry("xi_x", xi_x)?;
                map.serialize_entry("xi_a", xi_a)?;
                map.serialize_entry("c", c)?;
                map.serialize_entry("b_min", b_min)?;
                map.serialize_entry("lambda_min_qtilde", lambda_min_qtilde)?;
                map.serialize_entry("rho", rho)?;
                map.serialize_entry("v_level", v_level)?;
                map.serialize_entry("vacuous", vacuous)?;
                map.end()
            }
        }
    }
}

/// The design report of a named scenario: `scenario` (its name), then every field of
/// [`DesignReport`]'s serialisation. The one schema of `amfc design --json` and Python's
/// `amfc.design()`.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct NamedDesign<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    /// Its design report.
    #[serde(flatten)]
    pub report: &'a DesignReport,
}

/// Every number of the design, its checks and its warnings, with the field names of
/// [`AmfcDesign`] (matrices as rows, `[[a11, a12], [a21, a22]]`).
impl Serialize for AmfcDesign {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let d = self;
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("w_p_rad_per_s", &d.w_p_rad_per_s)?;
        map.serialize_entry("w_m_rad_per_s", &d.w_m_rad_per_s)?;
        map.serialize_entry("z_m", &d.z_m)?;
        map.serialize_entry("z1_computed", &d.z1_computed)?;
        map.serialize_entry("z1", &d.z1)?;
        map.serialize_entry("z1_limit", &d.z1_limit)?;
        map.serialize_entry("k_q_min", &d.k_q_min)?;
        map.serialize_entry("k_q_max", &d.k_q_max)?;
        map.serialize_entry("xi_b_eqn26", &d.xi_b_eqn26)?;
        map.serialize_entry("xi_b", &d.xi_b)?;
        map.serialize_entry("z_p_min", &d.z_p_min)?;
        map.serialize_entry("z2_min", &d.z2_min)?;
        map.serialize_entry("z2_max", &d.z2_max)?;
        map.serialize_entry("q22_bound", &d.q22_bound)?;
        map.serialize_entry("q", &rows(&d.q))?;
        map.serialize_entry("p", &rows(&d.p))?;
        map.serialize_entry("qtilde", &d.qtilde)?;
        map.serialize_entry("qtilde_positive_definite", &d.qtilde_positive_definite())?;
        map.serialize_entry("theta", &d.theta)?;
        map.serialize_entry("effective_gain", &d.effective_gain)?;
        map.serialize_entry("b_nominal", &d.b_nominal)?;
        map.serialize_entry("controller_period_s", &d.controller_period_s)?;
        map.serialize_entry("fast_loop_gain", &d.fast_loop_gain)?;
        map.serialize_entry("u_max_ma", &d.u_max_ma)?;
        map.serialize_entry("ultimate_bound", &d.ultimate_bound)?;
        map.serialize_entry("warnings", &d.warnings())?;
        map.end()
    }
}

impl AmfcDesign {
    /// The readable report, as `amfc design` prints it (also shown in the reproduction report):
    /// one line per quantity with its unit, then each warning as `warning (ID): ...`, ID the
    /// one a scenario's `amfc.expect_warnings` names.
    pub fn report_text(&self, name: &str) -> String {
        let d = self;
        let mut lines: Vec<(String, String)> = Vec::new();
        let mut row = |label: &str, value: String| lines.push((label.to_string(), value));
        row(
            "plant natural frequency w_p",
            format!("{} rad/s", g6(d.w_p_rad_per_s)),
        );
        row(
            "model w_m, z_m",
            format!("{} rad/s, {}", g6(d.w_m_rad_per_s), g6(d.z_m)),
        );
        row(
            "Z1 = w_p / w_m",
            format!(
                "computed {}, used {} (eqn 31: Z1 < sqrt(A / K_q,max) = {})",
                g6(d.z1_computed),
                g6(d.z1),
                g6(d.z1_limit)
            ),
        );
        row(
            "K_q range (eqn 33)",
            format!("[{}, {}] m^3/(s mA)", g6(d.k_q_min), g6(d.k_q_max)),
        );
        row(
            "xi_b (1/s^2)",
            format!("eqn 26 gives {}, in use {}", g6(d.xi_b_eqn26), g6(d.xi_b)),
        );
        row(
            "z_p,min (eqn 43)",
            format!(
                "{}; Z2 range [Z2min, Z2max] = [{}, {}]",
                g6(d.z_p_min),
                g6(d.z2_min),
                g6(d.z2_max)
            ),
        );
        row(
            "q22 bound (eqn 41)",
            format!(
                "q22 > {} (Q has q22 = {})",
                g6(d.q22_bound),
                g6(d.q[(1, 1)])
            ),
        );
        row("Q", matrix(&d.q));
        row("P (A_m^T P + P A_m = -Q)", matrix(&d.p));
        for q in &d.qtilde {
            row(
                &format!("Qtilde eigenvalues, Z2 = {}", g6(q.z2)),
                format!(
                    "{}, {}  {}",
                    g6(q.eigenvalues[0]),
                    g6(q.eigenvalues[1]),
                    if q.is_positive_definite() {
                        "positive definite"
                    } else {
                        "NOT positive definite"
                    }
                ),
            );
        }
        row(
            "effective gain k",
            format!(
                "theta (w_m^2 - xi_b) = {} mA per unit f_e (theta = {})",
                g6(d.effective_gain),
                g6(d.theta)
            ),
        );
        row(
            "fast-loop gain G",
            format!(
                "b k p22 dt = {} (b = {} m/(s^3 mA), controller period {} s; chatters for G >= 2)",
                g6(d.fast_loop_gain),
                g6(d.b_nominal),
                g6(d.controller_period_s)
            ),
        );
        let bound = match &d.ultimate_bound {
            UltimateBound::None { reason } => format!("none: {reason}"),
            UltimateBound::Exists {
                rho,
                v_level,
                lambda_min_qtilde,
                c,
                b_min,
                vacuous,
                ..
            } => format!(
                "||e|| <= rho = {}, e^T P e <= {} (c = {}, b_min = {}, lambda_min(Qtilde) = {}){}",
                g6(*rho),
                g6(*v_level),
                g6(*c),
                g6(*b_min),
                g6(*lambda_min_qtilde),
                if *vacuous {
                    "; vacuous: the ball leaves the unsaturated region"
                } else {
                    ""
                }
            ),
        };
        row("ultimate bound (eqn 29)", bound);

        let width = lines
            .iter()
            .map(|(l, _)| l.chars().count())
            .max()
            .unwrap_or(0);
        let mut text = format!("AMFC design of {name}\n\n");
        for (label, value) in &lines {
            text.push_str(&format!("  {label:<width$}  {value}\n"));
        }
        let warnings = d.warnings();
        if !warnings.is_empty() {
            text.push('\n');
            for w in warnings {
                text.push_str(&format!("warning ({}): {}\n", w.id, w.message));
            }
        }
        text
    }
}
