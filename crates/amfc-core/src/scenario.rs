//! Scenario files: [`ScenarioFile`] is the serde mirror of the TOML (unknown keys rejected), and
//! [`Scenario`] the validated, typed value the simulation runs. Dotted-path overrides
//! (`plant.mass_kg=60`) are applied to the TOML table before validation, so they are type-checked
//! and validated like the file itself.
//!
//! Core does no file I/O: the CLI and Python read the file and call [`Scenario::parse`], then
//! format an error with [`describe_error`], so both print the same message. Every key, its unit,
//! default and bound is listed in `docs/scenario.md`.

use std::str::FromStr;

use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

use crate::control::{
    Amfc, AmfcController, AmfcLaw, AnyController, ConstantCurrent, ContinuousController, Pid,
    PidController, PidGains,
};
use crate::design::{AmfcDesign, AmfcSettings, LyapunovWeight, PAPER_Q22};
use crate::error::{check_finite, Error, Result};
use crate::linearize::{linearize, Linearization};
use crate::metrics::{Metrics, MetricsObserver};
use crate::model::ReferenceModel;
use crate::observe::Observer;
use crate::plant::{LoadLaw, Servo, ServoParams, ServoPlant};
use crate::reference::Reference;
use crate::sim::{simulate_model, SampledController, Sampling, Simulation, Timing};

pub use toml::Value;

/// The serde mirror of a scenario file. Every table rejects unknown keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Scenario name, used in output file names; default: the file's stem.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Free text shown in reports.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Controllers to compare, each on the same plant, load and reference: any of `model`, `amfc`,
    /// `hgmfc`, `pid`, `open_loop`. Default `["model", "amfc", "pid"]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controllers: Option<Vec<String>>,
    /// The servo (required).
    pub plant: PlantFile,
    /// The load law (required).
    pub load: LoadFile,
    /// The velocity reference (required).
    pub reference: ReferenceFile,
    /// The reference model (required).
    pub model: ModelFile,
    /// AMFC design settings; defaults are the paper's.
    #[serde(default)]
    pub amfc: AmfcFile,
    /// PID gains; defaults are the paper's ISE-tuned gains.
    #[serde(default)]
    pub pid: PidFile,
    /// Open-loop current.
    #[serde(default)]
    pub open_loop: OpenLoopFile,
    /// Time grid; defaults are the paper's 50 us over 0.2 s.
    #[serde(default)]
    pub simulation: SimulationFile,
}

/// `[plant]`: Table 1 of the paper. All keys required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantFile {
    /// Piston area A (m^2), > 0. Paper 1.52e-3.
    pub piston_area_m2: f64,
    /// Viscous damping B (N s/m), >= 0. Paper 88.2.
    pub viscous_damping_n_s_per_m: f64,
    /// Leakage C_t (m^5/(N s)), >= 0. Paper 2.24e-13.
    pub leakage_m5_per_n_s: f64,
    /// Valve flow gain K_i (m^4/(s mA sqrt(N))), > 0. Paper 1.62e-9.
    pub flow_gain: f64,
    /// Current limit i_max (mA), > 0. Paper 15.
    pub current_limit_ma: f64,
    /// Moving mass M (kg), > 0. Paper 53.4.
    pub mass_kg: f64,
    /// Supply pressure Ps (Pa), > 0. Paper 6.86e6.
    pub supply_pressure_pa: f64,
    /// Total volume V_t (m^3), > 0. Paper 1.79e-3.
    pub total_volume_m3: f64,
    /// Bulk modulus beta (Pa), > 0. Paper 3.43e8.
    pub bulk_modulus_pa: f64,
}

/// `[load]`: F_l = C(t) sgn(v) |v|^n, C(t) = coefficient + amplitude sin(2 pi frequency_hz t).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadFile {
    /// C0 (N/(m/s)^n), >= 0 (required). Paper 4.9e6, 0 or 9.8e6.
    pub coefficient: f64,
    /// n, > 0. Default 2.
    #[serde(default = "two")]
    pub exponent: f64,
    /// C1 (N/(m/s)^n), >= 0. Default 0; Fig. 5 uses 0.98e6.
    #[serde(default)]
    pub amplitude: f64,
    /// f (Hz), >= 0. Default 0; Fig. 5 uses 20.
    #[serde(default)]
    pub frequency_hz: f64,
}

/// `[reference]`: the velocity command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceFile {
    /// `step` (default), `ramp` or `sine`.
    #[serde(default = "step_kind")]
    pub kind: String,
    /// Step height or ramp end (m/s), finite, not 0 (the metrics divide by it). Paper 0.015.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_m_per_s: Option<f64>,
    /// Step time (s), >= 0. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_s: Option<f64>,
    /// Ramp slope (m/s^2), > 0 (ramp only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_m_per_s2: Option<f64>,
    /// Sine mean (m/s), not 0 (sine only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_m_per_s: Option<f64>,
    /// Sine amplitude (m/s), >= 0 (sine only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude_m_per_s: Option<f64>,
    /// Sine frequency (Hz), >= 0 (sine only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency_hz: Option<f64>,
}

/// `[model]`: the second-order reference model (eqn 12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// w_m (rad/s), > 0. Paper 165.44.
    pub natural_frequency_rad_per_s: f64,
    /// z_m, > 0. Paper 0.72.
    pub damping_ratio: f64,
}

/// `[amfc]`: the design settings of RECONSTRUCTION §8.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmfcFile {
    /// Slope of the law's linear portion, > 0; `inf` gives the relay. Default 100.
    #[serde(default = "hundred")]
    pub theta: f64,
    /// xi_b (1/s^2), >= 0; omit to derive it from eqn 26. Paper 1946.1 (as printed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xi_b: Option<f64>,
    /// Q = [[q11, q12], [q12, q22]], positive definite. Default 274.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q11: Option<f64>,
    /// Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q12: Option<f64>,
    /// Default 0.00142439585654 (gives p22 = 2.4e-5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q22: Option<f64>,
    /// P given directly, `[[p11, p12], [p12, p22]]`, symmetric positive definite; excludes q11, q12, q22.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p: Option<[[f64; 2]; 2]>,
    /// Z1 used by the design, > 0; omit for w_p / w_m. Paper 1.1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z1: Option<f64>,
    /// Z2max of the design check, >= Z2min. Default 5.
    #[serde(default = "five")]
    pub z2_max: f64,
    /// C_p of eqn 32, in (0, 1). Default 0.66666.
    #[serde(default = "paper_c_p")]
    pub pressure_ratio_bound: f64,
}

/// A missing `[amfc]` table means the same as an empty one: xi_b from eqn 26 and Z1 = w_p / w_m
/// (the defaults for a user's own servo; the paper's scenarios give xi_b and z1 explicitly).
impl Default for AmfcFile {
    fn default() -> Self {
        AmfcFile {
            theta: hundred(),
            xi_b: None,
            q11: None,
            q12: None,
            q22: None,
            p: None,
            z1: None,
            z2_max: five(),
            pressure_ratio_bound: paper_c_p(),
        }
    }
}

/// `[pid]`: u = sat(kp e + ki ∫e dt - kd dv/dt).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidFile {
    /// Kp (mA/(m/s)), >= 0. Default 5.2175e5.
    #[serde(default = "paper_kp")]
    pub kp: f64,
    /// KI (mA/m), >= 0. Default 5.4550e4.
    #[serde(default = "paper_ki")]
    pub ki: f64,
    /// Kd (mA s^2/m), >= 0. Default 0.66736.
    #[serde(default = "paper_kd")]
    pub kd: f64,
    /// Integrator clamping while saturated. Default false.
    #[serde(default)]
    pub anti_windup: bool,
}

impl Default for PidFile {
    fn default() -> Self {
        PidFile {
            kp: paper_kp(),
            ki: paper_ki(),
            kd: paper_kd(),
            anti_windup: false,
        }
    }
}

/// `[open_loop]`: a constant current.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenLoopFile {
    /// The current (mA), finite; limited to +-current_limit_ma. Default 0.
    #[serde(default)]
    pub current_ma: f64,
}

/// `[simulation]`: the time grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationFile {
    /// RK4 step (s), > 0, <= duration_s, dividing it. Default 5e-5.
    #[serde(default = "paper_dt")]
    pub dt_s: f64,
    /// Duration (s), > 0. Default 0.2.
    #[serde(default = "paper_duration")]
    pub duration_s: f64,
    /// Controller period (s), a whole multiple of dt_s; default dt_s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_period_s: Option<f64>,
    /// `held` (default) or `per_stage`.
    #[serde(default = "held")]
    pub sampling: String,
    /// Write every n-th sample to CSV/MCAP/arrays (metrics always use every sample), >= 1. Default 1.
    #[serde(default = "one")]
    pub record_every: u64,
}

impl Default for SimulationFile {
    fn default() -> Self {
        SimulationFile {
            dt_s: paper_dt(),
            duration_s: paper_duration(),
            controller_period_s: None,
            sampling: held(),
            record_every: 1,
        }
    }
}

fn two() -> f64 {
    2.0
}
fn five() -> f64 {
    5.0
}
fn hundred() -> f64 {
    100.0
}
fn one() -> u64 {
    1
}
fn paper_c_p() -> f64 {
    0.66666
}
fn paper_kp() -> f64 {
    PidGains::paper().kp
}
fn paper_ki() -> f64 {
    PidGains::paper().ki
}
fn paper_kd() -> f64 {
    PidGains::paper().kd
}
fn paper_dt() -> f64 {
    50e-6
}
fn paper_duration() -> f64 {
    0.2
}
fn step_kind() -> String {
    "step".into()
}
fn held() -> String {
    "held".into()
}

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
                    "unknown controller {s:?}; expected one of {}",
                    ControllerKind::ALL.map(|k| k.name()).join(", ")
                ))
            })
    }
}

/// A dotted-path override of one scenario key.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted key, as in the file (`plant.mass_kg`).
    pub path: String,
    /// The new value.
    pub value: Value,
}

impl Override {
    /// Parses `key.path=value`. The value is read as a TOML value (`60`, `1e-3`, `inf`, `true`,
    /// `"held"`, `["model", "pid"]`); anything that is not one is taken as a string, so the
    /// scenario's own type check reports it.
    pub fn parse(assignment: &str) -> Result<Self> {
        let (path, raw) = assignment.split_once('=').ok_or_else(|| {
            Error::parse(format!("override {assignment:?} must be key.path=value"))
        })?;
        let path = path.trim();
        if path.is_empty() || path.split('.').any(|p| p.trim().is_empty()) {
            return Err(Error::parse(format!(
                "override {assignment:?}: the key must be a dotted path like plant.mass_kg"
            )));
        }
        let raw = raw.trim();
        let value = format!("v = {raw}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| Value::String(raw.to_string()));
        Ok(Override {
            path: path.to_string(),
            value,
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
    record_every: usize,
    /// The scenario's file mirror with every default written out ([`Scenario::to_file`]).
    file: ScenarioFile,
    /// The TOML table the scenario came from, with overrides applied: further overrides apply
    /// to the scenario as written (a key left out keeps meaning "the default").
    table: toml::Table,
    /// The AMFC design, computed once during validation when an AMFC controller is compared.
    design: Option<AmfcDesign>,
}

impl Scenario {
    /// Parses and validates a scenario text with no overrides; its name defaults to "scenario".
    pub fn from_toml_str(text: &str) -> Result<Self> {
        Self::parse(text, "scenario", &[])
    }

    /// Parses `text`, applies `overrides` in order, and validates. `default_name` is used when
    /// the file has no `name` key (the CLI passes the file's stem).
    pub fn parse(text: &str, default_name: &str, overrides: &[Override]) -> Result<Self> {
        let table = parse_table(text)?;
        Self::from_table(table, default_name, overrides)
    }

    /// The same scenario with `overrides` applied, validated again.
    pub fn with_overrides(&self, overrides: &[Override]) -> Result<Self> {
        let mut table = self.table.clone();
        if !table.contains_key("name") {
            table.insert("name".into(), Value::String(self.name.clone()));
        }
        Self::from_table(table, &self.name, overrides)
    }

    fn from_table(
        mut table: toml::Table,
        default_name: &str,
        overrides: &[Override],
    ) -> Result<Self> {
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let file: ScenarioFile = serde_path_to_error::deserialize(Value::Table(table.clone()))
            .map_err(|e| {
                let path = e.path().to_string();
                let inner = e.into_inner().message().to_string();
                if path.is_empty() || path == "." {
                    Error::parse(inner)
                } else {
                    Error::parse(format!("{path}: {inner}"))
                }
            })?;
        let mut scenario = Self::validate(file, default_name)?;
        scenario.table = table;
        Ok(scenario)
    }

    /// `file` with the defaults that have a value written out, for [`Scenario::to_file`].
    fn normalized(file: &ScenarioFile, scenario: &Scenario) -> ScenarioFile {
        let mut f = file.clone();
        f.name = Some(scenario.name.clone());
        f.controllers = Some(
            scenario
                .controllers
                .iter()
                .map(|k| k.name().to_string())
                .collect(),
        );
        if f.amfc.p.is_none() {
            if let LyapunovWeight::Q(q) = scenario.amfc.weight {
                f.amfc.q11 = Some(q[(0, 0)]);
                f.amfc.q12 = Some(q[(0, 1)]);
                f.amfc.q22 = Some(q[(1, 1)]);
            }
        }
        if let Reference::Step { start_s, .. } = scenario.reference {
            f.reference.start_s = Some(start_s);
        }
        if f.simulation.controller_period_s.is_none() {
            f.simulation.controller_period_s = Some(scenario.timing.controller_period_s());
        }
        f
    }

    /// Validates a [`ScenarioFile`] into a [`Scenario`].
    pub fn validate(file: ScenarioFile, default_name: &str) -> Result<Self> {
        let name = file
            .name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        if name.is_empty()
            || name.contains(['/', '\\'])
            || name.starts_with('.')
            || name.chars().any(char::is_control)
        {
            return Err(Error::Inconsistent {
                field: "name".into(),
                message: format!(
                    "must be a non-empty file name without '/', '\\', control characters or a leading '.' (got {name:?})"
                ),
            });
        }
        let controllers = match &file.controllers {
            None => vec![
                ControllerKind::Model,
                ControllerKind::Amfc,
                ControllerKind::Pid,
            ],
            Some(list) => {
                let mut out = Vec::with_capacity(list.len());
                for s in list {
                    let k: ControllerKind = s
                        .parse()
                        .map_err(|e: Error| Error::parse(format!("controllers: {e}")))?;
                    if out.contains(&k) {
                        return Err(Error::parse(format!("controllers: {s:?} is listed twice")));
                    }
                    out.push(k);
                }
                if out.is_empty() {
                    return Err(Error::parse(
                        "controllers: must name at least one controller",
                    ));
                }
                out
            }
        };
        let p = &file.plant;
        let params = ServoParams {
            piston_area_m2: p.piston_area_m2,
            viscous_damping_n_s_per_m: p.viscous_damping_n_s_per_m,
            leakage_m5_per_n_s: p.leakage_m5_per_n_s,
            flow_gain: p.flow_gain,
            current_limit_ma: p.current_limit_ma,
            mass_kg: p.mass_kg,
            supply_pressure_pa: p.supply_pressure_pa,
            total_volume_m3: p.total_volume_m3,
            bulk_modulus_pa: p.bulk_modulus_pa,
        };
        let l = &file.load;
        let load = LoadLaw {
            coefficient: l.coefficient,
            exponent: l.exponent,
            amplitude: l.amplitude,
            frequency_hz: l.frequency_hz,
        };
        let servo = Servo::new(params, load)?;
        let reference = reference_from_file(&file.reference)?;
        let model = ReferenceModel::second_order(
            file.model.natural_frequency_rad_per_s,
            file.model.damping_ratio,
        )?;
        let a = &file.amfc;
        let weight = match a.p {
            Some(p) => {
                if a.q11.is_some() || a.q12.is_some() || a.q22.is_some() {
                    return Err(Error::Inconsistent {
                        field: "amfc.p".into(),
                        message: "give either P (amfc.p) or Q (amfc.q11, q12, q22), not both"
                            .into(),
                    });
                }
                LyapunovWeight::P(Matrix2::new(p[0][0], p[0][1], p[1][0], p[1][1]))
            }
            None => {
                let q11 = check_finite("amfc.q11", a.q11.unwrap_or(274.0))?;
                let q12 = check_finite("amfc.q12", a.q12.unwrap_or(0.0))?;
                let q22 = check_finite("amfc.q22", a.q22.unwrap_or(PAPER_Q22))?;
                LyapunovWeight::Q(Matrix2::new(q11, q12, q12, q22))
            }
        };
        let amfc = AmfcSettings {
            theta: a.theta,
            xi_b: a.xi_b,
            weight,
            z1: a.z1,
            z2_max: a.z2_max,
            pressure_ratio_bound: a.pressure_ratio_bound,
        };
        amfc.validate()?;
        let pid = PidGains {
            kp: file.pid.kp,
            ki: file.pid.ki,
            kd: file.pid.kd,
        };
        Pid::new(pid, servo.params.current_limit_ma)?;
        ConstantCurrent::new(file.open_loop.current_ma, servo.params.current_limit_ma)?;
        let s = &file.simulation;
        let sampling = match s.sampling.as_str() {
            "held" => Sampling::Held,
            "per_stage" => Sampling::PerStage,
            other => {
                return Err(Error::parse(format!(
                "simulation.sampling: unknown value {other:?}; expected \"held\" or \"per_stage\""
            )))
            }
        };
        let mut timing = Timing {
            dt_s: s.dt_s,
            duration_s: s.duration_s,
            controller_substeps: 1,
            sampling,
        };
        timing.validate()?;
        if let Some(period) = s.controller_period_s {
            if !(period.is_finite() && period >= s.dt_s * (1.0 - 1e-9) && period <= s.duration_s) {
                return Err(Error::out_of_range(
                    "simulation.controller_period_s",
                    format!("in [dt_s, duration_s] = [{}, {}]", s.dt_s, s.duration_s),
                    period,
                ));
            }
            let ratio = period / s.dt_s;
            if (ratio - ratio.round()).abs() > 1e-9 * ratio.max(1.0) {
                return Err(Error::Inconsistent {
                    field: "simulation.controller_period_s".into(),
                    message: format!(
                        "must be a whole multiple of dt_s: {period} / {} = {ratio}",
                        s.dt_s
                    ),
                });
            }
            timing.controller_substeps = ratio.round() as usize;
            if timing.sampling == Sampling::PerStage && timing.controller_substeps != 1 {
                return Err(Error::Inconsistent {
                    field: "simulation.controller_period_s".into(),
                    message: "per_stage sampling recomputes u in every stage; it takes no controller period".into(),
                });
            }
        }
        if s.record_every == 0 {
            return Err(Error::out_of_range("simulation.record_every", ">= 1", 0.0));
        }
        let scenario = Scenario {
            name,
            description: file.description.clone(),
            controllers,
            servo,
            reference,
            model,
            amfc,
            pid,
            pid_anti_windup: file.pid.anti_windup,
            open_loop_current_ma: file.open_loop.current_ma,
            timing,
            record_every: usize::try_from(s.record_every).unwrap_or(usize::MAX),
            file: file.clone(),
            table: toml::Table::new(),
            design: None,
        };
        let normalized = Self::normalized(&file, &scenario);
        let scenario = Scenario {
            file: normalized,
            ..scenario
        };
        // The design depends on the plant too (Z2max >= Z2min, a solvable Lyapunov equation):
        // check it now, so an AMFC scenario that validates also runs.
        let mut scenario = scenario;
        if scenario
            .controllers
            .iter()
            .any(|k| matches!(k, ControllerKind::Amfc | ControllerKind::Hgmfc))
        {
            scenario.design = Some(scenario.compute_design()?);
        }
        Ok(scenario)
    }

    /// The scenario as TOML text, every key at its effective value (defaults written out);
    /// parsing it gives the same scenario.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.file).unwrap_or_default()
    }

    /// The scenario's file mirror with every default written out: the name, the controllers,
    /// Q (when P is not given), the step's start, the controller period. Keys whose absence
    /// has a meaning of its own stay absent: `amfc.xi_b` (derived from eqn 26), `amfc.z1`
    /// (w_p / w_m), `description`.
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
        Ok(Amfc::new(
            self.design()?.gains()?,
            law,
            self.model.dynamics(),
        ))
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

    /// Simulates one built-in controller in the paper's loop (its states integrated with the
    /// plant), giving every sample to `observer`, and returns its metrics. Errors from a failed
    /// run carry the time; the observer has then seen a partial run.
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
        Simulation::new(
            &plant,
            &self.model,
            &self.reference,
            controller,
            self.timing,
        )
        .run(observer)?;
        Ok(())
    }

    /// Simulates a discrete controller of the caller's (a user's own, or a built-in one from
    /// [`Scenario::controller`]) on the scenario's plant, sampled once per controller period, its
    /// output limited to the valve's range; returns the run's metrics.
    pub fn simulate_with<C: SampledController, O: Observer>(
        &self,
        controller: &mut C,
        observer: &mut O,
    ) -> Result<crate::metrics::Metrics> {
        /// The caller's controller, borrowed for the run.
        struct Borrowed<'c, C>(&'c mut C);
        impl<C: SampledController> SampledController for Borrowed<'_, C> {
            #[inline(always)]
            fn sample(&mut self, m: &crate::control::Measurement) -> Result<f64> {
                self.0.sample(m)
            }
        }
        let mut both = (MetricsObserver::new(), observer);
        let plant = self.plant();
        Simulation::new(
            &plant,
            &self.model,
            &self.reference,
            Borrowed(controller),
            self.timing,
        )
        .run_sampled(&mut both)?;
        finished_metrics(&both.0)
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

fn reference_from_file(r: &ReferenceFile) -> Result<Reference> {
    let require = |name: &str, v: Option<f64>| {
        v.ok_or_else(|| {
            Error::parse(format!(
                "reference.{name}: missing, and a {} reference needs it",
                r.kind
            ))
        })
    };
    let reject = |names: &[(&str, Option<f64>)]| -> Result<()> {
        for (n, v) in names {
            if v.is_some() {
                return Err(Error::parse(format!(
                    "reference.{n}: not used by a {} reference",
                    r.kind
                )));
            }
        }
        Ok(())
    };
    let reference = match r.kind.as_str() {
        "step" => {
            reject(&[
                ("rate_m_per_s2", r.rate_m_per_s2),
                ("offset_m_per_s", r.offset_m_per_s),
                ("amplitude_m_per_s", r.amplitude_m_per_s),
                ("frequency_hz", r.frequency_hz),
            ])?;
            Reference::Step {
                velocity_m_per_s: require("velocity_m_per_s", r.velocity_m_per_s)?,
                start_s: r.start_s.unwrap_or(0.0),
            }
        }
        "ramp" => {
            reject(&[
                ("start_s", r.start_s),
                ("offset_m_per_s", r.offset_m_per_s),
                ("amplitude_m_per_s", r.amplitude_m_per_s),
                ("frequency_hz", r.frequency_hz),
            ])?;
            Reference::Ramp {
                rate_m_per_s2: require("rate_m_per_s2", r.rate_m_per_s2)?,
                velocity_m_per_s: require("velocity_m_per_s", r.velocity_m_per_s)?,
            }
        }
        "sine" => {
            reject(&[
                ("velocity_m_per_s", r.velocity_m_per_s),
                ("start_s", r.start_s),
                ("rate_m_per_s2", r.rate_m_per_s2),
            ])?;
            Reference::Sine {
                offset_m_per_s: require("offset_m_per_s", r.offset_m_per_s)?,
                amplitude_m_per_s: require("amplitude_m_per_s", r.amplitude_m_per_s)?,
                frequency_hz: require("frequency_hz", r.frequency_hz)?,
            }
        }
        other => {
            return Err(Error::parse(format!(
                "reference.kind: unknown value {other:?}; expected \"step\", \"ramp\" or \"sine\""
            )))
        }
    };
    reference.validate()?;
    let nominal = reference.nominal_m_per_s();
    // The metrics are of y = v / r: a zero (or subnormally small) r would make them infinite.
    if !(nominal.abs() >= 1e-9) {
        let field = if r.kind == "sine" {
            "reference.offset_m_per_s"
        } else {
            "reference.velocity_m_per_s"
        };
        return Err(Error::out_of_range(
            field,
            "at least 1e-9 m/s in magnitude (the metrics are of y = v / r)",
            nominal,
        ));
    }
    Ok(reference)
}

/// Parses TOML text into a table; a syntax error gives its 1-based line and column.
fn parse_table(text: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let (line, column) = match e.span() {
            Some(span) => {
                let (l, c) = line_column(text, span.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        Error::Parse {
            line,
            column,
            message: e.message().trim().to_string(),
        }
    })
}

/// 1-based line and column (in characters) of byte `offset` in `text`.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

fn apply_override(table: &mut toml::Table, o: &Override) -> Result<()> {
    let parts: Vec<&str> = o.path.split('.').map(str::trim).collect();
    let (last, parents) = parts
        .split_last()
        .expect("Override::parse guarantees a non-empty path");
    let mut current = table;
    for (i, part) in parents.iter().enumerate() {
        let entry = current
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(toml::Table::new()));
        current = match entry {
            Value::Table(t) => t,
            _ => {
                return Err(Error::parse(format!(
                    "override {}: {} is a value, not a table",
                    o.path,
                    parts[..=i].join(".")
                )))
            }
        };
    }
    current.insert(last.to_string(), o.value.clone());
    Ok(())
}

/// Formats an error for a user, naming the file: `path:line:column: message` for a syntax error,
/// `path: message` otherwise. The CLI and Python both print this.
pub fn describe_error(origin: &str, err: &Error) -> String {
    match err {
        Error::Parse {
            line: Some(l),
            column: Some(c),
            message,
        } => format!("{origin}:{l}:{c}: {message}"),
        other => format!("{origin}: {other}"),
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;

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
        assert!(msg.contains("control characters"), "{msg}");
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
        let values = s.scalar_values();
        let get = |k: &str| {
            values
                .iter()
                .find(|(key, _)| key == k)
                .map(|(_, v)| v.clone())
        };
        assert_eq!(get("plant.mass_kg"), Some(Value::Float(53.4)));
        assert_eq!(
            get("simulation.controller_period_s"),
            Some(Value::Float(5e-5))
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
