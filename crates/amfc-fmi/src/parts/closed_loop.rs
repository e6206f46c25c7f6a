//! The loop part: the scenario's discrete controller on its plant, the run of
//! `Simulation::run_sampled`, with the outputs of each sample at the communication points.
//!
//! `run_sampled`'s loop body is, for each step k: measure; at a controller instant, the
//! controller's `update` limited to the valve's range gives the current; record the sample; step
//! the plant with the current held. Here arriving at t_k does the first three (at t = 0 when the
//! part is built, then at the end of each step of `fmi2DoStep`), so the outputs at t_k are the
//! sample k of that run, bit for bit.

use amfc_control::{AnyController, Controller, Measurement};
use amfc_core::observe::Sample;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sim::PlantStepper;

use super::stepper::OwnedStepper;
use super::{whole_steps, StepError};
use crate::variables::Signal;

/// The closed loop.
#[derive(Debug, Clone)]
pub struct LoopPart {
    stepper: OwnedStepper,
    controller: AnyController,
    /// RK4 steps per controller period.
    substeps: usize,
    /// Steps left until the controller's next update.
    until_update: usize,
    /// The current applied from t_k (mA).
    u_ma: f64,
    /// The sample at t_k.
    sample: Sample,
}

/// Where the loop is between two steps: the controller, its timing, the held current.
struct Head<'a> {
    controller: &'a mut AnyController,
    substeps: usize,
    until_update: &'a mut usize,
    u_ma: &'a mut f64,
}

impl Head<'_> {
    /// Arrives at the stepper's t_k: measures, updates the controller at a controller instant,
    /// and gives the sample k.
    fn arrive(
        &mut self,
        s: &PlantStepper<'_, amfc_core::plant::ServoPlant>,
    ) -> amfc_core::Result<Sample> {
        let m: Measurement = s.measurement();
        if *self.until_update == 0 {
            *self.u_ma = s.limit(m.t_s, self.controller.update(&m))?;
            *self.until_update = self.substeps;
        }
        *self.until_update -= 1;
        Ok(s.sample(&m, *self.u_ma))
    }
}

impl LoopPart {
    /// The loop of `scenario` with its `kind` controller at t = 0 (the controller's first
    /// update done).
    pub fn new(scenario: &Scenario, kind: ControllerKind) -> amfc_core::Result<Self> {
        let controller = scenario.controller(kind)?.ok_or_else(|| {
            amfc_core::Error::parse(format!("{kind} is not a controller an FMU can hold"))
        })?;
        let timing = scenario.timing();
        timing.validate()?;
        let mut part = LoopPart {
            stepper: OwnedStepper::new(scenario),
            controller,
            substeps: timing.controller_substeps,
            until_update: 0,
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

    fn split(&mut self) -> (Head<'_>, &mut OwnedStepper) {
        (
            Head {
                controller: &mut self.controller,
                substeps: self.substeps,
                until_update: &mut self.until_update,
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
            _ => return None,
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
