//! The plant part: the scenario's servo stepped by amfc-core's `PlantStepper`, the valve current
//! `i_ma` held over each communication step (a whole number of RK4 steps of `dt_s`) and limited
//! to the valve's range as in `Simulation::run_sampled`.
//!
//! The measured outputs (`v_meas_m_per_s`, `a_meas_m_per_s2`) come from one place,
//! [`measured`]: the stepper's own measurement, today the ideal sensors' (equal to v and dv/dt).

use amfc_core::plant::ServoPlant;
use amfc_core::scenario::Scenario;
use amfc_core::sim::PlantStepper;

use super::stepper::OwnedStepper;
use super::{whole_steps, StepError};
use crate::variables::Signal;

/// The servo alone.
#[derive(Debug, Clone)]
pub struct PlantPart {
    stepper: OwnedStepper,
}

impl PlantPart {
    /// The servo of `scenario` at rest at t = 0.
    pub fn new(scenario: &Scenario) -> Self {
        PlantPart {
            stepper: OwnedStepper::new(scenario),
        }
    }

    /// t_k = k dt (s).
    pub fn t_s(&self) -> f64 {
        self.stepper.read(|s| s.t_s())
    }

    /// dt (s).
    pub fn dt_s(&self) -> f64 {
        self.stepper.dt_s()
    }

    /// Output `signal` now (None for a signal that is no output of the plant).
    pub fn output(&self, signal: Signal) -> Option<f64> {
        self.stepper.read(|s| {
            let out = s.outputs();
            let (v_meas, a_meas) = measured(s);
            Some(match signal {
                Signal::VMPerS => out.v_m_per_s,
                Signal::AMPerS2 => out.a_m_per_s2,
                Signal::PLPa => out.p_l_pa,
                Signal::FLoadN => out.f_load_n,
                Signal::VMeasMPerS => v_meas,
                Signal::AMeasMPerS2 => a_meas,
                _ => return None,
            })
        })
    }

    /// Integrates over `h_s` (a whole number of dt) with the current `i_ma` held, limited to
    /// +-current_limit_ma; a non-finite current is an error.
    pub fn do_step(&mut self, h_s: f64, i_ma: f64) -> Result<(), StepError> {
        let n = whole_steps(h_s, self.dt_s(), "RK4 steps")?;
        self.stepper.with(|s| {
            let u = s.limit(s.t_s(), i_ma)?;
            for _ in 0..n {
                s.step(u)?;
            }
            Ok(())
        })
    }
}

/// What the velocity and acceleration sensors read now: the stepper's measurement (the ideal
/// sensors, so v and dv/dt themselves). The one place the plant's measured outputs come from.
pub fn measured(s: &PlantStepper<'_, ServoPlant>) -> (f64, f64) {
    let m = s.measurement();
    (m.v_m_per_s, m.a_m_per_s2)
}
