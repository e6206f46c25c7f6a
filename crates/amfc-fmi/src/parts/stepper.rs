//! amfc-core's `PlantStepper` with what it borrows owned beside it ([`OwnedStepper`]), so an
//! instance can keep it between calls and copy it for `fmi2GetFMUstate`.
//!
//! `PlantStepper` borrows its plant and reference; an instance cannot hold both a value and a
//! borrow of it, so it keeps the plant, the reference, the model and the stepper's position
//! (step count, plant state, model state), and puts a stepper together for each call
//! (`PlantStepper::new` then `restore`: a few copies, no arithmetic, so the numbers are those
//! of one stepper kept across the calls). The plant is any of amfc-core's: the paper's
//! `ServoPlant` or a `ValvedServoPlant` of the scenario's valve, whose state carries the spool
//! (kept whole here). What else a loop carries between steps (the sensors' delay line, noise
//! generator and differentiator) is kept by the parts beside their stepper.

use amfc_core::model::ReferenceModel;
use amfc_core::plant::Plant;
use amfc_core::reference::Reference;
use amfc_core::scenario::Scenario;
use amfc_core::sim::PlantStepper;

/// The scenario's plant `P` on its grid, stepped as `Simulation::run_sensed` steps it.
#[derive(Debug, Clone)]
pub struct OwnedStepper<P: Plant> {
    plant: P,
    model: ReferenceModel,
    reference: Reference,
    dt_s: f64,
    /// Steps taken, k.
    step: u64,
    /// The plant's state ([v (m/s), P_l (Pa)], and the spool's states for a valve with
    /// dynamics), kept whole.
    x: P::State,
    /// The reference model's state [v_m (m/s), dv_m/dt (m/s^2)].
    model_state: [f64; 2],
}

impl<P: Plant> OwnedStepper<P> {
    /// `plant` (the scenario's, for its valve) at rest at t = 0, on the grid of `scenario`.
    pub fn new(scenario: &Scenario, plant: P) -> Self {
        let x = plant.initial_state();
        OwnedStepper {
            plant,
            model: *scenario.model(),
            reference: scenario.reference().clone(),
            dt_s: scenario.timing().dt_s,
            step: 0,
            x,
            model_state: [0.0; 2],
        }
    }

    /// The RK4 step dt (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Runs `f` on the stepper at its current position, and keeps where `f` left it.
    pub fn with<R>(&mut self, f: impl FnOnce(&mut PlantStepper<'_, P>) -> R) -> R {
        let (result, step, x, model_state) = {
            let mut s =
                PlantStepper::new(&self.plant, &self.model, &self.reference, self.dt_s, self.x);
            s.restore(self.step, self.x, self.model_state);
            let result = f(&mut s);
            (result, s.steps(), *s.state(), s.model_state())
        };
        self.step = step;
        self.x = x;
        self.model_state = model_state;
        result
    }

    /// Reads the stepper at its current position.
    pub fn read<R>(&self, f: impl FnOnce(&PlantStepper<'_, P>) -> R) -> R {
        let mut s = PlantStepper::new(&self.plant, &self.model, &self.reference, self.dt_s, self.x);
        s.restore(self.step, self.x, self.model_state);
        f(&s)
    }
}

impl<P: super::PartPlant> OwnedStepper<P> {
    /// Holds the external force `f_n` (N) on the plant from now on (the plant part's input
    /// `f_ext_n`); kept with the plant, so an FMU state keeps it too.
    pub fn hold_external_force_n(&mut self, f_n: f64) {
        self.plant.hold_external_force_n(f_n);
    }
}
