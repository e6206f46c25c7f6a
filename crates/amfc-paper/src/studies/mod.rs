//! The studies of the reproduction: the figures, the design report, the tuning, theta, the
//! printed P, RK4 accuracy and the reconstruction choices (docs/model.md §3-§8).
//!
//! | module | what |
//! |---|---|
//! | this module | the figures' runs ([`figures`]) |
//! | `design.rs` | the design report, the q22 scan, theta and the printed P |
//! | `tuning.rs` | the PID's ISE tuning by both methods |
//! | `accuracy.rs` | RK4's accuracy at the controller period |
//! | `choices.rs` | each reconstruction choice against its alternatives |

mod accuracy;
mod choices;
mod design;
mod tuning;

pub use accuracy::*;
pub use choices::*;
pub use design::*;
pub use tuning::*;

use serde::Serialize;

use crate::record::{record_run, RunRecord};
use crate::{Fig, PaperScenarios};
use amfc_core::linearize::operating_point;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::Result;

/// One figure of the paper: its load and the runs of the model, the AMFC and the PID.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FigureRecord {
    /// Which figure.
    pub fig: Fig,
    /// The scenario's name.
    pub scenario: String,
    /// Load coefficient C0 (N/(m/s)^n).
    pub load_coefficient: f64,
    /// Load amplitude C1 (N/(m/s)^n).
    pub load_amplitude: f64,
    /// Load frequency (Hz).
    pub load_frequency_hz: f64,
    /// The reference r (m/s).
    pub reference_m_per_s: f64,
    /// The RK4 step dt (s).
    pub dt_s: f64,
    /// The duration T (s).
    pub duration_s: f64,
    /// Plant damping ratio z_p linearised at v* = r under C0 (eqn 7).
    pub z_p: f64,
    /// Load damping D = dF_l/dv at v* = r (N s/m).
    pub load_damping_n_s_per_m: f64,
    /// Steady current i* that holds v* = r (mA).
    pub steady_current_ma: f64,
    /// The AMFC's steady-state error predicted by docs/model.md §4.1 (% of r): the fixed point
    /// of e = i*(r (1 - e)) / (k p12 r), from u_ss = k p12 e1 at e2 = 0.
    pub predicted_ss_error_pct: f64,
    /// The reference model's run.
    pub model: RunRecord,
    /// The AMFC's run.
    pub amfc: RunRecord,
    /// The PID's run.
    pub pid: RunRecord,
}

/// The runs of Fig. 4(a)-(c) and Fig. 5.
pub fn figures(scenarios: &PaperScenarios) -> Result<Vec<FigureRecord>> {
    Fig::ALL
        .iter()
        .map(|&fig| figure_record(scenarios.get(fig), fig))
        .collect()
}

/// The AMFC's steady-state error predicted by docs/model.md §4.1 (% of r): at steady state
/// e2 = 0, so u_ss = k p12 e1 must equal the current i* that holds v = r - e1 under the load C0;
/// the fixed point of e = i*(r (1 - e)) / (k p12 r), iterated 100 times from e = 0.
pub fn predicted_ss_error_pct(s: &Scenario) -> Result<f64> {
    let r = s.reference().nominal_m_per_s();
    let design = s.design()?;
    let k_p12 = design.effective_gain * design.p[(0, 1)];
    let mut e = 0.0;
    for _ in 0..100 {
        e = operating_point(s.servo(), r * (1.0 - e))?.current_ma / (k_p12 * r);
    }
    Ok(e * 100.0)
}

fn figure_record(s: &Scenario, fig: Fig) -> Result<FigureRecord> {
    let r = s.reference().nominal_m_per_s();
    let lin = s.linearize(r)?;
    Ok(FigureRecord {
        fig,
        scenario: s.name().to_string(),
        load_coefficient: s.servo().load.coefficient,
        load_amplitude: s.servo().load.amplitude,
        load_frequency_hz: s.servo().load.frequency_hz,
        reference_m_per_s: r,
        dt_s: s.timing().dt_s,
        duration_s: s.timing().duration_s,
        z_p: lin.z_p,
        load_damping_n_s_per_m: lin.d,
        steady_current_ma: lin.point.current_ma,
        predicted_ss_error_pct: predicted_ss_error_pct(s)?,
        model: record_run(s, ControllerKind::Model)?,
        amfc: record_run(s, ControllerKind::Amfc)?,
        pid: record_run(s, ControllerKind::Pid)?,
    })
}

#[cfg(test)]
mod tests;
