//! The PID's ISE tuning (Rosenbrock and Nelder-Mead) and the family of PIDs of the same ISE.

use serde::Serialize;

use crate::{Fig, PaperScenarios, ReproduceSettings};
use amfc_core::optimize::Rosenbrock;
use amfc_core::scenario::Scenario;
use amfc_core::tune::{tune_pid, tune_pid_nelder_mead, PidTuning, TuneSettings};
use amfc_core::{Num, Result};

/// One PID tuning and how its gains behave away from Fig. 4(a).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneRecord {
    /// What was run (`rosenbrock`, `nelder_mead`, `rosenbrock, expansion 3`).
    pub label: String,
    /// The method's name.
    pub method: String,
    /// Kp (mA/(m/s)).
    pub kp: f64,
    /// KI (mA/m).
    pub ki: f64,
    /// Kd (mA s^2/m).
    pub kd: f64,
    /// ISE at Fig. 4(a) ((m/s)^2 s).
    pub ise: f64,
    /// Cost evaluations.
    pub evaluations: usize,
    /// Stages (Rosenbrock) or iterations (Nelder-Mead).
    pub stages: usize,
    /// Why it stopped.
    pub stop: String,
    /// False when the evaluation budget ran out.
    pub converged: bool,
    /// Ripple of these gains at Fig. 4(b), C = 0 (%); None if the run fails.
    pub fig4b_ripple_pct: Option<f64>,
    /// Steady-state error of these gains at Fig. 4(c) (%).
    pub fig4c_ss_error_pct: Option<f64>,
    /// Ripple of these gains at Fig. 5 (%).
    pub fig5_ripple_pct: Option<f64>,
}

/// The ISE tuning of the PID (docs/model.md §5) and the gains of the scenarios.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuningStudy {
    /// Rosenbrock with the paper's settings.
    pub rosenbrock: TuneRecord,
    /// The Nelder-Mead cross-check.
    pub nelder_mead: TuneRecord,
    /// Rosenbrock with another expansion factor.
    pub rosenbrock_alternative: TuneRecord,
    /// The expansion factor of the alternative.
    pub alternative_expansion: f64,
    /// The scenarios' gains (5 significant digits of the Rosenbrock result): Kp (mA/(m/s)).
    pub scenario_kp: f64,
    /// KI (mA/m).
    pub scenario_ki: f64,
    /// Kd (mA s^2/m).
    pub scenario_kd: f64,
}

fn pid_metric(
    s: &Scenario,
    gains: amfc_core::control::PidGains,
    f: impl Fn(&amfc_core::metrics::Metrics) -> Option<f64>,
) -> Option<f64> {
    s.simulate_continuous(s.pid_with(gains).ok()?, &mut amfc_core::observe::NoObserver)
        .ok()
        .and_then(|m| f(&m))
}

fn tune_record(label: &str, t: &PidTuning, scenarios: &PaperScenarios) -> TuneRecord {
    TuneRecord {
        label: label.into(),
        method: t.method.name().into(),
        kp: t.gains.kp,
        ki: t.gains.ki,
        kd: t.gains.kd,
        ise: t.ise,
        evaluations: t.evaluations,
        stages: t.stages,
        stop: t.stop.name().into(),
        converged: t.stop.converged(),
        fig4b_ripple_pct: pid_metric(scenarios.get(Fig::Fig4b), t.gains, |m| m.ripple_pct),
        fig4c_ss_error_pct: pid_metric(scenarios.get(Fig::Fig4c), t.gains, |m| m.ss_error_pct),
        fig5_ripple_pct: pid_metric(scenarios.get(Fig::Fig5), t.gains, |m| m.ripple_pct),
    }
}

/// Tunes the PID at Fig. 4(a) three ways and runs each result at Fig. 4(b), 4(c) and 5.
pub fn tuning_study(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<TuningStudy> {
    let s = scenarios.get(Fig::Fig4a);
    // The paper's searches had no gain bounds.
    let paper = TuneSettings::paper().without_bounds();
    let rosenbrock = tune_pid(s, &paper)?;
    let nelder_mead = tune_pid_nelder_mead(s, &paper)?;
    let alternative = tune_pid(
        s,
        &paper.clone().with_rosenbrock(
            Rosenbrock::new(paper.rosenbrock().initial_steps().to_vec())?
                .with_expansion(settings.alternative_expansion)?,
        )?,
    )?;
    Ok(TuningStudy {
        rosenbrock: tune_record("rosenbrock", &rosenbrock, scenarios),
        nelder_mead: tune_record("nelder_mead", &nelder_mead, scenarios),
        rosenbrock_alternative: tune_record(
            &format!(
                "rosenbrock, expansion {}",
                Num(settings.alternative_expansion)
            ),
            &alternative,
            scenarios,
        ),
        alternative_expansion: settings.alternative_expansion,
        scenario_kp: s.pid_gains().kp,
        scenario_ki: s.pid_gains().ki,
        scenario_kd: s.pid_gains().kd,
    })
}
