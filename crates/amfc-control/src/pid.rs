//! The PID of eqn 46: `u = sat(Kp e + KI ∫e dt - Kd dv/dt)`, e = r - v: [`Pid`] (the law and
//! its continuous form, with ∫e as its state) and [`PidController`] (the discrete controller).
//!
//! The derivative acts on the measured acceleration, so a step in r gives no derivative kick.
//! Optional anti-windup by clamping: the integrator stops while u is saturated and e has the sign
//! that would drive it further.
//!
//! The discrete controller integrates the measured error by the trapezoidal rule, causally:
//! ```text
//! e_k = r_k - v_k
//! I_0 = 0,  I_k = I_(k-1) + (T/2) (e_(k-1) + e_k)          (k >= 1)
//!           (with anti-windup, I_k = I_(k-1) when |u_(k-1)| >= u_max and e_k u_(k-1) > 0)
//! u_k = sat(Kp e_k + KI I_k - Kd a_f,k)
//! a_f,k = a_k                                               (T_f = 0, the paper's PID)
//! a_f,0 = 0,  a_f,k = a_f,(k-1) + T / (T_f + T) (a_k - a_f,(k-1))   (k >= 1, T_f > 0)
//! ```
//! The derivative filter (`pid.derivative_filter_time_constant_s`, T_f) is the backward-Euler
//! first-order lag a practitioner puts on the D term; at T_f = 0 the measured acceleration is
//! used as it is, bit for bit the paper's PID.
//! Against the continuous form (∫e integrated by RK4 with the plant), the trapezoid's error
//! over a period is of order T^3 d²e/dt², and the closed loops stay close: on the paper's
//! scenarios with a 50 us period the velocities differ by at most 1.3e-9 of r (bound tested:
//! 1e-8 of r), except in fig4b's PID limit cycle, whose phase moves with any rounding.

use crate::controller::{ContinuousController, Controller};
use crate::error::{non_negative, positive, ParamError};
use crate::measurement::Measurement;
use crate::real::{Float, Real};

/// PID gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains<T = f64> {
    /// Proportional gain Kp (mA/(m/s)); paper scenarios 5.2175e5.
    pub kp: T,
    /// Integral gain KI (mA/m); paper scenarios 5.4550e4.
    pub ki: T,
    /// Derivative gain Kd (mA s^2/m), on dv/dt; paper scenarios 0.66736.
    pub kd: T,
}

impl PidGains<f64> {
    /// The ISE-tuned gains of the paper's scenarios (docs/model.md §5).
    pub const fn paper() -> Self {
        PidGains {
            kp: 5.2175e5,
            ki: 5.4550e4,
            kd: 0.66736,
        }
    }
}

/// The PID law: its gains, the current limit and the anti-windup switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid<T = f64> {
    /// The gains.
    pub gains: PidGains<T>,
    /// Current limit u_max (mA).
    pub u_max_ma: T,
    /// Integrator clamping while saturated.
    pub anti_windup: bool,
}

impl<F: Float> Pid<F> {
    /// A PID with `gains` (each finite and >= 0) saturating at `u_max_ma` (> 0), no anti-windup.
    pub fn new(gains: PidGains<F>, u_max_ma: F) -> Result<Self, ParamError> {
        non_negative("pid.kp", gains.kp)?;
        non_negative("pid.ki", gains.ki)?;
        non_negative("pid.kd", gains.kd)?;
        positive("plant.current_limit_ma", u_max_ma)?;
        Ok(Pid {
            gains,
            u_max_ma,
            anti_windup: false,
        })
    }

    /// Turns anti-windup by integrator clamping on or off.
    pub fn with_anti_windup(mut self, on: bool) -> Self {
        self.anti_windup = on;
        self
    }

    /// The same law in every lane of `T`.
    pub fn splat<T: Real<Scalar = F>>(&self) -> Pid<T> {
        Pid {
            gains: PidGains {
                kp: T::splat(self.gains.kp),
                ki: T::splat(self.gains.ki),
                kd: T::splat(self.gains.kd),
            },
            u_max_ma: T::splat(self.u_max_ma),
            anti_windup: self.anti_windup,
        }
    }
}

impl Pid<f64> {
    /// The same law in the float type `G` (gains and limit rounded to it).
    pub fn cast<G: Float>(&self) -> Pid<G> {
        Pid {
            gains: PidGains {
                kp: G::from_f64(self.gains.kp),
                ki: G::from_f64(self.gains.ki),
                kd: G::from_f64(self.gains.kd),
            },
            u_max_ma: G::from_f64(self.u_max_ma),
            anti_windup: self.anti_windup,
        }
    }
}

impl<T: Real> Pid<T> {
    /// One lane type from one law per lane: lane `i`'s gains and limit are `lane(i)`'s; the
    /// anti-windup switch is lane 0's (a batch of lanes runs one form of the law).
    pub fn gather(lane: impl Fn(usize) -> Pid<T::Scalar>) -> Self {
        Pid {
            gains: PidGains {
                kp: T::from_fn(|i| lane(i).gains.kp),
                ki: T::from_fn(|i| lane(i).gains.ki),
                kd: T::from_fn(|i| lane(i).gains.kd),
            },
            u_max_ma: T::from_fn(|i| lane(i).u_max_ma),
            anti_windup: lane(0).anti_windup,
        }
    }

    /// u = sat(Kp e + KI I - Kd a) (mA) for error `e_m_per_s`, integral `integral_m` and
    /// acceleration `a_m_per_s2`.
    #[inline(always)]
    pub fn current_ma(&self, e_m_per_s: T, integral_m: T, a_m_per_s2: T) -> T {
        let g = &self.gains;
        let u = g.kp * e_m_per_s + g.ki * integral_m - g.kd * a_m_per_s2;
        u.clamp(-self.u_max_ma, self.u_max_ma)
    }

    /// True where the integrator is clamped: anti-windup on, `u_ma` saturated and the error
    /// `e_m_per_s` of the sign that would drive it further.
    #[inline(always)]
    pub fn clamped(&self, e_m_per_s: T, u_ma: T) -> T::Mask {
        let zero = T::lit(0.0);
        let on = u_ma.abs().ge(self.u_max_ma) & (e_m_per_s * u_ma).gt(zero);
        if self.anti_windup {
            on
        } else {
            on & !on
        }
    }

    /// d(∫e)/dt for error `e_m_per_s` while `u_ma` is applied: e, or 0 while clamped.
    #[inline(always)]
    pub fn integral_rate(&self, e_m_per_s: T, u_ma: T) -> T {
        if self.anti_windup {
            T::select(self.clamped(e_m_per_s, u_ma), T::lit(0.0), e_m_per_s)
        } else {
            e_m_per_s
        }
    }
}

impl<T: Real> ContinuousController<T> for Pid<T> {
    type State = [T; 1];

    #[inline(always)]
    fn initial_state(&self) -> [T; 1] {
        [T::lit(0.0)]
    }

    #[inline(always)]
    fn output(&self, x: &[T; 1], m: &Measurement<T>) -> T {
        self.current_ma(m.r_m_per_s - m.v_m_per_s, x[0], m.a_m_per_s2)
    }

    #[inline(always)]
    fn derivative(&self, _x: &[T; 1], m: &Measurement<T>, u_ma: T) -> [T; 1] {
        [self.integral_rate(m.r_m_per_s - m.v_m_per_s, u_ma)]
    }
}

/// The discrete PID: the trapezoidal integral of the measured error over its period T.
///
/// A measurement with a non-finite value is dropped: `output` holds the last output (0 before
/// the first) and `advance` leaves the integral and the previous error as they were.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidController<F = f64> {
    pid: Pid<F>,
    period_s: F,
    /// I_(k-1) (m).
    integral_m: F,
    /// e_(k-1) (m/s), or None before the first sample.
    last_error_m_per_s: Option<F>,
    /// u_(k-1) (mA), held on a dropped measurement.
    last_u_ma: F,
    /// T_f (s) of the derivative filter, 0 for none.
    filter_time_constant_s: F,
    /// T / (T_f + T) of the derivative filter; None for T_f = 0 (no filter).
    filter_gain: Option<F>,
    /// a_f,(k-1) (m/s^2), the filtered acceleration of the last sample advanced over.
    filtered_a_m_per_s2: F,
}

impl<F: Float> PidController<F> {
    /// The controller `pid` sampling every `period_s` seconds (finite, > 0).
    pub fn new(pid: Pid<F>, period_s: F) -> Result<Self, ParamError> {
        positive("simulation.controller_period_s", period_s)?;
        Ok(PidController {
            pid,
            period_s,
            integral_m: F::lit(0.0),
            last_error_m_per_s: None,
            last_u_ma: F::lit(0.0),
            filter_time_constant_s: F::lit(0.0),
            filter_gain: None,
            filtered_a_m_per_s2: F::lit(0.0),
        })
    }

    /// The same controller with the derivative filter of time constant `time_constant_s`
    /// (T_f, finite, >= 0; 0 is no filter, the paper's PID), from rest.
    pub fn with_derivative_filter(mut self, time_constant_s: F) -> Result<Self, ParamError> {
        non_negative("pid.derivative_filter_time_constant_s", time_constant_s)?;
        self.filter_time_constant_s = time_constant_s;
        self.filter_gain = (time_constant_s > F::lit(0.0))
            .then(|| self.period_s / (time_constant_s + self.period_s));
        self.filtered_a_m_per_s2 = F::lit(0.0);
        Ok(self)
    }

    /// The derivative filter's time constant T_f (s); 0 without a filter.
    pub fn derivative_filter_time_constant_s(&self) -> F {
        self.filter_time_constant_s
    }

    /// The filtered acceleration a_f (m/s^2) of the last sample advanced over (0 before the
    /// first, and always 0 without a filter).
    pub fn filtered_acceleration_m_per_s2(&self) -> F {
        self.filtered_a_m_per_s2
    }

    /// The integral ∫e dt (m) up to the last sample advanced over.
    pub fn integral_m(&self) -> F {
        self.integral_m
    }

    /// The law.
    pub fn pid(&self) -> &Pid<F> {
        &self.pid
    }

    /// I_k for error `e` at this sample.
    #[inline]
    fn integral_at(&self, e: F) -> F {
        match self.last_error_m_per_s {
            None => self.integral_m,
            Some(_) if self.pid.clamped(e, self.last_u_ma) => self.integral_m,
            Some(e_prev) => self.integral_m + F::lit(0.5) * self.period_s * (e_prev + e),
        }
    }

    /// The acceleration the D term reads at this sample for the measured `a`: a itself
    /// without a filter, else a_f,k (0 at the first sample).
    #[inline]
    fn derivative_input_at(&self, a: F) -> F {
        match (self.filter_gain, self.last_error_m_per_s) {
            (None, _) => a,
            (Some(_), None) => F::lit(0.0),
            (Some(c), Some(_)) => self.filtered_a_m_per_s2 + c * (a - self.filtered_a_m_per_s2),
        }
    }
}

impl<F: Float> Controller<F> for PidController<F> {
    #[inline]
    fn output(&self, m: &Measurement<F>) -> F {
        if !m.is_finite() {
            return self.last_u_ma;
        }
        let e = m.r_m_per_s - m.v_m_per_s;
        self.pid.current_ma(
            e,
            self.integral_at(e),
            self.derivative_input_at(m.a_m_per_s2),
        )
    }

    #[inline]
    fn advance(&mut self, m: &Measurement<F>, u_ma: F) {
        if !m.is_finite() {
            if u_ma.is_finite() {
                self.last_u_ma = u_ma;
            }
            return;
        }
        let e = m.r_m_per_s - m.v_m_per_s;
        self.integral_m = self.integral_at(e);
        if self.filter_gain.is_some() {
            self.filtered_a_m_per_s2 = self.derivative_input_at(m.a_m_per_s2);
        }
        self.last_error_m_per_s = Some(e);
        if u_ma.is_finite() {
            self.last_u_ma = u_ma;
        }
    }

    fn reset(&mut self) {
        self.integral_m = F::lit(0.0);
        self.last_error_m_per_s = None;
        self.last_u_ma = F::lit(0.0);
        self.filtered_a_m_per_s2 = F::lit(0.0);
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;

    fn pid(kp: f64, ki: f64, kd: f64) -> Pid {
        Pid::new(PidGains { kp, ki, kd }, 15.0).unwrap()
    }

    #[test]
    fn terms_and_saturation() {
        let p = pid(100.0, 10.0, 2.0);
        let expect = 100.0 * 0.005 + 10.0 * 0.1 - 2.0 * 0.5;
        assert!((p.current_ma(0.005, 0.1, 0.5) - expect).abs() < 1e-12);
        assert_eq!(p.current_ma(0.005, 100.0, 0.5), 15.0);
        assert_eq!(p.current_ma(-0.005, -100.0, 0.5), -15.0);
    }

    #[test]
    fn clamping_stops_the_integrator_only_when_it_would_wind_further() {
        let p = Pid::new(PidGains::paper(), 15.0).unwrap();
        assert_eq!(p.integral_rate(0.01, 15.0), 0.01);
        let c = p.with_anti_windup(true);
        assert_eq!(c.integral_rate(0.01, 15.0), 0.0);
        assert_eq!(c.integral_rate(-0.01, 15.0), -0.01);
        assert_eq!(c.integral_rate(-0.01, -15.0), 0.0);
        assert_eq!(c.integral_rate(0.01, 14.0), 0.01);
    }

    #[test]
    fn rejects_negative_or_nan_gains() {
        let err = Pid::new(
            PidGains {
                kp: -1.0,
                ki: 0.0,
                kd: 0.0,
            },
            15.0,
        )
        .unwrap_err();
        assert_eq!((err.field, err.bound), ("pid.kp", "finite and >= 0"));
        assert!(Pid::new(
            PidGains {
                kp: 1.0,
                ki: f64::NAN,
                kd: 0.0
            },
            15.0
        )
        .is_err());
        assert!(PidController::new(pid(1.0, 1.0, 0.0), 0.0).is_err());
    }

    #[test]
    fn the_discrete_integral_is_the_trapezoidal_sum_of_the_measured_error() {
        // Pure integral action, a constant error ramp e_k = 0.001 k: I_k = T/2 sum (e_(j-1) + e_j).
        let t = 1e-3;
        let mut c = PidController::new(pid(0.0, 1.0, 0.0), t).unwrap();
        let mut expect = 0.0;
        let mut e_prev: f64 = 0.0;
        for k in 0..50 {
            let e = 0.001 * k as f64;
            if k > 0 {
                expect += 0.5 * t * (e_prev + e);
            }
            e_prev = e;
            let u = c.update(&Measurement::new(k as f64 * t, e, 0.0, 0.0));
            assert!((u - expect).abs() <= 1e-15, "k {k}: {u} vs {expect}");
            assert_eq!(c.integral_m(), u);
        }
        // Exact for a linear error: the integral of 0.001 t / T from 0 to 49 T.
        assert!((c.integral_m() - 0.001 * 49.0 * 49.0 * t / 2.0).abs() < 1e-15);
    }

    #[test]
    fn the_discrete_integral_clamps_while_saturated() {
        let mut c = PidController::new(pid(0.0, 1e6, 0.0).with_anti_windup(true), 1e-3).unwrap();
        let m = Measurement::new(0.0, 1.0, 0.0, 0.0);
        for _ in 0..100 {
            c.update(&m);
        }
        // Saturates once I reaches 15 / 1e6 = 1.5e-5 m; one more trapezoid may pass the limit.
        assert!(c.integral_m() <= 1.5e-5 + 1e-3, "{}", c.integral_m());
        assert_eq!(c.output(&m), 15.0);
        let unclamped = {
            let mut c = PidController::new(pid(0.0, 1e6, 0.0), 1e-3).unwrap();
            for _ in 0..100 {
                c.update(&m);
            }
            c.integral_m()
        };
        assert!((unclamped - 0.099).abs() < 1e-12, "{unclamped}");
    }

    #[test]
    fn a_dropped_measurement_holds_the_output_and_the_integral() {
        let mut c = PidController::new(pid(100.0, 10.0, 0.0), 1e-3).unwrap();
        let u = c.update(&Measurement::new(0.0, 0.015, 0.0, 0.0));
        c.update(&Measurement::new(1e-3, 0.015, 0.001, 0.0));
        let (i, u1) = (
            c.integral_m(),
            c.output(&Measurement::new(2e-3, 0.015, 0.001, 0.0)),
        );
        assert_ne!(u, u1);
        let bad = Measurement::new(2e-3, 0.015, f64::NAN, 0.0);
        let held = c.output(&bad);
        c.advance(&bad, held);
        assert_eq!(c.integral_m(), i);
        c.reset();
        assert_eq!(c.integral_m(), 0.0);
        assert_eq!(c.output(&bad), 0.0);
    }

    /// Measurements whose acceleration swings: (t, r, v, a) at sample k.
    fn swinging(k: usize, t: f64) -> Measurement {
        let x = k as f64;
        Measurement::new(
            x * t,
            0.015,
            0.015 * (1.0 - 1.0 / (1.0 + 0.01 * x)),
            30.0 * libm::sin(0.3 * x) + 5.0 * libm::cos(1.7 * x),
        )
    }

    #[test]
    fn no_derivative_filter_is_the_paper_pid_bit_for_bit() {
        let t = 5e-5;
        let p = Pid::new(PidGains::paper(), 15.0).unwrap();
        let mut plain = PidController::new(p, t).unwrap();
        let mut zero = PidController::new(p, t)
            .unwrap()
            .with_derivative_filter(0.0)
            .unwrap();
        assert_eq!(zero, plain);
        for k in 0..500 {
            let m = swinging(k, t);
            assert_eq!(
                zero.update(&m).to_bits(),
                plain.update(&m).to_bits(),
                "k {k}"
            );
        }
        assert_eq!(zero.filtered_acceleration_m_per_s2(), 0.0);
    }

    #[test]
    fn the_derivative_filter_is_the_backward_euler_lag_of_the_measured_acceleration() {
        let (t, t_f) = (5e-5, 4e-4);
        // Pure derivative action (kp = ki = 0), far from the limit: u_k = -kd a_f,k.
        let kd = 0.01;
        let mut c = PidController::new(pid(0.0, 0.0, kd), t)
            .unwrap()
            .with_derivative_filter(t_f)
            .unwrap();
        assert_eq!(c.derivative_filter_time_constant_s(), t_f);
        let gain = t / (t_f + t);
        let mut a_f = 0.0;
        for k in 0..400 {
            let m = swinging(k, t);
            if k >= 1 {
                a_f += gain * (m.a_m_per_s2 - a_f);
            }
            let u = c.update(&m);
            assert!(
                (u + kd * a_f).abs() <= 1e-15 * (1.0 + (kd * a_f).abs()),
                "k {k}: {u} vs {}",
                -kd * a_f
            );
            assert!((c.filtered_acceleration_m_per_s2() - a_f).abs() <= 1e-13 * (1.0 + a_f.abs()));
        }
        // A dropped measurement holds the filter; a reset clears it.
        let held = c.filtered_acceleration_m_per_s2();
        let bad = Measurement::new(0.0, 0.015, 0.0, f64::NAN);
        let u = c.output(&bad);
        c.advance(&bad, u);
        assert_eq!(c.filtered_acceleration_m_per_s2(), held);
        c.reset();
        assert_eq!(c.filtered_acceleration_m_per_s2(), 0.0);
        assert_eq!(c.update(&swinging(3, t)), 0.0);
        let e = PidController::new(pid(0.0, 0.0, kd), t)
            .unwrap()
            .with_derivative_filter(-1e-3)
            .unwrap_err();
        assert_eq!(
            (e.field, e.bound, e.value),
            (
                "pid.derivative_filter_time_constant_s",
                "finite and >= 0",
                -1e-3
            )
        );
    }
}
