//! Frequency responses of the linearised loop at an operating point v* (`amfc bode`,
//! docs/model.md §12): [`frequency_response`] gives, on a log-spaced grid of frequencies, the
//! gain and the unwrapped phase of the plant i -> v, the reference model r -> v_m, the PID's
//! closed loop r -> v and the AMFC's closed loop r -> v in its linear region, and the gain and
//! phase margins of the PID's open loop ([`Margins`]). One result type,
//! [`FrequencyResponse`], serialises for JSON and gives the CSV's columns and rows.
//!
//! ```text
//! G_p(s) = [1 0] (s I - A_p)^-1 B_p                   the plant of eqns 5-7 at v* (exact A_p)
//! V(s)   = 1 | 1 / (tau_v s + 1) | w_v^2 / (s^2 + 2 z_v w_v s + w_v^2)    the valve ([valve])
//! G(s)   = V(s) G_p(s)                                 i -> v
//! H(s)   = e^(-s D T)                                  the sensor delay ([sensor])
//! A(s)   = s  |  s / (tau_d s + 1)                     the acceleration: plant's, or differentiated
//! plant column:  G(s) H(s)                             i -> the measured v
//! model:         X_m(s) = (s I - A_m)^-1 B_m,  M(s) = X_m1(s)                      (eqn 12)
//! PID (46):      u = (Kp + KI / s)(r - H v) - Kd A H v
//!                T_pid = G (Kp + KI/s) / (1 + L),   L = G H (Kp + KI/s + Kd A)
//! AMFC (28), linear region (outside the dead zone, unsaturated):
//!                u = k (p12 e1 + p22 e2),  k = theta (w_m^2 - xi_b),  e = X_m r - [H v, A H v]
//!                T_amfc = G k (p12 X_m1 + p22 X_m2) / (1 + G k (p12 + p22 A) H)
//! ```
//! The analysis is continuous-time: the hold of a sampled controller (about half a controller
//! period of delay), the noise and the quantisation are left out, and so are the saturation and
//! the dead zone (the AMFC's columns do not exist for theta = inf or xi_b >= w_m^2).

use nalgebra::{Complex, Matrix2, Vector2};
use serde::Serialize;

use crate::error::{check_positive, Error, Num, Result};
use crate::linearize::{Linearization, OperatingPoint};
use crate::model::ModelMatrices;
use crate::plant::ValveModel;
use crate::scenario::Scenario;
use crate::sensor::AccelerationSensor;

type C64 = Complex<f64>;

/// The grid and the operating point of [`frequency_response`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodeSettings {
    /// The operating point v* (m/s); None: the command's nominal value.
    pub velocity_m_per_s: Option<f64>,
    /// The lowest frequency (Hz), finite, > 0. Default 0.1.
    pub f_min_hz: f64,
    /// The highest frequency (Hz), finite, > `f_min_hz`. Default 1000.
    pub f_max_hz: f64,
    /// Points, log-spaced from `f_min_hz` to `f_max_hz` (both included), in 2 ..= 100000.
    /// Default 200.
    pub points: usize,
}

impl Default for BodeSettings {
    fn default() -> Self {
        BodeSettings {
            velocity_m_per_s: None,
            f_min_hz: 0.1,
            f_max_hz: 1000.0,
            points: 200,
        }
    }
}

impl BodeSettings {
    /// Checks the grid: 0 < f_min < f_max, both finite, 2 <= points <= 100000, v* finite.
    pub fn validate(&self) -> Result<()> {
        check_positive("f_min_hz", self.f_min_hz)?;
        check_positive("f_max_hz", self.f_max_hz)?;
        if !(self.f_max_hz > self.f_min_hz) {
            return Err(Error::out_of_range(
                "f_max_hz",
                format!("> f_min_hz = {}", Num(self.f_min_hz)),
                self.f_max_hz,
            ));
        }
        if !(2..=100_000).contains(&self.points) {
            return Err(Error::out_of_range(
                "points",
                "in 2 ..= 100000",
                self.points as f64,
            ));
        }
        if let Some(v) = self.velocity_m_per_s {
            crate::error::check_finite("velocity_m_per_s", v)?;
        }
        Ok(())
    }

    /// The frequencies (Hz): `points` log-spaced values from `f_min_hz` to `f_max_hz`.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        let (lo, hi) = (self.f_min_hz.log10(), self.f_max_hz.log10());
        let n = self.points.max(2);
        (0..n)
            .map(|i| {
                if i == 0 {
                    self.f_min_hz
                } else if i == n - 1 {
                    self.f_max_hz
                } else {
                    10f64.powf(lo + (hi - lo) * i as f64 / (n - 1) as f64)
                }
            })
            .collect()
    }
}

/// The PID open loop's stability margins (None where there is no crossover).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Margins {
    /// The gain margin (dB), -20 log10 |L| at the phase crossover closest to instability
    /// (smallest |gain margin| in dB).
    pub gain_margin_db: Option<f64>,
    /// Where L(j 2 pi f) crosses the negative real axis, for that gain margin (Hz).
    pub phase_crossover_hz: Option<f64>,
    /// The phase margin (deg, in (-180, 180]): 180 + arg L at the gain crossover with the
    /// smallest |phase margin|.
    pub phase_margin_deg: Option<f64>,
    /// Where |L| = 1, for that phase margin (Hz).
    pub gain_crossover_hz: Option<f64>,
}

/// The frequency responses of a scenario at an operating point: one serialisation (the JSON of
/// `amfc bode --json`: the columns as arrays, the operating point, the gains used and the
/// margins) and the CSV's columns ([`FrequencyResponse::COLUMNS`], [`FrequencyResponse::rows`]).
/// Gains in dB, phases in degrees, unwrapped along the frequency from their principal value at
/// the first one; a value that does not exist is None (JSON null, an empty CSV cell).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrequencyResponse {
    /// The operating point v*, P_l*, i* of the linearisation.
    pub operating_point: OperatingPoint,
    /// The loop's constants: the linearisation, the gains and the sensor and valve terms.
    pub loop_terms: LoopTerms,
    /// The frequencies (Hz).
    pub f_hz: Vec<f64>,
    /// |G H| of the plant i -> v (dB), with the valve and the sensor delay.
    pub plant_gain_db: Vec<Option<f64>>,
    /// arg G H (deg).
    pub plant_phase_deg: Vec<Option<f64>>,
    /// |M| of the reference model r -> v_m (dB).
    pub model_gain_db: Vec<Option<f64>>,
    /// arg M (deg).
    pub model_phase_deg: Vec<Option<f64>>,
    /// |T_pid| of the PID's closed loop r -> v (dB).
    pub pid_loop_gain_db: Vec<Option<f64>>,
    /// arg T_pid (deg).
    pub pid_loop_phase_deg: Vec<Option<f64>>,
    /// |T_amfc| of the AMFC's closed loop r -> v in its linear region (dB); None throughout
    /// when the law has no linear region (theta = inf, or xi_b >= w_m^2).
    pub amfc_loop_gain_db: Vec<Option<f64>>,
    /// arg T_amfc (deg).
    pub amfc_loop_phase_deg: Vec<Option<f64>>,
    /// The PID open loop's margins.
    pub margins: Margins,
}

/// The constants of the linear loop, as used (for a reader who wants to check them, or to
/// build the same loop elsewhere).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopTerms {
    /// The exact A_p of eqns 5-7 for x_p = [v, dv/dt], rows (1/s, 1/s^2).
    pub a_p: [[f64; 2]; 2],
    /// B_p (m/(s^3 mA)).
    pub b_p: [f64; 2],
    /// A_m of the reference model.
    pub a_m: [[f64; 2]; 2],
    /// B_m of the reference model.
    pub b_m: [f64; 2],
    /// PID gains Kp (mA/(m/s)), KI (mA/m), Kd (mA s^2/m).
    pub pid_kp: f64,
    /// KI (mA/m).
    pub pid_ki: f64,
    /// Kd (mA s^2/m).
    pub pid_kd: f64,
    /// The AMFC's p12 (None without an AMFC design).
    pub amfc_p12: Option<f64>,
    /// The AMFC's p22.
    pub amfc_p22: Option<f64>,
    /// k = theta (w_m^2 - xi_b) (mA per unit of f_e); None without a linear region.
    pub amfc_k: Option<f64>,
    /// The sensor delay D T (s).
    pub delay_s: f64,
    /// tau_d of a differentiated acceleration (s); None for the plant's acceleration.
    pub differentiator_time_constant_s: Option<f64>,
    /// The valve: `ideal`, `first_order` or `second_order`.
    pub valve_model: &'static str,
    /// tau_v (s) of a first-order valve.
    pub valve_time_constant_s: Option<f64>,
    /// w_v (rad/s) of a second-order valve.
    pub valve_natural_frequency_rad_per_s: Option<f64>,
    /// z_v of a second-order valve.
    pub valve_damping_ratio: Option<f64>,
}

impl FrequencyResponse {
    /// The CSV's columns, in order.
    pub const COLUMNS: [&'static str; 9] = [
        "f_hz",
        "plant_gain_db",
        "plant_phase_deg",
        "model_gain_db",
        "model_phase_deg",
        "pid_loop_gain_db",
        "pid_loop_phase_deg",
        "amfc_loop_gain_db",
        "amfc_loop_phase_deg",
    ];

    /// One row per frequency, in [`FrequencyResponse::COLUMNS`] order.
    pub fn rows(&self) -> Vec<[Option<f64>; 9]> {
        (0..self.f_hz.len())
            .map(|i| {
                [
                    Some(self.f_hz[i]),
                    self.plant_gain_db[i],
                    self.plant_phase_deg[i],
                    self.model_gain_db[i],
                    self.model_phase_deg[i],
                    self.pid_loop_gain_db[i],
                    self.pid_loop_phase_deg[i],
                    self.amfc_loop_gain_db[i],
                    self.amfc_loop_phase_deg[i],
                ]
            })
            .collect()
    }
}

/// The linear loop of a scenario at an operating point: every transfer function of the module
/// documentation, evaluated at s = j w.
#[derive(Debug, Clone)]
pub(crate) struct LinearLoop {
    pub(crate) a_p: Matrix2<f64>,
    pub(crate) b_p: Vector2<f64>,
    pub(crate) a_m: Matrix2<f64>,
    pub(crate) b_m: Vector2<f64>,
    pub(crate) valve: ValveModel,
    pub(crate) delay_s: f64,
    pub(crate) differentiator_s: Option<f64>,
    pub(crate) kp: f64,
    pub(crate) ki: f64,
    pub(crate) kd: f64,
    /// (k, p12, p22) of the AMFC's linear region.
    pub(crate) amfc: Option<(f64, f64, f64)>,
}

/// x = (s I - a)^-1 b for a 2 x 2 real a at complex s.
fn resolvent(a: &Matrix2<f64>, b: &Vector2<f64>, s: C64) -> [C64; 2] {
    let m11 = s - a[(0, 0)];
    let m12 = C64::from(-a[(0, 1)]);
    let m21 = C64::from(-a[(1, 0)]);
    let m22 = s - a[(1, 1)];
    let det = m11 * m22 - m12 * m21;
    // The inverse of [[m11, m12], [m21, m22]] is [[m22, -m12], [-m21, m11]] / det.
    [
        (m22 * b[0] - m12 * b[1]) / det,
        (-m21 * b[0] + m11 * b[1]) / det,
    ]
}

impl LinearLoop {
    /// V(s) of the valve.
    fn valve(&self, s: C64) -> C64 {
        match self.valve {
            ValveModel::Ideal => C64::from(1.0),
            ValveModel::FirstOrder(v) => C64::from(1.0) / (s * v.time_constant_s + 1.0),
            ValveModel::SecondOrder(v) => {
                let w = v.natural_frequency_rad_per_s;
                let z = v.damping_ratio;
                C64::from(w * w) / (s * s + s * (2.0 * z * w) + w * w)
            }
        }
    }

    /// G(s) = V(s) G_p(s): i -> v.
    pub(crate) fn plant(&self, s: C64) -> C64 {
        self.valve(s) * resolvent(&self.a_p, &self.b_p, s)[0]
    }

    /// H(s) = e^(-s D T).
    pub(crate) fn delay(&self, s: C64) -> C64 {
        (-s * self.delay_s).exp()
    }

    /// A(s): the measured acceleration per unit of measured velocity.
    pub(crate) fn acceleration(&self, s: C64) -> C64 {
        match self.differentiator_s {
            None => s,
            Some(tau) => s / (s * tau + 1.0),
        }
    }

    /// The PID's open loop L(s) = G H (Kp + KI/s + Kd A).
    pub(crate) fn pid_open_loop(&self, s: C64) -> C64 {
        let c = C64::from(self.kp) + C64::from(self.ki) / s + self.acceleration(s) * self.kd;
        self.plant(s) * self.delay(s) * c
    }

    /// T_pid(s) = G (Kp + KI/s) / (1 + L).
    fn pid_loop(&self, s: C64) -> C64 {
        let c_r = C64::from(self.kp) + C64::from(self.ki) / s;
        self.plant(s) * c_r / (self.pid_open_loop(s) + 1.0)
    }

    /// M(s): r -> v_m.
    fn model(&self, s: C64) -> C64 {
        resolvent(&self.a_m, &self.b_m, s)[0]
    }

    /// T_amfc(s), when the law has a linear region.
    fn amfc_loop(&self, s: C64) -> Option<C64> {
        let (k, p12, p22) = self.amfc?;
        let x_m = resolvent(&self.a_m, &self.b_m, s);
        let g = self.plant(s);
        let forward = g * k * (x_m[0] * p12 + x_m[1] * p22);
        let feedback = g * k * (self.acceleration(s) * p22 + p12) * self.delay(s);
        Some(forward / (feedback + 1.0))
    }
}

/// 20 log10 |h| (dB), None when not finite.
fn gain_db(h: C64) -> Option<f64> {
    let g = 20.0 * h.norm().log10();
    g.is_finite().then_some(g)
}

/// The phases (deg) of `values`, unwrapped: each differs from the one before by less than 180
/// degrees, the first is the principal value in (-180, 180]. A missing value restarts the
/// unwrapping at the next one.
fn unwrapped_phases_deg(values: &[Option<C64>]) -> Vec<Option<f64>> {
    let mut out = Vec::with_capacity(values.len());
    let mut last: Option<f64> = None;
    for h in values {
        let phase = h
            .filter(|h| h.re.is_finite() && h.im.is_finite() && h.norm() > 0.0)
            .map(|h| {
                let p = h.im.atan2(h.re).to_degrees();
                match last {
                    None => p,
                    Some(prev) => p + 360.0 * ((prev - p) / 360.0).round(),
                }
            });
        last = phase;
        out.push(phase);
    }
    out
}

/// The frequency responses of `scenario` at the operating point and on the grid of `settings`
/// (module documentation). Errors when the plant cannot be linearised at v*
/// ([`Error::UnreachableOperatingPoint`], saying which current it would need) or the grid is
/// invalid.
pub fn frequency_response(
    scenario: &Scenario,
    settings: &BodeSettings,
) -> Result<FrequencyResponse> {
    settings.validate()?;
    let (lin, lp, gains) = linear_loop(scenario, settings.velocity_m_per_s)?;
    let pid = scenario.pid_gains();
    let delay_s = lp.delay_s;
    let differentiator_s = lp.differentiator_s;
    let amfc = lp.amfc;
    let f_hz = settings.frequencies_hz();
    let at = |f: f64| C64::new(0.0, 2.0 * std::f64::consts::PI * f);
    let plant: Vec<Option<C64>> = f_hz
        .iter()
        .map(|&f| Some(lp.plant(at(f)) * lp.delay(at(f))))
        .collect();
    let model_h: Vec<Option<C64>> = f_hz.iter().map(|&f| Some(lp.model(at(f)))).collect();
    let pid_h: Vec<Option<C64>> = f_hz.iter().map(|&f| Some(lp.pid_loop(at(f)))).collect();
    let amfc_h: Vec<Option<C64>> = f_hz.iter().map(|&f| lp.amfc_loop(at(f))).collect();
    let gains_of = |h: &[Option<C64>]| h.iter().map(|h| h.and_then(gain_db)).collect();
    let matrix = |m: &Matrix2<f64>| [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]];
    Ok(FrequencyResponse {
        operating_point: lin.point,
        loop_terms: LoopTerms {
            a_p: matrix(&lp.a_p),
            b_p: [lp.b_p[0], lp.b_p[1]],
            a_m: matrix(&lp.a_m),
            b_m: [lp.b_m[0], lp.b_m[1]],
            pid_kp: pid.kp,
            pid_ki: pid.ki,
            pid_kd: pid.kd,
            amfc_p12: gains.map(|g| g.p12),
            amfc_p22: gains.map(|g| g.p22),
            amfc_k: amfc.map(|a| a.0),
            delay_s,
            differentiator_time_constant_s: differentiator_s,
            valve_model: scenario.valve().name(),
            valve_time_constant_s: match scenario.valve() {
                ValveModel::FirstOrder(v) => Some(v.time_constant_s),
                _ => None,
            },
            valve_natural_frequency_rad_per_s: match scenario.valve() {
                ValveModel::SecondOrder(v) => Some(v.natural_frequency_rad_per_s),
                _ => None,
            },
            valve_damping_ratio: match scenario.valve() {
                ValveModel::SecondOrder(v) => Some(v.damping_ratio),
                _ => None,
            },
        },
        f_hz,
        plant_gain_db: gains_of(&plant),
        plant_phase_deg: unwrapped_phases_deg(&plant),
        model_gain_db: gains_of(&model_h),
        model_phase_deg: unwrapped_phases_deg(&model_h),
        pid_loop_gain_db: gains_of(&pid_h),
        pid_loop_phase_deg: unwrapped_phases_deg(&pid_h),
        amfc_loop_gain_db: gains_of(&amfc_h),
        amfc_loop_phase_deg: unwrapped_phases_deg(&amfc_h),
        margins: margins(|w| lp.pid_open_loop(C64::new(0.0, w))),
    })
}

/// What `amfc bode` says of a scenario whose acceleration comes from a state observer
/// (`sensor.acceleration = "observer"`, `"differentiate2"`) or an accelerometer: its loops are
/// computed with the exact acceleration A(s) = s, the ideal ones; None for the plant's
/// acceleration and the differentiator, which the linear loop models.
pub fn acceleration_note(scenario: &Scenario) -> Option<String> {
    let name = scenario.sensor().acceleration.name();
    matches!(name, "observer" | "differentiate2" | "accelerometer").then(|| {
        format!(
            "sensor.acceleration = \"{name}\" is not in the linear loop: the responses use the exact acceleration A(s) = s (the ideal loop's), with the valve and the delay"
        )
    })
}

/// The linearisation at the operating point v* (`velocity_m_per_s`; None: the command's nominal
/// value), the linear loop built on it, and the AMFC's gains when the scenario has a design.
pub(crate) fn linear_loop(
    scenario: &Scenario,
    velocity_m_per_s: Option<f64>,
) -> Result<(Linearization, LinearLoop, Option<amfc_control::AmfcGains>)> {
    let v_star = velocity_m_per_s.unwrap_or_else(|| scenario.reference().nominal_m_per_s());
    let lin: Linearization = scenario.linearize(v_star)?;
    let sensor = scenario.sensor();
    let delay_s = sensor.delay_periods as f64 * scenario.timing().controller_period_s();
    // The observers and the accelerometer are left out: their loops are the ideal ones
    // ([`acceleration_note`] says so).
    let differentiator_s = match sensor.acceleration {
        AccelerationSensor::Differentiate { time_constant_s } => Some(time_constant_s),
        AccelerationSensor::Plant
        | AccelerationSensor::Differentiate2 { .. }
        | AccelerationSensor::Observer(_)
        | AccelerationSensor::Accelerometer { .. } => None,
    };
    let pid = scenario.pid_gains();
    let gains = scenario.design().ok().and_then(|d| d.gains().ok());
    let amfc = gains.and_then(|g| {
        let k = g.theta * g.margin;
        (k.is_finite() && k > 0.0).then_some((k, g.p12, g.p22))
    });
    let model = scenario.model();
    let lp = LinearLoop {
        a_p: lin.a_p,
        b_p: lin.b_p,
        a_m: model.a_m(),
        b_m: model.b_m(),
        valve: *scenario.valve(),
        delay_s,
        differentiator_s,
        kp: pid.kp,
        ki: pid.ki,
        kd: pid.kd,
        amfc,
    };
    Ok((lin, lp, gains))
}

/// The lowest and highest frequency searched for crossovers (Hz), and the points per decade.
pub(crate) const MARGIN_SEARCH_HZ: (f64, f64, usize) = (1e-3, 1e6, 200);

/// Where an open loop L(j w) crosses |L| = 1 or the real axis: found by [`crossings`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Crossing {
    /// The frequency w (rad/s).
    pub w_rad_per_s: f64,
    /// L(j w) there.
    pub l: C64,
    /// |L| = 1 (a gain crossover), or Im L = 0 (a crossing of the real axis).
    pub kind: CrossingKind,
}

/// What [`Crossing`] crosses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CrossingKind {
    /// |L| = 1.
    Gain,
    /// Im L = 0; `upward` when Im L goes from negative to positive as w rises.
    RealAxis {
        /// Im L rises through 0.
        upward: bool,
    },
}

/// The crossings of the open loop `l(w)` (w in rad/s) of |L| = 1 and of the real axis over
/// [`MARGIN_SEARCH_HZ`], in the order of the grid (within one grid interval, |L| = 1 first),
/// each located by bisection on a dense log grid.
pub(crate) fn crossings(l: impl Fn(f64) -> C64) -> Vec<Crossing> {
    let (lo, hi, per_decade) = MARGIN_SEARCH_HZ;
    let decades = (hi / lo).log10();
    let n = (decades * per_decade as f64).round() as usize;
    let w_at =
        |i: usize| 2.0 * std::f64::consts::PI * lo * 10f64.powf(i as f64 / per_decade as f64);
    let magnitude = |w: f64| l(w).norm() - 1.0;
    let imaginary = |w: f64| l(w).im;
    let bisect = |f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64| {
        let mut fa = f(a);
        for _ in 0..200 {
            let m = (a * b).sqrt();
            let fm = f(m);
            if fm == 0.0 {
                return m;
            }
            if (fm > 0.0) == (fa > 0.0) {
                a = m;
                fa = fm;
            } else {
                b = m;
            }
            if b / a - 1.0 < 1e-14 {
                break;
            }
        }
        (a * b).sqrt()
    };
    let mut found = Vec::new();
    // Each grid point is evaluated once: L at the interval's ends, kept for the next.
    let mut h_b = l(w_at(0));
    for i in 0..n {
        let (a, b) = (w_at(i), w_at(i + 1));
        let h_a = h_b;
        h_b = l(b);
        if (h_a.norm() - 1.0 > 0.0) != (h_b.norm() - 1.0 > 0.0) {
            let w = bisect(&magnitude, a, b);
            found.push(Crossing {
                w_rad_per_s: w,
                l: l(w),
                kind: CrossingKind::Gain,
            });
        }
        if (h_a.im > 0.0) != (h_b.im > 0.0) {
            let w = bisect(&imaginary, a, b);
            found.push(Crossing {
                w_rad_per_s: w,
                l: l(w),
                kind: CrossingKind::RealAxis {
                    upward: h_b.im > 0.0,
                },
            });
        }
    }
    found
}

/// 180 + arg L (deg) in (-180, 180]: the phase margin at a gain crossover.
pub(crate) fn phase_margin_deg(l: C64) -> f64 {
    let pm = 180.0 + l.im.atan2(l.re).to_degrees();
    if pm > 180.0 {
        pm - 360.0
    } else {
        pm
    }
}

/// The margins of the open loop `l(w)` (w in rad/s): of its [`crossings`], the gain crossover
/// with the smallest |phase margin| and the crossing of the negative real axis with the
/// smallest |gain margin| (dB).
fn margins(l: impl Fn(f64) -> C64) -> Margins {
    let mut gain = None::<(f64, f64)>;
    let mut phase = None::<(f64, f64)>;
    for c in crossings(l) {
        let (w, h) = (c.w_rad_per_s, c.l);
        match c.kind {
            CrossingKind::Gain => {
                let pm = phase_margin_deg(h);
                if pm.is_finite() && phase.is_none_or(|(p, _)| pm.abs() < p.abs()) {
                    phase = Some((pm, w));
                }
            }
            CrossingKind::RealAxis { .. } => {
                if h.re < 0.0 {
                    let gm_db = -20.0 * h.norm().log10();
                    if gm_db.is_finite() && gain.is_none_or(|(g, _)| gm_db.abs() < g.abs()) {
                        gain = Some((gm_db, w));
                    }
                }
            }
        }
    }
    let hz = |w: f64| w / (2.0 * std::f64::consts::PI);
    Margins {
        gain_margin_db: gain.map(|g| g.0),
        phase_crossover_hz: gain.map(|g| hz(g.1)),
        phase_margin_deg: phase.map(|p| p.0),
        gain_crossover_hz: phase.map(|p| hz(p.1)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    use crate::testing::fig4a as scenario;

    #[test]
    fn the_model_column_is_eqn_12_in_closed_form() {
        let s = scenario(&[]);
        let r = frequency_response(&s, &BodeSettings::default()).unwrap();
        let (w_m, z_m) = (165.44f64, 0.72);
        for (i, f) in r.f_hz.iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * f;
            let h = C64::from(w_m * w_m) / (C64::new(w_m * w_m - w * w, 2.0 * z_m * w_m * w));
            assert_relative_eq!(
                r.model_gain_db[i].unwrap(),
                gain_db(h).unwrap(),
                epsilon = 1e-9
            );
            // The phase of a second-order lag goes from 0 to -180 without a jump.
            assert_relative_eq!(
                r.model_phase_deg[i].unwrap(),
                h.im.atan2(h.re).to_degrees(),
                epsilon = 1e-9
            );
        }
        assert_eq!(r.f_hz.len(), 200);
        assert_relative_eq!(r.f_hz[0], 0.1);
        assert_relative_eq!(r.f_hz[199], 1000.0);
        // The PID's integrator makes its loop follow r at low frequency (0 dB at DC); the AMFC
        // keeps its steady-state error there (docs/model.md §4.1: about 3 % at Fig. 4(a), so
        // 20 log10(0.97) = -0.26 dB).
        assert!(r.pid_loop_gain_db[0].unwrap().abs() < 0.01);
        let amfc_dc = r.amfc_loop_gain_db[0].unwrap();
        assert!((-0.4..-0.2).contains(&amfc_dc), "{amfc_dc}");
    }

    #[test]
    fn a_delay_adds_its_phase_to_the_plant_and_nothing_to_the_gain() {
        let ideal = frequency_response(&scenario(&[]), &BodeSettings::default()).unwrap();
        let late = frequency_response(
            &scenario(&["sensor.delay_s=1e-4"]),
            &BodeSettings::default(),
        )
        .unwrap();
        for i in 0..ideal.f_hz.len() {
            assert_relative_eq!(
                late.plant_gain_db[i].unwrap(),
                ideal.plant_gain_db[i].unwrap(),
                epsilon = 1e-9
            );
            let lag = 360.0 * ideal.f_hz[i] * 1e-4;
            assert_relative_eq!(
                late.plant_phase_deg[i].unwrap(),
                ideal.plant_phase_deg[i].unwrap() - lag,
                epsilon = 1e-7
            );
        }
        assert_relative_eq!(late.loop_terms.delay_s, 1e-4, max_relative = 1e-12);
    }

    #[test]
    fn margins_are_at_the_crossings() {
        // L = 2 / (s (s + 1) (s + 2)): the phase is -180 at w = sqrt 2, where |L| = 1/3.
        let l = |w: f64| {
            let s = C64::new(0.0, w);
            C64::from(2.0) / (s * (s + 1.0) * (s + 2.0))
        };
        let m = margins(l);
        assert_relative_eq!(
            m.gain_margin_db.unwrap(),
            20.0 * 3f64.log10(),
            epsilon = 1e-9
        );
        assert_relative_eq!(
            m.phase_crossover_hz.unwrap(),
            2f64.sqrt() / (2.0 * std::f64::consts::PI),
            max_relative = 1e-9
        );
        let wc = 2.0 * std::f64::consts::PI * m.gain_crossover_hz.unwrap();
        assert_relative_eq!(l(wc).norm(), 1.0, epsilon = 1e-9);
        let h = l(wc);
        assert_relative_eq!(
            m.phase_margin_deg.unwrap(),
            180.0 + h.im.atan2(h.re).to_degrees(),
            epsilon = 1e-9
        );
        // The scenario's PID loop: |L| = 1 and arg L = -180 at the frequencies reported.
        let s = scenario(&[]);
        let (_, lp, _) = linear_loop(&s, None).unwrap();
        let r = frequency_response(&s, &BodeSettings::default()).unwrap();
        let at = |f: f64| lp.pid_open_loop(C64::new(0.0, 2.0 * std::f64::consts::PI * f));
        let gc = r.margins.gain_crossover_hz.unwrap();
        assert_relative_eq!(at(gc).norm(), 1.0, epsilon = 1e-9);
        if let Some(pc) = r.margins.phase_crossover_hz {
            assert!(at(pc).im.abs() < 1e-9 * at(pc).norm() && at(pc).re < 0.0);
        }
    }

    #[test]
    fn an_unreachable_velocity_says_which_current_it_needs() {
        let s = scenario(&[]);
        let err = frequency_response(
            &s,
            &BodeSettings {
                velocity_m_per_s: Some(0.05),
                ..BodeSettings::default()
            },
        )
        .unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.starts_with("operating point v* = 0.05 m/s is unreachable"),
            "{msg}"
        );
        assert!(err.is_input_error());
        let bad = BodeSettings {
            f_min_hz: 10.0,
            f_max_hz: 1.0,
            ..BodeSettings::default()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "f_max_hz must be > f_min_hz = 10 (got 1)"
        );
    }

    #[test]
    fn unwrapping_keeps_the_phase_continuous() {
        let h: Vec<Option<C64>> = (0..40)
            .map(|k| Some(C64::from_polar(1.0, -(k as f64) * 0.3)))
            .collect();
        let p = unwrapped_phases_deg(&h);
        for (k, p) in p.iter().enumerate() {
            assert_relative_eq!(
                p.unwrap(),
                -(k as f64) * 0.3f64.to_degrees(),
                epsilon = 1e-9
            );
        }
    }
}
