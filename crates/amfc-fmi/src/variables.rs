//! The variable table of an FMU ([`VariableTable`]): every variable with its name, value
//! reference, causality, unit, description and start value, and what it stands for ([`Role`]: a
//! signal of the part, or a scenario key). The model description ([`crate::description`]) is
//! written from it and the instance ([`crate::instance`]) maps value references through it, so
//! the two cannot disagree.
//!
//! Value references are the positions in the table: the inputs, then the outputs, then the
//! parameters in the scenario file's order.
//!
//! Parameters are the numeric (float) scalar keys of `Scenario::scalar_values` that the part
//! reads ([`uses`]), named as in the scenario (`plant.mass_kg`); their descriptions are the
//! "meaning" column of `docs/scenario.md`. Everything else is fixed at export: strings and kinds
//! (`reference.kind`, `simulation.sampling`), booleans (`pid.anti_windup`), matrices
//! (`amfc.p`), and the `[simulation]` grid (`dt_s`, `duration_s`, `controller_period_s`), which
//! defines the communication steps and the default experiment.

use amfc_core::observe::Column;
use amfc_core::scenario::{ControllerKind, Value};

use crate::export::{Export, Part};

/// What the master may do with a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// A scenario value: `causality="parameter" variability="fixed" initial="exact"`, settable
    /// before `fmi2ExitInitializationMode`.
    Parameter,
    /// An input: `causality="input" variability="continuous"`, start 0.
    Input,
    /// An output: `causality="output" variability="continuous" initial="calculated"`.
    Output,
}

impl Causality {
    /// The XML attribute value.
    pub fn name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
}

/// A signal of a part: an input or an output, named as in the CSV: one of the run's columns
/// (amfc-core's [`Column`], named there once), or the plant part's input `f_ext_n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Signal {
    /// A column of the run's samples.
    Column(Column),
    /// External force F_ext on the piston (N), positive against positive motion.
    FExtN,
}

impl Signal {
    /// The variable's name (the CSV column's).
    pub fn name(self) -> &'static str {
        match self {
            Signal::Column(c) => c.name(),
            Signal::FExtN => "f_ext_n",
        }
    }

    /// The unit (one of [`UNITS`]: FMI's names of the column's units).
    pub fn unit(self) -> &'static str {
        match self {
            Signal::Column(c) => match c.unit() {
                "m/s^2" => "m/s2",
                unit => unit,
            },
            Signal::FExtN => "N",
        }
    }

    /// The description, for this signal of `part` (of a real loop's export when `real_loop`).
    fn description(self, part: Part, real_loop: bool) -> &'static str {
        match (self, part) {
            (Signal::Column(Column::IMa), Part::Plant) => {
                "valve current i, held over each communication step and limited to +-plant.current_limit_ma"
            }
            (Signal::Column(Column::IMa), Part::Controller) => {
                "valve current i for the inputs at this communication point (connect to the plant's i_ma)"
            }
            (Signal::Column(Column::IMa), _) => "valve current i applied from this sample on (limited)",
            (Signal::Column(Column::RMPerS), Part::Controller) => "velocity command r",
            (Signal::Column(Column::RMPerS), _) => "velocity command r(t) of the scenario's [reference]",
            (Signal::Column(Column::VMPerS), Part::Controller) => {
                "measured piston velocity (connect the plant's v_meas_m_per_s)"
            }
            (Signal::Column(Column::AMPerS2), Part::Controller) => {
                "measured piston acceleration (connect the plant's a_meas_m_per_s2)"
            }
            (Signal::Column(Column::VMPerS), _) => "piston velocity v",
            (Signal::Column(Column::AMPerS2), _) => "piston acceleration dv/dt",
            (Signal::Column(Column::PLPa), _) => "load pressure P_l",
            (Signal::Column(Column::FLoadN), _) => "load force F_l = C(t) sgn(v) |v|^n",
            (Signal::Column(Column::VModelMPerS), Part::Controller) => {
                "velocity of the reference model the controller follows"
            }
            (Signal::Column(Column::VModelMPerS), _) => "velocity of the reference model",
            (Signal::Column(Column::AModelMPerS2), Part::Controller) => {
                "acceleration of the reference model the controller follows"
            }
            (Signal::Column(Column::AModelMPerS2), _) => "acceleration of the reference model",
            (Signal::Column(Column::VMeasMPerS), Part::Plant) if real_loop => {
                "piston velocity as the [sensor] gives it at the last controller instant (delay, noise, resolution), held in between (connect to the controller's v_m_per_s)"
            }
            (Signal::Column(Column::AMeasMPerS2), Part::Plant) if real_loop => {
                "piston acceleration as the [sensor] gives it at the last controller instant (eqn 3, delayed, or differentiated from the measured velocity), held in between (connect to the controller's a_m_per_s2)"
            }
            (Signal::Column(Column::VMeasMPerS), _) if real_loop => {
                "piston velocity the controller read at its last instant, through the [sensor]"
            }
            (Signal::Column(Column::AMeasMPerS2), _) if real_loop => {
                "piston acceleration the controller read at its last instant, through the [sensor]"
            }
            (Signal::Column(Column::VMeasMPerS), _) => {
                "piston velocity as the sensor reads it (the ideal sensor: equal to v)"
            }
            (Signal::Column(Column::AMeasMPerS2), _) => {
                "piston acceleration as the sensor reads it (the ideal sensor: equal to dv/dt)"
            }
            (Signal::Column(Column::ISpoolMa), _) => {
                "valve spool position i_s of the [valve] (current-equivalent; the ideal valve's is the current i applied)"
            }
            (Signal::Column(Column::TS), _) => "time t",
            (Signal::FExtN, _) => {
                "external force F_ext on the piston (positive against positive motion), held over each communication step and added to the scenario's [load.external_force]"
            }
        }
    }
}

/// The loop part's outputs: every column of the run but the time (the FMU's own), in CSV
/// order.
const LOOP_OUTPUTS: [Signal; 8] = without_time(Column::IDEAL);
/// A real loop's: with the columns its CSV adds.
const REAL_LOOP_OUTPUTS: [Signal; 11] = without_time(Column::ALL);

/// `columns` but the first (t_s), as signals.
const fn without_time<const N: usize, const M: usize>(columns: [Column; N]) -> [Signal; M] {
    assert!(M + 1 == N && matches!(columns[0], Column::TS));
    let mut out = [Signal::FExtN; M];
    let mut i = 0;
    while i < M {
        out[i] = Signal::Column(columns[i + 1]);
        i += 1;
    }
    out
}

/// The inputs and outputs of each part, in table order (the plant's inputs the current `i_ma`
/// and the external force `f_ext_n`); a real loop's plant adds `i_spool_ma`,
/// its loop the columns `amfc run` adds for it (`v_meas_m_per_s`, `a_meas_m_per_s2`,
/// `i_spool_ma`, `Sample::SENSOR_COLUMNS`).
pub fn signals(part: Part, real_loop: bool) -> (&'static [Signal], &'static [Signal]) {
    match part {
        Part::Plant if real_loop => (
            &[Signal::Column(Column::IMa), Signal::FExtN],
            &[
                Signal::Column(Column::VMPerS),
                Signal::Column(Column::AMPerS2),
                Signal::Column(Column::PLPa),
                Signal::Column(Column::FLoadN),
                Signal::Column(Column::VMeasMPerS),
                Signal::Column(Column::AMeasMPerS2),
                Signal::Column(Column::ISpoolMa),
            ],
        ),
        Part::Loop if real_loop => (&[], &REAL_LOOP_OUTPUTS),
        Part::Plant => (
            &[Signal::Column(Column::IMa), Signal::FExtN],
            &[
                Signal::Column(Column::VMPerS),
                Signal::Column(Column::AMPerS2),
                Signal::Column(Column::PLPa),
                Signal::Column(Column::FLoadN),
                Signal::Column(Column::VMeasMPerS),
                Signal::Column(Column::AMeasMPerS2),
            ],
        ),
        Part::Controller => (
            &[
                Signal::Column(Column::RMPerS),
                Signal::Column(Column::VMPerS),
                Signal::Column(Column::AMPerS2),
            ],
            &[
                Signal::Column(Column::IMa),
                Signal::Column(Column::VModelMPerS),
                Signal::Column(Column::AModelMPerS2),
            ],
        ),
        Part::Loop => (&[], &LOOP_OUTPUTS),
    }
}

/// True when `part` (holding `controller`) reads the scenario key `key`, so that it is one of
/// its parameters (a real loop's `[valve]` and `[sensor]` keys are those of the plant and the
/// loop, where the valve and the sensors sit; an ideal loop has neither table):
/// - plant: `[plant]`, `[load]`, `[valve]`, `[sensor]`;
/// - AMFC or HGMFC controller: `[plant]`, `[load]`, `[reference]`, `[model]`, `[amfc]` (the design
///   reads them all: the K_q range, xi_b, P, the ultimate bound);
/// - PID controller: `plant.current_limit_ma`, `[pid]`, and `[model]` (its model outputs);
/// - loop: `[plant]`, `[load]`, `[reference]`, `[model]`, `[valve]`, `[sensor]`, and `[amfc]`
///   or `[pid]`.
pub fn uses(part: Part, controller: Option<ControllerKind>, key: &str) -> bool {
    let table = key.split_once('.').map_or("", |(t, _)| t);
    let amfc = matches!(
        controller,
        Some(ControllerKind::Amfc | ControllerKind::Hgmfc)
    );
    let pid = controller == Some(ControllerKind::Pid);
    match part {
        Part::Plant => matches!(table, "plant" | "load" | "valve" | "sensor"),
        Part::Controller if amfc => {
            matches!(table, "plant" | "load" | "reference" | "model" | "amfc")
        }
        Part::Controller => {
            key == "plant.current_limit_ma" || (pid && table == "pid") || table == "model"
        }
        Part::Loop => {
            matches!(
                table,
                "plant" | "load" | "reference" | "model" | "valve" | "sensor"
            ) || (amfc && table == "amfc")
                || (pid && table == "pid")
        }
    }
}

/// What a variable stands for.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    /// A signal of the part.
    Signal(Signal),
    /// The scenario key (dotted, as in the file).
    Parameter(String),
}

/// One variable of the model description.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Name: the signal's, or the scenario key.
    pub name: String,
    /// Value reference: the position in the table.
    pub value_reference: u32,
    /// Parameter, input or output.
    pub causality: Causality,
    /// Unit (one of [`UNITS`]), if it has one FMI can write.
    pub unit: Option<&'static str>,
    /// Description.
    pub description: String,
    /// Start value (parameters: the scenario's value; inputs: 0; outputs: none).
    pub start: Option<f64>,
    /// What it stands for.
    pub role: Role,
}

/// Every variable of one FMU, in value-reference order.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableTable {
    variables: Vec<Variable>,
}

impl VariableTable {
    /// The table of `export`.
    pub fn new(export: &Export) -> Self {
        let part = export.part();
        let real_loop = export.real_loop();
        let (inputs, outputs) = signals(part, real_loop);
        let mut variables = Vec::new();
        let mut push = |name: String, causality, unit, description: String, start, role| {
            let value_reference = u32::try_from(variables.len()).unwrap_or(u32::MAX);
            variables.push(Variable {
                name,
                value_reference,
                causality,
                unit,
                description,
                start,
                role,
            });
        };
        for &s in inputs {
            push(
                s.name().into(),
                Causality::Input,
                Some(s.unit()),
                s.description(part, real_loop).into(),
                Some(0.0),
                Role::Signal(s),
            );
        }
        for &s in outputs {
            push(
                s.name().into(),
                Causality::Output,
                Some(s.unit()),
                s.description(part, real_loop).into(),
                None,
                Role::Signal(s),
            );
        }
        let docs = key_docs();
        for (key, value) in export.scenario().scalar_values() {
            let Value::Float(x) = value else { continue };
            if !uses(part, export.controller(), &key) {
                continue;
            }
            let unit = parameter_unit(&key);
            let doc = docs.iter().find(|d| d.key == key);
            let mut description = doc.map_or_else(String::new, |d| d.meaning.clone());
            if let (None, Some(d)) = (unit, doc) {
                if !d.unit.is_empty() && d.unit != "-" {
                    description.push_str(&format!(" ({})", d.unit));
                }
            }
            push(
                key.clone(),
                Causality::Parameter,
                unit,
                description,
                Some(x),
                Role::Parameter(key),
            );
        }
        VariableTable { variables }
    }

    /// Every variable, in value-reference order.
    pub fn iter(&self) -> impl Iterator<Item = &Variable> {
        self.variables.iter()
    }

    /// How many variables.
    pub fn len(&self) -> usize {
        self.variables.len()
    }

    /// True when there is none (never, for a real part).
    pub fn is_empty(&self) -> bool {
        self.variables.is_empty()
    }

    /// The variable of value reference `vr`.
    pub fn get(&self, vr: u32) -> Option<&Variable> {
        self.variables.get(usize::try_from(vr).ok()?)
    }

    /// The variable named `name`.
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The units the variables use, in [`UNITS`] order.
    pub fn units(&self) -> Vec<&'static UnitDefinition> {
        UNITS
            .iter()
            .filter(|u| self.variables.iter().any(|v| v.unit == Some(u.name)))
            .collect()
    }
}

/// A unit of `UnitDefinitions`: its name and the SI base-unit exponents, value_SI = factor *
/// value (kg, m, s, A, rad; the others are 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitDefinition {
    /// Name, as the variables' `unit` attribute gives it.
    pub name: &'static str,
    /// Exponent of kg.
    pub kg: i32,
    /// Exponent of m.
    pub m: i32,
    /// Exponent of s.
    pub s: i32,
    /// Exponent of A.
    pub a: i32,
    /// Exponent of rad.
    pub rad: i32,
    /// SI value per unit (0.001 for mA).
    pub factor: f64,
}

const fn unit(
    name: &'static str,
    kg: i32,
    m: i32,
    s: i32,
    a: i32,
    rad: i32,
    factor: f64,
) -> UnitDefinition {
    UnitDefinition {
        name,
        kg,
        m,
        s,
        a,
        rad,
        factor,
    }
}

/// Every unit a variable may have. Keys whose unit has a fractional exponent (the flow gain,
/// m^4/(s mA sqrt(N))) or depends on another key (the load coefficient, N/(m/s)^n) have no
/// `unit`; their descriptions give it.
pub const UNITS: &[UnitDefinition] = &[
    unit("m/s", 0, 1, -1, 0, 0, 1.0),
    unit("m/s2", 0, 1, -2, 0, 0, 1.0),
    unit("Pa", 1, -1, -2, 0, 0, 1.0),
    unit("N", 1, 1, -2, 0, 0, 1.0),
    unit("mA", 0, 0, 0, 1, 0, 1e-3),
    unit("s", 0, 0, 1, 0, 0, 1.0),
    unit("kg", 1, 0, 0, 0, 0, 1.0),
    unit("m2", 0, 2, 0, 0, 0, 1.0),
    unit("m3", 0, 3, 0, 0, 0, 1.0),
    unit("N.s/m", 1, 0, -1, 0, 0, 1.0),
    unit("m5/(N.s)", -1, 4, 1, 0, 0, 1.0),
    unit("Hz", 0, 0, -1, 0, 0, 1.0),
    unit("rad/s", 0, 0, -1, 0, 1, 1.0),
    unit("1/s2", 0, 0, -2, 0, 0, 1.0),
    unit("mA.s/m", 0, -1, 1, 1, 0, 1e-3),
    unit("mA/m", 0, -1, 0, 1, 0, 1e-3),
    unit("mA.s2/m", 0, -1, 2, 1, 0, 1e-3),
];

/// The unit of a scenario key: from the unit in its name (`_m_per_s2`, `_pa`, ...), or, for
/// the keys whose name carries none, from the scenario reference (xi_b, the PID gains).
pub fn parameter_unit(key: &str) -> Option<&'static str> {
    match key {
        "amfc.xi_b" => return Some("1/s2"),
        "pid.kp" => return Some("mA.s/m"),
        "pid.ki" => return Some("mA/m"),
        "pid.kd" => return Some("mA.s2/m"),
        _ => {}
    }
    // Longer suffixes first: `_m_per_s2` before `_m_per_s`, `_rad_per_s` before `_s`.
    const SUFFIXES: &[(&str, &str)] = &[
        ("_rad_per_s", "rad/s"),
        ("_m_per_s2", "m/s2"),
        ("_m_per_s", "m/s"),
        ("_n_s_per_m", "N.s/m"),
        ("_m5_per_n_s", "m5/(N.s)"),
        ("_m2", "m2"),
        ("_m3", "m3"),
        ("_kg", "kg"),
        ("_pa", "Pa"),
        ("_ma", "mA"),
        ("_hz", "Hz"),
        ("_s", "s"),
    ];
    SUFFIXES
        .iter()
        .find(|(suffix, _)| key.ends_with(suffix))
        .map(|&(_, u)| u)
}

/// One key's line of `docs/scenario.md`.
#[derive(Debug, Clone, PartialEq)]
struct KeyDoc {
    key: String,
    meaning: String,
    unit: String,
}

/// The scenario reference page, the one place every key is described.
const SCENARIO_DOCS: &str = include_str!("../../../docs/scenario.md");

/// Every key's meaning and unit, from the tables of `docs/scenario.md` (`## \`[plant]\`` ...),
/// markdown removed: backticks dropped, `\|` unescaped.
fn key_docs() -> Vec<KeyDoc> {
    let mut out = Vec::new();
    let mut table: Option<&str> = None;
    for line in SCENARIO_DOCS.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            table = h
                .strip_prefix("`[")
                .and_then(|t| t.strip_suffix("]`"))
                .or(if h == "Top level" { Some("") } else { None });
            continue;
        }
        let (Some(t), Some(row)) = (table, line.strip_prefix("| `")) else {
            continue;
        };
        let cells = split_row(row);
        if cells.len() < 3 {
            continue;
        }
        let key = cells[0].trim_end_matches('`');
        let key = if t.is_empty() {
            key.to_string()
        } else {
            format!("{t}.{key}")
        };
        out.push(KeyDoc {
            key,
            meaning: cells[1].replace('`', ""),
            unit: cells[2].replace('`', ""),
        });
    }
    out
}

/// The cells of a table row (after its opening `| `), split at unescaped `|`, trimmed.
fn split_row(row: &str) -> Vec<String> {
    let mut cells = Vec::new();
    let mut cell = String::new();
    let mut chars = row.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => {
                cell.push('|');
                chars.next();
            }
            '|' => cells.push(std::mem::take(&mut cell).trim().to_string()),
            other => cell.push(other),
        }
    }
    cells
}

#[cfg(test)]
mod tests {
    use super::*;
    use amfc_core::scenario::Scenario;

    const FIG4A: &str = include_str!("../../../scenarios/fig4a.toml");

    fn export(part: Part, kind: Option<ControllerKind>) -> Export {
        Export::new(Scenario::from_toml_str(FIG4A).unwrap(), part, kind).unwrap()
    }

    #[test]
    fn the_docs_describe_every_exported_parameter() {
        for (part, kind) in [
            (Part::Plant, None),
            (Part::Controller, Some(ControllerKind::Amfc)),
            (Part::Controller, Some(ControllerKind::Pid)),
            (Part::Loop, Some(ControllerKind::Hgmfc)),
        ] {
            for v in export(part, kind).variables().iter() {
                assert!(!v.description.is_empty(), "{} has no description", v.name);
                assert!(!v.description.contains('`'), "{}", v.description);
            }
        }
        let docs = key_docs();
        let theta = docs.iter().find(|d| d.key == "amfc.theta").unwrap();
        assert!(
            theta.meaning.contains("max(|f_e| (w_m^2 - xi_b), 0)"),
            "{}",
            theta.meaning
        );
        let flow = docs.iter().find(|d| d.key == "plant.flow_gain").unwrap();
        assert_eq!(flow.unit, "m^4/(s mA sqrt(N))");
    }

    #[test]
    fn each_part_gets_its_signals_and_the_keys_it_reads() {
        let plant = export(Part::Plant, None).variables();
        let names: Vec<&str> = plant.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            &names[..9],
            &[
                "i_ma",
                "f_ext_n",
                "v_m_per_s",
                "a_m_per_s2",
                "p_l_pa",
                "f_load_n",
                "v_meas_m_per_s",
                "a_meas_m_per_s2",
                "plant.piston_area_m2"
            ]
        );
        assert!(plant.by_name("load.coefficient").is_some());
        assert!(plant.by_name("amfc.theta").is_none());
        assert!(plant.by_name("simulation.dt_s").is_none());
        let mass = plant.by_name("plant.mass_kg").unwrap();
        assert_eq!(mass.start, Some(53.4));
        assert_eq!(mass.unit, Some("kg"));
        assert_eq!(plant.get(mass.value_reference), Some(mass));

        let pid = export(Part::Controller, Some(ControllerKind::Pid)).variables();
        let params: Vec<&str> = pid
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
            .map(|v| v.name.as_str())
            .collect();
        assert_eq!(
            params,
            [
                "plant.current_limit_ma",
                "model.natural_frequency_rad_per_s",
                "model.damping_ratio",
                "pid.kp",
                "pid.ki",
                "pid.kd"
            ]
        );
        let lp = export(Part::Loop, Some(ControllerKind::Amfc)).variables();
        assert!(lp.by_name("amfc.theta").is_some());
        assert!(lp.by_name("pid.kp").is_none());
        assert!(lp.by_name("reference.velocity_m_per_s").is_some());
        assert!(lp.by_name("reference.kind").is_none(), "strings are fixed");
        for v in lp.iter() {
            if let Some(u) = v.unit {
                assert!(UNITS.iter().any(|d| d.name == u), "{u}");
            }
        }
    }

    #[test]
    fn a_real_loop_adds_the_spool_and_the_sensor_columns_and_its_valve_and_sensor_keys() {
        let real =
            Scenario::from_toml_str(include_str!("../../../scenarios/fig4a_real.toml")).unwrap();
        let table = |part, kind| Export::new(real.clone(), part, kind).unwrap().variables();
        let names = |t: &VariableTable, causality| -> Vec<String> {
            t.iter()
                .filter(|v| v.causality == causality)
                .map(|v| v.name.clone())
                .collect()
        };
        let plant = table(Part::Plant, None);
        assert_eq!(
            names(&plant, Causality::Output),
            [
                "v_m_per_s",
                "a_m_per_s2",
                "p_l_pa",
                "f_load_n",
                "v_meas_m_per_s",
                "a_meas_m_per_s2",
                "i_spool_ma"
            ]
        );
        let lp = table(Part::Loop, Some(ControllerKind::Pid));
        let columns = amfc_core::observe::Sample::columns(true);
        assert_eq!(names(&lp, Causality::Output), columns[1..]);
        let keys = [
            "valve.natural_frequency_rad_per_s",
            "valve.damping_ratio",
            "sensor.delay_s",
            "sensor.velocity_noise_std_m_per_s",
            "sensor.velocity_resolution_m_per_s",
            "sensor.differentiator_time_constant_s",
        ];
        for t in [&plant, &lp] {
            let params = names(t, Causality::Parameter);
            let valve_sensor: Vec<&str> = params
                .iter()
                .map(String::as_str)
                .filter(|k| k.starts_with("valve.") || k.starts_with("sensor."))
                .collect();
            assert_eq!(
                valve_sensor, keys,
                "the floats; the seed and the kinds are fixed"
            );
            for v in t.iter() {
                assert!(!v.description.is_empty(), "{} has no description", v.name);
            }
        }
        let spool = plant.by_name("i_spool_ma").unwrap();
        assert_eq!(spool.unit, Some("mA"));
        let w = plant.by_name("valve.natural_frequency_rad_per_s").unwrap();
        assert_eq!((w.unit, w.start), (Some("rad/s"), Some(628.3185)));
        assert_eq!(
            plant.by_name("sensor.delay_s").unwrap().unit,
            Some("s"),
            "a unit from the key's name"
        );
        let controller = table(Part::Controller, Some(ControllerKind::Amfc));
        assert!(controller
            .iter()
            .all(|v| !v.name.starts_with("valve.") && !v.name.starts_with("sensor.")));
        assert!(controller.by_name("i_spool_ma").is_none());
    }

    #[test]
    fn units_come_from_the_key_names() {
        for (key, unit) in [
            ("plant.viscous_damping_n_s_per_m", Some("N.s/m")),
            ("plant.leakage_m5_per_n_s", Some("m5/(N.s)")),
            ("model.natural_frequency_rad_per_s", Some("rad/s")),
            ("reference.rate_m_per_s2", Some("m/s2")),
            ("reference.start_s", Some("s")),
            ("plant.flow_gain", None),
            ("amfc.z2_max", None),
            ("pid.kd", Some("mA.s2/m")),
        ] {
            assert_eq!(parameter_unit(key), unit, "{key}");
        }
    }
}
