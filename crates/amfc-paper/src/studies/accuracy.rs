//! RK4's accuracy at the controller period: 1 and 16 substeps, and the held-sampling difference.

use serde::Serialize;

use crate::record::max_abs_difference;
use crate::{Fig, PaperScenarios, ReproduceSettings, Variant};
use amfc_core::observe::{Observer, Sample};
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::{Num, Result};

/// Keeps v of every `every`-th sample.
struct VelocityEvery {
    every: usize,
    v: Vec<f64>,
}

impl Observer for VelocityEvery {
    fn on_sample(&mut self, k: usize, sample: &Sample) -> Result<()> {
        if k.is_multiple_of(self.every) {
            self.v.push(sample.v_m_per_s);
        }
        Ok(())
    }
}

fn velocities(s: &Scenario, kind: ControllerKind, every: usize) -> Result<Vec<f64>> {
    let mut o = VelocityEvery {
        every,
        v: Vec::with_capacity(s.timing().n_steps() / every + 1),
    };
    s.simulate(kind, &mut o)?;
    Ok(o.v)
}

/// RK4 accuracy of one run (docs/model.md §10).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccuracyRow {
    /// Which figure.
    pub fig: Fig,
    /// Which controller.
    pub controller: String,
    /// The fine RK4 step (s).
    pub fine_dt_s: f64,
    /// The controller period of the substep check (s).
    pub controller_period_s: f64,
    /// Largest |v| difference at the common times between 1 and `fine_substeps` RK4 substeps
    /// under the same controller period (m/s): the integration error.
    pub substeps_max_dv_m_per_s: f64,
    /// Largest |v| difference at the common times between dt and dt / `fine_substeps` with the
    /// controller held over one step (m/s): this also shortens the controller period, so it
    /// changes the closed loop itself.
    pub held_max_dv_m_per_s: f64,
}

/// Each figure's AMFC and PID at dt with 1 and with `fine_substeps` RK4 substeps per 50 us
/// controller period, and at dt / `fine_substeps` held.
pub fn accuracy_check(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<Vec<AccuracyRow>> {
    let n = settings.fine_substeps;
    let mut rows = Vec::new();
    for fig in Fig::ALL {
        let s = scenarios.get(fig);
        let dt = s.timing().dt_s;
        let period = s.timing().controller_period_s();
        let fine_dt = dt / n as f64;
        let substeps = Variant::set(&[
            format!("simulation.dt_s={}", Num(fine_dt)),
            format!("simulation.controller_period_s={}", Num(period)),
        ])
        .apply(s)?;
        let held = Variant::set(&[format!("simulation.dt_s={}", Num(fine_dt))]).apply(s)?;
        for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
            let base = velocities(s, kind, 1)?;
            let diff = |fine: &Scenario| -> Result<f64> {
                let v = velocities(fine, kind, n)?;
                Ok(max_abs_difference(&base, &v).unwrap_or(f64::NAN))
            };
            rows.push(AccuracyRow {
                fig,
                controller: kind.name().into(),
                fine_dt_s: fine_dt,
                controller_period_s: period,
                substeps_max_dv_m_per_s: diff(&substeps)?,
                held_max_dv_m_per_s: diff(&held)?,
            });
        }
    }
    Ok(rows)
}
