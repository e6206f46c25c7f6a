//! Scenario files: [`ScenarioFile`] is the serde mirror of the TOML (unknown keys rejected), and
//! [`Scenario`] the validated, typed value the simulation runs. Dotted-path overrides
//! (`plant.mass_kg=60`) are applied to the TOML table before validation, so they are type-checked
//! and validated like the file itself.
//!
//! The CLI and Python read the scenario file ([`crate::files::read_text`]) and call
//! [`Scenario::parse_in`] with the file's directory, from which core reads the table files a
//! scenario names (through the same capped reader), then format an error with
//! [`describe_error`], so both print the same message. Every key, its unit, default and bound is
//! listed in `docs/scenario.md`.

//!
//! | module | what |
//! |---|---|
//! | `file.rs` | [`ScenarioFile`]: the serde mirror of the TOML, every key with its default |
//! | `validate.rs` | the one validation, [`ScenarioFile`] -> [`Scenario`] |
//! | `overrides.rs` | [`Override`] (`plant.mass_kg=60`), [`Edit`] (a set or an unset), TOML parsing with line and column, [`describe_error`] |
//! | this module | [`Scenario`]: getters, setters, the controllers it builds and its runs |

mod file;
mod overrides;
mod toml_text;
mod validate;

use std::path::Path;
use std::str::FromStr;

use crate::control::{
    Amfc, AmfcController, AmfcLaw, AnyController, ConstantCurrent, ContinuousController, Pid,
    PidController, PidGains,
};
use crate::design::{AmfcDesign, AmfcSettings};
use crate::error::{Error, Result};
use crate::linearize::{linearize, Linearization};
use crate::metrics::{Metrics, MetricsObserver};
use crate::model::ReferenceModel;
use crate::observe::Observer;
use crate::plant::{
    Plant, Servo, ServoFamily, ServoPlant, ValveModel, ValvedServoPlant, WithPlant,
};
use crate::reference::Reference;
use crate::sampled::{PlantStepper, SampledLoop, SampledRun};
use crate::sensor::{SensorSpec, Sensors};
use crate::sim::{simulate_model, SampledController, Sampling, Simulation, Timing};

pub use file::{
    AmfcFile, ExternalForceFile, LoadFile, ModelFile, OpenLoopFile, PidFile, PlantFile,
    ReferenceFile, ScenarioFile, SensorFile, SimulationFile, ValveFile,
};
use overrides::apply_edit;
pub use overrides::{describe_error, order_edits, Edit, Override};
pub(crate) use overrides::{parse_table, range_message};
pub use toml::Value;
use validate::TableFiles;
pub use validate::{TableFile, MAX_NAME_CHARS};

/// A controller a scenario can compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// The reference model's own response.
    Model,
    /// The AMFC of eqn 28.
    Amfc,
    /// The HGMFC relay of eqn 27.
    Hgmfc,
    /// The PID of eqn 46.
    Pid,
    /// A constant current.
    OpenLoop,
}

impl ControllerKind {
    /// All kinds, in the order they are listed in messages.
    pub const ALL: [ControllerKind; 5] = [
        ControllerKind::Model,
        ControllerKind::Amfc,
        ControllerKind::Hgmfc,
        ControllerKind::Pid,
        ControllerKind::OpenLoop,
    ];

    /// The name used in scenario files, output names and MCAP topics.
    pub fn name(&self) -> &'static str {
        match self {
            ControllerKind::Model => "model",
            ControllerKind::Amfc => "amfc",
            ControllerKind::Hgmfc => "hgmfc",
            ControllerKind::Pid => "pid",
            ControllerKind::OpenLoop => "open_loop",
        }
    }
}

/// Serialises as its name (`"amfc"`).
impl serde::Serialize for ControllerKind {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ControllerKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        ControllerKind::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                Error::parse(format!(
                    "unknown controller {}; expected one of {}",
                    crate::echo::quoted(s),
                    ControllerKind::ALL.map(|k| k.name()).join(", ")
                ))
            })
    }
}

/// A validated scenario: every value typed and checked, ready to run. Closed: its values are
/// read through getters and changed only through validated setters ([`Scenario::with_overrides`],
/// [`Scenario::with_pid_gains`]), so a changed scenario is always a valid one and its TOML
/// ([`Scenario::to_toml`]) always says what it is.
#[derive(Debug, Clone)]
pub struct Scenario {
    name: String,
    description: Option<String>,
    controllers: Vec<ControllerKind>,
    servo: Servo,
    reference: Reference,
    model: ReferenceModel,
    amfc: AmfcSettings,
    pid: PidGains,
    pid_anti_windup: bool,
    open_loop_current_ma: f64,
    timing: Timing,
    /// The valve (`[valve]`), ideal by default.
    valve: ValveModel,
    /// The sensors (`[sensor]`), ideal by default.
    sensor: SensorSpec,
    record_every: usize,
    /// The design warnings the scenario expects (`amfc.expect_warnings`).
    expected_warnings: Vec<&'static str>,
    /// The scenario's file mirror with every default written out ([`Scenario::to_file`]).
    file: ScenarioFile,
    /// The TOML table the scenario came from, with overrides applied: further overrides apply
    /// to the scenario as written (a key left out keeps meaning "the default").
    table: toml::Table,
    /// The directory table files are read from, and the tables read (reused by overrides).
    tables: TableFiles,
    /// The AMFC design, computed once during validation when an AMFC controller is compared.
    design: Option<AmfcDesign>,
}

/// The paper's scenarios, built into the crate: (name, the text of `scenarios/{name}.toml`), for
/// Fig. 4(a) to 4(c) and Fig. 5. [`Scenario::paper`] parses one; the reproduction runs them all.
pub const PAPER_SCENARIOS: [(&str, &str); 4] = [
    ("fig4a", include_str!("../../../../scenarios/fig4a.toml")),
    ("fig4b", include_str!("../../../../scenarios/fig4b.toml")),
    ("fig4c", include_str!("../../../../scenarios/fig4c.toml")),
    ("fig5", include_str!("../../../../scenarios/fig5.toml")),
];

/// Two scenarios are equal when they have the same value: the same [`Scenario::to_file`], every
/// key at its effective value (a table read from a file equals the same points given inline, a
/// default equals the same value written out). Where the table files were read from, and how
/// the text was laid out, are not compared.
impl PartialEq for Scenario {
    fn eq(&self, other: &Self) -> bool {
        self.file == other.file
    }
}

/// Overrides as edits.
fn sets(overrides: &[Override]) -> Vec<Edit> {
    overrides.iter().cloned().map(Edit::Set).collect()
}

impl Scenario {
    /// Parses and validates a scenario text with no overrides; its name defaults to "scenario".
    pub fn from_toml_str(text: &str) -> Result<Self> {
        Self::parse(text, "scenario", &[])
    }

    /// Parses `text`, applies `overrides` in order, and validates. `default_name` is used when
    /// the file has no `name` key (the CLI passes the file's stem). A table `file` key is read
    /// relative to the current directory: for a scenario read from a file, use
    /// [`Scenario::parse_in`].
    pub fn parse(text: &str, default_name: &str, overrides: &[Override]) -> Result<Self> {
        Self::parse_edited_in(text, default_name, &sets(overrides), None)
    }

    /// [`Scenario::parse`] with removals too: every [`Edit::Unset`] first, then the sets in
    /// order, then one validation.
    pub fn parse_edited(text: &str, default_name: &str, edits: &[Edit]) -> Result<Self> {
        Self::parse_edited_in(text, default_name, edits, None)
    }

    /// [`Scenario::parse`] of a scenario whose table files (`reference.file`, `load.file`,
    /// `load.external_force.file`) are relative to `base_dir` (the scenario file's directory;
    /// None: the current directory). They are read through [`crate::files::read_text`], capped
    /// at 10 MiB, and kept: a later [`Scenario::with_overrides`] that names the same file
    /// reuses the table.
    pub fn parse_in(
        text: &str,
        default_name: &str,
        overrides: &[Override],
        base_dir: Option<&Path>,
    ) -> Result<Self> {
        Self::parse_edited_in(text, default_name, &sets(overrides), base_dir)
    }

    /// [`Scenario::parse_in`] with removals too, as [`Scenario::parse_edited`].
    pub fn parse_edited_in(
        text: &str,
        default_name: &str,
        edits: &[Edit],
        base_dir: Option<&Path>,
    ) -> Result<Self> {
        let table = parse_table(text)?;
        Self::from_table(
            table,
            default_name,
            edits,
            &mut TableFiles::in_dir(base_dir),
        )
    }

    /// One of the paper's scenarios ([`PAPER_SCENARIOS`]) by name: `"fig4a"`, `"fig4b"`,
    /// `"fig4c"` or `"fig5"`, the same as reading `scenarios/{name}.toml`. Another name is an
    /// input error that lists them.
    pub fn paper(name: &str) -> Result<Self> {
        let (_, text) = PAPER_SCENARIOS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| {
                Error::parse(format!(
                    "unknown paper scenario {}; expected one of {}",
                    crate::echo::quoted(name),
                    PAPER_SCENARIOS.map(|(n, _)| n).join(", ")
                ))
            })?;
        Self::parse(text, name, &[])
    }

    /// [`Scenario::parse_edited_in`] of a scenario given as a TOML table rather than text (a
    /// Python dict): the same typing, validation and messages as a file with that table.
    pub fn from_toml_table(
        table: toml::Table,
        default_name: &str,
        edits: &[Edit],
        base_dir: Option<&Path>,
    ) -> Result<Self> {
        Self::from_table(
            table,
            default_name,
            edits,
            &mut TableFiles::in_dir(base_dir),
        )
    }

    /// The same scenario with `overrides` applied, validated again (its table files relative
    /// to the same directory).
    pub fn with_overrides(&self, overrides: &[Override]) -> Result<Self> {
        self.with_edits(&sets(overrides))
    }

    /// The same scenario with `edits` applied (removals first), validated again.
    pub fn with_edits(&self, edits: &[Edit]) -> Result<Self> {
        let mut table = self.table.clone();
        if !table.contains_key("name") {
            table.insert("name".into(), Value::String(self.name.clone()));
        }
        Self::from_table(table, &self.name, edits, &mut self.tables.clone())
    }

    /// The directory the scenario's table files are read from (None: the current directory).
    pub fn base_dir(&self) -> Option<&Path> {
        self.tables.base_dir.as_deref()
    }

    /// The table files the scenario read, with their points: what a copy sent elsewhere (a
    /// pickle, a Dask worker) carries with its [`Scenario::source_toml`] and
    /// [`Scenario::base_dir`], so that [`Scenario::parse_with_tables`] rebuilds it without the
    /// files (gone, elsewhere, or changed since).
    pub fn table_files(&self) -> Vec<TableFile> {
        self.tables.tables()
    }

    /// [`Scenario::parse_in`] of `text` (no overrides) with `tables` read before
    /// ([`Scenario::table_files`]): a table `file` key naming one of them (the same key, and the
    /// same path relative to `base_dir`) takes its points, and the file is not read; any other
    /// table file is read as usual. Later overrides reuse them the same way.
    pub fn parse_with_tables(
        text: &str,
        default_name: &str,
        base_dir: Option<&Path>,
        tables: &[TableFile],
    ) -> Result<Self> {
        let table = parse_table(text)?;
        Self::from_table(
            table,
            default_name,
            &[],
            &mut TableFiles::with_tables(base_dir, tables)?,
        )
    }

    fn from_table(
        mut table: toml::Table,
        default_name: &str,
        edits: &[Edit],
        tables: &mut TableFiles,
    ) -> Result<Self> {
        for edit in order_edits(edits) {
            apply_edit(&mut table, edit)?;
        }
        let file: ScenarioFile = serde_path_to_error::deserialize(Value::Table(table.clone()))
            .map_err(|e| {
                // The path and a key serde names (`unknown field `...``) are the user's text:
                // at most 200 characters of each.
                let path = crate::echo::clip(&e.path().to_string()).into_owned();
                let inner = overrides::range_message(e.into_inner().message());
                let inner = crate::echo::clip_backticked(&inner);
                if path.is_empty() || path == "." {
                    Error::parse(inner)
                } else {
                    Error::parse(format!("{path}: {inner}"))
                }
            })?;
        let mut scenario = Self::validate_with(file, default_name, tables)?;
        scenario.table = table;
        Ok(scenario)
    }

    /// The scenario as TOML text, every key at its effective value (defaults written out, a
    /// table file's points written inline); parsing it gives the same scenario, wherever it is.
    pub fn to_toml(&self) -> String {
        toml_text::to_toml_text(&self.to_table())
    }

    /// [`Scenario::to_file`] as a TOML table: what [`Scenario::to_toml`] writes, every key at its
    /// effective value, for a face that hands out the structure rather than text (Python's
    /// `Scenario.to_dict`); [`Scenario::from_toml_table`] of it gives an equal scenario.
    pub fn to_table(&self) -> toml::Table {
        toml::Table::try_from(&self.file).unwrap_or_default()
    }

    /// The scenario as it was written, with the overrides applied so far (and its name): the
    /// text from which [`Scenario::with_overrides`] gives the same results as on this scenario
    /// (a key left out still means its default). What a copy sent elsewhere (a pickle, a Dask
    /// worker) is rebuilt from, with [`Scenario::base_dir`] for its table files.
    pub fn source_toml(&self) -> String {
        let mut table = self.table.clone();
        if !table.contains_key("name") {
            table.insert("name".into(), Value::String(self.name.clone()));
        }
        toml_text::to_toml_text(&table)
    }

    /// The scenario's file mirror with every default written out: the name, the controllers,
    /// Q (when P is not given), the step's start, every table's defaults, the points of a table
    /// read from a file (`times_s` and its values instead of `file`), and for a real loop
    /// the `[valve]` and `[sensor]` tables with every key. Keys whose absence has a meaning of
    /// its own stay absent: `amfc.xi_b` (derived from eqn 26), `amfc.z1` (w_p / w_m),
    /// `simulation.controller_period_s` (dt), `description`, and both tables of an ideal loop
    /// (absent is the paper's ideal valve and sensors, so its TOML is as it was before them).
    pub fn to_file(&self) -> ScenarioFile {
        self.file.clone()
    }

    /// Every scalar key of [`Scenario::to_file`] with its value, dotted as in a file
    /// (`plant.mass_kg`, `amfc.theta`, `reference.kind`, ...), in file order; arrays (the
    /// controllers, `amfc.p`) are left out.
    pub fn scalar_values(&self) -> Vec<(String, Value)> {
        fn walk(prefix: &str, table: &toml::Table, out: &mut Vec<(String, Value)>) {
            for (key, value) in table {
                let path = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                match value {
                    Value::Table(t) => walk(&path, t, out),
                    Value::Array(_) => {}
                    other => out.push((path, other.clone())),
                }
            }
        }
        let mut out = Vec::new();
        if let Ok(Value::Table(t)) = Value::try_from(&self.file) {
            walk("", &t, &mut out);
        }
        out
    }

    /// Name (from `name`, else the default given to [`Scenario::parse`]).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Free text.
    pub fn description(&self) -> Option<&str> {
        self.description.as_deref()
    }

    /// Controllers to compare, in order.
    pub fn controllers(&self) -> &[ControllerKind] {
        &self.controllers
    }

    /// Plant and load.
    pub fn servo(&self) -> &Servo {
        &self.servo
    }

    /// r(t).
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The reference model.
    pub fn model(&self) -> &ReferenceModel {
        &self.model
    }

    /// The AMFC design settings (`[amfc]`).
    pub fn amfc_settings(&self) -> &AmfcSettings {
        &self.amfc
    }

    /// The PID gains (`[pid]`).
    pub fn pid_gains(&self) -> PidGains {
        self.pid
    }

    /// PID anti-windup by clamping (`pid.anti_windup`).
    pub fn pid_anti_windup(&self) -> bool {
        self.pid_anti_windup
    }

    /// The open loop's current (mA, `open_loop.current_ma`).
    pub fn open_loop_current_ma(&self) -> f64 {
        self.open_loop_current_ma
    }

    /// Time grid and sampling.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// Decimation of recorded output (>= 1).
    pub fn record_every(&self) -> usize {
        self.record_every
    }

    /// The valve (`[valve]`).
    pub fn valve(&self) -> &ValveModel {
        &self.valve
    }

    /// The sensors (`[sensor]`).
    pub fn sensor(&self) -> &SensorSpec {
        &self.sensor
    }

    /// True for the paper's ideal loop: an ideal valve and ideal sensors. Its controllers run
    /// in continuous form ([`Scenario::simulate`]) and its outputs have the columns of
    /// [`crate::observe::Sample::COLUMNS`]; otherwise the loop is sampled through the sensors
    /// and the outputs add [`crate::observe::Sample::SENSOR_COLUMNS`].
    pub fn is_ideal_loop(&self) -> bool {
        self.valve.is_ideal() && self.sensor.is_ideal()
    }

    /// The sensor layer of one run of this scenario, at its controller period.
    pub fn sensors(&self) -> Result<Sensors> {
        Sensors::new(self.sensor, self.timing.controller_period_s())
    }

    /// The same scenario with the PID gains `gains`, validated (as `--set pid.kp=...` would be).
    pub fn with_pid_gains(&self, gains: PidGains) -> Result<Self> {
        let set = |key: &str, x: f64| Override {
            path: key.into(),
            value: Value::Float(x),
        };
        self.with_overrides(&[
            set("pid.kp", gains.kp),
            set("pid.ki", gains.ki),
            set("pid.kd", gains.kd),
        ])
    }

    /// The scenario's plausibility warnings: values that are valid but probably not meant (a
    /// command beyond what the servo can drive, a plant value far outside its typical range, a
    /// frequency beyond a sampling's Nyquist limit); see [`crate::plausibility`]. The CLI
    /// prints them on stderr and Python issues them as `amfc.ScenarioWarning`.
    pub fn warnings(&self) -> Vec<crate::plausibility::Warning> {
        crate::plausibility::scenario_warnings(self)
    }

    /// The ids of the design warnings the scenario expects (`amfc.expect_warnings`,
    /// [`crate::design::DESIGN_WARNING_IDS`]): said as a note, not warned about.
    pub fn expected_warnings(&self) -> &[&'static str] {
        &self.expected_warnings
    }

    /// The AMFC design report for this scenario (docs/model.md §3, §8).
    pub fn design(&self) -> Result<AmfcDesign> {
        match &self.design {
            Some(d) => Ok(d.clone()),
            None => self.compute_design(),
        }
    }

    fn compute_design(&self) -> Result<AmfcDesign> {
        AmfcDesign::compute(
            &self.servo,
            &self.model,
            &self.amfc,
            &self.reference,
            self.timing.dt_s,
            self.timing.duration_s,
            self.timing.controller_period_s(),
        )
    }

    /// Linearises the scenario's plant at velocity `v_m_per_s` (eqns 5-7).
    pub fn linearize(&self, v_m_per_s: f64) -> Result<Linearization> {
        linearize(&self.servo, v_m_per_s)
    }

    /// The paper's servo of this scenario as the simulation's plant.
    pub fn plant(&self) -> ServoPlant {
        ServoPlant::new(&self.servo)
    }

    /// The AMFC (`AmfcLaw::Linear`) or HGMFC (`AmfcLaw::Relay`) in continuous form: the design's
    /// gains with the scenario's reference model.
    pub fn amfc(&self, law: AmfcLaw) -> Result<Amfc> {
        Ok(Amfc::new(self.design()?.gains()?, law, self.model))
    }

    /// The PID law (its gains, the valve limit and anti-windup).
    pub fn pid(&self) -> Result<Pid> {
        self.pid_with(self.pid)
    }

    /// The scenario's PID law with the gains `gains` instead of its own (validated).
    pub fn pid_with(&self, gains: PidGains) -> Result<Pid> {
        Ok(Pid::new(gains, self.servo.params.current_limit_ma)?
            .with_anti_windup(self.pid_anti_windup))
    }

    /// The open loop's constant current.
    pub fn constant_current(&self) -> Result<ConstantCurrent> {
        Ok(ConstantCurrent::new(
            self.open_loop_current_ma,
            self.servo.params.current_limit_ma,
        )?)
    }

    /// The discrete controller of `kind` at the scenario's controller period, from its initial
    /// state (None for the model): what runs on a target, in a user's loop, in an FMU.
    pub fn controller(&self, kind: ControllerKind) -> Result<Option<AnyController>> {
        Ok(match kind {
            ControllerKind::Model => None,
            ControllerKind::Amfc => Some(AnyController::Amfc(AmfcController::new(
                self.amfc(AmfcLaw::Linear)?,
                self.timing.period()?,
            ))),
            ControllerKind::Hgmfc => Some(AnyController::Amfc(AmfcController::new(
                self.amfc(AmfcLaw::Relay)?,
                self.timing.period()?,
            ))),
            ControllerKind::Pid => Some(AnyController::Pid(PidController::new(
                self.pid()?,
                self.timing.controller_period_s(),
            )?)),
            ControllerKind::OpenLoop => Some(AnyController::Constant(self.constant_current()?)),
        })
    }

    /// Simulates one built-in controller, giving every sample to `observer`, and returns its
    /// metrics. In the paper's ideal loop ([`Scenario::is_ideal_loop`]) the controller's
    /// states are integrated with the plant (its continuous form); in a real loop the discrete
    /// controller of [`Scenario::controller`] is sampled once per controller period through
    /// the scenario's sensors, on the plant with its valve ([`Scenario::simulate_with`]).
    /// Errors from a failed run carry the time; the observer has then seen a partial run.
    pub fn simulate<O: Observer>(
        &self,
        kind: ControllerKind,
        observer: &mut O,
    ) -> Result<RunResult> {
        let mut both = (MetricsObserver::new(), observer);
        match kind {
            ControllerKind::Model => {
                simulate_model(&self.model, &self.reference, &self.timing, &mut both)?;
            }
            kind if !self.is_ideal_loop() => {
                let mut controller = self
                    .controller(kind)?
                    .ok_or_else(|| Error::Observer(format!("{kind} has no discrete controller")))?;
                self.run_sampled_loop(&mut controller, &mut both)?;
            }
            ControllerKind::Amfc => self.run_continuous(self.amfc(AmfcLaw::Linear)?, &mut both)?,
            ControllerKind::Hgmfc => self.run_continuous(self.amfc(AmfcLaw::Relay)?, &mut both)?,
            ControllerKind::Pid => self.run_continuous(self.pid()?, &mut both)?,
            ControllerKind::OpenLoop => self.run_continuous(self.constant_current()?, &mut both)?,
        }
        Ok(RunResult {
            controller: kind,
            metrics: finished_metrics(&both.0)?,
        })
    }

    /// Simulates a controller in continuous form (a built-in one with other gains, say
    /// [`Scenario::pid_with`], or a caller's own) in this scenario's loop; returns its metrics.
    pub fn simulate_continuous<C: ContinuousController + Clone, O: Observer>(
        &self,
        controller: C,
        observer: &mut O,
    ) -> Result<Metrics> {
        let mut both = (MetricsObserver::new(), observer);
        self.run_continuous(controller, &mut both)?;
        finished_metrics(&both.0)
    }

    fn run_continuous<C: ContinuousController + Clone, O: Observer>(
        &self,
        controller: C,
        observer: &mut O,
    ) -> Result<()> {
        let plant = self.plant();
        Simulation::new(&plant, self.model, &self.reference, controller, self.timing)
            .with_current_limit_ma(self.servo.params.current_limit_ma)
            .run(observer)?;
        Ok(())
    }

    /// Simulates a discrete controller of the caller's (a user's own, or a built-in one from
    /// [`Scenario::controller`]) on the scenario's plant with its valve, sampled once per
    /// controller period through the scenario's sensors, its output limited to the valve's
    /// range; returns the run's metrics (of the true velocity).
    pub fn simulate_with<C: SampledController, O: Observer>(
        &self,
        controller: &mut C,
        observer: &mut O,
    ) -> Result<crate::metrics::Metrics> {
        let mut both = (MetricsObserver::new(), observer);
        self.run_sampled_loop(controller, &mut both)?;
        finished_metrics(&both.0)
    }

    /// The sampled loop: the plant of the scenario's valve, the sensors, and `controller`
    /// (borrowed for the run), run by [`SampledRun`].
    fn run_sampled_loop<C: SampledController, O: Observer>(
        &self,
        controller: &mut C,
        observer: &mut O,
    ) -> Result<()> {
        /// The caller's controller, borrowed for the run.
        struct Borrowed<'c, C>(&'c mut C);
        impl<C: SampledController> SampledController for Borrowed<'_, C> {
            #[inline(always)]
            fn sample(&mut self, m: &crate::control::Measurement) -> Result<f64> {
                self.0.sample(m)
            }
        }
        /// The run on the valve's plant.
        struct Run<'s, C, O> {
            scenario: &'s Scenario,
            control: SampledLoop<C>,
            observer: &'s mut O,
        }
        impl<C: SampledController, O: Observer> WithPlant for Run<'_, C, O> {
            type Output = Result<()>;
            fn with<P: ServoFamily>(self, plant: P) -> Result<()> {
                let stepper = self.scenario.stepper(plant);
                SampledRun::new(stepper, self.control).run(&self.scenario.timing, self.observer)?;
                Ok(())
            }
        }
        let control = self.sampled_loop(Borrowed(controller))?;
        self.on_valve_plant(Run {
            scenario: self,
            control,
            observer,
        })
    }

    /// `f` on the plant of the scenario's valve, the valve model matched here, once: the
    /// paper's [`ServoPlant`] for the ideal valve, [`ValvedServoPlant`] with its spool otherwise.
    pub fn on_valve_plant<F: WithPlant>(&self, f: F) -> F::Output {
        match self.valve {
            ValveModel::Ideal => f.with(self.plant()),
            ValveModel::FirstOrder(spool) => f.with(ValvedServoPlant::new(&self.servo, spool)),
            ValveModel::SecondOrder(spool) => f.with(ValvedServoPlant::new(&self.servo, spool)),
        }
    }

    /// The controller's side of this scenario's sampled loop for `controller`: its sensors, its
    /// valve's current limit, its controller period.
    pub fn sampled_loop<C: SampledController>(&self, controller: C) -> Result<SampledLoop<C>> {
        if self.timing.sampling == Sampling::PerStage {
            return Err(Error::Inconsistent {
                field: "simulation.sampling".into(),
                message: "per_stage sampling needs a controller in continuous form; a sampled controller is held over its period".into(),
            });
        }
        self.timing.validate()?;
        Ok(SampledLoop::new(
            self.sensors()?,
            controller,
            self.servo.params.current_limit_ma,
            &self.timing,
        ))
    }

    /// `plant` on this scenario's grid at rest at t = 0, with its command and reference model.
    pub fn stepper<P: Plant>(&self, plant: P) -> PlantStepper<P> {
        let x0 = plant.initial_state();
        PlantStepper::new(
            plant,
            self.model,
            self.reference.clone(),
            self.timing.dt_s,
            x0,
        )
    }
}

fn finished_metrics(m: &MetricsObserver) -> Result<Metrics> {
    m.metrics()
        .ok_or_else(|| Error::Observer("the run recorded no sample".into()))
}

/// What a run returns besides its samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunResult {
    /// Which controller.
    pub controller: ControllerKind,
    /// Its metrics (docs/model.md §9).
    pub metrics: Metrics,
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use crate::model::ModelMatrices;
    use crate::plant::ServoParams;

    pub(crate) const FIG4A: &str = r#"
name = "fig4a"
controllers = ["model", "amfc", "pid"]
[plant]
piston_area_m2 = 1.52e-3
viscous_damping_n_s_per_m = 88.2
leakage_m5_per_n_s = 2.24e-13
flow_gain = 1.62e-9
current_limit_ma = 15.0
mass_kg = 53.4
supply_pressure_pa = 6.86e6
total_volume_m3 = 1.79e-3
bulk_modulus_pa = 3.43e8
[load]
coefficient = 4.9e6
[reference]
velocity_m_per_s = 0.015
[model]
natural_frequency_rad_per_s = 165.44
damping_ratio = 0.72
[amfc]
xi_b = 1946.1
z1 = 1.1
"#;

    fn err(text: &str, overrides: &[&str]) -> String {
        let o: Vec<Override> = overrides
            .iter()
            .map(|s| Override::parse(s).unwrap())
            .collect();
        describe_error("s.toml", &Scenario::parse(text, "s", &o).unwrap_err())
    }

    #[test]
    fn the_paper_scenarios_are_the_files_and_unknown_names_are_listed() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        for (name, text) in PAPER_SCENARIOS {
            let file = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
            assert_eq!(text, file, "{name}");
            let s = Scenario::paper(name).unwrap();
            assert_eq!(s.name(), name);
            assert!(s == Scenario::parse(&file, name, &[]).unwrap());
        }
        assert_eq!(
            Scenario::paper("fig6").unwrap_err().to_string(),
            "unknown paper scenario \"fig6\"; expected one of fig4a, fig4b, fig4c, fig5"
        );
    }

    #[test]
    fn a_table_round_trips_to_an_equal_scenario_and_is_validated_like_a_file() {
        let s = Scenario::paper("fig4a").unwrap();
        let again = Scenario::from_toml_table(s.to_table(), "x", &[], None).unwrap();
        assert!(again == s);
        assert_eq!(again.to_toml(), s.to_toml());
        // A default written out is the same value; a different value is not.
        let explicit = Scenario::parse(&format!("{FIG4A}theta = 100.0\n"), "s", &[]).unwrap();
        assert!(explicit == Scenario::parse(FIG4A, "s", &[]).unwrap());
        assert!(
            s != s
                .with_overrides(&[Override::parse("plant.mass_kg=60").unwrap()])
                .unwrap()
        );
        let mut table = s.to_table();
        if let Some(Value::Table(plant)) = table.get_mut("plant") {
            plant.insert("mas_kg".into(), Value::Float(1.0));
        }
        let e = Scenario::from_toml_table(table, "x", &[], None).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("plant.mas_kg: unknown field `mas_kg`"),
            "{e}"
        );
        let mut table = s.to_table();
        if let Some(Value::Table(plant)) = table.get_mut("plant") {
            plant.insert("mass_kg".into(), Value::Float(-1.0));
        }
        let e = Scenario::from_toml_table(table, "x", &[], None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "plant.mass_kg must be finite and > 0 (got -1)"
        );
    }

    #[test]
    fn unset_removes_keys_before_every_set_so_a_scenario_can_switch_forms() {
        // The bundled file writes Q: before --unset, it could not be swapped for P.
        let file = include_str!("../../../../scenarios/fig4a.toml");
        let p = Override::parse("amfc.p = [[1.84935, 0.00500541], [0.00500541, 2.4e-5]]").unwrap();
        assert_eq!(
            err(
                file,
                &["amfc.p = [[1.84935, 0.00500541], [0.00500541, 2.4e-5]]"]
            ),
            "s.toml: amfc.p: give either P (amfc.p) or Q (amfc.q11, q12, q22), not both"
        );
        let unset = |k: &str| Edit::unset(k).unwrap();
        // The removals apply first wherever they are listed.
        let edits = [Edit::Set(p), unset("amfc.q11"), unset("amfc.q22")];
        let s = Scenario::parse_edited(file, "s", &edits).unwrap();
        assert!(matches!(s.amfc.weight, crate::design::LyapunovWeight::P(_)));
        assert_eq!(s.to_file().amfc.q11, None);
        // A whole table replaced: a step for a sine.
        let sine = [
            unset("reference"),
            Edit::Set(Override::parse("reference.kind = \"sine\"").unwrap()),
            Edit::Set(Override::parse("reference.offset_m_per_s = 0.01").unwrap()),
            Edit::Set(Override::parse("reference.amplitude_m_per_s = 0.002").unwrap()),
            Edit::Set(Override::parse("reference.frequency_hz = 10").unwrap()),
        ];
        let s = Scenario::from_toml_str(file)
            .unwrap()
            .with_edits(&sine)
            .unwrap();
        assert_eq!(s.to_file().reference.kind, "sine");
        // A key that is not set (it already takes its default), or a path through a value.
        let msg = |e: Edit| {
            describe_error(
                "s.toml",
                &Scenario::parse_edited(file, "s", &[e]).unwrap_err(),
            )
        };
        assert_eq!(
            msg(unset("reference.start_s")),
            "s.toml: unset reference.start_s: the scenario does not set this key (a key that is not set takes its default)"
        );
        assert_eq!(
            msg(unset("plant.mass_kg.x")),
            "s.toml: unset plant.mass_kg.x: plant.mass_kg is a value, not a table"
        );
        assert_eq!(
            Edit::unset("plant..mass").unwrap_err().to_string(),
            "unset \"plant..mass\": the key must be a dotted path like reference.start_s"
        );
        // A required key removed is the usual message.
        assert_eq!(
            msg(unset("plant.mass_kg")),
            "s.toml: plant: missing field `mass_kg`"
        );
    }

    #[test]
    fn paper_scenario_parses_with_paper_defaults() {
        let s = Scenario::from_toml_str(FIG4A).unwrap();
        assert_eq!(s.name, "fig4a");
        assert_eq!(s.servo.params, ServoParams::paper());
        assert_eq!(s.amfc, AmfcSettings::paper());
        assert_eq!(s.pid, PidGains::paper());
        assert_eq!(s.timing, Timing::paper());
        assert_eq!(s.controllers.len(), 3);
    }

    #[test]
    fn overrides_are_type_checked_and_validated() {
        let s =
            Scenario::parse(FIG4A, "s", &[Override::parse("plant.mass_kg=60").unwrap()]).unwrap();
        assert_eq!(s.servo.params.mass_kg, 60.0);
        let again = s
            .with_overrides(&[Override::parse("amfc.theta = inf").unwrap()])
            .unwrap();
        assert!(again.amfc.theta.is_infinite());
        assert_eq!(again.servo.params.mass_kg, 60.0);
        let round = Scenario::from_toml_str(&again.to_toml()).unwrap();
        assert_eq!(round.servo, again.servo);
        assert_eq!(round.amfc, again.amfc);
        assert_eq!(
            err(FIG4A, &["plant.mass_kg=-1"]),
            "s.toml: plant.mass_kg must be finite and > 0 (got -1)"
        );
        assert_eq!(
            err(FIG4A, &["plant.mass_kg=abc"]),
            "s.toml: plant.mass_kg: invalid type: string \"abc\", expected f64"
        );
        let unknown = err(FIG4A, &["plant.mas_kg=3"]);
        assert!(unknown.starts_with("s.toml: plant"), "{unknown}");
        assert!(unknown.contains("unknown field `mas_kg`"), "{unknown}");
        assert_eq!(
            err(FIG4A, &["plant.mass_kg.x=1"]),
            "s.toml: override plant.mass_kg.x: plant.mass_kg is a value, not a table"
        );
    }

    #[test]
    fn syntax_errors_give_line_and_column() {
        let text = FIG4A.replace("mass_kg = 53.4", "mass_kg = = 53.4");
        let msg = err(&text, &[]);
        assert!(msg.starts_with("s.toml:10:"), "{msg}");
    }

    #[test]
    fn missing_and_inconsistent_keys_are_named() {
        let text = FIG4A.replace("mass_kg = 53.4\n", "");
        assert_eq!(err(&text, &[]), "s.toml: plant: missing field `mass_kg`");
        let msg = err(FIG4A, &["simulation.dt_s=3e-5"]);
        assert!(msg.contains("simulation.dt_s: duration_s / dt_s"), "{msg}");
        let msg = err(FIG4A, &["controllers=[\"amfc\", \"lqr\"]"]);
        assert!(msg.contains("unknown controller \"lqr\""), "{msg}");
        let msg = err(FIG4A, &["model.damping_ratio=-0.5"]);
        assert_eq!(
            msg,
            "s.toml: model.damping_ratio must be finite and > 0 (got -0.5)"
        );
        let msg = err(
            FIG4A,
            &["amfc.p=[[76.62, 0.005], [0.005, 0.0024]]", "amfc.q11=3"],
        );
        assert!(msg.contains("give either P"), "{msg}");
        let msg = err(FIG4A, &["reference.velocity_m_per_s=0"]);
        assert!(
            msg.contains("reference.velocity_m_per_s must be at least 1e-9 m/s in magnitude"),
            "{msg}"
        );
        let msg = err(FIG4A, &["simulation.controller_period_s=7e-5"]);
        assert!(msg.contains("whole multiple of dt_s"), "{msg}");
    }

    #[test]
    fn a_missing_amfc_table_equals_an_empty_one() {
        let without = FIG4A.replace("[amfc]\nxi_b = 1946.1\nz1 = 1.1\n", "");
        let empty = FIG4A.replace("[amfc]\nxi_b = 1946.1\nz1 = 1.1\n", "[amfc]\n");
        let a = Scenario::from_toml_str(&without).unwrap();
        let b = Scenario::from_toml_str(&empty).unwrap();
        assert_eq!(a.amfc, b.amfc);
        assert_eq!(a.amfc.xi_b, None);
        assert_eq!(a.amfc.z1, None);
        let msg = err(FIG4A, &["name=\"a\\u0000b\""]);
        assert!(msg.contains("contains '\\0' (character 2)"), "{msg}");
    }

    #[test]
    fn the_toml_writes_every_default_out_and_round_trips() {
        let s = Scenario::from_toml_str(FIG4A).unwrap();
        let text = s.to_toml();
        for line in [
            "controllers = [\"model\", \"amfc\", \"pid\"]",
            "q12 = 0.0",
            "start_s = 0.0",
            "record_every = 1",
            "anti_windup = false",
        ] {
            assert!(text.contains(line), "{line} missing from\n{text}");
        }
        let again = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(again.to_toml(), text);
        assert_eq!(again.to_file(), s.to_file());
        // The load and the command are written as before tables existed: no `kind` for the
        // power law, no table keys.
        assert!(
            text.contains(
                "[load]\ncoefficient = 4900000.0\nexponent = 2.0\namplitude = 0.0\nfrequency_hz = 0.0\n\n[reference]\nkind = \"step\"\nvelocity_m_per_s = 0.015\nstart_s = 0.0\n\n[model]"
            ),
            "{text}"
        );
        let values = s.scalar_values();
        let get = |k: &str| {
            values
                .iter()
                .find(|(key, _)| key == k)
                .map(|(_, v)| v.clone())
        };
        assert_eq!(get("plant.mass_kg"), Some(Value::Float(53.4)));
        assert_eq!(get("simulation.dt_s"), Some(Value::Float(5e-5)));
        assert!(
            get("simulation.controller_period_s").is_none(),
            "the period defaults to dt"
        );
        assert_eq!(get("reference.kind"), Some(Value::String("step".into())));
        assert_eq!(get("amfc.xi_b"), Some(Value::Float(1946.1)));
        assert!(get("controllers").is_none(), "arrays are not scalars");
        // A derived key stays absent: z1 left out means w_p / w_m.
        let derived = Scenario::from_toml_str(&FIG4A.replace("z1 = 1.1\n", "")).unwrap();
        assert!(!derived.to_toml().contains("z1"));
    }

    #[test]
    fn setters_are_validated_and_reach_the_toml() {
        let s = Scenario::from_toml_str(FIG4A).unwrap();
        let gains = PidGains {
            kp: 1e4,
            ki: 2e4,
            kd: 0.5,
        };
        let t = s.with_pid_gains(gains).unwrap();
        assert_eq!(t.pid_gains(), gains);
        let again = Scenario::from_toml_str(&t.to_toml()).unwrap();
        assert_eq!(again.pid_gains(), gains);
        let bad = PidGains { kp: -1.0, ..gains };
        assert_eq!(
            s.with_pid_gains(bad).unwrap_err().to_string(),
            "pid.kp must be finite and >= 0 (got -1)"
        );
    }

    #[test]
    fn every_valve_key_is_validated_with_its_key_bound_and_value() {
        let second = ["valve.model=\"second_order\"", "valve.damping_ratio=0.7"];
        let with = |extra: &[&str]| -> Vec<String> {
            second.iter().chain(extra).map(|s| s.to_string()).collect()
        };
        let e = |o: &[String]| err(FIG4A, &o.iter().map(String::as_str).collect::<Vec<_>>());
        for (overrides, expect) in [
            (
                vec!["valve.model=\"third_order\"".to_string()],
                "s.toml: valve.model: unknown value \"third_order\"; expected \"ideal\", \"first_order\" or \"second_order\"",
            ),
            (
                vec!["valve.model=\"first_order\"".to_string()],
                "s.toml: valve.time_constant_s: missing, and a first_order valve needs it",
            ),
            (
                vec![
                    "valve.model=\"first_order\"".to_string(),
                    "valve.time_constant_s=0".to_string(),
                ],
                "s.toml: valve.time_constant_s must be finite and > 0 (got 0)",
            ),
            (
                vec![
                    "valve.model=\"first_order\"".to_string(),
                    "valve.time_constant_s=1e-5".to_string(),
                ],
                "s.toml: valve.time_constant_s must be >= simulation.dt_s / 2.5 = 2e-5 for RK4 to stay stable; a smaller simulation.dt_s (<= 2.5e-5) allows it (got 1e-5)",
            ),
            (
                vec!["valve.time_constant_s=1e-3".to_string()],
                "s.toml: valve.time_constant_s: not used by an ideal valve",
            ),
            (
                vec![
                    "valve.model=\"first_order\"".to_string(),
                    "valve.time_constant_s=1e-3".to_string(),
                    "valve.damping_ratio=0.7".to_string(),
                ],
                "s.toml: valve.damping_ratio: not used by a first_order valve",
            ),
            (
                with(&["valve.natural_frequency_rad_per_s=1000", "valve.time_constant_s=1e-3"]),
                "s.toml: valve.time_constant_s: not used by a second_order valve",
            ),
            (
                with(&[]),
                "s.toml: valve.natural_frequency_rad_per_s: missing, and a second_order valve needs it",
            ),
            (
                with(&["valve.natural_frequency_rad_per_s=nan"]),
                "s.toml: valve.natural_frequency_rad_per_s must be finite and > 0 (got NaN)",
            ),
            (
                with(&["valve.natural_frequency_rad_per_s=6e4"]),
                "s.toml: valve.natural_frequency_rad_per_s must be <= 2.5 / simulation.dt_s = 50000 for RK4 to stay stable; a smaller simulation.dt_s (<= 4.1666666666666665e-5) allows it (got 60000)",
            ),
            (
                vec![
                    "valve.model=\"second_order\"".to_string(),
                    "valve.natural_frequency_rad_per_s=1000".to_string(),
                    "valve.damping_ratio=-0.1".to_string(),
                ],
                "s.toml: valve.damping_ratio must be finite and > 0 (got -0.1)",
            ),
        ] {
            assert_eq!(e(&overrides), expect, "{overrides:?}");
        }
        let unknown = err(FIG4A, &["valve.bandwidth_hz=100"]);
        assert!(
            unknown.contains("unknown field `bandwidth_hz`"),
            "{unknown}"
        );
        // At the bound, and with a smaller dt beyond the 50 us one, it runs.
        let ok = Scenario::parse(
            FIG4A,
            "s",
            &with(&["valve.natural_frequency_rad_per_s=5e4"])
                .iter()
                .map(|o| Override::parse(o).unwrap())
                .collect::<Vec<_>>(),
        )
        .unwrap();
        assert!(!ok.is_ideal_loop());
    }

    #[test]
    fn every_sensor_key_is_validated_with_its_key_bound_and_value() {
        for (overrides, expect) in [
            (
                &["sensor.delay_s=-5e-5"][..],
                "s.toml: sensor.delay_s must be finite and >= 0 (got -5e-5)",
            ),
            (
                &["sensor.delay_s=7e-5"],
                "s.toml: sensor.delay_s: must be a whole number of controller periods: 7e-5 / simulation.controller_period_s = 7e-5 / 5e-5 = 1.4",
            ),
            (
                &["sensor.delay_s=1.0"],
                "s.toml: sensor.delay_s must be <= simulation.duration_s = 0.2 (got 1)",
            ),
            (
                &["sensor.velocity_noise_std_m_per_s=-1e-5"],
                "s.toml: sensor.velocity_noise_std_m_per_s must be finite and >= 0 (got -1e-5)",
            ),
            (
                &["sensor.velocity_noise_std_m_per_s=inf"],
                "s.toml: sensor.velocity_noise_std_m_per_s must be finite and >= 0 (got inf)",
            ),
            (
                &["sensor.velocity_resolution_m_per_s=nan"],
                "s.toml: sensor.velocity_resolution_m_per_s must be finite and >= 0 (got NaN)",
            ),
            (
                &["sensor.seed=-1"],
                "s.toml: sensor.seed: must be an integer in 0 ..= 9223372036854775807 (TOML integers are 64-bit signed) (got -1)",
            ),
            (
                &["sensor.seed=1.5"],
                "s.toml: sensor.seed: must be an integer in 0 ..= 9223372036854775807 (TOML integers are 64-bit signed) (got floating point `1.5`)",
            ),
            (
                &["sensor.acceleration=\"estimate\""],
                "s.toml: sensor.acceleration: unknown value \"estimate\"; expected \"plant\" or \"differentiate\"",
            ),
            (
                &["sensor.differentiator_time_constant_s=1e-3"],
                "s.toml: sensor.differentiator_time_constant_s: not used with acceleration = \"plant\"",
            ),
            (
                &[
                    "sensor.acceleration=\"differentiate\"",
                    "sensor.differentiator_time_constant_s=-1e-3",
                ],
                "s.toml: sensor.differentiator_time_constant_s must be finite and >= 0 (got -0.001)",
            ),
            (
                &["sensor.delay_s=5e-5", "simulation.sampling=per_stage"],
                "s.toml: simulation.sampling: per_stage has no sampled sensor reading: a [valve] or [sensor] other than the ideal needs sampling = \"held\"",
            ),
        ] {
            assert_eq!(err(FIG4A, overrides), expect, "{overrides:?}");
        }
        let unknown = err(FIG4A, &["sensor.noise=1"]);
        assert!(unknown.contains("unknown field `noise`"), "{unknown}");
        // The ideal sensors with per_stage sampling stay the paper's per-stage loop.
        let per_stage = Scenario::parse(
            FIG4A,
            "s",
            &[
                Override::parse("simulation.sampling=per_stage").unwrap(),
                Override::parse("sensor.seed=4").unwrap(),
            ],
        )
        .unwrap();
        assert!(per_stage.is_ideal_loop());
        // The largest seed a TOML integer can hold is accepted.
        let big = Scenario::parse(
            FIG4A,
            "s",
            &[
                Override::parse("sensor.seed=9223372036854775807").unwrap(),
                Override::parse("sensor.velocity_noise_std_m_per_s=1e-5").unwrap(),
            ],
        )
        .unwrap();
        assert_eq!(big.sensor().seed, i64::MAX as u64);
        assert!(big.to_toml().contains("seed = 9223372036854775807"));
    }

    #[test]
    fn a_real_loops_toml_writes_both_tables_and_round_trips() {
        let s = Scenario::parse(
            FIG4A,
            "s",
            &[
                Override::parse("valve.model=\"first_order\"").unwrap(),
                Override::parse("valve.time_constant_s=2e-3").unwrap(),
                Override::parse("sensor.acceleration=\"differentiate\"").unwrap(),
            ],
        )
        .unwrap();
        let text = s.to_toml();
        for line in [
            "[valve]",
            "model = \"first_order\"",
            "time_constant_s = 0.002",
            "[sensor]",
            "delay_s = 0.0",
            "seed = 0",
            "acceleration = \"differentiate\"",
            "differentiator_time_constant_s = 0.0",
        ] {
            assert!(text.contains(line), "{line} missing from\n{text}");
        }
        let again = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(again.to_toml(), text);
        assert_eq!(again.valve(), s.valve());
        assert_eq!(again.sensor(), s.sensor());
        let values = s.scalar_values();
        assert!(values
            .iter()
            .any(|(k, v)| k == "sensor.seed" && *v == Value::Integer(0)));
        // An ideal loop writes neither table.
        let ideal = Scenario::from_toml_str(FIG4A).unwrap();
        assert!(ideal.is_ideal_loop());
        assert!(!ideal.to_toml().contains("[valve]") && !ideal.to_toml().contains("[sensor]"));
    }

    #[test]
    fn names_are_bounded_for_file_names() {
        let rule = "a name must be 1 to 128 of the characters A-Z, a-z, 0-9, '-', '_', '.', not starting with '.' or '-', because it names the output files (<name>-<controller>.csv, <name>.mcap)";
        for (name, problem) in [
            ("  ", "\"  \" is empty or blank"),
            ("", "\"\" is empty or blank"),
            (" fig4a", "\" fig4a\" has leading or trailing whitespace"),
            ("fig 4a", "\"fig 4a\" contains ' ' (character 4)"),
            ("../fig4a", "\"../fig4a\" contains '/' (character 3)"),
            ("a\\b", "\"a\\\\b\" contains '\\\\' (character 2)"),
            ("é", "\"é\" contains 'é' (character 1)"),
            (".hidden", "\".hidden\" starts with '.'"),
            ("-x", "\"-x\" starts with '-'"),
        ] {
            let set = format!("name={}", toml::Value::String(name.into()));
            assert_eq!(
                err(FIG4A, &[&set]),
                format!("s.toml: name: {problem}; {rule}"),
                "{name:?}"
            );
        }
        let long = "a".repeat(300);
        assert_eq!(
            err(FIG4A, &[&format!("name=\"{long}\"")]),
            format!("s.toml: name: \"aaaaaaaaaaaaaaaaaaaaaaaa...\" is 300 characters long; {rule}")
        );
        // 128 characters and every allowed character are fine.
        let ok = format!("name=\"{}\"", "Ab0-_.".repeat(21) + "xy");
        assert_eq!(ok.len() - 7, MAX_NAME_CHARS);
        Scenario::parse(FIG4A, "s", &[Override::parse(&ok).unwrap()]).unwrap();
        // A default name (the file's stem) that breaks the rule says to set `name`.
        let unnamed = FIG4A.replace("name = \"fig4a\"\n", "");
        let e = Scenario::parse(&unnamed, "my servo", &[]).unwrap_err();
        assert_eq!(
            describe_error("my servo.toml", &e),
            format!("my servo.toml: name: the file's stem \"my servo\", the name when the file sets none, contains ' ' (character 3); set `name` in the file ({rule})")
        );
        assert_eq!(
            Scenario::parse(&unnamed, "my_servo", &[]).unwrap().name(),
            "my_servo"
        );
    }

    #[test]
    fn a_step_at_or_after_the_end_is_refused() {
        assert_eq!(
            err(FIG4A, &["reference.start_s=10"]),
            "s.toml: reference.start_s must be < simulation.duration_s = 0.2 (a step at or after the end of the run leaves nothing after it) (got 10)"
        );
        assert!(err(FIG4A, &["reference.start_s=0.2"]).contains("(got 0.2)"));
        Scenario::parse(
            FIG4A,
            "s",
            &[Override::parse("reference.start_s=0.1").unwrap()],
        )
        .unwrap();
    }

    /// Issue 27, item 2: a command whose reference model would overflow f64 is refused with its
    /// bound (the run exited 0 with an all-NaN model and an AMFC at 0 mA), in every form.
    #[test]
    fn a_command_whose_model_would_overflow_is_refused_with_its_bound() {
        let bound = "at most 8.08e301 m/s in magnitude";
        let model = "beyond it the reference model (model.natural_frequency_rad_per_s = 165.44, model.damping_ratio = 0.72) overflows f64 (docs/scenario.md, [reference])";
        assert_eq!(
            err(FIG4A, &["reference.velocity_m_per_s=1e306"]),
            format!("s.toml: reference.velocity_m_per_s must be {bound}: {model} (got 1e306)")
        );
        assert!(err(FIG4A, &["reference.velocity_m_per_s=-1e303"]).contains("(got -1e303)"));
        let ramp = "reference={kind=\"ramp\", rate_m_per_s2=1, velocity_m_per_s=1e303}";
        assert!(
            err(FIG4A, &[ramp]).starts_with("s.toml: reference.velocity_m_per_s must be at most")
        );
        let sine =
            "reference={kind=\"sine\", offset_m_per_s=1, amplitude_m_per_s=1e303, frequency_hz=5}";
        let e = err(FIG4A, &[sine]);
        assert!(e.starts_with(
            "s.toml: reference.amplitude_m_per_s must be at most 8.08e301 m/s in magnitude (|offset| + amplitude)"
        ), "{e}");
        let table = "reference={kind=\"table\", times_s=[0, 0.1], values_m_per_s=[1, -1e305]}";
        assert!(err(FIG4A, &[table])
            .starts_with("s.toml: reference.values_m_per_s[1] must be at most 8.08e301 m/s"));
        // A faster model lowers the bound; a command at the bound itself runs.
        assert!(err(
            FIG4A,
            &[
                "model.natural_frequency_rad_per_s=1e5",
                "reference.velocity_m_per_s=1e300"
            ]
        )
        .contains("must be at most 2.21e296 m/s"));
        let s = Scenario::parse(FIG4A, "s", &[]).unwrap();
        let at = s.model().max_command_m_per_s();
        Scenario::parse(
            FIG4A,
            "s",
            &[Override {
                path: "reference.velocity_m_per_s".into(),
                value: Value::Float(at),
            }],
        )
        .unwrap();
    }

    /// Issue 27, item 5: a user's text a message repeats (an unknown key, a kind, a path, an
    /// override) is cut to 200 characters, with its length said.
    #[test]
    fn echoed_text_is_cut_to_200_characters_with_its_length() {
        let long = "x".repeat(1000);
        let cut = format!("{}... (1000 characters)", "x".repeat(200));
        let key = err(FIG4A, &[&format!("plant.{long}=1")]);
        assert!(
            key.starts_with(&format!("s.toml: plant.{}", "x".repeat(194)))
                && key.contains("... (1006 characters): unknown field `")
                && key.contains(&format!("`{cut}`, expected one of `piston_area_m2`")),
            "{key}"
        );
        assert!(key.len() < 900, "{} bytes: {key}", key.len());
        assert_eq!(
            err(FIG4A, &[&format!("reference.kind={long}")]),
            format!("s.toml: reference.kind: unknown value \"{}\"... (1000 characters); expected \"step\", \"ramp\", \"sine\" or \"table\"", "x".repeat(200))
        );
        let e = Scenario::parse(FIG4A, "s", &[Override::parse("plant.mass_kg=-1").unwrap()])
            .unwrap_err();
        assert_eq!(
            describe_error(&format!("/tmp/{long}.toml"), &e),
            format!(
                "{}... (1010 characters): plant.mass_kg must be finite and > 0 (got -1)",
                &format!("/tmp/{long}")[..200]
            )
        );
        let e = Override::parse(&long.to_string()).unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "override \"{}\"... (1000 characters) must be key.path=value",
                "x".repeat(200)
            )
        );
        let e = Scenario::parse(FIG4A, "s", &[])
            .unwrap()
            .with_edits(&[Edit::unset(&format!("plant.{long}")).unwrap()])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("unset plant.")
                && e.contains("(1006 characters): the scenario does not set this key"),
            "{e}"
        );
    }

    /// Issue 27, item 1: a scenario rebuilt from its text and its table files' points
    /// ([`Scenario::parse_with_tables`]) needs none of the files: it equals the original after
    /// the file is gone or changed, and an override naming the same file reuses the points.
    #[test]
    fn a_scenario_rebuilt_with_its_tables_reads_none_of_its_files() {
        let dir = std::env::temp_dir().join(format!("amfc-tables-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("profile.csv");
        std::fs::write(&csv, "t_s,r_m_per_s\n0,0\n0.1,0.015\n").unwrap();
        let text = FIG4A.replace(
            "[reference]\nvelocity_m_per_s = 0.015\n",
            "[reference]\nkind = \"table\"\nfile = \"profile.csv\"\n",
        );
        assert!(text.contains("file = \"profile.csv\""));
        let s = Scenario::parse_in(&text, "s", &[], Some(&dir)).unwrap();
        let tables = s.table_files();
        assert_eq!(tables.len(), 1);
        assert_eq!(tables[0].key, "reference.file");
        assert_eq!(tables[0].path, dir.join("profile.csv"));
        assert_eq!(tables[0].table.values(), &[0.0, 0.015]);
        // The file changes, then goes: the rebuilt scenario keeps the points it was sent.
        std::fs::write(&csv, "t_s,r_m_per_s\n0,0\n0.1,0.03\n").unwrap();
        let again =
            Scenario::parse_with_tables(&s.source_toml(), "s", Some(&dir), &tables).unwrap();
        assert_eq!(again, s);
        std::fs::remove_file(&csv).unwrap();
        let again =
            Scenario::parse_with_tables(&s.source_toml(), "s", Some(&dir), &tables).unwrap();
        assert_eq!(again, s);
        assert_eq!(again.table_files(), tables);
        let later = again
            .with_overrides(&[Override::parse("plant.mass_kg=60").unwrap()])
            .unwrap();
        assert_eq!(later.reference(), s.reference());
        // Without the tables, the missing file is an error, as before.
        assert!(Scenario::parse_in(&s.source_toml(), "s", &[], Some(&dir))
            .unwrap_err()
            .to_string()
            .contains("reference.file: cannot read "));
        let bad = TableFile {
            key: "plant.file".into(),
            ..tables[0].clone()
        };
        assert_eq!(
            Scenario::parse_with_tables(&s.source_toml(), "s", Some(&dir), &[bad])
                .unwrap_err()
                .to_string(),
            "a table file's key must be one of reference.file, load.file, load.external_force.file (got \"plant.file\")"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_q_entry_that_breaks_positive_definiteness_is_named() {
        assert_eq!(
            err(FIG4A, &["amfc.q22=-1"]),
            "s.toml: amfc.q22 = -1 makes Q = [[q11, q12], [q12, q22]] = [[274, 0], [0, -1]] not positive definite (smallest eigenvalue -1); Q needs q11 > 0, q22 > 0 and q12^2 < q11 q22"
        );
        assert!(err(FIG4A, &["amfc.q11=-3"]).starts_with("s.toml: amfc.q11 = -3 makes Q = "));
        assert!(err(FIG4A, &["amfc.q12=100"]).starts_with("s.toml: amfc.q12 = 100 makes Q = "));
        let text = FIG4A.replace("[amfc]\n", "[amfc]\np = [[1.0, 2.0], [2.0, 1.0]]\n");
        assert_eq!(
            err(&text, &[]),
            "s.toml: amfc.p: P = [[1, 2], [2, 1]] is not positive definite (smallest eigenvalue -1); P = [[p11, p12], [p12, p22]] needs p11 > 0, p22 > 0 and p12^2 < p11 p22"
        );
    }

    #[test]
    fn a_matrix_of_the_wrong_shape_says_the_shape_wanted() {
        let with_p = |p: &str| {
            let text = FIG4A.replace("[amfc]\n", &format!("[amfc]\np = {p}\n"));
            err(&text, &[])
        };
        let wanted =
            "s.toml: amfc.p: must be a 2 x 2 matrix [[p11, p12], [p12, p22]] (2 rows of 2 numbers)";
        assert_eq!(
            with_p("[[1, 0, 0], [0, 1]]"),
            format!("{wanted}; row 1 has 3 numbers")
        );
        assert_eq!(
            with_p("[[1, 0], [0]]"),
            format!("{wanted}; row 2 has 1 number")
        );
        assert_eq!(with_p("[[1, 0]]"), format!("{wanted}; it has 1 row"));
        assert_eq!(
            with_p("[[1, 0], [0, 1], [0, 0]]"),
            format!("{wanted}; it has 3 rows")
        );
        assert_eq!(with_p("[]"), format!("{wanted}; it has 0 rows"));
        assert!(with_p("[[1, 0], [0, \"x\"]]").contains("invalid type: string \"x\""));
        // The same through --set, and integers are numbers.
        assert_eq!(
            err(FIG4A, &["amfc.p=[[1,0,0],[0,1]]"]),
            format!("{wanted}; row 1 has 3 numbers")
        );
        let ok = Scenario::parse(
            FIG4A,
            "s",
            &[Override::parse("amfc.p=[[2, 0], [0, 1]]").unwrap()],
        )
        .unwrap();
        assert_eq!(ok.to_file().amfc.p, Some([[2.0, 0.0], [0.0, 1.0]]));
    }

    #[test]
    fn an_integer_beyond_toml_or_below_zero_is_said_with_its_range() {
        assert_eq!(
            Override::parse("sensor.seed=18446744073709551615")
                .unwrap_err()
                .to_string(),
            "sensor.seed = 18446744073709551615 is beyond the largest TOML integer \
             (9223372036854775807: TOML integers are 64-bit signed)"
        );
        let text = format!("{FIG4A}\n[sensor]\nseed = -1\n");
        assert_eq!(
            err(&text, &[]),
            "s.toml: sensor.seed: must be an integer in 0 ..= 9223372036854775807 \
             (TOML integers are 64-bit signed) (got -1)"
        );
        // The largest TOML integer is a seed like any other.
        let o = [Override::parse("sensor.seed=9223372036854775807").unwrap()];
        assert!(Scenario::parse(FIG4A, "s", &o).is_ok());
    }

    #[test]
    fn a_value_where_a_table_belongs_says_a_table_is_expected() {
        let msg = err("plant = 3\n", &[]);
        assert_eq!(
            msg,
            "s.toml: plant: invalid type: integer `3`, expected a table"
        );
    }

    #[test]
    fn a_number_beyond_f64_is_one_message_in_a_file_and_in_a_set() {
        let message = "plant.mass_kg = 1e400 is beyond the largest finite number (1.8e308)";
        assert_eq!(
            Override::parse("plant.mass_kg=1e400")
                .unwrap_err()
                .to_string(),
            message
        );
        let text = FIG4A.replace("mass_kg = 53.4", "mass_kg = 1e400");
        assert_eq!(err(&text, &[]), format!("s.toml:10:11: {message}"));
        let text = FIG4A.replace("mass_kg = 53.4", "mass_kg = -1e400");
        assert!(err(&text, &[]).ends_with(
            "plant.mass_kg = -1e400 is beyond the most negative finite number (-1.8e308)"
        ));
        assert_eq!(
            Override::parse("amfc.p=[[1e400, 0], [0, 1]]")
                .unwrap_err()
                .to_string(),
            "amfc.p: 1e400 is beyond the largest finite number (1.8e308)"
        );
        let text = FIG4A.replace("[amfc]\n", "[amfc]\np = [[1.0, 0.0], [0.0, 2e999]]\n");
        assert!(
            err(&text, &[])
                .ends_with(": amfc.p: 2e999 is beyond the largest finite number (1.8e308)"),
            "{}",
            err(&text, &[])
        );
        // An inline table, and a top-level key.
        let msg = err("plant = { mass_kg = 1e400 }\n", &[]);
        assert!(
            msg.ends_with(": plant.mass_kg = 1e400 is beyond the largest finite number (1.8e308)"),
            "{msg}"
        );
        // A string that is not a number stays the type error it was.
        assert_eq!(
            err(FIG4A, &["plant.mass_kg=abc"]),
            "s.toml: plant.mass_kg: invalid type: string \"abc\", expected f64"
        );
    }

    #[test]
    fn a_duplicate_key_is_named_with_its_path_and_first_line() {
        let text = FIG4A.replace("mass_kg = 53.4", "mass_kg = 53.4\nmass_kg = 60");
        assert_eq!(
            err(&text, &[]),
            "s.toml:11:1: duplicate key `plant.mass_kg`: it is already set on line 10"
        );
        let text = FIG4A.replacen("[load]", "[plant]\nx = 1\n[load]", 1);
        let msg = err(&text, &[]);
        assert!(
            msg.ends_with(": duplicate table [plant]: it is already defined on line 4"),
            "{msg}"
        );
        assert_eq!(
            err("a.b = 1\na.b = 2\n", &[]),
            "s.toml:2:3: duplicate key `a.b`: it is already set on line 1"
        );
        let msg = err("[amfc]\nq = { b = 1, b = 2 }\n", &[]);
        assert!(
            msg.ends_with(": duplicate key `amfc.q.b`: it is already set above"),
            "{msg}"
        );
        let msg = err("[plant]\n\"mass_kg\" = 1\nmass_kg = 2\n", &[]);
        assert!(
            msg.ends_with(": duplicate key `plant.mass_kg`: it is already set on line 2"),
            "{msg}"
        );
    }

    #[test]
    fn controller_period_sets_the_substeps() {
        let s = Scenario::parse(
            FIG4A,
            "s",
            &[
                Override::parse("simulation.dt_s=3.125e-6").unwrap(),
                Override::parse("simulation.controller_period_s=5e-5").unwrap(),
            ],
        )
        .unwrap();
        assert_eq!(s.timing.controller_substeps, 16);
    }
}
