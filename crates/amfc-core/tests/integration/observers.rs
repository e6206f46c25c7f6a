//! The state observers, the accelerometer and the PID's derivative filter as a scenario
//! configures them (docs/model.md §11, §13; docs/scenario.md):
//!
//! - each observer a scenario builds replays a recorded real-loop run (y = v_meas, u = the
//!   command) exactly as an independent implementation written here, to 1e-12;
//! - the defaults (w_o from the design rule, b0 from the linearisation, the Kalman sigma from
//!   the sensor) and the design report's observer section;
//! - every bad input refused with its field, bound and value, verbatim;
//! - the TOML and table round trips; a new kind makes the loop a real one; the sampled loop
//!   runs the observer on its own measurements and delayed commands, and with the design rule's
//!   ESO the AMFC does not limit-cycle at 0.5 % of noise;
//! - T_f = 0 is the paper's PID bit for bit, T_f > 0 the filtered D term in the sampled loop.

use amfc_core::control::StateObserver;
use amfc_core::observe::MemoryRecorder;
use amfc_core::scenario::{describe_error, ControllerKind, Override, Scenario};
use amfc_core::sensor::AccelerationSensor;
use amfc_core::state_observer::{ObserverKind, ObserverSpec, Source};
use amfc_core::testing::fig4a;

fn parse(overrides: &[&str]) -> amfc_core::Result<Scenario> {
    let o: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    Scenario::parse(
        include_str!("../../../../scenarios/fig4a.toml"),
        "fig4a",
        &o,
    )
}

fn err(overrides: &[&str]) -> String {
    describe_error("s.toml", &parse(overrides).unwrap_err())
}

/// Fig. 4(a) with 0.5 % of r of velocity noise and a delay of two periods: the sensor every
/// observer case below shares.
const NOISY: [&str; 3] = [
    "sensor.velocity_noise_std_m_per_s=7.5e-5",
    "sensor.delay_s=1e-4",
    "sensor.seed=5",
];

fn with(extra: &[&str]) -> Vec<String> {
    NOISY.iter().chain(extra).map(|s| s.to_string()).collect()
}

fn noisy(extra: &[&str]) -> Scenario {
    let all = with(extra);
    let refs: Vec<&str> = all.iter().map(String::as_str).collect();
    parse(&refs).unwrap()
}

#[test]
fn the_defaults_are_the_design_rules_the_linearisations_and_the_sensors() {
    let s = noisy(&["sensor.acceleration=\"observer\""]);
    assert!(!s.is_ideal_loop());
    let AccelerationSensor::Observer(ObserverSpec::Eso {
        bandwidth_rad_per_s,
        bandwidth_source,
        input_gain,
        input_gain_source,
    }) = s.sensor().acceleration
    else {
        panic!("{:?}", s.sensor().acceleration);
    };
    // Two periods of delay: 0.1 / (2 T) = 1000 rad/s, below the noise bound 1710.5.
    assert!(
        (bandwidth_rad_per_s - 1000.0).abs() < 1e-9,
        "{bandwidth_rad_per_s}"
    );
    assert_eq!(
        (bandwidth_source, input_gain_source),
        (Source::Default, Source::Default)
    );
    assert!((input_gain - 87.535).abs() < 5e-4, "{input_gain}");
    let d = s.observer_design();
    assert_eq!(d.window.bandwidth_rad_per_s, bandwidth_rad_per_s);
    assert_eq!(d.input_gain, Some(input_gain));
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
    let text = d.report_text();
    assert!(text.contains("chosen w_o"), "{text}");
    assert!(
        text.contains("eso, w_o = 1000 rad/s (default), b0 = 87.535"),
        "{text}"
    );

    // The Kalman filter's sigma is the sensor's sqrt(std^2 + res^2 / 12).
    let k = noisy(&[
        "sensor.acceleration=\"observer\"",
        "sensor.velocity_resolution_m_per_s=1e-4",
        "observer.kind=\"kalman\"",
        "observer.process_noise=1e3",
    ]);
    let AccelerationSensor::Observer(ObserverSpec::Kalman {
        design,
        measurement_noise_source,
        ..
    }) = k.sensor().acceleration
    else {
        panic!();
    };
    let sigma = (7.5e-5f64.powi(2) + 1e-8 / 12.0).sqrt();
    assert_eq!(design.measurement_noise_std_m_per_s, sigma);
    assert_eq!(measurement_noise_source, Source::Default);
    // Given values are kept and said to be given.
    let given = noisy(&[
        "sensor.acceleration=\"observer\"",
        "observer.kind=\"model_eso\"",
        "observer.bandwidth_rad_per_s=700",
    ]);
    let AccelerationSensor::Observer(spec) = given.sensor().acceleration else {
        panic!();
    };
    assert_eq!(spec.kind(), ObserverKind::ModelEso);
    assert_eq!(spec.bandwidth_rad_per_s(), Some(700.0));
    assert!(matches!(
        spec,
        ObserverSpec::ModelEso {
            bandwidth_source: Source::Given,
            ..
        }
    ));
}

/// The sgn of the issue: 1, -1 or 0.
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The recorded run: y_k = v_meas,k and u_k = the command at each controller instant of the
/// AMFC at Fig. 4(a) with the noisy, late sensor and the plant's acceleration.
fn recorded() -> (Vec<f64>, Vec<f64>) {
    let s = noisy(&[]);
    let mut rec = MemoryRecorder::new();
    s.simulate(ControllerKind::Amfc, &mut rec).unwrap();
    let y = rec.samples.iter().map(|x| x.v_meas_m_per_s).collect();
    let u = rec.samples.iter().map(|x| x.i_ma).collect();
    (y, u)
}

/// Both runs of (v_hat, a_hat) within 1e-12 of the reference's largest magnitude (each
/// estimate on its own).
fn close(what: &str, got: &[(f64, f64)], want: &[(f64, f64)]) {
    assert_eq!(got.len(), want.len());
    for pick in [0usize, 1] {
        let of = |p: &(f64, f64)| if pick == 0 { p.0 } else { p.1 };
        let peak = want.iter().fold(0.0f64, |m, x| m.max(of(x).abs()));
        assert!(peak > 0.0);
        for (k, (a, b)) in got.iter().zip(want).enumerate() {
            assert!(
                (of(a) - of(b)).abs() <= 1e-12 * peak,
                "{what} estimate {pick} at k = {k}: {} vs {}",
                of(a),
                of(b)
            );
        }
    }
}

/// The observer cases: the overrides of each and its name.
const CASES: [(&str, &[&str]); 4] = [
    (
        "eso",
        &[
            "sensor.acceleration=\"observer\"",
            "observer.kind=\"eso\"",
            "observer.bandwidth_rad_per_s=900",
        ],
    ),
    (
        "model_eso",
        &[
            "sensor.acceleration=\"observer\"",
            "observer.kind=\"model_eso\"",
            "observer.bandwidth_rad_per_s=900",
        ],
    ),
    (
        "kalman",
        &[
            "sensor.acceleration=\"observer\"",
            "observer.kind=\"kalman\"",
            "observer.process_noise=1e3",
        ],
    ),
    (
        "differentiate2",
        &[
            "sensor.acceleration=\"differentiate2\"",
            "sensor.differentiator_time_constant_s=5e-4",
        ],
    ),
];

/// (v_hat_k, a_hat_k) of observer `kind` of scenario `s` for the measurements `y` and the
/// commands `u` (u_k at instant k), each controller instant one entry, as the equations of
/// docs/model.md §13 give them, written here independently of the library (D = 2, T = 50 us,
/// w_o = 900 rad/s, tau_d = 0.5 ms as in [`CASES`]).
fn independent(kind: &str, s: &Scenario, y: &[f64], u: &[f64]) -> Vec<(f64, f64)> {
    let (t, d) = (5e-5, 2usize);
    let u_star = |k: usize| if k > d { u[k - 1 - d] } else { 0.0 };
    let p = amfc_core::plant::ServoParams::paper();
    let (mass, b, area, ki, ps) = (
        p.mass_kg,
        p.viscous_damping_n_s_per_m,
        p.piston_area_m2,
        p.flow_gain,
        p.supply_pressure_pa,
    );
    let (stiff, ct, c0) = (
        4.0 * p.bulk_modulus_pa / p.total_volume_m3,
        p.leakage_m5_per_n_s,
        4.9e6,
    );
    // b0 by hand (docs/model.md §13): (A / M) (4 beta / V_t) K_i sqrt(P_s - P_L*).
    let v = 0.015;
    let b0 = (area / mass) * stiff * ki * (ps - (b * v + c0 * v * v) / area).sqrt();
    match kind {
        "eso" | "model_eso" => {
            let w = 900.0;
            let (mut z1, mut z2, mut z3) = (0.0f64, 0.0f64, 0.0f64);
            (0..y.len())
                .map(|k| {
                    let drive = if kind == "eso" {
                        b0 * u_star(k)
                    } else {
                        let us = u_star(k);
                        let p_hat = (mass * z2 + b * z1 + c0 * sgn(z1) * z1.abs().powf(2.0)) / area;
                        let x = ps - sgn(us) * p_hat;
                        let q_hat = ki * us * sgn(x) * x.abs().sqrt();
                        let dp = stiff * (q_hat - area * z1 - ct * p_hat);
                        let slope = if z1 == 0.0 {
                            0.0
                        } else {
                            2.0 * c0 * z1.abs() * z2
                        };
                        (area * dp - b * z2 - slope) / mass
                    };
                    let e = y[k] - z1;
                    (z1, z2, z3) = (
                        z1 + t * (z2 + 3.0 * w * e),
                        z2 + t * (z3 + drive + 3.0 * w * w * e),
                        z3 + t * w * w * w * e,
                    );
                    (z1 + d as f64 * t * z2, z2)
                })
                .collect()
        }
        "kalman" => {
            let AccelerationSensor::Observer(ObserverSpec::Kalman {
                design, input_gain, ..
            }) = s.sensor().acceleration
            else {
                panic!("not a Kalman filter");
            };
            assert!((input_gain - b0).abs() <= 1e-12 * b0);
            let gain = design.gain;
            let mut x = [0.0f64; 3];
            (0..y.len())
                .map(|k| {
                    let prior = [x[0] + t * x[1], x[1] + t * x[2] + t * b0 * u_star(k), x[2]];
                    let r = y[k] - prior[0];
                    x = [
                        prior[0] + gain[0] * r,
                        prior[1] + gain[1] * r,
                        prior[2] + gain[2] * r,
                    ];
                    (x[0] + d as f64 * t * x[1], x[1])
                })
                .collect()
        }
        "differentiate2" => {
            let tau = 5e-4;
            let c = t / (tau + t);
            let (mut a1, mut a2) = (0.0f64, 0.0f64);
            (0..y.len())
                .map(|k| {
                    if k > 0 {
                        a1 += c * ((y[k] - y[k - 1]) / t - a1);
                        a2 += c * (a1 - a2);
                    }
                    (y[k], a2)
                })
                .collect()
        }
        _ => unreachable!("{kind}"),
    }
}

#[test]
fn each_observer_replays_a_recorded_run_as_an_independent_implementation() {
    let (y, u) = recorded();
    let (d, n) = (2usize, y.len());
    let u_star = |k: usize| if k > d { u[k - 1 - d] } else { 0.0 };
    for (kind, overrides) in CASES {
        let s = noisy(overrides);
        let mut o = s.state_observer().unwrap().expect("an observer");
        let got: Vec<(f64, f64)> = (0..n).map(|k| o.update(y[k], u_star(k))).collect();
        close(kind, &got, &independent(kind, &s, &y, &u));
    }
    // The other sources have no state observer.
    for source in ["plant", "differentiate", "accelerometer"] {
        let s = noisy(&[&format!("sensor.acceleration=\"{source}\"")]);
        assert!(s.state_observer().unwrap().is_none(), "{source}");
    }
}

/// The loop runs the observer: in each observer's own closed-loop run (the AMFC at Fig. 4(a),
/// 0.5 % noise, D = 2), the acceleration the controller used (`a_meas_m_per_s2`) at every
/// instant is the independent implementation's a_hat for the run's own measurements
/// (`v_meas_m_per_s`) and commands (`i_ma`), u* taken D + 1 instants back; and the velocity it
/// used ([`amfc_core::sampled::SampledLoop::velocity_used_m_per_s`]) its v_hat.
#[test]
fn the_sampled_loop_runs_the_observer_on_its_own_measurements_and_delayed_commands() {
    for (kind, overrides) in CASES {
        let s = noisy(overrides);
        let mut rec = MemoryRecorder::new();
        s.simulate(ControllerKind::Amfc, &mut rec).unwrap();
        assert_eq!(s.timing().controller_substeps, 1);
        let y: Vec<f64> = rec.samples.iter().map(|x| x.v_meas_m_per_s).collect();
        let u: Vec<f64> = rec.samples.iter().map(|x| x.i_ma).collect();
        let want = independent(kind, &s, &y, &u);
        let got: Vec<(f64, f64)> = rec
            .samples
            .iter()
            .zip(&want)
            .map(|(x, w)| (w.0, x.a_meas_m_per_s2))
            .collect();
        close(kind, &got, &want);
        // The command moved (the loop is closed through the estimates, not idle).
        assert!(u.iter().any(|&i| i.abs() > 1.0), "{kind}");
    }
    // v_hat at each instant, through the sampled loop itself, for the ESO.
    let s = noisy(CASES[0].1);
    let (y, u, v_used) = s.on_valve_plant(ObservedRun { scenario: &s });
    let want = independent("eso", &s, &y, &u);
    for (k, w) in want.iter().enumerate() {
        assert!((v_used[k] - w.0).abs() <= 1e-12 * 0.02, "v_hat at {k}");
    }
}

/// The sampled run of the AMFC, instant by instant: (y_k, u_k, the velocity the controller
/// used).
struct ObservedRun<'a> {
    scenario: &'a Scenario,
}

impl amfc_core::plant::WithPlant for ObservedRun<'_> {
    type Output = (Vec<f64>, Vec<f64>, Vec<f64>);
    fn with<P: amfc_core::plant::Plant>(self, plant: P) -> Self::Output {
        let s = self.scenario;
        let controller = s.controller(ControllerKind::Amfc).unwrap().unwrap();
        let control = s.sampled_loop(controller).unwrap();
        let mut run = amfc_core::sampled::SampledRun::new(s.stepper(plant), control);
        let (mut y, mut u, mut v_used) = (vec![], vec![], vec![]);
        for _ in 0..2000 {
            let sample = run.sample().unwrap();
            y.push(sample.v_meas_m_per_s);
            u.push(sample.i_ma);
            v_used.push(run.control().velocity_used_m_per_s());
            run.advance().unwrap();
        }
        (y, u, v_used)
    }
}

/// With 0.5 % of r of velocity noise, the AMFC reading the velocity's difference quotient
/// limit-cycles between its current limits; with the design rule's ESO it stays at the ideal
/// loop's steady-state error and off its current limits.
#[test]
fn the_amfc_with_the_design_rules_eso_does_not_limit_cycle_at_half_a_percent_of_noise() {
    let noise = ["sensor.velocity_noise_std_m_per_s=7.5e-5", "sensor.seed=5"];
    let metrics = |extra: &[&str]| {
        let all: Vec<&str> = noise.iter().chain(extra).copied().collect();
        parse(&all)
            .unwrap()
            .simulate(ControllerKind::Amfc, &mut MemoryRecorder::new())
            .unwrap()
            .metrics
    };
    let ideal = parse(&[])
        .unwrap()
        .simulate(ControllerKind::Amfc, &mut MemoryRecorder::new())
        .unwrap()
        .metrics;
    // The plain difference quotient (tau_d = 0): 25 % and the current at its limits 92 % of
    // the time; the ESO: 2.90 % (the ideal loop's 2.90 %), at the limits 6 % of the time.
    let differentiated = metrics(&[
        "sensor.acceleration=\"differentiate\"",
        "sensor.differentiator_time_constant_s=0.0",
    ]);
    let eso = metrics(&["sensor.acceleration=\"observer\""]);
    let ss = |m: &amfc_core::metrics::Metrics| m.ss_error_pct.unwrap().abs();
    let ripple = |m: &amfc_core::metrics::Metrics| m.ripple_pct.unwrap();
    assert!(
        ss(&differentiated) > 5.0 * ss(&ideal),
        "differentiated {} ideal {}",
        ss(&differentiated),
        ss(&ideal)
    );
    let saturated = |m: &amfc_core::metrics::Metrics| m.saturated_fraction.unwrap();
    assert!(
        saturated(&differentiated) > 0.5,
        "{}",
        saturated(&differentiated)
    );
    assert!(
        ss(&eso) <= 2.0 * ss(&ideal) && ripple(&eso) < 5.0 && saturated(&eso) < 0.2,
        "eso {} % (ripple {} %), ideal {} %",
        ss(&eso),
        ripple(&eso),
        ss(&ideal)
    );
}

#[test]
fn every_bad_observer_input_is_refused_with_its_field_bound_and_value() {
    let obs = "sensor.acceleration=\"observer\"";
    let noise = "sensor.velocity_noise_std_m_per_s=7.5e-5";
    for (overrides, expect) in [
        (
            &["observer.kind=\"eso\""][..],
            "s.toml: observer: an [observer] table with keys is used only with sensor.acceleration = \"observer\" (here \"plant\")",
        ),
        (
            &["sensor.acceleration=\"differentiate\"", "observer.bandwidth_rad_per_s=500"],
            "s.toml: observer: an [observer] table with keys is used only with sensor.acceleration = \"observer\" (here \"differentiate\")",
        ),
        (
            &[obs, "observer.kind=\"luenberger\""],
            "s.toml: observer.kind: unknown value \"luenberger\"; expected \"eso\", \"model_eso\" or \"kalman\"",
        ),
        (
            &[obs, "observer.process_noise=1e3"],
            "s.toml: observer.process_noise: not used by the eso observer",
        ),
        (
            &[obs, "observer.kind=\"model_eso\"", "observer.input_gain=80"],
            "s.toml: observer.input_gain: not used by the model_eso observer",
        ),
        (
            &[obs, noise, "observer.kind=\"kalman\"", "observer.bandwidth_rad_per_s=500"],
            "s.toml: observer.bandwidth_rad_per_s: not used by the kalman observer",
        ),
        (
            &[obs, "observer.bandwidth_rad_per_s=0"],
            "s.toml: observer.bandwidth_rad_per_s must be finite and > 0 (got 0)",
        ),
        (
            &[obs, "observer.bandwidth_rad_per_s=nan"],
            "s.toml: observer.bandwidth_rad_per_s must be finite and > 0 (got NaN)",
        ),
        (
            &[obs, "observer.bandwidth_rad_per_s=2e4"],
            "s.toml: observer.bandwidth_rad_per_s must be < 1 / simulation.controller_period_s = 20000 (from w_o T = 1 on, the error dynamics' triple eigenvalue 1 - w_o T is <= 0 and the estimates oscillate; it leaves the unit disc at w_o T = 2) (got 20000)",
        ),
        (
            &[obs, "observer.input_gain=-1"],
            "s.toml: observer.input_gain must be finite and >= 0 (got -1)",
        ),
        (
            &[obs, "observer.input_gain=inf"],
            "s.toml: observer.input_gain must be finite and >= 0 (got inf)",
        ),
        (
            &[obs, noise, "observer.kind=\"kalman\""],
            "s.toml: observer.process_noise: missing, and a kalman observer needs it",
        ),
        (
            &[obs, noise, "observer.kind=\"kalman\"", "observer.process_noise=0"],
            "s.toml: observer.process_noise must be finite and > 0 (got 0)",
        ),
        (
            &[obs, "observer.kind=\"kalman\"", "observer.process_noise=1e3"],
            "s.toml: observer.measurement_noise_std_m_per_s: missing, and a kalman observer needs it when the sensor has neither noise nor a resolution (sensor.velocity_noise_std_m_per_s = 0 and sensor.velocity_resolution_m_per_s = 0, whose sqrt(std^2 + res^2 / 12) is the default)",
        ),
        (
            &[
                obs,
                "observer.kind=\"kalman\"",
                "observer.process_noise=1e3",
                "observer.measurement_noise_std_m_per_s=-1e-5",
            ],
            "s.toml: observer.measurement_noise_std_m_per_s must be finite and > 0 (got -1e-5)",
        ),
        (
            &[obs, noise, "observer.kind=\"kalman\"", "observer.process_noise=1e-300"],
            "s.toml: observer.process_noise = 1e-300 with observer.measurement_noise_std_m_per_s = 7.5e-5 and T = 5e-5 s gives no steady-state Kalman filter: ",
        ),
        (
            &[obs, "observer.kind=\"model_eso\"", "load.exponent=0.5"],
            "s.toml: load.exponent must be finite and >= 1 for a model_eso observer (|z1|^(n-1) is unbounded at rest for n < 1) (got 0.5)",
        ),
        (
            &[obs, "sensor.differentiator_time_constant_s=1e-3"],
            "s.toml: sensor.differentiator_time_constant_s: not used with acceleration = \"observer\"",
        ),
        (
            &["sensor.accelerometer_noise_std_m_per_s2=0.1"],
            "s.toml: sensor.accelerometer_noise_std_m_per_s2: not used with acceleration = \"plant\"",
        ),
        (
            &[obs, "sensor.accelerometer_bandwidth_rad_per_s=3000"],
            "s.toml: sensor.accelerometer_bandwidth_rad_per_s: not used with acceleration = \"observer\"",
        ),
        (
            &[
                "sensor.acceleration=\"accelerometer\"",
                "sensor.accelerometer_noise_std_m_per_s2=-0.1",
            ],
            "s.toml: sensor.accelerometer_noise_std_m_per_s2 must be finite and >= 0 (got -0.1)",
        ),
        (
            &[
                "sensor.acceleration=\"accelerometer\"",
                "sensor.accelerometer_bandwidth_rad_per_s=inf",
            ],
            "s.toml: sensor.accelerometer_bandwidth_rad_per_s must be finite and >= 0 (got inf)",
        ),
        (
            &[
                "sensor.acceleration=\"differentiate2\"",
                "sensor.differentiator_time_constant_s=-1e-3",
            ],
            "s.toml: sensor.differentiator_time_constant_s must be finite and >= 0 (got -0.001)",
        ),
        (
            &["pid.derivative_filter_time_constant_s=-1e-4"],
            "s.toml: pid.derivative_filter_time_constant_s must be finite and >= 0 (got -0.0001)",
        ),
        (
            &["pid.derivative_filter_time_constant_s=nan"],
            "s.toml: pid.derivative_filter_time_constant_s must be finite and >= 0 (got NaN)",
        ),
        (
            &["pid.derivative_filter_time_constant_s=1e-4", "simulation.sampling=per_stage"],
            "s.toml: simulation.sampling: per_stage has no sampled loop: pid.derivative_filter_time_constant_s > 0 filters from sample to sample and needs sampling = \"held\"",
        ),
        (
            // A period so long that the rule's lower end 3 w_m has w_o T >= 1.
            &[obs, "simulation.controller_period_s=2.5e-3", "sensor.delay_s=0"],
            "s.toml: observer.bandwidth_rad_per_s: the design rule's w_o = 496.32 rad/s (3 w_m, the lower end of an empty window) has w_o T = 1.2408 >= 1, where the observer is unstable; give observer.bandwidth_rad_per_s below 1 / simulation.controller_period_s = 400 rad/s, or a shorter period",
        ),
    ] {
        let got = err(overrides);
        if expect.ends_with(": ") {
            assert!(got.starts_with(expect), "{overrides:?}\n{got}");
            assert!(!got.contains("NaN"), "{got}");
        } else {
            assert_eq!(got, expect, "{overrides:?}");
        }
    }
    let unknown = err(&[obs, "observer.gain=3"]);
    assert!(unknown.contains("unknown field `gain`"), "{unknown}");
    // An empty [observer] is the same as none, with any source.
    let text = format!(
        "{}\n[observer]\n",
        include_str!("../../../../scenarios/fig4a.toml")
    );
    let empty = Scenario::parse(&text, "fig4a", &[]).unwrap();
    assert!(empty.is_ideal_loop());
    assert!(empty == Scenario::paper("fig4a").unwrap());
    assert!(!empty.to_toml().contains("[observer]"));
}

#[test]
fn a_fast_observer_is_warned_as_inaccurate_and_an_empty_window_named() {
    let s = parse(&[
        "sensor.acceleration=\"observer\"",
        "observer.bandwidth_rad_per_s=5000",
    ])
    .unwrap();
    let w: Vec<String> = s.warnings().into_iter().map(|w| w.message).collect();
    assert_eq!(
        w,
        ["observer.bandwidth_rad_per_s = 5000 rad/s has w_o T = 0.25 > 0.2: forward Euler is inaccurate there (the design rule keeps w_o T <= 0.1)"]
    );
    assert_eq!(s.observer_design().warnings, w);
    // Five periods of delay close the window: 400 < 496.32.
    let s = parse(&["sensor.acceleration=\"observer\"", "sensor.delay_s=2.5e-4"]).unwrap();
    let w: Vec<String> = s.warnings().into_iter().map(|w| w.message).collect();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].starts_with("observer.bandwidth_rad_per_s: the window for the observer bandwidth is empty: its delay bound 400 rad/s is below 3 w_m = 496.32 rad/s"),
        "{}",
        w[0]
    );
    assert_eq!(s.sensor().acceleration.name(), "observer");
}

#[test]
fn the_toml_and_the_table_round_trip_and_defaults_stay_absent() {
    for overrides in [
        &["sensor.acceleration=\"observer\""][..],
        &[
            "sensor.acceleration=\"observer\"",
            "observer.kind=\"kalman\"",
            "observer.process_noise=1e3",
            "observer.input_gain=80",
        ],
        &[
            "sensor.acceleration=\"observer\"",
            "observer.kind=\"model_eso\"",
            "observer.bandwidth_rad_per_s=800",
        ],
        &[
            "sensor.acceleration=\"accelerometer\"",
            "sensor.accelerometer_noise_std_m_per_s2=0.05",
        ],
        &[
            "sensor.acceleration=\"differentiate2\"",
            "sensor.differentiator_time_constant_s=5e-4",
        ],
        &["pid.derivative_filter_time_constant_s=5e-4"],
    ] {
        let s = noisy(overrides);
        assert!(!s.is_ideal_loop(), "{overrides:?}");
        let text = s.to_toml();
        let again = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(again.to_toml(), text, "{overrides:?}");
        assert!(again == s);
        assert_eq!(again.sensor(), s.sensor());
        let table = Scenario::from_toml_table(s.to_table(), "x", &[], None).unwrap();
        assert!(table == s);
    }
    // The observer's table says its kind and what was given; a computed default stays absent,
    // so that it follows the sensor (as amfc.xi_b does).
    let s = noisy(&["sensor.acceleration=\"observer\""]);
    let text = s.to_toml();
    assert!(text.contains("[observer]\nkind = \"eso\"\n"), "{text}");
    assert!(!text.contains("bandwidth_rad_per_s"), "{text}");
    // 2 % of r of noise: the noise bound, 678.8 rad/s, falls below the delay's 1000.
    let noisier = s
        .with_overrides(&[Override::parse("sensor.velocity_noise_std_m_per_s=3e-4").unwrap()])
        .unwrap();
    let AccelerationSensor::Observer(spec) = noisier.sensor().acceleration else {
        panic!();
    };
    let w = spec.bandwidth_rad_per_s().unwrap();
    assert!(
        (w - 678.8247).abs() < 1e-3,
        "the default w_o follows the noise: {w}"
    );
    // The accelerometer writes both of its keys at their values; T_f only when it filters.
    let a = noisy(&["sensor.acceleration=\"accelerometer\""]);
    let text = a.to_toml();
    assert!(
        text.contains("accelerometer_noise_std_m_per_s2 = 0.0"),
        "{text}"
    );
    assert!(
        text.contains("accelerometer_bandwidth_rad_per_s = 0.0"),
        "{text}"
    );
    assert!(
        !text.contains("derivative_filter_time_constant_s"),
        "{text}"
    );
    let zero = parse(&["pid.derivative_filter_time_constant_s=0"]).unwrap();
    assert!(zero.is_ideal_loop());
    assert_eq!(zero.to_toml(), Scenario::paper("fig4a").unwrap().to_toml());
    let f = parse(&["pid.derivative_filter_time_constant_s=5e-4"]).unwrap();
    assert!(f
        .to_toml()
        .contains("derivative_filter_time_constant_s = 0.0005"));
}

#[test]
fn the_accelerometer_without_noise_or_lag_is_the_plants_acceleration() {
    // The accelerometer is a sensor: it runs, and with no noise and no lag the AMFC reads the
    // plant's (delayed) acceleration exactly as with `plant`.
    let run = |source: &str| {
        let s = noisy(&[&format!("sensor.acceleration=\"{source}\"")]);
        let mut rec = MemoryRecorder::new();
        s.simulate(ControllerKind::Amfc, &mut rec).unwrap();
        rec.samples
            .iter()
            .map(|x| x.all_values().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(run("accelerometer"), run("plant"));
}

#[test]
fn the_derivative_filter_is_the_sampled_pid_and_zero_is_the_papers() {
    let paper = fig4a(&[]);
    let zero = fig4a(&["pid.derivative_filter_time_constant_s=0.0"]);
    let record = |s: &Scenario| {
        let mut rec = MemoryRecorder::new();
        s.simulate(ControllerKind::Pid, &mut rec).unwrap();
        rec.samples
    };
    let bits = |v: &[amfc_core::observe::Sample]| {
        v.iter()
            .map(|x| x.all_values().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&record(&zero)), bits(&record(&paper)));
    // T_f > 0: the sampled loop with the discrete PID and its filter; replayed through the
    // discrete PID's equations written out here, the recorded currents agree.
    let t_f = 2e-4;
    let f = fig4a(&["pid.derivative_filter_time_constant_s=2e-4"]);
    assert!(!f.is_ideal_loop());
    let samples = record(&f);
    let g = f.pid_gains();
    let t = 5e-5;
    let c = t / (t_f + t);
    let (mut integral, mut e_prev, mut a_f) = (0.0, None::<f64>, 0.0);
    for (k, s) in samples.iter().enumerate() {
        let e = s.r_m_per_s - s.v_meas_m_per_s;
        if let Some(p) = e_prev {
            integral += 0.5 * t * (p + e);
            a_f += c * (s.a_meas_m_per_s2 - a_f);
        }
        e_prev = Some(e);
        let u = (g.kp * e + g.ki * integral - g.kd * a_f).clamp(-15.0, 15.0);
        assert!(
            (u - s.i_ma).abs() <= 1e-9 * (1.0 + u.abs()),
            "k {k}: {u} vs {}",
            s.i_ma
        );
    }
}
