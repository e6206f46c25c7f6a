//! Your own plant under the built-in AMFC and PID: a voice-coil linear motor, with the AMFC's
//! design taken from a linearisation you supply.
//!
//! ```sh
//! cargo run --release -p amfc-core --example custom_plant
//! ```
//!
//! A plant is anything that implements [`Plant`]: its state, the state's derivative under a
//! held input, and what its sensors read (velocity and acceleration). The simulation integrates
//! it by RK4 with any controller, as it does the paper's servo: in continuous form
//! ([`Simulation`], the controller's states integrated with the plant) or sampled through
//! sensors (`amfc_core::sampled::SampledRun`, the discrete controller once per period).
//!
//! The motor: a moving coil of mass M on a spring-free guide with viscous friction c, driven by
//! a voltage u through its winding (resistance R, inductance L), force and back-EMF constant K:
//!
//! ```text
//! M dv/dt = K i - c v,        L di/dt = u - R i - K v
//! ```
//!
//! Its velocity is second order in the voltage, as the AMFC's design wants (x_p = [v, dv/dt]):
//! d²v/dt² = -w_p² v - 2 z_p w_p dv/dt + b u with w_p² = (c R + K²) / (M L),
//! 2 z_p w_p = c / M + R / L and b = K / (M L). That is the linearisation given to the design
//! ([`LinearPlant`], with a ±20 % uncertainty on b), which computes P, xi_b (eqn 26), the law's
//! gain and the sampled fast loop's G from it, as for the servo.
// An example prints its results.
#![allow(clippy::print_stdout)]

use amfc_core::control::{Amfc, AmfcLaw, Pid, PidGains, ReferenceModel};
use amfc_core::design::{AmfcDesign, AmfcSettings, LinearPlant, LyapunovWeight};
use amfc_core::metrics::{Metrics, MetricsObserver};
use amfc_core::plant::{Plant, PlantOutputs};
use amfc_core::reference::Reference;
use amfc_core::sim::{Simulation, Timing};
use nalgebra::Matrix2;

/// A voice-coil linear motor driven by a voltage (V); state [v (m/s), i (A)].
#[derive(Debug, Clone, Copy)]
struct VoiceCoil {
    /// Moving mass M (kg).
    mass_kg: f64,
    /// Viscous friction c (N s/m).
    friction_n_s_per_m: f64,
    /// Force and back-EMF constant K (N/A = V s/m).
    motor_constant: f64,
    /// Winding resistance R (ohm).
    resistance_ohm: f64,
    /// Winding inductance L (H).
    inductance_h: f64,
    /// Supply voltage limit (V).
    voltage_limit_v: f64,
}

impl VoiceCoil {
    /// dv/dt (m/s^2) at state `x`.
    fn acceleration(&self, x: &[f64; 2]) -> f64 {
        (self.motor_constant * x[1] - self.friction_n_s_per_m * x[0]) / self.mass_kg
    }

    /// The linearisation the design reads, with b known to ±20 %.
    fn linearisation(&self) -> LinearPlant {
        let (m, c, k, r, l) = (
            self.mass_kg,
            self.friction_n_s_per_m,
            self.motor_constant,
            self.resistance_ohm,
            self.inductance_h,
        );
        let w_p = ((c * r + k * k) / (m * l)).sqrt();
        let b = k / (m * l);
        LinearPlant {
            natural_frequency_rad_per_s: w_p,
            damping_ratio_min: (c / m + r / l) / (2.0 * w_p),
            input_gain_min: 0.8 * b,
            input_gain_max: 1.2 * b,
            input_gain_nominal: b,
            input_limit: self.voltage_limit_v,
        }
    }
}

impl Plant for VoiceCoil {
    type State = [f64; 2];

    fn initial_state(&self) -> [f64; 2] {
        [0.0; 2]
    }

    fn derivative(&self, _t_s: f64, x: &[f64; 2], u_v: f64) -> [f64; 2] {
        let u = u_v.clamp(-self.voltage_limit_v, self.voltage_limit_v);
        let di = (u - self.resistance_ohm * x[1] - self.motor_constant * x[0]) / self.inductance_h;
        [self.acceleration(x), di]
    }

    fn outputs(&self, _t_s: f64, x: &[f64; 2]) -> PlantOutputs {
        PlantOutputs {
            v_m_per_s: x[0],
            a_m_per_s2: self.acceleration(x),
            ..PlantOutputs::default()
        }
    }
}

fn show(name: &str, m: &Metrics) {
    let pct = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.3}"));
    println!(
        "{name:>5}: v(T) = {:.5} m/s, steady-state error {} %, rise {} ms, overshoot {} %, ISE {:.3e}",
        m.final_velocity_m_per_s,
        pct(m.ss_error_pct),
        pct(m.rise_time_ms),
        pct(m.overshoot_pct),
        m.ise
    );
}

fn main() -> amfc_core::Result<()> {
    let coil = VoiceCoil {
        mass_kg: 0.5,
        friction_n_s_per_m: 2.0,
        motor_constant: 10.0,
        resistance_ohm: 4.0,
        inductance_h: 2e-3,
        voltage_limit_v: 48.0,
    };
    let model = ReferenceModel::second_order(120.0, 0.8)?;
    let reference = Reference::step(0.5);
    let timing = Timing::new(20e-6, 0.15)?;
    // The design: Q as a user would start (q11 = 1, a small q22: Qtilde is then indefinite, as
    // the paper's own), theta for a fast-loop gain G = 0.33, well inside its sampled stability
    // (G < 2), Z2 up to 8. It prints: the AMFC at 3.7 % steady-state error, the PID at 0.15 %.
    let lin = coil.linearisation();
    let settings = AmfcSettings {
        theta: 1000.0,
        xi_b: None,
        weight: LyapunovWeight::Q(Matrix2::new(1.0, 0.0, 0.0, 1e-5)),
        z1: None,
        z2_max: 8.0,
        ..AmfcSettings::paper()
    };
    let design = AmfcDesign::for_linear_plant(
        &lin,
        &model,
        &settings,
        &reference,
        timing.dt_s,
        timing.duration_s,
        timing.controller_period_s(),
    )?;
    println!(
        "voice coil: w_p = {:.1} rad/s, z_p = {:.2}, b = {:.3e} (m/s^3)/V; xi_b = {:.1}, k = {:.3e}, G = {:.3}, Qtilde {}",
        lin.natural_frequency_rad_per_s,
        lin.damping_ratio_min,
        lin.input_gain_nominal,
        design.xi_b,
        design.effective_gain,
        design.fast_loop_gain,
        if design.qtilde_positive_definite() {
            "positive definite"
        } else {
            "indefinite"
        }
    );
    let amfc = Amfc::new(design.gains()?, AmfcLaw::Linear, model);
    let pid = Pid::new(
        PidGains {
            kp: 200.0,
            ki: 4000.0,
            kd: 0.05,
        },
        coil.voltage_limit_v,
    )?;
    let run = |c: &dyn Fn(&mut MetricsObserver) -> amfc_core::Result<()>| {
        let mut m = MetricsObserver::new();
        c(&mut m).map(|()| m.metrics().expect("a run"))
    };
    let sim = |o: &mut MetricsObserver, law: Amfc| {
        Simulation::new(&coil, model, &reference, law, timing)
            .with_current_limit_ma(coil.voltage_limit_v)
            .run(o)
            .map(|_| ())
    };
    show("AMFC", &run(&|o| sim(o, amfc))?);
    let pid_metrics = run(&|o| {
        Simulation::new(&coil, model, &reference, pid, timing)
            .with_current_limit_ma(coil.voltage_limit_v)
            .run(o)
            .map(|_| ())
    })?;
    show("PID", &pid_metrics);
    Ok(())
}
