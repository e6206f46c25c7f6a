//! The three parts an FMU can be, each a thin driver of amfc-core and amfc-control that owns
//! no physics: [`plant::PlantPart`] (amfc-core's `PlantStepper`), [`controller::ControllerPart`]
//! (a discrete `amfc_control` controller's `output` / `advance`) and [`closed_loop::LoopPart`]
//! (the loop body of `Simulation::run_sampled`). [`PartModel`] is the one the instance holds.
//!
//! Time is a count of RK4 steps of the scenario's `dt_s`, t_k = k dt, as in every run; a
//! communication step is a whole number of steps ([`whole_steps`]).

pub mod closed_loop;
pub mod controller;
pub mod plant;
mod stepper;

use amfc_core::scenario::{ControllerKind, Scenario};

use crate::export::Part;
use crate::variables::Signal;

/// The input values an instance holds (what `fmi2SetReal` set; start 0).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Valve current (mA): the plant's input.
    pub i_ma: f64,
    /// Velocity command (m/s): the controller's input.
    pub r_m_per_s: f64,
    /// Measured piston velocity (m/s): the controller's input.
    pub v_m_per_s: f64,
    /// Measured piston acceleration (m/s^2): the controller's input.
    pub a_m_per_s2: f64,
}

impl Inputs {
    /// The value of input `signal` (None for a signal that is no input).
    pub fn get(&self, signal: Signal) -> Option<f64> {
        match signal {
            Signal::IMa => Some(self.i_ma),
            Signal::RMPerS => Some(self.r_m_per_s),
            Signal::VMPerS => Some(self.v_m_per_s),
            Signal::AMPerS2 => Some(self.a_m_per_s2),
            _ => None,
        }
    }

    /// Sets input `signal`; false for a signal that is no input.
    pub fn set(&mut self, signal: Signal, value: f64) -> bool {
        let slot = match signal {
            Signal::IMa => &mut self.i_ma,
            Signal::RMPerS => &mut self.r_m_per_s,
            Signal::VMPerS => &mut self.v_m_per_s,
            Signal::AMPerS2 => &mut self.a_m_per_s2,
            _ => return false,
        };
        *slot = value;
        true
    }
}

/// Why a step was refused or failed.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    /// The step does not fit the part's grid (the instance is unchanged): the message.
    Grid(String),
    /// The model failed while stepping (divergence, a non-finite state or current).
    Model(amfc_core::Error),
}

impl From<amfc_core::Error> for StepError {
    fn from(e: amfc_core::Error) -> Self {
        StepError::Model(e)
    }
}

/// A built part.
// One per instance, copied only for an FMU state: the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum PartModel {
    /// The servo.
    Plant(plant::PlantPart),
    /// A controller.
    Controller(controller::ControllerPart),
    /// The closed loop.
    Loop(closed_loop::LoopPart),
}

impl PartModel {
    /// `part` of `scenario` with `controller`, at t = 0.
    pub fn build(
        scenario: &Scenario,
        part: Part,
        controller: Option<ControllerKind>,
    ) -> amfc_core::Result<Self> {
        let kind =
            || controller.ok_or_else(|| amfc_core::Error::parse("this part needs a controller"));
        Ok(match part {
            Part::Plant => PartModel::Plant(plant::PlantPart::new(scenario)),
            Part::Controller => {
                PartModel::Controller(controller::ControllerPart::new(scenario, kind()?)?)
            }
            Part::Loop => PartModel::Loop(closed_loop::LoopPart::new(scenario, kind()?)?),
        })
    }

    /// The part's time t_k = k dt (s).
    pub fn t_s(&self) -> f64 {
        match self {
            PartModel::Plant(p) => p.t_s(),
            PartModel::Controller(c) => c.t_s(),
            PartModel::Loop(l) => l.t_s(),
        }
    }

    /// The RK4 step dt (s).
    pub fn dt_s(&self) -> f64 {
        match self {
            PartModel::Plant(p) => p.dt_s(),
            PartModel::Controller(c) => c.dt_s(),
            PartModel::Loop(l) => l.dt_s(),
        }
    }

    /// Output `signal` now, with `inputs` set (None for a signal that is no output of the part).
    pub fn output(&self, signal: Signal, inputs: &Inputs) -> Option<f64> {
        match self {
            PartModel::Plant(p) => p.output(signal),
            PartModel::Controller(c) => c.output(signal, inputs),
            PartModel::Loop(l) => l.output(signal),
        }
    }

    /// Advances over a communication step of `h_s` seconds with `inputs` held.
    pub fn do_step(&mut self, h_s: f64, inputs: &Inputs) -> Result<(), StepError> {
        match self {
            PartModel::Plant(p) => p.do_step(h_s, inputs.i_ma),
            PartModel::Controller(c) => c.do_step(h_s, inputs),
            PartModel::Loop(l) => l.do_step(h_s),
        }
    }
}

/// The number n of `unit_s` in a communication step of `h_s` seconds, which must be a whole
/// number >= 1 within 1e-9 relative; otherwise the message says why (`what` names the unit).
pub fn whole_steps(h_s: f64, unit_s: f64, what: &str) -> Result<u64, StepError> {
    let ratio = h_s / unit_s;
    let n = ratio.round();
    if !(n >= 1.0) || (ratio - n).abs() > 1e-9 * n || n > 1e12 {
        return Err(StepError::Grid(format!(
            "the communication step {h_s} s is not a whole number of {what} ({unit_s} s): {h_s} / {unit_s} = {ratio}"
        )));
    }
    Ok(n as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn communication_steps_are_whole_numbers_of_the_unit() {
        assert_eq!(whole_steps(5e-5, 5e-5, "RK4 steps").unwrap(), 1);
        assert_eq!(whole_steps(1e-3, 5e-5, "RK4 steps").unwrap(), 20);
        // What a master's t_(n+1) - t_n gives.
        assert_eq!(whole_steps(0.10005 - 0.1, 5e-5, "RK4 steps").unwrap(), 1);
        for h in [3e-5, 7.5e-5, 0.0, -5e-5, f64::NAN, f64::INFINITY] {
            assert!(whole_steps(h, 5e-5, "RK4 steps").is_err(), "{h}");
        }
        let StepError::Grid(msg) = whole_steps(3e-5, 5e-5, "RK4 steps").unwrap_err() else {
            panic!()
        };
        assert!(
            msg.contains("is not a whole number of RK4 steps (0.00005 s)"),
            "{msg}"
        );
    }
}
