//! What is lane-specific in running N runs together: the lanes' step command ([`StepLanes`])
//! and the sink that scores them and keeps each lane's first failure ([`LaneScoring`]). The
//! loop itself is [`crate::sim::Simulation`]'s, the one the scalar engine runs, instantiated
//! for a lane type: each lane ends bitwise where its scalar run ends. A lane whose state fails
//! the plant's check (runaway, non-finite) is given the scalar engine's error at that time and
//! then ignored: no operation mixes lanes, so the others go on unchanged.

use amfc_control::{Mask, Real64};

use crate::error::{Error, Result};
use crate::metrics::MetricsAccumulator;
use crate::observe::Sample;
use crate::reference::step_at;
use crate::sim::{Command, LoopSink};

/// The lanes' step commands: r = height (m/s) from the step's time (s) on, per lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct StepLanes<T> {
    /// Step height (m/s), per lane.
    pub height_m_per_s: T,
    /// Step time (s), per lane.
    pub start_s: T,
}

impl<T: Real64> Command<T> for StepLanes<T> {
    #[inline(always)]
    fn at(&self, t_s: f64) -> T {
        step_at(self.height_m_per_s, self.start_s, t_s)
    }
}

/// The lane engine's [`LoopSink`]: every sample scored online into the lanes' metrics; a lane's
/// first failed check recorded as the error its scalar run gives, the run going on while any
/// lane is left.
pub(super) struct LaneScoring<'a, T: Real64> {
    /// The lanes' scorer.
    pub metrics: &'a mut MetricsAccumulator<T>,
    /// The error of each lane that failed (the slice's length is the number of lanes).
    pub failures: &'a mut [Option<Error>],
    /// The lanes that have failed so far.
    pub failed: T::Mask,
}

impl<T: Real64> LoopSink<T> for LaneScoring<'_, T> {
    fn start(&mut self, _n_steps: usize, _dt_s: f64) -> Result<()> {
        Ok(())
    }

    #[inline(always)]
    fn sample(&mut self, k: usize, s: &Sample<T>) -> Result<()> {
        self.metrics.add(
            k,
            s.t_s,
            s.r_m_per_s,
            s.v_m_per_s,
            s.v_model_m_per_s,
            s.i_ma,
        );
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn failed(&mut self, valid: T::Mask, failure: &dyn Fn(usize) -> Error) -> Result<bool> {
        let fresh = !valid & !self.failed;
        if fresh.any() {
            self.failed = self.failed | fresh;
            for (i, slot) in self.failures.iter_mut().enumerate() {
                if fresh.lane(i) {
                    *slot = Some(failure(i));
                }
            }
        }
        Ok(!self.failed.all())
    }

    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}
