//! The one validation of a scenario: [`ScenarioFile`] -> [`Scenario`], every value typed and
//! checked, with messages that name the key, the bound and the value.

use nalgebra::Matrix2;

use super::file::{ReferenceFile, SensorFile, ValveFile};
use super::{ControllerKind, Scenario, ScenarioFile};
use crate::control::{ConstantCurrent, Pid, PidGains};
use crate::design::{AmfcSettings, LyapunovWeight, PAPER_Q22};
use crate::error::{check_finite, check_non_negative, Error, Num, Result};
use crate::model::ReferenceModel;
use crate::plant::{FirstOrderSpool, LoadLaw, SecondOrderSpool, Servo, ServoParams, ValveModel};
use crate::reference::Reference;
use crate::sensor::{AccelerationSensor, SensorSpec};
use crate::sim::{Sampling, Timing};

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
        if let Reference::Step { start_s, .. } = scenario.reference {
            f.reference.start_s = Some(start_s);
        }
        // An ideal loop writes neither table (absent means ideal, so the paper's scenarios keep
        // their TOML); a real loop writes both, every key at its effective value.
        if scenario.is_ideal_loop() {
            f.valve = None;
            f.sensor = None;
        } else {
            f.valve = Some(valve_file(&scenario.valve));
            f.sensor = Some(sensor_file(file.sensor.as_ref(), &scenario.sensor));
        }
        f
    }

    /// Validates a [`ScenarioFile`] into a [`Scenario`].
    pub fn validate(file: ScenarioFile, default_name: &str) -> Result<Self> {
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
        let sensor = sensor_from_file(file.sensor.as_ref(), &timing)?;
        if timing.sampling == Sampling::PerStage && !(valve.is_ideal() && sensor.is_ideal()) {
            return Err(Error::Inconsistent {
                field: "simulation.sampling".into(),
                message: "per_stage has no sampled sensor reading: a [valve] or [sensor] other than the ideal needs sampling = \"held\"".into(),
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
            open_loop_current_ma: file.open_loop.current_ma,
            timing,
            valve,
            sensor,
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
                "valve.model: unknown value {other:?}; expected \"ideal\", \"first_order\" or \"second_order\""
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

/// The sensors of `[sensor]` (absent: ideal): the delay a whole number of controller periods,
/// the differentiator's key only with `acceleration = "differentiate"`.
fn sensor_from_file(f: Option<&SensorFile>, timing: &Timing) -> Result<SensorSpec> {
    let Some(f) = f else {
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
    let acceleration = match f.acceleration.as_str() {
        "plant" => {
            if f.differentiator_time_constant_s.is_some() {
                return Err(Error::parse(
                    "sensor.differentiator_time_constant_s: not used with acceleration = \"plant\"",
                ));
            }
            AccelerationSensor::Plant
        }
        "differentiate" => AccelerationSensor::Differentiate {
            time_constant_s: f.differentiator_time_constant_s.unwrap_or(0.0),
        },
        other => {
            return Err(Error::parse(format!(
            "sensor.acceleration: unknown value {other:?}; expected \"plant\" or \"differentiate\""
        )))
        }
    };
    let spec = SensorSpec {
        delay_periods: ratio.round() as usize,
        velocity_noise_std_m_per_s: f.velocity_noise_std_m_per_s,
        seed: f.seed,
        velocity_resolution_m_per_s: f.velocity_resolution_m_per_s,
        acceleration,
    };
    spec.validate()?;
    Ok(spec)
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
        AccelerationSensor::Plant => None,
        AccelerationSensor::Differentiate { time_constant_s } => Some(time_constant_s),
    };
    f
}
