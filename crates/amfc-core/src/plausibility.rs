//! What a valid scenario may say but probably does not mean: the typical range of each plant
//! value ([`typical_range`]), which also tells a design failure which key to blame, and the
//! scenario's plausibility warnings ([`Warning`], [`crate::scenario::Scenario::warnings`]).
//!
//! A warning never stops a run: the scenario is valid, and the run is computed as asked. What
//! cannot give a meaningful run is refused at validation instead (a step at or after the end of
//! the run). The cases (docs/scenario.md, "Plausibility warnings"):
//!
//! | key | warned when | bound |
//! |---|---|---|
//! | `plant.*` | outside the typical range of [`PLANT_RANGES`] (a unit typo?) | the range; for the supply, the no-load speed it gives |
//! | `reference.velocity_m_per_s`, `reference.offset_m_per_s`, `reference.amplitude_m_per_s` | the command's peak exceeds the largest steady speed the servo can drive | [`crate::linearize::max_steady_velocity_m_per_s`] |
//! | `reference.rate_m_per_s2` | the ramp ends after the run | velocity / duration |
//! | `reference.frequency_hz`, `load.frequency_hz` | at or above the Nyquist limit of the RK4 step, the controller period or the recorded samples | 1 / (2 T) |
//! | `observer.bandwidth_rad_per_s` | w_o T above 0.2 (forward Euler inaccurate), or the design rule's window empty | 0.2 / T; the window |

use serde::Serialize;

use crate::format::{significant, Num};
use crate::linearize::max_steady_velocity_m_per_s;
use crate::model::ModelMatrices;
use crate::reference::Reference;
use crate::scenario::Scenario;

/// A plausibility warning about one key of a scenario: the scenario is valid and runs, but the
/// value is probably not what was meant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// Dotted key, as in a scenario file (`reference.velocity_m_per_s`).
    pub key: String,
    /// Its value.
    pub value: f64,
    /// The bound it is beyond, as a comparison (`<= 0.031756 m/s`, `in [1e5, 1e8] Pa`).
    pub bound: String,
    /// The whole warning as one line, naming the key, the value and the bound.
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// A warning as the CLI prints it after `warning: ` and Python issues it as an
/// `amfc.ScenarioWarning`: `origin: message` (origin the scenario's path as given).
pub fn describe_warning(origin: &str, warning: &Warning) -> String {
    format!("{origin}: {}", warning.message)
}

/// A warning about a sweep's base scenario: `origin: base scenario NAME: message` (origin the
/// sweep file's path as given).
pub fn describe_base_warning(origin: &str, base_name: &str, warning: &Warning) -> String {
    format!("{origin}: base scenario {base_name}: {}", warning.message)
}

/// The range a physical value usually lies in, wide enough for any real servo: a value outside
/// it is most likely a unit typo (3.43e8 Pa written 343).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TypicalRange {
    /// Dotted key.
    pub key: &'static str,
    /// The symbol of docs/model.md.
    pub symbol: &'static str,
    /// Lower end (0 when any small value is plausible).
    pub low: f64,
    /// Upper end.
    pub high: f64,
    /// Unit.
    pub unit: &'static str,
}

/// The typical ranges of the `[plant]` keys, in file order.
pub const PLANT_RANGES: [TypicalRange; 9] = [
    range("plant.piston_area_m2", "A", 1e-5, 1.0, "m^2"),
    range("plant.viscous_damping_n_s_per_m", "B", 0.0, 1e6, "N s/m"),
    range("plant.leakage_m5_per_n_s", "C_t", 0.0, 1e-9, "m^5/(N s)"),
    range("plant.flow_gain", "K_i", 1e-12, 1e-6, "m^4/(s mA sqrt(N))"),
    range("plant.current_limit_ma", "i_max", 0.1, 1e4, "mA"),
    range("plant.mass_kg", "M", 1e-3, 1e6, "kg"),
    range("plant.supply_pressure_pa", "Ps", 1e5, 1e8, "Pa"),
    range("plant.total_volume_m3", "V_t", 1e-7, 1.0, "m^3"),
    range("plant.bulk_modulus_pa", "beta", 1e7, 1e10, "Pa"),
];

const fn range(
    key: &'static str,
    symbol: &'static str,
    low: f64,
    high: f64,
    unit: &'static str,
) -> TypicalRange {
    TypicalRange {
        key,
        symbol,
        low,
        high,
        unit,
    }
}

/// The typical range of a plant key, if it has one.
pub fn typical_range(key: &str) -> Option<&'static TypicalRange> {
    PLANT_RANGES.iter().find(|r| r.key == key)
}

/// A range's end: `1e5`, `0.001`, `1`.
fn end(x: f64) -> String {
    significant(x, 3, -3..4)
}

/// Five significant digits, for messages.
pub(crate) fn g5(x: f64) -> String {
    significant(x, 5, -4..6)
}

impl TypicalRange {
    /// How far outside the range `value` is, as a factor > 1 (`low / value` below it,
    /// `value / high` above it); None inside.
    pub fn factor_outside(&self, value: f64) -> Option<f64> {
        if value < self.low {
            Some(if value > 0.0 {
                self.low / value
            } else {
                f64::INFINITY
            })
        } else if value > self.high {
            Some(value / self.high)
        } else {
            None
        }
    }

    /// The range as a comparison: `in [1e5, 1e8] Pa`, or `<= 1e-9 m^5/(N s)` when any small
    /// value is plausible.
    pub fn bound(&self) -> String {
        if self.low > 0.0 {
            format!("in [{}, {}] {}", end(self.low), end(self.high), self.unit)
        } else {
            format!("<= {} {}", end(self.high), self.unit)
        }
    }

    /// `is 2.92e4 times below the typical range, 1e7 to 1e10 Pa (a unit typo?)` for a value
    /// outside the range; None inside.
    pub fn outside(&self, value: f64) -> Option<String> {
        let factor = significant(self.factor_outside(value)?, 3, 0..4);
        Some(if self.low > 0.0 {
            let side = if value < self.low { "below" } else { "above" };
            format!(
                "is {factor} times {side} the typical range, {} to {} {} (a unit typo?)",
                end(self.low),
                end(self.high),
                self.unit
            )
        } else {
            format!(
                "is {factor} times the largest typical value, {} {} (a unit typo?)",
                end(self.high),
                self.unit
            )
        })
    }
}

/// The plant's values in [`PLANT_RANGES`] order.
pub(crate) fn plant_values(p: &crate::plant::ServoParams) -> [f64; 9] {
    [
        p.piston_area_m2,
        p.viscous_damping_n_s_per_m,
        p.leakage_m5_per_n_s,
        p.flow_gain,
        p.current_limit_ma,
        p.mass_kg,
        p.supply_pressure_pa,
        p.total_volume_m3,
        p.bulk_modulus_pa,
    ]
}

/// Of the plant keys given with their values, the one farthest outside its typical range:
/// (key, value, how it is outside), or None when every one is typical.
pub(crate) fn farthest_outside(values: &[(&str, f64)]) -> Option<(&'static str, f64, String)> {
    values
        .iter()
        .filter_map(|&(key, value)| {
            let r = typical_range(key)?;
            let factor = r.factor_outside(value)?;
            Some((r, value, factor))
        })
        .max_by(|a, b| a.2.total_cmp(&b.2))
        .and_then(|(r, value, _)| Some((r.key, value, r.outside(value)?)))
}

/// The plausibility warnings of a validated scenario, in file order (see the module's table).
pub(crate) fn scenario_warnings(s: &Scenario) -> Vec<Warning> {
    let mut out = Vec::new();
    let servo = s.servo();
    let p = &servo.params;
    let values = plant_values(p);
    let free = p.flow_gain * p.current_limit_ma * p.supply_pressure_pa.sqrt() / p.piston_area_m2;
    for (r, &value) in PLANT_RANGES.iter().zip(&values) {
        if let Some(outside) = r.outside(value) {
            let mut message = format!("{} = {} {outside}", r.key, Num(value));
            if r.key == "plant.supply_pressure_pa" {
                message.push_str(&format!(
                    "; it gives a no-load speed K_i i_max sqrt(Ps) / A of {} m/s",
                    g5(free)
                ));
            }
            out.push(Warning {
                key: r.key.into(),
                value,
                bound: r.bound(),
                message,
            });
        }
    }

    let timing = s.timing();
    let reference = s.reference().clone();
    let v_max = max_steady_velocity_m_per_s(servo);
    let (key, value, peak) = match &reference {
        Reference::Step {
            velocity_m_per_s, ..
        }
        | Reference::Ramp {
            velocity_m_per_s, ..
        } => (
            "reference.velocity_m_per_s",
            *velocity_m_per_s,
            velocity_m_per_s.abs(),
        ),
        Reference::Table(table) => (
            "reference.values_m_per_s",
            table.max_abs_value(),
            table.max_abs_value(),
        ),
        Reference::Sine {
            offset_m_per_s,
            amplitude_m_per_s,
            ..
        } => {
            if offset_m_per_s.abs() > v_max {
                (
                    "reference.offset_m_per_s",
                    *offset_m_per_s,
                    offset_m_per_s.abs(),
                )
            } else {
                (
                    "reference.amplitude_m_per_s",
                    *amplitude_m_per_s,
                    offset_m_per_s.abs() + amplitude_m_per_s,
                )
            }
        }
    };
    if peak > v_max {
        let what = if peak > value.abs() {
            format!(
                " (the sine peaks at |reference.offset_m_per_s| + amplitude = {} m/s)",
                Num(peak)
            )
        } else {
            String::new()
        };
        // The load's law is C |v|^n: its exponent matters as much as C when it is not the
        // paper's 2.
        let exponent = if (servo.load.exponent - 2.0).abs() > 0.0 {
            format!(", load.exponent = {}", Num(servo.load.exponent))
        } else {
            String::new()
        };
        out.push(Warning {
            key: key.into(),
            value,
            bound: format!("<= {} m/s", g5(v_max)),
            message: format!(
                "{key} = {}{what} is above {} m/s, the largest steady speed the servo can drive: the valve at plant.current_limit_ma = {} mA from plant.supply_pressure_pa = {} Pa against the load (load.coefficient = {}{exponent}; no-load speed K_i i_max sqrt(Ps) / A = {} m/s); the command cannot be followed",
                Num(value),
                g5(v_max),
                Num(p.current_limit_ma),
                Num(p.supply_pressure_pa),
                Num(servo.load.coefficient),
                g5(free),
            ),
        });
    }
    if let Reference::Ramp {
        rate_m_per_s2,
        velocity_m_per_s,
    } = reference
    {
        let t_end = velocity_m_per_s.abs() / rate_m_per_s2;
        if t_end > timing.duration_s {
            out.push(Warning {
                key: "reference.rate_m_per_s2".into(),
                value: rate_m_per_s2,
                bound: format!(
                    ">= |velocity_m_per_s| / simulation.duration_s = {} m/s^2",
                    g5(velocity_m_per_s.abs() / timing.duration_s)
                ),
                message: format!(
                    "reference.rate_m_per_s2 = {} reaches reference.velocity_m_per_s = {} only at t = {} s, after the end of the run (simulation.duration_s = {} s); the metrics of y = v / r use that end value",
                    Num(rate_m_per_s2),
                    Num(velocity_m_per_s),
                    g5(t_end),
                    Num(timing.duration_s)
                ),
            });
        }
    }

    // Sampling: a frequency at or above a Nyquist limit is aliased, from the finest grid out.
    let dt = timing.dt_s;
    let period = timing.controller_period_s();
    let record = dt * s.record_every() as f64;
    let nyquist = |f: f64, controller: bool| -> Option<(String, String)> {
        let limits = [
            (dt, "the RK4 step simulation.dt_s", true),
            (
                period,
                "the controller period simulation.controller_period_s",
                controller,
            ),
            (
                record,
                "the recorded samples (simulation.dt_s x simulation.record_every)",
                true,
            ),
        ];
        limits
            .iter()
            .filter(|(_, _, applies)| *applies)
            .find(|(t, _, _)| f >= 0.5 / t)
            .map(|(t, what, _)| {
                (
                    format!("< 1 / (2 x {} s) = {} Hz", Num(*t), g5(0.5 / t)),
                    format!("{what} = {} s", Num(*t)),
                )
            })
    };
    let sine = match reference {
        Reference::Sine { frequency_hz, .. } => {
            Some(("reference.frequency_hz", frequency_hz, true))
        }
        _ => None,
    };
    let load = &servo.load;
    let disturbance =
        (load.amplitude > 0.0).then_some(("load.frequency_hz", load.frequency_hz, false));
    for (key, f, controller) in sine.into_iter().chain(disturbance) {
        if let Some((bound, what)) = nyquist(f, controller) {
            out.push(Warning {
                key: key.into(),
                value: f,
                bound: bound.clone(),
                message: format!(
                    "{key} = {} Hz is beyond the Nyquist limit of {what}: it must be {bound} to be resolved, and is aliased",
                    Num(f)
                ),
            });
        }
    }
    out.extend(observer_warnings(s));
    out
}

/// The observer's warnings: a w_o T above 0.2, and the design rule's window empty when the
/// observer takes its default w_o.
fn observer_warnings(s: &Scenario) -> Vec<Warning> {
    use crate::sensor::AccelerationSensor;
    use crate::state_observer::{
        bandwidth_window, velocity_noise_std_m_per_s, ObserverSpec, Source,
    };
    let AccelerationSensor::Observer(spec) = s.sensor().acceleration else {
        return Vec::new();
    };
    let (w_o, source) = match spec {
        ObserverSpec::Eso {
            bandwidth_rad_per_s,
            bandwidth_source,
            ..
        }
        | ObserverSpec::ModelEso {
            bandwidth_rad_per_s,
            bandwidth_source,
            ..
        } => (bandwidth_rad_per_s, bandwidth_source),
        ObserverSpec::Kalman { .. } => return Vec::new(),
    };
    let period = s.timing().controller_period_s();
    let key = "observer.bandwidth_rad_per_s";
    let mut out = Vec::new();
    if w_o * period > crate::state_observer::INACCURATE_BANDWIDTH_PERIOD {
        out.push(Warning {
            key: key.into(),
            value: w_o,
            bound: format!(
                "<= 0.2 / simulation.controller_period_s = {} rad/s",
                g5(0.2 / period)
            ),
            message: crate::state_observer::inaccurate_bandwidth(w_o, period),
        });
    }
    if source == Source::Default {
        let sensor = s.sensor();
        let window = bandwidth_window(
            s.model().natural_frequency_rad_per_s(),
            period,
            sensor.delay_periods,
            velocity_noise_std_m_per_s(
                sensor.velocity_noise_std_m_per_s,
                sensor.velocity_resolution_m_per_s,
            ),
            s.reference().nominal_m_per_s(),
        );
        if let Some(message) = window.warning() {
            out.push(Warning {
                key: key.into(),
                value: w_o,
                bound: format!(
                    "in the design rule's window [{}, {}] rad/s",
                    g5(window.lower_rad_per_s),
                    g5(window.upper_rad_per_s)
                ),
                message: format!("{key}: {message}"),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Override;

    const FIG4A: &str = include_str!("../../../scenarios/fig4a.toml");

    /// The warnings of `text` with the overrides `sets`.
    fn warnings_of(text: &str, sets: &[&str]) -> Vec<Warning> {
        let overrides: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
        Scenario::parse(text, "fig4a", &overrides)
            .unwrap()
            .warnings()
    }

    fn warnings(sets: &[&str]) -> Vec<Warning> {
        warnings_of(FIG4A, sets)
    }

    /// Fig. 4(a) with the sine reference offset + amplitude sin(2 pi f t), and `sets`.
    fn sine(offset: f64, amplitude: f64, f: f64, sets: &[&str]) -> Vec<Warning> {
        let text = FIG4A.replace(
            "kind = \"step\"\nvelocity_m_per_s = 0.015",
            &format!("kind = \"sine\"\noffset_m_per_s = {offset:?}\namplitude_m_per_s = {amplitude:?}\nfrequency_hz = {f:?}\n#"),
        );
        warnings_of(&text, sets)
    }

    #[test]
    fn the_paper_and_the_bundled_scenarios_have_no_warning() {
        assert_eq!(warnings(&[]), Vec::new());
        for (path, _, s) in crate::testing::bundled_scenarios() {
            assert_eq!(s.warnings(), Vec::new(), "{}", path.display());
        }
    }

    #[test]
    fn a_command_beyond_the_servos_speed_is_warned_with_the_bound() {
        let w = warnings(&["reference.velocity_m_per_s=15"]);
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].key, "reference.velocity_m_per_s");
        assert!((w[0].value - 15.0).abs() < 1e-12);
        assert_eq!(w[0].bound, "<= 0.030753 m/s");
        assert_eq!(
            w[0].message,
            "reference.velocity_m_per_s = 15 is above 0.030753 m/s, the largest steady speed the servo can drive: the valve at plant.current_limit_ma = 15 mA from plant.supply_pressure_pa = 6860000 Pa against the load (load.coefficient = 4900000; no-load speed K_i i_max sqrt(Ps) / A = 0.041872 m/s); the command cannot be followed"
        );
        // Negative commands too, and a sine's peak (offset + amplitude).
        assert_eq!(warnings(&["reference.velocity_m_per_s=-0.04"]).len(), 1);
        assert_eq!(sine(0.015, 0.005, 5.0, &[]), Vec::new());
        let w = sine(0.025, 0.01, 5.0, &[]);
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].key, "reference.amplitude_m_per_s");
        assert!(
            w[0].message.starts_with("reference.amplitude_m_per_s = 0.01 (the sine peaks at |reference.offset_m_per_s| + amplitude = 0.035 m/s) is above 0.030753 m/s"),
            "{}",
            w[0].message
        );
        assert_eq!(sine(0.04, 0.0, 5.0, &[])[0].key, "reference.offset_m_per_s");
    }

    /// Issue 27, item 4: with a load exponent other than the paper's 2, the warning names it
    /// beside the coefficient (the bound depends on both).
    #[test]
    fn a_command_beyond_the_servos_speed_names_a_load_exponent_other_than_2() {
        let w = warnings(&["load.exponent=1.5", "reference.velocity_m_per_s=15"]);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].message.contains(
                "against the load (load.coefficient = 4900000, load.exponent = 1.5; no-load speed"
            ),
            "{}",
            w[0].message
        );
        let w = warnings(&["reference.velocity_m_per_s=15"]);
        assert!(!w[0].message.contains("load.exponent"), "{}", w[0].message);
    }

    #[test]
    fn a_ramp_that_ends_after_the_run_is_warned() {
        let text = FIG4A.replace("kind = \"step\"", "kind = \"ramp\"\nrate_m_per_s2 = 0.05");
        let w = warnings_of(&text, &[]);
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].key, "reference.rate_m_per_s2");
        assert_eq!(
            w[0].bound,
            ">= |velocity_m_per_s| / simulation.duration_s = 0.075 m/s^2"
        );
        assert_eq!(
            w[0].message,
            "reference.rate_m_per_s2 = 0.05 reaches reference.velocity_m_per_s = 0.015 only at t = 0.3 s, after the end of the run (simulation.duration_s = 0.2 s); the metrics of y = v / r use that end value"
        );
    }

    #[test]
    fn frequencies_beyond_a_nyquist_limit_are_warned() {
        assert_eq!(sine(0.015, 0.001, 100.0, &[]), Vec::new());
        // The RK4 step's limit (1 / (2 x 50 us) = 10 kHz) comes first.
        let w = sine(0.015, 0.001, 2e4, &[]);
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].key, "reference.frequency_hz");
        assert_eq!(w[0].bound, "< 1 / (2 x 5e-5 s) = 10000 Hz");
        assert_eq!(
            w[0].message,
            "reference.frequency_hz = 20000 Hz is beyond the Nyquist limit of the RK4 step simulation.dt_s = 5e-5 s: it must be < 1 / (2 x 5e-5 s) = 10000 Hz to be resolved, and is aliased"
        );
        // The controller period's, then the recorded samples'.
        let w = sine(
            0.015,
            0.001,
            2000.0,
            &["simulation.controller_period_s=5e-4"],
        );
        assert!(
            w[0].message
                .contains("the controller period simulation.controller_period_s = 0.0005 s"),
            "{w:?}"
        );
        let w = sine(0.015, 0.001, 600.0, &["simulation.record_every=20"]);
        assert!(
            w[0].message.contains(
                "of the recorded samples (simulation.dt_s x simulation.record_every) = 0.001 s"
            ),
            "{w:?}"
        );
        // The load's sinusoid, which only the plant (and the recorder) sees.
        let w = warnings(&["load.amplitude=1e5", "load.frequency_hz=2e4"]);
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].key, "load.frequency_hz");
        let none = warnings(&[
            "load.amplitude=1e5",
            "load.frequency_hz=2000",
            "simulation.controller_period_s=5e-4",
        ]);
        assert_eq!(none, Vec::new());
        // Without an amplitude the frequency does nothing.
        assert_eq!(warnings(&["load.frequency_hz=2e4"]), Vec::new());
    }

    #[test]
    fn a_low_supply_is_warned_with_the_no_load_speed_it_gives() {
        let w = warnings(&["plant.supply_pressure_pa=68.6"]);
        assert_eq!(w.len(), 2, "{w:?}");
        assert_eq!(w[0].key, "plant.supply_pressure_pa");
        assert_eq!(w[0].bound, "in [1e5, 1e8] Pa");
        assert_eq!(
            w[0].message,
            "plant.supply_pressure_pa = 68.6 is 1460 times below the typical range, 1e5 to 1e8 Pa (a unit typo?); it gives a no-load speed K_i i_max sqrt(Ps) / A of 0.00013241 m/s"
        );
        assert_eq!(w[1].key, "reference.velocity_m_per_s");
    }
}
