//! The lane loop: N runs of one [`super::Shape`] advanced together over one time grid, the
//! servo's right-hand side ([`PlantCoefficients`]), the law ([`ContinuousController`]) and the
//! scoring ([`MetricsAccumulator`]) instantiated for a lane type.
//!
//! It is [`crate::sim::Simulation::run`]'s loop, operation for operation and in the same order
//! (held sampling: u from the outputs at the controller instant, held over the four stages;
//! the AMFC's model inside its state; the scenario's model integrated beside the PID and the
//! constant current for the recorded model velocity), so each lane ends bitwise where its
//! scalar run ends. A lane whose state leaves the runaway limits (or stops being finite) is
//! marked failed at that time and then ignored: no operation mixes lanes, so the others go on
//! unchanged.

use amfc_control::rk4::{rk4_step, Rhs};
use amfc_control::{ContinuousController, Mask, Measurement, Real64, ReferenceModel};

use crate::metrics::MetricsAccumulator;
use crate::plant::{HeldValve, PlantCoefficients};
use crate::reference::step_at;
use crate::sim::{Sampling, Timing};

/// The time and the state [v (m/s), P_l (Pa)] of a lane's first failed check.
pub(super) type Failure = (f64, [f64; 2]);

/// What N lanes of one shape share and what each has of its own, but the law.
pub(super) struct Common<T: Real64> {
    /// The servo's folded constants, per lane.
    pub plant: PlantCoefficients<T>,
    /// The runaway limits |v| (m/s) and |P_l| (Pa), per lane.
    pub limits: [T; 2],
    /// The step's height (m/s) and time (s), per lane.
    pub step: [T; 2],
    /// The scenario's reference model, per lane (the recorded model of the PID and the
    /// constant current).
    pub model: ReferenceModel<T>,
    /// The time grid and the sampling, shared.
    pub timing: Timing,
}

/// A batch: the lanes' common part and their law.
pub(super) struct Batch<'c, T: Real64, C> {
    /// The plant, reference, model and grid.
    pub common: &'c Common<T>,
    /// The law, per lane.
    pub controller: C,
}

/// The closed loop's state: the plant's [v, P_l] and the controller's.
type LoopState<T, C> = ([T; 2], <C as ContinuousController<T>>::State);

impl<T: Real64, C: ContinuousController<T>> Batch<'_, T, C> {
    /// r(t) in every lane.
    #[inline(always)]
    fn reference(&self, t_s: f64) -> T {
        step_at(self.common.step[0], self.common.step[1], t_s)
    }

    /// d/dt of the loop state at a stage with the held valve terms `input` of the current `u_ma`.
    #[inline(always)]
    fn derivative(
        &self,
        t_s: f64,
        x: &LoopState<T, C>,
        input: &HeldValve<T>,
        u_ma: T,
    ) -> LoopState<T, C> {
        let dxp = self.common.plant.derivative(t_s, &x.0, input);
        let m = Measurement::new(t_s, self.reference(t_s), x.0[0], dxp[0]);
        (dxp, self.controller.derivative(&x.1, &m, u_ma))
    }

    /// Runs the batch, scoring every sample into `metrics`; a lane's first failed check is
    /// written to its entry of `failures` (whose length is the number of lanes).
    #[cfg_attr(not(debug_assertions), inline(always))]
    pub fn run(&self, metrics: &mut MetricsAccumulator<T>, failures: &mut [Option<Failure>]) {
        let k = self.common;
        let dt = k.timing.dt_s;
        let n = k.timing.n_steps();
        let substeps = k.timing.controller_substeps;
        let per_stage = k.timing.sampling == Sampling::PerStage;
        let zero = T::splat(0.0);
        let mut x: LoopState<T, C> = ([zero; 2], self.controller.initial_state());
        let own_model = self.controller.reference_model_state(&x.1).is_some();
        let mut monitor = [zero; 2];
        let mut u = zero;
        let mut until_update = 0usize;
        let mut failed = zero.gt(zero);
        for step in 0..=n {
            let t = step as f64 * dt;
            let out = k.plant.outputs(t, &x.0);
            let m = Measurement::new(t, self.reference(t), out.v_m_per_s, out.a_m_per_s2);
            if until_update == 0 || per_stage {
                u = self.controller.output(&x.1, &m);
                until_update = substeps;
            }
            until_update -= 1;
            let x_model = self
                .controller
                .reference_model_state(&x.1)
                .unwrap_or(monitor);
            metrics.add(step, t, m.r_m_per_s, out.v_m_per_s, x_model[0], u);
            if step == n {
                break;
            }
            x = if per_stage {
                rk4_step(&mut PerStageRhs { batch: self }, t, &x, dt)
            } else {
                let mut rhs = HeldRhs {
                    batch: self,
                    input: k.plant.held_valve(u),
                    u_ma: u,
                };
                rk4_step(&mut rhs, t, &x, dt)
            };
            if !own_model {
                let mut rhs = ModelRhs { batch: self };
                monitor = rk4_step(&mut rhs, t, &monitor, dt);
            }
            // ServoPlant::check's test, lane by lane.
            let [v, p] = x.0;
            let ok =
                v.is_finite() & p.is_finite() & v.abs().le(k.limits[0]) & p.abs().le(k.limits[1]);
            let fresh = !ok & !failed;
            if fresh.any() {
                failed = failed | fresh;
                record_failures(t + dt, v, p, &k.limits, failures);
                if failed.all() {
                    break;
                }
            }
        }
    }
}

/// Writes the time `t_s` and state of each lane that fails its check for the first time: the
/// same test as the mask's, in f64 (a mask's lanes are not readable through [`Real`]).
#[cold]
#[inline(never)]
fn record_failures<T: Real64>(
    t_s: f64,
    v: T,
    p: T,
    limits: &[T; 2],
    failures: &mut [Option<Failure>],
) {
    for (i, slot) in failures.iter_mut().enumerate() {
        let (vi, pi) = (v.lane(i), p.lane(i));
        let ok = vi.is_finite()
            && pi.is_finite()
            && vi.abs() <= limits[0].lane(i)
            && pi.abs() <= limits[1].lane(i);
        if slot.is_none() && !ok {
            *slot = Some((t_s, [vi, pi]));
        }
    }
}

/// The loop with the current held over the step.
struct HeldRhs<'b, 'c, T: Real64, C> {
    batch: &'b Batch<'c, T, C>,
    input: HeldValve<T>,
    u_ma: T,
}

impl<T: Real64, C: ContinuousController<T>> Rhs<LoopState<T, C>> for HeldRhs<'_, '_, T, C> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &LoopState<T, C>) -> LoopState<T, C> {
        self.batch.derivative(t_s, x, &self.input, self.u_ma)
    }
}

/// The loop with the controller evaluated in every stage.
struct PerStageRhs<'b, 'c, T: Real64, C> {
    batch: &'b Batch<'c, T, C>,
}

impl<T: Real64, C: ContinuousController<T>> Rhs<LoopState<T, C>> for PerStageRhs<'_, '_, T, C> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &LoopState<T, C>) -> LoopState<T, C> {
        let b = self.batch;
        let out = b.common.plant.outputs(t_s, &x.0);
        let m = Measurement::new(t_s, b.reference(t_s), out.v_m_per_s, out.a_m_per_s2);
        let u = b.controller.output(&x.1, &m);
        b.derivative(t_s, x, &b.common.plant.held_valve(u), u)
    }
}

/// The scenario's reference model driven by r(t).
struct ModelRhs<'b, 'c, T: Real64, C> {
    batch: &'b Batch<'c, T, C>,
}

impl<T: Real64, C: ContinuousController<T>> Rhs<[T; 2]> for ModelRhs<'_, '_, T, C> {
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &[T; 2]) -> [T; 2] {
        self.batch
            .common
            .model
            .derivative(x, self.batch.reference(t_s))
    }
}
