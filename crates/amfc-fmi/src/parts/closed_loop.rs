//! The loop part: the scenario's discrete controller on the plant of its valve, through its
//! sensors: amfc-core's `SampledRun`, the one sampled loop that `Scenario::simulate` runs for a
//! real loop (and `amfc realtime` on a wall clock), with the outputs of each sample at the
//! communication points.
//!
//! A `SampledRun` arrives at t_k (the sensors read and the controller updates at a controller
//! instant), gives sample k, then steps the plant. Here it has arrived at t = 0 when the part is
//! built, and at the end of each step of `fmi2DoStep`, so the outputs at t_k are the sample k of
//! that run, bit for bit.

use amfc_control::AnyController;
use amfc_core::observe::Sample;
use amfc_core::sampled::SampledRun;
use amfc_core::scenario::{ControllerKind, Scenario};

use super::{whole_steps, Inputs, PartPlant, ServoPart, StepError, WithPlant};
use crate::variables::Signal;

/// The closed loop, on the plant `P` of its valve.
#[derive(Debug, Clone)]
pub struct LoopPart<P: PartPlant> {
    run: SampledRun<P, AnyController>,
    /// The sample at t_k.
    sample: Sample,
}

impl<P: PartPlant> LoopPart<P> {
    /// The loop of `scenario` on `plant` (its servo with its valve) with its `kind` controller
    /// at t = 0 (the sensors' first reading and the controller's first update done).
    pub fn new(scenario: &Scenario, plant: P, kind: ControllerKind) -> amfc_core::Result<Self> {
        let controller = scenario.controller(kind)?.ok_or_else(|| {
            amfc_core::Error::parse(format!("{kind} is not a controller an FMU can hold"))
        })?;
        let mut run = SampledRun::new(scenario.stepper(plant), scenario.sampled_loop(controller)?);
        let sample = run.sample()?;
        Ok(LoopPart { run, sample })
    }

    /// t_k = k dt (s).
    pub fn t_s(&self) -> f64 {
        self.sample.t_s
    }

    /// dt (s).
    pub fn dt_s(&self) -> f64 {
        self.run.stepper().dt_s()
    }

    /// The sample at t_k.
    pub fn sample(&self) -> &Sample {
        &self.sample
    }

    /// Output `signal` now: the sample's column of that name.
    pub fn output(&self, signal: Signal) -> Option<f64> {
        match signal {
            Signal::Column(c) => Some(c.of(&self.sample)),
            // An input of the plant part only.
            Signal::FExtN => None,
        }
    }

    /// Runs the loop over `h_s` (a whole number of dt).
    pub fn do_step(&mut self, h_s: f64) -> Result<(), StepError> {
        let n = whole_steps(h_s, self.dt_s(), "RK4 steps")?;
        for _ in 0..n {
            self.run.advance()?;
            self.sample = self.run.sample()?;
        }
        Ok(())
    }
}

impl<P: PartPlant> ServoPart for LoopPart<P> {
    fn t_s(&self) -> f64 {
        LoopPart::t_s(self)
    }

    fn dt_s(&self) -> f64 {
        LoopPart::dt_s(self)
    }

    fn output(&self, signal: Signal, _inputs: &Inputs) -> Option<f64> {
        LoopPart::output(self, signal)
    }

    fn do_step(&mut self, h_s: f64, _inputs: &Inputs) -> Result<(), StepError> {
        LoopPart::do_step(self, h_s)
    }

    fn boxed_clone(&self) -> Box<dyn ServoPart> {
        Box::new(self.clone())
    }
}

/// Builds the loop part on the plant of the scenario's valve ([`super::on_valve_plant`]).
pub struct BuildLoop<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// The controller.
    pub kind: ControllerKind,
}

impl WithPlant for BuildLoop<'_> {
    type Output = amfc_core::Result<Box<dyn ServoPart>>;

    fn with<P: PartPlant>(self, plant: P) -> Self::Output {
        Ok(Box::new(LoopPart::new(self.scenario, plant, self.kind)?))
    }
}
