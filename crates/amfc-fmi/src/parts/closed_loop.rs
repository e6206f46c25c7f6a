//! The loop part: the scenario's discrete controller on the plant of its valve, through its
//! sensors, the run of `Simulation::run_sensed` (which, with the ideal loop's sensors, is
//! `Simulation::run_sampled`), with the outputs of each sample at the communication points.
//!
//! `run_sensed`'s loop body is, for each step k: the true measurement; at a controller instant,
//! the sensors read it and the controller's `update` of that reading, limited to the valve's
//! range, gives the current; record the sample (the true state, what the controller read, the
//! spool); step the plant with the current held. Here arriving at t_k does the first three (at
//! t = 0 when the part is built, then at the end of each step of `fmi2DoStep`), so the outputs
//! at t_k are the sample k of that run, bit for bit.

use amfc_control::{AnyController, Controller, Measurement};
use amfc_core::observe::Sample;
use amfc_core::plant::Plant;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sim::PlantStepper;

use super::stepper::OwnedStepper;
use super::{whole_steps, Inputs, PartPlant, SensorClock, ServoPart, StepError, WithPlant};
use crate::variables::Signal;

/// The closed loop, on the plant `P` of its valve.
#[derive(Debug, Clone)]
pub struct LoopPart<P: PartPlant> {
    stepper: OwnedStepper<P>,
    controller: AnyController,
    /// The sensors, read at each controller instant.
    sensors: SensorClock,
    /// The current applied from t_k (mA).
    u_ma: f64,
    /// The sample at t_k.
    sample: Sample,
}

/// Where the loop is between two steps: the controller, its sensors, the held current.
struct Head<'a> {
    controller: &'a mut AnyController,
    sensors: &'a mut SensorClock,
    u_ma: &'a mut f64,
}

impl Head<'_> {
    /// Arrives at the stepper's t_k: the true measurement; at a controller instant the sensors
    /// read it and the controller updates on their reading; gives the sample k.
    fn arrive<P: Plant>(&mut self, s: &PlantStepper<'_, P>) -> amfc_core::Result<Sample> {
        let truth: Measurement = s.measurement();
        if let Some(read) = self.sensors.arrive(&truth) {
            *self.u_ma = s.limit(truth.t_s, self.controller.update(&read))?;
        }
        let read = self.sensors.read();
        // This step's t and r, with what the controller read at its last instant.
        let shown = Measurement::new(truth.t_s, truth.r_m_per_s, read.v_m_per_s, read.a_m_per_s2);
        Ok(s.sample(&shown, *self.u_ma))
    }
}

impl<P: PartPlant> LoopPart<P> {
    /// The loop of `scenario` on `plant` (its servo with its valve) with its `kind` controller
    /// at t = 0 (the sensors' first reading and the controller's first update done).
    pub fn new(scenario: &Scenario, plant: P, kind: ControllerKind) -> amfc_core::Result<Self> {
        let controller = scenario.controller(kind)?.ok_or_else(|| {
            amfc_core::Error::parse(format!("{kind} is not a controller an FMU can hold"))
        })?;
        let mut part = LoopPart {
            stepper: OwnedStepper::new(scenario, plant),
            controller,
            sensors: SensorClock::new(scenario)?,
            u_ma: 0.0,
            sample: Sample::default(),
        };
        let sample = {
            let (mut head, stepper) = part.split();
            stepper.with(|s| head.arrive(s))?
        };
        part.sample = sample;
        Ok(part)
    }

    fn split(&mut self) -> (Head<'_>, &mut OwnedStepper<P>) {
        (
            Head {
                controller: &mut self.controller,
                sensors: &mut self.sensors,
                u_ma: &mut self.u_ma,
            },
            &mut self.stepper,
        )
    }

    /// t_k = k dt (s).
    pub fn t_s(&self) -> f64 {
        self.sample.t_s
    }

    /// dt (s).
    pub fn dt_s(&self) -> f64 {
        self.stepper.dt_s()
    }

    /// The sample at t_k.
    pub fn sample(&self) -> &Sample {
        &self.sample
    }

    /// Output `signal` now: the sample's column of that name.
    pub fn output(&self, signal: Signal) -> Option<f64> {
        let s = &self.sample;
        Some(match signal {
            Signal::RMPerS => s.r_m_per_s,
            Signal::VModelMPerS => s.v_model_m_per_s,
            Signal::VMPerS => s.v_m_per_s,
            Signal::AMPerS2 => s.a_m_per_s2,
            Signal::PLPa => s.p_l_pa,
            Signal::IMa => s.i_ma,
            Signal::FLoadN => s.f_load_n,
            Signal::AModelMPerS2 => s.a_model_m_per_s2,
            Signal::VMeasMPerS => s.v_meas_m_per_s,
            Signal::AMeasMPerS2 => s.a_meas_m_per_s2,
            Signal::ISpoolMa => s.i_spool_ma,
            // An input of the plant part only.
            Signal::FExtN => return None,
        })
    }

    /// Runs the loop over `h_s` (a whole number of dt).
    pub fn do_step(&mut self, h_s: f64) -> Result<(), StepError> {
        let n = whole_steps(h_s, self.dt_s(), "RK4 steps")?;
        let mut sample = self.sample;
        let (mut head, stepper) = self.split();
        let result = stepper.with(|s| -> amfc_core::Result<()> {
            for _ in 0..n {
                s.step(*head.u_ma)?;
                sample = head.arrive(s)?;
            }
            Ok(())
        });
        self.sample = sample;
        result.map_err(StepError::from)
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
