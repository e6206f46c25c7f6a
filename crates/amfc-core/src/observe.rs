//! Recording: the [`Observer`] trait that the simulation drives, a decimating wrapper [`Every`],
//! and the in-memory [`MemoryRecorder`]. Writers to files live at the edge (the CLI).
//!
//! One [`Sample`] per time step; its columns ([`Column`]: [`Column::IDEAL`], and in a real loop
//! also [`Column::SENSOR`]) are named once, so one name serves CSV, MCAP, the FMUs and Python.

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

/// A column of a run's samples, named once: the CSV header, the MCAP message's field, the FMU
/// variable and the Python array of that name all come from here ([`Column::name`]), with its
/// unit and meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Column {
    /// Time t (s).
    TS,
    /// Reference velocity r (m/s).
    RMPerS,
    /// Reference-model velocity v_m (m/s).
    VModelMPerS,
    /// Piston velocity v (m/s).
    VMPerS,
    /// Piston acceleration dv/dt (m/s^2).
    AMPerS2,
    /// Load pressure P_l (Pa).
    PLPa,
    /// Valve current i (mA).
    IMa,
    /// Load force F_l (N).
    FLoadN,
    /// Reference-model acceleration dv_m/dt (m/s^2).
    AModelMPerS2,
    /// The velocity the controller read, v_meas (m/s).
    VMeasMPerS,
    /// The acceleration the controller read, a_meas (m/s^2).
    AMeasMPerS2,
    /// The valve spool's position i_s (mA).
    ISpoolMa,
}

impl Column {
    /// The paper's ideal loop's columns, in CSV order.
    pub const IDEAL: [Column; 9] = [
        Column::TS,
        Column::RMPerS,
        Column::VModelMPerS,
        Column::VMPerS,
        Column::AMPerS2,
        Column::PLPa,
        Column::IMa,
        Column::FLoadN,
        Column::AModelMPerS2,
    ];

    /// The columns a real loop adds after [`Column::IDEAL`].
    pub const SENSOR: [Column; 3] = [Column::VMeasMPerS, Column::AMeasMPerS2, Column::ISpoolMa];

    /// Every column: [`Column::IDEAL`] then [`Column::SENSOR`].
    pub const ALL: [Column; 12] = [
        Column::TS,
        Column::RMPerS,
        Column::VModelMPerS,
        Column::VMPerS,
        Column::AMPerS2,
        Column::PLPa,
        Column::IMa,
        Column::FLoadN,
        Column::AModelMPerS2,
        Column::VMeasMPerS,
        Column::AMeasMPerS2,
        Column::ISpoolMa,
    ];

    /// The columns a run writes: [`Column::IDEAL`] for the paper's ideal loop (as before the
    /// real loop existed), [`Column::ALL`] for a real loop (`real_loop`: a valve with spool
    /// dynamics or sensors other than the ideal).
    pub fn of_loop(real_loop: bool) -> &'static [Column] {
        if real_loop {
            &Self::ALL
        } else {
            &Self::IDEAL
        }
    }

    /// The name: the CSV header, the MCAP field, the FMU variable, the Python attribute.
    pub const fn name(self) -> &'static str {
        match self {
            Column::TS => "t_s",
            Column::RMPerS => "r_m_per_s",
            Column::VModelMPerS => "v_model_m_per_s",
            Column::VMPerS => "v_m_per_s",
            Column::AMPerS2 => "a_m_per_s2",
            Column::PLPa => "p_l_pa",
            Column::IMa => "i_ma",
            Column::FLoadN => "f_load_n",
            Column::AModelMPerS2 => "a_model_m_per_s2",
            Column::VMeasMPerS => "v_meas_m_per_s",
            Column::AMeasMPerS2 => "a_meas_m_per_s2",
            Column::ISpoolMa => "i_spool_ma",
        }
    }

    /// The unit: `s`, `m/s`, `m/s^2`, `Pa`, `mA` or `N`.
    pub const fn unit(self) -> &'static str {
        match self {
            Column::TS => "s",
            Column::RMPerS | Column::VModelMPerS | Column::VMPerS | Column::VMeasMPerS => "m/s",
            Column::AMPerS2 | Column::AModelMPerS2 | Column::AMeasMPerS2 => "m/s^2",
            Column::PLPa => "Pa",
            Column::IMa | Column::ISpoolMa => "mA",
            Column::FLoadN => "N",
        }
    }

    /// What it is, with its unit (the MCAP schema's description).
    pub const fn description(self) -> &'static str {
        match self {
            Column::TS => "time t (s)",
            Column::RMPerS => "reference velocity r (m/s)",
            Column::VModelMPerS => "reference-model velocity v_m (m/s)",
            Column::VMPerS => "piston velocity v (m/s)",
            Column::AMPerS2 => "piston acceleration dv/dt (m/s^2)",
            Column::PLPa => "load pressure P_l (Pa)",
            Column::IMa => "valve current i (mA), computed at this sample",
            Column::FLoadN => "load force F_l (N)",
            Column::AModelMPerS2 => "reference-model acceleration dv_m/dt (m/s^2)",
            Column::VMeasMPerS => {
                "velocity the controller read v_meas (m/s): delayed, noisy, quantised"
            }
            Column::AMeasMPerS2 => "acceleration the controller read a_meas (m/s^2)",
            Column::ISpoolMa => "valve spool position i_s, current-equivalent (mA)",
        }
    }

    /// The column of that name, if any.
    pub fn from_name(name: &str) -> Option<Column> {
        Column::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Its value in `sample`.
    #[inline(always)]
    pub fn of(self, s: &Sample) -> f64 {
        match self {
            Column::TS => s.t_s,
            Column::RMPerS => s.r_m_per_s,
            Column::VModelMPerS => s.v_model_m_per_s,
            Column::VMPerS => s.v_m_per_s,
            Column::AMPerS2 => s.a_m_per_s2,
            Column::PLPa => s.p_l_pa,
            Column::IMa => s.i_ma,
            Column::FLoadN => s.f_load_n,
            Column::AModelMPerS2 => s.a_model_m_per_s2,
            Column::VMeasMPerS => s.v_meas_m_per_s,
            Column::AMeasMPerS2 => s.a_meas_m_per_s2,
            Column::ISpoolMa => s.i_spool_ma,
        }
    }
}

/// The names of `columns`, at compile time.
const fn names<const N: usize>(columns: [Column; N]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = columns[i].name();
        i += 1;
    }
    out
}

impl Sample {
    /// Column names, in CSV order ([`Column::IDEAL`]'s).
    pub const COLUMNS: [&'static str; 9] = names(Column::IDEAL);

    /// The three columns a real loop's CSV and MCAP add after [`Sample::COLUMNS`]
    /// ([`Column::SENSOR`]'s).
    pub const SENSOR_COLUMNS: [&'static str; 3] = names(Column::SENSOR);

    /// Every column: [`Sample::COLUMNS`] then [`Sample::SENSOR_COLUMNS`] ([`Column::ALL`]'s).
    pub const ALL_COLUMNS: [&'static str; 12] = names(Column::ALL);

    /// The column names a run writes ([`Column::of_loop`]'s).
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
        Column::ALL.map(|c| c.of(self))
    }

    /// The values in [`Sample::COLUMNS`] order.
    #[inline]
    pub fn values(&self) -> [f64; 9] {
        Column::IDEAL.map(|c| c.of(self))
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

    /// The wrapped observer, borrowed to change it between samples.
    pub fn inner_mut(&mut self) -> &mut O {
        &mut self.inner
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

    /// One column by name ([`Column::name`]); None for an unknown name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let c = Column::from_name(name)?;
        Some(self.samples.iter().map(|s| c.of(s)).collect())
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
