//! The sensors between the plant and a sampled controller (docs/model.md §11): what
//! [`Sensors::measure`] makes of the plant's true velocity and acceleration at each controller
//! instant t_k = k T, as a scenario's `[sensor]` table sets it ([`SensorSpec`]).
//!
//! ```text
//! n_j      = std * N(0, 1), one draw per controller period from j = 0
//!            (ChaCha8Rng::seed_from_u64(seed), rand_distr's StandardNormal)
//! q(x)     = res * round(x / res), ties away from zero (res = 0: q(x) = x)
//! v_meas,k = q(v(t_(k-D)) + n_(k-D))                     (0 for k < D)
//! a_meas,k = a(t_(k-D)) (eqn 3 at the true state)         acceleration = "plant" (0 for k < D)
//!          or a_0 = 0,
//!             a_k = a_(k-1) + T / (tau_d + T) ((v_meas,k - v_meas,(k-1)) / T - a_(k-1))
//!                                                         acceleration = "differentiate"
//!          or s_0 = a(t_(-D)),  s_k = s_(k-1) + T w_a / (1 + T w_a) (a(t_(k-D)) - s_(k-1)),
//!             a_meas,k = s_k + n^a_(k-D)                  acceleration = "accelerometer"
//!             (w_a = 0: s_k = a(t_(k-D)); n^a_j = std_a N(0, 1) from the seed's stream 1,
//!             one draw per period; a(t) and n^a are 0 before the start)
//!          or none (NaN): the observer of the loop gives it  acceleration = "observer",
//!                                                                       "differentiate2"
//! ```
//!
//! The sensor samples with its noise and quantisation, then the value travels D periods; the
//! differentiator (the backward-Euler form of tau_d da/dt + a = dv_meas/dt) runs on the
//! delayed, quantised, noisy v_meas. The delay applies to what the sensors give, never to the
//! controller's own states. The noise streams are fixed by the seed alone: the same runs for a
//! seed with any number of jobs (the draws are a test's stored numbers). The accelerometer's
//! noise is the seed's second ChaCha8 stream (`set_stream(1)`), so that adding it leaves the
//! velocity's draws as they were.
//!
//! With `acceleration = "observer"` or `"differentiate2"` the sensor gives the velocity only
//! (its acceleration is NaN, which a law drops): the loop's state observer
//! ([`crate::state_observer`]) makes v_hat and a_hat from it and the command.
//!
//! A reading is made at two ends, and [`Sensors::measure`] is the two in turn: the sensing end
//! ([`Sensors::sense`]: the noise, the quantisation, the delay, and the acceleration when a
//! sensor gives it, the accelerometer's lag and noise included) and the controller's end
//! ([`Sensors::estimate`]: the differentiator on the sensed v_meas). A loop split at a wire
//! (`amfc plant-server`, docs/hil.md) runs the first with the plant and the second with the
//! controller; the sensed acceleration is then NaN when the controller's end makes it
//! ([`SensorSpec::acceleration_at_controller`]).

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use amfc_control::Measurement;

use crate::error::{check_non_negative, check_positive, Error, Result};
use crate::state_observer::ObserverSpec;

/// Where the controller's acceleration comes from (`sensor.acceleration`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AccelerationSensor {
    /// Eqn 3 at the true state (delayed with the velocity): the paper's exact dv/dt
    /// (`"plant"`).
    #[default]
    Plant,
    /// A first-order filtered difference of v_meas (`"differentiate"`).
    Differentiate {
        /// Filter time constant tau_d (s), >= 0 (0: the plain backward difference).
        time_constant_s: f64,
    },
    /// The second-order filtered difference s / (tau_d s + 1)^2 of v_meas, run by the loop as
    /// a state observer (`"differentiate2"`).
    Differentiate2 {
        /// Filter time constant tau_d (s), >= 0.
        time_constant_s: f64,
    },
    /// A state observer of the loop (`"observer"`, the `[observer]` table).
    Observer(ObserverSpec),
    /// An accelerometer: the true acceleration, delayed, through a first-order lag, with its
    /// own noise (`"accelerometer"`).
    Accelerometer {
        /// Standard deviation of its noise (m/s^2), >= 0.
        noise_std_m_per_s2: f64,
        /// Its bandwidth w_a (rad/s), >= 0 (0: no lag).
        bandwidth_rad_per_s: f64,
    },
}

impl AccelerationSensor {
    /// The name in a scenario file: `plant`, `differentiate`, `differentiate2`, `observer` or
    /// `accelerometer`.
    pub fn name(&self) -> &'static str {
        match self {
            AccelerationSensor::Plant => "plant",
            AccelerationSensor::Differentiate { .. } => "differentiate",
            AccelerationSensor::Differentiate2 { .. } => "differentiate2",
            AccelerationSensor::Observer(_) => "observer",
            AccelerationSensor::Accelerometer { .. } => "accelerometer",
        }
    }

    /// True when the loop's state observer makes the estimates (`observer`, `differentiate2`):
    /// the sensor then gives the velocity only.
    pub fn needs_state_observer(&self) -> bool {
        matches!(
            self,
            AccelerationSensor::Observer(_) | AccelerationSensor::Differentiate2 { .. }
        )
    }
}

/// The sensors of a sampled loop: delay, velocity noise and resolution, and the acceleration's
/// source. [`SensorSpec::ideal`] (the default) reads the exact state at once.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSpec {
    /// Delay D in controller periods (`sensor.delay_s` / T).
    pub delay_periods: usize,
    /// Standard deviation of the velocity noise (m/s), >= 0.
    pub velocity_noise_std_m_per_s: f64,
    /// Seed of the noise stream (0 ..= i64::MAX in a file: TOML integers are 64-bit signed).
    pub seed: u64,
    /// Velocity resolution res (m/s), >= 0; 0 leaves the velocity unquantised.
    pub velocity_resolution_m_per_s: f64,
    /// The acceleration's source.
    pub acceleration: AccelerationSensor,
}

impl SensorSpec {
    /// Exact, immediate readings: no delay, no noise, no quantisation, the plant's acceleration.
    pub fn ideal() -> Self {
        SensorSpec::default()
    }

    /// True when the controller's end makes the acceleration from v_meas (the differentiator,
    /// or a state observer with the controller): the sensing end then gives none (NaN).
    pub fn acceleration_at_controller(&self) -> bool {
        matches!(
            self.acceleration,
            AccelerationSensor::Differentiate { .. }
                | AccelerationSensor::Differentiate2 { .. }
                | AccelerationSensor::Observer(_)
        )
    }

    /// True when every reading is the exact state at once (the seed then plays no part).
    pub fn is_ideal(&self) -> bool {
        self.delay_periods == 0
            && !(self.velocity_noise_std_m_per_s > 0.0)
            && !(self.velocity_resolution_m_per_s > 0.0)
            && self.acceleration == AccelerationSensor::Plant
    }

    /// Checks the values: finite and >= 0 (noise, resolution, tau_d), named as scenario keys.
    pub fn validate(&self) -> Result<()> {
        check_non_negative(
            "sensor.velocity_noise_std_m_per_s",
            self.velocity_noise_std_m_per_s,
        )?;
        check_non_negative(
            "sensor.velocity_resolution_m_per_s",
            self.velocity_resolution_m_per_s,
        )?;
        match self.acceleration {
            AccelerationSensor::Differentiate { time_constant_s }
            | AccelerationSensor::Differentiate2 { time_constant_s } => {
                check_non_negative("sensor.differentiator_time_constant_s", time_constant_s)?;
            }
            AccelerationSensor::Accelerometer {
                noise_std_m_per_s2,
                bandwidth_rad_per_s,
            } => {
                check_non_negative(
                    "sensor.accelerometer_noise_std_m_per_s2",
                    noise_std_m_per_s2,
                )?;
                check_non_negative(
                    "sensor.accelerometer_bandwidth_rad_per_s",
                    bandwidth_rad_per_s,
                )?;
            }
            AccelerationSensor::Plant | AccelerationSensor::Observer(_) => {}
        }
        if self.seed > i64::MAX as u64 {
            return Err(Error::out_of_range(
                "sensor.seed",
                "<= 9223372036854775807 (a TOML integer)",
                self.seed as f64,
            ));
        }
        Ok(())
    }
}

/// q(x) = res * round(x / res), ties away from zero; x itself for res = 0.
#[inline]
pub fn quantize(x: f64, resolution: f64) -> f64 {
    if resolution > 0.0 {
        resolution * (x / resolution).round()
    } else {
        x
    }
}

/// The standard-normal stream of a seed: `ChaCha8Rng::seed_from_u64(seed)` sampled with
/// rand_distr's `StandardNormal` (both pinned in the workspace; a test stores the first draws).
#[derive(Debug, Clone)]
pub struct NoiseStream {
    rng: ChaCha8Rng,
}

impl NoiseStream {
    /// The stream of `seed`, from its first draw.
    pub fn new(seed: u64) -> Self {
        NoiseStream {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Stream `stream` of `seed` (ChaCha8's `set_stream`): 0 is [`NoiseStream::new`]'s, the
    /// velocity's; 1 the accelerometer's. Streams of one seed are independent.
    pub fn on_stream(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        NoiseStream { rng }
    }

    /// The next standard-normal draw.
    #[inline]
    pub fn next_standard_normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }
}

/// The sensor layer of one run: [`Sensors::measure`] once per controller period, from k = 0.
/// Its memory (the D-period delay line) is allocated by [`Sensors::new`], not while running.
#[derive(Debug, Clone)]
pub struct Sensors {
    spec: SensorSpec,
    period_s: f64,
    noise: NoiseStream,
    /// The accelerometer's noise: the seed's stream 1.
    acceleration_noise: NoiseStream,
    /// The last D sampled (v, a, n^a), oldest at `head`.
    line: Vec<Sampled>,
    head: usize,
    /// v_meas,(k-1) and a_(k-1) of the differentiator, or s_(k-1) of the accelerometer (in
    /// the first place), None before k = 0.
    last: Option<(f64, f64)>,
}

/// One sample as it travels the delay line: v (noisy, quantised), the true a, and n^a.
type Sampled = (f64, f64, f64);

/// The accelerometer's stream of a seed.
const ACCELEROMETER_STREAM: u64 = 1;

impl Sensors {
    /// The sensors `spec` (validated) read once per controller period `period_s` (s, > 0).
    pub fn new(spec: SensorSpec, period_s: f64) -> Result<Self> {
        spec.validate()?;
        check_positive("simulation.controller_period_s", period_s)?;
        Ok(Sensors {
            spec,
            period_s,
            noise: NoiseStream::new(spec.seed),
            acceleration_noise: NoiseStream::on_stream(spec.seed, ACCELEROMETER_STREAM),
            line: vec![(0.0, 0.0, 0.0); spec.delay_periods],
            head: 0,
            last: None,
        })
    }

    /// Exact, immediate readings ([`SensorSpec::ideal`]): `measure` returns its argument.
    pub fn ideal() -> Self {
        Sensors {
            spec: SensorSpec::ideal(),
            period_s: 1.0,
            noise: NoiseStream::new(0),
            acceleration_noise: NoiseStream::on_stream(0, ACCELEROMETER_STREAM),
            line: Vec::new(),
            head: 0,
            last: None,
        }
    }

    /// The spec.
    pub fn spec(&self) -> &SensorSpec {
        &self.spec
    }

    /// Back to k = 0: the noise stream from its first draw, the delay line at zero, the
    /// differentiator at rest.
    pub fn reset(&mut self) {
        self.noise = NoiseStream::new(self.spec.seed);
        self.acceleration_noise = NoiseStream::on_stream(self.spec.seed, ACCELEROMETER_STREAM);
        self.line.iter_mut().for_each(|x| *x = (0.0, 0.0, 0.0));
        self.head = 0;
        self.last = None;
    }

    /// What the controller reads at this controller instant, from the true measurement
    /// `truth` (t, r, the plant's v and dv/dt): t and r are passed on, v and a become v_meas
    /// and a_meas. Call once per controller period, in order from k = 0. The same as
    /// [`Sensors::estimate`] of [`Sensors::sense`].
    #[inline]
    pub fn measure(&mut self, truth: &Measurement) -> Measurement {
        let sensed = self.sense(truth);
        self.estimate(&sensed)
    }

    /// The sensing end's reading at this controller instant: `truth`'s velocity with its noise
    /// and quantisation, and its acceleration, both D periods late (0 before t = 0); the
    /// acceleration is NaN when the controller's end makes it
    /// ([`SensorSpec::acceleration_at_controller`]). t and r are passed on. Call once per
    /// controller period, in order from k = 0.
    #[inline]
    pub fn sense(&mut self, truth: &Measurement) -> Measurement {
        if self.spec.is_ideal() {
            return *truth;
        }
        let spec = &self.spec;
        let noisy = if spec.velocity_noise_std_m_per_s > 0.0 {
            truth.v_m_per_s + spec.velocity_noise_std_m_per_s * self.noise.next_standard_normal()
        } else {
            truth.v_m_per_s
        };
        let accelerometer_noise = match spec.acceleration {
            AccelerationSensor::Accelerometer {
                noise_std_m_per_s2, ..
            } if noise_std_m_per_s2 > 0.0 => {
                noise_std_m_per_s2 * self.acceleration_noise.next_standard_normal()
            }
            _ => 0.0,
        };
        let sampled = (
            quantize(noisy, spec.velocity_resolution_m_per_s),
            truth.a_m_per_s2,
            accelerometer_noise,
        );
        let (v_meas, a_plant, n_a) = if self.line.is_empty() {
            sampled
        } else {
            let out = std::mem::replace(&mut self.line[self.head], sampled);
            self.head = (self.head + 1) % self.line.len();
            out
        };
        let a_meas = match spec.acceleration {
            _ if spec.acceleration_at_controller() => f64::NAN,
            AccelerationSensor::Accelerometer {
                noise_std_m_per_s2,
                bandwidth_rad_per_s,
            } => {
                // The accelerometer's own lag w_a on the delayed a(t_(k-D)), then its noise.
                let s_k = match self.last {
                    Some((s_prev, _)) if bandwidth_rad_per_s > 0.0 => {
                        let tw = self.period_s * bandwidth_rad_per_s;
                        s_prev + tw / (1.0 + tw) * (a_plant - s_prev)
                    }
                    _ => a_plant,
                };
                self.last = Some((s_k, 0.0));
                if noise_std_m_per_s2 > 0.0 {
                    s_k + n_a
                } else {
                    s_k
                }
            }
            _ => a_plant,
        };
        Measurement::new(truth.t_s, truth.r_m_per_s, v_meas, a_meas)
    }

    /// The controller's end of a reading: from the sensing end's `sensed` ([`Sensors::sense`],
    /// here or across a wire), the acceleration differentiated from its v_meas when the
    /// controller's end makes it; `sensed` itself otherwise. Call once per controller period,
    /// in order from k = 0.
    #[inline]
    pub fn estimate(&mut self, sensed: &Measurement) -> Measurement {
        match self.spec.acceleration {
            AccelerationSensor::Plant => *sensed,
            AccelerationSensor::Differentiate { time_constant_s } => {
                let v_meas = sensed.v_m_per_s;
                let t = self.period_s;
                let a = match self.last {
                    None => 0.0,
                    Some((v_prev, a_prev)) => {
                        a_prev + t / (time_constant_s + t) * ((v_meas - v_prev) / t - a_prev)
                    }
                };
                self.last = Some((v_meas, a));
                Measurement::new(sensed.t_s, sensed.r_m_per_s, v_meas, a)
            }
            // Made at the sensing end (the plant's, the accelerometer's), or by the observer
            // that runs with the controller (NaN here): passed on.
            _ => *sensed,
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results are compared exactly
mod tests {
    use super::*;

    fn spec() -> SensorSpec {
        SensorSpec::ideal()
    }

    fn truth(k: usize, v: f64, a: f64) -> Measurement {
        Measurement::new(k as f64 * 5e-5, 0.015, v, a)
    }

    #[test]
    fn the_first_draws_of_a_seed_are_fixed() {
        // rand_chacha 0.10 ChaCha8Rng::seed_from_u64(42) with rand_distr 0.6 StandardNormal: an
        // upgrade of either that changes the stream fails here.
        let mut n = NoiseStream::new(42);
        let draws: Vec<f64> = (0..5).map(|_| n.next_standard_normal()).collect();
        let stored = [
            0.47798123835102174,
            1.3340706102318078,
            -0.21086668327103028,
            0.4763469238088213,
            -0.5120906220561634,
        ];
        assert_eq!(draws, stored, "{draws:?}");
    }

    #[test]
    fn ideal_sensors_pass_the_truth_on() {
        let mut s = Sensors::new(spec(), 5e-5).unwrap();
        let m = truth(3, 0.0123, -4.5);
        assert_eq!(s.measure(&m), m);
        assert_eq!(Sensors::ideal().measure(&m), m);
    }

    #[test]
    fn the_delay_shifts_by_whole_periods_and_reads_zero_before_t0() {
        let mut s = Sensors::new(
            SensorSpec {
                delay_periods: 3,
                ..spec()
            },
            5e-5,
        )
        .unwrap();
        for k in 0..10 {
            let m = s.measure(&truth(k, k as f64 + 1.0, -(k as f64)));
            if k < 3 {
                assert_eq!((m.v_m_per_s, m.a_m_per_s2), (0.0, 0.0));
            } else {
                assert_eq!(m.v_m_per_s, (k - 3) as f64 + 1.0);
                assert_eq!(m.a_m_per_s2, -((k - 3) as f64));
            }
            assert_eq!(m.t_s, k as f64 * 5e-5);
        }
    }

    #[test]
    fn quantisation_rounds_half_away_from_zero() {
        assert_eq!(quantize(0.25, 0.5), 0.5);
        assert_eq!(quantize(-0.25, 0.5), -0.5);
        assert_eq!(quantize(0.24, 0.5), 0.0);
        assert_eq!(quantize(1.26, 0.5), 1.5);
        assert_eq!(quantize(0.3, 0.0), 0.3);
    }

    #[test]
    fn the_differentiator_is_the_backward_euler_filter() {
        let (t, tau) = (5e-5, 1e-4);
        let mut s = Sensors::new(
            SensorSpec {
                acceleration: AccelerationSensor::Differentiate {
                    time_constant_s: tau,
                },
                ..spec()
            },
            t,
        )
        .unwrap();
        // A ramp v = 2 t: the filter approaches dv/dt = 2 from a_0 = 0.
        let mut a_prev = 0.0;
        for k in 0..200 {
            let v = 2.0 * k as f64 * t;
            let m = s.measure(&truth(k, v, 99.0));
            let expect = if k == 0 {
                0.0
            } else {
                let v_prev = 2.0 * (k - 1) as f64 * t;
                a_prev + t / (tau + t) * ((v - v_prev) / t - a_prev)
            };
            assert_eq!(m.a_m_per_s2, expect, "k {k}");
            a_prev = expect;
        }
        assert!((a_prev - 2.0).abs() < 1e-9);
        // tau_d = 0: the plain difference quotient.
        let mut s = Sensors::new(
            SensorSpec {
                acceleration: AccelerationSensor::Differentiate {
                    time_constant_s: 0.0,
                },
                ..spec()
            },
            t,
        )
        .unwrap();
        s.measure(&truth(0, 1.0, 0.0));
        let m = s.measure(&truth(1, 1.5, 0.0));
        assert_eq!(m.a_m_per_s2, 0.5 / t);
    }

    #[test]
    fn the_two_ends_apart_read_what_the_sensors_read_together() {
        // A loop split at a wire: the sensing end with the plant, the controller's end across
        // it, each with its own Sensors of the same spec. Their reading is `measure`'s, bit for
        // bit, and what crosses is the sensing end's (its acceleration NaN when the
        // controller's end makes it).
        let noisy = SensorSpec {
            delay_periods: 2,
            velocity_noise_std_m_per_s: 3e-5,
            seed: 11,
            velocity_resolution_m_per_s: 1e-5,
            ..spec()
        };
        let differentiated = SensorSpec {
            acceleration: AccelerationSensor::Differentiate {
                time_constant_s: 2e-4,
            },
            ..noisy
        };
        for spec in [spec(), noisy, differentiated] {
            let t = 5e-5;
            let mut together = Sensors::new(spec, t).unwrap();
            let mut sensing = Sensors::new(spec, t).unwrap();
            let mut controller_end = Sensors::new(spec, t).unwrap();
            for k in 0..300 {
                let m = truth(k, 0.01 * (0.05 * k as f64).sin(), 40.0 - k as f64);
                let sensed = sensing.sense(&m);
                assert_eq!(
                    sensed.a_m_per_s2.is_nan(),
                    spec.acceleration_at_controller(),
                    "k {k}"
                );
                let read = controller_end.estimate(&sensed);
                let expect = together.measure(&m);
                for (x, y) in [
                    (read.t_s, expect.t_s),
                    (read.r_m_per_s, expect.r_m_per_s),
                    (read.v_m_per_s, expect.v_m_per_s),
                    (read.a_m_per_s2, expect.a_m_per_s2),
                ] {
                    assert_eq!(x.to_bits(), y.to_bits(), "{spec:?}, k {k}");
                }
            }
        }
        assert!(!spec().acceleration_at_controller());
        assert!(differentiated.acceleration_at_controller());
    }

    #[test]
    fn the_noise_has_its_mean_and_standard_deviation() {
        let std = 1e-4;
        let mut s = Sensors::new(
            SensorSpec {
                velocity_noise_std_m_per_s: std,
                seed: 7,
                ..spec()
            },
            5e-5,
        )
        .unwrap();
        let n = 40_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for k in 0..n {
            let x = s.measure(&truth(k, 0.01, 0.0)).v_m_per_s - 0.01;
            sum += x;
            sum2 += x * x;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        // 5 standard errors: the mean's is std / sqrt(n), the variance's std^2 sqrt(2 / n).
        assert!(mean.abs() < 5.0 * std / (n as f64).sqrt(), "mean {mean:e}");
        assert!(
            (var - std * std).abs() < 5.0 * std * std * (2.0 / n as f64).sqrt(),
            "var {var:e}"
        );
        // The same seed after a reset gives the same stream.
        s.reset();
        let first = s.measure(&truth(0, 0.01, 0.0)).v_m_per_s;
        let again = Sensors::new(*s.spec(), 5e-5)
            .unwrap()
            .measure(&truth(0, 0.01, 0.0))
            .v_m_per_s;
        assert_eq!(first, again);
    }

    #[test]
    fn the_accelerometer_is_a_delayed_lag_with_its_own_noise_stream() {
        // Independent: a second ChaCha8 stream of the seed, a ring of its own, the lag written
        // out.
        use rand_chacha::rand_core::SeedableRng;
        let (t, d, seed) = (5e-5, 3usize, 21u64);
        for (std_a, w_a) in [(0.4, 800.0), (0.0, 800.0), (0.25, 0.0)] {
            let spec = SensorSpec {
                delay_periods: d,
                velocity_noise_std_m_per_s: 2e-5,
                seed,
                acceleration: AccelerationSensor::Accelerometer {
                    noise_std_m_per_s2: std_a,
                    bandwidth_rad_per_s: w_a,
                },
                ..spec()
            };
            let mut s = Sensors::new(spec, t).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(1);
            let mut velocity_only = Sensors::new(
                SensorSpec {
                    acceleration: AccelerationSensor::Plant,
                    ..spec
                },
                t,
            )
            .unwrap();
            let truth_a = |k: usize| 3.0 * (0.01 * k as f64).sin() + 0.5 * k as f64 * t;
            let (mut true_a, mut noise) = (Vec::new(), Vec::new());
            let mut state = 0.0;
            for k in 0..300 {
                let m = s.measure(&truth(k, 0.01, truth_a(k)));
                true_a.push(truth_a(k));
                let draw: f64 = StandardNormal.sample(&mut rng);
                noise.push(if std_a > 0.0 { std_a * draw } else { 0.0 });
                // a(t_(k-D)) and n^a_(k-D), 0 before the start.
                let (a_late, n_late) = if k >= d {
                    (true_a[k - d], noise[k - d])
                } else {
                    (0.0, 0.0)
                };
                state = if k == 0 || w_a == 0.0 {
                    a_late
                } else {
                    state + t * w_a / (1.0 + t * w_a) * (a_late - state)
                };
                let expect = if std_a > 0.0 { state + n_late } else { state };
                assert_eq!(m.a_m_per_s2, expect, "std {std_a}, w_a {w_a}, k {k}");
                // The velocity (and its stream) is as without the accelerometer.
                let v = velocity_only.measure(&truth(k, 0.01, truth_a(k)));
                assert_eq!(m.v_m_per_s, v.v_m_per_s, "k {k}");
            }
            // A reset starts both streams again.
            s.reset();
            let mut fresh = Sensors::new(spec, t).unwrap();
            for k in 0..10 {
                let m = truth(k, 0.01, truth_a(k));
                assert_eq!(s.measure(&m), fresh.measure(&m));
            }
        }
        assert!(!SensorSpec {
            acceleration: AccelerationSensor::Accelerometer {
                noise_std_m_per_s2: 0.0,
                bandwidth_rad_per_s: 0.0
            },
            ..spec()
        }
        .is_ideal());
    }

    #[test]
    fn an_observer_kind_gives_the_velocity_only() {
        let mut s = Sensors::new(
            SensorSpec {
                acceleration: AccelerationSensor::Differentiate2 {
                    time_constant_s: 1e-4,
                },
                ..spec()
            },
            5e-5,
        )
        .unwrap();
        let m = s.measure(&truth(0, 0.0123, 4.5));
        assert_eq!(m.v_m_per_s, 0.0123);
        assert!(m.a_m_per_s2.is_nan());
        assert!(s.spec().acceleration.needs_state_observer());
    }

    #[test]
    fn bad_values_are_named() {
        let bad = SensorSpec {
            velocity_noise_std_m_per_s: -1.0,
            ..spec()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "sensor.velocity_noise_std_m_per_s must be finite and >= 0 (got -1)"
        );
        let bad = SensorSpec {
            acceleration: AccelerationSensor::Differentiate {
                time_constant_s: f64::INFINITY,
            },
            ..spec()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "sensor.differentiator_time_constant_s must be finite and >= 0 (got inf)"
        );
        let bad = SensorSpec {
            acceleration: AccelerationSensor::Accelerometer {
                noise_std_m_per_s2: -0.1,
                bandwidth_rad_per_s: 0.0,
            },
            ..spec()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "sensor.accelerometer_noise_std_m_per_s2 must be finite and >= 0 (got -0.1)"
        );
        let bad = SensorSpec {
            acceleration: AccelerationSensor::Accelerometer {
                noise_std_m_per_s2: 0.1,
                bandwidth_rad_per_s: f64::NAN,
            },
            ..spec()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "sensor.accelerometer_bandwidth_rad_per_s must be finite and >= 0 (got NaN)"
        );
        let bad = SensorSpec {
            seed: u64::MAX,
            ..spec()
        };
        assert!(bad.validate().is_err());
    }
}
