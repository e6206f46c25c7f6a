//! The discrete controllers of amfc-control against the continuous forms the simulator
//! integrates, and the plant seam with a user's own plant.
//!
//! - The discrete AMFC, fed the simulator's measurements sample by sample, gives the continuous
//!   run's currents, and run in the loop (`Scenario::simulate_with`) its trajectory, to 1e-9.
//! - The discrete PID (trapezoidal integral) stays within the bound documented in
//!   `amfc_control::pid` of the continuous one.
//! - The discrete reference model under a ramp or a sine stays within `||h||_1 T max|dr/dt|` of
//!   the continuous one (documented in `amfc_control::model`).

use amfc_core::control::ReferenceModel;
use amfc_core::control::{Controller, Measurement, Pid, PidController, PidGains};
use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::plant::{Plant, PlantOutputs};
use amfc_core::reference::Reference;
use amfc_core::sampled::{PlantStepper, SampledLoop, SampledRun};
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use amfc_core::sensor::Sensors;
use amfc_core::sim::{Simulation, Timing};

use crate::paper::load_text;

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let o: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    Scenario::parse(&load_text(name), name, &o).unwrap()
}

/// The paper's scenarios and parameter sets beside them: another servo, a heavier mass, a
/// steeper law, a slower controller period with RK4 substeps, a negative step, another Q.
/// (Every command here is constant over each controller period, where the two forms agree; a
/// step inside the grid is seen by the continuous form's last RK4 stage one period earlier.)
fn cases() -> Vec<(String, Scenario)> {
    let mut out = Vec::new();
    for name in ["fig4a", "fig4b", "fig4c", "fig5"] {
        out.push((name.to_string(), scenario(name, &[])));
    }
    // The other servo, with a step instead of its ramp (a ramp is the model's hold bound's case).
    let step = "reference={kind = \"step\", velocity_m_per_s = 0.05}";
    out.push(("my_servo, step".into(), scenario("my_servo", &[step])));
    for overrides in [
        &["plant.mass_kg=80", "load.coefficient=2e6"][..],
        &["amfc.theta=300", "plant.supply_pressure_pa=1e7"],
        &[
            "simulation.dt_s=1.25e-5",
            "simulation.controller_period_s=1e-4",
        ],
        &["reference.velocity_m_per_s=-0.01", "load.coefficient=9e6"],
        &["amfc.q22=0.01", "model.damping_ratio=0.9"],
    ] {
        out.push((
            format!("fig4a {}", overrides.join(" ")),
            scenario("fig4a", overrides),
        ));
    }
    out
}

fn record_continuous(s: &Scenario, kind: ControllerKind) -> Vec<Sample> {
    let mut rec = MemoryRecorder::new();
    s.simulate(kind, &mut rec).unwrap();
    rec.samples
}

fn relative_gap(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale
}

#[test]
fn the_discrete_amfc_fed_the_simulators_measurements_gives_its_currents() {
    for (name, s) in cases() {
        for kind in [ControllerKind::Amfc, ControllerKind::Hgmfc] {
            let samples = record_continuous(&s, kind);
            let mut c = s.controller(kind).unwrap().unwrap();
            let substeps = s.timing().controller_substeps;
            let mut worst: f64 = 0.0;
            for (k, x) in samples.iter().enumerate().step_by(substeps) {
                let m = Measurement::new(x.t_s, x.r_m_per_s, x.v_m_per_s, x.a_m_per_s2);
                let u = c.update(&m);
                worst = worst.max(relative_gap(u, x.i_ma, 15.0));
                assert!(
                    worst <= 1e-9,
                    "{name} {kind}: sample {k}: {u} vs {}",
                    x.i_ma
                );
            }
        }
    }
}

#[test]
fn the_discrete_amfc_in_the_loop_reproduces_the_continuous_run() {
    for (name, s) in cases() {
        let continuous = record_continuous(&s, ControllerKind::Amfc);
        let mut c = s.controller(ControllerKind::Amfc).unwrap().unwrap();
        let mut rec = MemoryRecorder::new();
        let metrics = s.simulate_with(&mut c, &mut rec).unwrap();
        assert_eq!(rec.samples.len(), continuous.len());
        let r = s.reference().nominal_m_per_s().abs();
        let p_s = s.servo().params.supply_pressure_pa;
        for (a, b) in rec.samples.iter().zip(&continuous) {
            assert!(
                relative_gap(a.v_m_per_s, b.v_m_per_s, r) <= 1e-9,
                "{name}: v at {}",
                a.t_s
            );
            assert!(
                relative_gap(a.p_l_pa, b.p_l_pa, p_s) <= 1e-9,
                "{name}: P_l at {}",
                a.t_s
            );
            assert!(
                relative_gap(a.i_ma, b.i_ma, 15.0) <= 1e-9,
                "{name}: i at {}",
                a.t_s
            );
            assert!(
                relative_gap(a.v_model_m_per_s, b.v_model_m_per_s, r) <= 1e-9,
                "{name}: v_model at {}",
                a.t_s
            );
        }
        let expect = s
            .simulate(ControllerKind::Amfc, &mut MemoryRecorder::new())
            .unwrap();
        let (a, b) = (
            metrics.final_velocity_m_per_s,
            expect.metrics.final_velocity_m_per_s,
        );
        assert!(relative_gap(a, b, r) <= 1e-9, "{name}: {a} vs {b}");
    }
}

/// The discrete PID's trapezoidal integral against the continuous form's RK4 integral: on the
/// paper's non-chattering scenarios the velocities differ by less than 1e-8 of r, the bound
/// documented in `amfc_control::pid` (measured: 1.1e-9 at fig4a, 1.5e-10 at fig4c, 1.2e-9 at
/// fig5, 1.3e-9 with anti-windup; fig4b's limit cycle, whose phase moves with rounding, is left
/// out).
#[test]
fn the_discrete_pid_stays_within_its_documented_bound_of_the_continuous_one() {
    for (name, overrides) in [
        ("fig4a", &[][..]),
        ("fig4c", &[]),
        ("fig5", &[]),
        ("fig4a", &["pid.anti_windup=true"]),
        (
            "fig4a",
            &[
                "simulation.dt_s=1e-5",
                "simulation.controller_period_s=5e-5",
            ],
        ),
    ] {
        let s = scenario(name, overrides);
        let continuous = record_continuous(&s, ControllerKind::Pid);
        let mut c = s.controller(ControllerKind::Pid).unwrap().unwrap();
        let mut rec = MemoryRecorder::new();
        s.simulate_with(&mut c, &mut rec).unwrap();
        let r = s.reference().nominal_m_per_s().abs();
        let worst = rec
            .samples
            .iter()
            .zip(&continuous)
            .map(|(a, b)| relative_gap(a.v_m_per_s, b.v_m_per_s, r))
            .fold(0.0f64, f64::max);
        assert!(worst < 1e-8, "{name} {overrides:?}: {worst:e} of r");
        assert!(
            worst > 0.0,
            "{name}: the two integrals cannot agree to the bit"
        );
    }
}

/// The impulse response's L1 norm of s^2 + 2 z w s + w^2 (unit DC gain), by the midpoint rule
/// over 20 time constants.
fn impulse_l1(w: f64, z: f64) -> f64 {
    let wd = w * (1.0 - z * z).sqrt();
    let end = 20.0 / (z * w);
    let n = 200_000;
    let h = end / n as f64;
    (0..n)
        .map(|k| {
            let t = (k as f64 + 0.5) * h;
            (w * w / wd * (-z * w * t).exp() * (wd * t).sin()).abs() * h
        })
        .sum()
}

#[test]
fn the_discrete_model_stays_within_its_hold_bound_for_ramps_and_sines() {
    let (w, z) = (165.44, 0.72);
    let model = ReferenceModel::second_order(w, z).unwrap();
    let dynamics = model;
    let l1 = impulse_l1(w, z);
    assert!((1.0..1.2).contains(&l1), "||h||_1 = {l1}");
    for (reference, max_rate) in [
        (
            Reference::Ramp {
                rate_m_per_s2: 0.5,
                velocity_m_per_s: 0.015,
            },
            0.5,
        ),
        (
            Reference::Sine {
                offset_m_per_s: 0.01,
                amplitude_m_per_s: 0.004,
                frequency_hz: 20.0,
            },
            0.004 * 2.0 * std::f64::consts::PI * 20.0,
        ),
    ] {
        for (dt, substeps) in [(50e-6, 1u32), (50e-6, 8), (10e-6, 20)] {
            let period = dt * f64::from(substeps);
            let (mut discrete, mut continuous) = ([0.0; 2], [0.0; 2]);
            let mut worst: f64 = 0.0;
            for k in 0..(0.2 / period).round() as usize {
                let t = k as f64 * period;
                discrete = dynamics.advance_held(&discrete, reference.at(t), dt, substeps);
                for j in 0..substeps {
                    let tj = t + f64::from(j) * dt;
                    continuous = amfc_core::rk4::rk4_step(
                        &mut |t: f64, x: &[f64; 2]| dynamics.derivative(x, reference.at(t)),
                        tj,
                        &continuous,
                        dt,
                    );
                }
                worst = worst.max((discrete[0] - continuous[0]).abs());
            }
            let bound = l1 * period * max_rate;
            assert!(
                worst <= bound,
                "{reference:?}, T = {period}: {worst:e} > {bound:e}"
            );
            // The bound is not loose by orders of magnitude: the hold is half a period's lag.
            assert!(
                worst > 0.2 * bound,
                "{reference:?}, T = {period}: {worst:e}"
            );
        }
    }
}

/// A user's own plant on the scalar engine: a first-order velocity lag tau dv/dt = K u - v,
/// with its own initial state.
#[derive(Debug, Clone, Copy)]
struct Lag {
    tau_s: f64,
    gain_m_per_s_per_ma: f64,
}

impl Plant for Lag {
    type State = [f64; 1];

    fn initial_state(&self) -> [f64; 1] {
        [0.0]
    }
    fn derivative(&self, _t_s: f64, x: &[f64; 1], u_ma: f64) -> [f64; 1] {
        [(self.gain_m_per_s_per_ma * u_ma - x[0]) / self.tau_s]
    }
    fn outputs(&self, _t_s: f64, x: &[f64; 1]) -> PlantOutputs {
        PlantOutputs {
            v_m_per_s: x[0],
            a_m_per_s2: 0.0,
            ..PlantOutputs::default()
        }
    }
}

#[test]
fn a_users_plant_runs_with_the_built_in_controllers_and_its_own_initial_state() {
    let plant = Lag {
        tau_s: 0.02,
        gain_m_per_s_per_ma: 0.002,
    };
    let model = ReferenceModel::second_order(100.0, 0.8).unwrap();
    let reference = Reference::step(0.01);
    let timing = Timing::new(1e-4, 1.0).unwrap();
    // Open loop from v0 = 0.03 at 4 mA: v(t) = K u + (v0 - K u) e^(-t / tau).
    let constant = amfc_core::control::ConstantCurrent::new(4.0, 10.0).unwrap();
    let mut rec = MemoryRecorder::new();
    Simulation::new(&plant, model, &reference, constant, timing)
        .with_initial_state([0.03])
        .run(&mut rec)
        .unwrap();
    for s in &rec.samples {
        let exact = 0.008 + (0.03 - 0.008) * (-s.t_s / 0.02).exp();
        assert!(
            (s.v_m_per_s - exact).abs() < 1e-10,
            "t = {}: {}",
            s.t_s,
            s.v_m_per_s
        );
    }
    // A PI (no derivative: this plant reports no acceleration) holds the command, continuous
    // and discrete.
    let pi = Pid::new(
        PidGains {
            kp: 2000.0,
            ki: 4e4,
            kd: 0.0,
        },
        10.0,
    )
    .unwrap();
    let mut rec = MemoryRecorder::new();
    Simulation::new(&plant, model, &reference, pi, timing)
        .run(&mut rec)
        .unwrap();
    let last = rec.samples.last().unwrap();
    assert!((last.v_m_per_s - 0.01).abs() < 1e-6, "{}", last.v_m_per_s);
    let mut discrete = PidController::new(pi, 1e-4).unwrap();
    let mut rec = MemoryRecorder::new();
    let stepper = PlantStepper::new(plant, model, reference.clone(), timing.dt_s, [0.0]);
    let control = SampledLoop::new(Sensors::ideal(), &mut discrete, 10.0, &timing);
    SampledRun::new(stepper, control)
        .run(&timing, &mut rec)
        .unwrap();
    let last = rec.samples.last().unwrap();
    assert!((last.v_m_per_s - 0.01).abs() < 1e-6, "{}", last.v_m_per_s);
    // The model column is the scenario model's response to the step.
    assert!((last.v_model_m_per_s - 0.01).abs() < 1e-6);
}

/// A sampled controller's output is limited to the plant's current limit, and a non-finite one
/// ends the run with the time.
#[test]
fn a_sampled_output_is_limited_and_a_non_finite_one_is_an_error() {
    struct Fixed(f64, usize);
    impl Controller for Fixed {
        fn output(&self, _m: &Measurement) -> f64 {
            if self.1 >= 3 {
                self.0
            } else {
                1e3
            }
        }
        fn advance(&mut self, _m: &Measurement, _u: f64) {
            self.1 += 1;
        }
        fn reset(&mut self) {
            self.1 = 0;
        }
    }
    let s = scenario("fig4a", &[]);
    let mut rec = MemoryRecorder::new();
    let err = s
        .simulate_with(&mut Fixed(f64::NAN, 0), &mut rec)
        .unwrap_err();
    let message = err.to_string();
    assert!(
        message.starts_with("the controller's output at t = 0.00015")
            && message.ends_with(" s is not a finite current (got NaN)"),
        "{message}"
    );
    assert!(rec.samples.iter().take(3).all(|x| x.i_ma == 15.0));
}

/// The AMFC computing in f32 (every update in single precision, as on a Cortex-M4F) follows the
/// f64 one at Fig. 4(a): max |v_f32 - v_f64| <= 0.005 r over the run (measured: printed, and in
/// docs/performance.md "Controllers in f32").
#[test]
#[allow(clippy::print_stdout)] // the figure, for docs/performance.md (`-- --nocapture`)
fn the_f32_amfc_follows_the_f64_one_at_fig4a() {
    use amfc_core::control::{AmfcController, AnyController};
    use amfc_core::sim::SinglePrecision;
    let s = scenario("fig4a", &[]);
    let Some(AnyController::Amfc(c64)) = s.controller(ControllerKind::Amfc).unwrap() else {
        panic!("fig4a has an AMFC")
    };
    let c32: AmfcController<f32> = AmfcController::new(c64.amfc().cast(), c64.period().cast());
    let (mut rec64, mut rec32) = (MemoryRecorder::new(), MemoryRecorder::new());
    let m64 = s.simulate_with(&mut c64.clone(), &mut rec64).unwrap();
    let m32 = s
        .simulate_with(&mut SinglePrecision(c32), &mut rec32)
        .unwrap();
    let r = 0.015;
    let worst = rec64
        .samples
        .iter()
        .zip(&rec32.samples)
        .map(|(a, b)| (a.v_m_per_s - b.v_m_per_s).abs())
        .fold(0.0, f64::max);
    println!(
        "f32 AMFC at fig4a: max |v_f32 - v_f64| = {worst:e} m/s = {:e} r; ss error {:?} vs {:?} %",
        worst / r,
        m32.ss_error_pct,
        m64.ss_error_pct
    );
    assert!(worst <= 0.005 * r, "{worst:e}");
    // And it is a different computation: single precision shows in the last digits.
    assert!(worst > 0.0);
}
