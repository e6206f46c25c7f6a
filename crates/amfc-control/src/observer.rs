//! State observers of the velocity and its derivative for a sampled loop (docs/model.md §13):
//! [`Eso`], [`ModelEso`], [`Kalman`] and [`Differentiate2`], each a [`StateObserver`] that
//! turns the measured velocity y_k and the command u* into (v_hat, a_hat); [`AnyObserver`]
//! chooses one at run time, and [`CommandDelay`] is the delay line of commands a caller may keep
//! to pass u*.
//!
//! Notation: T the controller period, D the sensor delay in periods, y_k the measured velocity
//! at instant k (after noise, quantisation and delay), u_j the current the controller commanded
//! at t_j (after its clamp; u_j = 0 for j < 0) and u* = u_(k-1-D), the command that belongs to
//! the delayed measurement. All states start at 0; at every instant k >= 0 the update runs
//! first, then the estimates are read (then the law). Every right side uses the old states.
//!
//! ```text
//! eso        e = y_k - z1
//!            z1 += T (z2 + l1 e);  z2 += T (z3 + b0 u* + l2 e);  z3 += T l3 e
//!            l1 = 3 w_o, l2 = 3 w_o^2, l3 = w_o^3         (Gao's bandwidth parameterisation)
//!            v_hat = z1 + D T z2,  a_hat = z2             (predicted over the delay)
//! model_eso  as eso with phi in place of b0 u*:  z2 += T (z3 + phi + l2 e)
//!            P_hat = (M z2 + B z1 + C0 sgn(z1) |z1|^n) / A
//!            Q_hat = K_i u* ssqrt(P_s - sgn(u*) P_hat),  ssqrt(x) = sgn(x) sqrt(|x|)
//!            dP    = (4 beta / V_t) (Q_hat - A z1 - C_t P_hat)
//!            phi   = (A dP - B z2 - n C0 |z1|^(n-1) z2) / M    (the last term 0 when z1 = 0)
//! kalman     x- = F x + G u*,  x = x- + K (y_k - x-_1)
//!            F = [[1, T, 0], [0, 1, T], [0, 0, 1]],  G = [0, T b0, 0]
//!            v_hat = x1 + D T x2,  a_hat = x2            (K: the steady-state gain, from core)
//! differentiate2   a1_0 = a2_0 = 0, and for k >= 1
//!            a1_k = a1_(k-1) + T / (tau_d + T) ((y_k - y_(k-1)) / T - a1_(k-1))
//!            a2_k = a2_(k-1) + T / (tau_d + T) (a1_k - a2_(k-1))
//!            v_hat = y_k,  a_hat = a2_k                   (s / (tau_d s + 1)^2, backward Euler)
//! ```
//!
//! The ESO is in its predictive form (its z after the update belongs to the next instant) and
//! the Kalman filter in its predict-then-correct form, both on purpose. A non-finite y_k leaves
//! every observer's states as they were and comes back as v_hat, so that the law drops the
//! measurement as it drops any non-finite one; a_hat is then the held estimate.
//!
//! The ESO's error dynamics have the triple eigenvalue 1 - w_o T: the observers refuse
//! w_o T >= 1. The observers are written over [`Real`], so lanes of runs share the code.
//!
//! ```
//! use amfc_control::{Eso, ObserverPeriod, StateObserver};
//! let mut eso = Eso::new(1000.0, 87.535, ObserverPeriod::new(5e-5, 0)?)?;
//! // A constant measured velocity: the ESO settles on it with a zero acceleration.
//! let mut est = (0.0, 0.0);
//! for _ in 0..4000 {
//!     est = eso.update(0.015, 0.0);
//! }
//! assert!((est.0 - 0.015).abs() < 1e-9 && est.1.abs() < 1e-6);
//! # Ok::<(), amfc_control::ParamError>(())
//! ```

use core::marker::PhantomData;

use crate::error::{finite, non_negative, positive, ParamError};
use crate::real::Real;

/// An estimator of the velocity and its derivative from the measured velocity and the command:
/// once per controller period, [`StateObserver::update`] runs, then its estimates are read.
///
/// Named so as not to clash with amfc-core's recording `Observer`.
pub trait StateObserver<T: Real = f64> {
    /// Runs the update for the measured velocity `y_m_per_s` (y_k) and the command
    /// `u_star_ma` (u* = u_(k-1-D), mA) and returns the estimates (v_hat (m/s), a_hat
    /// (m/s^2)). A non-finite `y_m_per_s` leaves the states as they were and is returned as
    /// v_hat.
    fn update(&mut self, y_m_per_s: T, u_star_ma: T) -> (T, T);

    /// Back to the initial state (every state 0).
    fn reset(&mut self);
}

impl<T: Real, O: StateObserver<T> + ?Sized> StateObserver<T> for &mut O {
    #[inline]
    fn update(&mut self, y_m_per_s: T, u_star_ma: T) -> (T, T) {
        (**self).update(y_m_per_s, u_star_ma)
    }
    fn reset(&mut self) {
        (**self).reset()
    }
}

/// The timing an observer runs at: the controller period T and the sensor delay D (periods).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverPeriod<T = f64> {
    /// Controller period T (s).
    pub period_s: T,
    /// The delay D T over which the velocity estimate is predicted (s).
    pub delay_s: T,
}

impl ObserverPeriod<f64> {
    /// Period `period_s` (finite, > 0) with a sensor delay of `delay_periods` periods.
    pub fn new(period_s: f64, delay_periods: u32) -> Result<Self, ParamError> {
        positive("simulation.controller_period_s", period_s)?;
        Ok(ObserverPeriod {
            period_s,
            delay_s: f64::from(delay_periods) * period_s,
        })
    }

    /// The same timing in every lane of `T`.
    pub fn splat<T: Real<Scalar = f64>>(&self) -> ObserverPeriod<T> {
        ObserverPeriod {
            period_s: T::splat(self.period_s),
            delay_s: T::splat(self.delay_s),
        }
    }
}

/// `w_o` finite, > 0 and with w_o T < 1 (the error dynamics' triple eigenvalue 1 - w_o T).
fn check_bandwidth(bandwidth_rad_per_s: f64, period_s: f64) -> Result<f64, ParamError> {
    positive("observer.bandwidth_rad_per_s", bandwidth_rad_per_s)?;
    if !(bandwidth_rad_per_s * period_s < 1.0) {
        return Err(ParamError {
            field: "observer.bandwidth_rad_per_s",
            bound: "< 1 / simulation.controller_period_s (w_o T < 1)",
            value: bandwidth_rad_per_s,
        });
    }
    Ok(bandwidth_rad_per_s)
}

/// The ESO's gains l1 = 3 w_o (1/s), l2 = 3 w_o^2 (1/s^2), l3 = w_o^3 (1/s^3).
#[inline(always)]
fn eso_gains(w_o: f64) -> [f64; 3] {
    [3.0 * w_o, 3.0 * w_o * w_o, w_o * w_o * w_o]
}

/// The three states kept where the measurement is not finite, `next` elsewhere.
#[inline(always)]
fn keep_unless_finite<T: Real>(y: T, next: [T; 3], old: [T; 3]) -> [T; 3] {
    let ok = y.is_finite();
    [
        T::select(ok, next[0], old[0]),
        T::select(ok, next[1], old[1]),
        T::select(ok, next[2], old[2]),
    ]
}

/// (v_hat, a_hat) = (z1 + D T z2, z2), or (y, z2) where y is not finite.
#[inline(always)]
fn predicted<T: Real>(y: T, z: &[T; 3], delay_s: T) -> (T, T) {
    (T::select(y.is_finite(), z[0] + delay_s * z[1], y), z[1])
}

/// The linear third-order extended state observer (Han, Gao) of dv/dt = a, da/dt = b0 u + f,
/// with the bandwidth parameterisation l = (3 w_o, 3 w_o^2, w_o^3), forward Euler, predictive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eso<T = f64> {
    /// [l1, l2, l3] (1/s, 1/s^2, 1/s^3).
    gains: [T; 3],
    /// b0 (m/s^3 per mA).
    input_gain: T,
    timing: ObserverPeriod<T>,
    /// [z1 (m/s), z2 (m/s^2), z3 (m/s^3)].
    z: [T; 3],
}

impl Eso<f64> {
    /// The ESO of bandwidth `bandwidth_rad_per_s` (w_o, finite, > 0, w_o T < 1) and input gain
    /// `input_gain` (b0, m/s^3 per mA, finite, >= 0) at `timing`, from z = 0.
    pub fn new(
        bandwidth_rad_per_s: f64,
        input_gain: f64,
        timing: ObserverPeriod,
    ) -> Result<Self, ParamError> {
        check_bandwidth(bandwidth_rad_per_s, timing.period_s)?;
        non_negative("observer.input_gain", input_gain)?;
        Ok(Eso {
            gains: eso_gains(bandwidth_rad_per_s),
            input_gain,
            timing,
            z: [0.0; 3],
        })
    }

    /// The same ESO in every lane of `T`, from its present state.
    pub fn splat<T: Real<Scalar = f64>>(&self) -> Eso<T> {
        Eso {
            gains: self.gains.map(T::splat),
            input_gain: T::splat(self.input_gain),
            timing: self.timing.splat(),
            z: self.z.map(T::splat),
        }
    }
}

impl<T: Real> Eso<T> {
    /// The states [z1 (m/s), z2 (m/s^2), z3 (m/s^3)] after the last update.
    pub fn state(&self) -> [T; 3] {
        self.z
    }

    /// The gains [l1, l2, l3].
    pub fn gains(&self) -> [T; 3] {
        self.gains
    }
}

/// One forward-Euler step of the ESO's error injection with the model term `drive` (b0 u* or
/// phi) in z2's right side.
#[inline(always)]
fn eso_step<T: Real>(z: &[T; 3], l: &[T; 3], t: T, y: T, drive: T) -> [T; 3] {
    let e = y - z[0];
    [
        z[0] + t * (z[1] + l[0] * e),
        z[1] + t * (z[2] + drive + l[1] * e),
        z[2] + t * (l[2] * e),
    ]
}

impl<T: Real> StateObserver<T> for Eso<T> {
    #[inline]
    fn update(&mut self, y_m_per_s: T, u_star_ma: T) -> (T, T) {
        let next = eso_step(
            &self.z,
            &self.gains,
            self.timing.period_s,
            y_m_per_s,
            self.input_gain * u_star_ma,
        );
        self.z = keep_unless_finite(y_m_per_s, next, self.z);
        predicted(y_m_per_s, &self.z, self.timing.delay_s)
    }

    fn reset(&mut self) {
        self.z = [T::lit(0.0); 3];
    }
}

/// The servo's nominal model as [`ModelEso`] uses it (eqns 1-3 without the load's unknown
/// part): the constants of a scenario's `[plant]` and the load coefficient C0 and exponent n
/// its linearisation takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoModel<T = f64> {
    /// Moving mass M (kg).
    pub mass_kg: T,
    /// Viscous damping B (N s/m).
    pub viscous_damping_n_s_per_m: T,
    /// Load coefficient C0 (N/(m/s)^n): the constant part of the load.
    pub load_coefficient: T,
    /// Load exponent n (>= 1 for the observer: |z1|^(n-1) must stay bounded at rest).
    pub load_exponent: T,
    /// Piston area A (m^2).
    pub piston_area_m2: T,
    /// Valve flow gain K_i (m^4/(s mA sqrt(N))).
    pub flow_gain: T,
    /// Supply pressure P_s (Pa).
    pub supply_pressure_pa: T,
    /// Bulk modulus beta (Pa).
    pub bulk_modulus_pa: T,
    /// Total volume V_t (m^3).
    pub total_volume_m3: T,
    /// Leakage C_t (m^5/(N s)).
    pub leakage_m5_per_n_s: T,
}

impl ServoModel<f64> {
    /// Checks the constants: M, A, K_i, P_s, beta, V_t finite and > 0; B, C0, C_t finite and
    /// >= 0; n finite and >= 1. Fields are named as scenario keys.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("plant.mass_kg", self.mass_kg)?;
        non_negative(
            "plant.viscous_damping_n_s_per_m",
            self.viscous_damping_n_s_per_m,
        )?;
        non_negative("load.coefficient", self.load_coefficient)?;
        if !(self.load_exponent.is_finite() && self.load_exponent >= 1.0) {
            return Err(ParamError {
                field: "load.exponent",
                bound: "finite and >= 1 for a model_eso observer (|z1|^(n-1) is unbounded at rest for n < 1)",
                value: self.load_exponent,
            });
        }
        positive("plant.piston_area_m2", self.piston_area_m2)?;
        positive("plant.flow_gain", self.flow_gain)?;
        positive("plant.supply_pressure_pa", self.supply_pressure_pa)?;
        positive("plant.bulk_modulus_pa", self.bulk_modulus_pa)?;
        positive("plant.total_volume_m3", self.total_volume_m3)?;
        non_negative("plant.leakage_m5_per_n_s", self.leakage_m5_per_n_s)?;
        Ok(())
    }

    /// The same model in every lane of `T`.
    pub fn splat<T: Real<Scalar = f64>>(&self) -> ServoModel<T> {
        ServoModel {
            mass_kg: T::splat(self.mass_kg),
            viscous_damping_n_s_per_m: T::splat(self.viscous_damping_n_s_per_m),
            load_coefficient: T::splat(self.load_coefficient),
            load_exponent: T::splat(self.load_exponent),
            piston_area_m2: T::splat(self.piston_area_m2),
            flow_gain: T::splat(self.flow_gain),
            supply_pressure_pa: T::splat(self.supply_pressure_pa),
            bulk_modulus_pa: T::splat(self.bulk_modulus_pa),
            total_volume_m3: T::splat(self.total_volume_m3),
            leakage_m5_per_n_s: T::splat(self.leakage_m5_per_n_s),
        }
    }
}

impl<T: Real> ServoModel<T> {
    /// phi (m/s^3): the model's d(dv/dt)/dt at v = `z1_m_per_s`, dv/dt = `z2_m_per_s2` under
    /// the command `u_ma`, through the load pressure the model implies (module docs).
    #[inline(always)]
    pub fn jerk_m_per_s3(&self, z1_m_per_s: T, z2_m_per_s2: T, u_ma: T) -> T {
        let zero = T::lit(0.0);
        let (z1, z2) = (z1_m_per_s, z2_m_per_s2);
        let n = self.load_exponent;
        let c0 = self.load_coefficient;
        let b = self.viscous_damping_n_s_per_m;
        let a = self.piston_area_m2;
        let m = self.mass_kg;
        let abs_z1 = z1.abs();
        let p_hat = (m * z2 + b * z1 + c0 * z1.sign() * abs_z1.powf(n)) / a;
        let q_hat =
            self.flow_gain * u_ma * (self.supply_pressure_pa - u_ma.sign() * p_hat).signed_sqrt();
        let dp = (T::lit(4.0) * self.bulk_modulus_pa / self.total_volume_m3)
            * (q_hat - a * z1 - self.leakage_m5_per_n_s * p_hat);
        let load_rate = T::choose(
            z1.eq(zero),
            || zero,
            || n * c0 * abs_z1.powf(n - T::lit(1.0)) * z2,
        );
        (a * dp - b * z2 - load_rate) / m
    }
}

/// The ESO with the servo's nominal model in place of b0 u* ([`ServoModel::jerk_m_per_s3`]):
/// z3 then carries only what the model leaves out (the load's sinusoid, an external force, the
/// model's errors).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelEso<T = f64> {
    gains: [T; 3],
    model: ServoModel<T>,
    timing: ObserverPeriod<T>,
    z: [T; 3],
}

impl ModelEso<f64> {
    /// The model-based ESO of bandwidth `bandwidth_rad_per_s` (w_o, finite, > 0, w_o T < 1)
    /// on the servo model `model` ([`ServoModel::validate`]) at `timing`, from z = 0.
    pub fn new(
        bandwidth_rad_per_s: f64,
        model: ServoModel,
        timing: ObserverPeriod,
    ) -> Result<Self, ParamError> {
        check_bandwidth(bandwidth_rad_per_s, timing.period_s)?;
        model.validate()?;
        Ok(ModelEso {
            gains: eso_gains(bandwidth_rad_per_s),
            model,
            timing,
            z: [0.0; 3],
        })
    }

    /// The same observer in every lane of `T`, from its present state.
    pub fn splat<T: Real<Scalar = f64>>(&self) -> ModelEso<T> {
        ModelEso {
            gains: self.gains.map(T::splat),
            model: self.model.splat(),
            timing: self.timing.splat(),
            z: self.z.map(T::splat),
        }
    }
}

impl<T: Real> ModelEso<T> {
    /// The states [z1 (m/s), z2 (m/s^2), z3 (m/s^3)] after the last update.
    pub fn state(&self) -> [T; 3] {
        self.z
    }

    /// The servo model.
    pub fn model(&self) -> &ServoModel<T> {
        &self.model
    }
}

impl<T: Real> StateObserver<T> for ModelEso<T> {
    #[inline]
    fn update(&mut self, y_m_per_s: T, u_star_ma: T) -> (T, T) {
        let phi = self.model.jerk_m_per_s3(self.z[0], self.z[1], u_star_ma);
        let next = eso_step(&self.z, &self.gains, self.timing.period_s, y_m_per_s, phi);
        self.z = keep_unless_finite(y_m_per_s, next, self.z);
        predicted(y_m_per_s, &self.z, self.timing.delay_s)
    }

    fn reset(&mut self) {
        self.z = [T::lit(0.0); 3];
    }
}

/// The steady-state Kalman filter of x = [v, a, f] (a triple integrator driven by b0 u and by
/// the white increment of f), predict then correct, with a gain K computed at design time (in
/// amfc-core, from the discrete algebraic Riccati equation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kalman<T = f64> {
    /// K = [k1, k2 (1/s), k3 (1/s^2)].
    gain: [T; 3],
    /// b0 (m/s^3 per mA).
    input_gain: T,
    timing: ObserverPeriod<T>,
    /// [x1 (m/s), x2 (m/s^2), x3 (m/s^3)].
    x: [T; 3],
}

impl Kalman<f64> {
    /// The filter of gain `gain` (each entry finite), input gain `input_gain` (b0, m/s^3 per
    /// mA, finite, >= 0) at `timing`, from x = 0.
    pub fn new(
        gain: [f64; 3],
        input_gain: f64,
        timing: ObserverPeriod,
    ) -> Result<Self, ParamError> {
        for k in gain {
            finite("observer.kalman_gain", k)?;
        }
        non_negative("observer.input_gain", input_gain)?;
        Ok(Kalman {
            gain,
            input_gain,
            timing,
            x: [0.0; 3],
        })
    }

    /// The same filter in every lane of `T`, from its present state.
    pub fn splat<T: Real<Scalar = f64>>(&self) -> Kalman<T> {
        Kalman {
            gain: self.gain.map(T::splat),
            input_gain: T::splat(self.input_gain),
            timing: self.timing.splat(),
            x: self.x.map(T::splat),
        }
    }
}

impl<T: Real> Kalman<T> {
    /// The a-posteriori state [x1 (m/s), x2 (m/s^2), x3 (m/s^3)] after the last update.
    pub fn state(&self) -> [T; 3] {
        self.x
    }

    /// The gain K.
    pub fn gain(&self) -> [T; 3] {
        self.gain
    }
}

impl<T: Real> StateObserver<T> for Kalman<T> {
    #[inline]
    fn update(&mut self, y_m_per_s: T, u_star_ma: T) -> (T, T) {
        let t = self.timing.period_s;
        let x = &self.x;
        let prior = [
            x[0] + t * x[1],
            x[1] + t * x[2] + t * self.input_gain * u_star_ma,
            x[2],
        ];
        let innovation = y_m_per_s - prior[0];
        let k = &self.gain;
        let next = [
            prior[0] + k[0] * innovation,
            prior[1] + k[1] * innovation,
            prior[2] + k[2] * innovation,
        ];
        self.x = keep_unless_finite(y_m_per_s, next, self.x);
        predicted(y_m_per_s, &self.x, self.timing.delay_s)
    }

    fn reset(&mut self) {
        self.x = [T::lit(0.0); 3];
    }
}

/// The second-order filtered differentiator s / (tau_d s + 1)^2 of the measured velocity (two
/// backward-Euler first-order stages): the naive baseline done properly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Differentiate2<T = f64> {
    /// T / (tau_d + T).
    gain: T,
    period_s: T,
    /// y_(k-1) (m/s), once `started`.
    last_y: T,
    /// 1 once a finite measurement has been taken, else 0 (per lane).
    started: T,
    /// a1_(k-1), a2_(k-1) (m/s^2).
    a: [T; 2],
}

impl Differentiate2<f64> {
    /// The differentiator of time constant `time_constant_s` (tau_d, finite, >= 0) at period
    /// `period_s` (finite, > 0).
    pub fn new(time_constant_s: f64, period_s: f64) -> Result<Self, ParamError> {
        non_negative("sensor.differentiator_time_constant_s", time_constant_s)?;
        positive("simulation.controller_period_s", period_s)?;
        Ok(Differentiate2 {
            gain: period_s / (time_constant_s + period_s),
            period_s,
            last_y: 0.0,
            started: 0.0,
            a: [0.0; 2],
        })
    }

    /// The same differentiator in every lane of `T`, from its present state.
    pub fn splat<T: Real<Scalar = f64>>(&self) -> Differentiate2<T> {
        Differentiate2 {
            gain: T::splat(self.gain),
            period_s: T::splat(self.period_s),
            last_y: T::splat(self.last_y),
            started: T::splat(self.started),
            a: self.a.map(T::splat),
        }
    }
}

impl<T: Real> Differentiate2<T> {
    /// [a1, a2] (m/s^2) after the last update.
    pub fn state(&self) -> [T; 2] {
        self.a
    }
}

impl<T: Real> StateObserver<T> for Differentiate2<T> {
    #[inline]
    fn update(&mut self, y_m_per_s: T, _u_star_ma: T) -> (T, T) {
        let y = y_m_per_s;
        let ok = y.is_finite();
        let first = !self.started.gt(T::lit(0.5));
        let [a1, a2] = self.a;
        let c = self.gain;
        let a1_next = a1 + c * ((y - self.last_y) / self.period_s - a1);
        let a2_next = a2 + c * (a1_next - a2);
        let zero = T::lit(0.0);
        // At the first finite measurement the stages stay at 0 and only y is kept.
        let moved = [
            T::select(first, zero, a1_next),
            T::select(first, zero, a2_next),
        ];
        self.a = [T::select(ok, moved[0], a1), T::select(ok, moved[1], a2)];
        self.last_y = T::select(ok, y, self.last_y);
        self.started = T::select(ok, T::lit(1.0), self.started);
        (y, self.a[1])
    }

    fn reset(&mut self) {
        self.last_y = T::lit(0.0);
        self.started = T::lit(0.0);
        self.a = [T::lit(0.0); 2];
    }
}

/// One of the four observers, chosen at run time (dispatch is one `match`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyObserver {
    /// The linear ESO.
    Eso(Eso),
    /// The ESO on the servo's nominal model.
    ModelEso(ModelEso),
    /// The steady-state Kalman filter.
    Kalman(Kalman),
    /// The second-order filtered differentiator.
    Differentiate2(Differentiate2),
}

impl AnyObserver {
    /// The name in a scenario file: `eso`, `model_eso`, `kalman` (`observer.kind`) or
    /// `differentiate2` (`sensor.acceleration`).
    pub fn name(&self) -> &'static str {
        match self {
            AnyObserver::Eso(_) => "eso",
            AnyObserver::ModelEso(_) => "model_eso",
            AnyObserver::Kalman(_) => "kalman",
            AnyObserver::Differentiate2(_) => "differentiate2",
        }
    }
}

impl StateObserver<f64> for AnyObserver {
    #[inline]
    fn update(&mut self, y_m_per_s: f64, u_star_ma: f64) -> (f64, f64) {
        match self {
            AnyObserver::Eso(o) => o.update(y_m_per_s, u_star_ma),
            AnyObserver::ModelEso(o) => o.update(y_m_per_s, u_star_ma),
            AnyObserver::Kalman(o) => o.update(y_m_per_s, u_star_ma),
            AnyObserver::Differentiate2(o) => o.update(y_m_per_s, u_star_ma),
        }
    }

    fn reset(&mut self) {
        match self {
            AnyObserver::Eso(o) => o.reset(),
            AnyObserver::ModelEso(o) => o.reset(),
            AnyObserver::Kalman(o) => o.reset(),
            AnyObserver::Differentiate2(o) => o.reset(),
        }
    }
}

/// The delay line of commands the caller keeps to pass u* = u_(k-1-D) to an observer: D + 1
/// slots in storage the caller owns (an array on a target, a `Vec` in a simulator), no
/// allocation here. At instant k, [`CommandDelay::delayed`] is u_(k-1-D) (0 for k - 1 - D < 0);
/// once the law has given u_k, [`CommandDelay::push`] stores it.
///
/// ```
/// use amfc_control::CommandDelay;
/// // D = 2: three slots.
/// let mut line = CommandDelay::<f64, _>::new([0.0; 3])?;
/// let mut seen = [0.0; 5];
/// for (k, u_k) in [1.0, 2.0, 3.0, 4.0, 5.0].into_iter().enumerate() {
///     seen[k] = line.delayed();
///     line.push(u_k);
/// }
/// assert_eq!(seen, [0.0, 0.0, 0.0, 1.0, 2.0]); // u_(k-3)
/// # Ok::<(), amfc_control::ParamError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CommandDelay<T, B> {
    slots: B,
    /// The slot of the oldest command, u_(k-1-D).
    head: usize,
    _value: PhantomData<T>,
}

impl<T: Real, B: AsRef<[T]> + AsMut<[T]>> CommandDelay<T, B> {
    /// The line over `slots` (D + 1 of them, at least one), every command 0.
    pub fn new(mut slots: B) -> Result<Self, ParamError> {
        if slots.as_ref().is_empty() {
            return Err(ParamError {
                field: "sensor.delay_s",
                bound: "held in D + 1 >= 1 command slots",
                value: 0.0,
            });
        }
        slots.as_mut().iter_mut().for_each(|u| *u = T::lit(0.0));
        Ok(CommandDelay {
            slots,
            head: 0,
            _value: PhantomData,
        })
    }

    /// D, the delay in periods (one less than the slots).
    pub fn delay_periods(&self) -> usize {
        self.slots.as_ref().len() - 1
    }

    /// u* = u_(k-1-D) (mA) at this instant.
    #[inline]
    pub fn delayed(&self) -> T {
        self.slots.as_ref()[self.head]
    }

    /// Stores this instant's command u_k (mA), in place of the one [`CommandDelay::delayed`]
    /// gave.
    #[inline]
    pub fn push(&mut self, u_ma: T) {
        let slots = self.slots.as_mut();
        slots[self.head] = u_ma;
        self.head += 1;
        if self.head == slots.len() {
            self.head = 0;
        }
    }

    /// Every command back to 0.
    pub fn reset(&mut self) {
        self.slots
            .as_mut()
            .iter_mut()
            .for_each(|u| *u = T::lit(0.0));
        self.head = 0;
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (held states, lanes against f64) are compared exactly
mod tests {
    use super::*;
    use crate::lanes::F64Lanes;

    const T: f64 = 5e-5;

    /// A recorded-like pair of sequences: y_k a velocity step response with a deterministic
    /// pseudo-noise (a linear congruential generator), u_k a current that follows it.
    fn signals(n: usize) -> ([f64; 600], [f64; 600]) {
        assert!(n <= 600);
        let (mut y, mut u) = ([0.0; 600], [0.0; 600]);
        let mut state: u64 = 12345;
        for k in 0..n {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1.5e-4;
            let t = k as f64 * T;
            let v = 0.015 * (1.0 - libm::exp(-t / 2e-3));
            y[k] = v + noise;
            u[k] = (15.0 * libm::exp(-t / 3e-3) + 3.0 * libm::sin(2000.0 * t)).clamp(-15.0, 15.0);
        }
        (y, u)
    }

    /// Two runs of (v_hat, a_hat) equal within 1e-12 of the reference's largest magnitude
    /// over the run, each estimate on its own (a pointwise relative test fails where an
    /// estimate crosses zero, by cancellation).
    fn series_close(got: &[(f64, f64)], reference: &[(f64, f64)]) {
        for (what, pick) in [("v_hat", 0usize), ("a_hat", 1)] {
            let of = |p: &(f64, f64)| if pick == 0 { p.0 } else { p.1 };
            let peak = reference.iter().fold(0.0f64, |m, x| m.max(of(x).abs()));
            assert!(peak > 0.0, "{what}: the reference is all zero");
            for (k, (a, b)) in got.iter().zip(reference).enumerate() {
                let (a, b) = (of(a), of(b));
                assert!(
                    (a - b).abs() <= 1e-12 * peak,
                    "{what} at k = {k}: {a:e} vs {b:e} (peak {peak:e})"
                );
            }
        }
    }

    /// |a - b| <= 1e-12 |b|.
    fn rel_close(a: f64, b: f64, what: &str) {
        assert!((a - b).abs() <= 1e-12 * b.abs(), "{what}: {a:e} vs {b:e}");
    }

    /// u* = u_(k-1-D) from the recorded commands.
    fn u_star(u: &[f64], k: usize, d: usize) -> f64 {
        if k > d {
            u[k - 1 - d]
        } else {
            0.0
        }
    }

    #[test]
    fn the_eso_is_its_matrix_form() {
        // Independent: z_(k+1) = (I + T (A - L C)) z_k + T B u* + T L y_k as matrices.
        let (w, b0, d) = (1200.0, 87.535, 3usize);
        let n = 600;
        let (y, u) = signals(n);
        let mut eso = Eso::new(w, b0, ObserverPeriod::new(T, d as u32).unwrap()).unwrap();
        let l = [3.0 * w, 3.0 * w * w, w * w * w];
        let a_lc = [[-l[0], 1.0, 0.0], [-l[1], 0.0, 1.0], [-l[2], 0.0, 0.0]];
        let mut z = [0.0f64; 3];
        let (mut got, mut want) = ([(0.0, 0.0); 600], [(0.0, 0.0); 600]);
        for k in 0..n {
            let us = u_star(&u, k, d);
            let mut next = [0.0; 3];
            for i in 0..3 {
                let mut acc = z[i];
                for j in 0..3 {
                    acc += T * a_lc[i][j] * z[j];
                }
                acc += T * l[i] * y[k];
                if i == 1 {
                    acc += T * b0 * us;
                }
                next[i] = acc;
            }
            z = next;
            let (v_hat, a_hat) = eso.update(y[k], us);
            got[k] = (v_hat, a_hat);
            want[k] = (z[0] + d as f64 * T * z[1], z[1]);
        }
        series_close(&got[..n], &want[..n]);
        assert_eq!(eso.gains(), l);
    }

    /// The paper's servo with the load of Fig. 4(a), as model_eso takes it.
    fn paper_model() -> ServoModel {
        ServoModel {
            mass_kg: 53.4,
            viscous_damping_n_s_per_m: 88.2,
            load_coefficient: 4.9e6,
            load_exponent: 2.0,
            piston_area_m2: 1.52e-3,
            flow_gain: 1.62e-9,
            supply_pressure_pa: 6.86e6,
            bulk_modulus_pa: 3.43e8,
            total_volume_m3: 1.79e-3,
            leakage_m5_per_n_s: 2.24e-13,
        }
    }

    #[test]
    fn the_model_eso_is_its_equations_written_out() {
        let (w, d) = (900.0, 1usize);
        let n = 600;
        let (y, u) = signals(n);
        let m = paper_model();
        let mut obs = ModelEso::new(w, m, ObserverPeriod::new(T, d as u32).unwrap()).unwrap();
        let (mass, b, c0, area) = (53.4, 88.2, 4.9e6, 1.52e-3);
        let (ki, ps, beta, vt, ct) = (1.62e-9, 6.86e6, 3.43e8, 1.79e-3, 2.24e-13);
        let sgn = |x: f64| {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        let (mut z1, mut z2, mut z3) = (0.0f64, 0.0f64, 0.0f64);
        let (mut got, mut want) = ([(0.0, 0.0); 600], [(0.0, 0.0); 600]);
        for k in 0..n {
            let us = u_star(&u, k, d);
            // n = 2: C0 sgn(z1) |z1|^2 and n C0 |z1| z2.
            let p_hat = (mass * z2 + b * z1 + c0 * sgn(z1) * z1 * z1) / area;
            let drop = ps - sgn(us) * p_hat;
            let q_hat = ki * us * sgn(drop) * libm::sqrt(drop.abs());
            let dp = 4.0 * beta / vt * (q_hat - area * z1 - ct * p_hat);
            let phi = (area * dp - b * z2 - 2.0 * c0 * z1.abs() * z2) / mass;
            let e = y[k] - z1;
            let (n1, n2, n3) = (
                z1 + T * (z2 + 3.0 * w * e),
                z2 + T * (z3 + phi + 3.0 * w * w * e),
                z3 + T * w * w * w * e,
            );
            (z1, z2, z3) = (n1, n2, n3);
            let (v_hat, a_hat) = obs.update(y[k], us);
            got[k] = (v_hat, a_hat);
            want[k] = (z1 + d as f64 * T * z2, z2);
        }
        series_close(&got[..n], &want[..n]);
        assert!(z3.is_finite() && z3 != 0.0);
    }

    #[test]
    fn the_model_eso_load_slope_is_zero_at_rest_and_the_exponent_is_bounded() {
        let m = paper_model();
        // At z = 0 with u = 1 mA: P_hat = 0, phi = (A (4 beta / V_t) K_i sqrt(Ps)) / M.
        let expect = 1.52e-3 * (4.0 * 3.43e8 / 1.79e-3) * 1.62e-9 * libm::sqrt(6.86e6) / 53.4;
        rel_close(m.jerk_m_per_s3(0.0, 0.0, 1.0), expect, "phi");
        // A linear load (n = 1): the term is 0 at z1 = 0 exactly, C0 z2 beside it.
        let lin = ServoModel {
            load_exponent: 1.0,
            ..m
        };
        let at_rest = lin.jerk_m_per_s3(0.0, 2.0, 0.0);
        let p_hat = 53.4 * 2.0 / 1.52e-3;
        let expect = (1.52e-3 * (4.0 * 3.43e8 / 1.79e-3) * (-2.24e-13 * p_hat) - 88.2 * 2.0) / 53.4;
        rel_close(at_rest, expect, "phi at rest");
        let err = ServoModel {
            load_exponent: 0.5,
            ..m
        }
        .validate()
        .unwrap_err();
        assert_eq!(err.field, "load.exponent");
        assert!(err.bound.starts_with("finite and >= 1"), "{}", err.bound);
        assert!(ModelEso::new(
            500.0,
            ServoModel {
                load_exponent: 0.9,
                ..m
            },
            ObserverPeriod::new(T, 0).unwrap()
        )
        .is_err());
    }

    #[test]
    fn the_kalman_filter_predicts_then_corrects() {
        let (gain, b0, d) = ([0.18, 384.2, 3.8e5], 87.535, 2usize);
        let n = 600;
        let (y, u) = signals(n);
        let mut kf = Kalman::new(gain, b0, ObserverPeriod::new(T, d as u32).unwrap()).unwrap();
        // Independent: x- = F x + G u*, x = x- + K (y - H x-) with F, G, H as matrices.
        let f = [[1.0, T, 0.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]];
        let g = [0.0, T * b0, 0.0];
        let mut x = [0.0f64; 3];
        let (mut got, mut want) = ([(0.0, 0.0); 600], [(0.0, 0.0); 600]);
        for k in 0..n {
            let us = u_star(&u, k, d);
            let mut prior = [0.0; 3];
            for i in 0..3 {
                prior[i] = f[i][0] * x[0] + f[i][1] * x[1] + f[i][2] * x[2] + g[i] * us;
            }
            let r = y[k] - prior[0];
            for i in 0..3 {
                x[i] = prior[i] + gain[i] * r;
            }
            let (v_hat, a_hat) = kf.update(y[k], us);
            got[k] = (v_hat, a_hat);
            want[k] = (x[0] + d as f64 * T * x[1], x[1]);
        }
        series_close(&got[..n], &want[..n]);
        assert_eq!(kf.gain(), gain);
    }

    #[test]
    fn the_second_order_differentiator_is_two_backward_euler_lags() {
        let tau = 5e-4;
        let n = 600;
        let (y, _) = signals(n);
        let mut dif = Differentiate2::new(tau, T).unwrap();
        // Independent: the transfer function s / (tau s + 1)^2 discretised stage by stage.
        let c = T / (tau + T);
        let (mut a1, mut a2) = (0.0f64, 0.0f64);
        let (mut got, mut want) = ([(0.0, 0.0); 600], [(0.0, 0.0); 600]);
        for k in 0..n {
            if k >= 1 {
                let slope = (y[k] - y[k - 1]) / T;
                a1 += c * (slope - a1);
                a2 += c * (a1 - a2);
            }
            let (v_hat, a_hat) = dif.update(y[k], 99.0);
            assert_eq!(v_hat, y[k]);
            got[k] = (v_hat, a_hat);
            want[k] = (y[k], a2);
        }
        series_close(&got[..n], &want[..n]);
        // A ramp v = 2 t: both stages settle on dv/dt = 2.
        let mut dif = Differentiate2::new(tau, T).unwrap();
        let mut a = 0.0;
        for k in 0..2000 {
            a = dif.update(2.0 * k as f64 * T, 0.0).1;
        }
        assert!((a - 2.0).abs() < 1e-9, "{a}");
    }

    #[test]
    fn a_non_finite_measurement_leaves_every_state_and_comes_back_as_v_hat() {
        let timing = ObserverPeriod::new(T, 2).unwrap();
        let observers = [
            AnyObserver::Eso(Eso::new(1000.0, 87.5, timing).unwrap()),
            AnyObserver::ModelEso(ModelEso::new(1000.0, paper_model(), timing).unwrap()),
            AnyObserver::Kalman(Kalman::new([0.2, 400.0, 4e5], 87.5, timing).unwrap()),
            AnyObserver::Differentiate2(Differentiate2::new(5e-4, T).unwrap()),
        ];
        for mut o in observers {
            for k in 0..50 {
                o.update(0.01 * k as f64 * T * 100.0, 2.0);
            }
            let before = o;
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let (v_hat, a_hat) = o.update(bad, 3.0);
                assert_eq!(v_hat.to_bits(), bad.to_bits(), "{}", o.name());
                assert!(a_hat.is_finite(), "{}", o.name());
                assert_eq!(o, before, "{}", o.name());
            }
            // The next finite measurement goes on from the held states.
            let mut held = before;
            assert_eq!(o.update(0.006, 2.0), held.update(0.006, 2.0));
            o.reset();
            let fresh = match before {
                AnyObserver::Eso(_) => AnyObserver::Eso(Eso::new(1000.0, 87.5, timing).unwrap()),
                AnyObserver::ModelEso(_) => {
                    AnyObserver::ModelEso(ModelEso::new(1000.0, paper_model(), timing).unwrap())
                }
                AnyObserver::Kalman(_) => {
                    AnyObserver::Kalman(Kalman::new([0.2, 400.0, 4e5], 87.5, timing).unwrap())
                }
                AnyObserver::Differentiate2(_) => {
                    AnyObserver::Differentiate2(Differentiate2::new(5e-4, T).unwrap())
                }
            };
            assert_eq!(o, fresh, "{}", o.name());
        }
    }

    #[test]
    fn lanes_run_each_observer_bit_for_bit_as_f64() {
        let timing = ObserverPeriod::new(T, 1).unwrap();
        let (y, u) = signals(300);
        let eso = Eso::new(800.0, 87.5, timing).unwrap();
        let model = ModelEso::new(800.0, paper_model(), timing).unwrap();
        let kalman = Kalman::new([0.2, 400.0, 4e5], 87.5, timing).unwrap();
        let dif = Differentiate2::new(3e-4, T).unwrap();
        fn check<O: StateObserver<f64> + Copy, L: StateObserver<F64Lanes<4>>>(
            mut one: O,
            mut lanes: L,
            y: &[f64],
            u: &[f64],
        ) {
            for k in 0..300 {
                // Lane i sees y scaled by (1 + i/10), one lane a NaN now and then.
                let yl = F64Lanes::<4>(core::array::from_fn(|i| {
                    if i == 3 && k % 37 == 5 {
                        f64::NAN
                    } else {
                        y[k] * (1.0 + i as f64 / 10.0)
                    }
                }));
                let (v, a) = lanes.update(yl, F64Lanes([u[k]; 4]));
                if k == 0 {
                    one.reset();
                }
                // Lane 0 is the f64 run.
                let (v1, a1) = one.update(yl.0[0], u[k]);
                assert_eq!(
                    (v.0[0].to_bits(), a.0[0].to_bits()),
                    (v1.to_bits(), a1.to_bits())
                );
            }
        }
        check(eso, eso.splat::<F64Lanes<4>>(), &y, &u);
        check(model, model.splat::<F64Lanes<4>>(), &y, &u);
        check(kalman, kalman.splat::<F64Lanes<4>>(), &y, &u);
        check(dif, dif.splat::<F64Lanes<4>>(), &y, &u);
    }

    #[test]
    fn bad_parameters_are_named() {
        let timing = ObserverPeriod::new(T, 0).unwrap();
        let e = Eso::new(2.0e4, 1.0, timing).unwrap_err();
        assert_eq!(
            (e.field, e.bound, e.value),
            (
                "observer.bandwidth_rad_per_s",
                "< 1 / simulation.controller_period_s (w_o T < 1)",
                2.0e4
            )
        );
        assert!(Eso::new(1.999_999e4, 1.0, timing).is_ok());
        let e = Eso::new(f64::NAN, 1.0, timing).unwrap_err();
        assert_eq!(
            (e.field, e.bound),
            ("observer.bandwidth_rad_per_s", "finite and > 0")
        );
        let e = Eso::new(100.0, -1.0, timing).unwrap_err();
        assert_eq!(
            (e.field, e.bound, e.value),
            ("observer.input_gain", "finite and >= 0", -1.0)
        );
        assert!(Kalman::new([0.1, f64::INFINITY, 1.0], 1.0, timing).is_err());
        assert!(Differentiate2::new(-1e-3, T).is_err());
        assert!(ObserverPeriod::new(0.0, 1).is_err());
        assert!(CommandDelay::<f64, _>::new([0.0f64; 0]).is_err());
    }

    #[test]
    fn the_command_line_gives_u_of_k_minus_1_minus_d() {
        for d in 0..4usize {
            let mut slots = [7.0; 8];
            let mut line = CommandDelay::<f64, _>::new(&mut slots[..d + 1]).unwrap();
            assert_eq!(line.delay_periods(), d);
            let u: [f64; 12] = core::array::from_fn(|k| k as f64 + 1.0);
            for k in 0..12 {
                assert_eq!(line.delayed(), u_star(&u, k, d), "D {d}, k {k}");
                line.push(u[k]);
            }
            line.reset();
            assert_eq!(line.delayed(), 0.0);
        }
    }
}
