//! [`ScenarioFile`]: the serde mirror of a scenario's TOML. Every table rejects unknown keys;
//! every key has its meaning, unit, default and bound in its doc comment (and in
//! `docs/scenario.md`).

use serde::{Deserialize, Serialize};

use crate::control::PidGains;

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
    /// The servo valve's spool dynamics; absent (or `model = "ideal"`) is the paper's valve,
    /// which follows the current at once.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub valve: Option<ValveFile>,
    /// The sensors a sampled controller reads; absent (or every key at its default) is the
    /// paper's exact, immediate reading of v and dv/dt.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorFile>,
    /// The state observer of `sensor.acceleration = "observer"`; absent (or empty) is the
    /// default `eso` at the design rule's bandwidth. Refused, when not empty, with any other
    /// acceleration source.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observer: Option<ObserverFile>,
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

/// `[load]`: F_l = C(t) sgn(v) |v|^n, C(t) = coefficient + amplitude sin(2 pi frequency_hz t)
/// (`kind = "power_law"`, the default) or C(t) from a table (`kind = "table"`); and an optional
/// external force (`[load.external_force]`). A key the kind does not use is rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadFile {
    /// `power_law` (default, eqn 45) or `table`. Written only when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// C0 (N/(m/s)^n), >= 0 (required by `power_law`). Paper 4.9e6, 0 or 9.8e6.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coefficient: Option<f64>,
    /// n, > 0. Default 2.
    #[serde(default = "two")]
    pub exponent: f64,
    /// C1 (N/(m/s)^n), >= 0 (`power_law` only). Default 0; Fig. 5 uses 0.98e6.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
    /// f (Hz), >= 0 (`power_law` only). Default 0; Fig. 5 uses 20.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency_hz: Option<f64>,
    /// The table's times (s), non-decreasing (`table` only, with `coefficients`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times_s: Option<Vec<f64>>,
    /// The table's C(t) (N/(m/s)^n), each finite and >= 0 (`table` only, with `times_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coefficients: Option<Vec<f64>>,
    /// A CSV file with the header `t_s,coefficient`, relative to the scenario file (`table`
    /// only, instead of `times_s` and `coefficients`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// F_ext(t) (N), positive against positive motion: `[load.external_force]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub external_force: Option<ExternalForceFile>,
}

/// `[load.external_force]`: F_ext(t) (N) in eqn 3, M dv/dt = A P_l - B v - F_l - F_ext, from
/// `times_s` and `values_n`, or from `file`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalForceFile {
    /// Times (s), non-decreasing (with `values_n`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times_s: Option<Vec<f64>>,
    /// F_ext (N) at those times, finite.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values_n: Option<Vec<f64>>,
    /// A CSV file with the header `t_s,f_n`, relative to the scenario file (instead of
    /// `times_s` and `values_n`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
}

/// `[reference]`: the velocity command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceFile {
    /// `step` (default), `ramp`, `sine` or `table`.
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
    /// The table's times (s), non-decreasing; a repeated time is a jump (table only, with
    /// `values_m_per_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times_s: Option<Vec<f64>>,
    /// r at those times (m/s), finite; the last one not 0 (table only, with `times_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values_m_per_s: Option<Vec<f64>>,
    /// A CSV file with the header `t_s,r_m_per_s`, relative to the scenario file (table only,
    /// instead of `times_s` and `values_m_per_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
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

/// `[amfc]`: the design settings of docs/model.md §8.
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
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "matrix_2x2"
    )]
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
    /// The ids of the design warnings this scenario expects (docs/scenario.md lists them):
    /// `amfc run` says each as a one-line note instead of a warning, and Python issues no
    /// `DesignWarning` for it. Default none. The paper's scenarios:
    /// `["qtilde_not_positive_definite"]` (their design is the paper's, which does not meet the
    /// sufficient Lyapunov condition).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expect_warnings: Option<Vec<String>>,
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
            expect_warnings: None,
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
    /// T_f (s), >= 0: the first-order filter on the D term's measured acceleration,
    /// a_f,k = a_f,(k-1) + T / (T_f + T) (a_meas,k - a_f,(k-1)), a_f,0 = 0. Default 0 (the
    /// paper's PID, no filter); T_f > 0 makes the loop sampled. E.g. 5e-4. Written only when
    /// > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub derivative_filter_time_constant_s: Option<f64>,
}

impl Default for PidFile {
    fn default() -> Self {
        PidFile {
            kp: paper_kp(),
            ki: paper_ki(),
            kd: paper_kd(),
            anti_windup: false,
            derivative_filter_time_constant_s: None,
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
    pub record_every: i64,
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

/// `[valve]`: the spool as a current-equivalent state i_s (mA), integrated by RK4 with the plant
/// (docs/model.md §11). A key that the chosen model does not use is rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveFile {
    /// `ideal` (default: i_s = u), `first_order` (di_s/dt = (u - i_s) / tau_v) or
    /// `second_order` (d²i_s/dt² = w_v² (u - i_s) - 2 z_v w_v di_s/dt).
    #[serde(default = "ideal")]
    pub model: String,
    /// tau_v (s) of `first_order` (required there), finite, > 0 and >= simulation.dt_s / 2.5;
    /// e.g. 2e-3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_constant_s: Option<f64>,
    /// w_v (rad/s) of `second_order` (required there), finite, > 0, w_v dt <= 2.5; e.g. 1200.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub natural_frequency_rad_per_s: Option<f64>,
    /// z_v of `second_order` (required there), finite, > 0; e.g. 0.7.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_ratio: Option<f64>,
}

impl Default for ValveFile {
    fn default() -> Self {
        ValveFile {
            model: ideal(),
            time_constant_s: None,
            natural_frequency_rad_per_s: None,
            damping_ratio: None,
        }
    }
}

/// `[sensor]`: what a sampled controller reads at each controller instant (docs/model.md §11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFile {
    /// Sensor delay (s), >= 0, a whole number of controller periods. Default 0; e.g. 5e-5.
    #[serde(default)]
    pub delay_s: f64,
    /// Standard deviation of the velocity noise (m/s), finite, >= 0. Default 0; e.g. 1.5e-5.
    #[serde(default)]
    pub velocity_noise_std_m_per_s: f64,
    /// Seed of the noise, an integer in 0 ..= 9223372036854775807 (TOML integers are 64-bit
    /// signed). Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Velocity resolution (m/s), finite, >= 0; 0 (default) is no quantisation; e.g. 1e-5.
    #[serde(default)]
    pub velocity_resolution_m_per_s: f64,
    /// `plant` (default: eqn 3 at the true state, delayed), `differentiate` (a filtered
    /// difference of the measured velocity), `differentiate2` (its second-order form, run as a
    /// state observer), `observer` (the state observer of `[observer]`) or `accelerometer`.
    #[serde(default = "plant_acceleration")]
    pub acceleration: String,
    /// tau_d (s) of `differentiate` and `differentiate2`, finite, >= 0. Default 0 (the plain
    /// difference); e.g. 5e-4.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub differentiator_time_constant_s: Option<f64>,
    /// The accelerometer's noise std (m/s^2), finite, >= 0 (`accelerometer` only). Default 0;
    /// e.g. 0.05.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accelerometer_noise_std_m_per_s2: Option<f64>,
    /// The accelerometer's bandwidth w_a (rad/s), finite, >= 0; 0 (default) is no lag
    /// (`accelerometer` only); e.g. 3000.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accelerometer_bandwidth_rad_per_s: Option<f64>,
}

impl Default for SensorFile {
    fn default() -> Self {
        SensorFile {
            delay_s: 0.0,
            velocity_noise_std_m_per_s: 0.0,
            seed: 0,
            velocity_resolution_m_per_s: 0.0,
            acceleration: plant_acceleration(),
            differentiator_time_constant_s: None,
            accelerometer_noise_std_m_per_s2: None,
            accelerometer_bandwidth_rad_per_s: None,
        }
    }
}

/// `[observer]`: the state observer of `sensor.acceleration = "observer"` (docs/model.md §13).
/// A key the kind does not use is refused; a value left out is computed when the scenario is
/// validated (and stays absent in its TOML, so that it follows the rest).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverFile {
    /// `eso` (default), `model_eso` or `kalman`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// w_o (rad/s), finite, > 0, w_o T < 1 (`eso`, `model_eso`). Default: the design rule's;
    /// e.g. 1000.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bandwidth_rad_per_s: Option<f64>,
    /// b0 (m/s^3 per mA), finite, >= 0 (`eso`, `kalman`). Default: B_p\[1\] of the linearisation
    /// at the command's nominal value (87.535 at Fig. 4(a)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_gain: Option<f64>,
    /// q ((m/s^3)^2), finite, > 0: the variance per period of the disturbance's increment
    /// (`kalman`, required); e.g. 1e3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub process_noise: Option<f64>,
    /// sigma (m/s), finite, > 0 (`kalman`). Default sqrt(std^2 + res^2 / 12) of `[sensor]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measurement_noise_std_m_per_s: Option<f64>,
}

impl ObserverFile {
    /// True when no key is given (the same as no table).
    pub fn is_empty(&self) -> bool {
        *self == ObserverFile::default()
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
fn one() -> i64 {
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
fn ideal() -> String {
    "ideal".into()
}
fn plant_acceleration() -> String {
    "plant".into()
}

/// A 2 x 2 matrix as two rows of two numbers; any other shape is refused with the shape wanted
/// and the shape found (serde's own message for a fixed-size array is "invalid length").
fn matrix_2x2<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[[f64; 2]; 2]>, D::Error> {
    let rows = Vec::<Vec<f64>>::deserialize(d)?;
    let wanted = "must be a 2 x 2 matrix [[p11, p12], [p12, p22]] (2 rows of 2 numbers)";
    if rows.len() != 2 {
        return Err(serde::de::Error::custom(format!(
            "{wanted}; it has {} row{}",
            rows.len(),
            if rows.len() == 1 { "" } else { "s" }
        )));
    }
    if let Some((i, row)) = rows.iter().enumerate().find(|(_, r)| r.len() != 2) {
        return Err(serde::de::Error::custom(format!(
            "{wanted}; row {} has {} number{}",
            i + 1,
            row.len(),
            if row.len() == 1 { "" } else { "s" }
        )));
    }
    Ok(Some([[rows[0][0], rows[0][1]], [rows[1][0], rows[1][1]]]))
}
