//! The controller part: the scenario's discrete controller (`Scenario::controller`, an
//! `amfc_control::AnyController`) driven by its two halves. At a communication point its current
//! is `output` of the inputs set there and its state (direct feedthrough); `fmi2DoStep` calls
//! `advance` with that current, once per controller period of the step (a whole number of
//! periods), the inputs held.
//!
//! The model outputs are those of the reference model the controller follows ([`FollowedModel`],
//! the loop part's model at the same instants, integrated with r held): the AMFC's own (`AmfcController::model_state`); for the
//! PID, which has none, the scenario's reference model advanced beside it the way the AMFC
//! advances its own (RK4 over the period, r held).

use amfc_control::{AnyController, Controller, Measurement, Period, ReferenceModel};
use amfc_core::scenario::{ControllerKind, Scenario};

use super::{whole_steps, Inputs, StepError};
use crate::variables::Signal;
use amfc_core::observe::Column;

/// The reference model a discrete controller follows, as the controller FMU reports it
/// (`v_model_m_per_s`, `a_model_m_per_s2`, docs/fmi.md: the loop FMU's model, integrated with
/// the r it is given held over each period): the AMFC's own
/// (`AmfcController::model_state`), or for a controller with none (the PID) the scenario's
/// model advanced beside it as the AMFC advances its own, over each controller period by RK4
/// steps of dt with r held at the period's start. Read at t_k before the controller's update
/// there. A model that becomes non-finite is the run's error, as in every engine.
#[derive(Debug, Clone)]
pub struct FollowedModel {
    model: ReferenceModel,
    /// The state of the model beside a controller that has none of its own.
    beside: Option<[f64; 2]>,
    period: Period,
}

impl FollowedModel {
    /// The model `controller` (the scenario's) follows, at rest.
    pub fn new(scenario: &Scenario, controller: &AnyController) -> amfc_core::Result<Self> {
        Ok(FollowedModel {
            model: *scenario.model(),
            beside: match controller {
                AnyController::Amfc(_) => None,
                _ => Some([0.0; 2]),
            },
            period: scenario.timing().period()?,
        })
    }

    /// Its state [v_m (m/s), dv_m/dt (m/s^2)] beside `controller` (the one it was built for).
    pub fn state(&self, controller: &AnyController) -> [f64; 2] {
        match (controller, &self.beside) {
            (AnyController::Amfc(c), _) => c.model_state(),
            (_, Some(x)) => *x,
            _ => [0.0; 2],
        }
    }

    /// After `controller`'s update at an instant where the command was `r_m_per_s` (m/s): the
    /// model beside it one period on, and the check that the model the controller follows is
    /// finite at `t_next_s` (s), the next instant.
    pub fn advance(
        &mut self,
        controller: &AnyController,
        r_m_per_s: f64,
        t_next_s: f64,
    ) -> amfc_core::Result<()> {
        if let Some(x) = &mut self.beside {
            *x =
                self.model
                    .advance_held(x, r_m_per_s, self.period.step_s(), self.period.substeps());
        }
        let x = self.state(controller);
        if x[0].is_finite() && x[1].is_finite() {
            return Ok(());
        }
        Err(amfc_core::sim::model_failure(
            &self.model,
            t_next_s,
            &x,
            0,
            self.period.step_s(),
        ))
    }
}

/// A discrete controller alone.
#[derive(Debug, Clone)]
pub struct ControllerPart {
    controller: AnyController,
    /// The model it follows.
    model: FollowedModel,
    period: Period,
    dt_s: f64,
    /// RK4 steps of dt per controller period.
    substeps: u64,
    /// RK4 steps of dt since t = 0.
    step: u64,
}

impl ControllerPart {
    /// The `kind` controller of `scenario` (amfc, hgmfc or pid) in its initial state.
    pub fn new(scenario: &Scenario, kind: ControllerKind) -> amfc_core::Result<Self> {
        let timing = scenario.timing();
        let controller = scenario.controller(kind)?.ok_or_else(|| {
            amfc_core::Error::parse(format!("{kind} is not a controller an FMU can hold"))
        })?;
        let model = FollowedModel::new(scenario, &controller)?;
        Ok(ControllerPart {
            controller,
            model,
            period: timing.period()?,
            dt_s: timing.dt_s,
            substeps: timing.controller_substeps as u64,
            step: 0,
        })
    }

    /// t_k = k dt (s).
    pub fn t_s(&self) -> f64 {
        self.step as f64 * self.dt_s
    }

    /// dt (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    fn measurement(&self, step: u64, inputs: &Inputs) -> Measurement {
        Measurement::new(
            step as f64 * self.dt_s,
            inputs.r_m_per_s,
            inputs.v_m_per_s,
            inputs.a_m_per_s2,
        )
    }

    /// The reference model's state [v_m, dv_m/dt].
    fn model_state(&self) -> [f64; 2] {
        self.model.state(&self.controller)
    }

    /// Output `signal` now for `inputs` (None for a signal that is no output of the controller).
    pub fn output(&self, signal: Signal, inputs: &Inputs) -> Option<f64> {
        match signal {
            Signal::Column(Column::IMa) => {
                Some(self.controller.output(&self.measurement(self.step, inputs)))
            }
            Signal::Column(Column::VModelMPerS) => Some(self.model_state()[0]),
            Signal::Column(Column::AModelMPerS2) => Some(self.model_state()[1]),
            _ => None,
        }
    }

    /// Advances over `h_s` (a whole number of controller periods), the inputs held.
    pub fn do_step(&mut self, h_s: f64, inputs: &Inputs) -> Result<(), StepError> {
        let n = whole_steps(h_s, self.period.period_s(), "controller periods")?;
        for _ in 0..n {
            let m = self.measurement(self.step, inputs);
            let u = self.controller.output(&m);
            self.controller.advance(&m, u);
            self.step += self.substeps;
            self.model
                .advance(&self.controller, m.r_m_per_s, self.t_s())?;
        }
        Ok(())
    }
}
