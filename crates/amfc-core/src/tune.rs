//! ISE tuning of the PID (docs/model.md §5): [`tune_pid`] minimises the ISE of r - v over the
//! scenario's horizon (the rectangle sum of docs/model.md §9, [`Metrics::ise`]) with
//! [`Rosenbrock`]'s rotating-coordinates search, as the paper did; [`tune_pid_nelder_mead`] does
//! the same with [`NelderMead`] as a cross-check.
//!
//! Both search over log10(Kp, KI, Kd), which keeps the gains positive, from (1e3, 1e4, 1):
//! Rosenbrock with first steps of 0.1 decade, Nelder-Mead with SciPy's default simplex
//! ([`TuneSettings::paper`]). On `scenarios/fig4a.toml` these reproduce docs/model.md §5 to
//! every printed digit, evaluation and stage counts included. Every evaluation runs the scenario's
//! PID (its plant, load, reference, time grid, sampling and anti-windup setting) with the trial
//! gains; a run that fails (diverges, or becomes non-finite) costs +inf. Each gain is kept
//! within its [`GainBound`] (by default 0 to 10^4 times its start: a trial outside costs +inf),
//! and a search in which no trial ran to the end is an error ([`Error::TuningFailed`]), never a
//! result. The result, [`PidTuning`], says which bounds it ended at
//! ([`PidTuning::active_bounds`]) and renders the `[pid]` block to paste into a scenario file
//! ([`PidTuning::to_toml`]).
//!
//! A trial runs the PID in the scenario's own loop, as `amfc run` would: the paper's ideal loop
//! in continuous form, a real loop (a valve, sensors, a derivative filter) sampled through its
//! sensors with the discrete PID. With noise, [`TuneSettings::with_seeds`] makes the cost the
//! mean ISE of the true velocity over the seeds sensor.seed, ..., sensor.seed + N - 1 (each a
//! full run); N = 1 (the default) is one run of the scenario's own seed. The derivative
//! filter's T_f is kept, not tuned.
//!
//! [`Metrics::ise`]: crate::metrics::Metrics::ise

use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;

use crate::control::PidGains;
use crate::error::{Error, Result};
use crate::observe::{Observer, Sample};
use crate::optimize::{CostFunction, Minimum, NelderMead, Rosenbrock, StopReason};
use crate::scenario::{ControllerKind, Scenario};

/// Which search produced a [`PidTuning`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TuneMethod {
    /// Rosenbrock's rotating coordinates ([`Rosenbrock`]).
    Rosenbrock,
    /// The Nelder-Mead simplex ([`NelderMead`]).
    NelderMead,
}

impl TuneMethod {
    /// A short snake_case name, as in JSON output.
    pub fn name(&self) -> &'static str {
        match self {
            TuneMethod::Rosenbrock => "rosenbrock",
            TuneMethod::NelderMead => "nelder_mead",
        }
    }

    /// The method named `name`: `rosenbrock`, or `nelder-mead` (the command line's spelling,
    /// `--method nelder-mead`) or `nelder_mead` ([`TuneMethod::name`]); another name is an
    /// input error that lists them.
    pub fn from_name(name: &str) -> Result<TuneMethod> {
        match name {
            "rosenbrock" => Ok(TuneMethod::Rosenbrock),
            "nelder-mead" | "nelder_mead" => Ok(TuneMethod::NelderMead),
            other => Err(Error::parse(format!(
                "unknown tuning method {}; expected \"rosenbrock\" or \"nelder-mead\"",
                crate::echo::quoted(other)
            ))),
        }
    }
}

/// One of the PID's three gains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gain {
    /// Kp (mA/(m/s)).
    Kp,
    /// KI (mA/m).
    Ki,
    /// Kd (mA s^2/m).
    Kd,
}

impl Gain {
    /// The three gains, in the order of the search's coordinates.
    pub const ALL: [Gain; 3] = [Gain::Kp, Gain::Ki, Gain::Kd];

    /// `kp`, `ki` or `kd`, as in a scenario's `[pid]` table and `amfc tune --bounds`.
    pub fn name(&self) -> &'static str {
        match self {
            Gain::Kp => "kp",
            Gain::Ki => "ki",
            Gain::Kd => "kd",
        }
    }

    /// The gain's unit.
    pub fn unit(&self) -> &'static str {
        match self {
            Gain::Kp => "mA/(m/s)",
            Gain::Ki => "mA/m",
            Gain::Kd => "mA s^2/m",
        }
    }

    /// The gain named `name`, or an input error that names the three (the message of
    /// `amfc tune --bounds` and of Python's `amfc.tune(bounds=...)`).
    pub fn from_name(name: &str) -> Result<Gain> {
        Gain::parse(name).ok_or_else(|| {
            Error::parse(format!(
                "unknown gain {} (expected kp, ki or kd)",
                crate::echo::quoted(name)
            ))
        })
    }

    /// The gain named `name` (`kp`, `ki` or `kd`), or None.
    pub fn parse(name: &str) -> Option<Gain> {
        Gain::ALL.into_iter().find(|g| g.name() == name)
    }

    fn index(self) -> usize {
        self as usize
    }

    fn of(self, gains: &PidGains) -> f64 {
        match self {
            Gain::Kp => gains.kp,
            Gain::Ki => gains.ki,
            Gain::Kd => gains.kd,
        }
    }
}

/// The range a tuned gain may take: `min <= gain <= max`, in the gain's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainBound {
    min: f64,
    max: f64,
}

impl GainBound {
    /// A bound with `0 <= min < max` (`max` may be +inf: no upper bound); `gain` names it in
    /// messages (`tune.bounds.kp`).
    pub fn new(gain: Gain, min: f64, max: f64) -> Result<Self> {
        let field = format!("tune.bounds.{}", gain.name());
        if !(min.is_finite() && min >= 0.0) {
            return Err(Error::out_of_range(
                format!("{field} (lower)"),
                "finite and >= 0",
                min,
            ));
        }
        if max.is_nan() || max <= min {
            return Err(Error::out_of_range(
                format!("{field} (upper)"),
                format!("> the lower bound {}", crate::format::Num(min)),
                max,
            ));
        }
        Ok(GainBound { min, max })
    }

    /// The default around a start value: 0 to [`DEFAULT_BOUND_FACTOR`] times it.
    pub fn around(start: f64) -> Self {
        GainBound {
            min: 0.0,
            max: DEFAULT_BOUND_FACTOR * start,
        }
    }

    /// The smallest gain allowed.
    pub fn min(&self) -> f64 {
        self.min
    }

    /// The largest gain allowed.
    pub fn max(&self) -> f64 {
        self.max
    }

    fn contains(&self, gain: f64) -> bool {
        self.min <= gain && gain <= self.max
    }
}

impl std::fmt::Display for GainBound {
    /// `LO:HI`, as `amfc tune --bounds` takes it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}:{}",
            crate::format::Num(self.min),
            crate::format::Num(self.max)
        )
    }
}

/// Which end of its [`GainBound`] a tuned gain ended at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundSide {
    /// At the lower bound.
    Lower,
    /// At the upper bound.
    Upper,
}

impl BoundSide {
    /// `lower` or `upper`.
    pub fn name(&self) -> &'static str {
        match self {
            BoundSide::Lower => "lower",
            BoundSide::Upper => "upper",
        }
    }
}

/// A gain that ended at one of its bounds ([`PidTuning::active_bounds`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveBound {
    /// Which gain.
    pub gain: Gain,
    /// Which end.
    pub side: BoundSide,
    /// The bound's value, in the gain's unit.
    pub value: f64,
}

/// The default upper bound of a gain, as a multiple of its start: four decades. The paper's
/// own search (docs/model.md §5) passes Kp = 1.26e6, 1259 times its start, on its way to
/// 5.2175e5, so three decades would change the paper's tuning (it would end at Kp = 6.4e4, the
/// same ISE to 5 digits: the surface is flat); four keep it bit for bit and still stop a
/// runaway search (KI toward 1e10, Kp toward 1e122) at 1e4 times its start.
pub const DEFAULT_BOUND_FACTOR: f64 = 1e4;

/// How close (in decades) a tuned gain must be to a bound to count as at it: the searches
/// approach a bound they press against geometrically, within their step tolerances (1e-6 and
/// 1e-4 decade by default), never exactly.
pub const AT_BOUND_DECADES: f64 = 1e-3;

/// Where the tuning starts and how each search is set up.
///
/// ```
/// # use amfc_core::control::PidGains;
/// # use amfc_core::optimize::Rosenbrock;
/// # use amfc_core::tune::TuneSettings;
/// # fn main() -> amfc_core::Result<()> {
/// let settings = TuneSettings::paper()
///     .with_start(PidGains { kp: 1e4, ki: 1e4, kd: 0.1 })?
///     .with_rosenbrock(Rosenbrock::new(vec![0.2; 3])?.with_max_evaluations(300)?)?;
/// assert_eq!(settings.rosenbrock().max_evaluations(), 300);
/// assert!(TuneSettings::paper().with_rosenbrock(Rosenbrock::new(vec![0.1; 2])?).is_err());
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TuneSettings {
    start: PidGains,
    /// Explicit bounds per gain ([`Gain::index`]); `None` is [`GainBound::around`] the start.
    bounds: [Option<GainBound>; 3],
    rosenbrock: Rosenbrock,
    nelder_mead: NelderMead,
    /// N: the noise seeds each trial runs (their mean ISE is the cost).
    seeds: usize,
}

impl Default for TuneSettings {
    fn default() -> Self {
        Self::paper()
    }
}

impl TuneSettings {
    /// docs/model.md §5: start at Kp = 1e3 mA/(m/s), KI = 1e4 mA/m, Kd = 1 mA s^2/m, i.e.
    /// log10 gains (3, 4, 0).
    /// - Rosenbrock: first steps 0.1 decade, expansion 2, contraction -0.5, tolerances 1e-6
    ///   (decade), at most 1500 evaluations ([`Rosenbrock::new`]).
    /// - Nelder-Mead: SciPy's defaults at that start ([`NelderMead::scipy`]: a simplex of 5 %
    ///   of the log10 gains, i.e. steps (0.15, 0.2, 0.00025) decade, `xatol = 1e-4` decade,
    ///   at most 600 evaluations), as in the reconstruction's cross-check.
    /// - Bounds: each gain 0 to 10^4 times its start ([`GainBound::around`],
    ///   [`DEFAULT_BOUND_FACTOR`]), wide enough that the paper's tuning never meets them.
    pub fn paper() -> Self {
        let start = PidGains {
            kp: 1e3,
            ki: 1e4,
            kd: 1.0,
        };
        let x0 = log10_gains(&start);
        // The defaults below pass their own validation.
        let rosenbrock = Rosenbrock::new(vec![0.1; 3]).expect("valid Rosenbrock defaults");
        let nelder_mead = NelderMead::scipy(&x0).expect("valid Nelder-Mead defaults");
        TuneSettings {
            start,
            bounds: [None; 3],
            rosenbrock,
            nelder_mead,
            seeds: 1,
        }
    }

    /// Each trial's cost is the mean ISE over `seeds` runs (N >= 1), with the sensor noise of
    /// seeds sensor.seed, ..., sensor.seed + N - 1. N > 1 is refused when the tuning runs on a
    /// scenario without noise (every seed would give the same run). Default 1.
    pub fn with_seeds(mut self, seeds: usize) -> Result<Self> {
        if seeds < 1 {
            return Err(Error::out_of_range("tune.seeds", ">= 1", seeds as f64));
        }
        self.seeds = seeds;
        Ok(self)
    }

    /// N, the seeds each trial runs.
    pub fn seeds(&self) -> usize {
        self.seeds
    }

    /// The start gains: each finite and > 0, since the search is on their logarithms.
    ///
    /// The Nelder-Mead simplex keeps its steps; for SciPy's simplex at the new start, pass
    /// [`NelderMead::scipy`] of its log10 gains to [`TuneSettings::with_nelder_mead`].
    pub fn with_start(mut self, start: PidGains) -> Result<Self> {
        for (field, value) in [
            ("tune.start.kp", start.kp),
            ("tune.start.ki", start.ki),
            ("tune.start.kd", start.kd),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::out_of_range(field, "finite and > 0", value));
            }
        }
        self.start = start;
        Ok(self)
    }

    /// The range `gain` may take. Without this, it is 0 to 10^4 times the gain's start (which
    /// follows [`TuneSettings::with_start`]). The start must lie within its bounds when the
    /// tuning runs.
    pub fn with_bound(mut self, gain: Gain, bound: GainBound) -> Self {
        self.bounds[gain.index()] = Some(bound);
        self
    }

    /// [`TuneSettings::with_bound`] of each `(gain, bound)`, in order; a gain named twice is an
    /// error (one bound would silently win), as a controller or a metric listed twice is
    /// (`amfc tune --bounds kp=0:1e3,kp=0:2e3`).
    pub fn with_bounds(self, bounds: &[(Gain, GainBound)]) -> Result<Self> {
        for (i, (gain, bound)) in bounds.iter().enumerate() {
            if let Some((_, first)) = bounds[..i].iter().find(|(g, _)| g == gain) {
                return Err(Error::parse(format!(
                    "tune.bounds.{}: given twice ({first} and {bound}); give each gain one bound",
                    gain.name()
                )));
            }
        }
        Ok(bounds
            .iter()
            .fold(self, |s, (gain, bound)| s.with_bound(*gain, *bound)))
    }

    /// Every gain free in 0 to +inf, as the paper's search was: for studies of the paper's
    /// method (its expansion-3 variant reaches Kp = 1.25e7, beyond the default bound).
    pub fn without_bounds(self) -> Self {
        Gain::ALL.into_iter().fold(self, |s, g| {
            s.with_bound(
                g,
                GainBound {
                    min: 0.0,
                    max: f64::INFINITY,
                },
            )
        })
    }

    /// The bound of `gain`: the one given to [`TuneSettings::with_bound`], or 0 to 10^4 times
    /// its start.
    pub fn bound(&self, gain: Gain) -> GainBound {
        self.bounds[gain.index()].unwrap_or_else(|| GainBound::around(gain.of(&self.start)))
    }

    fn resolved_bounds(&self) -> Result<[GainBound; 3]> {
        let bounds = Gain::ALL.map(|g| self.bound(g));
        for g in Gain::ALL {
            let (start, bound) = (g.of(&self.start), bounds[g.index()]);
            if !bound.contains(start) {
                return Err(Error::Inconsistent {
                    field: format!("tune.bounds.{}", g.name()),
                    message: format!(
                        "{bound} does not contain the search's start {} = {} {}",
                        g.name(),
                        crate::format::Num(start),
                        g.unit()
                    ),
                });
            }
        }
        Ok(bounds)
    }

    /// The Rosenbrock search, over 3 dimensions (log10 Kp, KI, Kd; steps in decades).
    pub fn with_rosenbrock(mut self, rosenbrock: Rosenbrock) -> Result<Self> {
        check_dimension("rosenbrock.initial_steps", rosenbrock.dimension())?;
        self.rosenbrock = rosenbrock;
        Ok(self)
    }

    /// The Nelder-Mead search, over 3 dimensions (log10 Kp, KI, Kd; steps in decades).
    pub fn with_nelder_mead(mut self, nelder_mead: NelderMead) -> Result<Self> {
        check_dimension("nelder_mead.initial_steps", nelder_mead.dimension())?;
        self.nelder_mead = nelder_mead;
        Ok(self)
    }

    /// The start gains.
    pub fn start(&self) -> PidGains {
        self.start
    }

    /// The Rosenbrock search.
    pub fn rosenbrock(&self) -> &Rosenbrock {
        &self.rosenbrock
    }

    /// The Nelder-Mead search.
    pub fn nelder_mead(&self) -> &NelderMead {
        &self.nelder_mead
    }
}

fn log10_gains(g: &PidGains) -> [f64; 3] {
    [g.kp.log10(), g.ki.log10(), g.kd.log10()]
}

fn check_dimension(what: &str, n: usize) -> Result<()> {
    if n == 3 {
        Ok(())
    } else {
        Err(Error::Shape {
            what: what.into(),
            expected: "3 entries (log10 of kp, ki, kd)".into(),
            found: format!("{n} entries"),
        })
    }
}

/// The outcome of a PID tuning.
#[derive(Debug, Clone, PartialEq)]
pub struct PidTuning {
    /// The best gains found.
    pub gains: PidGains,
    /// Their ISE of r - v over the scenario's horizon ((m/s)^2 s).
    pub ise: f64,
    /// Simulations run (cost evaluations), the start point's included.
    pub evaluations: usize,
    /// Rosenbrock stages, or Nelder-Mead iterations.
    pub stages: usize,
    /// Why the search stopped.
    pub stop: StopReason,
    /// Which search.
    pub method: TuneMethod,
    /// The scenario tuned on.
    pub scenario: String,
    /// Whether the PID ran with anti-windup (the scenario's `pid.anti_windup`).
    pub anti_windup: bool,
    /// The bounds the gains were kept within, in the order kp, ki, kd.
    pub bounds: [GainBound; 3],
    /// The seeds each trial ran (1: the scenario's own); the ISE is their mean.
    pub seeds: usize,
}

impl PidTuning {
    /// The gains that ended at one of their bounds (equal, or within [`AT_BOUND_DECADES`]): there the
    /// least ISE may lie beyond the bound, and widening it may lower the ISE.
    pub fn active_bounds(&self) -> Vec<ActiveBound> {
        // A lower bound of 0 is met only when 10^x underflows: the search is on log10 gains.
        let near = |gain: f64, bound: f64| {
            (gain <= 0.0 && bound <= 0.0)
                || (bound > 0.0
                    && bound.is_finite()
                    && (gain.log10() - bound.log10()).abs() <= AT_BOUND_DECADES)
        };
        Gain::ALL
            .into_iter()
            .filter_map(|g| {
                let (gain, bound) = (g.of(&self.gains), self.bounds[g.index()]);
                if near(gain, bound.min) {
                    Some(ActiveBound {
                        gain: g,
                        side: BoundSide::Lower,
                        value: bound.min,
                    })
                } else if near(gain, bound.max) {
                    Some(ActiveBound {
                        gain: g,
                        side: BoundSide::Upper,
                        value: bound.max,
                    })
                } else {
                    None
                }
            })
            .collect()
    }

    /// The `[pid]` table to paste into a scenario file, gains at full (round-trip) precision:
    ///
    /// ```toml
    /// [pid]                               # ISE-tuned on fig4a by rosenbrock: ISE = 9.01111e-7 (m/s)^2 s, 259 evaluations, 7 stages
    /// kp = 521749.0869456394              # mA/(m/s)
    /// ki = 54550.11776206733              # mA/m
    /// kd = 0.6673614289586908             # mA s^2/m, on dv/dt
    /// ```
    ///
    /// `anti_windup = true` is added when the tuning ran with it.
    pub fn to_toml(&self) -> String {
        let line = |key: &str, value: String, comment: &str| {
            format!("{:<36}# {comment}\n", format!("{key} = {value}"))
        };
        let ise = if self.seeds > 1 {
            format!("mean ISE over {} seeds", self.seeds)
        } else {
            "ISE".into()
        };
        let mut s = format!(
            "{:<36}# ISE-tuned on {} by {}: {ise} = {:.5e} (m/s)^2 s, {} evaluations, {} stages\n",
            "[pid]",
            self.scenario,
            self.method.name(),
            self.ise,
            self.evaluations,
            self.stages
        );
        // `{:?}` prints the shortest digits that round-trip, always as a TOML float (1.0, 1e20).
        s += &line("kp", format!("{:?}", self.gains.kp), "mA/(m/s)");
        s += &line("ki", format!("{:?}", self.gains.ki), "mA/m");
        s += &line("kd", format!("{:?}", self.gains.kd), "mA s^2/m, on dv/dt");
        if self.anti_windup {
            s += &line(
                "anti_windup",
                "true".into(),
                "integrator clamping while saturated",
            );
        }
        s
    }
}

/// The mean ISE of the scenario's PID run with gains 10^`log_gains` over its seeds; +inf for a
/// failed run and for gains outside their bounds.
///
/// Keeps the first input error (a bad scenario, not a bad trial) for the caller to return, and
/// the first failed run, to say why when no trial succeeds.
struct IseCost<'s> {
    /// One scenario per seed (the first the scenario itself).
    scenarios: Vec<Scenario>,
    bounds: [GainBound; 3],
    failures: &'s mut Failures,
    cancel: &'s AtomicBool,
}

/// How many samples of a trial pass between two looks at the cancel flag.
const CANCEL_CHECK_EVERY: usize = 1 << 12;

/// Stops a trial with [`Error::Interrupted`] once the tuning's cancel flag is set.
struct CancelCheck<'c>(&'c AtomicBool);

impl Observer for CancelCheck<'_> {
    #[inline]
    fn on_sample(&mut self, k: usize, sample: &Sample) -> Result<()> {
        if k.is_multiple_of(CANCEL_CHECK_EVERY) && self.0.load(Ordering::Relaxed) {
            return Err(Error::Interrupted { t_s: sample.t_s });
        }
        Ok(())
    }
}

/// What went wrong in the trials of one tuning.
#[derive(Debug, Default)]
struct Failures {
    input_error: Option<Error>,
    first_run_error: Option<Error>,
    /// Set when the cancel flag stopped a trial: every later trial costs +inf at once.
    interrupted: Option<Error>,
}

impl CostFunction for IseCost<'_> {
    fn cost(&mut self, log_gains: &[f64]) -> f64 {
        let gains = gains_from_log10(log_gains);
        let within = Gain::ALL
            .into_iter()
            .all(|g| self.bounds[g.index()].contains(g.of(&gains)));
        if !(gains.kp.is_finite() && gains.ki.is_finite() && gains.kd.is_finite() && within)
            || self.failures.interrupted.is_some()
        {
            return f64::INFINITY;
        }
        let mut total = 0.0;
        for scenario in &self.scenarios {
            match trial_ise(scenario, gains, self.cancel) {
                Ok(ise) => total += ise,
                Err(e) => {
                    self.fail(e);
                    return f64::INFINITY;
                }
            }
        }
        total / self.scenarios.len() as f64
    }
}

/// The ISE of one run of `scenario`'s PID with `gains`, in the scenario's own loop.
fn trial_ise(scenario: &Scenario, gains: PidGains, cancel: &AtomicBool) -> Result<f64> {
    let mut check = CancelCheck(cancel);
    if scenario.is_ideal_loop() {
        Ok(scenario
            .simulate_continuous(scenario.pid_with(gains)?, &mut check)?
            .ise)
    } else {
        let mut pid = scenario.pid_controller_with(gains)?;
        Ok(scenario.simulate_with(&mut pid, &mut check)?.ise)
    }
}

impl IseCost<'_> {
    /// Records a failed trial's error where it belongs.
    fn fail(&mut self, e: Error) {
        match e {
            e @ Error::Interrupted { .. } => {
                self.failures.interrupted = Some(e);
            }
            e => {
                let slot = if e.is_input_error() {
                    &mut self.failures.input_error
                } else {
                    &mut self.failures.first_run_error
                };
                if slot.is_none() {
                    *slot = Some(e);
                }
            }
        }
    }
}

/// The scenario once per seed of the tuning: itself for N = 1, else with sensor.seed, ...,
/// sensor.seed + N - 1. N > 1 needs noise, and the last seed must be a TOML integer.
fn seeded_scenarios(scenario: &Scenario, seeds: usize) -> Result<Vec<Scenario>> {
    if seeds <= 1 {
        return Ok(vec![scenario.clone()]);
    }
    let sensor = scenario.sensor();
    let accelerometer_noise = match sensor.acceleration {
        crate::sensor::AccelerationSensor::Accelerometer {
            noise_std_m_per_s2, ..
        } => noise_std_m_per_s2,
        _ => 0.0,
    };
    if !(sensor.velocity_noise_std_m_per_s > 0.0 || accelerometer_noise > 0.0) {
        return Err(Error::Inconsistent {
            field: "tune.seeds".into(),
            message: format!(
                "is {seeds}, but the scenario has no noise (sensor.velocity_noise_std_m_per_s = 0{}): every seed gives the same run; tune with 1 seed",
                if matches!(sensor.acceleration, crate::sensor::AccelerationSensor::Accelerometer { .. }) {
                    " and sensor.accelerometer_noise_std_m_per_s2 = 0"
                } else {
                    ""
                }
            ),
        });
    }
    let last = sensor.seed as u128 + seeds as u128 - 1;
    if last > i64::MAX as u128 {
        return Err(Error::Inconsistent {
            field: "tune.seeds".into(),
            message: format!(
                "is {seeds}: the last seed sensor.seed + {} = {last} is beyond 9223372036854775807 (a TOML integer)",
                seeds - 1
            ),
        });
    }
    (0..seeds as u64)
        .map(|i| {
            scenario.with_overrides(&[crate::scenario::Override {
                path: "sensor.seed".into(),
                value: crate::scenario::Value::Integer((sensor.seed + i) as i64),
            }])
        })
        .collect()
}

fn gains_from_log10(x: &[f64]) -> PidGains {
    PidGains {
        kp: 10f64.powf(x[0]),
        ki: 10f64.powf(x[1]),
        kd: 10f64.powf(x[2]),
    }
}

fn tune_with(
    scenario: &Scenario,
    settings: &TuneSettings,
    method: TuneMethod,
    cancel: &AtomicBool,
    search: impl FnOnce(IseCost<'_>) -> Result<Minimum>,
) -> Result<PidTuning> {
    // An unusable scenario (e.g. a bad current limit or time grid) fails here, once, rather
    // than as 1500 failed trials.
    scenario.timing().validate()?;
    scenario.controller(ControllerKind::Pid)?;
    let bounds = settings.resolved_bounds()?;
    let scenarios = seeded_scenarios(scenario, settings.seeds)?;
    let mut failures = Failures::default();
    let cost = IseCost {
        scenarios,
        bounds,
        failures: &mut failures,
        cancel,
    };
    let min = search(cost)?;
    if let Some(e) = failures.input_error {
        return Err(e);
    }
    if let Some(e) = failures.interrupted {
        return Err(e);
    }
    if !min.f.is_finite() {
        return Err(Error::TuningFailed {
            evaluations: min.evaluations,
            first_failure: failures.first_run_error.map_or_else(
                || "every trial's ISE was infinite".into(),
                |e| e.to_string(),
            ),
        });
    }
    Ok(PidTuning {
        gains: gains_from_log10(&min.x),
        ise: min.f,
        evaluations: min.evaluations,
        stages: min.stages,
        stop: min.stop,
        method,
        scenario: scenario.name().to_string(),
        anti_windup: scenario.pid_anti_windup(),
        bounds,
        seeds: settings.seeds,
    })
}

/// Tunes the scenario's PID for least ISE of r - v with Rosenbrock's method (docs/model.md §5).
///
/// On `scenarios/fig4a.toml` with [`TuneSettings::paper`] it reaches Kp = 5.2175e5 mA/(m/s),
/// KI = 5.4550e4 mA/m, Kd = 0.66736 mA s^2/m, ISE = 9.0111e-7 (m/s)^2 s in 259 evaluations and
/// 7 stages. Errors when the scenario itself is unusable for a PID run (e.g. a bad current
/// limit) or a start gain is outside its bound (input errors), and when no trial ran to the end
/// ([`Error::TuningFailed`], with the first trial's failure); a trial that diverges is only a
/// failed trial. Deterministic: the same scenario and
/// settings give the same gains, bit for bit.
pub fn tune_pid(scenario: &Scenario, settings: &TuneSettings) -> Result<PidTuning> {
    tune_pid_by(
        scenario,
        settings,
        TuneMethod::Rosenbrock,
        &AtomicBool::new(false),
    )
}

/// The Nelder-Mead cross-check of [`tune_pid`]: the same cost, start and log10 search space.
///
/// On `scenarios/fig4a.toml` with [`TuneSettings::paper`] (SciPy's defaults) it reaches SciPy's
/// Kp = 5.2264e5, KI = 5.4546e4, Kd = 0.998 and the same ISE as Rosenbrock, 9.0111e-7
/// (m/s)^2 s, in 150 evaluations: different gains, the same ISE, because the ISE surface is
/// flat (docs/model.md §5).
pub fn tune_pid_nelder_mead(scenario: &Scenario, settings: &TuneSettings) -> Result<PidTuning> {
    tune_pid_by(
        scenario,
        settings,
        TuneMethod::NelderMead,
        &AtomicBool::new(false),
    )
}

/// [`tune_pid`] or [`tune_pid_nelder_mead`] by `method`, stopped by `cancel`: once it is set
/// (by another thread: Ctrl-C in Python), the running trial stops within a few thousand steps,
/// no further trial runs, and the tuning returns [`Error::Interrupted`] (with the time the
/// trial reached). Unset, the result is the same as theirs, bit for bit.
pub fn tune_pid_by(
    scenario: &Scenario,
    settings: &TuneSettings,
    method: TuneMethod,
    cancel: &AtomicBool,
) -> Result<PidTuning> {
    let x0 = log10_gains(&settings.start);
    match method {
        TuneMethod::Rosenbrock => tune_with(scenario, settings, method, cancel, |cost| {
            settings.rosenbrock.minimize(cost, &x0)
        }),
        TuneMethod::NelderMead => tune_with(scenario, settings, method, cancel, |cost| {
            settings.nelder_mead.minimize(cost, &x0)
        }),
    }
}

/// The document `amfc tune --json` prints and Python's `amfc.tune` returns, keys in this
/// order: the scenario's name, the method, the horizon, the gains, their ISE, the evaluations
/// and stages, why the search stopped, the anti-windup setting, the bounds, the gains that
/// ended at a bound, the `[pid]` block ([`PidTuning::to_toml`]), and the seeds when more than
/// one.
#[derive(Debug, Clone, Serialize)]
pub struct TuneReport {
    /// The scenario tuned on.
    pub scenario: String,
    /// [`TuneMethod::name`].
    pub method: &'static str,
    /// The horizon the ISE is taken over (s).
    pub duration_s: f64,
    /// The best gains found.
    pub gains: GainsReport,
    /// Their ISE ((m/s)^2 s).
    pub ise: f64,
    /// Cost evaluations (simulations).
    pub evaluations: usize,
    /// Rosenbrock stages, or Nelder-Mead iterations.
    pub stages: usize,
    /// [`StopReason::name`].
    pub stop: &'static str,
    /// [`StopReason::converged`].
    pub converged: bool,
    /// The scenario's `pid.anti_windup`.
    pub anti_windup: bool,
    /// Each gain's `[min, max]`, in its unit.
    pub bounds: BoundsReport,
    /// The gains that ended at a bound.
    pub active_bounds: Vec<ActiveBoundReport>,
    /// The `[pid]` block to paste into a scenario file.
    pub toml: String,
    /// The seeds each trial ran, when more than one (the ISE is then their mean); absent for
    /// one, so that a tuning of one seed reads as it always did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seeds: Option<usize>,
}

/// The three gains of a [`TuneReport`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GainsReport {
    /// Kp (mA/(m/s)).
    pub kp: f64,
    /// KI (mA/m).
    pub ki: f64,
    /// Kd (mA s^2/m).
    pub kd: f64,
}

/// The bounds of a [`TuneReport`], `[min, max]` per gain.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BoundsReport {
    /// Kp's.
    pub kp: [f64; 2],
    /// KI's.
    pub ki: [f64; 2],
    /// Kd's.
    pub kd: [f64; 2],
}

/// A gain at its bound, in a [`TuneReport`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ActiveBoundReport {
    /// [`Gain::name`].
    pub gain: &'static str,
    /// [`BoundSide::name`].
    pub side: &'static str,
    /// The bound.
    pub value: f64,
}

impl PidTuning {
    /// The tuning as [`TuneReport`], the one serialisation of a tuning, over a horizon of
    /// `duration_s` (the scenario's `simulation.duration_s`).
    pub fn report(&self, duration_s: f64) -> TuneReport {
        TuneReport {
            scenario: self.scenario.clone(),
            method: self.method.name(),
            duration_s,
            gains: GainsReport {
                kp: self.gains.kp,
                ki: self.gains.ki,
                kd: self.gains.kd,
            },
            ise: self.ise,
            evaluations: self.evaluations,
            stages: self.stages,
            stop: self.stop.name(),
            converged: self.stop.converged(),
            anti_windup: self.anti_windup,
            bounds: {
                let [kp, ki, kd] = self.bounds.map(|b| [b.min(), b.max()]);
                BoundsReport { kp, ki, kd }
            },
            active_bounds: self
                .active_bounds()
                .into_iter()
                .map(|a| ActiveBoundReport {
                    gain: a.gain.name(),
                    side: a.side.name(),
                    value: a.value,
                })
                .collect(),
            toml: self.to_toml(),
            seeds: (self.seeds > 1).then_some(self.seeds),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::NoObserver;
    use crate::scenario::Override;

    const FIG4A: &str = include_str!("../../../scenarios/fig4a.toml");

    /// Fig. 4(a) over its first 20 ms only: cheap enough for unit tests.
    fn short_fig4a() -> Scenario {
        let o = [Override::parse("simulation.duration_s=0.02").unwrap()];
        Scenario::parse(FIG4A, "fig4a", &o).unwrap()
    }

    fn tuning(anti_windup: bool) -> PidTuning {
        PidTuning {
            gains: PidGains {
                kp: 521749.0869456394,
                ki: 1e20,
                kd: 0.6673614289586908,
            },
            ise: 9.011112303657308e-7,
            evaluations: 259,
            stages: 7,
            stop: StopReason::StepsBelowTolerance,
            method: TuneMethod::Rosenbrock,
            scenario: "fig4a".into(),
            anti_windup,
            bounds: Gain::ALL.map(|_| GainBound::around(1.0)),
            seeds: 1,
        }
    }

    #[test]
    fn the_pid_block_is_toml_at_full_precision() {
        let t = tuning(false);
        assert_eq!(
            t.to_toml(),
            "[pid]                               # ISE-tuned on fig4a by rosenbrock: ISE = 9.01111e-7 (m/s)^2 s, 259 evaluations, 7 stages\n\
             kp = 521749.0869456394              # mA/(m/s)\n\
             ki = 1e20                           # mA/m\n\
             kd = 0.6673614289586908             # mA s^2/m, on dv/dt\n"
        );
        let table: toml::Table = toml::from_str(&t.to_toml()).unwrap();
        let pid = table["pid"].as_table().unwrap();
        for (key, value) in [("kp", t.gains.kp), ("ki", t.gains.ki), ("kd", t.gains.kd)] {
            let parsed = pid[key].as_float().unwrap();
            assert_eq!(parsed.to_bits(), value.to_bits(), "{key}");
        }
        assert!(!pid.contains_key("anti_windup"));
        let with = tuning(true).to_toml();
        let table: toml::Table = toml::from_str(&with).unwrap();
        assert_eq!(table["pid"]["anti_windup"].as_bool(), Some(true));
    }

    #[test]
    #[allow(clippy::float_cmp)] // the getters return exactly what was set
    fn settings_are_validated() {
        let s = TuneSettings::paper();
        assert_eq!(s, TuneSettings::default());
        assert_eq!(
            s.start(),
            PidGains {
                kp: 1e3,
                ki: 1e4,
                kd: 1.0
            }
        );
        assert_eq!(s.rosenbrock().initial_steps(), &[0.1, 0.1, 0.1]);
        assert_eq!(s.rosenbrock().expansion(), 2.0);
        assert_eq!(s.rosenbrock().contraction(), -0.5);
        assert_eq!(s.nelder_mead().max_evaluations(), 600);
        let msg = |r: Result<TuneSettings>| r.unwrap_err().to_string();
        assert_eq!(
            msg(s.clone().with_start(PidGains {
                kp: 1.0,
                ki: 1.0,
                kd: 0.0
            })),
            "tune.start.kd must be finite and > 0 (got 0)"
        );
        assert_eq!(
            msg(s.clone().with_start(PidGains {
                kp: f64::INFINITY,
                ki: 1.0,
                kd: 1.0
            })),
            "tune.start.kp must be finite and > 0 (got inf)"
        );
        assert_eq!(
            msg(s
                .clone()
                .with_rosenbrock(Rosenbrock::new(vec![0.1; 2]).unwrap())),
            "rosenbrock.initial_steps must be 3 entries (log10 of kp, ki, kd) (got 2 entries)"
        );
        assert_eq!(
            msg(s
                .clone()
                .with_nelder_mead(NelderMead::new(vec![0.1; 4]).unwrap())),
            "nelder_mead.initial_steps must be 3 entries (log10 of kp, ki, kd) (got 4 entries)"
        );
        let start = PidGains {
            kp: 10.0,
            ki: 100.0,
            kd: 0.01,
        };
        assert_eq!(s.with_start(start).unwrap().start(), start);
    }

    #[test]
    fn a_short_tuning_lowers_the_ise_within_its_budget() {
        let scenario = short_fig4a();
        let start = scenario
            .with_pid_gains(TuneSettings::paper().start())
            .unwrap();
        let ise_start = start
            .simulate(ControllerKind::Pid, &mut NoObserver)
            .unwrap()
            .metrics
            .ise;
        let settings = TuneSettings::paper()
            .with_rosenbrock(
                Rosenbrock::new(vec![0.1; 3])
                    .unwrap()
                    .with_max_evaluations(40)
                    .unwrap(),
            )
            .unwrap();
        let t = tune_pid(&scenario, &settings).unwrap();
        assert_eq!(t.evaluations, 40);
        assert_eq!(t.stop, StopReason::MaxEvaluations);
        assert_eq!(t.method, TuneMethod::Rosenbrock);
        assert!(t.ise < 0.9 * ise_start, "{} vs {ise_start}", t.ise);
        // The reported ISE is that of the reported gains.
        let check = scenario.with_pid_gains(t.gains).unwrap();
        let ise = check
            .simulate(ControllerKind::Pid, &mut NoObserver)
            .unwrap()
            .metrics
            .ise;
        assert_eq!(ise.to_bits(), t.ise.to_bits());
    }

    #[test]
    fn a_cancelled_tuning_stops_with_interrupted_and_an_uncancelled_one_is_unchanged() {
        let scenario = short_fig4a();
        let settings = TuneSettings::paper()
            .with_rosenbrock(
                Rosenbrock::new(vec![0.1; 3])
                    .unwrap()
                    .with_max_evaluations(40)
                    .unwrap(),
            )
            .unwrap();
        let cancel = AtomicBool::new(true);
        for method in [TuneMethod::Rosenbrock, TuneMethod::NelderMead] {
            let e = tune_pid_by(&scenario, &settings, method, &cancel).unwrap_err();
            assert!(matches!(e, Error::Interrupted { .. }), "{e}");
        }
        let by = tune_pid_by(
            &scenario,
            &settings,
            TuneMethod::Rosenbrock,
            &AtomicBool::new(false),
        )
        .unwrap();
        assert_eq!(by, tune_pid(&scenario, &settings).unwrap());
        let report = by.report(0.02);
        assert_eq!(report.method, "rosenbrock");
        assert_eq!(report.evaluations, 40);
        assert_eq!(report.gains.kp.to_bits(), by.gains.kp.to_bits());
        assert_eq!(report.toml, by.to_toml());
        assert_eq!(
            TuneMethod::from_name("nelder-mead").unwrap(),
            TuneMethod::NelderMead
        );
        assert_eq!(
            TuneMethod::from_name("simplex").unwrap_err().to_string(),
            "unknown tuning method \"simplex\"; expected \"rosenbrock\" or \"nelder-mead\""
        );
        assert_eq!(
            Gain::from_name("kq").unwrap_err().to_string(),
            "unknown gain \"kq\" (expected kp, ki or kd)"
        );
    }

    #[test]
    fn failed_trials_cost_inf() {
        let mut failures = Failures::default();
        let unbounded = GainBound::new(Gain::Kp, 0.0, f64::INFINITY).unwrap();
        let mut cost = IseCost {
            scenarios: vec![short_fig4a()],
            bounds: [unbounded; 3],
            failures: &mut failures,
            cancel: &AtomicBool::new(false),
        };
        // 10^400 overflows; NaN stays NaN: both are failed trials, not panics.
        assert!(cost.cost(&[400.0, 4.0, 0.0]).is_infinite());
        assert!(cost.cost(&[f64::NAN, 4.0, 0.0]).is_infinite());
        assert!(cost.cost(&[3.0, 4.0, 0.0]).is_finite());
        // Outside a bound: +inf without a run.
        cost.bounds[0] = GainBound::new(Gain::Kp, 0.0, 999.0).unwrap();
        assert!(cost.cost(&[3.0, 4.0, 0.0]).is_infinite());
        assert!(failures.input_error.is_none());
        assert!(failures.first_run_error.is_none());
    }

    #[test]
    fn a_bound_the_search_presses_against_is_reported_active() {
        let scenario = Scenario::parse(FIG4A, "fig4a", &[]).unwrap();
        // The least ISE has Kp = 5.2e5 (docs/model.md §5): an upper bound of 5e3 holds the
        // search at it.
        let settings = TuneSettings::paper()
            .with_bound(Gain::Kp, GainBound::new(Gain::Kp, 0.0, 5e3).unwrap())
            .with_rosenbrock(
                Rosenbrock::new(vec![0.1; 3])
                    .unwrap()
                    .with_max_evaluations(300)
                    .unwrap(),
            )
            .unwrap();
        let t = tune_pid(&scenario, &settings).unwrap();
        assert!(t.gains.kp <= 5e3, "{t:?}");
        assert_eq!(
            t.active_bounds(),
            vec![ActiveBound {
                gain: Gain::Kp,
                side: BoundSide::Upper,
                value: 5e3
            }],
            "{t:?}"
        );
        assert_eq!(t.bounds[1], GainBound::around(1e4));
        // The paper's start, far from its default bounds, has none active.
        let start = PidTuning {
            gains: TuneSettings::paper().start(),
            bounds: Gain::ALL.map(|g| TuneSettings::paper().bound(g)),
            ..t
        };
        assert!(start.active_bounds().is_empty());
    }

    #[test]
    fn bounds_are_validated_and_must_hold_the_start() {
        let msg = |r: Result<GainBound>| r.unwrap_err().to_string();
        assert_eq!(
            msg(GainBound::new(Gain::Ki, -1.0, 5.0)),
            "tune.bounds.ki (lower) must be finite and >= 0 (got -1)"
        );
        assert_eq!(
            msg(GainBound::new(Gain::Kd, 2.0, 2.0)),
            "tune.bounds.kd (upper) must be > the lower bound 2 (got 2)"
        );
        assert_eq!(
            msg(GainBound::new(Gain::Kp, 0.0, f64::NAN)),
            "tune.bounds.kp (upper) must be > the lower bound 0 (got NaN)"
        );
        let settings = TuneSettings::paper()
            .with_bound(Gain::Kd, GainBound::new(Gain::Kd, 2.0, 10.0).unwrap());
        assert_eq!(
            tune_pid(&short_fig4a(), &settings).unwrap_err().to_string(),
            "tune.bounds.kd: 2:10 does not contain the search's start kd = 1 mA s^2/m"
        );
        // Issue 27, item 6: a gain bounded twice is refused, naming both bounds.
        let kp = |hi| (Gain::Kp, GainBound::new(Gain::Kp, 0.0, hi).unwrap());
        assert_eq!(
            TuneSettings::paper()
                .with_bounds(&[kp(1e3), kp(2e3)])
                .unwrap_err()
                .to_string(),
            "tune.bounds.kp: given twice (0:1000 and 0:2000); give each gain one bound"
        );
        let two = TuneSettings::paper()
            .with_bounds(&[
                kp(1e3),
                (Gain::Ki, GainBound::new(Gain::Ki, 1.0, 2e5).unwrap()),
            ])
            .unwrap();
        assert_eq!(two.bound(Gain::Kp).to_string(), "0:1000");
        assert_eq!(two.bound(Gain::Ki).to_string(), "1:200000");
        // The default bound follows the start.
        let moved = TuneSettings::paper()
            .with_start(PidGains {
                kp: 2.0,
                ki: 3.0,
                kd: 4.0,
            })
            .unwrap();
        assert_eq!(moved.bound(Gain::Ki), GainBound::around(3.0));
        assert_eq!(moved.bound(Gain::Ki).to_string(), "0:30000");
    }

    #[test]
    fn a_search_without_one_finite_trial_is_an_error() {
        // A time step at which RK4 is unstable for the plant: every trial diverges.
        let o = [
            Override::parse("simulation.duration_s=0.02").unwrap(),
            Override::parse("simulation.dt_s=0.004").unwrap(),
        ];
        let scenario = Scenario::parse(FIG4A, "fig4a", &o).unwrap();
        let settings = TuneSettings::paper()
            .with_rosenbrock(
                Rosenbrock::new(vec![0.1; 3])
                    .unwrap()
                    .with_max_evaluations(20)
                    .unwrap(),
            )
            .unwrap();
        for result in [
            tune_pid(&scenario, &settings),
            tune_pid_nelder_mead(&scenario, &settings),
        ] {
            let e = result.unwrap_err();
            assert!(!e.is_input_error());
            let text = e.to_string();
            assert!(
                text.starts_with("the PID tuning failed: none of its ")
                    && text.contains(
                        "trials ran to the end (the first failed: simulation diverged at t = "
                    ),
                "{text}"
            );
        }
    }

    #[test]
    fn seeds_average_the_ise_over_the_noise_and_need_noise() {
        let msg = |r: Result<TuneSettings>| r.unwrap_err().to_string();
        assert_eq!(
            msg(TuneSettings::paper().with_seeds(0)),
            "tune.seeds must be >= 1 (got 0)"
        );
        assert_eq!(TuneSettings::paper().seeds(), 1);
        let few = TuneSettings::paper()
            .with_rosenbrock(
                Rosenbrock::new(vec![0.1; 3])
                    .unwrap()
                    .with_max_evaluations(6)
                    .unwrap(),
            )
            .unwrap()
            .with_seeds(3)
            .unwrap();
        assert_eq!(
            tune_pid(&short_fig4a(), &few).unwrap_err().to_string(),
            "tune.seeds: is 3, but the scenario has no noise (sensor.velocity_noise_std_m_per_s = 0): every seed gives the same run; tune with 1 seed"
        );
        let o = [
            Override::parse("simulation.duration_s=0.02").unwrap(),
            Override::parse("sensor.velocity_noise_std_m_per_s=7.5e-6").unwrap(),
            Override::parse("sensor.seed=40").unwrap(),
        ];
        let noisy = Scenario::parse(FIG4A, "fig4a", &o).unwrap();
        let t = tune_pid(&noisy, &few).unwrap();
        assert_eq!(t.seeds, 3);
        // The reported ISE is the mean of three full runs at the reported gains, one per seed
        // 40, 41, 42, each in the scenario's real loop.
        let mean = (40..43)
            .map(|seed| {
                noisy
                    .with_overrides(&[Override::parse(&format!("sensor.seed={seed}")).unwrap()])
                    .unwrap()
                    .with_pid_gains(t.gains)
                    .unwrap()
                    .simulate(ControllerKind::Pid, &mut NoObserver)
                    .unwrap()
                    .metrics
                    .ise
            })
            .sum::<f64>()
            / 3.0;
        assert_eq!(t.ise.to_bits(), mean.to_bits(), "{} vs {mean}", t.ise);
        let report = t.report(0.02);
        assert_eq!(report.seeds, Some(3));
        assert!(
            report.toml.contains("mean ISE over 3 seeds"),
            "{}",
            report.toml
        );
        // One seed of a noisy scenario is its own run in the real loop, not the ideal one.
        let one = tune_pid(&noisy, &few.clone().with_seeds(1).unwrap()).unwrap();
        let own = noisy
            .with_pid_gains(one.gains)
            .unwrap()
            .simulate(ControllerKind::Pid, &mut NoObserver)
            .unwrap()
            .metrics
            .ise;
        assert_eq!(one.ise.to_bits(), own.to_bits());
        assert_eq!(one.report(0.02).seeds, None);
        // The last seed must be a TOML integer.
        let far = noisy
            .with_overrides(&[Override::parse("sensor.seed=9223372036854775806").unwrap()])
            .unwrap();
        assert_eq!(
            tune_pid(&far, &few).unwrap_err().to_string(),
            "tune.seeds: is 3: the last seed sensor.seed + 2 = 9223372036854775808 is beyond 9223372036854775807 (a TOML integer)"
        );
    }
}
