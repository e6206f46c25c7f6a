//! The plant part: the scenario's servo on the plant of its valve (amfc-core's `ServoPlant`, or
//! `ValvedServoPlant` with the spool), stepped by amfc-core's `PlantStepper`, the valve current
//! `i_ma` held over each communication step (a whole number of RK4 steps of `dt_s`) and
//! limited to the valve's range as in `Simulation::run_sensed`, and the external force
//! `f_ext_n` held over it too (on top of the scenario's `[load.external_force]`). The outputs
//! at a communication point depend on no input: the force they see is the one held over the
//! step that ended there (none before the first step).
//!
//! The measured outputs (`v_meas_m_per_s`, `a_meas_m_per_s2`) come from one place,
//! [`measured`]. In the paper's ideal loop they are the ideal sensors' continuous reading (v and
//! dv/dt themselves, at every point). In a real loop the scenario's `Sensors` sit here, in the
//! plant: at each controller instant t_k = k T (from t = 0, whatever the communication steps)
//! the true measurement goes through `Sensors::measure`, and its result is held until the next
//! instant, as `Simulation::run_sensed` gives it to the controller. The output `i_spool_ma` (a
//! real loop's) is the spool's position; for the ideal valve, the current `i_ma` itself, limited.

use amfc_core::plant::Plant;
use amfc_core::sampled::{limit, PlantStepper};
use amfc_core::scenario::Scenario;

use super::{whole_steps, Inputs, PartPlant, SensorClock, ServoPart, StepError, WithPlant};
use crate::variables::Signal;
use amfc_core::observe::Column;

/// The servo alone, on the plant `P` of its valve.
#[derive(Debug, Clone)]
pub struct PlantPart<P: PartPlant> {
    stepper: PlantStepper<P>,
    /// The sensors of a real loop; None in the ideal loop (the ideal sensors read continuously).
    sensors: Option<SensorClock>,
    /// The valve's current limit (mA).
    limit_ma: f64,
}

impl<P: PartPlant> PlantPart<P> {
    /// `plant` (the servo of `scenario` with its valve) at rest at t = 0; with the scenario's
    /// sensors, already read at t = 0, when `real_loop`.
    pub fn new(scenario: &Scenario, plant: P, real_loop: bool) -> amfc_core::Result<Self> {
        // The plant alone: the model beside it is the loop's and the controller's.
        let stepper = scenario.stepper(plant).without_model();
        let mut sensors = if real_loop {
            Some(SensorClock::new(scenario)?)
        } else {
            None
        };
        if let Some(sensors) = &mut sensors {
            sensors.arrive(&stepper.measurement());
        }
        Ok(PlantPart {
            stepper,
            sensors,
            limit_ma: scenario.servo().params.current_limit_ma,
        })
    }

    /// t_k = k dt (s).
    pub fn t_s(&self) -> f64 {
        self.stepper.t_s()
    }

    /// dt (s).
    pub fn dt_s(&self) -> f64 {
        self.stepper.dt_s()
    }

    /// Output `signal` now (`inputs` gives the current the spool output of an ideal valve
    /// shows).
    pub fn output(&self, signal: Signal, inputs: &Inputs) -> Option<f64> {
        let s = &self.stepper;
        let out = s.outputs();
        let (v_meas, a_meas) = measured(s, self.sensors.as_ref());
        Some(match signal {
            Signal::Column(Column::VMPerS) => out.v_m_per_s,
            Signal::Column(Column::AMPerS2) => out.a_m_per_s2,
            Signal::Column(Column::PLPa) => out.p_l_pa,
            Signal::Column(Column::FLoadN) => out.f_load_n,
            Signal::Column(Column::VMeasMPerS) => v_meas,
            Signal::Column(Column::AMeasMPerS2) => a_meas,
            Signal::Column(Column::ISpoolMa) => {
                // The recorder's rule (`PlantStepper::sample`): the spool, or for the ideal
                // valve the current applied from now, i_ma limited.
                let u = limit(s.t_s(), inputs.i_ma, self.limit_ma).unwrap_or(inputs.i_ma);
                s.sample(&s.measurement(), u).i_spool_ma
            }
            _ => return None,
        })
    }

    /// Advances over `h_s` (a whole number of dt) with the current `i_ma` (limited to the
    /// valve's range) and the external force `f_ext_n` held; the sensors read at each
    /// controller instant on the way.
    pub fn do_step(&mut self, h_s: f64, i_ma: f64, f_ext_n: f64) -> Result<(), StepError> {
        let n = whole_steps(h_s, self.dt_s(), "RK4 steps")?;
        if !f_ext_n.is_finite() {
            return Err(StepError::Model(amfc_core::Error::out_of_range(
                "f_ext_n", "finite", f_ext_n,
            )));
        }
        self.stepper.plant_mut().hold_external_force_n(f_ext_n);
        let u = limit(self.stepper.t_s(), i_ma, self.limit_ma)?;
        for _ in 0..n {
            self.stepper.step(u)?;
            if let Some(sensors) = self.sensors.as_mut() {
                sensors.arrive(&self.stepper.measurement());
            }
        }
        Ok(())
    }
}

impl<P: PartPlant> ServoPart for PlantPart<P> {
    fn t_s(&self) -> f64 {
        PlantPart::t_s(self)
    }

    fn dt_s(&self) -> f64 {
        PlantPart::dt_s(self)
    }

    fn output(&self, signal: Signal, inputs: &Inputs) -> Option<f64> {
        PlantPart::output(self, signal, inputs)
    }

    fn do_step(&mut self, h_s: f64, inputs: &Inputs) -> Result<(), StepError> {
        PlantPart::do_step(self, h_s, inputs.i_ma, inputs.f_ext_n)
    }

    fn boxed_clone(&self) -> Box<dyn ServoPart> {
        Box::new(self.clone())
    }
}

/// Builds the plant part on the plant of the scenario's valve ([`super::on_valve_plant`]).
pub struct BuildPlant<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// The export's structure: a real loop's sensors, or the ideal loop's.
    pub real_loop: bool,
}

impl WithPlant for BuildPlant<'_> {
    type Output = amfc_core::Result<Box<dyn ServoPart>>;

    fn with<P: PartPlant>(self, plant: P) -> Self::Output {
        Ok(Box::new(PlantPart::new(
            self.scenario,
            plant,
            self.real_loop,
        )?))
    }
}

/// What the velocity and acceleration sensors read now: in a real loop, what the scenario's
/// sensors gave at the last controller instant (`sensors`); in the ideal loop (no `sensors`),
/// the stepper's own measurement, v and dv/dt themselves. The one place the plant's measured
/// outputs come from.
pub fn measured<P: Plant>(s: &PlantStepper<P>, sensors: Option<&SensorClock>) -> (f64, f64) {
    let m = sensors.map_or_else(|| s.measurement(), |sensors| *sensors.read());
    (m.v_m_per_s, m.a_m_per_s2)
}
