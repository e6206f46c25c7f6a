//! Sweeps and Monte Carlo: a base scenario, a grid over any scenario keys and/or random draws,
//! expanded into [`Case`]s (each a list of dotted-path overrides) and run in parallel.
//!
//! ```toml
//! base = "fig4a.toml"                   # relative to the sweep file
//! controllers = ["amfc", "pid"]         # default: the base's, without "model"
//! metrics = ["ss_error_pct", "ripple_pct"]   # default: Metrics::SWEEP_DEFAULT
//! seed = 1                              # Monte Carlo seed (default 0)
//! [grid]                                # cartesian product, first key slowest
//! "load.coefficient" = { linspace = [0.0, 1.2e7], num = 13 }
//! "amfc.theta" = { values = [100, 300, 1000, 1e4] }
//! "plant.supply_pressure_pa" = { logspace = [1e6, 2e7], num = 5 }
//! [monte_carlo]                         # every grid point gets the same `draws` draws
//! draws = 1000
//! draw_seed = "sensor.seed"             # an integer key given a seed of its own per draw
//! [monte_carlo.vary]
//! "plant.mass_kg" = { uniform = [42.72, 64.08] }
//! "plant.bulk_modulus_pa" = { normal = [3.43e8, 3.43e7] }
//! "plant.flow_gain" = { log_uniform = [1.296e-9, 1.944e-9] }
//! ```
//!
//! Draws come from SplitMix64 seeded by `seed`, in case order; each case is computed on its own
//! ([`Sweep::case`]: the generator skips to its draw), so a run makes its cases as it needs them
//! and memory stays flat in their number ([`Sweep::stream`]). The rows are the same for any
//! number of jobs and either [`Engine`]. The per-draw seeds of `draw_seed` come from a stream of
//! their own ([`draw_seeds`]). A case that fails is a row with its error. Running: `runner.rs`
//! (blocks of [`BLOCK_CASES`] cases on a thread pool, each block's runs on the lane engine,
//! [`crate::lanes`], where their shape allows).

mod marginal;
mod runner;
mod table;

pub use marginal::{Marginal, MarginalAxis, MarginalCell, MAX_AXIS_CELLS};
pub use runner::Engine;
pub use table::{Cell, ColumnKind};

#[cfg(test)]
use std::sync::atomic::{AtomicBool, Ordering};

use serde::Deserialize;

use crate::error::{Error, Num, Result};
use crate::metrics::Metrics;
use crate::scenario::{ControllerKind, Edit, Override, Scenario, Value};

/// Most cases one sweep may expand to.
pub const MAX_CASES: usize = 10_000_000;

/// Cases per task of a run: a block's runs are grouped by shape and run in lane batches
/// ([`crate::lanes`]); cancelling stops at a block's end.
pub const BLOCK_CASES: usize = 64;

/// The serde mirror of a sweep file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Path of the base scenario, relative to the sweep file (read by the caller).
    pub base: String,
    /// Controllers to run per case; default: the base scenario's, without `model`.
    #[serde(default)]
    pub controllers: Option<Vec<String>>,
    /// Metrics to keep ([`Metrics::NAMES`]); default [`Metrics::SWEEP_DEFAULT`] (the first ten).
    #[serde(default)]
    pub metrics: Option<Vec<String>>,
    /// Seed of the Monte Carlo draws. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Grid axes: dotted scenario key -> axis.
    #[serde(default)]
    pub grid: Option<toml::Table>,
    /// Monte Carlo draws.
    #[serde(default)]
    pub monte_carlo: Option<MonteCarloFile>,
}

/// `[monte_carlo]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloFile {
    /// Number of draws (>= 1).
    pub draws: u64,
    /// An integer scenario key (`sensor.seed`) that gets a seed of its own for each draw,
    /// derived from the sweep's `seed` ([`draw_seeds`]); the same at every grid point.
    #[serde(default)]
    pub draw_seed: Option<String>,
    /// Dotted scenario key -> distribution (may be empty when `draw_seed` is given).
    #[serde(default)]
    pub vary: toml::Table,
}

/// One grid axis spec, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    #[serde(default)]
    values: Option<Vec<Value>>,
    #[serde(default)]
    linspace: Option<[f64; 2]>,
    #[serde(default)]
    logspace: Option<[f64; 2]>,
    #[serde(default)]
    num: Option<u64>,
}

/// One distribution spec, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct DistributionFile {
    #[serde(default)]
    uniform: Option<[f64; 2]>,
    #[serde(default)]
    normal: Option<[f64; 2]>,
    #[serde(default)]
    log_uniform: Option<[f64; 2]>,
}

/// A random distribution of one parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Uniform on [lo, hi].
    Uniform(f64, f64),
    /// Normal with mean and standard deviation.
    Normal(f64, f64),
    /// log10 uniform on [lo, hi], 0 < lo.
    LogUniform(f64, f64),
}

impl Distribution {
    /// How many 64-bit outputs of the generator one draw takes.
    fn outputs_per_draw(&self) -> u64 {
        match self {
            Distribution::Normal(..) => 2,
            Distribution::Uniform(..) | Distribution::LogUniform(..) => 1,
        }
    }

    fn sample(&self, rng: &mut SplitMix64) -> f64 {
        match *self {
            Distribution::Uniform(lo, hi) => {
                let u = rng.next_f64();
                let span = hi - lo;
                if span.is_finite() {
                    lo + span * u
                } else {
                    // Ends of opposite sign near f64's limits: their difference overflows, the
                    // weighted sum does not.
                    lo * (1.0 - u) + hi * u
                }
            }
            Distribution::Normal(mean, sd) => mean + sd * rng.next_standard_normal(),
            Distribution::LogUniform(lo, hi) => {
                let (a, b) = (lo.log10(), hi.log10());
                10f64.powf(a + (b - a) * rng.next_f64())
            }
        }
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a tiny, fast generator whose output is fixed by its
/// definition, so a seed gives the same draws in every version of amfc.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The generator `n` outputs further on, as if `next_u64` had been called `n` times
    /// (SplitMix64 is a counter: its state after n outputs is seed + n 0x9E3779B97F4A7C15,
    /// wrapping), so the draws of any case are computed without those before it.
    pub fn skip(&mut self, n: u64) {
        self.state = self
            .state
            .wrapping_add(n.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal draw (Box-Muller, one of the pair).
    pub fn next_standard_normal(&mut self) -> f64 {
        // 1 - u is in (0, 1], so the log is finite.
        let u1 = 1.0 - self.next_f64();
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// How a grid axis was written, which says how to draw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisScale {
    /// `values = [...]`: a list, drawn as categories in the order given.
    Values,
    /// `linspace = [start, stop]`: evenly spaced values, drawn on a linear scale.
    Linear,
    /// `logspace = [start, stop]`: evenly spaced in log10, drawn on a log scale.
    Log,
}

/// One grid axis: a scenario key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted scenario key.
    pub path: String,
    /// Its values, in order.
    pub values: Vec<Value>,
    /// How the values were given.
    pub scale: AxisScale,
}

/// A validated sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The base scenario, `--set` overrides applied, its controllers those of the sweep.
    pub base: Scenario,
    /// Controllers per case.
    pub controllers: Vec<ControllerKind>,
    /// Metric names kept, in [`Metrics::NAMES`] order.
    pub metrics: Vec<&'static str>,
    /// Grid axes, slowest first.
    pub axes: Vec<Axis>,
    /// Monte Carlo parameters and their distributions.
    pub vary: Vec<(String, Distribution)>,
    /// The integer key that gets a seed of its own per draw (`monte_carlo.draw_seed`).
    pub draw_seed: Option<String>,
    /// Draws per grid point (1 without Monte Carlo).
    pub draws: usize,
    /// Seed.
    pub seed: u64,
    /// How the cases run: on the lanes (the default) or one at a time.
    pub engine: Engine,
}

/// One case: its index and the overrides that make it.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// 0-based case number, in expansion order.
    pub index: usize,
    /// The swept keys and their values for this case.
    pub overrides: Vec<Override>,
}

/// One row of a sweep's result: a case run with one controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The case number.
    pub case: usize,
    /// The controller.
    pub controller: ControllerKind,
    /// The metrics, or the error message of a case that failed.
    pub outcome: std::result::Result<Metrics, String>,
}

impl Sweep {
    /// Parses a sweep file's text. `read_base` is given the `base` path as written and returns
    /// the base scenario's text and default name (the caller resolves it relative to the sweep
    /// file); `overrides` are applied to the base scenario first. The base's table files are
    /// relative to the current directory; [`Sweep::parse_in`] gives them their own.
    pub fn parse(
        text: &str,
        read_base: impl FnOnce(&str) -> Result<(String, String)>,
        overrides: &[Override],
    ) -> Result<Self> {
        Self::parse_in(
            text,
            |base| read_base(base).map(|(t, n)| (t, n, None)),
            overrides,
        )
    }

    /// [`Sweep::parse`] with `read_base` also giving the directory the base scenario's table
    /// files are relative to (as [`read_base`] does: the base file's directory).
    pub fn parse_in(
        text: &str,
        read_base: impl FnOnce(&str) -> Result<(String, String, Option<std::path::PathBuf>)>,
        overrides: &[Override],
    ) -> Result<Self> {
        let edits: Vec<Edit> = overrides.iter().cloned().map(Edit::Set).collect();
        Self::parse_edited(text, read_base, &edits)
    }

    /// [`Sweep::parse_in`] with removals too ([`Scenario::parse_edited`]). An edit of a key the
    /// sweep varies (a grid axis, a Monte Carlo key, the draw seed, or a table holding one) is
    /// refused: every case would set the key again, and the edit would be silently lost.
    pub fn parse_edited(
        text: &str,
        read_base: impl FnOnce(&str) -> Result<(String, String, Option<std::path::PathBuf>)>,
        edits: &[Edit],
    ) -> Result<Self> {
        let file = Self::parse_file(text)?;
        check_edits_not_swept(&file, edits)?;
        let (base_text, base_name, base_dir) = read_base(&file.base)?;
        let base = Scenario::parse_edited_in(&base_text, &base_name, edits, base_dir.as_deref())
            .map_err(|e| Error::parse(format!("base scenario {}: {e}", file.base)))?;
        Self::validate(file, base)
    }

    /// A sweep file's text with its base scenario built by `base` (given the `base` path as
    /// written): a sweep rebuilt elsewhere from its texts and its base's table files
    /// ([`Scenario::parse_with_tables`]), which needs none of its files.
    pub fn parse_with_base(
        text: &str,
        base: impl FnOnce(&str) -> Result<Scenario>,
    ) -> Result<Self> {
        let file = Self::parse_file(text)?;
        let base = base(&file.base)
            .map_err(|e| Error::parse(format!("base scenario {}: {e}", file.base)))?;
        Self::validate(file, base)
    }

    /// The serde mirror of a sweep file's text.
    fn parse_file(text: &str) -> Result<SweepFile> {
        let table = crate::scenario::parse_table(text)?;
        serde_path_to_error::deserialize(Value::Table(table)).map_err(|e| {
            let path = crate::echo::clip(&e.path().to_string()).into_owned();
            let message = crate::scenario::range_message(e.into_inner().message());
            Error::parse(format!(
                "{path}: {}",
                crate::echo::clip_backticked(&message)
            ))
        })
    }

    fn validate(file: SweepFile, base: Scenario) -> Result<Self> {
        let controllers = match &file.controllers {
            Some(list) if !list.is_empty() => {
                let mut out = Vec::new();
                for name in list {
                    let k: ControllerKind = name
                        .parse()
                        .map_err(|e: Error| Error::parse(format!("controllers: {e}")))?;
                    if out.contains(&k) {
                        return Err(Error::parse(format!(
                            "controllers: {} is listed twice",
                            crate::echo::quoted(name)
                        )));
                    }
                    out.push(k);
                }
                out
            }
            Some(_) => {
                return Err(Error::parse(
                    "controllers: must name at least one controller",
                ))
            }
            None => base
                .controllers()
                .iter()
                .copied()
                .filter(|k| *k != ControllerKind::Model)
                .collect(),
        };
        if controllers.is_empty() {
            return Err(Error::parse(
                "controllers: the base scenario compares only the model; name the controllers to sweep",
            ));
        }
        // Every case is validated for the controllers that run, not the base's: a PID sweep of
        // an AMFC scenario neither computes the AMFC design per case nor fails where only that
        // design would.
        let base = if base.controllers() == controllers {
            base
        } else {
            let names = controllers
                .iter()
                .map(|k| Value::String(k.name().to_string()))
                .collect();
            base.with_overrides(&[Override {
                path: "controllers".into(),
                value: Value::Array(names),
            }])
            .map_err(|e| Error::parse(format!("base scenario {}: {e}", file.base)))?
        };
        let metrics = match &file.metrics {
            None => Metrics::SWEEP_DEFAULT.to_vec(),
            Some(list) => {
                for (i, name) in list.iter().enumerate() {
                    if !Metrics::NAMES.contains(&name.as_str()) {
                        return Err(Error::parse(format!(
                            "metrics: unknown metric {}; expected one of {}",
                            crate::echo::quoted(name),
                            Metrics::NAMES.join(", ")
                        )));
                    }
                    if list[..i].contains(name) {
                        return Err(Error::parse(format!(
                            "metrics: {} is listed twice",
                            crate::echo::quoted(name)
                        )));
                    }
                }
                Metrics::NAMES
                    .iter()
                    .copied()
                    .filter(|n| list.iter().any(|l| l == n))
                    .collect()
            }
        };
        // Parse every axis and count its values first, so a huge grid is refused before any of
        // it is built (and the message gives the real count).
        let mut specs = Vec::new();
        for (path, spec) in file.grid.iter().flatten() {
            let field = format!("grid.{path}");
            let spec: AxisFile = AxisFile::deserialize(spec.clone())
                .map_err(|e| Error::parse(format!("{field}: {}", e.message())))?;
            specs.push((path.clone(), field, spec));
        }
        let grid_size: f64 = specs
            .iter()
            .map(|(_, _, spec)| match (&spec.values, spec.num) {
                (Some(v), _) => v.len() as f64,
                (None, Some(n)) => n as f64,
                (None, None) => 1.0,
            })
            .product();
        if grid_size > MAX_CASES as f64 {
            return Err(Error::out_of_range(
                "sweep cases (grid points x draws)",
                format!("<= {MAX_CASES}"),
                grid_size,
            ));
        }
        let mut axes = Vec::new();
        for (path, field, spec) in specs {
            let values = axis_values(&field, &spec)?;
            // Every value must be one the key takes (a type error is the sweep file's, not a
            // failed case's); values out of range stay cases that fail with their message.
            for value in &values {
                check_key(&base, &path, value, &field)?;
                if spec.values.is_none() {
                    break; // a linspace/logspace axis is all floats: the first one decides
                }
            }
            let scale = if spec.values.is_some() {
                AxisScale::Values
            } else if spec.logspace.is_some() {
                AxisScale::Log
            } else {
                AxisScale::Linear
            };
            axes.push(Axis {
                path,
                values,
                scale,
            });
        }
        let (vary, draws, draw_seed) = match &file.monte_carlo {
            None => (Vec::new(), 1, None),
            Some(mc) => {
                if mc.draws == 0 {
                    return Err(Error::out_of_range("monte_carlo.draws", ">= 1", 0.0));
                }
                let mut vary = Vec::new();
                for (path, spec) in &mc.vary {
                    let field = format!("monte_carlo.vary.{path}");
                    let spec: DistributionFile = DistributionFile::deserialize(spec.clone())
                        .map_err(|e| Error::parse(format!("{field}: {}", e.message())))?;
                    let d = distribution(&field, &spec)?;
                    let probe = match d {
                        Distribution::Uniform(lo, _) | Distribution::LogUniform(lo, _) => lo,
                        Distribution::Normal(mean, _) => mean,
                    };
                    check_key(&base, path, &Value::Float(probe), &field)?;
                    if axes.iter().any(|a| &a.path == path) {
                        return Err(Error::parse(format!("{field}: also a grid axis")));
                    }
                    vary.push((path.clone(), d));
                }
                if let Some(path) = &mc.draw_seed {
                    let field = "monte_carlo.draw_seed";
                    check_key(&base, path, &Value::Integer(0), field)?;
                    // A float key takes an integer too; a seed goes to an integer key only.
                    if check_key(&base, path, &Value::Float(0.5), field).is_ok() {
                        return Err(Error::parse(format!(
                            "{field}: {path} takes a float; the per-draw seed needs an integer key such as sensor.seed"
                        )));
                    }
                    if axes.iter().any(|a| &a.path == path) || vary.iter().any(|(p, _)| p == path) {
                        return Err(Error::parse(format!(
                            "{field}: {path} is also a grid axis or a Monte Carlo parameter"
                        )));
                    }
                }
                if vary.is_empty() && mc.draw_seed.is_none() {
                    return Err(Error::parse(
                        "monte_carlo.vary: name at least one parameter (or give monte_carlo.draw_seed)",
                    ));
                }
                (
                    vary,
                    usize::try_from(mc.draws).unwrap_or(usize::MAX),
                    mc.draw_seed.clone(),
                )
            }
        };
        let grid_points = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()));
        let total = grid_points.and_then(|g| g.checked_mul(draws));
        match total {
            Some(n) if n <= MAX_CASES => {}
            _ => {
                return Err(Error::out_of_range(
                    "sweep cases (grid points x draws)",
                    format!("<= {MAX_CASES}"),
                    grid_size * draws as f64,
                ))
            }
        }
        Ok(Sweep {
            base,
            controllers,
            metrics,
            axes,
            vary,
            draw_seed,
            draws,
            seed: file.seed,
            engine: Engine::default(),
        })
    }

    /// The swept keys, in column order: grid axes, then Monte Carlo parameters, then the
    /// per-draw seed's key.
    pub fn swept_keys(&self) -> Vec<&str> {
        self.axes
            .iter()
            .map(|a| a.path.as_str())
            .chain(self.vary.iter().map(|(p, _)| p.as_str()))
            .chain(self.draw_seed.as_deref())
            .collect()
    }

    /// Number of cases (grid points x draws).
    pub fn case_count(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product::<usize>() * self.draws
    }

    /// Expands the cases: grid points in row-major order (first axis slowest), each with
    /// `draws` draws; draw d of every grid point is the same (common random numbers). The same
    /// as [`Sweep::case`] for every index, all in memory: [`Sweep::stream`] makes them as it
    /// needs them instead.
    pub fn cases(&self) -> Vec<Case> {
        (0..self.case_count()).map(|i| self.case(i)).collect()
    }

    /// Case `index` (< [`Sweep::case_count`]), computed on its own: grid point `index / draws`
    /// (row-major, first axis slowest) and draw `index % draws`, whose values are the SplitMix64
    /// outputs the draws before it leave off at ([`SplitMix64::skip`]), and whose seed (with
    /// `draw_seed`) is the d-th of [`draw_seeds`].
    pub fn case(&self, index: usize) -> Case {
        let draws = self.draws.max(1);
        let (g, d) = (index / draws, index % draws);
        let mut overrides = Vec::with_capacity(self.axes.len() + self.vary.len() + 1);
        let mut rest = g;
        let mut grid = vec![None; self.axes.len()];
        for (i, axis) in self.axes.iter().enumerate().rev() {
            let n = axis.values.len();
            grid[i] = Some(Override {
                path: axis.path.clone(),
                value: axis.values[rest % n].clone(),
            });
            rest /= n;
        }
        overrides.extend(grid.into_iter().flatten());
        let per_draw: u64 = self.vary.iter().map(|(_, x)| x.outputs_per_draw()).sum();
        let mut rng = SplitMix64::new(self.seed);
        rng.skip(per_draw.wrapping_mul(d as u64));
        overrides.extend(self.vary.iter().map(|(path, dist)| Override {
            path: path.clone(),
            value: Value::Float(dist.sample(&mut rng)),
        }));
        if let Some(path) = &self.draw_seed {
            overrides.push(Override {
                path: path.clone(),
                value: Value::Integer(draw_seed(self.seed, d)),
            });
        }
        Case { index, overrides }
    }

    /// The value of every swept key in `case`, in [`Sweep::swept_keys`] order.
    pub fn case_values<'c>(&self, case: &'c Case) -> Vec<&'c Value> {
        case.overrides.iter().map(|o| &o.value).collect()
    }
}

/// How many cases have rows in `rows`, as [`Sweep::run`] returns them (in case order, a row per
/// controller for a case that ran, none for one that never started): after an interruption, the
/// cases that finished.
pub fn finished_cases(rows: &[Row]) -> usize {
    let mut n = 0;
    let mut last = None;
    for r in rows {
        if last != Some(r.case) {
            n += 1;
            last = Some(r.case);
        }
    }
    n
}

/// Offset of the per-draw seeds' stream from the draws' own (both SplitMix64): "5EED".
const DRAW_SEED_STREAM: u64 = 0x5EED;

/// The seeds of `draws` draws for a sweep seeded with `seed`: draw d's is the (d + 1)-th output
/// of SplitMix64 seeded with `seed + 0x5EED` (wrapping), shifted right by one bit so that it is
/// a TOML integer (0 ..= 2^63 - 1). A stream of its own, so adding `draw_seed` to a sweep
/// leaves its other draws as they were.
pub fn draw_seeds(seed: u64, draws: usize) -> Vec<i64> {
    (0..draws).map(|d| draw_seed(seed, d)).collect()
}

/// Draw `d`'s seed of [`draw_seeds`], on its own.
pub fn draw_seed(seed: u64, d: usize) -> i64 {
    let mut rng = SplitMix64::new(seed.wrapping_add(DRAW_SEED_STREAM));
    rng.skip(d as u64);
    i64::try_from(rng.next_u64() >> 1).unwrap_or(i64::MAX)
}

fn axis_values(field: &str, spec: &AxisFile) -> Result<Vec<Value>> {
    let given = [
        spec.values.is_some(),
        spec.linspace.is_some(),
        spec.logspace.is_some(),
    ];
    if given.iter().filter(|g| **g).count() != 1 {
        return Err(Error::parse(format!(
            "{field}: give exactly one of values = [...], linspace = [start, stop], logspace = [start, stop]"
        )));
    }
    if let Some(values) = &spec.values {
        if spec.num.is_some() {
            return Err(Error::parse(format!(
                "{field}: num goes with linspace or logspace, not values"
            )));
        }
        if values.is_empty() {
            return Err(Error::parse(format!("{field}: values must not be empty")));
        }
        return Ok(values.clone());
    }
    let num = spec
        .num
        .ok_or_else(|| Error::parse(format!("{field}: linspace and logspace need num = N")))?;
    if num == 0 {
        return Err(Error::out_of_range(format!("{field}.num"), ">= 1", 0.0));
    }
    let num = usize::try_from(num)
        .unwrap_or(usize::MAX)
        .min(MAX_CASES + 1);
    let [a, b] = spec
        .linspace
        .or(spec.logspace)
        .expect("one of them is given");
    for x in [a, b] {
        if !x.is_finite() {
            return Err(Error::out_of_range(format!("{field} ends"), "finite", x));
        }
    }
    let log = spec.logspace.is_some();
    if log && !(a > 0.0 && b > 0.0) {
        return Err(Error::out_of_range(
            format!("{field}.logspace ends"),
            "> 0",
            a.min(b),
        ));
    }
    let at = |i: usize| {
        let f = if num == 1 {
            0.0
        } else {
            i as f64 / (num - 1) as f64
        };
        if log {
            10f64.powf(a.log10() + f * (b.log10() - a.log10()))
        } else if (b - a).is_finite() {
            a + f * (b - a)
        } else {
            a * (1.0 - f) + b * f
        }
    };
    // The ends exactly as written (no rounding at 10^log10).
    Ok((0..num)
        .map(|i| {
            Value::Float(if i + 1 == num && num > 1 {
                b
            } else if i == 0 {
                a
            } else {
                at(i)
            })
        })
        .collect())
}

fn distribution(field: &str, spec: &DistributionFile) -> Result<Distribution> {
    let d = match (spec.uniform, spec.normal, spec.log_uniform) {
        (Some([lo, hi]), None, None) => Distribution::Uniform(lo, hi),
        (None, Some([mean, sd]), None) => Distribution::Normal(mean, sd),
        (None, None, Some([lo, hi])) => Distribution::LogUniform(lo, hi),
        _ => {
            return Err(Error::parse(format!(
                "{field}: give exactly one of uniform = [lo, hi], normal = [mean, sd], log_uniform = [lo, hi]"
            )))
        }
    };
    let (a, b) = match d {
        Distribution::Uniform(a, b)
        | Distribution::Normal(a, b)
        | Distribution::LogUniform(a, b) => (a, b),
    };
    if !(a.is_finite() && b.is_finite()) {
        return Err(Error::out_of_range(
            field.to_string(),
            "finite",
            if a.is_finite() { b } else { a },
        ));
    }
    match d {
        Distribution::Uniform(lo, hi) if !(lo <= hi) => Err(Error::out_of_range(
            format!("{field} upper end"),
            format!(">= lower end {}", Num(lo)),
            hi,
        )),
        Distribution::Normal(_, sd) if !(sd >= 0.0) => Err(Error::out_of_range(
            format!("{field} standard deviation"),
            ">= 0",
            sd,
        )),
        // A draw is mean + sd z with |z| <= MAX_STANDARD_NORMAL: it must stay finite.
        Distribution::Normal(mean, sd) if sd > (f64::MAX - mean.abs()) / MAX_STANDARD_NORMAL => {
            Err(Error::out_of_range(
                format!("{field} standard deviation"),
                format!(
                    "<= (1.8e308 - |mean|) / {MAX_STANDARD_NORMAL} = {} (a draw is mean + sd z with |z| <= {MAX_STANDARD_NORMAL}, and must be finite)",
                    Num((f64::MAX - mean.abs()) / MAX_STANDARD_NORMAL)
                ),
                sd,
            ))
        }
        Distribution::LogUniform(lo, hi) if !(lo > 0.0 && lo <= hi) => Err(Error::out_of_range(
            format!("{field} ends"),
            "0 < lo <= hi",
            if lo > 0.0 { hi } else { lo },
        )),
        d => Ok(d),
    }
}

/// The largest |z| of [`SplitMix64::next_standard_normal`]: Box-Muller's radius
/// sqrt(-2 ln u1) with u1 >= 2^-53 is at most sqrt(106 ln 2) = 8.57.
pub const MAX_STANDARD_NORMAL: f64 = 8.6;

/// The most worker threads a sweep runs on (`--jobs`, Python's `jobs`).
pub const MAX_JOBS: i64 = 1024;

/// A number of worker threads as asked for: 0 for one per core (as [`Sweep::run`] takes it),
/// otherwise 1 to [`MAX_JOBS`]. The one check of the command line's `--jobs` and Python's `jobs`.
pub fn check_jobs(jobs: i64) -> Result<usize> {
    match usize::try_from(jobs) {
        Ok(n) if jobs <= MAX_JOBS => Ok(n),
        _ => Err(Error::out_of_range(
            "jobs",
            format!("0 (one per core) or 1 to {MAX_JOBS}"),
            jobs as f64,
        )),
    }
}

/// The worker threads a run of `cases` cases on `jobs` threads (0: one per core) starts: never
/// more than the blocks of [`BLOCK_CASES`] cases it has (a block runs on one thread, so more
/// would only wait), and at least one. What a sweep's summary reports.
pub fn worker_threads(jobs: usize, cases: usize) -> usize {
    let asked = match jobs {
        0 => std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get),
        n => n,
    };
    asked.min(cases.div_ceil(BLOCK_CASES)).max(1)
}

/// Refuses an edit of a key the sweep file varies (or of a table holding one, or of a key
/// inside one): every case sets the key again, so the edit would be silently lost.
fn check_edits_not_swept(file: &SweepFile, edits: &[Edit]) -> Result<()> {
    let grid = file.grid.iter().flat_map(|g| g.keys().map(String::as_str));
    let monte_carlo = file.monte_carlo.iter().flat_map(|m| {
        m.vary
            .keys()
            .map(String::as_str)
            .chain(m.draw_seed.as_deref())
    });
    let swept: Vec<&str> = grid.chain(monte_carlo).collect();
    let within = |inner: &str, outer: &str| {
        inner
            .strip_prefix(outer)
            .is_some_and(|rest| rest.starts_with('.'))
    };
    for edit in edits {
        let path = edit.path();
        if let Some(key) = swept
            .iter()
            .find(|k| **k == path || within(k, path) || within(path, k))
        {
            return Err(Error::parse(format!(
                "override {path}: the sweep varies {key}, which every case sets; an override of it would be ignored (remove the override, or the key from the sweep)"
            )));
        }
    }
    Ok(())
}

/// Checks that `path` is a scenario key that takes `value`'s type: an unknown or mistyped key
/// is an error of the sweep file, not of every case.
fn check_key(base: &Scenario, path: &str, value: &Value, field: &str) -> Result<()> {
    match base.with_overrides(&[Override {
        path: path.to_string(),
        value: value.clone(),
    }]) {
        Err(Error::Parse { message, .. }) => Err(Error::parse(format!("{field}: {message}"))),
        _ => Ok(()),
    }
}

/// True when `text` is a sweep file rather than a scenario: TOML with a top-level `base` key,
/// which no scenario has (`amfc check` of a sweep file checks it as a sweep).
pub fn is_sweep_file(text: &str) -> bool {
    crate::scenario::parse_table(text).is_ok_and(|t| t.contains_key("base"))
}

/// Reads the base scenario a sweep file names, relative to the sweep file's directory `dir`:
/// its text, its file stem (the scenario's name when it has no `name`) and its directory (which
/// its table files are relative to). The one reader of bases, for the command line and Python
/// alike.
pub fn read_base(
    dir: &std::path::Path,
    base: &str,
) -> Result<(String, String, Option<std::path::PathBuf>)> {
    let path = dir.join(base);
    let text = crate::files::read_text(&path, "scenario").map_err(|e| match e {
        Error::Parse { message, .. } => {
            let why = message
                .strip_prefix("cannot read scenario: ")
                .unwrap_or(&message);
            Error::parse(format!(
                "base: cannot read scenario {}: {why}",
                path.display()
            ))
        }
        other => other,
    })?;
    let stem = path
        .file_stem()
        .map_or_else(|| "scenario".into(), |s| s.to_string_lossy().into_owned());
    Ok((text, stem, path.parent().map(std::path::Path::to_path_buf)))
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // grid values are compared exactly as written
mod tests {
    use super::*;

    const BASE: &str = include_str!("../../../scenarios/fig4a.toml");

    fn sweep(text: &str) -> Result<Sweep> {
        Sweep::parse(text, |_| Ok((BASE.to_string(), "fig4a".to_string())), &[])
    }

    fn floats(case: &Case) -> Vec<f64> {
        case.overrides
            .iter()
            .map(|o| {
                o.value
                    .as_float()
                    .or(o.value.as_integer().map(|i| i as f64))
                    .unwrap()
            })
            .collect()
    }

    #[test]
    fn splitmix64_matches_its_reference_output() {
        // Reference values of SplitMix64 seeded with 1234567 (from the published C code).
        let mut r = SplitMix64::new(1234567);
        let expect = [
            6457827717110365317u64,
            3203168211198807973,
            9817491932198370423,
        ];
        for e in expect {
            assert_eq!(r.next_u64(), e);
        }
        let mut r = SplitMix64::new(7);
        let n = 200_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..n {
            let z = r.next_standard_normal();
            sum += z;
            sum2 += z * z;
        }
        assert!((sum / n as f64).abs() < 0.01);
        assert!((sum2 / n as f64 - 1.0).abs() < 0.01);
    }

    /// Issue 27, item 6: never more threads than blocks of cases (so never more than cases).
    #[test]
    fn worker_threads_are_at_most_the_blocks_of_cases() {
        assert_eq!(worker_threads(1024, 1), 1);
        assert_eq!(worker_threads(8, 117), 2);
        assert_eq!(worker_threads(4, 100_000), 4);
        assert_eq!(worker_threads(3, 0), 1);
        assert!(worker_threads(0, 1) == 1 && worker_threads(0, 1 << 20) >= 1);
    }

    #[test]
    fn jobs_are_zero_for_every_core_or_1_to_1024() {
        assert_eq!(check_jobs(0).unwrap(), 0);
        assert_eq!(check_jobs(1).unwrap(), 1);
        assert_eq!(check_jobs(1024).unwrap(), 1024);
        for bad in [-1, 1025, i64::MAX] {
            assert_eq!(
                check_jobs(bad).unwrap_err().to_string(),
                format!(
                    "jobs must be 0 (one per core) or 1 to 1024 (got {})",
                    crate::Num(bad as f64)
                )
            );
        }
    }

    #[test]
    fn a_negative_seed_is_refused_with_the_range_toml_can_give() {
        let err = sweep(
            "base = \"fig4a.toml\"\nseed = -3\n[grid]\n\"load.coefficient\" = { values = [0.0] }\n",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            err,
            "seed: must be an integer in 0 ..= 9223372036854775807 (TOML integers are 64-bit signed) (got -3)"
        );
    }

    /// Issue 27, item 6: a uniform (or a linspace) between ends of opposite sign near f64's
    /// limits draws finite values (their difference overflowed: inf and NaN draws); a normal
    /// whose draws could overflow is refused at load with its bound.
    #[test]
    fn draws_between_ends_near_f64s_limits_are_finite() {
        let sw = sweep(
            "base = \"fig4a.toml\"\n[monte_carlo]\ndraws = 200\n[monte_carlo.vary]\n\"amfc.theta\" = { uniform = [-1.7e308, 1.7e308] }\n[grid]\n\"load.coefficient\" = { linspace = [-1.7e308, 1.7e308], num = 5 }\n",
        )
        .unwrap();
        let values: Vec<f64> = sw.cases().iter().flat_map(floats).collect();
        assert_eq!(values.len(), 2000);
        assert!(values.iter().all(|x| x.is_finite()), "{values:?}");
        assert!(values.iter().any(|x| *x > 1e307) && values.iter().any(|x| *x < -1e307));
        assert_eq!(sw.axes[0].values[2].as_float(), Some(0.0));
        let err = sweep(
            "base = \"fig4a.toml\"\n[monte_carlo]\ndraws = 2\n[monte_carlo.vary]\n\"amfc.theta\" = { normal = [1.0, 1e308] }\n",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            err,
            "monte_carlo.vary.amfc.theta standard deviation must be <= (1.8e308 - |mean|) / 8.6 = 2.090340854491065e307 (a draw is mean + sd z with |z| <= 8.6, and must be finite) (got 1e308)"
        );
        // Box-Muller's largest |z| is within the bound used: u1 = 2^-53, cos = 1.
        let largest = (-2.0 * (2f64.powi(-53)).ln()).sqrt();
        assert!(largest < MAX_STANDARD_NORMAL && largest > 8.5, "{largest}");
    }

    #[test]
    fn a_controller_or_metric_listed_twice_is_an_error_as_in_a_scenario() {
        let with = |lists: &str| {
            sweep(&format!(
                "base = \"fig4a.toml\"\n{lists}\n[grid]\n\"load.coefficient\" = {{ values = [0.0] }}\n"
            ))
        };
        assert_eq!(
            with("controllers = [\"pid\", \"amfc\", \"pid\"]")
                .unwrap_err()
                .to_string(),
            "controllers: \"pid\" is listed twice"
        );
        assert_eq!(
            with("metrics = [\"ise\", \"iae\", \"ise\"]")
                .unwrap_err()
                .to_string(),
            "metrics: \"ise\" is listed twice"
        );
        assert!(with("metrics = [\"ise\", \"iae\"]").is_ok());
    }

    #[test]
    fn an_override_of_a_swept_key_is_refused_not_ignored() {
        let text = r#"
base = "fig4a.toml"
controllers = ["pid"]
[grid]
"load.coefficient" = { values = [0.0, 4.9e6] }
[monte_carlo]
draws = 2
[monte_carlo.vary]
"plant.mass_kg" = { uniform = [50.0, 56.0] }
"#;
        let parse = |edits: &[Edit]| {
            Sweep::parse_edited(
                text,
                |_| Ok((BASE.to_string(), "fig4a".to_string(), None)),
                edits,
            )
        };
        let set = |o: &str| Edit::Set(Override::parse(o).unwrap());
        for (edit, key) in [
            (set("load.coefficient=1e6"), "load.coefficient"),
            (set("plant.mass_kg=60"), "plant.mass_kg"),
            // A table that holds a swept key.
            (Edit::unset("load").unwrap(), "load.coefficient"),
        ] {
            let path = edit.path().to_string();
            assert_eq!(
                parse(&[edit]).unwrap_err().to_string(),
                format!("override {path}: the sweep varies {key}, which every case sets; an override of it would be ignored (remove the override, or the key from the sweep)")
            );
        }
        // Another key of the same table is fine.
        let s = parse(&[set("load.exponent=1.5")]).unwrap();
        assert_eq!(s.base.servo().load.exponent, 1.5);
    }

    #[test]
    fn a_grid_over_the_seed_and_per_draw_seeds_give_the_same_rows_with_any_jobs() {
        let grid = sweep(
            r#"
base = "fig4a.toml"
controllers = ["amfc", "pid"]
[grid]
"sensor.velocity_noise_std_m_per_s" = { values = [1e-5] }
"sensor.seed" = { values = [1, 2, 1] }
"simulation.duration_s" = { values = [0.01] }
"#,
        )
        .unwrap();
        let cases = grid.cases();
        assert_eq!(cases[1].overrides[1].value, Value::Integer(2));
        let never = AtomicBool::new(false);
        let one = grid.run(&cases, 1, &never, &|_, _| {}).unwrap();
        let two = grid.run(&cases, 2, &never, &|_, _| {}).unwrap();
        assert_eq!(one, two);
        // Seeds 1 and 2 differ; seed 1 twice is the same run.
        assert_ne!(one[0].outcome, one[2].outcome);
        assert_eq!(one[0].outcome, one[4].outcome);
        assert!(one.iter().all(|r| r.outcome.is_ok()));

        let text = r#"
base = "fig4a.toml"
controllers = ["amfc"]
seed = 5
[grid]
"sensor.velocity_noise_std_m_per_s" = { values = [1e-5, 2e-5] }
"simulation.duration_s" = { values = [0.01] }
[monte_carlo]
draws = 3
draw_seed = "sensor.seed"
"#;
        let mc = sweep(text).unwrap();
        assert_eq!(
            mc.swept_keys(),
            [
                "sensor.velocity_noise_std_m_per_s",
                "simulation.duration_s",
                "sensor.seed"
            ]
        );
        let cases = mc.cases();
        assert_eq!(cases.len(), 6);
        let seeds: Vec<&Value> = cases.iter().map(|c| &c.overrides[2].value).collect();
        // Draw d's seed is the same at every grid point, and the draws' seeds differ.
        assert_eq!(seeds[..3], seeds[3..]);
        assert!(seeds[0] != seeds[1] && seeds[1] != seeds[2]);
        let expect = draw_seeds(5, 3);
        assert_eq!(seeds[0], &Value::Integer(expect[0]));
        assert!(expect.iter().all(|s| *s >= 0));
        let one = mc.run(&cases, 1, &never, &|_, _| {}).unwrap();
        let two = mc.run(&cases, 2, &never, &|_, _| {}).unwrap();
        assert_eq!(one, two);
        assert_ne!(one[0].outcome, one[1].outcome);
        assert_eq!(sweep(text).unwrap().cases(), cases);
        // The key must take an integer and be swept once.
        let msg = sweep(&text.replace("\"sensor.seed\"", "\"plant.mass_kg\""))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("monte_carlo.draw_seed: plant.mass_kg takes a float"),
            "{msg}"
        );
        let msg = sweep(&text.replace("\"sensor.seed\"", "\"sensor.sead\""))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("unknown field `sead`"), "{msg}");
        let msg = sweep(&text.replace(
            "\"simulation.duration_s\" = { values = [0.01] }",
            "\"sensor.seed\" = { values = [1] }",
        ))
        .unwrap_err()
        .to_string();
        assert!(msg.contains("is also a grid axis"), "{msg}");
        let msg = sweep("base = \"x\"\n[monte_carlo]\ndraws = 3\n")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("or give monte_carlo.draw_seed"), "{msg}");
    }

    #[test]
    fn grid_expands_row_major_with_exact_ends() {
        let s = sweep(
            r#"
base = "fig4a.toml"
[grid]
"load.coefficient" = { linspace = [0.0, 1.2e7], num = 4 }
"amfc.theta" = { values = [100, 1e3] }
"plant.supply_pressure_pa" = { logspace = [1e6, 1e7], num = 2 }
"#,
        )
        .unwrap();
        assert_eq!(
            s.swept_keys(),
            ["load.coefficient", "amfc.theta", "plant.supply_pressure_pa"]
        );
        let cases = s.cases();
        assert_eq!(cases.len(), 16);
        assert_eq!(floats(&cases[0]), [0.0, 100.0, 1e6]);
        assert_eq!(floats(&cases[1]), [0.0, 100.0, 1e7]);
        assert_eq!(floats(&cases[2]), [0.0, 1000.0, 1e6]);
        assert_eq!(floats(&cases[15]), [1.2e7, 1000.0, 1e7]);
        assert_eq!(floats(&cases[4])[0], 4e6);
        assert_eq!(s.controllers, [ControllerKind::Amfc, ControllerKind::Pid]);
    }

    #[test]
    fn monte_carlo_is_deterministic_by_seed_and_within_bounds() {
        let text = r#"
base = "fig4a.toml"
seed = 42
[grid]
"load.coefficient" = { values = [0.0, 4.9e6] }
[monte_carlo]
draws = 50
[monte_carlo.vary]
"plant.mass_kg" = { uniform = [42.72, 64.08] }
"plant.bulk_modulus_pa" = { normal = [3.43e8, 3.43e7] }
"plant.flow_gain" = { log_uniform = [1.296e-9, 1.944e-9] }
"#;
        let a = sweep(text).unwrap().cases();
        let b = sweep(text).unwrap().cases();
        assert_eq!(a, b);
        assert_eq!(a.len(), 100);
        for c in &a {
            let v = floats(c);
            assert!((42.72..=64.08).contains(&v[1]));
            assert!((1.296e-9..=1.944e-9).contains(&v[3]));
        }
        // Common random numbers: draw d is the same at every grid point.
        assert_eq!(floats(&a[3])[1..], floats(&a[53])[1..]);
        let other = sweep(&text.replace("seed = 42", "seed = 43"))
            .unwrap()
            .cases();
        assert_ne!(a, other);
    }

    #[test]
    fn bad_sweep_files_name_the_key() {
        let msg = |t: &str| sweep(t).unwrap_err().to_string();
        assert!(
            msg("base = \"x\"\n[grid]\n\"plant.mas_kg\" = { values = [1.0] }\n")
                .contains("grid.plant.mas_kg: plant.mas_kg: unknown field `mas_kg`")
        );
        assert!(
            msg("base = \"x\"\n[grid]\n\"amfc.theta\" = { linspace = [1.0, 2.0] }\n")
                .contains("need num")
        );
        assert!(
            msg("base = \"x\"\n[grid]\n\"amfc.theta\" = { values = [] }\n")
                .contains("must not be empty")
        );
        assert!(msg("base = \"x\"\nmetrics = [\"nope\"]\n").contains("unknown metric \"nope\""));
        assert!(msg("base = \"x\"\n[monte_carlo]\ndraws = 3\n[monte_carlo.vary]\n\"plant.mass_kg\" = { uniform = [2.0, 1.0] }\n")
            .contains("monte_carlo.vary.plant.mass_kg upper end must be >= lower end 2 (got 1)"));
        assert!(
            msg("base = \"x\"\n[grid]\n\"amfc.theta\" = { values = [1.0] }\n[grid2]\n")
                .contains("unknown field `grid2`")
        );
    }

    #[test]
    fn a_huge_grid_is_refused_before_it_is_built_with_its_real_size() {
        let msg = sweep(
            "base = \"x\"\n[grid]\n\"amfc.theta\" = { linspace = [1.0, 2.0], num = 100000000000 }\n\"plant.mass_kg\" = { linspace = [1.0, 2.0], num = 100000000000 }\n",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            msg,
            "sweep cases (grid points x draws) must be <= 10000000 (got 1e22)"
        );
        let msg = sweep("base = \"x\"\n[grid]\n\"amfc.theta\" = { values = [100.0, \"abc\"] }\n")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("grid.amfc.theta: amfc.theta: invalid type: string \"abc\""),
            "{msg}"
        );
    }

    #[test]
    fn failed_cases_are_rows_with_their_error_and_rows_keep_case_order() {
        let s = sweep(
            r#"
base = "fig4a.toml"
controllers = ["pid"]
[grid]
"plant.mass_kg" = { values = [53.4, -1.0, 60.0] }
"simulation.duration_s" = { values = [0.02] }
"#,
        )
        .unwrap();
        let cases = s.cases();
        let never = AtomicBool::new(false);
        let one = s.run(&cases, 1, &never, &|_, _| {}).unwrap();
        let two = s.run(&cases, 2, &never, &|_, _| {}).unwrap();
        assert_eq!(one, two);
        assert_eq!(one.len(), 3);
        assert!(one[0].outcome.is_ok());
        assert_eq!(
            one[1].outcome.as_ref().unwrap_err(),
            "plant.mass_kg must be finite and > 0 (got -1)"
        );
        assert!(one[2].outcome.is_ok());
        // Cancelled before starting: no rows.
        let stop = AtomicBool::new(true);
        assert!(s.run(&cases, 2, &stop, &|_, _| {}).unwrap().is_empty());
    }

    #[test]
    fn cancelling_mid_run_keeps_whole_finished_blocks_in_order() {
        let s = sweep(
            r#"
base = "fig4a.toml"
controllers = ["amfc", "pid"]
[grid]
"load.coefficient" = { linspace = [0.0, 1.2e7], num = 300 }
"simulation.duration_s" = { values = [0.001] }
"#,
        )
        .unwrap();
        let cases = s.cases();
        for jobs in [1, 2] {
            let cancel = AtomicBool::new(false);
            // Ctrl-C arrives while the first block finishes.
            let rows = s
                .run(&cases, jobs, &cancel, &|done, _| {
                    if done >= 1 {
                        cancel.store(true, Ordering::Relaxed);
                    }
                })
                .unwrap();
            let finished: Vec<usize> = rows.chunks(2).map(|pair| pair[0].case).collect();
            assert_eq!(rows.len() % 2, 0);
            for (pair, case) in rows.chunks(2).zip(&finished) {
                assert_eq!(
                    [pair[0].controller, pair[1].controller],
                    [ControllerKind::Amfc, ControllerKind::Pid]
                );
                assert_eq!(pair[1].case, *case, "a case has all its rows");
            }
            assert!(finished.windows(2).all(|w| w[0] < w[1]), "case order");
            // Each running worker finishes its block of cases; no new one starts.
            assert!(
                !finished.is_empty() && finished.len() <= jobs * BLOCK_CASES,
                "jobs {jobs}: {} cases finished",
                finished.len()
            );
            assert_eq!(finished.len() % BLOCK_CASES, 0, "whole blocks");
            if jobs == 1 {
                assert_eq!(finished, (0..BLOCK_CASES).collect::<Vec<_>>());
            }
        }
    }

    /// The expansion as it was first written: every draw generated in order from one
    /// generator, before any case. [`Sweep::case`] computes each case on its own.
    fn sequential_cases(s: &Sweep) -> Vec<Case> {
        let mut rng = SplitMix64::new(s.seed);
        let draws: Vec<Vec<f64>> = (0..s.draws)
            .map(|_| s.vary.iter().map(|(_, d)| d.sample(&mut rng)).collect())
            .collect();
        let mut seeds_rng = SplitMix64::new(s.seed.wrapping_add(DRAW_SEED_STREAM));
        let seeds: Vec<i64> = (0..s.draws)
            .map(|_| (seeds_rng.next_u64() >> 1) as i64)
            .collect();
        let grid_points: usize = s.axes.iter().map(|a| a.values.len()).product();
        let mut cases = Vec::new();
        for g in 0..grid_points {
            let mut rest = g;
            let mut grid = vec![None; s.axes.len()];
            for (i, axis) in s.axes.iter().enumerate().rev() {
                let n = axis.values.len();
                grid[i] = Some(Override {
                    path: axis.path.clone(),
                    value: axis.values[rest % n].clone(),
                });
                rest /= n;
            }
            for (d, draw) in draws.iter().enumerate() {
                let mut overrides: Vec<Override> = grid.iter().flatten().cloned().collect();
                overrides.extend(s.vary.iter().zip(draw).map(|((path, _), x)| Override {
                    path: path.clone(),
                    value: Value::Float(*x),
                }));
                if let Some(path) = &s.draw_seed {
                    overrides.push(Override {
                        path: path.clone(),
                        value: Value::Integer(seeds[d]),
                    });
                }
                cases.push(Case {
                    index: cases.len(),
                    overrides,
                });
            }
        }
        cases
    }

    #[test]
    fn each_case_on_its_own_is_the_sequential_expansion() {
        for text in [
            r#"
base = "fig4a.toml"
seed = 42
[grid]
"load.coefficient" = { values = [0.0, 4.9e6, 9.8e6] }
[monte_carlo]
draws = 37
draw_seed = "sensor.seed"
[monte_carlo.vary]
"plant.mass_kg" = { uniform = [42.72, 64.08] }
"plant.bulk_modulus_pa" = { normal = [3.43e8, 3.43e7] }
"plant.flow_gain" = { log_uniform = [1.296e-9, 1.944e-9] }
"model.damping_ratio" = { normal = [0.72, 0.01] }
"#,
            r#"
base = "fig4a.toml"
[grid]
"load.coefficient" = { linspace = [0.0, 1.2e7], num = 7 }
"amfc.theta" = { logspace = [10.0, 1e5], num = 5 }
"#,
        ] {
            let s = sweep(text).unwrap();
            assert_eq!(s.cases(), sequential_cases(&s));
        }
    }

    #[test]
    fn the_lanes_give_the_scalar_engines_rows() {
        // A subset of the bundled sweeps (their whole runs are in the release-built test,
        // tests/integration/sweeps.rs), shortened, with a failing case among them.
        let text = r#"
base = "fig4a.toml"
controllers = ["amfc", "hgmfc", "pid", "open_loop"]
seed = 3
[grid]
"load.coefficient" = { linspace = [0.0, 1.2e7], num = 3 }
"amfc.theta" = { logspace = [10.0, 1e5], num = 3 }
"plant.total_volume_m3" = { values = [1.79e-3, 1e-8] }
"simulation.dt_s" = { values = [5e-5, 1e-3] }
"simulation.duration_s" = { values = [0.01] }
[monte_carlo]
draws = 3
[monte_carlo.vary]
"plant.mass_kg" = { uniform = [42.72, 64.08] }
"load.exponent" = { uniform = [1.5, 2.5] }
"#;
        let lanes = sweep(text).unwrap();
        let mut scalar = lanes.clone();
        scalar.engine = Engine::Scalar;
        let cases = lanes.cases();
        let never = AtomicBool::new(false);
        let a = lanes.run(&cases, 2, &never, &|_, _| {}).unwrap();
        let b = scalar.run(&cases, 1, &never, &|_, _| {}).unwrap();
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        assert!(a.iter().any(|r| r.outcome.is_err()) && a.iter().any(|r| r.outcome.is_ok()));
    }

    #[test]
    fn tables_real_loops_and_other_commands_give_the_scalar_engines_rows() {
        // Shapes the lanes cover (load tables, an external force, n != 2) and shapes they
        // leave to the scalar engine (a real loop, a ramp, a sine, a table command) in one
        // sweep: every row is the scalar engine's, whichever engine ran it.
        let text = r#"
base = "fig4a.toml"
controllers = ["amfc", "hgmfc", "pid", "open_loop"]
[grid]
"simulation.duration_s" = { values = [0.01] }
"load.exponent" = { values = [2.0, 1.5] }
"load.external_force" = { values = [
    { times_s = [0.0, 0.002], values_n = [0.0, 0.0] },
    { times_s = [0.0, 0.004, 0.004, 0.01], values_n = [0.0, 0.0, 400.0, 400.0] },
] }
"reference" = { values = [
    { velocity_m_per_s = 0.015 },
    { velocity_m_per_s = 0.01, start_s = 0.002 },
    { kind = "ramp", velocity_m_per_s = 0.015, rate_m_per_s2 = 5.0 },
    { kind = "sine", offset_m_per_s = 0.01, amplitude_m_per_s = 0.002, frequency_hz = 400.0 },
    { kind = "table", times_s = [0.0, 0.01], values_m_per_s = [0.0, 0.015] },
] }
"sensor.delay_s" = { values = [0.0, 5e-5] }
"#;
        let lanes = sweep(text).unwrap();
        let mut scalar = lanes.clone();
        scalar.engine = Engine::Scalar;
        let cases = lanes.cases();
        assert_eq!(cases.len(), 2 * 2 * 5 * 2);
        let never = AtomicBool::new(false);
        let a = lanes.run(&cases, 2, &never, &|_, _| {}).unwrap();
        let b = scalar.run(&cases, 1, &never, &|_, _| {}).unwrap();
        assert_eq!(a.len(), cases.len() * 4);
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        assert!(a.iter().all(|r| r.outcome.is_ok()), "{a:?}");
        // A coefficient table too (its kind replaces the power law's keys).
        let table = r#"
base = "fig4a.toml"
controllers = ["amfc", "pid"]
[grid]
"simulation.duration_s" = { values = [0.01] }
"load" = { values = [
    { kind = "table", times_s = [0.0, 0.005, 0.01], coefficients = [0.0, 4.9e6, 9.8e6] },
    { coefficient = 4.9e6, amplitude = 1e6, frequency_hz = 200.0 },
    { kind = "table", times_s = [0.0, 0.01], coefficients = [2e6, 2e6], exponent = 2.5 },
] }
"#;
        let lanes = sweep(table).unwrap();
        let mut scalar = lanes.clone();
        scalar.engine = Engine::Scalar;
        let cases = lanes.cases();
        let a = lanes.run(&cases, 1, &never, &|_, _| {}).unwrap();
        let b = scalar.run(&cases, 1, &never, &|_, _| {}).unwrap();
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        assert!(a.iter().all(|r| r.outcome.is_ok()), "{a:?}");
    }

    #[test]
    fn a_stream_gives_every_case_once_in_order_and_stops_when_the_sink_does() {
        let s = sweep(
            r#"
base = "fig4a.toml"
controllers = ["pid"]
[grid]
"load.coefficient" = { linspace = [0.0, 1.2e7], num = 200 }
"simulation.duration_s" = { values = [0.0005] }
"#,
        )
        .unwrap();
        let every = std::time::Duration::from_millis(5);
        let mut seen = Vec::new();
        let n = s
            .stream(
                2,
                every,
                |_| false,
                |case, rows| {
                    assert_eq!(rows.len(), 1);
                    assert_eq!(rows[0].case, case.index);
                    seen.push(case.index);
                    std::ops::ControlFlow::Continue(())
                },
            )
            .unwrap();
        assert_eq!(n, 200);
        assert_eq!(seen, (0..200).collect::<Vec<_>>());
        let mut given = 0;
        let n = s
            .stream(
                1,
                every,
                |_| false,
                |_, _| {
                    given += 1;
                    if given == 3 {
                        std::ops::ControlFlow::Break(())
                    } else {
                        std::ops::ControlFlow::Continue(())
                    }
                },
            )
            .unwrap();
        assert_eq!(n, 2);
    }

    #[test]
    fn axes_keep_their_scale_and_cases_run_with_the_sweeps_controllers() {
        let s = sweep(
            r#"
base = "fig4a.toml"
controllers = ["pid"]
[grid]
"amfc.theta" = { values = [100.0] }
"load.coefficient" = { linspace = [0.0, 1.0], num = 2 }
"plant.supply_pressure_pa" = { logspace = [1e6, 1e7], num = 2 }
"#,
        )
        .unwrap();
        let scales: Vec<AxisScale> = s.axes.iter().map(|a| a.scale).collect();
        assert_eq!(
            scales,
            [AxisScale::Values, AxisScale::Linear, AxisScale::Log]
        );
        // fig4a compares the model, the AMFC and the PID; this sweep runs only the PID, so a case
        // whose AMFC design would fail (Z2max below Z2min) is still a PID run.
        assert_eq!(s.base.controllers(), [ControllerKind::Pid]);
        let case = Case {
            index: 0,
            overrides: vec![
                Override {
                    path: "amfc.z2_max".into(),
                    value: Value::Float(0.001),
                },
                Override {
                    path: "simulation.duration_s".into(),
                    value: Value::Float(0.005),
                },
            ],
        };
        assert!(s.run_case(&case)[0].outcome.is_ok());
    }
}
