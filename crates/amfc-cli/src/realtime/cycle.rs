//! The loop itself ([`run`]): amfc-core's sampled loop ([`SampledRun`]: the sensors, the
//! discrete controller, the valve's limit, the plant stepped in lockstep) paced by a
//! [`PacedClock`], on one thread.
//!
//! Period k: wait for deadline k; the loop's period (`SampledRun::arrive`: the sensors read the
//! plant, the controller decides, its output is limited and held; timed as the *compute*);
//! the period's RK4 substeps of the plant, recording each substep's sample first (the observer:
//! CSV rows); the time from wake-up to here is the period's *work*, and work that ends after
//! deadline k + 1 is a *missed deadline*. The schedule is absolute and no period is skipped: a
//! stall shows as a run of late periods that then catch up, and the trajectory stays exactly the
//! offline one (`SampledRun::run` calls the same code in the same order). After the last period
//! the final sample is recorded as the offline run records it.

use std::sync::atomic::{AtomicBool, Ordering};

use amfc_core::observe::{Observer, RunMeta};
use amfc_core::plant::Plant;
use amfc_core::reference::ReferenceKind;
use amfc_core::sampled::SampledRun;
use amfc_core::sim::SampledController;

use super::clock::PacedClock;
use super::stats::Timings;

/// How many periods to run, and how long each is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The controller period (s).
    pub period_s: f64,
    /// RK4 steps of the plant per period (>= 1).
    pub substeps: usize,
    /// Periods to run.
    pub periods: u64,
    /// The reference's nominal velocity (m/s) and the valve's current limit (mA), for the
    /// observer's [`RunMeta`].
    pub reference_m_per_s: f64,
    /// The kind of command (which metrics apply), for the observer's [`RunMeta`].
    pub reference_kind: ReferenceKind,
    /// See `reference_m_per_s`.
    pub current_limit_ma: f64,
    /// How long before each deadline the loop stops sleeping and spins (ns;
    /// [`super::clock::spin_margin_ns`]).
    pub spin_margin_ns: u64,
}

impl Plan {
    /// RK4 steps of the whole run.
    pub fn n_steps(&self) -> u64 {
        self.periods.saturating_mul(self.substeps as u64)
    }
}

/// What one period measured, for a per-period observer (the lateness plot).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeriodTiming {
    /// The period's index k.
    pub k: u64,
    /// Wake-up lateness: the instant the loop woke minus deadline k (ns).
    pub lateness_ns: u64,
    /// The loop's period: the sensors' reading, the controller's update and the limit (ns).
    pub compute_ns: u64,
    /// Wake-up to the end of the period's recording (ns).
    pub work_ns: u64,
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// Every period ran, and the final sample was recorded.
    Finished,
    /// Ctrl-C stopped it before the period it would have started.
    Interrupted,
}

/// What the loop measured.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// How it ended.
    pub ended: Ended,
    /// Periods run.
    pub periods: u64,
    /// Periods whose work ended after the next deadline.
    pub missed_deadlines: u64,
    /// The histograms.
    pub timings: Timings,
}

/// Runs `plan` on the wall clock: `run`'s loop, one period per deadline; every sample goes to
/// `observer` (k = 0..=n_steps, as offline), every period's timing to `timings` and
/// `on_period`. Stops before a period when `stop` is set.
///
/// An error of the plant (a state that runs away), of the controller (a non-finite output) or of
/// the observer ends the loop with it.
pub fn run<P: Plant, C: SampledController, O: Observer>(
    run: &mut SampledRun<P, C>,
    plan: Plan,
    observer: &mut O,
    mut timings: Timings,
    on_period: &mut dyn FnMut(PeriodTiming),
    stop: &AtomicBool,
) -> amfc_core::Result<Outcome> {
    let n_steps = plan.n_steps();
    let n = usize::try_from(n_steps).unwrap_or(usize::MAX);
    observer.on_start(&RunMeta {
        n_steps: n,
        dt_s: plan.period_s / plan.substeps as f64,
        reference_m_per_s: plan.reference_m_per_s,
        reference_kind: plan.reference_kind,
        current_limit_ma: Some(plan.current_limit_ma),
        samples_expected: n.saturating_add(1),
    })?;
    let clock = PacedClock::start(plan.period_s, plan.spin_margin_ns)
        .map_err(|e| amfc_core::Error::Observer(format!("reading CLOCK_MONOTONIC: {e}")))?;
    let mut row = 0usize;
    let mut missed = 0u64;
    let mut periods = 0u64;
    let mut ended = Ended::Finished;
    for k in 0..plan.periods {
        if stop.load(Ordering::Relaxed) {
            ended = Ended::Interrupted;
            break;
        }
        let deadline_ns = clock.deadline_ns(k);
        let woke_ns = clock.wait_until(deadline_ns);
        let compute_start_ns = clock.now_ns();
        run.arrive()?;
        let compute_end_ns = clock.now_ns();
        for _ in 0..plan.substeps {
            observer.on_sample(row, &run.sample()?)?;
            run.advance()?;
            row += 1;
        }
        let end_ns = clock.now_ns();
        if end_ns > clock.deadline_ns(k + 1) {
            missed += 1;
        }
        let t = PeriodTiming {
            k,
            lateness_ns: woke_ns - deadline_ns,
            compute_ns: compute_end_ns.saturating_sub(compute_start_ns),
            work_ns: end_ns.saturating_sub(woke_ns),
        };
        timings.lateness.record_ns(t.lateness_ns);
        timings.compute.record_ns(t.compute_ns);
        timings.work.record_ns(t.work_ns);
        on_period(t);
        periods += 1;
    }
    if ended == Ended::Finished {
        // The last sample, t = N dt, as the offline run gives it: the controller sampled there.
        observer.on_sample(row, &run.sample()?)?;
        observer.on_finish()?;
    }
    Ok(Outcome {
        ended,
        periods,
        missed_deadlines: missed,
        timings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use amfc_core::observe::MemoryRecorder;
    use amfc_core::scenario::{ControllerKind, Override, Scenario};

    fn fig4a(sets: &[&str]) -> Scenario {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/fig4a.toml"
        ))
        .unwrap();
        let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
        Scenario::parse(&text, "fig4a", &o).unwrap()
    }

    /// The loop's samples and the offline run's, for `periods` periods of `kind`.
    fn both(sets: &[&str], kind: ControllerKind, periods: u64) -> (Vec<f64>, Vec<f64>, Outcome) {
        let s = fig4a(sets);
        let timing = s.timing();
        let c = s.controller(kind).unwrap().unwrap();
        let mut run = SampledRun::new(s.stepper(s.plant()), s.sampled_loop(c).unwrap());
        let mut live = MemoryRecorder::new();
        let plan = Plan {
            period_s: timing.controller_period_s(),
            substeps: timing.controller_substeps,
            periods,
            reference_m_per_s: 0.015,
            reference_kind: ReferenceKind::Step { start_s: 0.0 },
            current_limit_ma: 15.0,
            spin_margin_ns: 0,
        };
        let stop = AtomicBool::new(false);
        let mut seen = 0u64;
        let outcome = super::run(
            &mut run,
            plan,
            &mut live,
            Timings::new().unwrap(),
            &mut |t| {
                assert_eq!(t.k, seen);
                seen += 1;
            },
            &stop,
        )
        .unwrap();
        let duration = plan.n_steps() as f64 * timing.dt_s;
        let offline_scenario = s
            .with_overrides(&[
                Override::parse(&format!("simulation.duration_s={duration}")).unwrap(),
            ])
            .unwrap();
        let mut c = offline_scenario.controller(kind).unwrap().unwrap();
        let mut offline = MemoryRecorder::new();
        offline_scenario
            .simulate_with(&mut c, &mut offline)
            .unwrap();
        let flat = |r: &MemoryRecorder| r.samples.iter().flat_map(|s| s.values()).collect();
        (flat(&live), flat(&offline), outcome)
    }

    fn assert_bitwise(a: &[f64], b: &[f64]) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert_eq!(x.to_bits(), y.to_bits(), "value {i}: {x} vs {y}");
        }
    }

    #[test]
    fn the_wall_clock_loop_is_the_offline_run_bit_for_bit() {
        for kind in [
            ControllerKind::Amfc,
            ControllerKind::Hgmfc,
            ControllerKind::Pid,
        ] {
            let (live, offline, outcome) = both(&[], kind, 200);
            assert_bitwise(&live, &offline);
            assert_eq!(outcome.ended, Ended::Finished);
            assert_eq!(outcome.periods, 200);
            assert_eq!(outcome.timings.work.count(), 200);
        }
    }

    #[test]
    fn several_substeps_per_period_record_every_step() {
        let (live, offline, _) = both(
            &["simulation.controller_period_s=1.5e-4"],
            ControllerKind::Amfc,
            50,
        );
        assert_eq!(live.len(), (50 * 3 + 1) * 9);
        assert_bitwise(&live, &offline);
    }

    #[test]
    fn a_stop_before_the_first_period_runs_nothing_and_records_no_last_sample() {
        let s = fig4a(&[]);
        let c = s.controller(ControllerKind::Pid).unwrap().unwrap();
        let mut run = SampledRun::new(s.stepper(s.plant()), s.sampled_loop(c).unwrap());
        let mut rec = MemoryRecorder::new();
        let stop = AtomicBool::new(true);
        let plan = Plan {
            period_s: 5e-5,
            substeps: 1,
            periods: 10,
            reference_m_per_s: 0.015,
            reference_kind: ReferenceKind::Step { start_s: 0.0 },
            current_limit_ma: 15.0,
            spin_margin_ns: 0,
        };
        let o = super::run(
            &mut run,
            plan,
            &mut rec,
            Timings::new().unwrap(),
            &mut |_| {},
            &stop,
        )
        .unwrap();
        assert_eq!((o.ended, o.periods), (Ended::Interrupted, 0));
        assert!(rec.samples.is_empty());
    }
}
