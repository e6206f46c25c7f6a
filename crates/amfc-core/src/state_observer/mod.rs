//! The state observers of a real loop, as a scenario configures them (docs/model.md §13): the
//! closed, typed [`ObserverSpec`] that validation builds from `sensor.acceleration =
//! "observer"` and `[observer]` (its defaults computed here: w_o from the design rule, b0 from
//! the linearisation, the Kalman sigma from the sensor), the observer it builds
//! ([`ObserverSpec::build`], an [`amfc_control::AnyObserver`]), and the design report's observer
//! section ([`ObserverDesign`], `amfc design`).
//!
//! The observers themselves (their equations) live in [`amfc_control::observer`], once; the
//! steady-state Kalman gain ([`kalman_design`]) and the design rule ([`bandwidth_window`]) are
//! computed here.
//!
//! | module | what |
//! |---|---|
//! | `kalman.rs` | [`kalman_design`]: the Riccati equation of the `kalman` observer, its gain K |
//! | `rule.rs` | [`bandwidth_window`]: the design rule for w_o; the ESO's acceleration noise |
//! | `report.rs` | [`ObserverDesign`]: the design report's observer section, its JSON and text |

mod kalman;
mod report;
mod rule;

use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::control::{
    AnyObserver, Differentiate2, Eso, Kalman, ModelEso, ObserverPeriod, ServoModel,
};
use crate::error::{Error, Num, Result};
use crate::linearize::linearize;
use crate::plant::Servo;

pub use kalman::{kalman_design, KalmanDesign};
pub(crate) use report::inaccurate_bandwidth;
pub use report::ObserverDesign;
pub use rule::{
    acceleration_noise_std_exact_m_per_s2, acceleration_noise_std_m_per_s2, bandwidth_window,
    BandwidthWindow, UpperBound, DELAY_FACTOR, LOWER_FACTOR, NOISE_CONSTANT, NOISE_FRACTION,
    SAMPLING_FACTOR,
};

/// w_o T above this is accepted with a warning: forward Euler's error grows with w_o T.
pub const INACCURATE_BANDWIDTH_PERIOD: f64 = 0.2;

/// Which observer `observer.kind` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObserverKind {
    /// The linear ESO (the default).
    #[default]
    Eso,
    /// The ESO on the servo's nominal model.
    ModelEso,
    /// The steady-state Kalman filter.
    Kalman,
}

impl ObserverKind {
    /// The three, in the order messages list them.
    pub const ALL: [ObserverKind; 3] = [
        ObserverKind::Eso,
        ObserverKind::ModelEso,
        ObserverKind::Kalman,
    ];

    /// `eso`, `model_eso` or `kalman`.
    pub fn name(&self) -> &'static str {
        match self {
            ObserverKind::Eso => "eso",
            ObserverKind::ModelEso => "model_eso",
            ObserverKind::Kalman => "kalman",
        }
    }

    /// The kind named `name`, or the message that lists the three.
    pub fn from_name(name: &str) -> Result<Self> {
        ObserverKind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                Error::parse(format!(
                    "observer.kind: unknown value {}; expected \"eso\", \"model_eso\" or \"kalman\"",
                    crate::echo::quoted(name)
                ))
            })
    }

    /// The `[observer]` keys this kind uses besides `kind`.
    pub fn keys(&self) -> &'static [&'static str] {
        match self {
            ObserverKind::Eso => &["bandwidth_rad_per_s", "input_gain"],
            ObserverKind::ModelEso => &["bandwidth_rad_per_s"],
            ObserverKind::Kalman => &[
                "input_gain",
                "process_noise",
                "measurement_noise_std_m_per_s",
            ],
        }
    }
}

/// Where a value of the spec came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Given in `[observer]`.
    Given,
    /// The default: the design rule (w_o), the linearisation (b0) or the sensor (sigma).
    Default,
}

impl Source {
    /// `given` or `default`.
    pub fn name(&self) -> &'static str {
        match self {
            Source::Given => "given",
            Source::Default => "default",
        }
    }
}

/// The observer of a scenario, every value resolved and checked: what the loop builds with
/// [`ObserverSpec::build`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObserverSpec {
    /// The linear ESO.
    Eso {
        /// w_o (rad/s).
        bandwidth_rad_per_s: f64,
        /// Where w_o came from.
        bandwidth_source: Source,
        /// b0 (m/s^3 per mA).
        input_gain: f64,
        /// Where b0 came from.
        input_gain_source: Source,
    },
    /// The ESO on the servo's nominal model.
    ModelEso {
        /// w_o (rad/s).
        bandwidth_rad_per_s: f64,
        /// Where w_o came from.
        bandwidth_source: Source,
        /// The servo's nominal model.
        model: ServoModel,
    },
    /// The steady-state Kalman filter.
    Kalman {
        /// b0 (m/s^3 per mA).
        input_gain: f64,
        /// Where b0 came from.
        input_gain_source: Source,
        /// q, sigma, the gain.
        design: KalmanDesign,
        /// Where sigma came from.
        measurement_noise_source: Source,
    },
}

impl ObserverSpec {
    /// Which kind.
    pub fn kind(&self) -> ObserverKind {
        match self {
            ObserverSpec::Eso { .. } => ObserverKind::Eso,
            ObserverSpec::ModelEso { .. } => ObserverKind::ModelEso,
            ObserverSpec::Kalman { .. } => ObserverKind::Kalman,
        }
    }

    /// w_o (rad/s) of an ESO; None for the Kalman filter.
    pub fn bandwidth_rad_per_s(&self) -> Option<f64> {
        match self {
            ObserverSpec::Eso {
                bandwidth_rad_per_s,
                ..
            }
            | ObserverSpec::ModelEso {
                bandwidth_rad_per_s,
                ..
            } => Some(*bandwidth_rad_per_s),
            ObserverSpec::Kalman { .. } => None,
        }
    }

    /// The observer, from rest, at the controller period and sensor delay of `timing`.
    pub fn build(&self, timing: ObserverPeriod) -> Result<AnyObserver> {
        Ok(match *self {
            ObserverSpec::Eso {
                bandwidth_rad_per_s,
                input_gain,
                ..
            } => AnyObserver::Eso(Eso::new(bandwidth_rad_per_s, input_gain, timing)?),
            ObserverSpec::ModelEso {
                bandwidth_rad_per_s,
                model,
                ..
            } => AnyObserver::ModelEso(ModelEso::new(bandwidth_rad_per_s, model, timing)?),
            ObserverSpec::Kalman {
                input_gain, design, ..
            } => AnyObserver::Kalman(Kalman::new(design.gain, input_gain, timing)?),
        })
    }
}

/// The spec as the design report shows it: `kind`, then its values and their sources.
impl Serialize for ObserverSpec {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("kind", self.kind().name())?;
        match self {
            ObserverSpec::Eso {
                bandwidth_rad_per_s,
                bandwidth_source,
                input_gain,
                input_gain_source,
            } => {
                map.serialize_entry("bandwidth_rad_per_s", bandwidth_rad_per_s)?;
                map.serialize_entry("bandwidth_source", bandwidth_source.name())?;
                map.serialize_entry("input_gain", input_gain)?;
                map.serialize_entry("input_gain_source", input_gain_source.name())?;
            }
            ObserverSpec::ModelEso {
                bandwidth_rad_per_s,
                bandwidth_source,
                ..
            } => {
                map.serialize_entry("bandwidth_rad_per_s", bandwidth_rad_per_s)?;
                map.serialize_entry("bandwidth_source", bandwidth_source.name())?;
            }
            ObserverSpec::Kalman {
                input_gain,
                input_gain_source,
                design,
                measurement_noise_source,
            } => {
                map.serialize_entry("input_gain", input_gain)?;
                map.serialize_entry("input_gain_source", input_gain_source.name())?;
                map.serialize_entry("process_noise", &design.process_noise)?;
                map.serialize_entry(
                    "measurement_noise_std_m_per_s",
                    &design.measurement_noise_std_m_per_s,
                )?;
                map.serialize_entry("measurement_noise_source", measurement_noise_source.name())?;
                map.serialize_entry("period_s", &design.period_s)?;
                map.serialize_entry("gain", &design.gain)?;
                map.serialize_entry("covariance", &design.covariance)?;
                map.serialize_entry("spectral_radius", &design.spectral_radius)?;
            }
        }
        map.end()
    }
}

/// b0 = B_p\[1\] of the servo's linearisation at the velocity `v_star_m_per_s` (docs/model.md §12:
/// the command's nominal value; an external force and the sign of i* included), m/s^3 per mA.
///
/// ```
/// # use amfc_core::scenario::Scenario;
/// # use amfc_core::state_observer::input_gain;
/// let s = Scenario::paper("fig4a").unwrap();
/// let b0 = input_gain(s.servo(), 0.015).unwrap();
/// assert!((b0 - 87.535).abs() < 5e-4);
/// ```
pub fn input_gain(servo: &Servo, v_star_m_per_s: f64) -> Result<f64> {
    Ok(linearize(servo, v_star_m_per_s)?.b_p[1])
}

/// The servo's nominal model for `model_eso`: the plant's constants with the load coefficient
/// C0 and exponent n the linearisation takes (the constant coefficient, or a table's last
/// value).
pub fn servo_model(servo: &Servo) -> ServoModel {
    let p = &servo.params;
    ServoModel {
        mass_kg: p.mass_kg,
        viscous_damping_n_s_per_m: p.viscous_damping_n_s_per_m,
        load_coefficient: servo.load.coefficient,
        load_exponent: servo.load.exponent,
        piston_area_m2: p.piston_area_m2,
        flow_gain: p.flow_gain,
        supply_pressure_pa: p.supply_pressure_pa,
        bulk_modulus_pa: p.bulk_modulus_pa,
        total_volume_m3: p.total_volume_m3,
        leakage_m5_per_n_s: p.leakage_m5_per_n_s,
    }
}

/// The velocity noise a sensor gives, its quantisation counted as uniform noise:
/// sqrt(std^2 + res^2 / 12) (m/s).
pub fn velocity_noise_std_m_per_s(noise_std_m_per_s: f64, resolution_m_per_s: f64) -> f64 {
    (noise_std_m_per_s * noise_std_m_per_s + resolution_m_per_s * resolution_m_per_s / 12.0).sqrt()
}

/// w_o checked against the period: finite and > 0, and w_o T < 1, with the bound's value.
pub(crate) fn check_bandwidth(field: &str, w_o: f64, period_s: f64) -> Result<f64> {
    crate::error::check_positive(field, w_o)?;
    if !(w_o * period_s < 1.0) {
        return Err(Error::out_of_range(
            field,
            format!(
                "< 1 / simulation.controller_period_s = {} (from w_o T = 1 on, the error dynamics' triple eigenvalue 1 - w_o T is <= 0 and the estimates oscillate; it leaves the unit disc at w_o T = 2)",
                Num(1.0 / period_s)
            ),
            w_o,
        ));
    }
    Ok(w_o)
}

/// The second-order differentiator of `sensor.acceleration = "differentiate2"`.
pub fn differentiate2(time_constant_s: f64, period_s: f64) -> Result<AnyObserver> {
    Ok(AnyObserver::Differentiate2(Differentiate2::new(
        time_constant_s,
        period_s,
    )?))
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, None, given values) are compared exactly
mod tests {
    use super::*;
    use crate::control::StateObserver;
    use crate::sensor::NoiseStream;

    #[test]
    fn the_eso_on_pure_noise_has_the_exact_discrete_variance_and_the_formula_within_ten_percent() {
        // y_k = sigma N_k, u = 0: the ESO's z2 is the error dynamics driven by the noise.
        let (t, sigma) = (5e-5, 1e-4);
        for w in [500.0, 1000.0] {
            let mut eso = Eso::new(w, 87.5, ObserverPeriod::new(t, 0).unwrap()).unwrap();
            let mut noise = NoiseStream::new(11);
            let (skip, n) = (5_000, 400_000);
            let (mut sum, mut sum2) = (0.0, 0.0);
            for k in 0..skip + n {
                let (_, a) = eso.update(sigma * noise.next_standard_normal(), 0.0);
                if k >= skip {
                    sum += a;
                    sum2 += a * a;
                }
            }
            let mean = sum / n as f64;
            let simulated = (sum2 / n as f64 - mean * mean).sqrt();
            let exact = acceleration_noise_std_exact_m_per_s2(sigma, t, w);
            let formula = acceleration_noise_std_m_per_s2(sigma, t, w);
            // The samples are correlated over about 1 / (w T) periods: 400k of them estimate
            // the standard deviation to about 1 %.
            assert!(
                (simulated / exact - 1.0).abs() < 0.03,
                "w_o {w}: simulated {simulated:e}, exact {exact:e}"
            );
            assert!(
                (formula / simulated - 1.0).abs() < 0.10,
                "w_o {w}: formula {formula:e}, simulated {simulated:e}"
            );
        }
    }

    #[test]
    fn b0_at_fig4a_is_87_535() {
        let s = crate::scenario::Scenario::paper("fig4a").unwrap();
        let b0 = input_gain(s.servo(), 0.015).unwrap();
        // (A / M) (4 beta / V_t) K_i sqrt(P_s - P_L*), P_L* = (B v* + C0 v*^2) / A.
        let (a, m, beta, vt, ki, ps): (f64, f64, f64, f64, f64, f64) =
            (1.52e-3, 53.4, 3.43e8, 1.79e-3, 1.62e-9, 6.86e6);
        let v = 0.015;
        let p_l = (88.2 * v + 4.9e6 * v * v) / a;
        let by_hand = (a / m) * (4.0 * beta / vt) * ki * (ps - p_l).sqrt();
        assert!((b0 - by_hand).abs() <= 1e-12 * by_hand, "{b0} vs {by_hand}");
        assert!((b0 - 87.535).abs() < 5e-4, "{b0}");
    }

    #[test]
    fn kinds_and_their_keys() {
        assert_eq!(
            ObserverKind::from_name("model_eso").unwrap(),
            ObserverKind::ModelEso
        );
        assert_eq!(
            ObserverKind::from_name("luenberger").unwrap_err().to_string(),
            "observer.kind: unknown value \"luenberger\"; expected \"eso\", \"model_eso\" or \"kalman\""
        );
        assert!(ObserverKind::Kalman.keys().contains(&"process_noise"));
        assert!(!ObserverKind::ModelEso.keys().contains(&"input_gain"));
        assert_eq!(velocity_noise_std_m_per_s(3e-5, 0.0), 3e-5);
        assert!((velocity_noise_std_m_per_s(0.0, 1e-5) - 1e-5 / 12f64.sqrt()).abs() < 1e-20);
    }
}
