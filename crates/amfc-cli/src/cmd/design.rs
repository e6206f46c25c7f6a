//! `amfc design SCENARIO [--set KEY=VALUE]... [--json]`: the AMFC design report of
//! [`amfc_core::design::AmfcDesign`] (RECONSTRUCTION §3, §8), readable, with its warnings marked
//! `warning:`; or, with `--json`, every number of it (matrices as nested arrays).

use std::io::Write;
use std::path::PathBuf;

use amfc_core::design::{AmfcDesign, QtildeAt, UltimateBound};
use serde_json::json;

/// A 2x2 matrix of the design (nalgebra's `Matrix2`, indexed by `(row, column)`).
trait Mat2: std::ops::Index<(usize, usize), Output = f64> {}
impl<T: std::ops::Index<(usize, usize), Output = f64>> Mat2 for T {}

use super::{load, Failure};

/// Arguments of `amfc design`.
#[derive(Debug, clap::Args)]
pub struct DesignArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md).
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set amfc.q22=1.3` (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Print the report as JSON (every number, matrices as nested arrays).
    #[arg(long)]
    pub json: bool,
}

/// Runs `amfc design`.
pub fn design(args: &DesignArgs, out: &mut dyn Write) -> Result<(), Failure> {
    let loaded = load(&args.scenario, &args.sets)?;
    let s = &loaded.scenario;
    let d = s.design().map_err(|e| Failure::core(&loaded.origin, &e))?;
    let text = if args.json {
        let mut v = design_json(&d);
        v["scenario"] = json!(s.name());
        serde_json::to_string_pretty(&v).map_err(|e| Failure::Run(e.into()))? + "\n"
    } else {
        report(s.name(), &d)
    };
    out.write_all(text.as_bytes()).map_err(Failure::stdout)
}

/// `x` with `sig` significant digits, trailing zeros dropped; an exponent outside [1e-4, 1e6).
fn g(x: f64, sig: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return amfc_core::Num(x).to_string();
    }
    let exp = x.abs().log10().floor() as i32;
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    if (-4..6).contains(&exp) {
        let decimals = (sig as i32 - 1 - exp).max(0) as usize;
        trim(format!("{x:.decimals$}"))
    } else {
        let s = format!("{x:.prec$e}", prec = sig.saturating_sub(1));
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m.to_string())),
            None => s,
        }
    }
}

fn g6(x: f64) -> String {
    g(x, 6)
}

fn matrix(m: &impl Mat2) -> String {
    format!(
        "[[{}, {}], [{}, {}]]",
        g6(m[(0, 0)]),
        g6(m[(0, 1)]),
        g6(m[(1, 0)]),
        g6(m[(1, 1)])
    )
}

fn matrix_json(m: &impl Mat2) -> serde_json::Value {
    json!([[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]])
}

fn qtilde_json(q: &QtildeAt) -> serde_json::Value {
    json!({
        "z2": q.z2,
        "qtilde": matrix_json(&q.qtilde),
        "eigenvalues": q.eigenvalues,
        "positive_definite": q.is_positive_definite(),
    })
}

/// Every number of the design, as JSON.
fn design_json(d: &AmfcDesign) -> serde_json::Value {
    let bound = match &d.ultimate_bound {
        UltimateBound::None { reason } => json!({"exists": false, "reason": reason}),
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
        } => json!({
            "exists": true,
            "xi_r": xi_r,
            "xi_x": xi_x,
            "xi_a": xi_a,
            "c": c,
            "b_min": b_min,
            "lambda_min_qtilde": lambda_min_qtilde,
            "rho": rho,
            "v_level": v_level,
            "vacuous": vacuous,
        }),
    };
    json!({
        "w_p_rad_per_s": d.w_p_rad_per_s,
        "w_m_rad_per_s": d.w_m_rad_per_s,
        "z_m": d.z_m,
        "z1_computed": d.z1_computed,
        "z1": d.z1,
        "z1_limit": d.z1_limit,
        "k_q_min": d.k_q_min,
        "k_q_max": d.k_q_max,
        "xi_b_eqn26": d.xi_b_eqn26,
        "xi_b": d.xi_b,
        "z_p_min": d.z_p_min,
        "z2_min": d.z2_min,
        "z2_max": d.z2_max,
        "q22_bound": d.q22_bound,
        "q": matrix_json(&d.q),
        "p": matrix_json(&d.p),
        "qtilde": d.qtilde.iter().map(qtilde_json).collect::<Vec<_>>(),
        "qtilde_positive_definite": d.qtilde_positive_definite(),
        "theta": d.theta,
        "effective_gain": d.effective_gain,
        "b_nominal": d.b_nominal,
        "controller_period_s": d.controller_period_s,
        "fast_loop_gain": d.fast_loop_gain,
        "u_max_ma": d.u_max_ma,
        "ultimate_bound": bound,
        "warnings": d.warnings(),
    })
}

/// The readable report (also shown in `amfc reproduce`'s REPRODUCTION.md).
pub fn report(name: &str, d: &AmfcDesign) -> String {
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
            text.push_str(&format!("warning: {w}\n"));
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::g;

    #[test]
    fn g_gives_significant_digits() {
        assert_eq!(g(182.110_66, 6), "182.111");
        assert_eq!(g(1.1, 6), "1.1");
        assert_eq!(g(2.4e-5, 6), "2.4e-5");
        assert_eq!(g(0.005_005, 6), "0.005005");
        assert_eq!(g(2_542_430.0, 6), "2.54243e6");
        assert_eq!(g(-0.013_2, 6), "-0.0132");
        assert_eq!(g(0.0, 6), "0");
        assert_eq!(g(100.0, 6), "100");
    }
}
