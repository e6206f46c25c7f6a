//! The one validation of a scenario: [`ScenarioFile`] -> [`Scenario`], every value typed and
//! checked, with messages that name the key, the bound and the value.

use std::path::{Path, PathBuf};

use nalgebra::Matrix2;

use super::file::{
    ExternalForceFile, LoadFile, ObserverFile, ReferenceFile, SensorFile, ValveFile,
};
use super::{ControllerKind, Scenario, ScenarioFile};
use crate::control::{ConstantCurrent, Pid, PidGains};
use crate::design::{AmfcSettings, LyapunovWeight, PAPER_Q22};
use crate::error::{check_finite, check_non_negative, check_positive, Error, Num, Result};
use crate::model::{ModelMatrices, ReferenceModel};
use crate::plant::{FirstOrderSpool, LoadLaw, SecondOrderSpool, Servo, ServoParams, ValveModel};
use crate::reference::Reference;
use crate::sensor::{AccelerationSensor, SensorSpec};
use crate::sim::{Sampling, Timing};
use crate::state_observer::{
    bandwidth_window, check_bandwidth, input_gain, kalman_design, servo_model,
    velocity_noise_std_m_per_s, ObserverKind, ObserverSpec, Source,
};
use crate::table::{TableKeys, TimeTable};

impl Scenario {
    /// `file` with the defaults that have a value written out, for [`Scenario::to_file`]. The
    /// controller period stays absent when it is dt: that default is a relation, which an
    /// override of dt must keep.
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
        match &scenario.reference {
            Reference::Step { start_s, .. } => f.reference.start_s = Some(*start_s),
            // A table is written inline, so the TOML stands alone (an FMU's resources, a copy
            // sent elsewhere): the file's points, not its name.
            Reference::Table(t) => {
                f.reference.file = None;
                f.reference.times_s = Some(t.times_s().to_vec());
                f.reference.values_m_per_s = Some(t.values().to_vec());
            }
            _ => {}
        }
        let load = &scenario.servo.load;
        match load.coefficient_table() {
            None => {
                f.load.coefficient = Some(load.coefficient);
                f.load.amplitude = Some(load.amplitude);
                f.load.frequency_hz = Some(load.frequency_hz);
            }
            Some(t) => {
                f.load.file = None;
                f.load.times_s = Some(t.times_s().to_vec());
                f.load.coefficients = Some(t.values().to_vec());
            }
        }
        f.load.external_force = load.external_force_table().map(|t| ExternalForceFile {
            times_s: Some(t.times_s().to_vec()),
            values_n: Some(t.values().to_vec()),
            file: None,
        });
        // An ideal loop writes neither table (absent means ideal, so the paper's scenarios keep
        // their TOML); a real loop writes both, every key at its effective value.
        if scenario.is_ideal_loop() {
            f.valve = None;
            f.sensor = None;
        } else {
            f.valve = Some(valve_file(&scenario.valve));
            f.sensor = Some(sensor_file(file.sensor.as_ref(), &scenario.sensor));
        }
        // The observer's table: its kind and the keys given (a default stays absent, so that
        // it follows the sensor and the plant); none unless the sensor names it.
        f.observer = match scenario.sensor.acceleration {
            AccelerationSensor::Observer(spec) => Some(ObserverFile {
                kind: Some(spec.kind().name().into()),
                ..file.observer.clone().unwrap_or_default()
            }),
            _ => None,
        };
        // T_f = 0 is the paper's PID: written only when it filters, so that 0 and absent are
        // one value and the paper's TOML stays as it was.
        f.pid.derivative_filter_time_constant_s =
            Some(scenario.pid_derivative_filter_time_constant_s).filter(|t_f| *t_f > 0.0);
        f
    }

    /// Validates a [`ScenarioFile`] into a [`Scenario`]; a table `file` key is read relative to
    /// the current directory.
    pub fn validate(file: ScenarioFile, default_name: &str) -> Result<Self> {
        Self::validate_with(file, default_name, &mut TableFiles::default())
    }

    /// [`Scenario::validate`] with the table files read through `tables` (their base directory,
    /// and the tables read before, reused while the same file is named).
    pub(crate) fn validate_with(
        file: ScenarioFile,
        default_name: &str,
        tables: &mut TableFiles,
    ) -> Result<Self> {
        let name = file
            .name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        check_name(&name, file.name.is_some())?;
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
                        return Err(Error::parse(format!(
                            "controllers: {} is listed twice",
                            crate::echo::quoted(s)
                        )));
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
        let load = load_from_file(&file.load, tables)?;
        let servo = Servo::new(params, load)?;
        let reference = reference_from_file(&file.reference, tables)?;
        let model = ReferenceModel::second_order(
            file.model.natural_frequency_rad_per_s,
            file.model.damping_ratio,
        )?;
        check_command_fits_the_model(&reference, &model)?;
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
        let expected_warnings = crate::design::warning::expected_warning_ids(
            a.expect_warnings.as_deref().unwrap_or_default(),
        )?;
        let pid = PidGains {
            kp: file.pid.kp,
            ki: file.pid.ki,
            kd: file.pid.kd,
        };
        Pid::new(pid, servo.params.current_limit_ma)?;
        let pid_filter = check_non_negative(
            "pid.derivative_filter_time_constant_s",
            file.pid.derivative_filter_time_constant_s.unwrap_or(0.0),
        )?;
        ConstantCurrent::new(file.open_loop.current_ma, servo.params.current_limit_ma)?;
        let s = &file.simulation;
        let sampling = match s.sampling.as_str() {
            "held" => Sampling::Held,
            "per_stage" => Sampling::PerStage,
            other => {
                return Err(Error::parse(format!(
                    "simulation.sampling: unknown value {}; expected \"held\" or \"per_stage\"",
                    crate::echo::quoted(other)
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
        if s.record_every < 1 {
            return Err(Error::out_of_range(
                "simulation.record_every",
                ">= 1",
                s.record_every as f64,
            ));
        }
        if let Reference::Step { start_s, .. } = reference {
            // A step at or after the end leaves the whole run before it: nothing to measure.
            if !(start_s < timing.duration_s) {
                return Err(Error::out_of_range(
                    "reference.start_s",
                    format!(
                        "< simulation.duration_s = {} (a step at or after the end of the run leaves nothing after it)",
                        Num(timing.duration_s)
                    ),
                    start_s,
                ));
            }
        }
        let valve = valve_from_file(file.valve.as_ref(), &timing)?;
        let sensor = sensor_from_file(
            file.sensor.as_ref(),
            file.observer.as_ref(),
            &timing,
            &ObserverContext {
                servo: &servo,
                w_m_rad_per_s: model.natural_frequency_rad_per_s(),
                r_m_per_s: reference.nominal_m_per_s(),
            },
        )?;
        if timing.sampling == Sampling::PerStage && !(valve.is_ideal() && sensor.is_ideal()) {
            return Err(Error::Inconsistent {
                field: "simulation.sampling".into(),
                message: "per_stage has no sampled sensor reading: a [valve] or [sensor] other than the ideal needs sampling = \"held\"".into(),
            });
        }
        if timing.sampling == Sampling::PerStage && pid_filter > 0.0 {
            return Err(Error::Inconsistent {
                field: "simulation.sampling".into(),
                message: "per_stage has no sampled loop: pid.derivative_filter_time_constant_s > 0 filters from sample to sample and needs sampling = \"held\"".into(),
            });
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
            pid_derivative_filter_time_constant_s: pid_filter,
            open_loop_current_ma: file.open_loop.current_ma,
            timing,
            valve,
            sensor,
            record_every: usize::try_from(s.record_every).unwrap_or(usize::MAX), // >= 1 here
            expected_warnings,
            file: file.clone(),
            table: toml::Table::new(),
            tables: tables.finish(),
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
}

/// Refuses a command so large that the reference model's states overflow f64
/// ([`ReferenceModel::max_command_m_per_s`]): the model would be NaN, and the controllers that
/// follow it would follow nothing. Names the key that sets the command's peak.
fn check_command_fits_the_model(reference: &Reference, model: &ReferenceModel) -> Result<()> {
    let bound = model.max_command_m_per_s();
    let (key, value, peak) = match reference {
        Reference::Step {
            velocity_m_per_s, ..
        }
        | Reference::Ramp {
            velocity_m_per_s, ..
        } => (
            "reference.velocity_m_per_s".to_string(),
            *velocity_m_per_s,
            velocity_m_per_s.abs(),
        ),
        Reference::Sine {
            offset_m_per_s,
            amplitude_m_per_s,
            ..
        } => {
            let peak = offset_m_per_s.abs() + amplitude_m_per_s;
            if offset_m_per_s.abs() > amplitude_m_per_s.abs() {
                (
                    "reference.offset_m_per_s".to_string(),
                    *offset_m_per_s,
                    peak,
                )
            } else {
                (
                    "reference.amplitude_m_per_s".to_string(),
                    *amplitude_m_per_s,
                    peak,
                )
            }
        }
        Reference::Table(t) => {
            let i = t.values().iter().enumerate().fold(0, |m, (i, x)| {
                if x.abs() > t.values()[m].abs() {
                    i
                } else {
                    m
                }
            });
            (
                format!("reference.values_m_per_s[{i}]"),
                t.values()[i],
                t.values()[i].abs(),
            )
        }
    };
    if peak <= bound {
        return Ok(());
    }
    Err(Error::out_of_range(
        key,
        format!(
            "at most {} m/s in magnitude{}: beyond it the reference model (model.natural_frequency_rad_per_s = {}, model.damping_ratio = {}) overflows f64 (docs/scenario.md, [reference])",
            crate::format::significant(down_to_3_digits(bound), 3, 0..0),
            if matches!(reference, Reference::Sine { .. }) {
                " (|offset| + amplitude)"
            } else {
                ""
            },
            Num(model.natural_frequency_rad_per_s()),
            Num(model.damping_ratio())
        ),
        value,
    ))
}

/// `x` (> 0) rounded down to 3 significant digits, so that a bound said "at most x" holds for
/// the number printed.
fn down_to_3_digits(x: f64) -> f64 {
    let unit = 10f64.powi(x.log10().floor() as i32 - 2);
    (x / unit).floor() * unit
}

/// The longest scenario name (characters, all ASCII). Output files add at most 23 bytes to it
/// (`<name>-realtime-open_loop.csv`; `<name>-<controller>.csv`, `<name>.mcap`, `<name>.svg`,
/// `<name>-realtime-lateness.svg`, the FMU's `amfc_<name>_controller_hgmfc`), and the hidden
/// temporary files beside them are short, so every file name stays far below the 255 bytes
/// file systems allow.
pub const MAX_NAME_CHARS: usize = 128;

/// A scenario name names output files: 1 to [`MAX_NAME_CHARS`] of the portable file name
/// characters `A-Z a-z 0-9 - _ .`, not starting with `.` (hidden) or `-` (read as an option).
/// `given` is false when the name is the default (the file's stem), which the message says.
fn check_name(name: &str, given: bool) -> Result<()> {
    let chars = name.chars().count();
    let bad = name
        .chars()
        .enumerate()
        .find(|(_, c)| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')));
    let problem = if name.trim().is_empty() {
        "is empty or blank".to_string()
    } else if name.trim() != name {
        "has leading or trailing whitespace".to_string()
    } else if chars > MAX_NAME_CHARS {
        format!("is {chars} characters long")
    } else if let Some((i, c)) = bad {
        format!("contains {c:?} (character {})", i + 1)
    } else if name.starts_with(['.', '-']) {
        format!("starts with {:?}", name.chars().next().unwrap_or('.'))
    } else {
        return Ok(());
    };
    let shown: String = if chars > 40 {
        name.chars().take(24).chain("...".chars()).collect()
    } else {
        name.to_string()
    };
    let rule = format!(
        "a name must be 1 to {MAX_NAME_CHARS} of the characters A-Z, a-z, 0-9, '-', '_', '.', not starting with '.' or '-', because it names the output files (<name>-<controller>.csv, <name>.mcap)"
    );
    Err(Error::Inconsistent {
        field: "name".into(),
        message: if given {
            format!("{shown:?} {problem}; {rule}")
        } else {
            format!(
                "the file's stem {shown:?}, the name when the file sets none, {problem}; set `name` in the file ({rule})"
            )
        },
    })
}

/// The table files of a scenario: the directory a `file` key is relative to (None: the current
/// directory), the tables read by an earlier validation of the same scenario (reused while an
/// override keeps the file, so a sweep reads each file once), and those this one used.
#[derive(Debug, Clone, Default)]
pub(crate) struct TableFiles {
    /// The scenario file's directory.
    pub base_dir: Option<PathBuf>,
    /// Tables read before: (key, resolved path, table).
    pub previous: Vec<(&'static str, PathBuf, TimeTable)>,
    /// Tables this validation used.
    used: Vec<(&'static str, PathBuf, TimeTable)>,
}

/// A table file a scenario read ([`Scenario::table_files`]): the key that named it, the path it
/// was read from (relative to the scenario's directory as when read) and its points. What a copy
/// of the scenario sent elsewhere (a pickle, a Dask worker) carries with its text, so it needs
/// none of the files there ([`Scenario::parse_with_tables`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TableFile {
    /// The key that named the file: `reference.file`, `load.file` or
    /// `load.external_force.file`.
    pub key: String,
    /// The path read.
    pub path: PathBuf,
    /// Its points.
    pub table: TimeTable,
}

/// The keys that name a table file, as [`TableFiles`] keeps them.
const TABLE_FILE_KEYS: [&str; 3] = ["reference.file", "load.file", "load.external_force.file"];

impl TableFiles {
    /// Table files relative to `base_dir`.
    pub fn in_dir(base_dir: Option<&Path>) -> Self {
        TableFiles {
            base_dir: base_dir.map(Path::to_path_buf),
            ..TableFiles::default()
        }
    }

    /// Table files relative to `base_dir`, with `tables` read before: a `file` key naming one
    /// of them (the same key and path) takes its points, and the file is not read.
    pub fn with_tables(base_dir: Option<&Path>, tables: &[TableFile]) -> Result<Self> {
        let mut files = Self::in_dir(base_dir);
        for t in tables {
            let key = TABLE_FILE_KEYS
                .into_iter()
                .find(|k| *k == t.key)
                .ok_or_else(|| {
                    Error::parse(format!(
                        "a table file's key must be one of {} (got {})",
                        TABLE_FILE_KEYS.join(", "),
                        crate::echo::quoted(&t.key)
                    ))
                })?;
            files.previous.push((key, t.path.clone(), t.table.clone()));
        }
        Ok(files)
    }

    /// The tables read, as [`TableFile`]s.
    pub fn tables(&self) -> Vec<TableFile> {
        self.previous
            .iter()
            .map(|(key, path, table)| TableFile {
                key: (*key).to_string(),
                path: path.clone(),
                table: table.clone(),
            })
            .collect()
    }

    /// The tables used, kept for the next validation (`previous`), and the base directory.
    fn finish(&mut self) -> TableFiles {
        TableFiles {
            base_dir: self.base_dir.clone(),
            previous: std::mem::take(&mut self.used),
            used: Vec::new(),
        }
    }

    /// The table of the CSV `file` named by the key `key`, with the header of `columns`:
    /// read through [`crate::files::read_text`] (capped at 10 MiB, regular files only) relative
    /// to the base directory, or taken from a validation before that read the same file.
    fn read(&mut self, key: &'static str, file: &str, columns: TableKeys<'_>) -> Result<TimeTable> {
        let path = match &self.base_dir {
            Some(dir) if !dir.as_os_str().is_empty() => dir.join(file),
            _ => PathBuf::from(file),
        };
        let known = self
            .previous
            .iter()
            .chain(&self.used)
            .find(|(k, p, _)| *k == key && *p == path)
            .map(|(_, _, t)| t.clone());
        let table = match known {
            Some(t) => t,
            None => {
                let shown = crate::echo::clip(&path.display().to_string()).into_owned();
                let text = crate::files::read_text(&path, "table file").map_err(|e| match e {
                    Error::Parse { message, .. } => {
                        let why = message
                            .strip_prefix("cannot read table file: ")
                            .unwrap_or(&message);
                        Error::parse(format!("{key}: cannot read {shown}: {why}"))
                    }
                    other => other,
                })?;
                TimeTable::from_csv(&text, &shown, columns).map_err(|e| match e {
                    Error::Parse { message, .. } => Error::parse(format!("{key}: {message}")),
                    other => other,
                })?
            }
        };
        if !self.used.iter().any(|(k, p, _)| *k == key && *p == path) {
            self.used.push((key, path, table.clone()));
        }
        Ok(table)
    }
}

/// Rejects the keys of `present` (name, given) that `kind`'s `uses` does not list, in order:
/// `{table}.{name}: not used by a {kind} {what}`.
fn reject_unused(
    table: &str,
    kind: &str,
    what: &str,
    present: &[(&str, bool)],
    uses: &[&str],
) -> Result<()> {
    for (name, given) in present {
        if *given && !uses.contains(name) {
            return Err(Error::parse(format!(
                "{table}.{name}: not used by a {kind} {what}"
            )));
        }
    }
    Ok(())
}

/// A table given inline (`times_key` and `values_key`) or as a CSV `file` (one of the two forms,
/// not both): the keys are `{table}.times_s`, `{table}.{values}` and `{table}.file`.
#[allow(clippy::too_many_arguments)]
fn table_from(
    tables: &mut TableFiles,
    keys: [&'static str; 3],
    kind: &str,
    times: Option<&Vec<f64>>,
    values: Option<&Vec<f64>>,
    file: Option<&String>,
    csv_value_column: &str,
) -> Result<TimeTable> {
    let [times_key, values_key, file_key] = keys;
    match (times, values, file) {
        (None, None, Some(f)) => tables.read(
            file_key,
            f,
            TableKeys {
                times: "t_s",
                values: csv_value_column,
            },
        ),
        (Some(_), _, Some(_)) | (_, Some(_), Some(_)) => Err(Error::parse(format!(
            "{file_key}: give either {file_key} or {times_key} and {values_key}, not both"
        ))),
        (Some(t), Some(v), None) => TimeTable::new(
            t.clone(),
            v.clone(),
            TableKeys {
                times: times_key,
                values: values_key,
            },
        ),
        (Some(_), None, None) => Err(Error::parse(format!(
            "{values_key}: missing, and a {kind} needs it with {times_key}"
        ))),
        (None, Some(_), None) => Err(Error::parse(format!(
            "{times_key}: missing, and a {kind} needs it with {values_key}"
        ))),
        (None, None, None) => Err(Error::parse(format!(
            "{times_key}: missing, and a {kind} needs it and {values_key} (or {file_key}, a CSV file)"
        ))),
    }
}

/// The load law of `[load]`: the power law of eqn 45 or a coefficient table, with the external
/// force of `[load.external_force]`.
fn load_from_file(l: &LoadFile, tables: &mut TableFiles) -> Result<LoadLaw> {
    let kind = l.kind.as_deref().unwrap_or("power_law");
    let present = [
        ("coefficient", l.coefficient.is_some()),
        ("amplitude", l.amplitude.is_some()),
        ("frequency_hz", l.frequency_hz.is_some()),
        ("times_s", l.times_s.is_some()),
        ("coefficients", l.coefficients.is_some()),
        ("file", l.file.is_some()),
    ];
    let mut law = match kind {
        "power_law" => {
            reject_unused(
                "load",
                kind,
                "load",
                &present,
                &["coefficient", "amplitude", "frequency_hz"],
            )?;
            LoadLaw {
                coefficient: l.coefficient.ok_or_else(|| {
                    Error::parse("load.coefficient: missing, and a power_law load needs it")
                })?,
                exponent: l.exponent,
                amplitude: l.amplitude.unwrap_or(0.0),
                frequency_hz: l.frequency_hz.unwrap_or(0.0),
                ..LoadLaw::quadratic(0.0)
            }
        }
        "table" => {
            reject_unused(
                "load",
                kind,
                "load",
                &present,
                &["times_s", "coefficients", "file"],
            )?;
            let table = table_from(
                tables,
                ["load.times_s", "load.coefficients", "load.file"],
                "table load",
                l.times_s.as_ref(),
                l.coefficients.as_ref(),
                l.file.as_ref(),
                "coefficient",
            )?;
            if let Some(i) = table.values().iter().position(|c| *c < 0.0) {
                let at = match &l.file {
                    Some(f) => format!("load.file: {f}, data row {}: coefficient", i + 1),
                    None => format!("load.coefficients[{i}]"),
                };
                return Err(Error::out_of_range(
                    at,
                    ">= 0 (the load opposes the motion)",
                    table.values()[i],
                ));
            }
            LoadLaw::from_table(table, l.exponent)
        }
        other => {
            return Err(Error::parse(format!(
                "load.kind: unknown value {}; expected \"power_law\" or \"table\"",
                crate::echo::quoted(other)
            )))
        }
    };
    if let Some(f) = &l.external_force {
        let table = table_from(
            tables,
            [
                "load.external_force.times_s",
                "load.external_force.values_n",
                "load.external_force.file",
            ],
            "[load.external_force] table",
            f.times_s.as_ref(),
            f.values_n.as_ref(),
            f.file.as_ref(),
            "f_n",
        )?;
        law = law.with_external_force(table);
    }
    Ok(law)
}

fn reference_from_file(r: &ReferenceFile, tables: &mut TableFiles) -> Result<Reference> {
    let require = |name: &str, v: Option<f64>| {
        v.ok_or_else(|| {
            Error::parse(format!(
                "reference.{name}: missing, and a {} reference needs it",
                r.kind
            ))
        })
    };
    let present = [
        ("velocity_m_per_s", r.velocity_m_per_s.is_some()),
        ("start_s", r.start_s.is_some()),
        ("rate_m_per_s2", r.rate_m_per_s2.is_some()),
        ("offset_m_per_s", r.offset_m_per_s.is_some()),
        ("amplitude_m_per_s", r.amplitude_m_per_s.is_some()),
        ("frequency_hz", r.frequency_hz.is_some()),
        ("times_s", r.times_s.is_some()),
        ("values_m_per_s", r.values_m_per_s.is_some()),
        ("file", r.file.is_some()),
    ];
    let reject = |uses: &[&str]| reject_unused("reference", &r.kind, "reference", &present, uses);
    let reference = match r.kind.as_str() {
        "step" => {
            reject(&["velocity_m_per_s", "start_s"])?;
            Reference::Step {
                velocity_m_per_s: require("velocity_m_per_s", r.velocity_m_per_s)?,
                start_s: r.start_s.unwrap_or(0.0),
            }
        }
        "ramp" => {
            reject(&["rate_m_per_s2", "velocity_m_per_s"])?;
            Reference::Ramp {
                rate_m_per_s2: require("rate_m_per_s2", r.rate_m_per_s2)?,
                velocity_m_per_s: require("velocity_m_per_s", r.velocity_m_per_s)?,
            }
        }
        "sine" => {
            reject(&["offset_m_per_s", "amplitude_m_per_s", "frequency_hz"])?;
            Reference::Sine {
                offset_m_per_s: require("offset_m_per_s", r.offset_m_per_s)?,
                amplitude_m_per_s: require("amplitude_m_per_s", r.amplitude_m_per_s)?,
                frequency_hz: require("frequency_hz", r.frequency_hz)?,
            }
        }
        "table" => {
            reject(&["times_s", "values_m_per_s", "file"])?;
            Reference::Table(table_from(
                tables,
                [
                    "reference.times_s",
                    "reference.values_m_per_s",
                    "reference.file",
                ],
                "table reference",
                r.times_s.as_ref(),
                r.values_m_per_s.as_ref(),
                r.file.as_ref(),
                "r_m_per_s",
            )?)
        }
        other => {
            return Err(Error::parse(format!(
            "reference.kind: unknown value {}; expected \"step\", \"ramp\", \"sine\" or \"table\"",
            crate::echo::quoted(other)
        )))
        }
    };
    reference.validate()?;
    let nominal = reference.nominal_m_per_s();
    // The metrics are of y = v / r: a zero (or subnormally small) r would make them infinite.
    if !(nominal.abs() >= 1e-9) {
        let (field, bound) = match (&reference, &r.file) {
            (Reference::Table(t), None) => (
                format!("reference.values_m_per_s[{}]", t.values().len() - 1),
                "at least 1e-9 m/s in magnitude: a table's last value is the nominal r (the metrics are of y = v / r)",
            ),
            (Reference::Table(_), Some(f)) => (
                format!("reference.file: {f}: the last r_m_per_s"),
                "at least 1e-9 m/s in magnitude: a table's last value is the nominal r (the metrics are of y = v / r)",
            ),
            (Reference::Sine { .. }, _) => (
                "reference.offset_m_per_s".to_string(),
                "at least 1e-9 m/s in magnitude (the metrics are of y = v / r)",
            ),
            _ => (
                "reference.velocity_m_per_s".to_string(),
                "at least 1e-9 m/s in magnitude (the metrics are of y = v / r)",
            ),
        };
        return Err(Error::out_of_range(field, bound, nominal));
    }
    Ok(reference)
}

/// The valve of `[valve]` (absent: ideal), its keys checked against its model and RK4's step.
fn valve_from_file(v: Option<&ValveFile>, timing: &Timing) -> Result<ValveModel> {
    let Some(v) = v else {
        return Ok(ValveModel::Ideal);
    };
    let keys = [
        ("time_constant_s", v.time_constant_s),
        ("natural_frequency_rad_per_s", v.natural_frequency_rad_per_s),
        ("damping_ratio", v.damping_ratio),
    ];
    let uses: &[&str] = match v.model.as_str() {
        "ideal" => &[],
        "first_order" => &["time_constant_s"],
        "second_order" => &["natural_frequency_rad_per_s", "damping_ratio"],
        other => {
            return Err(Error::parse(format!(
                "valve.model: unknown value {}; expected \"ideal\", \"first_order\" or \"second_order\"",
                crate::echo::quoted(other)
            )))
        }
    };
    for (key, value) in keys {
        match (uses.contains(&key), value) {
            (false, Some(_)) => {
                return Err(Error::parse(format!(
                    "valve.{key}: not used by a{} {} valve",
                    if v.model == "ideal" { "n" } else { "" },
                    v.model
                )))
            }
            (true, None) => {
                return Err(Error::parse(format!(
                    "valve.{key}: missing, and a {} valve needs it",
                    v.model
                )))
            }
            _ => {}
        }
    }
    let valve = match v.model.as_str() {
        "first_order" => {
            ValveModel::FirstOrder(FirstOrderSpool::new(v.time_constant_s.unwrap_or(f64::NAN))?)
        }
        "second_order" => ValveModel::SecondOrder(SecondOrderSpool::new(
            v.natural_frequency_rad_per_s.unwrap_or(f64::NAN),
            v.damping_ratio.unwrap_or(f64::NAN),
        )?),
        _ => ValveModel::Ideal,
    };
    valve.validate(timing.dt_s)?;
    Ok(valve)
}

/// What the observer's defaults are computed from: the servo (b0, the nominal model), the
/// reference model's w_m and the command's nominal value (the design rule).
struct ObserverContext<'a> {
    servo: &'a crate::plant::Servo,
    w_m_rad_per_s: f64,
    r_m_per_s: f64,
}

/// The sensors of `[sensor]` (absent: ideal): the delay a whole number of controller periods,
/// each acceleration key only with the source that uses it, and the observer of `[observer]`
/// (which only `acceleration = "observer"` may have, unless it is empty).
fn sensor_from_file(
    f: Option<&SensorFile>,
    observer: Option<&ObserverFile>,
    timing: &Timing,
    ctx: &ObserverContext<'_>,
) -> Result<SensorSpec> {
    let observer = observer.filter(|o| !o.is_empty());
    let not_observer = |acceleration: &str| {
        Error::Inconsistent {
        field: "observer".into(),
        message: format!(
            "an [observer] table with keys is used only with sensor.acceleration = \"observer\" (here \"{acceleration}\")"
        ),
    }
    };
    let Some(f) = f else {
        if observer.is_some() {
            return Err(not_observer("plant"));
        }
        return Ok(SensorSpec::ideal());
    };
    let delay = check_non_negative("sensor.delay_s", f.delay_s)?;
    if delay > timing.duration_s {
        return Err(Error::out_of_range(
            "sensor.delay_s",
            format!("<= simulation.duration_s = {}", Num(timing.duration_s)),
            delay,
        ));
    }
    let period = timing.controller_period_s();
    let ratio = delay / period;
    if (ratio - ratio.round()).abs() > 1e-9 * ratio.max(1.0) {
        return Err(Error::Inconsistent {
            field: "sensor.delay_s".into(),
            message: format!(
                "must be a whole number of controller periods: {} / simulation.controller_period_s = {} / {} = {ratio}",
                Num(delay),
                Num(delay),
                Num(period)
            ),
        });
    }
    let delay_periods = ratio.round() as usize;
    let source = f.acceleration.as_str();
    let known = [
        "plant",
        "differentiate",
        "differentiate2",
        "observer",
        "accelerometer",
    ];
    if !known.contains(&source) {
        return Err(Error::parse(format!(
            "sensor.acceleration: unknown value {}; expected \"plant\", \"differentiate\", \"differentiate2\", \"observer\" or \"accelerometer\"",
            crate::echo::quoted(source)
        )));
    }
    for (key, given, uses) in [
        (
            "differentiator_time_constant_s",
            f.differentiator_time_constant_s.is_some(),
            &["differentiate", "differentiate2"][..],
        ),
        (
            "accelerometer_noise_std_m_per_s2",
            f.accelerometer_noise_std_m_per_s2.is_some(),
            &["accelerometer"][..],
        ),
        (
            "accelerometer_bandwidth_rad_per_s",
            f.accelerometer_bandwidth_rad_per_s.is_some(),
            &["accelerometer"][..],
        ),
    ] {
        if given && !uses.contains(&source) {
            return Err(Error::parse(format!(
                "sensor.{key}: not used with acceleration = \"{source}\""
            )));
        }
    }
    if source != "observer" && observer.is_some() {
        return Err(not_observer(source));
    }
    let tau = f.differentiator_time_constant_s.unwrap_or(0.0);
    let acceleration = match source {
        "differentiate" => AccelerationSensor::Differentiate {
            time_constant_s: tau,
        },
        "differentiate2" => AccelerationSensor::Differentiate2 {
            time_constant_s: tau,
        },
        "accelerometer" => AccelerationSensor::Accelerometer {
            noise_std_m_per_s2: f.accelerometer_noise_std_m_per_s2.unwrap_or(0.0),
            bandwidth_rad_per_s: f.accelerometer_bandwidth_rad_per_s.unwrap_or(0.0),
        },
        "observer" => AccelerationSensor::Observer(observer_spec(
            &observer.cloned().unwrap_or_default(),
            f,
            delay_periods,
            period,
            ctx,
        )?),
        _ => AccelerationSensor::Plant,
    };
    let spec = SensorSpec {
        delay_periods,
        velocity_noise_std_m_per_s: f.velocity_noise_std_m_per_s,
        seed: f.seed,
        velocity_resolution_m_per_s: f.velocity_resolution_m_per_s,
        acceleration,
    };
    spec.validate()?;
    Ok(spec)
}

/// The observer of `[observer]`, its defaults computed: w_o from the design rule, b0 from the
/// linearisation at the command's nominal value, the Kalman filter's sigma from the sensor.
fn observer_spec(
    o: &ObserverFile,
    sensor: &SensorFile,
    delay_periods: usize,
    period_s: f64,
    ctx: &ObserverContext<'_>,
) -> Result<ObserverSpec> {
    let kind = ObserverKind::from_name(o.kind.as_deref().unwrap_or("eso"))?;
    for (key, given) in [
        ("bandwidth_rad_per_s", o.bandwidth_rad_per_s.is_some()),
        ("input_gain", o.input_gain.is_some()),
        ("process_noise", o.process_noise.is_some()),
        (
            "measurement_noise_std_m_per_s",
            o.measurement_noise_std_m_per_s.is_some(),
        ),
    ] {
        if given && !kind.keys().contains(&key) {
            return Err(Error::parse(format!(
                "observer.{key}: not used by the {} observer",
                kind.name()
            )));
        }
    }
    // Checked first, so that a bad sensor value is named as itself, not as the rule's input.
    check_non_negative(
        "sensor.velocity_noise_std_m_per_s",
        sensor.velocity_noise_std_m_per_s,
    )?;
    check_non_negative(
        "sensor.velocity_resolution_m_per_s",
        sensor.velocity_resolution_m_per_s,
    )?;
    let sigma_sensor = velocity_noise_std_m_per_s(
        sensor.velocity_noise_std_m_per_s,
        sensor.velocity_resolution_m_per_s,
    );
    let field = "observer.bandwidth_rad_per_s";
    let bandwidth = || -> Result<(f64, Source)> {
        if let Some(w) = o.bandwidth_rad_per_s {
            return Ok((check_bandwidth(field, w, period_s)?, Source::Given));
        }
        let window = bandwidth_window(
            ctx.w_m_rad_per_s,
            period_s,
            delay_periods,
            sigma_sensor,
            ctx.r_m_per_s,
        );
        let w = window.bandwidth_rad_per_s;
        if !(w * period_s < 1.0) {
            return Err(Error::Inconsistent {
                field: field.into(),
                message: format!(
                    "the design rule's w_o = {} rad/s (3 w_m, the lower end of an empty window) has w_o T = {} >= 1, where the observer is unstable; give observer.bandwidth_rad_per_s below 1 / simulation.controller_period_s = {} rad/s, or a shorter period",
                    Num(w),
                    Num(w * period_s),
                    Num(1.0 / period_s)
                ),
            });
        }
        Ok((w, Source::Default))
    };
    let b0 = || -> Result<(f64, Source)> {
        match o.input_gain {
            Some(b) => Ok((check_non_negative("observer.input_gain", b)?, Source::Given)),
            None => input_gain(ctx.servo, ctx.r_m_per_s)
                .map(|b| (b, Source::Default))
                .map_err(|e| Error::Inconsistent {
                    field: "observer.input_gain".into(),
                    message: format!(
                        "has no default: the linearisation at v* = {} m/s (the command's nominal value) fails: {e}; give observer.input_gain",
                        Num(ctx.r_m_per_s)
                    ),
                }),
        }
    };
    Ok(match kind {
        ObserverKind::Eso => {
            let (bandwidth_rad_per_s, bandwidth_source) = bandwidth()?;
            let (input_gain, input_gain_source) = b0()?;
            ObserverSpec::Eso {
                bandwidth_rad_per_s,
                bandwidth_source,
                input_gain,
                input_gain_source,
            }
        }
        ObserverKind::ModelEso => {
            let model = servo_model(ctx.servo);
            model.validate()?;
            let (bandwidth_rad_per_s, bandwidth_source) = bandwidth()?;
            ObserverSpec::ModelEso {
                bandwidth_rad_per_s,
                bandwidth_source,
                model,
            }
        }
        ObserverKind::Kalman => {
            let q = o.process_noise.ok_or_else(|| {
                Error::parse("observer.process_noise: missing, and a kalman observer needs it")
            })?;
            let q = check_positive("observer.process_noise", q)?;
            let (sigma, measurement_noise_source) = match o.measurement_noise_std_m_per_s {
                Some(s) => (
                    check_positive("observer.measurement_noise_std_m_per_s", s)?,
                    Source::Given,
                ),
                None if sigma_sensor > 0.0 => (sigma_sensor, Source::Default),
                None => return Err(Error::parse(
                    "observer.measurement_noise_std_m_per_s: missing, and a kalman observer needs it when the sensor has neither noise nor a resolution (sensor.velocity_noise_std_m_per_s = 0 and sensor.velocity_resolution_m_per_s = 0, whose sqrt(std^2 + res^2 / 12) is the default)",
                )),
            };
            let (input_gain, input_gain_source) = b0()?;
            ObserverSpec::Kalman {
                input_gain,
                input_gain_source,
                design: kalman_design(q, sigma, period_s)?,
                measurement_noise_source,
            }
        }
    })
}

/// `[valve]` with every key of `valve`'s model written out.
fn valve_file(valve: &ValveModel) -> ValveFile {
    let mut f = ValveFile {
        model: valve.name().into(),
        ..ValveFile::default()
    };
    match valve {
        ValveModel::Ideal => {}
        ValveModel::FirstOrder(s) => f.time_constant_s = Some(s.time_constant_s),
        ValveModel::SecondOrder(s) => {
            f.natural_frequency_rad_per_s = Some(s.natural_frequency_rad_per_s);
            f.damping_ratio = Some(s.damping_ratio);
        }
    }
    f
}

/// `[sensor]` with every key at its effective value: the file's table (or the defaults) with
/// the differentiator's time constant written out when it differentiates.
fn sensor_file(given: Option<&SensorFile>, sensor: &SensorSpec) -> SensorFile {
    let mut f = given.cloned().unwrap_or_default();
    f.differentiator_time_constant_s = match sensor.acceleration {
        AccelerationSensor::Differentiate { time_constant_s }
        | AccelerationSensor::Differentiate2 { time_constant_s } => Some(time_constant_s),
        _ => None,
    };
    (
        f.accelerometer_noise_std_m_per_s2,
        f.accelerometer_bandwidth_rad_per_s,
    ) = match sensor.acceleration {
        AccelerationSensor::Accelerometer {
            noise_std_m_per_s2,
            bandwidth_rad_per_s,
        } => (Some(noise_std_m_per_s2), Some(bandwidth_rad_per_s)),
        _ => (None, None),
    };
    f
}
