//! Recording: the [`Observer`] trait that the simulation drives, a decimating wrapper [`Every`],
//! and the in-memory [`MemoryRecorder`]. Writers to files live at the edge (the CLI).
//!
//! One [`Sample`] per time step; its field names are the CSV columns ([`Sample::COLUMNS`], and
//! in a real loop also [`Sample::SENSOR_COLUMNS`]: [`Sample::columns`]), so one name serves CSV,
//! MCAP and Python.

use crate::error::{Error, Result};

/// One recorded instant of a run. For the reference model's own run, v and a are the model's.
/// One value per lane in the lane engine (`T` = f64 lanes), which scores it and records nothing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample<T = f64> {
    /// Time t (s).
    pub t_s: f64,
    /// Reference velocity r (m/s).
    pub r_m_per_s: T,
    /// Reference-model velocity v_m (m/s).
    pub v_model_m_per_s: T,
    /// Piston velocity v (m/s).
    pub v_m_per_s: T,
    /// Piston acceleration dv/dt (m/s^2), eqn 3 at this state.
    pub a_m_per_s2: T,
    /// Load pressure P_l (Pa).
    pub p_l_pa: T,
    /// Valve current computed at this sample (mA); it is applied over the step that starts here.
    pub i_ma: T,
    /// Load force F_l (N).
    pub f_load_n: T,
    /// Reference-model acceleration dv_m/dt (m/s^2).
    pub a_model_m_per_s2: T,
    /// The velocity the controller read at its last sample, v_meas (m/s): delayed, noisy and
    /// quantised in a real loop (docs/model.md §11); v itself in the ideal loop.
    pub v_meas_m_per_s: T,
    /// The acceleration the controller read at its last sample, a_meas (m/s^2): delayed, or
    /// differentiated from v_meas, in a real loop; dv/dt itself in the ideal loop.
    pub a_meas_m_per_s2: T,
    /// The valve spool's current-equivalent position i_s (mA) at this sample; the current i
    /// itself for an ideal valve (0 in the model's own run).
    pub i_spool_ma: T,
}

impl Sample {
    /// Column names, in CSV order.
    pub const COLUMNS: [&'static str; 9] = [
        "t_s",
        "r_m_per_s",
        "v_model_m_per_s",
        "v_m_per_s",
        "a_m_per_s2",
        "p_l_pa",
        "i_ma",
        "f_load_n",
        "a_model_m_per_s2",
    ];

    /// The three columns a real loop's CSV and MCAP add after [`Sample::COLUMNS`].
    pub const SENSOR_COLUMNS: [&'static str; 3] =
        ["v_meas_m_per_s", "a_meas_m_per_s2", "i_spool_ma"];

    /// Every column: [`Sample::COLUMNS`] then [`Sample::SENSOR_COLUMNS`].
    pub const ALL_COLUMNS: [&'static str; 12] = [
        "t_s",
        "r_m_per_s",
        "v_model_m_per_s",
        "v_m_per_s",
        "a_m_per_s2",
        "p_l_pa",
        "i_ma",
        "f_load_n",
        "a_model_m_per_s2",
        "v_meas_m_per_s",
        "a_meas_m_per_s2",
        "i_spool_ma",
    ];

    /// The columns a run writes: [`Sample::COLUMNS`] for the paper's ideal loop (as before the
    /// real loop existed), [`Sample::ALL_COLUMNS`] for a real loop (`real_loop`: a valve with
    /// spool dynamics or sensors other than the ideal).
    pub fn columns(real_loop: bool) -> &'static [&'static str] {
        if real_loop {
            &Self::ALL_COLUMNS
        } else {
            &Self::COLUMNS
        }
    }

    /// The values in [`Sample::ALL_COLUMNS`] order; the first 9 are [`Sample::values`].
    #[inline]
    pub fn all_values(&self) -> [f64; 12] {
        [
            self.t_s,
            self.r_m_per_s,
            self.v_model_m_per_s,
            self.v_m_per_s,
            self.a_m_per_s2,
            self.p_l_pa,
            self.i_ma,
            self.f_load_n,
            self.a_model_m_per_s2,
            self.v_meas_m_per_s,
            self.a_meas_m_per_s2,
            self.i_spool_ma,
        ]
    }

    /// The values in [`Sample::COLUMNS`] order.
    #[inline]
    pub fn values(&self) -> [f64; 9] {
        [
            self.t_s,
            self.r_m_per_s,
            self.v_model_m_per_s,
            self.v_m_per_s,
            self.a_m_per_s2,
            self.p_l_pa,
            self.i_ma,
            self.f_load_n,
            self.a_model_m_per_s2,
        ]
    }
}

/// What an observer learns before the first sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunMeta {
    /// Number of steps N; samples are k = 0..=N.
    pub n_steps: usize,
    /// Integration step dt (s).
    pub dt_s: f64,
    /// Nominal reference r used to normalise y = v / r (m/s).
    pub reference_m_per_s: f64,
    /// The kind of command (which metrics apply, docs/model.md §9).
    pub reference_kind: crate::reference::ReferenceKind,
    /// The controller's current limit (mA), or None for the model's own run.
    pub current_limit_ma: Option<f64>,
    /// How many samples this observer will be given (N + 1, fewer behind [`Every`]).
    pub samples_expected: usize,
}

/// Receives the samples of a run as they are computed.
pub trait Observer {
    /// Called once before the first sample.
    fn on_start(&mut self, _meta: &RunMeta) -> Result<()> {
        Ok(())
    }
    /// Called for sample `k` (0..=N). An error stops the run.
    fn on_sample(&mut self, k: usize, sample: &Sample) -> Result<()>;
    /// Called once after the last sample of a run that finished.
    fn on_finish(&mut self) -> Result<()> {
        Ok(())
    }
}

impl<O: Observer + ?Sized> Observer for &mut O {
    fn on_start(&mut self, meta: &RunMeta) -> Result<()> {
        (**self).on_start(meta)
    }
    #[inline(always)]
    fn on_sample(&mut self, k: usize, sample: &Sample) -> Result<()> {
        (**self).on_sample(k, sample)
    }
    fn on_finish(&mut self) -> Result<()> {
        (**self).on_finish()
    }
}

impl<A: Observer, B: Observer> Observer for (A, B) {
    fn on_start(&mut self, meta: &RunMeta) -> Result<()> {
        self.0.on_start(meta)?;
        self.1.on_start(meta)
    }
    #[inline(always)]
    fn on_sample(&mut self, k: usize, sample: &Sample) -> Result<()> {
        self.0.on_sample(k, sample)?;
        self.1.on_sample(k, sample)
    }
    fn on_finish(&mut self) -> Result<()> {
        self.0.on_finish()?;
        self.1.on_finish()
    }
}

/// An observer that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl Observer for NoObserver {
    #[inline(always)]
    fn on_sample(&mut self, _k: usize, _sample: &Sample) -> Result<()> {
        Ok(())
    }
}

/// Passes every `n`-th sample (k = 0, n, 2n, ...) to the inner observer, and always the last one.
#[derive(Debug, Clone)]
pub struct Every<O> {
    n: usize,
    last: usize,
    inner: O,
}

impl<O: Observer> Every<O> {
    /// Decimates by `n` (`n = 0` is treated as 1).
    pub fn new(n: usize, inner: O) -> Self {
        Every {
            n: n.max(1),
            last: usize::MAX,
            inner,
        }
    }

    /// The wrapped observer.
    pub fn into_inner(self) -> O {
        self.inner
    }

    /// The wrapped observer, borrowed.
    pub fn inner(&self) -> &O {
        &self.inner
    }
}

impl<O: Observer> Observer for Every<O> {
    fn on_start(&mut self, meta: &RunMeta) -> Result<()> {
        self.last = meta.n_steps;
        let decimated = RunMeta {
            samples_expected: meta.samples_expected.div_ceil(self.n) + 1,
            ..*meta
        };
        self.inner.on_start(&decimated)
    }
    #[inline(always)]
    fn on_sample(&mut self, k: usize, sample: &Sample) -> Result<()> {
        if k.is_multiple_of(self.n) || k == self.last {
            self.inner.on_sample(k, sample)
        } else {
            Ok(())
        }
    }
    fn on_finish(&mut self) -> Result<()> {
        self.inner.on_finish()
    }
}

/// Keeps every sample it is given in memory. Capacity for up to 2^20 samples is reserved in
/// `on_start`, so recording a run of that size does not allocate inside the step loop; a longer
/// one grows, and running out of memory is an error, not an abort.
#[derive(Debug, Clone, Default)]
pub struct MemoryRecorder {
    /// The recorded samples, in order.
    pub samples: Vec<Sample>,
}

impl MemoryRecorder {
    /// An empty recorder.
    pub fn new() -> Self {
        Self::default()
    }

    /// One column by name ([`Sample::ALL_COLUMNS`]); None for an unknown name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = Sample::ALL_COLUMNS.iter().position(|c| *c == name)?;
        Some(self.samples.iter().map(|s| s.all_values()[i]).collect())
    }
}

/// Most samples a [`MemoryRecorder`] reserves up front (96 MB); beyond it, it grows as it goes.
const RESERVE_AT_MOST: usize = 1 << 20;

impl MemoryRecorder {
    #[cold]
    fn grow(&mut self, k: usize, t_s: f64) -> Result<()> {
        let more = self.samples.len().max(1024);
        self.samples.try_reserve(more).map_err(|_| {
            Error::Observer(format!(
                "out of memory recording {} samples at t = {} s (sample {k}); record fewer with simulation.record_every",
                self.samples.len() + more,
                crate::Num(t_s)
            ))
        })
    }
}

impl Observer for MemoryRecorder {
    fn on_start(&mut self, meta: &RunMeta) -> Result<()> {
        self.samples.clear();
        let want = meta.samples_expected.min(RESERVE_AT_MOST);
        self.samples
            .try_reserve(want)
            .map_err(|_| Error::Observer(format!("out of memory reserving {want} samples")))
    }
    #[inline(always)]
    fn on_sample(&mut self, k: usize, sample: &Sample) -> Result<()> {
        if self.samples.len() == self.samples.capacity() {
            self.grow(k, sample.t_s)?;
        }
        self.samples.push(*sample);
        Ok(())
    }
}
