//! The three parts an FMU can be, each a thin driver of amfc-core and amfc-control that owns
//! no physics: [`plant::PlantPart`] (amfc-core's `PlantStepper`, and the scenario's `Sensors`
//! in a real loop), [`controller::ControllerPart`] (a discrete `amfc_control` controller's
//! `output` / `advance`) and [`closed_loop::LoopPart`] (amfc-core's `SampledRun`, the sampled
//! loop every engine runs). [`PartModel`] is the one the instance holds.
//!
//! The plant and the loop run on the plant of the scenario's valve: amfc-core's `ServoPlant`
//! for the ideal valve, `ValvedServoPlant` with its first- or second-order spool otherwise. The
//! valve model is matched once, when the part is built ([`PartModel::build`]), and the part,
//! generic over the plant, is boxed behind [`ServoPart`]; a step is then the same code as a
//! run of that plant.
//!
//! Time is a count of RK4 steps of the scenario's `dt_s`, t_k = k dt, as in every run; a
//! communication step is a whole number of steps ([`whole_steps`]).

pub mod closed_loop;
pub mod controller;
pub mod plant;

use amfc_control::Measurement;
use amfc_core::sampled::Instants;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sensor::Sensors;
use amfc_core::Num;

use crate::export::Part;
use crate::variables::Signal;
use amfc_core::observe::Column;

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
    /// External force on the piston (N): the plant's input.
    pub f_ext_n: f64,
}

impl Inputs {
    /// The value of input `signal` (None for a signal that is no input).
    pub fn get(&self, signal: Signal) -> Option<f64> {
        match signal {
            Signal::Column(Column::IMa) => Some(self.i_ma),
            Signal::Column(Column::RMPerS) => Some(self.r_m_per_s),
            Signal::Column(Column::VMPerS) => Some(self.v_m_per_s),
            Signal::Column(Column::AMPerS2) => Some(self.a_m_per_s2),
            Signal::FExtN => Some(self.f_ext_n),
            _ => None,
        }
    }

    /// Sets input `signal`; false for a signal that is no input.
    pub fn set(&mut self, signal: Signal, value: f64) -> bool {
        let slot = match signal {
            Signal::Column(Column::IMa) => &mut self.i_ma,
            Signal::Column(Column::RMPerS) => &mut self.r_m_per_s,
            Signal::Column(Column::VMPerS) => &mut self.v_m_per_s,
            Signal::Column(Column::AMPerS2) => &mut self.a_m_per_s2,
            Signal::FExtN => &mut self.f_ext_n,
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

/// A part over one of amfc-core's plants (the plant part or the loop part), as the instance
/// holds it: boxed, so one type serves every valve model.
pub trait ServoPart: std::fmt::Debug + Send {
    /// The part's time t_k = k dt (s).
    fn t_s(&self) -> f64;

    /// The RK4 step dt (s).
    fn dt_s(&self) -> f64;

    /// Output `signal` now, with `inputs` set (None for a signal that is no output of the part).
    fn output(&self, signal: Signal, inputs: &Inputs) -> Option<f64>;

    /// Advances over a communication step of `h_s` seconds with `inputs` held.
    fn do_step(&mut self, h_s: f64, inputs: &Inputs) -> Result<(), StepError>;

    /// A copy of the whole part (plant, spool and sensor states), for an FMU state.
    fn boxed_clone(&self) -> Box<dyn ServoPart>;
}

impl Clone for Box<dyn ServoPart> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

/// What a plant type needs to be boxed behind [`ServoPart`]: one of amfc-core's servo plants,
/// which take the plant part's input `f_ext_n` (amfc-core's `ServoFamily`).
pub use amfc_core::plant::ServoFamily as PartPlant;
/// Something built on a plant of any type: what [`on_valve_plant`] hands the scenario's plant.
pub use amfc_core::plant::WithPlant;

/// `f` on the plant of the scenario's valve (`Scenario::on_valve_plant`: the plants of
/// `Scenario::simulate`).
pub fn on_valve_plant<F: WithPlant>(scenario: &Scenario, f: F) -> F::Output {
    scenario.on_valve_plant(f)
}

/// The scenario's sensors read once per controller period, from k = 0, exactly as the sampled
/// loop reads them (`amfc_core::sampled::SampledLoop`): at each controller instant the true
/// measurement goes through `Sensors::measure`, and what it returned is held until the next
/// one. Its state is the sensors' whole memory (delay line, noise generator, differentiator),
/// copied with it.
#[derive(Debug, Clone)]
pub struct SensorClock {
    sensors: Sensors,
    instants: Instants,
    /// What the sensors gave at the last controller instant.
    read: Measurement,
}

impl SensorClock {
    /// The sensors of `scenario` at k = 0, before their first reading.
    pub fn new(scenario: &Scenario) -> amfc_core::Result<Self> {
        let timing = scenario.timing();
        timing.validate()?;
        Ok(SensorClock {
            sensors: scenario.sensors()?,
            instants: Instants::new(timing.controller_substeps),
            read: Measurement::default(),
        })
    }

    /// Arrives at t_k with the plant's true measurement `truth` there: at a controller instant
    /// the sensors read it, and that reading is returned (None between instants).
    pub fn arrive(&mut self, truth: &Measurement) -> Option<Measurement> {
        let instant = self.instants.tick();
        if instant {
            self.read = self.sensors.measure(truth);
        }
        instant.then_some(self.read)
    }

    /// What the sensors gave at the last controller instant (v_meas, a_meas held in between).
    pub fn read(&self) -> &Measurement {
        &self.read
    }
}

/// A built part.
// One per FMU instance, matched once per call: boxing the controller buys nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum PartModel {
    /// The servo (on the plant of its valve, with its sensors in a real loop).
    Plant(Box<dyn ServoPart>),
    /// A controller.
    Controller(controller::ControllerPart),
    /// The closed loop (on the plant of its valve, through its sensors).
    Loop(Box<dyn ServoPart>),
}

impl PartModel {
    /// `part` of `scenario` with `controller`, at t = 0. `real_loop` is the export's structure
    /// (`Export::real_loop`): whether the plant's measured outputs are the sampled sensors'
    /// (held between controller instants) or the ideal sensors' continuous reading; it is fixed
    /// at export, whatever values the parameters take.
    pub fn build(
        scenario: &Scenario,
        part: Part,
        controller: Option<ControllerKind>,
        real_loop: bool,
    ) -> amfc_core::Result<Self> {
        let kind =
            || controller.ok_or_else(|| amfc_core::Error::parse("this part needs a controller"));
        Ok(match part {
            Part::Plant => PartModel::Plant(on_valve_plant(
                scenario,
                plant::BuildPlant {
                    scenario,
                    real_loop,
                },
            )?),
            Part::Controller => {
                PartModel::Controller(controller::ControllerPart::new(scenario, kind()?)?)
            }
            Part::Loop => PartModel::Loop(on_valve_plant(
                scenario,
                closed_loop::BuildLoop {
                    scenario,
                    kind: kind()?,
                },
            )?),
        })
    }

    /// The part's time t_k = k dt (s).
    pub fn t_s(&self) -> f64 {
        match self {
            PartModel::Plant(p) | PartModel::Loop(p) => p.t_s(),
            PartModel::Controller(c) => c.t_s(),
        }
    }

    /// The RK4 step dt (s).
    pub fn dt_s(&self) -> f64 {
        match self {
            PartModel::Plant(p) | PartModel::Loop(p) => p.dt_s(),
            PartModel::Controller(c) => c.dt_s(),
        }
    }

    /// Output `signal` now, with `inputs` set (None for a signal that is no output of the part).
    pub fn output(&self, signal: Signal, inputs: &Inputs) -> Option<f64> {
        match self {
            PartModel::Plant(p) | PartModel::Loop(p) => p.output(signal, inputs),
            PartModel::Controller(c) => c.output(signal, inputs),
        }
    }

    /// Advances over a communication step of `h_s` seconds with `inputs` held.
    pub fn do_step(&mut self, h_s: f64, inputs: &Inputs) -> Result<(), StepError> {
        match self {
            PartModel::Plant(p) | PartModel::Loop(p) => p.do_step(h_s, inputs),
            PartModel::Controller(c) => c.do_step(h_s, inputs),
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
            "the communication step {} s is not a whole number of {what} ({} s): {} / {} = {}",
            Num(h_s),
            Num(unit_s),
            Num(h_s),
            Num(unit_s),
            Num(ratio)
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
            msg.contains("is not a whole number of RK4 steps (5e-5 s)"),
            "{msg}"
        );
    }
}
