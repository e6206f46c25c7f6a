//! The design report of the paper's scenarios, the q22 scan, the theta study and the printed P.

use nalgebra::Matrix2;
use serde::Serialize;

use crate::record::{record_run, DesignRecord, RunRecord};
use crate::{Fig, PaperScenarios, ReproduceSettings, Variant};
use amfc_core::design::{AmfcDesign, LyapunovWeight};
use amfc_core::scenario::ControllerKind;
use amfc_core::{Num, Result};

/// A scan of q22 for a Qtilde that is positive definite at Z2min (q11 and q12 as in the scenario).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Q22Scan {
    /// Smallest q22 scanned.
    pub q22_min: f64,
    /// Largest q22 scanned.
    pub q22_max: f64,
    /// Number of q22 values (log-spaced).
    pub points: usize,
    /// The q22 whose Qtilde at Z2min has the largest smallest eigenvalue.
    pub best_q22: f64,
    /// That eigenvalue (positive only if some q22 makes Qtilde positive definite at Z2min).
    pub best_min_eigenvalue: f64,
    /// How many q22 values give a positive definite Qtilde at Z2min.
    pub positive_definite_count: usize,
}

/// The design report (eqns 26-43) for the P in use, the printed P and the P of eqn 41.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignStudy {
    /// The design of the paper's scenarios (Fig. 4(a); the design does not see the load).
    pub paper: DesignRecord,
    /// The printed P of Table 2.
    pub printed_p: DesignRecord,
    /// How the printed P is set.
    pub printed_p_variant: String,
    /// The P of eqn 41: q22 at its bound.
    pub eqn41: DesignRecord,
    /// How the P of eqn 41 is set.
    pub eqn41_variant: String,
    /// The scan over q22.
    pub q22_scan: Q22Scan,
}

/// The variant with the P printed in Table 2 (`settings.printed_p`).
pub fn printed_p_variant(settings: &ReproduceSettings) -> Variant {
    let p = settings.printed_p;
    Variant::set(&[format!(
        "amfc.p=[[{}, {}], [{}, {}]]",
        Num(p[0][0]),
        Num(p[0][1]),
        Num(p[1][0]),
        Num(p[1][1])
    )])
    .without(&["amfc.q11", "amfc.q12", "amfc.q22"])
}

/// The variant with q22 at the bound of eqn 41 of `design`.
pub fn eqn41_variant(design: &AmfcDesign) -> Variant {
    Variant::set(&[format!("amfc.q22={}", Num(design.q22_bound))])
}

/// The design report of the paper's design and of its two alternative P matrices.
pub fn design_study(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<DesignStudy> {
    let s = scenarios.get(Fig::Fig4a);
    let paper = s.design()?;
    let printed_variant = printed_p_variant(settings);
    let printed = printed_variant.apply(s)?.design()?;
    let eqn41_variant = eqn41_variant(&paper);
    let eqn41 = eqn41_variant.apply(s)?.design()?;
    let q = paper.q;
    let (lo, hi, points) = (-8.0, 4.0, 241);
    let mut scan = Q22Scan {
        q22_min: 10f64.powf(lo),
        q22_max: 10f64.powf(hi),
        points,
        best_q22: f64::NAN,
        best_min_eigenvalue: f64::NEG_INFINITY,
        positive_definite_count: 0,
    };
    for i in 0..points {
        let q22 = 10f64.powf(lo + (hi - lo) * i as f64 / (points - 1) as f64);
        let mut amfc = *s.amfc_settings();
        amfc.weight = LyapunovWeight::Q(Matrix2::new(q[(0, 0)], q[(0, 1)], q[(1, 0)], q22));
        let d = AmfcDesign::compute(
            s.servo(),
            s.model(),
            &amfc,
            s.reference(),
            s.timing().dt_s,
            s.timing().duration_s,
            s.timing().controller_period_s(),
        )?;
        let min = d.qtilde[0].eigenvalues[0];
        if min > 0.0 {
            scan.positive_definite_count += 1;
        }
        if min > scan.best_min_eigenvalue {
            scan.best_min_eigenvalue = min;
            scan.best_q22 = q22;
        }
    }
    Ok(DesignStudy {
        paper: (&paper).into(),
        printed_p: (&printed).into(),
        printed_p_variant: printed_variant.describe(),
        eqn41: (&eqn41).into(),
        eqn41_variant: eqn41_variant.describe(),
        q22_scan: scan,
    })
}

/// The AMFC at one theta on one figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThetaRow {
    /// Which figure.
    pub fig: Fig,
    /// theta (None for the relay, theta = inf).
    pub theta: Option<f64>,
    /// theta as the scenario writes it (`100`, `inf`).
    pub theta_label: String,
    /// The variant.
    pub variant: String,
    /// k = theta (w_m^2 - xi_b) (None for the relay).
    pub effective_gain: Option<f64>,
    /// G = b k p22 dt (None for the relay).
    pub fast_loop_gain: Option<f64>,
    /// The AMFC's run.
    pub amfc: RunRecord,
}

/// The variant with theta = `theta`.
pub fn theta_variant(theta: f64) -> Variant {
    Variant::set(&[format!("amfc.theta={}", Num(theta))])
}

/// The AMFC for each theta of the settings, at Fig. 4(a) and Fig. 5.
pub fn theta_study(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<Vec<ThetaRow>> {
    let mut rows = Vec::new();
    for fig in [Fig::Fig4a, Fig::Fig5] {
        for &theta in &settings.thetas {
            let v = theta_variant(theta);
            let s = v.apply(scenarios.get(fig))?;
            let d = DesignRecord::from(&s.design()?);
            rows.push(ThetaRow {
                fig,
                theta: theta.is_finite().then_some(theta),
                theta_label: Num(theta).to_string(),
                variant: v.describe(),
                effective_gain: d.effective_gain(),
                fast_loop_gain: d.fast_loop_gain(),
                amfc: record_run(&s, ControllerKind::Amfc)?,
            });
        }
    }
    Ok(rows)
}

/// The AMFC of one figure with the P in use, the printed P and the P of eqn 41.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrintedPRow {
    /// Which figure.
    pub fig: Fig,
    /// With the P in use (p22 = 2.4e-5).
    pub used: RunRecord,
    /// With the printed P.
    pub printed: RunRecord,
    /// With the P of eqn 41.
    pub eqn41: RunRecord,
}

/// Why the printed P chatters at 50 us (docs/model.md §4.3).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrintedPStudy {
    /// The printed-P variant.
    pub variant: String,
    /// The eqn-41 variant.
    pub eqn41_variant: String,
    /// The steady-state error a smooth sampled loop (G < 2) would need with the printed P (%):
    /// the invariant G (e1/v) over 2.
    pub smooth_loop_error_needed_pct: f64,
    /// The same for the P in use (%).
    pub smooth_loop_error_needed_used_pct: f64,
    /// One row per figure.
    pub rows: Vec<PrintedPRow>,
}

/// The AMFC with the printed P and with the P of eqn 41 at every figure.
pub fn printed_p_study(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<PrintedPStudy> {
    let printed = printed_p_variant(settings);
    let base = scenarios.get(Fig::Fig4a).design()?;
    let eqn41 = eqn41_variant(&base);
    let invariant = |d: &AmfcDesign| DesignRecord::from(d).invariant_g_times_error;
    let printed_design = printed.apply(scenarios.get(Fig::Fig4a))?.design()?;
    let mut rows = Vec::new();
    for fig in Fig::ALL {
        let s = scenarios.get(fig);
        rows.push(PrintedPRow {
            fig,
            used: record_run(s, ControllerKind::Amfc)?,
            printed: record_run(&printed.apply(s)?, ControllerKind::Amfc)?,
            eqn41: record_run(&eqn41.apply(s)?, ControllerKind::Amfc)?,
        });
    }
    Ok(PrintedPStudy {
        variant: printed.describe(),
        eqn41_variant: eqn41.describe(),
        smooth_loop_error_needed_pct: invariant(&printed_design) / 2.0 * 100.0,
        smooth_loop_error_needed_used_pct: invariant(&base) / 2.0 * 100.0,
        rows,
    })
}
